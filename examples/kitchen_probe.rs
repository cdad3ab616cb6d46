//! Probes for tuning the kitchen's simulated operator (they print; the tests assert).
//!
//! `cargo run --release --example kitchen_probe -- subtasks [--only K] [--seeds N] [--first K]
//! [--trace]`: each subtask alone from the initial state (or after subtask `--first`), with the
//! plan's worst joint error; `--trace` prints every step's contacts and errors.
//! `cargo run --release --example kitchen_probe -- rollouts [--indices N]`: the first attempt at
//! each dataset index, its credited subtasks and why it stopped.

use clap::{Args, Parser, Subcommand};
use simpl::data::kitchen::{KitchenDataConfig, KitchenSource};
use simpl::env::Env;
use simpl::env::kitchen::{KitchenConfig, KitchenEnv, KitchenTask, Subtask};
use simpl::planner::kitchen::{KitchenTeleop, TeleopStyle};

#[derive(Parser)]
struct Cli {
    #[command(subcommand)]
    probe: Probe,
}

#[derive(Subcommand)]
enum Probe {
    Subtasks(SubtaskArgs),
    Rollouts {
        #[arg(long, default_value_t = 10)]
        indices: u64,
    },
}

#[derive(Args)]
struct SubtaskArgs {
    /// Only this subtask (index into `Subtask::ALL`).
    #[arg(long)]
    only: Option<usize>,
    #[arg(long, default_value_t = 4)]
    seeds: u64,
    /// Run this subtask first.
    #[arg(long)]
    first: Option<usize>,
    #[arg(long)]
    trace: bool,
}

fn main() {
    match Cli::parse().probe {
        Probe::Subtasks(args) => subtasks(&args),
        Probe::Rollouts { indices } => rollouts(indices),
    }
}

fn subtasks(args: &SubtaskArgs) {
    let source = KitchenSource::new(KitchenDataConfig::default()).unwrap();
    let only = args.only;
    let seeds = args.seeds;
    for s in Subtask::ALL {
        if only.is_some_and(|o| o != s as usize) {
            continue;
        }
        let mut ok = 0;
        for seed in 0..seeds {
            // --first k: subtask k first, to probe `s` from where k leaves the arm.
            let order: Vec<Subtask> = args
                .first
                .map(|f| vec![Subtask::ALL[f], s])
                .unwrap_or_else(|| vec![s]);
            let mut env = KitchenEnv::new(
                KitchenTask(order.clone()),
                KitchenConfig {
                    horizon: 450,
                    ..KitchenConfig::default()
                },
            )
            .unwrap();
            let mut teleop = KitchenTeleop::new(
                source.ik(),
                order.clone(),
                TeleopStyle::default(),
                simpl::rng::stream(seed, "probe", 0),
            );
            let (mut obs, _) = env.reset(Some(seed)).unwrap();
            let mut steps = 0;
            let mut done = false;
            let mut worst = 0.0f64;
            while let Some(ts) = teleop.act(env.scene(), &obs[..9]).unwrap() {
                let plan = ts.ik.q_next();
                let err: f64 = plan
                    .iter()
                    .zip(env.scene().qpos())
                    .map(|(a, b)| (a - b).abs())
                    .fold(0.0, f64::max);
                worst = worst.max(err);
                let st = env.step(&ts.action).unwrap();
                steps += 1;
                obs = st.obs;
                if st.terminated {
                    done = true;
                    break;
                }
                if st.truncated {
                    break;
                }
                if args.trace {
                    let q = env.scene().qpos();
                    let data = &env.scene().data;
                    let model = data.model();
                    let name = |g: usize| {
                        model
                            .name(simpl::mujoco::ObjKind::Geom, g)
                            .unwrap_or_default()
                    };
                    let contacts: Vec<String> = data
                        .contacts()
                        .filter(|c| {
                            name(c.geom1).starts_with("panda") || name(c.geom2).starts_with("panda")
                        })
                        .map(|c| format!("{}-{}", name(c.geom1), name(c.geom2)))
                        .collect();
                    let site = env.scene().approach_site(s);
                    let ee = env.scene().end_effector();
                    let d = ((site[0] - ee[0]).powi(2)
                        + (site[1] - ee[1]).powi(2)
                        + (site[2] - ee[2]).powi(2))
                    .sqrt();
                    let jerr: Vec<f64> = plan
                        .iter()
                        .zip(q)
                        .map(|(a, b)| ((a - b) * 100.0).round() / 100.0)
                        .collect();
                    println!(
                        "  t{steps} d {d:.3} q {:?} jerr {jerr:?} c {contacts:?}",
                        q[..9]
                            .iter()
                            .map(|v| (v * 100.0).round() / 100.0)
                            .collect::<Vec<_>>()
                    );
                    let idx = s.qpos_indices();
                    println!(
                        "  t{steps} err {err:.3} sub{} ee {:?} obj {:?} a {:?}",
                        ts.subtask,
                        env.scene()
                            .end_effector()
                            .map(|v| (v * 1000.0).round() / 1000.0),
                        idx.iter()
                            .map(|&i| (q[i] * 1000.0).round() / 1000.0)
                            .collect::<Vec<_>>(),
                        ts.action.map(|v| (v * 100.0).round() / 100.0)
                    );
                }
            }
            ok += done as usize;
            let q = env.scene().qpos();
            println!(
                "{:>14} seed {seed}: done {done} steps {steps} dist {:.3} obj {:?} max plan err {worst:.3}",
                s.name(),
                s.distance(q),
                s.qpos_indices()
                    .iter()
                    .map(|&i| (q[i] * 1000.0).round() / 1000.0)
                    .collect::<Vec<_>>()
            );
        }
        println!("== {} {ok}/{seeds}", s.name());
    }
}

fn rollouts(indices: u64) {
    let n = indices;
    let source = KitchenSource::new(KitchenDataConfig::default()).unwrap();
    for index in 0..n {
        let r = source.rollout(index, 0).unwrap();
        let done: Vec<String> = r
            .episode
            .meta
            .subtask_completions
            .iter()
            .map(|(s, t)| format!("{s}@{t}"))
            .collect();
        println!(
            "{index:>3} {:<48} steps {:>3} {:?} {}",
            r.episode.meta.task, r.outcome.steps, done, r.outcome.reason
        );
    }
}
