//! Offline datasets: episodes stored as MCAP, assembled into datasets of shards with a
//! manifest, K-step windows for skill training, and a D4RL-style export.
#![warn(missing_docs)]

pub mod ant;
mod dataset;
mod episode;
mod export;
mod generate;
pub mod kitchen;
pub mod maze;
mod schema;
mod store;
mod windows;

pub use dataset::{Damage, DataError, Dataset, MANIFEST, Manifest, ShardInfo};
pub use episode::{Episode, EpisodeMeta, StepLayout};
pub use export::{ExportError, export_npz};
pub use generate::{EpisodeSource, GenerateError, GenerateSummary, Target, generate};
pub use schema::{
    MAX_STEP_DIM, STEP_MESSAGE_ENCODING, STEP_SCHEMA, STEP_TOPIC, StepSchema, decode_step,
    encode_step, step_size,
};
pub use store::{EpisodeWriter, FileContents, StoreError, read_episodes};
pub use windows::{WindowBatch, Windows};
