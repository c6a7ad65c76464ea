//! Marker placement on the scaled model, as OpenSim's MarkerPlacer: the
//! trial's marker positions averaged over the time range, one static fit of
//! the model to that mean frame (genu-mko's least squares, marker weights
//! from the settings, held coordinates at their defaults), then every marker
//! that is not `fixed` and was seen moved to its mean position, expressed in
//! its body's frame at the fitted pose.

use genu_io::MarkerData;
use genu_kinematics::{forward_kinematics, Poses};
use genu_mko::calibrate::mean_frame;
use genu_mko::{CoordinateSpec, FrameFit, Problem, SolverSettings, Workspace};
use genu_model::{Marker, Model};
use nalgebra::Point3;

use crate::measure::{check_range, frame_range};
use crate::settings::PlacementSettings;
use crate::ScaleError;

/// The model's markers that the trial has, with their mean positions over
/// the frames of `range` (model ground, m; None where never seen).
#[derive(Debug, Clone)]
pub struct StaticFrame {
    /// Model markers present in the trial.
    pub markers: Vec<Marker>,
    /// Their mean positions.
    pub positions: Vec<Option<genu_io::Vec3>>,
}

/// Averages the trial over `range` for the model's markers.
pub fn static_frame(
    model: &Model,
    trial: &MarkerData,
    trial_name: &str,
    range: Option<[f64; 2]>,
) -> Result<StaticFrame, ScaleError> {
    check_range(trial, trial_name, range)?;
    let (f0, f1) = frame_range(trial, range);
    let (markers, columns): (Vec<Marker>, Vec<usize>) = model
        .markers
        .iter()
        .filter_map(|m| trial.index(&m.name).map(|c| (m.clone(), c)))
        .unzip();
    let frames: Vec<Vec<_>> = trial.frames[f0..=f1]
        .iter()
        .map(|fr| columns.iter().map(|&c| fr[c]).collect())
        .collect();
    let positions = mean_frame(&frames, markers.len());
    Ok(StaticFrame { markers, positions })
}

/// The least-squares pose of `model` on the static frame, from the default
/// pose; the full coordinate vector and the fit.
pub fn fit_static_pose(
    model: &Model,
    frame: &StaticFrame,
    settings: &PlacementSettings,
) -> Result<(Vec<f64>, FrameFit), ScaleError> {
    let weights: Vec<f64> = frame
        .markers
        .iter()
        .map(|m| settings.weights.get(&m.name).copied().unwrap_or(1.0))
        .collect();
    let spec = CoordinateSpec {
        hold: settings.hold.clone(),
        couplings: Vec::new(),
    };
    let problem = Problem::new(model, frame.markers.clone(), weights, &spec)?;
    let mut ws = Workspace::new(model, &problem);
    let mut x = problem.initial_x();
    let solver = SolverSettings::default();
    let fit = problem.solve_frame(
        model,
        &frame.positions,
        &mut x,
        &mut ws,
        &solver,
        solver.first_frame_iterations,
    );
    let mut q = model.default_coordinates();
    problem.full_q(&x, &mut q);
    Ok((q, fit))
}

/// `model` with the markers of the static frame only (as OpenSim's
/// MarkerPlacer, which deletes the model's markers the trial lacks), each
/// that is not `fixed` moved to its mean position, in its body's frame at
/// pose `q`; and how far each moved.
pub fn move_markers(
    model: &Model,
    frame: &StaticFrame,
    q: &[f64],
) -> Result<(Model, Vec<(String, f64)>), ScaleError> {
    let mut poses = Poses::new(model);
    forward_kinematics(model, q, &mut poses);
    let mut placed = model.clone();
    placed.markers = frame.markers.clone();
    let mut moved = Vec::new();
    for (m, p) in placed.markers.iter_mut().zip(&frame.positions) {
        if let (false, Some(p)) = (m.fixed, p) {
            let local = poses.body[m.body_id].inverse_transform_point(&Point3::from(*p));
            moved.push((
                m.name.clone(),
                (local.coords - nalgebra::Vector3::from(m.location)).norm(),
            ));
            m.location = local.coords.into();
        }
    }
    Ok((placed.finish()?, moved))
}

/// What marker placement did.
#[derive(Debug, Clone)]
pub struct Placement {
    /// The model with its markers placed.
    pub model: Model,
    /// The fitted static pose (every coordinate).
    pub q: Vec<f64>,
    /// Marker errors of the fit, before the markers moved.
    pub fit: FrameFit,
    /// Each moved marker and how far it moved (m).
    pub moved: Vec<(String, f64)>,
}

/// Places the markers of `model` on the standing trial over `range` (as
/// [`frame_range`]; markers of the trial that the model lacks are ignored).
pub fn place_markers(
    model: &Model,
    trial: &MarkerData,
    trial_name: &str,
    settings: &PlacementSettings,
    range: Option<[f64; 2]>,
) -> Result<Placement, ScaleError> {
    let frame = static_frame(model, trial, trial_name, range)?;
    let (q, fit) = fit_static_pose(model, &frame, settings)?;
    let (model, moved) = move_markers(model, &frame, &q)?;
    Ok(Placement {
        model,
        q,
        fit,
        moved,
    })
}
