//! The ant maze's low-level controller: a goal-reaching ant policy trained with our SAC in open
//! space (`env::maze::AntReachEnv`), as D4RL's antmaze data policy was; the waypoint planner
//! drives it through the maze (`simpl expert --env ant`, `simpl data ant`).
//!
//! Training runs as rlkit's batch loop does (D4RL's controller was an rlkit SAC): collect one
//! episode with the current policy (uniform random actions for the first `random_episodes`),
//! then take `updates_per_step` gradient steps per collected transition. Each episode draws
//! its reset, exploration and update noise from its own streams (seed, purpose, episode), so a
//! run resumed from a checkpoint continues exactly. The artefact is the policy alone
//! (`controller.safetensors`); its evaluation (`evaluation.json`) reaches random targets with
//! the mean action.

use serde::{Deserialize, Serialize};

use crate::config::InvalidField;
use crate::env::EnvError;
use crate::env::maze::AntReachTask;
use crate::nn::checkpoint::CheckpointError;
use crate::resumable::{ResumeError, RunConfig};
use crate::rl::SacConfig;

mod artefact;
mod evaluate;
mod train;

pub use artefact::{AntController, CONTROLLER_FILE, CONTROLLER_KIND, ControllerGait};
pub use evaluate::{ControllerEvaluation, EVALUATION_FILE, EvalEpisode, evaluate_controller};
pub use train::{ControllerRow, train_ant_controller};

/// Why the controller could not be trained, loaded or evaluated.
#[derive(Debug, thiserror::Error)]
pub enum ControllerError {
    /// A setting is out of range.
    #[error("ant controller config: {0}")]
    Config(#[from] InvalidField),
    /// The environment could not be built or stepped.
    #[error(transparent)]
    Env(#[from] EnvError),
    /// The run directory could not be opened, resumed or saved to.
    #[error(transparent)]
    Run(#[from] ResumeError),
    /// The artefact could not be read or written.
    #[error(transparent)]
    Checkpoint(#[from] CheckpointError),
    /// The artefact's metadata does not describe a controller.
    #[error("{path}: {message}")]
    NotAController {
        /// The file read.
        path: std::path::PathBuf,
        /// What was wrong.
        message: String,
    },
    /// A result file could not be written.
    #[error("writing {path}: {source}")]
    Io {
        /// The file.
        path: std::path::PathBuf,
        /// The cause.
        #[source]
        source: std::io::Error,
    },
    /// The stage clock could not be kept.
    #[error(transparent)]
    Timing(#[from] crate::experiment::timing::TimingError),
    /// The training curve could not be drawn.
    #[error(transparent)]
    Plot(#[from] crate::plot::PlotError),
}

/// The controller's training settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct AntControllerConfig {
    /// The goal-reaching task it learns.
    pub task: AntReachTask,
    /// SAC's settings.
    pub sac: SacConfig,
    /// Training episodes (the run's length; a finished run can be extended).
    pub episodes: usize,
    /// Leading episodes of uniform random actions that fill the replay buffer.
    pub random_episodes: usize,
    /// Gradient steps per collected transition.
    pub updates_per_step: f64,
    /// Replay capacity in transitions.
    pub replay_capacity: usize,
    /// Episodes between checkpoints.
    pub checkpoint_every: usize,
    /// Episodes between evaluations during training (0: only at the end).
    pub eval_every: usize,
    /// Targets per evaluation during training.
    pub eval_targets: usize,
    /// Targets of the final evaluation.
    pub final_eval_targets: usize,
}

impl Default for AntControllerConfig {
    fn default() -> Self {
        AntControllerConfig {
            task: AntReachTask::default(),
            sac: SacConfig {
                hidden: vec![256, 256],
                ..SacConfig::default()
            },
            episodes: 600,
            random_episodes: 10,
            updates_per_step: 1.0,
            replay_capacity: 1_000_000,
            checkpoint_every: 10,
            eval_every: 50,
            eval_targets: 20,
            final_eval_targets: 100,
        }
    }
}

impl AntControllerConfig {
    /// Checks every setting; an error names the field.
    pub fn validate(&self) -> Result<(), InvalidField> {
        self.task.validate().map_err(|e| e.within("task"))?;
        self.sac.validate().map_err(|e| e.within("sac"))?;
        if self.episodes == 0 {
            return Err(InvalidField::new("episodes", "must be at least 1"));
        }
        if !(self.updates_per_step.is_finite() && self.updates_per_step >= 0.0) {
            return Err(InvalidField::new(
                "updates_per_step",
                format!("{} is negative", self.updates_per_step),
            ));
        }
        if self.replay_capacity < self.task.horizon {
            return Err(InvalidField::new(
                "replay_capacity",
                format!(
                    "{} holds less than one episode of {} steps",
                    self.replay_capacity, self.task.horizon
                ),
            ));
        }
        for (field, v) in [
            ("checkpoint_every", self.checkpoint_every),
            ("eval_targets", self.eval_targets),
            ("final_eval_targets", self.final_eval_targets),
        ] {
            if v == 0 {
                return Err(InvalidField::new(field, "must be at least 1"));
            }
        }
        Ok(())
    }
}

impl RunConfig for AntControllerConfig {
    const KIND: &'static str = "simpl-ant-controller/1";

    /// Everything but the length and the evaluation cadence, which change no learning.
    fn fingerprint(&self) -> String {
        let c = AntControllerConfig {
            episodes: 0,
            checkpoint_every: 0,
            eval_every: 0,
            eval_targets: 0,
            final_eval_targets: 0,
            ..self.clone()
        };
        serde_json::to_string(&c).expect("config serialises")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_bundled_config_spells_out_the_defaults() {
        let path = crate::experiment::preset::presets_dir().join("controllers/ant.toml");
        let text = std::fs::read_to_string(&path).unwrap();
        let config: AntControllerConfig = toml::from_str(&text).unwrap();
        assert_eq!(config, AntControllerConfig::default());
        config.validate().unwrap();
    }

    #[test]
    fn bad_settings_name_their_field() {
        let config = AntControllerConfig {
            replay_capacity: 10,
            ..AntControllerConfig::default()
        };
        let err = config.validate().unwrap_err().to_string();
        assert!(err.contains("replay_capacity"), "{err}");
        let config = AntControllerConfig {
            task: AntReachTask {
                success_radius: -1.0,
                ..AntReachTask::default()
            },
            ..AntControllerConfig::default()
        };
        let err = config.validate().unwrap_err().to_string();
        assert!(err.contains("task.success_radius"), "{err}");
    }
}
