//! Multibody kinematics optimisation (docs/method.md section 3): per frame,
//! min over q of sum_m w_m |x_m(q) - x_m^meas|^2, with missing markers at weight
//! 0, by Levenberg-Marquardt on analytic Jacobians, warm-started from the
//! previous frame, clamped coordinates bounded by their range, locked ones held.
//!
//! # Which coordinates are solved
//! Ideal joints: every coordinate that moves a body carrying a weighted marker
//! is solved, unless it is locked, held (`[mko] hold`) or coupled. The knee
//! joint (`knee_r`) keeps only flexion; its secondary coordinates and all the
//! patellofemoral (`pf_r`) ones follow coupling curves of flexion
//! (`[[mko.coupling]]`), held at their defaults until the FDK stage provides
//! curves. Coordinates no marker sees (the left leg, trunk or arms under the
//! lunge marker set; neck, toes, wrists under the full-body set) are held at
//! their defaults. So with the full-body Lenhart markers the left leg, trunk
//! and arms are solved too; with the lunge set, pelvis (6), right hip (3), knee
//! flexion, ankle and subtalar are.
//!
//! # Trial folder convention
//! A folder holds `trial.toml` and the files it names (paths relative to the
//! folder; `docs/trial-format.md` has the full description and the checks
//! made before solving):
//!
//! ```toml
//! description = "what, who, when"
//! model = "../../models/lenhart2015"   # optional; the command line's --model wins
//! lab_frame = "z_up"                   # "y_up" (default, OpenSim files) or "z_up" (C3D labs)
//! marker_set = "markers.toml"          # optional; default: the model's markers
//! ignore_markers = ["L.Scapula"]       # file labels that are no marker of the set
//!
//! [rename]                             # file label = marker set name
//! "RASI" = "R.ASIS"
//!
//! [weights]                            # marker set name = weight (default 1)
//! "R.Heel" = 2.0
//!
//! [standing]                           # the standing reference trial
//! name = "static"
//! markers = "static.c3d"               # .c3d (its force plates are read too) or .trc
//!
//! [[dynamic]]                          # any number
//! name = "walk"
//! markers = "walk.trc"
//! grf = "walk_grf.mot"                 # plates not in a C3D: MOT + ExternalLoads XML
//! external_loads = "walk_ext_loads.xml"
//! truth = "walk_truth.mot"             # optional true coordinates (synthetic trials)
//!
//! [calibration]
//! enabled = true
//! technical_weight = 1.0               # 0: standing pose from anatomical (fixed) markers only
//!
//! [mko]
//! cutoff_hz = 6.0                      # Butterworth cut-off before differentiation
//! knee_joint = "knee_r"                # "" disables the ideal knee
//! patella_joint = "pf_r"
//! hold = []                            # more coordinates held at their defaults
//! coupling_table = "coupling.csv"      # optional: flexion_deg, then coordinate columns (rad, m)
//! min_markers = 4                      # fewer: the frame is flagged (and still solved)
//! fill_gaps = 0                        # spline-fill gaps up to this many frames first
//! max_iterations = 100
//! first_frame_iterations = 1000
//! step_tolerance = 1e-10
//! cost_tolerance = 0.0                 # e.g. 1e-12: stop on a tiny relative cost decrease
//!
//! [[mko.coupling]]                     # a coordinate as a function of another (rad, m)
//! coordinate = "knee_add_r"
//! driver = "knee_flex_r"
//! function = { type = "simm_spline", x = [0.0, 1.0, 2.0], y = [0.0, 0.02, 0.05] }
//! ```
//!
//! A marker set file lists `[[markers]]` with `name`, `body`, `location` (m, in
//! the body frame) and `fixed` (anatomical landmark: never moved by
//! calibration). Every file label must be a marker of the set (after
//! `[rename]`) or listed in `ignore_markers`; otherwise the trial is refused
//! with both name sets in the message. Markers of the set absent from a trial
//! (epicondyles only in the standing trial) simply have no data there; so do
//! samples a TRC gives as (0, 0, 0) (gaps, or markers never recorded).
//!
//! Without `[standing]` (a lab that recorded no static trial) the dynamic
//! trials use the marker set as it is placed in the model (or the
//! `marker_set` file), uncalibrated.
//!
//! # Calibration
//! The standing trial's frames are averaged per marker; the pose is solved on
//! that mean frame (technical markers weighted by `technical_weight`), then
//! every technical marker is placed at its mean position in its body frame.
//! The dynamic trials use the calibrated set.
//!
//! # Outputs (per dynamic trial)
//! `<name>_mko.mot` (coordinates, degrees for rotational ones, inDegrees=yes),
//! `<name>_mko_marker_errors.sto` (RMS and max in m, markers used, flagged),
//! `<name>_mko_filtered.mot`, `<name>_mko_speeds.sto`,
//! `<name>_mko_accelerations.sto` (Butterworth at `cutoff_hz`, then central
//! differences), `<name>_mko_flagged.txt` when frames were flagged, and
//! `calibrated_markers.toml`.

pub mod calibrate;
mod error;
pub mod lab;
pub mod markerset;
pub mod process;
pub mod solver;
pub mod trial;

pub use calibrate::{calibrate, Calibration};
pub use error::MkoError;
pub use markerset::MarkerDef;
pub use process::{
    kinematics, load_folder, process_folder, process_loaded, solve_frames, solve_trial,
    write_outputs, write_processed, Kinematics, LoadedFolder, Processed, TrialFit,
};
pub use solver::{CoordinateSpec, Coupling, FrameFit, Problem, Role, SolverSettings, Workspace};
pub use trial::{
    load_trial, CalibrationConfig, FluoroscopyEntry, LabFrame, MkoConfig, TrialConfig, TrialData,
    TrialEntry,
};

/// A point in the model's ground (m).
pub type Vec3 = nalgebra::Vector3<f64>;
