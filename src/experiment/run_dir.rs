//! Run directories: `runs/<name>/` with the resolved config, metrics and a report.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use super::expert::ExpertReport;
use super::preset::Preset;
use crate::resumable::git_revision;
use crate::table::{TableError, write_csv};

/// Why a run directory or one of its files could not be written.
#[derive(Debug, thiserror::Error)]
pub enum RunDirError {
    /// The folder or a file in it could not be created or written.
    #[error("cannot write {path}: {source}")]
    Io {
        /// The folder or file.
        path: PathBuf,
        /// The underlying I/O error.
        #[source]
        source: std::io::Error,
    },
    /// The resolved preset could not be serialised as TOML.
    #[error("cannot serialise the resolved config: {0}")]
    Config(#[from] toml::ser::Error),
    /// The expert report could not be serialised as JSON.
    #[error("cannot serialise the expert report: {0}")]
    Report(#[from] serde_json::Error),
    /// `expert.csv` could not be written.
    #[error(transparent)]
    Table(#[from] TableError),
}

/// A run's output folder.
pub struct RunDir {
    root: PathBuf,
}

fn write(path: &Path, text: &str) -> Result<(), RunDirError> {
    std::fs::write(path, text).map_err(|source| RunDirError::Io {
        path: path.to_path_buf(),
        source,
    })
}

impl RunDir {
    /// Creates `<base>/<preset name>/` and writes the resolved config with the revision.
    pub fn create(base: &Path, preset: &Preset) -> Result<Self, RunDirError> {
        let root = base.join(&preset.name);
        crate::files::create_dir_all(&root).map_err(|source| RunDirError::Io {
            path: root.clone(),
            source,
        })?;
        let config = preset.to_toml()?;
        let header = format!(
            "# resolved config of run {:?}\n# git revision: {}\n# simpl {}\n",
            preset.name,
            git_revision(),
            env!("CARGO_PKG_VERSION")
        );
        write(&root.join("config.toml"), &(header + &config))?;
        Ok(RunDir { root })
    }

    /// The folder, `<base>/<preset name>/`.
    pub fn path(&self) -> &Path {
        &self.root
    }

    /// Writes `expert.csv` (one row per episode), `expert.json` and `report.md`.
    pub fn write_expert(&self, report: &ExpertReport, title: &str) -> Result<(), RunDirError> {
        write_csv(&self.root.join("expert.csv"), &report.episodes)?;
        let json = serde_json::to_string_pretty(report)?;
        write(&self.root.join("expert.json"), &json)?;
        write(
            &self.root.join("report.md"),
            &expert_markdown(report, title),
        )
    }
}

/// The title of the point-maze expert's report on `layout`.
pub fn waypoint_expert_title(layout: &str) -> String {
    if layout == "simpl-seed0" {
        "Waypoint expert on the SiMPL maze".into()
    } else {
        format!("Waypoint expert on {layout}")
    }
}

/// The human-readable summary under the heading `title`: success and steps per goal.
pub fn expert_markdown(report: &ExpertReport, title: &str) -> String {
    let mut md = format!("# {title}\n\n");
    writeln!(
        md,
        "Success {:.1}% over {} episodes; {} env steps in {:.2} s = {:.0} steps/s on {} threads.\n",
        100.0 * report.success_rate(),
        report.episodes.len(),
        report.total_steps,
        report.seconds,
        report.steps_per_second,
        report.threads
    )
    .expect("String write");
    md.push_str("| goal | (x, y) | success | mean steps |\n|---|---|---|---|\n");
    let n_goals = report
        .episodes
        .iter()
        .map(|e| e.goal_index + 1)
        .max()
        .unwrap_or(0);
    for g in 0..n_goals {
        let eps: Vec<_> = report
            .episodes
            .iter()
            .filter(|e| e.goal_index == g)
            .collect();
        let wins = eps.iter().filter(|e| e.success).count();
        let mean = eps.iter().map(|e| e.steps as f64).sum::<f64>() / eps.len().max(1) as f64;
        writeln!(
            md,
            "| {g} | ({}, {}) | {wins}/{} | {mean:.0} |",
            eps[0].goal_x,
            eps[0].goal_y,
            eps.len()
        )
        .expect("String write");
    }
    md
}
