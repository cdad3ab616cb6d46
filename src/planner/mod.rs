//! Expert planners that drive the environments to generate data.
#![warn(missing_docs)]

pub mod ant_navigator;
pub mod ik;
pub mod kinematics;
pub mod kitchen;
pub mod waypoint;
