//! Hinged doors: the hinge cabinet's right door and the microwave door.

use std::f64::consts::{FRAC_PI_2, PI};

use nalgebra::{Unit, UnitQuaternion, Vector3};
use rand::Rng as _;

use super::builder::Builder;
use super::motion::{frame, jit};
use super::{Geometry, OPEN, PlanError};
use crate::env::kitchen::Subtask;

/// qpos index of `rightdoorhinge`.
const RIGHT_DOOR: usize = 21;
/// Largest joint distance (rad) from the start posture from which the hinge is approached
/// directly (measured: 9/10 from the start posture, 0/10 after a burner knob without the
/// reset).
const HOME_BEYOND: f64 = 0.8;
/// Joint 7's turn per radian of door (and hand) roll while the arm swings round with the
/// door: the shoulder and elbow turn too, and the wrist makes up more than the roll
/// (measured about 1.6 after the kettle, where the unflipped wrist ran into its limit at a
/// door angle of 0.9-1.0 rad and the hand jammed against the door).
const WRIST_GAIN: f64 = 1.6;

/// The right hinge-cabinet door, in stages; returns whether a stage follows.
///
/// The hand grasps the handle's lower end from below, fingers closing along the door's
/// normal: the inner finger sits between handle and door (6 cm gap, no standoffs in the
/// model), so the pull is that finger pushing on the handle and does not rest on grip
/// friction, and turning the hand with the door is a roll about the (near-vertical)
/// approach axis. From below, the flange stays near shoulder height and within reach, where
/// a grasp from the front (handle 0.91 m from the shoulder) is at full extension and drives
/// the arm through the joint-1/3 alignment. The arc is paced by the door's measured angle,
/// as an operator watching the door would pace it.
///
/// Stage 0 moves under the handle, first back to the start posture in joint space if the
/// arm has wound far from it. Stage 1, knowing the wrist roll reached, first turns the
/// hand half a turn (the gripper is symmetric) if the door's 1.4 rad would roll joint 7 into
/// its limit, then rises into the grasp, closes and pulls the door round. Stage 2, planned
/// from wherever the hand ended, releases and drops out under the handle.
pub(super) fn hinge(stage: usize, geo: &Geometry, b: &mut Builder) -> Result<bool, PlanError> {
    let z = Vector3::z();
    let (anchor, door) = geo.body("hingerightdoor")?;
    let handle = geo.site(Subtask::HingeCabinet);
    let normal = door * Vector3::y();
    let along = door * Vector3::x();
    // The end-effector site is about 5 cm below the pad tips; the tips end 4-6 cm above the
    // handle's lower end (half-length 0.16).
    let below = handle - z * (0.16 + 0.055);
    match stage {
        0 => {
            // From a wrist branch far from the start posture (after a knob, say) the reach
            // up under the handle winds the arm into joint limits; reset first.
            let far =
                b.q.iter()
                    .zip(&b.home.0)
                    .map(|(a, h)| (a - h).abs())
                    .fold(0.0, f64::max);
            if far > HOME_BEYOND {
                b.home(1.0, OPEN);
            }
            let tilt: f64 = b.rng.random_range(0.0..0.12);
            let approach = z * tilt.cos() + normal * tilt.sin();
            let rot = frame(approach, normal, &b.rot);
            let pre = below - approach * b.rng.random_range(0.07..0.10)
                + normal * (jit(b.rng, 0.01) - 0.01)
                + along * jit(b.rng, 0.01);
            b.line(pre, rot, OPEN);
            Ok(true)
        }
        1 => {
            let approach = b.rot * z;
            let follow = 1.0;
            let now = geo.qpos(RIGHT_DOOR);
            // Past the goal (1.45; credited from 1.15), short of the stop (1.57): a pull
            // that ends a little early still credits.
            let target = b.rng.random_range(1.42..1.54);
            let roll = (target - now) * follow;
            let w = b.wrist;
            if w.q + roll * WRIST_GAIN > w.upper && w.q - PI >= w.lower {
                // Half a turn the other way round, in two quarter turns so the direction
                // is not left to the interpolation.
                for _ in 0..2 {
                    let r =
                        UnitQuaternion::from_axis_angle(&Unit::new_normalize(approach), -FRAC_PI_2)
                            * b.rot;
                    let p = b.pos;
                    b.line(p, r, OPEN);
                    b.kind("flip");
                }
            }
            let grasp = below
                + z * b.rng.random_range(0.04..0.06)
                + normal * jit(b.rng, 0.004)
                + along * jit(b.rng, 0.004);
            let r = b.rot;
            b.careful(grasp, r, OPEN, 1.6);
            b.pause(5, 0.0);
            b.door_arc(
                Vector3::new(anchor.x, anchor.y, grasp.z),
                target - now,
                (RIGHT_DOOR, now),
                0.15,
                follow,
                1.8,
                25,
            );
            b.until_done();
            b.random_pause(0);
            Ok(true)
        }
        _ => {
            b.pause(3, OPEN);
            let out = b.rot * z;
            let back = b.pos - out * b.rng.random_range(0.09..0.12);
            let r = b.rot;
            b.line(back, r, OPEN);
            Ok(false)
        }
    }
}

/// Grasp the microwave's vertical handle (fingers closing along the door) and pull it round
/// the hinge. The approach tilts down toward the shoulder for reach; a cylinder held between
/// flat pads may turn in the grasp, so the hand need not follow the door fully.
pub(super) fn microwave(geo: &Geometry, b: &mut Builder) -> Result<(), PlanError> {
    let (x, y, z) = (Vector3::x(), Vector3::y(), Vector3::z());
    let (anchor, door) = geo.body("microdoorroot")?;
    let handle = geo.site(Subtask::Microwave);
    let inward = door * y;
    let phi: f64 = b.rng.random_range(0.25..0.45);
    let approach = inward * phi.cos() - z * phi.sin();
    let rot = frame(approach, door * x, &b.rot);
    let engage = handle + z * jit(b.rng, 0.03) + approach * jit(b.rng, 0.005);
    let side = (door * x) * jit(b.rng, 0.03);
    let pre = engage - approach * b.rng.random_range(0.10..0.14) + side;
    b.approach(pre, engage, rot, OPEN);
    b.pause(6, 0.0);
    let angle = b.rng.random_range(-0.92..-0.80);
    let follow = b.rng.random_range(0.3..0.6);
    b.arc(
        Vector3::new(anchor.x, anchor.y, engage.z),
        z,
        angle,
        follow,
        2.2,
    );
    b.until_done();
    b.random_pause(0);
    b.pause(4, OPEN);
    let out = b.rot * z;
    let back = b.pos - out * b.rng.random_range(0.08..0.12);
    let r = b.rot;
    b.line(back, r, OPEN);
    Ok(())
}
