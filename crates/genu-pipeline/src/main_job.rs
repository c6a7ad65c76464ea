//! The main job (`genu` with no command): every trial folder of a trials
//! folder through the whole pipeline: standing calibration and MKO per
//! folder, then FDK with recruitment inside for every dynamic trial (all
//! trials in parallel, a progress bar over all frames), the per-trial files
//! of `genu run`, the evaluation of the lunge trials against the biplanar
//! X-ray reference (`evaluation.csv` and `evaluation_offset_free.csv`, valid
//! frames only: converged and not flagged by genu_fdk::checks), the
//! dynamic-MRI validation when its data are shipped, OpenSim-JAM's cases
//! (`genu validate jam`) when the repository's fixtures are beside the
//! trials folder, the run's metadata
//! (`run.toml`, naming the reference table copied beside it) and
//! `report.html`. The results are written into a fresh folder that
//! replaces the previous one only when complete ([`crate::results`]), so
//! no stale trial folder survives.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

use crate::error::io;
use crate::jobs::{mko_jobs, run_jobs, write_run};
use crate::results::Staged;
use crate::{say, summary, FdkSettings, Outcome, PipelineError, Result, ResultExt};

/// The run metadata file of a results folder.
pub const RUN_FILE: &str = "run.toml";

/// The evaluation table of a results folder.
pub const EVALUATION_FILE: &str = "evaluation.csv";

/// The offset-free evaluation table of a results folder: each measure's
/// change from the reference's first flexion condition against the
/// reference's change (genu_eval::evaluation::evaluate_offset_free).
pub const OFFSET_FREE_FILE: &str = "evaluation_offset_free.csv";

/// The lunge reference of a trials folder, where it is shipped.
pub const DEFAULT_REFERENCE: &str = "reference/biplanar_lunge_reference.csv";

/// The dynamic-MRI data folder of a trials folder, where it is shipped.
pub const DYNAMIC_MRI_DATA: &str = "lenhart2015_dynamic_mri";

/// What the main job is asked to do.
#[derive(Debug, Clone)]
pub struct MainJob {
    /// Folder whose sub-folders with a trial.toml are processed.
    pub trials: PathBuf,
    /// Output folder.
    pub out: PathBuf,
    /// Reference table for the lunge trials; None: [`DEFAULT_REFERENCE`] in
    /// the trials folder when it is there.
    pub reference: Option<PathBuf>,
    /// FDK settings.
    pub fdk: FdkSettings,
}

/// The sub-folders of `root` that hold a trial.toml which does not leave
/// the folder out of the main job (`main_job = false`), sorted.
pub fn trial_folders(root: &Path) -> Result<Vec<PathBuf>> {
    let mut dirs: Vec<PathBuf> = std::fs::read_dir(root)
        .map_err(io("reading the trials folder", root))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.join("trial.toml").is_file())
        .collect();
    dirs.sort();
    let mut kept = Vec::with_capacity(dirs.len());
    for d in dirs {
        let config =
            genu_mko::TrialConfig::read(&d).step(|| format!("trial folder {}", d.display()))?;
        if config.main_job {
            kept.push(d);
        }
    }
    Ok(kept)
}

/// The reference table of a run: the one asked for (which must exist), else
/// the trials folder's own when shipped.
fn reference_of(job: &MainJob) -> Result<Option<PathBuf>> {
    match &job.reference {
        Some(r) if r.is_file() => Ok(Some(r.clone())),
        Some(r) => Err(PipelineError::Input(format!(
            "reference table {} not found",
            r.display()
        ))),
        None => Ok(Some(job.trials.join(DEFAULT_REFERENCE)).filter(|r| r.is_file())),
    }
}

/// Runs the main job; the outcome counts the trials without a valid frame.
pub fn run(job: &MainJob) -> Result<Outcome> {
    let t_all = Instant::now();
    let started = genu_report::utc_rfc3339();
    // Everything that can be checked is checked before the computation.
    let dirs = trial_folders(&job.trials)?;
    if dirs.is_empty() {
        return Err(PipelineError::Input(format!(
            "no trial folders (with trial.toml) in {}",
            job.trials.display()
        )));
    }
    let reference = reference_of(job)?;
    job.fdk.options()?;
    // Models first (jobs borrow them), then calibration and MKO per folder.
    let mut folders = Vec::new();
    for dir in &dirs {
        let name = dir
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        let cfg = crate::trial::read_config(dir, &[])?;
        let loaded = crate::models::load_for_trial(None, dir, cfg.model.as_deref())?;
        folders.push((dir.clone(), name, cfg, loaded));
    }
    let staged = Staged::begin(&job.out)?;
    let out = staged.dir();
    let mut jobs = Vec::new();
    for (i, (dir, name, cfg, loaded)) in folders.iter().enumerate() {
        say!(
            "[{}/{}] {name}: calibration and MKO ({})",
            i + 1,
            folders.len(),
            loaded.source
        );
        let (j, processed) = mko_jobs(loaded, dir, cfg, name, &out.join(name))?;
        for (_, fit, _) in &processed.trials {
            let (mean, _) = fit.rms_summary();
            say!(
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
    let threads = job.fdk.thread_count();
    say!(
        "FDK: {} trials, {frames} frames, {threads} threads",
        jobs.len()
    );
    let t_fdk = Instant::now();
    let runs = run_jobs(jobs, &job.fdk)?;
    let fdk_wall = t_fdk.elapsed().as_secs_f64();
    let mut lunges = Vec::new();
    let mut meta = String::new();
    for run in &runs {
        let (_, _, _, loaded) = folders
            .iter()
            .find(|f| f.1 == run.folder)
            .ok_or_else(|| PipelineError::Input(format!("no folder for run {}", run.folder)))?;
        write_run(run, loaded, &out.join(&run.folder))?;
        if run.input.name.starts_with("lunge") {
            lunges.push(run.valid_frames().map(|r| r.measures).collect::<Vec<_>>());
        }
        let _ = write!(meta, "\n[[trial]]\nfolder = \"{}\"\nname = \"{}\"\nframes = {}\nconverged = {}\nvalid = {}\nmko_s = {:.3}\nfdk_s = {:.3}\n", run.folder, run.input.name, run.results.len(), run.converged(), run.valid(), run.mko_seconds, run.fdk_seconds);
    }
    // The reference travels with the results, so that `genu report` finds it from anywhere.
    let reference_copy = match &reference {
        Some(r) => {
            let copy = out.join(r.file_name().unwrap_or_default());
            std::fs::copy(r, &copy).map_err(io("copying the reference table", r))?;
            Some(copy)
        }
        None => None,
    };
    if let (false, Some(r)) = (lunges.is_empty(), &reference) {
        use genu_eval::evaluation as ev;
        let reference = ev::read_reference(r)
            .step(|| format!("reading the reference table {}", r.display()))?;
        for (name, text) in [
            (
                EVALUATION_FILE,
                ev::to_csv(&ev::evaluate(&lunges, &reference, 4)),
            ),
            (
                OFFSET_FREE_FILE,
                ev::offset_free_to_csv(&ev::evaluate_offset_free(&lunges, &reference, 4)),
            ),
        ] {
            let file = out.join(name);
            std::fs::write(&file, text).map_err(io("writing", &file))?;
        }
        say!(
            "evaluation of {} lunge trials against {} -> {}",
            lunges.len(),
            r.display(),
            job.out.join(EVALUATION_FILE).display()
        );
    }
    let mri = job.trials.join(DYNAMIC_MRI_DATA);
    if mri.join("kfec_halfhz.mot").is_file() {
        let t0 = Instant::now();
        say!("dynamic MRI validation ({})", mri.display());
        let loaded = crate::dynamic_mri::model_for(None, &mri)?;
        let rows =
            crate::dynamic_mri::simulate_all(&loaded, &mri, &out.join("dynamic_mri"), &job.fdk)?;
        // The headline: TF and PF RMS per condition, as rms.csv has them.
        let mut conditions: Vec<&str> = rows.iter().map(|r| r.condition.as_str()).collect();
        conditions.dedup();
        for c in conditions {
            let line: Vec<String> = ["TF", "PF"]
                .iter()
                .map(|j| {
                    let cells: Vec<String> = rows
                        .iter()
                        .filter(|r| r.condition == c && r.joint == *j)
                        .map(|r| format!("{} {:.2} {}", r.measure, r.rms, r.unit))
                        .collect();
                    format!("{j} {}", cells.join(", "))
                })
                .collect();
            say!("      {c} RMS: {}", line.join("; "));
        }
        let _ = write!(
            meta,
            "\n[dynamic_mri]\nwall_s = {:.3}\n",
            t0.elapsed().as_secs_f64()
        );
    }
    // A folder whose trial.toml records fluoroscopy with a trial it ran.
    for (dir, name, cfg, loaded) in &folders {
        let out_dir = out.join("fluoroscopy");
        let Some(req) = crate::fluoroscopy::request_for(dir, cfg, &out.join(name), &out_dir) else {
            continue;
        };
        if !runs
            .iter()
            .any(|r| &r.folder == name && r.input.name == req.trial)
        {
            continue;
        }
        // A comparison that cannot be made is reported; the runs stay.
        let s = match crate::fluoroscopy::validate(&loaded.model, cfg, &req) {
            Ok(s) => s,
            Err(e) => {
                eprintln!("warning: fluoroscopy of {name}/{}: {e}", req.trial);
                continue;
            }
        };
        say!(
            "fluoroscopy of {name}/{}: {} cycles compared ({} left out for gaps), {} of {} frames converged -> {}",
            req.trial,
            s.cycles,
            s.skipped,
            s.converged.0,
            s.converged.1,
            out_dir.display()
        );
    }
    // OpenSim-JAM's cases, when the repository's data are beside the trials.
    let jam = job.trials.join("..").join(crate::jam::DEFAULT_DATA);
    if jam.is_dir() {
        let t0 = Instant::now();
        say!("OpenSim-JAM parity ({})", jam.display());
        let dir = out.join(genu_report::jam::JAM_DIR);
        let req = crate::jam::JamRequest::new(
            jam,
            job.trials.join("..").join(crate::jam::DEFAULT_MODEL),
            dir.clone(),
            job.fdk.clone(),
        );
        let runs = crate::jam::simulate_request(&req, &dir)?;
        let outside = runs
            .iter()
            .flat_map(|r| &r.rms)
            .filter(|r| !r.within())
            .count();
        say!(
            "      {} cases, {} of {} RMS rows outside their bounds",
            runs.len(),
            outside,
            runs.iter().map(|r| r.rms.len()).sum::<usize>()
        );
        let _ = write!(
            meta,
            "\n[jam]\nwall_s = {:.3}\n",
            t0.elapsed().as_secs_f64()
        );
    }
    let cpu: f64 = runs.iter().map(|r| r.fdk_seconds).sum();
    let models: Vec<&str> = folders.iter().map(|f| f.3.source.as_str()).collect();
    let reference_line = reference_copy
        .as_ref()
        .and_then(|c| c.file_name())
        .map(|n| format!("reference = \"{}\"\n", n.to_string_lossy()))
        .unwrap_or_default();
    let head = format!(
        "# genu run metadata (written by the main job)\n[run]\ngenu_version = \"{}\"\nstarted_utc = \"{started}\"\nwall_time_s = {:.3}\nfdk_wall_time_s = {fdk_wall:.3}\nfdk_thread_time_s = {cpu:.3}\nthreads = {threads}\nmodel = \"{}\"\nframes = {frames}\n{reference_line}",
        env!("CARGO_PKG_VERSION"),
        t_all.elapsed().as_secs_f64(),
        models.join(", ")
    );
    let file = out.join(RUN_FILE);
    std::fs::write(&file, head + &meta).map_err(io("writing", &file))?;
    say!("FDK: {fdk_wall:.1} s wall, {cpu:.1} s summed over trials (speed-up {:.2} on {threads} threads)", cpu / fdk_wall.max(1e-9));
    genu_report::write_report(out, reference_copy.as_deref())
        .step(|| format!("building the report in {}", out.display()))?;
    let done = staged.commit()?;
    say!("report -> {}", done.join("report.html").display());
    say!(
        "done in {:.1} s -> {}",
        t_all.elapsed().as_secs_f64(),
        done.display()
    );
    Ok(summary::report(&runs))
}
