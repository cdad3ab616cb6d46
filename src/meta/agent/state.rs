//! The agent's learning state as named tensors and metadata: what a phase-2 checkpoint and
//! the phase-2 artefact hold, and how an agent is rebuilt from them.

use std::collections::BTreeMap;
use std::rc::Rc;

use serde::Deserialize;
use tch::nn::VarStore;
use tch::{Device, Tensor};

use super::SimplAgent;
use crate::meta::config::SimplConfig;
use crate::nn::checkpoint::{StateError, load_prefixed};
use crate::nn::seeding::seeded;
use crate::rl::AutoCoef;
use crate::skill::FrozenSkills;

/// The coefficients as a checkpoint's `coefficients` entry holds them.
#[derive(Deserialize)]
struct StoredCoefficients {
    enc_prior_reg: AutoCoef,
    enc_post_reg: Vec<AutoCoef>,
    policy_prior_reg: AutoCoef,
    policy_post_reg: AutoCoef,
}

impl SimplAgent {
    /// Every learning state (weights, optimiser moments, coefficients) as named tensors and
    /// metadata, for checkpoints and the phase-2 artefact.
    pub fn state(&self) -> (Vec<(String, Tensor)>, BTreeMap<String, String>) {
        let vars = |vs: &VarStore, prefix: &str| -> Vec<(String, Tensor)> {
            vs.variables()
                .into_iter()
                .map(|(k, v)| (format!("{prefix}/{k}"), v))
                .collect()
        };
        let mut t = vars(&self.policy.vs, "policy");
        t.extend(vars(&self.encoder_vs, "encoder"));
        t.extend(self.critic.state("critic"));
        t.extend(self.policy_opt.state_with_prefix("policy_opt"));
        t.extend(self.critic_opt.state_with_prefix("critic_opt"));
        t.extend(self.encoder_opt.state_with_prefix("encoder_opt"));
        let coefs = serde_json::json!({
            "enc_prior_reg": self.enc_prior_reg,
            "enc_post_reg": self.enc_post_reg,
            "policy_prior_reg": self.policy_prior_reg,
            "policy_post_reg": self.policy_post_reg,
        });
        let meta = BTreeMap::from([
            ("coefficients".to_string(), coefs.to_string()),
            (
                "simpl_config".to_string(),
                serde_json::to_string(&self.config).expect("config serialises"),
            ),
            ("tasks".to_string(), self.enc_post_reg.len().to_string()),
            ("state_dim".to_string(), self.state_dim.to_string()),
        ]);
        (t, meta)
    }

    /// Restores `state`; every tensor and field must be present and of the right shape.
    pub fn load_state(
        &mut self,
        t: &BTreeMap<String, Tensor>,
        meta: &BTreeMap<String, String>,
    ) -> Result<(), StateError> {
        load_prefixed(&self.policy.vs, t, "policy")?;
        load_prefixed(&self.encoder_vs, t, "encoder")?;
        self.critic.load_state(t, "critic")?;
        self.policy_opt.load_state_with_prefix(t, "policy_opt")?;
        self.critic_opt.load_state_with_prefix(t, "critic_opt")?;
        self.encoder_opt.load_state_with_prefix(t, "encoder_opt")?;
        let coefs: StoredCoefficients = StateError::json(meta, "coefficients")?;
        if coefs.enc_post_reg.len() != self.enc_post_reg.len() {
            return Err(StateError::Inconsistent {
                key: "coefficients".into(),
                problem: format!(
                    "{} per-task coefficients stored, the agent has {} tasks",
                    coefs.enc_post_reg.len(),
                    self.enc_post_reg.len()
                ),
            });
        }
        self.enc_post_reg = coefs.enc_post_reg;
        self.enc_prior_reg = coefs.enc_prior_reg;
        self.policy_prior_reg = coefs.policy_prior_reg;
        self.policy_post_reg = coefs.policy_post_reg;
        Ok(())
    }

    /// Rebuilds a meta-trained agent from its artefact (`state` written to safetensors).
    pub fn from_artefact(
        skills: Rc<FrozenSkills>,
        t: &BTreeMap<String, Tensor>,
        meta: &BTreeMap<String, String>,
        device: Device,
    ) -> Result<Self, StateError> {
        let config: SimplConfig = StateError::json(meta, "simpl_config")?;
        let tasks: usize = StateError::json(meta, "tasks")?;
        // The fresh weights are overwritten below, but their draws come from libtorch's
        // process-wide generator: made under `seeded`'s lock so they never land between the
        // draws of a network another thread is initialising (runs side by side).
        let mut agent = seeded(0, || SimplAgent::new(skills, tasks, config, device));
        agent.load_state(t, meta)?;
        Ok(agent)
    }
}
