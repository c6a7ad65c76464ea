//! Scale factors per body: measurements on the standing trial, manual factors,
//! bodies held at 1, in the settings' order (as OpenSim's ModelScaler).

use genu_io::MarkerData;
use genu_kinematics::{forward_kinematics, Poses};
use genu_model::{point, BodyId, Model};

use crate::settings::{parse_axes, Settings, Step};
use crate::ScaleError;

/// One marker pair of a measurement.
#[derive(Debug, Clone, PartialEq)]
pub struct PairResult {
    /// The two markers.
    pub markers: [String; 2],
    /// Their distance on the model in its default pose (m).
    pub model: f64,
    /// Their mean distance over the time range of the trial (m).
    pub trial: f64,
}

/// What one measurement gave.
#[derive(Debug, Clone, PartialEq)]
pub struct MeasurementResult {
    /// The measurement's name.
    pub name: String,
    /// Mean over the pairs of trial / model distance.
    pub factor: f64,
    /// The pairs.
    pub pairs: Vec<PairResult>,
}

/// Scale factors of every body (x, y, z of its frame), in model body order
/// (ground first, always 1), with the measurements that made them.
#[derive(Debug, Clone, PartialEq)]
pub struct Factors {
    /// Per body.
    pub bodies: Vec<[f64; 3]>,
    /// Per measurement, in settings order.
    pub measurements: Vec<MeasurementResult>,
}

impl Factors {
    /// Every body at scale 1.
    pub fn unity(model: &Model) -> Factors {
        Factors {
            bodies: vec![[1.0; 3]; model.bodies.len()],
            measurements: Vec::new(),
        }
    }

    /// The factors of a body by name.
    pub fn of(&self, model: &Model, body: &str) -> Option<[f64; 3]> {
        model.body(body).map(|b| self.bodies[b])
    }
}

fn body_id(model: &Model, context: String, body: &str) -> Result<BodyId, ScaleError> {
    model.body(body).ok_or_else(|| ScaleError::UnknownBody {
        context,
        body: body.to_string(),
    })
}

/// The first and last frame of `[t0, t1]` as OpenSim's MarkerData picks them:
/// the last frame at or before `t0`, then the first from there at or after `t1`.
pub fn frame_range(markers: &MarkerData, range: Option<[f64; 2]>) -> (usize, usize) {
    let n = markers.n_frames();
    let Some([t0, t1]) = range else {
        return (0, n.saturating_sub(1));
    };
    let start = markers.times.iter().rposition(|&t| t <= t0).unwrap_or(0);
    let end = (start..n)
        .find(|&f| markers.times[f] >= t1)
        .unwrap_or(n.saturating_sub(1));
    (start, end)
}

/// Checks that `range` overlaps the trial.
pub fn check_range(
    markers: &MarkerData,
    trial: &str,
    range: Option<[f64; 2]>,
) -> Result<(), ScaleError> {
    let (Some([t0, t1]), Some(&first), Some(&last)) =
        (range, markers.times.first(), markers.times.last())
    else {
        return if markers.n_frames() == 0 {
            Err(ScaleError::TimeRange {
                trial: trial.to_string(),
                t0: f64::NAN,
                t1: f64::NAN,
                message: "the trial has no frames".into(),
            })
        } else {
            Ok(())
        };
    };
    if t0 > last || t1 < first {
        return Err(ScaleError::TimeRange {
            trial: trial.to_string(),
            t0,
            t1,
            message: format!("the trial spans {first}-{last} s"),
        });
    }
    Ok(())
}

/// Every body the settings name is in the model.
pub fn check_bodies(model: &Model, settings: &Settings) -> Result<(), ScaleError> {
    for m in &settings.measurements {
        for b in &m.bodies {
            body_id(model, format!("measurement '{}'", m.name), &b.body)?;
        }
    }
    for s in &settings.manual {
        body_id(model, "a manual scale".into(), &s.body)?;
    }
    for b in &settings.unscaled_bodies {
        body_id(model, "unscaled_bodies".into(), b)?;
    }
    Ok(())
}

/// The scale factors of `settings` for `model` from the standing trial
/// `trial` (markers in the model's ground, metres; `trial_name` in messages).
///
/// A measurement's factor is the mean over its pairs of the pair's distance
/// in the trial (the mean over the frames of the time range where both are
/// seen) divided by its distance on the model in the default pose. Steps run
/// in the settings' order, each overwriting the axes it sets; the unscaled
/// bodies are set to 1 last.
pub fn compute_factors(
    model: &Model,
    settings: &Settings,
    trial: &MarkerData,
    trial_name: &str,
) -> Result<Factors, ScaleError> {
    check_bodies(model, settings)?;
    let mut out = Factors::unity(model);
    let mut poses = Poses::new(model);
    forward_kinematics(model, &model.default_coordinates(), &mut poses);
    let marker_at = |measurement: &str, name: &str| {
        let k = model
            .index
            .markers
            .get(name)
            .ok_or_else(|| ScaleError::UnknownMarker {
                measurement: measurement.to_string(),
                marker: name.to_string(),
            })?;
        let m = &model.markers[*k];
        Ok::<_, ScaleError>(poses.point(m.body_id, &point(m.location)))
    };
    for step in &settings.order {
        match step {
            Step::Measurements => {
                if !settings.measurements.is_empty() {
                    check_range(trial, trial_name, settings.time_range)?;
                }
                let (f0, f1) = frame_range(trial, settings.time_range);
                for m in &settings.measurements {
                    let mut pairs = Vec::new();
                    for [a, b] in &m.pairs {
                        let model_length = (marker_at(&m.name, a)? - marker_at(&m.name, b)?).norm();
                        let column = |name: &str| {
                            trial.index(name).ok_or_else(|| ScaleError::MissingInTrial {
                                measurement: m.name.clone(),
                                marker: name.to_string(),
                                trial: trial_name.to_string(),
                            })
                        };
                        let (ia, ib) = (column(a)?, column(b)?);
                        let (mut sum, mut n) = (0.0, 0usize);
                        for frame in &trial.frames[f0..=f1] {
                            if let (Some(pa), Some(pb)) = (frame[ia], frame[ib]) {
                                sum += (pb - pa).norm();
                                n += 1;
                            }
                        }
                        if n == 0 {
                            return Err(ScaleError::NoData {
                                measurement: m.name.clone(),
                                a: a.clone(),
                                b: b.clone(),
                                trial: trial_name.to_string(),
                                t0: trial.times[f0],
                                t1: trial.times[f1],
                            });
                        }
                        let trial_length = sum / n as f64;
                        for (length, on) in [
                            (model_length, "on the model".to_string()),
                            (trial_length, format!("in {trial_name}")),
                        ] {
                            if length.is_nan() || length <= 0.0 {
                                return Err(ScaleError::ZeroLength {
                                    measurement: m.name.clone(),
                                    a: a.clone(),
                                    b: b.clone(),
                                    on,
                                });
                            }
                        }
                        pairs.push(PairResult {
                            markers: [a.clone(), b.clone()],
                            model: model_length,
                            trial: trial_length,
                        });
                    }
                    let factor =
                        pairs.iter().map(|p| p.trial / p.model).sum::<f64>() / pairs.len() as f64;
                    for b in &m.bodies {
                        let id = body_id(model, format!("measurement '{}'", m.name), &b.body)?;
                        for k in parse_axes(&b.axes).unwrap_or_default() {
                            out.bodies[id][k] = factor;
                        }
                    }
                    out.measurements.push(MeasurementResult {
                        name: m.name.clone(),
                        factor,
                        pairs,
                    });
                }
            }
            Step::Manual => {
                for s in &settings.manual {
                    let id = body_id(model, "a manual scale".into(), &s.body)?;
                    out.bodies[id] = s.factors;
                }
            }
        }
    }
    for b in &settings.unscaled_bodies {
        out.bodies[body_id(model, "unscaled_bodies".into(), b)?] = [1.0; 3];
    }
    out.bodies[0] = [1.0; 3];
    Ok(out)
}
