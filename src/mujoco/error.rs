//! Errors of the MuJoCo layer, and the routing of MuJoCo's C error/warning hooks into Rust.

use std::ffi::CStr;
use std::os::raw::c_char;
use std::panic::{AssertUnwindSafe, catch_unwind, resume_unwind};
use std::path::PathBuf;
use std::sync::Once;

use super::ffi;

/// Names of MuJoCo's `mjtWarning` entries, in enum order.
pub const WARNING_NAMES: [&str; 8] = [
    "near-singular inertia",
    "contact buffer full",
    "constraint buffer full",
    "visual geom buffer full",
    "bad number in qpos",
    "bad number in qvel",
    "bad number in qacc (simulation unstable)",
    "bad number in ctrl",
];

/// The kinds of MuJoCo warning, in the order of `mjtWarning`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Warning {
    Inertia,
    ContactFull,
    ConstraintFull,
    VisualGeomFull,
    BadQpos,
    BadQvel,
    BadQacc,
    BadCtrl,
}

impl Warning {
    pub const ALL: [Warning; 8] = [
        Warning::Inertia,
        Warning::ContactFull,
        Warning::ConstraintFull,
        Warning::VisualGeomFull,
        Warning::BadQpos,
        Warning::BadQvel,
        Warning::BadQacc,
        Warning::BadCtrl,
    ];

    pub fn describe(self) -> &'static str {
        WARNING_NAMES[self as usize]
    }

    /// Instability warnings mean MuJoCo has already replaced the state (it resets on a bad
    /// qacc), so the trajectory cannot continue; buffer warnings leave a valid but
    /// incomplete contact set.
    pub fn is_instability(self) -> bool {
        matches!(
            self,
            Warning::BadQpos | Warning::BadQvel | Warning::BadQacc | Warning::BadCtrl
        )
    }
}

#[derive(Debug, thiserror::Error)]
pub enum MujocoError {
    #[error("MJCF file {path} does not exist")]
    FileNotFound { path: PathBuf },
    #[error("MuJoCo could not compile {source_name}: {message}")]
    Compile {
        source_name: String,
        message: String,
    },
    #[error("MuJoCo engine error: {0}")]
    Engine(String),
    #[error("MuJoCo warning at t = {time:.4} s: {} (info {info})", warning.describe())]
    Warning {
        warning: Warning,
        info: i32,
        time: f64,
    },
    #[error("no {kind} named {name:?} in model {model}")]
    UnknownName {
        kind: &'static str,
        name: String,
        model: String,
    },
    #[error("{what}: expected {expected} values, got {found}")]
    Length {
        what: &'static str,
        expected: usize,
        found: usize,
    },
    #[error("keyframe {index} out of range: model {model} has {count} keyframes")]
    Keyframe {
        index: usize,
        count: usize,
        model: String,
    },
    #[error("the simulation state is invalid after an engine error; call reset first")]
    Poisoned,
    #[error("virtual file system: {0}")]
    Vfs(String),
}

/// Payload carried by the unwind out of MuJoCo's error hook.
struct EnginePanic(String);

unsafe extern "C-unwind" fn on_error(msg: *const c_char) {
    let text = if msg.is_null() {
        String::from("(no message)")
    } else {
        // SAFETY: MuJoCo passes a NUL-terminated message buffer.
        unsafe { CStr::from_ptr(msg) }
            .to_string_lossy()
            .into_owned()
    };
    // resume_unwind skips the panic hook: this is control flow, not a Rust bug.
    resume_unwind(Box::new(EnginePanic(text)));
}

unsafe extern "C-unwind" fn on_warning(msg: *const c_char) {
    if !msg.is_null() {
        // SAFETY: as above.
        let text = unsafe { CStr::from_ptr(msg) }.to_string_lossy();
        tracing::warn!(target: "mujoco", "{}", text.trim());
    }
}

static HOOKS: Once = Once::new();

/// Installs the hooks once per process; without them MuJoCo prints and calls `exit()`.
pub(crate) fn install_hooks() {
    HOOKS.call_once(|| {
        // SAFETY: plain stores of function pointers into MuJoCo's global hooks, done once
        // before any other MuJoCo call made through this crate.
        unsafe {
            ffi::mju_user_error = Some(on_error);
            ffi::mju_user_warning = Some(on_warning);
        }
    });
}

/// Runs a MuJoCo call, turning an engine error raised inside it into a value.
pub(crate) fn guarded<T>(call: impl FnOnce() -> T) -> Result<T, MujocoError> {
    install_hooks();
    match catch_unwind(AssertUnwindSafe(call)) {
        Ok(value) => Ok(value),
        Err(payload) => match payload.downcast::<EnginePanic>() {
            Ok(engine) => Err(MujocoError::Engine(engine.0)),
            Err(other) => resume_unwind(other),
        },
    }
}
