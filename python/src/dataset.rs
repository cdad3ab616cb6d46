//! A simpl dataset (MCAP shards) read for Python: per episode, Minari's arrays.

use std::path::PathBuf;

use numpy::IntoPyArray;
use numpy::ndarray::Array2;
use pyo3::exceptions::{PyIOError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use simpl::data::Dataset;

/// The dataset in `dir`: its manifest (JSON text) and, per episode, a dict of `observations`
/// (T + 1 rows: the recorded ones and the final one), `actions`, `rewards`, `terminations`,
/// `truncations` (as recorded) and `meta` (the episode's metadata, JSON text).
#[pyfunction]
pub(crate) fn read_dataset<'py>(
    py: Python<'py>,
    dir: PathBuf,
) -> PyResult<(String, Vec<Bound<'py, PyDict>>)> {
    let dataset = py
        .allow_threads(|| Dataset::load(&dir))
        .map_err(|e| PyIOError::new_err(format!("dataset {}: {e}", dir.display())))?;
    let manifest = serde_json::to_string(&dataset.manifest)
        .map_err(|e| PyValueError::new_err(format!("manifest of {}: {e}", dir.display())))?;
    let l = dataset.manifest.layout;
    let mut episodes = Vec::with_capacity(dataset.episodes.len());
    for ep in &dataset.episodes {
        if ep.meta.final_obs.len() != l.obs_dim {
            return Err(PyValueError::new_err(format!(
                "dataset {}: episode {} records no final observation (recorded before simpl kept it): regenerate the dataset",
                dir.display(),
                ep.meta.index
            )));
        }
        let t = ep.len();
        let mut obs = ep.obs.clone();
        obs.extend_from_slice(&ep.meta.final_obs);
        let d = PyDict::new(py);
        let shaped = |v: Vec<f64>, rows: usize, cols: usize| {
            Array2::from_shape_vec((rows, cols), v).expect("the store checked every width")
        };
        d.set_item(
            "observations",
            shaped(obs, t + 1, l.obs_dim).into_pyarray(py),
        )?;
        d.set_item(
            "actions",
            shaped(ep.actions.clone(), t, l.action_dim).into_pyarray(py),
        )?;
        d.set_item("rewards", ep.rewards.clone().into_pyarray(py))?;
        d.set_item("terminations", ep.terminals.clone().into_pyarray(py))?;
        d.set_item("truncations", ep.timeouts.clone().into_pyarray(py))?;
        d.set_item(
            "meta",
            serde_json::to_string(&ep.meta).map_err(|e| PyValueError::new_err(e.to_string()))?,
        )?;
        episodes.push(d);
    }
    Ok((manifest, episodes))
}
