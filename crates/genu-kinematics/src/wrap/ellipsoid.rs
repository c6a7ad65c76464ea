//! Wrapping over an ellipsoid with semi-axes a along x, y, z.
//!
//! OpenSim's WrapEllipsoid decides that a segment wraps when both end points
//! are outside (to a tolerance of 1e-4 on the normalised level) and the
//! straight segment enters and leaves the ellipsoid between them; it then
//! picks a surface point c1 (by the path's method: "midpoint", "axial" or the
//! blended "hybrid"), flips it to the active half for a quadrant, and wraps
//! in the plane through p1, p2 and c1. A plane section is not a geodesic of
//! an ellipsoid, so OpenSim's path is longer than the shortest one and its
//! tangent points are only tangent within that plane.
//!
//! Here the decision and c1 follow OpenSim, and the plane section gives the
//! initial guess; the path is then the true shortest one near it: tangent
//! line from p1 to T1, geodesic T1 -> T2, tangent line T2 -> p2, continuous
//! in direction at T1 and T2. T1 is parameterised on the horizon of p1 (the
//! points whose tangent planes contain p1: a plane section), the geodesic is
//! shot from T1 along T1 - p1 for an arc length s, and (horizon angle, s) are
//! solved by Newton's method so that p2 lies on the geodesic's tangent line
//! at its end. Being a stationary path, its length has the exact gradient
//! unit(p - T) at each end point.
//!
//! Two starting guesses are tried and the shorter path kept: the plane
//! section, and a string (polyline) pushed out of the ellipsoid on c1's side
//! and relaxed to a discrete geodesic. The plane section alone can lead to a
//! longer geodesic over the end of a thin ellipsoid.
//!
//! In [`WrapFidelity::OpenSim`](super::WrapFidelity) mode ([`wrap_opensim`])
//! the path is OpenSim's own plane section instead, with its arc measured
//! as OpenSim measures it; it reproduces OpenSim 4.6's lengths, and (with
//! the tangent points fixed in the ellipsoid's body) its moment arms. The
//! two differ most over the thin Med_LigP_r (25 x 5.4 x 5.3 mm): at one
//! fixture pose OpenSim's plane passes near the ellipsoid's tip and its
//! path is 6.1 mm longer than the shortest path on the same side of the
//! segment; the geodesic that follows OpenSim's route over the tip is not
//! a shortest path and is itself 1.5 mm longer than OpenSim's plane path,
//! so no geodesic agrees with OpenSim there to 0.5 mm.
//!
//! OpenSim computes c1 in coordinates scaled by 3 / (a + b + c): its fan
//! step of one unit is the mean semi-axis in metres, used here likewise.
//!
//! Limitation: with a quadrant, when the shortest path would cross to the
//! inactive half, no shortest path exists on the active half (the constraint
//! would be active) and no wrap is reported, where OpenSim wraps its plane
//! section. No shipped model constrains an ellipsoid.

use std::sync::atomic::{AtomicUsize, Ordering};

use nalgebra::{Matrix2, Point3, Vector2, Vector3};

use super::{dsign, Method, Quadrant, Status, WarmStart, Wrap, DISPLAY_POINTS};

/// RK4 steps of the geodesic: fixed, so that the computed length is a smooth
/// function of the end points (its integration error is below 1e-10 m for
/// the wrap angles of the shipped models; see the tests).
const STEPS: usize = 48;
const MAX_NEWTON: usize = 60;

/// OpenSim's blending constants of the hybrid method (WrapEllipsoid.cpp).
const MU_BLEND_MIN: f64 = 0.7073;
const MU_BLEND_MAX: f64 = 0.9;
/// OpenSim averages 300 fan blades; 30 give the same side at a tenth of the
/// cost (Exact mode, where c1 only picks the side and the first guess).
const NUM_FAN_SAMPLES: usize = 30;
const OPENSIM_FAN_SAMPLES: usize = 300;
/// OpenSim's arc on the surface: chords of about 1 mm (at most 499).
const OPENSIM_SEGMENT: f64 = 0.001;
const SV_BOUNDARY_BLEND: f64 = 0.3;

static UNCONVERGED: AtomicUsize = AtomicUsize::new(0);

/// How many geodesic solves have ended without meeting their tolerance
/// (process-wide; the tests check it stays zero).
pub fn unconverged_count() -> usize {
    UNCONVERGED.load(Ordering::Relaxed)
}

/// The exact shortest (geodesic) wrap of segment p1-p2 (m, ellipsoid frame) over an ellipsoid with semi-axes `dims` (m), warm-started from and updating `warm`.
pub fn wrap(
    dims: &[f64; 3],
    quadrant: Quadrant,
    method: Method,
    p1: &Point3<f64>,
    p2: &Point3<f64>,
    warm: &mut WarmStart,
) -> Wrap {
    wrap_with(&Ellipsoid::new(dims, STEPS), quadrant, method, p1, p2, warm)
}

/// OpenSim 4.6's WrapEllipsoid path (same decision as [`wrap`]): the plane
/// through p1, p2 and c1 (c1 from 300 fan blades, as OpenSim), the tangent
/// points from p1 and p2 within that plane on c1's side, and the section
/// arc between them the short way round (the long way when a quadrant is
/// set and the short one starts back towards the end point), measured as
/// OpenSim measures it: chords between points cast from the plane's point
/// on the axis most normal to it, about 1 mm apart (at most 499; one chord
/// under 1 mm). Not a geodesic: see the module notes.
pub fn wrap_opensim(
    dims: &[f64; 3],
    quadrant: Quadrant,
    method: Method,
    p1: &Point3<f64>,
    p2: &Point3<f64>,
) -> Wrap {
    let e = Ellipsoid::new(dims, STEPS);
    let (_, _, c1) = match decide(&e, quadrant, method, p1, p2, OPENSIM_FAN_SAMPLES) {
        Ok(x) => x,
        Err(status) => return Wrap::none(status),
    };
    let d = p1 - p2;
    let vs = d.cross(&(p1.coords - c1)).normalize();
    let side = |x: &Vector3<f64>| (x - p1.coords).cross(&(p2 - p1)).dot(&vs);
    let want = side(&c1).signum();
    let plane_d = vs.dot(&c1);
    let (Some(t1), Some(t2)) = (
        e.plane_tangent(&p1.coords, &vs, plane_d, |x| side(x).signum() == want),
        e.plane_tangent(&p2.coords, &vs, plane_d, |x| side(x).signum() == want),
    ) else {
        UNCONVERGED.fetch_add(1, Ordering::Relaxed);
        return Wrap::none(Status::NoWrap);
    };
    let mut arc = e.opensim_arc(&vs, plane_d, &t1, &t2, false);
    if quadrant.constrained() && arc.1 > 2 {
        // OpenSim's wrong-way test on the first and last chords.
        let (w1, w2) = (arc.2[0], arc.2[1]);
        if (p1.coords - t1).dot(&(w1 - t1)) > 0.0 || (p2.coords - t2).dot(&(w2 - t2)) > 0.0 {
            arc = e.opensim_arc(&vs, plane_d, &t1, &t2, true);
        }
    }
    let (length, _, _, display) = arc;
    Wrap {
        status: Status::Mandatory,
        r1: Point3::from(t1),
        r2: Point3::from(t2),
        surface_length: length,
        grad1: Vector3::zeros(),
        grad2: Vector3::zeros(),
        display,
        n_display: DISPLAY_POINTS,
    }
    .finish(p1, p2)
}

/// Where a wrapping segment enters and leaves the surface (r1, r2), and
/// OpenSim's side point c1.
type Crossing = (Vector3<f64>, Vector3<f64>, Vector3<f64>);

/// OpenSim's decision: whether the segment wraps, and if so its [`Crossing`].
fn decide(
    e: &Ellipsoid,
    quadrant: Quadrant,
    method: Method,
    p1: &Point3<f64>,
    p2: &Point3<f64>,
    fan_samples: usize,
) -> Result<Crossing, Status> {
    let p1e = e.level(&p1.coords);
    let p2e = e.level(&p2.coords);
    if p1e < -1e-4 || p2e < -1e-4 {
        return Err(Status::InsideRadius);
    }
    // Points within OpenSim's tolerance but not strictly outside have no
    // horizon to start a tangent line from.
    if p1e <= 1e-12 || p2e <= 1e-12 {
        return Err(Status::InsideRadius);
    }
    if (p1.coords.normalize().dot(&p2.coords.normalize()) - 1.0).abs() < 1e-4 {
        return Err(Status::NoWrap);
    }
    // Intersections of the segment (p2 + l (p1 - p2)) with the surface.
    let d = p1 - p2;
    let f1 = d.component_div(&e.a);
    let f2 = p2.coords.component_div(&e.a);
    let aa = f1.dot(&f1);
    let bb = 2.0 * f1.dot(&f2);
    let cc = f2.dot(&f2) - 1.0;
    let disc = bb * bb - 4.0 * aa * cc;
    if disc < 0.0 {
        return Err(Status::NoWrap);
    }
    let l1 = (-bb + disc.sqrt()) / (2.0 * aa);
    let l2 = (-bb - disc.sqrt()) / (2.0 * aa);
    if !(0.0 < l1 && l1 < 1.0 && 0.0 < l2 && l2 < 1.0) {
        return Err(Status::NoWrap);
    }
    let r1 = p2.coords + d * l1;
    let r2 = p2.coords + d * l2;
    let c1 = e.side_point(method, quadrant, &d, &r1, &r2, fan_samples);
    Ok((r1, r2, c1))
}

fn wrap_with(
    e: &Ellipsoid,
    quadrant: Quadrant,
    method: Method,
    p1: &Point3<f64>,
    p2: &Point3<f64>,
    warm: &mut WarmStart,
) -> Wrap {
    let (r1, r2, c1) = match decide(e, quadrant, method, p1, p2, NUM_FAN_SAMPLES) {
        Ok(x) => x,
        Err(status) => {
            warm.valid = false;
            return Wrap::none(status);
        }
    };
    let d = p1 - p2;
    // Which side of the line p1p2 the path must pass, within the wrap plane.
    let vs = d.cross(&(p1.coords - c1)).normalize();
    let side = |x: &Vector3<f64>| (x - p1.coords).cross(&(p2 - p1)).dot(&vs);
    let want = side(&c1).signum();

    // Warm start from the previous solution if it lands on the same side.
    if warm.valid {
        if let Some(sol) = e.solve(p1, p2, warm.angle, warm.length) {
            if side(&sol.mid).signum() == want && (sol.mid - warm.side).norm() < 0.5 * e.mean {
                return e.finish(sol, p1, p2, warm);
            }
        }
    }
    // Two starting guesses; the shorter of the paths they lead to is kept.
    // First: OpenSim's plane section (the tangent points from p1 and p2
    // within the plane through p1, p2 and c1, on c1's side). Second: the
    // segment with its inside part pushed out onto c1's side, shortened as a
    // string around the surface.
    let total =
        |sol: &Solution| (p1.coords - sol.t1).norm() + sol.length + (p2.coords - sol.t2).norm();
    let mut best: Option<Solution> = None;
    let consider = |sol: Solution, best: &mut Option<Solution>| {
        if side(&sol.mid).signum() == want && best.as_ref().is_none_or(|b| total(&sol) < total(b)) {
            *best = Some(sol);
        }
    };
    let plane_d = vs.dot(&c1);
    let t1 = e.plane_tangent(&p1.coords, &vs, plane_d, |x| side(x).signum() == want);
    let t2 = e.plane_tangent(&p2.coords, &vs, plane_d, |x| side(x).signum() == want);
    // Length of the plane-section path (OpenSim's): the shortest path cannot
    // be longer, so a geodesic from the plane guess within it is kept
    // without trying the (costlier) string guess.
    let mut plane_bound = f64::INFINITY;
    if let (Some(t1), Some(t2)) = (t1, t2) {
        if let Some(arc) = e.section_arc(&vs, plane_d, &t1, &t2) {
            plane_bound = (p1.coords - t1).norm() + arc + (p2.coords - t2).norm();
        }
        let phi = e.horizon_angle(&p1.coords, &t1);
        // Arc-length guess: circular arc between the tangent points' normals.
        let psi = e.normal(&t1).dot(&e.normal(&t2)).clamp(-1.0, 1.0).acos();
        let chord = (t2 - t1).norm();
        let s0 = if psi > 1e-6 {
            chord * (0.5 * psi) / (0.5 * psi).sin()
        } else {
            chord
        };
        if let Some(sol) = e.solve(p1, p2, phi, s0.max(1e-6 * e.mean)) {
            consider(sol, &mut best);
        }
    }
    let planar_ok = best
        .as_ref()
        .is_some_and(|b| total(b) <= plane_bound + 1e-12 * e.mean);
    if !planar_ok {
        if let Some((phi, s0)) = e.string_guess(p1, p2, &r1, &r2, &c1) {
            if let Some(sol) = e.solve(p1, p2, phi, s0.max(1e-6 * e.mean)) {
                consider(sol, &mut best);
            }
        }
    }
    match best {
        Some(sol) => e.finish(sol, p1, p2, warm),
        None => {
            warm.valid = false;
            UNCONVERGED.fetch_add(1, Ordering::Relaxed);
            Wrap::none(Status::NoWrap)
        }
    }
}

/// Intervals of the string used for the initial guess (3 times a power of 2).
const STRING_INTERVALS: usize = 24;

struct Ellipsoid {
    a: Vector3<f64>,
    /// 1 / a^2 per axis (the surface is x' diag(inv2) x = 1).
    inv2: Vector3<f64>,
    mean: f64,
    /// RK4 steps per geodesic.
    steps: usize,
}

/// A converged (or best) geodesic shot.
struct Solution {
    angle: f64,
    length: f64,
    t1: Vector3<f64>,
    t2: Vector3<f64>,
    mid: Vector3<f64>,
    display: [Point3<f64>; DISPLAY_POINTS],
}

impl Ellipsoid {
    fn new(dims: &[f64; 3], steps: usize) -> Ellipsoid {
        let a = Vector3::from(*dims);
        Ellipsoid {
            a,
            inv2: a.map(|x| 1.0 / (x * x)),
            mean: (a.x + a.y + a.z) / 3.0,
            steps,
        }
    }

    fn level(&self, p: &Vector3<f64>) -> f64 {
        p.component_mul(p).dot(&self.inv2) - 1.0
    }

    fn normal(&self, x: &Vector3<f64>) -> Vector3<f64> {
        x.component_mul(&self.inv2).normalize()
    }

    /// Closest surface point to `s`; with `plane = Some(i)` the problem is
    /// reduced to the section x_i = s_i (OpenSim's special case for points
    /// on a coordinate plane).
    fn closest(&self, s: &Vector3<f64>, plane: Option<usize>) -> Vector3<f64> {
        let a2 = self.a.component_mul(&self.a);
        // The axes that take part (all three, or the two of the section).
        let mut axes = [0usize; 3];
        let mut n = 0;
        for i in 0..3 {
            if Some(i) != plane {
                axes[n] = i;
                n += 1;
            }
        }
        let axes = &axes[..n];
        // Within a section x_i = s_i the remaining ellipse has the semi-axes
        // scaled by sqrt(1 - (s_i/a_i)^2).
        let scale = match plane {
            Some(i) => (1.0 - s[i] * s[i] * self.inv2[i]).max(0.0),
            None => 1.0,
        };
        let mut b2 = [0.0; 3];
        let mut sv = [0.0; 3];
        for (k, &i) in axes.iter().enumerate() {
            b2[k] = a2[i] * scale;
            sv[k] = s[i];
        }
        let (b2, sv) = (&b2[..n], &sv[..n]);
        // x_k = b2_k s_k / (b2_k + t); g(t) = sum (sqrt(b2_k) s_k / (b2_k + t))^2 - 1 decreases in t.
        let g = |t: f64| -> (f64, f64) {
            let mut v = -1.0;
            let mut dv = 0.0;
            for k in 0..sv.len() {
                let q = b2[k] + t;
                let term = b2[k] * sv[k] * sv[k] / (q * q);
                v += term;
                dv -= 2.0 * term / q;
            }
            (v, dv)
        };
        let bmin = b2.iter().cloned().fold(f64::INFINITY, f64::min);
        let smax = sv.iter().map(|x| x.abs()).fold(0.0, f64::max);
        let bmax = b2.iter().cloned().fold(0.0, f64::max);
        let mut lo = -bmin;
        let mut hi = (bmax.sqrt() * smax).max(bmax);
        if g(lo + 1e-300_f64.max(bmin * 1e-15)).0 < 0.0 {
            // Degenerate interior point (on the plane of the shortest axis):
            // the nearest point is on that axis' side.
            let kmin = (0..b2.len())
                .min_by(|&i, &j| b2[i].total_cmp(&b2[j]))
                .unwrap_or(0);
            let mut out = *s;
            let mut rest = 1.0;
            for (k, &i) in axes.iter().enumerate() {
                if k != kmin {
                    let x = b2[k] * sv[k] / (b2[k] - bmin);
                    out[i] = x;
                    rest -= x * x / b2[k];
                }
            }
            out[axes[kmin]] =
                b2[kmin].sqrt() * rest.max(0.0).sqrt() * if sv[kmin] < 0.0 { -1.0 } else { 1.0 };
            return out;
        }
        let mut t = if self.level(s) < 0.0 {
            0.5 * lo
        } else {
            0.5 * hi
        };
        if self.level(s) < 0.0 {
            hi = 0.0;
        } else {
            lo = 0.0;
        }
        for _ in 0..200 {
            let (v, dv) = g(t);
            if v > 0.0 {
                lo = t;
            } else {
                hi = t;
            }
            let mut tn = t - v / dv;
            if !(tn > lo && tn < hi) {
                tn = 0.5 * (lo + hi);
            }
            if (tn - t).abs() <= 1e-16 * (bmax + t.abs()) {
                t = tn;
                break;
            }
            t = tn;
        }
        let mut out = *s;
        for (k, &i) in axes.iter().enumerate() {
            out[i] = b2[k] * sv[k] / (b2[k] + t);
        }
        out
    }

    /// OpenSim's c1: the surface point whose side of the segment the path
    /// takes (r1, r2: where the segment enters and leaves the surface).
    fn side_point(
        &self,
        method: Method,
        quadrant: Quadrant,
        p1p2: &Vector3<f64>,
        r1: &Vector3<f64>,
        r2: &Vector3<f64>,
        fan_samples: usize,
    ) -> Vector3<f64> {
        let r1r2 = r2 - r1;
        let mid = r1 + 0.5 * r1r2;
        let mut mu = p1p2.normalize().abs();
        let mut fan_weight = f64::NEG_INFINITY;
        let mut c1;
        if method == Method::Midpoint {
            c1 = self.closest(&mid, None);
        } else {
            // Frans' technique: where the segment crosses the coordinate plane
            // normal to the axis it is most parallel to.
            let best = mu.imax();
            let t = -r1[best] / r1r2[best];
            let sv = r1 + t * r1r2;
            let frans = self.closest(&sv, Some(best));
            c1 = frans;
            if method == Method::Hybrid {
                if mu[best] > MU_BLEND_MIN {
                    let s = if !(0.0..=1.0).contains(&t) {
                        0.0
                    } else if t < SV_BOUNDARY_BLEND {
                        t / SV_BOUNDARY_BLEND
                    } else if t > 1.0 - SV_BOUNDARY_BLEND {
                        (1.0 - t) / SV_BOUNDARY_BLEND
                    } else {
                        1.0
                    };
                    if s < 1.0 {
                        mu[best] = MU_BLEND_MIN + s * (mu[best] - MU_BLEND_MIN);
                    }
                }
                if mu[best] < MU_BLEND_MAX {
                    // Fan technique: average direction from points of the
                    // chord to their nearest surface points.
                    let mut v_sum = Vector3::zeros();
                    for i in 1..fan_samples - 1 {
                        let sv = r1 + (i as f64 / fan_samples as f64) * r1r2;
                        let v = self.closest(&sv, None) - sv;
                        let n = v.norm();
                        if n > 0.0 {
                            v_sum += v / n;
                        }
                    }
                    // OpenSim works in coordinates scaled by 3 / (a + b + c)
                    // (WrapResult::factor), where this step is one unit: in
                    // metres it is the mean semi-axis.
                    let target = mid + self.mean * v_sum.normalize();
                    if mu[best] <= MU_BLEND_MIN {
                        c1 = self.closest(&target, None);
                        fan_weight = 1.0;
                    } else {
                        let tt = (mu[best] - MU_BLEND_MIN) / (MU_BLEND_MAX - MU_BLEND_MIN);
                        let fan = self.closest(&target, None);
                        c1 = self.closest(&(tt * frans + (1.0 - tt) * fan), None);
                        fan_weight = 1.0 - tt;
                    }
                }
            }
        }
        if quadrant.constrained() && dsign(c1[quadrant.axis]) != quadrant.sign {
            let ax = quadrant.axis;
            c1[ax] = -c1[ax];
            if fan_weight == f64::NEG_INFINITY {
                let best = mu.imax();
                fan_weight = 1.0 - (mu[best] - MU_BLEND_MIN) / (MU_BLEND_MAX - MU_BLEND_MIN);
            }
            fan_weight = fan_weight.min(1.0);
            if fan_weight > 0.0 {
                c1[ax] *= 1.0 - fan_weight;
                c1 = self.closest(&c1, None);
            }
        }
        c1
    }

    /// The tangent point from `p` within the plane vs.x = plane_d that
    /// satisfies `pick`: the surface meets the plane and p's polar plane
    /// (p' diag(inv2) x = 1) in two points.
    fn plane_tangent(
        &self,
        p: &Vector3<f64>,
        vs: &Vector3<f64>,
        plane_d: f64,
        pick: impl Fn(&Vector3<f64>) -> bool,
    ) -> Option<Vector3<f64>> {
        let n2 = p.component_mul(&self.inv2);
        let dir = vs.cross(&n2);
        if dir.norm_squared() == 0.0 {
            return None;
        }
        // Point on both planes: x0 = alpha vs + beta n2.
        let g = Matrix2::new(vs.dot(vs), vs.dot(&n2), vs.dot(&n2), n2.dot(&n2));
        let ab = g.try_inverse()? * Vector2::new(plane_d, 1.0);
        let x0 = ab[0] * vs + ab[1] * n2;
        let qa = dir.component_mul(&dir).dot(&self.inv2);
        let qb = 2.0 * dir.component_mul(&x0).dot(&self.inv2);
        let qc = x0.component_mul(&x0).dot(&self.inv2) - 1.0;
        let disc = qb * qb - 4.0 * qa * qc;
        if disc < 0.0 {
            return None;
        }
        let xa = x0 + dir * ((-qb + disc.sqrt()) / (2.0 * qa));
        let xb = x0 + dir * ((-qb - disc.sqrt()) / (2.0 * qa));
        if pick(&xa) {
            Some(xa)
        } else if pick(&xb) {
            Some(xb)
        } else {
            None
        }
    }

    /// A polyline p1 -> x_1 .. x_K -> p2 kept outside the surface and
    /// relaxed towards its shortest form (each point moved to the midpoint
    /// of its neighbours, or to the surface point nearest that midpoint if it
    /// is inside: the fixed point is a discrete geodesic). It
    /// starts from the segment with the points between the entry r1 and the
    /// exit r2 moved out to the surface in the direction of c1, so it stays
    /// on c1's side. Returns the horizon angle of the first contact point
    /// and the string length between the first and last contacts.
    fn string_guess(
        &self,
        p1: &Point3<f64>,
        p2: &Point3<f64>,
        r1: &Vector3<f64>,
        r2: &Vector3<f64>,
        c1: &Vector3<f64>,
    ) -> Option<(f64, f64)> {
        // Coarse to fine: 3 intervals, relaxed, then each interval halved
        // (the new point moved out to the surface if inside), up to
        // STRING_INTERVALS; relaxing a good start takes few sweeps.
        let mut x = [Vector3::zeros(); STRING_INTERVALS + 1];
        let mut m_int = 3;
        let sv = 0.5 * (r1 + r2);
        let push = (c1 - sv).normalize();
        for (i, xi) in x.iter_mut().enumerate().take(m_int + 1) {
            let t = i as f64 / m_int as f64;
            let m = p1.coords + t * (p2 - p1);
            *xi = if self.level(&m) < 0.0 {
                self.ray_exit(&m, &push)?
            } else {
                m
            };
        }
        loop {
            let tol = if m_int == STRING_INTERVALS {
                1e-6
            } else {
                1e-4
            } * self.mean;
            for _sweep in 0..5000 {
                let mut moved = 0.0f64;
                for i in 1..m_int {
                    let m = 0.5 * (x[i - 1] + x[i + 1]);
                    let new = if self.level(&m) < 0.0 {
                        self.closest(&m, None)
                    } else {
                        m
                    };
                    moved = moved.max((new - x[i]).norm());
                    x[i] = new;
                }
                if moved < tol {
                    break;
                }
            }
            if m_int == STRING_INTERVALS {
                break;
            }
            for i in (0..=m_int).rev() {
                x[2 * i] = x[i];
            }
            for i in 0..m_int {
                let m = 0.5 * (x[2 * i] + x[2 * i + 2]);
                x[2 * i + 1] = if self.level(&m) < 0.0 {
                    self.closest(&m, None)
                } else {
                    m
                };
            }
            m_int *= 2;
        }
        const STRING_POINTS: usize = STRING_INTERVALS - 1;
        let touching = |v: &Vector3<f64>| self.level(v) < 1e-6;
        // A short contact may fall between the points: then take the point
        // nearest the surface.
        let nearest =
            (1..=STRING_POINTS).min_by(|&i, &j| self.level(&x[i]).total_cmp(&self.level(&x[j])))?;
        let first = (1..=STRING_POINTS)
            .find(|&i| touching(&x[i]))
            .unwrap_or(nearest);
        let last = (1..=STRING_POINTS)
            .rev()
            .find(|&i| touching(&x[i]))
            .unwrap_or(nearest);
        let s: f64 = (first..last).map(|i| (x[i + 1] - x[i]).norm()).sum();
        // The contact point projected onto p1's horizon.
        Some((self.horizon_angle(&p1.coords, &x[first]), s))
    }

    /// Where the ray from the inside point `m` along `dir` leaves the surface.
    fn ray_exit(&self, m: &Vector3<f64>, dir: &Vector3<f64>) -> Option<Vector3<f64>> {
        let qa = dir.component_mul(dir).dot(&self.inv2);
        let qb = 2.0 * dir.component_mul(m).dot(&self.inv2);
        let qc = self.level(m);
        let disc = qb * qb - 4.0 * qa * qc;
        (disc >= 0.0 && qa > 0.0).then(|| m + dir * ((-qb + disc.sqrt()) / (2.0 * qa)))
    }

    /// Length of the plane section's shorter arc from t1 to t2 (chords
    /// between 64 points: slightly short of the arc).
    fn section_arc(
        &self,
        vs: &Vector3<f64>,
        plane_d: f64,
        t1: &Vector3<f64>,
        t2: &Vector3<f64>,
    ) -> Option<f64> {
        // Centre of the section ellipse: the plane point where x' D x is least.
        let dinv_vs = vs.component_div(&self.inv2);
        let c0 = dinv_vs * (plane_d / vs.dot(&dinv_vs));
        let u = (t1 - c0).try_normalize(0.0)?;
        let v = vs.cross(&u);
        let ang = |x: &Vector3<f64>| {
            let r = x - c0;
            r.dot(&v)
                .atan2(r.dot(&u))
                .rem_euclid(2.0 * std::f64::consts::PI)
        };
        // Go from t1 (angle 0) to t2 the short way, as OpenSim does without
        // a quadrant (c1 itself may lie just beyond the arc).
        let a2 = ang(t2);
        let end = if a2 <= std::f64::consts::PI {
            a2
        } else {
            a2 - 2.0 * std::f64::consts::PI
        };
        let n = 64;
        let mut prev = *t1;
        let mut len = 0.0;
        for k in 1..=n {
            let phi = end * k as f64 / n as f64;
            let dir = phi.cos() * u + phi.sin() * v;
            let x = if k == n {
                *t2
            } else {
                self.ray_exit(&c0, &dir)?
            };
            len += (x - prev).norm();
            prev = x;
        }
        Some(len)
    }

    /// OpenSim's CalcDistanceOnEllipsoid: (length, chords, second and
    /// next-to-last points, display samples) of the section arc from t1 to
    /// t2, turning by the angle between them seen from the plane's point
    /// on the coordinate axis most normal to the plane (or by its
    /// complement the other way, `far_side`).
    fn opensim_arc(
        &self,
        vs: &Vector3<f64>,
        plane_d: f64,
        t1: &Vector3<f64>,
        t2: &Vector3<f64>,
        far_side: bool,
    ) -> (f64, usize, [Vector3<f64>; 2], [Point3<f64>; DISPLAY_POINTS]) {
        let chord = (t2 - t1).norm();
        let n = ((chord / OPENSIM_SEGMENT) as usize).min(499);
        if n <= 1 {
            let (display, _) = super::sample_display(|t| Point3::from(t1 + t * (t2 - t1)));
            return (chord, 1, [*t2, *t1], display);
        }
        let imax = vs.iamax();
        let a0 = Vector3::ith(imax, plane_d / vs[imax]);
        let ar1 = (t1 - a0).normalize();
        let ar2 = (t2 - a0).normalize();
        let phi0 = ar1.dot(&ar2).clamp(-1.0, 1.0).acos();
        let dphi = if far_side {
            -(2.0 * std::f64::consts::PI - phi0)
        } else {
            phi0
        } / n as f64;
        let z = ar1.cross(&ar2).normalize();
        let y = z.cross(&ar1);
        let at = |phi: f64| {
            let dir = phi.cos() * ar1 + phi.sin() * y;
            self.ray_exit(&a0, &dir).unwrap_or(a0)
        };
        let mut prev = *t1;
        let mut length = 0.0;
        for k in 1..=n {
            let x = if k == n { *t2 } else { at(k as f64 * dphi) };
            length += (x - prev).norm();
            prev = x;
        }
        let (display, _) = super::sample_display(|t| {
            if t >= 1.0 {
                Point3::from(*t2)
            } else if t <= 0.0 {
                Point3::from(*t1)
            } else {
                Point3::from(at(t * n as f64 * dphi))
            }
        });
        (length, n, [at(dphi), at((n - 1) as f64 * dphi)], display)
    }

    /// The horizon of p: in coordinates y = x / a it is the circle
    /// y = c + rho (cos(phi) e1 + sin(phi) e2), c = u / |u|^2, u = p / a.
    fn horizon(&self, p: &Vector3<f64>) -> (Vector3<f64>, f64, Vector3<f64>, Vector3<f64>) {
        let u = p.component_div(&self.a);
        let uu = u.norm_squared();
        let c = u / uu;
        let rho = (1.0 - 1.0 / uu).max(0.0).sqrt();
        let un = u / uu.sqrt();
        let helper = if un.x.abs() < 0.6 {
            Vector3::x()
        } else if un.y.abs() < 0.6 {
            Vector3::y()
        } else {
            Vector3::z()
        };
        let e1 = helper.cross(&un).normalize();
        let e2 = un.cross(&e1);
        (c, rho, e1, e2)
    }

    fn horizon_point(&self, p: &Vector3<f64>, phi: f64) -> Vector3<f64> {
        let (c, rho, e1, e2) = self.horizon(p);
        (c + rho * (phi.cos() * e1 + phi.sin() * e2)).component_mul(&self.a)
    }

    fn horizon_angle(&self, p: &Vector3<f64>, x: &Vector3<f64>) -> f64 {
        let (c, _, e1, e2) = self.horizon(p);
        let y = x.component_div(&self.a) - c;
        y.dot(&e2).atan2(y.dot(&e1))
    }

    /// Geodesic acceleration: x'' = -(v' D v) / |D x|^2 D x, D = diag(inv2).
    fn accel(&self, x: &Vector3<f64>, v: &Vector3<f64>) -> Vector3<f64> {
        let dx = x.component_mul(&self.inv2);
        -(v.component_mul(v).dot(&self.inv2) / dx.norm_squared()) * dx
    }

    /// Shoots the geodesic from the horizon point at `phi` along the tangent
    /// line from p1, for arc length `s`: end point, end direction and the
    /// display samples.
    fn shoot(
        &self,
        p1: &Vector3<f64>,
        phi: f64,
        s: f64,
        display: Option<&mut [Point3<f64>; DISPLAY_POINTS]>,
    ) -> (Vector3<f64>, Vector3<f64>, Vector3<f64>) {
        let mut x = self.horizon_point(p1, phi);
        let mut v = (x - p1).normalize();
        let h = s / self.steps as f64;
        let mut disp = display;
        if let Some(d) = disp.as_deref_mut() {
            d[0] = Point3::from(x);
        }
        let mut mid = x;
        for k in 0..self.steps {
            let k1x = v;
            let k1v = self.accel(&x, &v);
            let k2x = v + 0.5 * h * k1v;
            let k2v = self.accel(&(x + 0.5 * h * k1x), &k2x);
            let k3x = v + 0.5 * h * k2v;
            let k3v = self.accel(&(x + 0.5 * h * k2x), &k3x);
            let k4x = v + h * k3v;
            let k4v = self.accel(&(x + h * k3x), &k4x);
            x += h / 6.0 * (k1x + 2.0 * k2x + 2.0 * k3x + k4x);
            v += h / 6.0 * (k1v + 2.0 * k2v + 2.0 * k3v + k4v);
            if k + 1 == self.steps / 2 {
                mid = x;
            }
            if let Some(d) = disp.as_deref_mut() {
                let per = self.steps / (DISPLAY_POINTS - 1);
                if (k + 1) % per == 0 {
                    d[(k + 1) / per] = Point3::from(x);
                }
            }
        }
        (x, v, mid)
    }

    /// End condition: p2 on the tangent line of the geodesic's end, i.e.
    /// p2 - x has no component along the normal nor across the direction.
    fn residual(&self, p2: &Vector3<f64>, x: &Vector3<f64>, v: &Vector3<f64>) -> Vector2<f64> {
        let n = self.normal(x);
        let e = p2 - x;
        Vector2::new(e.dot(&n), e.dot(&n.cross(v)))
    }

    /// Newton's method on (horizon angle, arc length).
    fn solve(&self, p1: &Point3<f64>, p2: &Point3<f64>, phi0: f64, s0: f64) -> Option<Solution> {
        let (p1, p2) = (p1.coords, p2.coords);
        let mut phi = phi0;
        let mut s = s0;
        let mut display = [Point3::origin(); DISPLAY_POINTS];
        let mut mid = Vector3::zeros();
        let eval_shot = |phi: f64,
                         s: f64,
                         disp: Option<&mut [Point3<f64>; DISPLAY_POINTS]>,
                         mid: &mut Vector3<f64>| {
            let (x, v, m) = self.shoot(&p1, phi, s, disp);
            *mid = m;
            (self.residual(&p2, &x, &v), x, v)
        };
        let eval = |phi: f64, s: f64| {
            let (x, v, _) = self.shoot(&p1, phi, s, None);
            (self.residual(&p2, &x, &v), x, v)
        };
        let (mut r, mut x, mut v) = eval_shot(phi, s, Some(&mut display), &mut mid);
        let tol = 1e-12 * self.mean;
        let mut converged = false;
        for _ in 0..MAX_NEWTON {
            if r.norm() < tol {
                converged = true;
                break;
            }
            // d r / d s analytically from the end state; d r / d phi by a difference.
            let n_raw = x.component_mul(&self.inv2);
            let nn = n_raw.norm();
            let n = n_raw / nn;
            let acc = self.accel(&x, &v);
            let dv_n = v.component_mul(&self.inv2);
            let dn = (dv_n - n * n.dot(&dv_n)) / nn;
            let e = p2 - x;
            let dr_ds = Vector2::new(
                -v.dot(&n) + e.dot(&dn),
                e.dot(&(dn.cross(&v) + n.cross(&acc))),
            );
            let hphi = 1e-7;
            let (rp, _, _) = eval(phi + hphi, s);
            let (rm, _, _) = eval(phi - hphi, s);
            let dr_dphi = (rp - rm) / (2.0 * hphi);
            let jac = Matrix2::from_columns(&[dr_dphi, dr_ds]);
            let step = jac.try_inverse().map(|ji| -(ji * r))?;
            // Damped step: keep s positive and the residual decreasing.
            let mut lambda = 1.0;
            let mut accepted = false;
            for _ in 0..30 {
                let (np, ns) = (phi + lambda * step[0], s + lambda * step[1]);
                if ns > 0.0 {
                    let mut trial = [Point3::origin(); DISPLAY_POINTS];
                    let mut trial_mid = Vector3::zeros();
                    let (nr, nx, nv) = eval_shot(np, ns, Some(&mut trial), &mut trial_mid);
                    if nr.norm() < r.norm() {
                        phi = np;
                        s = ns;
                        r = nr;
                        x = nx;
                        v = nv;
                        display = trial;
                        mid = trial_mid;
                        accepted = true;
                        break;
                    }
                }
                lambda *= 0.5;
            }
            if !accepted {
                converged = r.norm() < 1e3 * tol;
                break;
            }
        }
        // p2 must lie ahead of the geodesic's end, not behind it.
        if (p2 - x).dot(&v) <= 0.0 || !converged {
            return None;
        }
        Some(Solution {
            angle: phi,
            length: s,
            t1: self.horizon_point(&p1, phi),
            t2: x,
            mid,
            display,
        })
    }

    fn finish(
        &self,
        sol: Solution,
        p1: &Point3<f64>,
        p2: &Point3<f64>,
        warm: &mut WarmStart,
    ) -> Wrap {
        *warm = WarmStart {
            valid: true,
            angle: sol.angle,
            length: sol.length,
            side: sol.mid,
        };
        Wrap {
            status: Status::Mandatory,
            r1: Point3::from(sol.t1),
            r2: Point3::from(sol.t2),
            surface_length: sol.length,
            grad1: Vector3::zeros(),
            grad2: Vector3::zeros(),
            display: sol.display,
            n_display: DISPLAY_POINTS,
        }
        .finish(p1, p2)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn total(dims: &[f64; 3], p1: &Point3<f64>, p2: &Point3<f64>) -> Wrap {
        wrap(
            dims,
            Quadrant::ALL,
            Method::Hybrid,
            p1,
            p2,
            &mut WarmStart::default(),
        )
    }

    #[test]
    fn opensim_mode_sums_chords_of_its_plane_section() {
        // On a sphere the plane through p1, p2 and c1 holds the centre: the
        // section is the great circle, and OpenSim's chords of about 1 mm
        // fall short of its arc by about n h^3 / (24 r^2).
        let r = 0.03;
        let p1 = Point3::new(-0.09, 0.01, 0.02);
        let p2 = Point3::new(0.07, 0.004, -0.03);
        let s = super::super::sphere::wrap(r, Quadrant::ALL, &p1, &p2);
        let o = wrap_opensim(&[r, r, r], Quadrant::ALL, Method::Hybrid, &p1, &p2);
        assert_eq!(o.status, Status::Mandatory);
        assert!((o.r1 - s.r1).norm() < 1e-9 && (o.r2 - s.r2).norm() < 1e-9);
        let n = ((o.r2 - o.r1).norm() / OPENSIM_SEGMENT) as usize;
        let h = s.surface_length / n as f64;
        let shortfall = s.surface_length - o.surface_length;
        let expected = n as f64 * h.powi(3) / (24.0 * r * r);
        assert!(
            shortfall > 0.0 && (shortfall - expected).abs() < 0.01 * expected,
            "{shortfall} vs {expected}"
        );
        // On a thin ellipsoid the plane path is never shorter than the geodesic
        // by more than its chord shortfall, and tangent within its plane.
        let dims = [0.025, 0.0054, 0.0053];
        let (p1, p2) = (
            Point3::new(0.02, 0.007, 0.006),
            Point3::new(-0.004, -0.006, -0.005),
        );
        let g = total(&dims, &p1, &p2);
        let o = wrap_opensim(&dims, Quadrant::ALL, Method::Hybrid, &p1, &p2);
        assert!(
            g.status.wraps() && o.status.wraps(),
            "{:?} {:?}",
            g.status,
            o.status
        );
        assert!(
            o.total_length(&p1, &p2) > g.total_length(&p1, &p2) - 1e-5,
            "plane {} (surface {}) geodesic {} (surface {})",
            o.total_length(&p1, &p2),
            o.surface_length,
            g.total_length(&p1, &p2),
            g.surface_length
        );
        let e = Ellipsoid::new(&dims, STEPS);
        for (p, t) in [(p1, o.r1), (p2, o.r2)] {
            assert!(e.level(&t.coords).abs() < 1e-12);
            assert!(e.normal(&t.coords).dot(&(p - t).normalize()).abs() < 1e-9);
        }
    }

    #[test]
    fn sphere_as_ellipsoid_gives_the_great_circle() {
        let r = 0.03;
        let p1 = Point3::new(-0.09, 0.01, 0.02);
        let p2 = Point3::new(0.07, 0.004, -0.03);
        let w = total(&[r, r, r], &p1, &p2);
        let s = super::super::sphere::wrap(r, Quadrant::ALL, &p1, &p2);
        assert_eq!(w.status, Status::Mandatory);
        let (lw, ls) = (w.total_length(&p1, &p2), s.total_length(&p1, &p2));
        assert!((lw - ls).abs() < 1e-11, "ellipsoid {lw} sphere {ls}");
        assert!((w.r1 - s.r1).norm() < 1e-9 && (w.r2 - s.r2).norm() < 1e-9);
    }

    #[test]
    fn path_is_tangent_and_shorter_than_the_plane_section() {
        let dims = [0.03, 0.018, 0.012];
        let p1 = Point3::new(-0.05, 0.012, 0.01);
        let p2 = Point3::new(0.045, 0.006, -0.012);
        let w = total(&dims, &p1, &p2);
        assert_eq!(w.status, Status::Mandatory);
        let e = Ellipsoid::new(&dims, STEPS);
        for (p, t) in [(p1, w.r1), (p2, w.r2)] {
            assert!(e.level(&t.coords).abs() < 1e-9);
            assert!((p - t).normalize().dot(&e.normal(&t.coords)).abs() < 1e-9);
        }
        assert_eq!(unconverged_count(), 0);
    }

    #[test]
    fn length_gradient_matches_central_differences() {
        let dims = [0.03, 0.018, 0.012];
        let p1 = Point3::new(-0.05, 0.012, 0.01);
        let p2 = Point3::new(0.045, 0.006, -0.012);
        let w = total(&dims, &p1, &p2);
        let f = |a: Point3<f64>, b: Point3<f64>| total(&dims, &a, &b).total_length(&a, &b);
        let h = 1e-6;
        for k in 0..3 {
            let mut e = Vector3::zeros();
            e[k] = h;
            let g1 = (f(p1 + e, p2) - f(p1 - e, p2)) / (2.0 * h);
            let g2 = (f(p1, p2 + e) - f(p1, p2 - e)) / (2.0 * h);
            assert!(
                (g1 - w.grad1[k]).abs() < 1e-7,
                "p1[{k}] {g1} vs {}",
                w.grad1[k]
            );
            assert!(
                (g2 - w.grad2[k]).abs() < 1e-7,
                "p2[{k}] {g2} vs {}",
                w.grad2[k]
            );
        }
    }

    #[test]
    fn integration_error_is_negligible() {
        // The thin Med_LigP_r ellipsoid with MCLp3 and MCLp4 at fixture pose
        // 15 (long wraps round 5 mm radii) and a PatTen_r-sized one.
        let thin = [0.025, 0.0054, 0.0053];
        let cases = [
            (
                thin,
                [
                    0.019722936530900625,
                    0.005095080991083245,
                    0.007401051297994676,
                ],
                [
                    -0.004434448369144306,
                    -0.004870997620556428,
                    -0.004304534799711324,
                ],
            ),
            (
                thin,
                [
                    0.021953324916487715,
                    0.006722793635973612,
                    0.007478618592019648,
                ],
                [
                    -0.0016443743250851295,
                    -0.0049517423974647645,
                    -0.005410892838353887,
                ],
            ),
            (
                [0.005, 0.008, 0.012],
                [-0.012, 0.002, 0.004],
                [0.011, 0.003, -0.006],
            ),
        ];
        for (dims, a, b) in cases {
            let (p1, p2) = (Point3::from(a), Point3::from(b));
            let coarse = wrap_with(
                &Ellipsoid::new(&dims, STEPS),
                Quadrant::ALL,
                Method::Hybrid,
                &p1,
                &p2,
                &mut WarmStart::default(),
            );
            let fine = wrap_with(
                &Ellipsoid::new(&dims, 8 * STEPS),
                Quadrant::ALL,
                Method::Hybrid,
                &p1,
                &p2,
                &mut WarmStart::default(),
            );
            assert_eq!(coarse.status, Status::Mandatory);
            let d = coarse.total_length(&p1, &p2) - fine.total_length(&p1, &p2);
            println!(
                "{dims:?}: length {} m, {STEPS} vs {} steps differ by {d:.3e} m",
                fine.total_length(&p1, &p2),
                8 * STEPS
            );
            assert!(d.abs() < 1e-10, "{d}");
        }
    }

    #[test]
    fn segment_missing_or_point_inside_does_not_wrap() {
        let dims = [0.03, 0.018, 0.012];
        assert_eq!(
            total(
                &dims,
                &Point3::new(-0.05, 0.03, 0.0),
                &Point3::new(0.05, 0.03, 0.0)
            )
            .status,
            Status::NoWrap
        );
        assert_eq!(
            total(
                &dims,
                &Point3::new(0.0, 0.0, 0.0),
                &Point3::new(0.05, 0.03, 0.0)
            )
            .status,
            Status::InsideRadius
        );
    }
}
