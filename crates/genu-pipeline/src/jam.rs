//! `genu validate jam`: OpenSim-JAM's own ForsimTool problems on the same
//! knee (docs/method.md section 8.1), solved by genu's FDK with the
//! reference's boundary conditions, and the predicted knee against the
//! reference's results.
//!
//! Per case folder (`<case>/inputs/forsim_settings.xml` and the files it
//! names, `<case>/results/<case>_knee_coordinates.csv` and
//! `<case>_ligament_contact_forces.csv`): every frame of the reference's
//! results, in order with warm starts ([`solve_trial`]), with
//! - the coordinates of the prescribed-coordinates file (its angles in
//!   degrees: ForsimTool's files carry no `inDegrees`, and the reference's
//!   own results give 25 deg there as 0.436 rad), linearly interpolated at
//!   the frame times; every other coordinate at its default (ForsimTool
//!   locks them), the knee's secondary coordinates solved;
//! - quasi-static equilibrium (qd = qdd = 0), gravity as the model has it;
//! - every muscle at the settings' `constant_muscle_control` as a constant
//!   activation (activation dynamics and tendon compliance ignored, as the
//!   settings state: rigid tendon, force = activation x force-length x
//!   F_max plus the passive fibre force), none recruited;
//! - the ExternalLoads of the settings, expressed in ground or in the body
//!   they act on (the anterior laxity's force on tibia_proximal_r moves
//!   with the tibia).
//!
//! - the prescribed muscle inputs of `actuator_input_file` (isometric
//!   extension: vastus medialis control, vastus lateralis activation,
//!   vastus intermedius force), interpolated at the frame times, through
//!   [`genu_fdk::FrameData::muscle_inputs`]: a control is taken as the
//!   activation (quasi-static: the muscle's activation dynamics, a lag of
//!   tens of milliseconds behind the 1 s ramp, are left out), a force is the
//!   muscle's total force.
//!
//! Compared frames: converged, and where the reference is near
//! equilibrium: every secondary knee coordinate of the reference moves
//! slower than [`SpeedLimits`] (central differences of its results).

use std::path::{Path, PathBuf};

use genu_fdk::trial::{solve_trial, TrialInput};
use genu_fdk::{FdkError, FrameResult, MuscleInput};
use genu_kinematics::{forward_kinematics, Poses};
use genu_model::Model;
use rayon::prelude::*;

use crate::jobs::fdk_for;
use crate::models::LoadedModel;
use crate::results::Staged;
use crate::{say, FdkSettings, PipelineError, Result, ResultExt};

/// The reference's cases, in the order of the tables: its ForsimTool
/// runs, then COMAK's walk ([`crate::jam_walking`]).
pub const CASES: [&str; 4] = [
    "passive_flexion",
    "anterior_laxity",
    "isometric_extension",
    crate::jam_walking::CASE,
];

/// The data folder in the repository: `tests/fixtures/opensim-jam`.
pub const DEFAULT_DATA: &str = "tests/fixtures/opensim-jam";

/// The model the reference's cases were run with, in the repository:
/// OpenSim-JAM's release variant of the Lenhart knee with its own contact
/// law (linear, lumped, 10 MPa, 3 mm).
pub const DEFAULT_MODEL: &str = "models/lenhart2015_jam";

/// Where the reference counts as quasi-static: every secondary knee
/// coordinate slower than these. The ForsimTool runs never come to rest
/// (the patella creeps at 1-5 deg/s through the holds): at 0.5 deg/s and
/// 0.1 mm/s no frame of any case qualifies, at 2 deg/s and 1 mm/s 0-36
/// frames per case; 5 deg/s and 5 mm/s keeps the holds and slow ramps
/// (15, 107 and 88 frames of the passive flexion, anterior laxity and
/// isometric extension) and leaves out the settling after the start and
/// the flexion ramps.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SpeedLimits {
    /// Rotations (rad/s).
    pub rotation: f64,
    /// Translations (m/s).
    pub translation: f64,
}

impl Default for SpeedLimits {
    fn default() -> Self {
        SpeedLimits {
            rotation: 5f64.to_radians(),
            translation: 5e-3,
        }
    }
}

/// The bound on the anterior tibial translation under the load (m).
pub const TRANSLATION_BOUND: f64 = 0.5e-3;

/// What `genu validate jam` is asked to do.
#[derive(Debug, Clone)]
pub struct JamRequest {
    /// Folder of the case folders ([`DEFAULT_DATA`]).
    pub data: PathBuf,
    /// Model folder ([`DEFAULT_MODEL`]).
    pub model: PathBuf,
    /// Output folder, replaced when complete.
    pub out: PathBuf,
    /// The cases to run (names of [`CASES`]).
    pub cases: Vec<String>,
    /// FDK settings.
    pub fdk: FdkSettings,
    /// Muscle activation instead of the settings' constant control (ablation).
    pub tone: Option<f64>,
    /// Gravity off (ablation).
    pub no_gravity: bool,
    /// The model's coordinate dampers off (ablation: genu's quasi-static
    /// equilibrium; [`genu_fdk::FdkOptions::coordinate_springs`]).
    pub no_dampers: bool,
    /// The ForsimTool cases' muscles as force = activation x max isometric
    /// force, without force-length-velocity or passive fibre force
    /// (ablation of the muscle model).
    pub max_isometric: bool,
    /// OpenSim's own wrap construction for the muscles' and ligaments'
    /// paths instead of genu's shortest paths (ablation).
    pub opensim_wrap: bool,
    /// The ForsimTool cases' muscles with the default curves of OpenSim's
    /// Millard2012EquilibriumMuscle, which the model's muscles are
    /// ([`genu_muscle::StrengthModel::Millard2012`]), instead of genu's own
    /// curves. Not the default: it moves the anterior laxity's translation
    /// from 0.49 to 0.69 mm from the reference's (docs/method.md section 7).
    pub millard: bool,
    /// Which reference frames are compared.
    pub speeds: SpeedLimits,
    /// The walking case's criterion instead of COMAK's (ablation).
    pub criterion: Option<genu_recruitment::Criterion>,
    /// The walking case without its reserve actuators (ablation).
    pub no_reserves: bool,
    /// The walking case with COMAK's muscle forces prescribed instead of
    /// recruited (ablation: the knee's equilibrium alone).
    pub reference_muscle_forces: bool,
}

/// What genu takes from a case's `forsim_settings.xml`.
#[derive(Debug, Clone, PartialEq)]
pub struct ForsimSettings {
    /// Activation of every muscle not in the actuator inputs.
    pub constant_muscle_control: f64,
    /// The prescribed coordinates file, relative to the settings.
    pub prescribed_coordinates_file: String,
    /// The ExternalLoads XML, relative to the settings.
    pub external_loads_file: Option<String>,
    /// The prescribed muscle inputs, relative to the settings.
    pub actuator_input_file: Option<String>,
}

/// Reads a ForsimTool settings file; settings genu cannot honour (muscle
/// activation dynamics or tendon compliance) are an error naming them.
pub fn read_settings(path: &Path) -> Result<ForsimSettings> {
    let text = std::fs::read_to_string(path).map_err(crate::error::io("reading", path))?;
    let bad = |what: String| PipelineError::Input(format!("{}: {what}", path.display()));
    let root = genu_model::xml::parse(&text)
        .map_err(|e| bad(format!("line {}: {}", e.line, e.message)))?;
    let tool = root
        .child("ForsimTool")
        .ok_or_else(|| bad("no ForsimTool element".into()))?;
    // A setting's text; None when absent or empty.
    let tag = |name: &str| {
        tool.child_text(name)
            .filter(|t| !t.is_empty())
            .map(str::to_string)
    };
    for flag in ["ignore_activation_dynamics", "ignore_tendon_compliance"] {
        if tag(flag).as_deref() != Some("true") {
            return Err(bad(format!(
                "{flag} is not true: genu's constant activations have a rigid tendon and no activation dynamics"
            )));
        }
    }
    let control =
        tag("constant_muscle_control").ok_or_else(|| bad("no constant_muscle_control".into()))?;
    let control: f64 = control
        .parse()
        .ok()
        .filter(|c: &f64| (0.0..=1.0).contains(c))
        .ok_or_else(|| {
            bad(format!(
                "constant_muscle_control '{control}' is not between 0 and 1"
            ))
        })?;
    Ok(ForsimSettings {
        constant_muscle_control: control,
        prescribed_coordinates_file: tag("prescribed_coordinates_file")
            .ok_or_else(|| bad("no prescribed_coordinates_file".into()))?,
        external_loads_file: tag("external_loads_file"),
        actuator_input_file: tag("actuator_input_file"),
    })
}

/// A numeric table with its header (a reference results file).
#[derive(Debug, Clone)]
pub struct Table {
    /// Column labels; the first is `time`.
    pub header: Vec<String>,
    /// Rows, each as long as the header.
    pub rows: Vec<Vec<f64>>,
}

impl Table {
    fn read(path: &Path) -> Result<Table> {
        let (header, rows) =
            genu_io::csv::read_csv(path).step(|| format!("reading {}", path.display()))?;
        if header.first().map(String::as_str) != Some("time") || rows.is_empty() {
            return Err(PipelineError::Input(format!(
                "{}: expected a time column and rows",
                path.display()
            )));
        }
        Ok(Table { header, rows })
    }

    fn column(&self, label: &str) -> Option<Vec<f64>> {
        let i = self.header.iter().position(|h| h == label)?;
        Some(self.rows.iter().map(|r| r[i]).collect())
    }

    fn times(&self) -> Vec<f64> {
        self.rows.iter().map(|r| r[0]).collect()
    }
}

/// The coordinate a reference column names (`<coordinate>_rad` or `_m`).
fn coordinate_of(label: &str) -> Option<&str> {
    label
        .strip_suffix("_rad")
        .or_else(|| label.strip_suffix("_m"))
}

/// One case of the reference: its settings, inputs folder and results.
#[derive(Debug, Clone)]
pub struct JamCase {
    /// The case's name (its folder).
    pub name: String,
    /// Its settings.
    pub settings: ForsimSettings,
    /// `<case>/inputs`.
    pub inputs: PathBuf,
    /// The reference's knee coordinates (`<name>_rad`, `<name>_m`).
    pub coordinates: Table,
    /// The reference's bundle forces (`<bundle>_N`) and contact totals.
    pub forces: Table,
}

/// Reads a case folder.
pub fn read_case(data: &Path, name: &str) -> Result<JamCase> {
    let dir = data.join(name);
    let inputs = dir.join("inputs");
    let settings = read_settings(&inputs.join("forsim_settings.xml"))?;
    let results = dir.join("results");
    let coordinates = Table::read(&results.join(format!("{name}_knee_coordinates.csv")))?;
    let forces = Table::read(&results.join(format!("{name}_ligament_contact_forces.csv")))?;
    // The forces file rounds its times to 1e-8 s.
    let (a, b) = (coordinates.times(), forces.times());
    if a.len() != b.len() || a.iter().zip(&b).any(|(x, y)| (x - y).abs() > 1e-6) {
        return Err(PipelineError::Input(format!(
            "{}: the coordinates and forces files have different times",
            results.display()
        )));
    }
    Ok(JamCase {
        name: name.to_string(),
        settings,
        inputs,
        coordinates,
        forces,
    })
}

/// The driven motion and loads of a case at the reference's times.
pub fn trial_input(model: &Model, case: &JamCase) -> Result<TrialInput> {
    let times = case.coordinates.times();
    let file = case.inputs.join(&case.settings.prescribed_coordinates_file);
    let mut table =
        genu_io::opensim::read_sto(&file).step(|| format!("reading {}", file.display()))?;
    // ForsimTool's files state no unit; their angles are degrees.
    table.in_degrees.get_or_insert(true);
    let prescribed =
        genu_kinematics::motion::coordinates_from_table(model, &table, &file.display().to_string())
            .step(|| format!("coordinates of {}", file.display()))?;
    let nc = model.coordinates.len();
    let columns: Vec<Vec<f64>> = (0..nc)
        .map(|c| {
            let x: Vec<f64> = prescribed.iter().map(|q| q[c]).collect();
            genu_io::signal::resample_linear(&table.time, &x, &times)
        })
        .collect();
    let n = times.len();
    let q: Vec<Vec<f64>> = (0..n)
        .map(|k| columns.iter().map(|c| c[k]).collect())
        .collect();
    let loads = match &case.settings.external_loads_file {
        Some(x) => external_loads(model, &case.inputs.join(x), &times)?,
        None => vec![Vec::new(); n],
    };
    Ok(TrialInput {
        name: case.name.clone(),
        times,
        qd: vec![vec![0.0; nc]; n],
        qdd: vec![vec![0.0; nc]; n],
        q,
        loads,
        muscle_inputs: Vec::new(),
    })
}

/// The loads of an OpenSim ExternalLoads file (in ground or in the body
/// they act on) at `times`.
pub(crate) fn external_loads(
    model: &Model,
    xml: &Path,
    times: &[f64],
) -> Result<Vec<Vec<genu_dynamics::ExternalLoad>>> {
    let (ext, data) = genu_io::opensim::read_applied_loads_with_data(xml)
        .step(|| format!("reading {}", xml.display()))?;
    let bound = genu_dynamics::bind_loads(model, &ext, data, xml)
        .step(|| format!("binding the loads of {}", xml.display()))?;
    Ok(genu_dynamics::loads_at(&bound, times))
}

/// One row of `rms.csv`.
#[derive(Debug, Clone, PartialEq)]
pub struct RmsRow {
    /// The case.
    pub case: String,
    /// A knee coordinate, a ligament group (`ACL`, ...) or `tf_contact`, `pf_contact`.
    pub quantity: String,
    /// deg, mm or N.
    pub unit: &'static str,
    /// Frames compared.
    pub frames: usize,
    /// RMS of predicted - reference over them.
    pub rms: f64,
    /// Mean of predicted - reference.
    pub mean_difference: f64,
    /// Largest magnitude of the reference over them.
    pub reference_peak: f64,
    /// The bound.
    pub bound: f64,
}

impl RmsRow {
    /// Whether the RMS is within the bound (false without compared frames).
    pub fn within(&self) -> bool {
        self.rms <= self.bound
    }
}

/// The anterior translation under a case's external load: a coordinate's
/// change from the last unloaded frame before the peak load to the peak.
#[derive(Debug, Clone, PartialEq)]
pub struct Translation {
    /// The case.
    pub case: String,
    /// `knee_tx_r` (the joint's translation) or `TF AP` (Grood-Suntay).
    pub measure: String,
    /// The two frames' times (s) and load magnitudes (N).
    pub from: (f64, f64),
    /// See `from`.
    pub to: (f64, f64),
    /// Predicted and reference change (m).
    pub predicted: f64,
    /// See `predicted`.
    pub reference: f64,
}

impl Translation {
    /// Whether the predicted change is within [`TRANSLATION_BOUND`] of the reference's.
    pub fn within(&self) -> bool {
        (self.predicted - self.reference).abs() <= TRANSLATION_BOUND
    }
}

/// One simulated case.
#[derive(Debug, Clone)]
pub struct CaseRun {
    /// The case.
    pub case: String,
    /// Frames solved, converged, compared.
    pub frames: usize,
    /// See `frames`.
    pub converged: usize,
    /// See `frames`.
    pub compared: usize,
    /// Compared frames that did not converge (never compared, counted).
    pub compared_unconverged: usize,
    /// Wall time of the solve (s).
    pub seconds: f64,
    /// Its rows of `rms.csv`.
    pub rms: Vec<RmsRow>,
    /// The translation under the load, when the case has one.
    pub translation: Vec<Translation>,
}

impl JamRequest {
    /// Every case of `data` on `model` with the reference's boundary
    /// conditions (no ablation), into `out`.
    pub fn new(data: PathBuf, model: PathBuf, out: PathBuf, fdk: FdkSettings) -> JamRequest {
        JamRequest {
            data,
            model,
            out,
            cases: CASES.iter().map(|c| c.to_string()).collect(),
            fdk,
            tone: None,
            no_gravity: false,
            no_dampers: false,
            max_isometric: false,
            opensim_wrap: false,
            millard: false,
            speeds: SpeedLimits::default(),
            criterion: None,
            no_reserves: false,
            reference_muscle_forces: false,
        }
    }
}

/// `genu validate jam`: the cases into the staged output folder, the
/// tables printed; returns the runs.
pub fn validate(req: &JamRequest) -> Result<Vec<CaseRun>> {
    let staged = Staged::begin(&req.out)?;
    let runs = simulate_request(req, staged.dir())?;
    let out = staged.commit()?;
    for r in &runs {
        say!(
            "{}: {} frames, {} converged, {} compared ({} of them unconverged), {:.1} s",
            r.case,
            r.frames,
            r.converged,
            r.compared,
            r.compared_unconverged,
            r.seconds
        );
    }
    print!("{}", rms_csv(runs.iter().flat_map(|r| &r.rms)));
    print!(
        "{}",
        translation_csv(runs.iter().flat_map(|r| &r.translation))
    );
    say!("wrote {}", out.display());
    Ok(runs)
}

/// The request's model and cases, checked and read, simulated into `out`
/// ([`simulate_all`]).
pub fn simulate_request(req: &JamRequest, out: &Path) -> Result<Vec<CaseRun>> {
    if !req.data.is_dir() {
        return Err(PipelineError::Input(format!(
            "no OpenSim-JAM data folder {} (give --data)",
            req.data.display()
        )));
    }
    for c in &req.cases {
        if !CASES.contains(&c.as_str()) {
            return Err(PipelineError::Input(format!(
                "unknown case '{c}' (expected one of {})",
                CASES.join(", ")
            )));
        }
    }
    let mut loaded = crate::models::load(Some(&req.model))?;
    if req.no_gravity {
        loaded.model.gravity = [0.0; 3];
    }
    let cases = req
        .cases
        .iter()
        .filter(|c| *c != crate::jam_walking::CASE)
        .map(|c| read_case(&req.data, c))
        .collect::<Result<Vec<_>>>()?;
    say!("model: {}", loaded.source);
    simulate_all(&loaded, &cases, out, req)
}

/// Simulates `cases` (and the walking case when `req.cases` names it)
/// into `out` and writes `rms.csv` and `translation.csv`.
pub fn simulate_all(
    loaded: &LoadedModel,
    cases: &[JamCase],
    out: &Path,
    req: &JamRequest,
) -> Result<Vec<CaseRun>> {
    std::fs::create_dir_all(out).map_err(crate::error::io("creating", out))?;
    let walking = req.cases.iter().any(|c| c == crate::jam_walking::CASE);
    let (forsim, walk) = req.fdk.pool()?.install(|| {
        rayon::join(
            || {
                cases
                    .par_iter()
                    .map(|c| simulate(loaded, c, out, req))
                    .collect::<Result<Vec<_>>>()
            },
            || {
                walking
                    .then(|| crate::jam_walking::simulate(loaded, out, req))
                    .transpose()
            },
        )
    });
    let mut runs = forsim?;
    runs.extend(walk?);
    let write = |name: &str, text: String| {
        let p = out.join(name);
        std::fs::write(&p, text).map_err(crate::error::io("writing", &p))
    };
    write("rms.csv", rms_csv(runs.iter().flat_map(|r| &r.rms)))?;
    write(
        "translation.csv",
        translation_csv(runs.iter().flat_map(|r| &r.translation)),
    )?;
    Ok(runs)
}

/// The converged frame results (None elsewhere).
pub(crate) fn converged(
    solved: &[std::result::Result<FrameResult, FdkError>],
) -> Vec<Option<&FrameResult>> {
    solved
        .iter()
        .map(|r| r.as_ref().ok().filter(|f| f.converged))
        .collect()
}

/// A case's frames solved in order with warm starts and the FDK's files
/// written (`genu run`'s per-trial outputs); returns the frames and the
/// solve's wall time (s).
pub(crate) fn solve_and_write(
    fdk: &genu_fdk::Fdk,
    model: &Model,
    input: &TrialInput,
    out: &Path,
) -> Result<(Vec<std::result::Result<FrameResult, FdkError>>, f64)> {
    let t0 = std::time::Instant::now();
    let solved = solve_trial(fdk, input, None, |_| {});
    let seconds = t0.elapsed().as_secs_f64();
    let limits = genu_fdk::checks::Limits::default();
    let flags = genu_fdk::checks::flag_frames(model, input, &solved, &limits);
    genu_fdk::output::write_trial(
        out,
        model,
        &fdk.bundle_names(),
        &fdk.site_names(),
        input,
        &solved,
        &flags,
        &limits,
    )
    .step(|| format!("writing the FDK results of {}", input.name))?;
    Ok((solved, seconds))
}

/// One case solved, its files written, compared.
fn simulate(loaded: &LoadedModel, case: &JamCase, out: &Path, req: &JamRequest) -> Result<CaseRun> {
    let model = &loaded.model;
    let mut options = req.fdk.options()?;
    // Nothing recruited: ForsimTool prescribes or locks every other coordinate.
    options.recruited = Some(Vec::new());
    options.tone = req.tone.unwrap_or(case.settings.constant_muscle_control);
    // ForsimTool integrates the model's dampers with everything else.
    options.coordinate_springs = !req.no_dampers;
    if req.opensim_wrap {
        options.wrap = genu_kinematics::wrap::WrapFidelity::OpenSim;
    }
    if req.max_isometric {
        options.strength = genu_muscle::StrengthModel::MaxIsometric;
    } else if req.millard {
        // The model's muscles: Millard2012EquilibriumMuscles with their
        // default curves, rigid tendons in ForsimTool's settings.
        options.strength = genu_muscle::StrengthModel::Millard2012;
    }
    let fdk = fdk_for(loaded, options)?;
    let mut input = trial_input(model, case)?;
    if let Some(f) = &case.settings.actuator_input_file {
        input.muscle_inputs = muscle_inputs(model, &case.inputs.join(f), &input.times)?;
    }
    let (solved, seconds) = solve_and_write(&fdk, model, &input, out)?;
    let bundles = fdk.bundle_names();
    let ok = converged(&solved);
    let predicted = Predicted::new(model, &bundles, &ok);
    predicted.write(out, case, model, &bundles)?;
    let knee = model
        .knee
        .as_ref()
        .ok_or_else(|| PipelineError::Input(format!("model {} has no knee", loaded.source)))?;
    let flexion = &model.coordinates[fdk.flexion_coordinate()].name;
    let secondary: Vec<(usize, usize, String)> = case
        .coordinates
        .header
        .iter()
        .enumerate()
        .filter_map(|(col, h)| {
            let name = coordinate_of(h)?;
            let c = model.coordinate(name)?;
            let joint = &model.coordinates[c].joint;
            (name != flexion
                && (*joint == knee.tibiofemoral_joint || *joint == knee.patellofemoral_joint))
                .then(|| (col, c, joint.clone()))
        })
        .collect();
    let quiet = quasi_static(case, &secondary, model, &req.speeds);
    let compared: Vec<usize> = (0..input.frames())
        .filter(|&k| quiet[k] && ok[k].is_some())
        .collect();
    let compared_unconverged = (0..input.frames())
        .filter(|&k| quiet[k] && ok[k].is_none())
        .count();
    let mut rms = Vec::new();
    let mut series = Vec::new();
    let mut row = |quantity: String, unit, pred: Vec<f64>, refv: Vec<f64>, bound: f64| {
        let s = Compared {
            quantity,
            unit,
            predicted: pred,
            reference: refv,
        };
        let r = s.rms_row(&case.name, &compared, bound);
        series.push(s);
        r
    };
    for (col, c, joint) in &secondary {
        let tf = *joint == knee.tibiofemoral_joint;
        let rotation = case.coordinates.header[*col].ends_with("_rad");
        let (scale, unit, bound) = match (rotation, tf) {
            (true, true) => (180.0 / std::f64::consts::PI, "deg", 1.0),
            (true, false) => (180.0 / std::f64::consts::PI, "deg", 2.0),
            (false, true) => (1e3, "mm", 0.5),
            (false, false) => (1e3, "mm", 1.0),
        };
        let refv: Vec<f64> = case
            .coordinates
            .rows
            .iter()
            .map(|r| r[*col] * scale)
            .collect();
        let pred: Vec<f64> = predicted.q.iter().map(|q| q[*c] * scale).collect();
        rms.push(row(
            model.coordinates[*c].name.clone(),
            unit,
            pred,
            refv,
            bound,
        ));
    }
    for (group, refv) in reference_groups(&case.forces) {
        let Some(pred) = predicted.group(model, &bundles, &group) else {
            continue;
        };
        let mut r = row(group, "N", pred, refv, 0.0);
        r.bound = (0.1 * r.reference_peak).max(5.0);
        rms.push(r);
    }
    for (pair, pred) in &predicted.contact {
        let Some(refv) = reference_contact(&case.forces, pair) else {
            continue;
        };
        let mut r = row(pair.clone(), "N", pred.clone(), refv, 0.0);
        r.bound = 0.05 * r.reference_peak;
        rms.push(r);
    }
    write_compared(out, &case.name, &input.times, &ok, &compared, &series)?;
    let translation = translations(model, case, &input, &predicted, knee);
    Ok(CaseRun {
        case: case.name.clone(),
        frames: input.frames(),
        converged: ok.iter().flatten().count(),
        compared: compared.len(),
        compared_unconverged,
        seconds,
        rms,
        translation,
    })
}

/// Per frame, the prescribed muscle inputs of a ForsimTool actuator input
/// file (columns `<muscle>_control`, `_activation` or `_force`; a control
/// taken as the activation), interpolated at `times`.
fn muscle_inputs(
    model: &Model,
    file: &Path,
    times: &[f64],
) -> Result<Vec<Vec<(usize, MuscleInput)>>> {
    let table = genu_io::opensim::read_sto(file).step(|| format!("reading {}", file.display()))?;
    let mut columns = Vec::new();
    for (i, label) in table.labels.iter().enumerate() {
        let parsed = [("_control", true), ("_activation", true), ("_force", false)]
            .iter()
            .find_map(|(suffix, activation)| label.strip_suffix(suffix).map(|m| (m, *activation)));
        let (muscle, activation) = parsed.ok_or_else(|| {
            PipelineError::Input(format!(
                "{}: column '{label}' is no <muscle>_control, _activation or _force",
                file.display()
            ))
        })?;
        let m = model
            .muscles
            .iter()
            .position(|x| x.name == muscle)
            .ok_or_else(|| {
                PipelineError::Input(format!(
                    "{}: column '{label}': the model has no muscle '{muscle}'",
                    file.display()
                ))
            })?;
        let x: Vec<f64> = table.rows.iter().map(|r| r[i]).collect();
        columns.push((
            m,
            activation,
            genu_io::signal::resample_linear(&table.time, &x, times),
        ));
    }
    Ok((0..times.len())
        .map(|k| {
            columns
                .iter()
                .map(|(m, activation, v)| {
                    // OpenSim's Millard muscle clamps its activation at
                    // the muscle's minimum_activation (0.01 on every muscle
                    // of the model): a control or activation of 0 still
                    // pulls with 1 %. A prescribed force replaces the muscle.
                    let input = if *activation {
                        MuscleInput::Activation(v[k].max(crate::jam_walking::MINIMUM_ACTIVATION))
                    } else {
                        MuscleInput::Force(v[k])
                    };
                    (*m, input)
                })
                .collect()
        })
        .collect())
}

/// Per frame, whether every secondary coordinate of the reference moves
/// slower than `limits` (central differences; one-sided at the ends).
fn quasi_static(
    case: &JamCase,
    secondary: &[(usize, usize, String)],
    model: &Model,
    limits: &SpeedLimits,
) -> Vec<bool> {
    let t = case.coordinates.times();
    let rows = &case.coordinates.rows;
    let n = t.len();
    (0..n)
        .map(|k| {
            let (a, b) = (k.saturating_sub(1), (k + 1).min(n - 1));
            let dt = t[b] - t[a];
            dt > 0.0
                && secondary.iter().all(|(col, c, _)| {
                    let speed = (rows[b][*col] - rows[a][*col]).abs() / dt;
                    let limit = match model.coordinates[*c].motion {
                        genu_model::MotionType::Rotational => limits.rotation,
                        _ => limits.translation,
                    };
                    speed < limit
                })
        })
        .collect()
}

/// genu's predicted time series of a case (NaN at unconverged frames).
struct Predicted {
    /// Every model coordinate per frame.
    q: Vec<Vec<f64>>,
    /// Bundle forces per frame, in the FDK knee's order.
    bundles: Vec<Vec<f64>>,
    /// The rigid patellar tendon's tension per frame.
    tendon: Vec<f64>,
    /// Per model contact pair, the magnitude of its sites' summed force.
    contact: Vec<(String, Vec<f64>)>,
    /// The Grood-Suntay TF AP per frame (m).
    tf_ap: Vec<f64>,
}

impl Predicted {
    fn new(model: &Model, bundles: &[String], ok: &[Option<&FrameResult>]) -> Predicted {
        let nan = f64::NAN;
        let nc = model.coordinates.len();
        let pick = |f: &dyn Fn(&FrameResult) -> f64| -> Vec<f64> {
            ok.iter().map(|r| r.map_or(nan, f)).collect()
        };
        let contact = model
            .contact_pairs
            .iter()
            .map(|p| {
                let sites = p.site_names();
                let magnitude = pick(&|f: &FrameResult| {
                    f.sites
                        .iter()
                        .filter(|s| sites.contains(&s.name))
                        .map(|s| s.force)
                        .reduce(|a, b| a + b)
                        .map_or(0.0, |f| f.norm())
                });
                (p.name.clone(), magnitude)
            })
            .collect();
        Predicted {
            q: ok
                .iter()
                .map(|r| r.map_or_else(|| vec![nan; nc], |f| f.q.clone()))
                .collect(),
            bundles: ok
                .iter()
                .map(|r| r.map_or_else(|| vec![nan; bundles.len()], |f| f.bundle_forces.clone()))
                .collect(),
            tendon: pick(&|f| f.tendon_force),
            contact,
            tf_ap: pick(&|f| f.measures.tf.ap),
        }
    }

    /// A ligament group's force per frame: its bundles' sum; for a group
    /// the FDK knee holds as its rigid patellar tendon (model ligaments
    /// that are no FDK bundle), the tendon's tension; None for a group the
    /// model lacks.
    fn group(&self, model: &Model, bundles: &[String], group: &str) -> Option<Vec<f64>> {
        let of: Vec<usize> = (0..bundles.len())
            .filter(|&b| genu_passive::group_of(&bundles[b]) == group)
            .collect();
        if !of.is_empty() {
            return Some(
                self.bundles
                    .iter()
                    .map(|f| of.iter().map(|&b| f[b]).sum())
                    .collect(),
            );
        }
        model
            .ligaments
            .iter()
            .any(|l| genu_passive::group_of(&l.name) == group)
            .then(|| self.tendon.clone())
    }

    /// `<case>_knee_coordinates.csv` (the reference's columns, rad and m)
    /// and `<case>_ligament_contact_forces.csv` (bundles, tendon, contact
    /// pairs, N), each with the reference's time column and `converged`.
    fn write(&self, out: &Path, case: &JamCase, model: &Model, bundles: &[String]) -> Result<()> {
        let times = case.coordinates.times();
        let converged: Vec<f64> = self
            .tf_ap
            .iter()
            .map(|x| f64::from(u8::from(x.is_finite())))
            .collect();
        let write = |file: String, header: Vec<String>, value: &dyn Fn(usize, usize) -> f64| {
            let rows: Vec<Vec<f64>> = (0..times.len())
                .map(|k| {
                    let mut row = vec![times[k]];
                    row.extend((1..header.len() - 1).map(|i| value(k, i)));
                    row.push(converged[k]);
                    row
                })
                .collect();
            let p = out.join(file);
            let h: Vec<&str> = header.iter().map(String::as_str).collect();
            genu_io::csv::write_csv(&p, &h, &rows).step(|| format!("writing {}", p.display()))
        };
        // The reference's coordinate columns that name model coordinates.
        let cols: Vec<(String, usize)> = case
            .coordinates
            .header
            .iter()
            .filter_map(|h| {
                let name = coordinate_of(h)?;
                Some((h.clone(), model.coordinate(name)?))
            })
            .collect();
        let mut header = vec!["time".to_string()];
        header.extend(cols.iter().map(|c| c.0.clone()));
        header.push("converged".into());
        write(
            format!("{}_knee_coordinates.csv", case.name),
            header,
            &|k, i| self.q[k][cols[i - 1].1],
        )?;
        let nb = bundles.len();
        let mut header = vec!["time".to_string()];
        header.extend(bundles.iter().map(|b| format!("{b}_N")));
        header.push("patellar_tendon_N".into());
        header.extend(self.contact.iter().map(|(p, _)| format!("{p}_force_N")));
        header.push("converged".into());
        write(
            format!("{}_ligament_contact_forces.csv", case.name),
            header,
            &|k, i| match i - 1 {
                b if b < nb => self.bundles[k][b],
                b if b == nb => self.tendon[k],
                b => self.contact[b - nb - 1].1[k],
            },
        )
    }
}

/// The reference's ligament groups (by bundle name, `<bundle>_N` columns)
/// and their summed force per frame, in the file's order.
fn reference_groups(forces: &Table) -> Vec<(String, Vec<f64>)> {
    let mut out: Vec<(String, Vec<f64>)> = Vec::new();
    for (i, h) in forces.header.iter().enumerate() {
        let Some(bundle) = h.strip_suffix("_N") else {
            continue;
        };
        let group = genu_passive::group_of(bundle);
        let values = forces.rows.iter().map(|r| r[i]);
        match out.iter_mut().find(|(g, _)| *g == group) {
            Some((_, sum)) => sum.iter_mut().zip(values).for_each(|(s, v)| *s += v),
            None => out.push((group, values.collect())),
        }
    }
    out
}

/// The magnitude of a contact pair's casting-mesh total force per frame.
fn reference_contact(forces: &Table, pair: &str) -> Option<Vec<f64>> {
    let axis = |a: &str| forces.column(&format!("{pair}.casting.total.contact_force_{a}"));
    let (x, y, z) = (axis("x")?, axis("y")?, axis("z")?);
    Some(
        (0..x.len())
            .map(|k| (x[k] * x[k] + y[k] * y[k] + z[k] * z[k]).sqrt())
            .collect(),
    )
}

/// The anterior translation under the load: knee_tx_r's change and the
/// Grood-Suntay TF AP's (the reference's from its coordinates placed in the
/// model), from the last unloaded frame before the peak load to the peak.
fn translations(
    model: &Model,
    case: &JamCase,
    input: &TrialInput,
    predicted: &Predicted,
    knee: &genu_model::Knee,
) -> Vec<Translation> {
    let load: Vec<f64> = input
        .loads
        .iter()
        .map(|l| l.iter().map(|x| x.force.norm()).sum())
        .collect();
    let Some(to) = (0..load.len()).max_by(|&a, &b| load[a].total_cmp(&load[b])) else {
        return Vec::new();
    };
    let Some(from) = (0..to).rev().find(|&k| load[k] == 0.0) else {
        return Vec::new();
    };
    if load[to] == 0.0 {
        return Vec::new();
    }
    let tx = "knee_tx_r";
    let (Some(c), Some(col)) = (
        model.coordinate(tx),
        case.coordinates.column(&format!("{tx}_m")),
    ) else {
        return Vec::new();
    };
    // The reference's Grood-Suntay AP: its coordinates in genu's model.
    let reference_ap = |k: usize| {
        let mut q = model.default_coordinates();
        for (i, h) in case.coordinates.header.iter().enumerate() {
            let name = coordinate_of(h);
            if let Some(c) = name.and_then(|n| model.coordinate(n)) {
                q[c] = case.coordinates.rows[k][i];
            }
        }
        let mut poses = Poses::new(model);
        forward_kinematics(model, &q, &mut poses);
        genu_kinematics::measures::clinical_measures(knee, &poses)
            .tf
            .ap
    };
    let t = &input.times;
    let entry = |measure: &str, predicted: f64, reference: f64| Translation {
        case: case.name.clone(),
        measure: measure.to_string(),
        from: (t[from], load[from]),
        to: (t[to], load[to]),
        predicted,
        reference,
    };
    vec![
        entry(
            tx,
            predicted.q[to][c] - predicted.q[from][c],
            col[to] - col[from],
        ),
        entry(
            "TF AP",
            predicted.tf_ap[to] - predicted.tf_ap[from],
            reference_ap(to) - reference_ap(from),
        ),
    ]
}

/// A predicted quantity and the reference's, per frame, in the unit of
/// the tables (NaN at unconverged frames).
#[derive(Debug, Clone)]
pub(crate) struct Compared {
    /// A coordinate, ligament group, contact pair or muscle.
    pub quantity: String,
    /// deg, mm, N or % F_max.
    pub unit: &'static str,
    /// genu's value per frame.
    pub predicted: Vec<f64>,
    /// The reference's.
    pub reference: Vec<f64>,
}

impl Compared {
    /// The row of `rms.csv` over the `compared` frames.
    pub fn rms_row(&self, case: &str, compared: &[usize], bound: f64) -> RmsRow {
        let d: Vec<f64> = compared
            .iter()
            .map(|&k| self.predicted[k] - self.reference[k])
            .collect();
        // No compared frame: NaN, never a zero that passes its bound.
        let n = if d.is_empty() {
            f64::NAN
        } else {
            d.len() as f64
        };
        RmsRow {
            case: case.to_string(),
            quantity: self.quantity.clone(),
            unit: self.unit,
            frames: d.len(),
            rms: (d.iter().map(|x| x * x).sum::<f64>() / n).sqrt(),
            mean_difference: d.iter().sum::<f64>() / n,
            reference_peak: compared
                .iter()
                .map(|&k| self.reference[k].abs())
                .fold(0.0, f64::max),
            bound,
        }
    }
}

/// `<case>_compared.csv`: time, `converged` and `compared` (0 or 1) and
/// per quantity `<quantity>_<unit>_predicted` and `_reference` (units as
/// in `rms.csv`, `%` for % F_max).
pub(crate) fn write_compared(
    out: &Path,
    case: &str,
    times: &[f64],
    converged: &[Option<&FrameResult>],
    compared: &[usize],
    series: &[Compared],
) -> Result<()> {
    let mut header = vec!["time".to_string(), "converged".into(), "compared".into()];
    for s in series {
        let unit = s.unit.split_whitespace().next().unwrap_or(s.unit);
        for side in ["predicted", "reference"] {
            header.push(format!("{}_{unit}_{side}", s.quantity));
        }
    }
    let rows: Vec<Vec<f64>> = (0..times.len())
        .map(|k| {
            let mut row = vec![
                times[k],
                f64::from(u8::from(converged[k].is_some())),
                f64::from(u8::from(compared.contains(&k))),
            ];
            for s in series {
                row.push(s.predicted[k]);
                row.push(s.reference[k]);
            }
            row
        })
        .collect();
    let p = out.join(format!("{case}{}", genu_report::jam::COMPARED_SUFFIX));
    let h: Vec<&str> = header.iter().map(String::as_str).collect();
    genu_io::csv::write_csv(&p, &h, &rows).step(|| format!("writing {}", p.display()))
}

/// `rms.csv`: one row per case and quantity.
pub fn rms_csv<'a>(rows: impl IntoIterator<Item = &'a RmsRow>) -> String {
    let mut s =
        String::from("case,quantity,unit,frames,rms,mean_difference,reference_peak,bound,within\n");
    for r in rows {
        s.push_str(&format!(
            "{},{},{},{},{:.3},{:+.3},{:.3},{:.3},{}\n",
            r.case,
            r.quantity,
            r.unit,
            r.frames,
            r.rms,
            r.mean_difference,
            r.reference_peak,
            r.bound,
            r.within()
        ));
    }
    s
}

/// `translation.csv`: the anterior translation under the load (mm).
pub fn translation_csv<'a>(rows: impl IntoIterator<Item = &'a Translation>) -> String {
    let mut s = String::from(
        "case,measure,from_time_s,from_load_n,to_time_s,to_load_n,predicted_mm,reference_mm,difference_mm,bound_mm,within\n",
    );
    for r in rows {
        s.push_str(&format!(
            "{},{},{:.2},{:.1},{:.2},{:.1},{:.3},{:.3},{:+.3},{:.1},{}\n",
            r.case,
            r.measure,
            r.from.0,
            r.from.1,
            r.to.0,
            r.to.1,
            r.predicted * 1e3,
            r.reference * 1e3,
            (r.predicted - r.reference) * 1e3,
            TRANSLATION_BOUND * 1e3,
            r.within()
        ));
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    fn fixture(case: &str) -> PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../..")
            .join(DEFAULT_DATA)
            .join(case)
            .join("inputs/forsim_settings.xml")
    }

    /// The shipped settings as run; a setting genu cannot honour is an
    /// error naming it.
    #[test]
    fn settings_are_read_and_unsupported_ones_refused() {
        let s = read_settings(&fixture("anterior_laxity")).expect("settings");
        assert_eq!(s.constant_muscle_control, 0.02);
        assert_eq!(s.prescribed_coordinates_file, "prescribed_coordinates.sto");
        assert_eq!(s.external_loads_file.as_deref(), Some("external_loads.xml"));
        assert_eq!(s.actuator_input_file, None);
        let s = read_settings(&fixture("isometric_extension")).expect("settings");
        assert_eq!(
            s.actuator_input_file.as_deref(),
            Some("./muscle_inputs.sto")
        );
        assert_eq!(s.external_loads_file, None);
        let xml = std::fs::read_to_string(fixture("passive_flexion")).unwrap();
        let bad = xml.replace(
            "<ignore_tendon_compliance>true",
            "<ignore_tendon_compliance>false",
        );
        let path =
            std::env::temp_dir().join(format!("genu_jam_settings_{}.xml", std::process::id()));
        std::fs::write(&path, bad).unwrap();
        let e = read_settings(&path).unwrap_err().to_string();
        std::fs::remove_file(&path).ok();
        assert!(e.contains("ignore_tendon_compliance"), "{e}");
    }
}
