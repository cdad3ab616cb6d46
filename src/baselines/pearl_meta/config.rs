//! PEARL meta-training's settings: the training tasks it shares with SiMPL, its schedule and
//! buffers, and the run config that fingerprints them.

use serde::{Deserialize, Serialize};

use super::super::pearl::PearlConfig;
use crate::config::InvalidField;
use crate::env::any::{AnyEnv, TaskSpec, build_envs};
use crate::env::kitchen::{KitchenSceneKind, KitchenTaskSet};
use crate::env::maze::{GoalSet, MazeSite};
use crate::env::{EnvError, EnvKind};
use crate::meta::MetaConfig;
use crate::resumable::RunConfig;

/// The training tasks a meta-trained baseline shares with SiMPL: `[meta]`'s environment,
/// goal or task list, maze site (layout, start, simulator), horizon and scene.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrainingTasks {
    /// Maze or kitchen.
    pub env: EnvKind,
    /// The maze's training goals.
    pub goals: GoalSet,
    /// Where the maze's goals are (layout, start) and which simulator runs them; SiMPL's maze
    /// in MuJoCo is left out when written.
    #[serde(default, skip_serializing_if = "MazeSite::is_simpl")]
    pub maze: MazeSite,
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
            maze: meta.maze.clone(),
            tasks: meta.tasks.clone(),
            horizon: meta.horizon,
            kitchen_scene: meta.kitchen_scene,
        }
    }

    /// One environment per training task.
    pub fn envs(&self) -> Result<Vec<AnyEnv>, EnvError> {
        let specs = match self.env {
            EnvKind::Maze => TaskSpec::maze_goals_in(&self.goals, &self.maze)?,
            EnvKind::Kitchen => TaskSpec::kitchen_tasks(&self.tasks)?,
            EnvKind::Ant => {
                return Err(EnvError::Config(
                    "PEARL meta-training runs on the point maze and the kitchen, not yet the ant maze"
                        .into(),
                ));
            }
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
    /// Per-task capacity of the RL buffer, in transitions (oyster: 10⁶; 20,000 here, SiMPL's,
    /// so that a checkpoint of every task's buffer stays within a few hundred MB).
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
            buffer: 20_000,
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
