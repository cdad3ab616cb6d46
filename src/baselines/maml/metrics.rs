//! What BC+MAML meta-training records: a row per outer step, the call's report, `metrics.csv`
//! and the success plot.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::plot::{OutputError, Series, line_chart};
use crate::rl::trpo::TrpoStats;
use crate::table::write_csv;

/// One outer step's metrics (a row of `metrics.csv`).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct BcMamlRow {
    /// The outer step's index, from 0.
    pub iteration: usize,
    /// Success share of the episodes under θ (before adaptation).
    pub pre_success: f64,
    /// Success share of the episodes under the adapted θ'_i.
    pub post_success: f64,
    /// Mean return before adaptation.
    pub pre_return: f64,
    /// Mean return after adaptation.
    pub post_return: f64,
    /// Mean KL(π_θ ‖ π_BC) over the pre-update states.
    pub kl_to_bc: f64,
    /// Mean KL(π_θ ‖ π_θ'_i) over the post-update states: how far one inner step moves.
    pub adaptation_kl: f64,
    /// The outer step.
    pub trpo: TrpoStats,
    /// Environment steps of meta-training by the end of this outer step.
    pub env_steps: usize,
    /// Wall-clock seconds of this step's rollouts.
    pub rollout_seconds: f64,
    /// Wall-clock seconds of this step's inner and outer updates.
    pub update_seconds: f64,
    /// Wall-clock seconds of the run by the end of this step, over all its sessions.
    pub seconds: f64,
}

/// What a BC+MAML meta-training call produced.
#[derive(Debug, Clone)]
pub struct BcMamlReport {
    /// One row per outer step done so far, including those before a resume.
    pub rows: Vec<BcMamlRow>,
    /// `bc-maml.safetensors`, written once every step is done.
    pub artefact: PathBuf,
    /// Steps done by the checkpoint this call resumed from, if it resumed.
    pub resumed_from: Option<usize>,
    /// Wall-clock seconds of this invocation.
    pub seconds: f64,
}

/// The artefact's name in a BC+MAML meta-training directory.
pub const BC_MAML_ARTEFACT: &str = "bc-maml.safetensors";

/// `metrics.csv` and the success plot.
pub(super) fn write_outputs(dir: &Path, rows: &[BcMamlRow]) -> Result<(), OutputError> {
    write_csv(&dir.join("metrics.csv"), rows)?;
    if rows.is_empty() {
        return Ok(());
    }
    let series = |name: &str, f: &dyn Fn(&BcMamlRow) -> f64| {
        Series::of(name, rows, |r| r.env_steps as f64, f)
    };
    line_chart(
        &dir.join("success"),
        "BC+MAML meta-training success (mean over the step's tasks)",
        "environment steps",
        "success",
        &[
            series("after the inner step (θ'_i)", &|r| r.post_success),
            series("before it (θ)", &|r| r.pre_success),
        ],
    )?;
    Ok(())
}
