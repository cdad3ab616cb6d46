//! `simpl sweep collect`: every finished cell's target runs into one report: per cell and
//! method, the runs (tasks × seeds), the score at episodes 0 and 20 and the mean over episodes
//! 20–60, each as mean ± standard error over the runs; the same rows as `summary.csv`; and the
//! mean curves as one figure. The report holds no wall clock or path, so two sweeps of the same
//! plan (say, locally and on Slurm) collect to the same text.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use serde::Serialize;

use super::plan::{Plan, Unit};
use super::unit::is_done;
use crate::experiment::curves::{Curve, RunScores, mean_std_se, method_name};
use crate::experiment::episode_rows::read_rows;
use crate::experiment::preset::Stage;
use crate::experiment::target::{EnvKind, Method};
use crate::plot::{Series, line_chart};
use crate::table::{trailing_mean, write_csv};

/// Why collecting failed.
#[derive(Debug, thiserror::Error)]
pub enum CollectError {
    /// A finished cell lacks a target run's metrics.
    #[error("cell {cell}: {path}: missing or unreadable (the cell is marked finished)")]
    Metrics {
        /// The cell.
        cell: String,
        /// The metrics file.
        path: PathBuf,
    },
    /// The cell's task list cannot be read.
    #[error("cell {cell}: {source}")]
    Tasks {
        /// The cell.
        cell: String,
        /// The task list's error.
        #[source]
        source: crate::env::EnvError,
    },
    /// The report cannot be written.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        #[source]
        source: std::io::Error,
    },
    /// `summary.csv` cannot be written.
    #[error(transparent)]
    Table(#[from] crate::table::TableError),
    /// The figure cannot be drawn.
    #[error(transparent)]
    Plot(#[from] crate::plot::PlotError),
}

/// One line of `summary.csv`.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct SummaryRow {
    /// The cell.
    pub cell: String,
    /// Its axis values, `axis=value` joined by `; `.
    pub values: String,
    /// SiMPL, SPiRL or SAC.
    pub method: String,
    /// Runs (tasks × seeds).
    pub runs: usize,
    /// Mean score at episode 0.
    pub episode0: f64,
    /// Mean score at episode 20.
    pub episode20: f64,
    /// Mean over episodes 20–60 (as many as the runs have), mean over runs.
    pub window_mean: f64,
    /// Its standard error over the runs.
    pub window_se: f64,
}

fn method_of(stage: Stage) -> Option<Method> {
    match stage {
        Stage::Simpl => Some(Method::Simpl),
        Stage::Spirl => Some(Method::Spirl),
        Stage::Sac => Some(Method::Sac),
        Stage::Pearl => Some(Method::Pearl),
        Stage::PearlFt => Some(Method::PearlFt),
        Stage::BcPearl => Some(Method::BcPearl),
        Stage::Mtrl => Some(Method::Mtrl),
        _ => None,
    }
}

/// The curves of a finished cell, one per method it ran.
fn cell_curves(cell: &Unit) -> Result<Vec<Curve>, CollectError> {
    let t = &cell.preset.target;
    let tasks = t.tasks.indices().map_err(|source| CollectError::Tasks {
        cell: cell.name.clone(),
        source,
    })?;
    let mut curves = Vec::new();
    for method in cell.preset.stages.iter().filter_map(|&s| method_of(s)) {
        let mut runs = Vec::new();
        let mut conditioning = 0;
        for &task in &tasks {
            for &seed in &t.seeds {
                let path = cell
                    .dir
                    .join("targets")
                    .join(format!(
                        "{}-task{task}-seed{seed}",
                        format!("{method:?}").to_lowercase()
                    ))
                    .join("metrics.csv");
                let rows = read_rows(&path).ok_or_else(|| CollectError::Metrics {
                    cell: cell.name.clone(),
                    path: path.clone(),
                })?;
                let value = |r: &std::collections::BTreeMap<String, f64>, k: &str| {
                    r.get(k).copied().unwrap_or(0.0)
                };
                conditioning = rows
                    .iter()
                    .take_while(|r| value(r, "conditioning") > 0.0)
                    .count();
                let scores = rows
                    .iter()
                    .map(|r| match t.env {
                        EnvKind::Maze | EnvKind::Ant => value(r, "success"),
                        EnvKind::Kitchen => value(r, "subtasks"),
                    })
                    .collect();
                runs.push(RunScores {
                    task,
                    seed,
                    scores,
                    completed: Vec::new(),
                });
            }
        }
        curves.push(Curve {
            method,
            conditioning,
            runs,
        });
    }
    Ok(curves)
}

/// Axes whose values are seeds: cells that differ only in them are one setting.
const SEED_AXES: [&str; 2] = ["seed", "target.seeds"];

/// The cells pooled over their seeds: per setting (the other axes' values) and method, each
/// seed's mean over its target tasks, then the mean over seeds ± its standard error.
fn seed_table(groups: &[(String, &'static str, Vec<RunScores>)]) -> String {
    let mut md = String::from(
        "\n## Over seeds\n\nCells that differ only in their seeds pooled: per seed the mean over its target tasks, then the mean over seeds ± its standard error over seeds.\n\n| values | method | seeds | runs | episode 0 | episode 20 | episodes 20–60 |\n|---|---|---|---|---|---|---|\n",
    );
    for (values, method, runs) in groups {
        let mut seeds: Vec<u64> = runs.iter().map(|r| r.seed).collect();
        seeds.sort_unstable();
        seeds.dedup();
        let per_seed = |score: &dyn Fn(&RunScores) -> Option<f64>| -> Vec<f64> {
            seeds
                .iter()
                .filter_map(|&s| {
                    let v: Vec<f64> = runs
                        .iter()
                        .filter(|r| r.seed == s)
                        .filter_map(score)
                        .collect();
                    (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64)
                })
                .collect()
        };
        let at = |e: usize| move |r: &RunScores| r.scores.get(e).copied();
        let window = |r: &RunScores| {
            let w = r.scores.get(20..r.scores.len().min(61))?;
            (!w.is_empty()).then(|| w.iter().sum::<f64>() / w.len() as f64)
        };
        let cell = |v: Vec<f64>| {
            let (m, _, se) = mean_std_se(&v);
            if v.is_empty() {
                "–".to_string()
            } else if se.is_nan() {
                format!("{m:.3}")
            } else {
                format!("{m:.3} ± {se:.3}")
            }
        };
        writeln!(
            md,
            "| {} | {method} | {} | {} | {} | {} | {} |",
            if values.is_empty() { "–" } else { values },
            seeds.len(),
            runs.len(),
            cell(per_seed(&at(0))),
            cell(per_seed(&at(20))),
            cell(per_seed(&window)),
        )
        .expect("writing to a string");
    }
    md
}

fn write(path: &Path, text: &str) -> Result<(), CollectError> {
    std::fs::write(path, text).map_err(|source| CollectError::Io {
        path: path.to_path_buf(),
        source,
    })
}

/// Collects every finished cell of `plan` into `report.md`, `summary.csv` and
/// `curves.{png,svg}` in the sweep's root; returns the report.
pub fn collect(plan: &Plan) -> Result<String, CollectError> {
    let cells: Vec<&Unit> = plan.cells().collect();
    let finished: Vec<&Unit> = cells.iter().copied().filter(|c| is_done(c)).collect();
    let mut rows = Vec::new();
    let mut series = Vec::new();
    let mut by_seed: Vec<(String, &'static str, Vec<RunScores>)> = Vec::new();
    for cell in &finished {
        let values = cell
            .values
            .iter()
            .map(|(a, v)| format!("{a}={v}"))
            .collect::<Vec<_>>()
            .join("; ");
        let others = cell
            .values
            .iter()
            .filter(|(a, _)| !SEED_AXES.contains(&a.as_str()))
            .map(|(a, v)| format!("{a}={v}"))
            .collect::<Vec<_>>()
            .join("; ");
        for c in cell_curves(cell)? {
            let method = method_name(c.method);
            match by_seed
                .iter_mut()
                .find(|(v, m, _)| *v == others && *m == method)
            {
                Some((_, _, runs)) => runs.extend(c.runs.iter().cloned()),
                None => by_seed.push((others.clone(), method, c.runs.clone())),
            }
            let at = |e: usize| c.at(e).map_or(f64::NAN, |x| x.0);
            let (window_mean, window_se) = match c.window(20, 60) {
                Some((means, _)) => {
                    let (m, _, se) = mean_std_se(&means);
                    (m, se)
                }
                None => (f64::NAN, f64::NAN),
            };
            let mean: Vec<f64> = (0..c.episodes()).map(at).collect();
            series.push(Series {
                name: format!("{} {}", cell.name, method_name(c.method)),
                points: trailing_mean(&mean, 10)
                    .into_iter()
                    .enumerate()
                    .map(|(i, v)| (i as f64, v))
                    .collect(),
            });
            rows.push(SummaryRow {
                cell: cell.name.clone(),
                values: values.clone(),
                method: method_name(c.method).to_string(),
                runs: c.runs.len(),
                episode0: at(0),
                episode20: at(20),
                window_mean,
                window_se,
            });
        }
    }
    let mut md = String::new();
    let axes: Vec<&str> = plan.axes.iter().map(|(a, _)| a.as_str()).collect();
    writeln!(
        md,
        "# Sweep {}\n\n{} cells over the axes {}; {} finished{}. Each score is the mean over a cell's runs (target tasks × seeds) of the per-episode score (maze: success; kitchen: completed subtasks), ± its standard error over the runs.\n",
        plan.name,
        cells.len(),
        if axes.is_empty() {
            "(none)".to_string()
        } else {
            axes.join(", ")
        },
        finished.len(),
        if finished.len() < cells.len() {
            format!(
                " (not yet: {})",
                cells
                    .iter()
                    .filter(|c| !is_done(c))
                    .map(|c| c.name.as_str())
                    .collect::<Vec<_>>()
                    .join(", ")
            )
        } else {
            String::new()
        }
    )
    .expect("writing to a string");
    md.push_str("| cell | values | method | runs | episode 0 | episode 20 | episodes 20–60 |\n|---|---|---|---|---|---|---|\n");
    for r in &rows {
        writeln!(
            md,
            "| {} | {} | {} | {} | {:.3} | {:.3} | {:.3} ± {:.3} |",
            r.cell, r.values, r.method, r.runs, r.episode0, r.episode20, r.window_mean, r.window_se
        )
        .expect("writing to a string");
    }
    md.push_str(&seed_table(&by_seed));
    md.push_str("\n![curves](curves.png)\n");
    let csv = plan.root.join("summary.csv");
    write_csv(&csv, &rows)?;
    if !series.is_empty() {
        let stem = plan.root.join("curves");
        line_chart(
            &stem,
            &format!(
                "Sweep {}: mean score per cell (trailing 10 episodes)",
                plan.name
            ),
            "target-task episode",
            "score",
            &series,
        )?;
    }
    write(&plan.root.join("report.md"), &md)?;
    Ok(md)
}
