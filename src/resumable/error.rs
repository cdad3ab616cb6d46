//! Why a run directory cannot be opened, resumed or checkpointed.

use std::path::PathBuf;

use crate::nn::checkpoint::{CheckpointError, StateError};
use crate::table::TableError;

/// Why a run directory cannot be opened, resumed or checkpointed.
#[derive(Debug, thiserror::Error)]
pub enum ResumeError {
    /// The directory or its config file cannot be written.
    #[error("cannot write {path}: {source}")]
    Io {
        /// The file or directory.
        path: PathBuf,
        /// The I/O error.
        #[source]
        source: std::io::Error,
    },
    /// The config has a value TOML cannot hold (e.g. an integer above 2⁶³ − 1).
    #[error("cannot write the config to {path}: {source}")]
    Config {
        /// The config file.
        path: PathBuf,
        /// The serialiser's error.
        #[source]
        source: toml::ser::Error,
    },
    /// A run directory's `config.toml` is missing, unreadable, or not a run of this kind.
    #[error("{path}: {message}")]
    NotARun {
        /// The config file.
        path: PathBuf,
        /// What is wrong with it.
        message: String,
    },
    /// The checkpoint file cannot be read or written.
    #[error(transparent)]
    Checkpoint(#[from] CheckpointError),
    /// The checkpoint belongs to another run.
    #[error(
        "{path} was written by a run with another {what}; use another run directory (or the same {what})"
    )]
    Mismatch {
        /// The checkpoint.
        path: PathBuf,
        /// What differs: `kind`, `config` or `seed`.
        what: &'static str,
    },
    /// The checkpoint's state does not fit the run restoring it.
    #[error("{path}: {source}")]
    Corrupt {
        /// The checkpoint.
        path: PathBuf,
        /// What does not fit.
        #[source]
        source: StateError,
    },
    /// `metrics.csv` cannot be written.
    #[error(transparent)]
    Table(#[from] TableError),
    /// A sealed checkpoint (a finished run without its state) was asked to go on.
    #[error(
        "{path} is sealed: a finished run of {done} carried without its state, which cannot run on to {wanted}; run it from an unsealed checkpoint, or remove its directory to start it afresh"
    )]
    Sealed {
        /// The checkpoint.
        path: PathBuf,
        /// Rows the sealed run holds.
        done: usize,
        /// Rows asked for.
        wanted: usize,
    },
    /// A sealed run's networks were asked for (to film it, say): sealing dropped them.
    #[error(
        "{path} is sealed: a finished run carried without its networks; use the run it was carried from"
    )]
    SealedState {
        /// The checkpoint.
        path: PathBuf,
    },
    /// A sealed run's artefact is missing, and its state to write it again is gone.
    #[error(
        "{path} is sealed but its artefact {artefact} is missing; carry the artefact with the run, or remove its directory to start it afresh"
    )]
    SealedArtefact {
        /// The checkpoint.
        path: PathBuf,
        /// The missing artefact.
        artefact: PathBuf,
    },
}
