//! Carrying a run to another machine: a copy of its directory in which every finished stage's
//! checkpoints are sealed (`crate::resumable::seal_checkpoint`), so that what a session on a
//! fresh machine needs to resume the run costs kilobytes per finished stage, not the replay
//! buffers it no longer needs.
//!
//! A stage is finished when its `timing.json` says so, a run of it when its rows reach the
//! length its `config.toml` asks for. Sealed are the checkpoints of SiMPL's,
//! PEARL's and BC+PEARL's meta-training and of every target-run stage; the rest are small
//! (phase 1, the BC policy, BC+MAML, MTRL's distillation) or still read by a later stage (MTRL's
//! experts, whose replay buffers the distillation learns from), and are copied whole. Unfinished
//! stages are copied whole too, so the copy resumes wherever the run stood.

use std::path::{Path, PathBuf};

use super::pipeline::{stage_dir, stage_name};
use super::preset::Stage;
use super::timing::{TimingError, read_timing};
use crate::resumable::{ResumeError, seal_checkpoint};

/// What carrying did to one stage.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct CarriedStage {
    /// The stage as presets spell it.
    pub stage: String,
    /// Whether its `timing.json` records it finished.
    pub finished: bool,
    /// Checkpoints sealed in the copy.
    pub sealed: usize,
    /// Their bytes before sealing.
    pub bytes_before: u64,
    /// Their bytes after.
    pub bytes_after: u64,
}

/// Why a run cannot be carried.
#[derive(Debug, thiserror::Error)]
pub enum CarryError {
    /// The source has no `config.toml`.
    #[error("{0} is not a run directory (it has no config.toml)")]
    NotARun(PathBuf),
    /// The destination exists and is not empty: nothing is written over.
    #[error("{0} exists and is not empty; carry into a new directory")]
    Occupied(PathBuf),
    /// The destination lies inside the run, which the copy would then copy again.
    #[error("{to} lies inside the run {run}; carry it outside")]
    Inside {
        /// The run.
        run: PathBuf,
        /// The destination.
        to: PathBuf,
    },
    /// A file cannot be copied.
    #[error("cannot copy {from} to {to}: {source}")]
    Copy {
        /// The source file.
        from: PathBuf,
        /// The destination file.
        to: PathBuf,
        /// The I/O error.
        #[source]
        source: std::io::Error,
    },
    /// A stage's `timing.json` cannot be read.
    #[error(transparent)]
    Timing(#[from] TimingError),
    /// A checkpoint cannot be sealed.
    #[error(transparent)]
    Seal(#[from] ResumeError),
    /// A run's `config.toml` is not TOML.
    #[error("{path}: {source}")]
    Config {
        /// The file.
        path: PathBuf,
        /// The parser's error.
        #[source]
        source: toml::de::Error,
    },
}

/// The stages whose checkpoints a finished stage no longer needs, with the run directories
/// they hold (a meta-training's own, or a target stage's runs `targets/<method>-task*`).
const SEALABLE: [Stage; 11] = [
    Stage::Meta,
    Stage::PearlMeta,
    Stage::BcPearlMeta,
    Stage::Spirl,
    Stage::Sac,
    Stage::Simpl,
    Stage::Pearl,
    Stage::PearlFt,
    Stage::BcPearl,
    Stage::Mtrl,
    Stage::BcMaml,
];

/// Copies the run in `run` to `dest` (new or empty), its figures only if `figures`, and seals
/// the checkpoints of its finished stages there; the source is left as it was. Returns one row per sealable stage the run has.
pub fn carry(run: &Path, dest: &Path, figures: bool) -> Result<Vec<CarriedStage>, CarryError> {
    if !run.join("config.toml").is_file() {
        return Err(CarryError::NotARun(run.to_path_buf()));
    }
    if std::fs::read_dir(dest).is_ok_and(|mut d| d.next().is_some()) {
        return Err(CarryError::Occupied(dest.to_path_buf()));
    }
    let absolute = |p: &Path| std::path::absolute(p).unwrap_or_else(|_| p.to_path_buf());
    if absolute(dest).starts_with(absolute(run)) {
        return Err(CarryError::Inside {
            run: run.to_path_buf(),
            to: dest.to_path_buf(),
        });
    }
    copy_tree(run, dest, figures)?;
    let mut rows = Vec::new();
    for stage in SEALABLE {
        let dir = stage_dir(dest, stage);
        if !dir.is_dir() {
            continue;
        }
        let finished = read_timing(&dir)?.finished;
        let mut row = CarriedStage {
            stage: stage_name(stage),
            finished,
            sealed: 0,
            bytes_before: 0,
            bytes_after: 0,
        };
        if finished {
            for checkpoint in stage_checkpoints(dest, stage, &dir) {
                let Some(length) = run_length(&checkpoint)? else {
                    continue;
                };
                let Some(sealing) = seal_checkpoint(&checkpoint, length)? else {
                    continue;
                };
                row.sealed += 1;
                row.bytes_before += sealing.before;
                row.bytes_after += sealing.after;
            }
        }
        rows.push(row);
    }
    Ok(rows)
}

/// The checkpoints of `stage` in the run `run`, whose stage directory is `dir`.
fn stage_checkpoints(run: &Path, stage: Stage, dir: &Path) -> Vec<PathBuf> {
    let latest = |d: &Path| d.join("checkpoints").join("latest.safetensors");
    if matches!(stage, Stage::Meta | Stage::PearlMeta | Stage::BcPearlMeta) {
        return vec![latest(dir)]
            .into_iter()
            .filter(|p| p.is_file())
            .collect();
    }
    // A target stage's directory is `targets/<method>`; its runs are `targets/<method>-task*`.
    let Some(method) = dir.file_name().and_then(|n| n.to_str()) else {
        return Vec::new();
    };
    let prefix = format!("{method}-task");
    let mut found: Vec<PathBuf> = std::fs::read_dir(run.join("targets"))
        .into_iter()
        .flatten()
        .flatten()
        .filter(|e| {
            e.file_name()
                .to_str()
                .is_some_and(|n| n.starts_with(&prefix))
        })
        .map(|e| latest(&e.path()))
        .filter(|p| p.is_file())
        .collect();
    found.sort();
    found
}

/// The length (`episodes` or `epochs`) the checkpoint's run asks for in its `config.toml`; a
/// run without one is copied whole.
fn run_length(checkpoint: &Path) -> Result<Option<usize>, CarryError> {
    let Some(run) = checkpoint.parent().and_then(Path::parent) else {
        return Ok(None);
    };
    let path = run.join("config.toml");
    let Ok(text) = std::fs::read_to_string(&path) else {
        return Ok(None);
    };
    let table: toml::Table = toml::from_str(&text).map_err(|source| CarryError::Config {
        path: path.clone(),
        source,
    })?;
    Ok(table
        .get("config")
        .and_then(|c| c.get("episodes").or_else(|| c.get("epochs")))
        .and_then(toml::Value::as_integer)
        .and_then(|n| usize::try_from(n).ok()))
}

/// Copies `from` into `to`, without interrupted writes, and without PNG and SVG figures unless
/// `figures` (every stage draws them again when the run reads it back).
fn copy_tree(from: &Path, to: &Path, figures: bool) -> Result<(), CarryError> {
    let err = |from: &Path, to: &Path| {
        let (from, to) = (from.to_path_buf(), to.to_path_buf());
        move |source| CarryError::Copy { from, to, source }
    };
    crate::files::create_dir_all(to).map_err(err(from, to))?;
    for entry in std::fs::read_dir(from).map_err(err(from, to))? {
        let entry = entry.map_err(err(from, to))?;
        let (src, dst) = (entry.path(), to.join(entry.file_name()));
        if entry.file_type().map_err(err(&src, &dst))?.is_dir() {
            copy_tree(&src, &dst, figures)?;
        } else if src.extension().is_some_and(|e| e == "tmp") {
            // A write a kill interrupted: never read, possibly a whole checkpoint's size.
        } else if !figures && src.extension().is_some_and(|e| e == "png" || e == "svg") {
        } else {
            std::fs::copy(&src, &dst).map_err(err(&src, &dst))?;
        }
    }
    Ok(())
}
