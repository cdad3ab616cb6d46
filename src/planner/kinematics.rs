//! Arm kinematics from our URDF (`mjcf/kitchen/panda.urdf`, read with urdf-rs): forward
//! kinematics and the geometric Jacobian of the end effector, for the IK planner.
//!
//! Poses are in the arm-base (link0) frame; `base` maps them to the world.

use std::path::{Path, PathBuf};

use nalgebra::{Isometry3, Matrix6xX, Translation3, Unit, UnitQuaternion, Vector3};

/// Why a kinematic chain could not be read from a URDF.
#[derive(Debug, thiserror::Error)]
pub enum KinematicsError {
    /// The file could not be read or parsed as URDF.
    #[error("cannot read URDF {path}: {message}")]
    Read {
        /// The URDF file.
        path: PathBuf,
        /// urdf-rs's message.
        message: String,
    },
    /// No joints lead from the base link to the tip link.
    #[error("URDF {path}: no chain of joints from {base} to {tip}")]
    NoChain {
        /// The URDF file.
        path: PathBuf,
        /// The base link asked for.
        base: String,
        /// The tip link asked for.
        tip: String,
    },
    #[error(
        "URDF {path}: joint {joint} has type {kind}, only revolute, prismatic and fixed are supported"
    )]
    /// A joint on the chain is of a type the kinematics does not model (floating, planar).
    JointType {
        /// The URDF file.
        path: PathBuf,
        /// The joint's name.
        joint: String,
        /// Its URDF type.
        kind: String,
    },
}

/// The joint types a chain may hold.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum JointKind {
    /// Rotation about the axis (URDF `revolute` or `continuous`); values in radians.
    Revolute,
    /// Translation along the axis (URDF `prismatic`); values in metres.
    Prismatic,
    /// No motion (URDF `fixed`): only its origin transform counts.
    Fixed,
}

/// One joint of the chain: its fixed origin in the parent link, axis and limits.
#[derive(Debug, Clone)]
pub struct ChainJoint {
    /// The joint's URDF name.
    pub name: String,
    /// How it moves.
    pub kind: JointKind,
    /// Its origin: the pose of the joint frame in the parent link's frame.
    pub origin: Isometry3<f64>,
    /// Its axis of motion, in the joint frame.
    pub axis: Unit<Vector3<f64>>,
    /// Lower position limit from the URDF, in radians or metres.
    pub lower: f64,
    /// Upper position limit from the URDF, in radians or metres.
    pub upper: f64,
    /// Velocity limit from the URDF, in rad/s or m/s.
    pub velocity: f64,
}

/// A serial chain from a base link to a tip link.
#[derive(Debug, Clone)]
pub struct Chain {
    /// The joints from base to tip, fixed ones included.
    pub joints: Vec<ChainJoint>,
    /// World pose of the base link.
    pub base: Isometry3<f64>,
}

/// URDF origin: translation, then fixed-axis roll-pitch-yaw (R = Rz(yaw) Ry(pitch) Rx(roll)).
fn origin(xyz: [f64; 3], rpy: [f64; 3]) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::new(xyz[0], xyz[1], xyz[2]),
        UnitQuaternion::from_euler_angles(rpy[0], rpy[1], rpy[2]),
    )
}

impl Chain {
    /// Reads the chain `base` → `tip` from a URDF file.
    pub fn from_urdf(path: &Path, base: &str, tip: &str) -> Result<Self, KinematicsError> {
        let robot = urdf_rs::read_file(path).map_err(|e| KinematicsError::Read {
            path: path.to_path_buf(),
            message: e.to_string(),
        })?;
        // Walk up from the tip through parent links.
        let mut chain = Vec::new();
        let mut link = tip.to_string();
        while link != base {
            let Some(j) = robot.joints.iter().find(|j| j.child.link == link) else {
                return Err(KinematicsError::NoChain {
                    path: path.to_path_buf(),
                    base: base.into(),
                    tip: tip.into(),
                });
            };
            let kind = match j.joint_type {
                urdf_rs::JointType::Revolute | urdf_rs::JointType::Continuous => {
                    JointKind::Revolute
                }
                urdf_rs::JointType::Prismatic => JointKind::Prismatic,
                urdf_rs::JointType::Fixed => JointKind::Fixed,
                ref other => {
                    return Err(KinematicsError::JointType {
                        path: path.to_path_buf(),
                        joint: j.name.clone(),
                        kind: format!("{other:?}"),
                    });
                }
            };
            chain.push(ChainJoint {
                name: j.name.clone(),
                kind,
                origin: origin(*j.origin.xyz, *j.origin.rpy),
                axis: Unit::new_normalize(Vector3::from(*j.axis.xyz)),
                lower: j.limit.lower,
                upper: j.limit.upper,
                velocity: j.limit.velocity,
            });
            link = j.parent.link.clone();
        }
        chain.reverse();
        Ok(Chain {
            joints: chain,
            base: Isometry3::identity(),
        })
    }

    /// The moving joints, in chain order.
    pub fn actuated(&self) -> impl Iterator<Item = &ChainJoint> {
        self.joints.iter().filter(|j| j.kind != JointKind::Fixed)
    }

    /// Moving joints: the length of the joint vector `q`.
    pub fn dof(&self) -> usize {
        self.actuated().count()
    }

    /// Tip pose in the base frame for joint values `q` (one per moving joint).
    pub fn fk(&self, q: &[f64]) -> Isometry3<f64> {
        self.frames(q)
            .last()
            .copied()
            .unwrap_or_else(Isometry3::identity)
    }

    /// Tip pose in the world.
    pub fn fk_world(&self, q: &[f64]) -> Isometry3<f64> {
        self.base * self.fk(q)
    }

    /// The frame after each joint (base frame).
    fn frames(&self, q: &[f64]) -> Vec<Isometry3<f64>> {
        assert_eq!(q.len(), self.dof(), "one value per moving joint");
        let mut pose = Isometry3::identity();
        let mut out = Vec::with_capacity(self.joints.len());
        let mut i = 0;
        for j in &self.joints {
            pose *= j.origin;
            match j.kind {
                JointKind::Revolute => {
                    pose *= UnitQuaternion::from_axis_angle(&j.axis, q[i]);
                    i += 1;
                }
                JointKind::Prismatic => {
                    pose *= Translation3::from(j.axis.into_inner() * q[i]);
                    i += 1;
                }
                JointKind::Fixed => {}
            }
            out.push(pose);
        }
        out
    }

    /// Geometric Jacobian of the tip in the WORLD frame: rows (linear velocity; angular
    /// velocity), one column per moving joint.
    pub fn jacobian_world(&self, q: &[f64]) -> Matrix6xX<f64> {
        let frames = self.frames(q);
        let tip = self.base * frames.last().copied().unwrap_or_else(Isometry3::identity);
        let mut jac = Matrix6xX::zeros(self.dof());
        let mut col = 0;
        for (j, frame) in self.joints.iter().zip(&frames) {
            if j.kind == JointKind::Fixed {
                continue;
            }
            let world = self.base * frame;
            let axis = world.rotation * j.axis.into_inner();
            let (lin, ang) = match j.kind {
                JointKind::Revolute => (
                    axis.cross(&(tip.translation.vector - world.translation.vector)),
                    axis,
                ),
                _ => (axis, Vector3::zeros()),
            };
            jac.fixed_view_mut::<3, 1>(0, col).copy_from(&lin);
            jac.fixed_view_mut::<3, 1>(3, col).copy_from(&ang);
            col += 1;
        }
        jac
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn arm() -> Chain {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("mjcf/kitchen/panda.urdf");
        Chain::from_urdf(&path, "panda0_link0", "end_effector").unwrap()
    }

    #[test]
    fn chain_has_seven_joints_with_kitchen_limits() {
        let c = arm();
        assert_eq!(c.dof(), 7);
        let j4 = c.actuated().nth(3).unwrap();
        assert_eq!((j4.lower, j4.upper), (-3.0718, -0.4));
        let j6 = c.actuated().nth(5).unwrap();
        assert_eq!((j6.lower, j6.upper), (-1.6573, 2.1127));
    }

    #[test]
    fn jacobian_matches_finite_differences() {
        let c = arm();
        let q = [0.1, -1.2, 1.5, -2.2, 0.3, 0.8, 1.4];
        let jac = c.jacobian_world(&q);
        let eps = 1e-7;
        for k in 0..7 {
            let (mut qp, mut qm) = (q, q);
            qp[k] += eps;
            qm[k] -= eps;
            let (p, m) = (c.fk_world(&qp), c.fk_world(&qm));
            let dv = (p.translation.vector - m.translation.vector) / (2.0 * eps);
            let dr = (p.rotation * m.rotation.inverse()).scaled_axis() / (2.0 * eps);
            for r in 0..3 {
                assert!((jac[(r, k)] - dv[r]).abs() < 1e-6, "linear {r},{k}");
                assert!((jac[(r + 3, k)] - dr[r]).abs() < 1e-6, "angular {r},{k}");
            }
        }
    }
}
