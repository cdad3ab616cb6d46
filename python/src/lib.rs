//! `simpl_gym._native`: simpl's environments for Python. The Python package (`simpl_gym`)
//! wraps these as `gymnasium.Env` and `gymnasium.vector.VectorEnv` subclasses; the physics,
//! tasks and rewards are the Rust crate's own, stepped with the GIL released.
//!
//! Errors from the Rust side arrive as Python exceptions with the Rust message: a wrong action
//! length or a non-finite action is a `ValueError`, a step on a finished or unreset episode a
//! `RuntimeError`, a bad layout, goal or task a `ValueError`. Physics warnings are not errors:
//! the Rust environment truncates the episode and `info["truncation"]` says why.
#![deny(unsafe_code)]

mod dataset;
mod make;
mod single;
mod vector;

use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use simpl::env::{EnvError, Info, Truncation};

/// The Rust error's message with its causes (each once).
pub(crate) fn message(e: &EnvError) -> String {
    let mut message = e.to_string();
    let mut source = std::error::Error::source(e);
    while let Some(s) = source {
        let text = s.to_string();
        if !message.contains(&text) {
            message.push_str(": ");
            message.push_str(&text);
        }
        source = s.source();
    }
    message
}

/// The Rust error as the Python exception of its kind, with the message and its causes.
/// Needs no GIL (the exception is built lazily).
pub(crate) fn to_py(e: EnvError) -> PyErr {
    to_py_with(e, "")
}

/// As [`to_py`], the message after `prefix` (which environment of a vector one).
pub(crate) fn to_py_with(e: EnvError, prefix: &str) -> PyErr {
    let text = format!("{prefix}{}", message(&e));
    match e {
        EnvError::ActionLength { .. }
        | EnvError::NonFiniteAction { .. }
        | EnvError::Layout(_)
        | EnvError::Goals(_)
        | EnvError::Config(_) => PyValueError::new_err(text),
        _ => PyRuntimeError::new_err(text),
    }
}

/// Why a step was truncated, as `info["truncation"]` gives it.
pub(crate) fn truncation_reason(t: &Truncation) -> String {
    match t {
        Truncation::TimeLimit => "time limit".to_string(),
        Truncation::Physics(why) => format!("physics: {why}"),
    }
}

/// A step's or reset's `Info` as a Python dict: success, goal distance (None without a goal),
/// low-level steps so far, completed subtasks with their steps (kitchen), truncation reason.
pub(crate) fn info_dict<'py>(py: Python<'py>, info: &Info) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("success", info.success)?;
    d.set_item("goal_distance", info.goal_distance)?;
    d.set_item("elapsed_steps", info.elapsed_steps)?;
    let names: Vec<&str> = info.completed.iter().map(|(n, _)| *n).collect();
    let steps: Vec<usize> = info.completed.iter().map(|(_, s)| *s).collect();
    d.set_item("completed_subtasks", names)?;
    d.set_item("completed_steps", steps)?;
    d.set_item(
        "truncation",
        info.truncation.as_ref().map(truncation_reason),
    )?;
    Ok(d)
}

#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<single::NativeEnv>()?;
    m.add_class::<vector::NativeVecEnv>()?;
    m.add_function(wrap_pyfunction!(make::point_maze, m)?)?;
    m.add_function(wrap_pyfunction!(make::light_point_maze, m)?)?;
    m.add_function(wrap_pyfunction!(make::ant_maze, m)?)?;
    m.add_function(wrap_pyfunction!(make::kitchen, m)?)?;
    m.add_function(wrap_pyfunction!(dataset::read_dataset, m)?)?;
    m.add("SUBTASKS", make::subtask_names())?;
    m.add("LAYOUTS", simpl::env::maze::LAYOUT_NAMES.to_vec())?;
    Ok(())
}
