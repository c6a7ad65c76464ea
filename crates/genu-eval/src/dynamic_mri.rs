//! The dynamic-MRI experiments of the Lenhart subject (docs/method.md section 9):
//! the measured knee poses per imaging frame, the prescribed motion and
//! tibial load of the matching simulation input (`kfec_*.mot`), and the
//! tables that compare simulated with measured clinical measures.
//!
//! Data side only: what a simulation of the experiment needs per frame
//! ([`MriFrame`], [`driven_coordinates`], [`external_load`]) and how its
//! result is scored ([`rms_table`], [`measures_csv`], [`rms_csv`]).
//!
//! Files per condition, in one folder: `<condition>_body_transformations.sto`
//! (first column the imaging frame number; then 16 columns `<body>_T11` ..
//! `<body>_T44` per body, the row-major 4x4 pose in metres) and the kfec file
//! (`kfec_halfhz.mot` for passive, `kfec_elastic.mot`, `kfec_inertia.mot`):
//! knee_flex_r and ankle_flex_r in degrees, and a force on tibia_r with its
//! point and a torque, all expressed in the tibia_r body frame.

use std::path::Path;

use genu_dynamics::ExternalLoad;
use genu_io::opensim::{read_sto, Table};
use genu_io::signal;
use genu_kinematics::{forward_kinematics, Poses};
use genu_model::{BodyId, Knee, Model};
use nalgebra::{Isometry3, Matrix3, Point3, Rotation3, Translation3, UnitQuaternion, Vector3};

use crate::evaluation::measure_value;
use crate::measures::{clinical_measures, ClinicalMeasures};

/// The three conditions, in the order of the report.
pub const CONDITIONS: [&str; 3] = ["passive", "elastic", "inertia"];

/// The body that carries the kfec load, and in whose frame it is expressed.
pub const LOADED_BODY: &str = "tibia_r";

/// The kfec file of a condition.
pub fn kfec_file(condition: &str) -> Option<&'static str> {
    match condition {
        "passive" => Some("kfec_halfhz.mot"),
        "elastic" => Some("kfec_elastic.mot"),
        "inertia" => Some("kfec_inertia.mot"),
        _ => None,
    }
}

/// The measured-pose file of a condition.
pub fn poses_file(condition: &str) -> String {
    format!("{condition}_body_transformations.sto")
}

/// Why the dynamic-MRI data cannot be read or simulated.
#[derive(Debug, thiserror::Error)]
pub enum MriError {
    /// A data file cannot be read.
    #[error(transparent)]
    Io(#[from] genu_io::IoError),
    /// A data file's content is wrong.
    #[error("{file}: {location}: {message}")]
    Format {
        /// The file.
        file: String,
        /// Where in it (a row, the column labels, a frame's matrix).
        location: String,
        /// What is wrong.
        message: String,
    },
    /// A condition other than passive, elastic or inertia.
    #[error("unknown dynamic-MRI condition '{0}' (expected passive, elastic or inertia)")]
    UnknownCondition(String),
    /// The model lacks the knee, a body or a coordinate the experiment needs.
    #[error("model '{model}': {message}")]
    Model {
        /// Name of the model.
        model: String,
        /// What it lacks.
        message: String,
    },
}

fn format_err(file: &Path, location: impl Into<String>, message: impl Into<String>) -> MriError {
    MriError::Format {
        file: file.display().to_string(),
        location: location.into(),
        message: message.into(),
    }
}

/// Measured poses of the knee's three bodies in the imaging frame, one
/// imaging frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MeasuredPoses {
    /// Pose of the femur in the imaging frame (translation in m).
    pub femur: Isometry3<f64>,
    /// Pose of the tibia in the imaging frame (translation in m).
    pub tibia: Isometry3<f64>,
    /// Pose of the patella in the imaging frame (translation in m).
    pub patella: Isometry3<f64>,
}

impl MeasuredPoses {
    /// The model's poses with these three bodies set (all other bodies at
    /// the identity: only the knee's relative poses are meaningful).
    pub fn to_poses(&self, model: &Model, knee: &Knee) -> Poses {
        let mut p = Poses::new(model);
        p.body[knee.femur.body_id] = self.femur;
        p.body[knee.tibia.body_id] = self.tibia;
        p.body[knee.patella.body_id] = self.patella;
        p
    }
}

/// Rotation matrices in the files are measured and rounded: accept them
/// when they are orthonormal to this tolerance (max |R^T R - I| entry; the
/// shipped files reach 3.7e-6), then use the nearest rotation. 1e-4 is a
/// rotation error below 0.01 deg, far under the imaging accuracy.
const ORTHONORMAL_TOLERANCE: f64 = 1e-4;

/// One pose from the 16 row-major entries of a homogeneous matrix.
fn pose_from_row(v: &[f64], file: &Path, location: &str) -> Result<Isometry3<f64>, MriError> {
    if v.iter().any(|x| !x.is_finite()) {
        return Err(format_err(file, location, "a matrix entry is not finite"));
    }
    let bottom = [v[12], v[13], v[14], v[15]];
    if (bottom[0].abs() + bottom[1].abs() + bottom[2].abs() + (bottom[3] - 1.0).abs()) > 1e-9 {
        return Err(format_err(
            file,
            location,
            format!("last matrix row is {bottom:?}, expected [0, 0, 0, 1]"),
        ));
    }
    let r = Matrix3::new(v[0], v[1], v[2], v[4], v[5], v[6], v[8], v[9], v[10]);
    let dev = (r.transpose() * r - Matrix3::identity()).abs().max();
    if dev > ORTHONORMAL_TOLERANCE || r.determinant() < 0.0 {
        return Err(format_err(
            file,
            location,
            format!(
                "not a rotation: |R^T R - I| = {dev:.2e}, det = {:.6}",
                r.determinant()
            ),
        ));
    }
    let rot = Rotation3::from_matrix_eps(&r, 1e-15, 100, Rotation3::identity());
    Ok(Isometry3::from_parts(
        Translation3::new(v[3], v[7], v[11]),
        UnitQuaternion::from_rotation_matrix(&rot),
    ))
}

fn body_columns(table: &Table, body: &str, file: &Path) -> Result<[usize; 16], MriError> {
    let mut idx = [0usize; 16];
    for (k, slot) in idx.iter_mut().enumerate() {
        let label = format!("{body}_T{}{}", k / 4 + 1, k % 4 + 1);
        *slot = table
            .index(&label)
            .ok_or_else(|| format_err(file, "column labels", format!("no column '{label}'")))?;
    }
    Ok(idx)
}

/// Reads a body-transformations file: per row, the imaging frame number and
/// the measured poses of the knee's femur, tibia and patella bodies.
pub fn read_measured_poses(
    path: &Path,
    knee: &Knee,
) -> Result<Vec<(usize, MeasuredPoses)>, MriError> {
    let table = read_sto(path)?;
    let cols = [
        body_columns(&table, &knee.femur.body, path)?,
        body_columns(&table, &knee.tibia.body, path)?,
        body_columns(&table, &knee.patella.body, path)?,
    ];
    let mut out = Vec::with_capacity(table.rows.len());
    for (r, row) in table.rows.iter().enumerate() {
        let f = table.time[r];
        if !(f >= 0.0 && f.fract() == 0.0) {
            return Err(format_err(
                path,
                format!("row {}", r + 1),
                format!("frame number {f} is not a non-negative integer"),
            ));
        }
        let frame = f as usize;
        let pose = |c: &[usize; 16], body: &str| {
            let v: Vec<f64> = c.iter().map(|&i| row[i]).collect();
            pose_from_row(&v, path, &format!("frame {frame}, body {body}"))
        };
        out.push((
            frame,
            MeasuredPoses {
                femur: pose(&cols[0], &knee.femur.body)?,
                tibia: pose(&cols[1], &knee.tibia.body)?,
                patella: pose(&cols[2], &knee.patella.body)?,
            },
        ));
    }
    Ok(out)
}

/// The measured clinical measures of every imaging frame.
pub fn measured_measures(
    model: &Model,
    knee: &Knee,
    poses: &[(usize, MeasuredPoses)],
) -> Vec<ClinicalMeasures> {
    poses
        .iter()
        .map(|(_, p)| clinical_measures(knee, &p.to_poses(model, knee)))
        .collect()
}

/// How imaging frames are placed in time on the kfec curve.
///
/// The imaging frames of a condition cover one flexion cycle at a constant
/// rate (checked on the shipped files: 60 frames, starting near 26 deg on
/// the way up, over the peak near 46-52 deg, down to 3-10 deg and back to
/// 21-27 deg, so the last frame joins the first; a fit with a free frame
/// interval gives 0.032-0.034 s against 2 s / 60 = 0.0333 s). Frame k
/// (0-based row) is therefore at `phase + k * period / n_frames`, and the one
/// unknown, the phase, is fitted to minimise the RMS difference between the
/// measured Grood-Suntay flexion and the model's Grood-Suntay flexion for
/// the kfec knee_flex_r at that time. Matching each frame on its own by
/// value (same flexion on the same phase) fails where the subject flexed
/// beyond the prescribed 5-45 deg (elastic to 52 deg, inertia down to
/// 2.5 deg) and lets noise in the measured flexion scramble the time order;
/// the single phase uses all 60 frames at once.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MatchSettings {
    /// Period of the cyclic flexion (s): 0.5 Hz.
    pub period: f64,
    /// Start of the cycle of the kfec file the frames are placed on (s).
    /// The default, 2 s, is the middle of the file's two steady cycles
    /// (1-5 s after a 1 s hold): away from the start of motion, where the
    /// prescribed acceleration jumps, and from the end of the record, where
    /// the smoothing filter has edge effects.
    pub window_start: f64,
    /// Low-pass cut-off (Hz) before differentiating the kfec knee flexion;
    /// the project's default for coordinates.
    pub cutoff_hz: f64,
}

impl Default for MatchSettings {
    fn default() -> Self {
        MatchSettings {
            period: 2.0,
            window_start: 2.0,
            cutoff_hz: signal::CutOffs::default().coordinates_hz,
        }
    }
}

/// The result of placing the imaging frames on the kfec curve.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PhaseMatch {
    /// Time of the first imaging frame on the kfec curve (s), in the window.
    pub phase: f64,
    /// Time between imaging frames (s): period / number of frames.
    pub frame_interval: f64,
    /// RMS and largest difference (rad) between the measured flexion and
    /// the model's Grood-Suntay flexion at the kfec knee_flex_r at the
    /// matched times.
    pub rms_error: f64,
    /// See `rms_error`.
    pub max_error: f64,
    /// Mean difference measured - kfec (rad): the subject's flexion offset
    /// against the prescribed curve.
    pub mean_error: f64,
    /// Frames whose measured flexion change (central difference over the
    /// neighbouring frames, cyclic) has the sign of the kfec flexion speed
    /// at the matched time, out of the frames where the kfec speed is above
    /// 10 % of its peak (near the turning points the sign means nothing).
    pub same_phase: usize,
    /// Frames whose sign was checked (kfec speed above 10 % of its peak).
    pub phase_checked: usize,
}

/// One imaging frame with everything a simulation of it needs (SI; forces,
/// points and torques in the tibia_r body frame).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MriFrame {
    /// Frame number in the imaging file.
    pub frame: usize,
    /// The clinical measures of the measured poses (m, rad).
    pub measured: ClinicalMeasures,
    /// Measured poses in the imaging frame (for registering the model's
    /// femur to the measured femur).
    pub poses: MeasuredPoses,
    /// Matched time in the kfec file (s).
    pub time: f64,
    /// The knee_flex_r that gives the measured Grood-Suntay flexion with
    /// the other knee coordinates at their defaults (rad): the simulation
    /// is driven by the flexion measured in each frame.
    pub knee_flexion_coordinate: f64,
    /// The prescribed knee_flex_r of the kfec file at `time` (rad).
    pub kfec_knee_flexion: f64,
    /// Speed and acceleration of the kfec knee_flex_r at `time` (rad/s,
    /// rad/s^2), from the low-passed curve: the measured flexion is too
    /// noisy (1-3 deg between neighbouring frames) to differentiate.
    pub knee_flexion_speed: f64,
    /// See `knee_flexion_speed`.
    pub knee_flexion_acceleration: f64,
    /// ankle_flex_r at `time` (rad).
    pub ankle_flexion: f64,
    /// The kfec load on tibia_r at `time`: force (N) through `tibia_point`
    /// (m) and free torque (N m), in the tibia_r body frame.
    pub tibia_force: Vector3<f64>,
    /// See `tibia_force`.
    pub tibia_point: Point3<f64>,
    /// See `tibia_force`.
    pub tibia_torque: Vector3<f64>,
    /// Distance between the model's patellar-tendon attachments (its
    /// [`genu_model::PatellarTendon`] points) at the measured poses (m). The
    /// model's rigid tendon is its default-pose length (47.3 mm in the
    /// Lenhart model); the passive and inertia frames measure 57-62 mm.
    pub patellar_tendon_length: f64,
    /// The check of the measured patella against the cartilage meshes, once
    /// [`check_patella`] has run (None before).
    pub patella: Option<PatellaCheck>,
}

/// One condition of the experiment.
#[derive(Debug, Clone, PartialEq)]
pub struct MriCondition {
    /// passive, elastic or inertia.
    pub name: String,
    /// The condition's imaging frames, in file order.
    pub frames: Vec<MriFrame>,
    /// How the imaging frames were matched to the kfec cycle.
    pub matching: PhaseMatch,
    /// Model Grood-Suntay flexion minus knee_flex_r at the default pose,
    /// mean over the frames (rad); it varies by less than 0.01 deg over
    /// 0-60 deg.
    pub flexion_offset: f64,
}

fn model_err(model: &Model, message: impl Into<String>) -> MriError {
    MriError::Model {
        model: model.name.clone(),
        message: message.into(),
    }
}

fn knee_of(model: &Model) -> Result<&Knee, MriError> {
    model
        .knee
        .as_ref()
        .ok_or_else(|| model_err(model, "no knee (anatomical frames) defined"))
}

fn body_id(model: &Model, name: &str) -> Result<BodyId, MriError> {
    model
        .body(name)
        .ok_or_else(|| model_err(model, format!("no body '{name}'")))
}

fn coordinate_id(model: &Model, name: &str) -> Result<usize, MriError> {
    model
        .coordinate(name)
        .ok_or_else(|| model_err(model, format!("no coordinate '{name}'")))
}

/// Coordinates of the supine posture (docs/method.md section 9).
pub const PELVIS_TILT: &str = "pelvis_tilt";
/// Hip flexion coordinate of the supine posture.
pub const HIP_FLEXION: &str = "hip_flex_r";
/// Knee flexion coordinate (the kfec files' driven coordinate).
pub const KNEE_FLEXION: &str = "knee_flex_r";
/// Ankle flexion coordinate.
pub const ANKLE_FLEXION: &str = "ankle_flex_r";
/// Supine: pelvis tilted 90 deg about ground z (its anterior axis points
/// up), hip flexed 20 deg.
pub const SUPINE_PELVIS_TILT: f64 = std::f64::consts::FRAC_PI_2;
/// Supine hip flexion: 20 deg (rad).
pub const SUPINE_HIP_FLEXION: f64 = 20.0 * std::f64::consts::PI / 180.0;

/// The driven coordinates whose equations the subject's muscles satisfy in
/// a condition; the others are held by the scanner's device and table (the
/// supine pelvis and the supported thigh, and in the passive condition the
/// knee, which the device moves while the subject relaxes). As in the
/// experiment's simulation with COMAK (opensim-jam's dynamic-MRI
/// validation): pelvis and hip prescribed; knee and ankle flexion
/// muscle-driven against the elastic and inertial loads; no muscle
/// recruited in the passive one.
pub fn recruited_coordinates(condition: &str) -> &'static [&'static str] {
    match condition {
        "elastic" | "inertia" => &[KNEE_FLEXION, ANKLE_FLEXION],
        _ => &[],
    }
}

/// The activation of every muscle besides the recruited one: the relaxed
/// subject's tone in the passive condition (2 %, as in that simulation),
/// none in the loaded ones.
pub fn muscle_tone(condition: &str) -> f64 {
    if condition == "passive" {
        0.02
    } else {
        0.0
    }
}

/// The model's Grood-Suntay measures at the default pose with knee_flex_r =
/// `knee_flexion` (rad), every other coordinate at its default.
pub fn default_pose_measures(
    model: &Model,
    knee_flexion: f64,
) -> Result<ClinicalMeasures, MriError> {
    let knee = knee_of(model)?;
    let mut q = model.default_coordinates();
    q[coordinate_id(model, KNEE_FLEXION)?] = knee_flexion;
    let mut poses = Poses::new(model);
    forward_kinematics(model, &q, &mut poses);
    Ok(clinical_measures(knee, &poses))
}

/// knee_flex_r (rad) whose default pose has Grood-Suntay flexion `target`
/// (rad). GS flexion differs from the coordinate only through the small
/// rotation of the anatomical frames against the body frames, so a fixed
/// point iteration converges in a few steps.
pub fn knee_coordinate_for_flexion(model: &Model, target: f64) -> Result<f64, MriError> {
    let mut q = target;
    for _ in 0..20 {
        let e = target - default_pose_measures(model, q)?.tf.flexion;
        q += e;
        if e.abs() < 1e-12 {
            return Ok(q);
        }
    }
    Err(model_err(
        model,
        format!(
            "knee_flex_r for Grood-Suntay flexion {:.3} deg did not converge",
            target.to_degrees()
        ),
    ))
}

/// The kfec columns used, in degrees where the file is.
struct Kfec {
    time: Vec<f64>,
    /// knee_flex_r as given, and low-passed with its derivatives.
    knee_raw: Vec<f64>,
    knee: signal::Derivatives,
    ankle: Vec<f64>,
    force: [Vec<f64>; 3],
    point: [Vec<f64>; 3],
    torque: [Vec<f64>; 3],
}

fn read_kfec(path: &Path, settings: &MatchSettings) -> Result<Kfec, MriError> {
    let t = read_sto(path)?;
    let col = |label: &str| {
        t.column(label)
            .ok_or_else(|| format_err(path, "column labels", format!("no column '{label}'")))
    };
    let n = t.time.len();
    if n < 3 {
        return Err(format_err(
            path,
            "data",
            format!("{n} rows, at least 3 needed"),
        ));
    }
    let dt = (t.time[n - 1] - t.time[0]) / (n - 1) as f64;
    if let Some(i) =
        (1..n).find(|&i| ((t.time[i] - t.time[i - 1]) - dt).abs() > 1e-6 * dt.max(1e-12) + 1e-9)
    {
        return Err(format_err(path, format!("row {}", i + 1), format!("time step {} s differs from the mean step {dt} s: the kfec curve must be sampled uniformly", t.time[i] - t.time[i - 1])));
    }
    // Angles: degrees unless the header says otherwise (the kfec files carry
    // no inDegrees; OpenSim motion files of coordinates are in degrees).
    let deg = if t.in_degrees == Some(false) {
        1.0
    } else {
        std::f64::consts::PI / 180.0
    };
    let knee: Vec<f64> = col(KNEE_FLEXION)?.iter().map(|v| v * deg).collect();
    let ankle: Vec<f64> = col(ANKLE_FLEXION)?.iter().map(|v| v * deg).collect();
    let three = |prefix: &str| -> Result<[Vec<f64>; 3], MriError> {
        Ok([
            col(&format!("{prefix}x"))?,
            col(&format!("{prefix}y"))?,
            col(&format!("{prefix}z"))?,
        ])
    };
    let b = LOADED_BODY;
    let force = three(&format!("{b}_force_v"))?;
    let point = three(&format!("{b}_force_p"))?;
    let torque = three(&format!("{b}_torque_"))?;
    let (t0, t1) = (
        settings.window_start,
        settings.window_start + settings.period,
    );
    if t0 < t.time[0] || t1 > t.time[n - 1] {
        return Err(format_err(
            path,
            "time",
            format!(
                "the matching cycle {t0}-{t1} s is not inside the record {}-{} s",
                t.time[0],
                t.time[n - 1]
            ),
        ));
    }
    let knee_raw = knee;
    let knee = signal::smoothed_derivatives(&knee_raw, 1.0 / dt, settings.cutoff_hz)
        .map_err(|e| format_err(path, KNEE_FLEXION, e.to_string()))?;
    let kfec = Kfec {
        time: t.time,
        knee_raw,
        knee,
        ankle,
        force,
        point,
        torque,
    };
    // The curve must repeat with the period where the record allows checking.
    let mut worst = (0.0, 0.0);
    let mut s = t0;
    while s + settings.period <= kfec.time[n - 1] + 1e-9 && s <= t1 {
        let d = (kfec.at(&kfec.knee_raw, s) - kfec.at(&kfec.knee_raw, s + settings.period)).abs();
        if d > worst.0 {
            worst = (d, s);
        }
        s += dt;
    }
    if worst.0 > 0.01f64.to_radians() {
        return Err(format_err(path, format!("time {:.3} s", worst.1), format!("{KNEE_FLEXION} is not periodic with {} s: it differs by {:.3} deg one period later", settings.period, worst.0.to_degrees())));
    }
    Ok(kfec)
}

impl Kfec {
    /// Linear interpolation of a column at time `t` (inside the record).
    fn at(&self, x: &[f64], t: f64) -> f64 {
        let n = self.time.len();
        let dt = (self.time[n - 1] - self.time[0]) / (n - 1) as f64;
        let u = ((t - self.time[0]) / dt).clamp(0.0, (n - 1) as f64);
        let i = (u.floor() as usize).min(n - 2);
        let s = u - i as f64;
        x[i] + s * (x[i + 1] - x[i])
    }
    fn vec_at(&self, x: &[Vec<f64>; 3], t: f64) -> Vector3<f64> {
        Vector3::new(self.at(&x[0], t), self.at(&x[1], t), self.at(&x[2], t))
    }
}

/// A time wrapped into the matching window [start, start + period).
fn wrap(t: f64, s: &MatchSettings) -> f64 {
    s.window_start + (t - s.window_start).rem_euclid(s.period)
}

/// Fits the phase of uniformly spaced frames with measured flexion
/// `measured` (rad) to the curve `model_flexion(t)` (rad) over one period:
/// a grid over the period at 1/2000 of it, then golden-section refinement
/// in the best grid cell.
fn fit_phase(
    measured: &[f64],
    settings: &MatchSettings,
    model_flexion: &dyn Fn(f64) -> f64,
) -> (f64, f64) {
    let n = measured.len();
    let step = settings.period / n as f64;
    let cost = |phase: f64| {
        measured
            .iter()
            .enumerate()
            .map(|(k, m)| (m - model_flexion(wrap(phase + k as f64 * step, settings))).powi(2))
            .sum::<f64>()
    };
    let grid = 2000;
    let h = settings.period / grid as f64;
    let best = (0..grid)
        .map(|i| settings.window_start + i as f64 * h)
        .map(|p| (cost(p), p))
        .fold((f64::INFINITY, settings.window_start), |a, b| {
            if b.0 < a.0 {
                b
            } else {
                a
            }
        });
    let (mut a, mut b) = (best.1 - h, best.1 + h);
    let g = (5f64.sqrt() - 1.0) / 2.0;
    for _ in 0..40 {
        let (c, d) = (b - g * (b - a), a + g * (b - a));
        if cost(c) < cost(d) {
            b = d;
        } else {
            a = c;
        }
    }
    let phase = wrap(0.5 * (a + b), settings);
    (phase, step)
}

/// Loads one condition from `dir` with the default [`MatchSettings`].
pub fn load_condition(model: &Model, dir: &Path, name: &str) -> Result<MriCondition, MriError> {
    load_condition_with(model, dir, name, &MatchSettings::default())
}

/// Loads one condition: the measured poses and their clinical measures
/// (with the model's anatomical frames), each frame placed on the kfec
/// curve (see [`MatchSettings`]), with the kfec inputs at that time.
pub fn load_condition_with(
    model: &Model,
    dir: &Path,
    name: &str,
    settings: &MatchSettings,
) -> Result<MriCondition, MriError> {
    let kfec_name = kfec_file(name).ok_or_else(|| MriError::UnknownCondition(name.to_string()))?;
    let knee = knee_of(model)?;
    let poses_path = dir.join(poses_file(name));
    let poses = read_measured_poses(&poses_path, knee)?;
    if poses.len() < 3 {
        return Err(format_err(
            &poses_path,
            "data",
            format!("{} imaging frames, at least 3 needed", poses.len()),
        ));
    }
    let kfec_path = dir.join(kfec_name);
    let kfec = read_kfec(&kfec_path, settings)?;
    let measured = measured_measures(model, knee, &poses);
    let flex: Vec<f64> = measured.iter().map(|m| m.tf.flexion).collect();

    // Model GS flexion for a kfec coordinate: the coordinate plus the
    // anatomical-frame offset, tabulated over the kfec range.
    let (lo, hi) = kfec
        .knee_raw
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), &v| {
            (l.min(v), h.max(v))
        });
    let nt = 41;
    let table: Vec<(f64, f64)> = (0..nt)
        .map(|i| {
            let q = lo - 0.1 + (hi - lo + 0.2) * i as f64 / (nt - 1) as f64;
            default_pose_measures(model, q).map(|m| (q, m.tf.flexion - q))
        })
        .collect::<Result<_, _>>()?;
    let offset_at = |q: f64| {
        let u = ((q - table[0].0) / (table[nt - 1].0 - table[0].0) * (nt - 1) as f64)
            .clamp(0.0, (nt - 1) as f64);
        let i = (u.floor() as usize).min(nt - 2);
        let s = u - i as f64;
        table[i].1 + s * (table[i + 1].1 - table[i].1)
    };
    let model_flexion = |t: f64| {
        let q = kfec.at(&kfec.knee_raw, t);
        q + offset_at(q)
    };
    let (phase, step) = fit_phase(&flex, settings, &model_flexion);

    let n = poses.len();
    let peak_speed = kfec
        .knee
        .velocity
        .iter()
        .fold(0.0f64, |a, v| a.max(v.abs()));
    let (mut se, mut max_e, mut sum_e, mut same, mut checked) = (0.0, 0.0f64, 0.0, 0, 0);
    let mut frames = Vec::with_capacity(n);
    let mut offsets = 0.0;
    for (k, ((frame, p), m)) in poses.iter().zip(&measured).enumerate() {
        let t = wrap(phase + k as f64 * step, settings);
        let e = m.tf.flexion - model_flexion(t);
        se += e * e;
        max_e = max_e.max(e.abs());
        sum_e += e;
        let speed = kfec.at(&kfec.knee.velocity, t);
        if speed.abs() > 0.1 * peak_speed {
            checked += 1;
            let change = flex[(k + 1) % n] - flex[(k + n - 1) % n];
            if change * speed > 0.0 {
                same += 1;
            }
        }
        let q = knee_coordinate_for_flexion(model, m.tf.flexion)?;
        offsets += m.tf.flexion - q;
        frames.push(MriFrame {
            frame: *frame,
            measured: *m,
            poses: *p,
            time: t,
            knee_flexion_coordinate: q,
            kfec_knee_flexion: kfec.at(&kfec.knee_raw, t),
            knee_flexion_speed: speed,
            knee_flexion_acceleration: kfec.at(&kfec.knee.acceleration, t),
            ankle_flexion: kfec.at(&kfec.ankle, t),
            tibia_force: kfec.vec_at(&kfec.force, t),
            tibia_point: Point3::from(kfec.vec_at(&kfec.point, t)),
            tibia_torque: kfec.vec_at(&kfec.torque, t),
            patellar_tendon_length: tendon_length(knee, p),
            patella: None,
        });
    }
    let nf = n as f64;
    let matching = PhaseMatch {
        phase,
        frame_interval: step,
        rms_error: (se / nf).sqrt(),
        max_error: max_e,
        mean_error: sum_e / nf,
        same_phase: same,
        phase_checked: checked,
    };
    Ok(MriCondition {
        name: name.to_string(),
        frames,
        matching,
        flexion_offset: offsets / nf,
    })
}

fn tendon_length(knee: &Knee, p: &MeasuredPoses) -> f64 {
    let pt = &knee.patellar_tendon;
    (p.tibia * Point3::from(pt.tibia_point) - p.patella * Point3::from(pt.patella_point)).norm()
}

impl MriCondition {
    /// The measured measures frame by frame, with the patellar ones NaN in
    /// frames whose patella failed [`check_patella`].
    pub fn measured(&self) -> Vec<ClinicalMeasures> {
        self.frames
            .iter()
            .map(|f| {
                if f.patella.is_some_and(|c| !c.tracked) {
                    mask_patella(&f.measured)
                } else {
                    f.measured
                }
            })
            .collect()
    }
}

/// All three conditions from `dir`.
pub fn load_all(model: &Model, dir: &Path) -> Result<Vec<MriCondition>, MriError> {
    CONDITIONS
        .iter()
        .map(|c| load_condition(model, dir, c))
        .collect()
}

/// The full coordinate vector (model order, SI) of the supine posture at
/// `frame`: pelvis tilt 90 deg, hip flexion 20 deg, ankle from the kfec
/// file, knee flexion from the frame's measured flexion, every other
/// coordinate (the knee's secondary and patellar ones included) at its
/// default, as the starting point of a solver.
pub fn driven_coordinates(model: &Model, frame: &MriFrame) -> Result<Vec<f64>, MriError> {
    let mut q = model.default_coordinates();
    q[coordinate_id(model, PELVIS_TILT)?] = SUPINE_PELVIS_TILT;
    q[coordinate_id(model, HIP_FLEXION)?] = SUPINE_HIP_FLEXION;
    q[coordinate_id(model, KNEE_FLEXION)?] = frame.knee_flexion_coordinate;
    q[coordinate_id(model, ANKLE_FLEXION)?] = frame.ankle_flexion;
    Ok(q)
}

/// The frame's kfec load as inverse dynamics takes it: genu-dynamics'
/// [`ExternalLoad`] has force, point and free torque all in ground, so the
/// tibia_r-frame values are mapped with the pose of tibia_r in `poses`
/// (force and torque rotated, point transformed).
pub fn external_load(
    model: &Model,
    poses: &Poses,
    frame: &MriFrame,
) -> Result<ExternalLoad, MriError> {
    let body = body_id(model, LOADED_BODY)?;
    let x = poses.body[body];
    Ok(ExternalLoad {
        body,
        force: x.rotation * frame.tibia_force,
        point: x * frame.tibia_point,
        torque: x.rotation * frame.tibia_torque,
        frame: genu_dynamics::LoadFrame::Ground,
    })
}

/// The rigid transform that takes the model's ground to the imaging frame
/// so that the model's femur (at `poses`) lies on the measured femur of
/// `frame`: imaging = X * ground. Only relative poses enter the measures;
/// this places a simulated knee in the images, or the images in the model.
pub fn femur_registration(
    model: &Model,
    poses: &Poses,
    frame: &MriFrame,
) -> Result<Isometry3<f64>, MriError> {
    let knee = knee_of(model)?;
    Ok(frame.poses.femur * poses.body[knee.femur.body_id].inverse())
}

/// The compared measures: (joint, measure, unit) as in the output tables.
pub const COMPARED: [(&str, &str, &str); 11] = [
    ("TF", "ML", "mm"),
    ("TF", "AP", "mm"),
    ("TF", "SI", "mm"),
    ("TF", "AA", "deg"),
    ("TF", "IE", "deg"),
    ("PF", "ML", "mm"),
    ("PF", "AP", "mm"),
    ("PF", "SI", "mm"),
    ("PF", "FE", "deg"),
    ("PF", "AA", "deg"),
    ("PF", "IE", "deg"),
];

fn value(joint: &str, measure: &str, unit: &str, m: &ClinicalMeasures) -> f64 {
    measure_value(joint, &format!("{measure}_{unit}"), m).unwrap_or(f64::NAN)
}

/// One row of `rms.csv`: predicted against measured over a condition's
/// frames, in the measure's unit (mm, deg).
#[derive(Debug, Clone, PartialEq)]
pub struct RmsRow {
    /// passive, elastic or inertia.
    pub condition: String,
    /// TF, PF or PT.
    pub joint: String,
    /// The measure (ML, AP, SI, FE, AA or IE).
    pub measure: String,
    /// Its unit: mm or deg.
    pub unit: String,
    /// RMS of predicted - measured over the frames, in `unit`.
    pub rms: f64,
    /// Mean of predicted - measured.
    pub mean_difference: f64,
    /// Frames with both values finite (a frame the simulation did not
    /// solve may carry NaN and is left out).
    pub frames: usize,
}

/// RMS and mean difference per condition and compared measure; the
/// predicted and measured series pair up frame by frame.
pub fn rms_table(
    conditions: &[(String, Vec<ClinicalMeasures>, Vec<ClinicalMeasures>)],
) -> Vec<RmsRow> {
    let mut rows = Vec::new();
    for (name, predicted, measured) in conditions {
        for (joint, measure, unit) in COMPARED {
            let d: Vec<f64> = predicted
                .iter()
                .zip(measured)
                .map(|(p, m)| value(joint, measure, unit, p) - value(joint, measure, unit, m))
                .filter(|d| d.is_finite())
                .collect();
            let nf = d.len() as f64;
            let (rms, mean) = if d.is_empty() {
                (f64::NAN, f64::NAN)
            } else {
                (
                    (d.iter().map(|x| x * x).sum::<f64>() / nf).sqrt(),
                    d.iter().sum::<f64>() / nf,
                )
            };
            rows.push(RmsRow {
                condition: name.clone(),
                joint: joint.into(),
                measure: measure.into(),
                unit: unit.into(),
                rms,
                mean_difference: mean,
                frames: d.len(),
            });
        }
    }
    rows
}

fn num(v: f64) -> String {
    if v.is_finite() {
        format!("{v:.4}")
    } else {
        "NaN".into()
    }
}

/// `rms.csv`: condition, joint, measure, unit, rms, mean_difference, frames.
pub fn rms_csv(rows: &[RmsRow]) -> String {
    let mut s = String::from("condition,joint,measure,unit,rms,mean_difference,frames\n");
    for r in rows {
        s.push_str(&format!(
            "{},{},{},{},{},{},{}\n",
            r.condition,
            r.joint,
            r.measure,
            r.unit,
            num(r.rms),
            num(r.mean_difference),
            r.frames
        ));
    }
    s
}

/// `<condition>_measures.csv`: frame, TF_flexion_deg (the measured flexion,
/// which drives the simulation), then `<measure>_predicted` and
/// `<measure>_measured` for each compared measure (mm, deg).
pub fn measures_csv(
    frames: &[usize],
    predicted: &[ClinicalMeasures],
    measured: &[ClinicalMeasures],
) -> String {
    let mut s = String::from("frame,TF_flexion_deg");
    for (joint, measure, unit) in COMPARED {
        s.push_str(&format!(
            ",{joint}_{measure}_{unit}_predicted,{joint}_{measure}_{unit}_measured"
        ));
    }
    s.push('\n');
    for ((f, p), m) in frames.iter().zip(predicted).zip(measured) {
        s.push_str(&format!("{f},{}", num(m.tf.flexion.to_degrees())));
        for (joint, measure, unit) in COMPARED {
            s.push_str(&format!(
                ",{},{}",
                num(value(joint, measure, unit, p)),
                num(value(joint, measure, unit, m))
            ));
        }
        s.push('\n');
    }
    s
}

/// Writes `<condition>_measures.csv` per condition and `rms.csv` into
/// `dir` (created if missing). Each entry: a condition (its frames and
/// measured measures, see [`MriCondition::measured`]: frames whose patella
/// failed [`check_patella`] carry NaN measured PF values and drop out of
/// the PF rows), and the predicted measures frame by frame.
pub fn write_tables(
    dir: &Path,
    results: &[(&MriCondition, Vec<ClinicalMeasures>)],
) -> Result<Vec<RmsRow>, MriError> {
    let werr = |p: &Path, e: std::io::Error| format_err(p, "write", e.to_string());
    std::fs::create_dir_all(dir).map_err(|e| werr(dir, e))?;
    let mut series = Vec::new();
    for (c, predicted) in results {
        if predicted.len() != c.frames.len() {
            return Err(format_err(
                dir,
                format!("condition {}", c.name),
                format!(
                    "{} predicted frames for {} imaging frames",
                    predicted.len(),
                    c.frames.len()
                ),
            ));
        }
        let frames: Vec<usize> = c.frames.iter().map(|f| f.frame).collect();
        let measured = c.measured();
        let path = dir.join(format!("{}_measures.csv", c.name));
        std::fs::write(&path, measures_csv(&frames, predicted, &measured))
            .map_err(|e| werr(&path, e))?;
        series.push((c.name.clone(), predicted.clone(), measured));
    }
    let rows = rms_table(&series);
    let path = dir.join("rms.csv");
    std::fs::write(&path, rms_csv(&rows)).map_err(|e| werr(&path, e))?;
    Ok(rows)
}

/// A measured patella further than this from the femoral cartilage (closest
/// vertices of the two cartilage meshes) is not on the femur: the passive
/// and inertia frames stay within 2.1 mm, vertex spacing included.
pub const PATELLA_GAP_LIMIT: f64 = 3e-3;
/// Patellar tilt and spin (PF AA, IE) beyond this are not a tracked
/// patella: healthy knees stay within about 10 deg, the passive and inertia
/// frames within 10 deg too.
pub const PATELLA_ANGLE_LIMIT: f64 = 15.0 * std::f64::consts::PI / 180.0;

/// Whether the measured patella of a frame is plausible.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PatellaCheck {
    /// Smallest distance between the patellar and the femoral cartilage
    /// mesh vertices at the measured poses (m).
    pub gap: f64,
    /// Gap within [`PATELLA_GAP_LIMIT`] and |PF AA|, |PF IE| within
    /// [`PATELLA_ANGLE_LIMIT`].
    pub tracked: bool,
}

/// Vertices of points in a uniform grid, for nearest-vertex queries.
struct Grid {
    cell: f64,
    cells: std::collections::HashMap<[i64; 3], Vec<Point3<f64>>>,
}

impl Grid {
    fn new(points: &[Point3<f64>], cell: f64) -> Grid {
        let mut cells: std::collections::HashMap<[i64; 3], Vec<Point3<f64>>> =
            std::collections::HashMap::new();
        for p in points {
            cells.entry(Self::key(p, cell)).or_default().push(*p);
        }
        Grid { cell, cells }
    }
    fn key(p: &Point3<f64>, cell: f64) -> [i64; 3] {
        [
            (p.x / cell).floor() as i64,
            (p.y / cell).floor() as i64,
            (p.z / cell).floor() as i64,
        ]
    }
    /// Distance from `p` to the nearest vertex, if one lies within `limit`.
    fn nearest_within(&self, p: &Point3<f64>, limit: f64) -> Option<f64> {
        let k = Self::key(p, self.cell);
        let r = (limit / self.cell).ceil() as i64;
        let mut best = f64::INFINITY;
        for i in -r..=r {
            for j in -r..=r {
                for l in -r..=r {
                    if let Some(v) = self.cells.get(&[k[0] + i, k[1] + j, k[2] + l]) {
                        for q in v {
                            best = best.min((q - p).norm());
                        }
                    }
                }
            }
        }
        (best <= limit).then_some(best)
    }
}

fn mesh_vertices_in_body(
    model: &Model,
    model_dir: &Path,
    body: &str,
) -> Result<Vec<Point3<f64>>, MriError> {
    let meshes: Vec<_> = model
        .contact_meshes
        .iter()
        .filter(|m| m.frame.body == body)
        .collect();
    if meshes.is_empty() {
        return Err(model_err(
            model,
            format!("no contact mesh on body '{body}'"),
        ));
    }
    let mut out = Vec::new();
    for m in meshes {
        let mesh = genu_model::format::load_mesh(model_dir, &m.mesh_file)
            .map_err(|e| model_err(model, e.to_string()))?;
        let x = m.frame.offset.isometry();
        out.extend(mesh.vertices.iter().map(|v| x * v));
    }
    Ok(out)
}

/// Checks the measured patella of every frame of `condition` against the
/// model's cartilage meshes (read from `model_dir`, the model's folder).
/// In the shipped elastic condition the patella leaves the femur from
/// frame 6 on (tilt 44 deg at frame 7, 13-47 mm off the cartilage from
/// frame 14); its PF measures there are not a measurement of the knee.
pub fn patella_tracking(
    model: &Model,
    model_dir: &Path,
    condition: &MriCondition,
) -> Result<Vec<PatellaCheck>, MriError> {
    let knee = knee_of(model)?;
    let femur = mesh_vertices_in_body(model, model_dir, &knee.femur.body)?;
    let patella = mesh_vertices_in_body(model, model_dir, &knee.patella.body)?;
    // Gaps up to the grid cell (5 mm) exactly; larger ones from every 20th
    // patellar vertex against all femoral ones (over-estimated by at most
    // the vertex spacing, about 1 mm).
    let cell = 0.005;
    let grid = Grid::new(&femur, cell);
    Ok(condition
        .frames
        .iter()
        .map(|f| {
            let x = f.poses.femur.inverse() * f.poses.patella;
            let mut gap = f64::INFINITY;
            for v in &patella {
                if let Some(d) = grid.nearest_within(&(x * v), gap.min(cell)) {
                    gap = gap.min(d);
                }
            }
            if !gap.is_finite() {
                for v in patella.iter().step_by(20) {
                    let p = x * v;
                    for q in &femur {
                        gap = gap.min((q - p).norm());
                    }
                }
            }
            let pf = f.measured.pf;
            let tracked = gap <= PATELLA_GAP_LIMIT
                && pf.aa.abs() <= PATELLA_ANGLE_LIMIT
                && pf.ie.abs() <= PATELLA_ANGLE_LIMIT;
            PatellaCheck { gap, tracked }
        })
        .collect())
}

/// Runs [`patella_tracking`] and keeps the result in each frame, so that
/// [`MriCondition::measured`] and [`write_tables`] leave the untracked
/// patellar frames out.
pub fn check_patella(
    model: &Model,
    model_dir: &Path,
    condition: &mut MriCondition,
) -> Result<(), MriError> {
    let checks = patella_tracking(model, model_dir, condition)?;
    for (f, c) in condition.frames.iter_mut().zip(checks) {
        f.patella = Some(c);
    }
    Ok(())
}

fn mask_patella(m: &ClinicalMeasures) -> ClinicalMeasures {
    let nan = crate::measures::Patellar {
        ml: f64::NAN,
        ap: f64::NAN,
        si: f64::NAN,
        fe: f64::NAN,
        aa: f64::NAN,
        ie: f64::NAN,
    };
    ClinicalMeasures {
        pf: nan,
        pt: nan,
        ..*m
    }
}

/// The measures with the patellofemoral and patellotibial values of the
/// frames whose patella is not tracked set to NaN, so that [`rms_table`]
/// leaves them out (and its `frames` column says how many remain).
pub fn without_untracked_patella(
    measured: &[ClinicalMeasures],
    checks: &[PatellaCheck],
) -> Vec<ClinicalMeasures> {
    measured
        .iter()
        .zip(checks)
        .map(|(m, c)| if c.tracked { *m } else { mask_patella(m) })
        .collect()
}
