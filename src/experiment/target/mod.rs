//! Target-task runs (`simpl train`): one method on one target task, episode by episode, with
//! metrics per episode, a success plot, and checkpoints (weights, optimiser moments,
//! coefficients and replay buffer) from which a killed run resumes exactly.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::rc::Rc;

use indicatif::{ProgressBar, ProgressStyle};
use tch::Device;

use crate::env::{Env, EnvError};
use crate::meta::{fine_tune_agent, load_meta_artefact, task_embedding, with_embedding};
use crate::nn::checkpoint::{CheckpointError, StateError, load_tensors, save_tensors};
use crate::nn::one_torch_thread;
use crate::nn::seeding::seeded;
use crate::plot::{PlotError, Series, line_chart};
use crate::rl::{PriorSac, ReplayBuffer, Sac, Transition, UpdateStats};
use crate::rng;
use crate::skill::{FrozenError, FrozenSkills};

pub use crate::experiment::episode_rows::{EpisodeRow, read_rows};
use crate::experiment::episode_rows::{rolling, write_rows};
mod agent;
mod config;
mod env;

pub use crate::env::EnvKind;
use agent::{Agent, collect};
pub use config::{Method, TargetConfig};
use env::make_env;

#[derive(Debug, thiserror::Error)]
pub enum TargetError {
    #[error(transparent)]
    Env(#[from] EnvError),
    #[error(transparent)]
    Frozen(#[from] FrozenError),
    #[error(transparent)]
    Checkpoint(#[from] CheckpointError),
    #[error(transparent)]
    Plot(#[from] PlotError),
    #[error("target run: {0}")]
    Config(String),
    #[error(transparent)]
    Meta(#[from] crate::meta::MetaError),
    #[error(transparent)]
    Goals(#[from] crate::env::maze::GoalsError),
    #[error(transparent)]
    FineTune(#[from] crate::meta::adapt::CopyError),
    #[error("{path}: {source}")]
    Corrupt {
        path: PathBuf,
        #[source]
        source: StateError,
    },
    #[error("cannot write {path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{path} belongs to a run with another config; use another directory")]
    Mismatch { path: PathBuf },
}

/// The trained artefacts a target run starts from.
#[derive(Debug, Clone, Copy, Default)]
pub struct Artefacts<'a> {
    /// `skills.safetensors` of phase 1 (SPiRL and SiMPL).
    pub skills: Option<&'a Path>,
    /// `meta.safetensors` of phase 2 (SiMPL).
    pub meta: Option<&'a Path>,
}

/// Runs (or resumes) a target-task run in `dir`. `skills` is required for SPiRL.
pub fn run_target(
    dir: &Path,
    config: &TargetConfig,
    skills_path: Option<&Path>,
    device: Device,
    stop_after: Option<usize>,
) -> Result<Vec<EpisodeRow>, TargetError> {
    let artefacts = Artefacts {
        skills: skills_path,
        meta: None,
    };
    run_target_with(dir, config, artefacts, device, stop_after)
}

/// Runs (or resumes) a target-task run in `dir` from the given artefacts (skills for SPiRL,
/// skills and the meta-trained agent for SiMPL). `stop_after` ends the call after that many
/// episodes in total (for resumption tests).
pub fn run_target_with(
    dir: &Path,
    config: &TargetConfig,
    artefacts: Artefacts<'_>,
    device: Device,
    stop_after: Option<usize>,
) -> Result<Vec<EpisodeRow>, TargetError> {
    let io = |path: &Path| {
        let path = path.to_path_buf();
        move |source| TargetError::Io {
            path: path.clone(),
            source,
        }
    };
    one_torch_thread();
    std::fs::create_dir_all(dir.join("checkpoints")).map_err(io(dir))?;
    let config_json = serde_json::to_string_pretty(config).expect("config serialises");
    std::fs::write(dir.join("config.json"), &config_json).map_err(io(&dir.join("config.json")))?;
    let mut env = make_env(config)?;
    let (state_dim, action_dim) = (env.observation_space().dim(), env.action_space().dim());
    let skills = match config.method {
        Method::Spirl | Method::Simpl => {
            let p = artefacts.skills.ok_or_else(|| {
                TargetError::Config(format!("{:?} needs a skills artefact", config.method))
            })?;
            Some(Rc::new(FrozenSkills::load(p, device)?))
        }
        Method::Sac => None,
    };
    if let Some(s) = &skills
        && s.sizes.state_dim != state_dim
    {
        return Err(TargetError::Config(format!(
            "skills expect {}-d states, the env gives {state_dim}",
            s.sizes.state_dim
        )));
    }
    let meta_agent = match (config.method, &skills) {
        (Method::Simpl, Some(s)) => {
            let p = artefacts.meta.ok_or_else(|| {
                TargetError::Config("SiMPL needs a meta-trained artefact (meta.safetensors)".into())
            })?;
            Some(load_meta_artefact(p, s.clone(), device)?)
        }
        _ => None,
    };
    let e_dim = meta_agent.as_ref().map_or(0, |m| m.config.e_dim);
    let run_seed = config.run_seed();
    let (mut agent, batch, mut replay) = seeded(run_seed, || match (config.method, &skills) {
        (Method::Spirl, Some(s)) => {
            let z = s.sizes.z_dim;
            (
                Agent::Spirl(Box::new(PriorSac::new(
                    s.clone(),
                    0,
                    config.prior_sac.clone(),
                    device,
                ))),
                config.prior_sac.batch,
                ReplayBuffer::new(config.buffer, state_dim, z),
            )
        }
        (Method::Simpl, Some(s)) => (
            Agent::Conditioning(Box::new(meta_agent.expect("loaded above"))),
            config.prior_sac.batch,
            ReplayBuffer::new(config.buffer, state_dim + e_dim, s.sizes.z_dim),
        ),
        _ => (
            Agent::Sac(Box::new(Sac::new(
                state_dim,
                action_dim,
                config.sac.clone(),
                device,
            ))),
            config.sac.batch,
            ReplayBuffer::new(config.buffer, state_dim, action_dim),
        ),
    });
    // SiMPL's conditioning transitions: only the encoder sees them.
    let z_dim = skills.as_ref().map_or(0, |s| s.sizes.z_dim);
    let mut context = ReplayBuffer::new(usize::MAX, state_dim, z_dim);
    let finish_conditioning =
        |agent: &mut Agent, context: &ReplayBuffer| -> Result<(), TargetError> {
            if let Agent::Conditioning(m) = agent {
                let ts: Vec<&Transition> = context.transitions().collect();
                let e = task_embedding(m, &ts);
                let tuned = seeded(run_seed, || {
                    fine_tune_agent(
                        m,
                        skills.clone().expect("SiMPL has skills"),
                        &config.prior_sac,
                    )
                })?;
                *agent = Agent::Simpl(Box::new(tuned), e);
            }
            Ok(())
        };
    if config.conditioning_episodes == 0 {
        finish_conditioning(&mut agent, &context)?;
    }

    let ckpt = dir.join("checkpoints").join("latest.safetensors");
    let metrics_path = dir.join("metrics.csv");
    let mut rows: Vec<EpisodeRow> = Vec::new();
    let mut start = 0;
    if ckpt.exists() {
        let (t, meta) = load_tensors(&ckpt)?;
        // Checkpoints written before fingerprints existed hold the whole config.
        let stored = meta.get("fingerprint").cloned().or_else(|| {
            meta.get("config")
                .and_then(|j| serde_json::from_str::<TargetConfig>(j).ok())
                .map(|c| c.fingerprint())
        });
        if stored != Some(config.fingerprint()) {
            return Err(TargetError::Mismatch { path: ckpt });
        }
        let bad = |source: StateError| TargetError::Corrupt {
            path: ckpt.clone(),
            source,
        };
        if meta.contains_key("rows") {
            rows = StateError::json(&meta, "rows").map_err(bad)?;
        }
        start = rows.len();
        if let Agent::Conditioning(_) = agent {
            context.load_tensors(&t, "context").map_err(bad)?;
            if start >= config.conditioning_episodes {
                finish_conditioning(&mut agent, &context)?;
            }
        }
        if let Some(a) = agent.sac_parts() {
            a.load_state(&t, &meta).map_err(bad)?;
            replay.load_tensors(&t, "replay").map_err(bad)?;
        }
        if let Agent::Simpl(_, e) = &mut agent
            && meta.contains_key("e_star")
        {
            *e = StateError::json(&meta, "e_star").map_err(bad)?;
        }
    }
    let end = stop_after.map_or(config.episodes, |s| s.min(config.episodes));
    let bar = ProgressBar::new(config.episodes as u64).with_style(
        ProgressStyle::with_template("{msg} {bar:30} {pos}/{len} episodes eta {eta}")
            .expect("static template"),
    );
    bar.set_message(format!(
        "{:?} {:?} task {}",
        config.method, config.env, config.task
    ));
    bar.set_position(start as u64);
    for episode in start..end {
        let ep = collect(&agent, &mut env, skills.as_deref(), run_seed, episode)?;
        let n_transitions = ep.transitions.len();
        let row_base = EpisodeRow {
            episode,
            conditioning: matches!(agent, Agent::Conditioning(_)),
            buffer: 0,
            ret: ep.ret,
            success: ep.success,
            subtasks: ep.subtasks_completed,
            steps: ep.steps,
            updates: 0,
            alpha: 0.0,
            kl: 0.0,
            critic_loss: 0.0,
            policy_loss: 0.0,
        };
        let mut last = UpdateStats::default();
        let mut updates = 0;
        match &mut agent {
            Agent::Conditioning(_) => context.push_episode(ep.transitions),
            Agent::Simpl(_, e) => {
                let e = e.clone();
                replay.push_episode(
                    ep.transitions
                        .into_iter()
                        .map(|t| with_embedding(t, &e))
                        .collect(),
                );
            }
            _ => replay.push_episode(ep.transitions),
        }
        if !row_base.conditioning && replay.len() >= batch {
            updates = ((n_transitions as f64) * config.updates_per_transition)
                .round()
                .max(1.0) as usize;
            let mut urng = rng::stream(run_seed, "target-update", episode as u64);
            for _ in 0..updates {
                let b = replay.sample(batch, &mut urng, device);
                last = match &mut agent {
                    Agent::Spirl(a) | Agent::Simpl(a, _) => a.update(&b, &mut urng),
                    Agent::Sac(a) => a.update(&b, &mut urng),
                    Agent::Conditioning(_) => unreachable!("no updates while conditioning"),
                };
            }
        }
        let alpha = match &agent {
            Agent::Spirl(a) | Agent::Simpl(a, _) => a.alpha.value(),
            Agent::Sac(a) => a.alpha.value(),
            Agent::Conditioning(m) => m.policy_post_reg.value(),
        };
        rows.push(EpisodeRow {
            buffer: replay.len(),
            updates,
            alpha,
            kl: last.kl,
            critic_loss: last.critic_loss,
            policy_loss: last.policy_loss,
            ..row_base
        });
        bar.inc(1);
        let done = episode + 1;
        if done == config.conditioning_episodes {
            finish_conditioning(&mut agent, &context)?;
        }
        if done % config.checkpoint_every == 0 || done == end {
            let (mut t, mut meta) = match agent.sac_parts() {
                Some(a) => a.state(),
                None => (Vec::new(), BTreeMap::new()),
            };
            if config.method == Method::Simpl {
                // The conditioning episodes stay in every SiMPL checkpoint: e* is recomputed
                // from them on resumption, bit for bit.
                t.extend(context.to_tensors("context"));
            }
            if let Agent::Simpl(_, e) = &agent {
                meta.insert("e_star".into(), serde_json::to_string(e).expect("e*"));
            }
            if agent.sac_parts().is_some() {
                t.extend(replay.to_tensors("replay"));
            }
            meta.insert("config".into(), config_json.clone());
            meta.insert("fingerprint".into(), config.fingerprint());
            meta.insert(
                "rows".into(),
                serde_json::to_string(&rows).expect("rows serialise"),
            );
            save_tensors(&ckpt, &t, &meta)?;
            write_rows(&metrics_path, &rows).map_err(io(&metrics_path))?;
        }
    }
    bar.finish_and_clear();
    write_rows(&metrics_path, &rows).map_err(io(&metrics_path))?;
    let series = vec![Series {
        name: format!("{:?} success (rolling 10)", config.method),
        points: rolling(&rows, 10),
    }];
    line_chart(
        &dir.join("success"),
        &format!(
            "{:?} on {:?} target task {}",
            config.method, config.env, config.task
        ),
        "episode",
        "success",
        &series,
    )?;
    Ok(rows)
}
