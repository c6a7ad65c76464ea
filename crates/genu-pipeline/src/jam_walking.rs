//! The fourth case of `genu validate jam`: OpenSim-JAM's COMAK on the
//! Lenhart subject's overground walk (docs/method.md section 8.1), solved
//! by genu's FDK with COMAK's criterion.
//!
//! From `walking_comak/inputs/comak_settings.xml` and the files it names:
//! - the driven motion: COMAK's inverse kinematics output
//!   (`coordinates_file`, degrees), low-passed at its
//!   `lowpass_filter_frequency` (genu's zero-lag Butterworth) and
//!   differentiated, at the frames `start_time`, `start_time +
//!   time_step`, ... `stop_time`; the knee's secondary coordinates in it
//!   (coupled to flexion by COMAK's inverse kinematics) are replaced by
//!   FDK's;
//! - every muscle at least at the model's minimum activation
//!   ([`MINIMUM_ACTIVATION`]);
//! - the muscles recruited for the `primary_coordinates` only (every
//!   other coordinate is prescribed, as in COMAK), quasi-static in the
//!   knee's secondary coordinates (COMAK's observed secondary accelerations
//!   are zero too), with [`Criterion::Comak`] (COMAK's activation
//!   exponent 2 on each muscle's volume normalised by the largest, its
//!   cost function weights 1: an empty `COMAKCostFunctionParameterSet`,
//!   `contact_energy_weight` 0);
//! - the reserve actuators of `force_set_file` on the primary coordinates
//!   (coordinate actuators with their optimal forces). Those on prescribed
//!   coordinates carry nothing in COMAK; those on the secondary
//!   coordinates have no place in genu's FDK, whose equilibrium there is
//!   exact (COMAK's carry at most 2.3 N in this trial, `walking_force.sto`);
//! - the ExternalLoads of `external_loads_file` (the trial's ground
//!   reactions, unfiltered as its settings state).
//!
//! COMAK's frame-to-frame damping of the secondary coordinates
//! (`comak_damping`, `max_change`) has no counterpart: every frame is
//! solved to equilibrium.
//!
//! Compared against `walking_comak/results`: every secondary knee
//! coordinate of `walking_values.sto` (degrees and metres) and every model
//! muscle's force of `walking_force.sto` (`/forceset/<muscle>`, RMS in % of
//! its F_max), over the frames COMAK solved (the file's rows) that
//! converged.

use std::path::{Path, PathBuf};

use genu_fdk::trial::TrialInput;
use genu_fdk::ReserveActuator;
use genu_kinematics::motion::coordinates_from_table;
use genu_model::{Model, MotionType};
use genu_recruitment::Criterion;

use crate::jam::{solve_and_write, write_compared, CaseRun, Compared, JamRequest, RmsRow};
use crate::jobs::fdk_for;
use crate::models::LoadedModel;
use crate::{PipelineError, Result, ResultExt};

/// The case's folder name.
pub const CASE: &str = "walking_comak";

/// The bounds for the walking case: TF rotations (deg), TF
/// translations (mm), PF rotations (deg), PF translations (mm), muscle
/// forces (% of F_max RMS).
pub const BOUNDS: WalkingBounds = WalkingBounds {
    tf_rotation: 2.0,
    tf_translation: 1.0,
    pf_rotation: 3.0,
    pf_translation: 2.0,
    muscle: 5.0,
};

/// See [`BOUNDS`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WalkingBounds {
    /// deg RMS.
    pub tf_rotation: f64,
    /// mm RMS.
    pub tf_translation: f64,
    /// deg RMS.
    pub pf_rotation: f64,
    /// mm RMS.
    pub pf_translation: f64,
    /// % of F_max RMS.
    pub muscle: f64,
}

/// The muscles' minimum activation in the reference: the Lenhart model
/// file gives every muscle (Millard2012EquilibriumMuscle) a
/// minimum_activation of 0.01, which genu's model format does not carry,
/// and COMAK's activations never fall below it (walking_activation.sto:
/// smallest 0.0100). genu holds it as muscle tone in the walk
/// ([`genu_fdk::FdkOptions::tone`]: the recruited activation comes on top
/// of it and only that part is in the criterion), and as the floor of the
/// ForsimTool cases' prescribed activations and controls.
pub const MINIMUM_ACTIVATION: f64 = 0.01;

/// COMAK's muscle: force = activation x max isometric force, with neither
/// the force-length-velocity relation nor the passive fibre force (its
/// optimal force is the muscle's max_isometric_force; walking_force.sto's
/// smallest forces are exactly 0.01 F_max).
pub const COMAK_STRENGTH: genu_muscle::StrengthModel = genu_muscle::StrengthModel::MaxIsometric;

/// What genu takes from `comak_settings.xml`.
#[derive(Debug, Clone, PartialEq)]
pub struct ComakSettings {
    /// The inverse kinematics output, relative to the settings.
    pub coordinates_file: String,
    /// The ExternalLoads XML, relative to the settings.
    pub external_loads_file: String,
    /// The reserve actuators' ForceSet, relative to the settings.
    pub force_set_file: Option<String>,
    /// First and last frame (s) and the step between frames.
    pub start_time: f64,
    /// See `start_time`.
    pub stop_time: f64,
    /// See `start_time`.
    pub time_step: f64,
    /// Low-pass cut-off of the input kinematics (Hz); None: unfiltered.
    pub lowpass_hz: Option<f64>,
    /// The primary coordinates, by name (the last part of their paths).
    pub primary: Vec<String>,
}

/// Reads COMAK's settings; settings genu cannot honour (cost function
/// weights, a contact energy term, a replaced force set) are an error
/// naming them.
pub fn read_settings(path: &Path) -> Result<ComakSettings> {
    let text = std::fs::read_to_string(path).map_err(crate::error::io("reading", path))?;
    let bad = |what: String| PipelineError::Input(format!("{}: {what}", path.display()));
    let root = genu_model::xml::parse(&text)
        .map_err(|e| bad(format!("line {}: {}", e.line, e.message)))?;
    let tool = root
        .child("COMAKTool")
        .ok_or_else(|| bad("no COMAKTool element".into()))?;
    let tag = |name: &str| {
        tool.child_text(name)
            .filter(|t| !t.is_empty())
            .map(str::to_string)
    };
    let need = |name: &str| tag(name).ok_or_else(|| bad(format!("no {name}")));
    let number = |name: &str| -> Result<f64> {
        let t = need(name)?;
        t.parse()
            .ok()
            .filter(|x: &f64| x.is_finite())
            .ok_or_else(|| bad(format!("{name} '{t}' is not a number")))
    };
    if tool
        .child("COMAKCostFunctionParameterSet")
        .is_some_and(|s| !s.objects().is_empty())
    {
        return Err(bad(
            "COMAKCostFunctionParameterSet has weights: genu's COMAK criterion weighs each muscle by its normalised volume alone".into(),
        ));
    }
    if let Some(w) = tag("contact_energy_weight").filter(|w| w.parse::<f64>() != Ok(0.0)) {
        return Err(bad(format!(
            "contact_energy_weight {w}: genu's criterion has no contact energy term"
        )));
    }
    if tag("replace_force_set").as_deref() == Some("true") {
        return Err(bad(
            "replace_force_set is true: genu keeps the model's muscles".into(),
        ));
    }
    let (start_time, stop_time, time_step) = (
        number("start_time")?,
        number("stop_time")?,
        number("time_step")?,
    );
    if !(time_step > 0.0 && stop_time >= start_time) {
        return Err(bad(format!(
            "start_time {start_time}, stop_time {stop_time}, time_step {time_step}: expected a positive step and start <= stop"
        )));
    }
    let lowpass = number("lowpass_filter_frequency")?;
    let primary: Vec<String> = need("primary_coordinates")?
        .split_whitespace()
        .map(|p| p.rsplit('/').next().unwrap_or(p).to_string())
        .collect();
    Ok(ComakSettings {
        coordinates_file: need("coordinates_file")?,
        external_loads_file: need("external_loads_file")?,
        force_set_file: tag("force_set_file"),
        start_time,
        stop_time,
        time_step,
        lowpass_hz: (lowpass > 0.0).then_some(lowpass),
        primary,
    })
}

/// The coordinate actuators of an OpenSim ForceSet file on the `keep`
/// coordinates (name and optimal force), in the file's order.
pub fn reserves(path: &Path, keep: &[String]) -> Result<Vec<ReserveActuator>> {
    let text = std::fs::read_to_string(path).map_err(crate::error::io("reading", path))?;
    let bad = |what: String| PipelineError::Input(format!("{}: {what}", path.display()));
    let root = genu_model::xml::parse(&text)
        .map_err(|e| bad(format!("line {}: {}", e.line, e.message)))?;
    let set = root
        .child("ForceSet")
        .ok_or_else(|| bad("no ForceSet element".into()))?;
    let mut out = Vec::new();
    for a in set
        .objects()
        .iter()
        .filter(|e| e.tag == "CoordinateActuator")
    {
        let coordinate = a
            .child_text("coordinate")
            .ok_or_else(|| bad(format!("{}: no coordinate", a.label())))?;
        if !keep.iter().any(|k| k == coordinate) {
            continue;
        }
        let force = a.child_text("optimal_force").unwrap_or("1");
        let optimal_force = force
            .parse()
            .map_err(|_| bad(format!("{}: optimal_force '{force}'", a.label())))?;
        out.push(ReserveActuator {
            coordinate: coordinate.to_string(),
            optimal_force,
        });
    }
    Ok(out)
}

/// The case's inputs folder.
fn inputs(data: &Path) -> PathBuf {
    data.join(CASE).join("inputs")
}

/// The driven motion and loads at COMAK's frames.
pub fn trial_input(model: &Model, settings: &ComakSettings, inputs: &Path) -> Result<TrialInput> {
    let file = inputs.join(&settings.coordinates_file);
    let what = || format!("reading {}", file.display());
    let table = genu_io::opensim::read_sto(&file).step(what)?;
    let q = coordinates_from_table(model, &table, &file.display().to_string()).step(what)?;
    let t = &table.time;
    let rate = match (t.first(), t.last()) {
        (Some(a), Some(b)) if t.len() > 2 && b > a => (t.len() - 1) as f64 / (b - a),
        _ => {
            return Err(PipelineError::Input(format!(
                "{}: too few rows for derivatives",
                file.display()
            )))
        }
    };
    if let Some(w) = t
        .windows(2)
        .position(|w| ((w[1] - w[0]) * rate - 1.0).abs() > 1e-3)
    {
        return Err(PipelineError::Input(format!(
            "{}: row {} breaks the uniform sampling at {:.4} s",
            file.display(),
            w + 2,
            t[w + 1]
        )));
    }
    let steps = ((settings.stop_time - settings.start_time) / settings.time_step + 1e-6).floor();
    let times: Vec<f64> = (0..=steps as usize)
        .map(|k| settings.start_time + k as f64 * settings.time_step)
        .collect();
    if times.first() < t.first() || times.last() > t.last() {
        return Err(PipelineError::Input(format!(
            "{}: its rows ({:.3}-{:.3} s) do not cover {:.3}-{:.3} s",
            file.display(),
            t[0],
            t[t.len() - 1],
            settings.start_time,
            settings.stop_time
        )));
    }
    let nc = model.coordinates.len();
    let (mut q_at, mut qd_at, mut qdd_at) = (
        vec![vec![0.0; nc]; times.len()],
        vec![vec![0.0; nc]; times.len()],
        vec![vec![0.0; nc]; times.len()],
    );
    for c in 0..nc {
        let x: Vec<f64> = q.iter().map(|row| row[c]).collect();
        let d = match settings.lowpass_hz {
            Some(f) => genu_io::signal::smoothed_derivatives(&x, rate, f)
                .step(|| format!("filtering {}", file.display()))?,
            None => {
                let velocity = genu_io::signal::derivative(&x, rate);
                let acceleration = genu_io::signal::derivative(&velocity, rate);
                genu_io::signal::Derivatives {
                    value: x,
                    velocity,
                    acceleration,
                }
            }
        };
        for (into, from) in [
            (&mut q_at, &d.value),
            (&mut qd_at, &d.velocity),
            (&mut qdd_at, &d.acceleration),
        ] {
            for (k, v) in genu_io::signal::resample_linear(t, from, &times)
                .into_iter()
                .enumerate()
            {
                into[k][c] = v;
            }
        }
    }
    let loads =
        crate::jam::external_loads(model, &inputs.join(&settings.external_loads_file), &times)?;
    Ok(TrialInput {
        name: CASE.to_string(),
        times,
        q: q_at,
        qd: qd_at,
        qdd: qdd_at,
        loads,
        muscle_inputs: Vec::new(),
    })
}

/// A table of COMAK's results at the frames of `times` (every row's time
/// within 1e-6 s of a frame's), by column label.
struct Results {
    table: genu_io::opensim::Table,
    /// Per frame, the table's row.
    rows: Vec<usize>,
}

impl Results {
    fn read(path: &Path, times: &[f64]) -> Result<Results> {
        let table =
            genu_io::opensim::read_sto(path).step(|| format!("reading {}", path.display()))?;
        let rows = table
            .time
            .iter()
            .map(|t| {
                times
                    .iter()
                    .position(|x| (x - t).abs() < 1e-6)
                    .ok_or_else(|| {
                        PipelineError::Input(format!(
                            "{}: time {t} is no frame of the settings",
                            path.display()
                        ))
                    })
            })
            .collect::<Result<Vec<_>>>()?;
        Ok(Results { table, rows })
    }

    /// A column at every frame (NaN where the table has no row).
    fn column(&self, label: &str, frames: usize) -> Option<Vec<f64>> {
        let i = self.table.labels.iter().position(|l| l == label)?;
        let mut v = vec![f64::NAN; frames];
        for (r, &k) in self.rows.iter().enumerate() {
            v[k] = self.table.rows[r][i];
        }
        Some(v)
    }
}

/// The walking case solved into `out`, compared with COMAK's results.
pub fn simulate(loaded: &LoadedModel, out: &Path, req: &JamRequest) -> Result<CaseRun> {
    let model = &loaded.model;
    let dir = inputs(&req.data);
    let settings = read_settings(&dir.join("comak_settings.xml"))?;
    let mut options = req.fdk.options()?;
    options.criterion = req.criterion.unwrap_or(Criterion::Comak);
    options.recruited = Some(settings.primary.clone());
    options.tone = req.tone.unwrap_or(MINIMUM_ACTIVATION);
    options.strength = COMAK_STRENGTH;
    // COMAK sets the secondary speeds from the previous frame, so the
    // model's dampers act.
    options.coordinate_springs = !req.no_dampers;
    if req.opensim_wrap {
        options.wrap = genu_kinematics::wrap::WrapFidelity::OpenSim;
    }
    options.reserves = match (&settings.force_set_file, req.no_reserves) {
        (Some(f), false) => reserves(&dir.join(f), &settings.primary)?,
        _ => Vec::new(),
    };
    let mut input = trial_input(model, &settings, &dir)?;
    let n = input.frames();
    let results = req.data.join(CASE).join("results");
    let values = Results::read(&results.join("walking_values.sto"), &input.times)?;
    let forces = Results::read(&results.join("walking_force.sto"), &input.times)?;
    let reference_force =
        |m: usize| forces.column(&format!("/forceset/{}", model.muscles[m].name), n);
    if req.reference_muscle_forces {
        // Ablation: COMAK's muscle forces prescribed, nothing recruited,
        // so that the knee's equilibrium alone is compared.
        options.recruited = Some(Vec::new());
        options.reserves.clear();
        let given: Vec<(usize, Vec<f64>)> = (0..model.muscles.len())
            .filter_map(|m| Some((m, reference_force(m)?)))
            .collect();
        input.muscle_inputs = (0..n)
            .map(|k| {
                given
                    .iter()
                    .filter(|(_, f)| f[k].is_finite())
                    .map(|(m, f)| (*m, genu_fdk::MuscleInput::Force(f[k])))
                    .collect()
            })
            .collect();
    }
    let fdk = fdk_for(loaded, options)?;
    let (solved, seconds) = solve_and_write(&fdk, model, &input, out)?;
    let ok = crate::jam::converged(&solved);
    let solved_by_reference: Vec<bool> = (0..n).map(|k| values.rows.contains(&k)).collect();
    let compared: Vec<usize> = (0..n)
        .filter(|&k| solved_by_reference[k] && ok[k].is_some())
        .collect();
    let knee = model
        .knee
        .as_ref()
        .ok_or_else(|| PipelineError::Input(format!("model {} has no knee", loaded.source)))?;
    let flexion = fdk.flexion_coordinate();
    let degrees = values.table.in_degrees.unwrap_or(false);
    let mut series = Vec::new();
    let mut rows: Vec<RmsRow> = Vec::new();
    for (c, coord) in model.coordinates.iter().enumerate() {
        let tf = coord.joint == knee.tibiofemoral_joint;
        if c == flexion || !(tf || coord.joint == knee.patellofemoral_joint) {
            continue;
        }
        let Some(reference) = values.column(&coord.name, n) else {
            continue;
        };
        let rotation = coord.motion == MotionType::Rotational;
        let (to_unit, from_file, unit, bound) = match (rotation, tf) {
            (true, true) => (180.0 / std::f64::consts::PI, 1.0, "deg", BOUNDS.tf_rotation),
            (true, false) => (180.0 / std::f64::consts::PI, 1.0, "deg", BOUNDS.pf_rotation),
            (false, true) => (1e3, 1e3, "mm", BOUNDS.tf_translation),
            (false, false) => (1e3, 1e3, "mm", BOUNDS.pf_translation),
        };
        // The file's angles in degrees when it says so, else radians.
        let file_scale = if rotation && !degrees {
            to_unit
        } else {
            from_file
        };
        let s = Compared {
            quantity: coord.name.clone(),
            unit,
            predicted: ok
                .iter()
                .map(|r| r.map_or(f64::NAN, |f| f.q[c] * to_unit))
                .collect(),
            reference: reference.iter().map(|x| x * file_scale).collect(),
        };
        rows.push(s.rms_row(CASE, &compared, bound));
        series.push(s);
    }
    for (m, muscle) in model.muscles.iter().enumerate() {
        let Some(reference) = reference_force(m) else {
            continue;
        };
        let percent = 100.0 / muscle.max_isometric_force;
        let s = Compared {
            quantity: muscle.name.clone(),
            unit: "% F_max",
            predicted: ok
                .iter()
                .map(|r| r.map_or(f64::NAN, |f| f.muscle_forces[m] * percent))
                .collect(),
            reference: reference.iter().map(|x| x * percent).collect(),
        };
        rows.push(s.rms_row(CASE, &compared, BOUNDS.muscle));
        series.push(s);
    }
    write_compared(out, CASE, &input.times, &ok, &compared, &series)?;
    Ok(CaseRun {
        case: CASE.to_string(),
        frames: n,
        converged: ok.iter().flatten().count(),
        compared: compared.len(),
        compared_unconverged: (0..n)
            .filter(|&k| solved_by_reference[k] && ok[k].is_none())
            .count(),
        seconds,
        rms: rows,
        translation: Vec::new(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn settings_file() -> PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../..")
            .join(crate::jam::DEFAULT_DATA)
            .join(CASE)
            .join("inputs/comak_settings.xml")
    }

    /// The shipped settings as run; cost function weights, which genu's
    /// criterion does not have, are an error naming them.
    #[test]
    fn settings_and_reserves_are_read_and_weights_refused() {
        let s = read_settings(&settings_file()).expect("settings");
        assert_eq!(
            s.primary,
            [
                "hip_flex_r",
                "hip_add_r",
                "hip_rot_r",
                "knee_flex_r",
                "ankle_flex_r"
            ]
        );
        assert_eq!((s.start_time, s.stop_time, s.time_step), (1.21, 2.32, 0.01));
        assert_eq!(s.lowpass_hz, Some(6.0));
        let dir = settings_file().parent().unwrap().to_path_buf();
        let r = reserves(&dir.join(s.force_set_file.unwrap()), &s.primary).expect("reserves");
        let names: Vec<&str> = r.iter().map(|r| r.coordinate.as_str()).collect();
        assert_eq!(
            names,
            [
                "hip_flex_r",
                "hip_add_r",
                "hip_rot_r",
                "knee_flex_r",
                "ankle_flex_r"
            ]
        );
        assert!(r.iter().all(|r| r.optimal_force == 1.0));
        let xml = std::fs::read_to_string(settings_file()).unwrap();
        let weighted = xml.replace(
            "<COMAKCostFunctionParameterSet>\n    <objects />",
            "<COMAKCostFunctionParameterSet>\n    <objects><COMAKCostFunctionParameter name=\"w\"><weight>2</weight></COMAKCostFunctionParameter></objects>",
        );
        assert_ne!(weighted, xml);
        let path =
            std::env::temp_dir().join(format!("genu_comak_settings_{}.xml", std::process::id()));
        std::fs::write(&path, weighted).unwrap();
        let e = read_settings(&path).unwrap_err().to_string();
        std::fs::remove_file(&path).ok();
        assert!(e.contains("COMAKCostFunctionParameterSet"), "{e}");
    }
}
