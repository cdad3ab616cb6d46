//! Expert planners that drive the environments to generate data.

pub mod kinematics;
pub mod waypoint;
