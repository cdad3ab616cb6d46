//! simpl: Skill-based Meta-Reinforcement Learning (SiMPL) on full MuJoCo physics.
//!
//! Layers, each importing only those before it: `mujoco` (the FFI boundary, the one module
//! allowed `unsafe_code`) → `env` → `planner` → `data` → `nn` → `skill` → `rl` → `rollout` →
//! `experiment`.
#![deny(unsafe_code)]

pub mod data;
pub mod env;
pub mod experiment;
pub mod meta;
pub mod mujoco;
pub mod nn;
pub mod planner;
pub mod rl;
pub mod rng;
pub mod rollout;
pub mod skill;
