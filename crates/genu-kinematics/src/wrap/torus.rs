//! Wrapping over a torus: not implemented.
//!
//! OpenSim's WrapTorus wraps a path through the torus' hole by fitting a
//! local cylinder; no model this project ships uses a torus, so rather than
//! give silently different results, a path over a torus is refused when the
//! path evaluator is built ([`check`]), with the wrap object named.

use nalgebra::Point3;

use super::{Quadrant, Status, Wrap, WrapError};

/// Always an error: torus wrapping is not implemented.
pub fn check(inner_radius: f64, outer_radius: f64) -> Result<(), WrapError> {
    Err(WrapError::Unsupported(format!("torus wrapping (inner radius {inner_radius} m, outer radius {outer_radius} m) is not implemented")))
}

/// Never wraps; [`check`] keeps paths over a torus from being evaluated.
pub fn wrap(
    _inner_radius: f64,
    _outer_radius: f64,
    _quadrant: Quadrant,
    _p1: &Point3<f64>,
    _p2: &Point3<f64>,
) -> Wrap {
    Wrap::none(Status::NoWrap)
}
