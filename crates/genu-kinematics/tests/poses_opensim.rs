//! Body poses, markers and Jacobians against OpenSim 4.6 and finite
//! differences. Fixtures: tests/fixtures/opensim/kinematics (scripts/opensim).

mod common;
use common::*;
use std::collections::HashMap;

use genu_kinematics::{
    forward_kinematics, frame_jacobian, marker_positions, point_jacobian, Poses,
};
use nalgebra::{Matrix3, Point3};

#[test]
fn body_poses_and_markers_match_opensim() {
    let m = model();
    let qs = poses_q(&m);
    assert!(qs.len() >= 100, "at least 100 poses");
    let mut poses = Poses::new(&m);
    let (_, bodies) = csv("bodies.csv");
    let (mut worst_p, mut worst_r) = (0.0f64, 0.0f64);
    let mut by_pose: HashMap<usize, Vec<&Vec<String>>> = HashMap::new();
    for r in &bodies {
        by_pose.entry(r[0].parse().unwrap()).or_default().push(r);
    }
    for (i, q) in qs.iter().enumerate() {
        forward_kinematics(&m, q, &mut poses);
        for r in &by_pose[&i] {
            let b = m.body(&r[1]).unwrap();
            let v: Vec<f64> = r[2..].iter().map(|x| x.parse().unwrap()).collect();
            let p = poses.body[b].translation.vector;
            worst_p = worst_p.max((p - nalgebra::Vector3::new(v[0], v[1], v[2])).abs().max());
            let rot = Matrix3::from_row_slice(&v[3..12]);
            // For small differences the off-identity entries of R^T R_ref are
            // the rotation angles (acos of the trace is too coarse near zero).
            let d = poses.body[b]
                .rotation
                .to_rotation_matrix()
                .matrix()
                .transpose()
                * rot;
            worst_r = worst_r.max((d - Matrix3::identity()).abs().max());
        }
    }
    println!(
        "largest body origin difference {worst_p:.3e} m, rotation {worst_r:.3e} rad over {} poses",
        qs.len()
    );
    assert!(worst_p < 1e-9, "body origins differ by {worst_p} m");
    assert!(worst_r < 1e-9, "body rotations differ by {worst_r} rad");

    let (_, markers) = csv("markers.csv");
    let mut worst_m = 0.0f64;
    let mut current = usize::MAX;
    let mut positions = Vec::new();
    for r in &markers {
        let i: usize = r[0].parse().unwrap();
        if i != current {
            forward_kinematics(&m, &qs[i], &mut poses);
            positions = marker_positions(&m, &poses);
            current = i;
        }
        let k = m.index.markers[&r[1]];
        let v: Vec<f64> = r[2..5].iter().map(|x| x.parse().unwrap()).collect();
        worst_m = worst_m.max(
            (positions[k].coords - nalgebra::Vector3::new(v[0], v[1], v[2]))
                .abs()
                .max(),
        );
    }
    println!("largest marker difference {worst_m:.3e} m");
    assert!(worst_m < 1e-9, "markers differ by {worst_m} m");
}

#[test]
fn jacobians_agree_with_central_differences() {
    let m = model();
    let qs = poses_q(&m);
    let mut poses = Poses::new(&m);
    let mut shifted = Poses::new(&m);
    let h = 1e-6;
    let mut worst = 0.0f64;
    for q in qs.iter().take(25) {
        forward_kinematics(&m, q, &mut poses);
        for (b, local) in [
            ("calcn_r", Point3::new(0.1, 0.02, 0.01)),
            ("patella_r", Point3::new(0.01, 0.02, -0.003)),
            ("tibia_r", Point3::new(0.0, -0.2, 0.03)),
        ] {
            let b = m.body(b).unwrap();
            let p = poses.point(b, &local);
            let jp = point_jacobian(&m, q, &poses, b, &p);
            let jf = frame_jacobian(&m, q, &poses, b, &p);
            for c in 0..m.coordinates.len() {
                let mut qp = q.clone();
                qp[c] += h;
                forward_kinematics(&m, &qp, &mut shifted);
                let pp = shifted.point(b, &local);
                let rp = shifted.body[b].rotation;
                qp[c] -= 2.0 * h;
                forward_kinematics(&m, &qp, &mut shifted);
                let pm = shifted.point(b, &local);
                let rm = shifted.body[b].rotation;
                let fd_v = (pp - pm) / (2.0 * h);
                let fd_w = (rp * rm.inverse()).scaled_axis() / (2.0 * h);
                let scale = 1.0 + fd_v.norm().max(fd_w.norm());
                let err = (jp.column(c) - fd_v)
                    .norm()
                    .max((jf.fixed_view::<3, 1>(3, c) - fd_v).norm())
                    .max((jf.fixed_view::<3, 1>(0, c) - fd_w).norm());
                worst = worst.max(err / scale);
            }
        }
    }
    println!("largest relative Jacobian difference from central differences: {worst:.3e}");
    assert!(
        worst < 1e-6,
        "Jacobian differs from central differences by {worst}"
    );
}
