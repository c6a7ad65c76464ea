//! `genu mko TRIAL_DIR`: multibody kinematics optimisation of a trial
//! folder, its files (genu_mko::write_processed) and its summary.

use std::path::PathBuf;
use std::time::Instant;

use genu_model::MotionType;

use crate::results::Staged;
use crate::{say, Result, ResultExt};

/// What `genu mko` is asked to do.
#[derive(Debug, Clone, Default)]
pub struct MkoRequest {
    /// Trial folder with trial.toml.
    pub trial_dir: PathBuf,
    /// Model folder; else trial.toml's `model`, else the embedded default.
    pub model: Option<PathBuf>,
    /// Output folder; default TRIAL_DIR/mko.
    pub out: Option<PathBuf>,
    /// Report the time of each stage and the frames per second of the solver.
    pub timings: bool,
}

/// `genu mko`: calibration and MKO of `req.trial_dir` into its output
/// folder (default TRIAL_DIR/mko, replaced when complete), with a summary
/// per trial (and its RMS error against the truth when the trial has one).
pub fn run(args: &MkoRequest) -> Result<()> {
    let t_start = Instant::now();
    let cfg = crate::trial::read_config(&args.trial_dir, &[])?;
    let loaded = crate::models::load_for_trial(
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
    let staged = Staged::begin(&out)?;
    let t0 = Instant::now();
    let p = genu_mko::process_folder(model, &args.trial_dir, &cfg)
        .step(|| format!("trial folder {}", args.trial_dir.display()))?;
    let t_process = t0.elapsed().as_secs_f64();
    let t1 = Instant::now();
    genu_mko::write_processed(model, &p, staged.dir())
        .step(|| format!("writing {}", out.display()))?;
    staged.commit()?;
    let t_write = t1.elapsed().as_secs_f64();
    say!("model: {}", loaded.source);
    if let Some(c) = &p.calibration {
        let worst = c.moved.iter().map(|(_, d)| *d).fold(0.0, f64::max);
        say!("calibration on '{}': pose marker RMS {:.2} mm (max {:.2} mm, {} markers); {} technical markers located (largest move {:.1} mm)", cfg.standing.as_ref().map_or("", |s| s.name.as_str()), c.pose_fit.rms * 1e3, c.pose_fit.max * 1e3, c.pose_fit.used, c.moved.len(), worst * 1e3);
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
        say!("{}: {} frames, markers used {}..{} of {}, marker RMS mean {:.2} mm (worst frame {:.2} mm), max error {:.2} mm, {} flagged frame(s)", fit.name, fit.q.len(), used_min, fit.frames.iter().map(|f| f.used).max().unwrap_or(0), fit.marker_names.len(), mean * 1e3, max_rms * 1e3, max * 1e3, flagged.len());
        if args.timings {
            let it: Vec<usize> = fit.frames.iter().map(|f| f.iterations).collect();
            say!(
                "  solver: {:.0} frames/s, iterations per frame mean {:.1}, max {}",
                fit.frames_per_second(),
                it.iter().sum::<usize>() as f64 / it.len().max(1) as f64,
                it.iter().max().unwrap_or(&0)
            );
        }
        for &f in flagged.iter().take(5) {
            say!(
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
            say!("  RMS error against the truth: {}", parts.join(", "));
        }
        frames += fit.q.len();
        solve += fit.solve_seconds;
    }
    if args.timings {
        say!("timings: model {:.3} s, read + calibrate + solve + differentiate {:.3} s, write {:.3} s", t_model, t_process, t_write);
        say!(
            "solver: {} frames in {:.4} s = {:.0} frames/s (frame loop alone)",
            frames,
            solve,
            frames as f64 / solve.max(1e-12)
        );
    }
    say!("wrote {}", out.display());
    Ok(())
}
