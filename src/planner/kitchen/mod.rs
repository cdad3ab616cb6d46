//! Teleop-style kitchen scripts: per subtask, task-space waypoints for the end effector
//! (approach, engage, move along the object's path, release, retreat), timed with
//! minimum-jerk profiles near contact and speed-up/cruise/slow-down ones in free space, and
//! perturbed the way a human operator varies: per-trajectory speed,
//! randomised grasp offsets and approach directions, short pauses, occasional overshoot and
//! correction, and band-limited tremor. The differential IK turns each step's desired pose
//! into a joint-velocity plan, and the plan into D4RL velocity actions.

mod contact;
mod doors;
mod kettle;
mod motion;

use std::collections::BTreeMap;
use std::f64::consts::TAU;

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3, Vector6};
use rand::Rng as _;
use serde::{Deserialize, Serialize};

use super::ik::{DiffIk, IkError, IkStep};
use crate::config::InvalidField;
use crate::env::kitchen::{ACTION_SCALE, CONTROL_DT, KitchenScene, ROBOT_DOFS, Subtask};
use crate::mujoco::ObjKind;
use crate::rng::Rng;
use motion::{Builder, Move, Path, Wrist};

const ARM: usize = 7;
const OPEN: f64 = 0.04;
/// A door move counts as finished once its door is within this of the nominal end (rad).
const DOOR_TOLERANCE: f64 = 0.08;
/// Wrist-roll room kept from joint 7's limits when a script plans a roll (rad).
const WRIST_MARGIN: f64 = 0.15;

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
    /// Nominal mean end-effector speed (m/s) and rotation speed (rad/s) of a move near
    /// contact; free moves (to the pre-approach point, retreats, back to the start
    /// posture), far from contact, are `free_speed` times faster.
    pub linear_speed: f64,
    pub angular_speed: f64,
    pub free_speed: f64,
    /// Free moves speed up over this fraction of their time, cruise, and slow down over as
    /// much, at the peak speed a minimum-jerk move of the same mean speed would reach (0:
    /// minimum jerk instead; at most 0.5).
    pub free_ramp: f64,
    /// Speed factor of the moves near or in contact (engaging, carrying, turning, pulling),
    /// on top of each move's own slow-down.
    pub contact_speed: f64,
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
    /// Largest joint lag (rad) of the real arm behind the plan, in a careful move (engaging,
    /// carrying, pulling a door), before the operator waits: the script's clock stops until
    /// the arm catches up, so the hand reaches the handle where the plan thinks it is and a
    /// servo lagging under load does not pull the plan off it. Free moves lag more,
    /// harmlessly, and are not held; their lag is waited out when the next careful move
    /// begins.
    pub wait_lag: f64,
    /// Largest joint lag (rad) with which a careful move that follows a free move may begin
    /// (held up to `max_wait` steps too): a fast free move ends
    /// with the real arm behind the plan, and an engage that starts then sweeps the hand
    /// sideways into the handle or lever (the light switch after a knob was pushed the
    /// wrong way so).
    pub settle_lag: f64,
    /// Most steps one move waits for the arm (either lag above) before the script goes on
    /// regardless.
    pub max_wait: usize,
    /// Steps (range, sampled per script) the operator keeps turning, pulling or pushing
    /// after the subtask is done before letting go (a reaction time of 0.16-0.4 s at
    /// 12.5 Hz); the rest of that stroke is skipped.
    pub follow_through: [usize; 2],
}

impl Default for TeleopStyle {
    fn default() -> Self {
        TeleopStyle {
            speed: [0.8, 1.25],
            linear_speed: 0.25,
            angular_speed: 0.9,
            free_speed: 1.8,
            free_ramp: 0.3,
            contact_speed: 1.0,
            tremor: 0.0015,
            tremor_band: [0.7, 3.0],
            correction_probability: 0.2,
            correction_size: 0.02,
            max_pause: 1,
            lag_compensation: 0.7,
            integral_gain: 0.3,
            integral_limit: 0.06,
            velocity_fraction: 0.7,
            wait_lag: 0.2,
            settle_lag: 0.05,
            max_wait: 8,
            follow_through: [2, 5],
        }
    }
}

impl TeleopStyle {
    /// The first field out of range, named.
    pub fn validate(&self) -> Result<(), InvalidField> {
        let range = |name: &str, [lo, hi]: [f64; 2]| {
            if lo.is_finite() && hi.is_finite() && 0.0 < lo && lo <= hi {
                Ok(())
            } else {
                Err(InvalidField::new(
                    name,
                    format!("needs 0 < low <= high, found [{lo}, {hi}]"),
                ))
            }
        };
        range("speed", self.speed)?;
        range("tremor_band", self.tremor_band)?;
        // (field, value, whether it must be above zero rather than at least zero)
        let bounded = [
            ("linear_speed", self.linear_speed, true),
            ("angular_speed", self.angular_speed, true),
            ("free_speed", self.free_speed, true),
            ("contact_speed", self.contact_speed, true),
            ("velocity_fraction", self.velocity_fraction, true),
            ("wait_lag", self.wait_lag, true),
            ("settle_lag", self.settle_lag, true),
            ("tremor", self.tremor, false),
            ("correction_size", self.correction_size, false),
            ("lag_compensation", self.lag_compensation, false),
            ("integral_gain", self.integral_gain, false),
            ("integral_limit", self.integral_limit, false),
        ];
        for (name, v, strict) in bounded {
            if !v.is_finite() || v < 0.0 || (strict && v == 0.0) {
                let need = if strict {
                    "positive"
                } else {
                    "finite and >= 0"
                };
                return Err(InvalidField::new(
                    name,
                    format!("must be {need}, found {v}"),
                ));
            }
        }
        if !(0.0..=1.0).contains(&self.correction_probability) {
            return Err(InvalidField::new(
                "correction_probability",
                format!("must be in [0, 1], found {}", self.correction_probability),
            ));
        }
        if self.velocity_fraction > 1.0 {
            return Err(InvalidField::new(
                "velocity_fraction",
                format!(
                    "must be at most 1 (the Panda limits), found {}",
                    self.velocity_fraction
                ),
            ));
        }
        if !(0.0..=0.5).contains(&self.free_ramp) {
            return Err(InvalidField::new(
                "free_ramp",
                format!(
                    "must be in [0, 0.5] (0: minimum jerk), found {}",
                    self.free_ramp
                ),
            ));
        }
        let [lo, hi] = self.follow_through;
        if lo > hi {
            return Err(InvalidField::new(
                "follow_through",
                format!("need low <= high, found [{lo}, {hi}]"),
            ));
        }
        Ok(())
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
    pub action: [f64; ROBOT_DOFS],
    pub ik: IkStep,
    /// Index (in the order) of the subtask being worked on.
    pub subtask: usize,
    /// True on the last step of that subtask's script.
    pub script_end: bool,
    /// True on the steps of the stroke that does the subtask (the knob turn, the door
    /// pull, the push), and on the step the operator, seeing the subtask done, let go of
    /// the stroke early.
    pub stroke: bool,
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
