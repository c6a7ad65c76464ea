//! Standing calibration: the pose of the standing trial, then the locations of
//! the technical (non-fixed) markers in their segment frames, reused by every
//! dynamic trial of the subject.

use genu_model::Model;
use nalgebra::Point3;

use crate::markerset::MarkerDef;
use crate::solver::{CoordinateSpec, FrameFit, Problem, SolverSettings, Workspace};
use crate::{MkoError, Vec3};

/// What the calibration found.
#[derive(Debug, Clone)]
pub struct Calibration {
    /// The marker set with the technical markers moved to where the standing
    /// trial saw them (fixed markers and markers absent from the standing trial
    /// keep their nominal location).
    pub markers: Vec<MarkerDef>,
    /// The mean standing pose (full coordinate vector).
    pub q: Vec<f64>,
    /// Fit of the standing pose solves (nominal locations): RMS over all
    /// frames, largest error of any frame; the other fields of the first frame.
    pub pose_fit: FrameFit,
    /// Distance each technical marker moved (name, m).
    pub moved: Vec<(String, f64)>,
}

/// The mean position of every marker over the frames where it is seen
/// (problem marker order). A subject standing still makes the mean frame a
/// low-noise estimate of the standing posture.
pub fn mean_frame(frames: &[Vec<Option<Vec3>>], n_markers: usize) -> Vec<Option<Vec3>> {
    let mut sum = vec![Vec3::zeros(); n_markers];
    let mut count = vec![0usize; n_markers];
    for fr in frames {
        for (k, p) in fr.iter().enumerate().take(n_markers) {
            if let Some(p) = p {
                sum[k] += p;
                count[k] += 1;
            }
        }
    }
    sum.into_iter()
        .zip(count)
        .map(|(s, c)| (c > 0).then(|| s / c as f64))
        .collect()
}

/// Calibrates `markers` on the standing frames `frames` (problem marker order,
/// model ground). The pose of every standing frame is solved (warm-started)
/// with the fixed (anatomical) markers at their weight and the technical
/// markers at `technical_weight` times theirs (1: every marker, as OpenSim's
/// marker placer; 0: anatomical calibration, the pose from the landmarks
/// alone); each technical marker seen in the standing trial is then placed at
/// the mean, over the frames, of its measured position expressed in its body
/// frame, which is its least-squares location given the poses (the subject may
/// sway).
#[allow(clippy::too_many_arguments)]
pub fn calibrate(
    model: &Model,
    trial: &str,
    markers: &[MarkerDef],
    weights: &[f64],
    spec: &CoordinateSpec,
    frames: &[Vec<Option<Vec3>>],
    technical_weight: f64,
    settings: &SolverSettings,
) -> Result<Calibration, MkoError> {
    if frames.is_empty() {
        return Err(MkoError::Calibration {
            trial: trial.to_string(),
            message: "no frames".into(),
        });
    }
    let w: Vec<f64> = markers
        .iter()
        .zip(weights)
        .map(|(m, &w)| if m.fixed { w } else { w * technical_weight })
        .collect();
    let problem = Problem::new(model, markers.to_vec(), w, spec)?;
    let mut ws = Workspace::new(model, &problem);
    let mut x = problem.initial_x();
    let mut sum = vec![Vec3::zeros(); markers.len()];
    let mut count = vec![0usize; markers.len()];
    let mut q = vec![0.0; model.coordinates.len()];
    let mut q_sum = vec![0.0; model.coordinates.len()];
    let mut fits = Vec::with_capacity(frames.len());
    for (f, meas) in frames.iter().enumerate() {
        let iters = if f == 0 {
            settings.first_frame_iterations
        } else {
            settings.max_iterations
        };
        let fit = problem.solve_frame(model, meas, &mut x, &mut ws, settings, iters);
        if let Some(flag) = &fit.flag {
            return Err(MkoError::Calibration {
                trial: trial.to_string(),
                message: format!(
                    "frame {}: the standing pose is not determined: {flag}",
                    f + 1
                ),
            });
        }
        problem.full_q(&x, &mut q);
        for (s, v) in q_sum.iter_mut().zip(&q) {
            *s += v;
        }
        let poses = ws.poses();
        for (k, m) in markers.iter().enumerate() {
            if let (false, Some(p)) = (m.fixed, meas[k]) {
                sum[k] += poses.body[m.body_id]
                    .inverse_transform_point(&Point3::from(p))
                    .coords;
                count[k] += 1;
            }
        }
        fits.push(fit);
    }
    let mut out = markers.to_vec();
    let mut moved = Vec::new();
    for (k, m) in out.iter_mut().enumerate() {
        if count[k] > 0 {
            let local = sum[k] / count[k] as f64;
            moved.push((m.name.clone(), (local - Vec3::from(m.location)).norm()));
            m.location = local.into();
        }
    }
    let n = frames.len() as f64;
    let mut pose_fit = fits[0].clone();
    pose_fit.rms = (fits.iter().map(|f| f.rms * f.rms).sum::<f64>() / n).sqrt();
    pose_fit.max = fits.iter().map(|f| f.max).fold(0.0, f64::max);
    Ok(Calibration {
        markers: out,
        q: q_sum.iter().map(|v| v / n).collect(),
        pose_fit,
        moved,
    })
}
