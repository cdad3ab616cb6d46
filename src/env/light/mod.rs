//! The lightweight point maze: a pure-Rust point mass with the same mass, damping, force
//! bound, velocity clip and integrator as D4RL's maze2d, and walls as axis-aligned squares
//! with a rigid, frictionless collision response.
//!
//! It is the kind of simulator many meta-RL codebases train on. It agrees with MuJoCo exactly
//! in open space (the same semi-implicit Euler with implicit damping); at walls it differs on
//! purpose (hard projection instead of MuJoCo's soft contact), which `simpl fidelity` measures.

use std::sync::Arc;

use serde::{Deserialize, Serialize};

use crate::env::EnvError;
use crate::env::maze::{
    Layout, MazeEnv, MazeTask, PARTICLE_OFFSET, PointMassPhysics, VELOCITY_LIMIT, WALL_HALF_SIZE,
};
use crate::mujoco::MujocoError;

/// Physical constants of the point mass (D4RL maze2d).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct LightParams {
    /// Sphere r 0.1 at density 1000: 4.18879 kg.
    pub mass: f64,
    /// Viscous damping per axis, in N·s/m (maze2d's joint damping).
    pub damping: f64,
    /// Integration step, in seconds.
    pub timestep: f64,
    /// Force per unit action (motor gear).
    pub gear: f64,
    /// Radius of the ball that collides with the walls, in metres.
    pub radius: f64,
    /// Integrate the damping implicitly, as MuJoCo's Euler integrator does; `false` makes it
    /// explicit (to measure the size of that choice).
    pub implicit_damping: bool,
    /// Clip the velocity to ±5 before every step, as D4RL does.
    pub clip_velocity: bool,
}

impl Default for LightParams {
    fn default() -> Self {
        LightParams {
            mass: 1000.0 * 4.0 / 3.0 * std::f64::consts::PI * 0.1f64.powi(3),
            damping: 1.0,
            timestep: 0.01,
            gear: 100.0,
            radius: 0.1,
            implicit_damping: true,
            clip_velocity: true,
        }
    }
}

/// The lightweight simulator's behaviour version: bump it whenever a change to its code (the
/// integrator, the wall response) changes trajectories, so that datasets recorded before are
/// refused as a changed MuJoCo model's are.
pub const LIGHT_SIM_VERSION: u32 = 1;

impl LightParams {
    /// A digest of the simulator, as `physics_digest` is of a MuJoCo model: `light-` and 16
    /// hex digits of the SHA-256 of [`LIGHT_SIM_VERSION`] and the parameters' JSON (datasets
    /// record it).
    pub fn digest(&self) -> String {
        let json = serde_json::to_vec(self).expect("parameters serialise");
        let hex = super::short_digest(&[&LIGHT_SIM_VERSION.to_le_bytes(), &json]);
        format!("light-{hex}")
    }
}

/// The point mass and the wall squares of one layout.
#[derive(Debug, Clone)]
pub struct LightPointScene {
    layout: Arc<Layout>,
    params: LightParams,
    pos: [f64; 2],
    vel: [f64; 2],
    in_contact: bool,
}

/// Wall cell (r, c) is the square centred at (r, c) − 0.2 in qpos coordinates (D4RL's offset).
fn wall_centre(r: i64, c: i64) -> [f64; 2] {
    [
        r as f64 + 1.0 - PARTICLE_OFFSET[0],
        c as f64 + 1.0 - PARTICLE_OFFSET[1],
    ]
}

impl LightPointScene {
    /// The point mass at the origin, at rest, in `layout`'s walls.
    pub fn new(layout: Arc<Layout>, params: LightParams) -> Self {
        LightPointScene {
            layout,
            params,
            pos: [0.0, 0.0],
            vel: [0.0, 0.0],
            in_contact: false,
        }
    }

    /// The physical constants the scene simulates.
    pub fn params(&self) -> &LightParams {
        &self.params
    }

    /// Pushes the ball out of every wall square it overlaps and removes the velocity
    /// component into the wall (a perfectly inelastic, frictionless contact).
    fn resolve_walls(&mut self) -> bool {
        let r = self.params.radius;
        let half = WALL_HALF_SIZE[0];
        // The cell containing the centre, in layout indices: qpos + 1 − PARTICLE_OFFSET rounds to it.
        let row = (self.pos[0] + 1.0 - PARTICLE_OFFSET[0]).round() as i64;
        let col = (self.pos[1] + 1.0 - PARTICLE_OFFSET[1]).round() as i64;
        let mut touched = false;
        for dr in -1..=1 {
            for dc in -1..=1 {
                let (wr, wc) = (row + dr, col + dc);
                if self.layout.is_free(wr, wc) {
                    continue;
                }
                let centre = wall_centre(wr, wc);
                let closest = [
                    self.pos[0].clamp(centre[0] - half, centre[0] + half),
                    self.pos[1].clamp(centre[1] - half, centre[1] + half),
                ];
                let d = [self.pos[0] - closest[0], self.pos[1] - closest[1]];
                let dist = d[0].hypot(d[1]);
                if dist >= r {
                    continue;
                }
                touched = true;
                let normal = if dist > 1e-12 {
                    [d[0] / dist, d[1] / dist]
                } else {
                    // Centre inside the square: leave along the axis of least penetration.
                    let px = half - (self.pos[0] - centre[0]).abs();
                    let py = half - (self.pos[1] - centre[1]).abs();
                    if px < py {
                        [(self.pos[0] - centre[0]).signum(), 0.0]
                    } else {
                        [0.0, (self.pos[1] - centre[1]).signum()]
                    }
                };
                let depth = if dist > 1e-12 { r - dist } else { r };
                self.pos[0] += normal[0] * depth;
                self.pos[1] += normal[1] * depth;
                let vn = self.vel[0] * normal[0] + self.vel[1] * normal[1];
                if vn < 0.0 {
                    self.vel[0] -= vn * normal[0];
                    self.vel[1] -= vn * normal[1];
                }
            }
        }
        touched
    }
}

impl PointMassPhysics for LightPointScene {
    fn position(&self) -> [f64; 2] {
        self.pos
    }

    fn velocity(&self) -> [f64; 2] {
        self.vel
    }

    fn set_state(&mut self, pos: [f64; 2], vel: [f64; 2]) -> Result<(), MujocoError> {
        self.pos = pos;
        self.vel = vel;
        self.in_contact = self.resolve_walls();
        Ok(())
    }

    fn step(&mut self, action: [f64; 2]) -> Result<(), MujocoError> {
        let p = &self.params;
        let h = p.timestep;
        for (i, a) in action.iter().enumerate() {
            let v = if p.clip_velocity {
                self.vel[i].clamp(-VELOCITY_LIMIT, VELOCITY_LIMIT)
            } else {
                self.vel[i]
            };
            let force = p.gear * a.clamp(-1.0, 1.0);
            // Semi-implicit Euler: velocity first, then position with the new velocity.
            self.vel[i] = if p.implicit_damping {
                (p.mass * v + h * force) / (p.mass + h * p.damping)
            } else {
                v + h * (force - p.damping * v) / p.mass
            };
            self.pos[i] += h * self.vel[i];
        }
        self.in_contact = self.resolve_walls();
        Ok(())
    }

    fn touches_wall(&self) -> bool {
        self.in_contact
    }
}

/// The lightweight point maze: the same observation, action, task and reward as
/// `PointMazeEnv`.
pub type LightMazeEnv = MazeEnv<LightPointScene>;

impl MazeEnv<LightPointScene> {
    /// The lightweight point maze for `task` on `layout`; mass, timestep and radius must be
    /// positive.
    pub fn light(
        layout: Arc<Layout>,
        task: MazeTask,
        params: LightParams,
    ) -> Result<Self, EnvError> {
        for (field, v) in [
            ("mass", params.mass),
            ("timestep", params.timestep),
            ("radius", params.radius),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(EnvError::Config(format!(
                    "light simulator parameter {field} must be positive, got {v}"
                )));
            }
        }
        let scene = LightPointScene::new(layout.clone(), params);
        MazeEnv::from_physics(scene, layout, task)
    }
}
