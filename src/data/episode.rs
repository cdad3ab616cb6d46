//! One recorded episode: per-step arrays (flat, row-major) and its metadata.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

/// Sizes of the per-step arrays; fixed for a whole dataset.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct StepLayout {
    pub obs_dim: usize,
    pub action_dim: usize,
    pub nq: usize,
    pub nv: usize,
}

/// Facts about one episode, stored beside its steps.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EpisodeMeta {
    /// The generator's episode index (its random stream), unique within a dataset.
    pub index: u64,
    pub env: String,
    /// The layout and goal, or the kitchen subtask order.
    pub task: String,
    pub seed: u64,
    pub generator: String,
    pub steps: usize,
    /// (subtask, step at which it completed), in completion order.
    #[serde(default)]
    pub subtask_completions: Vec<(String, usize)>,
    #[serde(default)]
    pub extra: BTreeMap<String, String>,
}

/// An episode of T steps: `obs[t]`, the action taken there, the reward received, whether the
/// step ended the episode at a goal (terminal) or at the time limit (timeout), and the
/// physics state (qpos, qvel) at `obs[t]`.
#[derive(Debug, Clone, PartialEq)]
pub struct Episode {
    pub meta: EpisodeMeta,
    pub layout: StepLayout,
    pub obs: Vec<f64>,
    pub actions: Vec<f64>,
    pub rewards: Vec<f64>,
    pub terminals: Vec<bool>,
    pub timeouts: Vec<bool>,
    pub qpos: Vec<f64>,
    pub qvel: Vec<f64>,
}

impl Episode {
    pub fn new(meta: EpisodeMeta, layout: StepLayout) -> Self {
        Episode {
            meta,
            layout,
            obs: Vec::new(),
            actions: Vec::new(),
            rewards: Vec::new(),
            terminals: Vec::new(),
            timeouts: Vec::new(),
            qpos: Vec::new(),
            qvel: Vec::new(),
        }
    }

    pub fn len(&self) -> usize {
        self.rewards.len()
    }

    pub fn is_empty(&self) -> bool {
        self.rewards.is_empty()
    }

    /// Appends one step; slice lengths must match the layout.
    #[allow(clippy::too_many_arguments)]
    pub fn push(
        &mut self,
        obs: &[f64],
        action: &[f64],
        reward: f64,
        terminal: bool,
        timeout: bool,
        qpos: &[f64],
        qvel: &[f64],
    ) {
        let l = self.layout;
        assert!(
            obs.len() == l.obs_dim
                && action.len() == l.action_dim
                && qpos.len() == l.nq
                && qvel.len() == l.nv,
            "step arrays do not match the episode layout {l:?}"
        );
        self.obs.extend_from_slice(obs);
        self.actions.extend_from_slice(action);
        self.rewards.push(reward);
        self.terminals.push(terminal);
        self.timeouts.push(timeout);
        self.qpos.extend_from_slice(qpos);
        self.qvel.extend_from_slice(qvel);
    }

    pub fn obs_at(&self, t: usize) -> &[f64] {
        &self.obs[t * self.layout.obs_dim..(t + 1) * self.layout.obs_dim]
    }

    pub fn action_at(&self, t: usize) -> &[f64] {
        &self.actions[t * self.layout.action_dim..(t + 1) * self.layout.action_dim]
    }

    pub fn qpos_at(&self, t: usize) -> &[f64] {
        &self.qpos[t * self.layout.nq..(t + 1) * self.layout.nq]
    }

    pub fn qvel_at(&self, t: usize) -> &[f64] {
        &self.qvel[t * self.layout.nv..(t + 1) * self.layout.nv]
    }
}
