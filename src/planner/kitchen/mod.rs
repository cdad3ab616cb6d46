//! Teleop-style kitchen scripts: per subtask, task-space waypoints for the end effector
//! (approach, engage, move along the object's path, release, retreat), timed with
//! minimum-jerk profiles near contact and speed-up/cruise/slow-down ones in free space, and
//! perturbed the way a human operator varies: per-trajectory speed,
//! randomised grasp offsets and approach directions, short pauses, occasional overshoot and
//! correction, and band-limited tremor. The differential IK turns each step's desired pose
//! into a joint-velocity plan, and the plan into D4RL velocity actions.

mod builder;
mod contact;
mod doors;
mod kettle;
mod motion;
mod style;

use std::collections::BTreeMap;
use std::f64::consts::TAU;

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3, Vector6};
use rand::Rng as _;

use super::ik::{DiffIk, IkError, IkStep};
use crate::env::kitchen::{ACTION_SCALE, CONTROL_DT, KitchenScene, ROBOT_DOFS, Subtask};
use crate::mujoco::ObjKind;
use crate::rng::Rng;
use builder::{Builder, Wrist};
use motion::{Move, Path};
pub use style::TeleopStyle;

const ARM: usize = 7;
const OPEN: f64 = 0.04;
/// A door move counts as finished once its door is within this of the nominal end (rad).
const DOOR_TOLERANCE: f64 = 0.08;
/// Wrist-roll room kept from joint 7's limits when a script plans a roll (rad).
const WRIST_MARGIN: f64 = 0.15;

/// Why the teleop could not produce an action.
#[derive(Debug, thiserror::Error)]
pub enum PlanError {
    /// The differential IK failed on a step.
    #[error(transparent)]
    Ik(#[from] IkError),
    /// The kitchen model lacks a body a script needs; the message names it.
    #[error("kitchen model lacks {0}")]
    Model(String),
}

/// Where the objects are now (sites, hinge anchors, door orientations).
struct Geometry<'a> {
    scene: &'a KitchenScene,
}

impl Geometry<'_> {
    fn site(&self, s: Subtask) -> Vector3<f64> {
        Vector3::from(self.scene.approach_site(s))
    }
    fn qpos(&self, index: usize) -> f64 {
        self.scene.qpos()[index]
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

/// The waypoints of one stage of a subtask from the current pose; returns whether another
/// stage follows (planned from the state the arm and the object are in when this one ends).
fn subtask_script(
    subtask: Subtask,
    stage: usize,
    geo: &Geometry,
    b: &mut Builder,
) -> Result<bool, PlanError> {
    match subtask {
        Subtask::BottomBurner | Subtask::TopBurner => contact::knob(subtask, geo, b),
        Subtask::LightSwitch => contact::light_switch(geo, b)?,
        Subtask::SlideCabinet => contact::slide(geo, b),
        Subtask::HingeCabinet => return doors::hinge(stage, geo, b),
        Subtask::Microwave => doors::microwave(geo, b)?,
        Subtask::Kettle => kettle::kettle(geo, b)?,
    }
    Ok(false)
}

/// One step of the teleop: the env action and the IK step that produced it.
#[derive(Debug, Clone)]
pub struct TeleopStep {
    /// The D4RL velocity action for the env: 7 arm and 2 finger entries in [−1, 1].
    pub action: [f64; ROBOT_DOFS],
    /// The IK step that planned the arm's part of the action.
    pub ik: IkStep,
    /// Index (in the order) of the subtask being worked on.
    pub subtask: usize,
    /// True on the last step of that subtask's script.
    pub script_end: bool,
    /// True on the steps of the stroke that does the subtask (the knob turn, the door
    /// pull, the push), and on the step the operator, seeing the subtask done, let go of
    /// the stroke early.
    pub stroke: bool,
    /// True on the step the operator, seeing the subtask done, let go of the stroke early.
    pub let_go: bool,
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
    /// Steps the current move has been held at its end waiting on its door.
    held: usize,
    /// Steps the current move has waited for the arm to catch up with the plan.
    waited: usize,
    /// Steps the current move has gone on since its subtask was seen done, and how many it
    /// may (sampled per script).
    done_for: usize,
    follow_through: usize,
    subtask: usize,
    /// Stage of the current subtask's script, and whether another stage follows it.
    stage: usize,
    more_stages: bool,
    clock: usize,
    last_target: Option<Vector3<f64>>,
    correction: Vector3<f64>,
    /// Steps spent per (subtask, kind of move; `wait` for the lagging arm, `hold` for a
    /// lagging door).
    budget: BTreeMap<(Subtask, &'static str), usize>,
    /// Kind of the move that ended last (across scripts).
    previous_kind: &'static str,
}

impl<'a> KitchenTeleop<'a> {
    /// An operator for `order` on this IK, with its per-trajectory speed and tremor drawn from
    /// `rng`.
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
            held: 0,
            waited: 0,
            done_for: 0,
            follow_through: 0,
            subtask: 0,
            stage: 0,
            more_stages: false,
            clock: 0,
            last_target: None,
            correction: Vector3::zeros(),
            budget: BTreeMap::new(),
            previous_kind: "pause",
        }
    }

    /// The per-trajectory speed factor drawn from `style.speed`.
    pub fn speed(&self) -> f64 {
        self.speed
    }

    /// Steps spent so far per subtask and kind of move (`free`, `careful`, `arc`, `door`,
    /// `home`, `flip`, `pause`, plus `wait` for the lagging arm and `hold` for a lagging door).
    pub fn time_budget(&self) -> &BTreeMap<(Subtask, &'static str), usize> {
        &self.budget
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
        let q = self.plan.unwrap_or(self.posture);
        let wrist = q[ARM - 1];
        let home = self.ik.chain.fk_world(&self.posture);
        let mut b = Builder {
            moves: Vec::new(),
            pos: pose.0,
            rot: pose.1,
            gripper: self.moves.last().map_or(OPEN, |m| m.gripper),
            speed: self.speed,
            style: &style,
            rng: &mut self.rng,
            q,
            home: (self.posture, home.translation.vector, home.rotation),
            wrist: Wrist {
                q: wrist,
                lower: self.ik.bounds[ARM - 1].lower + WRIST_MARGIN,
                upper: self.ik.bounds[ARM - 1].upper - WRIST_MARGIN,
            },
        };
        if self.subtask > 0 && self.stage == 0 {
            b.random_pause(0);
        }
        self.more_stages = subtask_script(
            self.order[self.subtask],
            self.stage,
            &Geometry { scene },
            &mut b,
        )?;
        let [lo, hi] = style.follow_through;
        self.follow_through = b.rng.random_range(lo..=hi);
        self.moves = b.moves;
        self.move_index = 0;
        self.move_step = 0;
        self.held = 0;
        self.done_for = 0;
        Ok(())
    }

    /// Ends the current move where its path is now (`pos`, `rot`), and carries the rest of
    /// the script (release, retreat) rigidly from the move's nominal end to there.
    fn let_go(&mut self, pos: Vector3<f64>, rot: UnitQuaternion<f64>) {
        let current = &self.moves[self.move_index];
        let (end_pos, end_rot) = current.end();
        let turn = rot * end_rot.inverse();
        let iso = Isometry3::from_parts(Translation3::from(pos - turn * end_pos), turn);
        self.move_step = current.steps;
        for m in &mut self.moves[self.move_index + 1..] {
            m.transform(&iso);
        }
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
        let tau = (self.move_step + 1) as f64 / m.steps as f64;
        let (pos, rot, posture) = match &m.path {
            Path::Joint { from, to, .. } => {
                let s = m.phase(tau);
                let mut q = [0.0; ARM];
                for i in 0..ARM {
                    q[i] = from[i] + (to[i] - from[i]) * s;
                }
                let pose = self.ik.chain.fk_world(&q);
                (pose.translation.vector, pose.rotation, q)
            }
            _ => {
                let (p, r) = m.at(tau, scene.qpos());
                (p, r, self.posture)
            }
        };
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
            Some(&posture),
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
        let subtask = self.subtask;
        let mut script_end = false;
        let current = &self.moves[self.move_index];
        let lag = (0..ARM)
            .map(|i| (q_plan[i] - observed[i]).abs())
            .fold(0.0, f64::max);
        let allowed = if self.move_step == 0 && matches!(self.previous_kind, "free" | "flip") {
            self.style.settle_lag
        } else {
            self.style.wait_lag
        };
        let kind = if current.patient && lag > allowed && self.waited < self.style.max_wait {
            self.waited += 1;
            "wait"
        } else if self.move_step + 1 >= current.steps
            && self.held < current.settle
            && current.door_lags(scene.qpos(), DOOR_TOLERANCE)
        {
            // The door is behind: keep pulling at the end of the arc a little longer.
            self.held += 1;
            "hold"
        } else {
            self.move_step += 1;
            current.kind
        };
        *self.budget.entry((self.order[subtask], kind)).or_insert(0) += 1;
        let mut let_go = false;
        let stroke = current.until_done;
        if current.until_done && self.order[subtask].is_done(scene.qpos()) {
            self.done_for += 1;
            if self.done_for > self.follow_through && self.move_step < current.steps {
                self.let_go(pos, rot);
                let_go = true;
            }
        }
        if self.move_step >= self.moves[self.move_index].steps {
            self.previous_kind = self.moves[self.move_index].kind;
            self.move_step = 0;
            self.held = 0;
            self.waited = 0;
            self.done_for = 0;
            self.move_index += 1;
            if self.move_index >= self.moves.len() {
                // Keep the last move so the next script starts with its gripper state.
                let last = self.moves.pop();
                self.moves.clear();
                if self.more_stages {
                    self.stage += 1;
                } else {
                    script_end = true;
                    self.subtask += 1;
                    self.stage = 0;
                }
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
            stroke,
            let_go,
        }))
    }
}
