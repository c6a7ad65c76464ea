//! Acceptance 1, 2 and 5 of issue 3 on the virtual lab's trials.

use std::path::{Path, PathBuf};

use genu_mko::{
    calibrate, markerset, process_folder, solve_frames, trial, LabFrame, MarkerDef, MkoConfig,
    MkoError, Problem, SolverSettings, TrialConfig,
};
use genu_synth::{SynthConfig, SynthTrial};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn model() -> genu_model::Model {
    genu_model::format::load(&root().join("models/lenhart2015")).unwrap()
}

fn marker_set(model: &genu_model::Model, lab: &genu_synth::Lab) -> Vec<MarkerDef> {
    let set = lab
        .nominal_markers
        .iter()
        .map(|m| MarkerDef {
            name: m.name.clone(),
            body: m.body.clone(),
            location: m.location,
            fixed: m.fixed,
            body_id: 0,
        })
        .collect();
    markerset::resolve(model, set).unwrap()
}

/// The trial's frames in the model's ground, in the order of `set`.
fn frames(t: &SynthTrial, set: &[MarkerDef]) -> Vec<Vec<Option<genu_mko::Vec3>>> {
    let data = t
        .markers
        .transformed(&LabFrame::ZUp.rotation(), &genu_io::Vec3::zeros());
    trial::frames_in_set_order(&data, set)
}

#[test]
fn exact_markers_are_recovered() {
    let model = model();
    let lab = genu_synth::generate(&model, &SynthConfig::exact()).unwrap();
    let set = marker_set(&model, &lab);
    let spec = MkoConfig::default().coordinate_spec(&model);
    let settings = SolverSettings::default();
    let standing = &lab.trials[0];
    // Anatomical calibration: the standing poses from the landmarks, then the clusters.
    let cal = calibrate(
        &model,
        "standing",
        &set,
        &vec![1.0; set.len()],
        &spec,
        &frames(standing, &set),
        0.0,
        &settings,
    )
    .unwrap();
    let worst_move = cal.moved.iter().map(|(_, d)| *d).fold(0.0, f64::max);
    println!(
        "calibration: technical markers moved by at most {worst_move:.2e} m (nominal = truth here)"
    );
    assert!(worst_move < 1e-9);
    for t in &lab.trials[1..] {
        let problem =
            Problem::new(&model, cal.markers.clone(), vec![1.0; set.len()], &spec).unwrap();
        let times = t.markers.times.clone();
        let fit = solve_frames(
            &model,
            &problem,
            &t.name,
            &times,
            t.markers.rate,
            &frames(t, &cal.markers),
            &settings,
        );
        let mut worst = (0.0f64, String::new(), 0usize);
        for (f, (q, truth)) in fit.q.iter().zip(&t.q).enumerate() {
            for (c, (a, b)) in q.iter().zip(truth).enumerate() {
                if (a - b).abs() > worst.0 {
                    worst = ((a - b).abs(), model.coordinates[c].name.clone(), f);
                }
            }
        }
        println!(
            "{}: {} frames, largest coordinate error {:.2e} ({} frame {})",
            t.name,
            fit.q.len(),
            worst.0,
            worst.1,
            worst.2
        );
        assert!(fit.flagged().is_empty());
        assert!(worst.0 < 1e-6, "{}: {:?}", t.name, worst);
        // Smoothed derivatives of a slow motion (under 1 Hz) through the 6 Hz
        // filter match central differences of the truth.
        let knee = model.coordinate("knee_flex_r").unwrap();
        let kin = genu_mko::kinematics(&fit, 6.0).unwrap();
        let truth: Vec<f64> = t.q.iter().map(|q| q[knee]).collect();
        let v = genu_io::signal::derivative(&truth, t.markers.rate);
        let a = genu_io::signal::derivative(&v, t.markers.rate);
        let rel = |x: &[f64], y: &[f64]| {
            let e = (x.iter().zip(y).map(|(a, b)| (a - b).powi(2)).sum::<f64>() / x.len() as f64)
                .sqrt();
            e / y.iter().map(|v| v.abs()).fold(0.0, f64::max)
        };
        let (ev, ea) = (rel(&kin.qdot[knee], &v), rel(&kin.qddot[knee], &a));
        println!(
            "  knee flexion velocity RMS error {:.2}% of its peak, acceleration {:.2}%",
            ev * 100.0,
            ea * 100.0
        );
        assert!(ev < 0.01 && ea < 0.05, "{ev} {ea}");
    }
}

#[test]
fn shipped_lunges_give_knee_flexion_within_two_degrees() {
    let model = model();
    let dir = root().join("trials/synthetic_lunges");
    let cfg = TrialConfig::read(&dir).unwrap();
    let p = process_folder(&model, &dir, &cfg).unwrap();
    let cal = p.calibration.as_ref().unwrap();
    println!(
        "calibration: {} technical markers located, largest move {:.1} mm",
        cal.moved.len(),
        cal.moved.iter().map(|(_, d)| *d).fold(0.0, f64::max) * 1e3
    );
    let knee = model.coordinate("knee_flex_r").unwrap();
    assert_eq!(p.trials.len(), 4);
    let mut gap_frames = 0;
    for (data, fit, kin) in &p.trials {
        let truth = data.truth.as_ref().unwrap();
        let col = truth.column("knee_flex_r").unwrap();
        assert_eq!(col.len(), fit.q.len(), "{}: every frame solved", fit.name);
        let n = col.len() as f64;
        let rms = (fit
            .q
            .iter()
            .zip(&col)
            .map(|(q, t)| (q[knee] - t.to_radians()).powi(2))
            .sum::<f64>()
            / n)
            .sqrt()
            .to_degrees();
        let rms_f = (kin.q[knee]
            .iter()
            .zip(&col)
            .map(|(q, t)| (q - t.to_radians()).powi(2))
            .sum::<f64>()
            / n)
            .sqrt()
            .to_degrees();
        let peak = col.iter().copied().fold(0.0, f64::max);
        let short = fit
            .frames
            .iter()
            .filter(|f| f.used < fit.marker_names.len() - 2)
            .count();
        gap_frames += short;
        let (mean, _) = fit.rms_summary();
        println!("{}: peak {:.1} deg, {} frames ({} with a marker missing), knee flexion RMS error {:.3} deg (filtered {:.3} deg), marker RMS {:.2} mm", fit.name, peak, fit.q.len(), short, rms, rms_f, mean * 1e3);
        assert!(
            fit.flagged().is_empty(),
            "{}: flagged {:?}",
            fit.name,
            fit.flagged()
        );
        // The C3D plate, turned into the model's ground (Y up), pushes up on the foot.
        assert_eq!(data.plates.len(), 1);
        assert!((data.plates[0].up - genu_io::Vec3::y()).norm() < 1e-9);
        assert!(data.plates[0].force.iter().all(|f| f.y > 200.0));
        assert!(rms < 2.0, "{}: knee flexion RMS error {rms} deg", fit.name);
    }
    // The gap is there and its frames were solved.
    assert!(gap_frames >= 30, "{gap_frames} frames with the gap");
}

fn write_trial_dir(dir: &Path, trc_names: &[&str], set_names: &[(&str, &str)]) {
    std::fs::create_dir_all(dir).unwrap();
    let mut data = genu_io::MarkerData::empty(
        trc_names.iter().map(|s| s.to_string()).collect(),
        100.0,
        0.0,
        5,
    );
    // Markers apart (the reader refuses a body squeezed into a point: a unit error).
    for fr in &mut data.frames {
        for (i, p) in fr.iter_mut().enumerate() {
            *p = Some(genu_io::Vec3::new(0.1 * (i + 1) as f64, 0.9, 0.0));
        }
    }
    genu_io::opensim::write_trc(dir.join("walk.trc"), &data).unwrap();
    let mut set = String::new();
    for (n, b) in set_names {
        set.push_str(&format!(
            "[[markers]]\nname = \"{n}\"\nbody = \"{b}\"\nlocation = [0.0, 0.0, 0.0]\n\n"
        ));
    }
    std::fs::write(dir.join("markers.toml"), set).unwrap();
    std::fs::write(
        dir.join("trial.toml"),
        "marker_set = \"markers.toml\"\n[calibration]\nenabled = false\n[[dynamic]]\nname = \"walk\"\nmarkers = \"walk.trc\"\n",
    )
    .unwrap();
}

#[test]
fn a_marker_the_set_lacks_is_refused_with_both_name_sets() {
    let model = model();
    let dir = std::env::temp_dir().join(format!("genu_mko_unknown_{}", std::process::id()));
    write_trial_dir(
        &dir,
        &["RASI", "BOGUS", "LASI"],
        &[("RASI", "pelvis"), ("LASI", "pelvis"), ("RPSI", "pelvis")],
    );
    let cfg = TrialConfig::read(&dir).unwrap();
    let err = process_folder(&model, &dir, &cfg).unwrap_err();
    let msg = err.to_string();
    println!("{msg}");
    assert!(matches!(err, MkoError::UnknownMarkers { .. }));
    assert!(msg.contains("\"BOGUS\""), "{msg}");
    assert!(
        msg.contains("marker set (3): [\"RASI\", \"LASI\", \"RPSI\"]"),
        "{msg}"
    );
    assert!(
        msg.contains("trial file (3): [\"RASI\", \"BOGUS\", \"LASI\"]"),
        "{msg}"
    );
    // A marker set on a body the model lacks is refused too.
    write_trial_dir(&dir, &["RASI"], &[("RASI", "pelvis_x")]);
    let err = process_folder(&model, &dir, &TrialConfig::read(&dir).unwrap()).unwrap_err();
    assert!(err.to_string().contains("pelvis_x"), "{err}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_frame_with_too_few_markers_is_flagged_and_the_trial_goes_on() {
    let model = model();
    let cfg = SynthConfig {
        peaks_deg: vec![45.0],
        ..SynthConfig::exact()
    };
    let lab = genu_synth::generate(&model, &cfg).unwrap();
    let set: Vec<MarkerDef> = marker_set(&model, &lab);
    let spec = MkoConfig::default().coordinate_spec(&model);
    let settings = SolverSettings::default();
    let t = &lab.trials[1];
    let mut fr = frames(t, &set);
    // Frame 100: only the two ASIS markers are seen; frame 101: no marker at all.
    for (k, m) in set.iter().enumerate() {
        if m.name != "RASI" && m.name != "LASI" {
            fr[100][k] = None;
        }
        fr[101][k] = None;
    }
    let problem = Problem::new(&model, set.clone(), vec![1.0; set.len()], &spec).unwrap();
    let fit = solve_frames(
        &model,
        &problem,
        &t.name,
        &t.markers.times,
        t.markers.rate,
        &fr,
        &settings,
    );
    assert_eq!(fit.q.len(), fr.len());
    assert_eq!(fit.flagged(), vec![100, 101], "{:?}", fit.frames[100].flag);
    println!(
        "frame 100: {}; frame 101: {}",
        fit.frames[100].flag.as_ref().unwrap(),
        fit.frames[101].flag.as_ref().unwrap()
    );
    // The frames after the hole are recovered again.
    for f in 102..fr.len() {
        for (a, b) in fit.q[f].iter().zip(&t.q[f]) {
            assert!((a - b).abs() < 1e-6, "frame {f}: {a} vs {b}");
        }
    }
    // Derivatives bridge the flagged frames instead of failing.
    let kin = genu_mko::kinematics(&fit, 6.0).unwrap();
    assert!(kin.qdot.iter().flatten().all(|v| v.is_finite()));
}

#[test]
fn file_labels_are_renamed_and_weighted() {
    let model = model();
    let dir = std::env::temp_dir().join(format!("genu_mko_rename_{}", std::process::id()));
    write_trial_dir(
        &dir,
        &["R_ASIS", "LASI", "NOISE"],
        &[("RASI", "pelvis"), ("LASI", "pelvis")],
    );
    let toml = "marker_set = \"markers.toml\"\nignore_markers = [\"NOISE\"]\n[rename]\nR_ASIS = \"RASI\"\n[weights]\nLASI = 2.5\n[calibration]\nenabled = false\n[[dynamic]]\nname = \"walk\"\nmarkers = \"walk.trc\"\n";
    std::fs::write(dir.join("trial.toml"), toml).unwrap();
    let cfg = TrialConfig::read(&dir).unwrap();
    let set = cfg.marker_set(&model, &dir).unwrap();
    let data = trial::load_trial(&cfg, &dir, &cfg.dynamic[0], &set).unwrap();
    assert_eq!(
        data.markers.names,
        vec!["RASI".to_string(), "LASI".to_string()]
    );
    assert_eq!(data.ignored, vec!["NOISE".to_string()]);
    assert_eq!(
        cfg.weights_for(&set, &data.markers.names).unwrap(),
        vec![1.0, 2.5]
    );
    // A weight for a marker the set lacks is refused, naming both sets.
    std::fs::write(
        dir.join("trial.toml"),
        toml.replace("LASI = 2.5", "LASIS = 2.5"),
    )
    .unwrap();
    let cfg = TrialConfig::read(&dir).unwrap();
    let err = cfg
        .weights_for(&set, &data.markers.names)
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("LASIS") && err.contains("marker set (2)"),
        "{err}"
    );
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn short_gaps_can_be_filled_before_solving() {
    let model = model();
    let dir = root().join("trials/synthetic_lunges");
    let mut cfg = TrialConfig::read(&dir).unwrap();
    cfg.dynamic.retain(|d| d.name == "lunge_60");
    // The shipped gap is 40 frames: a limit of 50 fills it, so every frame sees all 15 markers.
    cfg.mko.fill_gaps = 50;
    let p = process_folder(&model, &dir, &cfg).unwrap();
    let (_, fit, _) = &p.trials[0];
    assert!(fit.frames.iter().all(|f| f.used == 15));
    cfg.mko.fill_gaps = 39;
    let p = process_folder(&model, &dir, &cfg).unwrap();
    assert_eq!(
        p.trials[0].1.frames.iter().filter(|f| f.used == 14).count(),
        40
    );
}
