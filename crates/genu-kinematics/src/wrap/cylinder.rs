//! Wrapping over a cylinder (axis z, centred at the origin).
//!
//! Whether a segment wraps and around which side follows OpenSim's
//! WrapCylinder: no wrap if an end point is within the radius of the axis;
//! unconstrained, the straight segment must pass within the radius of the
//! (infinite) axis between its end points, and the path goes the short way
//! round; with a quadrant the tangent-point candidates on the active side
//! decide; no wrap if both tangent points lie beyond the cylinder's length.
//!
//! The path itself is the exact shortest one: unrolled onto the plane, the
//! tangent line from p1, the helix and the tangent line to p2 form one
//! straight line, so the axial positions of the tangent points follow from
//! the horizontal lengths (tangent, arc, tangent) in proportion.
//! OpenSim reaches the same tangent points iteratively (to its tangency
//! threshold), so its lengths differ from these by a second-order amount.

use std::f64::consts::PI;

use nalgebra::{Point3, Vector3};

use super::{dsign, sample_display, Quadrant, Status, Wrap};
#[cfg(test)]
use super::DISPLAY_POINTS;

/// Tangent-point angles of the two ways round: (+1: counter-clockwise about
/// z seen from +z, -1: clockwise).
struct Candidates {
    /// Angle of p1 and of p2 about the axis, and their half-angles of view.
    phi1: f64,
    beta1: f64,
    phi2: f64,
    beta2: f64,
}

impl Candidates {
    /// Angle of the tangent point at p1 for travel sense `s`.
    fn t1(&self, s: f64) -> f64 {
        self.phi1 + s * self.beta1
    }
    fn t2(&self, s: f64) -> f64 {
        self.phi2 - s * self.beta2
    }
    /// Arc angle from t1 to t2 travelling in sense `s`, in [0, 2 pi).
    fn arc(&self, s: f64) -> f64 {
        (s * (self.t2(s) - self.t1(s))).rem_euclid(2.0 * PI)
    }
}

fn at_angle(radius: f64, a: f64, z: f64) -> Point3<f64> {
    Point3::new(radius * a.cos(), radius * a.sin(), z)
}

pub fn wrap(radius: f64, length: f64, quadrant: Quadrant, p1: &Point3<f64>, p2: &Point3<f64>) -> Wrap {
    let r2 = radius * radius;
    let rho1 = p1.x.hypot(p1.y);
    let rho2 = p2.x.hypot(p2.y);
    if rho1 * rho1 < r2 || rho2 * rho2 < r2 {
        return Wrap::none(Status::InsideRadius);
    }
    // Closest approach of the segment's line to the axis: the common
    // perpendicular is horizontal, so only the xy projection matters.
    let d = p2 - p1;
    let dxy2 = d.x * d.x + d.y * d.y;
    let (t12, near12) = if dxy2 > 0.0 {
        let t = -(p1.x * d.x + p1.y * d.y) / dxy2;
        (t, p1 + d * t)
    } else {
        (f64::NAN, *p1)
    };
    let crosses = near12.x * near12.x + near12.y * near12.y < r2 && t12 > 0.0 && t12 < 1.0;
    let ax = quadrant.axis;
    let mut status = Status::Wrapped;
    if !quadrant.constrained() {
        if !crosses {
            return Wrap::none(Status::NoWrap);
        }
        status = Status::Mandatory;
    } else if quadrant.on_side(p1[ax]) || quadrant.on_side(p2[ax]) {
        if crosses {
            status = Status::Mandatory;
        } else if !(dsign(p1[ax]) != dsign(p2[ax]) && dsign(near12[ax]) != quadrant.sign) {
            return Wrap::none(Status::NoWrap);
        }
    }

    let c = Candidates { phi1: p1.y.atan2(p1.x), beta1: (radius / rho1).acos(), phi2: p2.y.atan2(p2.x), beta2: (radius / rho2).acos() };
    let (sense, far_side) = if quadrant.constrained() { constrained_sense(&c, radius, quadrant, p1, p2) } else if c.arc(1.0) <= c.arc(-1.0) { (1.0, false) } else { (-1.0, false) };

    let theta = c.arc(sense);
    let d1 = (rho1 * rho1 - r2).max(0.0).sqrt();
    let d2 = (rho2 * rho2 - r2).max(0.0).sqrt();
    let arc = radius * theta;
    let h = d1 + arc + d2;
    let dz = p2.z - p1.z;
    let (z1, z2) = if h > 0.0 { (p1.z + dz * d1 / h, p1.z + dz * (d1 + arc) / h) } else { (p1.z, p2.z) };
    // OpenSim's length check, on its own tangent points.
    let (c1z, c2z) = opensim_check_z(radius, p1, p2, &at_angle(radius, c.t1(sense), p1.z), &at_angle(radius, c.t2(sense), p2.z), far_side);
    let half = 0.5 * length;
    if (c1z < -half || c1z > half) && (c2z < -half || c2z > half) {
        return Wrap::none(Status::NoWrap);
    }
    let a1 = c.t1(sense);
    let (display, n_display) = sample_display(|t| at_angle(radius, a1 + sense * theta * t, z1 + (z2 - z1) * t));
    Wrap {
        status,
        r1: at_angle(radius, a1, z1),
        r2: at_angle(radius, c.t2(sense), z2),
        surface_length: arc.hypot(z2 - z1),
        grad1: Vector3::zeros(),
        grad2: Vector3::zeros(),
        display,
        n_display,
    }
    .finish(p1, p2)
}

/// The sense OpenSim's WrapCylinder picks when a quadrant is set, and its
/// `far_side_wrap` flag (which apex its length check uses): the
/// tangent-point candidates lying on the active side decide, the first end
/// point's before the second's.
fn constrained_sense(c: &Candidates, radius: f64, q: Quadrant, p1: &Point3<f64>, p2: &Point3<f64>) -> (f64, bool) {
    // OpenSim's candidates: r1a/r2a are the counter-clockwise offsets from
    // each end point's direction, r1b/r2b the clockwise ones; (r1a, r2b) is
    // the counter-clockwise path, (r1b, r2a) the clockwise one.
    let r1a = at_angle(radius, c.phi1 + c.beta1, p1.z);
    let r1b = at_angle(radius, c.phi1 - c.beta1, p1.z);
    let r2a = at_angle(radius, c.phi2 + c.beta2, p2.z);
    let r2b = at_angle(radius, c.phi2 - c.beta2, p2.z);
    let on = |p: &Point3<f64>| q.on_side(p[q.axis]);
    let v = |p: &Point3<f64>| Vector3::new(p.x, p.y, 0.0).normalize();
    let alpha = v(&r1a).dot(&v(&r2b)).clamp(-1.0, 1.0).acos();
    let beta = v(&r1b).dot(&v(&r2a)).clamp(-1.0, 1.0).acos();
    let ccw = (1.0, alpha > beta);
    let cw = (-1.0, alpha <= beta);
    match (on(&r1a), on(&r1b)) {
        (true, true) => {
            if on(&r2a) {
                cw
            } else {
                ccw
            }
        }
        (true, false) => ccw,
        (false, true) => cw,
        (false, false) => {
            if on(&r2a) {
                cw
            } else if on(&r2b) {
                ccw
            } else if alpha > beta {
                // No candidate on the active side: OpenSim takes the pair whose
                // radial directions subtend the larger angle, far side.
                (1.0, true)
            } else {
                (-1.0, true)
            }
        }
    }
}

/// The axial positions OpenSim's WrapCylinder gives the tangent points for
/// its check against the cylinder's length (it slides the first-guess
/// tangent points along the surface lines to the plane through p1, p2 and
/// an apex point on the surface; `far_side` picks the apex away from the
/// segment). Only the decision uses them; the path uses the exact points.
fn opensim_check_z(radius: f64, p1: &Point3<f64>, p2: &Point3<f64>, r1: &Point3<f64>, r2: &Point3<f64>, far_side: bool) -> (f64, f64) {
    let n1 = p1.x.hypot(p1.y);
    let n2 = p2.x.hypot(p2.y);
    let mpt = p1 + (n1 / (n1 + n2)) * (p2 - p1);
    let axispt = Point3::new(0.0, 0.0, mpt.z);
    let l1 = (p1 - axispt).normalize();
    let l2 = (p2 - axispt).normalize();
    let normal = l1.cross(&l2).normalize();
    let vert = Vector3::z().cross(&normal).normalize();
    let (apex1, apex2) = (axispt + radius * vert, axispt - radius * vert);
    let near_first = (mpt - apex1).norm_squared() < (mpt - apex2).norm_squared();
    let apex = if near_first != far_side { apex1 } else { apex2 };
    let plane = (p1 - apex).normalize().cross(&(p2 - apex).normalize()).normalize();
    let d = -p1.coords.dot(&plane);
    let (p11, p22) = (Point3::new(0.0, 0.0, p1.z), Point3::new(0.0, 0.0, p2.z));
    let slide = |r: &Point3<f64>, own: &Point3<f64>, other: &Point3<f64>| -> f64 {
        // The surface line through r (parallel to the axis) meets the plane at z.
        if plane.z.abs() < 1e-300 {
            return r.z;
        }
        let z = -(plane.x * r.x + plane.y * r.y + d) / plane.z;
        // OpenSim keeps the slid point only if it moves towards the other end.
        if (z - other.z).powi(2) < (own.z - other.z).powi(2) && (z - r.z).abs() <= 10.0 {
            z
        } else {
            r.z
        }
    };
    (slide(r1, &p11, &p22), slide(r2, &p22, &p11))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::wrap::Quadrant;

    #[test]
    fn crossing_segment_wraps_the_short_way_with_exact_length() {
        let r = 0.02;
        let p1 = Point3::new(-0.1, 0.005, -0.03);
        let p2 = Point3::new(0.08, 0.004, 0.05);
        let w = wrap(r, 1.0, Quadrant::ALL, &p1, &p2);
        assert_eq!(w.status, Status::Mandatory);
        // Tangency: the lines from the end points touch the surface.
        for (p, t) in [(p1, w.r1), (p2, w.r2)] {
            let radial = Vector3::new(t.x, t.y, 0.0);
            assert!((radial.norm() - r).abs() < 1e-15);
            assert!((p - t).dot(&radial).abs() < 1e-15);
        }
        // The short way round passes on the +y side, where the line passes.
        assert!(w.display[DISPLAY_POINTS / 2].y > 0.0);
        // Unrolled, the whole path is straight: total^2 = horizontal^2 + dz^2.
        let d1 = ((p1.x.hypot(p1.y)).powi(2) - r * r).sqrt();
        let d2 = ((p2.x.hypot(p2.y)).powi(2) - r * r).sqrt();
        let theta = (w.r1.y.atan2(w.r1.x) - w.r2.y.atan2(w.r2.x)).rem_euclid(2.0 * PI);
        let h = d1 + r * theta + d2;
        let total = w.total_length(&p1, &p2);
        assert!((total - h.hypot(p2.z - p1.z)).abs() < 1e-14, "{total}");
    }

    #[test]
    fn missing_segment_and_inside_points_do_not_wrap() {
        let q = Quadrant::ALL;
        assert_eq!(wrap(0.02, 1.0, q, &Point3::new(-0.1, 0.03, 0.0), &Point3::new(0.1, 0.03, 0.0)).status, Status::NoWrap);
        assert_eq!(wrap(0.02, 1.0, q, &Point3::new(-0.01, 0.0, 0.0), &Point3::new(0.1, 0.0, 0.0)).status, Status::InsideRadius);
        // Both tangent points beyond the end of a short cylinder.
        assert_eq!(wrap(0.02, 0.01, q, &Point3::new(-0.1, 0.0, 0.1), &Point3::new(0.1, 0.001, 0.1)).status, Status::NoWrap);
    }

    #[test]
    fn quadrant_keeps_the_path_on_its_side() {
        // The straight line passes on +y, but the quadrant "-y" forces the long way.
        let p1 = Point3::new(-0.1, 0.005, 0.0);
        let p2 = Point3::new(0.1, 0.005, 0.0);
        let free = wrap(0.02, 1.0, Quadrant::ALL, &p1, &p2);
        let neg = wrap(0.02, 1.0, Quadrant::parse("-y").unwrap(), &p1, &p2);
        assert!(free.display[DISPLAY_POINTS / 2].y > 0.0);
        assert!(neg.display[DISPLAY_POINTS / 2].y < 0.0);
        assert!(neg.total_length(&p1, &p2) > free.total_length(&p1, &p2));
    }

    #[test]
    fn length_gradient_matches_central_differences() {
        let p1 = Point3::new(-0.07, 0.012, -0.02);
        let p2 = Point3::new(0.05, -0.03, 0.04);
        for q in [Quadrant::ALL, Quadrant::parse("x").unwrap(), Quadrant::parse("-y").unwrap()] {
            let w = wrap(0.025, 1.0, q, &p1, &p2);
            assert!(w.status.wraps());
            let h = 1e-6;
            for k in 0..3 {
                let mut e = Vector3::zeros();
                e[k] = h;
                let f = |a: Point3<f64>, b: Point3<f64>| wrap(0.025, 1.0, q, &a, &b).total_length(&a, &b);
                let g1 = (f(p1 + e, p2) - f(p1 - e, p2)) / (2.0 * h);
                let g2 = (f(p1, p2 + e) - f(p1, p2 - e)) / (2.0 * h);
                assert!((g1 - w.grad1[k]).abs() < 1e-8, "{q:?} p1[{k}]: {g1} vs {}", w.grad1[k]);
                assert!((g2 - w.grad2[k]).abs() < 1e-8, "{q:?} p2[{k}]: {g2} vs {}", w.grad2[k]);
            }
        }
    }
}
