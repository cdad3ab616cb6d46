//! One recorded episode: per-step arrays (flat, row-major) and its metadata.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

/// Sizes of the per-step arrays; fixed for a whole dataset.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct StepLayout {
    /// Observation width.
    pub obs_dim: usize,
    /// Action width.
    pub action_dim: usize,
    /// Width of the recorded qpos.
    pub nq: usize,
    /// Width of the recorded qvel.
    pub nv: usize,
}

/// Facts about one episode, stored beside its steps.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EpisodeMeta {
    /// The generator's episode index (its random stream), unique within a dataset.
    pub index: u64,
    /// The environment family (`maze`, `kitchen`).
    pub env: String,
    /// The layout and goal, or the kitchen subtask order.
    pub task: String,
    /// The dataset's seed (with `index`, it fixes the episode's random stream).
    pub seed: u64,
    /// The episode source that made it (`waypoint-expert`, `ik-teleop`).
    pub generator: String,
    /// Steps the episode ran.
    pub steps: usize,
    /// (subtask, step at which it completed), in completion order.
    #[serde(default)]
    pub subtask_completions: Vec<(String, usize)>,
    /// Source-specific facts (e.g. the maze goal as `goal_x`, `goal_y`).
    #[serde(default)]
    pub extra: BTreeMap<String, String>,
    /// The observation after the last step's action (obs_dim values), which the per-step arrays
    /// do not hold; empty in datasets recorded before it was kept (Minari's episodes need it).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub final_obs: Vec<f64>,
}

/// An episode of T steps: `obs[t]`, the action taken there, the reward received, whether the
/// step ended the episode at a goal (terminal) or at the time limit (timeout), and the
/// physics state (qpos, qvel) at `obs[t]`.
#[derive(Debug, Clone, PartialEq)]
pub struct Episode {
    /// The episode's metadata.
    pub meta: EpisodeMeta,
    /// Array sizes per step.
    pub layout: StepLayout,
    /// Observations, T × obs_dim.
    pub obs: Vec<f64>,
    /// Actions, T × action_dim.
    pub actions: Vec<f64>,
    /// Rewards, one per step.
    pub rewards: Vec<f64>,
    /// Per step, whether it ended the episode at the goal.
    pub terminals: Vec<bool>,
    /// Per step, whether it ended the episode at the time limit.
    pub timeouts: Vec<bool>,
    /// Physics positions at each observation, T × nq.
    pub qpos: Vec<f64>,
    /// Physics velocities at each observation, T × nv.
    pub qvel: Vec<f64>,
}

impl Episode {
    /// An empty episode of this layout.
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

    /// Steps recorded (T).
    pub fn len(&self) -> usize {
        self.rewards.len()
    }

    /// Whether no step is recorded.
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

    /// The observation at step `t`.
    pub fn obs_at(&self, t: usize) -> &[f64] {
        &self.obs[t * self.layout.obs_dim..(t + 1) * self.layout.obs_dim]
    }

    /// The action taken at step `t`.
    pub fn action_at(&self, t: usize) -> &[f64] {
        &self.actions[t * self.layout.action_dim..(t + 1) * self.layout.action_dim]
    }

    /// The qpos at step `t`.
    pub fn qpos_at(&self, t: usize) -> &[f64] {
        &self.qpos[t * self.layout.nq..(t + 1) * self.layout.nq]
    }

    /// The qvel at step `t`.
    pub fn qvel_at(&self, t: usize) -> &[f64] {
        &self.qvel[t * self.layout.nv..(t + 1) * self.layout.nv]
    }
}
