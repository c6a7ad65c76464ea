//! `genu run TRIAL_DIR` (standing calibration, MKO, FDK with recruitment
//! inside) and `genu fdk TRIAL_DIR` (FDK from the MKO results already in
//! TRIAL_DIR/mko): the per-frame outputs of genu_fdk::output in `--out`.
//! Trials run in parallel (rayon), one FDK knee per worker, with a
//! progress bar over all frames.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, Result};
use genu_fdk::trial::{solve_trial, TrialInput};
use genu_fdk::{Fdk, FdkOptions, FrameResult};
use genu_passive::PatellaMode;
use rayon::prelude::*;

use crate::models::LoadedModel;

#[derive(clap::Args, Clone)]
pub struct Args {
    /// Trial folder with trial.toml.
    pub trial_dir: PathBuf,
    /// Model folder; else trial.toml's `model`, else the embedded default.
    #[arg(long)]
    pub model: Option<PathBuf>,
    /// Output folder; default results/<trial folder name>.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// `genu fdk` only: the MKO results to read; default TRIAL_DIR/mko (as
    /// `genu mko` writes them; `genu run` and the main job write them to
    /// results/<trial folder name>/mko).
    #[arg(long)]
    pub mko: Option<PathBuf>,
    /// Only these dynamic trials of trial.toml (by name; repeat the flag for
    /// more); default all.
    #[arg(long = "trial", value_name = "NAME")]
    pub trials: Vec<String>,
    #[command(flatten)]
    pub fdk: FdkArgs,
}

/// The FDK settings every command that runs FDK shares.
#[derive(clap::Args, Clone, Debug)]
pub struct FdkArgs {
    /// The 12-DOF knee: the patella's six coordinates free and the patellar
    /// tendon's bundles elastic, instead of the rigid tendon (11 DOF).
    #[arg(long)]
    pub elastic_tendon: bool,
    /// Force tolerance of the FDK residual (N), before growing with the contact load.
    #[arg(long, default_value_t = 1e-2)]
    pub force_tolerance: f64,
    /// Moment tolerance of the FDK residual (N m), before growing with the contact load.
    #[arg(long, default_value_t = 1e-3)]
    pub moment_tolerance: f64,
    /// The tolerances grow in proportion to the contact load beyond this fraction of it.
    #[arg(long, default_value_t = 5e-4)]
    pub relative_tolerance: f64,
    /// Newton iterations per frame at most.
    #[arg(long, default_value_t = 50)]
    pub max_iterations: usize,
    /// Wall time per frame at most (s).
    #[arg(long, default_value_t = 5.0)]
    pub frame_time_limit: f64,
    /// Worker threads (default: all cores).
    #[arg(long)]
    pub threads: Option<usize>,
}

impl FdkArgs {
    pub fn options(&self) -> FdkOptions {
        let mut o = FdkOptions::default();
        o.newton.force_tolerance = self.force_tolerance;
        o.newton.moment_tolerance = self.moment_tolerance;
        o.newton.relative_tolerance = self.relative_tolerance;
        o.newton.max_iterations = self.max_iterations;
        o.newton.time_limit = Some(std::time::Duration::from_secs_f64(self.frame_time_limit));
        if self.elastic_tendon {
            o.patella = PatellaMode::ElasticTendon;
        }
        o
    }
}

/// One trial's FDK run.
pub struct TrialRun {
    pub folder: String,
    pub input: TrialInput,
    pub results: Vec<std::result::Result<FrameResult, genu_fdk::FdkError>>,
    /// The FDK knee's ligament bundles, in the order of the results' forces.
    pub bundle_names: Vec<String>,
    /// The knee's contact sites, in the order of each frame's sites.
    pub site_names: Vec<String>,
    pub mko_seconds: f64,
    pub fdk_seconds: f64,
}

impl TrialRun {
    pub fn converged(&self) -> usize {
        self.results
            .iter()
            .filter(|r| r.as_ref().is_ok_and(|f| f.converged))
            .count()
    }
}

/// A trial ready for FDK: its folder, model and input.
pub struct Job<'a> {
    pub folder: String,
    pub model: &'a LoadedModel,
    pub input: TrialInput,
    pub mko_seconds: f64,
}

/// Builds the FDK knee of a model.
pub fn fdk_for(model: &LoadedModel, options: FdkOptions) -> Result<Fdk> {
    Fdk::new(
        &model.model,
        |f| model.mesh(f).map_err(|e| e.to_string()),
        options,
    )
    .with_context(|| format!("FDK knee of {}", model.source))
}

/// Runs FDK on every job in parallel with one progress bar over all frames.
pub fn run_jobs(mut jobs: Vec<Job<'_>>, args: &FdkArgs) -> Result<Vec<TrialRun>> {
    // Longest trials first, so that the last one to start is a short one.
    jobs.sort_by_key(|j| std::cmp::Reverse(j.input.frames()));
    let total: usize = jobs.iter().map(|j| j.input.frames()).sum();
    let bar = indicatif::ProgressBar::new(total as u64);
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "FDK {bar:40} {pos}/{len} frames  {elapsed_precise} (eta {eta})",
        )
        .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    let options = args.options();
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(args.threads.unwrap_or(0))
        .build()
        .context("thread pool")?;
    let runs = pool.install(|| {
        jobs.into_par_iter()
            .map(|job| -> Result<TrialRun> {
                let mut fdk = fdk_for(job.model, options.clone())?;
                let t0 = Instant::now();
                let results = solve_trial(&mut fdk, &job.input, None, |_| bar.inc(1));
                let run = TrialRun {
                    folder: job.folder,
                    input: job.input,
                    results,
                    bundle_names: fdk.bundle_names(),
                    site_names: fdk.site_names(),
                    mko_seconds: job.mko_seconds,
                    fdk_seconds: t0.elapsed().as_secs_f64(),
                };
                bar.println(format!(
                    "      {} / {}: FDK done, {} of {} frames converged, {:.1} s",
                    run.folder,
                    run.input.name,
                    run.converged(),
                    run.results.len(),
                    run.fdk_seconds
                ));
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
    )?;
    let n = run.results.len();
    let errors: Vec<String> = run
        .results
        .iter()
        .enumerate()
        .filter_map(|(k, r)| r.as_ref().err().map(|e| format!("frame {}: {e}", k + 1)))
        .take(3)
        .collect();
    let iters: usize = run.results.iter().flatten().map(|r| r.iterations).sum();
    let worst = run
        .results
        .iter()
        .flatten()
        .filter(|r| !r.converged)
        .map(|r| (r.residual_force, r.residual_moment))
        .fold((0.0f64, 0.0f64), |a, b| (a.0.max(b.0), a.1.max(b.1)));
    println!(
        "      {}: {} frames, {} converged, {} flagged (largest flagged residual {:.3} N, {:.3} N m), {:.1} iterations/frame, MKO {:.1} s, FDK {:.1} s ({:.0} ms/frame)",
        run.input.name,
        n,
        run.converged(),
        n - run.converged(),
        worst.0,
        worst.1,
        iters as f64 / n.max(1) as f64,
        run.mko_seconds,
        run.fdk_seconds,
        run.fdk_seconds * 1e3 / n.max(1) as f64
    );
    for e in errors {
        println!("        {e}");
    }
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
        .with_context(|| format!("trial folder {}", dir.display()))?;
    genu_mko::write_processed(&model.model, &processed, &out.join("mko"))?;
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
        .with_context(|| format!("trial '{}'", fit.name))?;
        jobs.push(Job {
            folder: folder.to_string(),
            model,
            input,
            mko_seconds: per,
        });
    }
    Ok((jobs, processed))
}

fn folder_name(dir: &Path) -> String {
    dir.canonicalize()
        .ok()
        .and_then(|d| d.file_name().map(|n| n.to_string_lossy().into_owned()))
        .unwrap_or_else(|| "trial".into())
}

/// What `genu run` and `genu fdk` start from: trial.toml (with only the
/// dynamic trials named), the model, the folder's name and the output folder.
fn open(args: &Args) -> Result<(genu_mko::TrialConfig, LoadedModel, String, PathBuf)> {
    let cfg = read_config(args)?;
    let loaded = crate::models::load_for_trial(
        args.model.as_deref(),
        &args.trial_dir,
        cfg.model.as_deref(),
    )?;
    let folder = folder_name(&args.trial_dir);
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from("results").join(&folder));
    println!("model: {}", loaded.source);
    Ok((cfg, loaded, folder, out))
}

/// trial.toml with only the dynamic trials named (all when none is).
fn read_config(args: &Args) -> Result<genu_mko::TrialConfig> {
    let mut cfg = genu_mko::TrialConfig::read(&args.trial_dir)?;
    if let Some(unknown) = args
        .trials
        .iter()
        .find(|n| !cfg.dynamic.iter().any(|d| &d.name == *n))
    {
        let known: Vec<&str> = cfg.dynamic.iter().map(|d| d.name.as_str()).collect();
        anyhow::bail!(
            "{}: no dynamic trial '{unknown}' (it has: {})",
            args.trial_dir.join("trial.toml").display(),
            known.join(", ")
        );
    }
    if !args.trials.is_empty() {
        cfg.dynamic.retain(|d| args.trials.contains(&d.name));
    }
    Ok(cfg)
}

/// `genu run`.
pub fn run(args: Args) -> Result<()> {
    let (cfg, loaded, folder, out) = open(&args)?;
    let (jobs, _) = mko_jobs(&loaded, &args.trial_dir, &cfg, &folder, &out)?;
    finish(jobs, &args.fdk, &loaded, &out)
}

fn finish(jobs: Vec<Job<'_>>, fdk: &FdkArgs, loaded: &LoadedModel, out: &Path) -> Result<()> {
    let runs = run_jobs(jobs, fdk)?;
    for r in &runs {
        write_run(r, loaded, out)?;
    }
    println!("wrote {}", out.display());
    Ok(())
}

/// `genu fdk`: from the MKO results in TRIAL_DIR/mko.
pub fn run_fdk(args: Args) -> Result<()> {
    let (cfg, loaded, folder, out) = open(&args)?;
    let trials = crate::cmd_recruit::from_mko(
        &loaded.model,
        &args.trial_dir,
        args.mko.as_deref(),
        None,
        &cfg,
    )?;
    let jobs = trials
        .into_iter()
        .map(|t| Job {
            folder: folder.clone(),
            model: &loaded,
            input: TrialInput {
                name: t.name,
                times: t.kin.times,
                q: t.kin.q,
                qd: t.kin.qd,
                qdd: t.kin.qdd,
                loads: t.loads,
            },
            mko_seconds: 0.0,
        })
        .collect();
    finish(jobs, &args.fdk, &loaded, &out)
}
