//! The controller's training loop: episodes of the reach task, SAC updates after each, rows and
//! checkpoints through the run skeleton.

use std::path::Path;

use indicatif::{ProgressBar, ProgressStyle};
use rand::Rng as _;
use serde::{Deserialize, Serialize};
use tch::Device;

use super::{
    AntController, AntControllerConfig, CONTROLLER_FILE, ControllerError, ControllerEvaluation,
    EVALUATION_FILE, evaluate_controller,
};
use crate::env::maze::{ANT_ACTION_DIM, AntReachEnv, CONTROLLER_INPUT_DIM, ant_open_model};
use crate::env::{Env, EnvError};
use crate::experiment::timing::StageClock;
use crate::nn::checkpoint::{StateError, nan_as_null};
use crate::nn::one_torch_thread;
use crate::nn::seeding::seeded;
use crate::plot::{Series, line_chart};
use crate::resumable::Resumable;
use crate::rl::{Checkpointed, ReplayBuffer, Sac, TanhGaussianPolicy, Transition, UpdateStats};
use crate::rng;

/// One training episode.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct ControllerRow {
    /// Episode index.
    pub episode: usize,
    /// Env steps collected so far, this episode's included.
    pub env_steps: usize,
    /// Actions were uniform random (warm-up).
    pub random: bool,
    /// Env steps of the episode.
    pub steps: usize,
    /// Its return: the per-step speeds toward the targets (m/s), less the control cost.
    pub ret: f64,
    /// Mean reward per step: about the mean speed toward the targets, m/s.
    pub speed: f64,
    /// Targets reached.
    pub reached: usize,
    /// Ended in a fall.
    pub fell: bool,
    /// Gradient steps after the episode.
    pub updates: usize,
    /// SAC's α after them.
    pub alpha: f64,
    /// Mean min Q at the policy's actions (last update).
    pub q: f64,
    /// Critic loss (last update).
    pub critic_loss: f64,
    /// Mean log π (last update).
    pub log_pi: f64,
    /// Evaluation success on `eval_targets` targets after this episode (NaN: not evaluated).
    #[serde(default = "nan_as_null::nan", with = "nan_as_null")]
    pub eval_success: f64,
    /// Evaluation speed toward the target, m/s (NaN: not evaluated).
    #[serde(default = "nan_as_null::nan", with = "nan_as_null")]
    pub eval_speed: f64,
}

/// Trains (or resumes, or extends) the controller in `dir`, then writes the artefact, its
/// evaluation on `final_eval_targets` targets and the training curves; returns the evaluation.
pub fn train_ant_controller(
    dir: &Path,
    config: &AntControllerConfig,
    seed: u64,
    device: Device,
) -> Result<ControllerEvaluation, ControllerError> {
    config.validate()?;
    one_torch_thread();
    let run = Resumable::open(dir, config, seed)?;
    let clock = StageClock::start(dir)?;
    let mut sac = seeded(rng::task_seed(seed, 0), || {
        let mut sac = Sac::new(
            CONTROLLER_INPUT_DIM,
            ANT_ACTION_DIM,
            config.sac.clone(),
            device,
        );
        sac.policy.rlkit_init();
        sac.critic.rlkit_init();
        sac
    });
    let mut replay =
        ReplayBuffer::new(config.replay_capacity, CONTROLLER_INPUT_DIM, ANT_ACTION_DIM);
    let mut rows: Vec<ControllerRow> = Vec::new();
    if let Some(restored) = run.restore::<AntControllerConfig, ControllerRow>()? {
        let bad = |source: StateError| run.corrupt(source);
        rows = restored
            .rows
            .ok_or_else(|| bad(StateError::Missing("rows".into())))?;
        sac.load_state(&restored.tensors, &restored.meta)
            .map_err(bad)?;
        replay
            .load_tensors(&restored.tensors, "replay")
            .map_err(bad)?;
        tracing::info!("ant controller: resumed after episode {}", rows.len());
    }
    let mut env = AntReachEnv::new(
        ant_open_model().map_err(EnvError::from)?,
        config.task.clone(),
    )?;
    let bar = ProgressBar::new(config.episodes as u64).with_style(
        ProgressStyle::with_template(
            "ant controller {bar:30} {pos}/{len} episodes eta {eta} {msg}",
        )
        .expect("static template"),
    );
    bar.set_position(rows.len() as u64);
    let save = |sac: &mut Sac, replay: &ReplayBuffer, rows: &[ControllerRow]| {
        let (mut t, meta) = sac.state();
        t.extend(replay.to_tensors("replay"));
        run.save(&t, meta, rows)?;
        run.write_metrics(rows)
    };
    for episode in rows.len()..config.episodes {
        let random = episode < config.random_episodes;
        let (transitions, fell, reached) = collect(&mut env, &sac, random, seed, episode)?;
        let steps = transitions.len();
        let ret: f64 = transitions.iter().map(|t| f64::from(t.r)).sum();
        replay.push_episode(transitions);
        let updates = (steps as f64 * config.updates_per_step).round() as usize;
        let mut urng = rng::stream(seed, "ant-controller-update", episode as u64);
        let mut last = UpdateStats::default();
        for _ in 0..updates {
            let b = replay.sample(config.sac.batch, &mut urng, device);
            last = sac.update(&b, &mut urng);
        }
        let mut row = ControllerRow {
            episode,
            env_steps: rows.last().map_or(0, |r| r.env_steps) + steps,
            random,
            steps,
            ret,
            speed: ret / steps.max(1) as f64,
            reached,
            fell,
            updates,
            alpha: sac.alpha.value(),
            q: last.q,
            critic_loss: last.critic_loss,
            log_pi: last.kl,
            eval_success: f64::NAN,
            eval_speed: f64::NAN,
        };
        let done = episode + 1;
        if config.eval_every > 0 && done % config.eval_every == 0 {
            let eval = evaluate_controller(
                &controller(&sac, config),
                &config.task,
                config.eval_targets,
                rng::task_seed(seed, done as u64),
            )?;
            row.eval_success = eval.success_rate;
            row.eval_speed = eval.mean_speed;
            tracing::info!(
                "ant controller: episode {done}, {} env steps, return {:.1}, α {:.3}, |Q| {:.1}, \
                 evaluation success {:.2} at {:.2} m/s",
                row.env_steps,
                row.ret,
                row.alpha,
                row.q.abs(),
                eval.success_rate,
                eval.mean_speed
            );
        }
        bar.set_message(format!("return {:.1}, {} reached", row.ret, row.reached));
        rows.push(row);
        bar.inc(1);
        if done % config.checkpoint_every == 0 || done == config.episodes {
            save(&mut sac, &replay, &rows)?;
        }
    }
    bar.finish_and_clear();
    let trained = controller(&sac, config);
    trained.save(&dir.join(CONTROLLER_FILE))?;
    let evaluation = evaluate_controller(
        &trained,
        &config.task,
        config.final_eval_targets,
        rng::task_seed(seed, u64::MAX),
    )?;
    evaluation.write(&dir.join(EVALUATION_FILE))?;
    draw_curves(dir, &rows)?;
    clock.finish()?;
    Ok(evaluation)
}

/// The trained policy as a controller (sharing no state with the learner).
fn controller(sac: &Sac, config: &AntControllerConfig) -> AntController {
    let mut policy = TanhGaussianPolicy::new(
        CONTROLLER_INPUT_DIM,
        ANT_ACTION_DIM,
        &config.sac.hidden,
        Device::Cpu,
    );
    policy.vs.copy(&sac.policy.vs).expect("same architecture");
    AntController {
        policy,
        task: config.task.clone(),
        hidden: config.sac.hidden.clone(),
    }
}

/// One episode of the reach task: uniform random actions, or the policy's samples; returns its
/// transitions (terminal only at a fall), whether it fell and the targets it reached.
fn collect(
    env: &mut AntReachEnv,
    sac: &Sac,
    random: bool,
    seed: u64,
    episode: usize,
) -> Result<(Vec<Transition>, bool, usize), ControllerError> {
    let index = episode as u64;
    let mut noise = rng::stream(seed, "ant-controller-rollout", index);
    let reset_seed = rand::RngCore::next_u64(&mut rng::stream(seed, "ant-controller-reset", index));
    let (mut obs, _) = env.reset(Some(reset_seed))?;
    let mut transitions = Vec::new();
    let to_f32 = |v: &[f64]| v.iter().map(|&x| x as f32).collect::<Vec<f32>>();
    loop {
        let action: Vec<f64> = if random {
            (0..ANT_ACTION_DIM)
                .map(|_| noise.random_range(-1.0..=1.0))
                .collect()
        } else {
            sac.policy.act_one(&obs, &mut noise)
        };
        let s = env.step(&action)?;
        transitions.push(Transition {
            s: to_f32(&obs),
            a: to_f32(&action),
            r: s.reward as f32,
            done: s.terminated,
            s2: to_f32(&s.obs),
        });
        if s.done() {
            return Ok((transitions, !env.healthy(), env.reached()));
        }
        obs = s.obs;
    }
}

/// `returns.svg`/`.png` (speed per episode) and `evaluation.svg`/`.png` (success and speed at
/// each evaluation).
fn draw_curves(dir: &Path, rows: &[ControllerRow]) -> Result<(), ControllerError> {
    let speed = Series {
        name: "speed toward targets (m/s)".into(),
        points: rows.iter().map(|r| (r.env_steps as f64, r.speed)).collect(),
    };
    line_chart(
        &dir.join("returns"),
        "ant controller: training episodes",
        "env steps",
        "m/s",
        &[speed],
    )?;
    let evals: Vec<&ControllerRow> = rows.iter().filter(|r| !r.eval_success.is_nan()).collect();
    if !evals.is_empty() {
        let series = [
            Series {
                name: "success".into(),
                points: evals
                    .iter()
                    .map(|r| (r.env_steps as f64, r.eval_success))
                    .collect(),
            },
            Series {
                name: "speed (m/s)".into(),
                points: evals
                    .iter()
                    .map(|r| (r.env_steps as f64, r.eval_speed))
                    .collect(),
            },
        ];
        line_chart(
            &dir.join("evaluation"),
            "ant controller: evaluation on random targets",
            "env steps",
            "",
            &series,
        )?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::env::maze::AntReachTask;
    use crate::rl::SacConfig;

    fn tiny(episodes: usize) -> AntControllerConfig {
        AntControllerConfig {
            task: AntReachTask {
                horizon: 20,
                ..AntReachTask::default()
            },
            sac: SacConfig {
                hidden: vec![16, 16],
                batch: 8,
                ..SacConfig::default()
            },
            episodes,
            random_episodes: 1,
            updates_per_step: 0.5,
            replay_capacity: 1000,
            checkpoint_every: 2,
            eval_every: 2,
            eval_targets: 2,
            final_eval_targets: 3,
        }
    }

    #[test]
    fn a_resumed_run_continues_exactly_and_writes_its_artefacts() {
        let whole = tempfile::tempdir().unwrap();
        let eval = train_ant_controller(whole.path(), &tiny(4), 5, Device::Cpu).unwrap();
        assert_eq!(eval.targets, 3);
        assert_eq!(eval.episodes.len(), 3);
        assert!(whole.path().join(CONTROLLER_FILE).exists());
        assert!(whole.path().join(EVALUATION_FILE).exists());
        assert!(whole.path().join("returns.svg").exists());

        let split = tempfile::tempdir().unwrap();
        train_ant_controller(split.path(), &tiny(2), 5, Device::Cpu).unwrap();
        let resumed = train_ant_controller(split.path(), &tiny(4), 5, Device::Cpu).unwrap();
        let rows = |d: &Path| std::fs::read_to_string(d.join("metrics.csv")).unwrap();
        assert_eq!(rows(whole.path()), rows(split.path()));
        assert_eq!(resumed, eval);
        let csv = rows(whole.path());
        assert_eq!(csv.lines().count(), 5, "{csv}");
        // The warm-up episode acts at random, later ones through the policy, and each is
        // followed by half a gradient step per transition.
        let field = |line: usize, name: &str| -> String {
            let header: Vec<&str> = csv.lines().next().unwrap().split(',').collect();
            let column = header.iter().position(|h| *h == name).unwrap();
            csv.lines()
                .nth(line)
                .unwrap()
                .split(',')
                .nth(column)
                .unwrap()
                .to_string()
        };
        assert_eq!(field(1, "random"), "1");
        assert_eq!(field(2, "random"), "0");
        assert_eq!(
            field(1, "updates"),
            (field(1, "steps").parse::<f64>().unwrap() * 0.5)
                .round()
                .to_string()
        );
        // Evaluations land on every second episode only.
        assert!(field(1, "eval_success").is_empty() && !field(2, "eval_success").is_empty());
    }

    #[test]
    fn another_seed_is_refused_on_resumption() {
        let dir = tempfile::tempdir().unwrap();
        train_ant_controller(dir.path(), &tiny(2), 5, Device::Cpu).unwrap();
        let err = train_ant_controller(dir.path(), &tiny(2), 6, Device::Cpu)
            .err()
            .unwrap()
            .to_string();
        assert!(err.contains("seed"), "{err}");
    }
}
