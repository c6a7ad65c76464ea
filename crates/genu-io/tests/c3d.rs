//! C3D reading against files written by ezc3d (scripts/io_fixtures.py), the
//! writer's round trip, and bad input.

use std::path::{Path, PathBuf};

use genu_io::c3d::{
    plate_channels_from_reaction, read_c3d, read_c3d_bytes, write_c3d, write_c3d_bytes,
};
use genu_io::{AnalogData, IoError, MarkerData, PlateGeometry, Vec3};
use serde_json::Value;

fn fixture(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../tests/fixtures/io")
        .join(name)
}

fn json(name: &str) -> Value {
    serde_json::from_str(&std::fs::read_to_string(fixture(name)).unwrap()).unwrap()
}

fn v3(v: &Value) -> Vec3 {
    Vec3::new(
        v[0].as_f64().unwrap(),
        v[1].as_f64().unwrap(),
        v[2].as_f64().unwrap(),
    )
}

/// Points as ezc3d reads them (file units) against ours (m).
fn check_points(c3d: &str, js: &str, to_m: f64) {
    let t = read_c3d(fixture(c3d)).unwrap();
    let j = json(js);
    assert_eq!(t.markers.rate, j["point_rate"].as_f64().unwrap());
    let labels: Vec<String> = j["labels"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| s.as_str().unwrap().to_string())
        .collect();
    assert_eq!(t.markers.names, labels);
    let frames = j["points"].as_array().unwrap();
    assert_eq!(t.markers.n_frames(), frames.len());
    let mut missing = 0;
    for (f, fr) in frames.iter().enumerate() {
        for (m, p) in fr.as_array().unwrap().iter().enumerate() {
            match (p.is_null(), t.markers.frames[f][m]) {
                (true, None) => missing += 1,
                (false, Some(q)) => assert!(
                    (v3(p) * to_m - q).norm() < 1e-12,
                    "frame {f} marker {m}: {q} vs {p}"
                ),
                (a, b) => panic!("frame {f} marker {m}: ezc3d missing {a}, ours {b:?}"),
            }
        }
    }
    assert!(missing > 0, "the fixture has missing points");
}

#[test]
fn ezc3d_markers_in_mm() {
    check_points("markers_mm.c3d", "markers_mm.json", 1e-3);
    let t = read_c3d(fixture("markers_mm.c3d")).unwrap();
    // Frame 0 marker RASI: 100 mm + 10 mm/s * 0 s.
    assert!((t.markers.frames[0][0].unwrap() - Vec3::new(0.1, 0.2, 0.9)).norm() < 1e-7);
    assert!(t.markers.frames[3][1].is_none() && t.markers.frames[4][1].is_none());
}

#[test]
fn ezc3d_unusual_parameters_in_metres() {
    check_points("unusual_m.c3d", "unusual_m.json", 1.0);
    let t = read_c3d(fixture("unusual_m.c3d")).unwrap();
    let empty = t
        .parameters
        .get("SUBJECTS", "EMPTY_NUMBERS")
        .expect("empty parameter kept");
    assert!(empty.numbers().is_empty());
    assert_eq!(
        t.parameters.first_string("SUBJECTS", "NAMES").as_deref(),
        Some("subj")
    );
    assert!(t
        .parameters
        .strings("POINT", "DESCRIPTIONS")
        .iter()
        .all(|s| s.is_empty()));
    assert_eq!(t.analog.samples.len(), 0);
    assert!(t.forces.is_empty());
}

#[test]
fn py_c3d_integer_format_in_cm() {
    check_points("integer_cm.c3d", "integer_cm.json", 1e-2);
    let t = read_c3d(fixture("integer_cm.c3d")).unwrap();
    assert!(
        t.parameters.first_number("POINT", "SCALE").unwrap() > 0.0,
        "integer data"
    );
    let j = json("integer_cm.json");
    assert_eq!(
        t.parameters.numbers("ANALOG", "OFFSET"),
        vec![10.0, -3.0, 0.0]
    );
    // (raw - offset) * scale * gen_scale with the signed offset, as the C3D manual and py-c3d read it.
    // ezc3d 1.7.2 reads channel A2 (offset -3) as if the offset were +3, so it is
    // compared on the other channels only (see scripts/io_fixtures.py).
    assert_eq!(t.analog.samples.len(), 3);
    for (key, channels) in [("analogs_pyc3d", vec![0, 1, 2]), ("analogs", vec![0, 2])] {
        let a = j[key].as_array().unwrap();
        for c in channels {
            let ch = a[c].as_array().unwrap();
            assert_eq!(t.analog.samples[c].len(), ch.len());
            for (s, v) in ch.iter().enumerate() {
                let v = v.as_f64().unwrap();
                assert!(
                    (t.analog.samples[c][s] - v).abs() < 1e-9,
                    "{key} channel {c} sample {s}: {} vs {v}",
                    t.analog.samples[c][s]
                );
            }
        }
    }
}

/// ezc3d's force-platform module gives the load on the plate; ours is the
/// reaction on the subject: force and free moment of opposite sign, same COP.
fn check_plate(kind: u8) {
    let name = format!("plate_type{kind}");
    let t = read_c3d(fixture(&format!("{name}.c3d"))).unwrap();
    let j = json(&format!("{name}.json"));
    assert_eq!(t.plates.len(), 1);
    assert_eq!(t.plates[0].plate_type, kind);
    // Analog channels after scale/offset as ezc3d reads them.
    let a = j["analogs"].as_array().unwrap();
    assert_eq!(t.analog.samples.len(), a.len());
    for (c, ch) in a.iter().enumerate() {
        for (s, v) in ch.as_array().unwrap().iter().enumerate() {
            let v = v.as_f64().unwrap();
            assert!(
                (t.analog.samples[c][s] - v).abs() <= 1e-9 * v.abs().max(1.0),
                "channel {c} sample {s}"
            );
        }
    }
    assert_eq!(t.analog.rate, j["analog_rate"].as_f64().unwrap());
    let p = &j["platforms"][0];
    assert_eq!(p["unit_moment"], "Nmm");
    let fp = &t.forces[0];
    let n = p["force"].as_array().unwrap().len();
    assert_eq!(fp.n_samples(), n);
    let mut unloaded = 0;
    let mut first_loaded_cop = None;
    for s in 0..n {
        let f = v3(&p["force"][s]);
        assert!(
            (fp.force[s] + f).norm() < 1e-9 * f.norm().max(1.0),
            "sample {s}: force {} vs ezc3d {f}",
            fp.force[s]
        );
        let cop = &p["center_of_pressure"][s];
        let cop_is_nan = cop[0].is_null();
        assert!(
            fp.cop[s].iter().all(|v| v.is_finite()),
            "sample {s}: COP not finite"
        );
        if cop_is_nan {
            unloaded += 1;
        } else {
            let c = v3(cop) * 1e-3;
            first_loaded_cop.get_or_insert(c);
            assert!(
                (fp.cop[s] - c).norm() < 1e-9,
                "sample {s}: cop {} vs ezc3d {c}",
                fp.cop[s]
            );
            let tz = v3(&p["Tz"][s]) * 1e-3;
            assert!(
                (fp.free_moment[s] + tz).norm() < 1e-9,
                "sample {s}: free moment {} vs ezc3d {tz}",
                fp.free_moment[s]
            );
        }
    }
    // Zero vertical force at the start: COP held at the first loaded one, never NaN.
    assert_eq!(unloaded, 7);
    assert!((fp.cop[unloaded] - first_loaded_cop.unwrap()).norm() < 1e-12);
    for s in 0..unloaded {
        assert_eq!(fp.cop[s], fp.cop[unloaded]);
    }
    // Standing on the plate pushes it down: the reaction points up.
    assert!(fp.vertical_force()[20] > 400.0);
}

#[test]
fn ezc3d_plate_type2() {
    check_plate(2);
}

#[test]
fn ezc3d_plate_type4_cal_matrix() {
    check_plate(4);
}

fn synthetic_trial() -> (
    MarkerData,
    AnalogData,
    Vec<PlateGeometry>,
    Vec<Vec3>,
    Vec<Vec3>,
    Vec<Vec3>,
) {
    let nf = 20;
    let names = vec!["RASI".to_string(), "RKNE".to_string(), "RANK".to_string()];
    let mut m = MarkerData::empty(names, 100.0, 0.0, nf);
    for f in 0..nf {
        let t = f as f64 / 100.0;
        m.frames[f][0] = Some(Vec3::new(0.1 + 0.2 * t, 1.0, 0.95 - 0.1 * t));
        m.frames[f][1] = if (5..8).contains(&f) {
            None
        } else {
            Some(Vec3::new(0.12, 0.5 + t, -0.43))
        };
        m.frames[f][2] = Some(Vec3::new(-1.25, 0.0712, 0.08 * (10.0 * t).sin()));
    }
    // A level plate, Z up lab, plate z down: corners +x+y, -x+y, -x-y, +x-y of the plate frame.
    let rot = nalgebra::Matrix3::new(1.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, -1.0);
    let off = Vec3::new(0.3, 0.25, 0.0);
    let local = [
        Vec3::new(0.2, 0.3, 0.0),
        Vec3::new(-0.2, 0.3, 0.0),
        Vec3::new(-0.2, -0.3, 0.0),
        Vec3::new(0.2, -0.3, 0.0),
    ];
    let geom = PlateGeometry {
        plate_type: 2,
        corners: local.map(|c| rot * c + off),
        origin: Vec3::new(0.001, -0.002, -0.04),
        channels: [0, 1, 2, 3, 4, 5],
        cal_matrix: None,
    };
    let ns = nf * 20;
    let mut force = Vec::new();
    let mut cop = Vec::new();
    let mut tz = Vec::new();
    for s in 0..ns {
        let t = s as f64 / 2000.0;
        let load = if s < 15 { 0.0 } else { 1.0 };
        force.push(Vec3::new(10.0 * t, -5.0, 700.0 + 50.0 * (7.0 * t).sin()) * load);
        cop.push(Vec3::new(0.35 + 0.1 * t, 0.2 - 0.05 * t, 0.0));
        tz.push(Vec3::new(0.0, 0.0, 2.0 * (3.0 * t).cos()) * load);
    }
    let (ch, units) = plate_channels_from_reaction(&geom, &force, &cop, &tz);
    let mut samples: Vec<Vec<f64>> = ch.to_vec();
    samples.push((0..ns).map(|s| (s as f64 * 0.01).sin()).collect());
    let mut names: Vec<String> = ["Fx1", "Fy1", "Fz1", "Mx1", "My1", "Mz1"]
        .iter()
        .map(|s| s.to_string())
        .collect();
    names.push("EMG".into());
    let mut us: Vec<String> = units.iter().map(|s| s.to_string()).collect();
    us.push("V".into());
    let analog = AnalogData {
        names,
        units: us,
        rate: 2000.0,
        samples,
    };
    (m, analog, vec![geom], force, cop, tz)
}

#[test]
fn round_trip_markers_analog_plate() {
    let (m, analog, plates, force, cop, tz) = synthetic_trial();
    let dir = std::env::temp_dir().join(format!("genu-io-rt-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("trial.c3d");
    write_c3d(&path, &m, Some(&analog), &plates).unwrap();
    let t = read_c3d(&path).unwrap();
    assert_eq!(t.markers.names, m.names);
    assert_eq!(t.markers.rate, m.rate);
    assert_eq!(t.markers.times, m.times);
    // Float data store mm in f32: 1e-7 relative.
    for f in 0..m.n_frames() {
        for k in 0..m.n_markers() {
            match (m.frames[f][k], t.markers.frames[f][k]) {
                (Some(a), Some(b)) => assert!(
                    (a - b).norm() < 2e-7 * a.norm().max(1.0),
                    "frame {f} marker {k}"
                ),
                (None, None) => {}
                (a, b) => panic!("frame {f} marker {k}: wrote {a:?} read {b:?}"),
            }
        }
    }
    assert_eq!(t.analog.names, analog.names);
    assert_eq!(t.analog.units, analog.units);
    for (a, b) in analog.samples.iter().zip(&t.analog.samples) {
        for (x, y) in a.iter().zip(b) {
            assert!((x - y).abs() <= 1e-7 * x.abs().max(1.0));
        }
    }
    let g = &t.plates[0];
    for k in 0..4 {
        assert!((g.corners[k] - plates[0].corners[k]).norm() < 1e-7);
    }
    assert!((g.origin - plates[0].origin).norm() < 1e-9);
    let fp = &t.forces[0];
    for s in 0..force.len() {
        assert!((fp.force[s] - force[s]).norm() < 1e-4, "sample {s}");
        if s >= 15 {
            assert!(
                (fp.cop[s] - cop[s]).norm() < 1e-6,
                "sample {s}: {} vs {}",
                fp.cop[s],
                cop[s]
            );
            assert!((fp.free_moment[s] - tz[s]).norm() < 1e-4, "sample {s}");
        } else {
            // Unloaded: COP held at the first loaded sample.
            assert!((fp.cop[s] - cop[15]).norm() < 1e-6);
        }
    }
    // Writing what we read gives the same bytes.
    let again = write_c3d_bytes(&t.markers, Some(&t.analog), &t.plates, &path).unwrap();
    assert_eq!(again, std::fs::read(&path).unwrap());
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn round_trip_type4_plate() {
    let (m, _, mut plates, force, cop, tz) = synthetic_trial();
    let mut cal = nalgebra::Matrix6::<f64>::identity();
    cal[(0, 1)] = 0.03;
    cal[(4, 2)] = -0.001;
    cal[(2, 2)] = 0.98;
    plates[0].plate_type = 4;
    plates[0].cal_matrix = Some(cal);
    let (ch, units) = plate_channels_from_reaction(&plates[0], &force, &cop, &tz);
    let analog = AnalogData {
        names: (1..=6).map(|i| format!("ch{i}")).collect(),
        units: units.iter().map(|s| s.to_string()).collect(),
        rate: 2000.0,
        samples: ch.to_vec(),
    };
    let bytes = write_c3d_bytes(&m, Some(&analog), &plates, Path::new("t4.c3d")).unwrap();
    let t = read_c3d_bytes(&bytes, Path::new("t4.c3d")).unwrap();
    assert!((t.plates[0].cal_matrix.unwrap() - cal).norm() < 1e-6);
    for s in 15..force.len() {
        assert!((t.forces[0].force[s] - force[s]).norm() < 1e-3);
        assert!((t.forces[0].cop[s] - cop[s]).norm() < 1e-6);
    }
}

fn message(e: IoError) -> String {
    e.to_string()
}

#[test]
fn truncated_c3d_names_file_and_frame() {
    let path = fixture("markers_mm.c3d");
    let bytes = std::fs::read(&path).unwrap();
    // Data start block from header word 9; 3 markers x 16 bytes per frame.
    let start = (u16::from_le_bytes([bytes[16], bytes[17]]) as usize - 1) * 512;
    let cut = start + 5 * 48 + 10;
    let e = message(read_c3d_bytes(&bytes[..cut], &path).unwrap_err());
    assert!(e.contains("markers_mm.c3d"), "{e}");
    assert!(e.contains("frame 6"), "{e}");
    assert!(e.contains("truncated"), "{e}");
    let e = message(read_c3d_bytes(&bytes[..300], &path).unwrap_err());
    assert!(e.contains("markers_mm.c3d") && e.contains("header"), "{e}");
}

#[test]
fn corrupt_c3d_is_an_error_not_a_panic() {
    let path = fixture("plate_type2.c3d");
    let good = std::fs::read(&path).unwrap();
    let mut b = good.clone();
    b[1] = 0x00;
    let e = message(read_c3d_bytes(&b, &path).unwrap_err());
    assert!(e.contains("plate_type2.c3d") && e.contains("0x50"), "{e}");
    let mut b = good.clone();
    b[512 + 3] = 99; // processor type
    let e = message(read_c3d_bytes(&b, &path).unwrap_err());
    assert!(e.contains("processor type 99"), "{e}");
    let mut b = good.clone();
    b[0] = 200; // parameter block beyond the end
    let e = message(read_c3d_bytes(&b, &path).unwrap_err());
    assert!(e.contains("parameter section"), "{e}");
    // Every single-byte corruption of the parameter section reads or fails cleanly.
    for i in 512..1024 {
        let mut b = good.clone();
        b[i] ^= 0xA5;
        let _ = read_c3d_bytes(&b, &path);
    }
}

#[test]
fn plate_never_loaded_has_finite_cop() {
    let (m, mut analog, plates, ..) = synthetic_trial();
    for ch in analog.samples.iter_mut().take(6) {
        ch.iter_mut().for_each(|v| *v = 0.0);
    }
    let bytes = write_c3d_bytes(&m, Some(&analog), &plates, Path::new("zero.c3d")).unwrap();
    let t = read_c3d_bytes(&bytes, Path::new("zero.c3d")).unwrap();
    let fp = &t.forces[0];
    assert!(fp.cop.iter().all(|c| c.iter().all(|v| v.is_finite())));
    assert!(fp
        .cop
        .iter()
        .all(|c| (c - plates[0].centre()).norm() < 1e-12));
    assert!(fp
        .free_moment
        .iter()
        .all(|c| c.iter().all(|v| v.is_finite())));
}

#[test]
fn writer_rejects_inconsistent_input() {
    let (m, mut analog, plates, ..) = synthetic_trial();
    analog.samples[2].pop();
    let e = message(write_c3d_bytes(&m, Some(&analog), &plates, Path::new("bad.c3d")).unwrap_err());
    assert!(e.contains("bad.c3d") && e.contains("Fz1"), "{e}");
}

/// Re-encode an Intel float C3D for another processor: 85 (DEC: little-endian
/// integers, DEC F-floats) or 86 (MIPS: big-endian). Only the header fields the
/// reader uses are converted.
fn convert_processor(intel: &[u8], proc: u8) -> Vec<u8> {
    let mut b = intel.to_vec();
    let f32_at = |b: &mut Vec<u8>, o: usize| {
        let v = f32::from_le_bytes([b[o], b[o + 1], b[o + 2], b[o + 3]]);
        let enc = if proc == 86 {
            v.to_be_bytes()
        } else {
            // DEC F-float: the IEEE pattern of 4 v with its two 16-bit words swapped.
            let l = (v * 4.0).to_le_bytes();
            [l[2], l[3], l[0], l[1]]
        };
        b[o..o + 4].copy_from_slice(&enc);
    };
    let i16_at = |b: &mut Vec<u8>, o: usize| {
        if proc == 86 {
            b.swap(o, o + 1);
        }
    };
    for w in [1, 2, 3, 4, 8, 9] {
        i16_at(&mut b, 2 * w);
    }
    f32_at(&mut b, 12);
    f32_at(&mut b, 20);
    let ps = (intel[0] as usize - 1) * 512;
    b[ps + 3] = proc;
    let mut p = ps + 4;
    let data_start = u16::from_le_bytes([intel[16], intel[17]]) as usize;
    loop {
        let nlen = (intel[p] as i8).unsigned_abs() as usize;
        if nlen == 0 {
            break;
        }
        let id = intel[p + 1] as i8;
        let q0 = p + 2 + nlen;
        let next = i16::from_le_bytes([intel[q0], intel[q0 + 1]]);
        i16_at(&mut b, q0);
        if id > 0 {
            let t = intel[q0 + 2] as i8;
            let nd = intel[q0 + 3] as usize;
            let dims: usize = intel[q0 + 4..q0 + 4 + nd]
                .iter()
                .map(|&d| d as usize)
                .product();
            let d0 = q0 + 4 + nd;
            for k in 0..dims {
                match t {
                    2 => i16_at(&mut b, d0 + 2 * k),
                    4 => f32_at(&mut b, d0 + 4 * k),
                    _ => {}
                }
            }
        }
        if next == 0 {
            break;
        }
        p = q0 + next as usize;
    }
    let ds = (data_start - 1) * 512;
    for o in (ds..intel.len() - 3).step_by(4) {
        f32_at(&mut b, o);
    }
    b
}

#[test]
fn dec_and_mips_processors_read_the_same() {
    let path = fixture("plate_type2.c3d");
    let intel = std::fs::read(&path).unwrap();
    let a = read_c3d_bytes(&intel, &path).unwrap();
    for proc in [85u8, 86] {
        let b = read_c3d_bytes(&convert_processor(&intel, proc), &path)
            .unwrap_or_else(|e| panic!("processor {proc}: {e}"));
        assert_eq!(b.markers, a.markers, "processor {proc}");
        assert_eq!(b.analog, a.analog, "processor {proc}");
        assert_eq!(b.plates, a.plates, "processor {proc}");
        assert_eq!(b.forces, a.forces, "processor {proc}");
    }
}

/// Byte offset of the data of parameter `group:name` in an Intel C3D.
fn param_data_offset(b: &[u8], group: &str, name: &str) -> usize {
    let mut p = (b[0] as usize - 1) * 512 + 4;
    let mut gid = 0i8;
    let mut found = None;
    loop {
        let nlen = (b[p] as i8).unsigned_abs() as usize;
        let id = b[p + 1] as i8;
        let n = String::from_utf8_lossy(&b[p + 2..p + 2 + nlen]).to_string();
        let q0 = p + 2 + nlen;
        let next = i16::from_le_bytes([b[q0], b[q0 + 1]]);
        if id < 0 && n == group {
            gid = -id;
        }
        if id > 0 && id == gid && n == name {
            found = Some(q0 + 4 + b[q0 + 3] as usize);
        }
        if next == 0 {
            break;
        }
        p = q0 + next as usize;
    }
    found.expect("parameter present")
}

#[test]
fn unsupported_plate_type_still_reads_markers() {
    let path = fixture("plate_type2.c3d");
    let mut b = std::fs::read(&path).unwrap();
    let o = param_data_offset(&b, "FORCE_PLATFORM", "TYPE");
    assert_eq!(i16::from_le_bytes([b[o], b[o + 1]]), 2);
    b[o..o + 2].copy_from_slice(&3i16.to_le_bytes());
    let t = read_c3d_bytes(&b, &path).unwrap();
    assert_eq!(t.markers.n_frames(), 8);
    assert!(t.plates.is_empty() && t.forces.is_empty());
    assert_eq!(t.plate_errors.len(), 1);
    let e = &t.plate_errors[0];
    assert!(
        e.contains("plate_type2.c3d") && e.contains("plate 1") && e.contains("type 3"),
        "{e}"
    );
    // A CHANNEL pointing past the analog channels.
    let mut b = std::fs::read(&path).unwrap();
    let o = param_data_offset(&b, "FORCE_PLATFORM", "CHANNEL");
    b[o + 4..o + 6].copy_from_slice(&40i16.to_le_bytes());
    let t = read_c3d_bytes(&b, &path).unwrap();
    let e = &t.plate_errors[0];
    assert!(
        e.contains("FORCE_PLATFORM:CHANNEL") && e.contains("40") && e.contains("Fz"),
        "{e}"
    );
}

#[test]
fn read_markers_by_extension() {
    let m = genu_io::read_markers(fixture("markers_mm.c3d")).unwrap();
    assert_eq!(m.n_markers(), 3);
    let e = genu_io::read_markers(fixture("markers_mm.json"))
        .unwrap_err()
        .to_string();
    assert!(e.contains(".c3d or .trc"), "{e}");
}

#[test]
fn level_plate_geometry() {
    // OpenSim's Y-up ground, plate x along the walking direction +X.
    let g = PlateGeometry::level(
        Vec3::new(0.5, 0.0, 0.2),
        Vec3::y(),
        Vec3::new(1.0, 0.3, 0.0),
        0.6,
        0.4,
        0.035,
        6,
    );
    assert!((g.up() - Vec3::y()).norm() < 1e-15);
    let r = g.rotation();
    assert!((r.column(0) - Vec3::x()).norm() < 1e-15);
    assert!((r.column(2) + Vec3::y()).norm() < 1e-15);
    assert!((r.determinant() - 1.0).abs() < 1e-15);
    assert!((g.centre() - Vec3::new(0.5, 0.0, 0.2)).norm() < 1e-15);
    assert!(((g.corners[0] - g.corners[1]).norm() - 0.6).abs() < 1e-15);
    assert!(((g.corners[0] - g.corners[3]).norm() - 0.4).abs() < 1e-15);
    assert_eq!(g.channels, [6, 7, 8, 9, 10, 11]);
    assert_eq!(g.surface_from_sensor(), Vec3::new(0.0, 0.0, -0.035));
    // Standing on it: the reaction read back points up.
    let (ch, units) = plate_channels_from_reaction(
        &g,
        &[Vec3::new(0.0, 700.0, 0.0)],
        &[Vec3::new(0.55, 0.0, 0.25)],
        &[Vec3::zeros()],
    );
    assert_eq!(units[2], "N");
    assert!(
        ch[2][0] > 699.0,
        "plate z is down: Fz measured positive, {}",
        ch[2][0]
    );
}

#[test]
fn more_than_65535_frames() {
    let nf = 70_001;
    let mut m = MarkerData::empty(vec!["A".into()], 1000.0, 0.0, nf);
    for f in 0..nf {
        m.frames[f][0] = Some(Vec3::new(f as f64 * 1e-5, 0.0, 1.0));
    }
    let bytes = write_c3d_bytes(&m, None, &[], Path::new("long.c3d")).unwrap();
    let t = read_c3d_bytes(&bytes, Path::new("long.c3d")).unwrap();
    assert_eq!(t.markers.n_frames(), nf);
    assert!((t.markers.frames[nf - 1][0].unwrap().x - (nf - 1) as f64 * 1e-5).abs() < 1e-7);
    assert!((t.markers.times[nf - 1] - (nf - 1) as f64 / 1000.0).abs() < 1e-12);
}
