//! Atomic results: `genu run` and the main job killed at several moments
//! leave the previous complete results (or a folder marked incomplete),
//! never a mixed or half-written results folder.
//!
//! The trials are the shipped walking trial cut to 0.2 and 0.25 s of right
//! stance (40 and 50 frames, in the shipped files' own formats, written to
//! a scratch folder), so that one complete run takes a few seconds.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::Instant;

mod support;
use support::short_walk;

const MARKER: &str = "INCOMPLETE";

fn genu(args: &[PathBuf]) -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_genu"));
    c.args(args)
        .arg("--quiet")
        .stdout(Stdio::null())
        .stderr(Stdio::null());
    c
}

/// Every file of a folder (relative path) with its bytes, timing columns aside.
fn snapshot(dir: &Path) -> Vec<(String, usize)> {
    fn walk(root: &Path, dir: &Path, out: &mut Vec<(String, usize)>) {
        for e in std::fs::read_dir(dir).expect("read folder").flatten() {
            let p = e.path();
            if p.is_dir() {
                walk(root, &p, out);
            } else {
                let rel = p.strip_prefix(root).expect("inside").display().to_string();
                let lines = std::fs::read_to_string(&p).map_or(0, |t| t.lines().count());
                out.push((rel, lines));
            }
        }
    }
    let mut out = Vec::new();
    walk(dir, dir, &mut out);
    out.sort();
    out
}

type Snapshot = Vec<(String, usize)>;

/// The state a killed run may leave: the results folder complete, as one
/// of the `complete` runs (the same files with the same rows, no marker),
/// or missing with such results in OUT.replaced (the instant between two
/// renames); OUT.incomplete, if there, marked; nothing else beside them.
/// Returns which complete run it is.
fn check_state(out: &Path, complete: &[Snapshot], when: &str) -> usize {
    let name = out.file_name().unwrap().to_string_lossy().into_owned();
    let parent = out.parent().unwrap();
    let staging = parent.join(format!("{name}.incomplete"));
    let replaced = parent.join(format!("{name}.replaced"));
    let results = if out.is_dir() { out } else { &replaced };
    assert!(
        results.is_dir(),
        "{when}: neither {} nor the previous results aside",
        out.display()
    );
    let found = snapshot(results);
    let which = complete.iter().position(|c| *c == found);
    let Some(which) = which else {
        panic!(
            "{when}: {} is not complete results: {found:?}",
            results.display()
        )
    };
    if staging.exists() {
        assert!(
            staging.join(MARKER).is_file(),
            "{when}: {} is not marked incomplete",
            staging.display()
        );
    }
    for e in std::fs::read_dir(parent).expect("parent").flatten() {
        let n = e.file_name().to_string_lossy().into_owned();
        assert!(
            [
                &name,
                &format!("{name}.incomplete"),
                &format!("{name}.replaced")
            ]
            .contains(&&n)
                || n.starts_with("trials"),
            "{when}: unexpected {n} beside the results"
        );
    }
    which
}

/// One command on two inputs whose results differ in every file (40 and 50
/// frames): each run complete once (exit code 0, its duration), then runs
/// killed (SIGKILL on Unix) at fractions of their duration, each on the
/// input the results folder does not hold, so that a folder mixing the two
/// runs' files is seen; each kill must leave one run's complete results.
fn kill_at_several_points(label: &str, out: &Path, runs: [&[PathBuf]; 2]) {
    let mut complete = Vec::new();
    let mut took = Vec::new();
    for args in runs {
        let t0 = Instant::now();
        let status = genu(args).status().expect("genu runs");
        took.push(t0.elapsed());
        assert!(status.success(), "{label}: complete run failed: {status}");
        assert!(
            !out.join(MARKER).exists(),
            "{label}: complete results marked"
        );
        let c = snapshot(out);
        assert!(
            c.iter()
                .any(|(f, n)| f.ends_with("_fdk_status.csv") && *n > 10),
            "{label}: no FDK results in {c:?}"
        );
        complete.push(c);
    }
    assert_ne!(complete[0], complete[1], "{label}: the two inputs' results");
    eprintln!(
        "{label}: complete runs {:.1} s and {:.1} s",
        took[0].as_secs_f64(),
        took[1].as_secs_f64()
    );
    let mut held = 1;
    let mut interrupted = 0;
    for fraction in [0.05, 0.2, 0.4, 0.6, 0.8, 0.9, 0.97] {
        let next = 1 - held;
        let mut child = genu(runs[next]).spawn().expect("genu starts");
        std::thread::sleep(took[next].mul_f64(fraction));
        child.kill().ok();
        child.wait().expect("reaped");
        let when = format!("{label} killed at {:.0} %", fraction * 100.0);
        held = check_state(out, &complete, &when);
        interrupted += usize::from(held != next);
        eprintln!(
            "{when}: {}",
            if held == next {
                "it had finished"
            } else {
                "the previous results stand"
            }
        );
    }
    assert!(
        interrupted >= 4,
        "{label}: only {interrupted} of 7 runs were killed before they finished"
    );
    let status = genu(runs[0]).status().expect("genu runs");
    assert!(status.success(), "{label}: run after the kills failed");
    assert_eq!(
        check_state(out, &complete, &format!("{label} after the kills")),
        0
    );
    let name = out.file_name().unwrap().to_string_lossy().into_owned();
    assert!(
        !out.with_file_name(format!("{name}.incomplete")).exists(),
        "{label}: staging folder left by a complete run"
    );
}

#[test]
fn killed_runs_leave_the_previous_complete_results_or_a_marked_folder() {
    let root = std::env::temp_dir().join(format!("genu_kill_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&root);
    // The same trial folder name, two lengths of stance.
    let trials = [root.join("trials_a"), root.join("trials_b")];
    short_walk(&trials[0].join("walk"), 1.6);
    short_walk(&trials[1].join("walk"), 1.65);
    let (a, b) = (trials[0].join("walk"), trials[1].join("walk"));
    let out = root.join("run_results");
    let run = |trial: &Path| -> Vec<PathBuf> {
        vec![
            "run".into(),
            trial.to_path_buf(),
            "--out".into(),
            out.clone(),
            "--threads".into(),
            "1".into(),
        ]
    };
    let (ra, rb) = (run(&a), run(&b));
    kill_at_several_points("genu run", &out, [&ra, &rb]);
    std::fs::remove_dir_all(&out).expect("clean");
    let out = root.join("main_results");
    let main = |trials: &Path| -> Vec<PathBuf> {
        vec![
            "run-all".into(),
            "--trials".into(),
            trials.to_path_buf(),
            "--out".into(),
            out.clone(),
            "--threads".into(),
            "1".into(),
        ]
    };
    let (ma, mb) = (main(&trials[0]), main(&trials[1]));
    kill_at_several_points("main job", &out, [&ma, &mb]);
    let _ = std::fs::remove_dir_all(&root);
}
