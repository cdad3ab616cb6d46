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
//! Episodes of the epoch's tasks run in lockstep (one batched policy call per step, the
//! environments stepped in parallel). Every stream is keyed on (seed, purpose, epoch), so a
//! run resumes exactly and does not depend on the thread count.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Instant;

use indicatif::{ProgressBar, ProgressStyle};
use rand::seq::index::sample as sample_indices;
use serde::{Deserialize, Serialize};
use tch::{Device, Kind, Tensor};

use super::pearl::{PearlAgent, PearlConfig, PearlStats, context_of};
use crate::config::InvalidField;
use crate::env::any::{AnyEnv, TaskSpec, build_envs};
use crate::env::kitchen::{KitchenSceneKind, KitchenTaskSet};
use crate::env::maze::GoalSet;
use crate::env::{Env, EnvError, EnvKind};
use crate::meta::MetaConfig;
use crate::nn::checkpoint::nan_as_null;
use crate::nn::checkpoint::{CheckpointError, StateError, load_tensors, save_tensors};
use crate::nn::one_torch_thread;
use crate::nn::seeding::{seeded, standard_normal};
use crate::plot::{OutputError, Series, line_chart};
use crate::resumable::{Resumable, ResumeError, RunConfig};
use crate::rl::ReplayBuffer;
use crate::rng;
use crate::rollout::{HlEpisode, flat_episodes};
use crate::table::write_csv;

/// The training tasks a meta-trained baseline shares with SiMPL: `[meta]`'s environment,
/// goal or task list, horizon and scene.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrainingTasks {
    /// Maze or kitchen.
    pub env: EnvKind,
    /// The maze's training goals.
    pub goals: GoalSet,
    /// The kitchen's training tasks.
    pub tasks: KitchenTaskSet,
    /// Low-level time limit per episode; 0 keeps the task's.
    pub horizon: usize,
    /// The kitchen model the episodes run in.
    pub kitchen_scene: KitchenSceneKind,
}

impl TrainingTasks {
    /// SiMPL's training tasks, as `[meta]` sets them.
    pub fn of_meta(meta: &MetaConfig) -> Self {
        TrainingTasks {
            env: meta.env,
            goals: meta.goals.clone(),
            tasks: meta.tasks.clone(),
            horizon: meta.horizon,
            kitchen_scene: meta.kitchen_scene,
        }
    }

    /// One environment per training task.
    pub fn envs(&self) -> Result<Vec<AnyEnv>, EnvError> {
        let specs = match self.env {
            EnvKind::Maze => TaskSpec::maze_goals(&self.goals)?,
            EnvKind::Kitchen => TaskSpec::kitchen_tasks(&self.tasks)?,
        };
        build_envs(&specs, self.horizon, self.kitchen_scene)
    }
}

/// PEARL meta-training's schedule and buffers (`[pearl]` in a preset) and the agent's
/// settings (`[pearl.agent]`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PearlMetaSettings {
    /// Meta-training epochs (oyster: 500 iterations).
    pub epochs: usize,
    /// Warm-up episodes per task under z ~ N(0, I) (oyster: 2000 steps per task).
    pub initial_episodes: usize,
    /// Tasks that collect data each epoch (oyster: 5).
    pub tasks_per_epoch: usize,
    /// Episodes per collecting task under z ~ N(0, I), into both buffers (oyster: 400 steps).
    pub prior_episodes: usize,
    /// Episodes per collecting task under z ~ q(z | c), into the RL buffer (oyster: 400 steps).
    pub posterior_episodes: usize,
    /// Gradient steps per epoch (oyster: 2000).
    pub gradient_steps: usize,
    /// Per-task capacity of the encoder buffer, in transitions.
    pub enc_buffer: usize,
    /// Per-task capacity of the RL buffer, in transitions (oyster: 10⁶).
    pub buffer: usize,
    /// Checkpoint (and write the metrics and plots) every this many epochs.
    pub checkpoint_every: usize,
    /// Threads stepping the environments; 0 uses every core.
    pub threads: usize,
    /// The agent: networks, batches, λ, α, ρ.
    pub agent: PearlConfig,
}

impl Default for PearlMetaSettings {
    fn default() -> Self {
        PearlMetaSettings {
            epochs: 500,
            initial_episodes: 1,
            tasks_per_epoch: 5,
            prior_episodes: 1,
            posterior_episodes: 1,
            gradient_steps: 2000,
            enc_buffer: 20_000,
            buffer: 100_000,
            checkpoint_every: 10,
            threads: 0,
            agent: PearlConfig {
                // The paper's baseline averages its gradients over 20 tasks.
                meta_batch: 20,
                ..PearlConfig::default()
            },
        }
    }
}

impl PearlMetaSettings {
    /// Rejects values meta-training cannot run with, naming the field.
    pub fn validate(&self) -> Result<(), InvalidField> {
        self.agent.validate().map_err(|e| e.within("agent"))?;
        for (field, n) in [
            ("epochs", self.epochs),
            ("initial_episodes", self.initial_episodes),
            ("tasks_per_epoch", self.tasks_per_epoch),
            ("prior_episodes", self.prior_episodes),
            ("gradient_steps", self.gradient_steps),
            ("enc_buffer", self.enc_buffer),
            ("buffer", self.buffer),
            ("checkpoint_every", self.checkpoint_every),
        ] {
            if n == 0 {
                return Err(InvalidField::new(field, "must be at least 1"));
            }
        }
        Ok(())
    }
}

/// A PEARL meta-training run's config: the training tasks and the settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PearlMetaConfig {
    /// SiMPL's training tasks.
    pub training: TrainingTasks,
    /// Schedule, buffers and agent.
    pub settings: PearlMetaSettings,
}

impl RunConfig for PearlMetaConfig {
    const KIND: &'static str = "pearl-meta-training/1";

    /// Everything but `epochs` and `threads`.
    fn fingerprint(&self) -> String {
        let mut c = self.clone();
        c.settings.epochs = 0;
        c.settings.threads = 0;
        serde_json::to_string(&c).expect("config serialises")
    }
}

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

/// One epoch's metrics (a row of `metrics.csv`).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct PearlMetaRow {
    /// The epoch's index, from 0.
    pub epoch: usize,
    /// Mean return of this epoch's z ~ N(0, I) episodes.
    pub prior_return: f64,
    /// Mean return of this epoch's z ~ q(z | c) episodes.
    pub post_return: f64,
    /// Success share of the prior episodes.
    pub prior_success: f64,
    /// Success share of the posterior episodes.
    pub post_success: f64,
    /// Share of the posterior contexts that held a non-zero reward.
    pub informed_share: f64,
    /// Spread of the posterior means across the epoch's tasks (mean over z's dimensions of
    /// the standard deviation over tasks): 0 when the encoder does not tell tasks apart.
    #[serde(default = "nan_as_null::nan", with = "nan_as_null")]
    pub z_spread: f64,
    /// Transitions collected this epoch.
    pub transitions: usize,
    /// Gradient steps this epoch.
    pub gradient_steps: usize,
    /// Mean statistics of this epoch's updates.
    pub stats: PearlStats,
    /// Wall-clock seconds of this epoch's rollouts.
    pub rollout_seconds: f64,
    /// Wall-clock seconds of this epoch's updates.
    pub update_seconds: f64,
    /// Wall-clock seconds of the run by the end of this epoch, over all its sessions.
    pub seconds: f64,
}

/// What a PEARL meta-training call produced.
#[derive(Debug, Clone)]
pub struct PearlMetaReport {
    /// One row per epoch done so far, including those before a resume.
    pub rows: Vec<PearlMetaRow>,
    /// `pearl.safetensors`, written once every epoch is done.
    pub artefact: PathBuf,
    /// Epochs done by the checkpoint this call resumed from, if it resumed.
    pub resumed_from: Option<usize>,
    /// Wall-clock seconds of this invocation.
    pub seconds: f64,
}

/// The artefact's name in a PEARL meta-training directory.
pub const PEARL_ARTEFACT: &str = "pearl.safetensors";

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

/// Contexts [T, N, D] from the encoder buffers of `tasks`, and whether each held a reward.
fn contexts(
    data: &[TaskData],
    tasks: &[usize],
    n: usize,
    r: &mut rng::Rng,
    device: Device,
) -> (Tensor, Vec<bool>) {
    let batches: Vec<_> = tasks
        .iter()
        .map(|&t| data[t].enc.sample(n, r, device))
        .collect();
    let informed = batches
        .iter()
        .map(|b| b.r.abs().sum(Kind::Float).double_value(&[]) > 0.0)
        .collect();
    let c = Tensor::stack(&batches.iter().map(context_of).collect::<Vec<_>>(), 0);
    (c, informed)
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
    let mut act = |s: &Tensor, idx: &[usize]| {
        let rows = Tensor::from_slice(&idx.iter().map(|&i| i as i64).collect::<Vec<_>>());
        let x = Tensor::cat(&[s, &zs.index_select(0, &rows)], -1);
        let eps = standard_normal(&[idx.len() as i64, a_dim], noise, Device::Cpu);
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
                let (ctx, held) = contexts(&data, &chosen, c.agent.context, &mut zr, device);
                informed.extend(held);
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
                let (ctx, _) = contexts(&data, &batch_tasks, c.agent.context, &mut urng, device);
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

/// `metrics.csv` and the returns plot.
fn write_outputs(dir: &Path, rows: &[PearlMetaRow]) -> Result<(), OutputError> {
    write_csv(&dir.join("metrics.csv"), rows)?;
    if rows.is_empty() {
        return Ok(());
    }
    let series = |name: &str, f: &dyn Fn(&PearlMetaRow) -> f64| Series {
        name: name.to_string(),
        points: rows.iter().map(|r| (r.epoch as f64, f(r))).collect(),
    };
    line_chart(
        &dir.join("returns"),
        "PEARL meta-training returns (mean over the epoch's tasks)",
        "epoch",
        "return",
        &[
            series("z ~ q(z | c) (posterior)", &|r| r.post_return),
            series("z ~ N(0, I) (prior)", &|r| r.prior_return),
        ],
    )?;
    Ok(())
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
