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
    /// Near-singular inertia matrix (`mjWARN_INERTIA`).
    Inertia,
    /// The contact buffer overflowed, so some contacts were dropped (`mjWARN_CONTACTFULL`).
    ContactFull,
    /// The constraint buffer overflowed (`mjWARN_CNSTRFULL`).
    ConstraintFull,
    /// The visual geom buffer overflowed (`mjWARN_VGEOMFULL`); rendering only.
    VisualGeomFull,
    /// A NaN or huge value appeared in `qpos` (`mjWARN_BADQPOS`).
    BadQpos,
    /// A NaN or huge value appeared in `qvel` (`mjWARN_BADQVEL`).
    BadQvel,
    /// A NaN or huge value appeared in `qacc`: the simulation went unstable (`mjWARN_BADQACC`).
    BadQacc,
    /// A NaN or huge value appeared in `ctrl` (`mjWARN_BADCTRL`).
    BadCtrl,
}

impl Warning {
    /// Every warning, indexed like MuJoCo's `mjData.warning` counters.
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

    /// The human-readable name of the warning, from `WARNING_NAMES`.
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

/// What can go wrong loading a model or stepping a simulation.
#[derive(Debug, thiserror::Error)]
pub enum MujocoError {
    /// `Model::from_xml_path` was given a path that is not a file.
    #[error("MJCF file {path} does not exist")]
    FileNotFound {
        /// The path that was looked up.
        path: PathBuf,
    },
    /// `Model::from_xml_path` was given a directory.
    #[error("MJCF path {path} is a directory, not a file")]
    IsADirectory {
        /// The path given.
        path: PathBuf,
    },
    /// An MJCF file or asset is empty (MuJoCo 2.2.2 would end the process on it).
    #[error("MJCF input {name} is empty")]
    EmptyInput {
        /// The file or asset name.
        name: String,
    },
    /// MuJoCo's compiler rejected the MJCF (a parse, include or asset error).
    #[error("MuJoCo could not compile {source_name}: {message}")]
    Compile {
        /// The file or VFS name that failed to compile.
        source_name: String,
        /// The compiler's message.
        message: String,
    },
    /// MuJoCo raised an engine error (`mju_error`), with its message; a `Data` stepping when it
    /// happened refuses further steps until reset.
    #[error("MuJoCo engine error: {0}")]
    Engine(String),
    /// A warning counter rose during a step or forward pass.
    #[error("MuJoCo warning at t = {time:.4} s: {} (info {info})", warning.describe())]
    Warning {
        /// Which warning was raised.
        warning: Warning,
        /// MuJoCo's `lastinfo` for it (e.g. the offending dof index for a bad qacc).
        info: i32,
        /// Simulation time of the step that raised it, in seconds.
        time: f64,
    },
    /// A name lookup (`Model::id`) found no element of that kind with that name.
    #[error("no {kind} named {name:?} in model {model}")]
    UnknownName {
        /// The element kind looked for ("body", "site", …).
        kind: &'static str,
        /// The name that was not found.
        name: String,
        /// The model's source, as `Model::source` gives it.
        model: String,
    },
    /// A state vector given to `Data` had the wrong length for the model.
    #[error("{what}: expected {expected} values, got {found}")]
    Length {
        /// Which vector ("qpos", "qvel").
        what: &'static str,
        /// The model's length for it.
        expected: usize,
        /// The length given.
        found: usize,
    },
    /// A keyframe index past the model's keyframes.
    #[error("keyframe {index} out of range: model {model} has {count} keyframes")]
    Keyframe {
        /// The index asked for.
        index: usize,
        /// Keyframes the model has.
        count: usize,
        /// The model's source, as `Model::source` gives it.
        model: String,
    },
    /// A step or forward pass on a `Data` an engine error left invalid, before any reset.
    #[error("the simulation state is invalid after an engine error; call reset first")]
    Poisoned,
    /// Offscreen rendering could not be set up or draw (no EGL/OpenGL, a bad image size, a
    /// state of another model).
    #[error("offscreen rendering: {0}")]
    Render(String),
    /// The in-memory virtual file system refused a file (a NUL byte in a name, over 2 GiB, full, or
    /// added twice).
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
