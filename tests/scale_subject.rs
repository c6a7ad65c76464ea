//! A new subject end to end (the README's recipe): a subject whose segments
//! are the Lenhart model's scaled by known factors stands and lunges in the
//! virtual lab; `genu scale` recovers the factors from the standing trial and
//! `genu run` processes the lunge with the scaled model.

use std::path::{Path, PathBuf};
use std::process::Command;

use genu_scale::{scale_model, InertiaRule, ScaleOptions};

/// Known proportions of the subject: the knee's own (MRI) bodies keep scale 1.
const TRUE_FACTORS: &[(&str, f64)] = &[
    ("pelvis", 1.06),
    ("femur_r", 1.08),
    ("tibia_r", 0.95),
    ("talus_r", 1.03),
    ("calcn_r", 1.03),
    ("toes_r", 1.03),
];
const MASS: f64 = 70.0;

const SETTINGS: &str = r#"
description = "lunge-study markers: segment factors from marker pairs on one segment"
marker_set = "generic_markers.toml"
unscaled_bodies = ["femur_distal_r", "patella_r", "tibia_proximal_r"]

[[measurements]]
name = "pelvis"
pairs = [["RASI", "LASI"], ["RPSI", "LPSI"], ["RASI", "RPSI"], ["LASI", "LPSI"]]
bodies = [{ body = "pelvis", axes = "X Y Z" }]

[[measurements]]
name = "thigh"
pairs = [["RLEP", "RMEP"], ["RTH1", "RLEP"], ["RTH3", "RMEP"]]
bodies = [{ body = "femur_r", axes = "X Y Z" }]

[[measurements]]
name = "shank"
pairs = [["RLMA", "RMMA"], ["RSH1", "RLMA"], ["RSH3", "RMMA"]]
bodies = [{ body = "tibia_r", axes = "X Y Z" }]

[[measurements]]
name = "foot"
pairs = [["RHEE", "RMT1"], ["RHEE", "RMT5"], ["RMT1", "RMT5"]]
bodies = [{ body = "talus_r", axes = "XYZ" }, { body = "calcn_r", axes = "XYZ" }, { body = "toes_r", axes = "XYZ" }]

[placement]
apply = true
"#;

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).to_path_buf()
}

fn genu(args: &[&str]) -> String {
    let out = Command::new(env!("CARGO_BIN_EXE_genu"))
        .args(args)
        .output()
        .expect("genu runs");
    let text = String::from_utf8_lossy(&out.stdout).to_string();
    assert!(
        out.status.success(),
        "genu {args:?} failed:\n{text}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    text
}

fn column(table: &genu_io::opensim::Table, label: &str) -> Vec<f64> {
    table
        .column(label)
        .unwrap_or_else(|| panic!("no column {label}"))
}

#[test]
fn a_scaled_subject_is_recovered_and_runs() {
    let dir = std::env::temp_dir().join(format!("genu_scale_subject_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let lab = dir.join("lab");
    let base = genu_model::format::load(&root().join("models/lenhart2015")).unwrap();

    // The subject: the model and the lab's markers scaled by the known factors.
    let mut factors = vec![[1.0; 3]; base.bodies.len()];
    for (b, f) in TRUE_FACTORS {
        factors[base.body(b).unwrap()] = [*f; 3];
    }
    let options = ScaleOptions {
        mass: MASS,
        preserve_mass_distribution: true,
        nonuniform_inertia: InertiaRule::Cylinder,
    };
    let subject = scale_model(&base, &factors, &options).unwrap().model;
    let generic = genu_synth::lunge_marker_set();
    let on_subject = generic
        .iter()
        .map(|m| {
            let s = factors[base.body(&m.body).unwrap()];
            let mut m = m.clone();
            m.location = [0, 1, 2].map(|k| m.location[k] * s[k]);
            m
        })
        .collect();
    let cfg = genu_synth::SynthConfig {
        peaks_deg: vec![45.0],
        ..Default::default()
    };
    let made = genu_synth::generate_with_markers(&subject, &cfg, on_subject).unwrap();
    genu_synth::write(&subject, &made, &lab).unwrap();

    // The lab's protocol: its markers on the generic model, and the settings.
    #[derive(serde::Serialize)]
    struct Set<'a> {
        markers: &'a [genu_synth::SynthMarker],
    }
    std::fs::write(
        lab.join("generic_markers.toml"),
        toml::to_string(&Set { markers: &generic }).unwrap(),
    )
    .unwrap();
    std::fs::write(lab.join("scale.toml"), SETTINGS).unwrap();

    // Scale, then check the factors.
    let scaled = lab.join("scaled_model");
    let p = |p: &Path| p.display().to_string();
    let printed = genu(&[
        "scale",
        "--model",
        &p(&root().join("models/lenhart2015")),
        "--trial",
        &p(&lab.join("standing.c3d")),
        "--lab-frame",
        "z_up",
        "--mass",
        &MASS.to_string(),
        "--settings",
        &p(&lab.join("scale.toml")),
        "--out",
        &p(&scaled),
    ]);
    println!("{printed}");
    let report: toml::Table =
        toml::from_str(&std::fs::read_to_string(scaled.join("scale_factors.toml")).unwrap())
            .unwrap();
    let mut worst = 0.0f64;
    for (b, f) in TRUE_FACTORS {
        let got = report["factors"][*b].as_array().unwrap();
        for v in got {
            let e = (v.as_float().unwrap() - f).abs() / f;
            worst = worst.max(e);
        }
    }
    println!("scale factors recovered within {:.3} %", worst * 100.0);
    assert!(worst < 0.01);

    // A model like any other.
    let info = genu(&["info", &p(&scaled)]);
    assert!(info.contains("total mass 70.00 kg"), "{info}");

    // The trial folder names its own scaled model and uses its placed markers.
    let toml = std::fs::read_to_string(lab.join("trial.toml")).unwrap();
    let toml = toml
        .replace(
            "model = \"../../models/lenhart2015\"",
            "model = \"scaled_model\"",
        )
        .replace("marker_set = \"markers.toml\"\n", "");
    std::fs::write(lab.join("trial.toml"), toml).unwrap();
    let out = dir.join("results");
    let printed = genu(&["run", &p(&lab), "--out", &p(&out), "--threads", "1"]);
    println!("{printed}");

    let find = |suffix: &str| -> PathBuf {
        walk(&out)
            .into_iter()
            .find(|f| f.to_string_lossy().ends_with(suffix))
            .unwrap_or_else(|| panic!("no *{suffix} under {}", out.display()))
    };
    let coords = genu_io::opensim::read_sto(find("lunge_45_coordinates.sto")).unwrap();
    let truth = genu_io::opensim::read_sto(lab.join("lunge_45_truth.mot")).unwrap();
    let (got, want) = (
        column(&coords, "knee_flex_r"),
        column(&truth, "knee_flex_r"),
    );
    assert_eq!(got.len(), want.len());
    let rms = (got
        .iter()
        .zip(&want)
        .map(|(a, b)| (a - b).powi(2))
        .sum::<f64>()
        / got.len() as f64)
        .sqrt();
    let status = std::fs::read_to_string(find("lunge_45_fdk_status.csv")).unwrap();
    let mut lines = status.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let c = header.iter().position(|h| *h == "converged").unwrap();
    let flags: Vec<&str> = lines.map(|l| l.split(',').nth(c).unwrap()).collect();
    let converged = flags.iter().filter(|f| f.trim() == "1").count();
    println!(
        "lunge_45 with the scaled model: knee flexion {rms:.3} deg RMS from the truth over {} frames; {converged}/{} frames converged",
        got.len(),
        flags.len()
    );
    assert!(rms < 1.0);
    assert_eq!(converged, flags.len());
    let _ = std::fs::remove_dir_all(&dir);
}

fn walk(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    for e in std::fs::read_dir(dir).into_iter().flatten().flatten() {
        let p = e.path();
        if p.is_dir() {
            out.extend(walk(&p));
        } else {
            out.push(p);
        }
    }
    out
}
