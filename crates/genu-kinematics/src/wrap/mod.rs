//! Wrapping of one path segment over a wrap surface, in the surface's own
//! frame (OpenSim's convention: the cylinder axis is z, the ellipsoid's
//! semi-axes lie along x, y, z, every shape is centred at the origin).
//!
//! OpenSim decides *whether* and *on which side* a segment wraps by rules of
//! its own (the straight segment must cross the surface; a quadrant
//! constraint keeps the path on one half); those rules are followed here.
//! The wrapped path itself is the shortest one on that side: straight
//! tangent lines to the surface plus a geodesic between the tangent points.
//! Because it is a true shortest path, the derivative of its total length
//! with respect to an end point is the unit vector from the tangent point to
//! that end point (the tangent points' own motion does not change the length
//! to first order), which is what makes the moment arms exact.
//!
//! [`WrapFidelity::OpenSim`] instead reproduces OpenSim 4.6's own paths over
//! cylinders and ellipsoids, for comparison with OpenSim.

pub mod cylinder;
pub mod ellipsoid;
pub mod sphere;
pub mod torus;

use genu_model::WrapShape;
use nalgebra::{Point3, Vector3};

/// OpenSim's WrapObject::WrapAction: what a wrap object did to a segment.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Status {
    /// The segment does not wrap.
    NoWrap,
    /// An end point lies inside the surface: no wrapping (OpenSim `insideRadius`).
    InsideRadius,
    /// The segment wraps, but another segment of the path may wrap with a
    /// smaller length change (OpenSim `wrapped`).
    Wrapped,
    /// The straight segment crosses the surface: it must wrap (OpenSim `mandatoryWrap`).
    Mandatory,
}

impl Status {
    /// Whether the segment wraps (`Wrapped` or `Mandatory`).
    pub fn wraps(self) -> bool {
        matches!(self, Status::Wrapped | Status::Mandatory)
    }
}

/// The half of the surface the path is kept on: OpenSim's `quadrant`
/// ("all", "x", "+x", "-x", "y", ...); `sign == 0` means unconstrained.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Quadrant {
    /// The constrained axis: 0 x, 1 y, 2 z.
    pub axis: usize,
    /// +1 or -1 for the kept half, 0 for no constraint.
    pub sign: i8,
}

impl Quadrant {
    /// No constraint: the whole surface.
    pub const ALL: Quadrant = Quadrant { axis: 0, sign: 0 };

    /// Parses OpenSim's quadrant text ("all", "x", "+x", "-x", ...; case-insensitive).
    pub fn parse(text: &str) -> Result<Quadrant, WrapError> {
        let t = text.trim().to_ascii_lowercase();
        if t == "all" || t.is_empty() {
            return Ok(Quadrant::ALL);
        }
        let (sign, axis) = match t.strip_prefix('-') {
            Some(rest) => (-1, rest),
            None => (1, t.strip_prefix('+').unwrap_or(&t)),
        };
        let axis = match axis {
            "x" => 0,
            "y" => 1,
            "z" => 2,
            _ => return Err(WrapError::Quadrant(text.to_string())),
        };
        Ok(Quadrant { axis, sign })
    }

    /// Whether the quadrant restricts wrapping to one half.
    pub fn constrained(&self) -> bool {
        self.sign != 0
    }

    /// Whether a coordinate value lies on the active side (OpenSim's DSIGN:
    /// zero counts as positive).
    fn on_side(&self, value: f64) -> bool {
        dsign(value) == self.sign
    }
}

/// OpenSim's DSIGN: +1 for values >= 0, -1 otherwise.
fn dsign(v: f64) -> i8 {
    if v >= 0.0 {
        1
    } else {
        -1
    }
}

/// OpenSim's PathWrap method; only the ellipsoid uses it (to choose its side).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Method {
    /// The axial choice of c1 blended with the fan technique (the mean direction
    /// from the chord to the surface) when the segment is not near an axis
    /// (OpenSim's default).
    Hybrid,
    /// c1 is the surface point closest to the segment's midpoint.
    Midpoint,
    /// c1 from where the segment crosses the coordinate plane normal to the
    /// axis it is most parallel to (Frans' technique).
    Axial,
}

impl Method {
    /// Parses OpenSim's method name ("hybrid" or empty, "midpoint", "axial"; case-insensitive).
    pub fn parse(text: &str) -> Result<Method, WrapError> {
        match text.trim().to_ascii_lowercase().as_str() {
            "hybrid" | "" => Ok(Method::Hybrid),
            "midpoint" => Ok(Method::Midpoint),
            "axial" => Ok(Method::Axial),
            _ => Err(WrapError::Method(text.to_string())),
        }
    }
}

/// Why a wrap object cannot be used.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum WrapError {
    /// The quadrant text is not one OpenSim knows.
    #[error("unknown wrap quadrant '{0}' (expected all, x, -x, y, -y, z or -z)")]
    Quadrant(String),
    /// The method name is not one OpenSim knows.
    #[error("unknown wrap method '{0}' (expected hybrid, midpoint or axial)")]
    Method(String),
    /// A dimension is not positive and finite.
    #[error("wrap surface dimensions must be positive and finite: {0}")]
    Dimensions(String),
    /// The shape is not supported (a torus).
    #[error("{0}")]
    Unsupported(String),
}

/// Surface points kept for display (tangent points included).
pub const DISPLAY_POINTS: usize = 9;

/// The result of wrapping one segment p1-p2, in the wrap frame.
#[derive(Debug, Clone, Copy)]
pub struct Wrap {
    /// Whether and how the segment wraps.
    pub status: Status,
    /// Tangent points: where the path leaves the line from p1 and joins the line to p2.
    pub r1: Point3<f64>,
    /// See `r1`.
    pub r2: Point3<f64>,
    /// Length on the surface between r1 and r2 (m).
    pub surface_length: f64,
    /// Gradient of the whole wrapped length |p1 r1| + surface + |r2 p2|
    /// with respect to p1 and to p2.
    pub grad1: Vector3<f64>,
    /// See `grad1`.
    pub grad2: Vector3<f64>,
    /// Points on the surface path from r1 to r2 (the first `n_display`).
    pub display: [Point3<f64>; DISPLAY_POINTS],
    /// Number of `display` points used.
    pub n_display: usize,
}

impl Wrap {
    /// No wrap, with the given status; points and gradients zero.
    pub fn none(status: Status) -> Wrap {
        Wrap {
            status,
            r1: Point3::origin(),
            r2: Point3::origin(),
            surface_length: 0.0,
            grad1: Vector3::zeros(),
            grad2: Vector3::zeros(),
            display: [Point3::origin(); DISPLAY_POINTS],
            n_display: 0,
        }
    }

    /// Total length of the wrapped segment p1 -> r1 -> (surface) -> r2 -> p2.
    pub fn total_length(&self, p1: &Point3<f64>, p2: &Point3<f64>) -> f64 {
        (p1 - self.r1).norm() + self.surface_length + (p2 - self.r2).norm()
    }

    /// Fills the tangent-line gradients from the tangent points.
    fn finish(mut self, p1: &Point3<f64>, p2: &Point3<f64>) -> Wrap {
        self.grad1 = unit_or_zero(p1 - self.r1);
        self.grad2 = unit_or_zero(p2 - self.r2);
        self
    }
}

fn unit_or_zero(v: Vector3<f64>) -> Vector3<f64> {
    let n = v.norm();
    if n > 0.0 {
        v / n
    } else {
        Vector3::zeros()
    }
}

/// Which path a wrap object gives a segment.
///
/// `Exact` (the default) is the shortest path on the side OpenSim's rules
/// pick, whose moment arms are exact derivatives -dL/dq. `OpenSim` reproduces
/// OpenSim 4.6's own construction where it differs from the shortest path,
/// so that lengths and moment arms can be compared with OpenSim's: for a
/// cylinder its slid tangent points and helix (see [`cylinder`]), for an
/// ellipsoid its plane-section path (see [`ellipsoid`]); spheres give the
/// same (great-circle) path in both modes. In `OpenSim` mode the moment
/// arms are OpenSim's (the tension's generalised force with the tangent
/// points fixed in the wrap body), which are not -dL/dq of its length.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum WrapFidelity {
    /// The shortest path on the side OpenSim's rules pick; moment arms are -dL/dq.
    #[default]
    Exact,
    /// OpenSim 4.6's own construction, for comparison with OpenSim.
    OpenSim,
}

/// Solver state an ellipsoid wrap keeps between evaluations (warm start).
#[derive(Debug, Clone, Copy, Default)]
pub struct WarmStart {
    pub(crate) valid: bool,
    pub(crate) angle: f64,
    pub(crate) length: f64,
    pub(crate) side: Vector3<f64>,
}

/// Wraps the segment p1-p2 (wrap frame) over `shape`.
pub fn wrap_segment(
    shape: &WrapShape,
    quadrant: Quadrant,
    method: Method,
    p1: &Point3<f64>,
    p2: &Point3<f64>,
    warm: &mut WarmStart,
) -> Wrap {
    wrap_segment_with(WrapFidelity::Exact, shape, quadrant, method, p1, p2, warm)
}

/// [`wrap_segment`] with the path construction chosen by `fidelity`.
pub fn wrap_segment_with(
    fidelity: WrapFidelity,
    shape: &WrapShape,
    quadrant: Quadrant,
    method: Method,
    p1: &Point3<f64>,
    p2: &Point3<f64>,
    warm: &mut WarmStart,
) -> Wrap {
    match *shape {
        WrapShape::Cylinder { radius, length } => match fidelity {
            WrapFidelity::Exact => cylinder::wrap(radius, length, quadrant, p1, p2),
            WrapFidelity::OpenSim => cylinder::wrap_opensim(radius, length, quadrant, p1, p2),
        },
        WrapShape::Sphere { radius } => sphere::wrap(radius, quadrant, p1, p2),
        WrapShape::Ellipsoid { dimensions } => match fidelity {
            WrapFidelity::Exact => ellipsoid::wrap(&dimensions, quadrant, method, p1, p2, warm),
            WrapFidelity::OpenSim => ellipsoid::wrap_opensim(&dimensions, quadrant, method, p1, p2),
        },
        WrapShape::Torus {
            inner_radius,
            outer_radius,
        } => torus::wrap(inner_radius, outer_radius, quadrant, p1, p2),
    }
}

/// Checks that a shape can be wrapped over (positive dimensions; supported type).
pub fn check_shape(shape: &WrapShape) -> Result<(), WrapError> {
    let dims: Vec<f64> = match *shape {
        WrapShape::Cylinder { radius, length } => vec![radius, length],
        WrapShape::Sphere { radius } => vec![radius],
        WrapShape::Ellipsoid { dimensions } => dimensions.to_vec(),
        WrapShape::Torus {
            inner_radius,
            outer_radius,
        } => {
            torus::check(inner_radius, outer_radius)?;
            vec![inner_radius, outer_radius]
        }
    };
    if dims.iter().all(|d| d.is_finite() && *d > 0.0) {
        Ok(())
    } else {
        Err(WrapError::Dimensions(format!("{dims:?}")))
    }
}

/// Evenly spaced display samples of a curve given by `at(t)`, t in [0, 1].
fn sample_display(
    mut at: impl FnMut(f64) -> Point3<f64>,
) -> ([Point3<f64>; DISPLAY_POINTS], usize) {
    let mut pts = [Point3::origin(); DISPLAY_POINTS];
    for (k, p) in pts.iter_mut().enumerate() {
        *p = at(k as f64 / (DISPLAY_POINTS - 1) as f64);
    }
    (pts, DISPLAY_POINTS)
}
