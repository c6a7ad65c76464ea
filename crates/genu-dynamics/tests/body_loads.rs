//! Loads expressed in the body they act on (OpenSim's ExternalForce with
//! force and point expressed in the applied body): the same generalised
//! forces as the equivalent load in ground at the pose, and the load turns
//! and moves with the body when the pose changes.

use std::path::Path;

use genu_dynamics::{bind_loads, loads_at, ExternalLoad, InverseDynamics, LoadFrame};
use genu_kinematics::{forward_kinematics, Poses};
use genu_model::Model;
use nalgebra::{Point3, Vector3};

fn project(rel: &str) -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../..")
        .join(rel)
}

fn model() -> Model {
    genu_model::format::load(&project("models/lenhart2015")).expect("model")
}

fn tau(m: &Model, q: &[f64], loads: &[ExternalLoad]) -> Vec<f64> {
    let z = vec![0.0; q.len()];
    let mut id = InverseDynamics::new(m);
    id.solve(m, q, &z, &z, loads)
        .expect("inverse dynamics")
        .to_vec()
}

fn max_difference(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

#[test]
fn a_load_in_its_body_is_its_ground_equivalent_at_the_pose_and_moves_with_the_body() {
    let m = model();
    let tibia = m.body("tibia_proximal_r").expect("tibia_proximal_r");
    let mut q = m.default_coordinates();
    for (name, deg) in [
        ("knee_flex_r", 40.0),
        ("hip_flex_r", 25.0),
        ("pelvis_tilt", 90.0),
    ] {
        q[m.coordinate(name).expect(name)] = deg * std::f64::consts::PI / 180.0;
    }
    let in_body = ExternalLoad {
        body: tibia,
        force: Vector3::new(100.0, 5.0, -3.0),
        point: Point3::new(0.0, -0.1, 0.01),
        torque: Vector3::new(0.5, -1.0, 0.2),
        frame: LoadFrame::Body,
    };
    let mut poses = Poses::new(&m);
    forward_kinematics(&m, &q, &mut poses);
    let in_ground = in_body.in_ground(&poses);
    assert_eq!(in_ground.frame, LoadFrame::Ground);
    // The knee flexed 40 deg: the body's anterior force is no longer along ground x.
    assert!((in_ground.force - in_body.force).norm() > 10.0);
    let (a, b) = (tau(&m, &q, &[in_body]), tau(&m, &q, &[in_ground]));
    assert!(max_difference(&a, &b) < 1e-9, "{}", max_difference(&a, &b));
    // Another knee flexion: the body load follows the tibia, the ground one stays.
    q[m.coordinate("knee_flex_r").unwrap()] = 0.0;
    forward_kinematics(&m, &q, &mut poses);
    let moved = in_body.in_ground(&poses);
    let (c, d) = (tau(&m, &q, &[in_body]), tau(&m, &q, &[moved]));
    assert!(max_difference(&c, &d) < 1e-9);
    assert!(max_difference(&c, &tau(&m, &q, &[in_ground])) > 1.0);
}

#[test]
fn the_anterior_laxity_force_binds_to_the_tibia_in_its_own_frame() {
    let m = model();
    let xml = project("tests/fixtures/opensim-jam/anterior_laxity/inputs/external_loads.xml");
    // As ground reactions, the file is refused by name.
    let err = genu_io::opensim::read_external_loads_with_data(&xml).unwrap_err();
    let msg = err.to_string();
    assert!(
        msg.contains("AnteriorForce") && msg.contains("tibia_proximal_r"),
        "{msg}"
    );
    let (ext, plates) = genu_io::opensim::read_applied_loads_with_data(&xml).expect("loads");
    let bound = bind_loads(&m, &ext, plates, &xml).expect("bind");
    assert_eq!(bound.len(), 1);
    assert_eq!(bound[0].frame, LoadFrame::Body);
    assert_eq!(bound[0].body, m.body("tibia_proximal_r").unwrap());
    let loads = loads_at(&bound, &[1.0, 3.0]);
    // No force before the ramp; 100 N along the tibia's x at its end, 0.1 m below its origin.
    assert_eq!(loads[0][0].force, Vector3::zeros());
    let end = loads[1][0];
    assert!((end.force - Vector3::new(100.0, 0.0, 0.0)).norm() < 1e-9);
    assert!((end.point - Point3::new(0.0, -0.1, 0.0)).norm() < 1e-12);
    assert_eq!(end.frame, LoadFrame::Body);
    // A force expressed in another body than the one it acts on is refused.
    let mut other = ext.clone();
    other.forces[0].force_expressed_in_body = "femur_r".into();
    let (_, plates) = genu_io::opensim::read_applied_loads_with_data(&xml).unwrap();
    let err = bind_loads(&m, &other, plates, &xml)
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("femur_r") && err.contains("AnteriorForce"),
        "{err}"
    );
}
