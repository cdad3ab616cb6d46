//! simpl: Skill-based Meta-Reinforcement Learning (SiMPL) on full MuJoCo physics.
//!
//! Layers, each importing only those before it: `malloc` (the C allocator's settings) →
//! `numerics` (the networks' floating-point code paths) → `startup` (both set by re-executing) → `files`
//! (file-system calls with clear errors) →
//! `config` (the invalid-field error) → `table`
//! (CSV from any row type, the trailing mean) → `rng` (seeded streams) → `mujoco` (the FFI
//! boundary, the one module allowed `unsafe_code`) → `env` → `planner` → `data` → `plot`
//! (figures; reads only the maze layout) → `video` (rendered frames to PNG, GIF, MP4) → `nn` → `resumable` (the run skeleton: config file,
//! fingerprint, checkpointed rows) → `skill` → `rl` → `rollout` → `meta` → `baselines` (the paper's other comparison methods) → `experiment`.
//! `tests/layers.rs` checks the order.
#![deny(unsafe_code)]
#![warn(missing_docs)]

pub mod baselines;
pub mod config;
pub mod data;
pub mod env;
pub mod experiment;
pub mod files;
pub mod malloc;
pub mod meta;
pub mod mujoco;
pub mod nn;
pub mod numerics;
pub mod planner;
pub mod plot;
pub mod resumable;
pub mod rl;
pub mod rng;
pub mod rollout;
pub mod skill;
pub mod startup;
pub mod table;
pub mod video;
