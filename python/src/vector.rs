//! N environments stepped inside Rust on a thread pool, the GIL released, results as NumPy
//! arrays: the native half of `simpl_gym.vector.SimplVectorEnv`.
//!
//! Autoreset is gymnasium's "next-step" mode: an environment whose episode ended on the last
//! step is reset by this step instead of stepped (its action is ignored), and reports the reset
//! observation with reward 0 and neither terminated nor truncated.

use std::sync::Mutex;

use numpy::ndarray::{Array1, Array2};
use numpy::{IntoPyArray, PyArray1, PyArray2, PyReadonlyArray2};
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use simpl::env::{Env, EnvError, Info};

use crate::single::NativeEnv;
use crate::{message, to_py_with, truncation_reason};

struct Slot {
    env: Box<dyn Env>,
    /// The episode ended on the last step: the next step resets it.
    ended: bool,
}

/// N environments of the same spaces.
#[pyclass(module = "simpl_gym._native")]
pub struct NativeVecEnv {
    /// The environments, and why the last step failed (then every call but reset refuses).
    slots: Mutex<(Vec<Slot>, Option<String>)>,
    /// Threads beside the calling one (none with one worker).
    pool: Option<rayon::ThreadPool>,
    /// Threads stepping the environments, the calling one included.
    workers: usize,
    obs_dim: usize,
    action_dim: usize,
}

/// What one environment gave this step.
struct Outcome {
    obs: Vec<f64>,
    reward: f64,
    terminated: bool,
    truncated: bool,
    info: Info,
}

impl Outcome {
    /// A reset's outcome: its observation, reward 0, neither terminated nor truncated.
    fn reset((obs, info): (Vec<f64>, Info)) -> Self {
        Outcome {
            obs,
            reward: 0.0,
            terminated: false,
            truncated: false,
            info,
        }
    }

    fn step(step: simpl::env::Step) -> Self {
        Outcome {
            obs: step.obs,
            reward: step.reward,
            terminated: step.terminated,
            truncated: step.truncated,
            info: step.info,
        }
    }
}

type VecStep<'py> = (
    Bound<'py, PyArray2<f64>>,
    Bound<'py, PyArray1<f64>>,
    Bound<'py, PyArray1<bool>>,
    Bound<'py, PyArray1<bool>>,
    Bound<'py, PyDict>,
);

/// Every outcome, or the first failing environment's error naming it (its message, and the
/// exception), built without the GIL.
fn all_ok(results: Vec<Result<Outcome, EnvError>>) -> Result<Vec<Outcome>, (String, PyErr)> {
    results
        .into_iter()
        .enumerate()
        .map(|(i, r)| {
            r.map_err(|e| {
                let prefix = format!("environment {i}: ");
                (format!("{prefix}{}", message(&e)), to_py_with(e, &prefix))
            })
        })
        .collect()
}

/// Runs `f` on every slot, in order, split into one contiguous chunk per worker: the calling
/// thread takes the first and each of the pool's threads one of the rest. The pool has one
/// thread fewer than the workers, so with two workers an environment always runs on the same
/// thread (its `mjData` stays in that core's cache) and a step wakes one thread, not one task
/// per environment; without a pool everything runs on the calling thread.
fn on_fixed_threads<F>(
    pool: Option<&rayon::ThreadPool>,
    workers: usize,
    slots: &mut [Slot],
    f: F,
) -> Vec<Result<Outcome, EnvError>>
where
    F: Fn(usize, &mut Slot) -> Result<Outcome, EnvError> + Sync,
{
    let run = |first: usize, chunk: &mut [Slot]| -> Vec<Result<Outcome, EnvError>> {
        chunk
            .iter_mut()
            .enumerate()
            .map(|(i, s)| f(first + i, s))
            .collect()
    };
    let workers = workers.min(slots.len()).max(1);
    let Some(pool) = pool.filter(|_| workers > 1) else {
        return run(0, slots);
    };
    let size = slots.len().div_ceil(workers);
    let mut out: Vec<Vec<Result<Outcome, EnvError>>> = Vec::new();
    out.resize_with(slots.len().div_ceil(size), Vec::new);
    let mut chunks = slots.chunks_mut(size).zip(out.iter_mut()).enumerate();
    let (_, (own, own_out)) = chunks.next().expect("at least one environment");
    let run = &run;
    pool.in_place_scope(|scope| {
        for (k, (chunk, o)) in chunks {
            scope.spawn(move |_| *o = run(k * size, chunk));
        }
        *own_out = run(0, own);
    });
    out.into_iter().flatten().collect()
}

impl NativeVecEnv {
    fn lock(&self) -> PyResult<std::sync::MutexGuard<'_, (Vec<Slot>, Option<String>)>> {
        self.slots
            .lock()
            .map_err(|_| PyRuntimeError::new_err("an environment panicked in an earlier call"))
    }

    /// The outcomes as arrays and the info dict of arrays (gymnasium's vector-info layout: each
    /// key with a `_key` mask, here always true).
    fn arrays<'py>(&self, py: Python<'py>, outcomes: &[Outcome]) -> PyResult<VecStep<'py>> {
        let n = outcomes.len();
        let mut obs = Array2::<f64>::zeros((n, self.obs_dim));
        for (i, o) in outcomes.iter().enumerate() {
            obs.row_mut(i)
                .iter_mut()
                .zip(&o.obs)
                .for_each(|(d, s)| *d = *s);
        }
        let rewards: Array1<f64> = outcomes.iter().map(|o| o.reward).collect();
        let terminated: Array1<bool> = outcomes.iter().map(|o| o.terminated).collect();
        let truncated: Array1<bool> = outcomes.iter().map(|o| o.truncated).collect();
        let infos = PyDict::new(py);
        let success: Array1<bool> = outcomes.iter().map(|o| o.info.success).collect();
        let distance: Array1<f64> = outcomes
            .iter()
            .map(|o| o.info.goal_distance.unwrap_or(f64::NAN))
            .collect();
        let elapsed: Array1<i64> = outcomes
            .iter()
            .map(|o| o.info.elapsed_steps as i64)
            .collect();
        let completed: Array1<i64> = outcomes
            .iter()
            .map(|o| o.info.completed.len() as i64)
            .collect();
        let completed_subtasks: Vec<Vec<&str>> = outcomes
            .iter()
            .map(|o| o.info.completed.iter().map(|(name, _)| *name).collect())
            .collect();
        let reasons: Vec<Option<String>> = outcomes
            .iter()
            .map(|o| o.info.truncation.as_ref().map(truncation_reason))
            .collect();
        infos.set_item("success", success.into_pyarray(py))?;
        infos.set_item("goal_distance", distance.into_pyarray(py))?;
        infos.set_item("elapsed_steps", elapsed.into_pyarray(py))?;
        infos.set_item("completed_count", completed.into_pyarray(py))?;
        infos.set_item("completed_subtasks", completed_subtasks)?;
        infos.set_item("truncation", reasons)?;
        for key in [
            "success",
            "goal_distance",
            "elapsed_steps",
            "completed_count",
            "completed_subtasks",
            "truncation",
        ] {
            infos.set_item(
                format!("_{key}"),
                Array1::from_elem(n, true).into_pyarray(py),
            )?;
        }
        Ok((
            obs.into_pyarray(py),
            rewards.into_pyarray(py),
            terminated.into_pyarray(py),
            truncated.into_pyarray(py),
            infos,
        ))
    }
}

#[pymethods]
impl NativeVecEnv {
    /// Moves the given environments (all of the same spaces) into one vector environment
    /// stepped on `threads` worker threads (0: every core). Nothing is moved unless all can be.
    #[new]
    #[pyo3(signature = (envs, threads = 0))]
    fn new(envs: Vec<PyRef<'_, NativeEnv>>, threads: usize) -> PyResult<Self> {
        if envs.is_empty() {
            return Err(PyValueError::new_err(
                "a vector environment needs at least one environment",
            ));
        }
        let spaces = envs
            .iter()
            .map(|e| e.spaces())
            .collect::<PyResult<Vec<_>>>()?;
        for (i, (obs, act)) in spaces.iter().enumerate() {
            if (obs, act) != (&spaces[0].0, &spaces[0].1) {
                return Err(PyValueError::new_err(format!(
                    "environment {i}'s spaces (observation {}, action {}) differ from environment 0's ({}, {})",
                    obs.dim(),
                    act.dim(),
                    spaces[0].0.dim(),
                    spaces[0].1.dim()
                )));
            }
        }
        let workers = if threads > 0 {
            threads
        } else {
            std::thread::available_parallelism().map_or(1, |n| n.get())
        };
        // The calling thread is one of the workers.
        let pool = if workers > 1 {
            Some(
                rayon::ThreadPoolBuilder::new()
                    .num_threads(workers - 1)
                    .build()
                    .map_err(|e| {
                        PyRuntimeError::new_err(format!(
                            "cannot start {} worker threads: {e}",
                            workers - 1
                        ))
                    })?,
            )
        } else {
            None
        };
        let taken = envs
            .iter()
            .map(|e| e.take())
            .collect::<PyResult<Vec<_>>>()?;
        Ok(NativeVecEnv {
            slots: Mutex::new((
                taken
                    .into_iter()
                    .map(|env| Slot { env, ended: false })
                    .collect(),
                None,
            )),
            pool,
            workers,
            obs_dim: spaces[0].0.dim(),
            action_dim: spaces[0].1.dim(),
        })
    }

    /// How many environments.
    fn __len__(&self) -> PyResult<usize> {
        Ok(self.lock()?.0.len())
    }

    /// Resets every environment: environment i with seed `seed + i`, or each from its own
    /// stream when `seed` is None.
    #[pyo3(signature = (seed = None))]
    fn reset<'py>(
        &self,
        py: Python<'py>,
        seed: Option<u64>,
    ) -> PyResult<(Bound<'py, PyArray2<f64>>, Bound<'py, PyDict>)> {
        let outcomes = py.allow_threads(|| {
            let mut guard = self.lock()?;
            let (slots, broken) = &mut *guard;
            *broken = None;
            let results = on_fixed_threads(self.pool.as_ref(), self.workers, slots, |i, slot| {
                slot.ended = false;
                Ok(Outcome::reset(
                    slot.env.reset(seed.map(|s| s.wrapping_add(i as u64)))?,
                ))
            });
            all_ok(results).map_err(|(why, err)| {
                *broken = Some(why);
                err
            })
        })?;
        let (obs, _, _, _, infos) = self.arrays(py, &outcomes)?;
        Ok((obs, infos))
    }

    /// One step of every environment: `actions` is [N, action dim], every entry finite (checked
    /// before any environment steps). If an environment fails mid-step the others have stepped:
    /// the vector environment then refuses to step until it is reset.
    fn step<'py>(
        &self,
        py: Python<'py>,
        actions: PyReadonlyArray2<'py, f64>,
    ) -> PyResult<VecStep<'py>> {
        let actions = actions.as_array();
        let rows: Vec<Vec<f64>> = actions.rows().into_iter().map(|r| r.to_vec()).collect();
        let (n, width) = (actions.nrows(), actions.ncols());
        let outcomes = py.allow_threads(|| {
            let mut guard = self.lock()?;
            let (slots, broken) = &mut *guard;
            if let Some(why) = broken {
                return Err(PyRuntimeError::new_err(format!(
                    "an earlier step failed ({why}): call reset"
                )));
            }
            if n != slots.len() || width != self.action_dim {
                return Err(PyValueError::new_err(format!(
                    "actions have shape ({n}, {width}), the vector environment takes ({}, {})",
                    slots.len(),
                    self.action_dim
                )));
            }
            for (i, row) in rows.iter().enumerate() {
                if let Some(j) = row.iter().position(|a| !a.is_finite()) {
                    return Err(PyValueError::new_err(format!(
                        "environment {i}: action[{j}] is {}: actions must be finite",
                        row[j]
                    )));
                }
            }
            let results = on_fixed_threads(self.pool.as_ref(), self.workers, slots, |i, slot| {
                if slot.ended {
                    slot.ended = false;
                    return Ok(Outcome::reset(slot.env.reset(None)?));
                }
                let step = slot.env.step(&rows[i])?;
                slot.ended = step.done();
                Ok(Outcome::step(step))
            });
            all_ok(results).map_err(|(why, err)| {
                *broken = Some(why);
                err
            })
        })?;
        self.arrays(py, &outcomes)
    }
}
