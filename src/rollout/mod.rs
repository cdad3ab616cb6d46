//! Rollouts: hierarchical (a skill every K steps, decoded by the frozen skill decoder) over
//! many environments in lockstep, with network inference batched across them and the
//! environments stepped in parallel; and flat rollouts for the raw-action baselines, one
//! environment at a time or many in lockstep.
#![warn(missing_docs)]

mod flat;
mod hierarchical;

pub use flat::{flat_episode, flat_episodes};
pub use hierarchical::{
    HlEpisode, RolloutWorker, hierarchical_episodes, parallel_hierarchical_episodes,
};
