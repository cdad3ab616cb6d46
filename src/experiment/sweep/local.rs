//! The local backend: every unfinished unit as a child process (`simpl sweep unit`), at most
//! `jobs` at once, each started as soon as the units it depends on have finished. A killed
//! sweep started again runs only the unfinished units, and each of those resumes from its
//! checkpoints.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use super::plan::{Plan, Unit};
use super::unit::is_done;

/// Why the local backend stopped.
#[derive(Debug, thiserror::Error)]
pub enum LocalError {
    /// A child process could not be started or waited for.
    #[error("cannot run {what}: {source}")]
    Spawn {
        /// The unit or log file.
        what: String,
        /// The I/O error.
        #[source]
        source: std::io::Error,
    },
    /// Some units failed; the ones depending on them did not run.
    #[error("{} unit(s) failed: {}; {} not run because a unit they need failed", failed.len(), failed.iter().map(|(u, log)| format!("{u} (log {})", log.display())).collect::<Vec<_>>().join(", "), blocked.len())]
    Failed {
        /// The failed units with their logs.
        failed: Vec<(String, PathBuf)>,
        /// The units left waiting on them.
        blocked: Vec<String>,
    },
}

/// What a local sweep did.
#[derive(Debug, Clone, PartialEq)]
pub struct LocalSummary {
    /// Units already finished before it started.
    pub skipped: usize,
    /// Units it ran to the end.
    pub ran: usize,
    /// Its wall clock in seconds.
    pub seconds: f64,
}

/// The log of a unit's child process.
pub fn log_path(plan: &Plan, unit: &Unit) -> PathBuf {
    plan.root.join("logs").join(format!("{}.log", unit.name))
}

/// How a child runs one unit: the executable, the plan and the output root it was read with.
#[derive(Debug, Clone)]
pub struct UnitCommand {
    /// The `simpl` executable.
    pub exe: PathBuf,
    /// The plan file.
    pub plan: PathBuf,
    /// The `--out` the plan was expanded under.
    pub out: PathBuf,
}

impl UnitCommand {
    /// The command line of `simpl sweep unit` for `unit` with `threads` workers.
    pub fn args(&self, unit: &str, threads: usize) -> Vec<String> {
        vec![
            "sweep".into(),
            "unit".into(),
            self.plan.display().to_string(),
            unit.into(),
            "--out".into(),
            self.out.display().to_string(),
            "--threads".into(),
            threads.to_string(),
        ]
    }
}

fn spawn(cmd: &UnitCommand, plan: &Plan, unit: &Unit, threads: usize) -> Result<Child, LocalError> {
    let log = log_path(plan, unit);
    let spawn_err = |what: &Path| {
        let what = what.display().to_string();
        move |source| LocalError::Spawn { what, source }
    };
    if let Some(dir) = log.parent() {
        crate::files::create_dir_all(dir).map_err(spawn_err(dir))?;
    }
    let out = std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(&log)
        .map_err(spawn_err(&log))?;
    let err = out.try_clone().map_err(spawn_err(&log))?;
    Command::new(&cmd.exe)
        .args(cmd.args(&unit.name, threads))
        .stdin(Stdio::null())
        .stdout(out)
        .stderr(err)
        .spawn()
        .map_err(spawn_err(&cmd.exe))
}

/// The children running; any still running when it is dropped (the sweep failed to start or
/// watch one) are killed and waited for, not left behind.
struct Running<'a>(Vec<(&'a Unit, Child)>);

impl Drop for Running<'_> {
    fn drop(&mut self) {
        for (_, child) in &mut self.0 {
            let _ = child.kill();
            let _ = child.wait();
        }
    }
}

/// Runs every unfinished unit of `plan`, at most `jobs` at once; `threads` worker threads each.
pub fn run_local(
    plan: &Plan,
    cmd: &UnitCommand,
    jobs: usize,
    threads: usize,
) -> Result<LocalSummary, LocalError> {
    let start = Instant::now();
    let jobs = jobs.max(1);
    let mut pending: Vec<&Unit> = plan.units.iter().filter(|u| !is_done(u)).collect();
    let skipped = plan.units.len() - pending.len();
    let mut running = Running(Vec::new());
    let mut failed: Vec<&Unit> = Vec::new();
    let mut ran = 0;
    loop {
        // Start what is ready, in plan order.
        let mut i = 0;
        while running.0.len() < jobs && i < pending.len() {
            let unit = pending[i];
            let deps: Vec<&Unit> = plan.dependencies(unit).collect();
            if deps.iter().all(|d| is_done(d)) {
                let child = spawn(cmd, plan, unit, threads)?;
                tracing::info!("sweep {}: started {}", plan.name, unit.name);
                running.0.push((unit, child));
                pending.remove(i);
            } else {
                i += 1;
            }
        }
        if running.0.is_empty() {
            break;
        }
        std::thread::sleep(Duration::from_millis(100));
        let mut k = 0;
        while k < running.0.len() {
            let status = running.0[k]
                .1
                .try_wait()
                .map_err(|source| LocalError::Spawn {
                    what: running.0[k].0.name.clone(),
                    source,
                })?;
            match status {
                Some(s) => {
                    let (unit, _) = running.0.remove(k);
                    if s.success() && is_done(unit) {
                        ran += 1;
                        tracing::info!("sweep {}: finished {}", plan.name, unit.name);
                    } else {
                        tracing::warn!("sweep {}: {} failed ({s})", plan.name, unit.name);
                        failed.push(unit);
                    }
                }
                None => k += 1,
            }
        }
    }
    if !failed.is_empty() || !pending.is_empty() {
        return Err(LocalError::Failed {
            failed: failed
                .iter()
                .map(|u| (u.name.clone(), log_path(plan, u)))
                .collect(),
            blocked: pending.iter().map(|u| u.name.clone()).collect(),
        });
    }
    Ok(LocalSummary {
        skipped,
        ran,
        seconds: start.elapsed().as_secs_f64(),
    })
}
