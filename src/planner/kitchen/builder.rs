//! The builder that chains motion primitives into a subtask script, move by move, with
//! teleop-style timing: per-move speed jitter, careful moves near contact, cruising free moves,
//! pauses, and the occasional overshoot and correction on an approach.

use nalgebra::{Unit, UnitQuaternion, Vector3};
use rand::Rng as _;

use super::TeleopStyle;
use super::motion::{MIN_JERK_PEAK, Move, Path, jit};
use crate::env::kitchen::CONTROL_DT;
use crate::rng::Rng;

/// Builds a script move by move, each starting where the previous one ends.
pub(super) struct Builder<'a> {
    pub(super) moves: Vec<Move>,
    pub(super) pos: Vector3<f64>,
    pub(super) rot: UnitQuaternion<f64>,
    pub(super) gripper: f64,
    pub(super) speed: f64,
    pub(super) style: &'a TeleopStyle,
    pub(super) rng: &'a mut Rng,
    /// The plan's joints when the script is built, and the start posture with its pose.
    pub(super) q: [f64; 7],
    pub(super) home: ([f64; 7], Vector3<f64>, UnitQuaternion<f64>),
    /// The plan's wrist roll (joint 7) when the script is built, and its limits: a script
    /// that rolls the hand far about its approach axis picks the gripper's half-turn
    /// symmetric frame that leaves the roll room.
    pub(super) wrist: Wrist,
}

#[derive(Debug, Clone, Copy)]
pub(super) struct Wrist {
    pub(super) q: f64,
    pub(super) lower: f64,
    pub(super) upper: f64,
}

impl Builder<'_> {
    /// Relabels the last move for the time budget.
    pub(super) fn kind(&mut self, kind: &'static str) {
        if let Some(m) = self.moves.last_mut() {
            m.kind = kind;
        }
    }

    pub(super) fn steps_for(&mut self, distance: f64, angle: f64) -> usize {
        self.steps_at(distance, angle, 1.0)
    }

    /// Steps for a move at `factor` times the nominal speeds.
    fn steps_at(&mut self, distance: f64, angle: f64, factor: f64) -> usize {
        let jitter = self.rng.random_range(0.9..1.1);
        let v = self.style.linear_speed * self.speed * jitter * factor;
        let w = self.style.angular_speed * self.speed * jitter * factor;
        let t = (distance / v).max(angle / w);
        ((t / CONTROL_DT).ceil() as usize).max(3)
    }

    /// Pushes a free move timed by the style's cruise profile: `steps` is the minimum-jerk
    /// duration, and the cruise keeps its peak speed (see [`cruise`](super::motion::cruise)).
    fn push_free(&mut self, path: Path, rot_to: UnitQuaternion<f64>, steps: usize, gripper: f64) {
        let r = self.style.free_ramp;
        let steps = if r > 0.0 {
            ((steps as f64 / ((1.0 - r) * MIN_JERK_PEAK)).ceil() as usize).max(3)
        } else {
            steps
        };
        self.push(path, rot_to, steps, gripper);
        if let Some(m) = self.moves.last_mut() {
            m.ramp = (r > 0.0).then_some(r);
        }
    }

    /// A contact move's steps: `slow` times the nominal, over the style's contact speed.
    fn slowed(&self, steps: usize, slow: f64) -> usize {
        ((steps as f64 * slow / self.style.contact_speed).ceil() as usize).max(3)
    }

    pub(super) fn push(
        &mut self,
        path: Path,
        rot_to: UnitQuaternion<f64>,
        steps: usize,
        gripper: f64,
    ) {
        let m = Move {
            path,
            rot_from: self.rot,
            rot_to,
            steps,
            gripper,
            settle: 0,
            patient: false,
            kind: "free",
            until_done: false,
            ramp: None,
        };
        (self.pos, self.rot) = m.end();
        self.gripper = gripper;
        self.moves.push(m);
    }

    /// A free move (far from contact), at `free_speed` times the nominal speeds.
    pub(super) fn line(&mut self, to: Vector3<f64>, rot: UnitQuaternion<f64>, gripper: f64) {
        let free = self.style.free_speed;
        let steps = self.steps_at((to - self.pos).norm(), self.rot.angle_to(&rot), free);
        self.push_free(Path::Line(self.pos, to), rot, steps, gripper);
    }

    /// A line slowed by `slow` (engaging, carrying: an operator is careful there).
    pub(super) fn careful(
        &mut self,
        to: Vector3<f64>,
        rot: UnitQuaternion<f64>,
        gripper: f64,
        slow: f64,
    ) {
        let steps = self.steps_for((to - self.pos).norm(), self.rot.angle_to(&rot));
        let steps = self.slowed(steps, slow);
        self.push(Path::Line(self.pos, to), rot, steps, gripper);
        if let Some(m) = self.moves.last_mut() {
            m.patient = true;
            m.kind = "careful";
        }
    }

    /// Moves along an arc about `axis` through `center`, turning the hand by `follow` of
    /// the arc's angle.
    pub(super) fn arc(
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
        let steps = self.slowed(steps, slow);
        let path = Path::Arc {
            center,
            axis,
            from: self.pos,
            angle,
        };
        let gripper = self.gripper;
        self.push(path, rot_to, steps, gripper);
        self.kind("arc");
    }

    /// The joint-space move back to the start posture, at `rate` (rad/s, scaled by the
    /// trajectory's speed) on the joint that moves most.
    pub(super) fn home(&mut self, rate: f64, gripper: f64) {
        let (to, pos, rot) = self.home;
        let far = self
            .q
            .iter()
            .zip(&to)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        let rate = rate * self.speed * self.style.free_speed;
        let steps = ((far / rate / CONTROL_DT).ceil() as usize).max(3);
        let path = Path::Joint {
            from: self.q,
            to,
            end: (pos, rot),
        };
        self.push_free(path, rot, steps, gripper);
        self.kind("home");
        self.q = to;
    }

    /// A door-paced arc about the vertical hinge through `center` (see [`Path::Door`]),
    /// held up to `settle` extra steps at its end while the door lags.
    #[allow(clippy::too_many_arguments)]
    pub(super) fn door_arc(
        &mut self,
        center: Vector3<f64>,
        angle: f64,
        door: (usize, f64),
        lead: f64,
        follow: f64,
        slow: f64,
        settle: usize,
    ) {
        let axis = Vector3::z_axis();
        let radius = (self.pos - center).cross(&axis).norm();
        let steps = self.steps_for(radius * angle.abs(), (angle * follow).abs());
        let steps = self.slowed(steps, slow);
        let path = Path::Door {
            center,
            axis,
            from: self.pos,
            angle,
            joint: door.0,
            start: door.1,
            lead,
            follow,
        };
        let gripper = self.gripper;
        let rot = self.rot;
        self.push(path, rot, steps, gripper);
        if let Some(m) = self.moves.last_mut() {
            m.settle = settle;
            m.patient = true;
            m.kind = "door";
        }
    }

    /// Marks the last move as the one that does the subtask (see [`Move::until_done`]).
    pub(super) fn until_done(&mut self) {
        if let Some(m) = self.moves.last_mut() {
            m.until_done = true;
        }
    }

    pub(super) fn pause(&mut self, steps: usize, gripper: f64) {
        if steps > 0 {
            let (pos, rot) = (self.pos, self.rot);
            self.push(Path::Line(pos, pos), rot, steps, gripper);
            self.kind("pause");
        }
    }

    pub(super) fn random_pause(&mut self, min: usize) {
        let steps = min + self.rng.random_range(0..=self.style.max_pause);
        let g = self.gripper;
        self.pause(steps, g);
    }

    /// Free move to `pre`, then the engage point, sometimes overshooting first and
    /// correcting, as an operator does when lining up with a handle.
    pub(super) fn approach(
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
