//! The fidelity report's files: JSON, CSV, PNG/SVG figures and a markdown summary.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use super::FidelityReport;
use crate::env::maze::{Layout, PARTICLE_OFFSET};
use serde::Serialize;

use crate::plot::{PlotError, Series, line_chart, maze_paths};
use crate::table::{TableError, write_csv};

/// A fidelity report (maze or kitchen) that could not be written.
#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    /// A file or folder could not be written.
    #[error("cannot write {path}: {source}")]
    Io {
        /// The file or folder.
        path: PathBuf,
        /// The I/O error.
        #[source]
        source: std::io::Error,
    },
    /// A figure could not be drawn.
    #[error(transparent)]
    Plot(#[from] PlotError),
    /// The report's JSON could not be produced.
    #[error("cannot serialise the report: {0}")]
    Json(#[from] serde_json::Error),
    /// A CSV table could not be written.
    #[error(transparent)]
    Table(#[from] TableError),
}

pub(super) fn write(path: PathBuf, text: &str) -> Result<(), ReportError> {
    std::fs::write(&path, text).map_err(|source| ReportError::Io { path, source })
}

/// One row of `cases.csv`: a case's error statistics and contacts in both simulators
/// (`first_above_*` empty when the error never exceeded the threshold).
#[derive(Serialize, Default)]
struct CaseRow {
    name: String,
    kind: String,
    start_x: f64,
    start_y: f64,
    steps_mujoco: usize,
    steps_light: usize,
    err_mean: f64,
    err_p95: f64,
    err_max: f64,
    first_above_0_1: Option<usize>,
    first_above_0_5: Option<usize>,
    contact_steps_mujoco: usize,
    contact_steps_light: usize,
    contact_events_mujoco: usize,
    contact_events_light: usize,
    success_mujoco: bool,
    success_light: bool,
}

/// One row of `errors.csv`: a case's position error at one step.
#[derive(Serialize, Default)]
struct ErrorRow {
    case: String,
    step: usize,
    error: f64,
}

/// Writes everything into `dir` (created if needed).
pub fn write_report(dir: &Path, report: &FidelityReport) -> Result<(), ReportError> {
    crate::files::create_dir_all(dir).map_err(|source| ReportError::Io {
        path: dir.to_path_buf(),
        source,
    })?;
    write(
        dir.join("fidelity.json"),
        &serde_json::to_string_pretty(report)?,
    )?;

    let cases: Vec<CaseRow> = report
        .cases
        .iter()
        .map(|c| CaseRow {
            name: c.name.clone(),
            kind: c.kind.to_string(),
            start_x: c.start[0],
            start_y: c.start[1],
            steps_mujoco: c.steps_mujoco,
            steps_light: c.steps_light,
            err_mean: c.error.mean,
            err_p95: c.error.p95,
            err_max: c.error.max,
            first_above_0_1: c.error.first_above_0_1,
            first_above_0_5: c.error.first_above_0_5,
            contact_steps_mujoco: c.contact_steps_mujoco,
            contact_steps_light: c.contact_steps_light,
            contact_events_mujoco: c.contact_events_mujoco,
            contact_events_light: c.contact_events_light,
            success_mujoco: c.success_mujoco,
            success_light: c.success_light,
        })
        .collect();
    let errors: Vec<ErrorRow> = report
        .cases
        .iter()
        .flat_map(|c| {
            c.errors.iter().enumerate().map(|(step, &error)| ErrorRow {
                case: c.name.clone(),
                step,
                error,
            })
        })
        .collect();
    write_csv(&dir.join("cases.csv"), &cases)?;
    write_csv(&dir.join("errors.csv"), &errors)?;

    // Figures: error over time for a few representative cases, and overlaid trajectories.
    let picked = representative(report);
    let series: Vec<Series> = picked
        .iter()
        .map(|&i| {
            let c = &report.cases[i];
            Series {
                name: c.name.clone(),
                points: c
                    .errors
                    .iter()
                    .enumerate()
                    .map(|(t, &e)| (t as f64, e))
                    .collect(),
            }
        })
        .collect();
    line_chart(
        &dir.join("error_vs_time"),
        "MuJoCo vs lightweight simulator",
        "step (0.01 s)",
        "position error",
        &series,
    )?;
    let layout = Layout::named(&report.config.layout).expect("validated when the run started");
    let mut paths = Vec::new();
    for &i in picked.iter().take(3) {
        let c = &report.cases[i];
        let pts = |t: &super::Trace| t.positions.iter().map(|p| (p[0], p[1])).collect();
        paths.push(Series {
            name: format!("{} (MuJoCo)", c.name),
            points: pts(&c.traces.0),
        });
        paths.push(Series {
            name: format!("{} (light)", c.name),
            points: pts(&c.traces.1),
        });
    }
    let offset = 1.0 - PARTICLE_OFFSET[0];
    maze_paths(
        &dir.join("trajectories"),
        "Trajectories in both simulators",
        &layout,
        offset,
        &paths,
        &[],
    )?;
    write(dir.join("report.md"), &markdown(report))
}

/// The first random, the first push and the longest closed-loop case.
fn representative(report: &FidelityReport) -> Vec<usize> {
    let find = |pred: &dyn Fn(&super::CaseResult) -> bool| report.cases.iter().position(pred);
    let mut out: Vec<usize> = [
        find(&|c| c.kind == "closed-loop" && c.name.contains("goal 8")),
        find(&|c| c.name.contains("random0")),
        find(&|c| c.name.contains("push+x")),
        find(&|c| c.kind == "closed-loop"),
    ]
    .into_iter()
    .flatten()
    .collect();
    out.dedup();
    out
}

fn markdown(report: &FidelityReport) -> String {
    let mut md =
        String::from("# Physics fidelity: MuJoCo point maze vs the lightweight simulator\n\n");
    md.push_str(
        "Both simulate D4RL maze2d's point mass (4.18879 kg, damping 1, ±100 N, velocity clipped to ±5, \
         dt 0.01). MuJoCo integrates with Euler (damping implicit) and soft, 2 mm-margin contacts; the \
         lightweight simulator uses the same semi-implicit Euler step and rigid wall squares with a \
         projection response.\n\n![error over time](error_vs_time.png)\n\n![trajectories](trajectories.png)\n\n",
    );
    for kind in ["open-loop", "closed-loop"] {
        let cases: Vec<_> = report.cases.iter().filter(|c| c.kind == kind).collect();
        if cases.is_empty() {
            continue;
        }
        let n = cases.len() as f64;
        let mean = cases.iter().map(|c| c.error.mean).sum::<f64>() / n;
        let p95 = cases.iter().map(|c| c.error.p95).sum::<f64>() / n;
        let max = cases.iter().map(|c| c.error.max).fold(0.0, f64::max);
        let early: Vec<usize> = cases
            .iter()
            .filter_map(|c| c.error.first_above_0_1)
            .collect();
        writeln!(
            md,
            "## {kind} ({} cases)\n\nMean error {mean:.4}, mean p95 {p95:.4}, max {max:.4}; error exceeded 0.1 in {} cases (earliest at step {}), 0.5 in {}. Wall-contact steps: MuJoCo {}, light {}; contact events: MuJoCo {}, light {}.\n",
            cases.len(),
            early.len(),
            early.iter().min().map_or_else(|| "-".into(), |s| s.to_string()),
            cases.iter().filter(|c| c.error.first_above_0_5.is_some()).count(),
            cases.iter().map(|c| c.contact_steps_mujoco).sum::<usize>(),
            cases.iter().map(|c| c.contact_steps_light).sum::<usize>(),
            cases.iter().map(|c| c.contact_events_mujoco).sum::<usize>(),
            cases.iter().map(|c| c.contact_events_light).sum::<usize>(),
        )
        .expect("String write");
    }
    md.push_str("## Success agreement of the waypoint expert\n\n| goals | n | MuJoCo success | light success | agree |\n|---|---|---|---|---|\n");
    for a in &report.agreement {
        writeln!(
            md,
            "| {:?} | {} | {} | {} | {} |",
            a.goals, a.n, a.success_mujoco, a.success_light, a.agree
        )
        .expect("String write");
    }
    md.push_str("\n## What makes them differ, measured\n\nEach row switches one difference off and reruns the same cases: the error with the difference present and without it.\n\n| factor | how | cases | mean error with | max with | mean without | max without |\n|---|---|---|---|---|---|---|\n");
    for e in &report.effects {
        writeln!(
            md,
            "| {} | {} | {} | {:.3e} | {:.3e} | {:.3e} | {:.3e} |",
            e.factor,
            e.how_switched,
            e.cases,
            e.mean_error_with,
            e.max_error_with,
            e.mean_error_without,
            e.max_error_without
        )
        .expect("String write");
    }
    md.push_str("\nPer-case numbers: `cases.csv`; per-step errors: `errors.csv`; everything: `fidelity.json`.\n");
    md
}
