//! The fluoroscopy validation: the pose of one model frame relative to
//! another over a gait trial's right cycles, from the trial's FDK results,
//! against the measured mean cycle (genu_eval::fluoroscopy).

use std::path::{Path, PathBuf};

use genu_eval::fluoroscopy as fl;
use genu_kinematics::{forward_kinematics, Poses};
use genu_mko::FluoroscopyEntry;
use genu_model::Model;

use crate::error::{io, PipelineError, Result, ResultExt};

/// What to compare.
#[derive(Debug, Clone)]
pub struct FluoroRequest {
    /// The trial folder (its trial.toml names the trial's loads).
    pub trial_dir: PathBuf,
    /// The dynamic trial recorded with the fluoroscopy.
    pub trial: String,
    /// The measured cycle, its frames and the heel-strike threshold.
    pub entry: FluoroscopyEntry,
    /// Where the trial's FDK files are (`<trial>_coordinates.sto`,
    /// `<trial>_fdk_status.csv`).
    pub results: PathBuf,
    /// A cycle with a longer gap between converged frames is left out (s).
    pub max_gap: f64,
    /// Output folder (`rms.csv`, `cycles.csv`).
    pub out: PathBuf,
}

/// The default longest gap between converged frames of a compared cycle (s).
pub const MAX_GAP: f64 = 0.05;

/// What a comparison found.
#[derive(Debug, Clone)]
pub struct FluoroSummary {
    /// Heel strikes found.
    pub strikes: usize,
    /// Cycles compared.
    pub cycles: usize,
    /// Cycles left out for a gap.
    pub skipped: usize,
    /// Converged frames, of all frames.
    pub converged: (usize, usize),
    /// The RMS table (as `rms.csv`).
    pub rms_csv: String,
}

/// The trial's first dynamic trial with a `[dynamic.fluoroscopy]` entry.
pub fn entry_of(cfg: &genu_mko::TrialConfig) -> Option<(&str, &FluoroscopyEntry)> {
    cfg.dynamic
        .iter()
        .find_map(|d| Some((d.name.as_str(), d.fluoroscopy.as_ref()?)))
}

/// Compares the converged frames of the trial's FDK results with the
/// measured mean cycle and writes `rms.csv` and `cycles.csv`.
/// `cfg` is the trial folder's trial.toml, as read.
pub fn validate(
    model: &Model,
    cfg: &genu_mko::TrialConfig,
    req: &FluoroRequest,
) -> Result<FluoroSummary> {
    let frame = |n: &str| {
        model
            .frame(n)
            .ok_or_else(|| PipelineError::Input(format!("the model has no frame '{n}'")))
    };
    let (moving, reference) = (
        frame(&req.entry.moving_frame)?,
        frame(&req.entry.reference_frame)?,
    );
    let dynamic = cfg
        .dynamic
        .iter()
        .find(|d| d.name == req.trial)
        .ok_or_else(|| {
            PipelineError::Input(format!(
                "{}: no dynamic trial '{}'",
                req.trial_dir.display(),
                req.trial
            ))
        })?;
    let xml = dynamic.external_loads.as_ref().ok_or_else(|| {
        PipelineError::Input(format!("trial '{}' has no external_loads", req.trial))
    })?;
    let xml = req.trial_dir.join(xml);
    let (loads, plates) = genu_io::opensim::read_external_loads_with_data(&xml)
        .step(|| format!("reading {}", xml.display()))?;
    let knee = model
        .knee
        .as_ref()
        .ok_or_else(|| PipelineError::Input("the model has no [knee]".into()))?;
    let (ft, fy) = fl::vertical_force_below(model, knee.tibia.body_id, &loads, &plates)
        .ok_or_else(|| {
            PipelineError::Input(format!(
                "{}: no external force acts below the knee's tibia",
                xml.display()
            ))
        })?;
    let strikes = fl::heel_strikes(&ft, &fy, req.entry.heel_strike_force);
    let coords = req.results.join(format!("{}_coordinates.sto", req.trial));
    let table =
        genu_io::opensim::read_sto(&coords).step(|| format!("reading {}", coords.display()))?;
    let qs = genu_kinematics::motion::coordinates_from_table(
        model,
        &table,
        &coords.display().to_string(),
    )
    .step(|| format!("reading {}", coords.display()))?;
    let status = req.results.join(format!("{}_fdk_status.csv", req.trial));
    let converged = fl::read_converged(&status).step(|| format!("reading {}", status.display()))?;
    if converged.len() != qs.len() {
        return Err(PipelineError::Input(format!(
            "{}: {} rows, {} {}",
            coords.display(),
            qs.len(),
            status.display(),
            converged.len()
        )));
    }
    let mut poses = Poses::new(model);
    let (mut times, mut sim) = (Vec::new(), Vec::new());
    for ((t, q), ok) in table.time.iter().zip(&qs).zip(&converged) {
        if *ok {
            forward_kinematics(model, q, &mut poses);
            times.push(*t);
            sim.push(fl::relative_pose(&poses.body, moving, reference));
        }
    }
    let measured_file = req.trial_dir.join(&req.entry.measured);
    let measured = fl::read_fluoroscopy(&measured_file)
        .step(|| format!("reading {}", measured_file.display()))?;
    let c = fl::compare(&times, &sim, &strikes, &measured, req.max_gap);
    std::fs::create_dir_all(&req.out).map_err(io("creating", &req.out))?;
    let rms_csv = fl::rms_csv(&c.rows);
    for (name, text) in [
        ("rms.csv", rms_csv.clone()),
        (
            "cycles.csv",
            fl::cycles_csv(&measured, &c.simulated, &c.per_cycle),
        ),
    ] {
        let file = req.out.join(name);
        std::fs::write(&file, text).map_err(io("writing", &file))?;
    }
    Ok(FluoroSummary {
        strikes: strikes.len(),
        cycles: c.per_cycle.len(),
        skipped: c.skipped.len(),
        converged: (times.len(), qs.len()),
        rms_csv,
    })
}

/// The trial folder's fluoroscopy request for results in `results` (the
/// trial's run folder), written to `out`; None when no trial has one.
pub fn request_for(
    trial_dir: &Path,
    cfg: &genu_mko::TrialConfig,
    results: &Path,
    out: &Path,
) -> Option<FluoroRequest> {
    let (trial, entry) = entry_of(cfg)?;
    Some(FluoroRequest {
        trial_dir: trial_dir.to_path_buf(),
        trial: trial.to_string(),
        entry: entry.clone(),
        results: results.to_path_buf(),
        max_gap: MAX_GAP,
        out: out.to_path_buf(),
    })
}
