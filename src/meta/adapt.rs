//! Phase 3, target-task learning (`simpl adapt`): conditioning episodes under e ~ p(e), the
//! task embedding e* = the posterior mean over all their high-level transitions, then
//! prior-regularised SAC with e* frozen, starting from the meta-trained policy and critics.

use std::rc::Rc;

use tch::Device;

use super::agent::SimplAgent;
use super::context::transitions_set;
use crate::rl::{PriorSac, PriorSacConfig, Transition};
use crate::skill::FrozenSkills;

/// e* = E[q(e | c)] with c every given transition pooled into one set. The mean, not a
/// sample: the embedding is frozen for the rest of the run.
pub fn task_embedding(agent: &SimplAgent, transitions: &[&Transition]) -> Vec<f32> {
    if transitions.is_empty() {
        // q(e | ∅) is the prior, whose mean is 0.
        return vec![0.0; agent.e_dim() as usize];
    }
    let q = agent.posterior(&transitions_set(transitions, agent.device()));
    Vec::<f32>::try_from(q.mean.flatten(0, -1).to_device(Device::Cpu)).expect("f32 embedding")
}

/// A meta-trained network that could not be copied into the fine-tuning agent.
#[derive(Debug, thiserror::Error)]
#[error("cannot copy the meta-trained {network} for fine-tuning: {source}")]
pub struct CopyError {
    /// Which network: `"policy"` or `"critics"`.
    pub network: &'static str,
    /// libtorch's error from the copy.
    #[source]
    pub source: tch::TchError,
}

/// The fine-tuning agent: policy and critics copied from the meta-trained ones (their input
/// is [s, e*]), α starting at the meta-trained posterior policy coefficient. The widths come
/// from the meta-trained agent, whatever `config.hidden` says.
pub fn fine_tune_agent(
    meta: &SimplAgent,
    skills: Rc<FrozenSkills>,
    config: &PriorSacConfig,
) -> Result<PriorSac, CopyError> {
    let config = PriorSacConfig {
        hidden: meta.config.hidden.clone(),
        alpha_init: meta.policy_post_reg.value(),
        ..config.clone()
    };
    let mut agent = PriorSac::new(skills, meta.config.e_dim, config, meta.device());
    let copy = |network: &'static str| move |source| CopyError { network, source };
    agent
        .policy
        .vs
        .copy(&meta.policy.vs)
        .map_err(copy("policy"))?;
    agent
        .critic
        .copy_from(&meta.critic)
        .map_err(copy("critics"))?;
    Ok(agent)
}

/// A transition with e* appended to both states, as the fine-tuning buffer stores them.
pub fn with_embedding(mut t: Transition, e: &[f32]) -> Transition {
    t.s.extend_from_slice(e);
    t.s2.extend_from_slice(e);
    t
}
