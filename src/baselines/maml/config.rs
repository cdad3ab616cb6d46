//! BC+MAML's settings (`[bc_maml]` in a preset) and the run config of its meta-training.

use serde::{Deserialize, Serialize};

use super::super::pearl_meta::TrainingTasks;
use crate::config::InvalidField;
use crate::resumable::RunConfig;
use crate::rl::trpo::TrpoConfig;

/// The adaptation both phases share: how the policy learns from a batch of its own episodes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct AdaptationConfig {
    /// Episodes per task behind each REINFORCE step (MAML's `fast_batch_size`: 20 on its point
    /// task of 100 steps; a maze episode is 2000).
    pub fast_batch: usize,
    /// α, the REINFORCE step's size (MAML: 0.5 on its normalised point task). On the maze the
    /// BC policy's σ is small and positions are unnormalised (up to 20): a step of 0.1 moved the
    /// policy by KL ≈ 5000 nats, one of 0.001 by ≈ 0.2.
    pub fast_lr: f64,
    /// γ of the returns (rllab's default 0.99).
    pub gamma: f64,
    /// β of the reward shaping r − β·KL(π(· | s) ‖ π_BC(· | s)): the BC policy's constraint.
    pub kl_coef: f64,
}

impl Default for AdaptationConfig {
    fn default() -> Self {
        AdaptationConfig {
            fast_batch: 20,
            fast_lr: 1e-3,
            gamma: 0.99,
            kl_coef: 1e-3,
        }
    }
}

impl AdaptationConfig {
    /// Rejects values the adaptation cannot run with, naming the field.
    pub fn validate(&self) -> Result<(), InvalidField> {
        // Each (step, round) keys its own random streams as step·1024 + round.
        if self.fast_batch == 0 || self.fast_batch > 1024 {
            return Err(InvalidField::new("fast_batch", "must lie in 1..=1024"));
        }
        if !(self.fast_lr.is_finite() && self.fast_lr > 0.0) {
            return Err(InvalidField::new("fast_lr", "must be positive"));
        }
        if !(self.gamma > 0.0 && self.gamma <= 1.0) {
            return Err(InvalidField::new("gamma", "must lie in (0, 1]"));
        }
        if !(self.kl_coef.is_finite() && self.kl_coef >= 0.0) {
            return Err(InvalidField::new("kl_coef", "must be 0 or more"));
        }
        Ok(())
    }
}

/// BC+MAML's meta-training schedule, policy and outer step (`[bc_maml]`, with
/// `[bc_maml.adaptation]` and `[bc_maml.trpo]`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct BcMamlSettings {
    /// Outer (TRPO) steps.
    pub iterations: usize,
    /// Training tasks per outer step, drawn without replacement (MAML: 40 on its point task).
    pub meta_batch: usize,
    /// Hidden widths of the residual MLP over the BC policy (MAML: 100, 100).
    pub hidden: Vec<i64>,
    /// The inner step, and the target tasks' learning.
    pub adaptation: AdaptationConfig,
    /// The outer step.
    pub trpo: TrpoConfig,
    /// Checkpoint (and write the metrics and plots) every this many outer steps.
    pub checkpoint_every: usize,
    /// Threads stepping the environments; 0 uses every core.
    pub threads: usize,
}

impl Default for BcMamlSettings {
    fn default() -> Self {
        BcMamlSettings {
            iterations: 500,
            meta_batch: 40,
            hidden: vec![100, 100],
            adaptation: AdaptationConfig::default(),
            trpo: TrpoConfig::default(),
            checkpoint_every: 5,
            threads: 0,
        }
    }
}

impl BcMamlSettings {
    /// Rejects values meta-training cannot run with, naming the field.
    pub fn validate(&self) -> Result<(), InvalidField> {
        self.adaptation
            .validate()
            .map_err(|e| e.within("adaptation"))?;
        self.trpo.validate().map_err(|e| e.within("trpo"))?;
        for (field, n) in [
            ("iterations", self.iterations),
            ("meta_batch", self.meta_batch),
            ("checkpoint_every", self.checkpoint_every),
        ] {
            if n == 0 {
                return Err(InvalidField::new(field, "must be at least 1"));
            }
        }
        if self.hidden.is_empty() || self.hidden.iter().any(|&h| h < 1) {
            return Err(InvalidField::new("hidden", "must list positive widths"));
        }
        Ok(())
    }
}

/// A BC+MAML meta-training run's config: the training tasks, the settings, and the BC policy's
/// artefact it starts from (its sha256, so another BC policy cannot resume the run).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BcMamlConfig {
    /// SiMPL's training tasks.
    pub training: TrainingTasks,
    /// Schedule, policy and steps.
    pub settings: BcMamlSettings,
    /// sha256 of the BC policy's artefact.
    pub bc_sha256: String,
}

impl RunConfig for BcMamlConfig {
    const KIND: &'static str = "bc-maml-meta-training/1";

    /// Everything but `iterations` and `threads`.
    fn fingerprint(&self) -> String {
        let mut c = self.clone();
        c.settings.iterations = 0;
        c.settings.threads = 0;
        serde_json::to_string(&c).expect("config serialises")
    }
}
