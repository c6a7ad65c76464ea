//! Kinematics of a `genu_model::Model`: body poses for a coordinate vector,
//! marker positions, analytic Jacobians of points and frames, and muscle and
//! ligament paths (with wrapping) with their lengths and moment arms.

pub mod anatomy;
pub mod knee;
pub mod measures;
pub mod motion;
pub mod path;
pub mod pose;
pub mod wrap;

pub use pose::{
    forward_kinematics, frame_jacobian, joint_transform, marker_positions, point_jacobian, Poses,
};
