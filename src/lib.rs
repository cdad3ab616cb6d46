//! simpl: Skill-based Meta-Reinforcement Learning (SiMPL) on full MuJoCo physics.
//!
//! Layers, each importing only those before it: `mujoco` (the one unsafe boundary) →
//! `env` → `planner` → `experiment`.

pub mod data;
pub mod env;
pub mod experiment;
pub mod mujoco;
pub mod nn;
pub mod planner;
pub mod rl;
pub mod rng;
pub mod rollout;
pub mod skill;
