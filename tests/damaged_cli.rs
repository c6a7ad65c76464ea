//! End-to-end `genu mko` on the damaged inputs of issue 16 that once ran for
//! minutes or ended with exit code 0 and wrong numbers: each must now exit
//! non-zero, name the damaged file, and take no longer than 5 times the
//! undamaged run. (The full damaged-input suite, at the loaders, is
//! crates/genu-mko/tests/damaged_inputs.rs.)

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// A copy of a shipped trial folder with trial.toml's model path made
/// absolute.
fn copy_trial(name: &str, tag: &str) -> PathBuf {
    let src = root().join("trials").join(name);
    let dst = std::env::temp_dir().join(format!("genu_cli_{}_{name}_{tag}", std::process::id()));
    std::fs::remove_dir_all(&dst).ok();
    std::fs::create_dir_all(&dst).unwrap();
    for e in std::fs::read_dir(&src).unwrap() {
        let p = e.unwrap().path();
        std::fs::copy(&p, dst.join(p.file_name().unwrap())).unwrap();
    }
    let model = root().join("models/lenhart2015").display().to_string();
    let toml = std::fs::read_to_string(dst.join("trial.toml"))
        .unwrap()
        .replace("\"../../models/lenhart2015\"", &format!("{model:?}"));
    std::fs::write(dst.join("trial.toml"), toml).unwrap();
    dst
}

fn substitute(dir: &Path, file: &str, edit: impl Fn(String) -> String) {
    let p = dir.join(file);
    let before = std::fs::read_to_string(&p).unwrap();
    let after = edit(before.clone());
    assert_ne!(before, after, "{file}: the damage changes nothing");
    std::fs::write(p, after).unwrap();
}

/// `genu mko DIR`: exit success, stderr and wall time.
fn mko(dir: &Path) -> (bool, String, Duration) {
    let t = Instant::now();
    let out = Command::new(env!("CARGO_BIN_EXE_genu"))
        .arg("mko")
        .arg(dir)
        .arg("--out")
        .arg(dir.join("out"))
        .env_remove("RUST_BACKTRACE")
        .output()
        .unwrap();
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
        t.elapsed(),
    )
}

/// A damage: its name, the file it edits, the edit, and what the error must name.
type Damage<'a> = (&'a str, &'a str, &'a dyn Fn(String) -> String, &'a str);

/// Runs the undamaged folder (trial.toml edited by `prepare`), then each
/// damage on a fresh copy: every one must fail naming its file, within 5
/// times the undamaged time.
fn check(trial: &str, prepare: &dyn Fn(String) -> String, damages: &[Damage]) {
    let fresh = |tag: &str| {
        let dir = copy_trial(trial, tag);
        let toml = std::fs::read_to_string(dir.join("trial.toml")).unwrap();
        std::fs::write(dir.join("trial.toml"), prepare(toml)).unwrap();
        dir
    };
    let base_dir = fresh("base");
    let (ok, err, base) = mko(&base_dir);
    assert!(ok, "undamaged {trial}: {err}");
    std::fs::remove_dir_all(&base_dir).ok();
    for (i, (case, file, edit, names)) in damages.iter().enumerate() {
        let dir = fresh(&format!("case{i}"));
        substitute(&dir, file, edit);
        let (ok, err, t) = mko(&dir);
        println!("{case}: {t:?} (undamaged {base:?}): {}", err.trim());
        assert!(!ok, "{case}: exit code 0");
        assert!(err.contains(names), "{case}: '{names}' not in: {err}");
        assert!(t < base * 5, "{case}: {t:?} against {base:?} undamaged");
        std::fs::remove_dir_all(&dir).ok();
    }
}

/// Line `k` (0-based, after `header` lines) with its first `n` tab fields replaced.
fn with_row(text: &str, header: usize, k: usize, edit: impl Fn(&mut Vec<String>)) -> String {
    let mut lines: Vec<String> = text.lines().map(str::to_string).collect();
    let mut fields: Vec<String> = lines[header + k].split('\t').map(str::to_string).collect();
    edit(&mut fields);
    lines[header + k] = fields.join("\t");
    lines.join("\n") + "\n"
}

#[test]
fn walking_trial_damages_fail_fast() {
    let units = |t: String| t.replacen("\tmm \t", "\tm \t", 1);
    let plate = |t: String| with_row(&t, 7, 2000, |f| f[2] = "1e30".into());
    let nan = |t: String| with_row(&t, 7, 2000, |f| f[2] = "NaN".into());
    let twice = |t: String| {
        let a = t.find("\t\t\t<ExternalForce name=\"FP1\">").unwrap();
        let b = a + t[a..].find("</ExternalForce>\n").unwrap() + "</ExternalForce>\n".len();
        format!("{}{}{}", &t[..b], &t[a..b], &t[b..])
    };
    let time = |t: String| {
        let mut lines: Vec<&str> = t.lines().collect();
        lines.swap(106, 107);
        lines.join("\n") + "\n"
    };
    check(
        "lenhart2015_walk",
        &|t| t,
        &[
            (
                "millimetres read as metres",
                "overground_17.trc",
                &units,
                "overground_17.trc",
            ),
            (
                "a 1e30 N plate",
                "overground_17_grf.mot",
                &plate,
                "overground_17_grf.mot",
            ),
            (
                "NaN in the GRF",
                "overground_17_grf.mot",
                &nan,
                "overground_17_grf.mot",
            ),
            (
                "a duplicated ExternalForce",
                "overground_17_ext_loads.xml",
                &twice,
                "overground_17_ext_loads.xml",
            ),
            (
                "non-monotonic time",
                "overground_17.trc",
                &time,
                "overground_17.trc",
            ),
        ],
    );
}

#[test]
fn z_up_c3d_without_lab_frame_fails_fast() {
    let no_frame = |t: String| t.replacen("lab_frame = \"z_up\"\n", "", 1);
    // One lunge is enough for the undamaged time.
    let one_lunge = |t: String| {
        let a = t.find("[[dynamic]]").unwrap();
        let b = t.find("[[dynamic]]\nname = \"lunge_45\"").unwrap();
        let c = t.find("[[dynamic]]\nname = \"lunge_60\"").unwrap();
        let e = t.find("[calibration]").unwrap();
        format!("{}{}{}", &t[..a], &t[b..c], &t[e..])
    };
    check(
        "synthetic_lunges",
        &one_lunge,
        &[(
            "Z-up C3D without lab_frame",
            "trial.toml",
            &no_frame,
            "lab_frame",
        )],
    );
}
