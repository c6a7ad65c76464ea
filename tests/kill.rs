//! Atomic results: `genu run` and the main job killed at several moments
//! leave the previous complete results (or a folder marked incomplete),
//! never a mixed or half-written results folder.
//!
//! The trial is the shipped walking trial cut to 0.2 s of right stance (40
//! frames, as the shipped files' own format, written to a scratch folder),
//! so that one complete run takes a few seconds.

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

/// A short walking trial folder in `dir`.
fn short_walk(dir: &Path) {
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
        cut_trc(&read("overground_17.trc"), 1.4, 1.6),
    );
    // The loads a little beyond the markers, as a lab records them.
    write(
        "overground_17_grf.mot",
        cut_mot(&read("overground_17_grf.mot"), 1.35, 1.65),
    );
    write(
        "overground_17_ext_loads.xml",
        read("overground_17_ext_loads.xml"),
    );
}

fn genu(args: &[&Path]) -> Command {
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

/// The state a killed run may leave: the results folder complete (as
/// `complete`: the same files, the same rows, no marker), or missing with
/// the complete previous results in OUT.replaced (the instant between two
/// renames); OUT.incomplete, if there, marked; nothing else beside them.
fn check_state(out: &Path, complete: &[(String, usize)], when: &str) {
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
    assert_eq!(
        snapshot(results),
        complete,
        "{when}: {} is not the complete results",
        results.display()
    );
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
                || n == "trials",
            "{when}: unexpected {n} beside the results"
        );
    }
}

/// One command: a complete run (exit code 0, its duration T), then runs
/// killed (SIGKILL on Unix) at fractions of T, each leaving the complete
/// results; then a complete run again over what the kills left.
fn kill_at_several_points(label: &str, out: &Path, args: &[&Path]) {
    let t0 = Instant::now();
    let status = genu(args).status().expect("genu runs");
    let full = t0.elapsed();
    assert!(status.success(), "{label}: complete run failed: {status}");
    assert!(
        !out.join(MARKER).exists(),
        "{label}: complete results marked"
    );
    let complete = snapshot(out);
    assert!(
        complete
            .iter()
            .any(|(f, n)| f.ends_with("_fdk_status.csv") && *n > 10),
        "{label}: no FDK results in {complete:?}"
    );
    eprintln!("{label}: complete run {:.1} s", full.as_secs_f64());
    for fraction in [0.05, 0.2, 0.4, 0.6, 0.8, 0.9, 0.97] {
        let mut child = genu(args).spawn().expect("genu starts");
        std::thread::sleep(full.mul_f64(fraction));
        let finished = child.try_wait().expect("wait").is_some();
        child.kill().ok();
        child.wait().expect("reaped");
        check_state(
            out,
            &complete,
            &format!(
                "{label} killed at {:.0} % (finished: {finished})",
                fraction * 100.0
            ),
        );
    }
    let status = genu(args).status().expect("genu runs");
    assert!(status.success(), "{label}: run after the kills failed");
    check_state(out, &complete, &format!("{label} after the kills"));
    assert!(
        !out.with_file_name(format!(
            "{}.incomplete",
            out.file_name().unwrap().to_string_lossy()
        ))
        .exists(),
        "{label}: staging folder left by a complete run"
    );
}

#[test]
fn killed_runs_leave_the_previous_complete_results_or_a_marked_folder() {
    let root = std::env::temp_dir().join(format!("genu_kill_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&root);
    let trials = root.join("trials");
    let trial = trials.join("walk");
    short_walk(&trial);
    let run_out = root.join("run_results");
    kill_at_several_points(
        "genu run",
        &run_out,
        &[
            Path::new("run"),
            &trial,
            Path::new("--out"),
            &run_out,
            Path::new("--threads"),
            Path::new("1"),
        ],
    );
    std::fs::remove_dir_all(&run_out).expect("clean");
    let main_out = root.join("main_results");
    kill_at_several_points(
        "main job",
        &main_out,
        &[
            Path::new("run-all"),
            Path::new("--trials"),
            &trials,
            Path::new("--out"),
            &main_out,
            Path::new("--threads"),
            Path::new("1"),
        ],
    );
    let _ = std::fs::remove_dir_all(&root);
}
