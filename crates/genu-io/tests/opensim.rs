//! OpenSim files: the shipped real trials, format variants, writers, bad input.

use std::path::{Path, PathBuf};

use genu_io::opensim::{
    read_external_loads, read_external_loads_with_data, read_sto, read_trc, write_sto, write_trc,
    Table,
};
use genu_io::{MarkerData, Vec3};

fn trial(p: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../trials")
        .join(p)
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("genu-io-os-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d.join(name)
}

fn close(a: Vec3, b: Vec3) -> bool {
    (a - b).norm() < 1e-9
}

#[test]
fn lenhart_static_and_walk_trc() {
    let s = read_trc(trial("lenhart2015_walk/static1.trc")).unwrap();
    assert_eq!((s.n_frames(), s.n_markers(), s.rate), (1204, 50, 200.0));
    assert_eq!(s.names[0], "R.Shoulder");
    assert_eq!(s.names[49], "L.MT0");
    // Frame 2 of the file: R.Shoulder 533.308 1606.199 -1935.260 mm.
    assert!(close(
        s.frames[1][0].unwrap(),
        Vec3::new(0.533308, 1.606199, -1.935260)
    ));
    assert!((s.times[1] - 0.005).abs() < 1e-12);
    let w = read_trc(trial("lenhart2015_walk/overground_17.trc")).unwrap();
    assert_eq!((w.n_frames(), w.n_markers()), (515, 40));
    assert!(close(
        w.frames[0][0].unwrap(),
        Vec3::new(-1.6978, 1.355952, -0.080047)
    ));
}

#[test]
fn lenhart_walk_grf_with_external_loads() {
    let (loads, plates) =
        read_external_loads_with_data(trial("lenhart2015_walk/overground_17_ext_loads.xml"))
            .unwrap();
    assert_eq!(loads.forces.len(), 3);
    assert_eq!(loads.forces[1].name, "FP2");
    assert_eq!(loads.forces[1].applied_to_body, "calcn_r");
    assert_eq!(loads.forces[0].applied_to_body, "calcn_l");
    assert_eq!(loads.forces[1].torque_identifier, "ground_torque_2_");
    assert_eq!(loads.datafile.as_deref(), Some("overground_17_grf.mot"));
    assert_eq!(
        loads.lowpass_cutoff_frequency_for_load_kinematics,
        Some(-1.0)
    );
    assert_eq!(plates.len(), 3);
    let p = &plates[0];
    assert_eq!(p.n_samples(), 5150);
    assert!((p.rate - 2000.0).abs() < 1e-6);
    // File line 1620, t = 0.806: plate 1 force (-87.976, 501.058, 13.263) N at (-0.3775, 0, -0.3145) m, torque y 0.2307 N m.
    let i = p
        .times
        .iter()
        .position(|t| (t - 0.806).abs() < 1e-9)
        .unwrap();
    assert!(close(
        p.force[i],
        Vec3::new(-87.97627582, 501.05837355, 13.26348782)
    ));
    assert!(close(p.cop[i], Vec3::new(-0.37751429, 0.0, -0.31452289)));
    assert!(close(p.free_moment[i], Vec3::new(0.0, 0.23066282, 0.0)));
    assert!((p.vertical_force()[i] - 501.05837355).abs() < 1e-9);
    // Unloaded samples carry a finite COP.
    assert!(plates
        .iter()
        .all(|p| p.cop.iter().all(|c| c.iter().all(|v| v.is_finite()))));
}

#[test]
fn grand_challenge_trc_and_sto() {
    let g = read_trc(trial(
        "grand_challenge_dm/motion_analysis/DM_ngait_og1_new.trc",
    ))
    .unwrap();
    assert_eq!((g.n_frames(), g.n_markers(), g.rate), (381, 68, 120.0));
    assert_eq!(g.names[0], "Sternum");
    assert_eq!(g.names[67], "Zglobal");
    assert!(close(
        g.frames[0][0].unwrap(),
        Vec3::new(-1.44617, 1.35648, 0.134832)
    ));
    let c = read_trc(trial(
        "grand_challenge_dm/motion_analysis/DM_crouch_tm1_new.trc",
    ))
    .unwrap();
    assert_eq!((c.n_frames(), c.n_markers()), (1735, 68));
    let i = c
        .times
        .iter()
        .position(|t| (t - 1.041667).abs() < 1e-6)
        .unwrap();
    assert!(close(
        c.frames[i][0].unwrap(),
        Vec3::new(-1.05125, 1.23185, 0.515784)
    ));

    let t = read_sto(trial(
        "grand_challenge_dm/motion_analysis/DM_ngait_og1_grf.sto",
    ))
    .unwrap();
    assert_eq!((t.rows.len(), t.labels.len()), (3809, 27));
    assert_eq!(t.in_degrees, None);
    assert!(t
        .header
        .iter()
        .any(|(k, v)| k == "DataType" && v == "double"));
    let r = t.time.iter().position(|x| (x - 1.85).abs() < 1e-9).unwrap();
    assert!((t.column("ground_force_2_vy").unwrap()[r] - 311.279).abs() < 1e-12);
    let (loads, plates) = read_external_loads_with_data(trial(
        "grand_challenge_dm/motion_analysis/DM_ngait_og1_external_loads.xml",
    ))
    .unwrap();
    assert_eq!(loads.forces[0].applied_to_body, "calcn_r");
    assert_eq!(plates.len(), loads.forces.len());
    let crouch = read_sto(trial(
        "grand_challenge_dm/motion_analysis/DM_crouch_tm1_grf_filt.sto",
    ))
    .unwrap();
    assert_eq!((crouch.rows.len(), crouch.labels.len()), (17349, 18));
    assert!((crouch.column("ground_force_1_vy").unwrap()[0] - 341.914311).abs() < 1e-12);
    let fluoro = read_sto(trial(
        "grand_challenge_dm/fluoroscopy/Fluoroscopic Gait Data.sto",
    ))
    .unwrap();
    assert_eq!(fluoro.labels[0], "knee_ant_r");
}

#[test]
fn lenhart_mot_header() {
    let t = read_sto(trial("lenhart2015_walk/overground_17_grf.mot")).unwrap();
    assert_eq!(t.name, "overground_17_grf.mot");
    assert_eq!(t.in_degrees, Some(false));
    assert_eq!(t.rows.len(), 5150);
    assert_eq!(t.labels.len(), 27);
}

#[test]
fn sto_variants() {
    // Version 1 with a name and tabs; version 2 without nRows with spaces; DataType lines; key value form.
    let v1 = "Coordinates\nversion=1\nnRows=2\nnColumns=3\ninDegrees=yes\nendheader\ntime\tknee_angle_r\thip_flexion_r\n0\t10\t20\n0.01\t11\t21\n";
    let v2 = "version=2\nDataType=double\nOpenSimVersion=4.5\ninDegrees=no\nendheader\n  time   knee_angle_r   hip_flexion_r\n  0    0.1   0.2\n  0.01  0.11   0.21\n\n";
    let v0 = "old\nnRows 2\nnColumns 3\nendheader\ntime knee_angle_r hip_flexion_r\n0 1 2\n1 3 4\n";
    for (name, text, deg, first) in [
        ("v1.sto", v1, Some(true), 10.0),
        ("v2.sto", v2, Some(false), 0.1),
        ("v0.mot", v0, None, 1.0),
    ] {
        let p = tmp(name);
        std::fs::write(&p, text).unwrap();
        let t = read_sto(&p).unwrap_or_else(|e| panic!("{name}: {e}"));
        assert_eq!(t.labels, vec!["knee_angle_r", "hip_flexion_r"], "{name}");
        assert_eq!(t.rows.len(), 2, "{name}");
        assert_eq!(t.in_degrees, deg, "{name}");
        assert_eq!(t.rows[0][0], first, "{name}");
    }
    // nRows larger than the rows present: a truncated file.
    let p = tmp("short.sto");
    std::fs::write(
        &p,
        "version=1\nnRows=5\nnColumns=2\nendheader\ntime\tq\n0\t1\n",
    )
    .unwrap();
    let e = read_sto(&p).unwrap_err().to_string();
    assert!(e.contains("short.sto") && e.contains("nRows is 5"), "{e}");
    // A row with a value missing names the line.
    std::fs::write(
        &p,
        "version=1\nnColumns=3\nendheader\ntime\ta\tb\n0\t1\t2\n0.1\t1\n",
    )
    .unwrap();
    let e = read_sto(&p).unwrap_err().to_string();
    assert!(
        e.contains("line 6") && e.contains("2 values, 3 columns"),
        "{e}"
    );
}

#[test]
fn sto_write_read_round_trip() {
    let mut t = Table::new(
        "ik",
        vec!["pelvis_tilt".into(), "knee_angle_r".into()],
        Some(true),
    );
    for i in 0..50 {
        t.time.push(i as f64 * 0.01);
        t.rows
            .push(vec![(i as f64).sin() * 12.5, -0.1234567891 * i as f64]);
    }
    let p = tmp("ik.mot");
    write_sto(&p, &t).unwrap();
    let r = read_sto(&p).unwrap();
    assert_eq!(r.name, "ik");
    assert_eq!(r.labels, t.labels);
    assert_eq!(r.in_degrees, Some(true));
    for (a, b) in t.rows.iter().zip(&r.rows) {
        for (x, y) in a.iter().zip(b) {
            assert!((x - y).abs() <= 1e-10 * x.abs().max(1.0));
        }
    }
    let text = std::fs::read_to_string(&p).unwrap();
    assert!(text.starts_with("ik\nversion=1\nnRows=50\nnColumns=3\ninDegrees=yes\nendheader\ntime\tpelvis_tilt\tknee_angle_r\n"), "{text}");
}

#[test]
fn trc_round_trip_with_missing_markers() {
    let mut m = MarkerData::empty(vec!["A".into(), "B".into()], 100.0, 0.0, 4);
    for f in 0..4 {
        m.frames[f][0] = Some(Vec3::new(0.1 * f as f64, 1.0, -0.25));
        m.frames[f][1] = (f != 2).then(|| Vec3::new(1.5, 0.0123, f as f64));
    }
    let p = tmp("m.trc");
    write_trc(&p, &m).unwrap();
    let r = read_trc(&p).unwrap();
    assert_eq!(r.names, m.names);
    assert_eq!(r.frames[2][1], None);
    for f in 0..4 {
        for k in 0..2 {
            if let (Some(a), Some(b)) = (m.frames[f][k], r.frames[f][k]) {
                assert!((a - b).norm() < 1e-12);
            }
        }
    }
}

#[test]
fn trc_nan_marker_is_missing_not_an_error() {
    let p = tmp("nan.trc");
    let text = "PathFileType\t4\t(X/Y/Z)\tnan.trc\nDataRate\tCameraRate\tNumFrames\tNumMarkers\tUnits\tOrigDataRate\tOrigDataStartFrame\tOrigNumFrames\n100\t100\t2\t2\tmm\t100\t1\t2\nFrame#\tTime\tA\t\t\tB\t\t\t\n\t\tX1\tY1\tZ1\tX2\tY2\tZ2\n\n1\t0\t1\t2\t3\tNaN\tNaN\tNaN\n2\t0.01\t1\t2\t3\t4\t5\t6\n";
    std::fs::write(&p, text).unwrap();
    let m = read_trc(&p).unwrap();
    assert_eq!(m.frames[0][1], None);
    assert!(close(
        m.frames[1][1].unwrap(),
        Vec3::new(0.004, 0.005, 0.006)
    ));
}

#[test]
fn trc_zero_samples_and_msvc_nan_are_missing() {
    // C never recorded (zero in every frame), B zero in one frame, A with
    // Microsoft's NaN spelling in one frame.
    let p = tmp("zero.trc");
    let text = "PathFileType\t4\t(X/Y/Z)\tzero.trc\nDataRate\tCameraRate\tNumFrames\tNumMarkers\tUnits\tOrigDataRate\tOrigDataStartFrame\tOrigNumFrames\n100\t100\t2\t3\tmm\t100\t1\t2\nFrame#\tTime\tA\t\t\tB\t\t\tC\t\t\t\n\t\tX1\tY1\tZ1\tX2\tY2\tZ2\tX3\tY3\tZ3\n\n1\t0\t-nan(ind)\t2\t3\t0\t0\t0\t0\t0\t0\n2\t0.01\t1\t0\t0\t4\t5\t6\t0.000\t-0\t0\n";
    std::fs::write(&p, text).unwrap();
    let m = read_trc(&p).unwrap();
    assert_eq!(m.frames[0], vec![None, None, None]);
    assert!(close(m.frames[1][0].unwrap(), Vec3::new(0.001, 0.0, 0.0)));
    assert!(close(
        m.frames[1][1].unwrap(),
        Vec3::new(0.004, 0.005, 0.006)
    ));
    assert_eq!(m.frames[1][2], None);
}

#[test]
fn trc_missing_column_names_line_frame_and_marker() {
    let p = tmp("missing.trc");
    let text = "PathFileType\t4\t(X/Y/Z)\tmissing.trc\nDataRate\tCameraRate\tNumFrames\tNumMarkers\tUnits\tOrigDataRate\tOrigDataStartFrame\tOrigNumFrames\n100\t100\t2\t2\tmm\t100\t1\t2\nFrame#\tTime\tA\t\t\tB\t\t\t\n\t\tX1\tY1\tZ1\tX2\tY2\tZ2\n\n1\t0\t1\t2\t3\t4\t5\t6\n2\t0.01\t1\t2\t3\t4\t5\n";
    std::fs::write(&p, text).unwrap();
    let e = read_trc(&p).unwrap_err().to_string();
    assert!(
        e.contains("missing.trc")
            && e.contains("line 8")
            && e.contains("frame 2")
            && e.contains("Z of marker 'B'"),
        "{e}"
    );
    // A header declaring more markers than it names.
    let bad = text.replace("100\t100\t2\t2\tmm", "100\t100\t2\t3\tmm");
    std::fs::write(&p, bad).unwrap();
    let e = read_trc(&p).unwrap_err().to_string();
    assert!(e.contains("NumMarkers is 3"), "{e}");
    // The coordinate label row short of one marker.
    std::fs::write(&p, text.replace("\tX2\tY2\tZ2", "")).unwrap();
    let e = read_trc(&p).unwrap_err().to_string();
    assert!(
        e.contains("line 5") && e.contains("3 coordinate labels") && e.contains("2 marker names"),
        "{e}"
    );
}

#[test]
fn external_loads_entries() {
    let p = tmp("el.xml");
    std::fs::write(
        &p,
        r#"<?xml version="1.0" encoding="UTF-8" ?>
<OpenSimDocument Version="30000"><ExternalLoads name="el"><objects>
<ExternalForce name="right">
<isDisabled>false</isDisabled>
<applied_to_body>calcn_r</applied_to_body>
<force_expressed_in_body>ground</force_expressed_in_body>
<point_expressed_in_body>ground</point_expressed_in_body>
<force_identifier>r_ground_force_v</force_identifier>
<point_identifier>r_ground_force_p</point_identifier>
<torque_identifier>r_ground_torque_</torque_identifier>
<data_source_name>grf &amp; more.mot</data_source_name>
</ExternalForce></objects><groups/>
<datafile>grf.mot</datafile>
<external_loads_model_kinematics_file/>
</ExternalLoads></OpenSimDocument>"#,
    )
    .unwrap();
    let l = read_external_loads(&p).unwrap();
    assert_eq!(l.forces.len(), 1);
    let f = &l.forces[0];
    assert_eq!(
        (
            f.name.as_str(),
            f.applied_to_body.as_str(),
            f.point_identifier.as_str()
        ),
        ("right", "calcn_r", "r_ground_force_p")
    );
    assert_eq!(f.data_source_name.as_deref(), Some("grf & more.mot"));
    assert_eq!(l.datafile.as_deref(), Some("grf.mot"));
    assert_eq!(l.external_loads_model_kinematics_file, None);
}

#[test]
fn grf_mot_and_external_loads_round_trip() {
    // The Lenhart walk plates written as a GRF .mot with its ExternalLoads, then read back.
    let (_, plates) =
        read_external_loads_with_data(trial("lenhart2015_walk/overground_17_ext_loads.xml"))
            .unwrap();
    let t = genu_io::opensim::grf_table(&plates, "ground_force_", "ground_torque_").unwrap();
    assert_eq!(t.labels.len(), 27);
    let dir = tmp("grf");
    std::fs::create_dir_all(&dir).unwrap();
    write_sto(dir.join("grf.mot"), &t).unwrap();
    let loads = genu_io::opensim::external_loads_for(
        &["calcn_l", "calcn_r", "calcn_l"],
        "ground_force_",
        "ground_torque_",
        "grf.mot",
    );
    genu_io::opensim::write_external_loads(dir.join("el.xml"), &loads).unwrap();
    let (l2, p2) = read_external_loads_with_data(dir.join("el.xml")).unwrap();
    assert_eq!(l2, loads);
    for (a, b) in plates.iter().zip(&p2) {
        assert_eq!(a.times, b.times);
        assert_eq!(a.force, b.force);
        assert_eq!(a.cop, b.cop);
        assert_eq!(a.free_moment, b.free_moment);
    }
}

#[test]
fn transform_lab_frames() {
    let s = read_trc(trial("lenhart2015_walk/static1.trc")).unwrap();
    // Z-up to Y-up: x' = x, y' = z, z' = -y.
    let rot = nalgebra::Matrix3::new(1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, -1.0, 0.0);
    let shift = Vec3::new(0.0, 0.0, 1.0);
    let t = s.transformed(&rot, &shift);
    let (a, b) = (s.frames[0][0].unwrap(), t.frames[0][0].unwrap());
    assert!(close(b, Vec3::new(a.x, a.z, -a.y + 1.0)));
    assert_eq!(s.visible_per_frame(), t.visible_per_frame());
}
