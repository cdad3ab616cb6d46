//! The kitchen environment with D4RL's control law and observation, and SiMPL's task
//! semantics.

use std::sync::Arc;

use rand::Rng as _;
use serde::{Deserialize, Serialize};

use super::scene::{KitchenScene, KitchenSceneKind, QPOS_DIM, ROBOT_DOFS, kitchen_scene_model};
use super::tasks::{Crediting, KitchenTask, Progress};
use crate::config::InvalidField;
use crate::env::{BoxSpace, Env, EnvError, EpisodeClock, Info, Step, check_action};
use crate::mujoco::Model;
use crate::rng::{self, Rng};

/// Physics steps per env step: 40 × 0.002 s = 0.08 s (12.5 Hz).
pub const FRAME_SKIP: usize = 40;
/// Seconds per env step (`FRAME_SKIP` × 0.002 s): the dt of D4RL's velocity-to-position law.
pub const CONTROL_DT: f64 = 0.08;
/// Actions in [−1, 1] map to joint velocities in ±2 rad/s (m/s for the fingers).
pub const ACTION_SCALE: f64 = 2.0;
/// Observation width: the 30-d (noisy) qpos, then the 30-d goal vector.
pub const OBS_DIM: usize = 60;

/// franka_config.xml's position bounds for the velocity-to-position-target law.
pub const POS_BOUND: [[f64; 2]; 9] = [
    [-2.9, 2.9],
    [-1.8, 1.8],
    [-2.9, 2.9],
    [-3.1, 0.0],
    [-2.9, 2.9],
    [0.0, 3.8],
    [-2.9, 2.9],
    [0.0, 0.04],
    [0.0, 0.04],
];

/// Per-dof observation noise amplitudes (franka_config.xml, entries 0-29).
pub fn noise_amplitude(dof: usize) -> f64 {
    match dof {
        0..=8 => 0.1,
        9..=10 => 0.005,
        11..=16 => 0.0005,
        17..=19 => 0.005,
        20..=22 => 0.1,
        23..=25 => 0.005,
        26..=28 => 0.1,
        _ => 0.005,
    }
}

/// D4RL's velocity interface: the servo targets for `action` from the observed robot qpos,
/// observed + 2·a·dt, clipped to the position bounds and then to the servos' ctrl range.
pub fn servo_targets(
    observed: &[f64],
    action: &[f64],
    ctrl_range: &[[f64; 2]],
) -> [f64; ROBOT_DOFS] {
    std::array::from_fn(|i| {
        let velocity = action[i].clamp(-1.0, 1.0) * ACTION_SCALE;
        let [lo, hi] = POS_BOUND[i];
        let [clo, chi] = ctrl_range[i];
        (observed[i] + velocity * CONTROL_DT)
            .clamp(lo, hi)
            .clamp(clo, chi)
    })
}

/// What the 30-d goal half of the observation shows.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum GoalVector {
    /// Always kitchen-mixed's goals (SiMPL: the observation does not reveal the task).
    #[default]
    KitchenMixed,
    /// The current task's subtask goals (D4RL).
    Task,
    /// Zeros.
    Zeros,
}

/// Settings of the kitchen environment; the defaults are SiMPL's.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct KitchenConfig {
    /// D4RL's uniform observation noise (ratio × per-dof amplitude).
    pub observation_noise: bool,
    /// Scale of that noise (D4RL: 0.1).
    pub noise_ratio: f64,
    /// What the goal half of the observation shows.
    pub goal_vector: GoalVector,
    /// How completed subtasks are credited.
    pub crediting: Crediting,
    /// Env steps before an episode is truncated (SiMPL: 280).
    pub horizon: usize,
    /// Which kitchen model is simulated (left out of configs when primitive, so configs
    /// written before the mesh scene existed keep their fingerprints).
    #[serde(skip_serializing_if = "KitchenSceneKind::is_primitive")]
    pub scene: KitchenSceneKind,
}

impl Default for KitchenConfig {
    fn default() -> Self {
        KitchenConfig {
            observation_noise: true,
            noise_ratio: 0.1,
            goal_vector: GoalVector::KitchenMixed,
            crediting: Crediting::Ordered,
            horizon: 280,
            scene: KitchenSceneKind::Primitive,
        }
    }
}

impl KitchenConfig {
    /// A non-finite or negative noise ratio, or a zero horizon, named.
    pub fn validate(&self) -> Result<(), InvalidField> {
        if !(self.noise_ratio.is_finite() && self.noise_ratio >= 0.0) {
            return Err(InvalidField::new(
                "noise_ratio",
                format!("must be finite and ≥ 0, got {}", self.noise_ratio),
            ));
        }
        if self.horizon == 0 {
            return Err(InvalidField::new("horizon", "must be at least 1 step"));
        }
        Ok(())
    }
}

fn goal_vector(kind: GoalVector, task: &KitchenTask) -> [f64; QPOS_DIM] {
    let mut g = [0.0; QPOS_DIM];
    let shown = match kind {
        GoalVector::KitchenMixed => KitchenTask::mixed(),
        GoalVector::Task => task.clone(),
        GoalVector::Zeros => KitchenTask(Vec::new()),
    };
    for s in shown.0 {
        for (&i, &v) in s.qpos_indices().iter().zip(s.goal()) {
            g[i] = v;
        }
    }
    g
}

/// The Franka kitchen as an `Env`: 9-d joint-velocity actions, the 60-d observation, and a reward
/// of 1 per subtask credited.
pub struct KitchenEnv {
    scene: KitchenScene,
    config: KitchenConfig,
    task: KitchenTask,
    progress: Progress,
    goal: [f64; QPOS_DIM],
    /// The last observed (noisy) robot qpos: D4RL integrates velocity actions from it.
    observed_robot: [f64; ROBOT_DOFS],
    ctrl_range: [[f64; 2]; ROBOT_DOFS],
    observation_space: BoxSpace,
    action_space: BoxSpace,
    rng: Rng,
    clock: EpisodeClock,
}

impl KitchenEnv {
    /// The kitchen for `task`, compiling its own model of `config.scene`; use `with_model` to
    /// share one.
    pub fn new(task: KitchenTask, config: KitchenConfig) -> Result<Self, EnvError> {
        Self::with_model(kitchen_scene_model(config.scene)?, task, config)
    }

    /// The kitchen for `task` on an already compiled model of `config.scene`; an empty task or
    /// a config `KitchenConfig::validate` refuses is a `Config` error.
    pub fn with_model(
        model: Arc<Model>,
        task: KitchenTask,
        config: KitchenConfig,
    ) -> Result<Self, EnvError> {
        if task.0.is_empty() {
            return Err(EnvError::Config(
                "a kitchen task needs at least one subtask".into(),
            ));
        }
        config
            .validate()
            .map_err(|e| EnvError::Config(format!("kitchen {e}")))?;
        let mut ctrl_range = [[0.0; 2]; ROBOT_DOFS];
        ctrl_range.copy_from_slice(&model.actuator_ctrlrange()[..ROBOT_DOFS]);
        let scene = KitchenScene::new(model, config.scene)?;
        Ok(KitchenEnv {
            progress: Progress::new(&task, config.crediting),
            goal: goal_vector(config.goal_vector, &task),
            observed_robot: [0.0; ROBOT_DOFS],
            ctrl_range,
            observation_space: BoxSpace::uniform(OBS_DIM, -8.0, 8.0),
            action_space: BoxSpace::uniform(ROBOT_DOFS, -1.0, 1.0),
            rng: rng::stream(0, "kitchen-noise", 0),
            clock: EpisodeClock::new(config.horizon)?,
            scene,
            config,
            task,
        })
    }

    /// The physics scene, for planners and probes that read the state.
    pub fn scene(&self) -> &KitchenScene {
        &self.scene
    }

    /// The subtask sequence being solved.
    pub fn task(&self) -> &KitchenTask {
        &self.task
    }

    /// Switches to another task; the next step needs a reset. An empty task is a `Config` error.
    pub fn set_task(&mut self, task: KitchenTask) -> Result<(), EnvError> {
        if task.0.is_empty() {
            return Err(EnvError::Config(
                "a kitchen task needs at least one subtask".into(),
            ));
        }
        self.goal = goal_vector(self.config.goal_vector, &task);
        self.task = task;
        self.clock.invalidate();
        Ok(())
    }

    /// Subtasks completed so far this episode, with the step each completed at.
    pub fn completed(&self) -> &[(&'static str, usize)] {
        self.progress.completed()
    }

    /// Starts an episode from a given 30-d qpos (zero velocity) instead of D4RL's init state,
    /// e.g. to replay or probe a recorded state.
    pub fn reset_to(&mut self, qpos: &[f64]) -> Result<(Vec<f64>, Info), EnvError> {
        if qpos.len() != QPOS_DIM || qpos.iter().any(|v| !v.is_finite()) {
            return Err(EnvError::Config(format!(
                "reset_to needs {QPOS_DIM} finite qpos values, got {}",
                qpos.len()
            )));
        }
        let nv = self.scene.data.qvel().len();
        self.scene.data.set_state(qpos, &vec![0.0; nv])?;
        self.progress = Progress::new(&self.task, self.config.crediting);
        self.clock.begin();
        let obs = self.observe();
        Ok((obs, self.info()))
    }

    /// [robot qpos, object qpos] with D4RL's noise, then the goal vector.
    fn observe(&mut self) -> Vec<f64> {
        let mut obs = Vec::with_capacity(OBS_DIM);
        let ratio = if self.config.observation_noise {
            self.config.noise_ratio
        } else {
            0.0
        };
        for (i, &q) in self.scene.qpos().iter().enumerate() {
            let noise = if ratio > 0.0 {
                self.rng.random_range(-1.0..=1.0) * ratio * noise_amplitude(i)
            } else {
                0.0
            };
            obs.push(q + noise);
        }
        self.observed_robot.copy_from_slice(&obs[..ROBOT_DOFS]);
        obs.extend_from_slice(&self.goal);
        obs
    }

    fn info(&self) -> Info {
        Info {
            success: self.progress.all_done(),
            goal_distance: None,
            truncation: None,
            elapsed_steps: self.clock.steps(),
            completed: self.progress.completed().to_vec(),
        }
    }
}

impl Env for KitchenEnv {
    fn observation_space(&self) -> &BoxSpace {
        &self.observation_space
    }

    fn action_space(&self) -> &BoxSpace {
        &self.action_space
    }

    fn reset(&mut self, seed: Option<u64>) -> Result<(Vec<f64>, Info), EnvError> {
        if let Some(seed) = seed {
            self.rng = rng::stream(seed, "kitchen-noise", 0);
        }
        self.scene.reset()?;
        self.progress = Progress::new(&self.task, self.config.crediting);
        self.clock.begin();
        let obs = self.observe();
        Ok((obs, self.info()))
    }

    fn step(&mut self, action: &[f64]) -> Result<Step, EnvError> {
        self.clock.check_running()?;
        check_action(&self.action_space, action)?;
        // D4RL integrates the velocity action from the last observed (noisy) qpos.
        let targets = servo_targets(&self.observed_robot, action, &self.ctrl_range);
        self.scene.data.ctrl_mut()[..ROBOT_DOFS].copy_from_slice(&targets);
        let physics = self.clock.substeps(FRAME_SKIP, &mut self.scene.data)?;
        if physics.is_none()
            && self
                .scene
                .qpos()
                .iter()
                .chain(self.scene.data.qvel())
                .any(|v| !v.is_finite())
        {
            return Err(EnvError::NonFiniteState {
                step: self.clock.steps(),
            });
        }
        let step_index = self.clock.steps();
        let reward = self.progress.update(self.scene.qpos(), step_index) as f64;
        let outcome = self.clock.finish(self.progress.all_done(), physics);
        let obs = self.observe();
        let mut info = self.info();
        info.truncation = outcome.truncation;
        Ok(Step {
            obs,
            reward,
            terminated: outcome.terminated,
            truncated: outcome.truncated,
            info,
        })
    }
}
