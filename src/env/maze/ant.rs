//! The ant maze on MuJoCo: D4RL antmaze physics (0.02 s RK4 steps, 5 per action, ±30 N·m
//! motors) in a maze of 4 m cells built from the same layouts as the point maze.

use std::sync::Arc;

use rand::Rng as _;
use rand_distr::{Distribution, Normal};
use serde::{Deserialize, Serialize};

use super::layout::Layout;
use super::task::Reward;
use super::walls::{WALL_MARKER, WallGeometry, wall_geoms};
use crate::env::{BoxSpace, Env, EnvError, EpisodeClock, Info, Step, Truncation, check_action};
use crate::mujoco::{Data, Model, MujocoError, ObjKind};
use crate::rng::{self, Rng};

/// The MJCF template (walls are generated per layout).
pub const ANT_TEMPLATE: &str = include_str!("../../../mjcf/antmaze/antmaze.xml");
/// Metres per maze cell (D4RL's maze_size_scaling).
pub const ANT_CELL_SIZE: f64 = 4.0;
/// Physics steps per env step (D4RL frame_skip).
pub const ANT_FRAME_SKIP: usize = 5;
/// Policy actions in [−1, 1] are scaled to torques in ±30 N·m (D4RL's NormalizedBoxEnv).
pub const ANT_TORQUE: f64 = 30.0;
/// Observation width: the torso's position and orientation and the 8 hip/ankle angles (qpos[:15]),
/// then their velocities (qvel[:14]).
pub const ANT_OBS_DIM: usize = 29;
/// Action width: one torque per hip and ankle joint of the four legs.
pub const ANT_ACTION_DIM: usize = 8;

/// Maps between maze cells and world coordinates: the start cell is the origin, columns run
/// along +x and rows along +y (D4RL antmaze's convention).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AntMazeFrame {
    /// The layout's start cell (row, col), which sits at the world origin.
    pub start: (usize, usize),
}

impl AntMazeFrame {
    /// The frame of a layout: its `R` cell (else its first free cell) at the origin.
    pub fn of(layout: &Layout) -> Self {
        AntMazeFrame {
            start: layout.start_cell().unwrap_or((1, 1)),
        }
    }

    /// World (x, y) of the centre of cell (row, col), in metres.
    pub fn cell_centre(&self, row: usize, col: usize) -> [f64; 2] {
        [
            ANT_CELL_SIZE * (col as f64 - self.start.1 as f64),
            ANT_CELL_SIZE * (row as f64 - self.start.0 as f64),
        ]
    }

    /// World (x, y) of a point in cell-centred grid coordinates ([row, col], whole numbers at
    /// cell centres; the point maze's particle sits 0.2 of a cell off them, this does not).
    pub fn point(&self, cell: [f64; 2]) -> [f64; 2] {
        [
            ANT_CELL_SIZE * (cell[1] - self.start.1 as f64),
            ANT_CELL_SIZE * (cell[0] - self.start.0 as f64),
        ]
    }

    /// The cell containing world point `xy` as (row, col), possibly outside the grid.
    pub fn cell_of(&self, xy: [f64; 2]) -> (i64, i64) {
        (
            (xy[1] / ANT_CELL_SIZE).round() as i64 + self.start.0 as i64,
            (xy[0] / ANT_CELL_SIZE).round() as i64 + self.start.1 as i64,
        )
    }
}

/// The MJCF of an ant maze: one 4 × 4 × 2 m box per wall cell.
pub fn ant_maze_xml(layout: &Layout) -> String {
    ant_maze_xml_with(layout, WallGeometry::Cells)
}

/// The MJCF of an ant maze with its walls built as `geometry` says.
pub fn ant_maze_xml_with(layout: &Layout, geometry: WallGeometry) -> String {
    let frame = AntMazeFrame::of(layout);
    let centre = |r, c| {
        let [x, y] = frame.cell_centre(r, c);
        [x, y, 1.0]
    };
    let walls = wall_geoms(
        layout,
        [ANT_CELL_SIZE / 2.0, ANT_CELL_SIZE / 2.0, 1.0],
        centre,
        r#"contype="1" conaffinity="1" rgba="0.7 0.5 0.3 1""#,
        geometry,
    );
    ANT_TEMPLATE.replace(WALL_MARKER, &walls)
}

/// Compiles the ant maze of a layout (through the VFS; no file is written).
pub fn ant_maze_model(layout: &Layout) -> Result<Arc<Model>, MujocoError> {
    ant_maze_model_with(layout, WallGeometry::Cells)
}

/// Compiles the ant maze of a layout with its walls built as `geometry` says.
pub fn ant_maze_model_with(
    layout: &Layout,
    geometry: WallGeometry,
) -> Result<Arc<Model>, MujocoError> {
    let name = format!("antmaze[{}].xml", layout.name());
    Model::from_xml_str_with_assets(&name, &ant_maze_xml_with(layout, geometry), &[]).map(Arc::new)
}

/// Where the goal of an episode is.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum AntGoal {
    /// A fixed world point.
    Point([f64; 2]),
    /// At every reset, one of these cells' centres plus D4RL's positive-only noise
    /// U(0, 1) + U(0, 0.5) per axis (antmaze v2 semantics).
    Cells(Vec<(usize, usize)>),
}

/// An ant-maze task: where the goal is, the reset noise, and how success is judged and rewarded.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AntMazeTask {
    /// Where each episode's goal is.
    pub goal: AntGoal,
    /// World xy the torso starts at before the reset noise (D4RL: the origin, the `R` cell).
    #[serde(default)]
    pub start: [f64; 2],
    /// Half-width of the uniform noise added to every qpos entry at reset.
    pub start_noise: f64,
    /// Standard deviation of the Gaussian qvel at reset.
    pub velocity_noise: f64,
    /// Torso-to-goal distance within which the episode succeeds, in metres.
    pub success_radius: f64,
    /// End the episode once it succeeds (D4RL antmaze: yes).
    pub terminate_on_success: bool,
    /// Env steps before truncation.
    pub horizon: usize,
    /// Sparse (1 within the success radius) or dense (−distance, in metres).
    pub reward: Reward,
}

impl AntMazeTask {
    /// D4RL antmaze's evaluation task on a layout: its `G` cells, radius 0.5, terminate at
    /// the goal, horizon 700 (umaze) or 1000.
    pub fn d4rl(layout: &Layout) -> Result<Self, EnvError> {
        let cells = layout.goal_cells();
        if cells.is_empty() {
            return Err(EnvError::Config(format!(
                "layout {} has no goal cell 'G' for an ant maze task",
                layout.name()
            )));
        }
        Ok(AntMazeTask {
            goal: AntGoal::Cells(cells),
            start: [0.0, 0.0],
            start_noise: 0.1,
            velocity_noise: 0.1,
            success_radius: 0.5,
            terminate_on_success: true,
            horizon: if layout.name().contains("umaze") {
                700
            } else {
                1000
            },
            reward: Reward::Sparse,
        })
    }
}

impl AntMazeTask {
    /// A SiMPL-style goal task in the ant maze of `layout`: start and goal in cell-centred
    /// grid coordinates ([row, col]), mapped to the ant's world; D4RL's reset noise,
    /// radius 0.5, terminate at the goal, sparse reward, horizon 1000.
    pub fn at_cells(layout: &Layout, start: [f64; 2], goal: [f64; 2]) -> Self {
        let frame = AntMazeFrame::of(layout);
        AntMazeTask {
            goal: AntGoal::Point(frame.point(goal)),
            start: frame.point(start),
            start_noise: 0.1,
            velocity_noise: 0.1,
            success_radius: 0.5,
            terminate_on_success: true,
            horizon: 1000,
            reward: Reward::Sparse,
        }
    }
}

/// D4RL's reset noise on an ant just placed: U(±`start_noise`) on every qpos entry, then
/// qvel ~ N(0, `velocity_noise`²), then the derived quantities.
pub(crate) fn reset_noise(
    data: &mut Data,
    rng: &mut Rng,
    start_noise: f64,
    velocity_noise: f64,
) -> Result<(), EnvError> {
    if start_noise > 0.0 {
        for q in data.qpos_mut().iter_mut() {
            *q += rng.random_range(-start_noise..start_noise);
        }
    }
    if velocity_noise > 0.0 {
        let normal = Normal::new(0.0, velocity_noise)
            .map_err(|e| EnvError::Config(format!("ant velocity_noise {velocity_noise}: {e}")))?;
        for v in data.qvel_mut().iter_mut() {
            *v = normal.sample(rng);
        }
    }
    data.forward()?;
    Ok(())
}

/// One env step's physics of an ant: refuses a step outside an episode or a bad action, applies
/// the action as torques (clamped to [−1, 1], × 30 N·m) and runs the 5 physics steps; a
/// truncating warning is returned.
pub(crate) fn ant_physics_step(
    data: &mut Data,
    clock: &mut EpisodeClock,
    space: &BoxSpace,
    action: &[f64],
) -> Result<Option<Truncation>, EnvError> {
    clock.check_running()?;
    check_action(space, action)?;
    for (u, a) in data.ctrl_mut().iter_mut().zip(action) {
        *u = a.clamp(-1.0, 1.0) * ANT_TORQUE;
    }
    clock.substeps(ANT_FRAME_SKIP, data)
}

/// Whether an ant with generalised positions `qpos` stands: torso height in [0.2, 1] m (gym
/// Ant's healthy range) and its up axis above the horizon.
pub fn ant_is_healthy(qpos: &[f64]) -> bool {
    let up_z = 1.0 - 2.0 * (qpos[4] * qpos[4] + qpos[5] * qpos[5]);
    (0.2..=1.0).contains(&qpos[2]) && up_z > 0.0
}

/// Ids resolved once at load.
#[derive(Debug, Clone, Copy)]
struct AntIds {
    torso: usize,
}

/// The ant-maze environment: observation qpos[:15] + qvel[:14] (29-d), action 8-d in [−1, 1].
pub struct AntMazeEnv {
    data: Data,
    ids: AntIds,
    frame: AntMazeFrame,
    shape: (usize, usize),
    task: AntMazeTask,
    goal: [f64; 2],
    observation_space: BoxSpace,
    action_space: BoxSpace,
    rng: Rng,
    clock: EpisodeClock,
}

impl AntMazeEnv {
    /// The ant maze of `layout`, compiling its own model; use `with_model` to share one.
    pub fn new(layout: &Layout, task: AntMazeTask) -> Result<Self, EnvError> {
        Self::with_model(ant_maze_model(layout)?, layout, task)
    }

    /// The ant maze on an already compiled ant-maze model of `layout`; a model that is not an ant
    /// or an empty goal-cell list is a `Config` error.
    pub fn with_model(
        model: Arc<Model>,
        layout: &Layout,
        task: AntMazeTask,
    ) -> Result<Self, EnvError> {
        if model.nq() < 15 || model.nv() < 14 || model.nu() != ANT_ACTION_DIM {
            return Err(EnvError::Config(format!(
                "model {} is not an ant (nq {}, nv {}, nu {})",
                model.source(),
                model.nq(),
                model.nv(),
                model.nu()
            )));
        }
        if let AntGoal::Cells(cells) = &task.goal
            && cells.is_empty()
        {
            return Err(EnvError::Config(
                "ant task has an empty goal-cell list".into(),
            ));
        }
        let ids = AntIds {
            torso: model.id(ObjKind::Body, "torso")?,
        };
        Ok(AntMazeEnv {
            data: Data::new(model)?,
            ids,
            frame: AntMazeFrame::of(layout),
            shape: (layout.rows(), layout.cols()),
            goal: [0.0, 0.0],
            observation_space: BoxSpace::uniform(ANT_OBS_DIM, f64::NEG_INFINITY, f64::INFINITY),
            action_space: BoxSpace::uniform(ANT_ACTION_DIM, -1.0, 1.0),
            rng: rng::stream(0, "antmaze-reset", 0),
            clock: EpisodeClock::new(task.horizon)?,
            task,
        })
    }

    /// The simulation state.
    pub fn data(&self) -> &Data {
        &self.data
    }

    /// The cell-to-world frame of the env's layout.
    pub fn frame(&self) -> AntMazeFrame {
        self.frame
    }

    /// The layout's rows and columns.
    pub fn shape(&self) -> (usize, usize) {
        self.shape
    }

    /// The task.
    pub fn task(&self) -> &AntMazeTask {
        &self.task
    }

    /// The goal of the current episode (world xy).
    pub fn goal(&self) -> [f64; 2] {
        self.goal
    }

    /// Whether the ant is on its legs ([`ant_is_healthy`]); D4RL's antmaze does not end an
    /// episode on a fall, so this is for callers that do (data generation).
    pub fn healthy(&self) -> bool {
        ant_is_healthy(self.data.qpos())
    }

    /// Torso position in the world.
    pub fn torso_xy(&self) -> [f64; 2] {
        let p = self.data.xpos()[self.ids.torso];
        [p[0], p[1]]
    }

    fn observation(&self) -> Vec<f64> {
        let mut obs = Vec::with_capacity(ANT_OBS_DIM);
        obs.extend_from_slice(&self.data.qpos()[..15]);
        obs.extend_from_slice(&self.data.qvel()[..14]);
        obs
    }

    fn xy_distance(&self) -> f64 {
        let q = self.data.qpos();
        (q[0] - self.goal[0]).hypot(q[1] - self.goal[1])
    }

    fn sample_goal(&mut self) -> [f64; 2] {
        match &self.task.goal {
            AntGoal::Point(p) => *p,
            AntGoal::Cells(cells) => {
                let (r, c) = cells[self.rng.random_range(0..cells.len())];
                let [x, y] = self.frame.cell_centre(r, c);
                let mut noise =
                    || self.rng.random_range(0.0..1.0) + self.rng.random_range(0.0..0.5);
                [x + noise(), y + noise()]
            }
        }
    }

    fn info(&self, distance: f64) -> Info {
        Info {
            success: distance <= self.task.success_radius,
            goal_distance: Some(distance),
            truncation: None,
            elapsed_steps: self.clock.steps(),
            completed: Vec::new(),
        }
    }
}

impl Env for AntMazeEnv {
    fn observation_space(&self) -> &BoxSpace {
        &self.observation_space
    }

    fn action_space(&self) -> &BoxSpace {
        &self.action_space
    }

    fn reset(&mut self, seed: Option<u64>) -> Result<(Vec<f64>, Info), EnvError> {
        if let Some(seed) = seed {
            self.rng = rng::stream(seed, "antmaze-reset", 0);
        }
        self.goal = self.sample_goal();
        self.data.reset();
        let [x, y] = self.task.start;
        self.data.qpos_mut()[0] += x;
        self.data.qpos_mut()[1] += y;
        reset_noise(
            &mut self.data,
            &mut self.rng,
            self.task.start_noise,
            self.task.velocity_noise,
        )?;
        self.clock.begin();
        Ok((self.observation(), self.info(self.xy_distance())))
    }

    fn step(&mut self, action: &[f64]) -> Result<Step, EnvError> {
        let physics =
            ant_physics_step(&mut self.data, &mut self.clock, &self.action_space, action)?;
        let distance = self.xy_distance();
        let success = distance <= self.task.success_radius;
        let outcome = self
            .clock
            .finish(success && self.task.terminate_on_success, physics);
        let mut info = self.info(distance);
        info.truncation = outcome.truncation;
        let reward = match self.task.reward {
            Reward::Sparse => f64::from(u8::from(success)),
            Reward::Dense => -distance,
        };
        Ok(Step {
            obs: self.observation(),
            reward,
            terminated: outcome.terminated,
            truncated: outcome.truncated,
            info,
        })
    }
}
