//! Acceptance 3 and 4 of issue 3: the Lenhart walking trial against OpenSim
//! 4.6's InverseKinematicsTool (fixture from scripts/opensim/gen_ik.py: the
//! same model, the model's own markers at weight 1 (ik_tasks.xml), the knee_r
//! secondary, pf_r and pf_l coordinates locked at their defaults, accuracy
//! 1e-8). genu solves the same problem: no calibration, the model's markers,
//! the same coordinates free.

use std::path::{Path, PathBuf};

use genu_mko::{markerset, solve_trial, trial, MkoConfig, Problem, Role, SolverSettings};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

struct Reference {
    names: Vec<String>,
    q: Vec<Vec<f64>>,
    rms: Vec<f64>,
}

fn read_reference(path: &Path) -> Reference {
    let mut rd = csv::Reader::from_path(path).expect("OpenSim IK fixture");
    let header: Vec<String> = rd.headers().unwrap().iter().map(str::to_string).collect();
    let n = header.len();
    let mut q = Vec::new();
    let mut rms = Vec::new();
    for r in rd.records() {
        let r = r.unwrap();
        let v: Vec<f64> = r.iter().map(|s| s.parse().unwrap()).collect();
        q.push(v[1..n - 2].to_vec());
        rms.push(v[n - 2]);
    }
    Reference {
        names: header[1..n - 2].to_vec(),
        q,
        rms,
    }
}

#[test]
fn walking_trial_matches_opensim_ik() {
    let model = genu_model::format::load(&root().join("models/lenhart2015")).unwrap();
    let dir = root().join("trials/lenhart2015_walk");
    let cfg = trial::TrialConfig::read(&dir).unwrap();
    let set = markerset::from_model(&model);
    let data = trial::load_trial(&cfg, &dir, &cfg.dynamic[0], &set).unwrap();
    assert_eq!(data.ignored, vec!["L.Scapula".to_string()]);
    // The three ExternalForces of the MOT + ExternalLoads pair come with the trial.
    assert_eq!(data.plates.len(), 3);

    // The coordinates OpenSim had locked are exactly the ones genu holds:
    // the ideal knee (knee_r secondary, pf_r) and pf_l, which no marker sees.
    let summary: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(root().join("tests/fixtures/opensim/ik/ik_summary.json")).unwrap(),
    )
    .unwrap();
    let locked: Vec<String> = summary["locked_coordinates"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_str().unwrap().to_string())
        .collect();
    let spec = MkoConfig::default().coordinate_spec(&model);
    let problem = Problem::new(&model, set.clone(), vec![1.0; set.len()], &spec).unwrap();
    for name in &locked {
        let c = model.coordinate(name).unwrap();
        assert!(
            matches!(problem.roles[c], Role::Held(_)),
            "{name} should be held"
        );
    }
    // The default (converged to a 1e-10 step) and the faster cost criterion.
    for settings in [
        SolverSettings::default(),
        SolverSettings {
            cost_tolerance: 1e-12,
            ..Default::default()
        },
    ] {
        compare(&model, &problem, &data.markers, &settings, &summary);
    }
}

fn compare(
    model: &genu_model::Model,
    problem: &Problem,
    markers: &genu_io::MarkerData,
    settings: &SolverSettings,
    summary: &serde_json::Value,
) {
    let fit = solve_trial(model, problem, "overground_17", markers, settings);

    let reference =
        read_reference(&root().join("tests/fixtures/opensim/ik/overground_17_ik_q.csv"));
    assert_eq!(reference.q.len(), fit.q.len());
    let compared = [
        "pelvis_tilt",
        "pelvis_list",
        "pelvis_rot",
        "pelvis_tx",
        "pelvis_ty",
        "pelvis_tz",
        "hip_flex_r",
        "hip_add_r",
        "hip_rot_r",
        "hip_flex_l",
        "hip_add_l",
        "hip_rot_l",
        "knee_flex_r",
        "knee_flex_l",
        "ankle_flex_r",
        "ankle_flex_l",
    ];
    println!("overground_17: {} frames, genu (step tolerance {:e}, cost tolerance {:e}) vs OpenSim 4.6 IK (accuracy 1e-8)", fit.q.len(), settings.step_tolerance, settings.cost_tolerance);
    let mut worst_deg: f64 = 0.0;
    for name in compared {
        let c = model.coordinate(name).unwrap();
        let k = reference.names.iter().position(|n| n == name).unwrap();
        let d2: f64 = fit
            .q
            .iter()
            .zip(&reference.q)
            .map(|(a, b)| (a[c] - b[k]).powi(2))
            .sum();
        let rms = (d2 / fit.q.len() as f64).sqrt();
        let rotational = model.coordinates[c].motion == genu_model::MotionType::Rotational;
        if rotational {
            println!("  {name:14} RMS difference {:.5} deg", rms.to_degrees());
            worst_deg = worst_deg.max(rms.to_degrees());
        } else {
            println!("  {name:14} RMS difference {:.5} mm", rms * 1e3);
            assert!(rms < 1e-3, "{name}: {rms} m");
        }
    }
    let ours = fit.frames.iter().map(|f| f.rms).sum::<f64>() / fit.frames.len() as f64;
    let theirs = reference.rms.iter().sum::<f64>() / reference.rms.len() as f64;
    let worst_frame = fit
        .frames
        .iter()
        .zip(&reference.rms)
        .map(|(a, b)| (a.rms - b).abs())
        .fold(0.0, f64::max);
    println!("  marker RMS: genu mean {:.4} mm, OpenSim mean {:.4} mm, largest per-frame difference {:.4} mm", ours * 1e3, theirs * 1e3, worst_frame * 1e3);
    let fps = fit.frames_per_second();
    let opensim_fps = summary["trials"]["overground_17"]["tool_frames_per_s"]
        .as_f64()
        .unwrap();
    println!("  speed: genu {fps:.0} frames/s (frame loop), OpenSim tool {opensim_fps:.2} frames/s, ratio {:.0}", fps / opensim_fps);
    assert!(
        fit.flagged().is_empty(),
        "flagged frames: {:?}",
        fit.flagged()
    );
    assert!(
        worst_deg < 0.5,
        "largest coordinate RMS difference {worst_deg} deg"
    );
    assert!(
        worst_frame < 0.5e-3,
        "marker RMS differs by {worst_frame} m"
    );
}
