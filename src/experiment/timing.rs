//! Wall-clock time per pipeline stage, accumulated over every invocation that worked on it.
//!
//! A stage keeps `timing.json` in its directory. Starting a stage's clock counts one more
//! invocation; while the stage runs, a heartbeat rewrites the file every half minute, so an
//! invocation that is killed still leaves (almost all of) its time behind, and the next one
//! adds to it. Without this a resumed stage would report only the seconds of its last
//! invocation, which for a stage that had finished earlier is about zero.

use std::path::{Path, PathBuf};
use std::sync::mpsc;
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use serde::{Deserialize, Serialize};

/// How often a running stage's `timing.json` is brought up to date.
pub const HEARTBEAT: Duration = Duration::from_secs(30);

/// The content of a stage's `timing.json`.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct StageTiming {
    /// Seconds over every invocation, the latest included.
    pub seconds: f64,
    /// How many invocations ran the stage (a resumed stage counts each of them).
    pub invocations: usize,
    /// Seconds of the latest invocation.
    pub last_seconds: f64,
    /// Whether the latest invocation ran the stage to its end (false while it runs, and when
    /// it failed or was killed).
    pub finished: bool,
}

/// Why a stage's timing record could not be read or written.
#[derive(Debug, thiserror::Error)]
pub enum TimingError {
    /// The stage's folder or `timing.json` could not be created, read or written.
    #[error("cannot write {path}: {source}")]
    Io {
        /// The folder or file.
        path: PathBuf,
        /// The underlying I/O error.
        #[source]
        source: std::io::Error,
    },
    /// `timing.json` exists but is not a [`StageTiming`] record.
    #[error("{path} is not a stage timing record ({message}); delete it to start counting anew")]
    Corrupt {
        /// The record's path.
        path: PathBuf,
        /// Why it does not parse.
        message: String,
    },
}

/// The record in `dir/timing.json`, or zero time and no invocations if there is none.
pub fn read_timing(dir: &Path) -> Result<StageTiming, TimingError> {
    let path = dir.join("timing.json");
    match std::fs::read_to_string(&path) {
        Ok(text) => serde_json::from_str(&text).map_err(|e| TimingError::Corrupt {
            path,
            message: e.to_string(),
        }),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(StageTiming::default()),
        Err(source) => Err(TimingError::Io { path, source }),
    }
}

/// Writes through a temporary file and a rename, so a kill mid-write leaves the old record.
fn write_timing(path: &Path, timing: &StageTiming) -> Result<(), TimingError> {
    let io = |source| TimingError::Io {
        path: path.to_path_buf(),
        source,
    };
    let tmp = path.with_extension("json.tmp");
    let json = serde_json::to_string_pretty(timing).expect("timing serialises");
    std::fs::write(&tmp, json).map_err(io)?;
    std::fs::rename(&tmp, path).map_err(io)
}

/// A running stage's clock. `finish` records the stage as done; dropping the clock without
/// it (the stage failed) records the time spent, unfinished.
pub struct StageClock {
    path: PathBuf,
    before: StageTiming,
    start: Instant,
    heartbeat: Option<(mpsc::Sender<()>, JoinHandle<()>)>,
}

impl StageClock {
    /// Starts counting one more invocation of the stage whose directory is `dir`.
    pub fn start(dir: &Path) -> Result<Self, TimingError> {
        Self::start_with(dir, HEARTBEAT)
    }

    /// As `start`, with the heartbeat's period (tests use a short one).
    pub fn start_with(dir: &Path, period: Duration) -> Result<Self, TimingError> {
        crate::files::create_dir_all(dir).map_err(|source| TimingError::Io {
            path: dir.to_path_buf(),
            source,
        })?;
        let path = dir.join("timing.json");
        let before = read_timing(dir)?;
        let start = Instant::now();
        let now = move || at(&before, start.elapsed().as_secs_f64(), false);
        write_timing(&path, &now())?;
        let (tx, rx) = mpsc::channel::<()>();
        let beat_path = path.clone();
        let handle = std::thread::spawn(move || {
            while let Err(mpsc::RecvTimeoutError::Timeout) = rx.recv_timeout(period) {
                if let Err(e) = write_timing(&beat_path, &now()) {
                    tracing::warn!("stage timing heartbeat: {e}");
                }
            }
        });
        Ok(StageClock {
            path,
            before,
            start,
            heartbeat: Some((tx, handle)),
        })
    }

    /// Seconds of this invocation so far.
    pub fn elapsed(&self) -> f64 {
        self.start.elapsed().as_secs_f64()
    }

    fn stop(&mut self, finished: bool) -> Result<StageTiming, TimingError> {
        if let Some((tx, handle)) = self.heartbeat.take() {
            drop(tx);
            // The heartbeat only writes files; a panic there loses nothing the final write
            // below does not restore.
            let _ = handle.join();
        }
        let timing = at(&self.before, self.elapsed(), finished);
        write_timing(&self.path, &timing)?;
        Ok(timing)
    }

    /// Stops the clock and records the stage as finished; returns the accumulated record.
    pub fn finish(mut self) -> Result<StageTiming, TimingError> {
        self.stop(true)
    }
}

impl Drop for StageClock {
    fn drop(&mut self) {
        if self.heartbeat.is_some()
            && let Err(e) = self.stop(false)
        {
            tracing::warn!("stage timing: {e}");
        }
    }
}

/// The record after `seconds` of one more invocation on top of `before`.
fn at(before: &StageTiming, seconds: f64, finished: bool) -> StageTiming {
    StageTiming {
        seconds: before.seconds + seconds,
        invocations: before.invocations + 1,
        last_seconds: seconds,
        finished,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_second_invocation_adds_to_the_time() {
        let dir = tempfile::tempdir().unwrap();
        let stage = dir.path().join("meta");
        let clock = StageClock::start(&stage).unwrap();
        std::thread::sleep(Duration::from_millis(30));
        let first = clock.finish().unwrap();
        assert_eq!(first.invocations, 1);
        assert!(first.seconds >= 0.03 && first.finished, "{first:?}");
        assert_eq!(read_timing(&stage).unwrap(), first);

        let clock = StageClock::start(&stage).unwrap();
        std::thread::sleep(Duration::from_millis(20));
        let second = clock.finish().unwrap();
        assert_eq!(second.invocations, 2);
        assert!(second.last_seconds >= 0.02, "{second:?}");
        assert!(
            (second.seconds - (first.seconds + second.last_seconds)).abs() < 1e-9,
            "{first:?} then {second:?}"
        );
        assert_eq!(read_timing(&stage).unwrap(), second);
    }

    #[test]
    fn a_running_or_failed_stage_keeps_its_time() {
        let dir = tempfile::tempdir().unwrap();
        let clock = StageClock::start_with(dir.path(), Duration::from_millis(5)).unwrap();
        std::thread::sleep(Duration::from_millis(60));
        // The heartbeat has written the time so far: a kill now would keep it.
        let running = read_timing(dir.path()).unwrap();
        assert_eq!(running.invocations, 1);
        assert!(running.seconds > 0.0 && !running.finished, "{running:?}");
        drop(clock);
        let failed = read_timing(dir.path()).unwrap();
        assert!(failed.seconds >= 0.06 && !failed.finished, "{failed:?}");
        let next = StageClock::start(dir.path()).unwrap().finish().unwrap();
        assert_eq!(next.invocations, 2);
        assert!(next.seconds >= failed.seconds, "{next:?}");
    }

    #[test]
    fn a_corrupt_record_is_an_error_naming_the_file() {
        let dir = tempfile::tempdir().unwrap();
        std::fs::write(dir.path().join("timing.json"), "{ nope").unwrap();
        let e = StageClock::start(dir.path()).err().unwrap();
        assert!(e.to_string().contains("timing.json"), "{e}");
    }
}
