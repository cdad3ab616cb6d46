//! The point maze on MuJoCo: D4RL maze2d physics with a SiMPL or D4RL task.

use std::fmt::Write as _;
use std::sync::Arc;

use rand::Rng as _;
use rand_distr::{Distribution, Normal};

use super::layout::Layout;
use super::task::{MazeTask, Start};
use crate::env::{BoxSpace, Env, EnvError, Info, Step, Truncation, check_action};
use crate::mujoco::{Data, Model, MujocoError, ObjKind};
use crate::rng::{self, Rng};

/// The MJCF template (walls are generated per layout).
pub const TEMPLATE: &str = include_str!("../../../mjcf/pointmaze/pointmaze.xml");
const WALL_MARKER: &str = "<!--WALLS-->";

/// D4RL clips the particle velocity to ±5 before every step.
pub const VELOCITY_LIMIT: f64 = 5.0;
/// World offset of the particle body: world = qpos + offset.
pub const PARTICLE_OFFSET: [f64; 2] = [1.2, 1.2];
/// Wall boxes are 1 × 1 cells, 0.4 high.
pub const WALL_HALF_SIZE: [f64; 3] = [0.5, 0.5, 0.2];

/// The MJCF for a layout: the template with one box per wall cell.
pub fn point_maze_xml(layout: &Layout) -> String {
    let mut walls = String::new();
    for (r, c) in layout.walls() {
        let [hx, hy, hz] = WALL_HALF_SIZE;
        writeln!(
            walls,
            r#"<geom name="wall_{r}_{c}" type="box" pos="{} {} 0" size="{hx} {hy} {hz}" conaffinity="1"/>"#,
            r + 1,
            c + 1
        )
        .expect("writing to a String cannot fail");
    }
    TEMPLATE.replace(WALL_MARKER, &walls)
}

/// Compiles the point maze of a layout (through the VFS; no file is written).
pub fn point_maze_model(layout: &Layout) -> Result<Arc<Model>, MujocoError> {
    let name = format!("pointmaze[{}].xml", layout.name());
    Model::from_xml_str_with_assets(&name, &point_maze_xml(layout), &[]).map(Arc::new)
}

/// Ids resolved once at load.
#[derive(Debug, Clone, Copy)]
struct Ids {
    qpos_x: usize,
    qpos_y: usize,
    dof_x: usize,
    dof_y: usize,
    motor_x: usize,
    motor_y: usize,
    particle_geom: usize,
    ground_geom: usize,
}

/// The point-maze physics: a `Data` of a shared model plus named access.
pub struct PointMazeScene {
    data: Data,
    ids: Ids,
}

impl PointMazeScene {
    pub fn new(model: Arc<Model>) -> Result<Self, MujocoError> {
        let joint = |name| model.id(ObjKind::Joint, name);
        let (jx, jy) = (joint("ball_x")?, joint("ball_y")?);
        let ids = Ids {
            qpos_x: model.jnt_qposadr()[jx] as usize,
            qpos_y: model.jnt_qposadr()[jy] as usize,
            dof_x: model.jnt_dofadr()[jx] as usize,
            dof_y: model.jnt_dofadr()[jy] as usize,
            motor_x: model.id(ObjKind::Actuator, "motor_x")?,
            motor_y: model.id(ObjKind::Actuator, "motor_y")?,
            particle_geom: model.id(ObjKind::Geom, "particle_geom")?,
            ground_geom: model.id(ObjKind::Geom, "ground")?,
        };
        Ok(PointMazeScene {
            data: Data::new(model)?,
            ids,
        })
    }

    pub fn data(&self) -> &Data {
        &self.data
    }

    pub fn position(&self) -> [f64; 2] {
        let q = self.data.qpos();
        [q[self.ids.qpos_x], q[self.ids.qpos_y]]
    }

    pub fn velocity(&self) -> [f64; 2] {
        let v = self.data.qvel();
        [v[self.ids.dof_x], v[self.ids.dof_y]]
    }

    /// Observation [x, y, vx, vy].
    pub fn observation(&self) -> Vec<f64> {
        let ([x, y], [vx, vy]) = (self.position(), self.velocity());
        vec![x, y, vx, vy]
    }

    pub fn set_state(&mut self, pos: [f64; 2], vel: [f64; 2]) -> Result<(), MujocoError> {
        self.data.reset();
        let ids = self.ids;
        let q = self.data.qpos_mut();
        q[ids.qpos_x] = pos[0];
        q[ids.qpos_y] = pos[1];
        let v = self.data.qvel_mut();
        v[ids.dof_x] = vel[0];
        v[ids.dof_y] = vel[1];
        self.data.forward()
    }

    /// One D4RL maze2d step: clip the action to ±1 and the velocity to ±5, then one
    /// `mj_step`. (D4RL's `set_state` also calls `mj_forward` after the velocity clip; that
    /// pass is recomputed inside `mj_step` anyway, so skipping it leaves the result unchanged.)
    pub fn step(&mut self, action: [f64; 2]) -> Result<(), MujocoError> {
        let ids = self.ids;
        let v = self.data.qvel_mut();
        v[ids.dof_x] = v[ids.dof_x].clamp(-VELOCITY_LIMIT, VELOCITY_LIMIT);
        v[ids.dof_y] = v[ids.dof_y].clamp(-VELOCITY_LIMIT, VELOCITY_LIMIT);
        let u = self.data.ctrl_mut();
        u[ids.motor_x] = action[0].clamp(-1.0, 1.0);
        u[ids.motor_y] = action[1].clamp(-1.0, 1.0);
        self.data.step()
    }

    /// Whether the particle touches a wall (any contact other than the ground).
    pub fn touches_wall(&self) -> bool {
        let (ground, p) = (self.ids.ground_geom, self.ids.particle_geom);
        self.data
            .contacts()
            .any(|c| (c.geom1 == p || c.geom2 == p) && c.geom1 != ground && c.geom2 != ground)
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Phase {
    NotReset,
    Running,
    Over,
}

/// The point-maze environment: observation [x, y, vx, vy], action 2-d in [−1, 1].
pub struct PointMazeEnv {
    scene: PointMazeScene,
    layout: Arc<Layout>,
    task: MazeTask,
    observation_space: BoxSpace,
    action_space: BoxSpace,
    rng: Rng,
    steps: usize,
    phase: Phase,
}

impl PointMazeEnv {
    /// Builds the environment, compiling the layout's model.
    pub fn new(layout: Arc<Layout>, task: MazeTask) -> Result<Self, EnvError> {
        let model = point_maze_model(&layout)?;
        Self::with_model(model, layout, task)
    }

    /// Builds the environment on an already compiled model of `layout` (shared by workers).
    pub fn with_model(
        model: Arc<Model>,
        layout: Arc<Layout>,
        task: MazeTask,
    ) -> Result<Self, EnvError> {
        if task.horizon == 0 {
            return Err(EnvError::Config(
                "maze task horizon must be at least 1".into(),
            ));
        }
        if task.success_radius.is_nan() || task.success_radius <= 0.0 {
            return Err(EnvError::Config(format!(
                "maze task success_radius must be positive, got {}",
                task.success_radius
            )));
        }
        let (rows, cols) = (layout.rows() as f64, layout.cols() as f64);
        Ok(PointMazeEnv {
            scene: PointMazeScene::new(model)?,
            layout,
            task,
            observation_space: BoxSpace::new(
                vec![-1.0, -1.0, -VELOCITY_LIMIT, -VELOCITY_LIMIT],
                vec![rows, cols, VELOCITY_LIMIT, VELOCITY_LIMIT],
            ),
            action_space: BoxSpace::uniform(2, -1.0, 1.0),
            rng: rng::stream(0, "maze-reset", 0),
            steps: 0,
            phase: Phase::NotReset,
        })
    }

    pub fn task(&self) -> &MazeTask {
        &self.task
    }

    /// Replaces the task; the next `reset` uses it.
    pub fn set_task(&mut self, task: MazeTask) {
        self.task = task;
        self.phase = Phase::NotReset;
    }

    pub fn layout(&self) -> &Arc<Layout> {
        &self.layout
    }

    pub fn scene(&self) -> &PointMazeScene {
        &self.scene
    }

    fn sample_start(&mut self) -> [f64; 2] {
        let base = match &self.task.start {
            Start::Point(p) => *p,
            Start::AnyFreeCell => {
                let cells = self.layout.free_cells();
                let (r, c) = cells[self.rng.random_range(0..cells.len())];
                [r as f64, c as f64]
            }
        };
        let n = self.task.start_noise;
        if n > 0.0 {
            [
                base[0] + self.rng.random_range(-n..n),
                base[1] + self.rng.random_range(-n..n),
            ]
        } else {
            base
        }
    }

    fn info(&self, distance: f64) -> Info {
        Info {
            success: distance <= self.task.success_radius,
            goal_distance: Some(distance),
            truncation: None,
            elapsed_steps: self.steps,
        }
    }
}

impl Env for PointMazeEnv {
    fn observation_space(&self) -> &BoxSpace {
        &self.observation_space
    }

    fn action_space(&self) -> &BoxSpace {
        &self.action_space
    }

    fn reset(&mut self, seed: Option<u64>) -> Result<(Vec<f64>, Info), EnvError> {
        if let Some(seed) = seed {
            self.rng = rng::stream(seed, "maze-reset", 0);
        }
        let pos = self.sample_start();
        let sd = self.task.velocity_noise;
        let vel = if sd > 0.0 {
            let normal = Normal::new(0.0, sd)
                .map_err(|e| EnvError::Config(format!("maze task velocity_noise {sd}: {e}")))?;
            [normal.sample(&mut self.rng), normal.sample(&mut self.rng)]
        } else {
            [0.0, 0.0]
        };
        self.scene.set_state(pos, vel)?;
        self.steps = 0;
        self.phase = Phase::Running;
        let distance = self.task.distance(&pos);
        Ok((self.scene.observation(), self.info(distance)))
    }

    fn step(&mut self, action: &[f64]) -> Result<Step, EnvError> {
        match self.phase {
            Phase::NotReset => return Err(EnvError::NotReset),
            Phase::Over => return Err(EnvError::EpisodeOver),
            Phase::Running => {}
        }
        check_action(&self.action_space, action)?;
        let mut truncation = None;
        match self.scene.step([action[0], action[1]]) {
            Ok(()) => {}
            Err(MujocoError::Warning { warning, .. }) if !warning.is_instability() => {
                truncation = Some(Truncation::Physics(warning.describe().to_string()));
            }
            Err(source) => {
                self.phase = Phase::Over;
                return Err(EnvError::Physics {
                    step: self.steps,
                    source,
                });
            }
        }
        self.steps += 1;
        let pos = self.scene.position();
        let distance = self.task.distance(&pos);
        let mut info = self.info(distance);
        let terminated = info.success && self.task.terminate_on_success;
        if truncation.is_none() && self.steps >= self.task.horizon && !terminated {
            truncation = Some(Truncation::TimeLimit);
        }
        let truncated = truncation.is_some();
        info.truncation = truncation;
        if terminated || truncated {
            self.phase = Phase::Over;
        }
        Ok(Step {
            obs: self.scene.observation(),
            reward: self.task.reward(distance),
            terminated,
            truncated,
            info,
        })
    }
}
