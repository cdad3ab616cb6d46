//! The motion primitives of the simulated operator: minimum-jerk segments along lines and
//! arcs, arcs that follow a door's measured angle, and the builder that chains them into a
//! subtask script with teleop-style timing variation.

use nalgebra::{Isometry3, Matrix3, Rotation3, Unit, UnitQuaternion, Vector3};
use rand::Rng as _;

use super::TeleopStyle;
use crate::env::kitchen::CONTROL_DT;
use crate::rng::Rng;

/// How the position moves along one segment.
#[derive(Debug, Clone)]
pub(super) enum Path {
    Line(Vector3<f64>, Vector3<f64>),
    /// Rotation of `from` about the axis through `center` by `angle · s`.
    Arc {
        center: Vector3<f64>,
        axis: Unit<Vector3<f64>>,
        from: Vector3<f64>,
        angle: f64,
    },
    /// An arc about a hinge that the operator paces by the door's measured angle (qpos
    /// `joint`): the hand never leads the door by more than `lead` rad, so a door that
    /// sticks or a grasp that slips makes the hand wait on the door's arc instead of
    /// running off it, as a person watching the door does.
    Door {
        center: Vector3<f64>,
        axis: Unit<Vector3<f64>>,
        from: Vector3<f64>,
        angle: f64,
        joint: usize,
        start: f64,
        lead: f64,
        /// Fraction of the door's turn the hand's orientation follows.
        follow: f64,
    },
    /// Back to the start posture along the joint-space line (the pose target is its forward
    /// kinematics, computed by the teleop): an operator resetting an arm that has wound
    /// into an awkward branch. `end` is the pose at the posture.
    Joint {
        from: [f64; 7],
        to: [f64; 7],
        end: (Vector3<f64>, UnitQuaternion<f64>),
    },
}

/// One minimum-jerk segment of a script.
#[derive(Debug, Clone)]
pub(super) struct Move {
    pub(super) path: Path,
    pub(super) rot_from: UnitQuaternion<f64>,
    pub(super) rot_to: UnitQuaternion<f64>,
    pub(super) steps: usize,
    pub(super) gripper: f64,
    /// Steps the move may be held at its end while its door lags the nominal angle.
    pub(super) settle: usize,
    /// Whether the operator waits for a lagging arm during this move (engaging, carrying,
    /// pulling: where the hand must be where the plan thinks it is).
    pub(super) patient: bool,
    /// What the move is, for the time budget (free, careful, arc, door, home, pause).
    pub(super) kind: &'static str,
    /// The move that does the subtask (turns the knob, pulls the door, pushes the slide):
    /// an operator who sees the subtask done lets go instead of finishing the nominal
    /// stroke.
    pub(super) until_done: bool,
    /// Fraction of the move spent speeding up (and as much slowing down) with a cruise in
    /// between (see [`cruise`]); `None`: minimum jerk.
    pub(super) ramp: Option<f64>,
}

/// Minimum-jerk time scaling: zero velocity and acceleration at both ends, like a human
/// point-to-point reach (Flash & Hogan).
pub(super) fn min_jerk(tau: f64) -> f64 {
    let t = tau.clamp(0.0, 1.0);
    t * t * t * (10.0 - 15.0 * t + 6.0 * t * t)
}

/// Smooth speed-up, cruise, smooth slow-down: the speed rises as a smoothstep over the first
/// `ramp` of the move, holds, and falls likewise over the last `ramp` (zero speed and
/// acceleration at both ends). For the same peak speed it covers a distance in
/// `1 / ((1 - ramp) · 1.875)` of a minimum-jerk move's time: how an operator crosses free
/// space, briskly, while the peak speed (and so the servos' lag) stays that of a minimum-jerk
/// move.
pub(super) fn cruise(tau: f64, ramp: f64) -> f64 {
    let t = tau.clamp(0.0, 1.0);
    let peak = 1.0 / (1.0 - ramp);
    // Distance covered over a ramp's first x (in ramp units) at unit peak speed.
    let ramped = |x: f64| ramp * (x * x * x - 0.5 * x * x * x * x);
    if t < ramp {
        peak * ramped(t / ramp)
    } else if t <= 1.0 - ramp {
        peak * (0.5 * ramp + (t - ramp))
    } else {
        1.0 - peak * ramped((1.0 - t) / ramp)
    }
}

/// Peak over mean speed of a minimum-jerk move.
pub(super) const MIN_JERK_PEAK: f64 = 1.875;

impl Move {
    /// The path's phase at time fraction `tau`.
    pub(super) fn phase(&self, tau: f64) -> f64 {
        match self.ramp {
            Some(r) => cruise(tau, r),
            None => min_jerk(tau),
        }
    }

    /// The pose at phase `tau` given the object state `qpos` (only door moves read it).
    pub(super) fn at(&self, tau: f64, qpos: &[f64]) -> (Vector3<f64>, UnitQuaternion<f64>) {
        let s = self.phase(tau);
        match &self.path {
            Path::Line(a, b) => (a + (b - a) * s, self.rot_from.slerp(&self.rot_to, s)),
            Path::Joint { end, .. } => *end,
            Path::Arc {
                center,
                axis,
                from,
                angle,
            } => (
                center + UnitQuaternion::from_axis_angle(axis, angle * s) * (from - center),
                self.rot_from.slerp(&self.rot_to, s),
            ),
            Path::Door {
                center,
                axis,
                from,
                angle,
                joint,
                start,
                lead,
                follow,
            } => {
                let turned = qpos[*joint] - start;
                let nominal = angle * s;
                let a = if *angle >= 0.0 {
                    nominal.min(turned + lead)
                } else {
                    nominal.max(turned - lead)
                };
                let turn = UnitQuaternion::from_axis_angle(axis, a);
                let rot = UnitQuaternion::from_axis_angle(axis, a * follow) * self.rot_from;
                (center + turn * (from - center), rot)
            }
        }
    }

    /// Whether a door move's door is still short of its nominal end (by `tolerance` rad).
    pub(super) fn door_lags(&self, qpos: &[f64], tolerance: f64) -> bool {
        match &self.path {
            Path::Door {
                angle,
                joint,
                start,
                ..
            } => (angle - (qpos[*joint] - start)) * angle.signum() > tolerance,
            _ => false,
        }
    }

    /// The same move carried rigidly by `iso` (a script planned from one end pose, replayed
    /// from another). Joint-space moves end at an absolute posture and stay as they are.
    pub(super) fn transform(&mut self, iso: &Isometry3<f64>) {
        let r = iso.rotation;
        let p = |v: &Vector3<f64>| iso.transform_point(&(*v).into()).coords;
        match &mut self.path {
            Path::Line(a, b) => (*a, *b) = (p(a), p(b)),
            Path::Arc {
                center, axis, from, ..
            }
            | Path::Door {
                center, axis, from, ..
            } => {
                (*center, *from) = (p(center), p(from));
                *axis = r * *axis;
            }
            Path::Joint { .. } => return,
        }
        self.rot_from = r * self.rot_from;
        self.rot_to = r * self.rot_to;
    }

    /// The nominal end pose (a door move assumes its door followed).
    pub(super) fn end(&self) -> (Vector3<f64>, UnitQuaternion<f64>) {
        match &self.path {
            Path::Door {
                center,
                axis,
                from,
                angle,
                follow,
                ..
            } => (
                center + UnitQuaternion::from_axis_angle(axis, *angle) * (from - center),
                UnitQuaternion::from_axis_angle(axis, angle * follow) * self.rot_from,
            ),
            _ => self.at(1.0, &[]),
        }
    }
}

/// End-effector frame with its z axis along `approach` and its y axis (the fingers' closing
/// direction) along `closing`; of the two frames that differ by a half turn about the
/// approach (the gripper is symmetric), the one nearer `current`.
pub(super) fn frame(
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

pub(super) fn jit(rng: &mut Rng, half: f64) -> f64 {
    rng.random_range(-half..=half)
}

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
    /// duration, and the cruise keeps its peak speed (see [`cruise`]).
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

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Translation3;

    fn moved(path: Path) -> Move {
        Move {
            path,
            rot_from: UnitQuaternion::from_euler_angles(0.1, -0.4, 0.7),
            rot_to: UnitQuaternion::from_euler_angles(-0.3, 0.2, 1.1),
            steps: 10,
            gripper: 0.0,
            settle: 0,
            patient: false,
            kind: "arc",
            until_done: true,
            ramp: None,
        }
    }

    /// The cruise profile starts and ends at rest, is monotone, and peaks at 1 / (1 - ramp).
    #[test]
    fn cruise_runs_from_rest_to_rest_at_its_peak_speed() {
        for ramp in [0.1, 0.3, 0.5] {
            assert_eq!(cruise(0.0, ramp), 0.0);
            assert!((cruise(1.0, ramp) - 1.0).abs() < 1e-12);
            let h = 1e-6;
            assert!(cruise(h, ramp) / h < 1e-3 && (1.0 - cruise(1.0 - h, ramp)) / h < 1e-3);
            let mut last = 0.0;
            let mut peak: f64 = 0.0;
            for k in 1..=1000 {
                let t = k as f64 / 1000.0;
                let s = cruise(t, ramp);
                assert!(s >= last - 1e-15);
                peak = peak.max((s - last) * 1000.0);
                last = s;
            }
            assert!((peak - 1.0 / (1.0 - ramp)).abs() < 1e-2, "{ramp}: {peak}");
        }
    }

    /// A script carried by an isometry passes through the carried poses at every phase.
    #[test]
    fn a_transformed_move_is_the_move_carried_rigidly() {
        let iso = Isometry3::from_parts(
            Translation3::new(0.2, -0.1, 0.05),
            UnitQuaternion::from_euler_angles(0.3, 0.1, -0.8),
        );
        let a = Vector3::new(0.3, 0.5, 1.7);
        let paths = [
            Path::Line(a, Vector3::new(0.1, 0.6, 1.9)),
            Path::Arc {
                center: Vector3::new(0.0, 0.4, 1.6),
                axis: Vector3::y_axis(),
                from: a,
                angle: 1.2,
            },
        ];
        for path in paths {
            let m = moved(path);
            let mut t = m.clone();
            t.transform(&iso);
            for tau in [0.0, 0.3, 0.7, 1.0] {
                let (p, r) = m.at(tau, &[]);
                let (tp, tr) = t.at(tau, &[]);
                assert!((iso.transform_point(&p.into()).coords - tp).norm() < 1e-12);
                assert!((iso.rotation * r).angle_to(&tr) < 1e-12);
            }
        }
    }
}
