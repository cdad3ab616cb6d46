//! BC+PEARL (the paper's meta-RL ablation): SiMPL's meta-training and target-task learning with
//! the skills replaced by raw actions and the skill prior by a behaviour-cloning policy from
//! the offline data (`skill::bc`). The BC policy's artefact is a flat skill artefact (horizon 1,
//! identity decoder), so the whole of `meta` runs on it unchanged: the residual policy
//! π(a | s, e) = N(μ_BC(s) + Δμ, σ(s, e)), the KL to the BC policy with its four auto-tuned
//! coefficients, the Set-Transformer task encoder over (s, a, r, d, s′) transitions.
//!
//! The training tasks, horizon and scene are `[meta]`'s; `[bc_pearl]` sets the schedule,
//! buffers and agent (its defaults are SiMPL's maze settings, as `[meta]`'s are). With K = 1
//! every low-level step is a transition, so the same reuse rate means ten times SiMPL's
//! gradient steps per episode on the maze.

use serde::{Deserialize, Serialize};

use crate::meta::{MetaConfig, SimplConfig};

/// BC+PEARL's meta-training settings (`[bc_pearl]` in a preset, `[bc_pearl.simpl]` for the
/// agent).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct BcPearlSettings {
    /// Meta-training epochs.
    pub epochs: usize,
    /// Per-task capacity of the encoder buffer, in transitions.
    pub enc_buffer: usize,
    /// Per-task capacity of the RL buffer, in transitions.
    pub buffer: usize,
    /// Each collected transition is used this many times by the updates (on average).
    pub reuse_rate: f64,
    /// Checkpoint every this many epochs.
    pub checkpoint_every: usize,
    /// Threads stepping the environments; 0 uses every core.
    pub threads: usize,
    /// The agent's networks, batches, contexts and KL coefficients.
    pub simpl: SimplConfig,
}

impl Default for BcPearlSettings {
    fn default() -> Self {
        BcPearlSettings::of(&MetaConfig::default())
    }
}

impl BcPearlSettings {
    /// The settings of a SiMPL meta-training config (its schedule, buffers and agent).
    pub fn of(meta: &MetaConfig) -> Self {
        BcPearlSettings {
            epochs: meta.epochs,
            enc_buffer: meta.enc_buffer,
            buffer: meta.buffer,
            reuse_rate: meta.reuse_rate,
            checkpoint_every: meta.checkpoint_every,
            threads: meta.threads,
            simpl: meta.simpl.clone(),
        }
    }

    /// The meta-training config BC+PEARL runs: `meta`'s training tasks, horizon and scene with
    /// these settings.
    pub fn meta_config(&self, meta: &MetaConfig) -> MetaConfig {
        MetaConfig {
            epochs: self.epochs,
            enc_buffer: self.enc_buffer,
            buffer: self.buffer,
            reuse_rate: self.reuse_rate,
            checkpoint_every: self.checkpoint_every,
            threads: self.threads,
            simpl: self.simpl.clone(),
            ..meta.clone()
        }
    }
}
