//! Phase 2, skill-based meta-training (`simpl meta-train`): SiMPL's loop over the training
//! tasks, resumable at the epoch where a run stopped.
//!
//! Warm-up fills every task's encoder buffer with episodes run under e ~ p(e) until it can
//! give a posterior-sized context, then every RL buffer with episodes under e ~ q(e | c)
//! until it can give a batch. Each epoch then runs, for every task, one episode under
//! e ~ p(e) (into both buffers) and one under e ~ q(e | context from the encoder buffer)
//! (into the RL buffer only), and takes SiMPL's reuse-rate number of gradient steps.
//! Episodes of all tasks run in lockstep: one batched policy call per skill boundary, the
//! environments stepped in parallel.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::rc::Rc;
use std::time::Instant;

use indicatif::{ProgressBar, ProgressStyle};
use tch::{Device, Tensor};

use super::agent::SimplAgent;
use super::config::MetaConfig;
use super::context::{TaskBuffers, holds_reward};
use super::metrics::{MetaRow, MetaUpdateStats, write_outputs};
use crate::config::InvalidField;
use crate::env::any::{TaskSpec, build_envs};
use crate::env::{Env, EnvError, EnvKind};
use crate::nn::checkpoint::{CheckpointError, StateError, load_tensors, save_tensors};
use crate::nn::one_torch_thread;
use crate::nn::seeding::{seeded, standard_normal};
use crate::plot::OutputError;
use crate::resumable::{Resumable, ResumeError};
use crate::rng;
use crate::rollout::{HlEpisode, hierarchical_episodes};
use crate::skill::{FrozenError, FrozenSkills};

/// Why phase 2 (meta-training), or loading its artefact, failed.
#[derive(Debug, thiserror::Error)]
pub enum MetaError {
    /// A training task or environment could not be built, or an environment step failed.
    #[error(transparent)]
    Env(#[from] EnvError),
    /// The frozen skill artefact could not be loaded.
    #[error(transparent)]
    Frozen(#[from] FrozenError),
    /// The meta artefact could not be written or read.
    #[error(transparent)]
    Checkpoint(#[from] CheckpointError),
    /// `metrics.csv` or the plots could not be written.
    #[error(transparent)]
    Outputs(#[from] OutputError),
    /// The config failed validation.
    #[error("meta-training config: {0}")]
    Invalid(#[from] InvalidField),
    /// Meta-training was given no training environments.
    #[error("no training tasks")]
    NoTasks,
    /// The skills were trained on states of another size than the environments' observations.
    #[error("the skills expect {skills}-d states, the training env gives {env}")]
    StateDim {
        /// State dimension of the skill artefact.
        skills: usize,
        /// Observation dimension of the training environments.
        env: usize,
    },
    /// The rollout thread pool could not be built.
    #[error("cannot start the rollout threads: {0}")]
    Threads(#[from] rayon::ThreadPoolBuildError),
    /// A meta artefact's tensors or header do not fit the agent.
    #[error("{path}: {source}")]
    Corrupt {
        /// The artefact that was loaded.
        path: PathBuf,
        /// What does not fit.
        #[source]
        source: StateError,
    },
    /// The run directory could not be opened, resumed or saved to.
    #[error(transparent)]
    Run(#[from] ResumeError),
}

/// What a meta-training call produced.
#[derive(Debug, Clone)]
pub struct MetaReport {
    /// One row per epoch done so far, including those before a resume.
    pub rows: Vec<MetaRow>,
    /// Episodes run in the warm-up, over all training tasks.
    pub warmup_episodes: usize,
    /// Path of the meta artefact, `meta.safetensors` (written once every epoch is done).
    pub artefact: PathBuf,
    /// Epochs the checkpoint this call resumed from had done, if it resumed.
    pub resumed_from: Option<usize>,
    /// Wall-clock seconds this invocation spent.
    pub seconds: f64,
}

/// The training tasks of `config`: its goal list (maze) or its kitchen task list.
pub fn training_tasks(config: &MetaConfig) -> Result<Vec<TaskSpec>, EnvError> {
    match config.env {
        EnvKind::Maze | EnvKind::Ant => TaskSpec::goals_of(config.env, &config.goals, &config.maze),
        EnvKind::Kitchen => TaskSpec::kitchen_tasks(&config.tasks),
    }
}

/// Runs (or resumes) meta-training of `config` in `dir`, on the preset's training tasks.
pub fn run_meta(
    dir: &Path,
    config: &MetaConfig,
    skills_path: &Path,
    seed: u64,
    device: Device,
    stop_after: Option<usize>,
) -> Result<MetaReport, MetaError> {
    let mut skills = FrozenSkills::load(skills_path, device)?;
    let mut envs = build_envs(
        &training_tasks(config)?,
        config.horizon,
        config.kitchen_scene,
    )?;
    if let Some(env) = envs.first() {
        skills.set_maze_of(env)?;
    }
    meta_train(dir, &mut envs, Rc::new(skills), config, seed, stop_after)
}

/// One episode per environment, all in lockstep, task t acting with embedding `es[t]`.
fn rollout<E: Env>(
    envs: &mut [E],
    skills: &FrozenSkills,
    agent: &SimplAgent,
    es: &Tensor,
    seeds: &[u64],
    noise: &mut rng::Rng,
    pool: &rayon::ThreadPool,
) -> Result<Vec<HlEpisode>, EnvError> {
    let z = agent.z_dim();
    let dev = agent.device();
    let mut select = |s: &Tensor, idx: &[usize]| {
        let rows =
            Tensor::from_slice(&idx.iter().map(|&i| i as i64).collect::<Vec<_>>()).to_device(dev);
        let e = es.index_select(0, &rows);
        agent.act(s, &e, &standard_normal(&[s.size()[0], z], noise, dev))
    };
    hierarchical_episodes(envs, skills, seeds, &mut select, Some(pool))
}

fn episode_seeds(seed: u64, purpose: &str, round: usize, n: usize) -> Vec<u64> {
    let mut r = rng::stream(seed, purpose, round as u64);
    (0..n).map(|_| rand::RngCore::next_u64(&mut r)).collect()
}

/// e ~ p(e) = N(0, I) for each of `n` tasks.
fn prior_embeddings(agent: &SimplAgent, n: usize, r: &mut rng::Rng) -> Tensor {
    standard_normal(&[n as i64, agent.e_dim()], r, agent.device())
}

/// e ~ q(e | c_t) with c_t a posterior-sized context from task t's encoder buffer, and
/// whether c_t held a reward.
fn posterior_embeddings(
    agent: &SimplAgent,
    buffers: &[TaskBuffers],
    r: &mut rng::Rng,
) -> (Tensor, Vec<bool>) {
    let n = agent.config.post_context;
    let dev = agent.device();
    let sets = Tensor::stack(
        &buffers
            .iter()
            .map(|b| b.context(n, r, dev))
            .collect::<Vec<_>>(),
        0,
    );
    let informed = holds_reward(&sets, agent.state_dim(), agent.z_dim() as usize);
    let q = agent.posterior(&sets);
    let eps = standard_normal(&[buffers.len() as i64, agent.e_dim()], r, dev);
    (q.sample_with(&eps), informed)
}

/// On the tasks whose posterior context held a reward: the posterior episodes' mean score
/// (success or return, one per task), the prior episodes' mean score, and those tasks' share.
fn informed_margin(prior: &[f64], post: &[f64], informed: &[bool]) -> (f64, f64, f64) {
    let tasks: Vec<usize> = (0..post.len()).filter(|&t| informed[t]).collect();
    let share = tasks.len() as f64 / post.len().max(1) as f64;
    if tasks.is_empty() {
        return (f64::NAN, f64::NAN, share);
    }
    let mean = |v: &[f64]| tasks.iter().map(|&t| v[t]).sum::<f64>() / tasks.len() as f64;
    (mean(post), mean(prior), share)
}

fn successes(eps: &[HlEpisode]) -> Vec<f64> {
    eps.iter().map(|e| f64::from(u8::from(e.success))).collect()
}

fn returns(eps: &[HlEpisode]) -> Vec<f64> {
    eps.iter().map(|e| e.ret).collect()
}

fn mean_of(eps: &[HlEpisode], f: impl Fn(&HlEpisode) -> f64) -> f64 {
    eps.iter().map(f).sum::<f64>() / eps.len().max(1) as f64
}

/// Meta-trains on `envs` (one per training task) in `dir`, resuming from its checkpoint.
/// `stop_after` ends the call after that many epochs in total (for resumption tests).
pub fn meta_train<E: Env>(
    dir: &Path,
    envs: &mut [E],
    skills: Rc<FrozenSkills>,
    config: &MetaConfig,
    seed: u64,
    stop_after: Option<usize>,
) -> Result<MetaReport, MetaError> {
    config.validate()?;
    if envs.is_empty() {
        return Err(MetaError::NoTasks);
    }
    let started = Instant::now();
    one_torch_thread();
    let device = skills.device();
    let tasks = envs.len();
    let (s_dim, z_dim) = (skills.sizes.state_dim, skills.sizes.z_dim);
    let obs_dim = envs[0].observation_space().dim();
    if obs_dim != s_dim {
        return Err(MetaError::StateDim {
            skills: s_dim,
            env: obs_dim,
        });
    }
    let run_dir = Resumable::open(dir, config, seed)?;
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(config.threads)
        .build()?;

    let mut agent = seeded(seed, || {
        SimplAgent::new(skills.clone(), tasks, config.simpl.clone(), device)
    });
    let mut buffers: Vec<TaskBuffers> = (0..tasks)
        .map(|_| TaskBuffers::new(config.enc_buffer, config.buffer, s_dim, z_dim))
        .collect();
    let mut rows: Vec<MetaRow> = Vec::new();
    let mut warmup_episodes = 0;
    let mut resumed_from = None;
    let end = stop_after.map_or(config.epochs, |s| s.min(config.epochs));
    if let Some(restored) = run_dir.restore::<MetaConfig, MetaRow>()? {
        let bad = |source: StateError| run_dir.corrupt(source);
        if restored.is_sealed() {
            let warmup_episodes =
                StateError::json(&restored.meta, "warmup_episodes").map_err(bad)?;
            let rows = run_dir.sealed_rows(restored, end)?;
            write_outputs(dir, &rows, config.env)?;
            let artefact = dir.join("meta.safetensors");
            if rows.len() >= config.epochs {
                run_dir.sealed_artefact(&artefact)?;
            }
            return Ok(MetaReport {
                resumed_from: Some(rows.len()),
                rows,
                warmup_episodes,
                artefact,
                seconds: started.elapsed().as_secs_f64(),
            });
        }
        let (t, meta) = (&restored.tensors, &restored.meta);
        agent.load_state(t, meta).map_err(bad)?;
        for (i, b) in buffers.iter_mut().enumerate() {
            b.enc.load_tensors(t, &format!("enc{i}")).map_err(bad)?;
            b.rl.load_tensors(t, &format!("rl{i}")).map_err(bad)?;
        }
        // A checkpoint taken right after the warm-up, before rows were always written, has none.
        rows = restored.rows.unwrap_or_default();
        warmup_episodes = StateError::json(meta, "warmup_episodes").map_err(bad)?;
        resumed_from = Some(rows.len());
    }
    let save = |agent: &SimplAgent,
                buffers: &[TaskBuffers],
                rows: &[MetaRow],
                warmup: usize|
     -> Result<(), MetaError> {
        let (mut t, mut meta) = agent.state();
        for (i, b) in buffers.iter().enumerate() {
            t.extend(b.enc.to_tensors(&format!("enc{i}")));
            t.extend(b.rl.to_tensors(&format!("rl{i}")));
        }
        meta.insert("warmup_episodes".into(), warmup.to_string());
        run_dir.save(&t, meta, rows)?;
        Ok(())
    };

    if resumed_from.is_none() {
        // Warm-up (a): prior-embedding episodes into the encoder buffers, then (b)
        // posterior-embedding episodes into the RL buffers.
        let mut round = 0;
        for into_rl in [false, true] {
            let short = |b: &TaskBuffers| {
                if into_rl {
                    b.rl.len() < config.simpl.batch
                } else {
                    b.enc.len() < config.simpl.post_context
                }
            };
            while buffers.iter().any(short) {
                let purpose = if into_rl { "warmup-post-e" } else { "warmup-e" };
                let mut r = rng::stream(seed, purpose, round);
                let es = if into_rl {
                    posterior_embeddings(&agent, &buffers, &mut r).0
                } else {
                    prior_embeddings(&agent, tasks, &mut r)
                };
                let eps = rollout(
                    envs,
                    &skills,
                    &agent,
                    &es,
                    &episode_seeds(seed, "warmup-reset", round as usize, tasks),
                    &mut rng::stream(seed, "warmup-noise", round),
                    &pool,
                )?;
                for (b, ep) in buffers.iter_mut().zip(eps) {
                    if into_rl {
                        b.rl.push_episode(ep.transitions);
                    } else {
                        b.enc.push_episode(ep.transitions);
                    }
                }
                warmup_episodes += tasks;
                round += 1;
                let (least, need) = if into_rl {
                    let rl = buffers.iter().map(|b| b.rl.len()).min().unwrap_or(0);
                    (rl, config.simpl.batch)
                } else {
                    let enc = buffers.iter().map(|b| b.enc.len()).min().unwrap_or(0);
                    (enc, config.simpl.post_context)
                };
                tracing::info!(
                    "meta warm-up ({}): round {round}, {warmup_episodes} episodes, the emptiest {} buffer holds {least} of {need} transitions",
                    if into_rl {
                        "posterior episodes"
                    } else {
                        "prior episodes"
                    },
                    if into_rl { "RL" } else { "encoder" },
                );
            }
        }
        save(&agent, &buffers, &rows, warmup_episodes)?;
    }

    let bar = ProgressBar::new(config.epochs as u64).with_style(
        ProgressStyle::with_template("meta-train {bar:30} {pos}/{len} epochs {msg} eta {eta}")
            .expect("static template"),
    );
    bar.set_position(rows.len() as u64);
    let elapsed_before = rows.last().map_or(0.0, |r| r.seconds);
    for epoch in rows.len()..end {
        // As in the reference, the posterior episodes' contexts are drawn from the encoder
        // buffers after this epoch's prior episodes entered them.
        let mut informed = Vec::new();
        let mut run = |prior: bool, buffers: &[TaskBuffers]| -> Result<Vec<HlEpisode>, MetaError> {
            let (e, reset, noise) = if prior {
                ("prior-e", "prior-reset", "prior-noise")
            } else {
                ("post-e", "post-reset", "post-noise")
            };
            let mut r = rng::stream(seed, e, epoch as u64);
            let es = if prior {
                prior_embeddings(&agent, tasks, &mut r)
            } else {
                let (es, held) = posterior_embeddings(&agent, buffers, &mut r);
                informed = held;
                es
            };
            let seeds = episode_seeds(seed, reset, epoch, tasks);
            let mut noise = rng::stream(seed, noise, epoch as u64);
            Ok(rollout(
                envs, &skills, &agent, &es, &seeds, &mut noise, &pool,
            )?)
        };
        let rollout_started = Instant::now();
        let prior_eps = run(true, &buffers)?;
        let prior_return = mean_of(&prior_eps, |e| e.ret);
        let prior_success = mean_of(&prior_eps, |e| f64::from(u8::from(e.success)));
        let (prior_successes, prior_returns) = (successes(&prior_eps), returns(&prior_eps));
        let mut transitions = 0;
        for (b, ep) in buffers.iter_mut().zip(prior_eps) {
            transitions += ep.transitions.len();
            b.enc.push_episode(ep.transitions.clone());
            b.rl.push_episode(ep.transitions);
        }
        let post_eps = run(false, &buffers)?;
        let post_return = mean_of(&post_eps, |e| e.ret);
        let post_success = mean_of(&post_eps, |e| f64::from(u8::from(e.success)));
        let (informed_success, informed_prior_success, informed_share) =
            informed_margin(&prior_successes, &successes(&post_eps), &informed);
        let (informed_return, informed_prior_return, _) =
            informed_margin(&prior_returns, &returns(&post_eps), &informed);
        for (b, ep) in buffers.iter_mut().zip(post_eps) {
            transitions += ep.transitions.len();
            b.rl.push_episode(ep.transitions);
        }
        let rollout_seconds = rollout_started.elapsed().as_secs_f64();
        let update_started = Instant::now();
        let steps = config.gradient_steps(transitions);
        let mut urng = rng::stream(seed, "meta-update", epoch as u64);
        let all: Vec<MetaUpdateStats> = (0..steps)
            .map(|_| agent.update(&buffers, &mut urng))
            .collect();
        let stats = MetaUpdateStats::mean(&all);
        let update_seconds = update_started.elapsed().as_secs_f64();
        rows.push(MetaRow {
            epoch,
            prior_return,
            post_return,
            prior_success,
            post_success,
            informed_share,
            informed_success,
            informed_prior_success,
            informed_return,
            informed_prior_return,
            transitions,
            gradient_steps: steps,
            stats,
            coefficients: agent.coefficients().into(),
            rollout_seconds,
            update_seconds,
            seconds: elapsed_before + started.elapsed().as_secs_f64(),
        });
        bar.set_message(format!("post return {post_return:.2}"));
        bar.inc(1);
        let done = epoch + 1;
        if done % config.checkpoint_every == 0 || done == end {
            save(&agent, &buffers, &rows, warmup_episodes)?;
            write_outputs(dir, &rows, config.env)?;
        }
    }
    bar.finish_and_clear();
    write_outputs(dir, &rows, config.env)?;
    let artefact = dir.join("meta.safetensors");
    if rows.len() >= config.epochs {
        let (t, mut meta) = agent.state();
        meta.insert(
            "config".into(),
            serde_json::to_string_pretty(config).expect("config serialises"),
        );
        save_tensors(&artefact, &t, &meta)?;
    }
    Ok(MetaReport {
        rows,
        warmup_episodes,
        artefact,
        resumed_from,
        seconds: started.elapsed().as_secs_f64(),
    })
}

/// Reads an artefact written at the end of meta-training.
pub fn load_meta_artefact(
    path: &Path,
    skills: Rc<FrozenSkills>,
    device: Device,
) -> Result<SimplAgent, MetaError> {
    let (t, meta): (BTreeMap<String, Tensor>, BTreeMap<String, String>) = load_tensors(path)?;
    SimplAgent::from_artefact(skills, &t, &meta, device).map_err(|source| MetaError::Corrupt {
        path: path.to_path_buf(),
        source,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_informed_margin_compares_prior_and_posterior_on_the_same_tasks() {
        let episode = |ret: f64| HlEpisode {
            transitions: Vec::new(),
            ret,
            success: ret >= 1.0,
            steps: 1,
            completed: Vec::new(),
            truncated: false,
        };
        // Four tasks; the contexts of tasks 1 and 2 held a reward.
        let post = [0.0, 1.0, 0.0, 1.0].map(episode);
        let prior = [1.0, 0.0, 1.0, 1.0];
        let informed = [false, true, true, false];
        let (post_rate, prior_rate, share) = informed_margin(&prior, &successes(&post), &informed);
        assert_eq!((post_rate, prior_rate, share), (0.5, 0.5, 0.5));
        let (post_rate, prior_rate, share) =
            informed_margin(&prior, &successes(&post), &[false; 4]);
        assert!(post_rate.is_nan() && prior_rate.is_nan());
        assert_eq!(share, 0.0);
        // Returns (the kitchen's completed subtasks) average the same way.
        let post = [0.0, 3.0, 1.0, 2.0].map(episode);
        let (post_mean, prior_mean, _) =
            informed_margin(&[2.0, 0.0, 1.0, 4.0], &returns(&post), &informed);
        assert_eq!((post_mean, prior_mean), (2.0, 0.5));
    }
}
