//! `genu mko TRIAL_DIR`: multibody kinematics optimisation of a trial folder.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::{Context, Result};
use genu_model::MotionType;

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
    let t_start = Instant::now();
    let cfg = genu_mko::TrialConfig::read(&args.trial_dir)?;
    let loaded = genu_pipeline::models::load_for_trial(
        args.model.as_deref(),
        &args.trial_dir,
        cfg.model.as_deref(),
    )?;
    let model = &loaded.model;
    let t_model = t_start.elapsed().as_secs_f64();
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| args.trial_dir.join("mko"));
    let staged = genu_pipeline::results::Staged::begin(&out)?;
    let t0 = Instant::now();
    let p = genu_mko::process_folder(model, &args.trial_dir, &cfg)?;
    let t_process = t0.elapsed().as_secs_f64();
    let t1 = Instant::now();
    genu_mko::write_processed(model, &p, staged.dir())
        .with_context(|| format!("writing {}", out.display()))?;
    staged.commit()?;
    let t_write = t1.elapsed().as_secs_f64();
    genu_pipeline::say!("model: {}", loaded.source);
    if let Some(c) = &p.calibration {
        let worst = c.moved.iter().map(|(_, d)| *d).fold(0.0, f64::max);
        genu_pipeline::say!("calibration on '{}': pose marker RMS {:.2} mm (max {:.2} mm, {} markers); {} technical markers located (largest move {:.1} mm)", cfg.standing.as_ref().map_or("", |s| s.name.as_str()), c.pose_fit.rms * 1e3, c.pose_fit.max * 1e3, c.pose_fit.used, c.moved.len(), worst * 1e3);
    }
    let mut frames = 0usize;
    let mut solve = 0.0;
    for (data, fit, _) in &p.trials {
        let (mean, max_rms) = fit.rms_summary();
        let max = fit
            .frames
            .iter()
            .map(|f| f.max)
            .filter(|v| v.is_finite())
            .fold(0.0, f64::max);
        let used_min = fit.frames.iter().map(|f| f.used).min().unwrap_or(0);
        let flagged = fit.flagged();
        genu_pipeline::say!("{}: {} frames, markers used {}..{} of {}, marker RMS mean {:.2} mm (worst frame {:.2} mm), max error {:.2} mm, {} flagged frame(s)", fit.name, fit.q.len(), used_min, fit.frames.iter().map(|f| f.used).max().unwrap_or(0), fit.marker_names.len(), mean * 1e3, max_rms * 1e3, max * 1e3, flagged.len());
        if args.timings {
            let it: Vec<usize> = fit.frames.iter().map(|f| f.iterations).collect();
            genu_pipeline::say!(
                "  solver: {:.0} frames/s, iterations per frame mean {:.1}, max {}",
                fit.frames_per_second(),
                it.iter().sum::<usize>() as f64 / it.len().max(1) as f64,
                it.iter().max().unwrap_or(&0)
            );
        }
        for &f in flagged.iter().take(5) {
            genu_pipeline::say!(
                "  flagged frame {} (t = {:.3} s): {}",
                f + 1,
                fit.times[f],
                fit.frames[f].flag.as_deref().unwrap_or("")
            );
        }
        if let Some(truth) = &data.truth {
            let mut parts = Vec::new();
            for (k, label) in truth.labels.iter().enumerate() {
                let Some(c) = model.coordinate(label) else {
                    continue;
                };
                let rot = model.coordinates[c].motion == MotionType::Rotational;
                let n = fit.q.len().min(truth.rows.len());
                let d2: f64 = (0..n)
                    .map(|f| {
                        let t = truth.rows[f][k];
                        let t = if rot && truth.in_degrees == Some(true) {
                            t.to_radians()
                        } else {
                            t
                        };
                        (fit.q[f][c] - t).powi(2)
                    })
                    .sum();
                let rms = (d2 / n.max(1) as f64).sqrt();
                parts.push(if rot {
                    format!("{label} {:.2} deg", rms.to_degrees())
                } else {
                    format!("{label} {:.1} mm", rms * 1e3)
                });
            }
            genu_pipeline::say!("  RMS error against the truth: {}", parts.join(", "));
        }
        frames += fit.q.len();
        solve += fit.solve_seconds;
    }
    if args.timings {
        genu_pipeline::say!("timings: model {:.3} s, read + calibrate + solve + differentiate {:.3} s, write {:.3} s", t_model, t_process, t_write);
        genu_pipeline::say!(
            "solver: {} frames in {:.4} s = {:.0} frames/s (frame loop alone)",
            frames,
            solve,
            frames as f64 / solve.max(1e-12)
        );
    }
    genu_pipeline::say!("wrote {}", out.display());
    Ok(())
}
