//! The controller's evaluation: from a fresh reset, one random target per episode in the
//! training task's disk, reached with the mean action; an episode ends at the target, on a
//! fall, or at the horizon.

use std::path::Path;

use serde::{Deserialize, Serialize};

use super::{AntController, ControllerError};
use crate::env::Env;
use crate::env::maze::{ANT_STEP_SECONDS, AntReachEnv, AntReachTask, ant_open_model};
use crate::rng;

/// The evaluation's file name in a controller run directory.
pub const EVALUATION_FILE: &str = "evaluation.json";

/// One evaluation episode.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EvalEpisode {
    /// Distance to the target at the start, in metres.
    pub start_distance: f64,
    /// Distance at the end.
    pub final_distance: f64,
    /// Env steps taken.
    pub steps: usize,
    /// Reached within the success radius.
    pub success: bool,
    /// Ended by a fall.
    pub fell: bool,
}

impl EvalEpisode {
    /// Speed toward the target over the episode, in m/s.
    pub fn speed(&self) -> f64 {
        (self.start_distance - self.final_distance) / (self.steps.max(1) as f64 * ANT_STEP_SECONDS)
    }
}

/// The controller's success and speed on random targets.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ControllerEvaluation {
    /// Targets tried.
    pub targets: usize,
    /// Share of targets reached.
    pub success_rate: f64,
    /// Mean speed toward the target (m/s) over every episode.
    pub mean_speed: f64,
    /// Mean seconds to reach a target, over the reached ones (NaN-free: 0 when none).
    pub mean_seconds_to_reach: f64,
    /// Episodes that ended in a fall.
    pub falls: usize,
    /// The horizon each target had, in seconds.
    pub horizon_seconds: f64,
    /// Every episode.
    pub episodes: Vec<EvalEpisode>,
}

impl ControllerEvaluation {
    /// Writes the evaluation as JSON.
    pub fn write(&self, path: &Path) -> Result<(), ControllerError> {
        let text = serde_json::to_string_pretty(self).expect("evaluation serialises");
        std::fs::write(path, text).map_err(|source| ControllerError::Io {
            path: path.to_path_buf(),
            source,
        })
    }
}

/// Runs `targets` evaluation episodes of `controller` on `task` (which terminates at the
/// target); episode i resets from the stream (seed, "ant-controller-eval", i).
pub fn evaluate_controller(
    controller: &AntController,
    task: &AntReachTask,
    targets: usize,
    seed: u64,
) -> Result<ControllerEvaluation, ControllerError> {
    let task = AntReachTask {
        resample_on_success: false,
        ..task.clone()
    };
    let mut env = AntReachEnv::new(
        ant_open_model().map_err(crate::env::EnvError::from)?,
        task.clone(),
    )?;
    let gait = controller.gait();
    let mut episodes = Vec::with_capacity(targets);
    for i in 0..targets {
        let reset_seed =
            rand::RngCore::next_u64(&mut rng::stream(seed, "ant-controller-eval", i as u64));
        let (mut obs, info) = env.reset(Some(reset_seed))?;
        let start_distance = info.goal_distance.unwrap_or_default();
        let mut steps = 0;
        let last = loop {
            let action = gait.act_on_input(&obs);
            let s = env.step(&action)?;
            steps += 1;
            if s.done() {
                break s;
            }
            obs = s.obs;
        };
        let success = last.info.success;
        let fell = last.terminated && !success;
        let final_distance = last.info.goal_distance.unwrap_or(start_distance);
        episodes.push(EvalEpisode {
            start_distance,
            final_distance,
            steps,
            success,
            fell,
        });
    }
    let n = episodes.len().max(1) as f64;
    let reached: Vec<&EvalEpisode> = episodes.iter().filter(|e| e.success).collect();
    Ok(ControllerEvaluation {
        targets,
        success_rate: reached.len() as f64 / n,
        mean_speed: episodes.iter().map(EvalEpisode::speed).sum::<f64>() / n,
        mean_seconds_to_reach: if reached.is_empty() {
            0.0
        } else {
            reached
                .iter()
                .map(|e| e.steps as f64 * ANT_STEP_SECONDS)
                .sum::<f64>()
                / reached.len() as f64
        },
        falls: episodes.iter().filter(|e| e.fell).count(),
        horizon_seconds: task.horizon as f64 * ANT_STEP_SECONDS,
        episodes,
    })
}
