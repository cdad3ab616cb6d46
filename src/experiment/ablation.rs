//! The paper's meta-RL ablation (appendix "Meta-reinforcement Learning Method Ablation"):
//! SiMPL, PEARL, BC+PEARL and BC+MAML meta-trained on training distributions of increasing
//! difficulty, compared by their success during meta-training against the environment steps
//! it took. `simpl ablation` reads each run directory's meta-training logs (whichever of the
//! four methods it holds) and writes `ablation.csv`, one figure per distribution and
//! `report.md`.
//!
//! The success is that of the episodes that act on what was inferred or adapted: SiMPL's and
//! BC+PEARL's posterior-embedding episodes, PEARL's posterior-z episodes, BC+MAML's episodes
//! after the inner step. Environment steps count the meta-training epochs' episodes, not the
//! warm-up: SiMPL's high-level transitions × the skill horizon K (which overcounts a successful
//! episode's last, partial skill by fewer than K steps), BC+PEARL's and PEARL's transitions, and
//! BC+MAML's steps before and after adaptation.

use std::fmt::Write;
use std::path::{Path, PathBuf};

use serde::Serialize;

use super::episode_rows::read_rows;
use super::preset::{Preset, PresetError};
use crate::plot::{OutputError, Series, line_chart};
use crate::table::{trailing_mean, write_csv};

/// Why the ablation's report cannot be made.
#[derive(Debug, thiserror::Error)]
pub enum AblationError {
    /// A run directory's `config.toml` cannot be read as a preset.
    #[error("{dir}: config.toml: {source}")]
    Config {
        /// The run directory.
        dir: PathBuf,
        /// Why.
        #[source]
        source: Box<PresetError>,
    },
    /// A run directory holds none of the four methods' meta-training logs.
    #[error(
        "{dir}: no meta-training log of SiMPL (meta/), PEARL (pearl/), BC+PEARL (bc-pearl/) or BC+MAML (bc-maml/)"
    )]
    Empty {
        /// The run directory.
        dir: PathBuf,
    },
    /// A log lacks a column the ablation reads.
    #[error("{path}: no column {column:?} in row {row}")]
    Column {
        /// The log.
        path: PathBuf,
        /// The column.
        column: &'static str,
        /// The row, from 0.
        row: usize,
    },
    /// The output could not be written.
    #[error(transparent)]
    Output(#[from] OutputError),
}

/// One method's meta-training on one distribution: success against environment steps.
#[derive(Debug, Clone, PartialEq)]
pub struct MetaCurve {
    /// The method as the paper names it.
    pub method: &'static str,
    /// Cumulative environment steps at the end of each epoch or outer step.
    pub env_steps: Vec<f64>,
    /// That epoch's success.
    pub success: Vec<f64>,
}

/// A row of `ablation.csv`.
#[derive(Debug, Clone, Default, Serialize)]
struct AblationRow {
    distribution: String,
    method: String,
    env_steps: f64,
    success: f64,
}

/// The meta-training curves a run directory holds, in the paper's order.
pub fn meta_curves(dir: &Path) -> Result<Vec<MetaCurve>, AblationError> {
    let preset = Preset::load(&dir.join("config.toml").to_string_lossy()).map_err(|e| {
        AblationError::Config {
            dir: dir.to_path_buf(),
            source: Box::new(e),
        }
    })?;
    // (method, log, steps per logged transition, whether the column is already cumulative)
    let sources: [(&'static str, &str, &'static str, f64, bool); 4] = [
        (
            "SiMPL",
            "meta",
            "transitions",
            preset.skills.horizon as f64,
            false,
        ),
        ("BC+PEARL", "bc-pearl", "transitions", 1.0, false),
        ("PEARL", "pearl", "transitions", 1.0, false),
        ("BC+MAML", "bc-maml", "env_steps", 1.0, true),
    ];
    let mut curves = Vec::new();
    for (method, folder, steps_column, per, cumulative) in sources {
        let path = dir.join(folder).join("metrics.csv");
        let Some(rows) = read_rows(&path) else {
            continue;
        };
        let mut total = 0.0;
        let (mut env_steps, mut success) = (Vec::new(), Vec::new());
        for (i, row) in rows.iter().enumerate() {
            let get = |column: &'static str| {
                row.get(column)
                    .copied()
                    .ok_or_else(|| AblationError::Column {
                        path: path.clone(),
                        column,
                        row: i,
                    })
            };
            let steps = get(steps_column)? * per;
            total = if cumulative { steps } else { total + steps };
            env_steps.push(total);
            success.push(get("post_success")?);
        }
        curves.push(MetaCurve {
            method,
            env_steps,
            success,
        });
    }
    if curves.is_empty() {
        return Err(AblationError::Empty {
            dir: dir.to_path_buf(),
        });
    }
    Ok(curves)
}

fn mean(v: &[f64]) -> f64 {
    let finite: Vec<f64> = v.iter().copied().filter(|x| x.is_finite()).collect();
    finite.iter().sum::<f64>() / finite.len().max(1) as f64
}

/// The mean success of a curve's first and last tenth of its rows (at least one row each).
pub fn first_and_last(curve: &MetaCurve) -> (f64, f64) {
    let n = curve.success.len();
    let k = (n / 10).max(1).min(n);
    (mean(&curve.success[..k]), mean(&curve.success[n - k..]))
}

/// Reads every `(label, run directory)` and writes the ablation's table, figures and report
/// into `out`; returns the report.
pub fn ablation_report(runs: &[(String, PathBuf)], out: &Path) -> Result<String, AblationError> {
    let io = |path: &Path| {
        let path = path.to_path_buf();
        move |source| OutputError::Io { path, source }
    };
    crate::files::create_dir_all(out).map_err(io(out))?;
    let mut rows = Vec::new();
    let mut md = String::from(
        "# Meta-RL ablation: meta-training success against environment steps\n\nThe success of the episodes that act on what each method inferred or adapted (SiMPL's and BC+PEARL's posterior-embedding episodes, PEARL's posterior-z episodes, BC+MAML's episodes after the inner step) on the training distribution's tasks, over the first and the last tenth of each meta-training's epochs; environment steps of the epochs, without the warm-up (`experiment::ablation`). The paper: every method but BC+MAML (on-policy, needing far more steps) solves the easy distribution; on the medium one BC+PEARL and SiMPL learn faster than PEARL; on the hard one (the main experiments' goals) only SiMPL learns.\n\n| distribution | run | method | environment steps | success, first tenth | success, last tenth |\n|---|---|---|---|---|---|\n",
    );
    for (label, dir) in runs {
        let curves = meta_curves(dir)?;
        let mut series = Vec::new();
        for c in &curves {
            let (first, last) = first_and_last(c);
            writeln!(
                md,
                "| {label} | `{}` | {} | {:.3e} | {first:.3} | {last:.3} |",
                dir.display(),
                c.method,
                c.env_steps.last().copied().unwrap_or(0.0),
            )
            .expect("String write");
            for (&x, &y) in c.env_steps.iter().zip(&c.success) {
                rows.push(AblationRow {
                    distribution: label.clone(),
                    method: c.method.into(),
                    env_steps: x,
                    success: y,
                });
            }
            let smooth = trailing_mean(&c.success, 10);
            series.push(Series {
                name: c.method.into(),
                points: c.env_steps.iter().copied().zip(smooth).collect(),
            });
        }
        line_chart(
            &out.join(label),
            &format!("Meta-training on {label} (success, trailing mean of 10)"),
            "environment steps",
            "success",
            &series,
        )
        .map_err(OutputError::from)?;
    }
    md.push('\n');
    for (label, _) in runs {
        write!(md, "![{label}]({label}.png) ").expect("String write");
    }
    md.push('\n');
    write_csv(&out.join("ablation.csv"), &rows).map_err(OutputError::from)?;
    let path = out.join("report.md");
    std::fs::write(&path, &md).map_err(io(&path))?;
    Ok(md)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn write(dir: &Path, folder: &str, text: &str) {
        std::fs::create_dir_all(dir.join(folder)).unwrap();
        std::fs::write(dir.join(folder).join("metrics.csv"), text).unwrap();
    }

    #[test]
    fn curves_count_each_methods_environment_steps() {
        let dir = tempfile::tempdir().unwrap();
        let run = dir.path().join("run");
        std::fs::create_dir_all(&run).unwrap();
        std::fs::write(
            run.join("config.toml"),
            "# resolved\nname = \"r\"\n[skills]\nhorizon = 10\n",
        )
        .unwrap();
        write(
            &run,
            "meta",
            "epoch,post_success,transitions\n0,0.5,400\n1,1,200\n",
        );
        write(&run, "pearl", "epoch,post_success,transitions\n0,0,4000\n");
        write(
            &run,
            "bc-maml",
            "iteration,post_success,env_steps\n0,0.25,800\n1,0.75,1600\n",
        );
        let curves = meta_curves(&run).unwrap();
        let names: Vec<&str> = curves.iter().map(|c| c.method).collect();
        assert_eq!(names, ["SiMPL", "PEARL", "BC+MAML"]);
        assert_eq!(curves[0].env_steps, vec![4000.0, 6000.0]);
        assert_eq!(curves[1].env_steps, vec![4000.0]);
        assert_eq!(curves[2].env_steps, vec![800.0, 1600.0]);
        assert_eq!(first_and_last(&curves[0]), (0.5, 1.0));

        let out = dir.path().join("out");
        let md = ablation_report(&[("easy".into(), run.clone())], &out).unwrap();
        assert!(md.contains("| easy | "), "{md}");
        assert!(md.contains("| BC+MAML | 1.600e3 | 0.250 | 0.750 |"), "{md}");
        assert!(out.join("easy.png").is_file() && out.join("ablation.csv").is_file());
        let csv = std::fs::read_to_string(out.join("ablation.csv")).unwrap();
        assert_eq!(csv.lines().count(), 1 + 5);

        // A column missing from a log is named.
        write(&run, "pearl", "epoch,success,transitions\n0,0,4000\n");
        let e = meta_curves(&run).unwrap_err().to_string();
        assert!(e.contains("post_success") && e.contains("pearl"), "{e}");
        let empty = dir.path().join("empty");
        std::fs::create_dir_all(&empty).unwrap();
        std::fs::write(empty.join("config.toml"), "name = \"e\"\n").unwrap();
        assert!(
            meta_curves(&empty)
                .unwrap_err()
                .to_string()
                .contains("no meta-training log")
        );
    }
}
