//! Physical sanity checks per frame, apart from Newton's convergence: a
//! frame can converge and still be no valid result. A frame is flagged
//! when its solve failed or did not converge, when a foot on the ground
//! carries no measured external load (the missing ground reaction then
//! reappears as pelvis residual and as joint loads the subject never bore),
//! when the pelvis residual exceeds a stated fraction of body weight, or
//! when the recruitment is overloaded (activations above 1).

use genu_dynamics::{ExternalLoad, LoadFrame};
use genu_kinematics::pose::{forward_kinematics, Poses};
use genu_model::{BodyId, Model};
use genu_recruitment::Status;
use nalgebra::{Point3, Vector3};

use crate::output::body_weight;
use crate::trial::{plate_body, TrialInput};
use crate::{FdkError, FrameResult};

/// Why a frame is not a valid result. [`Flag::code`] numbers them for the
/// status file.
#[derive(Debug, Clone, PartialEq)]
pub enum Flag {
    /// The frame's input was bad or its solve failed (the message).
    Failed(String),
    /// Newton's iterations stopped short of the tolerance (why).
    NotConverged(String),
    /// A foot on the ground without a measured vertical load (the foot's body).
    Unsupported(String),
    /// The pelvis residual force is above its limit.
    PelvisForce,
    /// The pelvis residual moment is above its limit.
    PelvisMoment,
    /// The recruitment could not stay within activation 1.
    Overloaded,
}

impl Flag {
    /// The flag as a number for the status file: 0 valid, 1 failed, 2 not
    /// converged, 3 unsupported foot, 4 pelvis force, 5 pelvis moment, 6
    /// overloaded recruitment.
    pub fn code(&self) -> f64 {
        match self {
            Flag::Failed(_) => 1.0,
            Flag::NotConverged(_) => 2.0,
            Flag::Unsupported(_) => 3.0,
            Flag::PelvisForce => 4.0,
            Flag::PelvisMoment => 5.0,
            Flag::Overloaded => 6.0,
        }
    }
}

impl std::fmt::Display for Flag {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Flag::Failed(m) | Flag::NotConverged(m) => f.write_str(m),
            Flag::Unsupported(foot) => write!(f, "{foot} on the ground without a measured load"),
            Flag::PelvisForce => f.write_str("pelvis residual force above its limit"),
            Flag::PelvisMoment => f.write_str("pelvis residual moment above its limit"),
            Flag::Overloaded => f.write_str("recruitment overloaded"),
        }
    }
}

/// The limits of the checks (SI; body weight from the model's masses).
#[derive(Debug, Clone)]
pub struct Limits {
    /// Vertical force (N) above which a load counts as measured: above the
    /// noise of an unloaded plate, far below a foot's share of body weight.
    pub vertical_load_n: f64,
    /// A foot is on the ground when its lowest point is within this height
    /// (m) of the lowest it reaches in the trial ...
    pub ground_height_m: f64,
    /// ... and that point moves slower than this (m/s).
    pub ground_speed_m_s: f64,
    /// Largest pelvis residual force, as a fraction of body weight.
    pub pelvis_force_bw: f64,
    /// Largest pelvis residual moment, as a fraction of body weight times
    /// the leg length (pelvis to calcaneus in the model's default pose).
    pub pelvis_moment_bw_leg: f64,
}

impl Default for Limits {
    /// 20 N of vertical load; on the ground within 30 mm and below 0.5 m/s
    /// (a swinging foot moves at 2-5 m/s and clears the ground by 10-20 mm
    /// at its lowest, so both are needed; a stance foot's lowest point,
    /// heel then toes, stays nearly still); pelvis residuals up to 0.5 BW
    /// and 0.2 BW x leg length. The guideline of Hicks et al. 2015 (J
    /// Biomech Eng 137:020905), residual forces below 5 % of the peak
    /// external force, holds after residual reduction, which genu does not
    /// do: from marker kinematics and measured loads alone the residual
    /// runs at 0.1-0.3 BW even in single stance on a plate (the shipped
    /// walk: 0.13 BW at 1.5 s). The limit catches what is no dynamics at
    /// all, a stance limb's missing load (0.5 BW and more), not that
    /// common inconsistency.
    fn default() -> Self {
        Limits {
            vertical_load_n: 20.0,
            ground_height_m: 0.03,
            ground_speed_m_s: 0.5,
            pelvis_force_bw: 0.5,
            pelvis_moment_bw_leg: 0.2,
        }
    }
}

impl Limits {
    /// The pelvis residual limits of a model: force (N) and moment (N m).
    pub fn pelvis(&self, model: &Model) -> (f64, f64) {
        let bw = body_weight(model);
        (
            self.pelvis_force_bw * bw,
            self.pelvis_moment_bw_leg * bw * leg_length(model),
        )
    }
}

/// The leg length of a model (m): its root body's origin to the studied
/// side's calcaneus in the default pose; NaN without that body (the moment
/// check then never fires).
pub fn leg_length(model: &Model) -> f64 {
    let Some(foot) = model.body(plate_body(model)) else {
        return f64::NAN;
    };
    let mut poses = Poses::new(model);
    forward_kinematics(model, &model.default_coordinates(), &mut poses);
    let root = root_of(model, foot);
    (poses.point(foot, &Point3::origin()) - poses.point(root, &Point3::origin())).norm()
}

/// The body just below ground on the way from `body` (the root body).
fn root_of(model: &Model, mut body: BodyId) -> BodyId {
    while let Some(p) = model.index.parent_of_body[body] {
        if model.index.parent_of_body[p].is_none() {
            break;
        }
        body = p;
    }
    body
}

/// Whether `body` is `foot` or below it in the tree.
fn within(model: &Model, mut body: BodyId, foot: BodyId) -> bool {
    loop {
        if body == foot {
            return true;
        }
        match model.index.parent_of_body[body] {
            Some(p) => body = p,
            None => return false,
        }
    }
}

/// The vertical (up) of a model: against its gravity.
fn up(model: &Model) -> Vector3<f64> {
    let g = Vector3::from(model.gravity);
    if g.norm() > 0.0 {
        -g.normalize()
    } else {
        Vector3::y()
    }
}

/// Per frame, the first foot on the ground without a measured load, if
/// any. The feet are the bodies the trial's ground reactions (loads
/// expressed in ground) are applied to (an ExternalLoads file names both
/// feet; a foot no load is ever applied to cannot be checked; a load
/// expressed in its body, a hand or device on a segment, is no ground
/// reaction). A foot's points are the origins of its body and the
/// bodies below it (toes) and their markers; the floor under a foot is the
/// lowest its lowest point comes in the trial, so marker and origin offsets
/// above the sole do not matter. The kinematic criterion (low and still),
/// rather than gait events of the other foot, works for any task.
pub fn unsupported_feet(model: &Model, input: &TrialInput, limits: &Limits) -> Vec<Option<String>> {
    let n = input.frames();
    let mut feet: Vec<BodyId> = input
        .loads
        .iter()
        .flatten()
        .filter(|l| l.frame == LoadFrame::Ground)
        .map(|l| l.body)
        .collect();
    feet.sort_unstable();
    feet.dedup();
    let up = up(model);
    let mut out = vec![None; n];
    if n == 0 {
        return out;
    }
    // Per foot, its points (body and point in body coordinates).
    let local: Vec<Vec<(BodyId, Point3<f64>)>> = feet
        .iter()
        .map(|&foot| {
            let bodies: Vec<BodyId> = (0..model.bodies.len())
                .filter(|&b| within(model, b, foot))
                .collect();
            bodies
                .iter()
                .map(|&b| (b, Point3::origin()))
                .chain(
                    model
                        .markers
                        .iter()
                        .filter(|m| bodies.contains(&m.body_id))
                        .map(|m| (m.body_id, Point3::from(m.location))),
                )
                .collect()
        })
        .collect();
    // Per foot and frame, its points in ground.
    let mut points: Vec<Vec<Vec<Point3<f64>>>> = vec![Vec::with_capacity(n); feet.len()];
    let mut poses = Poses::new(model);
    for q in &input.q {
        forward_kinematics(model, q, &mut poses);
        for (f, l) in local.iter().enumerate() {
            points[f].push(l.iter().map(|(b, p)| poses.point(*b, p)).collect());
        }
    }
    for (f, &foot) in feet.iter().enumerate() {
        let pts = &points[f];
        let lowest: Vec<(usize, f64)> = pts
            .iter()
            .map(|frame| {
                frame
                    .iter()
                    .enumerate()
                    .map(|(i, p)| (i, up.dot(&p.coords)))
                    .min_by(|a, b| a.1.total_cmp(&b.1))
                    .unwrap_or((0, f64::NAN))
            })
            .collect();
        let floor = lowest
            .iter()
            .map(|l| l.1)
            .filter(|h| h.is_finite())
            .fold(f64::INFINITY, f64::min);
        for k in 0..n {
            let (i, h) = lowest[k];
            let (a, b) = (k.saturating_sub(1), (k + 1).min(n - 1));
            let dt = input.times[b] - input.times[a];
            let speed = if dt > 0.0 {
                (pts[b][i] - pts[a][i]).norm() / dt
            } else {
                0.0
            };
            let grounded = h - floor <= limits.ground_height_m && speed <= limits.ground_speed_m_s;
            if grounded
                && vertical_load(model, &input.loads[k], foot, &up) <= limits.vertical_load_n
                && out[k].is_none()
            {
                out[k] = Some(model.bodies[foot].name.clone());
            }
        }
    }
    out
}

/// The upward force of the ground reactions applied to `foot` or the
/// bodies below it (N).
fn vertical_load(model: &Model, loads: &[ExternalLoad], foot: BodyId, up: &Vector3<f64>) -> f64 {
    loads
        .iter()
        .filter(|l| l.frame == LoadFrame::Ground && within(model, l.body, foot))
        .map(|l| up.dot(&l.force))
        .filter(|f| f.is_finite())
        .sum()
}

/// Every frame's flag (None: a valid frame), in order of precedence: a
/// failed or unconverged solve, an unsupported foot, the pelvis residual
/// force, then moment, above its limit, an overloaded recruitment.
pub fn flag_frames(
    model: &Model,
    input: &TrialInput,
    results: &[Result<FrameResult, FdkError>],
    limits: &Limits,
) -> Vec<Option<Flag>> {
    let unsupported = unsupported_feet(model, input, limits);
    let (force_limit, moment_limit) = limits.pelvis(model);
    results
        .iter()
        .zip(unsupported)
        .map(|(r, foot)| match r {
            Err(e) => Some(Flag::Failed(e.to_string())),
            Ok(f) if !f.converged => Some(Flag::NotConverged(
                f.stop
                    .map_or_else(|| "not converged".to_string(), |s| s.to_string()),
            )),
            Ok(f) => foot.map(Flag::Unsupported).or_else(|| {
                // NaN residuals (a prescribed pelvis) never exceed a limit.
                if f.pelvis.force.norm() > force_limit {
                    Some(Flag::PelvisForce)
                } else if f.pelvis.moment.norm() > moment_limit {
                    Some(Flag::PelvisMoment)
                } else if f.recruitment == Status::Overloaded {
                    Some(Flag::Overloaded)
                } else {
                    None
                }
            }),
        })
        .collect()
}
