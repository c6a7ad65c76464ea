//! Trial folders through calibration and MKO into FDK jobs; the jobs run in
//! parallel (rayon), one FDK knee per worker, with one progress bar over all
//! frames; each run's per-frame files (genu_fdk::output).

use std::path::{Path, PathBuf};
use std::time::Instant;

use genu_fdk::checks::{flag_frames, Flag, Limits};
use genu_fdk::trial::{solve_trial, TrialInput};
use genu_fdk::{Fdk, FdkOptions, FrameResult};
use rayon::prelude::*;

use crate::log::{verbosity, Verbosity};
use crate::models::LoadedModel;
use crate::{say, FdkSettings, Result, ResultExt};

/// One trial's FDK run.
pub struct TrialRun {
    /// The trial folder's name (its sub-folder of the results).
    pub folder: String,
    /// The driven motion and loads.
    pub input: TrialInput,
    /// Per frame: the solution (converged or flagged) or why it failed.
    pub results: Vec<std::result::Result<FrameResult, genu_fdk::FdkError>>,
    /// Per frame: why it is not a valid result (None: valid), from
    /// [`genu_fdk::checks::flag_frames`] under [`TrialRun::limits`].
    pub flags: Vec<Option<Flag>>,
    /// The limits the frames were checked against.
    pub limits: Limits,
    /// The FDK knee's ligament bundles, in the order of the results' forces.
    pub bundle_names: Vec<String>,
    /// The knee's contact sites, in the order of each frame's sites.
    pub site_names: Vec<String>,
    /// Wall time of the trial's share of calibration and MKO (s).
    pub mko_seconds: f64,
    /// Wall time of the trial's FDK (s).
    pub fdk_seconds: f64,
}

impl TrialRun {
    /// Frames whose FDK solve converged (valid or not).
    pub fn converged(&self) -> usize {
        self.results
            .iter()
            .filter(|r| r.as_ref().is_ok_and(|f| f.converged))
            .count()
    }

    /// The valid frames' results: converged and no check flagged them.
    pub fn valid_frames(&self) -> impl Iterator<Item = &FrameResult> {
        self.results
            .iter()
            .zip(&self.flags)
            .filter_map(|(r, f)| r.as_ref().ok().filter(|_| f.is_none()))
    }

    /// How many frames are valid.
    pub fn valid(&self) -> usize {
        self.valid_frames().count()
    }
}

/// A trial ready for FDK: its folder, model and input.
pub struct Job<'a> {
    /// The trial folder's name.
    pub folder: String,
    /// The model its knee is built from.
    pub model: &'a LoadedModel,
    /// The driven motion and loads.
    pub input: TrialInput,
    /// Wall time of its share of calibration and MKO (s).
    pub mko_seconds: f64,
}

/// Builds the FDK knee of a model.
pub fn fdk_for(model: &LoadedModel, options: FdkOptions) -> Result<Fdk> {
    Fdk::new(
        &model.model,
        |f| model.mesh(f).map_err(|e| e.to_string()),
        options,
    )
    .step(|| format!("FDK knee of {}", model.source))
}

/// A progress bar over `total` `units` on stderr (hidden with `--quiet`).
pub(crate) fn progress_bar(total: usize, units: &str) -> indicatif::ProgressBar {
    if verbosity() == Verbosity::Quiet {
        return indicatif::ProgressBar::hidden();
    }
    let bar = indicatif::ProgressBar::new(total as u64);
    bar.set_style(
        indicatif::ProgressStyle::with_template(&format!(
            "FDK {{bar:40}} {{pos}}/{{len}} {units}  {{elapsed_precise}} (eta {{eta}})"
        ))
        .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    bar
}

/// Runs FDK on every job in parallel with one progress bar over all frames.
pub fn run_jobs(mut jobs: Vec<Job<'_>>, settings: &FdkSettings) -> Result<Vec<TrialRun>> {
    // Longest trials first, so that the last one to start is a short one.
    jobs.sort_by_key(|j| std::cmp::Reverse(j.input.frames()));
    let total: usize = jobs.iter().map(|j| j.input.frames()).sum();
    let options = settings.options()?;
    let bar = progress_bar(total, "frames");
    let runs = settings.pool()?.install(|| {
        jobs.into_par_iter()
            .map(|job| -> Result<TrialRun> {
                let fdk = fdk_for(job.model, options.clone())?;
                let t0 = Instant::now();
                let results = solve_trial(&fdk, &job.input, None, |_| bar.inc(1));
                let limits = Limits::default();
                let flags = flag_frames(&job.model.model, &job.input, &results, &limits);
                let run = TrialRun {
                    folder: job.folder,
                    input: job.input,
                    results,
                    flags,
                    limits,
                    bundle_names: fdk.bundle_names(),
                    site_names: fdk.site_names(),
                    mko_seconds: job.mko_seconds,
                    fdk_seconds: t0.elapsed().as_secs_f64(),
                };
                if verbosity() >= Verbosity::Normal {
                    bar.println(format!(
                        "      {} / {}: FDK done, {} of {} frames converged, {} valid, {:.1} s",
                        run.folder,
                        run.input.name,
                        run.converged(),
                        run.results.len(),
                        run.valid(),
                        run.fdk_seconds
                    ));
                }
                Ok(run)
            })
            .collect::<Result<Vec<_>>>()
    });
    bar.finish_and_clear();
    runs
}

/// Writes a run's files and prints its summary line.
pub fn write_run(run: &TrialRun, model: &LoadedModel, out: &Path) -> Result<Vec<PathBuf>> {
    let files = genu_fdk::output::write_trial(
        out,
        &model.model,
        &run.bundle_names,
        &run.site_names,
        &run.input,
        &run.results,
        &run.flags,
        &run.limits,
    )
    .step(|| format!("writing the FDK results of '{}'", run.input.name))?;
    let n = run.results.len();
    let iters: usize = run.results.iter().flatten().map(|r| r.iterations).sum();
    let worst = run
        .results
        .iter()
        .flatten()
        .filter(|r| !r.converged)
        .map(|r| (r.residual_force, r.residual_moment))
        .fold((0.0f64, 0.0f64), |a, b| (a.0.max(b.0), a.1.max(b.1)));
    say!(
        "      {}: {} frames, {} converged, {} valid, {} flagged (largest unconverged residual {:.3} N, {:.3} N m), {:.1} iterations/frame, MKO {:.1} s, FDK {:.1} s ({:.0} ms/frame)",
        run.input.name,
        n,
        run.converged(),
        run.valid(),
        n - run.valid(),
        worst.0,
        worst.1,
        iters as f64 / n.max(1) as f64,
        run.mko_seconds,
        run.fdk_seconds,
        run.fdk_seconds * 1e3 / n.max(1) as f64
    );
    Ok(files)
}

/// Calibration and MKO of a trial folder, into `out/mko`; the FDK jobs.
pub fn mko_jobs<'a>(
    model: &'a LoadedModel,
    dir: &Path,
    cfg: &genu_mko::TrialConfig,
    folder: &str,
    out: &Path,
) -> Result<(Vec<Job<'a>>, genu_mko::Processed)> {
    let t0 = Instant::now();
    let processed = genu_mko::process_folder(&model.model, dir, cfg)
        .step(|| format!("trial folder {}", dir.display()))?;
    let mko = out.join("mko");
    genu_mko::write_processed(&model.model, &processed, &mko)
        .step(|| format!("writing the MKO results to {}", mko.display()))?;
    let per = t0.elapsed().as_secs_f64() / processed.trials.len().max(1) as f64;
    let mut jobs = Vec::new();
    for ((data, fit, kin), entry) in processed.trials.iter().zip(&cfg.dynamic) {
        let xml = entry.external_loads.as_ref().map(|x| dir.join(x));
        let input = genu_fdk::trial::trial_input(
            &model.model,
            data,
            fit,
            kin,
            cfg.mko.cutoff_hz,
            xml.as_deref(),
        )
        .step(|| format!("trial '{}'", fit.name))?;
        jobs.push(Job {
            folder: folder.to_string(),
            model,
            input,
            mko_seconds: per,
        });
    }
    Ok((jobs, processed))
}
