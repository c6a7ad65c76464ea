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

const MARKER: &str = "INCOMPLETE";

fn project(rel: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(rel)
}

/// Rows of a TRC from `from` to `to` s, renumbered, with the header's frame counts.
fn cut_trc(text: &str, from: f64, to: f64) -> String {
    let lines: Vec<&str> = text.lines().collect();
    let rows: Vec<&str> = lines[6..]
        .iter()
        .copied()
        .filter(|l| {
            l.split('\t')
                .nth(1)
                .and_then(|t| t.trim().parse::<f64>().ok())
                .is_some_and(|t| (from..to).contains(&t))
        })
        .collect();
    let mut head: Vec<String> = lines[2].split('\t').map(str::to_string).collect();
    let n = rows.len().to_string();
    head[2] = n.clone();
    head[7] = n;
    let mut out = vec![lines[0].into(), lines[1].into(), head.join("\t")];
    out.extend(lines[3..6].iter().map(|l| l.to_string()));
    for (k, r) in rows.iter().enumerate() {
        let rest = r.split_once('\t').map_or("", |(_, rest)| rest);
        out.push(format!("{}\t{rest}", k + 1));
    }
    out.join("\n") + "\n"
}

/// Rows of a MOT from `from` to `to` s, with the header's row count.
fn cut_mot(text: &str, from: f64, to: f64) -> String {
    let end = text
        .lines()
        .position(|l| l.trim() == "endheader")
        .expect("endheader");
    let lines: Vec<&str> = text.lines().collect();
    let rows: Vec<&str> = lines[end + 2..]
        .iter()
        .copied()
        .filter(|l| {
            l.split_whitespace()
                .next()
                .and_then(|t| t.parse::<f64>().ok())
                .is_some_and(|t| (from..to).contains(&t))
        })
        .collect();
    let mut out: Vec<String> = lines[..end + 2]
        .iter()
        .map(|l| {
            if l.starts_with("nRows") {
                format!("nRows {}", rows.len())
            } else {
                l.to_string()
            }
        })
        .collect();
    out.extend(rows.iter().map(|r| r.to_string()));
    out.join("\n") + "\n"
}

/// A short walking trial folder in `dir`: right stance from 1.4 s to `end` s.
fn short_walk(dir: &Path, end: f64) {
    std::fs::create_dir_all(dir).expect("trial folder");
    let src = project("trials/lenhart2015_walk");
    let read = |f: &str| std::fs::read_to_string(src.join(f)).expect(f);
    let model = project("models/lenhart2015")
        .display()
        .to_string()
        .replace('\\', "/");
    let toml: String = read("trial.toml")
        .lines()
        .map(|l| {
            if l.starts_with("model =") {
                format!("model = \"{model}\"\n")
            } else {
                format!("{l}\n")
            }
        })
        .collect();
    let write = |f: &str, text: String| std::fs::write(dir.join(f), text).expect(f);
    write("trial.toml", toml);
    write("static1.trc", cut_trc(&read("static1.trc"), 0.0, 0.2));
    write(
        "overground_17.trc",
        cut_trc(&read("overground_17.trc"), 1.4, end),
    );
    // The loads a little beyond the markers, as a lab records them.
    write(
        "overground_17_grf.mot",
        cut_mot(&read("overground_17_grf.mot"), 1.35, end + 0.05),
    );
    write(
        "overground_17_ext_loads.xml",
        read("overground_17_ext_loads.xml"),
    );
}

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
