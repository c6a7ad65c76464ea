//! `genu validate dynamic-mri`: arguments for genu_pipeline::dynamic_mri.

use std::path::PathBuf;

use anyhow::Result;
use genu_pipeline::dynamic_mri::MriRequest;

use crate::cmd_fdk::FdkArgs;

#[derive(clap::Args)]
pub struct Args {
    #[command(subcommand)]
    pub case: Case,
}

#[derive(clap::Subcommand)]
pub enum Case {
    /// The dynamic-MRI experiments of the Lenhart subject (passive, elastic, inertia).
    DynamicMri(MriArgs),
}

#[derive(clap::Args)]
pub struct MriArgs {
    /// Folder of the experiment's files.
    #[arg(long, default_value = "trials/lenhart2015_dynamic_mri")]
    pub data: PathBuf,
    /// Model folder (the Lenhart knee); default DATA/../../models/lenhart2015 when present, else the embedded default.
    #[arg(long)]
    pub model: Option<PathBuf>,
    /// Output folder, replaced when complete.
    #[arg(long, default_value = "results/dynamic_mri")]
    pub out: PathBuf,
    #[command(flatten)]
    pub fdk: FdkArgs,
}

pub fn run(args: Args) -> Result<()> {
    match args.case {
        Case::DynamicMri(a) => {
            genu_pipeline::dynamic_mri::validate(&MriRequest {
                data: a.data,
                model: a.model,
                out: a.out,
                fdk: a.fdk.settings(),
            })?;
            Ok(())
        }
    }
}
