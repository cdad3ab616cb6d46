//! Target-task runs (`simpl train`): one method on one target task, episode by episode, with
//! metrics per episode, a success plot, and checkpoints (weights, optimiser moments,
//! coefficients and replay buffer) from which a killed run resumes exactly.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::rc::Rc;

use indicatif::{ProgressBar, ProgressStyle};
use serde::{Deserialize, Serialize};
use tch::{Device, Tensor};

use crate::env::{Env, EnvError};
use crate::meta::{
    SimplAgent, fine_tune_agent, load_meta_artefact, task_embedding, with_embedding,
};
use crate::nn::checkpoint::{CheckpointError, StateError, load_tensors, save_tensors};
use crate::nn::one_torch_thread;
use crate::nn::seeding::{seeded, standard_normal};
use crate::plot::{PlotError, Series, line_chart};
use crate::rl::{
    Checkpointed, PriorSac, PriorSacConfig, ReplayBuffer, Sac, SacConfig, Transition, UpdateStats,
};
use crate::rng;
use crate::rollout::{HlEpisode, flat_episode, hierarchical_episodes};
use crate::skill::{FrozenError, FrozenSkills};

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum Method {
    /// Flat SAC on raw actions.
    Sac,
    /// SPiRL: prior-regularised SAC over the learned skills.
    Spirl,
    /// SiMPL phase 3: conditioning episodes with the meta-trained agent under e ~ p(e), then
    /// prior-regularised SAC from the meta-trained networks with e* frozen.
    Simpl,
}

pub use super::episode_rows::{EpisodeRow, read_rows};
use super::episode_rows::{rolling, write_rows};
use super::target_env::{AnyEnv, make_env};
pub use crate::env::EnvKind;

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TargetConfig {
    pub method: Method,
    pub env: EnvKind,
    /// Index into the SiMPL target list (maze goals or kitchen tasks), or into the goal list
    /// `goal` came from.
    pub task: usize,
    /// A maze goal other than SiMPL's target `task` (from a goals file); absent for SiMPL's own
    /// list, so the fingerprints of runs on it stay what they were.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub goal: Option<[f64; 2]>,
    pub seed: u64,
    pub episodes: usize,
    /// Replay capacity in transitions (high-level for SPiRL).
    pub buffer: usize,
    /// Gradient steps per collected transition (SiMPL: reuse 256 / batch 256 = 1).
    pub updates_per_transition: f64,
    pub checkpoint_every: usize,
    /// Low-level horizon; 0 keeps the task's (maze 2000, kitchen 280).
    pub horizon: usize,
    /// SiMPL's conditioning episodes (counted in `episodes`, never in the replay buffer).
    pub conditioning_episodes: usize,
    pub prior_sac: PriorSacConfig,
    pub sac: SacConfig,
}

impl Default for TargetConfig {
    fn default() -> Self {
        TargetConfig {
            method: Method::Spirl,
            env: EnvKind::Maze,
            task: 0,
            goal: None,
            seed: 0,
            episodes: 500,
            buffer: 20_000,
            updates_per_transition: 1.0,
            checkpoint_every: 10,
            horizon: 0,
            conditioning_episodes: 20,
            prior_sac: PriorSacConfig::default(),
            sac: SacConfig::default(),
        }
    }
}

impl TargetConfig {
    /// The paper's setups (docs/reference.md §B.4): SPiRL maze 3×256, target KL 1, KL clip 10,
    /// α₀ 0.05; kitchen 5×128, target KL 5, KL clip 10, α₀ 1, α lr 3e-3.
    /// SiMPL fine-tuning (§B.3): target KL 1 and KL clip 5 on the maze, 5 and 20 on the
    /// kitchen, α only increasing (its start comes from meta-training).
    pub fn paper(method: Method, env: EnvKind) -> Self {
        let prior_sac = match (method, env) {
            (Method::Simpl, EnvKind::Maze) => PriorSacConfig {
                kl_clip: 5.0,
                only_increase: true,
                ..PriorSacConfig::default()
            },
            (Method::Simpl, EnvKind::Kitchen) => PriorSacConfig {
                target_kl: 5.0,
                kl_clip: 20.0,
                only_increase: true,
                hidden: vec![128; 5],
                ..PriorSacConfig::default()
            },
            (_, EnvKind::Maze) => PriorSacConfig::default(),
            (_, EnvKind::Kitchen) => PriorSacConfig {
                alpha_init: 1.0,
                alpha_lr: 3e-3,
                target_kl: 5.0,
                kl_clip: 10.0,
                hidden: vec![128; 5],
                ..PriorSacConfig::default()
            },
        };
        let sac = SacConfig {
            hidden: if env == EnvKind::Kitchen {
                vec![128; 5]
            } else {
                vec![256; 3]
            },
            ..SacConfig::default()
        };
        TargetConfig {
            method,
            env,
            episodes: if env == EnvKind::Maze && method == Method::Spirl {
                500
            } else {
                1000
            },
            prior_sac,
            sac,
            ..Default::default()
        }
    }
}

impl TargetConfig {
    /// The config without its episode count: a checkpoint fits any config with the same
    /// fingerprint, so a finished run can be extended.
    pub fn fingerprint(&self) -> String {
        serde_json::to_string(&TargetConfig {
            episodes: 0,
            ..self.clone()
        })
        .expect("config serialises")
    }

    /// The seed every random stream and network initialisation of this run derives from:
    /// keyed by the task as well as the seed (`rng::task_seed`).
    pub fn run_seed(&self) -> u64 {
        rng::task_seed(self.seed, self.task as u64)
    }
}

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

enum Agent {
    Spirl(Box<PriorSac>),
    Sac(Box<Sac>),
    /// SiMPL before e* is known: the meta-trained agent.
    Conditioning(Box<SimplAgent>),
    /// SiMPL fine-tuning with e* frozen (appended to every state).
    Simpl(Box<PriorSac>, Vec<f32>),
}

impl Agent {
    fn sac_parts(&mut self) -> Option<&mut dyn Checkpointed> {
        match self {
            Agent::Spirl(a) | Agent::Simpl(a, _) => Some(a.as_mut()),
            Agent::Sac(a) => Some(a.as_mut()),
            Agent::Conditioning(_) => None,
        }
    }
}

/// One episode of `agent`; `seed` is the run's (seed, task) seed.
fn collect(
    agent: &Agent,
    env: &mut AnyEnv,
    skills: Option<&FrozenSkills>,
    seed: u64,
    episode: usize,
) -> Result<HlEpisode, EnvError> {
    let mut noise = rng::stream(seed, "target-rollout", episode as u64);
    let env_seed = rand::RngCore::next_u64(&mut rng::stream(seed, "target-reset", episode as u64));
    let skill_policy: Option<SkillSelect> = match agent {
        Agent::Spirl(a) => {
            let z = a.z_dim();
            Some(Box::new(move |s: &Tensor, noise: &mut rng::Rng| {
                a.policy
                    .act(s, &standard_normal(&[s.size()[0], z], noise, s.device()))
            }))
        }
        Agent::Simpl(a, e) => {
            let z = a.z_dim();
            let e = Tensor::from_slice(e).reshape([1, -1]);
            Some(Box::new(move |s: &Tensor, noise: &mut rng::Rng| {
                let m = s.size()[0];
                let x = Tensor::cat(&[s, &e.to_device(s.device()).expand([m, -1], false)], -1);
                a.policy
                    .act(&x, &standard_normal(&[m, z], noise, s.device()))
            }))
        }
        Agent::Conditioning(m) => {
            // A fresh e ~ p(e) for each conditioning episode.
            let mut er = rng::stream(seed, "simpl-condition-e", episode as u64);
            let e = standard_normal(&[1, m.e_dim()], &mut er, m.device());
            let z = m.z_dim();
            Some(Box::new(move |s: &Tensor, noise: &mut rng::Rng| {
                let n = s.size()[0];
                m.act(
                    s,
                    &e.expand([n, -1], false),
                    &standard_normal(&[n, z], noise, s.device()),
                )
            }))
        }
        Agent::Sac(_) => None,
    };
    match (agent, env) {
        (_, env) if skill_policy.is_some() => {
            let skills = skills.expect("skill methods have skills");
            let mut policy = skill_policy.expect("checked");
            let mut select = |s: &Tensor, _: &[usize]| policy(s, &mut noise);
            let mut eps = match env {
                AnyEnv::Maze(e) => hierarchical_episodes(
                    std::slice::from_mut(e.as_mut()),
                    skills,
                    &[env_seed],
                    &mut select,
                    None,
                )?,
                AnyEnv::Kitchen(e) => hierarchical_episodes(
                    std::slice::from_mut(e.as_mut()),
                    skills,
                    &[env_seed],
                    &mut select,
                    None,
                )?,
            };
            Ok(eps.remove(0))
        }
        (Agent::Sac(a), env) => {
            let mut act = |obs: &[f64]| a.policy.act_one(obs, &mut noise);
            match env {
                AnyEnv::Maze(e) => flat_episode(e.as_mut(), env_seed, &mut act),
                AnyEnv::Kitchen(e) => flat_episode(e.as_mut(), env_seed, &mut act),
            }
        }
        _ => unreachable!("every skill method has a skill policy"),
    }
}

/// A skill selector: states [M, S] and the rollout's noise stream → skills [M, Z].
type SkillSelect<'a> = Box<dyn FnMut(&Tensor, &mut rng::Rng) -> Tensor + 'a>;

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
    let (state_dim, action_dim) = match &env {
        AnyEnv::Maze(e) => (e.observation_space().dim(), e.action_space().dim()),
        AnyEnv::Kitchen(e) => (e.observation_space().dim(), e.action_space().dim()),
    };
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
