//! What a run tells its user beyond the files: the flagged frames of each
//! trial on stderr (counted by reason; every one with `--verbose`), and the
//! outcome the command's exit code reports.

use crate::jobs::TrialRun;
use crate::log::{verbosity, Verbosity};

/// How a command that ran trials ended.
#[derive(Debug, Default, Clone, PartialEq, Eq)]
pub struct Outcome {
    /// Trials run.
    pub trials: usize,
    /// The trials ("folder / trial") without a single valid frame: their
    /// files are written, but they hold no result.
    pub without_valid_frame: Vec<String>,
}

impl Outcome {
    /// Every trial has at least one valid frame.
    pub fn success(&self) -> bool {
        self.without_valid_frame.is_empty()
    }
}

/// Why frame `k` of a run is flagged; None when it is valid.
pub fn flag_reason(run: &TrialRun, k: usize) -> Option<String> {
    run.flags.get(k).cloned().flatten().map(|f| f.to_string())
}

/// The stderr lines of a run's flagged frames: none when every frame is
/// valid; one line with the count per reason (and the first frames), and
/// with `verbose` one more line per flagged frame.
pub fn flagged_lines(run: &TrialRun, verbose: bool) -> Vec<String> {
    let flagged: Vec<(usize, String)> = (0..run.results.len())
        .filter_map(|k| flag_reason(run, k).map(|r| (k, r)))
        .collect();
    if flagged.is_empty() {
        return Vec::new();
    }
    let mut reasons: Vec<(&str, usize)> = Vec::new();
    for (_, r) in &flagged {
        match reasons.iter_mut().find(|(s, _)| *s == r.as_str()) {
            Some((_, n)) => *n += 1,
            None => reasons.push((r, 1)),
        }
    }
    let n = run.results.len();
    let none = if flagged.len() == n {
        ", no valid frame"
    } else {
        ""
    };
    const SHOWN: usize = 8;
    let frames: Vec<String> = flagged
        .iter()
        .take(SHOWN)
        .map(|(k, _)| (k + 1).to_string())
        .collect();
    let more = if flagged.len() > SHOWN { ", ..." } else { "" };
    let mut lines = vec![format!(
        "{}: {} / {}: {} of {n} frames flagged{none}: {} (frames {}{more})",
        if flagged.len() == n {
            "error"
        } else {
            "warning"
        },
        run.folder,
        run.input.name,
        flagged.len(),
        reasons
            .iter()
            .map(|(r, c)| format!("{c} {r}"))
            .collect::<Vec<_>>()
            .join("; "),
        frames.join(", ")
    )];
    if verbose {
        for (k, r) in &flagged {
            let t = run.input.times.get(*k).copied().unwrap_or(f64::NAN);
            lines.push(format!("  frame {} (t = {t:.3} s): {r}", k + 1));
        }
    }
    lines
}

/// Prints every run's flagged frames on stderr; the outcome of the runs.
pub fn report(runs: &[TrialRun]) -> Outcome {
    let verbose = verbosity() == Verbosity::Verbose;
    let mut outcome = Outcome {
        trials: runs.len(),
        ..Outcome::default()
    };
    for run in runs {
        for line in flagged_lines(run, verbose) {
            eprintln!("{line}");
        }
        if run.valid() == 0 {
            outcome
                .without_valid_frame
                .push(format!("{} / {}", run.folder, run.input.name));
        }
    }
    outcome
}

#[cfg(test)]
mod tests {
    use super::*;
    use genu_fdk::checks::{Flag, Limits};
    use genu_fdk::trial::TrialInput;
    use genu_fdk::FdkError;

    fn run_of(results: Vec<std::result::Result<genu_fdk::FrameResult, FdkError>>) -> TrialRun {
        let flags = results
            .iter()
            .map(|r| r.as_ref().err().map(|e| Flag::Failed(e.to_string())))
            .collect();
        flagged_run(results, flags)
    }

    fn flagged_run(
        results: Vec<std::result::Result<genu_fdk::FrameResult, FdkError>>,
        flags: Vec<Option<Flag>>,
    ) -> TrialRun {
        let n = results.len();
        TrialRun {
            folder: "walk".into(),
            input: TrialInput {
                name: "overground".into(),
                times: (0..n).map(|k| k as f64 * 0.01).collect(),
                q: vec![Vec::new(); n],
                qd: vec![Vec::new(); n],
                qdd: vec![Vec::new(); n],
                loads: vec![Vec::new(); n],
                muscle_inputs: Vec::new(),
            },
            results,
            flags,
            limits: Limits::default(),
            bundle_names: Vec::new(),
            site_names: Vec::new(),
            mko_seconds: 0.0,
            fdk_seconds: 0.0,
        }
    }

    /// A trial whose frames all failed: one line counting each reason, one
    /// more per frame with --verbose, and an outcome that fails.
    #[test]
    fn a_trial_without_a_valid_frame_is_counted_by_reason_and_fails() {
        let e = |m: &str| Err(FdkError::Input(m.into()));
        let run = run_of(vec![e("no load"), e("no load"), e("NaN coordinate")]);
        let lines = flagged_lines(&run, false);
        assert_eq!(lines.len(), 1, "{lines:?}");
        assert!(
            lines[0].contains("3 of 3 frames flagged, no valid frame")
                && lines[0].contains("2 frame input: no load")
                && lines[0].contains("1 frame input: NaN coordinate")
                && lines[0].contains("frames 1, 2, 3"),
            "{}",
            lines[0]
        );
        let verbose = flagged_lines(&run, true);
        assert_eq!(verbose.len(), 4);
        assert!(
            verbose[3].contains("frame 3 (t = 0.020 s)"),
            "{}",
            verbose[3]
        );
        let outcome = report(&[run]);
        assert!(!outcome.success());
        assert_eq!(outcome.without_valid_frame, ["walk / overground"]);
        assert!(report(&[run_of(Vec::new())]).without_valid_frame.len() == 1);
    }

    /// A converged frame at `flexion` (rad), all else zero.
    fn converged_at(flexion: f64) -> genu_fdk::FrameResult {
        let mut measures = genu_kinematics::measures::ClinicalMeasures::default();
        measures.tf.flexion = flexion;
        let zero = genu_dynamics::Residuals {
            generalised: [0.0; 6],
            force: Default::default(),
            moment: Default::default(),
            point: Default::default(),
        };
        genu_fdk::FrameResult {
            converged: true,
            stop: None,
            iterations: 1,
            evaluations: 1,
            z: Vec::new(),
            q: Vec::new(),
            residual_force: 0.0,
            residual_moment: 0.0,
            tolerance_force: 1.0,
            tolerance_moment: 1.0,
            recruitment: genu_recruitment::Status::Solved,
            muscle_forces: Vec::new(),
            activations: Vec::new(),
            max_activation: 0.5,
            reserve_forces: Vec::new(),
            pelvis: zero,
            bundle_forces: Vec::new(),
            tendon_force: 0.0,
            sites: Vec::new(),
            measures,
            elapsed: std::time::Duration::ZERO,
        }
    }

    /// Converged frames that a check flagged are left out of what the
    /// evaluation and the counts use, and counted by reason on stderr.
    #[test]
    fn flagged_converged_frames_are_left_out_of_summaries() {
        let results = (1..=4).map(|k| Ok(converged_at(k as f64 * 0.1))).collect();
        let flags = vec![
            None,
            Some(Flag::Unsupported("calcn_r".into())),
            Some(Flag::Overloaded),
            None,
        ];
        let run = flagged_run(results, flags);
        assert_eq!(run.converged(), 4);
        assert_eq!(run.valid(), 2);
        let kept: Vec<f64> = run.valid_frames().map(|f| f.measures.tf.flexion).collect();
        assert_eq!(kept, [0.1, 0.4]);
        let lines = flagged_lines(&run, false);
        assert!(
            lines[0].contains("2 of 4 frames flagged")
                && lines[0].contains("1 calcn_r on the ground without a measured load")
                && lines[0].contains("1 recruitment overloaded")
                && lines[0].contains("frames 2, 3"),
            "{}",
            lines[0]
        );
        assert!(report(&[run]).success());
    }
}
