//! The paper's comparison methods beyond SAC and SPiRL (which live in `rl` and run through the
//! target-task runner): PEARL's context encoder and agent.

pub mod pearl;

pub use pearl::{ContextEncoder, PearlAgent, PearlConfig, PearlStats, product_of_gaussians};
