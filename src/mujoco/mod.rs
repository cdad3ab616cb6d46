//! The crate's only `unsafe` boundary: a safe layer over MuJoCo 2.2.2's C API.
//!
//! A `Model` is compiled once and shared read-only (`Arc<Model>`); each worker owns a `Data`.
//! MuJoCo's error hook unwinds back into Rust (see `error`), so the engine never calls
//! `exit()`, and every step checks the warning counters.
#![allow(unsafe_code)]
#![warn(missing_docs)]

mod data;
mod egl;
mod error;
mod ffi;
mod kinds;
mod model;
mod profile;
mod render;
mod vfs;

pub use data::{Contact, Data};
pub use error::{MujocoError, Warning};
pub use model::{GeomType, Integrator, JointType, Model, ObjKind};
pub use profile::{TIMER_NAMES, enable_timers};
pub use render::{Camera, Frame, Marker, RenderSettings, Renderer};

/// The linked library's version (e.g. 222 for 2.2.2).
pub fn version() -> i32 {
    // SAFETY: no arguments, no state.
    unsafe { ffi::mj_version() }
}
