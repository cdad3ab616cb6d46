//! What PEARL meta-training records: a row per epoch, the call's report, `metrics.csv` and the
//! returns plot.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::super::pearl::PearlStats;
use crate::nn::checkpoint::nan_as_null;
use crate::plot::{OutputError, Series, line_chart};
use crate::table::write_csv;

/// One epoch's metrics (a row of `metrics.csv`).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct PearlMetaRow {
    /// The epoch's index, from 0.
    pub epoch: usize,
    /// Mean return of this epoch's z ~ N(0, I) episodes.
    pub prior_return: f64,
    /// Mean return of this epoch's z ~ q(z | c) episodes (NaN without any).
    #[serde(default = "nan_as_null::nan", with = "nan_as_null")]
    pub post_return: f64,
    /// Success share of the prior episodes.
    pub prior_success: f64,
    /// Success share of the posterior episodes (NaN without any).
    #[serde(default = "nan_as_null::nan", with = "nan_as_null")]
    pub post_success: f64,
    /// Share of the posterior contexts that held a non-zero reward (NaN without any).
    #[serde(default = "nan_as_null::nan", with = "nan_as_null")]
    pub informed_share: f64,
    /// Spread of the posterior means across the epoch's tasks (mean over z's dimensions of
    /// the standard deviation over tasks): 0 when the encoder does not tell tasks apart.
    #[serde(default = "nan_as_null::nan", with = "nan_as_null")]
    pub z_spread: f64,
    /// Transitions collected this epoch.
    pub transitions: usize,
    /// Gradient steps this epoch.
    pub gradient_steps: usize,
    /// Mean statistics of this epoch's updates.
    pub stats: PearlStats,
    /// Wall-clock seconds of this epoch's rollouts.
    pub rollout_seconds: f64,
    /// Wall-clock seconds of this epoch's updates.
    pub update_seconds: f64,
    /// Wall-clock seconds of the run by the end of this epoch, over all its sessions.
    pub seconds: f64,
}

/// What a PEARL meta-training call produced.
#[derive(Debug, Clone)]
pub struct PearlMetaReport {
    /// One row per epoch done so far, including those before a resume.
    pub rows: Vec<PearlMetaRow>,
    /// `pearl.safetensors`, written once every epoch is done.
    pub artefact: PathBuf,
    /// Epochs done by the checkpoint this call resumed from, if it resumed.
    pub resumed_from: Option<usize>,
    /// Wall-clock seconds of this invocation.
    pub seconds: f64,
}

/// The artefact's name in a PEARL meta-training directory.
pub const PEARL_ARTEFACT: &str = "pearl.safetensors";

/// `metrics.csv` and the returns plot.
pub(super) fn write_outputs(dir: &Path, rows: &[PearlMetaRow]) -> Result<(), OutputError> {
    write_csv(&dir.join("metrics.csv"), rows)?;
    if rows.is_empty() {
        return Ok(());
    }
    let series = |name: &str, f: &dyn Fn(&PearlMetaRow) -> f64| {
        Series::of(name, rows, |r| r.epoch as f64, f)
    };
    line_chart(
        &dir.join("returns"),
        "PEARL meta-training returns (mean over the epoch's tasks)",
        "epoch",
        "return",
        &[
            series("z ~ q(z | c) (posterior)", &|r| r.post_return),
            series("z ~ N(0, I) (prior)", &|r| r.prior_return),
        ],
    )?;
    Ok(())
}
