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

#[cfg(test)]
use super::DISPLAY_POINTS;
use super::{dsign, sample_display, Quadrant, Status, Wrap};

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

/// OpenSim's decision: the status if the segment wraps, else the no-wrap status.
fn decide(
    radius: f64,
    quadrant: Quadrant,
    p1: &Point3<f64>,
    p2: &Point3<f64>,
) -> Result<Status, Status> {
    let r2 = radius * radius;
    let rho1 = p1.x.hypot(p1.y);
    let rho2 = p2.x.hypot(p2.y);
    if rho1 * rho1 < r2 || rho2 * rho2 < r2 {
        return Err(Status::InsideRadius);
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
            return Err(Status::NoWrap);
        }
        status = Status::Mandatory;
    } else if quadrant.on_side(p1[ax]) || quadrant.on_side(p2[ax]) {
        if crosses {
            status = Status::Mandatory;
        } else if !(dsign(p1[ax]) != dsign(p2[ax]) && dsign(near12[ax]) != quadrant.sign) {
            return Err(Status::NoWrap);
        }
    }
    Ok(status)
}

/// The exact shortest wrap of segment p1-p2 (m, cylinder frame) over a cylinder of `radius` and `length` (m).
pub fn wrap(
    radius: f64,
    length: f64,
    quadrant: Quadrant,
    p1: &Point3<f64>,
    p2: &Point3<f64>,
) -> Wrap {
    let status = match decide(radius, quadrant, p1, p2) {
        Ok(s) => s,
        Err(s) => return Wrap::none(s),
    };
    let r2 = radius * radius;
    let rho1 = p1.x.hypot(p1.y);
    let rho2 = p2.x.hypot(p2.y);
    let c = Candidates {
        phi1: p1.y.atan2(p1.x),
        beta1: (radius / rho1).acos(),
        phi2: p2.y.atan2(p2.x),
        beta2: (radius / rho2).acos(),
    };
    let (sense, far_side) = if quadrant.constrained() {
        constrained_sense(&c, radius, quadrant, p1, p2)
    } else if c.arc(1.0) <= c.arc(-1.0) {
        (1.0, false)
    } else {
        (-1.0, false)
    };

    let theta = c.arc(sense);
    let d1 = (rho1 * rho1 - r2).max(0.0).sqrt();
    let d2 = (rho2 * rho2 - r2).max(0.0).sqrt();
    let arc = radius * theta;
    let h = d1 + arc + d2;
    let dz = p2.z - p1.z;
    let (z1, z2) = if h > 0.0 {
        (p1.z + dz * d1 / h, p1.z + dz * (d1 + arc) / h)
    } else {
        (p1.z, p2.z)
    };
    // OpenSim's length check, on its own tangent points.
    let (c1z, c2z) = opensim_check_z(
        radius,
        p1,
        p2,
        &at_angle(radius, c.t1(sense), p1.z),
        &at_angle(radius, c.t2(sense), p2.z),
        far_side,
    );
    let half = 0.5 * length;
    if (c1z < -half || c1z > half) && (c2z < -half || c2z > half) {
        return Wrap::none(Status::NoWrap);
    }
    let a1 = c.t1(sense);
    let (display, n_display) =
        sample_display(|t| at_angle(radius, a1 + sense * theta * t, z1 + (z2 - z1) * t));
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

/// OpenSim's limit on restarts of its tangent-point adjustment, and its
/// tangency threshold (0.1 degree between the tangent line and the helix).
const OPENSIM_MAX_ITERATIONS: usize = 100;
const OPENSIM_TANGENCY: f64 = 0.1 * PI / 180.0;
/// OpenSim samples its helix in pieces of about 2 mm; the adjustment looks
/// at the first and last sample.
const OPENSIM_SAMPLE: f64 = 0.002;

/// OpenSim 4.6's WrapCylinder path (same decision as [`wrap`]).
///
/// Its tangent points are not the exact ones: the first guesses are the
/// tangent points in the horizontal planes of p1 and p2, chosen among the
/// four candidates (unconstrained: the pair whose radial directions are
/// closest; constrained: by the active side), each slid along its surface
/// line to the plane through p1, p2 and an apex point of the cylinder (if
/// that moves it towards the other end). The surface path is the helix
/// between them (length from the unrolled right triangle, the long way
/// round when the constrained choice says so). When OpenSim samples the
/// helix (`adjust`), it then moves each tangent point axially, by 1.5 times
/// the step to the closest approach of the line from the end point through
/// the second helix sample, until both lines meet the helix within 0.1
/// degree of the same slope (at most 100 restarts).
///
/// OpenSim skips that adjustment when its wrap result is flagged as a
/// single wrap and the visualizer is off (the helix is then one chord);
/// `wrap_opensim` follows that case: it reproduces the OpenSim 4.6 fixture
/// lengths of the capsule ligaments to 1e-15 m, where the adjusted variant
/// ([`wrap_opensim_adjusted`]) differs by up to 0.14 mm. Either way the
/// surface length is the unrolled helix, sqrt((r theta)^2 + dz^2).
pub fn wrap_opensim(
    radius: f64,
    length: f64,
    quadrant: Quadrant,
    p1: &Point3<f64>,
    p2: &Point3<f64>,
) -> Wrap {
    opensim_path(radius, length, quadrant, p1, p2, false)
}

/// [`wrap_opensim`] with OpenSim's tangent-point adjustment, as OpenSim
/// runs it when it samples the helix finely (visualizer on, or a path
/// without its single-wrap shortcut).
pub fn wrap_opensim_adjusted(
    radius: f64,
    length: f64,
    quadrant: Quadrant,
    p1: &Point3<f64>,
    p2: &Point3<f64>,
) -> Wrap {
    opensim_path(radius, length, quadrant, p1, p2, true)
}

fn opensim_path(
    radius: f64,
    length: f64,
    quadrant: Quadrant,
    p1: &Point3<f64>,
    p2: &Point3<f64>,
    adjust: bool,
) -> Wrap {
    let status = match decide(radius, quadrant, p1, p2) {
        Ok(s) => s,
        Err(s) => return Wrap::none(s),
    };
    let rho1 = p1.x.hypot(p1.y);
    let rho2 = p2.x.hypot(p2.y);
    let c = Candidates {
        phi1: p1.y.atan2(p1.x),
        beta1: (radius / rho1).acos(),
        phi2: p2.y.atan2(p2.x),
        beta2: (radius / rho2).acos(),
    };
    let r1a = at_angle(radius, c.phi1 + c.beta1, p1.z);
    let r1b = at_angle(radius, c.phi1 - c.beta1, p1.z);
    let r2a = at_angle(radius, c.phi2 + c.beta2, p2.z);
    let r2b = at_angle(radius, c.phi2 - c.beta2, p2.z);
    let radial = |p: &Point3<f64>| Vector3::new(p.x, p.y, 0.0) / radius;
    let (p11, p22) = (Point3::new(0.0, 0.0, p1.z), Point3::new(0.0, 0.0, p2.z));
    let (mut r1, mut r2, far_side, long_wrap) = if quadrant.constrained() {
        let (sense, far_side) = constrained_sense(&c, radius, quadrant, p1, p2);
        let (r1, r2) = if sense > 0.0 { (r1a, r2b) } else { (r1b, r2a) };
        // OpenSim's long-wrap test: the tangent points' radial directions
        // against the directions from the end points to them.
        let sum_musc = (r1 - p1) + (r2 - p2);
        let sum_r = (r1 - p11) + (r2 - p22);
        (r1, r2, far_side, sum_r.dot(&sum_musc) < 0.0)
    } else {
        let (u1a, u1b, u2a, u2b) = (radial(&r1a), radial(&r1b), radial(&r2a), radial(&r2b));
        let (d1, d2, d3, d4) = (u1a.dot(&u2a), u1a.dot(&u2b), u1b.dot(&u2a), u1b.dot(&u2b));
        let (r1, r2) = if d1 > d2 && d1 > d3 && d1 > d4 {
            (r1a, r2a)
        } else if d2 > d3 && d2 > d4 {
            (r1a, r2b)
        } else if d3 > d4 {
            (r1b, r2a)
        } else {
            (r1b, r2b)
        };
        (r1, r2, false, false)
    };
    let (z1, z2) = opensim_check_z(radius, p1, p2, &r1, &r2, far_side);
    r1.z = z1;
    r2.z = z2;
    let half = 0.5 * length;
    if (r1.z < -half || r1.z > half) && (r2.z < -half || r2.z > half) {
        return Wrap::none(Status::NoWrap);
    }
    let sense = if long_wrap { -1.0 } else { 1.0 };
    let mut iterations = 0;
    loop {
        let (u, v) = (radial(&r1), radial(&r2));
        let mut theta = (u.dot(&v) / (u.norm() * v.norm())).clamp(-1.0, 1.0).acos();
        if long_wrap {
            theta = 2.0 * PI - theta;
        }
        let axial = r2.z - r1.z;
        let surface = (radius * theta).hypot(axial);
        let axis = unit_or(u.cross(&v), Vector3::z());
        let z_start = r1.z;
        // Point of the helix at fraction t: r1's radial direction turned by
        // sense * t * theta about `axis`, raised by t * axial.
        let helix = |t: f64| {
            let rot = nalgebra::Rotation3::from_axis_angle(
                &nalgebra::Unit::new_unchecked(axis),
                sense * t * theta,
            );
            let w = rot * (radius * u);
            Point3::new(w.x, w.y, z_start + t * axial)
        };
        let n = (surface / OPENSIM_SAMPLE) as usize;
        if adjust && n >= 2 && iterations < OPENSIM_MAX_ITERATIONS {
            let t = 1.0 / n as f64;
            let (w1, w2) = (helix(t), helix(1.0 - t));
            let moved1 = adjust_tangent_point(p1, &mut r1, &w1);
            let moved2 = adjust_tangent_point(p2, &mut r2, &w2);
            if moved1 || moved2 {
                iterations += 1;
                continue;
            }
        }
        let (display, n_display) = sample_display(helix);
        return Wrap {
            status,
            r1,
            r2,
            surface_length: surface,
            grad1: Vector3::zeros(),
            grad2: Vector3::zeros(),
            display,
            n_display,
        }
        .finish(p1, p2);
    }
}

fn unit_or(v: Vector3<f64>, fallback: Vector3<f64>) -> Vector3<f64> {
    let n = v.norm();
    if n > 0.0 {
        v / n
    } else {
        fallback
    }
}

/// OpenSim's tangent-point adjustment: if the line from `p` to `r` and the
/// chord from `r` to the helix sample `w` differ in slope by more than the
/// threshold, move `r` along its surface line by 1.5 times the step to the
/// point of that line closest to the line through `p` and `w`.
fn adjust_tangent_point(p: &Point3<f64>, r: &mut Point3<f64>, w: &Point3<f64>) -> bool {
    let z = Vector3::z();
    let pr = unit_or(*r - p, Vector3::zeros());
    let rw = unit_or(w - *r, Vector3::zeros());
    let alpha = pr.dot(&z).clamp(-1.0, 1.0).acos();
    let omega = rw.dot(&z).clamp(-1.0, 1.0).acos();
    if (alpha - omega).abs() <= OPENSIM_TANGENCY {
        return false;
    }
    // Closest approach of the line p + s (w - p) to the surface line through r.
    let d1 = w - p;
    let off = p - Point3::new(r.x, r.y, p.z);
    let (a, b, dd, e) = (d1.dot(&d1), d1.z, d1.dot(&off), off.z);
    let denom = a - b * b;
    if denom.abs() > 1e-300 {
        let t = (a * e - b * dd) / denom;
        let z_int = p.z + t;
        r.z += 1.5 * (z_int - r.z);
    }
    true
}

/// The sense OpenSim's WrapCylinder picks when a quadrant is set, and its
/// `far_side_wrap` flag (which apex its length check uses): the
/// tangent-point candidates lying on the active side decide, the first end
/// point's before the second's.
fn constrained_sense(
    c: &Candidates,
    radius: f64,
    q: Quadrant,
    p1: &Point3<f64>,
    p2: &Point3<f64>,
) -> (f64, bool) {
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
fn opensim_check_z(
    radius: f64,
    p1: &Point3<f64>,
    p2: &Point3<f64>,
    r1: &Point3<f64>,
    r2: &Point3<f64>,
    far_side: bool,
) -> (f64, f64) {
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
    let plane = (p1 - apex)
        .normalize()
        .cross(&(p2 - apex).normalize())
        .normalize();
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
        assert_eq!(
            wrap(
                0.02,
                1.0,
                q,
                &Point3::new(-0.1, 0.03, 0.0),
                &Point3::new(0.1, 0.03, 0.0)
            )
            .status,
            Status::NoWrap
        );
        assert_eq!(
            wrap(
                0.02,
                1.0,
                q,
                &Point3::new(-0.01, 0.0, 0.0),
                &Point3::new(0.1, 0.0, 0.0)
            )
            .status,
            Status::InsideRadius
        );
        // Both tangent points beyond the end of a short cylinder.
        assert_eq!(
            wrap(
                0.02,
                0.01,
                q,
                &Point3::new(-0.1, 0.0, 0.1),
                &Point3::new(0.1, 0.001, 0.1)
            )
            .status,
            Status::NoWrap
        );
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
    fn opensim_mode_is_longer_and_its_adjustment_approaches_the_exact_path() {
        let r = 0.018;
        let p1 = Point3::new(-0.03, 0.01, -0.02);
        let p2 = Point3::new(0.025, 0.012, 0.035);
        let exact = wrap(r, 0.5, Quadrant::ALL, &p1, &p2);
        let slid = wrap_opensim(r, 0.5, Quadrant::ALL, &p1, &p2);
        let adjusted = wrap_opensim_adjusted(r, 0.5, Quadrant::ALL, &p1, &p2);
        assert_eq!(slid.status, Status::Mandatory);
        let (le, ls, la) = (
            exact.total_length(&p1, &p2),
            slid.total_length(&p1, &p2),
            adjusted.total_length(&p1, &p2),
        );
        // The exact path is the shortest; OpenSim's points lie on the same
        // surface lines (same angles about the axis), only their heights differ.
        assert!(ls > le && la >= le, "{le} {ls} {la}");
        for (a, b) in [
            (slid.r1, exact.r1),
            (slid.r2, exact.r2),
            (adjusted.r1, exact.r1),
        ] {
            assert!((a.x - b.x).abs() < 1e-15 && (a.y - b.y).abs() < 1e-15);
        }
        // The adjustment stops within OpenSim's 0.1 degree of tangency, which
        // leaves it within a small fraction of the slid path's excess.
        assert!(la - le < 0.2 * (ls - le), "{le} {ls} {la}");
        // The surface length is the unrolled helix between its tangent points.
        let theta = (slid.r1.y.atan2(slid.r1.x) - slid.r2.y.atan2(slid.r2.x)).rem_euclid(2.0 * PI);
        let theta = theta.min(2.0 * PI - theta);
        assert!((slid.surface_length - (r * theta).hypot(slid.r2.z - slid.r1.z)).abs() < 1e-15);
    }

    #[test]
    fn length_gradient_matches_central_differences() {
        let p1 = Point3::new(-0.07, 0.012, -0.02);
        let p2 = Point3::new(0.05, -0.03, 0.04);
        for q in [
            Quadrant::ALL,
            Quadrant::parse("x").unwrap(),
            Quadrant::parse("-y").unwrap(),
        ] {
            let w = wrap(0.025, 1.0, q, &p1, &p2);
            assert!(w.status.wraps());
            let h = 1e-6;
            for k in 0..3 {
                let mut e = Vector3::zeros();
                e[k] = h;
                let f = |a: Point3<f64>, b: Point3<f64>| {
                    wrap(0.025, 1.0, q, &a, &b).total_length(&a, &b)
                };
                let g1 = (f(p1 + e, p2) - f(p1 - e, p2)) / (2.0 * h);
                let g2 = (f(p1, p2 + e) - f(p1, p2 - e)) / (2.0 * h);
                assert!(
                    (g1 - w.grad1[k]).abs() < 1e-8,
                    "{q:?} p1[{k}]: {g1} vs {}",
                    w.grad1[k]
                );
                assert!(
                    (g2 - w.grad2[k]).abs() < 1e-8,
                    "{q:?} p2[{k}]: {g2} vs {}",
                    w.grad2[k]
                );
            }
        }
    }
}
