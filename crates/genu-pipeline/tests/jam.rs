//! `genu validate jam` on OpenSim-JAM's cases (the committed fixtures in
//! tests/fixtures/opensim-jam, OpenSim-JAM's release model
//! models/lenhart2015_jam, which ran them, with its contact law and
//! coordinate dampers).
//!
//! In CI (about 12 s of FDK each in release): the anterior laxity case,
//! the anterior tibial translation from 0 to 100 N against the
//! reference's within the 0.5 mm, every compared frame converged;
//! and COMAK's walk, every coordinate and muscle force within its bound.
//! The passive flexion and isometric extension are ignored tests (`cargo
//! test -p genu-pipeline --release --test jam -- --ignored --nocapture`,
//! about 11-13 s each); their figures are printed.

use std::path::{Path, PathBuf};

use genu_pipeline::jam::{self, CaseRun, JamRequest, SpeedLimits, TRANSLATION_BOUND};
use genu_pipeline::FdkSettings;

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn run(case: &str, no_dampers: bool) -> CaseRun {
    let data = root().join(jam::DEFAULT_DATA);
    let model = root().join(jam::DEFAULT_MODEL);
    let out = std::env::temp_dir().join(format!("genu_jam_{case}_{}", std::process::id()));
    let req = JamRequest {
        data: data.clone(),
        model: model.clone(),
        out: out.clone(),
        cases: vec![case.to_string()],
        fdk: FdkSettings::default(),
        tone: None,
        no_gravity: false,
        no_dampers,
        max_isometric: false,
        millard: false,
        speeds: SpeedLimits::default(),
        criterion: None,
        no_reserves: false,
        reference_muscle_forces: false,
    };
    let mut runs = jam::simulate_request(&req, &out).expect("simulation");
    let written = if case == genu_pipeline::jam_walking::CASE {
        vec![format!("{case}_compared.csv"), "rms.csv".into()]
    } else {
        vec![
            format!("{case}_knee_coordinates.csv"),
            format!("{case}_ligament_contact_forces.csv"),
            format!("{case}_compared.csv"),
            "rms.csv".into(),
        ]
    };
    for f in written {
        assert!(out.join(&f).is_file(), "{f} written");
    }
    std::fs::remove_dir_all(&out).ok();
    assert_eq!(runs.len(), 1);
    let r = runs.remove(0);
    eprintln!(
        "{case}: {} frames, {} converged, {} compared, {:.1} s",
        r.frames, r.converged, r.compared, r.seconds
    );
    eprint!("{}", jam::rms_csv(&r.rms));
    eprint!("{}", jam::translation_csv(&r.translation));
    r
}

/// The anterior laxity: every compared frame converges (and there are
/// compared frames through the load ramp), and the anterior translation
/// under 0 -> 100 N is within 0.5 mm of the reference's (5.87 mm):
/// knee_tx_r, the reference's own coordinate, with the model's coordinate
/// dampers as ForsimTool integrates them (the default); knee_tx_r and the
/// Grood-Suntay TF AP in genu's quasi-static equilibrium (the static
/// laxity the test measures; the dampers let genu follow the reference's
/// unsettled rotation through the ramp, which adds 0.2 mm).
#[test]
fn anterior_laxity_translation_is_within_half_a_millimetre_of_the_reference() {
    for (no_dampers, measures) in [(false, &["knee_tx_r"][..]), (true, &["knee_tx_r", "TF AP"])] {
        let r = run("anterior_laxity", no_dampers);
        assert_eq!(
            r.compared_unconverged, 0,
            "a compared frame did not converge"
        );
        assert!(r.compared >= 100, "{} compared frames", r.compared);
        assert_eq!(r.translation.len(), 2);
        let checked: Vec<_> = r
            .translation
            .iter()
            .filter(|t| measures.contains(&t.measure.as_str()))
            .collect();
        assert_eq!(checked.len(), measures.len(), "{:?}", r.translation);
        for t in checked {
            assert_eq!((t.from.1, t.to.1), (0.0, 100.0), "{t:?}");
            assert!(
                (t.reference - 5.9e-3).abs() < 0.2e-3,
                "reference {} mm",
                t.reference * 1e3
            );
            assert!(
                (t.predicted - t.reference).abs() <= TRANSLATION_BOUND,
                "{} (dampers {}): {:.3} mm against the reference's {:.3} mm",
                t.measure,
                !no_dampers,
                t.predicted * 1e3,
                t.reference * 1e3
            );
        }
    }
}

/// The passive flexion 0 -> 90 deg and the isometric extension (the
/// figures printed): every frame and every compared frame converges.
#[test]
#[ignore = "the passive flexion and isometric extension: run by scripts/validate_jam.sh"]
fn passive_flexion_and_isometric_extension_converge_on_every_frame() {
    for case in ["passive_flexion", "isometric_extension"] {
        let r = run(case, false);
        assert_eq!(
            r.compared_unconverged, 0,
            "{case}: a compared frame did not converge"
        );
        assert!(r.compared > 0, "{case}: no compared frame");
        assert_eq!(r.converged, r.frames, "{case}: a frame did not converge");
    }
}

/// COMAK's walk (acceptance 3): with COMAK's inverse kinematics, criterion,
/// reserves, muscle model and the model's dampers, every frame converges
/// and every secondary coordinate and muscle force is within its bound of
/// COMAK's (TF 2 deg and 1 mm, PF 3 deg and 2 mm, muscles 5 % of F_max
/// RMS) over every frame COMAK solved.
#[test]
fn comak_walking_is_within_the_bounds_of_the_reference() {
    let r = run(genu_pipeline::jam_walking::CASE, false);
    assert_eq!(r.frames, 112);
    assert_eq!(r.converged, r.frames, "a frame did not converge");
    assert_eq!(r.compared, r.frames);
    let coordinates = r.rms.iter().filter(|x| x.unit != "% F_max").count();
    let muscles = r.rms.iter().filter(|x| x.unit == "% F_max").count();
    assert_eq!((coordinates, muscles), (11, 44), "rows compared");
    for x in &r.rms {
        assert!(
            x.rms.is_finite() && x.rms <= x.bound,
            "{} {:.3} {} RMS, bound {}",
            x.quantity,
            x.rms,
            x.unit,
            x.bound
        );
    }
}
