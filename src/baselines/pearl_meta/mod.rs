//! PEARL's meta-training (`simpl pearl-meta-train`, stage `pearl-meta`) on the same training
//! tasks as SiMPL, over flat low-level actions and without the offline data, on oyster's
//! schedule (`../shared/reference/algorithms.md` §C.3):
//!
//! - warm-up: `initial_episodes` episodes per task with z ~ N(0, I), into the task's encoder
//!   buffer and its RL buffer;
//! - each epoch, for `tasks_per_epoch` tasks drawn without replacement: clear the task's
//!   encoder buffer, run `prior_episodes` with z ~ N(0, I) (into both buffers), then
//!   `posterior_episodes` with z ~ q(z | c), c a context from the refilled encoder buffer (RL
//!   buffer only: the encoder only ever sees prior-z data, PEARL's data split);
//! - then `gradient_steps` updates ([`PearlAgent::update`]), each on `meta_batch` tasks drawn
//!   with replacement, a context of `context` transitions and `batch` RL rows per task.
//!
//! Where this departs from oyster: budgets are whole episodes, not steps (a maze episode is
//! 2000 steps); the epoch's tasks are drawn without replacement, since they run in lockstep, one
//! environment each; and every posterior-phase episode acts on the posterior (oyster's first
//! trajectory of that phase still has the prior z its `clear_z` left, an artefact of its step
//! budget). Episodes of the epoch's tasks run in lockstep (one batched policy call per step, the
//! environments stepped in parallel). Every stream is keyed on (seed, purpose, epoch), so a
//! run resumes exactly and does not depend on the thread count.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Instant;

use indicatif::{ProgressBar, ProgressStyle};
use rand::seq::index::sample as sample_indices;
use tch::{Device, Kind, Tensor};

use super::pearl::{PearlAgent, PearlStats};
use crate::config::InvalidField;
use crate::env::{Env, EnvError};
use crate::nn::checkpoint::{CheckpointError, StateError, load_tensors, save_tensors};
use crate::nn::one_torch_thread;
use crate::nn::seeding::{seeded, standard_normal};
use crate::plot::OutputError;
use crate::resumable::{Resumable, ResumeError};
use crate::rl::ReplayBuffer;
use crate::rng;
use crate::rollout::{HlEpisode, flat_episodes};

mod config;
mod metrics;

pub use config::{PearlMetaConfig, PearlMetaSettings, TrainingTasks};
use metrics::write_outputs;
pub use metrics::{PEARL_ARTEFACT, PearlMetaReport, PearlMetaRow};

/// Why PEARL's meta-training, or loading its artefact, failed.
#[derive(Debug, thiserror::Error)]
pub enum PearlMetaError {
    /// A training task or environment could not be built, or a step failed.
    #[error(transparent)]
    Env(#[from] EnvError),
    /// The artefact could not be written or read.
    #[error(transparent)]
    Checkpoint(#[from] CheckpointError),
    /// `metrics.csv` or the plots could not be written.
    #[error(transparent)]
    Outputs(#[from] OutputError),
    /// The settings failed validation.
    #[error("PEARL meta-training config: {0}")]
    Invalid(#[from] InvalidField),
    /// Fewer training tasks than `tasks_per_epoch`, or none.
    #[error("PEARL meta-training: {tasks} training tasks, `tasks_per_epoch` is {per_epoch}")]
    Tasks {
        /// Training tasks.
        tasks: usize,
        /// The setting.
        per_epoch: usize,
    },
    /// The rollout thread pool could not be built.
    #[error("cannot start the rollout threads: {0}")]
    Threads(#[from] rayon::ThreadPoolBuildError),
    /// An artefact's tensors or header do not fit the agent.
    #[error("{path}: {source}")]
    Corrupt {
        /// The artefact.
        path: PathBuf,
        /// What does not fit.
        #[source]
        source: StateError,
    },
    /// The run directory could not be opened, resumed or saved to.
    #[error(transparent)]
    Run(#[from] ResumeError),
}

/// Runs (or resumes) PEARL's meta-training of `config` in `dir`.
pub fn run_pearl_meta(
    dir: &Path,
    config: &PearlMetaConfig,
    seed: u64,
    device: Device,
    stop_after: Option<usize>,
) -> Result<PearlMetaReport, PearlMetaError> {
    config.settings.validate()?;
    let mut envs = config.training.envs()?;
    pearl_meta_train(dir, &mut envs, config, seed, device, stop_after)
}

/// One encoder buffer and one RL buffer per task.
struct TaskData {
    enc: ReplayBuffer,
    rl: ReplayBuffer,
}

fn episode_seeds(seed: u64, purpose: &str, round: u64, n: usize) -> Vec<u64> {
    let mut r = rng::stream(seed, purpose, round);
    (0..n).map(|_| rand::RngCore::next_u64(&mut r)).collect()
}

/// Contexts [T, N, D] from the encoder buffers of `tasks`.
fn contexts(
    agent: &PearlAgent,
    data: &[TaskData],
    tasks: &[usize],
    n: usize,
    r: &mut rng::Rng,
    device: Device,
) -> Tensor {
    let sets: Vec<Tensor> = tasks
        .iter()
        .map(|&t| agent.context(&data[t].enc.sample(n, r, device)))
        .collect();
    Tensor::stack(&sets, 0)
}

/// Whether each context [T, N, D] holds a non-zero reward (its column follows s and a).
fn holds_reward(contexts: &Tensor, state_dim: usize, action_dim: usize) -> Vec<bool> {
    let r = contexts.narrow(-1, (state_dim + action_dim) as i64, 1);
    let held = r
        .abs()
        .sum_dim_intlist(&[1i64, 2][..], false, Kind::Float)
        .gt(0.0);
    Vec::<bool>::try_from(held.to_device(Device::Cpu)).expect("bool per context")
}

/// One episode in each of the `tasks`' environments, in lockstep, task `tasks[i]` acting
/// with z = `zs[i]`.
fn rollout<E: Env>(
    envs: &mut [E],
    tasks: &[usize],
    agent: &PearlAgent,
    zs: &Tensor,
    seeds: &[u64],
    noise: &mut rng::Rng,
    pool: &rayon::ThreadPool,
) -> Result<Vec<HlEpisode>, EnvError> {
    let position: BTreeMap<usize, usize> = tasks.iter().enumerate().map(|(i, &t)| (t, i)).collect();
    let mut chosen: Vec<&mut E> = envs
        .iter_mut()
        .enumerate()
        .filter(|(t, _)| position.contains_key(t))
        .map(|(_, e)| e)
        .collect();
    // `chosen` is in task order; the seeds and z rows follow `tasks`' order.
    let in_task_order: Vec<usize> = position.keys().copied().collect();
    let order: Vec<i64> = in_task_order.iter().map(|t| position[t] as i64).collect();
    let zs = zs.index_select(0, &Tensor::from_slice(&order));
    let seeds: Vec<u64> = order.iter().map(|&i| seeds[i as usize]).collect();
    let a_dim = agent.policy.action_dim;
    let device = agent.policy.vs.device();
    let mut act = |s: &Tensor, idx: &[usize]| {
        let rows = Tensor::from_slice(&idx.iter().map(|&i| i as i64).collect::<Vec<_>>());
        let x = Tensor::cat(&[s, &zs.index_select(0, &rows)], -1).to_device(device);
        let eps = standard_normal(&[idx.len() as i64, a_dim], noise, device);
        agent.policy.act(&x, &eps)
    };
    let eps = flat_episodes(&mut chosen, &seeds, &mut act, pool)?;
    // Back to `tasks`' order.
    let mut out: Vec<Option<HlEpisode>> = vec![None; tasks.len()];
    for (ep, &i) in eps.into_iter().zip(&order) {
        out[i as usize] = Some(ep);
    }
    Ok(out
        .into_iter()
        .map(|e| e.expect("every task ran"))
        .collect())
}

fn mean(v: impl Iterator<Item = f64>) -> f64 {
    let (s, n) = v.fold((0.0, 0usize), |(s, n), x| (s + x, n + 1));
    if n == 0 { f64::NAN } else { s / n as f64 }
}

/// Meta-trains PEARL on `envs` (one per training task) in `dir`, resuming from its
/// checkpoint; `stop_after` ends the call after that many epochs in total.
pub fn pearl_meta_train<E: Env>(
    dir: &Path,
    envs: &mut [E],
    config: &PearlMetaConfig,
    seed: u64,
    device: Device,
    stop_after: Option<usize>,
) -> Result<PearlMetaReport, PearlMetaError> {
    let c = &config.settings;
    c.validate()?;
    let tasks = envs.len();
    if tasks == 0 || tasks < c.tasks_per_epoch {
        return Err(PearlMetaError::Tasks {
            tasks,
            per_epoch: c.tasks_per_epoch,
        });
    }
    let started = Instant::now();
    one_torch_thread();
    let (s_dim, a_dim) = (
        envs[0].observation_space().dim(),
        envs[0].action_space().dim(),
    );
    let run_dir = Resumable::open(dir, config, seed)?;
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(c.threads)
        .build()?;
    let mut agent = seeded(seed, || {
        PearlAgent::new(s_dim, a_dim, c.agent.clone(), device)
    });
    let latent = c.agent.latent as i64;
    let mut data: Vec<TaskData> = (0..tasks)
        .map(|_| TaskData {
            enc: ReplayBuffer::new(c.enc_buffer, s_dim, a_dim),
            rl: ReplayBuffer::new(c.buffer, s_dim, a_dim),
        })
        .collect();
    let mut rows: Vec<PearlMetaRow> = Vec::new();
    let mut resumed_from = None;
    if let Some(restored) = run_dir.restore::<PearlMetaConfig, PearlMetaRow>()? {
        if restored.is_sealed() {
            let rows =
                run_dir.sealed_rows(restored, stop_after.map_or(c.epochs, |s| s.min(c.epochs)))?;
            write_outputs(dir, &rows)?;
            let artefact = dir.join(PEARL_ARTEFACT);
            if rows.len() >= c.epochs {
                run_dir.sealed_artefact(&artefact)?;
            }
            return Ok(PearlMetaReport {
                resumed_from: Some(rows.len()),
                rows,
                artefact,
                seconds: started.elapsed().as_secs_f64(),
            });
        }
        let (t, meta) = (&restored.tensors, &restored.meta);
        let bad = |source: StateError| run_dir.corrupt(source);
        agent.load_state(t, meta).map_err(bad)?;
        for (i, d) in data.iter_mut().enumerate() {
            d.enc.load_tensors(t, &format!("enc{i}")).map_err(bad)?;
            d.rl.load_tensors(t, &format!("rl{i}")).map_err(bad)?;
        }
        rows = restored
            .rows
            .ok_or_else(|| bad(StateError::Missing("rows".into())))?;
        resumed_from = Some(rows.len());
    }
    let save = |agent: &mut PearlAgent,
                data: &[TaskData],
                rows: &[PearlMetaRow]|
     -> Result<(), PearlMetaError> {
        let (mut t, meta) = agent.state();
        for (i, d) in data.iter().enumerate() {
            t.extend(d.enc.to_tensors(&format!("enc{i}")));
            t.extend(d.rl.to_tensors(&format!("rl{i}")));
        }
        run_dir.save(&t, meta, rows)?;
        Ok(())
    };

    let all: Vec<usize> = (0..tasks).collect();
    if resumed_from.is_none() {
        for round in 0..c.initial_episodes as u64 {
            let zs = standard_normal(
                &[tasks as i64, latent],
                &mut rng::stream(seed, "pearl-warmup-z", round),
                Device::Cpu,
            );
            let eps = rollout(
                envs,
                &all,
                &agent,
                &zs,
                &episode_seeds(seed, "pearl-warmup-reset", round, tasks),
                &mut rng::stream(seed, "pearl-warmup-noise", round),
                &pool,
            )?;
            for (d, ep) in data.iter_mut().zip(eps) {
                d.enc.push_episode(ep.transitions.clone());
                d.rl.push_episode(ep.transitions);
            }
            tracing::info!(
                "PEARL warm-up: round {} of {}",
                round + 1,
                c.initial_episodes
            );
        }
        save(&mut agent, &data, &rows)?;
    }

    let end = stop_after.map_or(c.epochs, |s| s.min(c.epochs));
    let bar = ProgressBar::new(c.epochs as u64).with_style(
        ProgressStyle::with_template("pearl-meta {bar:30} {pos}/{len} epochs {msg} eta {eta}")
            .expect("static template"),
    );
    bar.set_position(rows.len() as u64);
    let elapsed_before = rows.last().map_or(0.0, |r| r.seconds);
    for epoch in rows.len()..end {
        let e = epoch as u64;
        let rollout_started = Instant::now();
        let mut pick = rng::stream(seed, "pearl-tasks", e);
        let mut chosen = sample_indices(&mut pick, tasks, c.tasks_per_epoch).into_vec();
        chosen.sort_unstable();
        for &t in &chosen {
            data[t].enc.clear();
        }
        let k = chosen.len();
        let (mut prior_eps, mut post_eps, mut informed) = (Vec::new(), Vec::new(), Vec::new());
        let mut spread = Vec::new();
        let mut transitions = 0;
        for round in 0..(c.prior_episodes + c.posterior_episodes) as u64 {
            let prior = round < c.prior_episodes as u64;
            let mut zr = rng::stream(seed, "pearl-z", e * 1024 + round);
            let zs = if prior {
                standard_normal(&[k as i64, latent], &mut zr, Device::Cpu)
            } else {
                let ctx = contexts(&agent, &data, &chosen, c.agent.context, &mut zr, device);
                informed.extend(holds_reward(&ctx, s_dim, a_dim));
                let q = tch::no_grad(|| agent.encoder.posterior(&ctx));
                spread.push(
                    q.mean
                        .std_dim(0, true, false)
                        .mean(Kind::Float)
                        .double_value(&[]),
                );
                q.sample_with(&standard_normal(&[k as i64, latent], &mut zr, device))
                    .to_device(Device::Cpu)
            };
            let eps = rollout(
                envs,
                &chosen,
                &agent,
                &zs,
                &episode_seeds(seed, "pearl-reset", e * 1024 + round, k),
                &mut rng::stream(seed, "pearl-noise", e * 1024 + round),
                &pool,
            )?;
            for (&t, ep) in chosen.iter().zip(eps) {
                transitions += ep.transitions.len();
                if prior {
                    data[t].enc.push_episode(ep.transitions.clone());
                }
                data[t].rl.push_episode(ep.transitions.clone());
                if prior {
                    prior_eps.push(ep);
                } else {
                    post_eps.push(ep);
                }
            }
        }
        let rollout_seconds = rollout_started.elapsed().as_secs_f64();
        let update_started = Instant::now();
        let mut urng = rng::stream(seed, "pearl-update", e);
        let stats: Vec<PearlStats> = (0..c.gradient_steps)
            .map(|_| {
                let batch_tasks: Vec<usize> = (0..c.agent.meta_batch)
                    .map(|_| rand::Rng::random_range(&mut urng, 0..tasks))
                    .collect();
                let ctx = contexts(
                    &agent,
                    &data,
                    &batch_tasks,
                    c.agent.context,
                    &mut urng,
                    device,
                );
                let rl: Vec<_> = batch_tasks
                    .iter()
                    .map(|&t| data[t].rl.sample(c.agent.batch, &mut urng, device))
                    .collect();
                agent.update(&ctx, &rl, &mut urng)
            })
            .collect();
        let update_seconds = update_started.elapsed().as_secs_f64();
        let ret = |eps: &[HlEpisode]| mean(eps.iter().map(|e| e.ret));
        let success = |eps: &[HlEpisode]| mean(eps.iter().map(|e| f64::from(u8::from(e.success))));
        rows.push(PearlMetaRow {
            epoch,
            prior_return: ret(&prior_eps),
            post_return: ret(&post_eps),
            prior_success: success(&prior_eps),
            post_success: success(&post_eps),
            informed_share: mean(informed.iter().map(|&h| f64::from(u8::from(h)))),
            z_spread: mean(spread.into_iter()),
            transitions,
            gradient_steps: stats.len(),
            stats: PearlStats::mean(&stats),
            rollout_seconds,
            update_seconds,
            seconds: elapsed_before + started.elapsed().as_secs_f64(),
        });
        bar.set_message(format!(
            "post return {:.2}",
            rows.last().expect("pushed").post_return
        ));
        bar.inc(1);
        let done = epoch + 1;
        if done % c.checkpoint_every == 0 || done == end {
            save(&mut agent, &data, &rows)?;
            write_outputs(dir, &rows)?;
        }
    }
    bar.finish_and_clear();
    write_outputs(dir, &rows)?;
    let artefact = dir.join(PEARL_ARTEFACT);
    if rows.len() >= c.epochs {
        let (t, mut meta) = agent.state();
        meta.insert(
            "config".into(),
            serde_json::to_string(config).expect("config serialises"),
        );
        meta.insert("state_dim".into(), s_dim.to_string());
        meta.insert("action_dim".into(), a_dim.to_string());
        save_tensors(&artefact, &t, &meta)?;
    }
    Ok(PearlMetaReport {
        rows,
        artefact,
        resumed_from,
        seconds: started.elapsed().as_secs_f64(),
    })
}

/// Loads the agent a finished PEARL meta-training wrote, with the settings it was trained
/// with (its header), for target-task runs.
pub fn load_pearl_artefact(path: &Path, device: Device) -> Result<PearlAgent, PearlMetaError> {
    let (t, meta): (BTreeMap<String, Tensor>, BTreeMap<String, String>) = load_tensors(path)?;
    let corrupt = |source: StateError| PearlMetaError::Corrupt {
        path: path.to_path_buf(),
        source,
    };
    let config: PearlMetaConfig = StateError::json(&meta, "config").map_err(corrupt)?;
    let s_dim: usize = StateError::json(&meta, "state_dim").map_err(corrupt)?;
    let a_dim: usize = StateError::json(&meta, "action_dim").map_err(corrupt)?;
    let mut agent = PearlAgent::new(s_dim, a_dim, config.settings.agent, device);
    agent.load_state(&t, &meta).map_err(corrupt)?;
    Ok(agent)
}
