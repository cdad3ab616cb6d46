//! One environment of any family the runs learn on, chosen at run time: the SiMPL point
//! maze with a goal, the kitchen with a subtask sequence, or the ant maze with a goal. Meta-training builds one per
//! training task and a target run one for its task, from the same [`TaskSpec`]s.

use std::sync::Arc;

use super::kitchen::{
    KitchenConfig, KitchenEnv, KitchenSceneKind, KitchenTask, KitchenTaskSet, kitchen_scene_model,
};
use super::light::{LightMazeEnv, LightParams};
use super::maze::{
    AntMazeEnv, AntMazeTask, GoalSet, Layout, MazePhysics, MazeSite, PointMazeEnv,
    ant_maze_model_with, point_maze_model_with,
};
use super::{BoxSpace, Env, EnvError, EnvKind, Info, Step};

/// A task of either family.
#[derive(Debug, Clone, PartialEq)]
pub enum TaskSpec {
    /// SiMPL's maze task with this goal (x, y in cells), in its site's maze from its start.
    Maze([f64; 2], MazeSite),
    /// A kitchen task: an ordered list of subtasks to complete.
    Kitchen(KitchenTask),
    /// An ant-maze task with this goal in cell-centred grid coordinates ([row, col], whole
    /// numbers at cell centres; a cell is 4 m), in its site's maze from its start.
    Ant([f64; 2], MazeSite),
}

impl TaskSpec {
    /// The maze tasks of a goal list in SiMPL's maze, one per goal.
    pub fn maze_goals(goals: &GoalSet) -> Result<Vec<TaskSpec>, EnvError> {
        Self::maze_goals_in(goals, &MazeSite::default())
    }

    /// The maze tasks of a goal list at `site`, one per goal (each checked against its maze).
    pub fn maze_goals_in(goals: &GoalSet, site: &MazeSite) -> Result<Vec<TaskSpec>, EnvError> {
        let layout = Layout::named(&site.layout)?;
        Ok(goals
            .goals_in(&layout, site.start)?
            .into_iter()
            .map(|g| TaskSpec::Maze(g, site.clone()))
            .collect())
    }

    /// The ant-maze tasks of a goal list at `site`, one per goal (in cell coordinates, each
    /// checked against its maze).
    pub fn ant_goals_in(goals: &GoalSet, site: &MazeSite) -> Result<Vec<TaskSpec>, EnvError> {
        let layout = Layout::named(&site.layout)?;
        Ok(goals
            .goals_in(&layout, site.start)?
            .into_iter()
            .map(|g| TaskSpec::Ant(g, site.clone()))
            .collect())
    }

    /// The goal tasks of a maze-like family (point maze or ant maze) at `site`.
    pub fn goals_of(
        kind: EnvKind,
        goals: &GoalSet,
        site: &MazeSite,
    ) -> Result<Vec<TaskSpec>, EnvError> {
        match kind {
            EnvKind::Ant => Self::ant_goals_in(goals, site),
            EnvKind::Maze | EnvKind::Kitchen => Self::maze_goals_in(goals, site),
        }
    }

    /// The tasks of a kitchen task list, one per subtask sequence.
    pub fn kitchen_tasks(list: &KitchenTaskSet) -> Result<Vec<TaskSpec>, EnvError> {
        Ok(list.tasks()?.into_iter().map(TaskSpec::Kitchen).collect())
    }

    /// Which environment family the task belongs to.
    pub fn kind(&self) -> EnvKind {
        match self {
            TaskSpec::Maze(..) => EnvKind::Maze,
            TaskSpec::Kitchen(_) => EnvKind::Kitchen,
            TaskSpec::Ant(..) => EnvKind::Ant,
        }
    }
}

/// An environment of either family, built by `build_envs`; it forwards `Env` to the one it holds.
pub enum AnyEnv {
    /// A point maze with its goal.
    Maze(Box<PointMazeEnv>),
    /// A point maze with its goal in the lightweight simulator.
    LightMaze(Box<LightMazeEnv>),
    /// A kitchen with its subtask sequence.
    Kitchen(Box<KitchenEnv>),
    /// An ant maze with its goal.
    Ant(Box<AntMazeEnv>),
}

/// Merged wall boxes are a MuJoCo construction: the light simulator's walls are squares.
fn light_walls(site: &MazeSite) -> EnvError {
    EnvError::Config(format!(
        "walls \"{}\" applies to MuJoCo's maze only; the site asks for physics \"light\", whose walls are the layout's squares",
        site.walls
    ))
}

/// The environments of `tasks`, sharing one compiled model per family; `horizon` > 0
/// replaces the tasks' own time limit (maze 2000, kitchen 280); kitchen tasks run in
/// `kitchen_scene`, maze tasks in their site's simulator (the ant has MuJoCo's only).
pub fn build_envs(
    tasks: &[TaskSpec],
    horizon: usize,
    kitchen_scene: KitchenSceneKind,
) -> Result<Vec<AnyEnv>, EnvError> {
    let mut mazes = std::collections::BTreeMap::new();
    let mut ants = std::collections::BTreeMap::new();
    let mut kitchen = None;
    tasks
        .iter()
        .map(|task| match task {
            TaskSpec::Maze(_, site)
                if site.physics == MazePhysics::Light && !site.walls.is_cells() =>
            {
                Err(light_walls(site))
            }
            TaskSpec::Maze(goal, site) if site.physics == MazePhysics::Light => {
                let mut task = site.task(*goal);
                if horizon > 0 {
                    task.horizon = horizon;
                }
                let layout = Arc::new(Layout::named(&site.layout)?);
                let env = LightMazeEnv::light(layout, task, LightParams::default())?;
                Ok(AnyEnv::LightMaze(Box::new(env)))
            }
            TaskSpec::Maze(goal, site) => {
                let key = (site.layout.clone(), site.walls);
                let (layout, model) = match mazes.get(&key) {
                    Some(built) => built,
                    None => {
                        let layout = Arc::new(Layout::named(&site.layout)?);
                        let model = point_maze_model_with(&layout, site.walls)?;
                        mazes.entry(key).or_insert((layout, model))
                    }
                };
                let mut task = site.task(*goal);
                if horizon > 0 {
                    task.horizon = horizon;
                }
                let env = PointMazeEnv::with_model(model.clone(), layout.clone(), task)?;
                Ok(AnyEnv::Maze(Box::new(env)))
            }
            TaskSpec::Ant(_, site) if !site.physics.is_mujoco() => Err(EnvError::Config(format!(
                "the ant maze runs in MuJoCo only; its site asks for physics \"{}\"",
                site.physics
            ))),
            TaskSpec::Ant(goal, site) => {
                let key = (site.layout.clone(), site.walls);
                let (layout, model) = match ants.get(&key) {
                    Some(built) => built,
                    None => {
                        let layout = Layout::named(&site.layout)?;
                        let model = ant_maze_model_with(&layout, site.walls)?;
                        ants.entry(key).or_insert((layout, model))
                    }
                };
                let mut task = AntMazeTask::at_cells(layout, site.start, *goal);
                if horizon > 0 {
                    task.horizon = horizon;
                }
                let env = AntMazeEnv::with_model(model.clone(), layout, task)?;
                Ok(AnyEnv::Ant(Box::new(env)))
            }
            TaskSpec::Kitchen(task) => {
                let model = match &kitchen {
                    Some(model) => model,
                    None => kitchen.insert(kitchen_scene_model(kitchen_scene)?),
                };
                let mut config = KitchenConfig {
                    scene: kitchen_scene,
                    ..KitchenConfig::default()
                };
                if horizon > 0 {
                    config.horizon = horizon;
                }
                let env = KitchenEnv::with_model(model.clone(), task.clone(), config)?;
                Ok(AnyEnv::Kitchen(Box::new(env)))
            }
        })
        .collect()
}

impl AnyEnv {
    /// The MuJoCo state being simulated (for rendering and inspection); `None` in the
    /// lightweight maze, which has no MuJoCo model.
    pub fn physics(&self) -> Option<&crate::mujoco::Data> {
        match self {
            AnyEnv::Maze(e) => Some(e.scene().data()),
            AnyEnv::LightMaze(_) => None,
            AnyEnv::Kitchen(e) => Some(&e.scene().data),
            AnyEnv::Ant(e) => Some(e.data()),
        }
    }

    /// A point maze's layout and time step (what image inputs are drawn from); `None` in the
    /// kitchen.
    pub fn maze(&self) -> Option<(Arc<Layout>, f64)> {
        match self {
            AnyEnv::Maze(e) => Some((e.layout().clone(), e.scene().data().model().timestep())),
            AnyEnv::LightMaze(e) => Some((e.layout().clone(), e.scene().params().timestep)),
            AnyEnv::Kitchen(_) | AnyEnv::Ant(_) => None,
        }
    }
}

impl Env for AnyEnv {
    fn observation_space(&self) -> &BoxSpace {
        match self {
            AnyEnv::Maze(e) => e.observation_space(),
            AnyEnv::LightMaze(e) => e.observation_space(),
            AnyEnv::Kitchen(e) => e.observation_space(),
            AnyEnv::Ant(e) => e.observation_space(),
        }
    }

    fn action_space(&self) -> &BoxSpace {
        match self {
            AnyEnv::Maze(e) => e.action_space(),
            AnyEnv::LightMaze(e) => e.action_space(),
            AnyEnv::Kitchen(e) => e.action_space(),
            AnyEnv::Ant(e) => e.action_space(),
        }
    }

    fn reset(&mut self, seed: Option<u64>) -> Result<(Vec<f64>, Info), EnvError> {
        match self {
            AnyEnv::Maze(e) => e.reset(seed),
            AnyEnv::LightMaze(e) => e.reset(seed),
            AnyEnv::Kitchen(e) => e.reset(seed),
            AnyEnv::Ant(e) => e.reset(seed),
        }
    }

    fn step(&mut self, action: &[f64]) -> Result<Step, EnvError> {
        match self {
            AnyEnv::Maze(e) => e.step(action),
            AnyEnv::LightMaze(e) => e.step(action),
            AnyEnv::Kitchen(e) => e.step(action),
            AnyEnv::Ant(e) => e.step(action),
        }
    }
}
