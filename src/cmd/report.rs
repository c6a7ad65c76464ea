//! `genu report RESULTS_DIR [--reference FILE]`: arguments for
//! genu_pipeline::report.

use std::path::PathBuf;

use anyhow::Result;
use genu_pipeline::say;

#[derive(clap::Args)]
pub struct Args {
    /// Results folder written by the main job.
    pub results: PathBuf,
    /// Reference table plotted with the measures (joint,measure,condition,mean,sd);
    /// default the one the main job copied into RESULTS and named in its run.toml.
    #[arg(long)]
    pub reference: Option<PathBuf>,
}

pub fn run(args: Args) -> Result<()> {
    let out = genu_pipeline::report::rebuild(&args.results, args.reference.as_deref())?;
    say!("report -> {}", out.display());
    Ok(())
}
