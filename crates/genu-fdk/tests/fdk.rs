//! FDK on the shipped synthetic lunges (issue acceptance 1, 2, 3 and 6).

mod common;

use std::sync::OnceLock;
use std::time::Duration;

use genu_fdk::trial::{solve_trial, TrialInput};
use genu_fdk::{FdkOptions, FrameResult, MuscleInput};
use genu_model::Model;
use nalgebra::DMatrix;

struct Solved {
    model: Model,
    inputs: Vec<TrialInput>,
    /// lunge_45, every frame.
    lunge_45: Vec<FrameResult>,
}

impl Solved {
    /// The shipped lunge trial `name`.
    fn trial(&self, name: &str) -> &TrialInput {
        self.inputs
            .iter()
            .find(|t| t.name == name)
            .unwrap_or_else(|| panic!("no trial {name}"))
    }
}

fn solved() -> &'static Solved {
    static S: OnceLock<Solved> = OnceLock::new();
    S.get_or_init(|| {
        let model = common::model();
        let inputs = common::lunges(&model);
        let t = inputs
            .iter()
            .find(|t| t.name == "lunge_45")
            .expect("lunge_45");
        let fdk = common::fdk(&model, FdkOptions::default());
        let lunge_45 = solve_trial(&fdk, t, None, |_| {})
            .into_iter()
            .map(|r| r.expect("frame input"))
            .collect();
        Solved {
            model,
            inputs,
            lunge_45,
        }
    })
}

/// Acceptance 1: the assembled Jacobian (analytic ligament and contact
/// stiffness, recruitment sensitivity, differences of kinematic terms)
/// against central differences of the whole residual (contact evaluated
/// afresh and recruitment solved at every evaluation) at 20 frames spread
/// over the lunge to 45 deg. The step is 1e-9 m or rad: the smooth contact
/// has a kink only where a triangle enters contact at zero depth, which so
/// small a step almost never straddles (on the faceted meshes the faces had
/// to be held, and at 1e-6 the translation columns disagreed by up to 8e-4).
#[test]
fn jacobian_matches_central_differences_at_20_frames() {
    let s = solved();
    let t = s.trial("lunge_45");
    let fdk = common::fdk(&s.model, FdkOptions::default());
    let mut ws = fdk.workspace();
    let n = t.frames();
    let mut worst: f64 = 0.0;
    for j in 0..20 {
        let k = j * (n - 1) / 19;
        let f = t.frame(k);
        let z = s.lunge_45[k].z.clone();
        let (_, jac) = fdk
            .residual_and_jacobian(&mut ws, &f, &z)
            .expect("jacobian");
        let m = z.len();
        let mut fd = DMatrix::zeros(m, m);
        let h = 1e-9;
        for i in 0..m {
            let (mut zp, mut zm) = (z.clone(), z.clone());
            zp[i] += h;
            zm[i] -= h;
            let d = (fdk.residual(&mut ws, &f, &zp).expect("residual")
                - fdk.residual(&mut ws, &f, &zm).expect("residual"))
                / (2.0 * h);
            fd.set_column(i, &d);
        }
        let rel = (&jac - &fd).norm() / fd.norm();
        println!(
            "frame {k:3} (flexion {:5.1} deg): |J - FD| / |FD| = {rel:.2e}",
            s.lunge_45[k].measures.tf.flexion.to_degrees()
        );
        worst = worst.max(rel);
    }
    println!("worst relative difference at 20 frames: {worst:.2e}");
    assert!(
        worst < 1e-4,
        "Jacobian differs from central differences by {worst:.2e}"
    );
}

fn report(name: &str, r: &[FrameResult]) -> usize {
    let conv = r.iter().filter(|f| f.converged).count();
    let iters: usize = r.iter().map(|f| f.iterations).sum();
    let (tf, tm) = r.iter().fold((0.0f64, 0.0f64), |a, f| {
        (a.0.max(f.tolerance_force), a.1.max(f.tolerance_moment))
    });
    let peak = r
        .iter()
        .map(|f| f.measures.tf.flexion.to_degrees())
        .fold(f64::MIN, f64::max);
    let overloaded = r
        .iter()
        .filter(|f| f.recruitment == genu_recruitment::Status::Overloaded)
        .count();
    println!("{name}: {} frames, {conv} converged, {:.2} iterations per frame, peak flexion {peak:.1} deg, tolerances up to {tf:.3} N and {tm:.4} N m, {overloaded} overloaded", r.len(), iters as f64 / r.len() as f64);
    for f in r.iter().filter(|f| !f.converged).take(5) {
        println!(
            "   flagged: flexion {:.1} deg, residual {:.3} N / {:.4} N m ({:?})",
            f.measures.tf.flexion.to_degrees(),
            f.residual_force,
            f.residual_moment,
            f.stop
        );
    }
    conv
}

/// Acceptance 2: every frame of every shipped synthetic lunge (to 20, 45,
/// 60 and 90 deg) converges to the documented tolerance (max(0.01 N,
/// 5e-4 F) and max(0.001 N m, 5e-5 m x F) for a contact load F;
/// genu_fdk's docs), the lunge to 90 deg through 204 overloaded frames.
#[test]
fn every_frame_of_every_lunge_converges() {
    let s = solved();
    assert_eq!(report("lunge_45", &s.lunge_45), s.lunge_45.len());
    for name in ["lunge_20", "lunge_60", "lunge_90"] {
        let t = s.inputs.iter().find(|t| t.name == name).expect("trial");
        let fdk = common::fdk(&s.model, FdkOptions::default());
        let r: Vec<FrameResult> = solve_trial(&fdk, t, None, |_| {})
            .into_iter()
            .map(|r| r.expect("frame input"))
            .collect();
        assert_eq!(report(name, &r), r.len(), "{name}: every frame converges");
    }
}

/// Acceptance 3: the first frame of the lunge to 20 deg started 2 mm and
/// 2 deg away (every translation +2 mm, every rotation and patellar
/// parameter +2 deg) from its solution converges to the same solution
/// within 1e-6 m and rad. The full solver (contact evaluated afresh at every
/// step) with the tolerance tightened to 1e-7 N and 1e-8 N m: the smooth
/// contact surfaces (genu_passive::CONTACT_SMOOTHING) make the residual
/// continuously differentiable, so Newton converges quadratically to an
/// isolated equilibrium; with the default tolerance the two starts are
/// printed too (they agree to what the tolerance allows).
#[test]
fn offset_start_converges_to_the_same_solution() {
    let s = solved();
    let t = s.trial("lunge_20");
    let f = t.frame(0);
    let gap = |a: &[f64], b: &[f64]| {
        a.iter()
            .zip(b)
            .map(|(x, y)| (x - y).abs())
            .fold(0.0, f64::max)
    };
    let mut options = FdkOptions::default();
    options.newton.force_tolerance = 1e-7;
    options.newton.moment_tolerance = 1e-8;
    options.newton.relative_tolerance = 0.0;
    let tight = common::fdk(&s.model, options);
    let mut tight_ws = tight.workspace();
    let base = tight
        .solve_frame(&mut tight_ws, &f, &tight.default_free())
        .expect("frame");
    assert!(base.converged, "reference solve: {:?}", base.stop);
    let offset: Vec<f64> = base
        .z
        .iter()
        .enumerate()
        .map(|(i, z)| {
            z + if tight.is_force(i) {
                2e-3
            } else {
                2f64.to_radians()
            }
        })
        .collect();
    let moved = tight
        .solve_frame(&mut tight_ws, &f, &offset)
        .expect("frame");
    assert!(moved.converged, "offset solve: {:?}", moved.stop);
    let diff = gap(&base.z, &moved.z);
    println!("tight tolerance: from the model's pose {} iterations, from the offset start {}; residuals {:.1e} / {:.1e} N, {:.1e} / {:.1e} N m; largest difference {diff:.2e} m or rad", base.iterations, moved.iterations, base.residual_force, moved.residual_force, base.residual_moment, moved.residual_moment);
    assert!(diff < 1e-6, "solutions differ by {diff:.3e}");
    let fdk = common::fdk(&s.model, FdkOptions::default());
    let mut ws = fdk.workspace();
    let a = fdk
        .solve_frame(&mut ws, &f, &fdk.default_free())
        .expect("frame");
    let b = fdk.solve_frame(&mut ws, &f, &offset).expect("frame");
    assert!(
        a.converged && b.converged,
        "default tolerance: {:?} {:?}",
        a.stop,
        b.stop
    );
    println!("default tolerance ({:.2} N, {:.3} N m): {} and {} iterations, largest difference {:.2e} m or rad", a.tolerance_force, a.tolerance_moment, a.iterations, b.iterations, gap(&a.z, &b.z));
}

/// A trial whose warm start is lost (here its first frame's start: the
/// knee's translations 8 cm off the model's pose) is found again: a frame
/// that fails from the last solution and by continuation is solved afresh
/// from the model's pose, as a first frame is, and the trial goes on from
/// there. Without that every frame failed from the lost start.
#[test]
fn a_trial_whose_start_is_lost_is_found_again_from_the_models_pose() {
    let s = solved();
    let t = s.trial("lunge_20");
    let fdk = common::fdk(&s.model, FdkOptions::default());
    let lost: Vec<f64> = fdk
        .default_free()
        .iter()
        .enumerate()
        .map(|(i, z)| z + if fdk.is_force(i) { 0.08 } else { 0.0 })
        .collect();
    let from_lost = fdk
        .solve_frame(&mut fdk.workspace(), &t.frame(0), &lost)
        .expect("frame input is fine");
    println!(
        "first frame from the lost start: converged {}, {:?}",
        from_lost.converged, from_lost.stop
    );
    assert!(!from_lost.converged, "the lost start must fail on its own");
    let short = first_frames(t, 4);
    let all = solve_trial(&fdk, &short, Some(&lost), |_| {});
    for (k, r) in all.iter().enumerate() {
        let r = r.as_ref().expect("frame input is fine");
        assert!(r.converged, "frame {k}: {:?}", r.stop);
    }
}

/// Acceptance 6: with every ligament removed and no contact the knee has
/// no equilibrium; the frame ends flagged, by the iteration limit or the
/// time limit, with its residual, and the trial goes on. (Muscles alone can
/// balance a dislocated knee, tibia 0.32 m away: such a point is flagged as
/// outside the FDK range, FdkOptions::range.)
#[test]
fn a_knee_without_ligaments_and_contact_is_flagged_not_hung() {
    let s = solved();
    let t = s.trial("lunge_20");
    let mut options = FdkOptions::default();
    options.newton.max_iterations = 15;
    options.newton.time_limit = None;
    let mut fdk = common::fdk(&s.model, options);
    fdk.without_ligaments_and_contact();
    let mut ws = fdk.workspace();
    let f = t.frame(0);
    let r = fdk
        .solve_frame(&mut ws, &f, &fdk.default_free())
        .expect("frame input is fine");
    println!("no ligaments, no contact: converged {}, {:?} after {} iterations, residual {:.3e} N, {:.3e} N m", r.converged, r.stop, r.iterations, r.residual_force, r.residual_moment);
    assert!(!r.converged);
    assert_eq!(r.stop, Some(genu_fdk::StopReason::IterationLimit));
    assert!(r.iterations <= 15);
    // The time limit ends a solve whose iteration limit is out of reach
    // (without it, this one ran 140 iterations, 0.25 s here, before no step
    // decreased the residual).
    let mut options = FdkOptions::default();
    options.newton.max_iterations = 1_000_000;
    options.newton.time_limit = Some(Duration::from_millis(50));
    let mut fdk = common::fdk(&s.model, options);
    fdk.without_ligaments_and_contact();
    let mut ws = fdk.workspace();
    let r = fdk
        .solve_frame(&mut ws, &f, &fdk.default_free())
        .expect("frame input is fine");
    println!(
        "time limit 0.05 s: {:?} after {:.3} s, {} iterations",
        r.stop,
        r.elapsed.as_secs_f64(),
        r.iterations
    );
    assert!(!r.converged);
    assert_eq!(r.stop, Some(genu_fdk::StopReason::TimeLimit));
    assert!(
        r.elapsed < Duration::from_secs(3),
        "stopped after {:?}",
        r.elapsed
    );
    // A whole (short) trial goes on past flagged frames.
    let short = first_frames(t, 3);
    let all = solve_trial(&fdk, &short, None, |_| {});
    assert_eq!(all.len(), 3);
    for r in all.iter().flatten() {
        println!("short trial: converged {}, {:?}", r.converged, r.stop);
    }
    assert!(all.iter().all(|r| r.as_ref().is_ok_and(|f| !f.converged)));
    // Each flagged frame is listed with its reason.
    let text = genu_fdk::output::flagged_text(&short, &all);
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines.len(), 3, "{text}");
    for (k, (l, r)) in lines.iter().zip(&all).enumerate() {
        let stop = r.as_ref().unwrap().stop.unwrap();
        assert!(
            l.starts_with(&format!("frame {} ", k + 1)) && l.contains(&stop.to_string()),
            "{l}"
        );
    }
    // A converged point outside FdkOptions::range is flagged: here a range
    // of 1 um and 1 urad around the model's pose, which the lunge's first
    // frame (converged with the default range) leaves.
    let fdk = common::fdk(
        &s.model,
        FdkOptions {
            range: (1e-6, 1e-6),
            ..FdkOptions::default()
        },
    );
    let r = fdk
        .solve_frame(&mut fdk.workspace(), &f, &fdk.default_free())
        .expect("frame input is fine");
    assert!(
        !r.converged && r.residual_force <= r.tolerance_force,
        "{:?}, residual {} N",
        r.stop,
        r.residual_force
    );
    assert_eq!(r.stop, Some(genu_fdk::StopReason::OutsideRange));
}

/// Bad input names the coordinate and is an error of that frame only.
#[test]
fn a_nan_coordinate_is_an_error_of_its_frame() {
    let s = solved();
    let t = s.trial("lunge_20");
    let mut bad = TrialInput {
        name: "bad".into(),
        times: t.times[..3].to_vec(),
        q: t.q[..3].to_vec(),
        qd: t.qd[..3].to_vec(),
        qdd: t.qdd[..3].to_vec(),
        loads: t.loads[..3].to_vec(),
        muscle_inputs: Vec::new(),
    };
    let c = s.model.coordinate("hip_flex_r").expect("hip_flex_r");
    bad.q[1][c] = f64::NAN;
    let fdk = common::fdk(&s.model, FdkOptions::default());
    let r = solve_trial(&fdk, &bad, None, |_| {});
    let e = r[1].as_ref().expect_err("frame 2 is bad").to_string();
    assert!(e.contains("hip_flex_r"), "{e}");
    assert!(r[0].as_ref().is_ok_and(|f| f.converged) && r[2].as_ref().is_ok_and(|f| f.converged));
}

/// The per-trial files: every file is written with one row per frame, the
/// column names of genu_fdk::output, and the values of the frame results
/// (contact in the tibial frame and body weights, convergence flags).
#[test]
fn output_files_hold_the_frame_results() {
    let s = solved();
    let t = s.trial("lunge_45");
    let n = 5;
    let mut input = first_frames(t, n);
    input.name = "probe".into();
    let results: Vec<Result<FrameResult, genu_fdk::FdkError>> =
        s.lunge_45[..n].iter().cloned().map(Ok).collect();
    let fdk = common::fdk(&s.model, FdkOptions::default());
    let dir = std::env::temp_dir().join(format!("genu_fdk_out_{}", std::process::id()));
    let limits = genu_fdk::checks::Limits::default();
    let flags = genu_fdk::checks::flag_frames(&s.model, &input, &results, &limits);
    let files = genu_fdk::output::write_trial(
        &dir,
        &s.model,
        &fdk.bundle_names(),
        &fdk.site_names(),
        &input,
        &results,
        &flags,
        &limits,
    )
    .expect("write");
    assert_eq!(files.len(), 8);
    let read = |suffix: &str| {
        let text = std::fs::read_to_string(dir.join(format!("probe_{suffix}"))).expect(suffix);
        let mut lines = text.lines();
        let header: Vec<String> = lines
            .next()
            .expect("header")
            .split(',')
            .map(String::from)
            .collect();
        let rows: Vec<Vec<f64>> = lines
            .map(|l| {
                l.split(',')
                    .map(|x| {
                        if x.is_empty() {
                            f64::NAN
                        } else {
                            x.parse().expect("number")
                        }
                    })
                    .collect()
            })
            .collect();
        (header, rows)
    };
    let bw = genu_fdk::output::body_weight(&s.model);
    let (h, rows) = read("contact_forces.csv");
    assert_eq!(rows.len(), n);
    let col = |name: &str| {
        h.iter()
            .position(|c| c == name)
            .unwrap_or_else(|| panic!("no column {name}"))
    };
    for (k, r) in s.lunge_45[..n].iter().enumerate() {
        assert!((rows[k][col("tf_medial_SI_BW")] - r.sites[0].force.y / bw).abs() < 1e-12);
        assert!((rows[k][col("pf_contact_AP_N")] - r.sites[2].force.x).abs() < 1e-9);
        assert!((rows[k][col("TF_flexion_deg")] - r.measures.tf.flexion.to_degrees()).abs() < 1e-9);
    }
    let (h, rows) = read("fdk_status.csv");
    let c = h.iter().position(|c| c == "converged").expect("converged");
    assert!(rows.iter().all(|r| r[c] == 1.0));
    let (h, rows) = read("muscle_forces.csv");
    assert_eq!(h.len(), 2 + s.model.muscles.len());
    let v = h
        .iter()
        .position(|c| c == "vaslat_r_N")
        .expect("vaslat_r_N");
    let i = s
        .model
        .muscles
        .iter()
        .position(|m| m.name == "vaslat_r")
        .expect("vaslat_r");
    assert!((rows[3][v] - s.lunge_45[3].muscle_forces[i]).abs() < 1e-9);
    let (h, _) = read("ligament_forces.csv");
    assert!(h.iter().any(|c| c == "ACLam_N") && h.iter().any(|c| c == "patellar_tendon_N"));
    assert!(dir.join("probe_coordinates.sto").is_file());
    let _ = std::fs::remove_dir_all(&dir);
}

/// The 12-DOF knee (`--elastic-tendon`: the patella's six coordinates free,
/// the six tendon bundles elastic): every frame of the lunge to 45 deg
/// converges, its Jacobian agrees with central differences at 5 frames,
/// and the elastic tendon's tension agrees with the 11-DOF knee's rigid
/// tendon reaction (quadriceps, ligaments and contact on the patella along
/// the tendon) within 3 % at 5 frames: two formulations of one equilibrium.
#[test]
fn the_12_dof_knee_solves_the_lunge_to_45() {
    let s = solved();
    let t = s.trial("lunge_45");
    let options = FdkOptions {
        patella: genu_passive::PatellaMode::ElasticTendon,
        ..FdkOptions::default()
    };
    let fdk = common::fdk(&s.model, options);
    let mut ws = fdk.workspace();
    assert_eq!(fdk.free_count(), 11);
    let r: Vec<FrameResult> = solve_trial(&fdk, t, None, |_| {})
        .into_iter()
        .map(|r| r.expect("frame input"))
        .collect();
    let conv = report("lunge_45, 12 DOF", &r);
    for k in [0, 150, 250, 350, 500] {
        println!(
            "frame {k}: flexion {:5.1} deg, tendon {:6.1} N (12 DOF) vs {:6.1} N (rigid, 11 DOF)",
            r[k].measures.tf.flexion.to_degrees(),
            r[k].tendon_force,
            s.lunge_45[k].tendon_force
        );
        assert!(
            (r[k].tendon_force - s.lunge_45[k].tendon_force).abs()
                < 0.03 * s.lunge_45[k].tendon_force,
            "frame {k}"
        );
    }
    assert_eq!(conv, r.len());
    let mut worst: f64 = 0.0;
    for k in [0, 150, 250, 350, 500] {
        let f = t.frame(k);
        let z = r[k].z.clone();
        fdk.hold_contact_faces(&mut ws, Some((&f, &z)))
            .expect("hold");
        let (_, jac) = fdk
            .residual_and_jacobian(&mut ws, &f, &z)
            .expect("jacobian");
        let mut fd = DMatrix::zeros(z.len(), z.len());
        for i in 0..z.len() {
            let (mut zp, mut zm) = (z.clone(), z.clone());
            zp[i] += 1e-9;
            zm[i] -= 1e-9;
            fd.set_column(
                i,
                &((fdk.residual(&mut ws, &f, &zp).expect("residual")
                    - fdk.residual(&mut ws, &f, &zm).expect("residual"))
                    / 2e-9),
            );
        }
        fdk.hold_contact_faces(&mut ws, None).expect("release");
        worst = worst.max((&jac - &fd).norm() / fd.norm());
    }
    println!("12 DOF: worst relative Jacobian difference at 5 frames {worst:.2e}");
    assert!(worst < 1e-4);
}

/// FdkOptions::recruited and ::tone at one frame of the lunge to 45 deg
/// (evaluated at its solution, no iteration; strength F_max and no passive
/// force, so that each muscle's force is known): with no recruited
/// equation no muscle is active and the pelvis residuals are undefined;
/// with a tone of 2 % every muscle pulls 0.02 F_max; with knee flexion
/// alone recruited, muscles act again. The FDK knee carries the iliotibial
/// band (pelvis to tibia), the knee alone (genu-passive) does not.
#[test]
fn prescribed_coordinates_recruit_no_muscle_and_tone_acts_on_every_one() {
    let s = solved();
    let t = s.trial("lunge_45");
    let k = 300;
    let z = &s.lunge_45[k].z;
    let at = |recruited: Option<Vec<String>>, tone: f64| {
        let o = FdkOptions {
            recruited,
            tone,
            strength: genu_muscle::StrengthModel::MaxIsometric,
            ..FdkOptions::default()
        };
        let fdk = common::fdk(&s.model, o);
        // No iteration: the frame evaluated at z.
        fdk.solve_frame_within(&mut fdk.workspace(), &t.frame(k), z, 0)
            .expect("frame")
    };
    let none = at(Some(vec![]), 0.0);
    assert!(
        none.muscle_forces.iter().all(|&f| f == 0.0),
        "a muscle pulls with nothing recruited"
    );
    assert!(
        none.pelvis.force.iter().all(|x| x.is_nan()),
        "pelvis residuals without pelvis equations: {:?}",
        none.pelvis.force
    );
    let toned = at(Some(vec![]), 0.02);
    for (m, (f, a)) in s
        .model
        .muscles
        .iter()
        .zip(toned.muscle_forces.iter().zip(&toned.activations))
    {
        assert!(
            (f - 0.02 * m.max_isometric_force).abs() < 1e-9 * m.max_isometric_force,
            "{}: {f} N",
            m.name
        );
        assert!((a - 0.02).abs() < 1e-12, "{}: activation {a}", m.name);
    }
    // Prescribed inputs replace the tone of their muscles only.
    let fdk = common::fdk(
        &s.model,
        FdkOptions {
            recruited: Some(vec![]),
            tone: 0.02,
            strength: genu_muscle::StrengthModel::MaxIsometric,
            ..FdkOptions::default()
        },
    );
    let with = |inputs: &[(usize, MuscleInput)]| {
        let frame = genu_fdk::FrameData {
            muscle_inputs: inputs,
            ..t.frame(k)
        };
        fdk.solve_frame_within(&mut fdk.workspace(), &frame, z, 0)
    };
    let given = with(&[
        (0, MuscleInput::Activation(0.5)),
        (1, MuscleInput::Force(123.0)),
    ])
    .expect("inputs");
    let fmax = |m: usize| s.model.muscles[m].max_isometric_force;
    assert!((given.muscle_forces[0] - 0.5 * fmax(0)).abs() < 1e-9 * fmax(0));
    assert_eq!((given.activations[0], given.muscle_forces[1]), (0.5, 123.0));
    assert!(given.activations[1].is_nan());
    assert_eq!(given.muscle_forces[2..], toned.muscle_forces[2..]);
    let e = with(&[(0, MuscleInput::Activation(1.5))])
        .unwrap_err()
        .to_string();
    assert!(e.contains(&s.model.muscles[0].name), "{e}");
    let knee = at(Some(vec!["knee_flex_r".into()]), 0.0);
    assert!(
        knee.muscle_forces.iter().any(|&f| f > 1.0),
        "no muscle extends the knee"
    );
    let recruiting = common::fdk(
        &s.model,
        FdkOptions {
            recruited: Some(vec!["knee_flex_r".into()]),
            ..FdkOptions::default()
        },
    );
    let forced = genu_fdk::FrameData {
        muscle_inputs: &[(0, MuscleInput::Force(1.0))],
        ..t.frame(k)
    };
    assert!(recruiting
        .solve_frame_within(&mut recruiting.workspace(), &forced, z, 0)
        .is_err());
    assert!(knee.pelvis.force.iter().all(|x| x.is_nan()));
    let unknown = FdkOptions {
        recruited: Some(vec!["no_such_coordinate".into()]),
        ..FdkOptions::default()
    };
    let dir = common::project("models/lenhart2015");
    let e = genu_fdk::Fdk::new(
        &s.model,
        |f| genu_model::format::load_mesh(&dir, f).map_err(|e| e.to_string()),
        unknown,
    )
    .err()
    .expect("unknown coordinate")
    .to_string();
    assert!(e.contains("no_such_coordinate"), "{e}");
    let fdk = common::fdk(&s.model, FdkOptions::default());
    assert!(
        fdk.bundle_names().iter().any(|n| n == "ITB1"),
        "the FDK knee has no iliotibial band"
    );
    let alone = genu_passive::PassiveKnee::new(
        &s.model,
        |f| genu_model::format::load_mesh(&dir, f).map_err(|e| e.to_string()),
        0.0,
        true,
    )
    .expect("passive knee");
    assert!(
        !alone.bundles.iter().any(|b| b.name == "ITB1"),
        "the knee alone has the iliotibial band"
    );
}

/// Each bad option is refused when the FDK knee is built, naming its field
/// and value; the defaults are valid.
#[test]
fn bad_fdk_options_are_errors_naming_the_field() {
    assert!(FdkOptions::default().validate().is_ok());
    let d = FdkOptions::default;
    let cases = [
        (
            FdkOptions {
                criterion: genu_recruitment::Criterion::VolumeWeighted { power: 1.0 },
                ..d()
            },
            "criterion.power = 1",
        ),
        (
            FdkOptions {
                reserves: vec![genu_fdk::ReserveActuator {
                    coordinate: "hip_flex_r".into(),
                    optimal_force: 0.0,
                }],
                ..d()
            },
            "reserves[0].optimal_force (hip_flex_r) = 0",
        ),
        (
            FdkOptions {
                difference_step: 0.0,
                ..d()
            },
            "difference_step = 0",
        ),
        (
            FdkOptions {
                range: (0.03, f64::NAN),
                ..d()
            },
            "range.1 = NaN",
        ),
        (FdkOptions { tone: -0.1, ..d() }, "tone = -0.1"),
        (
            FdkOptions {
                newton: genu_passive::SolveOptions {
                    max_iterations: 0,
                    ..d().newton
                },
                ..d()
            },
            "newton.max_iterations = 0",
        ),
    ];
    let model = common::model();
    let dir = common::project("models/lenhart2015");
    for (options, named) in cases {
        let e = genu_fdk::Fdk::new(
            &model,
            |f| genu_model::format::load_mesh(&dir, f).map_err(|e| e.to_string()),
            options,
        )
        .err()
        .map(|e| e.to_string())
        .unwrap_or_default();
        assert!(e.contains(named), "{named}: {e:?}");
    }
}

/// The first `n` frames of trial `t`, as a trial of their own.
fn first_frames(t: &TrialInput, n: usize) -> TrialInput {
    TrialInput {
        name: "short".into(),
        times: t.times[..n].to_vec(),
        q: t.q[..n].to_vec(),
        qd: t.qd[..n].to_vec(),
        qdd: t.qdd[..n].to_vec(),
        loads: t.loads[..n].to_vec(),
        muscle_inputs: Vec::new(),
    }
}

/// The model's coordinate dampers (FdkOptions::coordinate_springs): at a
/// lunge frame's solution, with the previous frame's knee_rot_r 1 mrad
/// behind and dt 0.01 s (0.1 rad/s), the residual gains exactly the
/// damper's -c v on knee_rot_r's FDK row and nothing on the others, and the
/// Jacobian -c / dt on its diagonal; at rest (the previous frame equal to
/// this one) and with the option off nothing changes.
#[test]
fn coordinate_dampers_act_with_the_speed_from_the_previous_frame() {
    let s = solved();
    let t = s.trial("lunge_45");
    let k = 300;
    let z = &s.lunge_45[k].z;
    let mut q_prev = s.lunge_45[k].q.clone();
    let rot = s.model.coordinate("knee_rot_r").expect("knee_rot_r");
    let c = s
        .model
        .coordinate_springs
        .iter()
        .find(|sp| sp.coord_id == rot)
        .expect("a damper on knee_rot_r")
        .viscosity;
    assert!(c > 0.0);
    let options = |coordinate_springs| FdkOptions {
        recruited: Some(vec![]),
        coordinate_springs,
        ..FdkOptions::default()
    };
    let (on, off) = (
        common::fdk(&s.model, options(true)),
        common::fdk(&s.model, options(false)),
    );
    let at = |fdk: &genu_fdk::Fdk, previous: Option<genu_fdk::Previous>| {
        let frame = genu_fdk::FrameData {
            previous,
            ..t.frame(k)
        };
        fdk.residual_and_jacobian(&mut fdk.workspace(), &frame, z)
            .expect("residual")
    };
    let (r0, j0) = at(&off, None);
    let rest = genu_fdk::Previous {
        q: &s.lunge_45[k].q.clone(),
        dt: 0.01,
    };
    let (r_rest, _) = at(&on, Some(rest));
    assert!(
        (&r_rest - &r0).amax() < 1e-9,
        "at rest: {}",
        (&r_rest - &r0).amax()
    );
    let (r_off, _) = at(&off, Some(rest));
    assert_eq!(r_off, r0);
    q_prev[rot] -= 1e-3;
    let moving = genu_fdk::Previous {
        q: &q_prev,
        dt: 0.01,
    };
    let (r1, j1) = at(&on, Some(moving));
    let d = &r1 - &r0;
    let i = d.iamax();
    assert!(
        (d[i] + c * 0.1).abs() < 1e-9,
        "row {i}: {} for {}",
        d[i],
        -c * 0.1
    );
    let others = d.iter().enumerate().filter(|(j, _)| *j != i);
    assert!(
        others.map(|(_, x)| x.abs()).fold(0.0, f64::max) < 1e-9,
        "{d}"
    );
    // The Jacobian's share of the dampers, against central differences of
    // theirs in the residual (knee_rot_r moves the patella's dampers too,
    // through the tendon): -c / dt at least on the diagonal.
    let dj = &j1 - &j0;
    let h = 1e-7;
    let residual = |fdk: &genu_fdk::Fdk, x: f64| {
        let mut zp = z.clone();
        zp[i] += x;
        let frame = genu_fdk::FrameData {
            previous: Some(moving),
            ..t.frame(k)
        };
        fdk.residual(&mut fdk.workspace(), &frame, &zp)
            .expect("residual")
    };
    let share = ((residual(&on, h) - residual(&on, -h)) - (residual(&off, h) - residual(&off, -h)))
        / (2.0 * h);
    assert!(dj[(i, i)] <= -c / 0.01 * (1.0 - 1e-9), "{}", dj[(i, i)]);
    let e = (dj.column(i) - &share).amax();
    assert!(e < 1e-4 * share.amax(), "{e} of {}", share.amax());
}
