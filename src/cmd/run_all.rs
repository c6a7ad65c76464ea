//! The main job (`genu` with no command): every shipped trial folder through
//! the pipeline stages that exist, into `results/`.
//!
//! Stages today: standing calibration and MKO per trial folder, then the
//! clinical knee measures per frame, and the evaluation of the lunge trials
//! against the biplanar X-ray reference. Until the FDK stage lands, the
//! secondary knee and patellar coordinates follow the MKO coupling curves
//! (defaults), so the secondary kinematics are not yet predictions.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, Result};
use genu_kinematics::{forward_kinematics, Poses};
use genu_report::write_report;

#[derive(clap::Args)]
pub struct Args {
    /// Folder whose sub-folders with a trial.toml are processed.
    #[arg(long, default_value = "trials")]
    pub trials: PathBuf,
    /// Output folder.
    #[arg(long, default_value = "results")]
    pub out: PathBuf,
    /// Reference table for the lunge trials (joint,measure,condition,mean,sd).
    #[arg(long, default_value = "trials/reference/biplanar_lunge_reference.csv")]
    pub reference: PathBuf,
}

fn trial_folders(root: &Path) -> Result<Vec<PathBuf>> {
    let mut dirs: Vec<PathBuf> = std::fs::read_dir(root)
        .with_context(|| format!("reading the trials folder {}", root.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.join("trial.toml").is_file())
        .collect();
    dirs.sort();
    Ok(dirs)
}

pub fn run(args: Args) -> Result<()> {
    let t_all = Instant::now();
    let dirs = trial_folders(&args.trials)?;
    if dirs.is_empty() {
        anyhow::bail!("no trial folders (with trial.toml) in {}", args.trials.display());
    }
    std::fs::create_dir_all(&args.out).with_context(|| format!("creating {}", args.out.display()))?;
    let mut lunges = Vec::new();
    for (i, dir) in dirs.iter().enumerate() {
        let name = dir.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
        let t0 = Instant::now();
        println!("[{}/{}] {name}", i + 1, dirs.len());
        let cfg = genu_mko::TrialConfig::read(dir)?;
        let loaded = crate::models::load_for_trial(None, dir, cfg.model.as_deref())?;
        let model = &loaded.model;
        let processed = genu_mko::process_folder(model, dir, &cfg).with_context(|| format!("trial folder {}", dir.display()))?;
        let out = args.out.join(&name);
        genu_mko::write_processed(model, &processed, &out.join("mko"))?;
        let mut poses = Poses::new(model);
        for (_, fit, _) in &processed.trials {
            let (mean, _) = fit.rms_summary();
            println!("      {}: {} frames, marker RMS {:.2} mm, {} flagged, MKO {:.0} frames/s", fit.name, fit.q.len(), mean * 1e3, fit.flagged().len(), fit.frames_per_second());
            let Some(knee) = &model.knee else { continue };
            let series: Vec<genu_eval::ClinicalMeasures> = fit
                .q
                .iter()
                .map(|q| {
                    forward_kinematics(model, q, &mut poses);
                    genu_eval::clinical_measures(knee, &poses)
                })
                .collect();
            let rows: Vec<Vec<f64>> = fit.times.iter().zip(&series).map(|(t, m)| std::iter::once(*t).chain(MEASURES.iter().map(|(j, ms)| genu_eval::evaluation::measure_value(j, ms, m).unwrap_or(f64::NAN))).collect()).collect();
            let header: Vec<String> = std::iter::once("time_s".to_string()).chain(MEASURES.iter().map(|(j, m)| format!("{j}_{m}"))).collect();
            let h: Vec<&str> = header.iter().map(String::as_str).collect();
            genu_io::csv::write_csv(out.join(format!("{}_clinical_measures.csv", fit.name)), &h, &rows)?;
            if fit.name.starts_with("lunge") {
                lunges.push(series);
            }
        }
        println!("      -> {} ({:.1} s)", out.display(), t0.elapsed().as_secs_f64());
    }
    if !lunges.is_empty() && args.reference.is_file() {
        let reference = genu_eval::evaluation::read_reference(&args.reference)?;
        let rows = genu_eval::evaluation::evaluate(&lunges, &reference, 4);
        let file = args.out.join("evaluation.csv");
        std::fs::write(&file, genu_eval::evaluation::to_csv(&rows)).with_context(|| format!("writing {}", file.display()))?;
        println!("evaluation of {} lunge trials against {} -> {}", lunges.len(), args.reference.display(), file.display());
    }
    println!("report -> {}", write_report(&args.out, args.reference.is_file().then_some(args.reference.as_path()))?.display());
    println!("done in {:.1} s -> {}", t_all.elapsed().as_secs_f64(), args.out.display());
    Ok(())
}

/// The clinical measures written per frame, in report units.
const MEASURES: [(&str, &str); 18] = [
    ("TF", "flexion_deg"),
    ("TF", "ML_mm"),
    ("TF", "AP_mm"),
    ("TF", "SI_mm"),
    ("TF", "AA_deg"),
    ("TF", "IE_deg"),
    ("PF", "ML_mm"),
    ("PF", "AP_mm"),
    ("PF", "SI_mm"),
    ("PF", "FE_deg"),
    ("PF", "AA_deg"),
    ("PF", "IE_deg"),
    ("PT", "ML_mm"),
    ("PT", "AP_mm"),
    ("PT", "SI_mm"),
    ("PT", "FE_deg"),
    ("PT", "AA_deg"),
    ("PT", "IE_deg"),
];
