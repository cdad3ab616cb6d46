//! The kitchen dataset, made like the Relay Policy Learning teleop recordings but by the
//! IK-planned simulated operator: every trajectory performs four subtasks in one of the 24
//! recorded orders, is executed in the MuJoCo kitchen, and is kept only if all four subtasks
//! are credited in order.
//!
//! The order is a function of the trajectory index: indices come in blocks of 24 that hold
//! every order once (shuffled per block by the seed), so 600 trajectories have 25 of each
//! order, as the recordings have about 25 each. An index is retried with fresh operator
//! randomness until it succeeds, so the quota holds however hard the order is; an index
//! that fails `max_attempts` times is an error naming its order. Every attempt's outcome
//! rides in the kept episode's metadata, so the success statistics are rebuilt from the
//! dataset alone (also after a resumed run) and do not depend on the thread count.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use rand::Rng as _;
use rand::seq::SliceRandom as _;
use serde::{Deserialize, Serialize};

mod config;
mod orders;
mod stats;

pub use config::KitchenDataConfig;
pub use orders::{TELEOP_ORDERS, order_label};
pub use stats::{KitchenSummary, Rate};

use super::dataset::{DataError, Dataset};
use super::episode::{Episode, EpisodeMeta, StepLayout};
use super::generate::{EpisodeSource, GenerateError, Target, generate};
use crate::config::InvalidField;
use crate::env::Env;
use crate::env::EnvError;
use crate::env::kitchen::{
    KitchenEnv, KitchenTask, OBS_DIM, POS_BOUND, QPOS_DIM, kitchen_scene_model, kitchen_urdf_path,
};
use crate::mujoco::{Model, MujocoError};
use crate::planner::ik::{DiffIk, IkConfig, IkStep};
use crate::planner::kinematics::Chain;
use crate::planner::kinematics::KinematicsError;
use crate::planner::kitchen::KitchenTeleop;
use crate::rng;

/// Why the kitchen dataset could not be generated or summarised.
#[derive(Debug, thiserror::Error)]
pub enum KitchenDataError {
    /// The generic generator failed (folder, manifest, shard, or an index out of attempts).
    #[error(transparent)]
    Generate(#[from] GenerateError),
    /// The finished dataset could not be loaded for its statistics.
    #[error(transparent)]
    Data(#[from] DataError),
    /// A config value is out of range.
    #[error("kitchen data config: {0}")]
    Invalid(#[from] InvalidField),
    /// The TOML config file could not be read.
    #[error("cannot read kitchen data config {path}: {source}")]
    Read {
        /// The config file.
        path: PathBuf,
        /// The I/O error.
        #[source]
        source: std::io::Error,
    },
    /// The TOML config file does not parse (syntax, unknown field, wrong type).
    #[error("kitchen data config {path} does not parse: {source}")]
    Parse {
        /// The config file.
        path: PathBuf,
        /// The TOML error.
        #[source]
        source: toml::de::Error,
    },
    /// A value in the TOML config file is out of range.
    #[error("kitchen data config {path}: {source}")]
    Field {
        /// The config file.
        path: PathBuf,
        /// The field and what is wrong with it.
        #[source]
        source: InvalidField,
    },
    /// The kitchen MJCF does not compile.
    #[error("the kitchen model does not load: {0}")]
    Model(#[from] MujocoError),
    /// The kitchen env rejects the config.
    #[error("the kitchen env cannot be built: {0}")]
    Env(#[from] EnvError),
    /// The Panda URDF does not give the base-to-end-effector chain.
    #[error("the Panda chain cannot be read: {0}")]
    Chain(#[from] KinematicsError),
    /// The generator's thread pool could not start.
    #[error("cannot start the generator's thread pool: {0}")]
    Threads(#[from] rayon::ThreadPoolBuildError),
    /// `stats.json` could not be written.
    #[error("cannot write {path}: {source}")]
    Write {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        #[source]
        source: std::io::Error,
    },
    /// A kept episode's attempt metadata is missing or malformed, so the statistics cannot be
    /// rebuilt.
    #[error("{dir}: kept episode {index}: metadata `{key}` {problem}")]
    Metadata {
        /// The dataset folder.
        dir: PathBuf,
        /// The episode's generator index.
        index: u64,
        /// The metadata key at fault.
        key: &'static str,
        /// What is wrong with its value.
        problem: String,
    },
}

/// Why an index produced no episode.
#[derive(Debug, thiserror::Error)]
pub enum AttemptError {
    /// The env failed during an attempt (physics, configuration).
    #[error(transparent)]
    Env(#[from] EnvError),
    /// Every attempt at the index failed; the order's quota cannot be met.
    #[error("order {order} (row {row}) failed all {attempts} attempts; reasons: {reasons:?}")]
    Exhausted {
        /// The order's label.
        order: String,
        /// Its row of `TELEOP_ORDERS`.
        row: usize,
        /// Attempts made.
        attempts: u32,
        /// How many attempts failed for each reason.
        reasons: BTreeMap<String, usize>,
    },
}

/// The result of one attempt at an index.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AttemptOutcome {
    /// Row of [`TELEOP_ORDERS`].
    pub order: usize,
    /// Subtasks credited, in order, before the attempt ended.
    pub completed: usize,
    /// Env steps the attempt ran.
    pub steps: usize,
    /// All four subtasks were credited in order.
    pub success: bool,
    /// Why a failed attempt stopped.
    pub reason: String,
}

/// One executed attempt with its per-step IK solutions (for auditing the limits).
pub struct Rollout {
    /// The recorded episode (obs, actions, physics state per step).
    pub episode: Episode,
    /// Per step, the IK solution with the velocity bounds it enforced.
    pub ik_steps: Vec<IkStep>,
    /// Per step: whether it belongs to a subtask's stroke, and whether the operator let go
    /// of the stroke there (see [`TeleopStyle::follow_through`]).
    pub strokes: Vec<(bool, bool)>,
    /// How the attempt went.
    pub outcome: AttemptOutcome,
}

/// Produces kitchen trajectories by index.
pub struct KitchenSource {
    config: KitchenDataConfig,
    model: Arc<Model>,
    ik: DiffIk,
}

/// Attempt streams per index: attempt `a` at index `i` draws from stream `i · STREAMS + a`.
const STREAMS: u64 = 1 << 16;

const LAYOUT: StepLayout = StepLayout {
    obs_dim: OBS_DIM,
    action_dim: 9,
    nq: QPOS_DIM,
    nv: QPOS_DIM - 1,
};

impl KitchenSource {
    /// A source for `config`: checks it, compiles the kitchen and builds the IK on the Panda chain
    /// placed at MuJoCo's arm base, within the env's position bounds.
    pub fn new(config: KitchenDataConfig) -> Result<Self, KitchenDataError> {
        config.validate()?;
        let model = kitchen_scene_model(config.env.scene).map_err(EnvError::from)?;
        let urdf = kitchen_urdf_path();
        let mut chain = Chain::from_urdf(&urdf, "panda0_link0", "end_effector")?;
        // Place the chain where MuJoCo puts the arm base.
        let env = KitchenEnv::with_model(model.clone(), KitchenTask::mixed(), config.env.clone())?;
        let scene = env.scene();
        let base = scene.ids.arm_base;
        let [x, y, z] = scene.data.xpos()[base];
        let [w, qx, qy, qz] = scene.data.xquat()[base];
        chain.base = nalgebra::Isometry3::from_parts(
            nalgebra::Translation3::new(x, y, z),
            nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(w, qx, qy, qz)),
        );
        let mut ik = DiffIk::new(chain, IkConfig::default());
        // The env clips position targets to franka_config's bounds: plan inside them too.
        for (b, [lo, hi]) in ik.bounds.iter_mut().zip(POS_BOUND) {
            b.lower = b.lower.max(lo);
            b.upper = b.upper.min(hi);
        }
        Ok(KitchenSource { config, model, ik })
    }

    /// Row of [`TELEOP_ORDERS`] for `index`: each block of 24 consecutive indices holds
    /// every order once, shuffled per block by the seed.
    pub fn order_row(&self, index: u64) -> usize {
        let n = TELEOP_ORDERS.len() as u64;
        let mut block: Vec<usize> = (0..TELEOP_ORDERS.len()).collect();
        block.shuffle(&mut rng::stream(
            self.config.seed,
            "kitchen-data-orders",
            index / n,
        ));
        block[(index % n) as usize]
    }

    /// The differential IK the operator plans with.
    pub fn ik(&self) -> &DiffIk {
        &self.ik
    }

    /// Executes attempt `attempt` at `index` in the MuJoCo kitchen.
    pub fn rollout(&self, index: u64, attempt: u32) -> Result<Rollout, EnvError> {
        let cfg = &self.config;
        let row = self.order_row(index);
        let order = TELEOP_ORDERS[row].0.to_vec();
        let task = KitchenTask(order.clone());
        let stream = index * STREAMS + attempt as u64;
        let mut rng = rng::stream(cfg.seed, "kitchen-data", stream);
        let mut env = KitchenEnv::with_model(self.model.clone(), task.clone(), cfg.env.clone())?;
        let mut teleop = KitchenTeleop::new(
            &self.ik,
            order,
            cfg.teleop.clone(),
            rng::stream(cfg.seed, "kitchen-data-teleop", stream),
        );
        let (mut obs, _) = env.reset(Some(rng.random()))?;
        let meta = EpisodeMeta {
            index,
            env: "kitchen".into(),
            task: task.label(),
            seed: cfg.seed,
            generator: self.generator_name().into(),
            steps: 0,
            subtask_completions: Vec::new(),
            extra: BTreeMap::new(),
            final_obs: Vec::new(),
        };
        let mut episode = Episode::new(meta, LAYOUT);
        let mut ik_steps = Vec::new();
        let mut strokes = Vec::new();
        let mut reason = String::new();
        let mut success = false;
        loop {
            let ts = match teleop.act(env.scene(), &obs[..9]) {
                Ok(Some(ts)) => ts,
                Ok(None) => {
                    reason = "script ended before the last subtask was credited".into();
                    break;
                }
                Err(e) => {
                    reason = e.to_string();
                    break;
                }
            };
            let qpos = env.scene().qpos().to_vec();
            let qvel = env.scene().data.qvel().to_vec();
            let step = match env.step(&ts.action) {
                Ok(s) => s,
                Err(e) => {
                    reason = e.to_string();
                    break;
                }
            };
            episode.push(
                &obs,
                &ts.action,
                step.reward,
                step.terminated,
                step.truncated,
                &qpos,
                &qvel,
            );
            strokes.push((ts.stroke, ts.let_go));
            ik_steps.push(ts.ik);
            episode.meta.final_obs.clone_from(&step.obs);
            if step.terminated {
                success = true;
                break;
            }
            if step.truncated {
                reason = "horizon reached".into();
                break;
            }
            if ts.script_end && env.completed().len() <= ts.subtask {
                reason = format!(
                    "{} not credited at the end of its script",
                    task.0[ts.subtask].name()
                );
                break;
            }
            obs = step.obs;
        }
        let completed = env.completed().len();
        episode.meta.steps = episode.len();
        episode.meta.subtask_completions = env
            .completed()
            .iter()
            .map(|(n, t)| (n.to_string(), *t))
            .collect();
        episode
            .meta
            .extra
            .insert("order_row".into(), row.to_string());
        episode
            .meta
            .extra
            .insert("attempt".into(), attempt.to_string());
        episode
            .meta
            .extra
            .insert("speed".into(), format!("{:.4}", teleop.speed()));
        let mut budget: TimeBudget = BTreeMap::new();
        for ((s, kind), n) in teleop.time_budget() {
            *budget
                .entry(s.name().to_string())
                .or_default()
                .entry(kind.to_string())
                .or_default() += n;
        }
        episode.meta.extra.insert(
            "time_budget".into(),
            serde_json::to_string(&budget).expect("budget serialises"),
        );
        Ok(Rollout {
            outcome: AttemptOutcome {
                order: row,
                completed,
                steps: episode.len(),
                success,
                reason,
            },
            episode,
            ik_steps,
            strokes,
        })
    }

    /// Attempts at `index` up to the first success (the failed ones ride in its metadata);
    /// an error naming the order if all `max_attempts` fail.
    fn attempts(&self, index: u64) -> Result<Episode, AttemptError> {
        let mut failed = Vec::new();
        for attempt in 0..self.config.max_attempts {
            let r = self.rollout(index, attempt)?;
            if r.outcome.success {
                let mut ep = r.episode;
                let text = serde_json::to_string(&failed).expect("outcomes serialise");
                ep.meta.extra.insert("failed_attempts".into(), text);
                return Ok(ep);
            }
            failed.push(r.outcome);
        }
        let row = self.order_row(index);
        let mut reasons: BTreeMap<String, usize> = BTreeMap::new();
        for o in failed {
            *reasons.entry(o.reason).or_default() += 1;
        }
        Err(AttemptError::Exhausted {
            order: order_label(row),
            row,
            attempts: self.config.max_attempts,
            reasons,
        })
    }
}

/// Steps per subtask and kind of move (see [`KitchenTeleop::time_budget`]).
pub type TimeBudget = BTreeMap<String, BTreeMap<String, usize>>;

impl EpisodeSource for KitchenSource {
    type Config = KitchenDataConfig;
    type Error = AttemptError;

    fn env_name(&self) -> &str {
        "kitchen"
    }
    fn generator_name(&self) -> &str {
        "ik-teleop"
    }
    fn config(&self) -> &KitchenDataConfig {
        &self.config
    }
    fn layout(&self) -> StepLayout {
        LAYOUT
    }

    fn episode(&self, index: u64) -> Result<Option<Episode>, AttemptError> {
        self.attempts(index).map(Some)
    }
    fn physics(&self) -> Option<String> {
        Some(crate::env::physics_digest(&self.model))
    }
}

/// Generates (or resumes) the kitchen dataset in `dir` on `threads` worker threads (None:
/// rayon's default), then writes `stats.json` beside the manifest.
pub fn generate_kitchen(
    dir: &Path,
    config: KitchenDataConfig,
    threads: Option<usize>,
) -> Result<KitchenSummary, KitchenDataError> {
    let start = std::time::Instant::now();
    let mut pool = rayon::ThreadPoolBuilder::new();
    if let Some(n) = threads {
        pool = pool.num_threads(n);
    }
    let pool = pool.build()?;
    let episodes = config.episodes;
    let source = KitchenSource::new(config)?;
    let target = Target {
        transitions: None,
        episodes: Some(episodes),
        shard_size: source.config.shard_size,
        // Every index succeeds or is an error.
        max_indices: episodes as u64,
    };
    let summary = pool.install(|| generate(dir, &source, target))?;
    let dataset = Dataset::load(dir)?;
    let result = stats::summarise(dir, &dataset, summary, source.config.env.scene, start)?;
    let path = dir.join("stats.json");
    let text = serde_json::to_string_pretty(&result).expect("summary serialises");
    if let Err(source) = std::fs::write(&path, text) {
        return Err(KitchenDataError::Write { path, source });
    }
    Ok(result)
}
