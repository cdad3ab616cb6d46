//! Reinforcement learning: replay, twin critics, auto-tuned coefficients, SAC and
//! prior-regularised SAC over skills; REINFORCE and TRPO's step (BC+MAML).
#![warn(missing_docs)]

pub mod coef;
pub mod critic;
pub mod policy;
pub mod prior_sac;
pub mod reinforce;
pub mod replay;
pub mod sac;
pub mod state;
pub mod trpo;

pub use coef::AutoCoef;
pub use critic::TwinCritic;
pub use policy::{PriorResidualPolicy, TanhGaussianPolicy};
pub use prior_sac::{PriorSac, PriorSacConfig, UpdateStats};
pub use replay::{Batch, ReplayBuffer, Transition};
pub use sac::{Sac, SacConfig};
pub use state::{AgentParts, AgentState, Checkpointed};
