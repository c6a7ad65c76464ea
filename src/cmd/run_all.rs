//! The main job (`genu` with no command): every shipped trial folder through
//! the whole pipeline into `results/`: standing calibration and MKO per
//! folder, then FDK with recruitment inside for every dynamic trial (all
//! trials in parallel, a progress bar over all frames), the per-trial files
//! of `genu run`, the evaluation of the lunge trials against the biplanar
//! X-ray reference (`evaluation.csv`, converged frames only), the run's
//! metadata (`run.toml`) and `report.html`.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, Result};
use genu_report::write_report;

use crate::cmd_fdk::{mko_jobs, run_jobs, write_run, FdkArgs};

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
    #[command(flatten)]
    pub fdk: FdkArgs,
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
    let started = genu_report::utc_rfc3339();
    let dirs = trial_folders(&args.trials)?;
    if dirs.is_empty() {
        anyhow::bail!(
            "no trial folders (with trial.toml) in {}",
            args.trials.display()
        );
    }
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("creating {}", args.out.display()))?;
    // Models first (jobs borrow them), then calibration and MKO per folder.
    let mut folders = Vec::new();
    for dir in &dirs {
        let name = dir
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        let cfg = genu_mko::TrialConfig::read(dir)?;
        let loaded = crate::models::load_for_trial(None, dir, cfg.model.as_deref())?;
        folders.push((dir.clone(), name, cfg, loaded));
    }
    let mut jobs = Vec::new();
    for (i, (dir, name, cfg, loaded)) in folders.iter().enumerate() {
        println!(
            "[{}/{}] {name}: calibration and MKO ({})",
            i + 1,
            folders.len(),
            loaded.source
        );
        let (j, processed) = mko_jobs(loaded, dir, cfg, name, &args.out.join(name))?;
        for (_, fit, _) in &processed.trials {
            let (mean, _) = fit.rms_summary();
            println!(
                "      {}: {} frames, marker RMS {:.2} mm, {} flagged, MKO {:.0} frames/s",
                fit.name,
                fit.q.len(),
                mean * 1e3,
                fit.flagged().len(),
                fit.frames_per_second()
            );
        }
        jobs.extend(j);
    }
    let frames: usize = jobs.iter().map(|j| j.input.frames()).sum();
    println!(
        "FDK: {} trials, {frames} frames, {} threads",
        jobs.len(),
        args.fdk.threads.unwrap_or_else(rayon::current_num_threads)
    );
    let t_fdk = Instant::now();
    let runs = run_jobs(jobs, &args.fdk)?;
    let fdk_wall = t_fdk.elapsed().as_secs_f64();
    let mut lunges = Vec::new();
    let mut meta = String::new();
    let threads = args.fdk.threads.unwrap_or_else(rayon::current_num_threads);
    for run in &runs {
        let (_, _, _, loaded) = folders
            .iter()
            .find(|f| f.1 == run.folder)
            .context("folder of a run")?;
        write_run(run, loaded, &args.out.join(&run.folder))?;
        if run.input.name.starts_with("lunge") {
            lunges.push(
                run.results
                    .iter()
                    .flatten()
                    .filter(|r| r.converged)
                    .map(|r| r.measures)
                    .collect::<Vec<_>>(),
            );
        }
        let _ = write!(meta, "\n[[trial]]\nfolder = \"{}\"\nname = \"{}\"\nframes = {}\nconverged = {}\nmko_s = {:.3}\nfdk_s = {:.3}\n", run.folder, run.input.name, run.results.len(), run.converged(), run.mko_seconds, run.fdk_seconds);
    }
    if !lunges.is_empty() && args.reference.is_file() {
        let reference = genu_eval::evaluation::read_reference(&args.reference)?;
        let rows = genu_eval::evaluation::evaluate(&lunges, &reference, 4);
        let file = args.out.join("evaluation.csv");
        std::fs::write(&file, genu_eval::evaluation::to_csv(&rows))
            .with_context(|| format!("writing {}", file.display()))?;
        println!(
            "evaluation of {} lunge trials against {} -> {}",
            lunges.len(),
            args.reference.display(),
            file.display()
        );
    }
    // The dynamic-MRI validation of the default (Lenhart) knee, when its data are shipped.
    let mri = args.trials.join("lenhart2015_dynamic_mri");
    if mri.join("kfec_halfhz.mot").is_file() {
        let t0 = Instant::now();
        println!("dynamic MRI validation ({})", mri.display());
        let margs = crate::cmd_validate::MriArgs {
            data: mri,
            model: None,
            out: args.out.join("dynamic_mri"),
            fdk: args.fdk.clone(),
        };
        let dir =
            Some(PathBuf::from("models/lenhart2015")).filter(|p| p.join("model.toml").is_file());
        let loaded = crate::models::load(dir.as_deref())?;
        let rows = crate::cmd_validate::dynamic_mri(&loaded, &margs)?;
        for c in ["passive", "elastic", "inertia"] {
            let pick = |j: &str, m: &str| {
                rows.iter()
                    .find(|r| r.condition == c && r.joint == j && r.measure == m)
                    .map_or(f64::NAN, |r| r.rms)
            };
            println!(
                "      {c}: TF RMS ML {:.2} AP {:.2} SI {:.2} mm, AA {:.2} IE {:.2} deg",
                pick("TF", "ML"),
                pick("TF", "AP"),
                pick("TF", "SI"),
                pick("TF", "AA"),
                pick("TF", "IE")
            );
        }
        let _ = write!(
            meta,
            "\n[dynamic_mri]\nwall_s = {:.3}\n",
            t0.elapsed().as_secs_f64()
        );
    }
    let cpu: f64 = runs.iter().map(|r| r.fdk_seconds).sum();
    let models: Vec<&str> = folders.iter().map(|f| f.3.source.as_str()).collect();
    let head = format!(
        "# genu run metadata (written by the main job)\n[run]\ngenu_version = \"{}\"\nstarted_utc = \"{started}\"\nwall_time_s = {:.3}\nfdk_wall_time_s = {fdk_wall:.3}\nfdk_thread_time_s = {cpu:.3}\nthreads = {threads}\nmodel = \"{}\"\nframes = {frames}\n",
        env!("CARGO_PKG_VERSION"),
        t_all.elapsed().as_secs_f64(),
        models.join(", ")
    );
    let file = args.out.join("run.toml");
    std::fs::write(&file, head + &meta).with_context(|| format!("writing {}", file.display()))?;
    println!("FDK: {fdk_wall:.1} s wall, {cpu:.1} s summed over trials (speed-up {:.2} on {threads} threads)", cpu / fdk_wall.max(1e-9));
    println!(
        "report -> {}",
        write_report(
            &args.out,
            args.reference.is_file().then_some(args.reference.as_path())
        )?
        .display()
    );
    println!(
        "done in {:.1} s -> {}",
        t_all.elapsed().as_secs_f64(),
        args.out.display()
    );
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn project(rel: &str) -> PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR")).join(rel)
    }

    /// The main job end to end on a trial folder with the standing trial
    /// and the lunge to 20 deg of the shipped synthetic lunges: calibration,
    /// MKO, FDK, evaluation, run.toml and a report whose FDK sections are
    /// plotted from the real output files (contact per site, ligaments,
    /// muscles, residuals).
    #[test]
    fn main_job_writes_every_output_and_the_report_plots_them() {
        let root = std::env::temp_dir().join(format!("genu_main_job_{}", std::process::id()));
        let trials = root.join("trials");
        let dir = trials.join("lunge_folder");
        std::fs::create_dir_all(&dir).expect("folder");
        let src = project("trials/synthetic_lunges");
        let abs = |f: &str| src.join(f).display().to_string().replace('\\', "/");
        let toml = format!(
            "model = \"{}\"\nlab_frame = \"z_up\"\nmarker_set = \"{}\"\n[standing]\nname = \"standing\"\nmarkers = \"{}\"\n[[dynamic]]\nname = \"lunge_20\"\nmarkers = \"{}\"\n[calibration]\nenabled = true\ntechnical_weight = 0.0\n[mko]\ncutoff_hz = 6.0\n",
            project("models/lenhart2015").display().to_string().replace('\\', "/"),
            abs("markers.toml"),
            abs("standing.c3d"),
            abs("lunge_20.c3d")
        );
        std::fs::write(dir.join("trial.toml"), toml).expect("trial.toml");
        let out = root.join("results");
        let fdk = FdkArgs {
            elastic_tendon: false,
            force_tolerance: 1e-2,
            moment_tolerance: 1e-3,
            relative_tolerance: 5e-4,
            max_iterations: 50,
            frame_time_limit: 5.0,
            threads: Some(1),
        };
        let args = Args {
            trials: trials.clone(),
            out: out.clone(),
            reference: project("trials/reference/biplanar_lunge_reference.csv"),
            fdk,
        };
        run(args).expect("main job");
        for f in [
            "clinical_measures.csv",
            "contact_forces.csv",
            "ligament_forces.csv",
            "ligament_bundle_forces.csv",
            "muscle_forces.csv",
            "activations.csv",
            "fdk_status.csv",
            "coordinates.sto",
        ] {
            let p = out.join("lunge_folder").join(format!("lunge_20_{f}"));
            assert!(
                p.metadata().map(|m| m.len() > 1000).unwrap_or(false),
                "{} missing or empty",
                p.display()
            );
        }
        let html = std::fs::read_to_string(out.join("report.html")).expect("report");
        assert!(
            !html.contains("could not be read"),
            "a results file was not read by the report"
        );
        for id in [
            "contact_tf_medial",
            "contact_tf_lateral",
            "contact_pf_contact",
            "ligaments_tf",
            "ligaments_pf",
        ] {
            let at = html
                .find(&format!("data-plot=\"{id}\""))
                .unwrap_or_else(|| panic!("no plot {id}"));
            let svg = &html[at..at + html[at..].find("</svg>").expect("svg end")];
            assert!(
                svg.contains("<path") || svg.contains("<polyline"),
                "plot {id} has no data"
            );
        }
        assert!(out.join("run.toml").is_file());
        // One lunge to 20 deg: the evaluation has its 20 deg rows.
        let ev = std::fs::read_to_string(out.join("evaluation.csv")).expect("evaluation");
        assert!(ev.lines().count() > 10);
        let _ = std::fs::remove_dir_all(&root);
    }
}
