//! The rows a target-task run writes (one per episode, `metrics.csv`), and reading them back.

use std::collections::BTreeMap;
use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::nn::checkpoint::nan_as_null;
use crate::table::trailing_mean;

/// One row of metrics.csv.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct EpisodeRow {
    /// The episode's index, from 0.
    pub episode: usize,
    /// A SiMPL conditioning episode (no updates, not stored for fine-tuning).
    #[serde(default)]
    pub conditioning: bool,
    /// Replay-buffer size after the episode.
    #[serde(default)]
    pub buffer: usize,
    /// The episode's return, the sum of its rewards (column `return`).
    #[serde(rename = "return", alias = "ret", with = "nan_as_null")]
    pub ret: f64,
    /// Whether the task's success predicate held at any step.
    pub success: bool,
    /// Kitchen subtasks completed by the end (0 in the maze).
    pub subtasks: usize,
    /// Which kitchen subtasks, in the order they were completed, joined by `+`
    /// ("microwave+kettle"; empty in the maze and in files written before the column).
    #[serde(default)]
    pub completed: String,
    /// Low-level steps the episode ran.
    pub steps: usize,
    /// Gradient steps taken after the episode.
    pub updates: usize,
    /// The coefficient α after the episode's updates (SiMPL while conditioning: the
    /// meta-trained posterior policy coefficient).
    #[serde(with = "nan_as_null")]
    pub alpha: f64,
    /// KL(π ‖ p) of the episode's last update (SAC: mean log π; 0 without updates).
    #[serde(with = "nan_as_null")]
    pub kl: f64,
    /// Critic loss of the episode's last update (0 without updates).
    #[serde(with = "nan_as_null")]
    pub critic_loss: f64,
    /// Policy loss of the episode's last update (0 without updates).
    #[serde(with = "nan_as_null")]
    pub policy_loss: f64,
}

/// Success (maze) or completed subtasks (kitchen), averaged over a trailing window.
pub(super) fn rolling(rows: &[EpisodeRow], w: usize) -> Vec<(f64, f64)> {
    let score: Vec<f64> = rows
        .iter()
        .map(|r| {
            if r.subtasks > 0 {
                r.subtasks as f64
            } else {
                f64::from(u8::from(r.success))
            }
        })
        .collect();
    trailing_mean(&score, w)
        .into_iter()
        .enumerate()
        .map(|(i, v)| (i as f64, v))
        .collect()
}

/// Reads the rows back (for aggregation across runs).
pub fn read_rows(path: &Path) -> Option<Vec<BTreeMap<String, f64>>> {
    let text = std::fs::read_to_string(path).ok()?;
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next()?.split(',').collect();
    Some(
        lines
            .map(|l| {
                header
                    .iter()
                    .zip(l.split(','))
                    .filter_map(|(h, v)| Some((h.to_string(), v.parse().ok()?)))
                    .collect()
            })
            .collect(),
    )
}
