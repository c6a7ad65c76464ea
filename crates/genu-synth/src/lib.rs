//! The virtual lab: synthetic trials of the lunge study made from a model and
//! a seed, with known true coordinates, so that the MKO (and later stages) can
//! be checked against the truth.
//!
//! # What is made
//! * A standing trial (2 s) and single-leg (right) lunges to about 20, 45, 60
//!   and 90 degrees of knee flexion and back: 0.5 s still, a descent of
//!   1.5 s + 1 s x peak/90 deg (a minimum-jerk profile, so that velocity and
//!   acceleration are continuous), 0.5 s hold, the same ascent, 0.5 s still.
//! * The right foot stays planted: leg angles are prescribed (knee flexion
//!   theta, hip flexion 0.75 theta, ankle dorsiflexion 0.4 theta, hip adduction
//!   0.04 theta, hip rotation 0.05 theta, subtalar 0.03 theta, plus slow sway of
//!   a few tenths of a degree) and the pelvis pose is whatever keeps `calcn_r`
//!   at its place on the plate. The left leg, trunk and arms stay at the
//!   model's defaults (no marker sees them). The knee's secondary and patellar
//!   coordinates stay at their defaults (the ideal knee of the MKO).
//! * The lunge-study marker set ([`lunge_marker_set`], 15 markers, plus the
//!   two femoral epicondyles in the standing trial only), defined here as
//!   positions on the segments, independent of the model's own markers.
//!   Anatomical markers (ASIS, PSIS, epicondyles, malleoli, heel, metatarsal
//!   heads) are `fixed`; the thigh and shank clusters are technical. The marker
//!   set file shipped with the trials gives the clusters with a placement error
//!   (uniform, up to `placement_error_m` per axis), as a lab would know them
//!   before calibration.
//! * Soft-tissue artefact: each marker moves in its segment frame by
//!   `A_seg * (theta / 90 deg) * u_m`, u_m a unit direction per marker (0.7 of
//!   a direction shared by the segment, 0.7 of its own, normalised; from the
//!   seed), with A = 8 mm for the thigh, 4 mm for the shank, 3 mm for the
//!   pelvis and 1 mm for the foot at 90 degrees (thigh artefact of skin
//!   markers reaches 10-30 mm in deep flexion in the literature; these are the
//!   moderate amplitudes of lateral clusters). Then Gaussian noise (0.3 mm per
//!   axis) and one gap: the thigh marker RTH2 is missing for 0.4 s during the
//!   descent of the 60 degree lunge.
//! * 100 Hz markers in a Z-up lab (x forward, y left, z up; trial.toml says
//!   `lab_frame = "z_up"`), one 0.6 x 0.4 m type-2 force plate under the right
//!   foot at 2000 Hz: the vertical force is a share of body weight, 0.5 standing
//!   rising to 0.8 at 90 degrees (the rear foot carries the rest), times
//!   (g + the vertical acceleration of the whole-body centre of mass); the
//!   horizontal forces are the same share of m times its horizontal
//!   acceleration; the centre of pressure lies on the heel-to-metatarsal line,
//!   45% of the way forward standing, 55% at 90 degrees; no free moment; 2 N of
//!   noise on the force channels.
//! * The true coordinates of every frame (.mot, degrees), of the coordinates
//!   the MKO solves; all others are at the model's defaults.

use std::f64::consts::PI;
use std::path::Path;

use genu_io::{AnalogData, MarkerData, PlateGeometry, Vec3};
use genu_kinematics::{forward_kinematics, Poses};
use genu_model::{Model, MotionType};
use nalgebra::{Isometry3, Matrix3, Point3, Translation3, UnitQuaternion};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;

/// Why the virtual lab could not make or write its trials.
#[derive(Debug, thiserror::Error)]
pub enum SynthError {
    /// The model lacks a body or coordinate the lab drives or puts markers on.
    #[error("the model lacks {kind} '{name}', which the lunge lab needs")]
    Missing {
        /// "body" or "coordinate".
        kind: &'static str,
        /// Its name.
        name: String,
    },
    /// A trial file cannot be written.
    #[error(transparent)]
    Io(#[from] genu_io::IoError),
    /// A file of the lab cannot be written.
    #[error("{path}: {message}")]
    Write {
        /// The file.
        path: String,
        /// Why.
        message: String,
    },
}

/// Settings of the virtual lab. The defaults are those of the shipped trials.
#[derive(Debug, Clone, PartialEq)]
pub struct SynthConfig {
    /// Seed of the random generator (noise, artefacts, placement errors).
    pub seed: u64,
    /// Standard deviation of the marker noise per axis (m).
    pub noise_m: f64,
    /// Factor on the soft-tissue artefact amplitudes (1: as documented, 0: none).
    pub artefact_scale: f64,
    /// Whether RTH2 has its gap in the 60 degree lunge.
    pub gap: bool,
    /// Largest placement error of the technical markers in the marker set file (m).
    pub placement_error_m: f64,
    /// Marker frames per second.
    pub marker_rate: f64,
    /// Analog (plate) samples per second.
    pub analog_rate: f64,
    /// Knee flexion peaks of the lunges (deg).
    pub peaks_deg: Vec<f64>,
    /// Noise of the plate force channels (N).
    pub force_noise_n: f64,
}

impl Default for SynthConfig {
    fn default() -> Self {
        SynthConfig {
            seed: 2015,
            noise_m: 0.3e-3,
            artefact_scale: 1.0,
            gap: true,
            placement_error_m: 8e-3,
            marker_rate: 100.0,
            analog_rate: 2000.0,
            peaks_deg: vec![20.0, 45.0, 60.0, 90.0],
            force_noise_n: 2.0,
        }
    }
}

impl SynthConfig {
    /// Exact markers: no noise, artefact, gap, placement error or force noise.
    pub fn exact() -> Self {
        SynthConfig {
            noise_m: 0.0,
            artefact_scale: 0.0,
            gap: false,
            placement_error_m: 0.0,
            force_noise_n: 0.0,
            ..Default::default()
        }
    }
}

/// A marker of the lunge-study set (m, body frame), in the TOML form of
/// genu-mko's marker set files.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SynthMarker {
    /// Marker name.
    pub name: String,
    /// Name of the body it is fixed in.
    pub body: String,
    /// Position in the body frame (m).
    pub location: [f64; 3],
    /// Anatomical landmark: calibration keeps its location; shipped without placement error.
    pub fixed: bool,
    /// Only in the standing trial (a calibration marker).
    #[serde(skip)]
    pub standing_only: bool,
    /// Artefact amplitude at 90 degrees of knee flexion (m).
    #[serde(skip)]
    pub artefact_m: f64,
}

fn mk(
    name: &str,
    body: &str,
    location: [f64; 3],
    fixed: bool,
    standing_only: bool,
    artefact_m: f64,
) -> SynthMarker {
    SynthMarker {
        name: name.into(),
        body: body.into(),
        location,
        fixed,
        standing_only,
        artefact_m,
    }
}

/// The lunge-study marker set on the Lenhart 2015 segments (OpenSim axes:
/// x anterior, y superior, z to the right). Pelvis: both ASIS and PSIS;
/// thigh and shank: lateral clusters of three; epicondyles (standing only),
/// malleoli; foot: heel, first and fifth metatarsal heads.
pub fn lunge_marker_set() -> Vec<SynthMarker> {
    vec![
        mk("RASI", "pelvis", [0.045, 0.000, 0.125], true, false, 3e-3),
        mk("LASI", "pelvis", [0.045, 0.000, -0.125], true, false, 3e-3),
        mk("RPSI", "pelvis", [-0.190, 0.030, 0.050], true, false, 3e-3),
        mk("LPSI", "pelvis", [-0.190, 0.030, -0.050], true, false, 3e-3),
        mk(
            "RTH1",
            "femur_r",
            [0.020, -0.200, 0.080],
            false,
            false,
            8e-3,
        ),
        mk(
            "RTH2",
            "femur_r",
            [-0.040, -0.240, 0.075],
            false,
            false,
            8e-3,
        ),
        mk(
            "RTH3",
            "femur_r",
            [0.010, -0.280, 0.070],
            false,
            false,
            8e-3,
        ),
        mk("RLEP", "femur_r", [-0.005, -0.370, 0.045], true, true, 8e-3),
        mk(
            "RMEP",
            "femur_r",
            [-0.005, -0.370, -0.045],
            true,
            true,
            8e-3,
        ),
        mk(
            "RSH1",
            "tibia_r",
            [0.030, -0.150, 0.065],
            false,
            false,
            4e-3,
        ),
        mk(
            "RSH2",
            "tibia_r",
            [-0.030, -0.190, 0.060],
            false,
            false,
            4e-3,
        ),
        mk(
            "RSH3",
            "tibia_r",
            [0.025, -0.230, 0.055],
            false,
            false,
            4e-3,
        ),
        mk(
            "RLMA",
            "tibia_r",
            [-0.015, -0.395, 0.045],
            true,
            false,
            4e-3,
        ),
        mk(
            "RMMA",
            "tibia_r",
            [0.000, -0.385, -0.040],
            true,
            false,
            4e-3,
        ),
        mk("RHEE", "calcn_r", [-0.020, 0.020, 0.000], true, false, 1e-3),
        mk("RMT1", "calcn_r", [0.170, 0.005, -0.030], true, false, 1e-3),
        mk("RMT5", "calcn_r", [0.160, 0.005, 0.050], true, false, 1e-3),
    ]
}

/// The coordinates the lab moves (and the MKO solves with this marker set).
pub const MOVED: [&str; 12] = [
    "pelvis_tilt",
    "pelvis_list",
    "pelvis_rot",
    "pelvis_tx",
    "pelvis_ty",
    "pelvis_tz",
    "hip_flex_r",
    "hip_add_r",
    "hip_rot_r",
    "knee_flex_r",
    "ankle_flex_r",
    "subt_angle_r",
];

/// One synthetic trial.
#[derive(Debug, Clone)]
pub struct SynthTrial {
    /// Trial name: `standing` or `lunge_<peak in deg>`.
    pub name: String,
    /// Knee flexion peak (deg); 0 for the standing trial.
    pub peak_deg: f64,
    /// True full coordinate vector per marker frame (rad, m).
    pub q: Vec<Vec<f64>>,
    /// Markers in the Z-up lab (m).
    pub markers: MarkerData,
    /// The six plate channels (N, N mm) at the analog rate.
    pub analog: AnalogData,
    /// The plate's C3D geometry.
    pub plate: PlateGeometry,
    /// True ground reaction in the lab at the analog rate (before channel noise).
    pub force: Vec<Vec3>,
    /// True centre of pressure in the lab at the analog rate (m).
    pub cop: Vec<Vec3>,
}

/// The whole lab: trials, the true marker set and the nominal one shipped.
#[derive(Debug, Clone)]
pub struct Lab {
    /// The settings it was made with.
    pub config: SynthConfig,
    /// The standing trial, then one lunge per peak in `config.peaks_deg`.
    pub trials: Vec<SynthTrial>,
    /// The marker set as placed on the model (the truth).
    pub true_markers: Vec<SynthMarker>,
    /// The marker set as shipped: technical markers moved by up to `placement_error_m` per axis.
    pub nominal_markers: Vec<SynthMarker>,
}

/// Rotation from the model's ground (Y up) to the Z-up lab.
pub fn ground_to_lab() -> Matrix3<f64> {
    Matrix3::new(1.0, 0.0, 0.0, 0.0, 0.0, -1.0, 0.0, 1.0, 0.0)
}

struct Ids {
    pelvis: [usize; 6],
    leg: [usize; 6],
    calcn: usize,
}

fn ids(model: &Model) -> Result<Ids, SynthError> {
    let c = |n: &str| {
        model.coordinate(n).ok_or(SynthError::Missing {
            kind: "coordinate",
            name: n.into(),
        })
    };
    Ok(Ids {
        pelvis: [
            c(MOVED[0])?,
            c(MOVED[1])?,
            c(MOVED[2])?,
            c(MOVED[3])?,
            c(MOVED[4])?,
            c(MOVED[5])?,
        ],
        leg: [
            c(MOVED[6])?,
            c(MOVED[7])?,
            c(MOVED[8])?,
            c(MOVED[9])?,
            c(MOVED[10])?,
            c(MOVED[11])?,
        ],
        calcn: model.body("calcn_r").ok_or(SynthError::Missing {
            kind: "body",
            name: "calcn_r".into(),
        })?,
    })
}

/// Knee flexion over time: still, descent, hold, ascent, still.
fn flexion(t: f64, peak: f64, still: f64, ramp: f64, hold: f64) -> f64 {
    let base = 3f64.to_radians();
    // Minimum-jerk ramps: position, velocity and acceleration continuous.
    let mj = |u: f64| u * u * u * (10.0 - 15.0 * u + 6.0 * u * u);
    let s = if t < still {
        0.0
    } else if t < still + ramp {
        mj((t - still) / ramp)
    } else if t < still + ramp + hold {
        1.0
    } else if t < still + 2.0 * ramp + hold {
        1.0 - mj((t - still - ramp - hold) / ramp)
    } else {
        0.0
    };
    base + (peak - base).max(0.0) * s
}

/// Pelvis angles (tilt about z, list about x, rotation about y, body-fixed in
/// that order) of a rotation R = Rz(a) Rx(b) Ry(c).
fn pelvis_angles(r: &Matrix3<f64>) -> [f64; 3] {
    let b = r[(2, 1)].clamp(-1.0, 1.0).asin();
    let c = (-r[(2, 0)]).atan2(r[(2, 2)]);
    let a = (-r[(0, 1)]).atan2(r[(1, 1)]);
    [a, b, c]
}

/// The true coordinates at knee flexion `theta`, sway phase `t`, with the foot
/// at `foot` in ground.
fn pose(
    model: &Model,
    ids: &Ids,
    poses: &mut Poses,
    theta: f64,
    t: f64,
    foot: &Isometry3<f64>,
) -> Vec<f64> {
    let mut q = model.default_coordinates();
    let sway = |f: f64, a_deg: f64, ph: f64| a_deg.to_radians() * (2.0 * PI * f * t + ph).sin();
    let leg = [
        0.75 * theta + sway(0.23, 0.4, 0.0),
        0.04 * theta + sway(0.31, 0.3, 1.0),
        0.05 * theta + sway(0.17, 0.3, 2.0),
        theta,
        0.4 * theta + sway(0.27, 0.3, 0.5),
        0.03 * theta + sway(0.19, 0.3, 1.5),
    ];
    for (k, &c) in ids.leg.iter().enumerate() {
        q[c] = leg[k];
    }
    for &c in &ids.pelvis {
        q[c] = 0.0;
    }
    // With the pelvis at the ground origin, calcn's pose is X_pelvis_calcn.
    forward_kinematics(model, &q, poses);
    let pelvis = foot * poses.body[ids.calcn].inverse();
    let [a, b, c] = pelvis_angles(pelvis.rotation.to_rotation_matrix().matrix());
    let tr = pelvis.translation.vector;
    let vals = [a, b, c, tr.x, tr.y, tr.z];
    for (k, &ci) in ids.pelvis.iter().enumerate() {
        q[ci] = vals[k];
    }
    q
}

fn centre_of_mass(model: &Model, poses: &Poses) -> Vec3 {
    let mut s = Vec3::zeros();
    let mut m = 0.0;
    for (b, body) in model.bodies.iter().enumerate() {
        s += poses.point(b, &Point3::from(body.mass_center)).coords * body.mass;
        m += body.mass;
    }
    s / m
}

fn gaussian(rng: &mut ChaCha8Rng) -> f64 {
    let u1: f64 = rng.random::<f64>().max(1e-300);
    let u2: f64 = rng.random();
    (-2.0 * u1.ln()).sqrt() * (2.0 * PI * u2).cos()
}

fn unit(rng: &mut ChaCha8Rng) -> Vec3 {
    let v = Vec3::new(gaussian(rng), gaussian(rng), gaussian(rng));
    v / v.norm().max(1e-12)
}

/// Where the right calcaneus stands in ground, and the plate in the lab.
fn foot_pose() -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::new(0.5, 0.03, -0.4),
        UnitQuaternion::identity(),
    )
}

fn plate_geometry() -> PlateGeometry {
    // Plate frame: x = lab x, y = -lab y, z down (C3D corner order +x+y, -x+y, -x-y, +x-y).
    let (cx, cy, a, b) = (0.6, 0.4, 0.3, 0.2);
    PlateGeometry {
        plate_type: 2,
        corners: [
            Vec3::new(cx + a, cy - b, 0.0),
            Vec3::new(cx - a, cy - b, 0.0),
            Vec3::new(cx - a, cy + b, 0.0),
            Vec3::new(cx + a, cy + b, 0.0),
        ],
        origin: Vec3::new(0.0, 0.0, -0.04),
        channels: [0, 1, 2, 3, 4, 5],
        cal_matrix: None,
    }
}

fn make_trial(
    model: &Model,
    ids: &Ids,
    cfg: &SynthConfig,
    set: &[SynthMarker],
    name: &str,
    peak_deg: f64,
    index: u64,
) -> Result<SynthTrial, SynthError> {
    let standing = peak_deg <= 0.0;
    let (still, ramp, hold) = if standing {
        (2.0, 0.0, 0.0)
    } else {
        (0.5, 1.5 + peak_deg / 90.0, 0.5)
    };
    let duration = if standing {
        2.0
    } else {
        2.0 * still + 2.0 * ramp + hold
    };
    let n = (duration * cfg.marker_rate).round() as usize;
    let peak = peak_deg.to_radians();
    let theta_at = |t: f64| {
        if standing {
            3f64.to_radians() + 0.3f64.to_radians() * (2.0 * PI * 0.4 * t).sin()
        } else {
            flexion(t, peak, still, ramp, hold)
        }
    };
    let mut rng = ChaCha8Rng::seed_from_u64(cfg.seed.wrapping_mul(1000).wrapping_add(index));
    let foot = foot_pose();
    let mut poses = Poses::new(model);
    let used: Vec<&SynthMarker> = set
        .iter()
        .filter(|m| standing || !m.standing_only)
        .collect();
    let bodies: Vec<usize> = used
        .iter()
        .map(|m| {
            model.body(&m.body).ok_or(SynthError::Missing {
                kind: "body",
                name: m.body.clone(),
            })
        })
        .collect::<Result<_, _>>()?;
    // Artefact directions: shared per segment plus own, from the seed.
    let mut seg_dir = std::collections::BTreeMap::new();
    for m in &used {
        seg_dir
            .entry(m.body.clone())
            .or_insert_with(|| unit(&mut rng));
    }
    let dirs: Vec<Vec3> = used
        .iter()
        .map(|m| (0.7 * seg_dir[&m.body] + 0.7 * unit(&mut rng)).normalize())
        .collect();
    let rot = ground_to_lab();
    let mut markers = MarkerData::empty(
        used.iter().map(|m| m.name.clone()).collect(),
        cfg.marker_rate,
        0.0,
        n,
    );
    let mut qs = Vec::with_capacity(n);
    let gap = if cfg.gap && (peak_deg - 60.0).abs() < 1e-9 {
        used.iter().position(|m| m.name == "RTH2").map(|k| {
            (
                k,
                ((still + 0.3 * ramp) * cfg.marker_rate) as usize,
                (0.4 * cfg.marker_rate) as usize,
            )
        })
    } else {
        None
    };
    for f in 0..n {
        let t = f as f64 / cfg.marker_rate;
        let theta = theta_at(t);
        let q = pose(model, ids, &mut poses, theta, t, &foot);
        forward_kinematics(model, &q, &mut poses);
        let flex = (theta / (PI / 2.0)).max(0.0);
        for (k, m) in used.iter().enumerate() {
            let local =
                Vec3::from(m.location) + dirs[k] * (m.artefact_m * cfg.artefact_scale * flex);
            let p = poses.point(bodies[k], &Point3::from(local)).coords;
            let noise =
                Vec3::new(gaussian(&mut rng), gaussian(&mut rng), gaussian(&mut rng)) * cfg.noise_m;
            let missing = gap.is_some_and(|(g, s, len)| g == k && f >= s && f < s + len);
            markers.frames[f][k] = (!missing).then(|| rot * p + noise);
        }
        qs.push(q);
    }
    // Plate at the analog rate.
    let spf = (cfg.analog_rate / cfg.marker_rate).round() as usize;
    let na = n * spf;
    let mass = model.total_mass();
    let g = 9.80665;
    let h = 1e-3;
    let heel = Vec3::new(-0.02, 0.0, 0.01);
    let toe = Vec3::new(0.165, 0.0, 0.01);
    let (mut force, mut cop) = (Vec::with_capacity(na), Vec::with_capacity(na));
    let com_at = |t: f64, poses: &mut Poses| {
        let q = pose(model, ids, poses, theta_at(t), t, &foot);
        forward_kinematics(model, &q, poses);
        centre_of_mass(model, poses)
    };
    for i in 0..na {
        let t = i as f64 / cfg.analog_rate;
        let c0 = com_at(t - h, &mut poses);
        let c1 = com_at(t, &mut poses);
        let c2 = com_at(t + h, &mut poses);
        let acc = (c2 - 2.0 * c1 + c0) / (h * h);
        let flex = (theta_at(t) / (PI / 2.0)).clamp(0.0, 1.0);
        let share = 0.5 + 0.3 * flex;
        let f_ground = Vec3::new(acc.x, acc.y + g, acc.z) * (share * mass);
        let along = 0.45 + 0.1 * flex;
        let p_foot = heel + (toe - heel) * along;
        let mut p = foot * Point3::from(p_foot);
        p.y = 0.0;
        force.push(rot * f_ground);
        cop.push(rot * p.coords);
    }
    let plate = plate_geometry();
    let zero = vec![Vec3::zeros(); na];
    let (mut ch, units) = genu_io::c3d::plate_channels_from_reaction(&plate, &force, &cop, &zero);
    for c in ch.iter_mut().take(3) {
        for v in c.iter_mut() {
            *v += gaussian(&mut rng) * cfg.force_noise_n;
        }
    }
    let analog = AnalogData {
        names: vec![
            "Fx1".into(),
            "Fy1".into(),
            "Fz1".into(),
            "Mx1".into(),
            "My1".into(),
            "Mz1".into(),
        ],
        units: units.iter().map(|s| s.to_string()).collect(),
        rate: cfg.analog_rate,
        samples: ch.to_vec(),
    };
    Ok(SynthTrial {
        name: name.to_string(),
        peak_deg,
        q: qs,
        markers,
        analog,
        plate,
        force,
        cop,
    })
}

/// Makes the standing trial and the lunges.
pub fn generate(model: &Model, cfg: &SynthConfig) -> Result<Lab, SynthError> {
    generate_with_markers(model, cfg, lunge_marker_set())
}

/// Makes the trials with another placement of the lunge-study markers (e.g.
/// the set moved with the segments of a scaled subject).
pub fn generate_with_markers(
    model: &Model,
    cfg: &SynthConfig,
    set: Vec<SynthMarker>,
) -> Result<Lab, SynthError> {
    let ids = ids(model)?;
    let mut trials = vec![make_trial(model, &ids, cfg, &set, "standing", 0.0, 0)?];
    for (i, &p) in cfg.peaks_deg.iter().enumerate() {
        trials.push(make_trial(
            model,
            &ids,
            cfg,
            &set,
            &format!("lunge_{}", p.round() as i64),
            p,
            i as u64 + 1,
        )?);
    }
    let mut rng = ChaCha8Rng::seed_from_u64(cfg.seed.wrapping_mul(1000).wrapping_add(999));
    let nominal = set
        .iter()
        .map(|m| {
            let mut m = m.clone();
            if !m.fixed {
                for v in m.location.iter_mut() {
                    *v += (2.0 * rng.random::<f64>() - 1.0) * cfg.placement_error_m;
                }
            }
            m
        })
        .collect();
    Ok(Lab {
        config: cfg.clone(),
        trials,
        true_markers: set,
        nominal_markers: nominal,
    })
}

fn round6(v: f64) -> f64 {
    (v * 1e6).round() / 1e6
}

/// Writes the lab into `dir`: `<trial>.c3d`, `<trial>_truth.mot`,
/// `markers.toml` (the nominal marker set) and `trial.toml`.
pub fn write(model: &Model, lab: &Lab, dir: &Path) -> Result<(), SynthError> {
    let werr = |p: &Path, e: String| SynthError::Write {
        path: p.display().to_string(),
        message: e,
    };
    std::fs::create_dir_all(dir).map_err(|e| werr(dir, e.to_string()))?;
    let moved: Vec<usize> = MOVED
        .iter()
        .map(|n| {
            model.coordinate(n).ok_or(SynthError::Missing {
                kind: "coordinate",
                name: n.to_string(),
            })
        })
        .collect::<Result<_, _>>()?;
    for t in &lab.trials {
        genu_io::c3d::write_c3d(
            dir.join(format!("{}.c3d", t.name)),
            &t.markers,
            Some(&t.analog),
            std::slice::from_ref(&t.plate),
        )?;
        let mut table = genu_io::opensim::Table::new(
            &format!("{}_truth", t.name),
            MOVED.iter().map(|s| s.to_string()).collect(),
            Some(true),
        );
        table.time = t.markers.times.iter().map(|&x| round6(x)).collect();
        table.rows =
            t.q.iter()
                .map(|q| {
                    moved
                        .iter()
                        .map(|&c| match model.coordinates[c].motion {
                            MotionType::Rotational => (q[c].to_degrees() * 1e9).round() / 1e9,
                            MotionType::Translational => (q[c] * 1e12).round() / 1e12,
                        })
                        .collect()
                })
                .collect();
        genu_io::opensim::write_sto(dir.join(format!("{}_truth.mot", t.name)), &table)?;
    }
    #[derive(Serialize)]
    struct SetFile<'a> {
        description: String,
        markers: &'a [SynthMarker],
    }
    let set = SetFile { description: format!("lunge-study marker set of the virtual lab (genu synth lunge, seed {}); technical (cluster) markers placed with up to {} mm error per axis: calibration finds them", lab.config.seed, lab.config.placement_error_m * 1e3), markers: &lab.nominal_markers };
    let p = dir.join("markers.toml");
    let text = toml::to_string(&set).map_err(|e| werr(&p, e.to_string()))?;
    std::fs::write(
        &p,
        format!("# genu marker set: locations in metres in the body frame.\n{text}"),
    )
    .map_err(|e| werr(&p, e.to_string()))?;
    let mut toml = String::new();
    toml.push_str("# genu trial folder (convention: crates/genu-mko/src/lib.rs), made by\n");
    toml.push_str(&format!("# `genu synth lunge --out <dir>` (seed {}; the lab is documented in crates/genu-synth/src/lib.rs).\n", lab.config.seed));
    toml.push_str(&format!(
        "description = \"Virtual lab: standing and single-leg right lunges to {} deg, lunge-study markers at {} Hz with soft-tissue artefact, {} mm noise and one gap (RTH2, lunge_60), one plate at {} Hz; true coordinates in *_truth.mot (coordinates not listed there are at the model's defaults)\"\n",
        lab.config.peaks_deg.iter().map(|p| format!("{p}")).collect::<Vec<_>>().join(", "),
        lab.config.marker_rate,
        lab.config.noise_m * 1e3,
        lab.config.analog_rate
    ));
    toml.push_str("model = \"../../models/lenhart2015\"\nlab_frame = \"z_up\"\nmarker_set = \"markers.toml\"\n\n");
    toml.push_str("[standing]\nname = \"standing\"\nmarkers = \"standing.c3d\"\ntruth = \"standing_truth.mot\"\n");
    for t in lab.trials.iter().skip(1) {
        toml.push_str(&format!(
            "\n[[dynamic]]\nname = \"{0}\"\nmarkers = \"{0}.c3d\"\ntruth = \"{0}_truth.mot\"\n",
            t.name
        ));
    }
    toml.push_str("\n[calibration]\n# Anatomical calibration: the standing pose from the fixed (anatomical)\n# markers alone, then the clusters are located on their segments.\nenabled = true\ntechnical_weight = 0.0\n\n[mko]\ncutoff_hz = 6.0\n");
    let p = dir.join("trial.toml");
    std::fs::write(&p, toml).map_err(|e| werr(&p, e.to_string()))?;
    Ok(())
}
