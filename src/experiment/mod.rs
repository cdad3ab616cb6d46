//! Runs: presets, the pipeline stages, run directories and reports.

pub mod ablation;
pub mod ant_controller;
pub mod ant_expert;
pub mod artefacts;
pub mod carry;
pub mod curves;
pub mod episode_rows;
pub mod evaluate;
pub mod expert;
pub mod few_episode;
pub mod fidelity;
pub mod pipeline;
pub mod preset;
pub mod run_dir;
pub mod skill_reconstruction;
pub mod skills;
pub mod subtask_report;
pub mod sweep;
pub mod target;
pub mod target_report;
pub mod targets;
pub mod task_lists;
pub mod timing;

pub use expert::{ExpertEpisode, ExpertError, ExpertReport, run_expert_stage};
pub use pipeline::run_pipeline;
pub use preset::{ExpertStage, Preset, PresetError, Stage};
pub use run_dir::RunDir;
