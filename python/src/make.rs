//! The environments' constructors: the SiMPL point maze and its lightweight twin on any layout
//! and goal, the ant maze, and the kitchen with any subtask list.

use std::collections::BTreeMap;
use std::sync::{Arc, Mutex, Weak};

use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use simpl::env::kitchen::{
    Crediting, KitchenConfig, KitchenEnv, KitchenSceneKind, KitchenTask, Subtask,
};
use simpl::env::light::{LightMazeEnv, LightParams};
use simpl::env::maze::{
    AntGoal, AntMazeEnv, AntMazeTask, GoalSet, Layout, MazeTask, PointMazeEnv, Start,
    point_maze_model,
};
use simpl::env::{Env, EnvError};
use simpl::mujoco::Model;

use crate::single::NativeEnv;
use crate::to_py;

/// The seven kitchen subtasks' names, by index (the reference task lists' numbering).
pub(crate) fn subtask_names() -> Vec<&'static str> {
    Subtask::ALL.iter().map(|s| s.name()).collect()
}

/// A built-in layout by name, or a layout file (rows of `#`, `O`, `G`, `R`).
fn layout(name: &str) -> PyResult<Layout> {
    let path = std::path::Path::new(name);
    if name.contains('/') || path.extension().is_some() {
        let text = std::fs::read_to_string(path)
            .map_err(|e| PyValueError::new_err(format!("layout file {name}: {e}")))?;
        Layout::parse(name, &text).map_err(|e| to_py(EnvError::Layout(e)))
    } else {
        Layout::named(name).map_err(|e| to_py(EnvError::Layout(e)))
    }
}

/// SiMPL's maze task on `layout`: SiMPL's start and noise, success within 1 cell, sparse
/// reward, termination on success; `goal` defaults to the first of SiMPL's 10 target goals,
/// `start` (qpos, in cells) to SiMPL's, `horizon` to 2000 steps.
fn maze_task(
    goal: Option<[f64; 2]>,
    start: Option<[f64; 2]>,
    horizon: Option<usize>,
) -> PyResult<MazeTask> {
    let goal = match goal {
        Some(g) => g,
        None => GoalSet::Target
            .goals()
            .map_err(|e| to_py(EnvError::Goals(e)))?[0],
    };
    let mut task = MazeTask::simpl(goal);
    if let Some(s) = start {
        task.start = Start::Point(s);
    }
    if let Some(h) = horizon {
        task.horizon = h;
    }
    Ok(task)
}

/// The layout and SiMPL's task on it, shared by both point mazes.
fn maze(
    layout: &str,
    goal: Option<[f64; 2]>,
    start: Option<[f64; 2]>,
    horizon: Option<usize>,
) -> PyResult<(Arc<Layout>, MazeTask)> {
    Ok((
        Arc::new(self::layout(layout)?),
        maze_task(goal, start, horizon)?,
    ))
}

/// The compiled point maze of `layout`, shared by every point maze of that layout alive in the
/// process (MuJoCo only reads a model while stepping): a vector environment's N mazes then
/// step one model, not N copies that each fall out of cache.
/// A layout read from a file is compared whole, so an edited file gets a model of its own.
fn shared_point_maze_model(layout: &Layout) -> Result<Arc<Model>, EnvError> {
    type Models = BTreeMap<String, (Layout, Weak<Model>)>;
    static MODELS: Mutex<Models> = Mutex::new(BTreeMap::new());
    let mut models = MODELS.lock().unwrap_or_else(|e| e.into_inner());
    if let Some((cached, model)) = models.get(layout.name())
        && cached == layout
        && let Some(model) = model.upgrade()
    {
        return Ok(model);
    }
    let model = point_maze_model(layout)?;
    models.retain(|_, (_, m)| m.strong_count() > 0);
    models.insert(
        layout.name().to_string(),
        (layout.clone(), Arc::downgrade(&model)),
    );
    Ok(model)
}

/// The point maze on MuJoCo.
#[pyfunction]
#[pyo3(signature = (layout = "simpl-seed0", goal = None, start = None, horizon = None))]
pub(crate) fn point_maze(
    py: Python<'_>,
    layout: &str,
    goal: Option<[f64; 2]>,
    start: Option<[f64; 2]>,
    horizon: Option<usize>,
) -> PyResult<NativeEnv> {
    let (layout, task) = maze(layout, goal, start, horizon)?;
    let env = py
        .allow_threads(|| {
            let model = shared_point_maze_model(&layout)?;
            PointMazeEnv::with_model(model, layout, task)
        })
        .map_err(to_py)?;
    Ok(NativeEnv::new(Box::new(env) as Box<dyn Env>, "point-maze"))
}

/// The lightweight point maze (pure Rust), with the MuJoCo maze's default parameters.
#[pyfunction]
#[pyo3(signature = (layout = "simpl-seed0", goal = None, start = None, horizon = None))]
pub(crate) fn light_point_maze(
    layout: &str,
    goal: Option<[f64; 2]>,
    start: Option<[f64; 2]>,
    horizon: Option<usize>,
) -> PyResult<NativeEnv> {
    let (layout, task) = maze(layout, goal, start, horizon)?;
    let env = LightMazeEnv::light(layout, task, LightParams::default()).map_err(to_py)?;
    Ok(NativeEnv::new(Box::new(env), "light-point-maze"))
}

/// The ant maze: D4RL's task on `layout` (its goal cells), or a fixed goal point (world x, y
/// in metres); `horizon` replaces D4RL's.
#[pyfunction]
#[pyo3(signature = (layout = "ant-umaze", goal = None, horizon = None))]
pub(crate) fn ant_maze(
    py: Python<'_>,
    layout: &str,
    goal: Option<[f64; 2]>,
    horizon: Option<usize>,
) -> PyResult<NativeEnv> {
    let layout = self::layout(layout)?;
    let mut task = AntMazeTask::d4rl(&layout).map_err(to_py)?;
    if let Some(g) = goal {
        task.goal = AntGoal::Point(g);
    }
    if let Some(h) = horizon {
        task.horizon = h;
    }
    let env = py
        .allow_threads(|| AntMazeEnv::new(&layout, task))
        .map_err(to_py)?;
    Ok(NativeEnv::new(Box::new(env), "ant-maze"))
}

/// A subtask by index (0-6) or by name ("microwave", "bottom burner", ...).
fn subtask(item: &Bound<'_, PyAny>) -> PyResult<Subtask> {
    if let Ok(i) = item.extract::<usize>() {
        return Subtask::from_index(i).ok_or_else(|| {
            PyValueError::new_err(format!("subtask index {i} is out of range 0-6"))
        });
    }
    let name: String = item.extract()?;
    Subtask::ALL
        .into_iter()
        .find(|s| s.name() == name)
        .ok_or_else(|| {
            PyValueError::new_err(format!(
                "unknown subtask {name:?}; known: {}",
                subtask_names().join(", ")
            ))
        })
}

/// The kitchen with a subtask list (indices or names; default D4RL kitchen-mixed's), ordered
/// or any-order crediting, the primitive or the mesh scene.
#[pyfunction]
#[pyo3(signature = (tasks = None, crediting = "ordered", scene = "primitive", horizon = None, observation_noise = true))]
pub(crate) fn kitchen(
    py: Python<'_>,
    tasks: Option<Vec<Bound<'_, PyAny>>>,
    crediting: &str,
    scene: &str,
    horizon: Option<usize>,
    observation_noise: bool,
) -> PyResult<NativeEnv> {
    let task = match tasks {
        None => KitchenTask::mixed(),
        Some(items) => {
            let subtasks = items.iter().map(subtask).collect::<PyResult<Vec<_>>>()?;
            if subtasks.is_empty() {
                return Err(PyValueError::new_err(
                    "a kitchen task needs at least one subtask",
                ));
            }
            for (i, s) in subtasks.iter().enumerate() {
                if subtasks[..i].contains(s) {
                    return Err(PyValueError::new_err(format!(
                        "subtask {:?} appears twice in the task",
                        s.name()
                    )));
                }
            }
            KitchenTask(subtasks)
        }
    };
    let crediting = match crediting {
        "ordered" => Crediting::Ordered,
        "any-order" => Crediting::AnyOrder,
        other => {
            return Err(PyValueError::new_err(format!(
                "crediting must be \"ordered\" or \"any-order\", got {other:?}"
            )));
        }
    };
    let scene = match scene {
        "primitive" => KitchenSceneKind::Primitive,
        "mesh" => KitchenSceneKind::Mesh,
        other => {
            return Err(PyValueError::new_err(format!(
                "scene must be \"primitive\" or \"mesh\", got {other:?}"
            )));
        }
    };
    let mut config = KitchenConfig {
        scene,
        crediting,
        observation_noise,
        ..KitchenConfig::default()
    };
    if let Some(h) = horizon {
        config.horizon = h;
    }
    let env = py
        .allow_threads(|| KitchenEnv::new(task, config))
        .map_err(to_py)?;
    Ok(NativeEnv::new(Box::new(env), "kitchen"))
}
