//! `genu sensitivity TRIAL_DIR` and `genu sensitivity merge`: arguments for
//! genu_pipeline::sensitivity.

use std::path::PathBuf;

use anyhow::{bail, Result};
use genu_pipeline::sensitivity::{Design, FrameSelection, SensitivityRequest};

use crate::cmd_fdk::FdkArgs;

#[derive(clap::Args)]
#[command(args_conflicts_with_subcommands = true)]
pub struct Args {
    #[command(subcommand)]
    pub merge: Option<Merge>,
    /// Trial folder with trial.toml.
    pub trial_dir: Option<PathBuf>,
    /// The dynamic trial of trial.toml to study; needed when it has more than one.
    #[arg(long)]
    pub trial: Option<String>,
    /// Model folder; else trial.toml's `model`, else the embedded default.
    #[arg(long)]
    pub model: Option<PathBuf>,
    /// FDK runs of the whole study (a Saltelli plan takes the largest
    /// multiple of parameters + 2 not above it).
    #[arg(long)]
    pub samples: Option<usize>,
    /// Seed of the sample plan and of the marker noise.
    #[arg(long, default_value_t = 1)]
    pub seed: u32,
    /// Parameter file (TOML, `[[parameter]]` tables); default: the embedded
    /// crates/genu-sensitivity/parameters/default.toml.
    #[arg(long)]
    pub parameters: Option<PathBuf>,
    /// Sample plan: saltelli (Sobol indices) or latin-hypercube (PRCC).
    #[arg(long, value_enum, default_value_t = Plan::Saltelli)]
    pub plan: Plan,
    /// Compute only shard K of N (1-based), for a batch scheduler; `genu
    /// sensitivity merge` combines the parts.
    #[arg(long, value_name = "K/N", value_parser = shard)]
    pub shard: Option<(usize, usize)>,
    /// The trial's frames to solve, FIRST..END (0-based, END excluded; either
    /// may be left out), for a quick study; default: every frame.
    #[arg(long, value_name = "FIRST..END", value_parser = frames)]
    pub frames: Option<(usize, Option<usize>)>,
    /// Solve every STEP-th frame of --frames (or of the trial).
    #[arg(long, value_name = "STEP", default_value_t = 1,
          value_parser = clap::value_parser!(u32).range(1..))]
    pub frame_step: u32,
    /// Output folder, replaced when complete; default results/sensitivity/<trial>.
    #[arg(long)]
    pub out: Option<PathBuf>,
    #[command(flatten)]
    pub fdk: FdkArgs,
}

#[derive(clap::ValueEnum, Clone, Copy)]
pub enum Plan {
    Saltelli,
    LatinHypercube,
}

#[derive(clap::Subcommand)]
pub enum Merge {
    /// Combine the shards of one study (each `--shard K/N` folder once) into
    /// the files of the unsharded study.
    Merge {
        /// The shards' folders, in any order.
        #[arg(required = true)]
        parts: Vec<PathBuf>,
        /// Output folder, replaced when complete.
        #[arg(long)]
        out: PathBuf,
    },
}

fn shard(s: &str) -> Result<(usize, usize), String> {
    let parsed = s
        .split_once('/')
        .and_then(|(k, n)| Some((k.trim().parse().ok()?, n.trim().parse().ok()?)));
    match parsed {
        Some((k, n)) if k >= 1 && k <= n => Ok((k, n)),
        _ => Err(format!("'{s}' is not K/N with 1 <= K <= N")),
    }
}

fn frames(s: &str) -> Result<(usize, Option<usize>), String> {
    let bad = || format!("'{s}' is not FIRST..END (e.g. 0..40, 10.. or ..40)");
    let (a, b) = s.split_once("..").ok_or_else(bad)?;
    let first = match a.trim() {
        "" => 0,
        a => a.parse().map_err(|_| bad())?,
    };
    let end = match b.trim() {
        "" => None,
        b => Some(b.parse().map_err(|_| bad())?),
    };
    match end {
        Some(e) if e <= first => Err(format!("'{s}': END must be after FIRST")),
        _ => Ok((first, end)),
    }
}

pub fn run(args: Args) -> Result<()> {
    if let Some(Merge::Merge { parts, out }) = args.merge {
        genu_pipeline::sensitivity::merge(&parts, &out)?;
        return Ok(());
    }
    let (Some(trial_dir), Some(samples)) = (args.trial_dir, args.samples) else {
        bail!("genu sensitivity needs TRIAL_DIR and --samples N (or `merge PARTS... --out DIR`)");
    };
    genu_pipeline::sensitivity::run(&SensitivityRequest {
        trial_dir,
        trial: args.trial,
        model: args.model,
        samples,
        seed: args.seed,
        parameters: args.parameters,
        design: match args.plan {
            Plan::Saltelli => Design::Saltelli,
            Plan::LatinHypercube => Design::LatinHypercube,
        },
        shard: args.shard.unwrap_or((1, 1)),
        out: args.out,
        frames: {
            let (first, end) = args.frames.unwrap_or((0, None));
            FrameSelection {
                first,
                end,
                step: args.frame_step as usize,
            }
        },
        fdk: args.fdk.settings(),
    })?;
    Ok(())
}
