//! The motion primitives of the simulated operator: minimum-jerk segments along lines and
//! arcs, arcs that follow a door's measured angle, and joint-space returns to the start
//! posture, with their timing profiles and the gripper frames they are aimed in; `builder`
//! chains them into subtask scripts.

use nalgebra::{Isometry3, Matrix3, Rotation3, Unit, UnitQuaternion, Vector3};
use rand::Rng as _;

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
