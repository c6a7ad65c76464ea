//! `genu run TRIAL_DIR` and `genu fdk TRIAL_DIR`: arguments for
//! genu_pipeline::trial.

use std::path::PathBuf;

use anyhow::Result;
use genu_fdk::FdkOptions;
use genu_pipeline::trial::TrialRequest;
use genu_pipeline::{FdkSettings, Outcome};

#[derive(clap::Args, Clone)]
pub struct Args {
    /// Trial folder with trial.toml.
    pub trial_dir: PathBuf,
    /// Model folder; else trial.toml's `model` (relative to the trial folder), else the embedded default.
    #[arg(long)]
    pub model: Option<PathBuf>,
    /// Output folder, replaced when the run is complete (written meanwhile
    /// to OUT.incomplete); default results/<trial folder name>.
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

/// The FDK settings every command that runs FDK shares; each one left out
/// keeps genu_fdk::FdkOptions' default (shown in the help).
#[derive(clap::Args, Clone, Debug, Default)]
pub struct FdkArgs {
    /// The 12-DOF knee: the patella's six coordinates free and the patellar
    /// tendon's bundles elastic, instead of the rigid tendon (11 DOF).
    #[arg(long)]
    pub elastic_tendon: bool,
    #[arg(long, help = with_default("Force tolerance of the FDK residual (N), before growing with the contact load", defaults().newton.force_tolerance))]
    pub force_tolerance: Option<f64>,
    #[arg(long, help = with_default("Moment tolerance of the FDK residual (N m), before growing with the contact load", defaults().newton.moment_tolerance))]
    pub moment_tolerance: Option<f64>,
    #[arg(long, help = with_default("The tolerances grow in proportion to the contact load beyond this fraction of it", defaults().newton.relative_tolerance))]
    pub relative_tolerance: Option<f64>,
    #[arg(long, help = with_default("Newton iterations per frame at most", defaults().newton.max_iterations))]
    pub max_iterations: Option<usize>,
    #[arg(long, help = with_default("CPU time per frame at most (s, the solving thread's)", defaults().newton.time_limit.map_or("none".into(), |d| format!("{}; none in a sensitivity study, for reproducible bytes", d.as_secs_f64()))))]
    pub frame_time_limit: Option<f64>,
    /// Worker threads (default: all cores).
    #[arg(long)]
    pub threads: Option<usize>,
}

fn defaults() -> FdkOptions {
    FdkOptions::default()
}

/// A flag's help with the library's default, so that the number lives in one place.
fn with_default(help: &str, value: impl std::fmt::Display) -> String {
    format!("{help} [default: {value}]")
}

impl FdkArgs {
    /// The settings for genu_pipeline.
    pub fn settings(&self) -> FdkSettings {
        FdkSettings {
            elastic_tendon: self.elastic_tendon,
            force_tolerance: self.force_tolerance,
            moment_tolerance: self.moment_tolerance,
            relative_tolerance: self.relative_tolerance,
            max_iterations: self.max_iterations,
            frame_time_limit: self.frame_time_limit,
            threads: self.threads,
        }
    }
}

impl Args {
    fn request(&self) -> TrialRequest {
        TrialRequest {
            trial_dir: self.trial_dir.clone(),
            model: self.model.clone(),
            out: self.out.clone(),
            mko: self.mko.clone(),
            trials: self.trials.clone(),
            fdk: self.fdk.settings(),
        }
    }
}

/// `genu run`.
pub fn run(args: Args) -> Result<Outcome> {
    Ok(genu_pipeline::trial::run(&args.request())?)
}

/// `genu fdk`: from the MKO results in TRIAL_DIR/mko.
pub fn run_fdk(args: Args) -> Result<Outcome> {
    Ok(genu_pipeline::trial::fdk(&args.request())?)
}
