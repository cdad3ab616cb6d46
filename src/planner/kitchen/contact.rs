//! Subtasks done by pushing or twisting without a firm grasp: the burner knobs (straddle
//! the grip bar and twist), the light switch (push the lever tip round its hinge) and the
//! slide cabinet (push the handle along its rail).

use nalgebra::Vector3;
use rand::Rng as _;

use super::builder::Builder;
use super::motion::{frame, jit};
use super::{Geometry, PlanError};
use crate::env::kitchen::Subtask;

/// Straddle the knob's vertical grip bar, then twist about the knob axis (+y).
pub(super) fn knob(subtask: Subtask, geo: &Geometry, b: &mut Builder) {
    let (x, y) = (Vector3::x(), Vector3::y());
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
    b.pause(4, 0.0);
    let angle = b.rng.random_range(1.3..1.45);
    b.arc(engage, y, angle, 1.0, 1.5);
    b.until_done();
    b.random_pause(0);
    b.pause(3, 0.035);
    let back = b.pos - y * b.rng.random_range(0.08..0.12);
    let r = b.rot;
    b.line(back, r, 0.035);
}

/// Push the lever's tip sideways around the switch hinge (−z turns it on).
pub(super) fn light_switch(geo: &Geometry, b: &mut Builder) -> Result<(), PlanError> {
    let (y, z) = (Vector3::y(), Vector3::z());
    let (anchor, _) = geo.body("lightswitchroot")?;
    let tip = geo.site(Subtask::LightSwitch);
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
    b.until_done();
    b.random_pause(0);
    let back = b.pos - y * b.rng.random_range(0.08..0.12);
    b.line(back, rot, 0.0);
    Ok(())
}

/// Push the vertical handle along +x.
pub(super) fn slide(geo: &Geometry, b: &mut Builder) {
    let (x, y, z) = (Vector3::x(), Vector3::y(), Vector3::z());
    let p = geo.site(Subtask::SlideCabinet);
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
    b.until_done();
    b.random_pause(0);
    let back = b.pos - y * b.rng.random_range(0.08..0.12);
    b.line(back, rot, 0.0);
}
