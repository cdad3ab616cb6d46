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
    pub policy: &'a VarStore,
    pub critic: &'a mut TwinCritic,
    pub policy_opt: &'a mut Adam,
    pub critic_opt: &'a mut Adam,
    pub alpha: &'a mut AutoCoef,
}

pub type AgentState = (Vec<(String, Tensor)>, BTreeMap<String, String>);

impl AgentParts<'_> {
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
    fn parts(&mut self) -> AgentParts<'_>;

    /// Weights, optimiser moments and α, for a resumable checkpoint.
    fn state(&mut self) -> AgentState {
        self.parts().save()
    }

    fn load_state(
        &mut self,
        t: &BTreeMap<String, Tensor>,
        meta: &BTreeMap<String, String>,
    ) -> Result<(), StateError> {
        self.parts().load(t, meta)
    }
}
