//! Fluoroscopy comparison: the committed measured cycle, right heel strikes
//! of the committed treadmill trial, and the RMS on known cases.

use std::path::{Path, PathBuf};

use genu_eval::fluoroscopy as fl;

fn project(rel: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../..")
        .join(rel)
}

#[test]
fn measured_cycle_reads_with_the_physical_ranges() {
    let m = fl::read_fluoroscopy(&project(
        "trials/grand_challenge_dm/fluoroscopy/Fluoroscopic Gait Data.sto",
    ))
    .unwrap();
    assert_eq!(m.len(), fl::CYCLE_POINTS);
    let range = |c: usize| {
        let v: Vec<f64> = m.iter().map(|p| fl::to_table_units(*p)[c]).collect();
        (
            v.iter().copied().fold(f64::INFINITY, f64::min),
            v.iter().copied().fold(f64::NEG_INFINITY, f64::max),
        )
    };
    // The ranges the data's provenance states (mm, deg), to their rounding.
    for (c, lo, hi) in [
        (0, -8.3, 1.0),
        (1, 41.5, 44.6),
        (2, -1.4, 0.7),
        (3, -1.1, 1.7),
        (4, -9.7, 7.4),
        (5, -53.2, -5.3),
    ] {
        let (a, b) = range(c);
        assert!(
            (a - lo).abs() < 0.06 && (b - hi).abs() < 0.06,
            "{c}: {a}..{b}"
        );
    }
}

#[test]
fn right_heel_strikes_of_the_treadmill_trial() {
    let model = genu_model::format::load(&project("models/grand_challenge_dm")).unwrap();
    let (loads, plates) = genu_io::opensim::read_external_loads_with_data(project(
        "trials/grand_challenge_dm/motion_analysis/DM_ngait_tmf_slow1_external_loads.xml",
    ))
    .unwrap();
    let tibia = model.knee.as_ref().unwrap().tibia.body_id;
    let (t, fy) = fl::vertical_force_below(&model, tibia, &loads, &plates).unwrap();
    // Only the right belt (FP2, on calcn_r) is below the right tibia.
    let right = loads
        .forces
        .iter()
        .position(|f| f.applied_to_body == "calcn_r")
        .unwrap();
    assert_eq!(fy, plates[right].vertical_force());
    let strikes = fl::heel_strikes(&t, &fy, 15.0);
    let cycles = fl::cycles(&strikes);
    assert!(cycles.len() >= 10, "{} cycles", cycles.len());
    // Slow walking: every stride between 1 and 2 s, loaded right after its strike.
    for (a, b) in &cycles {
        assert!((1.0..2.0).contains(&(b - a)), "stride {a}..{b}");
        let i = t.iter().position(|x| x == a).unwrap();
        assert!(fy[i] >= 15.0 && fy[i - 1] < 15.0);
    }
}

#[test]
fn rms_of_a_known_offset_and_a_resampled_cycle() {
    // A cycle sampled at 1000 Hz over 1 s, offset by 2 mm and 3 deg.
    let times: Vec<f64> = (0..=1000).map(|k| k as f64 / 1000.0).collect();
    let pose = |t: f64| {
        let s = (2.0 * std::f64::consts::PI * t).sin();
        [0.01 * s, 0.04, 0.0, 0.0, 0.1 * s, -0.5 * s]
    };
    let sim: Vec<fl::ImplantPose> = times.iter().map(|&t| pose(t)).collect();
    let measured: Vec<fl::ImplantPose> = (0..fl::CYCLE_POINTS)
        .map(|k| {
            let mut p = pose(k as f64 / 100.0);
            p[1] += 0.002;
            p[5] += 3f64.to_radians();
            p
        })
        .collect();
    let c = fl::compare(&times, &sim, &[0.0, 1.0], &measured, 0.01);
    assert_eq!(c.rows.len(), 3);
    let r = c.rows[0].rms;
    for (k, want) in [0.0, 2.0, 0.0, 0.0, 0.0, 3.0].iter().enumerate() {
        assert!((r[k] - want).abs() < 1e-9, "{k}: {}", r[k]);
    }
    // Without each curve's mean the constant offsets vanish.
    assert_eq!(c.rows[1].cycle, "mean_offset_free");
    assert!(
        c.rows[1].rms.iter().all(|v| v.abs() < 1e-9),
        "{:?}",
        c.rows[1].rms
    );
    assert_eq!(c.rows[2].cycle, "1");
    // The cycles file holds the measured, the mean and the one cycle.
    let csv = fl::cycles_csv(&measured, &c.simulated, &c.per_cycle);
    let header: Vec<&str> = csv.lines().next().unwrap().split(',').collect();
    assert_eq!(header.len(), 1 + 6 * 3);
    assert_eq!(
        &header[1..4],
        ["measured_AP_mm", "simulated_AP_mm", "cycle1_AP_mm"]
    );
    assert_eq!(csv.lines().count(), 1 + fl::CYCLE_POINTS);
    // A cycle whose frames have a gap is left out.
    let (t2, s2): (Vec<f64>, Vec<fl::ImplantPose>) = times
        .iter()
        .zip(&sim)
        .filter(|(t, _)| !(0.4..0.5).contains(*t))
        .map(|(t, p)| (*t, *p))
        .unzip();
    let c = fl::compare(&t2, &s2, &[0.0, 1.0], &measured, 0.01);
    assert!(c.rows.is_empty() && c.skipped == vec![(0.0, 1.0)]);
}

#[test]
fn relative_pose_recovers_body_fixed_xyz() {
    use genu_model::{BodyFrame, Offset};
    use nalgebra::Isometry3;
    let want = Offset {
        translation: [0.003, 0.042, -0.001],
        orientation: [0.02, -0.1, -0.7],
    };
    // Two frames on two bodies; the moving body posed so that its frame sits at `want`.
    let reference = BodyFrame::new(
        "a",
        Offset {
            translation: [0.01, -0.04, 0.004],
            orientation: [-3.09, 0.0036, -3.07],
        },
    );
    let mut moving = BodyFrame::new(
        "b",
        Offset {
            translation: [0.008, -0.418, -0.004],
            orientation: [-3.12, 0.0, -3.06],
        },
    );
    moving.body_id = 1;
    let body_a = Isometry3::translation(0.3, 0.9, 0.1);
    let body_b =
        body_a * reference.offset.isometry() * want.isometry() * moving.offset.isometry().inverse();
    let p = fl::relative_pose(&[body_a, body_b], &moving, &reference);
    let w = [0.003, 0.042, -0.001, 0.02, -0.1, -0.7];
    for k in 0..6 {
        assert!((p[k] - w[k]).abs() < 1e-12, "{k}: {} vs {}", p[k], w[k]);
    }
}

/// The committed validation table (validation/fluoroscopy, written by
/// `genu validate fluoroscopy`): every RMS row recomputed from the cycles
/// file beside it, the mean cycle the mean of the cycles.
#[test]
fn committed_table_agrees_with_its_cycles() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("validation/fluoroscopy");
    let read = |f: &str| -> (Vec<String>, Vec<Vec<String>>) {
        let text = std::fs::read_to_string(dir.join(f)).unwrap();
        let mut lines = text
            .lines()
            .map(|l| l.split(',').map(str::to_string).collect());
        (lines.next().unwrap(), lines.collect())
    };
    let (rh, rows) = read("rms.csv");
    let (ch, cycles) = read("cycles.csv");
    assert_eq!(cycles.len(), fl::CYCLE_POINTS);
    let column = |name: &str| -> Vec<f64> {
        let i = ch
            .iter()
            .position(|h| h == name)
            .unwrap_or_else(|| panic!("no {name}"));
        cycles.iter().map(|r| r[i].parse().unwrap()).collect()
    };
    let rms = |a: &[f64], b: &[f64]| {
        (a.iter().zip(b).map(|(x, y)| (x - y).powi(2)).sum::<f64>() / a.len() as f64).sqrt()
    };
    let centred = |a: Vec<f64>| {
        let m = a.iter().sum::<f64>() / a.len() as f64;
        a.into_iter().map(|x| x - m).collect::<Vec<_>>()
    };
    let n_cycles = rows.len() - 2;
    assert!(n_cycles >= 1);
    for (c, (name, translation)) in fl::COORDINATES.iter().enumerate() {
        let col = format!("{name}_{}", if *translation { "mm" } else { "deg" });
        assert_eq!(rh[3 + c], col);
        let measured = column(&format!("measured_{col}"));
        let mean = column(&format!("simulated_{col}"));
        let per: Vec<Vec<f64>> = (1..=n_cycles)
            .map(|k| column(&format!("cycle{k}_{col}")))
            .collect();
        for (p, m) in mean.iter().enumerate() {
            let avg = per.iter().map(|cy| cy[p]).sum::<f64>() / n_cycles as f64;
            assert!((avg - m).abs() < 1e-3, "{col} at {p} %: {avg} vs {m}");
        }
        let want = [
            ("mean".to_string(), rms(&mean, &measured)),
            (
                "mean_offset_free".to_string(),
                rms(&centred(mean.clone()), &centred(measured.clone())),
            ),
        ]
        .into_iter()
        .chain(
            per.iter()
                .enumerate()
                .map(|(k, cy)| ((k + 1).to_string(), rms(cy, &measured))),
        );
        for (row, (cycle, value)) in rows.iter().zip(want) {
            assert_eq!(row[0], cycle);
            let v: f64 = row[3 + c].parse().unwrap();
            assert!((v - value).abs() < 2e-3, "{cycle} {col}: {v} vs {value}");
        }
    }
}
