//! A trial's inputs to inverse dynamics: coordinates from an OpenSim
//! coordinates table with their smoothed rates, and the ground reactions of
//! an ExternalLoads file at the frame times.
//!
//! Rates: each coordinate is low-passed with genu-io's zero-lag 4th-order
//! Butterworth (a 2nd-order section run forward and backward, -6 dB at the
//! cut-off) and differentiated twice by central differences
//! (`genu_io::signal::smoothed_derivatives`). [`DEFAULT_CUTOFF_HZ`] is 6 Hz,
//! the InverseDynamicsTool setting of the project's OpenSim fixtures and
//! METHOD section 3's value for lunges. OpenSim itself filters with a
//! 3rd-order IIR run both ways and differentiates quintic splines, so the two
//! agree only up to the filters' difference (see the crate tests).
//!
//! Ground reactions are not filtered: force, centre of pressure and free
//! moment are interpolated linearly at the frame times, as OpenSim's
//! ExternalForce samples its (interpolating) splines at the frames.

use std::path::Path;

use genu_io::opensim::{ExternalLoads, Table};
use genu_io::signal::{resample_linear, smoothed_derivatives};
use genu_io::ForcePlate;
use genu_model::{BodyId, Model, MotionType};
use nalgebra::Point3;

use crate::inverse::ExternalLoad;
use crate::DynamicsError;

/// Cut-off of the coordinate low-pass before differentiation (Hz).
pub const DEFAULT_CUTOFF_HZ: f64 = 6.0;

/// Coordinates of a trial per frame in model order (SI): values, rates and
/// second rates.
#[derive(Debug, Clone, PartialEq)]
pub struct Kinematics {
    pub times: Vec<f64>,
    pub q: Vec<Vec<f64>>,
    pub qd: Vec<Vec<f64>>,
    pub qdd: Vec<Vec<f64>>,
    /// Model coordinates the table did not hold (kept at their defaults, at rest).
    pub missing: Vec<String>,
}

/// Coordinates from a MOT/STO table (columns named as the model's
/// coordinates; degrees converted when the header says `inDegrees=yes`).
/// With `cutoff_hz` the values are low-passed before differentiation and the
/// filtered values are returned; with `None` the table's values are used as
/// they are (already smooth data). `path` only names the file in errors.
pub fn kinematics_from_table(model: &Model, table: &Table, path: &Path, cutoff_hz: Option<f64>) -> Result<Kinematics, DynamicsError> {
    let n_frames = table.time.len();
    if n_frames < 3 {
        return Err(DynamicsError::trial(path, "table", format!("{n_frames} frames; at least 3 are needed to differentiate")));
    }
    let rate = uniform_rate(&table.time).ok_or_else(|| DynamicsError::trial(path, "time column", "frames are not evenly spaced"))?;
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
        let scale = if degrees && coord.motion == MotionType::Rotational { std::f64::consts::PI / 180.0 } else { 1.0 };
        let x: Vec<f64> = table.rows.iter().map(|r| r[col] * scale).collect();
        if let Some(f) = x.iter().position(|v| !v.is_finite()) {
            return Err(DynamicsError::trial(path, format!("frame {f}, column '{}'", coord.name), "not a finite number"));
        }
        let (value, velocity, acceleration) = match cutoff_hz {
            Some(fc) => {
                let d = smoothed_derivatives(&x, rate, fc).map_err(|e| DynamicsError::trial(path, format!("column '{}'", coord.name), e.to_string()))?;
                (d.value, d.velocity, d.acceleration)
            }
            None => {
                let v = genu_io::signal::derivative(&x, rate);
                let a = genu_io::signal::derivative(&v, rate);
                (x, v, a)
            }
        };
        for f in 0..n_frames {
            q[f][c] = value[f];
            qd[f][c] = velocity[f];
            qdd[f][c] = acceleration[f];
        }
    }
    Ok(Kinematics { times: table.time.clone(), q, qd, qdd, missing })
}

/// 1 / step when the steps agree to 1e-6 relative.
fn uniform_rate(t: &[f64]) -> Option<f64> {
    let dt = (t[t.len() - 1] - t[0]) / (t.len() - 1) as f64;
    if dt.is_nan() || dt <= 0.0 {
        return None;
    }
    t.windows(2).all(|w| ((w[1] - w[0]) - dt).abs() <= 1e-6 * dt).then_some(1.0 / dt)
}

/// One external force of an ExternalLoads file, bound to its model body.
#[derive(Debug, Clone)]
pub struct BoundLoad {
    pub name: String,
    pub body: BodyId,
    pub plate: ForcePlate,
}

/// Binds each ExternalForce to its body (`applied_to_body`) and its data.
/// `plates` are those of `genu_io::opensim::read_external_loads_with_data`.
pub fn bind_loads(model: &Model, loads: &ExternalLoads, plates: Vec<ForcePlate>, path: &Path) -> Result<Vec<BoundLoad>, DynamicsError> {
    loads
        .forces
        .iter()
        .zip(plates)
        .map(|(f, plate)| {
            let body = model
                .body(&f.applied_to_body)
                .ok_or_else(|| DynamicsError::trial(path, format!("ExternalForce '{}'", f.name), format!("applied to body '{}', which the model lacks", f.applied_to_body)))?;
            Ok(BoundLoad { name: f.name.clone(), body, plate })
        })
        .collect()
}

/// The loads at each of `times` (linear interpolation, held outside the record).
pub fn loads_at(bound: &[BoundLoad], times: &[f64]) -> Vec<Vec<ExternalLoad>> {
    let mut out = vec![Vec::with_capacity(bound.len()); times.len()];
    for b in bound {
        let p = &b.plate;
        let comp = |v: &[genu_io::Vec3], k: usize| resample_linear(&p.times, &v.iter().map(|x| x[k]).collect::<Vec<_>>(), times);
        let f: Vec<Vec<f64>> = (0..3).map(|k| comp(&p.force, k)).collect();
        let c: Vec<Vec<f64>> = (0..3).map(|k| comp(&p.cop, k)).collect();
        let t: Vec<Vec<f64>> = (0..3).map(|k| comp(&p.free_moment, k)).collect();
        for (i, frame) in out.iter_mut().enumerate() {
            frame.push(ExternalLoad {
                body: b.body,
                force: nalgebra::Vector3::new(f[0][i], f[1][i], f[2][i]),
                point: Point3::new(c[0][i], c[1][i], c[2][i]),
                torque: nalgebra::Vector3::new(t[0][i], t[1][i], t[2][i]),
            });
        }
    }
    out
}
