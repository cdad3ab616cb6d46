//! SiMPL phases 2 and 3 on tiny settings: meta-training improves the posterior episodes,
//! its coefficients never decrease, a killed run resumes identically, the encoder tells
//! goals apart, and target-task learning conditions on exactly its conditioning episodes.

mod common;

use std::path::Path;
use std::rc::Rc;
use std::sync::Arc;

use simpl::env::maze::{Layout, MazeTask, PointMazeEnv, Reward};
use simpl::experiment::target::{Artefacts, EnvKind, Method, TargetConfig, run_target_with};
use simpl::meta::{
    CoefSpec, MetaConfig, MetaRow, SimplConfig, load_meta_artefact, meta_train, task_embedding,
};
use simpl::nn::seeding::standard_normal;
use simpl::rl::{PriorSacConfig, Transition};
use simpl::rollout::hierarchical_episodes;
use simpl::skill::FrozenSkills;
use tch::{Device, Tensor};

/// Three goals two to three units from SiMPL's start (10, 10), in different directions.
const GOALS: [[f64; 2]; 3] = [[10.0, 13.0], [8.0, 10.0], [10.0, 8.0]];

fn goal_env(goal: [f64; 2]) -> PointMazeEnv {
    let layout = Arc::new(Layout::simpl());
    let (r, c) = (goal[0].round() as i64, goal[1].round() as i64);
    assert!(layout.is_free(r, c), "goal {goal:?} is in a wall");
    let task = MazeTask {
        horizon: 150,
        reward: Reward::Dense,
        terminate_on_success: false,
        ..MazeTask::simpl(goal)
    };
    PointMazeEnv::new(layout, task).unwrap()
}

fn tiny_config(epochs: usize) -> MetaConfig {
    MetaConfig {
        env: EnvKind::Maze,
        epochs,
        enc_buffer: 2_000,
        buffer: 2_000,
        reuse_rate: 96.0,
        checkpoint_every: 3,
        threads: 1,
        simpl: SimplConfig {
            e_dim: 3,
            hidden: vec![64, 64],
            lr: 1e-3,
            encoder_lr: 1e-3,
            coef_lr: 3e-3,
            batch: 64,
            n_prior_batch: 1,
            n_post_batch: 3,
            prior_context: 4,
            post_context: 64,
            policy_prior_reg: CoefSpec {
                init: 0.05,
                target: 0.5,
            },
            policy_post_reg: CoefSpec {
                init: 0.05,
                target: 1.0,
            },
            ..SimplConfig::maze()
        },
        ..MetaConfig::default()
    }
}

fn train(
    dir: &Path,
    skills: &Rc<FrozenSkills>,
    epochs: usize,
    stop: Option<usize>,
) -> Vec<MetaRow> {
    let mut envs: Vec<PointMazeEnv> = GOALS.iter().map(|&g| goal_env(g)).collect();
    meta_train(
        dir,
        &mut envs,
        skills.clone(),
        &tiny_config(epochs),
        3,
        stop,
    )
    .unwrap()
    .rows
}

/// Rows without their wall-clock column, for exact comparisons.
fn timeless(rows: &[MetaRow]) -> Vec<MetaRow> {
    rows.iter()
        .map(|r| MetaRow {
            seconds: 0.0,
            rollout_seconds: 0.0,
            update_seconds: 0.0,
            ..r.clone()
        })
        .collect()
}

fn mean(v: &[f64]) -> f64 {
    v.iter().sum::<f64>() / v.len() as f64
}

/// High-level transitions of one episode on `goal` under e ~ p(e) (phase 3's conditioning).
fn prior_episode(
    agent: &simpl::meta::SimplAgent,
    skills: &FrozenSkills,
    goal: [f64; 2],
    seed: u64,
) -> Vec<Transition> {
    let mut env = goal_env(goal);
    let mut noise = simpl::rng::stream(seed, "meta-test", 0);
    let e = standard_normal(&[1, agent.e_dim()], &mut noise, Device::Cpu);
    let mut select = |s: &Tensor, _: &[usize]| {
        let eps = standard_normal(&[s.size()[0], agent.z_dim()], &mut noise, Device::Cpu);
        agent.act(s, &e, &eps)
    };
    hierarchical_episodes(
        std::slice::from_mut(&mut env),
        skills,
        &[seed],
        &mut select,
        None,
    )
    .unwrap()
    .remove(0)
    .transitions
}

#[test]
fn meta_training_learns_resumes_and_tells_goals_apart() {
    let dir = tempfile::tempdir().unwrap();
    let skills = common::maze_skills(dir.path());
    let epochs = 30;
    let whole = train(&dir.path().join("whole"), &skills, epochs, None);
    assert_eq!(whole.len(), epochs);

    // Learning: the posterior episodes' (dense) return rises over the first epochs.
    let returns: Vec<f64> = whole.iter().map(|r| r.post_return).collect();
    let (early, late) = (mean(&returns[..5]), mean(&returns[epochs - 5..]));
    assert!(
        late > early * 1.1,
        "posterior return {early:.2} → {late:.2}: {returns:.2?}"
    );

    // The four coefficients only ever increase.
    for pair in whole.windows(2) {
        for k in 0..4 {
            assert!(
                pair[1].coefficients.to_array()[k] >= pair[0].coefficients.to_array()[k],
                "coefficient {k} fell at epoch {}: {:?} → {:?}",
                pair[1].epoch,
                pair[0].coefficients,
                pair[1].coefficients
            );
        }
    }
    // Dense rewards: no context is ever reward-free; the diagnostics are in metrics.csv.
    assert!(
        whole
            .iter()
            .all(|r| r.stats.post_empty == 0.0 && r.stats.prior_empty == 0.0)
    );
    assert!(
        whole
            .iter()
            .all(|r| r.stats.q_abs.is_finite() && r.stats.q_abs > 0.0)
    );
    // Every context holds a reward, so the informed episodes are all the posterior ones and
    // are compared with all the prior ones.
    assert!(whole.iter().all(|r| r.informed_share == 1.0
        && r.informed_success == r.post_success
        && r.informed_prior_success == r.prior_success));
    // Three posterior contexts per update, of different goals most of the time: the live
    // encoder answers them differently.
    assert!(
        whole
            .iter()
            .all(|r| r.stats.enc_spread.is_finite() && r.stats.enc_spread > 0.0)
    );
    // SiMPL's reuse formula: 96 × transitions / (4 tasks × 64 rows).
    for r in &whole {
        assert_eq!(r.gradient_steps, (96 * r.transitions / 256).max(1));
    }

    // A run killed after 7 epochs resumes to exactly the same epochs.
    let killed = dir.path().join("killed");
    assert_eq!(train(&killed, &skills, epochs, Some(7)).len(), 7);
    let resumed = train(&killed, &skills, epochs, None);
    assert_eq!(timeless(&resumed), timeless(&whole));
    let header = std::fs::read_to_string(killed.join("metrics.csv")).unwrap();
    let header = header.lines().next().unwrap();
    for column in [
        "prior_success",
        "post_success",
        "informed_success",
        "informed_prior_success",
        "q_abs",
        "policy_prior_kl",
        "policy_post_kl",
        "post_empty_context",
        "enc_spread",
        "enc_prior_reg",
        "policy_post_reg",
    ] {
        assert!(
            header.split(',').any(|c| c == column),
            "no column {column}: {header}"
        );
    }
    for f in [
        "metrics.csv",
        "diagnostics.png",
        "success.png",
        "returns.png",
        "coefficients.svg",
        "meta.safetensors",
    ] {
        assert!(killed.join(f).exists(), "{f} missing");
    }

    // The encoder: the posterior moves with the context, and two goals' posteriors differ
    // more than two contexts of the same goal.
    let agent = load_meta_artefact(
        &dir.path().join("whole/meta.safetensors"),
        skills.clone(),
        Device::Cpu,
    )
    .unwrap();
    let embed = |goal: [f64; 2], seed: u64| {
        let mut ts = prior_episode(&agent, &skills, goal, seed);
        ts.extend(prior_episode(&agent, &skills, goal, seed + 100));
        task_embedding(&agent, &ts.iter().collect::<Vec<_>>())
    };
    let dist = |a: &[f32], b: &[f32]| {
        a.iter()
            .zip(b)
            .map(|(x, y)| (x - y).powi(2))
            .sum::<f32>()
            .sqrt()
    };
    let (a1, a2, b) = (embed(GOALS[0], 1), embed(GOALS[0], 2), embed(GOALS[2], 1));
    assert!(dist(&a1, &b) > 0.0, "the posterior ignores the context");
    assert!(
        dist(&a1, &b) > dist(&a1, &a2),
        "same goal {:.3} vs other goal {:.3}",
        dist(&a1, &a2),
        dist(&a1, &b)
    );
}

#[test]
fn target_learning_conditions_on_exactly_twenty_episodes() {
    let dir = tempfile::tempdir().unwrap();
    let skills = common::maze_skills(dir.path());
    train(&dir.path().join("meta"), &skills, 2, None);
    let skills_path = dir.path().join("skills/skills.safetensors");
    let meta_path = dir.path().join("meta/meta.safetensors");
    let meta = load_meta_artefact(&meta_path, skills.clone(), Device::Cpu).unwrap();
    let config = TargetConfig {
        method: Method::Simpl,
        env: EnvKind::Maze,
        task: 0,
        episodes: 24,
        horizon: 100,
        checkpoint_every: 3,
        prior_sac: PriorSacConfig {
            batch: 8,
            ..TargetConfig::paper(Method::Simpl, EnvKind::Maze).prior_sac
        },
        ..TargetConfig::paper(Method::Simpl, EnvKind::Maze)
    };
    assert_eq!(config.conditioning_episodes, 20);
    let artefacts = Artefacts {
        skills: Some(&skills_path),
        meta: Some(&meta_path),
        ..Artefacts::default()
    };
    let rows =
        run_target_with(&dir.path().join("t"), &config, artefacts, Device::Cpu, None).unwrap();
    assert_eq!(rows.len(), 24);
    assert_eq!(rows.iter().filter(|r| r.conditioning).count(), 20);
    assert!(
        rows[..20]
            .iter()
            .all(|r| r.conditioning && r.updates == 0 && r.buffer == 0)
    );
    // Fine-tuning's buffer holds its own episodes only: ⌈steps / K⌉ transitions each.
    let mut held = 0;
    for r in &rows[20..] {
        held += r.steps.div_ceil(skills.sizes.horizon);
        assert_eq!(r.buffer, held, "episode {}", r.episode);
        assert_eq!(r.updates > 0, r.buffer >= 8, "episode {}", r.episode);
    }
    assert!(rows[23].updates > 0, "fine-tuning never updated");
    // α starts from the meta-trained posterior coefficient and never falls.
    let alpha0 = meta.policy_post_reg.value();
    assert!(rows[19].alpha == alpha0 && rows[20].alpha >= alpha0 && rows[20].alpha < 1.05 * alpha0);
    assert!(rows[20..].windows(2).all(|w| w[1].alpha >= w[0].alpha));

    // Killed during conditioning, then during fine-tuning: the same episodes.
    let killed = dir.path().join("killed");
    for stop in [Some(10), Some(22), None] {
        let r = run_target_with(&killed, &config, artefacts, Device::Cpu, stop).unwrap();
        assert_eq!(r.len(), stop.unwrap_or(24));
    }
    let resumed = run_target_with(&killed, &config, artefacts, Device::Cpu, None).unwrap();
    assert_eq!(resumed, rows);
}

#[test]
fn two_target_tasks_of_one_seed_share_no_random_stream() {
    // Tasks 0 and 1 of seed 0 with a 30-step horizon: neither goal is reachable, every reward
    // is 0 and both start at (10, 10), so the runs differ only if their noise, reset draws and
    // initial weights do (the symptom: identical metric rows on different tasks).
    let dir = tempfile::tempdir().unwrap();
    let _ = common::maze_skills(dir.path());
    let skills_path = dir.path().join("skills/skills.safetensors");
    let run = |task: usize, seed: u64, name: &str| {
        let config = TargetConfig {
            method: Method::Spirl,
            env: EnvKind::Maze,
            task,
            seed,
            episodes: 4,
            horizon: 30,
            prior_sac: PriorSacConfig {
                batch: 4,
                hidden: vec![32, 32],
                ..PriorSacConfig::default()
            },
            ..TargetConfig::paper(Method::Spirl, EnvKind::Maze)
        };
        let out = dir.path().join(format!("{name}-t{task}-s{seed}"));
        let artefacts = Artefacts {
            skills: Some(&skills_path),
            ..Artefacts::default()
        };
        run_target_with(&out, &config, artefacts, Device::Cpu, None).unwrap()
    };
    let (a, b) = (run(0, 0, "a"), run(1, 0, "a"));
    assert!(a.iter().chain(&b).all(|r| r.ret == 0.0 && r.steps == 30));
    assert!(a[3].updates > 0 && b[3].updates > 0);
    assert_ne!(a[3].critic_loss, b[3].critic_loss);
    assert_ne!(a[3].kl, b[3].kl);
    // The same (seed, task) reproduces exactly; another seed of task 0 differs.
    let again = run(0, 0, "again");
    assert_eq!(a, again);
    assert_ne!(run(0, 1, "a")[3].critic_loss, a[3].critic_loss);
}

#[test]
fn maze_presets_start_the_coefficients_where_the_reference_does() {
    // docs/reference.md §B.2: the maze's four starts, their targets and the Adam lr 3e-4.
    let reference = SimplConfig::maze();
    for name in ["maze-quick", "maze-long", "maze-paper"] {
        let preset = simpl::experiment::preset::Preset::load(name).unwrap();
        let c = &preset.meta.simpl;
        assert_eq!(c.coef_lr, 3e-4, "{name}");
        for (got, want, what) in [
            (c.enc_prior_reg, reference.enc_prior_reg, "enc_prior_reg"),
            (c.enc_post_reg, reference.enc_post_reg, "enc_post_reg"),
            (
                c.policy_prior_reg,
                reference.policy_prior_reg,
                "policy_prior_reg",
            ),
            (
                c.policy_post_reg,
                reference.policy_post_reg,
                "policy_post_reg",
            ),
        ] {
            assert_eq!(got, want, "{name}: {what}");
        }
        assert_eq!(
            preset.meta.goals,
            simpl::env::maze::GoalSet::Train40,
            "{name}"
        );
    }
    // A fresh agent of the quick preset starts at exactly those values.
    let dir = tempfile::tempdir().unwrap();
    let skills = common::maze_skills(dir.path());
    let preset = simpl::experiment::preset::Preset::load("maze-quick").unwrap();
    let agent = simpl::meta::SimplAgent::new(skills, 40, preset.meta.simpl.clone(), Device::Cpu);
    let got = agent.coefficients();
    let want = [1e-5, 3e-6, 3e-3, 1e-3];
    for k in 0..4 {
        assert!(
            (got[k] / want[k] - 1.0).abs() < 1e-9,
            "coefficient {k}: {got:?}"
        );
    }
}

#[test]
fn the_encoder_width_is_configurable_and_must_split_into_heads() {
    let odd = SimplConfig {
        encoder_hidden: 30,
        ..SimplConfig::maze()
    };
    assert!(odd.validate().unwrap_err().field == "encoder_hidden");
    let dir = tempfile::tempdir().unwrap();
    let skills = common::maze_skills(dir.path());
    for width in [64, 128] {
        let config = SimplConfig {
            encoder_hidden: width,
            ..SimplConfig::maze()
        };
        config.validate().unwrap();
        let agent = simpl::meta::SimplAgent::new(skills.clone(), 2, config, Device::Cpu);
        let vars = agent.encoder_vs.variables();
        let points = vars
            .iter()
            .find(|(k, _)| k.ends_with("isab1.inducing") || k.ends_with("isab1/inducing"))
            .map(|(_, v)| v)
            .unwrap_or_else(|| panic!("no inducing points in {:?}", vars.keys()));
        assert_eq!(points.size(), vec![1, 32, width]);
        // A context still encodes to a posterior over e of the configured size.
        let set = Tensor::zeros([1, 16, 20], (tch::Kind::Float, Device::Cpu));
        assert_eq!(agent.posterior(&set).mean.size(), vec![1, 5]);
    }
}

#[test]
fn the_encoder_learns_at_its_own_rate() {
    // Two tasks' buffers of random transitions with rewards; one update with the encoder's
    // learning rate at 0 leaves the encoder as it was and still moves the critics.
    let step = |i: usize| Transition {
        s: vec![(i % 7) as f32, (i % 5) as f32, 0.1, -0.1],
        a: vec![0.01 * (i % 11) as f32; 10],
        r: if i.is_multiple_of(9) { 1.0 } else { 0.0 },
        done: false,
        s2: vec![(i % 7) as f32 + 0.5, (i % 5) as f32, 0.1, -0.1],
    };
    let buffers: Vec<simpl::meta::TaskBuffers> = (0..2)
        .map(|t| {
            let mut b = simpl::meta::TaskBuffers::new(200, 200, 4, 10);
            b.enc.push_episode((0..100).map(|i| step(i + t)).collect());
            b.rl.push_episode((0..100).map(|i| step(i + 2 * t)).collect());
            b
        })
        .collect();
    let dir = tempfile::tempdir().unwrap();
    let skills = common::maze_skills(dir.path());
    let snapshot = |vs: &tch::nn::VarStore| -> Vec<Tensor> {
        let mut v: Vec<(String, Tensor)> = vs.variables().into_iter().collect();
        v.sort_by(|a, b| a.0.cmp(&b.0));
        v.into_iter().map(|(_, t)| t.copy()).collect()
    };
    for (encoder_lr, encoder_moves) in [(0.0, false), (1e-3, true)] {
        let config = SimplConfig {
            hidden: vec![32, 32],
            encoder_hidden: 32,
            encoder_lr,
            batch: 16,
            n_prior_batch: 1,
            n_post_batch: 2,
            post_context: 32,
            ..SimplConfig::maze()
        };
        let mut agent = simpl::nn::seeding::seeded(0, || {
            simpl::meta::SimplAgent::new(skills.clone(), 2, config, Device::Cpu)
        });
        let (enc0, critic0) = (snapshot(&agent.encoder_vs), snapshot(&agent.critic.vs));
        agent.update(&buffers, &mut simpl::rng::stream(0, "test", 0));
        let moved = |before: &[Tensor], vs: &tch::nn::VarStore| {
            before.iter().zip(snapshot(vs)).any(|(a, b)| !a.equal(&b))
        };
        assert_eq!(
            moved(&enc0, &agent.encoder_vs),
            encoder_moves,
            "lr {encoder_lr}"
        );
        assert!(
            moved(&critic0, &agent.critic.vs),
            "lr {encoder_lr}: critics"
        );
    }
}

#[test]
fn kitchen_presets_start_the_coefficients_where_the_reference_does_and_a_run_keeps_them() {
    // docs/reference.md §B.2: the kitchen's four starts and targets (reproduce/kitchen's
    // simpl_meta_train.py) and the Adam lr 3e-4 of `Simpl.__init__`.
    let reference = SimplConfig::kitchen();
    for name in ["kitchen-quick", "kitchen-long", "kitchen-paper"] {
        let preset = simpl::experiment::preset::Preset::load(name).unwrap();
        let c = &preset.meta.simpl;
        assert_eq!(c.coef_lr, 3e-4, "{name}");
        assert_eq!(
            [
                c.enc_prior_reg,
                c.enc_post_reg,
                c.policy_prior_reg,
                c.policy_post_reg
            ],
            [
                reference.enc_prior_reg,
                reference.enc_post_reg,
                reference.policy_prior_reg,
                reference.policy_post_reg
            ],
            "{name}"
        );
        assert_eq!(preset.meta.env, EnvKind::Kitchen, "{name}");
    }
    // A kitchen meta-training of the quick preset's coefficients, on two tasks of a task file
    // and small networks: the first epoch's coefficients are the preset's starts (moved by at
    // most its few updates, and never down).
    let dir = tempfile::tempdir().unwrap();
    let skills = common::kitchen_skills(dir.path());
    drop(skills);
    let tasks = dir.path().join("tasks.csv");
    std::fs::write(&tasks, "5,6,0,2\n6,1,3,4\n").unwrap();
    let quick = simpl::experiment::preset::Preset::load("kitchen-quick").unwrap();
    let config = MetaConfig {
        tasks: simpl::env::kitchen::KitchenTaskSet::File(tasks),
        horizon: 30,
        epochs: 2,
        enc_buffer: 200,
        buffer: 200,
        reuse_rate: 64.0,
        threads: 1,
        simpl: SimplConfig {
            hidden: vec![32, 32],
            encoder_hidden: 32,
            batch: 16,
            n_prior_batch: 1,
            n_post_batch: 1,
            prior_context: 2,
            post_context: 8,
            ..quick.meta.simpl.clone()
        },
        ..quick.meta.clone()
    };
    let report = simpl::meta::run_meta(
        &dir.path().join("meta"),
        &config,
        &dir.path().join("skills/skills.safetensors"),
        0,
        Device::Cpu,
        None,
    )
    .unwrap();
    assert_eq!(report.rows.len(), 2);
    let c = &quick.meta.simpl;
    let starts = [
        c.enc_prior_reg.init,
        c.enc_post_reg.init,
        c.policy_prior_reg.init,
        c.policy_post_reg.init,
    ];
    // A coefficient is softplus(θ), whose slope is below its value, and an Adam step moves θ
    // by about the learning rate: after n steps it is at most start · exp(n · lr) (× 1.5 for
    // Adam's early overshoot).
    let mut steps = 0;
    for row in &report.rows {
        assert!(row.gradient_steps > 0);
        steps += row.gradient_steps;
        let bound = (1.5 * steps as f64 * c.coef_lr).exp();
        let got = row.coefficients.to_array();
        for k in 0..4 {
            assert!(
                got[k] >= starts[k] * (1.0 - 1e-6) && got[k] <= starts[k] * bound,
                "epoch {} coefficient {k}: {got:?} against the starts {starts:?} (bound × {bound})",
                row.epoch
            );
        }
    }
}
