//! The knee and its workspace apart: an evaluation depends on its inputs
//! alone, not on what the workspace evaluated before; and bad solve
//! options are errors naming the field.

use genu_passive::{PassiveKnee, SolveOptions};
use std::path::PathBuf;

fn knee() -> PassiveKnee {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../models/lenhart2015");
    let model = genu_model::format::load(&dir).unwrap();
    PassiveKnee::new(
        &model,
        |f| genu_model::format::load_mesh(&dir, f).map_err(|e| e.to_string()),
        10.0,
        true,
    )
    .unwrap()
}

/// Everything one evaluation at (flexion, z) gives, bit for bit: residual
/// and stiffness with the geometric part (the perturbed poses), then the
/// generalised forces, tensions, lengths and contact at the pose.
fn evaluate(
    k: &PassiveKnee,
    ws: &mut genu_passive::KneeWorkspace,
    (flexion, z): (f64, &[f64]),
) -> Vec<u64> {
    let (tau, h) = k.residual_and_stiffness(ws, flexion, z, true);
    let f = k.knee_forces(ws, flexion, z, true);
    let sites = k.sites_in_tibia(ws, &f.contact);
    tau.iter()
        .chain(h.iter())
        .chain(f.generalised.iter())
        .chain(f.elastic.iter().flatten())
        .chain(&f.forces)
        .chain(&f.lengths)
        .chain(sites.iter().flat_map(|s| s.force.iter()))
        .chain(std::iter::once(&f.tendon_force))
        .map(|x| x.to_bits())
        .collect()
}

/// Frame B evaluated in a fresh workspace, and in a workspace that
/// evaluated B, then A (another flexion, the tibia and patella elsewhere,
/// other ligament wraps and contact faces), then B again: the same bits.
/// With the knee's old shared cache (the wraps' warm starts carried from
/// one evaluation to the next, the geometric stiffness's perturbed poses
/// evaluated in it) B after A differed in its last bits.
#[test]
fn an_evaluation_does_not_depend_on_the_one_before() {
    let k = knee();
    let home = k.default_free();
    let shifted = |by: f64| -> Vec<f64> {
        home.iter()
            .enumerate()
            .map(|(i, v)| v + by * (1.0 + (i % 3) as f64))
            .collect()
    };
    let (zb, za) = (shifted(2e-4), shifted(-3e-3));
    let b = (20f64.to_radians(), zb.as_slice());
    let a = (65f64.to_radians(), za.as_slice());
    let fresh = evaluate(&k, &mut k.workspace(), b);
    let mut used = k.workspace();
    let first = evaluate(&k, &mut used, b);
    let at_a = evaluate(&k, &mut used, a);
    let again = evaluate(&k, &mut used, b);
    let differing = |x: &[u64]| x.iter().zip(&fresh).filter(|(a, b)| a != b).count();
    assert!(differing(&at_a) > 0, "A and B are different poses");
    for (what, x) in [("B in a used workspace", &first), ("B after A", &again)] {
        assert!(
            x.len() == fresh.len() && differing(x) == 0,
            "{what}: {} of {} values differ",
            differing(x),
            fresh.len()
        );
    }
    // A solve is a function of its inputs too: full extension from the
    // model's pose, fresh and after a solve at 5 deg.
    let o = SolveOptions::default();
    let s1 = k.solve(&mut k.workspace(), 0.0, &home, &o).unwrap();
    k.solve(&mut used, 5f64.to_radians(), &s1.z, &o).unwrap();
    let s2 = k.solve(&mut used, 0.0, &home, &o).unwrap();
    assert_eq!(s1.z, s2.z);
    assert_eq!(s1.iterations, s2.iterations);
}

/// Each bad option is refused by the solve, naming its field and value;
/// the defaults are valid.
#[test]
fn bad_solve_options_are_errors_naming_the_field() {
    assert!(SolveOptions::default().validate().is_ok());
    let d = SolveOptions::default;
    let cases = [
        (
            SolveOptions {
                force_tolerance: 0.0,
                ..d()
            },
            "force_tolerance = 0",
        ),
        (
            SolveOptions {
                moment_tolerance: f64::NAN,
                ..d()
            },
            "moment_tolerance = NaN",
        ),
        (
            SolveOptions {
                relative_tolerance: -1e-3,
                ..d()
            },
            "relative_tolerance = -0.001",
        ),
        (
            SolveOptions {
                max_step: f64::INFINITY,
                ..d()
            },
            "max_step = inf",
        ),
        (
            SolveOptions {
                max_angle_step: -0.1,
                ..d()
            },
            "max_angle_step = -0.1",
        ),
        (
            SolveOptions {
                max_iterations: 0,
                ..d()
            },
            "max_iterations = 0",
        ),
        (
            SolveOptions {
                time_limit: Some(std::time::Duration::ZERO),
                ..d()
            },
            "time_limit = 0ns",
        ),
    ];
    let k = knee();
    let mut ws = k.workspace();
    for (options, named) in cases {
        let e = k
            .solve(&mut ws, 0.0, &k.default_free(), &options)
            .unwrap_err()
            .to_string();
        assert!(e.contains(named), "{e}");
    }
}
