//! Running one unit of a sweep: its dependencies' artefacts copied in, its preset's pipeline
//! (which resumes from its checkpoints), and a `sweep.json` marker once it has finished, so a
//! sweep started again, or a requeued Slurm element, runs only what is not done.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use tch::Device;

use super::plan::{Plan, Unit};
use crate::experiment::pipeline::{PipelineError, run_pipeline};

/// The marker a finished unit leaves in its directory.
pub const DONE_MARKER: &str = "sweep.json";

/// Why a unit could not run.
#[derive(Debug, thiserror::Error)]
pub enum UnitError {
    /// No unit of that name in the plan.
    #[error("the plan {plan} has no unit {name:?} (units: {known})")]
    Unknown {
        /// The plan.
        plan: PathBuf,
        /// The name asked for.
        name: String,
        /// The plan's units.
        known: String,
    },
    /// A unit it starts from has not finished.
    #[error("unit {unit} needs {dependency}, which has not finished (no {marker})")]
    NotReady {
        /// The unit.
        unit: String,
        /// The unfinished dependency.
        dependency: String,
        /// The marker that would say it finished.
        marker: PathBuf,
    },
    /// The unit's pipeline failed.
    #[error("unit {unit}: {source}")]
    Pipeline {
        /// The unit.
        unit: String,
        /// The pipeline's error.
        #[source]
        source: Box<PipelineError>,
    },
    /// A file cannot be copied or written.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        #[source]
        source: std::io::Error,
    },
}

/// `sweep.json`: the unit finished, and how long its last invocation took.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DoneMarker {
    /// The unit.
    pub unit: String,
    /// Seconds of the invocation that finished it.
    pub seconds: f64,
}

/// Whether `unit` has finished.
pub fn is_done(unit: &Unit) -> bool {
    unit.dir.join(DONE_MARKER).is_file()
}

fn copy(from: &Path, to: &Path) -> Result<(), UnitError> {
    let io = |path: &Path| {
        let path = path.to_path_buf();
        move |source| UnitError::Io { path, source }
    };
    if let Some(parent) = to.parent() {
        crate::files::create_dir_all(parent).map_err(io(parent))?;
    }
    // A copy, not a link: a cell stays usable if the shared folder is moved or cleaned.
    let tmp = to.with_extension("partial");
    std::fs::copy(from, &tmp).map_err(io(from))?;
    std::fs::rename(&tmp, to).map_err(io(to))
}

/// Runs unit `name` of `plan` (or resumes it); does nothing if it has finished already.
/// `threads` replaces the preset's worker threads (0 keeps them).
pub fn run_unit(
    plan: &Plan,
    name: &str,
    threads: usize,
    device: Device,
) -> Result<bool, UnitError> {
    let unit = plan.unit_named(name).ok_or_else(|| UnitError::Unknown {
        plan: plan.path.clone(),
        name: name.into(),
        known: plan
            .units
            .iter()
            .map(|u| u.name.as_str())
            .collect::<Vec<_>>()
            .join(", "),
    })?;
    // One writer per unit: a second invocation (an orphan of a killed sweep still running, or
    // the same unit submitted twice) waits here, then finds it finished.
    let lock = unit.dir.join(".sweep.lock");
    let _lock = crate::files::lock_exclusive(&lock).map_err(|source| UnitError::Io {
        path: lock.clone(),
        source,
    })?;
    if is_done(unit) {
        return Ok(false);
    }
    for dep in plan.dependencies(unit) {
        if !is_done(dep) {
            return Err(UnitError::NotReady {
                unit: unit.name.clone(),
                dependency: dep.name.clone(),
                marker: dep.dir.join(DONE_MARKER),
            });
        }
    }
    let artefact = |dep: &Option<String>, sub: &str, file: &str| -> Result<(), UnitError> {
        if let Some(dep) = dep.as_deref().and_then(|d| plan.unit_named(d)) {
            let to = unit.dir.join(sub).join(file);
            if !to.is_file() {
                copy(&dep.dir.join(sub).join(file), &to)?;
            }
        }
        Ok(())
    };
    artefact(&unit.skills_from, "skills", "skills.safetensors")?;
    artefact(&unit.meta_from, "meta", "meta.safetensors")?;
    let mut preset = unit.preset.clone();
    if threads > 0 {
        preset.expert.threads = threads;
        preset.meta.threads = threads;
        preset.target.threads = threads;
    }
    let parent = unit.dir.parent().expect("a unit's folder has a parent");
    let start = std::time::Instant::now();
    run_pipeline(&preset, parent, device).map_err(|source| UnitError::Pipeline {
        unit: unit.name.clone(),
        source: Box::new(source),
    })?;
    let marker = DoneMarker {
        unit: unit.name.clone(),
        seconds: start.elapsed().as_secs_f64(),
    };
    let path = unit.dir.join(DONE_MARKER);
    let tmp = path.with_extension("partial");
    let text = serde_json::to_string_pretty(&marker).expect("a marker serialises");
    std::fs::write(&tmp, text)
        .and_then(|()| std::fs::rename(&tmp, &path))
        .map_err(|source| UnitError::Io { path, source })?;
    Ok(true)
}
