//! The main job end to end on a trial folder with the standing trial and
//! the lunge to 20 deg of the shipped synthetic lunges.

use genu_pipeline::main_job::{run, MainJob};
use genu_pipeline::FdkSettings;

mod common;
use common::{lunge_20_folder, project};

/// Calibration, MKO, FDK, evaluation, run.toml and a report whose FDK
/// sections are plotted from the real output files (contact per site,
/// ligaments, muscles, residuals); a stale trial folder of the previous
/// results does not survive; the reference travels with the results, so
/// that the report rebuilt without --reference keeps its reference points,
/// and is refused rather than rebuilt without them when the copy is gone.
#[test]
fn main_job_writes_every_output_and_the_report_plots_them() {
    let root = std::env::temp_dir().join(format!("genu_main_job_{}", std::process::id()));
    let trials = root.join("trials");
    lunge_20_folder(&trials);
    let out = root.join("results");
    let stale = out.join("stale_folder");
    std::fs::create_dir_all(&stale).expect("stale folder");
    std::fs::copy(
        project("trials/reference/biplanar_lunge_reference.csv"),
        stale.join("lunge_45_clinical_measures.csv"),
    )
    .expect("stale file");
    let job = MainJob {
        trials: trials.clone(),
        out: out.clone(),
        reference: Some(project("trials/reference/biplanar_lunge_reference.csv")),
        fdk: FdkSettings {
            threads: Some(1),
            ..FdkSettings::default()
        },
    };
    let outcome = run(&job).expect("main job");
    assert!(outcome.success(), "{outcome:?}");
    assert_eq!(outcome.trials, 1);
    for f in [
        "clinical_measures.csv",
        "contact_forces.csv",
        "ligament_forces.csv",
        "ligament_bundle_forces.csv",
        "muscle_forces.csv",
        "activations.csv",
        "fdk_status.csv",
        "coordinates.sto",
    ] {
        let p = out.join("lunge_folder").join(format!("lunge_20_{f}"));
        assert!(
            p.metadata().map(|m| m.len() > 1000).unwrap_or(false),
            "{} missing or empty",
            p.display()
        );
    }
    assert!(!stale.exists(), "the stale trial folder survived");
    let html = std::fs::read_to_string(out.join("report.html")).expect("report");
    assert!(
        !html.contains("could not be read"),
        "a results file was not read by the report"
    );
    assert!(
        !html.contains("stale_folder"),
        "the stale folder is reported"
    );
    for id in [
        "contact_tf_medial",
        "contact_tf_lateral",
        "contact_pf_contact",
        "ligaments_tf",
        "ligaments_pf",
    ] {
        let at = html
            .find(&format!("data-plot=\"{id}\""))
            .unwrap_or_else(|| panic!("no plot {id}"));
        let svg = &html[at..at + html[at..].find("</svg>").expect("svg end")];
        assert!(
            svg.contains("<path") || svg.contains("<polyline"),
            "plot {id} has no data"
        );
    }
    let meta = std::fs::read_to_string(out.join("run.toml")).expect("run.toml");
    assert!(
        meta.contains("reference = \"biplanar_lunge_reference.csv\""),
        "{meta}"
    );
    // One lunge to 20 deg: the evaluation has its 20 deg rows.
    let ev = std::fs::read_to_string(out.join("evaluation.csv")).expect("evaluation");
    assert!(ev.lines().count() > 10);
    // A lunge that stops at 20 deg has no change from 20 deg to show: the
    // offset-free table has its header and no row with a model value.
    let free = std::fs::read_to_string(out.join(genu_pipeline::main_job::OFFSET_FREE_FILE))
        .expect("offset-free evaluation");
    assert!(
        free.starts_with(genu_eval::evaluation::OFFSET_FREE_CSV_HEADER),
        "{free}"
    );
    let rows: Vec<&str> = free.lines().skip(1).collect();
    assert!(!rows.is_empty());
    assert!(
        rows.iter().all(|r| r.split(',').nth(4) == Some("0")),
        "{free}"
    );
    // The report rebuilt from the results alone has the reference points.
    const REFERENCE: &str = "reference mean ± SD";
    assert!(
        html.contains(REFERENCE),
        "no reference points in the report"
    );
    std::fs::remove_file(out.join("report.html")).expect("remove report");
    genu_pipeline::report::rebuild(&out, None).expect("rebuilt");
    let rebuilt = std::fs::read_to_string(out.join("report.html")).expect("rebuilt report");
    assert!(
        rebuilt.contains(REFERENCE),
        "the rebuilt report lost its reference points"
    );
    std::fs::remove_file(out.join("biplanar_lunge_reference.csv")).expect("remove reference");
    let err =
        genu_pipeline::report::rebuild(&out, None).expect_err("a missing reference is an error");
    assert!(
        err.to_string().contains("biplanar_lunge_reference.csv"),
        "{err}"
    );
    // Results that name no reference but were evaluated against one (as an
    // earlier genu wrote them) are refused too, the report left as it was.
    let meta: String = meta
        .lines()
        .filter(|l| !l.starts_with("reference ="))
        .map(|l| format!("{l}\n"))
        .collect();
    std::fs::write(out.join("run.toml"), meta).expect("run.toml without reference");
    let err = genu_pipeline::report::rebuild(&out, None)
        .expect_err("an evaluation without its reference is an error");
    assert!(err.to_string().contains("names no reference"), "{err}");
    assert_eq!(
        std::fs::read_to_string(out.join("report.html")).expect("report"),
        rebuilt,
        "the report was overwritten"
    );
    let _ = std::fs::remove_dir_all(&root);
}
