//! The ant's goal-reaching task in open space: what the low-level controller of the ant maze
//! learns (after D4RL's `GoalReachingAntEnv` with its disk goal sampler of radius 10; ours draws
//! targets uniformly over the annulus 1–10 m around the ant and a new one on each arrival).
//!
//! The controller sees the ant's body state without its position (qpos[2:15], qvel[:14]) and
//! the direction to its target rescaled to norm 10, as D4RL's data policy does
//! ([`controller_input`]); in the maze that target is the planner's next waypoint. Reward is
//! the speed toward the target, r = (d_{t−1} − d_t)/Δt − c·‖a‖²/dim A (the return times Δt is
//! the distance covered, less the control cost); a flipped or jumping torso (z ∉ [0.2, 1] or tilted past 90°) ends the
//! episode as a terminal state. On reaching a target a new one is drawn around the ant, so
//! one episode trains many headings.

use std::sync::Arc;

use rand::Rng as _;
use serde::{Deserialize, Serialize};

use super::ant::{
    ANT_ACTION_DIM, ANT_FRAME_SKIP, ANT_OBS_DIM, ANT_TEMPLATE, ant_is_healthy, ant_physics_step,
    reset_noise,
};
use super::walls::WALL_MARKER;
use crate::config::InvalidField;
use crate::env::{BoxSpace, Env, EnvError, EpisodeClock, Info, Step};
use crate::mujoco::{Data, Model, MujocoError};
use crate::rng::{self, Rng};

/// Width of the controller's input: the ant's observation without x, y (27) and the target
/// direction (2).
pub const CONTROLLER_INPUT_DIM: usize = ANT_OBS_DIM - 2 + 2;
/// The norm the target direction is rescaled to (D4RL's data generation).
pub const TARGET_DIRECTION_NORM: f64 = 10.0;
/// Seconds per env step (0.02 s × 5).
pub const ANT_STEP_SECONDS: f64 = 0.02 * ANT_FRAME_SKIP as f64;

/// The controller's input for an ant observation (29-d, x and y first) and a world target:
/// the observation without x, y, then the target direction at norm 10 (zero at the target).
pub fn controller_input(obs: &[f64], target: [f64; 2]) -> Vec<f64> {
    let (dx, dy) = (target[0] - obs[0], target[1] - obs[1]);
    let norm = dx.hypot(dy);
    let scale = if norm > 1e-9 {
        TARGET_DIRECTION_NORM / norm
    } else {
        0.0
    };
    let mut input = Vec::with_capacity(CONTROLLER_INPUT_DIM);
    input.extend_from_slice(&obs[2..ANT_OBS_DIM]);
    input.push(dx * scale);
    input.push(dy * scale);
    input
}

/// Compiles the ant on an open floor (the maze template without walls).
pub fn ant_open_model() -> Result<Arc<Model>, MujocoError> {
    let xml = ANT_TEMPLATE.replace(WALL_MARKER, "");
    Model::from_xml_str_with_assets("ant-open.xml", &xml, &[]).map(Arc::new)
}

/// The goal-reaching task's settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct AntReachTask {
    /// Targets are drawn uniformly in a disk of this radius around the ant, in metres.
    pub goal_radius: f64,
    /// Targets are drawn at least this far away (a target under the torso teaches nothing).
    pub min_goal_distance: f64,
    /// Torso-to-target distance that counts as reaching it, in metres (D4RL: 0.5).
    pub success_radius: f64,
    /// Draw a new target on reaching one (training); else the episode terminates (evaluation).
    pub resample_on_success: bool,
    /// Env steps before truncation.
    pub horizon: usize,
    /// Half-width of the uniform noise on every qpos entry at reset (D4RL: 0.1).
    pub start_noise: f64,
    /// Standard deviation of the Gaussian qvel at reset (D4RL: 0.1).
    pub velocity_noise: f64,
    /// Weight c of the control cost c·‖a‖²/dim A.
    pub control_cost: f64,
}

impl Default for AntReachTask {
    fn default() -> Self {
        AntReachTask {
            goal_radius: 10.0,
            min_goal_distance: 1.0,
            success_radius: 0.5,
            resample_on_success: true,
            horizon: 500,
            start_noise: 0.1,
            velocity_noise: 0.1,
            control_cost: 0.05,
        }
    }
}

impl AntReachTask {
    /// Checks every setting; an error names the field.
    pub fn validate(&self) -> Result<(), InvalidField> {
        let positive = [
            ("goal_radius", self.goal_radius),
            ("success_radius", self.success_radius),
        ];
        for (field, v) in positive {
            if !(v.is_finite() && v > 0.0) {
                return Err(InvalidField::new(field, format!("{v} is not positive")));
            }
        }
        if !(self.min_goal_distance >= 0.0 && self.min_goal_distance < self.goal_radius) {
            return Err(InvalidField::new(
                "min_goal_distance",
                format!(
                    "{} is outside [0, goal_radius {})",
                    self.min_goal_distance, self.goal_radius
                ),
            ));
        }
        for (field, v) in [
            ("start_noise", self.start_noise),
            ("velocity_noise", self.velocity_noise),
            ("control_cost", self.control_cost),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(InvalidField::new(field, format!("{v} is negative")));
            }
        }
        if self.horizon == 0 {
            return Err(InvalidField::new("horizon", "must be at least 1"));
        }
        Ok(())
    }
}

/// The ant in open space reaching targets: observation = [`controller_input`] (29-d),
/// action 8-d in [−1, 1] scaled to ±30 N·m.
pub struct AntReachEnv {
    data: Data,
    task: AntReachTask,
    target: [f64; 2],
    distance: f64,
    reached: usize,
    observation_space: BoxSpace,
    action_space: BoxSpace,
    rng: Rng,
    clock: EpisodeClock,
}

impl AntReachEnv {
    /// The task on `model` (from [`ant_open_model`]); bad settings are a `Config` error.
    pub fn new(model: Arc<Model>, task: AntReachTask) -> Result<Self, EnvError> {
        task.validate()
            .map_err(|e| EnvError::Config(format!("ant reach task: {e}")))?;
        if model.nq() < 15 || model.nv() < 14 || model.nu() != ANT_ACTION_DIM {
            return Err(EnvError::Config(format!(
                "model {} is not an ant (nq {}, nv {}, nu {})",
                model.source(),
                model.nq(),
                model.nv(),
                model.nu()
            )));
        }
        Ok(AntReachEnv {
            data: Data::new(model)?,
            target: [0.0, 0.0],
            distance: 0.0,
            reached: 0,
            observation_space: BoxSpace::uniform(
                CONTROLLER_INPUT_DIM,
                f64::NEG_INFINITY,
                f64::INFINITY,
            ),
            action_space: BoxSpace::uniform(ANT_ACTION_DIM, -1.0, 1.0),
            rng: rng::stream(0, "ant-reach-reset", 0),
            clock: EpisodeClock::new(task.horizon)?,
            task,
        })
    }

    /// The current target (world xy).
    pub fn target(&self) -> [f64; 2] {
        self.target
    }

    /// Torso xy.
    pub fn torso_xy(&self) -> [f64; 2] {
        let q = self.data.qpos();
        [q[0], q[1]]
    }

    /// Targets reached in this episode.
    pub fn reached(&self) -> usize {
        self.reached
    }

    /// Torso-to-target distance.
    pub fn distance(&self) -> f64 {
        self.distance
    }

    /// Whether the ant stands ([`ant_is_healthy`]).
    pub fn healthy(&self) -> bool {
        ant_is_healthy(self.data.qpos())
    }

    fn draw_target(&mut self) {
        let [x, y] = self.torso_xy();
        let (lo, hi) = (self.task.min_goal_distance, self.task.goal_radius);
        // Uniform over the annulus: r² uniform in [lo², hi²].
        let r = self.rng.random_range(lo * lo..hi * hi).sqrt();
        let angle = self.rng.random_range(0.0..std::f64::consts::TAU);
        self.target = [x + r * angle.cos(), y + r * angle.sin()];
        self.distance = r;
    }

    fn observation(&self) -> Vec<f64> {
        let mut obs = Vec::with_capacity(ANT_OBS_DIM);
        obs.extend_from_slice(&self.data.qpos()[..15]);
        obs.extend_from_slice(&self.data.qvel()[..14]);
        controller_input(&obs, self.target)
    }

    fn info(&self) -> Info {
        Info {
            success: self.distance <= self.task.success_radius,
            goal_distance: Some(self.distance),
            truncation: None,
            elapsed_steps: self.clock.steps(),
            completed: Vec::new(),
        }
    }
}

impl Env for AntReachEnv {
    fn observation_space(&self) -> &BoxSpace {
        &self.observation_space
    }

    fn action_space(&self) -> &BoxSpace {
        &self.action_space
    }

    fn reset(&mut self, seed: Option<u64>) -> Result<(Vec<f64>, Info), EnvError> {
        if let Some(seed) = seed {
            self.rng = rng::stream(seed, "ant-reach-reset", 0);
        }
        self.data.reset();
        reset_noise(
            &mut self.data,
            &mut self.rng,
            self.task.start_noise,
            self.task.velocity_noise,
        )?;
        self.reached = 0;
        self.draw_target();
        self.clock.begin();
        Ok((self.observation(), self.info()))
    }

    fn step(&mut self, action: &[f64]) -> Result<Step, EnvError> {
        let physics =
            ant_physics_step(&mut self.data, &mut self.clock, &self.action_space, action)?;
        let [x, y] = self.torso_xy();
        let before = self.distance;
        self.distance = (x - self.target[0]).hypot(y - self.target[1]);
        let control = action.iter().map(|a| a * a).sum::<f64>() / ANT_ACTION_DIM as f64;
        let reward = (before - self.distance) / ANT_STEP_SECONDS - self.task.control_cost * control;
        let success = self.distance <= self.task.success_radius;
        let fell = !self.healthy();
        let terminal = fell || (success && !self.task.resample_on_success);
        let outcome = self.clock.finish(terminal, physics);
        let mut info = self.info();
        info.truncation = outcome.truncation;
        if success {
            self.reached += 1;
            if self.task.resample_on_success && !outcome.terminated && !outcome.truncated {
                self.draw_target();
            }
        }
        Ok(Step {
            obs: self.observation(),
            reward,
            terminated: outcome.terminated,
            truncated: outcome.truncated,
            info,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn env(task: AntReachTask) -> AntReachEnv {
        AntReachEnv::new(ant_open_model().unwrap(), task).unwrap()
    }

    #[test]
    fn input_drops_position_and_rescales_the_direction() {
        let mut obs = vec![0.0; ANT_OBS_DIM];
        obs[0] = 3.0;
        obs[1] = -1.0;
        obs[2] = 0.55;
        let input = controller_input(&obs, [6.0, 3.0]);
        assert_eq!(input.len(), CONTROLLER_INPUT_DIM);
        assert_eq!(input[0], 0.55);
        let (dx, dy) = (input[27], input[28]);
        assert!((dx.hypot(dy) - TARGET_DIRECTION_NORM).abs() < 1e-12);
        assert!((dx / dy - 3.0 / 4.0).abs() < 1e-12);
        assert_eq!(&controller_input(&obs, [3.0, -1.0])[27..], &[0.0, 0.0]);
    }

    #[test]
    fn targets_fall_in_the_annulus_and_resets_are_seeded() {
        let mut e = env(AntReachTask::default());
        for seed in 0..50 {
            let (obs, info) = e.reset(Some(seed)).unwrap();
            let d = info.goal_distance.unwrap();
            assert!((1.0..=10.0).contains(&d), "target at {d}");
            assert!(e.healthy());
            assert_eq!(obs.len(), CONTROLLER_INPUT_DIM);
        }
        let a = e.reset(Some(3)).unwrap().0;
        let b = e.reset(Some(3)).unwrap().0;
        assert_eq!(a, b);
    }

    #[test]
    fn reward_sums_to_the_distance_covered() {
        let task = AntReachTask {
            control_cost: 0.0,
            horizon: 30,
            ..AntReachTask::default()
        };
        let mut e = env(task);
        let d0 = e.reset(Some(1)).unwrap().1.goal_distance.unwrap();
        let mut total = 0.0;
        let mut last = d0;
        for t in 0..30 {
            let a: Vec<f64> = (0..8).map(|j| ((t * 8 + j) as f64 * 0.7).sin()).collect();
            let s = e.step(&a).unwrap();
            total += s.reward;
            last = s.info.goal_distance.unwrap();
            if s.done() {
                break;
            }
        }
        assert_eq!(e.reached(), 0);
        assert!((total * ANT_STEP_SECONDS - (d0 - last)).abs() < 1e-9);
    }

    #[test]
    fn a_flipped_ant_terminates() {
        let mut e = env(AntReachTask::default());
        e.reset(Some(0)).unwrap();
        // Upside down: a half turn about x.
        let q = e.data.qpos_mut();
        q[3] = 0.0;
        q[4] = 1.0;
        q[5] = 0.0;
        q[6] = 0.0;
        e.data.forward().unwrap();
        assert!(!e.healthy());
        let s = e.step(&[0.0; 8]).unwrap();
        assert!(s.terminated);
    }

    #[test]
    fn bad_settings_name_their_field() {
        let task = AntReachTask {
            min_goal_distance: 12.0,
            ..AntReachTask::default()
        };
        let err = AntReachEnv::new(ant_open_model().unwrap(), task)
            .err()
            .unwrap()
            .to_string();
        assert!(err.contains("min_goal_distance"), "{err}");
    }
}
