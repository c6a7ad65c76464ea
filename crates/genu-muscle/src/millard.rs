//! The muscle curves of OpenSim's Millard2012EquilibriumMuscle (Millard,
//! Uchida, Seth and Delp 2013, J Biomech Eng 135(2):021005), written from
//! their definition in OpenSim's SmoothSegmentedFunctionFactory (docs/method.md
//! section 7).
//!
//! Every curve is a chain of quintic Bezier "corners" between straight
//! lines, and a straight line beyond its ends. A corner joins the point
//! (x0, y0), where its tangent has slope s0, to (x1, y1), slope s1. Its six
//! control points are
//!
//!   P0 = (x0, y0), P1 = P2 = P0 + c (C - P0), P3 = P4 = P5 + c (C - P5),
//!   P5 = (x1, y1),
//!
//! with C where the two tangent lines meet (the midpoint of the x's when they
//! are parallel) and the curviness c = 0.1 + 0.8 k of a curviness k in [0, 1].
//! The curve is y(x) = B_y(u) where B_x(u) = x, B the quintic Bernstein
//! polynomials of the control points, u in [0, 1]; it is C2 at the joints
//! (the tangent and the curvature, zero, match) and monotone in x.
//!
//! - Active force-length f_L(l~): five corners through (l0, y_min, 0),
//!   halfway up the steep ascending limb, the shallow ascending limb from
//!   l1 to the shoulder 1 - 0.05, (1, 1, 0), halfway down the descending
//!   limb, (l3, y_min, 0); y_min beyond. OpenSim's defaults l0 = 0.4441,
//!   l1 = 0.73, l3 = 1.8123, shallow slope 0.8616, y_min = 0.1, curviness 1.
//! - Passive (fibre) force-length f_PE(l~): two corners from (1 + e0, 0, 0)
//!   through a point of slope k_low near the foot to (1 + e1, 1, k_iso), a
//!   line of slope k_iso beyond, 0 before. Defaults e0 = 0, e1 = 0.7,
//!   k_low = 0.2, k_iso = 2 / (e1 - e0), curviness 0.75.
//! - Force-velocity f_V(v~): four corners through (-1, 0, s_c), (-0.9, .,
//!   s_near_c), (0, 1, s_iso), (0.9, ., s_near_e), (1, F_ecc, s_e), lines of
//!   slopes s_c and s_e beyond. Defaults s_c = 0, s_near_c = 0.25,
//!   s_iso = 5, s_e = 0, s_near_e = 0.15, F_ecc = 1.4, curviness 0.6
//!   (concentric) and 0.9 (eccentric).
//!
//! The fibre force of the muscle with a rigid tendon is
//! F_max (a f_L f_V + f_PE + beta v~), beta the fibre damping (default 0.1),
//! along the tendon times cos(alpha), and nothing while the fibre is at its
//! minimum length and not lengthening.

/// One quintic Bezier corner: its control points.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Corner {
    x: [f64; 6],
    y: [f64; 6],
}

/// The scaling of a curviness parameter k in [0, 1] to the control points'
/// distance c along the tangents.
fn scaled_curviness(k: f64) -> f64 {
    0.1 + 0.8 * k
}

impl Corner {
    /// The corner from (x0, y0) with slope s0 to (x1, y1) with slope s1.
    fn new(x0: f64, y0: f64, s0: f64, x1: f64, y1: f64, s1: f64, curviness: f64) -> Corner {
        let c = scaled_curviness(curviness);
        let xc = if (s0 - s1).abs() > f64::EPSILON.sqrt() {
            // y0 + s0 (x - x0) = y1 + s1 (x - x1)
            (y1 - y0 + s0 * x0 - s1 * x1) / (s0 - s1)
        } else {
            0.5 * (x0 + x1)
        };
        let yc = y1 + s1 * (xc - x1);
        let (xa, ya) = (x0 + c * (xc - x0), y0 + c * (yc - y0));
        let (xb, yb) = (x1 + c * (xc - x1), y1 + c * (yc - y1));
        Corner {
            x: [x0, xa, xa, xb, xb, x1],
            y: [y0, ya, ya, yb, yb, y1],
        }
    }

    /// The parameter u in [0, 1] where B_x(u) = x, x within the corner.
    fn solve_u(&self, x: f64) -> f64 {
        let (x0, x1) = (self.x[0], self.x[5]);
        let scale = x0.abs().max(x1.abs()).max(1.0);
        // B_x is nondecreasing (its control points are): Newton steps kept
        // inside a shrinking bracket, bisection when a step leaves it.
        let (mut lo, mut hi) = (0.0_f64, 1.0_f64);
        let mut u = ((x - x0) / (x1 - x0)).clamp(0.0, 1.0);
        for _ in 0..100 {
            let f = bernstein(&self.x, u) - x;
            if f.abs() <= 4.0 * f64::EPSILON * scale {
                break;
            }
            if f > 0.0 {
                hi = u;
            } else {
                lo = u;
            }
            let df = bernstein_derivative(&self.x, u);
            let step = if df > 0.0 { u - f / df } else { f64::NAN };
            u = if step > lo && step < hi {
                step
            } else {
                0.5 * (lo + hi)
            };
            if hi - lo <= f64::EPSILON {
                break;
            }
        }
        u
    }

    /// y and dy/dx at x within the corner.
    fn eval(&self, x: f64) -> (f64, f64) {
        let u = self.solve_u(x);
        let y = bernstein(&self.y, u);
        let dx = bernstein_derivative(&self.x, u);
        let dy = bernstein_derivative(&self.y, u);
        (y, if dx != 0.0 { dy / dx } else { 0.0 })
    }
}

/// The quintic Bezier polynomial of control points `p` at u.
fn bernstein(p: &[f64; 6], u: f64) -> f64 {
    const BINOM: [f64; 6] = [1.0, 5.0, 10.0, 10.0, 5.0, 1.0];
    let v = 1.0 - u;
    (0..6)
        .map(|k| BINOM[k] * v.powi(5 - k as i32) * u.powi(k as i32) * p[k])
        .sum()
}

/// d/du of [`bernstein`].
fn bernstein_derivative(p: &[f64; 6], u: f64) -> f64 {
    const BINOM: [f64; 5] = [1.0, 4.0, 6.0, 4.0, 1.0];
    let v = 1.0 - u;
    5.0 * (0..5)
        .map(|k| BINOM[k] * v.powi(4 - k as i32) * u.powi(k as i32) * (p[k + 1] - p[k]))
        .sum::<f64>()
}

/// A chain of corners, straight lines of the end slopes beyond its ends.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Chain<const N: usize> {
    corners: [Corner; N],
    /// Slope of the line before the first corner.
    slope_before: f64,
    /// Slope of the line after the last corner.
    slope_after: f64,
}

impl<const N: usize> Chain<N> {
    /// Value and slope at x.
    fn eval(&self, x: f64) -> (f64, f64) {
        let first = &self.corners[0];
        let last = &self.corners[N - 1];
        if x < first.x[0] {
            return (
                first.y[0] + self.slope_before * (x - first.x[0]),
                self.slope_before,
            );
        }
        if x > last.x[5] {
            return (
                last.y[5] + self.slope_after * (x - last.x[5]),
                self.slope_after,
            );
        }
        let corner = self.corners.iter().find(|c| x < c.x[5]).unwrap_or(last);
        corner.eval(x)
    }
}

/// The parameters of a Millard2012EquilibriumMuscle's curves, with
/// OpenSim's names; [`Default`] gives OpenSim's defaults.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Millard2012 {
    /// ActiveForceLengthCurve: where the steep ascending limb starts (and
    /// the fibre's minimum length): 0.47 - 0.0259.
    pub min_norm_active_fiber_length: f64,
    /// ActiveForceLengthCurve: where the shallow ascending limb starts: 0.73.
    pub transition_norm_fiber_length: f64,
    /// ActiveForceLengthCurve: where the descending limb ends: 1.8123.
    pub max_norm_active_fiber_length: f64,
    /// ActiveForceLengthCurve: slope of the shallow ascending limb: 0.8616.
    pub shallow_ascending_slope: f64,
    /// ActiveForceLengthCurve: value beyond both ends: 0.1.
    pub minimum_value: f64,
    /// FiberForceLengthCurve: strain at which passive force starts: 0.
    pub strain_at_zero_force: f64,
    /// FiberForceLengthCurve: strain at which it reaches F_max: 0.7.
    pub strain_at_one_norm_force: f64,
    /// FiberForceLengthCurve: slope near the foot: 0.2.
    pub stiffness_at_low_force: f64,
    /// FiberForceLengthCurve: slope at F_max (and beyond): 2 / (0.7 - 0).
    pub stiffness_at_one_norm_force: f64,
    /// FiberForceLengthCurve: curviness: 0.75.
    pub fiber_force_length_curviness: f64,
    /// ForceVelocityCurve: slope at v~ = -1 (and below): 0.
    pub concentric_slope_at_vmax: f64,
    /// ForceVelocityCurve: slope at v~ = -0.9: 0.25.
    pub concentric_slope_near_vmax: f64,
    /// ForceVelocityCurve: slope at v~ = 0: 5.
    pub isometric_slope: f64,
    /// ForceVelocityCurve: slope at v~ = 1 (and above): 0.
    pub eccentric_slope_at_vmax: f64,
    /// ForceVelocityCurve: slope at v~ = 0.9: 0.15.
    pub eccentric_slope_near_vmax: f64,
    /// ForceVelocityCurve: value at v~ = 1: 1.4.
    pub max_eccentric_velocity_force_multiplier: f64,
    /// ForceVelocityCurve: curviness of the concentric half: 0.6.
    pub concentric_curviness: f64,
    /// ForceVelocityCurve: curviness of the eccentric half: 0.9.
    pub eccentric_curviness: f64,
    /// Millard2012EquilibriumMuscle: fibre damping beta (F_max per v~): 0.1.
    pub fiber_damping: f64,
    /// Millard2012EquilibriumMuscle: maximum pennation angle (rad): acos(0.1).
    pub maximum_pennation_angle: f64,
}

impl Default for Millard2012 {
    fn default() -> Self {
        let (e0, e1) = (0.0, 0.7);
        Millard2012 {
            min_norm_active_fiber_length: 0.47 - 0.0259,
            transition_norm_fiber_length: 0.73,
            max_norm_active_fiber_length: 1.8123,
            shallow_ascending_slope: 0.8616,
            minimum_value: 0.1,
            strain_at_zero_force: e0,
            strain_at_one_norm_force: e1,
            stiffness_at_low_force: 0.2,
            stiffness_at_one_norm_force: 2.0 / (e1 - e0),
            fiber_force_length_curviness: 0.75,
            concentric_slope_at_vmax: 0.0,
            concentric_slope_near_vmax: 0.25,
            isometric_slope: 5.0,
            eccentric_slope_at_vmax: 0.0,
            eccentric_slope_near_vmax: 0.15,
            max_eccentric_velocity_force_multiplier: 1.4,
            concentric_curviness: 0.6,
            eccentric_curviness: 0.9,
            fiber_damping: 0.1,
            maximum_pennation_angle: 0.1_f64.acos(),
        }
    }
}

impl Millard2012 {
    fn active_chain(&self) -> Chain<5> {
        let (x0, x1, x2, x3) = (
            self.min_norm_active_fiber_length,
            self.transition_norm_fiber_length,
            1.0,
            self.max_norm_active_fiber_length,
        );
        let (ylow, slope) = (self.minimum_value, self.shallow_ascending_slope);
        // The plateau is widened by 5 % of the optimal length either side.
        let dx = 0.05 * x2;
        let xs = x2 - dx;
        // Steep ascending limb: from 0 at x0 to y1 at x1.
        let y1 = 1.0 - slope * (xs - x1);
        let s01 = 1.25 * y1 / (x1 - x0);
        let (x01, y01) = (x0 + 0.5 * (x1 - x0), 0.5 * y1);
        // Shallow ascending limb.
        let (x1s, y1s) = (x1 + 0.5 * (xs - x1), y1 + 0.5 * (1.0 - y1));
        // Descending limb: from 1 at x2 to 0 at x3.
        let x23 = (x2 + dx) + 0.5 * (x3 - (x2 + dx));
        let y23 = 0.5;
        let s23 = -1.0 / ((x3 - dx) - (x2 + dx));
        let k = 1.0;
        Chain {
            corners: [
                Corner::new(x0, ylow, 0.0, x01, y01, s01, k),
                Corner::new(x01, y01, s01, x1s, y1s, slope, k),
                Corner::new(x1s, y1s, slope, x2, 1.0, 0.0, k),
                Corner::new(x2, 1.0, 0.0, x23, y23, s23, k),
                Corner::new(x23, y23, s23, x3, ylow, 0.0, k),
            ],
            slope_before: 0.0,
            slope_after: 0.0,
        }
    }

    fn passive_chain(&self) -> Chain<2> {
        let (k_low, k_iso) = (
            self.stiffness_at_low_force,
            self.stiffness_at_one_norm_force,
        );
        let x_zero = 1.0 + self.strain_at_zero_force;
        let x_iso = 1.0 + self.strain_at_one_norm_force;
        let dx = (0.1 / k_iso).min(0.1 * (x_iso - x_zero));
        let x_low = x_zero + dx;
        let x_foot = x_zero + 0.5 * (x_low - x_zero);
        let y_low = k_low * (x_low - x_foot);
        let k = self.fiber_force_length_curviness;
        Chain {
            corners: [
                Corner::new(x_zero, 0.0, 0.0, x_low, y_low, k_low, k),
                Corner::new(x_low, y_low, k_low, x_iso, 1.0, k_iso, k),
            ],
            slope_before: 0.0,
            slope_after: k_iso,
        }
    }

    fn velocity_chain(&self) -> Chain<4> {
        let (sc, snc, siso, se, sne) = (
            self.concentric_slope_at_vmax,
            self.concentric_slope_near_vmax,
            self.isometric_slope,
            self.eccentric_slope_at_vmax,
            self.eccentric_slope_near_vmax,
        );
        let fe = self.max_eccentric_velocity_force_multiplier;
        let (kc, ke) = (self.concentric_curviness, self.eccentric_curviness);
        // The points near v~ = -1 and 1 lie on the mean of the two slopes.
        let (xnc, xne) = (-0.9, 0.9);
        let ync = 0.5 * (snc + sc) * (xnc + 1.0);
        let yne = fe + 0.5 * (sne + se) * (xne - 1.0);
        Chain {
            corners: [
                Corner::new(-1.0, 0.0, sc, xnc, ync, snc, kc),
                Corner::new(xnc, ync, snc, 0.0, 1.0, siso, kc),
                Corner::new(0.0, 1.0, siso, xne, yne, sne, ke),
                Corner::new(xne, yne, sne, 1.0, fe, se, ke),
            ],
            slope_before: sc,
            slope_after: se,
        }
    }

    /// The curves built from these parameters.
    pub fn curves(&self) -> MillardCurves {
        MillardCurves {
            active: self.active_chain(),
            passive: self.passive_chain(),
            velocity: self.velocity_chain(),
        }
    }

    /// These parameters as a damped Millard2012EquilibriumMuscle uses them
    /// (fibre damping at least 0.001): OpenSim then sets the active curve's
    /// minimum value and the force-velocity slopes at +-v_max to zero.
    pub fn damped_muscle(&self) -> Millard2012 {
        let mut p = *self;
        if p.fiber_damping >= MIN_NONZERO_DAMPING {
            p.minimum_value = p.minimum_value.min(0.0);
            p.concentric_slope_at_vmax = p.concentric_slope_at_vmax.min(0.0);
            p.eccentric_slope_at_vmax = p.eccentric_slope_at_vmax.min(0.0);
        }
        p
    }

    /// Active force-length multiplier f_L and its slope at l~.
    pub fn active_force_length(&self, l_norm: f64) -> (f64, f64) {
        self.active_chain().eval(l_norm)
    }

    /// Passive force-length multiplier f_PE and its slope at l~.
    pub fn passive_force_length(&self, l_norm: f64) -> (f64, f64) {
        self.passive_chain().eval(l_norm)
    }

    /// Force-velocity multiplier f_V and its slope at v~ (lengthening positive).
    pub fn force_velocity(&self, v_norm: f64) -> (f64, f64) {
        self.velocity_chain().eval(v_norm)
    }
}

/// The fibre damping below which OpenSim's Millard muscle is undamped.
pub const MIN_NONZERO_DAMPING: f64 = 0.001;

/// The three curves of one parameter set, built ([`Millard2012::curves`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MillardCurves {
    active: Chain<5>,
    passive: Chain<2>,
    velocity: Chain<4>,
}

impl MillardCurves {
    /// Active force-length multiplier f_L and its slope at l~.
    pub fn active_force_length(&self, l_norm: f64) -> (f64, f64) {
        self.active.eval(l_norm)
    }

    /// Passive force-length multiplier f_PE and its slope at l~.
    pub fn passive_force_length(&self, l_norm: f64) -> (f64, f64) {
        self.passive.eval(l_norm)
    }

    /// Force-velocity multiplier f_V and its slope at v~ (lengthening positive).
    pub fn force_velocity(&self, v_norm: f64) -> (f64, f64) {
        self.velocity.eval(v_norm)
    }
}
