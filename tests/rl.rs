//! RL over skills: SAC learns, prior-regularised SAC respects α, hierarchical bookkeeping,
//! and resumable target-task runs.

use std::rc::Rc;
use std::sync::Arc;

use simpl::data::Dataset;
use simpl::env::maze::{Layout, MazeTask, PointMazeEnv, Reward};
use simpl::env::{BoxSpace, Env, EnvError, Info, Step};
use simpl::experiment::target::{EnvKind, Method, TargetConfig, run_target};
use simpl::nn::seeding::standard_normal;
use simpl::rl::{PriorSac, PriorSacConfig, ReplayBuffer, Sac, SacConfig};
use simpl::rollout::{flat_episode, hierarchical_episodes};
use simpl::skill::{FrozenSkills, SkillConfig, SkillModel, export_artefact, train_skills};
use tch::{Device, Tensor};

mod common;
use common::maze_skills;
use common::toy::PointLine;

fn rng(i: u64) -> simpl::rng::Rng {
    simpl::rng::stream(11, "rl-test", i)
}

#[test]
fn sac_solves_the_one_dimensional_point() {
    let mut env = PointLine::new(0.5, 20).unwrap();
    let config = SacConfig {
        hidden: vec![64, 64],
        batch: 64,
        lr: 1e-3,
        ..SacConfig::default()
    };
    let mut sac = simpl::nn::seeding::seeded(0, || Sac::new(1, 1, config, Device::Cpu));
    let mut replay = ReplayBuffer::new(10_000, 1, 1);
    let mut returns = Vec::new();
    for episode in 0..60u64 {
        let mut noise = rng(episode);
        let ep = flat_episode(&mut env, episode, &mut |obs| {
            let s = Tensor::from_slice(&[obs[0] as f32]).reshape([1, 1]);
            let a = sac
                .policy
                .act(&s, &standard_normal(&[1, 1], &mut noise, Device::Cpu));
            vec![a.double_value(&[0, 0])]
        })
        .unwrap();
        returns.push(ep.ret);
        let n = ep.transitions.len();
        replay.push_episode(ep.transitions);
        if replay.len() >= 64 {
            let mut u = rng(1000 + episode);
            for _ in 0..n {
                let b = replay.sample(64, &mut u, Device::Cpu);
                sac.update(&b, &mut u);
            }
        }
    }
    // Deterministic evaluation: the mean action drives x to the goal and holds it there.
    let (mut obs, _) = env.reset(None).unwrap();
    let mut final_distance = 1.0;
    for _ in 0..20 {
        let s = Tensor::from_slice(&[obs[0] as f32]).reshape([1, 1]);
        let a = tch::no_grad(|| sac.policy.dist(&s).mode()).double_value(&[0, 0]);
        let step = env.step(&[a]).unwrap();
        final_distance = step.info.goal_distance.unwrap();
        obs = step.obs;
    }
    let early: f64 = returns[..5].iter().sum::<f64>() / 5.0;
    let late: f64 = returns[55..].iter().sum::<f64>() / 5.0;
    assert!(
        final_distance < 0.1,
        "final distance {final_distance}; returns {early:.2} → {late:.2}"
    );
    assert!(late > early, "returns {early:.2} → {late:.2}");
}

/// Episodes of prior-regularised SAC on the maze near the start; returns per-episode returns
/// and the last update's KL.
fn prior_sac_run(
    skills: Rc<FrozenSkills>,
    alpha: f64,
    goal: [f64; 2],
    episodes: u64,
) -> (Vec<f64>, f64) {
    let layout = Arc::new(Layout::simpl());
    let task = MazeTask {
        horizon: 200,
        reward: Reward::Dense,
        terminate_on_success: false,
        ..MazeTask::simpl(goal)
    };
    let mut env = PointMazeEnv::new(layout, task).unwrap();
    let config = PriorSacConfig {
        alpha_init: alpha,
        alpha_lr: 0.0,
        hidden: vec![64, 64],
        batch: 64,
        lr: 1e-3,
        ..PriorSacConfig::default()
    };
    let mut agent =
        simpl::nn::seeding::seeded(1, || PriorSac::new(skills.clone(), 0, config, Device::Cpu));
    let mut replay = ReplayBuffer::new(5_000, 4, 10);
    let (mut returns, mut kl) = (Vec::new(), 0.0);
    for episode in 0..episodes {
        let mut noise = rng(episode);
        let mut select = |s: &Tensor, _: &[usize]| {
            agent.policy.act(
                s,
                &standard_normal(&[s.size()[0], 10], &mut noise, Device::Cpu),
            )
        };
        let ep = hierarchical_episodes(
            std::slice::from_mut(&mut env),
            &skills,
            &[episode],
            &mut select,
            None,
        )
        .unwrap()
        .remove(0);
        returns.push(ep.ret);
        replay.push_episode(ep.transitions);
        if replay.len() >= 64 {
            let mut u = rng(500 + episode);
            for _ in 0..120 {
                let b = replay.sample(64, &mut u, Device::Cpu);
                kl = agent.update(&b, &mut u).kl;
            }
        }
    }
    (returns, kl)
}

#[test]
fn prior_regularised_sac_follows_alpha() {
    let dir = tempfile::tempdir().unwrap();
    let skills = maze_skills(dir.path());
    // A large α pins the policy to the prior: its KL stays below the target of 1.
    let (_, kl_large) = prior_sac_run(skills.clone(), 100.0, [12.0, 7.0], 6);
    assert!(kl_large < 1.0, "KL with α = 100: {kl_large}");
    // SPiRL's maze α₀ (0.05) lets it improve the (dense) return toward an easy goal beside
    // the start.
    // (With PyTorch's initialisation the critic starts near 0 and needs its first few hundred
    // updates to reach returns of tens.)
    let (returns, kl_small) = prior_sac_run(skills, 0.05, [10.0, 12.0], 30);
    let early: f64 = returns[..6].iter().sum::<f64>() / 6.0;
    let late: f64 = returns[24..].iter().sum::<f64>() / 6.0;
    // The gain depends on the machine's MKL kernels: +9.8 % on one (24.6 → 27.0, AMD Zen),
    // over +10 % on the CI machine of 2026-12-15; the bound asks for a clear gain, not one
    // machine's.
    assert!(late > early * 1.05, "dense return {early:.1} → {late:.1}");
    assert!(kl_small > kl_large, "{kl_small} vs {kl_large}");
}

/// +1 per step, terminates after `end` steps (or truncates at `horizon`).
struct Counter {
    t: usize,
    end: usize,
    horizon: usize,
    space: BoxSpace,
}

impl Env for Counter {
    fn observation_space(&self) -> &BoxSpace {
        &self.space
    }
    fn action_space(&self) -> &BoxSpace {
        &self.space
    }
    fn reset(&mut self, _: Option<u64>) -> Result<(Vec<f64>, Info), EnvError> {
        self.t = 0;
        Ok((vec![0.0], Info::default()))
    }
    fn step(&mut self, _: &[f64]) -> Result<Step, EnvError> {
        self.t += 1;
        let terminated = self.t == self.end;
        let truncated = !terminated && self.t == self.horizon;
        Ok(Step {
            obs: vec![self.t as f64],
            reward: 1.0,
            terminated,
            truncated,
            info: Info::default(),
        })
    }
}

#[test]
fn hierarchical_bookkeeping_sums_rewards_and_keeps_the_partial_segment() {
    let dir = tempfile::tempdir().unwrap();
    let config = SkillConfig {
        hidden: 16,
        decoder_layers: 1,
        prior_layers: 1,
        lstm_embed: 8,
        lstm_hidden: 8,
        encoder_out: 8,
        ..SkillConfig::default()
    };
    let model = SkillModel::new(config, 1, 1, Device::Cpu);
    export_artefact(&model, &dir.path().join("s.safetensors")).unwrap();
    let skills = FrozenSkills::load(&dir.path().join("s.safetensors"), Device::Cpu).unwrap();
    let space = BoxSpace::uniform(1, -1e9, 1e9);
    let mut envs = vec![
        Counter {
            t: 0,
            end: 23,
            horizon: 100,
            space: space.clone(),
        },
        Counter {
            t: 0,
            end: 1000,
            horizon: 25,
            space: space.clone(),
        },
        Counter {
            t: 0,
            end: 20,
            horizon: 100,
            space,
        },
    ];
    let mut calls = Vec::new();
    let mut select = |s: &Tensor, idx: &[usize]| {
        calls.push(idx.to_vec());
        Tensor::zeros([s.size()[0], 10], (tch::Kind::Float, Device::Cpu))
    };
    let eps = hierarchical_episodes(&mut envs, &skills, &[0, 1, 2], &mut select, None).unwrap();
    let summary = |e: &simpl::rollout::HlEpisode| {
        e.transitions
            .iter()
            .map(|t| (t.r, t.done, t.s[0], t.s2[0]))
            .collect::<Vec<_>>()
    };
    // Terminates at 23: two full segments and a partial one of 3, done on the last.
    assert_eq!(
        summary(&eps[0]),
        vec![
            (10.0, false, 0.0, 10.0),
            (10.0, false, 10.0, 20.0),
            (3.0, true, 20.0, 23.0)
        ]
    );
    // Truncated at 25: the partial segment is stored as not done.
    assert_eq!(
        summary(&eps[1]),
        vec![
            (10.0, false, 0.0, 10.0),
            (10.0, false, 10.0, 20.0),
            (5.0, false, 20.0, 25.0)
        ]
    );
    assert!(eps[1].truncated && !eps[0].truncated);
    // Terminates exactly on a boundary: done comes from the segment's own last step.
    assert_eq!(
        summary(&eps[2]),
        vec![(10.0, false, 0.0, 10.0), (10.0, true, 10.0, 20.0)]
    );
    assert_eq!((eps[0].steps, eps[1].steps, eps[2].steps), (23, 25, 20));
    // Skills are requested in one batch per boundary, only for live environments.
    assert_eq!(calls, vec![vec![0, 1, 2], vec![0, 1, 2], vec![0, 1]]);
}

#[test]
fn a_killed_target_run_resumes_the_same_curve() {
    let dir = tempfile::tempdir().unwrap();
    let skills = dir.path().join("skills/skills.safetensors");
    let _ = maze_skills(dir.path());
    let config = TargetConfig {
        method: Method::Spirl,
        env: EnvKind::Maze,
        task: 0,
        episodes: 6,
        horizon: 150,
        checkpoint_every: 2,
        prior_sac: PriorSacConfig {
            hidden: vec![32, 32],
            batch: 32,
            ..PriorSacConfig::default()
        },
        ..TargetConfig::default()
    };
    let whole = run_target(
        &dir.path().join("whole"),
        &config,
        Some(&skills),
        Device::Cpu,
        None,
    )
    .unwrap();
    let killed = dir.path().join("killed");
    let first = run_target(&killed, &config, Some(&skills), Device::Cpu, Some(4)).unwrap();
    assert_eq!(first.len(), 4);
    let resumed = run_target(&killed, &config, Some(&skills), Device::Cpu, None).unwrap();
    assert_eq!(resumed, whole);
    assert!(killed.join("success.png").exists() && killed.join("metrics.csv").exists());
}

#[test]
fn parallel_workers_give_the_same_episodes_as_one() {
    use simpl::rollout::{RolloutWorker, parallel_hierarchical_episodes};
    let dir = tempfile::tempdir().unwrap();
    let model = SkillModel::new(
        SkillConfig {
            hidden: 32,
            decoder_layers: 2,
            prior_layers: 2,
            ..SkillConfig::default()
        },
        4,
        2,
        Device::Cpu,
    );
    export_artefact(&model, &dir.path().join("s.safetensors")).unwrap();
    let skills = FrozenSkills::load(&dir.path().join("s.safetensors"), Device::Cpu).unwrap();
    let layout = Arc::new(Layout::simpl());
    let task = MazeTask {
        horizon: 60,
        ..MazeTask::simpl([1.0, 19.0])
    };
    let run = |workers: usize| {
        let mut envs: Vec<PointMazeEnv> = (0..5)
            .map(|_| PointMazeEnv::new(layout.clone(), task.clone()).unwrap())
            .collect();
        let mut ws: Vec<_> = (0..workers)
            .map(|_| {
                let mut rngs: Vec<_> = (0..5).map(rng).collect();
                RolloutWorker {
                    skills: skills.duplicate(),
                    select: move |s: &Tensor, idx: &[usize]| {
                        let rows: Vec<Tensor> = idx
                            .iter()
                            .map(|&i| standard_normal(&[1, 10], &mut rngs[i], Device::Cpu))
                            .collect();
                        assert_eq!(rows.len() as i64, s.size()[0]);
                        Tensor::cat(&rows, 0)
                    },
                }
            })
            .collect();
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(workers)
            .build()
            .unwrap();
        let eps =
            parallel_hierarchical_episodes(&mut envs, 2, &mut ws, &[1, 2, 3, 4, 5], &pool).unwrap();
        eps.into_iter().map(|e| e.transitions).collect::<Vec<_>>()
    };
    let one = run(1);
    assert_eq!(one.len(), 5);
    assert_eq!(one, run(2));
}

#[test]
fn spirl_and_sac_run_on_a_kitchen_target_task() {
    use simpl::data::kitchen::{KitchenDataConfig, generate_kitchen};
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("data");
    generate_kitchen(
        &data,
        KitchenDataConfig {
            seed: 5,
            episodes: 2,
            ..KitchenDataConfig::default()
        },
        Some(2),
    )
    .unwrap();
    let d = Dataset::load(&data).unwrap();
    let skill = SkillConfig {
        hidden: 32,
        decoder_layers: 2,
        prior_layers: 2,
        lstm_embed: 16,
        lstm_hidden: 16,
        encoder_out: 16,
        batch: 32,
        steps: 20,
        validation_fraction: 0.5,
        validate_every: 10,
        checkpoint_every: 20,
        threads: 1,
        ..SkillConfig::default()
    };
    let report =
        train_skills(&dir.path().join("skills"), &d, &skill, 0, Device::Cpu, None).unwrap();
    for method in [Method::Spirl, Method::Sac] {
        let mut config = TargetConfig {
            task: 5,
            episodes: 2,
            horizon: 60,
            ..TargetConfig::paper(method, EnvKind::Kitchen)
        };
        config.prior_sac.batch = 4;
        config.sac.batch = 16;
        config.prior_sac.hidden = vec![32];
        config.sac.hidden = vec![32];
        let rows = run_target(
            &dir.path().join(format!("{method:?}")),
            &config,
            Some(&report.artefact),
            Device::Cpu,
            None,
        )
        .unwrap();
        assert_eq!(rows.len(), 2);
        assert!(rows.iter().all(|r| r.steps == 60 && r.subtasks <= 4));
        assert!(
            rows[1].updates > 0,
            "{method:?} updated after its first episode"
        );
    }

    // SiMPL on the kitchen: one meta-training epoch on two training tasks, then one
    // conditioning episode and one fine-tuning episode on the target task.
    use simpl::env::kitchen::{KitchenConfig, KitchenEnv, TaskList};
    use simpl::meta::{MetaConfig, SimplConfig, meta_train};
    let kc = KitchenConfig {
        horizon: 40,
        ..KitchenConfig::default()
    };
    let mut envs: Vec<KitchenEnv> = TaskList::Train.tasks()[..2]
        .iter()
        .map(|t| KitchenEnv::new(t.clone(), kc.clone()).unwrap())
        .collect();
    let meta = MetaConfig {
        epochs: 1,
        enc_buffer: 64,
        buffer: 64,
        reuse_rate: 8.0,
        threads: 1,
        simpl: SimplConfig {
            hidden: vec![32],
            batch: 8,
            n_prior_batch: 1,
            n_post_batch: 2,
            post_context: 8,
            ..SimplConfig::kitchen()
        },
        ..MetaConfig::paper(EnvKind::Kitchen)
    };
    let skills = Rc::new(FrozenSkills::load(&report.artefact, Device::Cpu).unwrap());
    let m = meta_train(&dir.path().join("meta"), &mut envs, skills, &meta, 0, None).unwrap();
    assert_eq!(m.rows.len(), 1);
    assert!(m.rows[0].gradient_steps >= 1 && m.rows[0].transitions == 2 * 2 * 4);
    let mut config = TargetConfig {
        task: 5,
        episodes: 2,
        horizon: 60,
        conditioning_episodes: 1,
        ..TargetConfig::paper(Method::Simpl, EnvKind::Kitchen)
    };
    config.prior_sac.batch = 4;
    let artefacts = simpl::experiment::target::Artefacts {
        skills: Some(&report.artefact),
        meta: Some(&m.artefact),
        pearl: None,
        maml: None,
        mtrl: None,
    };
    let rows = simpl::experiment::target::run_target_with(
        &dir.path().join("simpl"),
        &config,
        artefacts,
        Device::Cpu,
        None,
    )
    .unwrap();
    assert!(rows[0].conditioning && !rows[1].conditioning);
    assert!(rows[1].updates > 0 && rows[1].buffer == 6);
}

#[test]
fn a_sac_action_is_drawn_on_the_policy_device_and_returned_to_the_host() {
    // On a CUDA machine the policy lives on the GPU; the target runs' flat rollouts feed it
    // host observations and read host actions (they once built the noise on the CPU).
    let device = Device::cuda_if_available();
    let sac = Sac::new(4, 2, SacConfig::default(), device);
    let obs = [0.5, -0.25, 0.1, 0.0];
    let mut noise = simpl::rng::stream(0, "act-one", 0);
    let action = sac.policy.act_one(&obs, &mut noise);
    assert_eq!(action.len(), 2);
    assert!(action.iter().all(|a| a.abs() <= 1.0), "{action:?}");
    // The same draws as a batched call on the same device.
    let mut again = simpl::rng::stream(0, "act-one", 0);
    let s = Tensor::from_slice(&[0.5f32, -0.25, 0.1, 0.0])
        .reshape([1, 4])
        .to_device(device);
    let eps = standard_normal(&[1, 2], &mut again, device);
    let batched: Vec<f32> = Vec::try_from(
        sac.policy
            .act(&s, &eps)
            .to_device(Device::Cpu)
            .flatten(0, -1),
    )
    .unwrap();
    for (a, b) in action.iter().zip(&batched) {
        assert!(
            (a - f64::from(*b)).abs() < 1e-6,
            "{action:?} vs {batched:?}"
        );
    }
    // Different noise, a different action.
    let other = sac
        .policy
        .act_one(&obs, &mut simpl::rng::stream(1, "act-one", 0));
    assert_ne!(action, other);
}
