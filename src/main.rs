//! The `simpl` command line.

use std::path::PathBuf;

use anyhow::Result;
use clap::{Parser, Subcommand};

use simpl::data::Dataset;
use simpl::env::maze::GoalSet;
use simpl::experiment::fidelity::{FidelityConfig, run_fidelity, write_report};
use simpl::experiment::preset::DatasetKind;
use simpl::experiment::skills::{evaluate_kitchen_skills, evaluate_skills};
use simpl::experiment::target::{
    Artefacts, EnvKind, Method, TargetConfig, run_target, run_target_with,
};
use simpl::experiment::targets::with_goals;
use simpl::experiment::{ExpertStage, Preset, run_expert_stage, run_pipeline};
use simpl::nn::{Backend, DevicePreference, select_device};
use simpl::skill::{FrozenSkills, train_skills};

mod cli;

#[derive(Parser)]
#[command(
    name = "simpl",
    version,
    about = "Skill-based meta-RL (SiMPL) on MuJoCo physics"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run a preset's pipeline: expert check, dataset, skills, meta-training, SiMPL and the
    /// baselines on the target tasks, and the report (resumes where it stopped).
    Run {
        /// A preset name in presets/ or a path to a TOML file.
        #[arg(long, default_value = "maze-quick")]
        preset: String,
        /// Parent folder of the run directory.
        #[arg(long, default_value = "runs")]
        out: PathBuf,
        /// Overrides the preset's seed.
        #[arg(long)]
        seed: Option<u64>,
        #[arg(long, default_value = "auto")]
        device: DevicePreference,
    },
    /// Roll out the D4RL waypoint expert on a goal list and print success and steps/s.
    Expert {
        /// A bundled goal list (train40, train20, train10, target, narrow-...) or a CSV file.
        #[arg(long, default_value = "target")]
        goals: GoalSet,
        #[arg(long, default_value = "simpl-seed0")]
        layout: String,
        #[arg(long, default_value_t = 1)]
        episodes: usize,
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// 0 = every core.
        #[arg(long, default_value_t = 0)]
        threads: usize,
    },
    /// Compare the MuJoCo point maze with the lightweight simulator (JSON, CSV, plots, report).
    Fidelity {
        #[arg(long, default_value = "runs/fidelity")]
        out: PathBuf,
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Random start cells besides SiMPL's start.
        #[arg(long, default_value_t = 4)]
        starts: usize,
        /// Steps of each open-loop sequence.
        #[arg(long, default_value_t = 500)]
        steps: usize,
        /// 0 = every core.
        #[arg(long, default_value_t = 0)]
        threads: usize,
    },
    /// Phase 1: train the skill model, or evaluate a trained one.
    Skills {
        #[command(subcommand)]
        command: SkillsCommand,
    },
    /// Train SAC or SPiRL on one target task (resumes from the run directory's checkpoint).
    Train {
        #[arg(long, default_value = "spirl")]
        method: Method,
        #[arg(long, default_value = "maze")]
        env: EnvKind,
        /// Index into the goal list (maze) or into SiMPL's kitchen target tasks.
        #[arg(long, default_value_t = 0)]
        task: usize,
        /// The maze's goal list: `target` (SiMPL's 10), another bundled name, or a CSV file
        /// (`x,y` header, one goal per line).
        #[arg(long, default_value = "target")]
        goals: GoalSet,
        /// The skills artefact (SPiRL).
        #[arg(long)]
        skills: Option<PathBuf>,
        #[arg(long)]
        out: PathBuf,
        #[arg(long)]
        episodes: Option<usize>,
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Low-level horizon (0: the task's).
        #[arg(long, default_value_t = 0)]
        horizon: usize,
        #[arg(long, default_value = "auto")]
        device: DevicePreference,
    },
    /// Phase 2: SiMPL meta-training on the training tasks (resumes from `--out`'s checkpoint).
    MetaTrain {
        /// A preset whose `[meta]` table to use (name in presets/ or a TOML path).
        #[arg(long, default_value = "maze-quick")]
        preset: String,
        /// The phase-1 skills artefact.
        #[arg(long)]
        skills: PathBuf,
        #[arg(long)]
        out: PathBuf,
        /// Overrides the preset's epochs.
        #[arg(long)]
        epochs: Option<usize>,
        #[arg(long, default_value_t = 0)]
        seed: u64,
        #[arg(long, default_value = "auto")]
        device: DevicePreference,
    },
    /// Phase 3: SiMPL on one target task: conditioning episodes, then fine-tuning.
    Adapt {
        #[arg(long, default_value = "maze")]
        env: EnvKind,
        /// Index into the goal list (maze) or into SiMPL's kitchen target tasks.
        #[arg(long, default_value_t = 0)]
        task: usize,
        /// The maze's goal list: `target` (SiMPL's 10), another bundled name, or a CSV file
        /// (`x,y` header, one goal per line).
        #[arg(long, default_value = "target")]
        goals: GoalSet,
        /// The phase-1 skills artefact.
        #[arg(long)]
        skills: PathBuf,
        /// The phase-2 artefact (`meta.safetensors`).
        #[arg(long)]
        meta: PathBuf,
        #[arg(long)]
        out: PathBuf,
        /// Total episodes, the conditioning episodes included.
        #[arg(long)]
        episodes: Option<usize>,
        #[arg(long, default_value_t = 20)]
        conditioning: usize,
        #[arg(long, default_value_t = 0)]
        seed: u64,
        #[arg(long, default_value = "auto")]
        device: DevicePreference,
    },
    /// Generate, inspect or export offline datasets.
    Data {
        #[command(subcommand)]
        command: cli::data::DataCommand,
    },
    /// MuJoCo's per-stage timers over random-action env steps (where the physics time goes).
    Profile {
        #[arg(long, default_value = "kitchen")]
        env: EnvKind,
        #[arg(long, default_value_t = 250)]
        steps: usize,
    },
    /// Print the linked MuJoCo and libtorch versions and check that both run.
    Info {
        #[arg(long, default_value = "auto")]
        device: DevicePreference,
    },
}

#[derive(Subcommand)]
enum SkillsCommand {
    /// Train on a dataset (resumes from the run directory's checkpoint).
    Train {
        #[arg(long, default_value = "maze-quick")]
        preset: String,
        #[arg(long)]
        dataset: PathBuf,
        #[arg(long)]
        out: PathBuf,
        #[arg(long, default_value = "auto")]
        device: DevicePreference,
    },
    /// Prior rollouts in the maze against N(0, I) skills and random actions.
    Eval {
        #[arg(long, default_value = "maze-quick")]
        preset: String,
        /// A skills.safetensors artefact.
        #[arg(long)]
        skills: PathBuf,
        #[arg(long)]
        out: PathBuf,
        #[arg(long, default_value = "auto")]
        device: DevicePreference,
    },
}

fn run_skills(command: SkillsCommand) -> Result<()> {
    match command {
        SkillsCommand::Train {
            preset,
            dataset,
            out,
            device,
        } => {
            let preset = Preset::load(&preset)?;
            let device = select_device(device, preset.skills.threads)?;
            let data = Dataset::load(&dataset)?;
            let report = train_skills(&out, &data, &preset.skills, preset.seed, device, None)?;
            print_skill_report(&report);
        }
        SkillsCommand::Eval {
            preset,
            skills,
            out,
            device,
        } => {
            let preset = Preset::load(&preset)?;
            let device = select_device(device, preset.skills.threads)?;
            let frozen = FrozenSkills::load(&skills, device)?;
            if preset.dataset == DatasetKind::Kitchen {
                let (_, md) = evaluate_kitchen_skills(
                    &frozen,
                    preset.skill_eval.episodes,
                    280,
                    preset.seed,
                    &out,
                )?;
                println!("{md}");
            } else {
                let results = evaluate_skills(&frozen, &preset.skill_eval, preset.seed, &out)?;
                print_eval(&results);
            }
        }
    }
    Ok(())
}

fn print_skill_report(report: &simpl::skill::SkillTrainReport) {
    for m in report.validation() {
        println!(
            "step {:>6} validation reconstruction {:.5} kl {:.4} prior NLL {:.4}",
            m.step, m.reconstruction, m.kl, m.prior_nll
        );
    }
    println!(
        "artefact {} ({:.1} s)",
        report.artefact.display(),
        report.seconds
    );
}

fn print_eval(arms: &[simpl::skill::eval::ArmResult]) {
    for a in arms {
        println!(
            "{:?}: coverage {:.1}% ({}/{}), target goals touched {:.0}%, success on the target tasks {:.3}",
            a.arm,
            100.0 * a.coverage,
            a.cells_visited,
            a.cells_reachable,
            100.0 * a.target_goals_touched,
            a.target_success.iter().sum::<f64>() / a.target_success.len().max(1) as f64
        );
    }
}

fn profile(env: EnvKind, steps: usize) -> Result<()> {
    use rand::{Rng, SeedableRng};
    use simpl::env::Env;
    simpl::mujoco::enable_timers();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0);
    let start = std::time::Instant::now();
    let timers = match env {
        EnvKind::Kitchen => {
            let mut e = simpl::env::kitchen::KitchenEnv::new(
                simpl::env::kitchen::KitchenTask::mixed(),
                Default::default(),
            )?;
            e.reset(Some(0))?;
            for _ in 0..steps {
                let a: Vec<f64> = (0..9).map(|_| rng.random_range(-1.0..1.0)).collect();
                if e.step(&a)?.done() {
                    e.reset(None)?;
                }
            }
            e.scene().data.timers()
        }
        EnvKind::Maze => {
            let layout = std::sync::Arc::new(simpl::env::maze::Layout::simpl());
            let mut e = simpl::env::maze::PointMazeEnv::new(
                layout,
                simpl::env::maze::MazeTask::simpl([1.0, 19.0]),
            )?;
            e.reset(Some(0))?;
            for _ in 0..steps {
                if e.step(&[rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0)])?
                    .done()
                {
                    e.reset(None)?;
                }
            }
            e.scene().data().timers()
        }
    };
    println!(
        "{steps} env steps in {:.2} s",
        start.elapsed().as_secs_f64()
    );
    println!("| stage | µs per call | calls |\n|---|---|---|");
    for (name, us, n) in timers {
        println!("| {name} | {us:.2} | {n} |");
    }
    Ok(())
}

fn print_expert(report: &simpl::experiment::ExpertReport) {
    println!("{}", simpl::experiment::run_dir::expert_markdown(report));
}

fn main() -> Result<()> {
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env().unwrap_or_else(|_| "info".into()),
        )
        .with_writer(std::io::stderr)
        .init();
    match Cli::parse().command {
        Command::Run {
            preset,
            out,
            seed,
            device,
        } => {
            let mut preset = Preset::load(&preset)?;
            if let Some(seed) = seed {
                preset.seed = seed;
            }
            let device = select_device(device, preset.skills.threads)?;
            let report = run_pipeline(&preset, &out, device)?;
            println!("{report}");
            println!("results in {}", out.join(&preset.name).display());
        }
        Command::Expert {
            goals,
            layout,
            episodes,
            seed,
            threads,
        } => {
            let stage = ExpertStage {
                layout,
                goals,
                episodes_per_goal: episodes.max(1),
                threads,
                ..ExpertStage::default()
            };
            let report = run_expert_stage(&stage, seed)?;
            print_expert(&report);
        }
        Command::Fidelity {
            out,
            seed,
            starts,
            steps,
            threads,
        } => {
            let config = FidelityConfig {
                seed,
                random_starts: starts,
                open_loop_steps: steps,
                threads,
                ..FidelityConfig::default()
            };
            let report = run_fidelity(&config)?;
            write_report(&out, &report)?;
            println!("{}", std::fs::read_to_string(out.join("report.md"))?);
            println!("results in {}", out.display());
        }
        Command::Data { command } => cli::data::run(command)?,
        Command::Train {
            method,
            env,
            task,
            goals,
            skills,
            out,
            episodes,
            seed,
            horizon,
            device,
        } => {
            let device = select_device(device, 0)?;
            let mut config = with_goals(
                TargetConfig {
                    task,
                    seed,
                    horizon,
                    ..TargetConfig::paper(method, env)
                },
                &goals,
            )?;
            if let Some(n) = episodes {
                config.episodes = n;
            }
            let start = std::time::Instant::now();
            let rows = run_target(&out, &config, skills.as_deref(), device, None)?;
            let last = &rows[rows.len().saturating_sub(20)..];
            let rate = last.iter().filter(|r| r.success).count() as f64 / last.len().max(1) as f64;
            println!(
                "{} episodes in {:.0} s; success over the last {}: {:.0}% → {}",
                rows.len(),
                start.elapsed().as_secs_f64(),
                last.len(),
                100.0 * rate,
                out.display()
            );
        }
        Command::MetaTrain {
            preset,
            skills,
            out,
            epochs,
            seed,
            device,
        } => {
            let device = select_device(device, 0)?;
            let mut config = Preset::load(&preset)?.meta;
            if let Some(n) = epochs {
                config.epochs = n;
            }
            let r = simpl::meta::run_meta(&out, &config, &skills, seed, device, None)?;
            let last = r.rows.last();
            println!(
                "{} epochs ({} warm-up episodes) in {:.0} s; last posterior-episode return {:.2} → {}",
                r.rows.len(),
                r.warmup_episodes,
                r.seconds,
                last.map_or(f64::NAN, |l| l.post_return),
                r.artefact.display()
            );
        }
        Command::Adapt {
            env,
            task,
            goals,
            skills,
            meta,
            out,
            episodes,
            conditioning,
            seed,
            device,
        } => {
            let device = select_device(device, 0)?;
            let mut config = with_goals(
                TargetConfig {
                    task,
                    seed,
                    conditioning_episodes: conditioning,
                    ..TargetConfig::paper(Method::Simpl, env)
                },
                &goals,
            )?;
            if let Some(n) = episodes {
                config.episodes = n;
            }
            let artefacts = Artefacts {
                skills: Some(&skills),
                meta: Some(&meta),
            };
            let rows = run_target_with(&out, &config, artefacts, device, None)?;
            let tuned: Vec<_> = rows.iter().filter(|r| !r.conditioning).collect();
            let rate =
                tuned.iter().filter(|r| r.success).count() as f64 / tuned.len().max(1) as f64;
            println!(
                "{} episodes ({} conditioning); success over the fine-tuning episodes {:.0}% → {}",
                rows.len(),
                rows.len() - tuned.len(),
                100.0 * rate,
                out.display()
            );
        }
        Command::Skills { command } => run_skills(command)?,
        Command::Profile { env, steps } => profile(env, steps)?,
        Command::Info { device } => {
            println!("MuJoCo {}", simpl::mujoco::version());
            let device = select_device(device, 0)?;
            let backend = Backend::probe(device);
            println!("libtorch: {}", serde_json::to_string(&backend)?);
        }
    }
    Ok(())
}
