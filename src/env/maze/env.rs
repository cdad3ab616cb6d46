//! The point-maze environment, generic over the physics that moves the point mass.
//!
//! MuJoCo (`PointMazeScene`) and the lightweight simulator (`env::light`) implement
//! `PointMassPhysics`; the task side (reset distribution, reward, termination) is written once
//! here, so the two differ only in physics and can be compared step for step.

use std::sync::Arc;

use rand::Rng as _;
use rand_distr::{Distribution, Normal};

use super::layout::Layout;
use super::task::{MazeTask, Start};
use crate::env::{BoxSpace, Env, EnvError, EpisodeClock, Info, Step, check_action};
use crate::mujoco::MujocoError;
use crate::rng::{self, Rng};

/// D4RL clips the particle velocity to ±5 before every step.
pub const VELOCITY_LIMIT: f64 = 5.0;

/// A point mass in a maze, in qpos coordinates.
pub trait PointMassPhysics: Send {
    /// Position (x, y) in qpos coordinates (≈ grid indices).
    fn position(&self) -> [f64; 2];
    /// Velocity (vx, vy), in qpos units per second.
    fn velocity(&self) -> [f64; 2];
    /// Places the mass (and recomputes contacts).
    fn set_state(&mut self, pos: [f64; 2], vel: [f64; 2]) -> Result<(), MujocoError>;
    /// One control step with the action clipped to ±1 and the velocity to ±5 beforehand.
    /// Only MuJoCo can fail; the lightweight simulator always returns `Ok`.
    fn step(&mut self, action: [f64; 2]) -> Result<(), MujocoError>;
    /// Whether the mass is in contact with a wall after the last step.
    fn touches_wall(&self) -> bool;

    /// Observation [x, y, vx, vy].
    fn observation(&self) -> Vec<f64> {
        let ([x, y], [vx, vy]) = (self.position(), self.velocity());
        vec![x, y, vx, vy]
    }
}

/// A maze task on some point-mass physics: observation [x, y, vx, vy], action 2-d in [−1, 1].
pub struct MazeEnv<P> {
    physics: P,
    layout: Arc<Layout>,
    task: MazeTask,
    observation_space: BoxSpace,
    action_space: BoxSpace,
    rng: Rng,
    clock: EpisodeClock,
}

impl<P: PointMassPhysics> MazeEnv<P> {
    /// The maze env for `task` on some physics; a non-positive success radius or a zero horizon is
    /// a `Config` error.
    pub fn from_physics(physics: P, layout: Arc<Layout>, task: MazeTask) -> Result<Self, EnvError> {
        if task.success_radius.is_nan() || task.success_radius <= 0.0 {
            return Err(EnvError::Config(format!(
                "maze task success_radius must be positive, got {}",
                task.success_radius
            )));
        }
        let (rows, cols) = (layout.rows() as f64, layout.cols() as f64);
        Ok(MazeEnv {
            physics,
            layout,
            // The velocity is clipped to VELOCITY_LIMIT before each step, so the step itself can
            // carry it past the limit (up to 5.23 in the maze data): unbounded, as D4RL's.
            observation_space: BoxSpace::new(
                vec![-1.0, -1.0, f64::NEG_INFINITY, f64::NEG_INFINITY],
                vec![rows, cols, f64::INFINITY, f64::INFINITY],
            ),
            action_space: BoxSpace::uniform(2, -1.0, 1.0),
            rng: rng::stream(0, "maze-reset", 0),
            clock: EpisodeClock::new(task.horizon)?,
            task,
        })
    }

    /// The task being solved.
    pub fn task(&self) -> &MazeTask {
        &self.task
    }

    /// Replaces the task; the next `reset` uses it.
    pub fn set_task(&mut self, task: MazeTask) -> Result<(), EnvError> {
        self.clock = EpisodeClock::new(task.horizon)?;
        self.task = task;
        Ok(())
    }

    /// The maze layout.
    pub fn layout(&self) -> &Arc<Layout> {
        &self.layout
    }

    /// The physics moving the point mass.
    pub fn scene(&self) -> &P {
        &self.physics
    }

    /// Starts an episode from an exact state instead of the task's reset distribution (for
    /// side-by-side comparisons of simulators).
    pub fn reset_to(&mut self, pos: [f64; 2], vel: [f64; 2]) -> Result<(Vec<f64>, Info), EnvError> {
        self.physics.set_state(pos, vel)?;
        self.clock.begin();
        Ok((
            self.physics.observation(),
            self.info(self.task.distance(&pos)),
        ))
    }

    fn sample_start(&mut self) -> Result<([f64; 2], [f64; 2]), EnvError> {
        let base = match &self.task.start {
            Start::Point(p) => *p,
            Start::AnyFreeCell => {
                let cells = self.layout.free_cells();
                let (r, c) = cells[self.rng.random_range(0..cells.len())];
                [r as f64, c as f64]
            }
        };
        let n = self.task.start_noise;
        let pos = if n > 0.0 {
            [
                base[0] + self.rng.random_range(-n..n),
                base[1] + self.rng.random_range(-n..n),
            ]
        } else {
            base
        };
        let sd = self.task.velocity_noise;
        let vel = if sd > 0.0 {
            let normal = Normal::new(0.0, sd)
                .map_err(|e| EnvError::Config(format!("maze task velocity_noise {sd}: {e}")))?;
            [normal.sample(&mut self.rng), normal.sample(&mut self.rng)]
        } else {
            [0.0, 0.0]
        };
        Ok((pos, vel))
    }

    fn info(&self, distance: f64) -> Info {
        Info {
            success: distance <= self.task.success_radius,
            goal_distance: Some(distance),
            truncation: None,
            elapsed_steps: self.clock.steps(),
            completed: Vec::new(),
        }
    }
}

impl<P: PointMassPhysics> Env for MazeEnv<P> {
    fn observation_space(&self) -> &BoxSpace {
        &self.observation_space
    }

    fn action_space(&self) -> &BoxSpace {
        &self.action_space
    }

    fn reset(&mut self, seed: Option<u64>) -> Result<(Vec<f64>, Info), EnvError> {
        if let Some(seed) = seed {
            self.rng = rng::stream(seed, "maze-reset", 0);
        }
        let (pos, vel) = self.sample_start()?;
        self.reset_to(pos, vel)
    }

    fn step(&mut self, action: &[f64]) -> Result<Step, EnvError> {
        self.clock.check_running()?;
        check_action(&self.action_space, action)?;
        let physics = self
            .clock
            .physics(self.physics.step([action[0], action[1]]))?;
        // As the kitchen does: a state MuJoCo let go non-finite is an error, never an `Ok` step.
        let obs = self.physics.observation();
        if physics.is_none() && obs.iter().any(|v| !v.is_finite()) {
            return Err(EnvError::NonFiniteState {
                step: self.clock.steps(),
            });
        }
        let distance = self.task.distance(&self.physics.position());
        let success = distance <= self.task.success_radius;
        let outcome = self
            .clock
            .finish(success && self.task.terminate_on_success, physics);
        let mut info = self.info(distance);
        info.truncation = outcome.truncation;
        Ok(Step {
            obs,
            reward: self.task.reward(distance),
            terminated: outcome.terminated,
            truncated: outcome.truncated,
            info,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Physics that diverges on its second step without raising anything.
    struct Diverging {
        steps: usize,
    }

    impl PointMassPhysics for Diverging {
        fn position(&self) -> [f64; 2] {
            if self.steps >= 2 {
                [f64::INFINITY, 1.0]
            } else {
                [1.0, 1.0]
            }
        }
        fn velocity(&self) -> [f64; 2] {
            [0.0, 0.0]
        }
        fn set_state(&mut self, _: [f64; 2], _: [f64; 2]) -> Result<(), MujocoError> {
            Ok(())
        }
        fn step(&mut self, _: [f64; 2]) -> Result<(), MujocoError> {
            self.steps += 1;
            Ok(())
        }
        fn touches_wall(&self) -> bool {
            false
        }
    }

    #[test]
    fn a_state_gone_non_finite_is_an_error_not_an_observation() {
        let layout = Arc::new(Layout::simpl());
        let task = MazeTask::simpl([12.0, 7.0]);
        let mut env = MazeEnv::from_physics(Diverging { steps: 0 }, layout, task).unwrap();
        env.reset_to([1.0, 1.0], [0.0, 0.0]).unwrap();
        assert!(env.step(&[0.0, 0.0]).is_ok());
        match env.step(&[0.0, 0.0]) {
            Err(EnvError::NonFiniteState { step }) => assert_eq!(step, 1),
            other => panic!(
                "expected a non-finite state error, got {:?}",
                other.map(|s| s.obs)
            ),
        }
    }
}
