//! `genu synth lunge --out DIR`: the virtual lab's standing and lunge trials.

use std::path::PathBuf;

use anyhow::{Context, Result};

#[derive(clap::Args)]
pub struct Args {
    #[command(subcommand)]
    pub what: What,
}

#[derive(clap::Subcommand)]
pub enum What {
    /// A standing trial and single-leg right lunges to 20, 45, 60 and 90 deg (C3D, true coordinates, trial.toml).
    Lunge(LungeArgs),
}

#[derive(clap::Args)]
pub struct LungeArgs {
    /// Output folder (created).
    #[arg(long)]
    pub out: PathBuf,
    /// Model folder; the embedded default (Lenhart 2015) when omitted.
    #[arg(long)]
    pub model: Option<PathBuf>,
    /// Seed of the noise, artefact directions and marker placement errors.
    #[arg(long, default_value_t = genu_synth::SynthConfig::default().seed)]
    pub seed: u64,
    /// Exact markers: no noise, artefact, gap or placement error.
    #[arg(long)]
    pub exact: bool,
}

pub fn run(args: Args) -> Result<()> {
    match args.what {
        What::Lunge(a) => {
            let model = genu_pipeline::models::load(a.model.as_deref())?;
            let cfg = genu_synth::SynthConfig {
                seed: a.seed,
                ..if a.exact {
                    genu_synth::SynthConfig::exact()
                } else {
                    Default::default()
                }
            };
            let lab = genu_synth::generate(&model.model, &cfg)?;
            genu_synth::write(&model.model, &lab, &a.out)
                .with_context(|| format!("writing {}", a.out.display()))?;
            for t in &lab.trials {
                let fz: f64 = t.force.iter().map(|f| f.z).fold(0.0, f64::max);
                genu_pipeline::say!("{:<10} {:>4} frames at {} Hz, {} markers, plate peak vertical force {:.0} N ({:.0}% of body weight)", t.name, t.markers.n_frames(), t.markers.rate, t.markers.n_markers(), fz, 100.0 * fz / (model.model.total_mass() * 9.80665));
            }
            genu_pipeline::say!(
                "wrote {} (model {}, seed {})",
                a.out.display(),
                model.source,
                cfg.seed
            );
            Ok(())
        }
    }
}
