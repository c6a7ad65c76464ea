//! The main job (`genu` with no command): arguments for genu_pipeline::main_job.

use std::path::PathBuf;

use anyhow::Result;
use genu_pipeline::main_job::MainJob;
use genu_pipeline::Outcome;

use crate::cmd_fdk::FdkArgs;

#[derive(clap::Args)]
pub struct Args {
    /// Folder whose sub-folders with a trial.toml are processed.
    #[arg(long, default_value = "trials")]
    pub trials: PathBuf,
    /// Output folder, replaced when the job is complete (written meanwhile to OUT.incomplete).
    #[arg(long, default_value = "results")]
    pub out: PathBuf,
    /// Reference table for the lunge trials (joint,measure,condition,mean,sd);
    /// default TRIALS/reference/biplanar_lunge_reference.csv when present.
    #[arg(long)]
    pub reference: Option<PathBuf>,
    #[command(flatten)]
    pub fdk: FdkArgs,
}

pub fn run(args: Args) -> Result<Outcome> {
    Ok(genu_pipeline::main_job::run(&MainJob {
        trials: args.trials,
        out: args.out,
        reference: args.reference,
        fdk: args.fdk.settings(),
    })?)
}
