//! Trial folders: `trial.toml` and the files it names (see the crate docs for
//! the convention), read into the model's ground frame.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use genu_io::opensim::Table;
use genu_io::{ForcePlate, MarkerData};
use genu_model::Model;
use nalgebra::Matrix3;
use serde::{Deserialize, Serialize};

use crate::markerset::{self, MarkerDef};
use crate::solver::{CoordinateSpec, Coupling, SolverSettings};
use crate::MkoError;

/// The file name of a trial folder's description.
pub const TRIAL_FILE: &str = "trial.toml";

/// How the lab's axes sit relative to the model's ground (Y up).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LabFrame {
    /// Already the model's ground (OpenSim TRC and MOT files).
    #[default]
    YUp,
    /// Z up, X forward (most C3D labs): model x = lab x, y = lab z, z = -lab y.
    ZUp,
}

impl LabFrame {
    /// Rotation taking lab vectors into the model's ground.
    pub fn rotation(self) -> Matrix3<f64> {
        match self {
            LabFrame::YUp => Matrix3::identity(),
            LabFrame::ZUp => Matrix3::new(1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, -1.0, 0.0),
        }
    }
}

/// One recorded trial of the folder.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrialEntry {
    /// Trial name, used for the outputs' file names.
    pub name: String,
    /// Marker file, .c3d or .trc (a C3D's force plates are read too).
    pub markers: String,
    /// OpenSim ground reaction table (.mot) and its ExternalLoads XML, for
    /// trials whose plates are not in a C3D.
    #[serde(default)]
    pub grf: Option<String>,
    /// The ExternalLoads XML that goes with `grf`.
    #[serde(default)]
    pub external_loads: Option<String>,
    /// Known true coordinates (.mot), for synthetic trials.
    #[serde(default)]
    pub truth: Option<String>,
    /// Fluoroscopy recorded with the trial (`[dynamic.fluoroscopy]`).
    #[serde(default)]
    pub fluoroscopy: Option<FluoroscopyEntry>,
}

/// Fluoroscopy recorded with a dynamic trial: the measured mean gait cycle
/// of one model frame's pose relative to another's (`genu validate
/// fluoroscopy`, and the main job when it runs the trial).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FluoroscopyEntry {
    /// The measured mean cycle (.sto), relative to the trial folder.
    pub measured: String,
    /// The model frame that moves (e.g. femur_implant).
    pub moving_frame: String,
    /// The model frame it is measured in (e.g. tibia_implant).
    pub reference_frame: String,
    /// Vertical force under the studied foot that marks a heel strike (N).
    #[serde(default = "heel_strike_force")]
    pub heel_strike_force: f64,
}

fn heel_strike_force() -> f64 {
    15.0
}

/// `[calibration]` of trial.toml.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CalibrationConfig {
    /// Calibrate the technical markers on the standing trial.
    pub enabled: bool,
    /// Weight factor of the technical markers in the standing pose solve.
    pub technical_weight: f64,
}

impl Default for CalibrationConfig {
    fn default() -> Self {
        CalibrationConfig {
            enabled: true,
            technical_weight: 1.0,
        }
    }
}

/// `[mko]` of trial.toml.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MkoConfig {
    /// Low-pass cut-off of the coordinates before differentiation (Hz).
    pub cutoff_hz: f64,
    /// The knee and patellofemoral joints made ideal (only the knee joint's
    /// first rotation, flexion, stays free; its other coordinates and all the
    /// patellar ones are held at their defaults unless `coupling` gives them a
    /// curve). Empty strings disable this; absent joints are skipped.
    pub knee_joint: String,
    /// Name of the patellofemoral joint made ideal (see `knee_joint`).
    pub patella_joint: String,
    /// More coordinates held at their defaults.
    pub hold: Vec<String>,
    /// Coupling curves (e.g. from the FDK passive sweep).
    pub coupling: Vec<Coupling>,
    /// A CSV table of coupling curves relative to the trial folder, as the
    /// passive-flexion sweep writes it: a first column `flexion_deg` (degrees of
    /// the knee joint's flexion) or named after the driver coordinate (rad),
    /// then one column per coupled coordinate (rad, m). Straight segments
    /// between the rows (a sweep's rows are too close and too noisy for a
    /// spline's derivative); `coupling` entries win over its columns.
    pub coupling_table: Option<String>,
    /// Interior marker gaps of at most this many frames are filled by a
    /// natural cubic spline before solving (0: none); longer gaps keep weight 0.
    pub fill_gaps: usize,
    /// Levenberg-Marquardt settings (`[mko]` keys).
    #[serde(flatten)]
    pub solver: SolverSettings,
}

impl Default for MkoConfig {
    fn default() -> Self {
        MkoConfig {
            cutoff_hz: 6.0,
            knee_joint: "knee_r".into(),
            patella_joint: "pf_r".into(),
            hold: Vec::new(),
            coupling: Vec::new(),
            coupling_table: None,
            fill_gaps: 0,
            solver: SolverSettings::default(),
        }
    }
}

impl MkoConfig {
    /// The knee flexion coordinate: the first rotation of `knee_joint`.
    pub fn flexion_coordinate(&self, model: &Model) -> Option<String> {
        let &ji = model.index.joints.get(self.knee_joint.as_str())?;
        match &model.joints[ji].kind {
            genu_model::JointKind::Custom { axes } => axes[0].coordinate.clone(),
            genu_model::JointKind::Weld => None,
        }
    }

    /// The couplings of `coupling_table` (resolved in `dir`) added to
    /// `coupling`, so that [`MkoConfig::coordinate_spec`] sees them.
    pub fn with_coupling_table(&self, model: &Model, dir: &Path) -> Result<MkoConfig, MkoError> {
        let Some(file) = &self.coupling_table else {
            return Ok(self.clone());
        };
        let path = dir.join(file);
        let err = |line: usize, m: String| MkoError::Config {
            file: path.clone(),
            message: format!("line {line}: {m}"),
        };
        let text = std::fs::read_to_string(&path).map_err(|e| MkoError::Config {
            file: path.clone(),
            message: e.to_string(),
        })?;
        let mut lines = text
            .lines()
            .enumerate()
            .filter(|(_, l)| !l.trim().is_empty() && !l.starts_with('#'));
        let (_, header) = lines.next().ok_or_else(|| err(1, "empty table".into()))?;
        let labels: Vec<&str> = header.split(',').map(str::trim).collect();
        let driver = match labels[0] {
            "flexion_deg" => self.flexion_coordinate(model).ok_or_else(|| {
                err(
                    1,
                    format!(
                        "flexion_deg needs the knee joint '{}' in the model",
                        self.knee_joint
                    ),
                )
            })?,
            name => name.to_string(),
        };
        let scale = if labels[0] == "flexion_deg" {
            std::f64::consts::PI / 180.0
        } else {
            1.0
        };
        if model.coordinate(&driver).is_none() {
            return Err(MkoError::UnknownCoordinate {
                context: format!("coupling table {}", path.display()),
                name: driver,
            });
        }
        let mut cols: Vec<Vec<f64>> = vec![Vec::new(); labels.len()];
        for (i, line) in lines {
            let v: Vec<&str> = line.split(',').map(str::trim).collect();
            if v.len() != labels.len() {
                return Err(err(
                    i + 1,
                    format!("{} values for {} columns", v.len(), labels.len()),
                ));
            }
            for (c, s) in v.iter().enumerate() {
                let x: f64 = s.parse().map_err(|_| {
                    err(
                        i + 1,
                        format!("'{s}' in column '{}' is not a number", labels[c]),
                    )
                })?;
                cols[c].push(if c == 0 { x * scale } else { x });
            }
        }
        let mut out = self.clone();
        for (c, name) in labels.iter().enumerate().skip(1) {
            if model.coordinate(name).is_none() {
                return Err(MkoError::UnknownCoordinate {
                    context: format!("coupling table {}", path.display()),
                    name: name.to_string(),
                });
            }
            if self.coupling.iter().any(|cp| cp.coordinate == *name) {
                continue;
            }
            let mut function = genu_model::Function::PiecewiseLinear {
                x: cols[0].clone(),
                y: cols[c].clone(),
            };
            function.prepare().map_err(|e| MkoError::Coupling {
                coordinate: name.to_string(),
                message: format!("{}: {e}", path.display()),
            })?;
            out.coupling.push(Coupling {
                coordinate: name.to_string(),
                driver: driver.clone(),
                function,
            });
        }
        Ok(out)
    }

    /// The coordinate roles for `model`: `hold` plus the ideal-knee rule, and
    /// the couplings.
    pub fn coordinate_spec(&self, model: &Model) -> CoordinateSpec {
        let mut hold = self.hold.clone();
        let coupled: Vec<&str> = self
            .coupling
            .iter()
            .map(|c| c.coordinate.as_str())
            .collect();
        for (jname, keep_first) in [(&self.knee_joint, true), (&self.patella_joint, false)] {
            let Some(&ji) = model.index.joints.get(jname.as_str()) else {
                continue;
            };
            if let genu_model::JointKind::Custom { axes } = &model.joints[ji].kind {
                let first = axes[0].coordinate.clone();
                for ax in axes {
                    if let Some(c) = &ax.coordinate {
                        let is_flexion = keep_first && Some(c) == first.as_ref();
                        if !is_flexion && !coupled.contains(&c.as_str()) && !hold.contains(c) {
                            hold.push(c.clone());
                        }
                    }
                }
            }
        }
        CoordinateSpec {
            hold,
            couplings: self.coupling.clone(),
        }
    }
}

/// trial.toml.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrialConfig {
    /// Free text describing the trial folder.
    #[serde(default)]
    pub description: String,
    /// Model folder relative to the trial folder (the command line's --model wins).
    #[serde(default)]
    pub model: Option<String>,
    /// Axes of the lab the files are recorded in, turned into the model's ground.
    #[serde(default)]
    pub lab_frame: LabFrame,
    /// Marker set file (TOML) relative to the trial folder; default: the model's markers.
    #[serde(default)]
    pub marker_set: Option<String>,
    /// File labels that are not model markers and are to be skipped.
    #[serde(default)]
    pub ignore_markers: Vec<String>,
    /// File label -> marker set name.
    #[serde(default)]
    pub rename: BTreeMap<String, String>,
    /// Marker weights by marker set name (default 1).
    #[serde(default)]
    pub weights: BTreeMap<String, f64>,
    /// The standing (static) trial, for calibration.
    #[serde(default)]
    pub standing: Option<TrialEntry>,
    /// The dynamic trials, in the order they are run.
    #[serde(default)]
    pub dynamic: Vec<TrialEntry>,
    /// `[calibration]` settings.
    #[serde(default)]
    pub calibration: CalibrationConfig,
    /// `[mko]` settings.
    #[serde(default)]
    pub mko: MkoConfig,
    /// Whether the main job runs this folder (default true). A folder the
    /// pipeline cannot yet serve in reasonable time (FDK that does not
    /// converge on its model) is left out of the main job and still runs
    /// with `genu run`.
    #[serde(default = "yes")]
    pub main_job: bool,
}

fn yes() -> bool {
    true
}

impl TrialConfig {
    /// Reads `dir/trial.toml`.
    pub fn read(dir: &Path) -> Result<TrialConfig, MkoError> {
        let file = dir.join(TRIAL_FILE);
        let text = std::fs::read_to_string(&file).map_err(|e| MkoError::Config {
            file: file.clone(),
            message: e.to_string(),
        })?;
        let cfg: TrialConfig = toml::from_str(&text).map_err(|e| MkoError::Config {
            file: file.clone(),
            message: e.to_string(),
        })?;
        let fail = |message: String| MkoError::Config {
            file: file.clone(),
            message,
        };
        if cfg.dynamic.is_empty() && cfg.standing.is_none() {
            return Err(fail("no [standing] and no [[dynamic]] trial".into()));
        }
        if cfg.standing.is_none() && cfg.calibration.enabled {
            return Err(fail("[calibration] is enabled (the default) but there is no [standing] trial to calibrate on: add [standing] or set enabled = false under [calibration]".into()));
        }
        // Outputs are named after the trials: two of one name overwrite each other.
        let entries: Vec<&TrialEntry> = cfg.standing.iter().chain(&cfg.dynamic).collect();
        for (i, e) in entries.iter().enumerate() {
            if e.name.is_empty() || e.name.contains(['/', '\\']) || e.name.starts_with('.') {
                return Err(fail(format!(
                    "trial name '{}' cannot name output files",
                    e.name
                )));
            }
            if let Some(f) = &e.fluoroscopy {
                if !(f.heel_strike_force.is_finite() && f.heel_strike_force > 0.0) {
                    return Err(fail(format!(
                        "trial '{}': fluoroscopy heel_strike_force is {} N; it must be positive",
                        e.name, f.heel_strike_force
                    )));
                }
                if !dir.join(&f.measured).is_file() {
                    return Err(fail(format!(
                        "trial '{}': the fluoroscopy file {} is missing",
                        e.name,
                        dir.join(&f.measured).display()
                    )));
                }
            }
            if entries[..i].iter().any(|o| o.name == e.name) {
                return Err(fail(format!(
                    "two trials are named '{}'; their outputs would overwrite each other",
                    e.name
                )));
            }
        }
        Ok(cfg)
    }

    /// The marker set: the file named by `marker_set`, or the model's markers.
    pub fn marker_set(&self, model: &Model, dir: &Path) -> Result<Vec<MarkerDef>, MkoError> {
        match &self.marker_set {
            Some(f) => markerset::read(model, &dir.join(f)),
            None => Ok(markerset::from_model(model)),
        }
    }

    /// Weights per marker of `set`; names in `weights` must be in the set.
    pub fn weights_for(
        &self,
        set: &[MarkerDef],
        file_names: &[String],
    ) -> Result<Vec<f64>, MkoError> {
        let missing: Vec<String> = self
            .weights
            .keys()
            .filter(|n| !set.iter().any(|m| &m.name == *n))
            .cloned()
            .collect();
        if !missing.is_empty() {
            return Err(unknown("[weights] of trial.toml", missing, set, file_names));
        }
        for (n, w) in &self.weights {
            if !(w.is_finite() && *w >= 0.0) {
                return Err(MkoError::Config {
                    file: TRIAL_FILE.into(),
                    message: format!("weight of '{n}' is {w}; it must be finite and not negative"),
                });
            }
        }
        Ok(set
            .iter()
            .map(|m| self.weights.get(&m.name).copied().unwrap_or(1.0))
            .collect())
    }
}

fn unknown(context: &str, missing: Vec<String>, set: &[MarkerDef], file: &[String]) -> MkoError {
    MkoError::UnknownMarkers {
        context: context.to_string(),
        missing,
        set: set.iter().map(|m| m.name.clone()).collect(),
        file: file.to_vec(),
    }
}

/// One trial read from the folder, in the model's ground frame, with marker
/// labels renamed to the marker set's names.
#[derive(Debug, Clone)]
pub struct TrialData {
    /// Trial name (from trial.toml).
    pub name: String,
    /// The marker file read.
    pub file: PathBuf,
    /// Marker trajectories in the model's ground frame (m).
    pub markers: MarkerData,
    /// File labels skipped (`ignore_markers`).
    pub ignored: Vec<String>,
    /// Force plates in the model's ground frame (N, m, N m).
    pub plates: Vec<ForcePlate>,
    /// Plates of the C3D that could not be used.
    pub plate_errors: Vec<String>,
    /// Known true coordinates, when the entry names a `truth` file.
    pub truth: Option<Table>,
}

/// Reads one trial of the folder: markers (renamed, checked against the marker
/// set, rotated into the model's ground), its plates and its truth table.
pub fn load_trial(
    cfg: &TrialConfig,
    dir: &Path,
    entry: &TrialEntry,
    set: &[MarkerDef],
) -> Result<TrialData, MkoError> {
    let file = dir.join(&entry.markers);
    let rot = cfg.lab_frame.rotation();
    let zero = genu_io::Vec3::zeros();
    let genu_io::Recording {
        markers: raw,
        plates,
        plate_errors,
    } = genu_io::read_recording(&file)?;
    let mut plates: Vec<_> = plates.iter().map(|p| p.transformed(&rot, &zero)).collect();
    if let Some(xml) = &entry.external_loads {
        let (_, p) = genu_io::opensim::read_external_loads_with_data(dir.join(xml))?;
        plates.extend(p);
    } else if entry.grf.is_some() {
        return Err(MkoError::Config { file: dir.join(TRIAL_FILE), message: format!("trial '{}': grf needs external_loads (the XML that says which columns act on which body)", entry.name) });
    }
    let file_names = raw.names.clone();
    let mut keep = Vec::new();
    let mut names = Vec::new();
    let mut ignored = Vec::new();
    let mut missing = Vec::new();
    for (i, label) in raw.names.iter().enumerate() {
        if cfg.ignore_markers.contains(label) {
            ignored.push(label.clone());
            continue;
        }
        let name = cfg
            .rename
            .get(label)
            .cloned()
            .unwrap_or_else(|| label.clone());
        if set.iter().any(|m| m.name == name) {
            keep.push(i);
            names.push(name);
        } else {
            missing.push(label.clone());
        }
    }
    if !missing.is_empty() {
        return Err(unknown(
            &format!("trial '{}' ({})", entry.name, file.display()),
            missing,
            set,
            &file_names,
        ));
    }
    let bad_rename: Vec<String> = cfg
        .rename
        .values()
        .filter(|n| !set.iter().any(|m| &m.name == *n))
        .cloned()
        .collect();
    if !bad_rename.is_empty() {
        return Err(unknown(
            "[rename] of trial.toml",
            bad_rename,
            set,
            &file_names,
        ));
    }
    let mut markers = MarkerData {
        names,
        rate: raw.rate,
        times: raw.times.clone(),
        frames: raw
            .frames
            .iter()
            .map(|fr| keep.iter().map(|&i| fr[i]).collect())
            .collect(),
    };
    if cfg.lab_frame != LabFrame::YUp {
        markers = markers.transformed(&rot, &zero);
    }
    overlap(&markers, &plates, &entry.name, &file)?;
    let truth = match &entry.truth {
        Some(t) => Some(genu_io::opensim::read_sto(dir.join(t))?),
        None => None,
    };
    Ok(TrialData {
        name: entry.name.clone(),
        file,
        markers,
        ignored,
        plates,
        plate_errors,
        truth,
    })
}

/// The frames of `data` in the order of `set` (missing where the trial lacks a marker).
pub fn frames_in_set_order(data: &MarkerData, set: &[MarkerDef]) -> Vec<Vec<Option<crate::Vec3>>> {
    let idx: Vec<Option<usize>> = set.iter().map(|m| data.index(&m.name)).collect();
    data.frames
        .iter()
        .map(|fr| idx.iter().map(|i| i.and_then(|i| fr[i])).collect())
        .collect()
}

/// Every plate's samples must cover some of the marker frames: a plate
/// recorded at other times would load the subject with someone else's steps.
fn overlap(
    markers: &MarkerData,
    plates: &[ForcePlate],
    trial: &str,
    file: &Path,
) -> Result<(), MkoError> {
    let (Some(m0), Some(m1)) = (markers.times.first(), markers.times.last()) else {
        return Err(MkoError::Trial {
            trial: trial.to_string(),
            message: format!("{}: no marker frames", file.display()),
        });
    };
    for p in plates {
        let (Some(p0), Some(p1)) = (p.times.first(), p.times.last()) else {
            continue;
        };
        if p1 < m0 || p0 > m1 {
            return Err(MkoError::Trial {
                trial: trial.to_string(),
                message: format!(
                    "plate '{}' covers {p0} to {p1} s, the markers of {} cover {m0} to {m1} s: the times never overlap",
                    p.name,
                    file.display()
                ),
            });
        }
    }
    Ok(())
}
