//! One environment: reset and step with the GIL released, observations as NumPy arrays.

use std::sync::Mutex;

use numpy::{IntoPyArray, PyArray1, PyReadonlyArray1};
use pyo3::exceptions::PyRuntimeError;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use simpl::env::{BoxSpace, Env, EnvError};

use crate::{info_dict, to_py};

/// One simpl environment. `None` once it has been moved into a vector environment.
#[pyclass(module = "simpl_gym._native")]
pub struct NativeEnv {
    env: Mutex<Option<Box<dyn Env>>>,
    kind: &'static str,
}

/// A step's result as Python gets it: observation, reward, terminated, truncated, info.
type StepTuple<'py> = (
    Bound<'py, PyArray1<f64>>,
    f64,
    bool,
    bool,
    Bound<'py, PyDict>,
);

impl NativeEnv {
    pub(crate) fn new(env: Box<dyn Env>, kind: &'static str) -> Self {
        NativeEnv {
            env: Mutex::new(Some(env)),
            kind,
        }
    }

    fn moved(&self) -> PyErr {
        PyRuntimeError::new_err(format!(
            "this {} environment was moved into a vector environment",
            self.kind
        ))
    }

    fn lock(&self) -> PyResult<std::sync::MutexGuard<'_, Option<Box<dyn Env>>>> {
        self.env
            .lock()
            .map_err(|_| PyRuntimeError::new_err("the environment panicked in an earlier call"))
    }

    /// The spaces (for a vector environment's check), without taking the environment.
    pub(crate) fn spaces(&self) -> PyResult<(BoxSpace, BoxSpace)> {
        self.with(|e| Ok((e.observation_space().clone(), e.action_space().clone())))
    }

    /// The environment, taken out (for a vector environment).
    pub(crate) fn take(&self) -> PyResult<Box<dyn Env>> {
        self.lock()?.take().ok_or_else(|| self.moved())
    }

    /// `f` on the environment with the GIL held (short calls only).
    fn with<T>(&self, f: impl FnOnce(&mut Box<dyn Env>) -> PyResult<T>) -> PyResult<T> {
        let mut guard = self.lock()?;
        match guard.as_mut() {
            Some(env) => f(env),
            None => Err(self.moved()),
        }
    }

    /// `f` on the environment with the GIL released. The lock is taken and given back while
    /// the GIL is released, so a thread holding the GIL never waits for one that waits for it.
    fn without_gil<T: Send>(
        &self,
        py: Python<'_>,
        f: impl FnOnce(&mut Box<dyn Env>) -> Result<T, EnvError> + Send,
    ) -> PyResult<T> {
        py.allow_threads(|| {
            let mut guard = self.lock()?;
            match guard.as_mut() {
                Some(env) => f(env).map_err(to_py),
                None => Err(self.moved()),
            }
        })
    }
}

#[pymethods]
impl NativeEnv {
    /// Which environment this is: point-maze, light-point-maze, ant-maze or kitchen.
    #[getter]
    fn kind(&self) -> &'static str {
        self.kind
    }

    /// The observation space's bounds (low, high).
    fn observation_bounds(&self) -> PyResult<(Vec<f64>, Vec<f64>)> {
        self.with(|e| {
            let s = e.observation_space();
            Ok((s.low.clone(), s.high.clone()))
        })
    }

    /// The action space's bounds (low, high).
    fn action_bounds(&self) -> PyResult<(Vec<f64>, Vec<f64>)> {
        self.with(|e| {
            let s = e.action_space();
            Ok((s.low.clone(), s.high.clone()))
        })
    }

    /// Starts an episode; a seed reseeds the environment's random stream, None continues it.
    #[pyo3(signature = (seed = None))]
    fn reset<'py>(
        &self,
        py: Python<'py>,
        seed: Option<u64>,
    ) -> PyResult<(Bound<'py, PyArray1<f64>>, Bound<'py, PyDict>)> {
        let (obs, info) = self.without_gil(py, |env| env.reset(seed))?;
        Ok((obs.into_pyarray(py), info_dict(py, &info)?))
    }

    /// Env steps per second of `steps` steps run entirely inside Rust (uniform random actions
    /// from a seeded stream, reset at each episode's end): the speed without Python, beside
    /// which `scripts/bench-python` puts the Python-stepped rates. It resets the environment
    /// (with `seed`) and leaves it mid-episode.
    #[pyo3(signature = (steps, seed = 0))]
    fn rust_steps_per_second(&self, py: Python<'_>, steps: usize, seed: u64) -> PyResult<f64> {
        self.without_gil(py, |env| {
            let mut rng = simpl::rng::stream(seed, "python-bench", 0);
            let space = env.action_space().clone();
            env.reset(Some(seed))?;
            let start = std::time::Instant::now();
            for _ in 0..steps {
                let action: Vec<f64> = space
                    .low
                    .iter()
                    .zip(&space.high)
                    .map(|(lo, hi)| rand::Rng::random_range(&mut rng, *lo..*hi))
                    .collect();
                if env.step(&action)?.done() {
                    env.reset(None)?;
                }
            }
            Ok(steps as f64 / start.elapsed().as_secs_f64())
        })
    }

    /// One control step.
    fn step<'py>(
        &self,
        py: Python<'py>,
        action: PyReadonlyArray1<'py, f64>,
    ) -> PyResult<StepTuple<'py>> {
        let action = action.as_slice()?.to_vec();
        let step = self.without_gil(py, |env| env.step(&action))?;
        Ok((
            step.obs.into_pyarray(py),
            step.reward,
            step.terminated,
            step.truncated,
            info_dict(py, &step.info)?,
        ))
    }
}
