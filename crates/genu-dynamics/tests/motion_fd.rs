//! Body accelerations from the outward pass against central differences of
//! Jacobian velocities along a quadratic coordinate path
//! q(t) = q0 + qd t + qdd t^2 / 2 (the Jacobians agree with OpenSim).

use std::path::Path;

use genu_dynamics::body_motions;
use genu_kinematics::{forward_kinematics, frame_jacobian, Poses};
use genu_model::Model;
use nalgebra::{Point3, Vector6};

fn model() -> Model {
    genu_model::format::load(
        &Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models/lenhart2015"),
    )
    .expect("model")
}

/// [angular velocity; velocity of the body's centre of mass] of every body at q, qd.
fn twists(m: &Model, q: &[f64], qd: &[f64]) -> Vec<(Vector6<f64>, Point3<f64>)> {
    let mut poses = Poses::new(m);
    forward_kinematics(m, q, &mut poses);
    let v = nalgebra::DVector::from_column_slice(qd);
    (0..m.bodies.len())
        .map(|b| {
            let com = poses.body[b] * Point3::from(m.bodies[b].mass_center);
            (frame_jacobian(m, q, &poses, b, &com) * &v, com)
        })
        .collect()
}

#[test]
fn velocities_and_accelerations_match_differences_of_jacobian_velocities() {
    let m = model();
    let n = m.coordinates.len();
    let mut q0 = m.default_coordinates();
    // A pose away from zero, with every coupled spline in its curved part.
    for (i, x) in q0.iter_mut().enumerate() {
        if m.coordinates[i].motion == genu_model::MotionType::Rotational {
            *x += 0.3 + 0.05 * (i as f64).sin();
        }
    }
    let qd: Vec<f64> = (0..n).map(|i| 1.5 * (0.7 * i as f64).cos()).collect();
    let qdd: Vec<f64> = (0..n).map(|i| 4.0 * (1.3 * i as f64).sin()).collect();
    let at = |t: f64| -> (Vec<f64>, Vec<f64>) {
        let q = (0..n)
            .map(|i| q0[i] + qd[i] * t + 0.5 * qdd[i] * t * t)
            .collect();
        let v = (0..n).map(|i| qd[i] + qdd[i] * t).collect();
        (q, v)
    };
    let mut poses = Poses::new(&m);
    forward_kinematics(&m, &q0, &mut poses);
    let mut motions = Vec::new();
    body_motions(&m, &q0, &qd, &qdd, &poses, &mut motions);
    let now = twists(&m, &q0, &qd);
    let h = 1e-5;
    let (qp, vp) = at(h);
    let (qm, vm) = at(-h);
    let plus = twists(&m, &qp, &vp);
    let minus = twists(&m, &qm, &vm);
    let (mut worst_v, mut worst_a) = (0.0f64, 0.0f64);
    for b in 1..m.bodies.len() {
        let origin = Point3::from(poses.body[b].translation.vector);
        let com = now[b].1;
        let mo = &motions[b];
        let v = mo.point_velocity(&origin, &com);
        worst_v = worst_v
            .max((mo.angular_velocity - now[b].0.fixed_rows::<3>(0)).norm())
            .max((v - now[b].0.fixed_rows::<3>(3)).norm());
        // d/dt of the velocity of the point fixed in the body (the COM moves with it).
        let fd = (plus[b].0 - minus[b].0) / (2.0 * h);
        let a = mo.point_acceleration(&origin, &com);
        let ea = (mo.angular_acceleration - fd.fixed_rows::<3>(0))
            .norm()
            .max((a - fd.fixed_rows::<3>(3)).norm());
        if ea > 1e-5 {
            println!(
                "{}: alpha {:?} vs {:?}; a {:?} vs {:?}",
                m.bodies[b].name,
                mo.angular_acceleration.as_slice(),
                fd.fixed_rows::<3>(0).as_slice(),
                a.as_slice(),
                fd.fixed_rows::<3>(3).as_slice()
            );
        }
        worst_a = worst_a.max(ea);
    }
    println!(
        "worst velocity difference {worst_v:.2e}, worst acceleration difference {worst_a:.2e}"
    );
    assert!(worst_v < 1e-12, "velocities: {worst_v:e}");
    // Central differences with h = 1e-5 s: truncation ~ h^2 x third rates.
    assert!(worst_a < 1e-6, "accelerations: {worst_a:e}");
}
