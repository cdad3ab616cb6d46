//! Teleop-style kitchen scripts: per subtask, task-space waypoints for the end effector
//! (approach, engage, move along the object's path, release, retreat), timed with
//! minimum-jerk profiles and perturbed the way a human operator varies: per-trajectory speed,
//! randomised grasp offsets and approach directions, short pauses, occasional overshoot and
//! correction, and band-limited tremor. The differential IK turns each step's desired pose
//! into a joint-velocity plan, and the plan into D4RL velocity actions.

use std::f64::consts::TAU;

use nalgebra::{Matrix3, Rotation3, Unit, UnitQuaternion, Vector3, Vector6};
use rand::Rng as _;
use serde::{Deserialize, Serialize};

use super::ik::{DiffIk, IkError, IkStep};
use crate::env::kitchen::{ACTION_SCALE, CONTROL_DT, KitchenScene, ROBOT_DOFS, Subtask};
use crate::mujoco::ObjKind;
use crate::rng::Rng;

const ARM: usize = 7;
const OPEN: f64 = 0.04;

#[derive(Debug, thiserror::Error)]
pub enum PlanError {
    #[error(transparent)]
    Ik(#[from] IkError),
    #[error("kitchen model lacks {0}")]
    Model(String),
}

/// How the simulated operator varies; every range is sampled per trajectory or per move.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TeleopStyle {
    /// Per-trajectory speed factor range (multiplies the nominal speeds).
    pub speed: [f64; 2],
    /// Nominal mean end-effector speed of a free move (m/s) and rotation speed (rad/s).
    pub linear_speed: f64,
    pub angular_speed: f64,
    /// Tremor amplitude per axis (m), from a few sinusoids in `tremor_band` (Hz).
    pub tremor: f64,
    pub tremor_band: [f64; 2],
    /// Probability of an overshoot-and-correct on an approach, and its size (m).
    pub correction_probability: f64,
    pub correction_size: f64,
    /// Longest pause (steps) after engaging, releasing and between subtasks.
    pub max_pause: usize,
    /// Fraction of the servo tracking error added back to the command: the servos lag and
    /// sag under gravity, and an operator watching the arm compensates.
    pub lag_compensation: f64,
    /// Integral gain (per step) on the real end effector's position error, and the largest
    /// correction it may build up (m): removes the steady gravity sag a joint-space plan
    /// cannot see, as an operator's eye does.
    pub integral_gain: f64,
    pub integral_limit: f64,
    /// Fraction of the Panda velocity limits the plan may use (an operator is not a robot
    /// at full speed; the env's action scale is also only 2 rad/s).
    pub velocity_fraction: f64,
}

impl Default for TeleopStyle {
    fn default() -> Self {
        TeleopStyle {
            speed: [0.8, 1.25],
            linear_speed: 0.25,
            angular_speed: 0.9,
            tremor: 0.0015,
            tremor_band: [0.7, 3.0],
            correction_probability: 0.3,
            correction_size: 0.02,
            max_pause: 3,
            lag_compensation: 0.3,
            integral_gain: 0.3,
            integral_limit: 0.06,
            velocity_fraction: 0.7,
        }
    }
}

/// How the position moves along one segment.
#[derive(Debug, Clone)]
enum Path {
    Line(Vector3<f64>, Vector3<f64>),
    /// Rotation of `from` about the axis through `center` by `angle · s`.
    Arc {
        center: Vector3<f64>,
        axis: Unit<Vector3<f64>>,
        from: Vector3<f64>,
        angle: f64,
    },
}

/// One minimum-jerk segment of a script.
#[derive(Debug, Clone)]
struct Move {
    path: Path,
    rot_from: UnitQuaternion<f64>,
    rot_to: UnitQuaternion<f64>,
    steps: usize,
    gripper: f64,
}

/// Minimum-jerk time scaling: zero velocity and acceleration at both ends, like a human
/// point-to-point reach (Flash & Hogan).
fn min_jerk(tau: f64) -> f64 {
    let t = tau.clamp(0.0, 1.0);
    t * t * t * (10.0 - 15.0 * t + 6.0 * t * t)
}

impl Move {
    fn at(&self, tau: f64) -> (Vector3<f64>, UnitQuaternion<f64>) {
        let s = min_jerk(tau);
        let pos = match &self.path {
            Path::Line(a, b) => a + (b - a) * s,
            Path::Arc {
                center,
                axis,
                from,
                angle,
            } => center + UnitQuaternion::from_axis_angle(axis, angle * s) * (from - center),
        };
        (pos, self.rot_from.slerp(&self.rot_to, s))
    }

    fn end(&self) -> (Vector3<f64>, UnitQuaternion<f64>) {
        self.at(1.0)
    }
}

/// End-effector frame with its z axis along `approach` and its y axis (the fingers' closing
/// direction) along `closing`; of the two frames that differ by a half turn about the
/// approach (the gripper is symmetric), the one nearer `current`.
fn frame(
    approach: Vector3<f64>,
    closing: Vector3<f64>,
    current: &UnitQuaternion<f64>,
) -> UnitQuaternion<f64> {
    let z = approach.normalize();
    let y = (closing - z * z.dot(&closing)).normalize();
    let x = y.cross(&z);
    let r = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(
        Matrix3::from_columns(&[x, y, z]),
    ));
    let flipped = r * UnitQuaternion::from_axis_angle(&Vector3::z_axis(), std::f64::consts::PI);
    if r.angle_to(current) <= flipped.angle_to(current) {
        r
    } else {
        flipped
    }
}

fn jit(rng: &mut Rng, half: f64) -> f64 {
    rng.random_range(-half..=half)
}

/// Builds a script move by move, each starting where the previous one ends.
struct Builder<'a> {
    moves: Vec<Move>,
    pos: Vector3<f64>,
    rot: UnitQuaternion<f64>,
    gripper: f64,
    speed: f64,
    style: &'a TeleopStyle,
    rng: &'a mut Rng,
}

impl Builder<'_> {
    fn steps_for(&mut self, distance: f64, angle: f64) -> usize {
        let jitter = self.rng.random_range(0.9..1.1);
        let v = self.style.linear_speed * self.speed * jitter;
        let w = self.style.angular_speed * self.speed * jitter;
        let t = (distance / v).max(angle / w);
        ((t / CONTROL_DT).ceil() as usize).max(3)
    }

    fn push(&mut self, path: Path, rot_to: UnitQuaternion<f64>, steps: usize, gripper: f64) {
        let m = Move {
            path,
            rot_from: self.rot,
            rot_to,
            steps,
            gripper,
        };
        (self.pos, self.rot) = m.end();
        self.gripper = gripper;
        self.moves.push(m);
    }

    fn line(&mut self, to: Vector3<f64>, rot: UnitQuaternion<f64>, gripper: f64) {
        let steps = self.steps_for((to - self.pos).norm(), self.rot.angle_to(&rot));
        self.push(Path::Line(self.pos, to), rot, steps, gripper);
    }

    /// A line slowed by `slow` (engaging, carrying: an operator is careful there).
    fn careful(&mut self, to: Vector3<f64>, rot: UnitQuaternion<f64>, gripper: f64, slow: f64) {
        let steps = self.steps_for((to - self.pos).norm(), self.rot.angle_to(&rot));
        let steps = (steps as f64 * slow).ceil() as usize;
        self.push(Path::Line(self.pos, to), rot, steps, gripper);
    }

    /// Moves along an arc about `axis` through `center`, turning the hand by `follow` of
    /// the arc's angle.
    fn arc(
        &mut self,
        center: Vector3<f64>,
        axis: Vector3<f64>,
        angle: f64,
        follow: f64,
        slow: f64,
    ) {
        let axis = Unit::new_normalize(axis);
        let radius = (self.pos - center).cross(&axis).norm();
        let rot_to = UnitQuaternion::from_axis_angle(&axis, angle * follow) * self.rot;
        let steps = self.steps_for(radius * angle.abs(), (angle * follow).abs());
        let steps = (steps as f64 * slow).ceil() as usize;
        let path = Path::Arc {
            center,
            axis,
            from: self.pos,
            angle,
        };
        let gripper = self.gripper;
        self.push(path, rot_to, steps, gripper);
    }

    fn pause(&mut self, steps: usize, gripper: f64) {
        if steps > 0 {
            let (pos, rot) = (self.pos, self.rot);
            self.push(Path::Line(pos, pos), rot, steps, gripper);
        }
    }

    fn random_pause(&mut self, min: usize) {
        let steps = min + self.rng.random_range(0..=self.style.max_pause);
        let g = self.gripper;
        self.pause(steps, g);
    }

    /// Free move to `pre`, then the engage point, sometimes overshooting first and
    /// correcting, as an operator does when lining up with a handle.
    fn approach(
        &mut self,
        pre: Vector3<f64>,
        engage: Vector3<f64>,
        rot: UnitQuaternion<f64>,
        gripper: f64,
    ) {
        self.line(pre, rot, gripper);
        if self.rng.random_bool(self.style.correction_probability) {
            let dir = Vector3::new(jit(self.rng, 1.0), jit(self.rng, 1.0), jit(self.rng, 1.0));
            let dir = dir - (engage - pre).normalize() * dir.dot(&(engage - pre).normalize());
            let off =
                dir.normalize() * self.style.correction_size * self.rng.random_range(0.5..1.0);
            let near = pre + (engage - pre) * 0.6 + off;
            self.careful(near, rot, gripper, 1.0);
            self.random_pause(1);
        }
        self.careful(engage, rot, gripper, 1.6);
    }
}

/// Where the objects are now (sites, hinge anchors, door orientations).
struct Geometry<'a> {
    scene: &'a KitchenScene,
}

impl Geometry<'_> {
    fn site(&self, s: Subtask) -> Vector3<f64> {
        Vector3::from(self.scene.approach_site(s))
    }
    fn body(&self, name: &str) -> Result<(Vector3<f64>, UnitQuaternion<f64>), PlanError> {
        let id = self
            .scene
            .data
            .model()
            .id(ObjKind::Body, name)
            .map_err(|_| PlanError::Model(format!("body {name}")))?;
        let [w, x, y, z] = self.scene.data.xquat()[id];
        Ok((
            Vector3::from(self.scene.data.xpos()[id]),
            UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(w, x, y, z)),
        ))
    }
}

/// The waypoints of one subtask from the current pose.
fn subtask_script(subtask: Subtask, geo: &Geometry, b: &mut Builder) -> Result<(), PlanError> {
    let (x, y, z) = (Vector3::x(), Vector3::y(), Vector3::z());
    match subtask {
        Subtask::BottomBurner | Subtask::TopBurner => {
            // Straddle the knob's vertical grip bar, then twist about the knob axis (+y).
            let p = geo.site(subtask);
            let rot = frame(y, x, &b.rot);
            let engage = p + Vector3::new(
                jit(b.rng, 0.003),
                -0.018 + jit(b.rng, 0.003),
                jit(b.rng, 0.008),
            );
            let pre = engage
                + Vector3::new(
                    jit(b.rng, 0.02),
                    -b.rng.random_range(0.10..0.15),
                    jit(b.rng, 0.02),
                );
            b.approach(pre, engage, rot, 0.035);
            b.pause(5, 0.0);
            let angle = b.rng.random_range(1.3..1.45);
            b.arc(engage, y, angle, 1.0, 1.8);
            b.random_pause(0);
            b.pause(4, 0.035);
            let back = b.pos - y * b.rng.random_range(0.08..0.12);
            let r = b.rot;
            b.line(back, r, 0.035);
        }
        Subtask::LightSwitch => {
            // Push the lever's tip sideways around the switch hinge (−z turns it on).
            let (anchor, _) = geo.body("lightswitchroot")?;
            let tip = geo.site(subtask);
            let r = Vector3::new(tip.x - anchor.x, tip.y - anchor.y, 0.0);
            let motion = Vector3::new(r.y, -r.x, 0.0).normalize();
            let contact = tip - motion * (0.047 + jit(b.rng, 0.004)) + z * jit(b.rng, 0.01);
            let rot = frame(y, z, &b.rot);
            let pre = contact
                + Vector3::new(
                    0.02 + jit(b.rng, 0.01),
                    -b.rng.random_range(0.10..0.14),
                    jit(b.rng, 0.02),
                );
            b.approach(pre, contact, rot, 0.0);
            b.random_pause(0);
            let angle = -b.rng.random_range(0.62..0.72);
            b.arc(
                Vector3::new(anchor.x, anchor.y, contact.z),
                z,
                angle,
                0.0,
                1.5,
            );
            b.random_pause(0);
            let back = b.pos - y * b.rng.random_range(0.08..0.12);
            b.line(back, rot, 0.0);
        }
        Subtask::SlideCabinet => {
            // Push the vertical handle along +x.
            let p = geo.site(subtask);
            let contact = p - x * (0.047 + jit(b.rng, 0.004)) + z * jit(b.rng, 0.05);
            let rot = frame(y, z, &b.rot);
            let pre = contact
                + Vector3::new(
                    -0.02 + jit(b.rng, 0.01),
                    -b.rng.random_range(0.10..0.14),
                    jit(b.rng, 0.02),
                );
            b.approach(pre, contact, rot, 0.0);
            b.random_pause(0);
            let to = contact + x * b.rng.random_range(0.28..0.34);
            b.careful(to, rot, 0.0, 1.5);
            b.random_pause(0);
            let back = b.pos - y * b.rng.random_range(0.08..0.12);
            b.line(back, rot, 0.0);
        }
        Subtask::HingeCabinet | Subtask::Microwave => {
            // Grasp the vertical handle (fingers closing along the door), pull it round the
            // hinge. The approach tilts toward the shoulder for reach; a cylinder held
            // between flat pads may turn in the grasp, so the hand need not follow the door
            // fully.
            let (body, range, tilt, follow) = if subtask == Subtask::HingeCabinet {
                ("hingerightdoor", (1.30, 1.42), 1.0, (0.9, 1.0))
            } else {
                ("microdoorroot", (-0.92, -0.80), -1.0, (0.3, 0.6))
            };
            let (anchor, door) = geo.body(body)?;
            let handle = geo.site(subtask);
            let inward = door * y;
            let phi: f64 = b.rng.random_range(0.25..0.45);
            let approach = inward * phi.cos() + z * tilt * phi.sin();
            let rot = frame(approach, door * x, &b.rot);
            let engage = handle + z * jit(b.rng, 0.03) + approach * jit(b.rng, 0.005);
            let side = (door * x) * jit(b.rng, 0.03);
            let pre = engage - approach * b.rng.random_range(0.10..0.14) + side;
            b.approach(pre, engage, rot, OPEN);
            b.pause(6, 0.0);
            let angle = b.rng.random_range(range.0..range.1);
            let follow = b.rng.random_range(follow.0..follow.1);
            b.arc(
                Vector3::new(anchor.x, anchor.y, engage.z),
                z,
                angle,
                follow,
                2.2,
            );
            b.random_pause(0);
            b.pause(5, OPEN);
            let out = b.rot * Vector3::z();
            let back = b.pos - out * b.rng.random_range(0.08..0.12);
            let r = b.rot;
            b.line(back, r, OPEN);
        }
        Subtask::Kettle => {
            // Grasp the top handle from above and in front, lift, carry to the back-left
            // burner, set down, release.
            let handle = geo.site(subtask);
            let (body, kq) = geo.body("kettle")?;
            let along = kq * x;
            let phi: f64 = b.rng.random_range(0.2..0.45);
            let approach = y * phi.sin() - z * phi.cos();
            let rot = frame(approach, along.cross(&approach), &b.rot);
            let engage =
                handle + along * jit(b.rng, 0.015) + approach * (0.005 + jit(b.rng, 0.004));
            let pre = engage - approach * b.rng.random_range(0.10..0.14) + x * jit(b.rng, 0.02);
            b.approach(pre, engage, rot, OPEN);
            b.pause(7, 0.0);
            let lift = z * b.rng.random_range(0.07..0.10);
            b.careful(engage + lift, rot, 0.0, 1.5);
            let goal = Vector3::new(-0.23 + jit(b.rng, 0.02), 0.70 + jit(b.rng, 0.03), body.z);
            let place = engage + (goal - body);
            b.careful(place + lift, rot, 0.0, 1.4);
            b.careful(place + z * 0.01, rot, 0.0, 1.6);
            b.pause(6, OPEN);
            let up = b.pos - approach * b.rng.random_range(0.10..0.13);
            b.line(up, rot, OPEN);
        }
    }
    Ok(())
}

/// One step of the teleop: the env action and the IK step that produced it.
#[derive(Debug, Clone)]
pub struct TeleopStep {
    pub action: [f64; ROBOT_DOFS],
    pub ik: IkStep,
    /// Index (in the order) of the subtask being worked on.
    pub subtask: usize,
    /// True on the last step of that subtask's script.
    pub script_end: bool,
}

/// A simulated operator working through an order of subtasks.
pub struct KitchenTeleop<'a> {
    ik: &'a DiffIk,
    style: TeleopStyle,
    order: Vec<Subtask>,
    rng: Rng,
    speed: f64,
    tremor: Vec<[f64; 3]>,
    plan: Option<[f64; ARM]>,
    posture: [f64; ARM],
    moves: Vec<Move>,
    move_index: usize,
    move_step: usize,
    subtask: usize,
    clock: usize,
    last_target: Option<Vector3<f64>>,
    correction: Vector3<f64>,
}

impl<'a> KitchenTeleop<'a> {
    pub fn new(ik: &'a DiffIk, order: Vec<Subtask>, style: TeleopStyle, mut rng: Rng) -> Self {
        let speed = rng.random_range(style.speed[0]..=style.speed[1]);
        // Per axis, three sinusoids: (frequency, phase, amplitude) rows.
        let tremor = (0..9)
            .map(|_| {
                [
                    rng.random_range(style.tremor_band[0]..=style.tremor_band[1]),
                    rng.random_range(0.0..TAU),
                    style.tremor * rng.random_range(0.3..1.0) / 3f64.sqrt(),
                ]
            })
            .collect();
        KitchenTeleop {
            ik,
            style,
            order,
            rng,
            speed,
            tremor,
            plan: None,
            posture: [0.0; ARM],
            moves: Vec::new(),
            move_index: 0,
            move_step: 0,
            subtask: 0,
            clock: 0,
            last_target: None,
            correction: Vector3::zeros(),
        }
    }

    pub fn speed(&self) -> f64 {
        self.speed
    }

    fn tremor_at(&self, t: f64) -> Vector3<f64> {
        let mut v = Vector3::zeros();
        for (k, [f, phase, a]) in self.tremor.iter().enumerate() {
            v[k / 3] += a * (TAU * f * t + phase).sin();
        }
        v
    }

    fn build_script(
        &mut self,
        scene: &KitchenScene,
        pose: (Vector3<f64>, UnitQuaternion<f64>),
    ) -> Result<(), PlanError> {
        let style = self.style.clone();
        let mut b = Builder {
            moves: Vec::new(),
            pos: pose.0,
            rot: pose.1,
            gripper: self.moves.last().map_or(OPEN, |m| m.gripper),
            speed: self.speed,
            style: &style,
            rng: &mut self.rng,
        };
        if self.subtask > 0 {
            b.random_pause(0);
        }
        subtask_script(self.order[self.subtask], &Geometry { scene }, &mut b)?;
        self.moves = b.moves;
        self.move_index = 0;
        self.move_step = 0;
        Ok(())
    }

    /// The next action, or `None` once every subtask's script has run.
    pub fn act(
        &mut self,
        scene: &KitchenScene,
        observed: &[f64],
    ) -> Result<Option<TeleopStep>, PlanError> {
        let q_plan = *self.plan.get_or_insert_with(|| {
            let mut q = [0.0; ARM];
            q.copy_from_slice(&scene.robot_qpos()[..ARM]);
            q
        });
        if self.clock == 0 {
            self.posture = q_plan;
        }
        if self.subtask >= self.order.len() {
            return Ok(None);
        }
        if self.moves.is_empty() {
            let pose = self.ik.chain.fk_world(&q_plan);
            self.build_script(scene, (pose.translation.vector, pose.rotation))?;
        }
        let m = &self.moves[self.move_index];
        let (pos, rot) = m.at((self.move_step + 1) as f64 / m.steps as f64);
        let gripper = m.gripper;
        if let Some(last) = self.last_target {
            let error = last - Vector3::from(scene.end_effector());
            self.correction += error * self.style.integral_gain;
            let n = self.correction.norm();
            if n > self.style.integral_limit {
                self.correction *= self.style.integral_limit / n;
            }
        }
        let target = pos + self.tremor_at((self.clock + 1) as f64 * CONTROL_DT);
        self.last_target = Some(target);
        let target = target + self.correction;
        let now = self.ik.chain.fk_world(&q_plan);
        let lin = (target - now.translation.vector) / CONTROL_DT;
        let ang = (rot * now.rotation.inverse()).scaled_axis() / CONTROL_DT;
        let twist = Vector6::new(lin.x, lin.y, lin.z, ang.x, ang.y, ang.z);
        let step = self.ik.solve(
            &q_plan,
            &twist,
            CONTROL_DT,
            Some(&self.posture),
            self.style.velocity_fraction,
        )?;
        let next = step.q_next();
        let mut action = [0.0; ROBOT_DOFS];
        let c = self.style.lag_compensation;
        for i in 0..ARM {
            let cmd = next[i] + c * (q_plan[i] - observed[i]);
            action[i] = ((cmd - observed[i]) / (ACTION_SCALE * CONTROL_DT)).clamp(-1.0, 1.0);
        }
        for (i, a) in action.iter_mut().enumerate().skip(ARM) {
            *a = ((gripper - observed[i]) / (ACTION_SCALE * CONTROL_DT)).clamp(-1.0, 1.0);
        }
        let mut planned = [0.0; ARM];
        planned.copy_from_slice(&next);
        self.plan = Some(planned);
        self.clock += 1;
        self.move_step += 1;
        let subtask = self.subtask;
        let mut script_end = false;
        if self.move_step >= self.moves[self.move_index].steps {
            self.move_step = 0;
            self.move_index += 1;
            if self.move_index >= self.moves.len() {
                script_end = true;
                self.subtask += 1;
                // Keep the last move so the next script starts with its gripper state.
                let last = self.moves.pop();
                self.moves.clear();
                if self.subtask < self.order.len() {
                    let pose = self.ik.chain.fk_world(&planned);
                    self.moves.extend(last);
                    self.build_script(scene, (pose.translation.vector, pose.rotation))?;
                }
            }
        }
        Ok(Some(TeleopStep {
            action,
            ik: step,
            subtask,
            script_end,
        }))
    }
}
