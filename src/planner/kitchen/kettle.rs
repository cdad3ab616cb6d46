//! The kettle: grasp the top handle from above and in front, lift, carry to the back-left
//! burner, set down, release.

use nalgebra::Vector3;
use rand::Rng as _;

use super::builder::Builder;
use super::motion::{frame, jit};
use super::{Geometry, OPEN, PlanError};
use crate::env::kitchen::Subtask;

pub(super) fn kettle(geo: &Geometry, b: &mut Builder) -> Result<(), PlanError> {
    let (x, y, z) = (Vector3::x(), Vector3::y(), Vector3::z());
    let handle = geo.site(Subtask::Kettle);
    let (body, kq) = geo.body("kettle")?;
    let along = kq * x;
    let phi: f64 = b.rng.random_range(0.2..0.45);
    let approach = y * phi.sin() - z * phi.cos();
    let rot = frame(approach, along.cross(&approach), &b.rot);
    // The end-effector site 2.2 cm past the handle axis: the handle wedges between the
    // pads below its axis and the palm, where a grasp centred on the pads squeezes it out
    // toward the finger tips under the kettle's weight (measured 18-20/20 vs 8/20).
    let engage = handle + along * jit(b.rng, 0.015) + approach * (0.022 + jit(b.rng, 0.004));
    let pre = engage - approach * b.rng.random_range(0.10..0.14) + x * jit(b.rng, 0.02);
    b.approach(pre, engage, rot, OPEN);
    b.pause(7, 0.0);
    let lift = z * b.rng.random_range(0.07..0.10);
    b.careful(engage + lift, rot, 0.0, 1.2);
    let goal = Vector3::new(-0.23 + jit(b.rng, 0.02), 0.70 + jit(b.rng, 0.03), body.z);
    let place = engage + (goal - body);
    b.careful(place + lift, rot, 0.0, 1.1);
    b.careful(place + z * 0.01, rot, 0.0, 1.3);
    b.pause(5, OPEN);
    let up = b.pos - approach * b.rng.random_range(0.10..0.13);
    b.line(up, rot, OPEN);
    Ok(())
}
