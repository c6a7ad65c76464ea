//! `genu sensitivity` end to end on a tiny study (the shipped synthetic
//! lunge to 20 deg, a few frames, a few parameters): the same bytes on one
//! thread and on two, the same bytes from four shards merged, and a bad
//! parameter file refused with its path and the parameter named.

use std::path::{Path, PathBuf};

use genu_pipeline::sensitivity::{merge, run, Design, FrameSelection, SensitivityRequest};
use genu_pipeline::FdkSettings;

mod common;
use common::lunge_20_folder as trial_folder;

const ACL_STIFFNESS: &str = r#"
[[parameter]]
name = "ACL_stiffness_factor"
distribution = "uniform"
low = 0.7
high = 1.3
apply = { to = "ligament_stiffness", bundles = ["ACLam*", "ACLpl*"] }
"#;

const TONE: &str = r#"
[[parameter]]
name = "muscle_tone"
distribution = "uniform"
low = 0.0
high = 0.05
apply = { to = "muscle_tone" }
"#;

const MARKER_NOISE: &str = r#"
[[parameter]]
name = "marker_noise"
distribution = "uniform"
low = 0.0
high = 0.001
apply = { to = "marker_noise", markers = ["R*"] }
"#;

/// Two model parameters and marker noise (so that every sample runs its
/// own MKO and draws its own noise).
fn parameter_file() -> String {
    format!("{ACL_STIFFNESS}{TONE}{MARKER_NOISE}")
}

fn request(
    trial_dir: &Path,
    parameters: &Path,
    out: PathBuf,
    threads: usize,
) -> SensitivityRequest {
    SensitivityRequest {
        trial_dir: trial_dir.to_path_buf(),
        trial: None,
        model: None,
        // Two base points of k + 2 = 5 rows.
        samples: 10,
        seed: 7,
        parameters: Some(parameters.to_path_buf()),
        design: Design::Saltelli,
        shard: (1, 1),
        out: Some(out),
        frames: FrameSelection {
            first: 20,
            end: Some(41),
            step: 10,
        },
        fdk: FdkSettings {
            threads: Some(threads),
            ..FdkSettings::default()
        },
    }
}

/// Every file of a folder, by name, as bytes.
fn files(dir: &Path) -> Vec<(String, Vec<u8>)> {
    let mut out: Vec<(String, Vec<u8>)> = std::fs::read_dir(dir)
        .expect("study folder")
        .map(|e| {
            let e = e.expect("entry");
            let name = e.file_name().to_string_lossy().into_owned();
            (name, std::fs::read(e.path()).expect("file"))
        })
        .collect();
    out.sort();
    out
}

fn assert_same(a: &Path, b: &Path) {
    let (fa, fb) = (files(a), files(b));
    let names = |f: &[(String, Vec<u8>)]| f.iter().map(|(n, _)| n.clone()).collect::<Vec<_>>();
    assert_eq!(
        names(&fa),
        names(&fb),
        "{} against {}",
        a.display(),
        b.display()
    );
    for ((name, x), (_, y)) in fa.iter().zip(&fb) {
        assert!(
            x == y,
            "{name} differs between {} and {}",
            a.display(),
            b.display()
        );
    }
}

#[test]
fn threads_and_shards_give_the_same_bytes() {
    let root = std::env::temp_dir().join(format!("genu_sensitivity_{}", std::process::id()));
    let dir = trial_folder(&root);
    let parameters = root.join("parameters.toml");
    std::fs::write(&parameters, parameter_file()).expect("parameters");
    let one = run(&request(&dir, &parameters, root.join("one"), 1)).expect("one thread");
    let frames = std::fs::read_to_string(one.join("frames.csv")).expect("frames.csv");
    // A header and 10 rows of 3 frames.
    assert_eq!(frames.lines().count(), 1 + 10 * 3, "{frames}");
    for f in [
        "samples.csv",
        "bands.csv",
        "scalars.csv",
        "indices.csv",
        "study.toml",
    ] {
        assert!(one.join(f).is_file(), "{f}");
    }
    let two = run(&request(&dir, &parameters, root.join("two"), 2)).expect("two threads");
    assert_same(&one, &two);
    let parts: Vec<PathBuf> = (1..=4)
        .map(|k| {
            let mut r = request(&dir, &parameters, root.join(format!("part{k}")), 2);
            r.shard = (k, 4);
            let part = run(&r).expect("shard");
            assert!(part.join("shard.toml").is_file());
            assert!(
                !part.join("indices.csv").exists(),
                "a shard has no summaries"
            );
            part
        })
        .collect();
    // In any order; a missing shard is refused.
    let mut shuffled = parts.clone();
    shuffled.reverse();
    let err = merge(&shuffled[1..], &root.join("partial")).expect_err("three of four");
    assert!(err.to_string().contains("every shard"), "{err}");
    let merged = merge(&shuffled, &root.join("merged")).expect("merge");
    assert_same(&one, &merged);
    std::fs::remove_dir_all(&root).ok();
}

#[test]
fn a_bad_parameter_file_names_the_file_and_the_parameter() {
    let root = std::env::temp_dir().join(format!("genu_sensitivity_bad_{}", std::process::id()));
    let dir = trial_folder(&root);
    for (what, text) in [
        (
            "low above high",
            "[[parameter]]\nname = \"PCL_stiffness_factor\"\ndistribution = \"uniform\"\nlow = 1.3\nhigh = 0.7\napply = { to = \"ligament_stiffness\", bundles = [\"PCL*\"] }\n",
        ),
        (
            "no such bundle",
            "[[parameter]]\nname = \"PCL_stiffness_factor\"\ndistribution = \"uniform\"\nlow = 0.7\nhigh = 1.3\napply = { to = \"ligament_stiffness\", bundles = [\"XYZ*\"] }\n",
        ),
    ] {
        let parameters = root.join("bad_parameters.toml");
        std::fs::write(&parameters, text).expect("parameters");
        let err = run(&request(&dir, &parameters, root.join("out"), 1))
            .expect_err(what)
            .to_string();
        assert!(
            err.contains("bad_parameters.toml") && err.contains("PCL_stiffness_factor"),
            "{what}: {err}"
        );
        assert!(!root.join("out").exists(), "{what}: no study folder");
    }
    std::fs::remove_dir_all(&root).ok();
}

/// A sample whose own MKO fails (here: marker noise of 1e300 m leaves the
/// standing pose undetermined) is a missing row, not the end of the
/// study: every row is written, its frames unconverged with no values at
/// the nominal times, its scalars empty, and the study completes.
#[test]
fn a_sample_whose_mko_fails_is_a_missing_row() {
    let root = std::env::temp_dir().join(format!("genu_sensitivity_mko_{}", std::process::id()));
    let dir = trial_folder(&root);
    let parameters = root.join("parameters.toml");
    let absurd = MARKER_NOISE.replace("low = 0.0\nhigh = 0.001", "low = 1e300\nhigh = 1e301");
    assert_ne!(absurd, MARKER_NOISE);
    std::fs::write(&parameters, format!("{TONE}{absurd}")).expect("parameters");
    let mut req = request(&dir, &parameters, root.join("out"), 2);
    req.samples = 8;
    let out = run(&req).expect("the study completes");
    let samples = std::fs::read_to_string(out.join("samples.csv")).expect("samples.csv");
    let rows: Vec<&str> = samples.lines().skip(1).collect();
    assert_eq!(rows.len(), 8, "{samples}");
    assert!(rows.iter().all(|l| l.ends_with(",0,0")), "{samples}");
    let frames = std::fs::read_to_string(out.join("frames.csv")).expect("frames.csv");
    let nominal: Vec<String> = frames
        .lines()
        .skip(1)
        .filter(|l| l.starts_with("0,"))
        .map(|l| l.split(',').nth(2).unwrap().to_string())
        .collect();
    assert_eq!(nominal.len(), 3);
    assert!(
        nominal.iter().all(|t| t.parse::<f64>().is_ok()),
        "{nominal:?}"
    );
    for l in frames.lines().skip(1) {
        let f: Vec<&str> = l.split(',').collect();
        assert_eq!(&f[3..5], ["0", "0"], "{l}");
        assert!(f[5..].iter().all(|v| v.is_empty()), "{l}");
    }
    let scalars = std::fs::read_to_string(out.join("scalars.csv")).expect("scalars.csv");
    for l in scalars.lines().skip(1) {
        assert!(l.split(',').skip(1).all(|v| v.is_empty()), "{l}");
    }
    std::fs::remove_dir_all(&root).ok();
}
