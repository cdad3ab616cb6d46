//! Runs: presets, the pipeline stages, run directories and reports.

pub mod expert;
pub mod fidelity;
pub mod plot;
pub mod preset;
pub mod run_dir;

pub use expert::{ExpertEpisode, ExpertReport, run_expert_stage};
pub use preset::{ExpertStage, Preset, PresetError};
pub use run_dir::RunDir;
