//! `genu report RESULTS_DIR [--reference FILE]`: rebuilds report.html from the
//! files an earlier run left in the results folder, without recomputing.

use std::path::PathBuf;

use anyhow::{Context, Result};

#[derive(clap::Args)]
pub struct Args {
    /// Results folder written by the main job.
    pub results: PathBuf,
    /// Reference table plotted with the measures (joint,measure,condition,mean,sd).
    #[arg(long, default_value = "trials/reference/biplanar_lunge_reference.csv")]
    pub reference: PathBuf,
}

pub fn run(args: Args) -> Result<()> {
    let reference = args.reference.is_file().then_some(args.reference.as_path());
    if reference.is_none() {
        eprintln!(
            "warning: reference table {} not found; plots without reference points",
            args.reference.display()
        );
    }
    let out = genu_report::write_report(&args.results, reference)
        .with_context(|| format!("building the report from {}", args.results.display()))?;
    println!("report -> {}", out.display());
    Ok(())
}
