//! `genu mko TRIAL_DIR`: arguments for genu_pipeline::mko.

use std::path::PathBuf;

use anyhow::Result;
use genu_pipeline::mko::MkoRequest;

#[derive(clap::Args)]
pub struct Args {
    /// Trial folder with trial.toml.
    pub trial_dir: PathBuf,
    /// Model folder; else trial.toml's `model`, else the embedded default.
    #[arg(long)]
    pub model: Option<PathBuf>,
    /// Output folder; default TRIAL_DIR/mko.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Report the time of each stage and the frames per second of the solver.
    #[arg(long)]
    pub timings: bool,
}

pub fn run(args: Args) -> Result<()> {
    Ok(genu_pipeline::mko::run(&MkoRequest {
        trial_dir: args.trial_dir,
        model: args.model,
        out: args.out,
        timings: args.timings,
    })?)
}
