//! The rows a target-task run writes (one per episode, `metrics.csv`), and reading them back.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::Path;

use serde::{Deserialize, Serialize};

/// One row of metrics.csv.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EpisodeRow {
    pub episode: usize,
    /// A SiMPL conditioning episode (no updates, not stored for fine-tuning).
    #[serde(default)]
    pub conditioning: bool,
    /// Replay-buffer size after the episode.
    #[serde(default)]
    pub buffer: usize,
    pub ret: f64,
    pub success: bool,
    pub subtasks: usize,
    pub steps: usize,
    pub updates: usize,
    pub alpha: f64,
    pub kl: f64,
    pub critic_loss: f64,
    pub policy_loss: f64,
}

/// Success (maze) or completed subtasks (kitchen), averaged over a trailing window.
pub(super) fn rolling(rows: &[EpisodeRow], w: usize) -> Vec<(f64, f64)> {
    let score = |r: &EpisodeRow| {
        if r.subtasks > 0 {
            r.subtasks as f64
        } else {
            f64::from(u8::from(r.success))
        }
    };
    (0..rows.len())
        .map(|i| {
            let lo = i.saturating_sub(w - 1);
            let v = rows[lo..=i].iter().map(score).sum::<f64>() / (i + 1 - lo) as f64;
            (i as f64, v)
        })
        .collect()
}

pub(super) fn write_rows(path: &Path, rows: &[EpisodeRow]) -> std::io::Result<()> {
    let mut csv = String::from(
        "episode,conditioning,buffer,return,success,subtasks,steps,updates,alpha,kl,critic_loss,policy_loss\n",
    );
    for r in rows {
        writeln!(
            csv,
            "{},{},{},{},{},{},{},{},{},{},{},{}",
            r.episode,
            u8::from(r.conditioning),
            r.buffer,
            r.ret,
            u8::from(r.success),
            r.subtasks,
            r.steps,
            r.updates,
            r.alpha,
            r.kl,
            r.critic_loss,
            r.policy_loss
        )
        .expect("String write");
    }
    std::fs::write(path, csv)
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
