//! The shipped DM trial folder: its trial.toml loads against the DM model,
//! every dynamic trial reads, and markers never recorded are missing.

use std::path::{Path, PathBuf};

use genu_mko::{load_trial, TrialConfig};

fn project(rel: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../..")
        .join(rel)
}

#[test]
fn dm_trial_folder_loads_with_never_recorded_markers_missing() {
    let dir = project("trials/grand_challenge_dm");
    let cfg = TrialConfig::read(&dir).unwrap();
    let model = genu_model::format::load(&dir.join(cfg.model.as_deref().unwrap())).unwrap();
    let names: Vec<&str> = cfg.dynamic.iter().map(|d| d.name.as_str()).collect();
    assert_eq!(names, ["ngait_og1", "crouch_tm1", "ngait_tmf_slow1"]);
    assert!(cfg.standing.is_none() && !cfg.calibration.enabled);
    let set = cfg.marker_set(&model, &dir).unwrap();
    for entry in &cfg.dynamic {
        let data = load_trial(&cfg, &dir, entry, &set).unwrap();
        // The treadmill trial's time column is rounded to whole milliseconds
        // (steps of 0.008 s and 0.009 s) on a 120 Hz grid: read at 120 Hz.
        if entry.name == "ngait_tmf_slow1" {
            assert_eq!(data.markers.rate, 120.0);
        }
        assert!(data.markers.n_frames() > 300, "{}", entry.name);
        // Both feet are on plates or belts: one force per foot at least.
        assert!(data.plates.len() >= 2, "{}", entry.name);
        let present = |m: &str| {
            let i = data.markers.index(m).unwrap();
            data.markers
                .frames
                .iter()
                .filter(|f| f[i].is_some())
                .count()
        };
        // The knee epicondyle markers sit at (0, 0, 0) in every frame of these
        // files: missing, not data; the thigh cluster is recorded.
        for m in ["R_Knee_Lateral", "R_Knee_Medial", "RankleMedial"] {
            assert_eq!(present(m), 0, "{}: {m}", entry.name);
        }
        assert!(
            present("R_Thigh_Lateral") > data.markers.n_frames() / 2,
            "{}",
            entry.name
        );
        // The lab's axis markers are no model markers and are skipped.
        assert!(
            data.ignored.contains(&"Oglobal".to_string()),
            "{}",
            entry.name
        );
    }
}

/// The treadmill trials face about 180 deg from the model's default pose:
/// MKO reaches them from a turned start and keeps the pelvis continuous
/// (no Euler-branch jump from frame to frame, which once made the crouch
/// trial's pelvis angles run 180 deg further every frame).
#[test]
fn dm_trials_fit_with_a_continuous_pelvis() {
    let dir = project("trials/grand_challenge_dm");
    let cfg = TrialConfig::read(&dir).unwrap();
    let model = genu_model::format::load(&dir.join(cfg.model.as_deref().unwrap())).unwrap();
    let p = genu_mko::process_folder(&model, &dir, &cfg).unwrap();
    for (data, fit, _) in &p.trials {
        let rms: Vec<f64> = fit.frames.iter().map(|f| f.rms).collect();
        let mean = rms.iter().sum::<f64>() / rms.len() as f64;
        // Without a standing calibration about 14-20 mm; the wrong basin was 83 mm.
        assert!(mean < 0.025, "{}: marker RMS {mean}", data.name);
        for name in ["pelvis_tilt", "pelvis_list", "pelvis_rot"] {
            let c = model.coordinate(name).unwrap();
            let jump = fit
                .q
                .windows(2)
                .map(|w| (w[1][c] - w[0][c]).abs())
                .fold(0.0, f64::max);
            assert!(jump < 5f64.to_radians(), "{} {name}: {jump} rad", data.name);
            assert!(fit
                .q
                .iter()
                .all(|q| q[c].abs() <= 1.5 * std::f64::consts::PI));
        }
    }
}
