//! `genu validate dynamic-mri`: arguments for genu_pipeline::dynamic_mri.

use std::path::PathBuf;

use anyhow::{Context, Result};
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
    /// The implant pose of a gait trial's right cycles against fluoroscopy (genu_eval::fluoroscopy).
    Fluoroscopy(FluoroArgs),
    /// OpenSim-JAM's ForsimTool cases on the same knee against its results (genu_pipeline::jam).
    Jam(crate::cmd_validate_jam::JamArgs),
}

#[derive(clap::Args)]
pub struct FluoroArgs {
    /// Trial folder: its trial.toml names the model, the trial's loads and,
    /// under `[dynamic.fluoroscopy]`, the measured cycle and its frames.
    #[arg(long, default_value = "trials/grand_challenge_dm")]
    pub trial_dir: PathBuf,
    /// Where `genu run` wrote the trial's FDK files (<trial>_coordinates.sto, <trial>_fdk_status.csv).
    #[arg(long, default_value = "results/grand_challenge_dm")]
    pub results: PathBuf,
    /// A cycle with a longer gap between converged frames is left out (s).
    #[arg(long, default_value_t = genu_pipeline::fluoroscopy::MAX_GAP)]
    pub max_gap: f64,
    #[arg(long, default_value = "results/fluoroscopy")]
    pub out: PathBuf,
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
        Case::Fluoroscopy(a) => fluoroscopy(&a),
        Case::Jam(a) => crate::cmd_validate_jam::run(a),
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

/// `genu validate fluoroscopy`: the trial folder's fluoroscopy entry
/// against its FDK results (genu_pipeline::fluoroscopy).
pub fn fluoroscopy(a: &FluoroArgs) -> Result<()> {
    use genu_pipeline::fluoroscopy as fl;
    let cfg = genu_mko::TrialConfig::read(&a.trial_dir)?;
    let loaded = genu_pipeline::models::load_for_trial(None, &a.trial_dir, cfg.model.as_deref())?;
    let mut req = fl::request_for(&a.trial_dir, &cfg, &a.results, &a.out).with_context(|| {
        format!(
            "{}: no dynamic trial has a [dynamic.fluoroscopy] entry",
            a.trial_dir.display()
        )
    })?;
    req.max_gap = a.max_gap;
    let s = fl::validate(&loaded.model, &cfg, &req)?;
    println!(
        "{}: {} heel strikes at {} N, {} cycles compared, {} left out (gaps), {} of {} frames converged",
        req.trial, s.strikes, req.entry.heel_strike_force, s.cycles, s.skipped, s.converged.0, s.converged.1
    );
    print!("{}", s.rms_csv);
    println!("wrote {}", a.out.display());
    Ok(())
}
