//! The passive knee on the Lenhart 2015 model: stiffness against central
//! differences, slack-length calibration (issue 4, acceptance 4), the
//! passive-flexion sweep (acceptance 3); the knee and its workspace apart
//! (an evaluation depends on its inputs alone, not on what the workspace
//! evaluated before), and bad solve options as errors naming the field.

use genu_passive::{sweep, PassiveKnee, SolveOptions};
use genu_tissue::LigamentLaw;
use std::path::PathBuf;

fn model_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../models/lenhart2015")
}

fn knee(free_patella: bool) -> PassiveKnee {
    let dir = model_dir();
    let model = genu_model::format::load(&dir).unwrap();
    PassiveKnee::new(
        &model,
        |f| genu_model::format::load_mesh(&dir, f).map_err(|e| e.to_string()),
        10.0,
        free_patella,
    )
    .unwrap()
}

/// The analytic force stiffness plus the differenced geometric part is the
/// derivative of the residual: compared with central differences of the
/// full residual (contact searched anew) at 20 solved poses (0 to 114 deg),
/// shifted off equilibrium so that ligaments and contact are loaded unevenly.
#[test]
fn stiffness_matches_central_differences() {
    let k = knee(true);
    let s = sweep::sweep(&k, 0.0, 120.0, 2.0, &SolveOptions::default());
    let mut ws = k.workspace();
    assert!(s.failure.is_none(), "{:?}", s.failure);
    let mut worst_exact: f64 = 0.0;
    let mut worst_quasi: f64 = 0.0;
    let mut worst_searched: f64 = 0.0;
    for (i, deg) in (0..20usize).map(|i| i * 3).enumerate() {
        let eq = &s.poses[deg];
        let mut zt = eq.z.clone();
        // Small off-equilibrium shifts (0.05 mm, 0.05 deg scale).
        for (j, v) in zt.iter_mut().enumerate() {
            *v += 5e-5 * (((i * 7 + j * 3) % 5) as f64 - 2.0) / 2.0;
        }
        let (_, h) = k.residual_and_stiffness(&mut ws, eq.flexion, &zt, true);
        let (_, hq) = k.residual_and_stiffness(&mut ws, eq.flexion, &zt, false);
        // Small: a triangle whose depth is below the step enters or leaves
        // contact within it, and the force's slope jumps by that triangle's
        // stiffness (1e-6 m bias the differences by 1e-3; with 1e-8 m one
        // triangle crossed at 18 and at 90 deg, 9e-5 and 5e-4 off). At 1e-10
        // m the rounding noise of the differences stays near 1e-7.
        let step = 1e-10;
        let differences = |ws: &mut genu_passive::KneeWorkspace| {
            let mut fd = h.clone();
            for c in 0..zt.len() {
                let mut p = zt.clone();
                p[c] += step;
                let (tp, _) = k.residual_and_stiffness(ws, eq.flexion, &p, false);
                p[c] -= 2.0 * step;
                let (tm, _) = k.residual_and_stiffness(ws, eq.flexion, &p, false);
                fd.set_column(c, &((tp - tm) / (2.0 * step)));
            }
            fd
        };
        let searched = differences(&mut ws);
        k.hold_contact_faces(&mut ws, Some((eq.flexion, &zt)));
        let fd = differences(&mut ws);
        k.hold_contact_faces(&mut ws, None);
        let e = (&h - &fd).norm() / fd.norm();
        let eq_ = (&hq - &fd).norm() / fd.norm();
        let es = (&h - &searched).norm() / searched.norm();
        eprintln!("{} deg: relative error of the stiffness {e:.2e} on the smooth branch (without the geometric part {eq_:.2e}); {es:.2e} against differences with the contact searched anew", eq.flexion.to_degrees());
        worst_exact = worst_exact.max(e);
        worst_quasi = worst_quasi.max(eq_);
        worst_searched = worst_searched.max(es);
    }
    // Issue 4's criterion (relative 1e-5), on the smooth branch and with
    // the contact searched anew alike.
    assert!(worst_exact < 1e-5, "stiffness error {worst_exact}");
    assert!(
        worst_searched < 1e-5,
        "stiffness error, contact searched {worst_searched}"
    );
    // The geometric part is small but not nothing.
    assert!(
        worst_quasi > worst_exact,
        "quasi {worst_quasi} exact {worst_exact}"
    );
}

/// Acceptance 4: set known slack lengths (a different x per ligament),
/// compute the group resultants, perturb every slack length by 5%, and
/// calibrate: the known slack lengths come back within 0.1%.
#[test]
fn slack_calibration_recovers_known_slack_lengths() {
    let mut k = knee(true);
    let z = k.default_free();
    let lengths = k.bundle_lengths(&mut k.workspace(), 0.0, &z);
    let groups = sweep::groups(&k);
    let names: Vec<&str> = groups.iter().map(|(g, _)| g.as_str()).collect();
    // Known x per group in [-10, 10] with every group taut (x > 0 means
    // l0 < l_e): 1.5%, 2.5%, ... cycling to 8.5%.
    let known: Vec<f64> = (0..groups.len()).map(|i| 1.5 + (i % 8) as f64).collect();
    for ((_, members), x) in groups.iter().zip(&known) {
        for &m in members {
            k.bundles[m].law = k.bundles[m]
                .law
                .with_slack_length(lengths[m] * (1.0 - x / 100.0));
        }
    }
    let truth: Vec<f64> = k.bundles.iter().map(|b| b.law.slack_length()).collect();
    let targets = k.group_resultants(&mut k.workspace(), 0.0, &z, &names);
    assert!(
        targets.iter().all(|&t| t > 1.0),
        "every group taut: {targets:?}"
    );
    for b in k.bundles.iter_mut() {
        b.law = b.law.with_slack_length(b.law.slack_length() * 1.05);
    }
    let pairs: Vec<(&str, f64)> = names.iter().copied().zip(targets.iter().copied()).collect();
    let result = k.calibrate_slack_lengths(0.0, &z, &pairs).unwrap();
    let mut worst: f64 = 0.0;
    for (b, t) in k.bundles.iter().zip(&truth) {
        let rel = (b.law.slack_length() - t).abs() / t;
        worst = worst.max(rel);
        assert!(rel < 1e-3, "{}: {} vs {}", b.name, b.law.slack_length(), t);
    }
    for ((c, x), g) in result.iter().zip(&known).zip(&names) {
        assert!(
            (c.x_percent - x).abs() < 1e-6,
            "{g}: x {} vs {x}",
            c.x_percent
        );
        assert!(
            (c.force - c.target).abs() < 1e-6 * c.target.max(1.0),
            "{g}: {} vs {}",
            c.force,
            c.target
        );
    }
    eprintln!(
        "calibrated {} groups; worst slack-length error {worst:.2e}",
        names.len()
    );
}

/// Acceptance 3: the sweep converges at every degree from 0 to 130, the
/// tibia rotates internally with early flexion (screw home reversed) and
/// translates anteriorly with flexion.
/// The tables it writes agree with the committed ones.
#[test]
fn passive_flexion_sweep_converges_every_degree() {
    let k = knee(true);
    let opts = SolveOptions::default();
    let s = sweep::sweep(&k, 0.0, 130.0, 1.0, &opts);
    assert!(s.failure.is_none(), "{:?}", s.failure);
    assert_eq!(s.poses.len(), 131);
    let ie = |d: usize| s.poses[d].measures.tf.ie.to_degrees();
    assert!(
        ie(35) - ie(0) > 5.0,
        "internal rotation with flexion: {} -> {}",
        ie(0),
        ie(35)
    );
    // Anterior translation of the tibia from the flexion axis grows with
    // flexion at every step of 10 degrees.
    let ant = |d: usize| s.poses[d].tibia_translation.x;
    for d in (10..=130).step_by(10) {
        assert!(
            ant(d) > ant(d - 10),
            "anterior translation {} at {} deg, {} at {d}",
            ant(d - 10),
            d - 10,
            ant(d)
        );
    }
    for e in &s.poses {
        assert!(e.residual_force.is_finite() && e.iterations <= opts.max_iterations);
    }
    // Against the committed coupling table (tests/fixtures/passive): the
    // same code gives the same solutions to well within the tolerance.
    let committed = std::fs::read_to_string(
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../tests/fixtures/passive/coupling.csv"),
    )
    .unwrap();
    let now = sweep::coupling_table(&k, &s.poses);
    let parse = |t: &str| -> Vec<Vec<f64>> {
        t.lines()
            .skip(1)
            .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
            .collect()
    };
    let (a, b) = (parse(&committed), parse(&now));
    assert_eq!(a.len(), b.len());
    let worst = a
        .iter()
        .flatten()
        .zip(b.iter().flatten())
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max);
    assert!(
        worst < 2e-4,
        "coupling table differs from the committed one by {worst} (rad or m)"
    );
}

/// Everything one evaluation at (flexion, z) gives, bit for bit: residual
/// and stiffness with the geometric part (the perturbed poses), then the
/// generalised forces, tensions, lengths and contact at the pose.
fn evaluate(
    k: &PassiveKnee,
    ws: &mut genu_passive::KneeWorkspace,
    (flexion, z): (f64, &[f64]),
) -> Vec<u64> {
    ws.forget_warm_starts();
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
/// other ligament wraps and contact faces), then B again: the same bits,
/// each evaluation after a reset of the wraps' warm starts (the one
/// history a workspace keeps, KneeWorkspace::forget_warm_starts); and a
/// solve, fresh or in the used workspace, the same bits too. Without the
/// reset (the warm starts carried from one evaluation to the next) B after
/// A differs in its last bits.
#[test]
fn an_evaluation_does_not_depend_on_the_one_before() {
    let k = knee(true);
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
    // model's pose, fresh and in the used workspace.
    let o = SolveOptions::default();
    let s1 = k.solve(&mut k.workspace(), 0.0, &home, &o).unwrap();
    used.forget_warm_starts();
    let s2 = k.solve(&mut used, 0.0, &home, &o).unwrap();
    assert_eq!(s1.z, s2.z);
    assert_eq!(s1.bundle_forces, s2.bundle_forces);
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
    let k = knee(true);
    let mut ws = k.workspace();
    for (options, named) in cases {
        let e = k
            .solve(&mut ws, 0.0, &k.default_free(), &options)
            .unwrap_err()
            .to_string();
        assert!(e.contains(named), "{e}");
    }
}
