//! Bad input is refused with a message that names the problem.

use std::path::{Path, PathBuf};

use genu_io::{MarkerData, Vec3};
use genu_model::Model;
use genu_scale::{compute_factors, scale_model, ScaleError, Settings};

fn model() -> Model {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models/lenhart2015");
    genu_model::format::load(&root).unwrap()
}

/// Two frames of the model's R.ASIS, L.ASIS and R.PSIS at their default
/// places, plus a marker the model lacks.
fn trial(model: &Model) -> MarkerData {
    let names = ["R.ASIS", "L.ASIS", "R.PSIS", "EXTRA"];
    let mut d = MarkerData::empty(names.iter().map(|s| s.to_string()).collect(), 100.0, 0.0, 2);
    for f in 0..2 {
        for (k, n) in names.iter().enumerate().take(3) {
            let m = &model.markers[model.index.markers[*n]];
            d.frames[f][k] = Some(Vec3::from(m.location) + Vec3::new(0.0, 1.0, 0.0));
        }
        d.frames[f][3] = Some(Vec3::zeros());
    }
    d
}

fn settings(toml: &str) -> Settings {
    let s: Settings = toml::from_str(toml).unwrap();
    s.check(&PathBuf::from("scale.toml")).unwrap();
    s
}

fn message(e: ScaleError) -> String {
    let m = e.to_string();
    println!("{m}");
    m
}

/// The message of computing the factors of these settings on the test trial.
fn factor_error(toml: &str) -> String {
    let m = model();
    message(compute_factors(&m, &settings(toml), &trial(&m), "static.trc").unwrap_err())
}

/// A measurement marker missing from the trial or the model, and a marker
/// pair of zero length: the message names the measurement, the markers and
/// the trial.
#[test]
fn bad_marker_pairs() {
    for (name, pair, expected) in [
        (
            "pelvis_width",
            r#"["R.ASIS", "L.PSIS"]"#,
            &["'L.PSIS'", "missing from the standing trial static.trc"][..],
        ),
        (
            "odd",
            r#"["R.ASIS", "EXTRA"]"#,
            &["'EXTRA'", "not a marker of the model"],
        ),
        (
            "nothing",
            r#"["R.ASIS", "R.ASIS"]"#,
            &["('R.ASIS', 'R.ASIS')", "zero length on the model"],
        ),
    ] {
        let e = factor_error(&format!(
            "[[measurements]]\nname = \"{name}\"\npairs = [{pair}]\nbodies = [{{ body = \"pelvis\", axes = \"X Y Z\" }}]"
        ));
        assert!(e.contains(&format!("measurement '{name}'")), "{e}");
        for x in expected {
            assert!(e.contains(x), "{e}: no {x}");
        }
    }
}

#[test]
fn a_non_positive_mass() {
    let m = model();
    let f = vec![[1.0; 3]; m.bodies.len()];
    for mass in [0.0, -62.0, f64::NAN] {
        let e = message(scale_model(&m, &f, &Settings::default().options(mass)).unwrap_err());
        assert!(e.contains("mass must be positive"), "{e}");
    }
}

#[test]
fn a_body_the_model_lacks() {
    for toml in [
        r#"[[measurements]]
name = "arm"
pairs = [["R.ASIS", "L.ASIS"]]
bodies = [{ body = "wing_r", axes = "X" }]"#,
        r#"[[manual]]
body = "wing_r"
factors = [1.0, 1.0, 1.0]"#,
        r#"unscaled_bodies = ["wing_r"]"#,
    ] {
        let e = factor_error(toml);
        assert!(e.contains("body 'wing_r', which the model lacks"), "{e}");
    }
}

#[test]
fn settings_that_cannot_be_right() {
    for (toml, what) in [
        (
            r#"[[measurements]]
name = "m"
pairs = [["A", "B"]]
bodies = [{ body = "pelvis", axes = "W" }]"#,
            "axes 'W'",
        ),
        (
            r#"[[manual]]
body = "pelvis"
factors = [1.0, 0.0, 1.0]"#,
            "must be positive",
        ),
        ("time_range = [2.0, 1.0]", "start after end"),
    ] {
        let s: Settings = toml::from_str(toml).unwrap();
        let e = message(s.check(Path::new("scale.toml")).unwrap_err());
        assert!(e.contains("scale.toml") && e.contains(what), "{e}");
    }
}
