//! Wall-clock time per pipeline stage, accumulated over every invocation that worked on it.
//!
//! A stage keeps `timing.json` in its directory. Starting a stage's clock counts one more
//! invocation; while the stage runs, a heartbeat rewrites the file every half minute, so an
//! invocation that is killed still leaves (almost all of) its time behind, and the next one
//! adds to it. Without this a resumed stage would report only the seconds of its last
//! invocation, which for a stage that had finished earlier is about zero.
//!
//! Beside the wall clock the record keeps the process's CPU seconds over the same span, so a
//! report can say how many cores a stage kept busy (CPU seconds / wall seconds). Stages run
//! side by side in one process share its CPU time: their own clocks leave it out
//! ([`StageClock::start_wall_only`]) and the clock around the pair counts it.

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
    /// CPU seconds (user + system, every thread of the process) of the invocations that
    /// measured them.
    #[serde(default)]
    pub cpu_seconds: f64,
    /// Wall seconds of those invocations: records written before CPU time was kept, and the
    /// clocks of stages inside an overlapped pair, measure none.
    #[serde(default)]
    pub cpu_wall_seconds: f64,
}

impl StageTiming {
    /// Cores kept busy on average, CPU seconds / wall seconds over the invocations that
    /// measured CPU time; `None` when none did.
    pub fn utilisation(&self) -> Option<f64> {
        (self.cpu_wall_seconds > 0.0).then(|| self.cpu_seconds / self.cpu_wall_seconds)
    }
}

/// Linux reports `/proc` times in USER_HZ ticks, 100 a second on the architectures it ships
/// (the ABI fixes it, whatever the kernel's own tick rate).
const USER_HZ: f64 = 100.0;

/// CPU seconds (user + system) of every thread this process has run, ended ones included,
/// from `/proc/self/stat`; `None` where it cannot be read (not Linux).
pub fn process_cpu_seconds() -> Option<f64> {
    let stat = std::fs::read_to_string("/proc/self/stat").ok()?;
    // The command name (field 2) is parenthesised and may hold spaces: fields are counted
    // after its closing parenthesis, which starts at field 3; utime and stime are 14 and 15.
    let rest = &stat[stat.rfind(')')? + 1..];
    let mut fields = rest.split_whitespace().skip(11);
    let utime: u64 = fields.next()?.parse().ok()?;
    let stime: u64 = fields.next()?.parse().ok()?;
    Some((utime + stime) as f64 / USER_HZ)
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
    /// The process's CPU seconds at the start, when this clock counts them.
    cpu_start: Option<f64>,
    heartbeat: Option<(mpsc::Sender<()>, JoinHandle<()>)>,
}

impl StageClock {
    /// Starts counting one more invocation of the stage whose directory is `dir`, its wall
    /// clock and the process's CPU time.
    pub fn start(dir: &Path) -> Result<Self, TimingError> {
        Self::start_with(dir, HEARTBEAT, true)
    }

    /// As `start`, counting wall time only: for a stage that shares the process with
    /// another running beside it, whose CPU seconds cannot be told apart.
    pub fn start_wall_only(dir: &Path) -> Result<Self, TimingError> {
        Self::start_with(dir, HEARTBEAT, false)
    }

    /// As `start`, with the heartbeat's period (tests use a short one) and whether CPU time
    /// is counted.
    pub fn start_with(dir: &Path, period: Duration, count_cpu: bool) -> Result<Self, TimingError> {
        crate::files::create_dir_all(dir).map_err(|source| TimingError::Io {
            path: dir.to_path_buf(),
            source,
        })?;
        let path = dir.join("timing.json");
        let before = read_timing(dir)?;
        let start = Instant::now();
        let cpu_start = count_cpu.then(process_cpu_seconds).flatten();
        let now = move || {
            at(
                &before,
                start.elapsed().as_secs_f64(),
                cpu_since(cpu_start),
                false,
            )
        };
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
            cpu_start,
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
        let timing = at(
            &self.before,
            self.elapsed(),
            cpu_since(self.cpu_start),
            finished,
        );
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

/// CPU seconds since `start`, when the clock counts them.
fn cpu_since(start: Option<f64>) -> Option<f64> {
    Some(process_cpu_seconds()? - start?)
}

/// The record after `seconds` of one more invocation (and `cpu` CPU seconds, when counted)
/// on top of `before`.
fn at(before: &StageTiming, seconds: f64, cpu: Option<f64>, finished: bool) -> StageTiming {
    StageTiming {
        seconds: before.seconds + seconds,
        invocations: before.invocations + 1,
        last_seconds: seconds,
        finished,
        cpu_seconds: before.cpu_seconds + cpu.unwrap_or(0.0),
        cpu_wall_seconds: before.cpu_wall_seconds + if cpu.is_some() { seconds } else { 0.0 },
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
        let clock = StageClock::start_with(dir.path(), Duration::from_millis(5), true).unwrap();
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

    /// Spins until the process has used `seconds` more CPU time.
    fn burn(seconds: f64) {
        let start = process_cpu_seconds().unwrap();
        let mut x = 0u64;
        while process_cpu_seconds().unwrap() - start < seconds {
            for i in 0..100_000u64 {
                x = std::hint::black_box(x.wrapping_mul(6364136223846793005).wrapping_add(i));
            }
        }
    }

    #[test]
    fn cpu_time_is_counted_beside_the_wall_clock() {
        let dir = tempfile::tempdir().unwrap();
        let clock = StageClock::start(dir.path()).unwrap();
        burn(0.2);
        let t = clock.finish().unwrap();
        // Other tests of this process may run meanwhile: at least what was burnt, at most
        // every core for the whole span (plus a tick either side).
        assert!(t.cpu_seconds >= 0.2 - 0.02, "{t:?}");
        assert_eq!(t.cpu_wall_seconds, t.seconds);
        let cores = std::thread::available_parallelism().unwrap().get() as f64;
        let u = t.utilisation().unwrap();
        assert!(
            u > 0.0 && t.cpu_seconds <= cores * t.seconds + 0.02,
            "{t:?}"
        );

        // A wall-only invocation adds wall time but neither CPU seconds nor their span.
        let clock = StageClock::start_wall_only(dir.path()).unwrap();
        burn(0.05);
        let next = clock.finish().unwrap();
        assert_eq!(next.invocations, 2);
        assert_eq!(
            (next.cpu_seconds, next.cpu_wall_seconds),
            (t.cpu_seconds, t.cpu_wall_seconds)
        );
        assert!(next.seconds > t.seconds);
    }

    #[test]
    fn a_record_from_before_cpu_time_reads_as_unmeasured() {
        let dir = tempfile::tempdir().unwrap();
        std::fs::write(
            dir.path().join("timing.json"),
            r#"{"seconds": 3717.4, "invocations": 2, "last_seconds": 60.0, "finished": false}"#,
        )
        .unwrap();
        let old = read_timing(dir.path()).unwrap();
        assert_eq!((old.cpu_seconds, old.utilisation()), (0.0, None));
        let clock = StageClock::start(dir.path()).unwrap();
        burn(0.05);
        let t = clock.finish().unwrap();
        // Utilisation covers only the invocation that measured it.
        assert!((t.cpu_wall_seconds - t.last_seconds).abs() < 1e-9, "{t:?}");
        assert!(t.utilisation().unwrap() > 0.0);
    }

    #[test]
    fn a_corrupt_record_is_an_error_naming_the_file() {
        let dir = tempfile::tempdir().unwrap();
        std::fs::write(dir.path().join("timing.json"), "{ nope").unwrap();
        let e = StageClock::start(dir.path()).err().unwrap();
        assert!(e.to_string().contains("timing.json"), "{e}");
    }
}
