//! Why the reconstruction probe failed.

use std::path::PathBuf;

use crate::env::EnvError;
use crate::env::kitchen::{OBS_DIM, ROBOT_DOFS};

/// Why the reconstruction probe failed.
#[derive(Debug, thiserror::Error)]
pub enum ReconstructionError {
    /// The skill model is not a kitchen model.
    #[error(
        "skill reconstruction: the skill model reads {state}-d states and {action}-d actions, the kitchen's are {OBS_DIM} and {ROBOT_DOFS}"
    )]
    NotKitchenModel {
        /// The model's state width.
        state: usize,
        /// The model's action width.
        action: usize,
    },
    /// An episode's widths are not the skill model's.
    #[error(
        "skill reconstruction: episode {episode} has {obs}-d observations and {action}-d actions, the skill model {OBS_DIM} and {ROBOT_DOFS}"
    )]
    EpisodeWidths {
        /// The episode's index in the dataset.
        episode: u64,
        /// Its observation width.
        obs: usize,
        /// Its action width.
        action: usize,
    },
    /// An episode is shorter than one skill.
    #[error(
        "skill reconstruction: episode {episode} has {steps} steps, fewer than the skill horizon {horizon}"
    )]
    TooShort {
        /// The episode's index in the dataset.
        episode: u64,
        /// Its steps.
        steps: usize,
        /// The skill horizon K.
        horizon: usize,
    },
    /// An episode's task label names no kitchen subtask order.
    #[error(
        "skill reconstruction: episode {episode} has task {task:?}, not a kitchen subtask order"
    )]
    UnknownTask {
        /// The episode's index in the dataset.
        episode: u64,
        /// Its task label.
        task: String,
    },
    /// The dataset was recorded in physics neither kitchen scene has today.
    #[error(
        "skill reconstruction: {dataset} was recorded in physics {digest}, which neither kitchen scene has today (primitive {primitive}; mesh {mesh}); regenerate it"
    )]
    UnknownPhysics {
        /// The dataset's folder.
        dataset: PathBuf,
        /// The digest in its manifest.
        digest: String,
        /// The primitive scene's digest today.
        primitive: String,
        /// The mesh scene's digest today, or why it could not be built.
        mesh: String,
    },
    /// A kitchen environment could not be built or stepped.
    #[error(transparent)]
    Env(#[from] EnvError),
    /// The output folder or a file in it could not be written.
    #[error("cannot write {path}: {source}")]
    Io {
        /// The folder or file.
        path: PathBuf,
        /// The underlying I/O error.
        #[source]
        source: std::io::Error,
    },
}
