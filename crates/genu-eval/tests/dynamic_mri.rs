//! The dynamic-MRI data side: loading the shipped experiments, placing the
//! imaging frames on the kfec curve, the supine posture and tibial load, and
//! the comparison tables.

use std::path::{Path, PathBuf};

use genu_eval::dynamic_mri::*;
use genu_eval::ClinicalMeasures;
use genu_kinematics::{forward_kinematics, Poses};
use nalgebra::{Isometry3, Vector3};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn data_dir() -> PathBuf {
    root().join("trials/lenhart2015_dynamic_mri")
}

fn model() -> genu_model::Model {
    genu_model::format::load(&root().join("models/lenhart2015")).unwrap()
}

/// A fresh scratch folder per test.
fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("genu-dynamic-mri-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Writes poses of the knee's three bodies in the layout of the shipped
/// body-transformation files (row-major T11..T44 per body).
fn write_transformations(path: &Path, bodies: [&str; 3], frames: &[(usize, [Isometry3<f64>; 3])]) {
    let mut s = format!(
        "nColumns={}\nnRows={}\nDataType=double\nversion=3\nendheader\ntime",
        1 + 48,
        frames.len()
    );
    for b in bodies {
        for i in 1..=4 {
            for j in 1..=4 {
                s.push_str(&format!("\t{b}_T{i}{j}"));
            }
        }
    }
    s.push('\n');
    for (f, poses) in frames {
        s.push_str(&f.to_string());
        for p in poses {
            let m = p.to_homogeneous();
            for i in 0..4 {
                for j in 0..4 {
                    s.push_str(&format!("\t{:.17e}", m[(i, j)]));
                }
            }
        }
        s.push('\n');
    }
    std::fs::write(path, s).unwrap();
}

fn flex_deg(m: &ClinicalMeasures) -> f64 {
    m.tf.flexion.to_degrees()
}

#[test]
fn loads_the_three_conditions() {
    let m = model();
    for c in load_all(&m, &data_dir()).unwrap() {
        // The files' headers say nRows=48, but each holds 60 data rows,
        // frames 1..60, which together make one flexion cycle (see
        // MatchSettings); all 60 are used.
        assert_eq!(c.frames.len(), 60, "{}", c.name);
        assert!(
            c.frames.iter().enumerate().all(|(k, f)| f.frame == k + 1),
            "{}: frames numbered 1..60",
            c.name
        );
        let (lo, hi) = c
            .frames
            .iter()
            .map(|f| flex_deg(&f.measured))
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), v| {
                (l.min(v), h.max(v))
            });
        assert!(
            lo > 0.0 && hi < 60.0 && hi - lo > 30.0,
            "{}: measured flexion {lo:.1}-{hi:.1} deg",
            c.name
        );
        // Times inside the matching cycle, one frame interval apart (cyclic).
        let s = MatchSettings::default();
        assert!(c
            .frames
            .iter()
            .all(|f| f.time >= s.window_start && f.time < s.window_start + s.period));
        assert!((c.matching.frame_interval - s.period / 60.0).abs() < 1e-12);
        for w in c.frames.windows(2) {
            let dt = (w[1].time - w[0].time).rem_euclid(s.period);
            assert!(
                (dt - c.matching.frame_interval).abs() < 1e-9,
                "{}: frame {} to {}: {dt} s",
                c.name,
                w[0].frame,
                w[1].frame
            );
        }
    }
}

#[test]
fn frames_match_the_kfec_curve() {
    let m = model();
    for c in load_all(&m, &data_dir()).unwrap() {
        let pm = c.matching;
        println!(
            "{}: phase {:.4} s, flexion error RMS {:.2} deg, max {:.2} deg, mean (measured - kfec) {:+.2} deg, same phase {}/{}, GS - coordinate offset {:.3} deg",
            c.name,
            pm.phase,
            pm.rms_error.to_degrees(),
            pm.max_error.to_degrees(),
            pm.mean_error.to_degrees(),
            pm.same_phase,
            pm.phase_checked,
            c.flexion_offset.to_degrees()
        );
        // The residual is the subject not following the prescribed 5-45 deg
        // exactly (fitted sinusoids: 26.6 +- 17.2, 28.5 +- 22.6 and
        // 25.7 +- 24.2 deg), not a timing error: the phase agrees on
        // nearly every frame away from the turning points.
        assert!(
            pm.rms_error.to_degrees() < 4.5,
            "{}: RMS {:.2} deg",
            c.name,
            pm.rms_error.to_degrees()
        );
        assert!(
            pm.phase_checked >= 40 && pm.same_phase as f64 >= 0.9 * pm.phase_checked as f64,
            "{}: {}/{}",
            c.name,
            pm.same_phase,
            pm.phase_checked
        );
        // The peak of the measured flexion falls near the kfec peak (45 deg
        // at t = 2 s and 4 s).
        let peak = c
            .frames
            .iter()
            .max_by(|a, b| a.measured.tf.flexion.total_cmp(&b.measured.tf.flexion))
            .unwrap();
        let from_peak =
            ((peak.time - 2.0).rem_euclid(2.0)).min((2.0 - (peak.time - 2.0)).rem_euclid(2.0));
        assert!(
            from_peak < 0.25,
            "{}: measured peak at frame {} -> {:.3} s",
            c.name,
            peak.frame,
            peak.time
        );
    }
}

/// Frames made from the model at the kfec flexion of known times: the
/// phase is recovered and the flexion error vanishes.
#[test]
fn known_phase_is_recovered() {
    let m = model();
    let knee = m.knee.as_ref().unwrap();
    let dir = scratch("phase");
    std::fs::copy(
        data_dir().join("kfec_elastic.mot"),
        dir.join("kfec_elastic.mot"),
    )
    .unwrap();
    let (phase, n) = (2.37, 50);
    let kflex = m.coordinate("knee_flex_r").unwrap();
    let mut frames = Vec::new();
    for k in 0..n {
        let t = 2.0 + (phase - 2.0 + k as f64 * 2.0 / n as f64).rem_euclid(2.0);
        // The kfec curve of the shipped files, 25 - 20 cos(pi (t - 1)) deg.
        let mut q = m.default_coordinates();
        q[kflex] = (25.0 - 20.0 * (std::f64::consts::PI * (t - 1.0)).cos()).to_radians();
        let mut poses = Poses::new(&m);
        forward_kinematics(&m, &q, &mut poses);
        frames.push((
            k + 1,
            [
                poses.body[knee.femur.body_id],
                poses.body[knee.tibia.body_id],
                poses.body[knee.patella.body_id],
            ],
        ));
    }
    write_transformations(
        &dir.join(poses_file("elastic")),
        [&knee.femur.body, &knee.tibia.body, &knee.patella.body],
        &frames,
    );
    let c = load_condition(&m, &dir, "elastic").unwrap();
    assert!(
        (c.matching.phase - phase).abs() < 1e-4,
        "phase {} vs {phase}",
        c.matching.phase
    );
    assert!(
        c.matching.rms_error.to_degrees() < 0.01,
        "{}",
        c.matching.rms_error.to_degrees()
    );
    assert_eq!(c.matching.same_phase, c.matching.phase_checked);
    for f in &c.frames {
        // The coordinate that reproduces the measured flexion is the one the
        // frame was made with.
        assert!(
            (f.knee_flexion_coordinate - f.kfec_knee_flexion).abs() < 1e-4,
            "frame {}: {} vs {}",
            f.frame,
            f.knee_flexion_coordinate,
            f.kfec_knee_flexion
        );
    }
    std::fs::remove_dir_all(&dir).ok();
}

/// Speed and acceleration of the kfec curve against its closed form; the
/// elastic force follows the flexion linearly, as in the file.
#[test]
fn kfec_inputs_at_the_matched_times() {
    let m = model();
    let c = load_condition(&m, &data_dir(), "elastic").unwrap();
    let pi = std::f64::consts::PI;
    let (amp, w) = (20f64.to_radians(), pi);
    for f in &c.frames {
        let u = w * (f.time - 1.0);
        let (q, qd, qdd) = (
            25f64.to_radians() - amp * u.cos(),
            amp * w * u.sin(),
            amp * w * w * u.cos(),
        );
        assert!((f.kfec_knee_flexion - q).abs() < 1e-4, "frame {}", f.frame);
        assert!(
            (f.knee_flexion_speed - qd).abs() < 5e-3 * amp * w,
            "frame {}: speed {} vs {qd}",
            f.frame,
            f.knee_flexion_speed
        );
        assert!(
            (f.knee_flexion_acceleration - qdd).abs() < 1e-2 * amp * w * w,
            "frame {}: acceleration {} vs {qdd}",
            f.frame,
            f.knee_flexion_acceleration
        );
        assert!((f.ankle_flexion - (-20f64).to_radians()).abs() < 1e-12);
        assert!((f.tibia_point - nalgebra::Point3::new(0.0, -0.35, 0.0)).norm() < 1e-12);
        // kfec_elastic.mot: -57.142857 N at 5 deg, +40 N at 45 deg, linear.
        let expected =
            -57.142857 + (40.0 + 57.142857) * (f.kfec_knee_flexion.to_degrees() - 5.0) / 40.0;
        assert!(
            (f.tibia_force.x - expected).abs() < 0.05,
            "frame {}: {} vs {expected}",
            f.frame,
            f.tibia_force.x
        );
        assert_eq!((f.tibia_force.y, f.tibia_force.z), (0.0, 0.0));
    }
}

/// Poses written from a known model pose read back to its measures; the
/// row-major layout is checked with rotations that are far from symmetric.
#[test]
fn poses_from_known_transforms_give_their_measures() {
    let m = model();
    let knee = m.knee.as_ref().unwrap();
    let mut q = m.default_coordinates();
    let set = |q: &mut Vec<f64>, n: &str, v: f64| q[m.coordinate(n).unwrap()] = v;
    set(&mut q, "pelvis_tilt", 0.7);
    set(&mut q, "pelvis_list", -0.2);
    set(&mut q, "hip_flex_r", 0.4);
    set(&mut q, "knee_flex_r", 35f64.to_radians());
    set(&mut q, "knee_add_r", 0.03);
    set(&mut q, "knee_rot_r", -0.08);
    set(&mut q, "knee_tx_r", 0.002);
    set(&mut q, "knee_ty_r", -0.001);
    set(&mut q, "pf_flex_r", -0.3);
    let mut poses = Poses::new(&m);
    forward_kinematics(&m, &q, &mut poses);
    let truth = genu_eval::clinical_measures(knee, &poses);
    let dir = scratch("known");
    let path = dir.join("x.sto");
    let b = |p: &genu_model::BodyFrame| poses.body[p.body_id];
    write_transformations(
        &path,
        [&knee.femur.body, &knee.tibia.body, &knee.patella.body],
        &[(7, [b(&knee.femur), b(&knee.tibia), b(&knee.patella)])],
    );
    let read = read_measured_poses(&path, knee).unwrap();
    assert_eq!(read[0].0, 7);
    let got = measured_measures(&m, knee, &read)[0];
    let v = |c: &ClinicalMeasures| {
        [
            c.tf.flexion,
            c.tf.ml,
            c.tf.ap,
            c.tf.si,
            c.tf.aa,
            c.tf.ie,
            c.pf.ml,
            c.pf.ap,
            c.pf.si,
            c.pf.fe,
            c.pf.aa,
            c.pf.ie,
        ]
    };
    for (a, e) in v(&got).iter().zip(v(&truth)) {
        assert!((a - e).abs() < 1e-9, "{:?} vs {:?}", v(&got), v(&truth));
    }
    // knee_flex_r 35 deg with small adduction and rotation: Grood-Suntay
    // flexion within the anatomical-frame offset (about a degree) of 35.
    assert!((flex_deg(&got) - 35.0).abs() < 1.5, "{}", flex_deg(&got));
    // A transposed matrix is no longer the pose: the measures change.
    let t = read[0].1.tibia;
    let mut bad = read.clone();
    bad[0].1.tibia = Isometry3::from_parts(t.translation, t.rotation.inverse());
    assert!((measured_measures(&m, knee, &bad)[0].tf.flexion - got.tf.flexion).abs() > 0.1);
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn damaged_file_names_the_file_and_line() {
    let m = model();
    let dir = scratch("damaged");
    for f in ["passive_body_transformations.sto", "kfec_halfhz.mot"] {
        std::fs::copy(data_dir().join(f), dir.join(f)).unwrap();
    }
    let path = dir.join("passive_body_transformations.sto");
    let text = std::fs::read_to_string(&path).unwrap();
    let mut lines: Vec<String> = text.lines().map(String::from).collect();
    // Line 20 is frame 13; cut it after 30 of its 49 fields.
    let cut: Vec<&str> = lines[19].split('\t').take(30).collect();
    lines[19] = cut.join("\t");
    std::fs::write(&path, lines.join("\n") + "\n").unwrap();
    let err = load_condition(&m, &dir, "passive").unwrap_err().to_string();
    assert!(
        err.contains("passive_body_transformations.sto") && err.contains("line 20"),
        "{err}"
    );

    // A damaged kfec file too, and a row that is not a rotation.
    std::fs::copy(data_dir().join("passive_body_transformations.sto"), &path).unwrap();
    let kpath = dir.join("kfec_halfhz.mot");
    let ktext = std::fs::read_to_string(&kpath).unwrap();
    let mut kl: Vec<String> = ktext.lines().map(String::from).collect();
    kl[100] = kl[100].replacen("0.", "x.", 1);
    std::fs::write(&kpath, kl.join("\n") + "\n").unwrap();
    let err = load_condition(&m, &dir, "passive").unwrap_err().to_string();
    assert!(
        err.contains("kfec_halfhz.mot") && err.contains("line 101"),
        "{err}"
    );

    std::fs::copy(data_dir().join("kfec_halfhz.mot"), &kpath).unwrap();
    let mut lines: Vec<String> = text.lines().map(String::from).collect();
    let mut f: Vec<String> = lines[9].split('\t').map(String::from).collect();
    f[1] = "0.5".into(); // femur T11
    lines[9] = f.join("\t");
    std::fs::write(&path, lines.join("\n") + "\n").unwrap();
    let err = load_condition(&m, &dir, "passive").unwrap_err().to_string();
    assert!(
        err.contains("passive_body_transformations.sto")
            && err.contains("frame 3")
            && err.contains("femur_distal_r")
            && err.contains("not a rotation"),
        "{err}"
    );

    assert!(matches!(
        load_condition(&m, &dir, "walking"),
        Err(MriError::UnknownCondition(_))
    ));
    std::fs::remove_dir_all(&dir).ok();
}

/// The supine posture and the load in ground.
#[test]
fn supine_posture_and_tibial_load() {
    let m = model();
    let c = load_condition(&m, &data_dir(), "inertia").unwrap();
    let f = c
        .frames
        .iter()
        .max_by(|a, b| a.tibia_force.norm().total_cmp(&b.tibia_force.norm()))
        .unwrap();
    let q = driven_coordinates(&m, f).unwrap();
    let id = |n: &str| m.coordinate(n).unwrap();
    assert!((q[id("pelvis_tilt")] - 90f64.to_radians()).abs() < 1e-12);
    assert!((q[id("hip_flex_r")] - 20f64.to_radians()).abs() < 1e-12);
    assert_eq!(q[id("ankle_flex_r")], f.ankle_flexion);
    assert_eq!(q[id("knee_flex_r")], f.knee_flexion_coordinate);
    let defaults = m.default_coordinates();
    let changed: Vec<&str> = (0..q.len())
        .filter(|&i| q[i] != defaults[i])
        .map(|i| m.coordinates[i].name.as_str())
        .collect();
    assert_eq!(
        changed,
        ["pelvis_tilt", "hip_flex_r", "knee_flex_r", "ankle_flex_r"]
    );

    let mut poses = Poses::new(&m);
    forward_kinematics(&m, &q, &mut poses);
    // Supine: the pelvis's anterior axis points up (ground +y).
    let pelvis = poses.body[m.body("pelvis").unwrap()];
    assert!((pelvis.rotation * Vector3::x() - Vector3::y()).norm() < 1e-9);
    // The model reproduces the measured flexion in this posture.
    let knee = m.knee.as_ref().unwrap();
    let cm = genu_eval::clinical_measures(knee, &poses);
    assert!((cm.tf.flexion - f.measured.tf.flexion).abs() < 1e-9);

    let load = external_load(&m, &poses, f).unwrap();
    let tibia = poses.body[m.body("tibia_r").unwrap()];
    assert_eq!(load.body, m.body("tibia_r").unwrap());
    assert!((load.force - tibia.rotation * Vector3::x() * f.tibia_force.x).norm() < 1e-9);
    assert!(((load.point - tibia.translation.vector).coords.norm() - 0.35).abs() < 1e-9);
    assert!((tibia.inverse() * load.point - f.tibia_point).norm() < 1e-12);
    assert!(
        load.force.norm() > 30.0,
        "the largest inertia load, {} N",
        load.force.norm()
    );

    // Registered on the measured femur, the supine model's ground axes fall
    // within a few degrees of the imaging axes (model up = imaging -x): the
    // posture matches the scanner's (worst frame 9.4 deg; with the hip at
    // 0 or 30 deg instead of 20 the worst frame is 15 or 18 deg off, and the
    // best fit is near 10 deg: the subject's femur was a little flatter).
    for c in load_all(&m, &data_dir()).unwrap() {
        let mut worst = 0.0f64;
        for f in &c.frames {
            let q = driven_coordinates(&m, f).unwrap();
            forward_kinematics(&m, &q, &mut poses);
            let r = femur_registration(&m, &poses, f)
                .unwrap()
                .rotation
                .to_rotation_matrix();
            let perm = r.matrix().map(|v| v.round());
            let off =
                nalgebra::Rotation3::from_matrix_unchecked(r.matrix() * perm.transpose()).angle();
            worst = worst.max(off);
            assert!(
                (r * Vector3::y() + Vector3::x()).norm() < 0.2,
                "{} frame {}",
                c.name,
                f.frame
            );
        }
        println!(
            "{}: supine model femur within {:.1} deg of a scanner-aligned pose",
            c.name,
            worst.to_degrees()
        );
        assert!(
            worst < 10f64.to_radians(),
            "{}: {:.1} deg",
            c.name,
            worst.to_degrees()
        );
    }
}

#[test]
fn rms_table_and_csv() {
    let meas: Vec<ClinicalMeasures> = (0..4)
        .map(|k| {
            let mut c = ClinicalMeasures::default();
            c.tf.flexion = (10.0 * k as f64).to_radians();
            c.tf.ap = 0.001 * k as f64;
            c.pf.fe = -0.1 * k as f64;
            c
        })
        .collect();
    let mut pred = meas.clone();
    // AP off by +1, -1, +1, -1 mm: RMS 1 mm, mean 0; PF FE off by 2 deg on
    // every frame; one frame of TF IE not solved (NaN).
    for (k, p) in pred.iter_mut().enumerate() {
        p.tf.ap += if k % 2 == 0 { 0.001 } else { -0.001 };
        p.pf.fe += 2f64.to_radians();
    }
    pred[2].tf.ie = f64::NAN;
    let rows = rms_table(&[("passive".into(), pred.clone(), meas.clone())]);
    assert_eq!(rows.len(), 11);
    let row = |j: &str, n: &str| {
        rows.iter()
            .find(|r| r.joint == j && r.measure == n)
            .unwrap()
    };
    assert!(
        (row("TF", "AP").rms - 1.0).abs() < 1e-9 && row("TF", "AP").mean_difference.abs() < 1e-9
    );
    assert!(
        (row("PF", "FE").rms - 2.0).abs() < 1e-9
            && (row("PF", "FE").mean_difference - 2.0).abs() < 1e-9
    );
    assert_eq!(row("PF", "FE").unit, "deg");
    assert_eq!((row("TF", "IE").frames, row("TF", "ML").frames), (3, 4));
    assert_eq!(row("TF", "ML").rms, 0.0);

    let csv = rms_csv(&rows);
    let mut l = csv.lines();
    assert_eq!(
        l.next(),
        Some("condition,joint,measure,unit,rms,mean_difference,frames")
    );
    assert_eq!(l.next(), Some("passive,TF,ML,mm,0.0000,0.0000,4"));
    assert_eq!(csv.lines().count(), 12);

    let mc = measures_csv(&[1, 2, 3, 4], &pred, &meas);
    let header = mc.lines().next().unwrap();
    let mut expected = String::from("frame,TF_flexion_deg");
    for m in [
        "TF_ML_mm",
        "TF_AP_mm",
        "TF_SI_mm",
        "TF_AA_deg",
        "TF_IE_deg",
        "PF_ML_mm",
        "PF_AP_mm",
        "PF_SI_mm",
        "PF_FE_deg",
        "PF_AA_deg",
        "PF_IE_deg",
    ] {
        expected.push_str(&format!(",{m}_predicted,{m}_measured"));
    }
    assert_eq!(header, expected);
    let row3: Vec<&str> = mc.lines().nth(3).unwrap().split(',').collect();
    assert_eq!(row3.len(), 24);
    assert_eq!(&row3[..2], ["3", "20.0000"]);
    assert_eq!(
        &row3[4..6],
        ["3.0000", "2.0000"],
        "TF_AP_mm predicted, measured"
    );
    assert_eq!(&row3[10..12], ["NaN", "0.0000"], "TF_IE_deg");
}

/// The figures for the report: measured ranges per condition, and the
/// model's default pose at the measured flexion (secondary coordinates at
/// their defaults) against the measured measures, the "no FDK" baseline.
/// Run with --nocapture to see them.
#[test]
fn measured_ranges_and_default_pose_baseline() {
    let m = model();
    let dir = scratch("baseline");
    let mut conditions = load_all(&m, &data_dir()).unwrap();
    for c in conditions.iter_mut() {
        check_patella(&m, &root().join("models/lenhart2015"), c).unwrap();
    }
    let mut results = Vec::new();
    for c in &conditions {
        let range = |f: &dyn Fn(&ClinicalMeasures) -> f64| {
            c.frames
                .iter()
                .map(|x| f(&x.measured))
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), v| {
                    (l.min(v), h.max(v))
                })
        };
        let r = [
            ("TF flexion deg", range(&|x| x.tf.flexion.to_degrees())),
            ("TF AP mm", range(&|x| x.tf.ap * 1e3)),
            ("TF SI mm", range(&|x| x.tf.si * 1e3)),
            ("TF IE deg", range(&|x| x.tf.ie.to_degrees())),
            ("TF AA deg", range(&|x| x.tf.aa.to_degrees())),
            ("PF FE deg", range(&|x| x.pf.fe.to_degrees())),
        ];
        println!(
            "{} measured: {}",
            c.name,
            r.iter()
                .map(|(n, (l, h))| format!("{n} {l:.1}..{h:.1}"))
                .collect::<Vec<_>>()
                .join(", ")
        );
        let predicted: Vec<ClinicalMeasures> = c
            .frames
            .iter()
            .map(|f| {
                let q = driven_coordinates(&m, f).unwrap();
                let mut poses = Poses::new(&m);
                forward_kinematics(&m, &q, &mut poses);
                genu_eval::clinical_measures(m.knee.as_ref().unwrap(), &poses)
            })
            .collect();
        for (p, f) in predicted.iter().zip(&c.frames) {
            assert!(
                (p.tf.flexion - f.measured.tf.flexion).abs() < 1e-9,
                "frame {}: the default pose is at the measured flexion",
                f.frame
            );
        }
        results.push((c, predicted));
    }
    let rows = write_tables(&dir, &results).unwrap();
    println!("default pose (no FDK) vs measured, RMS (mean difference):");
    for c in CONDITIONS {
        let line: Vec<String> = rows
            .iter()
            .filter(|r| r.condition == c)
            .map(|r| {
                format!(
                    "{} {} {:.2} ({:+.2}) {}",
                    r.joint, r.measure, r.rms, r.mean_difference, r.unit
                )
            })
            .collect();
        println!("  {c}: {}", line.join(", "));
    }
    assert_eq!(rows.len(), 33);
    // Elastic PF: the 5 frames whose patella is on the femur.
    assert!(rows.iter().all(|r| r.frames
        == if r.condition == "elastic" && r.joint == "PF" {
            5
        } else {
            60
        }
        && r.rms.is_finite()));
    for c in CONDITIONS {
        let text = std::fs::read_to_string(dir.join(format!("{c}_measures.csv"))).unwrap();
        assert_eq!(text.lines().count(), 61);
    }
    assert_eq!(
        std::fs::read_to_string(dir.join("rms.csv")).unwrap(),
        rms_csv(&rows)
    );
    std::fs::remove_dir_all(&dir).ok();
}

/// The measured patella sits on the femoral cartilage in every passive and
/// inertia frame; in the elastic condition it leaves the femur after the
/// first frames, and those frames drop out of the PF comparison.
#[test]
fn measured_patella_is_checked_against_the_cartilage() {
    let m = model();
    let model_dir = root().join("models/lenhart2015");
    for c in load_all(&m, &data_dir()).unwrap() {
        let checks = patella_tracking(&m, &model_dir, &c).unwrap();
        let tracked: Vec<usize> = c
            .frames
            .iter()
            .zip(&checks)
            .filter(|(_, k)| k.tracked)
            .map(|(f, _)| f.frame)
            .collect();
        let max_gap = checks.iter().map(|k| k.gap).fold(0.0, f64::max);
        let (lo, hi) = c
            .frames
            .iter()
            .map(|f| f.patellar_tendon_length)
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), v| {
                (l.min(v), h.max(v))
            });
        println!("{}: patella tracked in {} of {} frames, largest gap {:.1} mm; measured tendon length {:.1}-{:.1} mm (model rigid tendon {:.1} mm)", c.name, tracked.len(), c.frames.len(), max_gap * 1e3, lo * 1e3, hi * 1e3, m.knee.as_ref().unwrap().patellar_tendon.length * 1e3);
        match c.name.as_str() {
            "elastic" => {
                assert_eq!(tracked, [1, 2, 3, 4, 5], "elastic");
                assert!(
                    checks[20].gap > 0.015,
                    "frame 21 is {} m off the femur",
                    checks[20].gap
                );
            }
            _ => {
                assert_eq!(tracked.len(), 60, "{}", c.name);
                assert!(max_gap < PATELLA_GAP_LIMIT && hi - lo < 0.005);
            }
        }
        let masked = without_untracked_patella(
            &c.frames.iter().map(|f| f.measured).collect::<Vec<_>>(),
            &checks,
        );
        let rows = rms_table(&[(c.name.clone(), masked.clone(), masked)]);
        for r in &rows {
            let expected = if r.joint == "PF" { tracked.len() } else { 60 };
            assert_eq!(r.frames, expected, "{} {} {}", c.name, r.joint, r.measure);
        }
    }
}
