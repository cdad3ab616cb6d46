//! MuJoCo's internal per-stage timers, which run only once a clock callback is installed.

use std::sync::OnceLock;
use std::time::Instant;

use super::data::Data;
use super::ffi;

/// Names of `mjtTimer`, in enum order.
pub const TIMER_NAMES: [&str; 13] = [
    "step",
    "forward",
    "inverse",
    "position",
    "velocity",
    "actuation",
    "acceleration",
    "constraint",
    "kinematics",
    "inertia",
    "collision",
    "make constraints",
    "project constraints",
];

static EPOCH: OnceLock<Instant> = OnceLock::new();

extern "C" fn now_microseconds() -> ffi::mjtNum {
    EPOCH.get_or_init(Instant::now).elapsed().as_secs_f64() * 1e6
}

/// Turns on MuJoCo's stage timers for every model and data of the process (they add a clock
/// read per stage, so benchmarks leave them off).
pub fn enable_timers() {
    EPOCH.get_or_init(Instant::now);
    // SAFETY: a plain store of a function pointer into MuJoCo's global callback; the
    // callback touches no MuJoCo state and cannot unwind.
    unsafe { ffi::mjcb_time = Some(now_microseconds) };
}

impl Data {
    /// (stage, mean µs per call, calls) since the last reset, for stages that ran.
    pub fn timers(&self) -> Vec<(&'static str, f64, i32)> {
        self.raw_timers()
            .iter()
            .enumerate()
            .filter(|(_, t)| t.number > 0)
            .map(|(i, t)| (TIMER_NAMES[i], t.duration / f64::from(t.number), t.number))
            .collect()
    }
}
