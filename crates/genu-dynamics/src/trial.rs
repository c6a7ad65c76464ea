//! A trial's inputs to inverse dynamics: coordinates from an OpenSim
//! coordinates table with their smoothed rates, and the ground reactions of
//! an ExternalLoads file at the frame times.
//!
//! Rates: each coordinate is low-passed with genu-io's zero-lag 4th-order
//! Butterworth (a 2nd-order section run forward and backward, -6 dB at the
//! cut-off) and differentiated twice by central differences
//! (`genu_io::signal::smoothed_derivatives`). [`DEFAULT_CUTOFF_HZ`] is 6 Hz,
//! the InverseDynamicsTool setting of the project's OpenSim fixtures and
//! docs/method.md section 3's value for lunges. OpenSim itself filters with a
//! 3rd-order IIR run both ways and differentiates quintic splines, so the two
//! agree only up to the filters' difference (see the crate tests).
//! [`Smoothing::OpenSim`] reproduces OpenSim's filter instead: the record
//! padded by half its length at each end by point reflection
//! (x(t0 - k dt) = 2 x(t0) - x(t0 + k dt), OpenSim's `Storage::pad`), a
//! 3rd-order Butterworth low-pass (bilinear transform with pre-warping, as
//! `Signal::LowpassIIR`) run forward and backward, central differences on
//! the padded result, then the padding cut off. Its values agree with
//! OpenSim's filtered coordinates to round-off (crate tests).
//!
//! Ground reactions are not filtered: force, centre of pressure and free
//! moment are interpolated linearly at the frame times, as OpenSim's
//! ExternalForce samples its (interpolating) splines at the frames.

use std::path::Path;

use genu_io::opensim::{ExternalLoads, Table};
use genu_io::signal::{derivative, resample_linear, smoothed_derivatives, Derivatives};
use genu_io::ForcePlate;
use genu_model::{BodyId, Model, MotionType};
use nalgebra::Point3;

use crate::inverse::{ExternalLoad, LoadFrame};
use crate::DynamicsError;

/// Cut-off of the coordinate low-pass before differentiation (Hz).
pub const DEFAULT_CUTOFF_HZ: f64 = 6.0;

/// How coordinates are smoothed before differentiation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Smoothing {
    /// The table's values as they are (already smooth data), central differences.
    None,
    /// genu-io's zero-lag 4th-order Butterworth at the cut-off (Hz), the pipeline's default.
    Butterworth {
        /// Low-pass cut-off (Hz).
        cutoff_hz: f64,
    },
    /// OpenSim's InverseDynamicsTool recipe at the cut-off (Hz), for comparisons with it.
    OpenSim {
        /// Low-pass cut-off (Hz).
        cutoff_hz: f64,
    },
}

/// Coordinates of a trial per frame in model order (SI): values, rates and
/// second rates.
#[derive(Debug, Clone, PartialEq)]
pub struct Kinematics {
    /// Time of each frame (s).
    pub times: Vec<f64>,
    /// Coordinates per frame (rad or m, model order).
    pub q: Vec<Vec<f64>>,
    /// Coordinate rates per frame (rad/s or m/s).
    pub qd: Vec<Vec<f64>>,
    /// Coordinate second rates per frame (rad/s^2 or m/s^2).
    pub qdd: Vec<Vec<f64>>,
    /// Model coordinates the table did not hold (kept at their defaults, at rest).
    pub missing: Vec<String>,
}

/// Coordinates from a MOT/STO table (columns named as the model's
/// coordinates; degrees converted when the header says `inDegrees=yes`).
/// The values are smoothed as `smoothing` says before differentiation, and
/// the smoothed values are returned. `path` only names the file in errors.
pub fn kinematics_from_table(
    model: &Model,
    table: &Table,
    path: &Path,
    smoothing: Smoothing,
) -> Result<Kinematics, DynamicsError> {
    let n_frames = table.time.len();
    if n_frames < 3 {
        return Err(DynamicsError::trial(
            path,
            "table",
            format!("{n_frames} frames; at least 3 are needed to differentiate"),
        ));
    }
    let rate = uniform_rate(&table.time)
        .ok_or_else(|| DynamicsError::trial(path, "time column", "frames are not evenly spaced"))?;
    let degrees = table.in_degrees.unwrap_or(false);
    let nc = model.coordinates.len();
    let mut q = vec![model.default_coordinates(); n_frames];
    let mut qd = vec![vec![0.0; nc]; n_frames];
    let mut qdd = vec![vec![0.0; nc]; n_frames];
    let mut missing = Vec::new();
    for (c, coord) in model.coordinates.iter().enumerate() {
        let Some(col) = table.index(&coord.name) else {
            missing.push(coord.name.clone());
            continue;
        };
        let scale = if degrees && coord.motion == MotionType::Rotational {
            std::f64::consts::PI / 180.0
        } else {
            1.0
        };
        let x: Vec<f64> = table.rows.iter().map(|r| r[col] * scale).collect();
        for (f, v) in x.iter().enumerate() {
            coord.check_value(*v).map_err(|m| {
                DynamicsError::trial(path, format!("frame {f}, column '{}'", coord.name), m)
            })?;
        }
        let bad = |e: String| DynamicsError::trial(path, format!("column '{}'", coord.name), e);
        let (value, velocity, acceleration) = match smoothing {
            Smoothing::Butterworth { cutoff_hz } => {
                let d =
                    smoothed_derivatives(&x, rate, cutoff_hz).map_err(|e| bad(e.to_string()))?;
                (d.value, d.velocity, d.acceleration)
            }
            Smoothing::OpenSim { cutoff_hz } => {
                let d = opensim_derivatives(&x, rate, cutoff_hz).map_err(bad)?;
                (d.value, d.velocity, d.acceleration)
            }
            Smoothing::None => {
                let v = derivative(&x, rate);
                let a = derivative(&v, rate);
                (x, v, a)
            }
        };
        for f in 0..n_frames {
            q[f][c] = value[f];
            qd[f][c] = velocity[f];
            qdd[f][c] = acceleration[f];
        }
    }
    Ok(Kinematics {
        times: table.time.clone(),
        q,
        qd,
        qdd,
        missing,
    })
}

/// A section of a recursive filter in transposed direct form II, at most
/// second order (`a[0] == 1`).
#[derive(Debug, Clone, Copy)]
struct Section {
    b: [f64; 3],
    a: [f64; 3],
}

impl Section {
    /// Filters `x` in place, started in the steady state of its first
    /// sample (the sections have unit gain at zero frequency).
    fn run(&self, x: &mut [f64]) {
        let Some(&c) = x.first() else { return };
        let [b0, b1, b2] = self.b;
        let [_, a1, a2] = self.a;
        let mut z2 = (b2 - a2) * c;
        let mut z1 = (b1 - a1) * c + z2;
        for xi in x.iter_mut() {
            let u = *xi;
            let y = b0 * u + z1;
            z1 = b1 * u - a1 * y + z2;
            z2 = b2 * u - a2 * y;
            *xi = y;
        }
    }
}

/// The 3rd-order Butterworth low-pass, H(s) = 1 / ((s + 1)(s^2 + s + 1)),
/// by the bilinear transform pre-warped to `cutoff_hz`: a first-order and a
/// second-order section.
fn butterworth3(cutoff_hz: f64, rate_hz: f64) -> Result<[Section; 2], String> {
    if !(rate_hz.is_finite() && rate_hz > 0.0 && cutoff_hz > 0.0 && cutoff_hz < rate_hz / 2.0) {
        return Err(format!(
            "cut-off {cutoff_hz} Hz must be positive and below half the rate {rate_hz} Hz"
        ));
    }
    let k = (std::f64::consts::PI * cutoff_hz / rate_hz).tan();
    let g1 = k / (k + 1.0);
    let first = Section {
        b: [g1, g1, 0.0],
        a: [1.0, (k - 1.0) / (k + 1.0), 0.0],
    };
    let n2 = 1.0 + k + k * k;
    let g2 = k * k / n2;
    let second = Section {
        b: [g2, 2.0 * g2, g2],
        a: [1.0, 2.0 * (k * k - 1.0) / n2, (1.0 - k + k * k) / n2],
    };
    Ok([first, second])
}

/// OpenSim's smoothing (module docs) with central differences.
fn opensim_derivatives(x: &[f64], rate_hz: f64, cutoff_hz: f64) -> Result<Derivatives, String> {
    let sections = butterworth3(cutoff_hz, rate_hz)?;
    let n = x.len();
    let p = (n / 2).min(n.saturating_sub(1));
    let mut ext = Vec::with_capacity(n + 2 * p);
    ext.extend((1..=p).rev().map(|i| 2.0 * x[0] - x[i]));
    ext.extend_from_slice(x);
    ext.extend((1..=p).map(|i| 2.0 * x[n - 1] - x[n - 1 - i]));
    for s in &sections {
        s.run(&mut ext);
    }
    ext.reverse();
    for s in &sections {
        s.run(&mut ext);
    }
    ext.reverse();
    let v = derivative(&ext, rate_hz);
    let a = derivative(&v, rate_hz);
    let cut = |y: &[f64]| y[p..p + n].to_vec();
    Ok(Derivatives {
        value: cut(&ext),
        velocity: cut(&v),
        acceleration: cut(&a),
    })
}

/// 1 / step when the steps agree to 1e-6 relative.
fn uniform_rate(t: &[f64]) -> Option<f64> {
    let dt = (t[t.len() - 1] - t[0]) / (t.len() - 1) as f64;
    if dt.is_nan() || dt <= 0.0 {
        return None;
    }
    t.windows(2)
        .all(|w| ((w[1] - w[0]) - dt).abs() <= 1e-6 * dt)
        .then_some(1.0 / dt)
}

/// One external force of an ExternalLoads file, bound to its model body.
#[derive(Debug, Clone)]
pub struct BoundLoad {
    /// Name of the ExternalForce.
    pub name: String,
    /// The body it is applied to.
    pub body: BodyId,
    /// Its force, centre of pressure and free moment over time (N, m, N m; ground).
    pub plate: ForcePlate,
    /// Where the plate's force, point and torque are expressed.
    pub frame: LoadFrame,
}

/// Binds each ExternalForce to its body (`applied_to_body`) and its data.
/// `plates` are those of `genu_io::opensim::read_external_loads_with_data`
/// (or `read_applied_loads_with_data`). A force, its point and torque
/// expressed in ground stay there; expressed in the body they are applied
/// to, they move with it ([`LoadFrame::Body`]); any other frame (or force
/// and point in different frames) is an error naming the force.
pub fn bind_loads(
    model: &Model,
    loads: &ExternalLoads,
    plates: Vec<ForcePlate>,
    path: &Path,
) -> Result<Vec<BoundLoad>, DynamicsError> {
    loads
        .forces
        .iter()
        .zip(plates)
        .map(|(f, plate)| {
            let body = model.body(&f.applied_to_body).ok_or_else(|| {
                DynamicsError::trial(
                    path,
                    format!("ExternalForce '{}'", f.name),
                    format!(
                        "applied to body '{}', which the model lacks",
                        f.applied_to_body
                    ),
                )
            })?;
            let frame = match (
                f.force_expressed_in_body.as_str(),
                f.point_expressed_in_body.as_str(),
            ) {
                ("ground", "ground") => LoadFrame::Ground,
                (a, b) if a == f.applied_to_body && b == f.applied_to_body => LoadFrame::Body,
                (a, b) => {
                    return Err(DynamicsError::trial(
                        path,
                        format!("ExternalForce '{}'", f.name),
                        format!(
                            "force expressed in '{a}' and point in '{b}': only ground, or both in the body it is applied to ('{}'), are supported",
                            f.applied_to_body
                        ),
                    ))
                }
            };
            Ok(BoundLoad {
                name: f.name.clone(),
                body,
                plate,
                frame,
            })
        })
        .collect()
}

/// The loads at each of `times` (linear interpolation, held outside the record).
pub fn loads_at(bound: &[BoundLoad], times: &[f64]) -> Vec<Vec<ExternalLoad>> {
    let mut out = vec![Vec::with_capacity(bound.len()); times.len()];
    for b in bound {
        let p = &b.plate;
        let comp = |v: &[genu_io::Vec3], k: usize| {
            resample_linear(&p.times, &v.iter().map(|x| x[k]).collect::<Vec<_>>(), times)
        };
        let f: Vec<Vec<f64>> = (0..3).map(|k| comp(&p.force, k)).collect();
        let c: Vec<Vec<f64>> = (0..3).map(|k| comp(&p.cop, k)).collect();
        let t: Vec<Vec<f64>> = (0..3).map(|k| comp(&p.free_moment, k)).collect();
        for (i, frame) in out.iter_mut().enumerate() {
            frame.push(ExternalLoad {
                body: b.body,
                force: nalgebra::Vector3::new(f[0][i], f[1][i], f[2][i]),
                point: Point3::new(c[0][i], c[1][i], c[2][i]),
                torque: nalgebra::Vector3::new(t[0][i], t[1][i], t[2][i]),
                frame: b.frame,
            });
        }
    }
    out
}
