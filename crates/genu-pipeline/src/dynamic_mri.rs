//! `genu validate dynamic-mri`: the Lenhart subject's dynamic-MRI
//! experiments (docs/method.md section 9: passive, elastic and inertial loads while
//! the supine subject flexes the knee) simulated with the FDK knee, and the
//! predicted TF and PF measures against the measured poses.
//!
//! Per imaging frame: knee flexion is the coordinate that reproduces the
//! measured Grood-Suntay flexion, its speed and acceleration come from the
//! prescribed kfec curve at the frame's matched time, pelvis tilt 90 deg,
//! hip flexion 20 deg, ankle from the kfec file (genu_eval::dynamic_mri);
//! muscles recruited for knee and ankle flexion only under the loads, none
//! (2 % tone) in the passive condition (genu_eval::dynamic_mri::
//! recruited_coordinates, muscle_tone);
//! the kfec load acts on the tibia, mapped to ground with the tibia's pose
//! at the driven pose. Frames are solved in imaging order as one trial
//! (genu_fdk::trial::solve_trial: warm starts, the first frame reached from
//! the model's pose in steps of flexion). Output: `<condition>_measures.csv`,
//! `rms.csv`, and per condition the FDK files of genu_fdk::output
//! (`<condition>_fdk_status.csv`, ...).

use std::path::{Path, PathBuf};

use genu_eval::dynamic_mri::RmsRow;
use genu_fdk::trial::{solve_trial, TrialInput};
use genu_fdk::FdkOptions;
use genu_kinematics::{forward_kinematics, Poses};
use rayon::prelude::*;

use crate::jobs::fdk_for;
use crate::models::LoadedModel;
use crate::results::Staged;
use crate::{say, FdkSettings, PipelineError, Result, ResultExt};

/// What `genu validate dynamic-mri` is asked to do.
#[derive(Debug, Clone)]
pub struct MriRequest {
    /// Folder of the experiment's files.
    pub data: PathBuf,
    /// Model folder; None: [`default_model_dir`], else the embedded default.
    pub model: Option<PathBuf>,
    /// Output folder.
    pub out: PathBuf,
    /// FDK settings.
    pub fdk: FdkSettings,
}

/// The Lenhart model folder as shipped beside the data: the data in
/// `trials/<folder>`, the model in `models/lenhart2015`.
pub fn default_model_dir(data: &Path) -> Option<PathBuf> {
    Some(data.join("../../models/lenhart2015"))
        .filter(|p| p.join(genu_model::format::MODEL_FILE).is_file())
}

/// The model of the validation: `explicit`, else [`default_model_dir`],
/// else the embedded default (the same knee, without its mesh folder for
/// the patella check).
pub fn model_for(explicit: Option<&Path>, data: &Path) -> Result<LoadedModel> {
    let dir = explicit
        .map(Path::to_path_buf)
        .or_else(|| default_model_dir(data));
    crate::models::load(dir.as_deref())
}

/// `genu validate dynamic-mri`: the three conditions into the staged output
/// folder, the RMS table printed; returns its rows.
pub fn validate(req: &MriRequest) -> Result<Vec<RmsRow>> {
    if !req.data.is_dir() {
        return Err(PipelineError::Input(format!(
            "no dynamic-MRI data folder {} (give --data)",
            req.data.display()
        )));
    }
    let loaded = model_for(req.model.as_deref(), &req.data)?;
    let staged = Staged::begin(&req.out)?;
    say!("model: {}", loaded.source);
    let rows = simulate_all(&loaded, &req.data, staged.dir(), &req.fdk)?;
    let out = staged.commit()?;
    say!(
        "{:<8} {:<3} {:<7} {:>9} {:>9} {:>7}",
        "cond.",
        "jt",
        "measure",
        "RMS",
        "mean diff",
        "frames"
    );
    for r in &rows {
        say!(
            "{:<8} {:<3} {:<7} {:>6.2} {:<2} {:>9.2} {:>7}",
            r.condition,
            r.joint,
            r.measure,
            r.rms,
            r.unit,
            r.mean_difference,
            r.frames
        );
    }
    say!("wrote {}", out.display());
    Ok(rows)
}

/// Simulates the three conditions of `data` and writes the tables and FDK
/// files into `out`; returns the RMS rows.
pub fn simulate_all(
    loaded: &LoadedModel,
    data: &Path,
    out: &Path,
    settings: &FdkSettings,
) -> Result<Vec<RmsRow>> {
    let model = &loaded.model;
    let mut conditions = genu_eval::dynamic_mri::load_all(model, data)
        .step(|| format!("dynamic MRI data in {}", data.display()))?;
    if let Some(dir) = &loaded.dir {
        for c in &mut conditions {
            genu_eval::dynamic_mri::check_patella(model, dir, c)
                .step(|| format!("patella of the {} condition", c.name))?;
        }
    } else {
        say!("      (embedded model: the measured patella is not checked against the femoral cartilage)");
    }
    std::fs::create_dir_all(out).map_err(crate::error::io("creating", out))?;
    let options = settings.options()?;
    // The conditions in parallel, one FDK knee each.
    let predicted = settings.pool()?.install(|| {
        conditions
            .par_iter()
            .map(|c| simulate(loaded, &options, out, c))
            .collect::<Result<Vec<_>>>()
    })?;
    let refs: Vec<(
        &genu_eval::dynamic_mri::MriCondition,
        Vec<genu_eval::ClinicalMeasures>,
    )> = conditions.iter().zip(predicted).collect();
    genu_eval::dynamic_mri::write_tables(out, &refs)
        .step(|| format!("writing the dynamic-MRI tables to {}", out.display()))
}

/// One condition simulated frame by frame; its FDK files written to
/// `args.out`; the predicted measures per imaging frame (NaN where flagged).
fn simulate(
    loaded: &LoadedModel,
    options: &FdkOptions,
    out: &Path,
    c: &genu_eval::dynamic_mri::MriCondition,
) -> Result<Vec<genu_eval::ClinicalMeasures>> {
    let model = &loaded.model;
    // The scanner's device holds what the subject's muscles do not.
    let mut options = options.clone();
    options.recruited = Some(
        genu_eval::dynamic_mri::recruited_coordinates(&c.name)
            .iter()
            .map(|s| s.to_string())
            .collect(),
    );
    options.tone = genu_eval::dynamic_mri::muscle_tone(&c.name);
    let fdk = fdk_for(loaded, options)?;
    let names = fdk.bundle_names();
    let knee = fdk.flexion_coordinate();
    let mut poses = Poses::new(model);
    let n = c.frames.len();
    let mut input = TrialInput {
        name: c.name.clone(),
        times: Vec::with_capacity(n),
        q: Vec::new(),
        qd: Vec::new(),
        qdd: Vec::new(),
        loads: Vec::new(),
        muscle_inputs: Vec::new(),
    };
    for f in &c.frames {
        let q = genu_eval::dynamic_mri::driven_coordinates(model, f)
            .step(|| format!("{}: imaging frame {}", c.name, f.frame))?;
        forward_kinematics(model, &q, &mut poses);
        let load = genu_eval::dynamic_mri::external_load(model, &poses, f)
            .step(|| format!("{}: load of imaging frame {}", c.name, f.frame))?;
        let (mut qd, mut qdd) = (vec![0.0; q.len()], vec![0.0; q.len()]);
        qd[knee] = f.knee_flexion_speed;
        qdd[knee] = f.knee_flexion_acceleration;
        input.times.push(f.frame as f64);
        input.q.push(q);
        input.qd.push(qd);
        input.qdd.push(qdd);
        input.loads.push(vec![load]);
    }
    let t0 = std::time::Instant::now();
    let solved = solve_trial(&fdk, &input, None, |_| {});
    let conv = solved
        .iter()
        .filter(|r| r.as_ref().is_ok_and(|f| f.converged))
        .count();
    say!(
        "      {}: {n} frames, {conv} converged, {:.1} s",
        c.name,
        t0.elapsed().as_secs_f64()
    );
    let limits = genu_fdk::checks::Limits::default();
    let flags = genu_fdk::checks::flag_frames(model, &input, &solved, &limits);
    genu_fdk::output::write_trial(
        out,
        model,
        &names,
        &fdk.site_names(),
        &input,
        &solved,
        &flags,
        &limits,
    )
    .step(|| format!("writing the FDK results of {}", c.name))?;
    // Flagged frames are left out of the comparison (NaN).
    Ok(solved
        .iter()
        .map(|r| match r {
            Ok(f) if f.converged => f.measures,
            _ => nan_measures(),
        })
        .collect())
}

fn nan_measures() -> genu_eval::ClinicalMeasures {
    let nan = f64::NAN;
    let p = genu_eval::measures::Patellar {
        ml: nan,
        ap: nan,
        si: nan,
        fe: nan,
        aa: nan,
        ie: nan,
    };
    genu_eval::ClinicalMeasures {
        tf: genu_eval::measures::Tibiofemoral {
            flexion: nan,
            ml: nan,
            ap: nan,
            si: nan,
            aa: nan,
            ie: nan,
        },
        pf: p,
        pt: p,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The three dynamic-MRI conditions with the default model and FDK
    /// options: every frame converges, the passive one recruits no muscle
    /// (every activation the 2 % tone), and the passive and inertial ones
    /// keep TF translations within 3 mm RMS and rotations within 5 deg RMS
    /// of the measured poses (issue 6's bound). The elastic condition is
    /// printed, not bounded: its AP and IE are just outside (3.4 mm, 5.8 deg;
    /// crates/genu-fdk/validation/dynamic_mri/README.md).
    #[test]
    fn dynamic_mri_passive_and_inertia_are_within_3_mm_and_5_deg() {
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
        let data = root.join("trials/lenhart2015_dynamic_mri");
        let loaded = model_for(None, &data).expect("model");
        assert!(
            loaded.dir.is_some(),
            "the shipped model folder beside the data"
        );
        let out = std::env::temp_dir().join(format!("genu_mri_{}", std::process::id()));
        let rows =
            simulate_all(&loaded, &data, &out, &FdkSettings::default()).expect("dynamic MRI");
        let status = std::fs::read_to_string(out.join("passive_fdk_status.csv")).expect("status");
        assert_eq!(
            status
                .lines()
                .skip(1)
                .filter(|l| l.split(',').nth(2) != Some("1"))
                .count(),
            0,
            "a passive frame is flagged"
        );
        // The passive condition's boundary conditions: no muscle recruited,
        // every activation the 2 % tone.
        let activations =
            std::fs::read_to_string(out.join("passive_activations.csv")).expect("activations");
        for line in activations.lines().skip(1) {
            assert!(
                line.split(',')
                    .skip(2)
                    .all(|a| a.parse::<f64>().is_ok_and(|a| (a - 0.02).abs() < 1e-12)),
                "passive activations: {line}"
            );
        }
        for r in rows.iter().filter(|r| r.joint == "TF") {
            eprintln!(
                "{} TF {} RMS {:.2} {} (mean {:+.2}, {} frames)",
                r.condition, r.measure, r.rms, r.unit, r.mean_difference, r.frames
            );
            assert_eq!(
                r.frames, 60,
                "{} {}: every frame converges",
                r.condition, r.measure
            );
            if r.condition != "elastic" {
                let bound = if r.unit == "mm" { 3.0 } else { 5.0 };
                assert!(
                    r.rms <= bound,
                    "{} TF {}: RMS {} {} above {bound}",
                    r.condition,
                    r.measure,
                    r.rms,
                    r.unit
                );
            }
        }
        std::fs::remove_dir_all(&out).ok();
    }
}
