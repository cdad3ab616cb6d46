//! The Slurm backend: one batch script per dependency level (skills, meta, cells), each a job
//! array over that level's unfinished units, submitted with `sbatch --array` and chained with
//! `--dependency=afterok:`; every element runs `simpl sweep unit`, so a preempted or requeued
//! element resumes from its checkpoints. Status comes from the units' markers and `squeue`.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;

use serde::{Deserialize, Serialize};

use super::local::UnitCommand;
use super::plan::{Plan, Unit, UnitKind};
use super::unit::is_done;

/// Slurm resources of each array element.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SlurmSettings {
    /// `--partition` (empty: the cluster's default).
    pub partition: String,
    /// `--time` per array element.
    pub time: String,
    /// `--cpus-per-task` (also the unit's worker threads).
    pub cpus_per_task: usize,
    /// `--mem` per array element.
    pub mem: String,
    /// Further `#SBATCH` options, one per entry (e.g. `--account=lab`).
    pub extra: Vec<String>,
}

impl Default for SlurmSettings {
    fn default() -> Self {
        SlurmSettings {
            partition: String::new(),
            time: "24:00:00".into(),
            cpus_per_task: 2,
            mem: "8G".into(),
            extra: Vec::new(),
        }
    }
}

/// Why the Slurm backend failed.
#[derive(Debug, thiserror::Error)]
pub enum SlurmError {
    /// A Slurm command could not be run, or said no.
    #[error("{command}: {message}")]
    Command {
        /// The command line.
        command: String,
        /// Its error or output.
        message: String,
    },
    /// Units of this plan are still queued or running.
    #[error("{} unit(s) of sweep {plan} are still queued or running ({}): wait for them, or `scancel` them first", units.len(), units.join(", "))]
    StillQueued {
        /// The plan.
        plan: String,
        /// The units in the queue.
        units: Vec<String>,
    },
    /// A script, a log folder or the job record cannot be written or read.
    #[error("{path}: {source}")]
    File {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        #[source]
        source: std::io::Error,
    },
    /// The job record is not the JSON this code writes.
    #[error("{path}: not a record of submitted arrays: {source}")]
    Record {
        /// The record.
        path: PathBuf,
        /// The parse error.
        #[source]
        source: serde_json::Error,
    },
}

/// One submitted array.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SubmittedArray {
    /// The level (0 skills, 1 meta, 2 cells).
    pub level: usize,
    /// Slurm's job id of the array.
    pub job_id: String,
    /// The units, by array index.
    pub units: Vec<String>,
}

/// `slurm/jobs.json`: every array submitted for the plan, newest last.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct JobRecord {
    /// The arrays.
    pub arrays: Vec<SubmittedArray>,
}

fn slurm_dir(plan: &Plan) -> PathBuf {
    plan.root.join("slurm")
}

fn record_path(plan: &Plan) -> PathBuf {
    slurm_dir(plan).join("jobs.json")
}

/// The arrays submitted for `plan` so far.
pub fn read_record(plan: &Plan) -> Result<JobRecord, SlurmError> {
    let path = record_path(plan);
    if !path.is_file() {
        return Ok(JobRecord::default());
    }
    let text = std::fs::read_to_string(&path).map_err(|source| SlurmError::File {
        path: path.clone(),
        source,
    })?;
    serde_json::from_str(&text).map_err(|source| SlurmError::Record { path, source })
}

fn write_file(path: &Path, text: &str) -> Result<(), SlurmError> {
    let err = |source: std::io::Error| SlurmError::File {
        path: path.to_path_buf(),
        source,
    };
    if let Some(dir) = path.parent() {
        crate::files::create_dir_all(dir).map_err(err)?;
    }
    std::fs::write(path, text).map_err(err)
}

fn run(program: &str, args: &[String]) -> Result<String, SlurmError> {
    let command = format!("{program} {}", args.join(" "));
    let out = Command::new(program)
        .args(args)
        .output()
        .map_err(|e| SlurmError::Command {
            command: command.clone(),
            message: format!("cannot run it: {e}"),
        })?;
    if !out.status.success() {
        return Err(SlurmError::Command {
            command,
            message: String::from_utf8_lossy(&out.stderr).trim().to_string(),
        });
    }
    Ok(String::from_utf8_lossy(&out.stdout).into_owned())
}

/// The log of array element `index` of level `level`.
pub fn element_log(plan: &Plan, level: usize, job: &str, index: usize) -> PathBuf {
    slurm_dir(plan)
        .join("logs")
        .join(format!("level{level}-{job}_{index}.out"))
}

/// The batch script of one level: `#SBATCH` resources from the plan, the array's units in
/// `units` (one per line, the array index picks the line).
pub fn batch_script(plan: &Plan, level: usize, units_file: &Path, cmd: &UnitCommand) -> String {
    let s = &plan.slurm;
    let mut lines = vec![
        "#!/bin/bash".to_string(),
        format!("#SBATCH --job-name=simpl-{}-{level}", plan.name),
        format!("#SBATCH --cpus-per-task={}", s.cpus_per_task),
        format!("#SBATCH --mem={}", s.mem),
        format!("#SBATCH --time={}", s.time),
        format!(
            "#SBATCH --output={}",
            shell_quote(
                &slurm_dir(plan)
                    .join("logs")
                    .join(format!("level{level}-%A_%a.out"))
                    .display()
                    .to_string()
            )
        ),
        "#SBATCH --open-mode=append".into(),
        "#SBATCH --requeue".into(),
        "#SBATCH --kill-on-invalid-dep=yes".into(),
    ];
    if !s.partition.is_empty() {
        lines.push(format!("#SBATCH --partition={}", s.partition));
    }
    lines.extend(s.extra.iter().map(|e| format!("#SBATCH {e}")));
    let args = cmd.args("\"$UNIT\"", 0);
    // The unit name is a shell variable here, the rest plain words; `--threads` last.
    let mut words: Vec<String> = args[..args.len() - 1]
        .iter()
        .map(|a| {
            if a.starts_with('"') {
                a.clone()
            } else {
                shell_quote(a)
            }
        })
        .collect();
    words.push("\"$SLURM_CPUS_PER_TASK\"".into());
    lines.extend([
        "set -euo pipefail".into(),
        format!(
            "UNIT=$(sed -n \"$((SLURM_ARRAY_TASK_ID + 1))p\" {})",
            shell_quote(&units_file.display().to_string())
        ),
        "echo \"unit $UNIT, array element ${SLURM_ARRAY_JOB_ID}_${SLURM_ARRAY_TASK_ID} on $(hostname)\"".into(),
        format!("exec {} {}", shell_quote(&cmd.exe.display().to_string()), words.join(" ")),
    ]);
    lines.join("\n") + "\n"
}

fn shell_quote(s: &str) -> String {
    if s.chars()
        .all(|c| c.is_ascii_alphanumeric() || "-_./=:,%".contains(c))
    {
        s.to_string()
    } else {
        format!("'{}'", s.replace('\'', "'\\''"))
    }
}

/// An array element in Slurm's queue.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct QueuedElement {
    /// `<array job id>_<index>`.
    pub element: String,
    /// Its state as `squeue` gives it (`pending`, `running`, …).
    pub state: String,
}

/// This plan's elements still in the queue, by unit.
pub fn queued_units(plan: &Plan) -> Result<BTreeMap<String, QueuedElement>, SlurmError> {
    let record = read_record(plan)?;
    if record.arrays.is_empty() {
        return Ok(BTreeMap::new());
    }
    let ids: Vec<&str> = record.arrays.iter().map(|a| a.job_id.as_str()).collect();
    let out = run(
        "squeue",
        &[
            "--noheader".into(),
            "--array".into(),
            "--format=%i %T".into(),
            format!("--jobs={}", ids.join(",")),
        ],
    )
    .or_else(|e| match &e {
        // squeue refuses ids it has forgotten; then none of them is queued.
        SlurmError::Command { message, .. } if message.contains("Invalid job id") => {
            Ok(String::new())
        }
        _ => Err(e),
    })?;
    let mut queued = BTreeMap::new();
    for line in out.lines() {
        let mut parts = line.split_whitespace();
        let (Some(id), Some(state)) = (parts.next(), parts.next()) else {
            continue;
        };
        let Some((job, index)) = id.split_once('_') else {
            continue;
        };
        let Some(array) = record.arrays.iter().find(|a| a.job_id == job) else {
            continue;
        };
        // A pending array shows as `123_[0-3]`: every listed element is queued.
        let indices: Vec<usize> = if index.starts_with('[') {
            expand_ranges(index.trim_matches(['[', ']']))
        } else {
            index.parse().into_iter().collect()
        };
        for i in indices {
            if let Some(u) = array.units.get(i) {
                let element = QueuedElement {
                    element: format!("{job}_{i}"),
                    state: state.to_lowercase(),
                };
                queued.insert(u.clone(), element);
            }
        }
    }
    Ok(queued)
}

/// `0-2,5` → [0, 1, 2, 5] (a `%limit` suffix ignored).
fn expand_ranges(text: &str) -> Vec<usize> {
    let text = text.split('%').next().unwrap_or_default();
    let mut out = Vec::new();
    for part in text.split(',') {
        match part.split_once('-') {
            Some((a, b)) => {
                if let (Ok(a), Ok(b)) = (a.parse::<usize>(), b.parse::<usize>()) {
                    out.extend(a..=b);
                }
            }
            None => out.extend(part.parse::<usize>()),
        }
    }
    out
}

/// Submits one array per level for the unfinished units, each level after the one before
/// it; returns the arrays submitted (none when every unit has finished).
pub fn submit(plan: &Plan, cmd: &UnitCommand) -> Result<Vec<SubmittedArray>, SlurmError> {
    let queued = queued_units(plan)?;
    if !queued.is_empty() {
        return Err(SlurmError::StillQueued {
            plan: plan.name.clone(),
            units: queued.keys().cloned().collect(),
        });
    }
    let mut record = read_record(plan)?;
    // Slurm opens each element's log itself and fails the element if its folder is missing.
    let logs = slurm_dir(plan).join("logs");
    crate::files::create_dir_all(&logs).map_err(|source| SlurmError::File {
        path: logs.clone(),
        source,
    })?;
    let mut submitted = Vec::new();
    let mut previous: Option<String> = None;
    for kind in [UnitKind::Skills, UnitKind::Meta, UnitKind::Cell] {
        let units: Vec<&Unit> = plan
            .units
            .iter()
            .filter(|u| u.kind == kind && !is_done(u))
            .collect();
        if units.is_empty() {
            continue;
        }
        let level = kind.level();
        let n = record.arrays.len();
        let units_file = slurm_dir(plan).join(format!("level{level}-{n}.units"));
        let names: Vec<String> = units.iter().map(|u| u.name.clone()).collect();
        write_file(&units_file, &(names.join("\n") + "\n"))?;
        let script = slurm_dir(plan).join(format!("level{level}-{n}.sbatch"));
        write_file(&script, &batch_script(plan, level, &units_file, cmd))?;
        let mut args = vec![
            "--parsable".to_string(),
            format!("--array=0-{}", units.len() - 1),
        ];
        if let Some(dep) = &previous {
            args.push(format!("--dependency=afterok:{dep}"));
        }
        args.push(script.display().to_string());
        let out = run("sbatch", &args)?;
        let job_id = out.trim().split(';').next().unwrap_or_default().to_string();
        if job_id.is_empty() || !job_id.chars().all(|c| c.is_ascii_digit()) {
            return Err(SlurmError::Command {
                command: format!("sbatch {}", args.join(" ")),
                message: format!("no job id in its answer {out:?}"),
            });
        }
        let array = SubmittedArray {
            level,
            job_id: job_id.clone(),
            units: names,
        };
        record.arrays.push(array.clone());
        let text = serde_json::to_string_pretty(&record).expect("a record serialises");
        write_file(&record_path(plan), &text)?;
        submitted.push(array);
        previous = Some(job_id);
    }
    Ok(submitted)
}

/// A unit's state as `simpl sweep status` shows it.
#[derive(Debug, Clone, PartialEq)]
pub struct UnitStatus {
    /// The unit.
    pub unit: String,
    /// `done`, `queued`/`running` (with the element), `failed` or `not submitted`.
    pub state: String,
    /// The element's log, where there is one.
    pub log: Option<PathBuf>,
}

/// The final states `sacct` knows of the plan's array elements (`123_4` → `TIMEOUT`), or none
/// where the cluster keeps no accounting (as a one-node test cluster does not).
fn accounted_states(record: &JobRecord) -> BTreeMap<String, String> {
    let ids: Vec<&str> = record.arrays.iter().map(|a| a.job_id.as_str()).collect();
    if ids.is_empty() {
        return BTreeMap::new();
    }
    let args = [
        "--noheader".to_string(),
        "--parsable2".into(),
        "--format=JobID,State".into(),
        format!("--jobs={}", ids.join(",")),
    ];
    run("sacct", &args).map_or_else(
        |_| BTreeMap::new(),
        |out| {
            out.lines()
                .filter_map(|l| l.split_once('|'))
                .filter(|(id, _)| !id.contains('.'))
                .map(|(id, state)| (id.to_string(), state.to_string()))
                .collect()
        },
    )
}

/// Every unit's state: finished (its marker), in the queue (`squeue`), or else failed if an
/// array element ran it (its newest log named, and `sacct`'s state where there is one), not
/// run if its element never started, and not submitted if none was.
pub fn status(plan: &Plan) -> Result<Vec<UnitStatus>, SlurmError> {
    let queued = queued_units(plan)?;
    let record = read_record(plan)?;
    let accounted = accounted_states(&record);
    Ok(plan
        .units
        .iter()
        .map(|u| {
            let element = record.arrays.iter().rev().find_map(|a| {
                a.units
                    .iter()
                    .position(|n| *n == u.name)
                    .map(|i| (format!("{}_{i}", a.job_id), element_log(plan, a.level, &a.job_id, i)))
            });
            let why = element
                .as_ref()
                .and_then(|(id, _)| accounted.get(id))
                .map_or(String::new(), |s| format!(" ({s})"));
            let last = element.map(|(_, log)| log);
            let state = if is_done(u) {
                "done".to_string()
            } else if let Some(q) = queued.get(&u.name) {
                format!("{} {}", q.element, q.state)
            } else if last.as_ref().is_some_and(|l| l.is_file()) {
                format!("failed{why}")
            } else if last.is_some() {
                "not run (its element never started: a dependency failed, or it was cancelled while pending)".to_string()
            } else {
                "not submitted".to_string()
            };
            UnitStatus {
                unit: u.name.clone(),
                state,
                log: last,
            }
        })
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn array_ranges_expand_as_squeue_prints_them() {
        assert_eq!(expand_ranges("0-2,5"), vec![0, 1, 2, 5]);
        assert_eq!(expand_ranges("1-3%2"), vec![1, 2, 3]);
        assert_eq!(expand_ranges("4"), vec![4]);
    }

    #[test]
    fn shell_words_are_quoted_only_when_they_need_it() {
        assert_eq!(shell_quote("runs/x-1.toml"), "runs/x-1.toml");
        assert_eq!(shell_quote("a b"), "'a b'");
        assert_eq!(shell_quote("it's"), "'it'\\''s'");
    }
}
