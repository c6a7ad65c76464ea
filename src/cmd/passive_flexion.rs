//! `genu passive-flexion`: the cadaver-study passive flexion of the knee
//! (docs/method.md section 10, last item) on a model's natural knee.

use std::path::PathBuf;

use anyhow::{Context, Result};
use genu_passive::{sweep, PassiveKnee, SolveOptions};

#[derive(clap::Args)]
pub struct Args {
    /// Model folder (default: the embedded Lenhart 2015 model).
    #[arg(long)]
    model: Option<PathBuf>,
    /// First knee flexion (deg).
    #[arg(long, default_value_t = 0.0)]
    from: f64,
    /// Last knee flexion (deg).
    #[arg(long, default_value_t = 130.0)]
    to: f64,
    /// Flexion step (deg).
    #[arg(long, default_value_t = 1.0)]
    step: f64,
    /// Compression along the tibial axis (N).
    #[arg(long, default_value_t = 10.0)]
    compression: f64,
    /// Folder for the tables (passive_flexion.csv, ligament_bundles.csv,
    /// coupling.csv, summary.txt); none written without it.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Hold the patella out of the sweep: its contact and ligaments do not
    /// act, it follows the tendon with its default parameters.
    #[arg(long)]
    fixed_patella: bool,
}

pub fn run(args: Args) -> Result<()> {
    let loaded = genu_pipeline::models::load(args.model.as_deref())?;
    let knee = PassiveKnee::new(
        &loaded.model,
        |f| loaded.mesh(f).map_err(|e| e.to_string()),
        args.compression,
        !args.fixed_patella,
    )
    .with_context(|| format!("building the passive knee of {}", loaded.source))?;
    let start = std::time::Instant::now();
    let result = sweep::sweep(
        &knee,
        args.from,
        args.to,
        args.step,
        &SolveOptions::default(),
    );
    let elapsed = start.elapsed();
    genu_pipeline::say!(
        "model: {}; compression {} N; patella {}",
        loaded.source,
        args.compression,
        if args.fixed_patella {
            "held out"
        } else {
            "free"
        }
    );
    let summary = sweep::summary(&knee, &result.poses);
    print!("{summary}");
    genu_pipeline::say!("sweep time {:.3} s", elapsed.as_secs_f64());
    if let Some(dir) = &args.out {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
        let write = |name: &str, text: String| {
            std::fs::write(dir.join(name), text)
                .with_context(|| format!("writing {}", dir.join(name).display()))
        };
        write(
            "passive_flexion.csv",
            sweep::kinematics_table(&knee, &result.poses),
        )?;
        write(
            "ligament_bundles.csv",
            sweep::bundle_table(&knee, &result.poses),
        )?;
        write("coupling.csv", sweep::coupling_table(&knee, &result.poses))?;
        write("summary.txt", summary)?;
        genu_pipeline::say!("tables written to {}", dir.display());
    }
    match result.failure {
        Some(e) => Err(e.into()),
        None => Ok(()),
    }
}
