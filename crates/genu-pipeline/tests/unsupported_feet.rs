//! The shipped walking trial: no force plate carries the right foot before
//! 0.74 s (plate 1 carries the left foot from then, plate 2 the right foot
//! from 1.26 s), so its stance frames before then are flagged unsupported,
//! while the right stance on plate 2 (left foot in swing) is supported.

use std::path::Path;

use genu_fdk::checks::{unsupported_feet, Limits};

#[test]
fn walking_frames_without_a_plate_under_the_stance_foot_are_unsupported() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../trials/lenhart2015_walk");
    let cfg = genu_pipeline::trial::read_config(&dir, &[]).expect("trial.toml");
    let model =
        genu_pipeline::models::load_for_trial(None, &dir, cfg.model.as_deref()).expect("model");
    let out = std::env::temp_dir().join(format!("genu_unsupported_{}", std::process::id()));
    let (jobs, _) = genu_pipeline::jobs::mko_jobs(&model, &dir, &cfg, "walk", &out).expect("MKO");
    let _ = std::fs::remove_dir_all(&out);
    let input = &jobs[0].input;
    let flags = unsupported_feet(&model.model, input, &Limits::default());
    let at = |from: f64, to: f64| {
        input
            .times
            .iter()
            .zip(&flags)
            .filter(move |(t, _)| (from..to).contains(*t))
            .map(|(_, f)| f.as_deref())
    };
    let early: Vec<Option<&str>> = at(0.6, 0.74).collect();
    assert!(!early.is_empty());
    assert!(
        early.iter().all(|f| *f == Some("calcn_r")),
        "0.6-0.74 s: {early:?}"
    );
    let on_plate: Vec<Option<&str>> = at(1.45, 1.75).collect();
    assert!(!on_plate.is_empty());
    assert!(
        on_plate.iter().all(Option::is_none),
        "1.45-1.75 s: {on_plate:?}"
    );
    let count = |foot: &str| flags.iter().filter(|f| f.as_deref() == Some(foot)).count();
    println!(
        "walk: {} frames, unsupported calcn_r {}, calcn_l {}",
        flags.len(),
        count("calcn_r"),
        count("calcn_l")
    );
}
