//! The knee definition of the shipped model and the 11-DOF patellar
//! parameterisation.

use std::path::{Path, PathBuf};

use genu_kinematics::knee::{pose_with_patella, PatellarParameterisation};
use genu_kinematics::{forward_kinematics, Poses};
use genu_model::Model;
use nalgebra::{Point3, Vector3};

fn project(rel: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../..")
        .join(rel)
}

fn model() -> Model {
    genu_model::format::load(&project("models/lenhart2015")).unwrap()
}

#[test]
fn stored_knee_matches_a_fresh_derivation() {
    let m = model();
    let spec = genu_kinematics::anatomy::KneeSpec::right(&m);
    let fresh =
        genu_kinematics::anatomy::derive_knee(&m, &project("models/lenhart2015"), &spec).unwrap();
    assert_eq!(
        Some(&fresh),
        m.knee.as_ref(),
        "model.toml's knee is out of date: re-run genu import-osim"
    );
}

#[test]
fn anatomical_frames_follow_their_rules() {
    let m = model();
    let k = m.knee.as_ref().unwrap();
    let mut poses = Poses::new(&m);
    forward_kinematics(&m, &m.default_coordinates(), &mut poses);
    let lm = |n: &str| {
        let l = k.landmarks.iter().find(|l| l.name == n).unwrap();
        poses.point(m.body(&l.body).unwrap(), &Point3::from(l.location))
    };
    let frame = |f: &genu_model::BodyFrame| poses.body[f.body_id] * f.offset.isometry();
    // Femur: origin midway between the condyle centres, y towards the hip, z lateral.
    let fe = frame(&k.femur);
    let mid = nalgebra::center(&lm("medial_condyle_centre"), &lm("lateral_condyle_centre"));
    assert!((fe.translation.vector - mid.coords).norm() < 1e-12);
    let y = fe.rotation * Vector3::y();
    assert!((y - (lm("hip_centre") - mid).normalize()).norm() < 1e-12);
    assert!(
        (fe.rotation * Vector3::z())
            .dot(&(lm("lateral_condyle_centre") - lm("medial_condyle_centre")))
            > 0.0
    );
    // The condyle centres lie inside the condyles, between the widest points.
    for c in ["medial_condyle_centre", "lateral_condyle_centre"] {
        let p = lm(c) - lm("medial_epicondyle");
        let w = lm("lateral_epicondyle") - lm("medial_epicondyle");
        let t = p.dot(&w) / w.norm_squared();
        assert!((0.0..1.0).contains(&t), "{c} at {t} of the condylar width");
    }
    // Tibia: y from the ankle centre to the origin.
    let ti = frame(&k.tibia);
    let o = nalgebra::center(&lm("medial_plateau_edge"), &lm("lateral_plateau_edge"));
    assert!(((ti.rotation * Vector3::y()) - (o - lm("ankle_centre")).normalize()).norm() < 1e-12);
    // Patella: z exactly from the medial to the lateral point.
    let pa = frame(&k.patella);
    assert!(
        ((pa.rotation * Vector3::z()) - (lm("patella_lateral") - lm("patella_medial")).normalize())
            .norm()
            < 1e-12
    );
    // Plausible sizes for an adult knee (mm): condylar width, plateau width, patellar width, tendon.
    let w = |a: &str, b: &str| (lm(a) - lm(b)).norm() * 1e3;
    assert!((60.0..100.0).contains(&w("medial_epicondyle", "lateral_epicondyle")));
    assert!((55.0..90.0).contains(&w("medial_plateau_edge", "lateral_plateau_edge")));
    assert!((35.0..55.0).contains(&w("patella_medial", "patella_lateral")));
    assert!((35.0..65.0).contains(&(k.patellar_tendon.length * 1e3)));
}

#[test]
fn patellar_parameters_keep_the_tendon_length_and_round_trip() {
    let m = model();
    let k = m.knee.as_ref().unwrap();
    let param = PatellarParameterisation::new(&m, k).unwrap();
    let mut poses = Poses::new(&m);
    let mut q = m.default_coordinates();
    // The default pose satisfies the tendon (its length was taken there).
    forward_kinematics(&m, &q, &mut poses);
    let (s0, stretch) = param.parameters_of(&poses, &q);
    assert!(stretch.abs() < 1e-12, "default stretch {stretch}");
    let flex = m.coordinate("knee_flex_r").unwrap();
    for (i, f) in [0.0f64, 0.4, 0.9, 1.5].iter().enumerate() {
        q[flex] = *f;
        q[m.coordinate("knee_rot_r").unwrap()] = 0.05 * i as f64;
        let s = [
            s0[0] - 0.5 * f,
            s0[1] + 0.02,
            s0[2] - 0.03,
            s0[3] + 0.1 * f,
            s0[4] - 0.05,
        ];
        pose_with_patella(&m, &param, &mut q, &s, &mut poses);
        let pt = &k.patellar_tendon;
        let tib = poses.point(
            m.body(&k.tibia.body).unwrap(),
            &Point3::from(pt.tibia_point),
        );
        let pat = poses.point(
            m.body(&k.patella.body).unwrap(),
            &Point3::from(pt.patella_point),
        );
        assert!(
            ((tib - pat).norm() - pt.length).abs() < 1e-12,
            "tendon length off at flexion {f}"
        );
        let (back, stretch) = param.parameters_of(&poses, &q);
        assert!(stretch.abs() < 1e-12);
        for j in 0..5 {
            assert!(
                (back[j] - s[j]).abs() < 1e-12,
                "parameter {j}: {} vs {}",
                back[j],
                s[j]
            );
        }
    }
}

#[test]
fn patellar_jacobians_agree_with_central_differences() {
    let m = model();
    let k = m.knee.as_ref().unwrap();
    let param = PatellarParameterisation::new(&m, k).unwrap();
    let tf: Vec<usize> = [
        "knee_flex_r",
        "knee_add_r",
        "knee_rot_r",
        "knee_tx_r",
        "knee_ty_r",
        "knee_tz_r",
    ]
    .iter()
    .map(|n| m.coordinate(n).unwrap())
    .collect();
    let mut poses = Poses::new(&m);
    let mut q = m.default_coordinates();
    q[tf[0]] = 0.8;
    q[tf[2]] = 0.1;
    q[tf[4]] = -0.003;
    let s = [-0.6, 0.03, -0.02, 0.2, -0.04];
    pose_with_patella(&m, &param, &mut q, &s, &mut poses);
    let (ds, dq) = param.jacobians(&m, &q, &poses, &s, &tf);
    let h = 1e-6;
    let trans = |q: &Vec<f64>| {
        Vector3::new(
            q[param.translations[0]],
            q[param.translations[1]],
            q[param.translations[2]],
        )
    };
    let mut worst = 0.0f64;
    for j in 0..5 {
        let (mut sp, mut sm) = (s, s);
        sp[j] += h;
        sm[j] -= h;
        let (mut qp, mut qm) = (q.clone(), q.clone());
        pose_with_patella(&m, &param, &mut qp, &sp, &mut poses);
        pose_with_patella(&m, &param, &mut qm, &sm, &mut poses);
        let fd = (trans(&qp) - trans(&qm)) / (2.0 * h);
        worst = worst.max((ds.column(j) - fd).norm() / (1.0 + fd.norm()));
    }
    for (i, &c) in tf.iter().enumerate() {
        let (mut qp, mut qm) = (q.clone(), q.clone());
        qp[c] += h;
        qm[c] -= h;
        pose_with_patella(&m, &param, &mut qp, &s, &mut poses);
        pose_with_patella(&m, &param, &mut qm, &s, &mut poses);
        let fd = (trans(&qp) - trans(&qm)) / (2.0 * h);
        worst = worst.max((dq.column(i) - fd).norm() / (1.0 + fd.norm()));
    }
    println!("largest relative difference of the patellar Jacobians from central differences: {worst:.2e}");
    assert!(worst < 1e-6, "{worst}");
}

/// The shipped models' tibiofemoral compartments are the split derived from
/// their knee (as `genu import-osim` writes it).
#[test]
fn stored_compartments_match_their_derivation() {
    for dir in ["models/lenhart2015", "models/grand_challenge_dm"] {
        let stored = genu_model::format::load(&project(dir)).unwrap();
        let mut m = stored.clone();
        for p in &mut m.contact_pairs {
            p.split = None;
        }
        let knee = m.knee.clone().expect("a knee");
        let pair = genu_kinematics::anatomy::split_tibiofemoral_compartments(&mut m, &knee)
            .unwrap_or_else(|| panic!("{dir}: no tibiofemoral pair"));
        assert_eq!(m.contact_pairs, stored.contact_pairs, "{dir}: pair {pair}");
    }
}
