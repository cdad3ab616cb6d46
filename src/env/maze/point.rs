//! The point maze on MuJoCo: D4RL maze2d physics.

use std::sync::Arc;

use super::env::{MazeEnv, PointMassPhysics, VELOCITY_LIMIT};
use super::layout::Layout;
use super::task::MazeTask;
use super::walls::{WALL_MARKER, WallGeometry, wall_geoms};
use crate::env::EnvError;
use crate::mujoco::{Data, Model, MujocoError, ObjKind};

/// The MJCF template (walls are generated per layout).
pub const TEMPLATE: &str = include_str!("../../../mjcf/pointmaze/pointmaze.xml");

/// World offset of the particle body: world = qpos + offset.
pub const PARTICLE_OFFSET: [f64; 2] = [1.2, 1.2];
/// Wall boxes are 1 × 1 cells, 0.4 high.
pub const WALL_HALF_SIZE: [f64; 3] = [0.5, 0.5, 0.2];

/// The MJCF for a layout: the template with one box per wall cell.
pub fn point_maze_xml(layout: &Layout) -> String {
    point_maze_xml_with(layout, WallGeometry::Cells)
}

/// The MJCF for a layout with its walls built as `geometry` says.
pub fn point_maze_xml_with(layout: &Layout, geometry: WallGeometry) -> String {
    let centre = |r: usize, c: usize| [r as f64 + 1.0, c as f64 + 1.0, 0.0];
    let walls = wall_geoms(
        layout,
        WALL_HALF_SIZE,
        centre,
        r#"conaffinity="1""#,
        geometry,
    );
    TEMPLATE.replace(WALL_MARKER, &walls)
}

/// Compiles the point maze of a layout (through the VFS; no file is written).
pub fn point_maze_model(layout: &Layout) -> Result<Arc<Model>, MujocoError> {
    point_maze_model_with(layout, WallGeometry::Cells)
}

/// Compiles the point maze of a layout with its walls built as `geometry` says.
pub fn point_maze_model_with(
    layout: &Layout,
    geometry: WallGeometry,
) -> Result<Arc<Model>, MujocoError> {
    let name = format!("pointmaze[{}].xml", layout.name());
    Model::from_xml_str_with_assets(&name, &point_maze_xml_with(layout, geometry), &[])
        .map(Arc::new)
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
    /// The point-maze physics on a compiled point-maze model, resolving the joint, actuator and
    /// geom names.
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

    /// The simulation state.
    pub fn data(&self) -> &Data {
        &self.data
    }
}

impl PointMassPhysics for PointMazeScene {
    fn position(&self) -> [f64; 2] {
        let q = self.data.qpos();
        [q[self.ids.qpos_x], q[self.ids.qpos_y]]
    }

    fn velocity(&self) -> [f64; 2] {
        let v = self.data.qvel();
        [v[self.ids.dof_x], v[self.ids.dof_y]]
    }

    fn set_state(&mut self, pos: [f64; 2], vel: [f64; 2]) -> Result<(), MujocoError> {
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
    fn step(&mut self, action: [f64; 2]) -> Result<(), MujocoError> {
        let ids = self.ids;
        let v = self.data.qvel_mut();
        v[ids.dof_x] = v[ids.dof_x].clamp(-VELOCITY_LIMIT, VELOCITY_LIMIT);
        v[ids.dof_y] = v[ids.dof_y].clamp(-VELOCITY_LIMIT, VELOCITY_LIMIT);
        let u = self.data.ctrl_mut();
        u[ids.motor_x] = action[0].clamp(-1.0, 1.0);
        u[ids.motor_y] = action[1].clamp(-1.0, 1.0);
        self.data.step()
    }

    /// Any contact of the particle other than the ground.
    fn touches_wall(&self) -> bool {
        let (ground, p) = (self.ids.ground_geom, self.ids.particle_geom);
        self.data
            .contacts()
            .any(|c| (c.geom1 == p || c.geom2 == p) && c.geom1 != ground && c.geom2 != ground)
    }
}

/// The point maze on MuJoCo: observation [x, y, vx, vy], action 2-d in [−1, 1].
pub type PointMazeEnv = MazeEnv<PointMazeScene>;

impl MazeEnv<PointMazeScene> {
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
        MazeEnv::from_physics(PointMazeScene::new(model)?, layout, task)
    }
}
