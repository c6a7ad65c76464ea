//! Wrapping over a sphere centred at the origin.
//!
//! Decision as OpenSim's WrapSphere: no wrap if an end point is inside; the
//! straight segment must cross the sphere (both intersections strictly
//! between the end points), which OpenSim reports as `wrapped` (not
//! `mandatory`) when unconstrained; with a quadrant, a segment that misses
//! the sphere still wraps when its end points lie on both sides of the
//! constraint plane and its closest point to the centre is on the inactive
//! side, and the tangent points are flipped to the active side.
//!
//! The path is the exact shortest one: a great circle in the plane through
//! the centre and both end points, tangent to the lines from them. Where
//! OpenSim's constrained far-side wrap reports a negative surface length
//! (its angle is negated), the positive length of the same arc is used here.

use std::f64::consts::PI;

use nalgebra::{Point3, Vector3};

use super::{dsign, sample_display, Quadrant, Status, Wrap};

/// The great-circle wrap of segment p1-p2 (m, sphere frame) over a sphere of `radius` (m).
pub fn wrap(radius: f64, quadrant: Quadrant, p1: &Point3<f64>, p2: &Point3<f64>) -> Wrap {
    let v1 = p1.coords;
    let v2 = p2.coords;
    let (n1, n2) = (v1.norm(), v2.norm());
    if n1 < radius || n2 < radius {
        return Wrap::none(Status::InsideRadius);
    }
    let d = v1 - v2;
    let a = d.dot(&d);
    let b = 2.0 * v2.dot(&d);
    let c = v2.dot(&v2) - radius * radius;
    let disc = b * b - 4.0 * a * c;
    let crosses = disc >= 0.0 && a > 0.0 && {
        let l1 = (-b + disc.sqrt()) / (2.0 * a);
        let l2 = (-b - disc.sqrt()) / (2.0 * a);
        0.0 < l1 && l1 < 1.0 && 0.0 < l2 && l2 < 1.0 && l1 > l2
    };
    // OpenSim returns before looking at the quadrant if the segment misses.
    let mut status = Status::Wrapped;
    if !crosses {
        return Wrap::none(Status::NoWrap);
    }
    // Plane of the great circle: through the centre and both end points.
    let mut normal = d.cross(&v2);
    if normal.norm() < 1e-12 * a.max(1e-30) {
        // The line passes through the centre: any plane containing it will do.
        let helper = if v1.x.abs() < 0.9 * n1 {
            Vector3::x()
        } else {
            Vector3::y()
        };
        normal = d.cross(&helper);
    }
    let normal = normal.normalize();
    let e1 = v1 / n1;
    let e2 = normal.cross(&e1);
    let phi1 = 0.0;
    let phi2 = v2.dot(&e2).atan2(v2.dot(&e1));
    let beta1 = (radius / n1).acos();
    let beta2 = (radius / n2).acos();
    let t1 = |s: f64| phi1 + s * beta1;
    let t2 = |s: f64| phi2 - s * beta2;
    let arc = |s: f64| (s * (t2(s) - t1(s))).rem_euclid(2.0 * PI);
    let at = |ang: f64| Point3::from(radius * (ang.cos() * e1 + ang.sin() * e2));

    let mut sense = if arc(1.0) <= arc(-1.0) { 1.0 } else { -1.0 };
    if quadrant.constrained() {
        let ax = quadrant.axis;
        if quadrant.on_side(p1[ax]) || quadrant.on_side(p2[ax]) {
            // Closest point of the line to the centre.
            let t = -v1.dot(&(v2 - v1)) / (v2 - v1).norm_squared();
            let mm = v1 + (v2 - v1) * t;
            if mm.norm_squared() < radius * radius && t > 0.0 && t < 1.0 {
                status = Status::Mandatory;
            } else if !(dsign(p1[ax]) != dsign(p2[ax]) && dsign(mm[ax]) != quadrant.sign) {
                return Wrap::none(Status::NoWrap);
            }
        }
        if !(quadrant.on_side(p1[ax]) && quadrant.on_side(p2[ax])) {
            // OpenSim: the candidate at p1 facing the centre from both end
            // points, flipped if the path then bends away from the active side.
            let toward = (-v1 - v2).normalize();
            let ra = at(t1(1.0));
            let rb = at(t1(-1.0));
            sense = if ra.coords.normalize().dot(&toward) > rb.coords.normalize().dot(&toward) {
                1.0
            } else {
                -1.0
            };
            let mut axis = Vector3::zeros();
            axis[ax] = quadrant.sign as f64;
            let pull = (at(t1(sense)) - p1) + (at(t2(sense)) - p2);
            if pull.dot(&axis) < 0.0 {
                sense = -sense;
            }
        }
    }
    let theta = arc(sense);
    let a1 = t1(sense);
    let (display, n_display) = sample_display(|t| at(a1 + sense * theta * t));
    Wrap {
        status,
        r1: at(a1),
        r2: at(t2(sense)),
        surface_length: radius * theta,
        grad1: Vector3::zeros(),
        grad2: Vector3::zeros(),
        display,
        n_display,
    }
    .finish(p1, p2)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn great_circle_path_is_tangent_and_its_gradient_exact() {
        let r = 0.03;
        let p1 = Point3::new(-0.09, 0.01, 0.02);
        let p2 = Point3::new(0.07, 0.004, -0.03);
        let w = wrap(r, Quadrant::ALL, &p1, &p2);
        assert_eq!(w.status, Status::Wrapped);
        for (p, t) in [(p1, w.r1), (p2, w.r2)] {
            assert!((t.coords.norm() - r).abs() < 1e-15);
            assert!((p - t).dot(&t.coords).abs() < 1e-15);
        }
        let f =
            |a: Point3<f64>, b: Point3<f64>| wrap(r, Quadrant::ALL, &a, &b).total_length(&a, &b);
        let h = 1e-6;
        for k in 0..3 {
            let mut e = Vector3::zeros();
            e[k] = h;
            let g1 = (f(p1 + e, p2) - f(p1 - e, p2)) / (2.0 * h);
            let g2 = (f(p1, p2 + e) - f(p1, p2 - e)) / (2.0 * h);
            assert!((g1 - w.grad1[k]).abs() < 1e-8 && (g2 - w.grad2[k]).abs() < 1e-8);
        }
    }

    #[test]
    fn missing_segment_does_not_wrap() {
        let w = wrap(
            0.03,
            Quadrant::ALL,
            &Point3::new(-0.1, 0.05, 0.0),
            &Point3::new(0.1, 0.05, 0.0),
        );
        assert_eq!(w.status, Status::NoWrap);
        let w = wrap(
            0.03,
            Quadrant::ALL,
            &Point3::new(-0.01, 0.0, 0.0),
            &Point3::new(0.1, 0.05, 0.0),
        );
        assert_eq!(w.status, Status::InsideRadius);
    }
}
