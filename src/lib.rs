//! simpl: Skill-based Meta-Reinforcement Learning (SiMPL) on full MuJoCo physics.
//!
//! Layers, each importing only those before it: `config` (the invalid-field error) → `rng`
//! (seeded streams) → `mujoco` (the FFI boundary, the one module allowed `unsafe_code`) → `env`
//! → `planner` → `data` → `plot` (figures; reads only the maze layout) → `nn` → `skill` → `rl`
//! → `rollout` → `meta` → `experiment`. `tests/layers.rs` checks the order.
#![deny(unsafe_code)]

pub mod config;
pub mod data;
pub mod env;
pub mod experiment;
pub mod meta;
pub mod mujoco;
pub mod nn;
pub mod planner;
pub mod plot;
pub mod rl;
pub mod rng;
pub mod rollout;
pub mod skill;
