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
    /// The standing pose (full coordinate vector).
    pub q: Vec<f64>,
    /// Fit of the pose solve on the mean standing frame (nominal locations).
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
    sum.into_iter().zip(count).map(|(s, c)| (c > 0).then(|| s / c as f64)).collect()
}

/// Calibrates `markers` on the standing frames `frames` (problem marker order,
/// model ground). The pose is solved with the fixed (anatomical) markers at
/// their weight and the technical markers at `technical_weight` times theirs
/// (1: every marker as in OpenSim's marker placer; 0: anatomical calibration,
/// the pose from the landmarks alone); then each technical marker seen in the
/// standing trial is placed at its mean position, expressed in its body.
pub fn calibrate(model: &Model, trial: &str, markers: &[MarkerDef], weights: &[f64], spec: &CoordinateSpec, frames: &[Vec<Option<Vec3>>], technical_weight: f64, settings: &SolverSettings) -> Result<Calibration, MkoError> {
    let mean = mean_frame(frames, markers.len());
    let w: Vec<f64> = markers.iter().zip(weights).map(|(m, &w)| if m.fixed { w } else { w * technical_weight }).collect();
    let problem = Problem::new(model, markers.to_vec(), w, spec)?;
    let mut ws = Workspace::new(model, &problem);
    let mut x = problem.initial_x();
    let fit = problem.solve_frame(model, &mean, &mut x, &mut ws, settings, settings.first_frame_iterations);
    if let Some(f) = &fit.flag {
        return Err(MkoError::Calibration { trial: trial.to_string(), message: format!("the standing pose is not determined: {f}") });
    }
    let mut q = vec![0.0; model.coordinates.len()];
    problem.full_q(&x, &mut q);
    let poses = ws.poses();
    let mut out = markers.to_vec();
    let mut moved = Vec::new();
    for (k, m) in out.iter_mut().enumerate() {
        if m.fixed {
            continue;
        }
        if let Some(p) = mean[k] {
            let local = poses.body[m.body_id].inverse_transform_point(&Point3::from(p));
            moved.push((m.name.clone(), (local.coords - Vec3::from(m.location)).norm()));
            m.location = local.coords.into();
        }
    }
    Ok(Calibration { markers: out, q, pose_fit: fit, moved })
}
