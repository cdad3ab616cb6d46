//! Checkpoint state shared by the SAC variants: policy weights, both critics (online and
//! target), both optimisers' moments, and the α coefficient.

use std::collections::BTreeMap;

use tch::Tensor;
use tch::nn::VarStore;

use super::coef::AutoCoef;
use super::critic::TwinCritic;
use crate::nn::Adam;
use crate::nn::checkpoint::{StateError, load_prefixed};

/// The parts of an actor-critic agent that a checkpoint holds.
pub struct AgentParts<'a> {
    /// The policy's weights.
    pub policy: &'a VarStore,
    /// Both critics, online and target.
    pub critic: &'a mut TwinCritic,
    /// The policy's optimiser.
    pub policy_opt: &'a mut Adam,
    /// The critics' optimiser.
    pub critic_opt: &'a mut Adam,
    /// SAC's entropy coefficient α.
    pub alpha: &'a mut AutoCoef,
}

/// A checkpointed agent: named tensors (weights and moments) and metadata (α as JSON).
pub type AgentState = (Vec<(String, Tensor)>, BTreeMap<String, String>);

impl AgentParts<'_> {
    /// The parts as checkpoint state: tensors under `policy/`, `critic/`, `policy_opt/` and
    /// `critic_opt/`, and α in the metadata.
    pub fn save(&self) -> AgentState {
        let mut t: Vec<(String, Tensor)> = self
            .policy
            .variables()
            .into_iter()
            .map(|(k, v)| (format!("policy/{k}"), v))
            .collect();
        t.extend(self.critic.state("critic"));
        t.extend(self.policy_opt.state_with_prefix("policy_opt"));
        t.extend(self.critic_opt.state_with_prefix("critic_opt"));
        let meta = BTreeMap::from([(
            "alpha".to_string(),
            serde_json::to_string(&*self.alpha).expect("alpha serialises"),
        )]);
        (t, meta)
    }

    /// Restores the state written by `save`; a missing or mis-shaped entry is an error naming it.
    pub fn load(
        &mut self,
        t: &BTreeMap<String, Tensor>,
        meta: &BTreeMap<String, String>,
    ) -> Result<(), StateError> {
        load_prefixed(self.policy, t, "policy")?;
        self.critic.load_state(t, "critic")?;
        self.policy_opt.load_state_with_prefix(t, "policy_opt")?;
        self.critic_opt.load_state_with_prefix(t, "critic_opt")?;
        *self.alpha = StateError::json(meta, "alpha")?;
        Ok(())
    }
}

/// An agent whose learning state a checkpoint holds: it only has to expose its parts.
pub trait Checkpointed {
    /// Mutable access to the parts a checkpoint holds.
    fn parts(&mut self) -> AgentParts<'_>;

    /// Weights, optimiser moments and α, for a resumable checkpoint.
    fn state(&mut self) -> AgentState {
        self.parts().save()
    }

    /// Restores the state written by `state`.
    fn load_state(
        &mut self,
        t: &BTreeMap<String, Tensor>,
        meta: &BTreeMap<String, String>,
    ) -> Result<(), StateError> {
        self.parts().load(t, meta)
    }
}
