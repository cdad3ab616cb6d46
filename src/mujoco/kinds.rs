//! The enumerations the model is read through: kinds of named element, joint and geom types,
//! integrators.

use super::ffi;

/// The kinds of named element the harness looks up.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ObjKind {
    /// A body (`mjOBJ_BODY`).
    Body,
    /// A joint (`mjOBJ_JOINT`).
    Joint,
    /// A geom (`mjOBJ_GEOM`).
    Geom,
    /// A site (`mjOBJ_SITE`).
    Site,
    /// An actuator (`mjOBJ_ACTUATOR`).
    Actuator,
    /// A sensor (`mjOBJ_SENSOR`).
    Sensor,
    /// An equality constraint (`mjOBJ_EQUALITY`).
    Equality,
    /// A keyframe (`mjOBJ_KEY`).
    Key,
    /// A camera (`mjOBJ_CAMERA`).
    Camera,
}

impl ObjKind {
    pub(super) fn raw(self) -> ffi::mjtObj {
        match self {
            ObjKind::Body => ffi::mjOBJ_BODY,
            ObjKind::Joint => ffi::mjOBJ_JOINT,
            ObjKind::Geom => ffi::mjOBJ_GEOM,
            ObjKind::Site => ffi::mjOBJ_SITE,
            ObjKind::Actuator => ffi::mjOBJ_ACTUATOR,
            ObjKind::Sensor => ffi::mjOBJ_SENSOR,
            ObjKind::Equality => ffi::mjOBJ_EQUALITY,
            ObjKind::Key => ffi::mjOBJ_KEY,
            ObjKind::Camera => ffi::mjOBJ_CAMERA,
        }
    }

    /// The kind's name as error messages print it ("body", "keyframe", …).
    pub fn label(self) -> &'static str {
        match self {
            ObjKind::Body => "body",
            ObjKind::Joint => "joint",
            ObjKind::Geom => "geom",
            ObjKind::Site => "site",
            ObjKind::Actuator => "actuator",
            ObjKind::Sensor => "sensor",
            ObjKind::Equality => "equality",
            ObjKind::Key => "keyframe",
            ObjKind::Camera => "camera",
        }
    }
}

/// Joint types, as `mjtJoint`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum JointType {
    /// Six-dof free joint: position and unit quaternion (7 qpos, 6 dofs).
    Free,
    /// Three-dof ball joint: a unit quaternion (4 qpos, 3 dofs).
    Ball,
    /// One-dof prismatic joint, in metres.
    Slide,
    /// One-dof rotational joint, in radians.
    Hinge,
}

/// Geom types the harness inspects, as `mjtGeom`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum GeomType {
    /// An infinite plane.
    Plane,
    /// A height field.
    HField,
    /// A sphere (size: radius).
    Sphere,
    /// A capsule (size: radius, half-length).
    Capsule,
    /// An ellipsoid (size: three semi-axes).
    Ellipsoid,
    /// A cylinder (size: radius, half-length).
    Cylinder,
    /// A box (size: three half-extents).
    Box,
    /// A triangle mesh (also what any unlisted type maps to).
    Mesh,
}

/// Integrators, as `mjtIntegrator`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Integrator {
    /// Semi-implicit Euler, MuJoCo's default (also what any unlisted integrator maps to).
    Euler,
    /// Fourth-order Runge-Kutta.
    Rk4,
    /// Implicit in velocity: damping (and actuator velocity terms) integrated implicitly.
    Implicit,
}
