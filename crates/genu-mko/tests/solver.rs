//! The per-frame solver on markers made by the model itself: coupling curves,
//! bounds, locked coordinates, missing markers.

use std::path::Path;

use genu_kinematics::{forward_kinematics, marker_positions, Poses};
use genu_mko::{
    markerset, CoordinateSpec, Coupling, MkoConfig, Problem, Role, SolverSettings, Workspace,
};
use genu_model::{Function, Model};

fn model() -> Model {
    genu_model::format::load(
        &Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models/lenhart2015"),
    )
    .unwrap()
}

/// Model markers at pose `q`, in ground.
fn markers_at(model: &Model, q: &[f64]) -> Vec<Option<genu_mko::Vec3>> {
    let mut poses = Poses::new(model);
    forward_kinematics(model, q, &mut poses);
    marker_positions(model, &poses)
        .into_iter()
        .map(|p| Some(p.coords))
        .collect()
}

fn set_q(model: &Model, q: &mut [f64], values: &[(&str, f64)]) {
    for (n, v) in values {
        q[model.coordinate(n).unwrap()] = *v;
    }
}

fn walking_pose(model: &Model) -> Vec<f64> {
    let mut q = model.default_coordinates();
    set_q(
        model,
        &mut q,
        &[
            ("pelvis_tilt", -0.1),
            ("pelvis_list", 0.05),
            ("pelvis_rot", 0.2),
            ("pelvis_tx", 0.3),
            ("pelvis_ty", 0.92),
            ("pelvis_tz", -0.1),
            ("hip_flex_r", 0.5),
            ("hip_add_r", -0.1),
            ("hip_rot_r", 0.15),
            ("knee_flex_r", 0.9),
            ("ankle_flex_r", 0.2),
            ("subt_angle_r", -0.1),
            ("hip_flex_l", -0.2),
            ("knee_flex_l", 0.3),
            ("lumbar_ext", -0.1),
        ],
    );
    q
}

#[test]
fn coupled_knee_coordinates_follow_their_curves() {
    let model = model();
    let flex = [0.0, 0.5, 1.0, 1.5, 2.0];
    let couplings = vec![
        Coupling {
            coordinate: "knee_add_r".into(),
            driver: "knee_flex_r".into(),
            function: Function::simm_spline(flex.to_vec(), vec![0.0, 0.02, 0.05, 0.06, 0.06])
                .unwrap(),
        },
        Coupling {
            coordinate: "knee_rot_r".into(),
            driver: "knee_flex_r".into(),
            function: Function::simm_spline(flex.to_vec(), vec![0.0, -0.08, -0.15, -0.2, -0.22])
                .unwrap(),
        },
        Coupling {
            coordinate: "knee_tx_r".into(),
            driver: "knee_flex_r".into(),
            function: Function::simm_spline(
                flex.to_vec(),
                vec![0.0, -0.004, -0.008, -0.01, -0.011],
            )
            .unwrap(),
        },
    ];
    let cfg = MkoConfig {
        coupling: couplings,
        ..Default::default()
    };
    let spec = cfg.coordinate_spec(&model);
    let set = markerset::from_model(&model);
    let problem = Problem::new(&model, set.clone(), vec![1.0; set.len()], &spec).unwrap();
    let knee_add = model.coordinate("knee_add_r").unwrap();
    assert!(matches!(problem.roles[knee_add], Role::Coupled { .. }));
    assert!(matches!(
        problem.roles[model.coordinate("knee_ty_r").unwrap()],
        Role::Held(_)
    ));
    // Truth: the walking pose with the coupled coordinates on their curves.
    let mut truth = walking_pose(&model);
    let x_true = problem.x_from_q(&truth);
    problem.full_q(&x_true, &mut truth);
    assert!((truth[knee_add] - cfg.coupling[0].function.eval(0.9)[0]).abs() < 1e-15);
    let meas = markers_at(&model, &truth);
    let mut ws = Workspace::new(&model, &problem);
    let mut x = problem.initial_x();
    let settings = SolverSettings::default();
    let fit = problem.solve_frame(&model, &meas, &mut x, &mut ws, &settings, 1000);
    let mut q = vec![0.0; truth.len()];
    problem.full_q(&x, &mut q);
    let worst = q
        .iter()
        .zip(&truth)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    println!("coupled knee: {} iterations from the default pose, largest coordinate error {worst:.2e}, marker RMS {:.2e} m", fit.iterations, fit.rms);
    assert!(worst < 1e-8, "{worst}");
    assert!(fit.rms < 1e-9);
    // Without the couplings, the same markers cannot be fitted exactly: the
    // curves matter to the solution.
    let plain = Problem::new(
        &model,
        set.clone(),
        vec![1.0; set.len()],
        &MkoConfig::default().coordinate_spec(&model),
    )
    .unwrap();
    let mut ws2 = Workspace::new(&model, &plain);
    let mut x2 = plain.initial_x();
    let fit2 = plain.solve_frame(&model, &meas, &mut x2, &mut ws2, &settings, 1000);
    assert!(fit2.rms > 1e-4, "{}", fit2.rms);
}

#[test]
fn bounds_and_locks_are_respected() {
    let model = model();
    let set = markerset::from_model(&model);
    let knee = model.coordinate("knee_flex_r").unwrap();
    let lo = model.coordinates[knee].range[0];
    // Markers of a hyper-extended knee, 10 degrees beyond the range.
    let mut truth = walking_pose(&model);
    truth[knee] = lo - 10f64.to_radians();
    let meas = markers_at(&model, &truth);
    let spec = MkoConfig::default().coordinate_spec(&model);
    let problem = Problem::new(&model, set.clone(), vec![1.0; set.len()], &spec).unwrap();
    let mut ws = Workspace::new(&model, &problem);
    let mut x = problem.initial_x();
    problem.solve_frame(
        &model,
        &meas,
        &mut x,
        &mut ws,
        &SolverSettings::default(),
        1000,
    );
    let mut q = vec![0.0; truth.len()];
    problem.full_q(&x, &mut q);
    assert_eq!(q[knee], lo, "knee flexion held at its lower bound");

    // A held coordinate stays at its default whatever the markers say.
    let mut spec = CoordinateSpec {
        hold: vec!["ankle_flex_r".into()],
        ..spec
    };
    spec.hold.push("subt_angle_r".into());
    let problem = Problem::new(&model, set.clone(), vec![1.0; set.len()], &spec).unwrap();
    let truth = walking_pose(&model);
    let meas = markers_at(&model, &truth);
    let mut ws = Workspace::new(&model, &problem);
    let mut x = problem.initial_x();
    problem.solve_frame(
        &model,
        &meas,
        &mut x,
        &mut ws,
        &SolverSettings::default(),
        1000,
    );
    problem.full_q(&x, &mut q);
    assert_eq!(q[model.coordinate("ankle_flex_r").unwrap()], 0.0);
    assert!(!problem
        .free
        .contains(&model.coordinate("ankle_flex_r").unwrap()));
}

#[test]
fn missing_markers_have_no_weight_and_unseen_coordinates_are_held() {
    let model = model();
    let set = markerset::from_model(&model);
    let spec = MkoConfig::default().coordinate_spec(&model);
    // Weight 0 on all arm and trunk markers: the arms and trunk are no longer
    // seen, so they are held; the legs are still recovered exactly.
    let weights: Vec<f64> = set
        .iter()
        .map(|m| {
            if [
                "pelvis", "femur_r", "tibia_r", "calcn_r", "femur_l", "tibia_l", "calcn_l",
            ]
            .contains(&m.body.as_str())
            {
                1.0
            } else {
                0.0
            }
        })
        .collect();
    let n_weighted = weights.iter().filter(|w| **w > 0.0).count();
    let problem = Problem::new(&model, set.clone(), weights, &spec).unwrap();
    for held in [
        "lumbar_ext",
        "arm_flex_r",
        "elbow_flex_l",
        "neck_ext",
        "mtp_angle_r",
    ] {
        assert!(
            matches!(
                problem.roles[model.coordinate(held).unwrap()],
                Role::Held(_)
            ),
            "{held}"
        );
    }
    let mut truth = walking_pose(&model);
    truth[model.coordinate("lumbar_ext").unwrap()] = 0.0;
    let mut meas = markers_at(&model, &truth);
    // One thigh marker missing, one arm marker far off (weight 0: ignored).
    meas[set.iter().position(|m| m.name == "R.TH2").unwrap()] = None;
    meas[set.iter().position(|m| m.name == "R.Wrist").unwrap()] =
        Some(genu_mko::Vec3::new(5.0, 5.0, 5.0));
    let mut ws = Workspace::new(&model, &problem);
    let mut x = problem.initial_x();
    let fit = problem.solve_frame(
        &model,
        &meas,
        &mut x,
        &mut ws,
        &SolverSettings::default(),
        1000,
    );
    let mut q = vec![0.0; truth.len()];
    problem.full_q(&x, &mut q);
    let worst = q
        .iter()
        .zip(&truth)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    assert!(worst < 1e-8, "{worst}");
    assert_eq!(fit.used, n_weighted - 1);
    assert!(fit.flag.is_none());
}

#[test]
fn a_coupling_table_drives_the_secondary_coordinates() {
    let model = model();
    let dir = std::env::temp_dir().join(format!("genu_mko_coupling_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("coupling.csv"), "flexion_deg,knee_add_r,knee_tx_r,pf_flex_r\n0,0.0,0.001,0.02\n60,0.03,0.004,0.6\n120,0.05,0.002,1.1\n").unwrap();
    let cfg = MkoConfig {
        coupling_table: Some("coupling.csv".into()),
        ..Default::default()
    };
    let cfg = cfg.with_coupling_table(&model, &dir).unwrap();
    assert_eq!(cfg.coupling.len(), 3);
    let spec = cfg.coordinate_spec(&model);
    let set = markerset::from_model(&model);
    let problem = Problem::new(&model, set.clone(), vec![1.0; set.len()], &spec).unwrap();
    let flex = model.coordinate("knee_flex_r").unwrap();
    for name in ["knee_add_r", "knee_tx_r", "pf_flex_r"] {
        assert!(
            matches!(problem.roles[model.coordinate(name).unwrap()], Role::Coupled { driver, .. } if driver == flex),
            "{name}"
        );
    }
    assert!(matches!(
        problem.roles[model.coordinate("knee_rot_r").unwrap()],
        Role::Held(_)
    ));
    // 30 deg of flexion: halfway along the first segment.
    let mut q = walking_pose(&model);
    q[flex] = 30f64.to_radians();
    let mut full = vec![0.0; q.len()];
    problem.full_q(&problem.x_from_q(&q), &mut full);
    assert!((full[model.coordinate("knee_add_r").unwrap()] - 0.015).abs() < 1e-12);
    assert!((full[model.coordinate("pf_flex_r").unwrap()] - 0.31).abs() < 1e-12);
    // A column that is no coordinate of the model is refused, naming it.
    std::fs::write(
        dir.join("coupling.csv"),
        "flexion_deg,knee_bogus\n0,0\n10,1\n",
    )
    .unwrap();
    let err = MkoConfig {
        coupling_table: Some("coupling.csv".into()),
        ..Default::default()
    }
    .with_coupling_table(&model, &dir)
    .unwrap_err();
    assert!(err.to_string().contains("knee_bogus"), "{err}");
    std::fs::remove_dir_all(&dir).ok();
}
