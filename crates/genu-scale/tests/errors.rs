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

#[test]
fn a_measurement_marker_missing_from_the_trial() {
    let m = model();
    let s = settings(
        r#"[[measurements]]
name = "pelvis_width"
pairs = [["R.ASIS", "L.PSIS"]]
bodies = [{ body = "pelvis", axes = "X Y Z" }]"#,
    );
    let e = message(compute_factors(&m, &s, &trial(&m), "static.trc").unwrap_err());
    assert!(
        e.contains("'pelvis_width'") && e.contains("'L.PSIS'") && e.contains("static.trc"),
        "{e}"
    );
}

#[test]
fn a_measurement_marker_the_model_lacks() {
    let m = model();
    let s = settings(
        r#"[[measurements]]
name = "odd"
pairs = [["R.ASIS", "EXTRA"]]
bodies = [{ body = "pelvis", axes = "X" }]"#,
    );
    let e = message(compute_factors(&m, &s, &trial(&m), "static.trc").unwrap_err());
    assert!(
        e.contains("'EXTRA'") && e.contains("not a marker of the model"),
        "{e}"
    );
}

#[test]
fn a_marker_pair_of_zero_length() {
    let m = model();
    let s = settings(
        r#"[[measurements]]
name = "nothing"
pairs = [["R.ASIS", "R.ASIS"]]
bodies = [{ body = "pelvis", axes = "X" }]"#,
    );
    let e = message(compute_factors(&m, &s, &trial(&m), "static.trc").unwrap_err());
    assert!(
        e.contains("'nothing'") && e.contains("('R.ASIS', 'R.ASIS')") && e.contains("zero length"),
        "{e}"
    );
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
    let m = model();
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
        let e =
            message(compute_factors(&m, &settings(toml), &trial(&m), "static.trc").unwrap_err());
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
