//! The environment API every algorithm is written against, shaped like gymnasium's.
//!
//! An `Env` is a physics scene plus a task (reset distribution, observation, reward,
//! termination). MuJoCo environments and the lightweight simulators implement the same
//! trait, so any policy runs on either and their fidelity can be compared.
#![warn(missing_docs)]

pub mod any;
mod episode;
pub mod kitchen;
pub mod light;
pub mod maze;
mod space;

pub use episode::{EpisodeClock, Outcome};
pub use space::BoxSpace;

use crate::mujoco::MujocoError;

/// Why an episode was cut short without reaching a terminal state.
#[derive(Debug, Clone, PartialEq)]
pub enum Truncation {
    /// The task's horizon was reached.
    TimeLimit,
    /// The physics engine reported a condition that makes further steps unreliable.
    Physics(String),
}

/// Side information of a step or reset.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Info {
    /// The task's success predicate at this step.
    pub success: bool,
    /// Distance to the goal, where the task has one.
    pub goal_distance: Option<f64>,
    /// Set when `truncated` is true: the reason.
    pub truncation: Option<Truncation>,
    /// Low-level steps taken in this episode so far.
    pub elapsed_steps: usize,
    /// Subtasks completed so far, with the step each completed at (kitchen).
    pub completed: Vec<(&'static str, usize)>,
}

/// The result of one `step`.
#[derive(Debug, Clone, PartialEq)]
pub struct Step {
    /// The observation after the step.
    pub obs: Vec<f64>,
    /// The task's reward for the step.
    pub reward: f64,
    /// The task reached a terminal state (its goal); the episode is over.
    pub terminated: bool,
    /// The episode was cut short (time limit or physics); `info.truncation` says why.
    pub truncated: bool,
    /// Side information of the step.
    pub info: Info,
}

impl Step {
    /// Whether the episode is over, by termination or truncation.
    pub fn done(&self) -> bool {
        self.terminated || self.truncated
    }
}

/// Whether a list name given in a preset or on the command line is a file path rather than a
/// bundled list's name: a `.csv` name or one with a directory part, so that a misspelt name is
/// an error rather than a missing file.
pub(crate) fn names_a_file(s: &str) -> bool {
    let csv = std::path::Path::new(s)
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("csv"));
    csv || s.contains(['/', '\\'])
}

/// Why a step or reset could not be carried out.
#[derive(Debug, thiserror::Error)]
pub enum EnvError {
    /// The action's width differs from the action space's.
    #[error("action has {found} values, the action space has {expected}")]
    ActionLength {
        /// The action space's width.
        expected: usize,
        /// The action's width.
        found: usize,
    },
    /// An action entry is NaN or infinite.
    #[error("action[{index}] is {value}: actions must be finite")]
    NonFiniteAction {
        /// Index of the first non-finite entry.
        index: usize,
        /// Its value.
        value: f64,
    },
    /// `step` was called after the episode terminated or was truncated.
    #[error("step called on a finished episode (terminated or truncated); call reset first")]
    EpisodeOver,
    /// `step` was called before the first `reset` (or after a task change).
    #[error("step called before reset")]
    NotReset,
    /// The physics became unstable or raised an engine error mid-episode; the episode is over.
    #[error("physics became invalid at step {step}: {source}")]
    Physics {
        /// Steps the episode had taken when it happened.
        step: usize,
        /// MuJoCo's error or instability warning.
        #[source]
        source: MujocoError,
    },
    /// The state went NaN or infinite although MuJoCo raised no warning.
    #[error("the state became non-finite at step {step} without a MuJoCo warning")]
    NonFiniteState {
        /// Steps the episode had taken when it was found.
        step: usize,
    },
    /// Building or resetting the MuJoCo model or state failed.
    #[error(transparent)]
    Mujoco(#[from] MujocoError),
    /// A kitchen scene's model could not be found or built.
    #[error(transparent)]
    Scene(#[from] kitchen::SceneError),
    /// The maze layout could not be parsed.
    #[error(transparent)]
    Layout(#[from] maze::LayoutError),
    /// A maze goal list could not be read.
    #[error(transparent)]
    Goals(#[from] maze::GoalsError),
    /// A kitchen task list could not be read.
    #[error(transparent)]
    KitchenTasks(#[from] kitchen::TaskFileError),
    /// A configuration value (horizon, task, thread pool, simulator parameter) is unusable; the
    /// message says which.
    #[error("invalid environment configuration: {0}")]
    Config(String),
}

/// The environment families a run can learn on (the SiMPL point maze, the kitchen, the ant maze).
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize, clap::ValueEnum,
)]
#[serde(rename_all = "kebab-case")]
pub enum EnvKind {
    /// The point maze (SiMPL's 20×20 maze, 2-D force actions).
    Maze,
    /// The Franka kitchen (9-dof arm, subtask sequences).
    Kitchen,
    /// The ant maze (D4RL's ant: 29-d observation, 8 torques; goals in 4 m cells).
    Ant,
}

impl EnvKind {
    /// A maze family (point or ant): goal tasks from goal lists at a maze site, scored by
    /// success. The ant maze follows the point maze's settings wherever the paper has none.
    pub fn is_maze_like(self) -> bool {
        matches!(self, EnvKind::Maze | EnvKind::Ant)
    }
}

/// A gymnasium-style environment: `reset` starts an episode, `step` advances it until it
/// terminates (the task is done) or is truncated (its time limit), and a seed fixes the whole
/// episode (`tests/env_contract.rs` holds every env to this).
pub trait Env: Send {
    /// The observation's bounds and width.
    fn observation_space(&self) -> &BoxSpace;
    /// The action's bounds and width.
    fn action_space(&self) -> &BoxSpace;
    /// Starts an episode. `Some(seed)` reseeds the environment's random stream; `None`
    /// continues it.
    fn reset(&mut self, seed: Option<u64>) -> Result<(Vec<f64>, Info), EnvError>;
    /// One control step; a wrong-length or non-finite action is an error and leaves the
    /// episode as it was.
    fn step(&mut self, action: &[f64]) -> Result<Step, EnvError>;
}

/// Rejects actions of the wrong length or with non-finite entries.
pub fn check_action(space: &BoxSpace, action: &[f64]) -> Result<(), EnvError> {
    if action.len() != space.dim() {
        return Err(EnvError::ActionLength {
            expected: space.dim(),
            found: action.len(),
        });
    }
    match action.iter().position(|a| !a.is_finite()) {
        Some(index) => Err(EnvError::NonFiniteAction {
            index,
            value: action[index],
        }),
        None => Ok(()),
    }
}

/// A digest of the physics `model` simulates: the first 16 hex digits of the SHA-256 of its
/// compiled binary form. Recorded beside the data a model produced, so data recorded under other
/// physics is told apart (any change to a geom, an inertia or an option changes it).
pub fn physics_digest(model: &crate::mujoco::Model) -> String {
    short_digest(&[&model.to_mjb()])
}

/// 16 hex digits of the SHA-256 of `parts` in order: the form of every physics digest.
pub(crate) fn short_digest(parts: &[&[u8]]) -> String {
    use sha2::{Digest, Sha256};
    let mut hash = Sha256::new();
    for part in parts {
        hash.update(part);
    }
    hash.finalize()[..8]
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}

#[cfg(test)]
mod digest_tests {
    use super::physics_digest;
    use crate::mujoco::Model;

    fn model(mass: f64) -> Model {
        Model::from_xml_str(&format!(
            r#"<mujoco><worldbody><body><freejoint/><geom size="0.1" mass="{mass}"/></body></worldbody></mujoco>"#
        ))
        .unwrap()
    }

    #[test]
    fn equal_models_share_a_digest_and_any_change_moves_it() {
        assert_eq!(physics_digest(&model(1.0)), physics_digest(&model(1.0)));
        assert_ne!(physics_digest(&model(1.0)), physics_digest(&model(1.001)));
    }
}
