//! Episode bookkeeping shared by every environment: reset-before-step, the horizon, and how a
//! physics warning ends an episode.

use super::{EnvError, Truncation};
use crate::mujoco::{Data, MujocoError};

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Phase {
    NotReset,
    Running,
    Over,
}

/// Steps taken and whether the episode may continue.
#[derive(Debug, Clone)]
pub struct EpisodeClock {
    horizon: usize,
    steps: usize,
    phase: Phase,
}

/// How one step ended, in gymnasium's terms.
#[derive(Debug, Clone, PartialEq)]
pub struct Outcome {
    /// The task reached its goal on this step.
    pub terminated: bool,
    /// The episode was cut short on this step (time limit or physics warning).
    pub truncated: bool,
    /// Why it was cut short, when `truncated`.
    pub truncation: Option<Truncation>,
}

impl EpisodeClock {
    /// A clock for episodes of at most `horizon` steps; a zero horizon is a `Config` error.
    pub fn new(horizon: usize) -> Result<Self, EnvError> {
        if horizon == 0 {
            return Err(EnvError::Config("task horizon must be at least 1".into()));
        }
        Ok(EpisodeClock {
            horizon,
            steps: 0,
            phase: Phase::NotReset,
        })
    }

    /// Steps taken in the current episode.
    pub fn steps(&self) -> usize {
        self.steps
    }

    /// The most steps an episode may take before it is truncated.
    pub fn horizon(&self) -> usize {
        self.horizon
    }

    /// Starts a new episode.
    pub fn begin(&mut self) {
        self.steps = 0;
        self.phase = Phase::Running;
    }

    /// Forgets the episode (e.g. after a task change): the next step needs a reset.
    pub fn invalidate(&mut self) {
        self.phase = Phase::NotReset;
    }

    /// Refuses a step outside a running episode.
    pub fn check_running(&self) -> Result<(), EnvError> {
        match self.phase {
            Phase::NotReset => Err(EnvError::NotReset),
            Phase::Over => Err(EnvError::EpisodeOver),
            Phase::Running => Ok(()),
        }
    }

    /// Classifies the result of the physics of one step: buffer warnings truncate the
    /// episode with the reason; instability or an engine error ends it with an error.
    pub fn physics(
        &mut self,
        result: Result<(), MujocoError>,
    ) -> Result<Option<Truncation>, EnvError> {
        match result {
            Ok(()) => Ok(None),
            Err(MujocoError::Warning { warning, .. }) if !warning.is_instability() => {
                Ok(Some(Truncation::Physics(warning.describe().to_string())))
            }
            Err(source) => {
                self.phase = Phase::Over;
                Err(EnvError::Physics {
                    step: self.steps,
                    source,
                })
            }
        }
    }

    /// Runs `frame_skip` physics steps of one env step, stopping early at the first warning
    /// that truncates (an instability ends it with an error, as in `physics`).
    pub fn substeps(
        &mut self,
        frame_skip: usize,
        data: &mut Data,
    ) -> Result<Option<Truncation>, EnvError> {
        for _ in 0..frame_skip {
            if let Some(reason) = self.physics(data.step())? {
                return Ok(Some(reason));
            }
        }
        Ok(None)
    }

    /// Counts the step and decides termination and truncation; a goal reached on the last
    /// step terminates rather than truncates.
    pub fn finish(&mut self, goal_reached: bool, physics: Option<Truncation>) -> Outcome {
        self.steps += 1;
        let terminated = goal_reached;
        let truncation = match physics {
            Some(reason) => Some(reason),
            None if !terminated && self.steps >= self.horizon => Some(Truncation::TimeLimit),
            None => None,
        };
        if terminated || truncation.is_some() {
            self.phase = Phase::Over;
        }
        Outcome {
            terminated,
            truncated: truncation.is_some(),
            truncation,
        }
    }
}
