#![allow(clippy::needless_range_loop)]
//! Signal tools against analytic results and scipy (scripts/io_fixtures.py).

use std::f64::consts::PI;
use std::path::Path;

use genu_io::signal::*;
use genu_io::{ForcePlate, MarkerData, SignalError, Vec3};

/// Amplitude of the `f_hz` sinusoid in `x[from..to]` by least squares on sin and cos.
fn amplitude(x: &[f64], rate: f64, f_hz: f64, from: usize, to: usize) -> f64 {
    let (mut ss, mut cc, mut sc, mut xs, mut xc) = (0.0, 0.0, 0.0, 0.0, 0.0);
    for i in from..to {
        let w = 2.0 * PI * f_hz * i as f64 / rate;
        let (s, c) = w.sin_cos();
        ss += s * s;
        cc += c * c;
        sc += s * c;
        xs += x[i] * s;
        xc += x[i] * c;
    }
    let det = ss * cc - sc * sc;
    let a = (xs * cc - xc * sc) / det;
    let b = (xc * ss - xs * sc) / det;
    (a * a + b * b).sqrt()
}

#[test]
fn gain_at_cut_off_is_one_half() {
    for (fc, fs) in [(6.0, 100.0), (6.0, 2000.0), (15.0, 200.0)] {
        assert!((lowpass_gain(fc, fc, fs) - 0.5).abs() < 1e-15);
        // Measured on a long sine at the cut-off, away from the ends.
        let n = (40.0 * fs / fc) as usize;
        let x: Vec<f64> = (0..n)
            .map(|i| (2.0 * PI * fc * i as f64 / fs).sin())
            .collect();
        let y = lowpass(&x, fs, fc).unwrap();
        let a = amplitude(&y, fs, fc, n / 4, 3 * n / 4);
        assert!((a - 0.5).abs() < 1e-3, "fc {fc} fs {fs}: amplitude {a}");
    }
}

#[test]
fn sines_below_and_above_cut_off() {
    let (fs, fc) = (100.0, 6.0);
    let n = 1000;
    for f in [0.5, 1.0, 3.0, 12.0, 25.0] {
        let x: Vec<f64> = (0..n)
            .map(|i| (2.0 * PI * f * i as f64 / fs).sin())
            .collect();
        let y = lowpass(&x, fs, fc).unwrap();
        let a = amplitude(&y, fs, f, 200, 800);
        let g = lowpass_gain(f, fc, fs);
        assert!((a - g).abs() < 2e-3, "{f} Hz: amplitude {a}, analytic {g}");
        if f <= 1.0 {
            assert!(a > 0.999, "{f} Hz passes: {a}");
        }
        if f >= 25.0 {
            assert!(a < 0.01, "{f} Hz stopped: {a}");
        }
    }
    // Zero lag: the filtered 1 Hz sine is in phase with the input.
    let x: Vec<f64> = (0..n).map(|i| (2.0 * PI * i as f64 / fs).sin()).collect();
    let y = lowpass(&x, fs, fc).unwrap();
    let peak = (300..400).max_by(|&a, &b| y[a].total_cmp(&y[b])).unwrap();
    assert_eq!(peak, 325, "peak of sin(2 pi t) at t = 3.25 s");
}

#[test]
fn matches_scipy_filtfilt() {
    let p = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../tests/fixtures/io/butterworth_scipy.json");
    let j: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap();
    let vec = |k: &str| -> Vec<f64> {
        j[k].as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_f64().unwrap())
            .collect()
    };
    let (fs, fc) = (j["fs"].as_f64().unwrap(), j["fc"].as_f64().unwrap());
    let bq = butterworth2_lowpass(fc, fs).unwrap();
    for (ours, theirs) in
        bq.b.iter()
            .chain(&bq.a)
            .zip(vec("b").iter().chain(&vec("a")))
    {
        assert!(
            (ours - theirs).abs() < 1e-14,
            "coefficients {ours} vs {theirs}"
        );
    }
    let x = vec("x");
    // scipy's default pad: 3 * max(len(a), len(b)) = 9 samples.
    let y9 = bq.filtfilt(&x, 9).unwrap();
    let ys = vec("y_default");
    let worst = y9
        .iter()
        .zip(&ys)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    assert!(worst < 1e-10, "default pad: worst {worst}");
    // Our pad length (3 cut-off periods) as given to scipy.
    assert_eq!(
        j["padlen"].as_u64().unwrap() as usize,
        default_padlen(fs, fc)
    );
    let y = lowpass(&x, fs, fc).unwrap();
    let worst = y
        .iter()
        .zip(&vec("y_padlen"))
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    assert!(worst < 1e-10, "our pad: worst {worst}");
}

#[test]
fn bad_filter_arguments() {
    assert!(matches!(
        butterworth2_lowpass(60.0, 100.0),
        Err(SignalError::CutOff { .. })
    ));
    assert!(matches!(
        butterworth2_lowpass(6.0, 0.0),
        Err(SignalError::Rate(_))
    ));
    match lowpass(&[1.0, f64::NAN, 2.0], 100.0, 6.0) {
        Err(SignalError::NotFinite { index, .. }) => assert_eq!(index, 1),
        other => panic!("expected NotFinite at sample 1, got {other:?}"),
    }
}

#[test]
fn derivatives() {
    // Central differences are exact for a quadratic, the ends too (second-order one-sided).
    let fs = 50.0;
    let x: Vec<f64> = (0..20)
        .map(|i| 3.0 + 2.0 * (i as f64 / fs) - 4.0 * (i as f64 / fs).powi(2))
        .collect();
    let v = derivative(&x, fs);
    for (i, d) in v.iter().enumerate() {
        let t = i as f64 / fs;
        assert!((d - (2.0 - 8.0 * t)).abs() < 1e-9, "frame {i}");
    }
    // Smoothed: a 0.5 Hz sine at 100 Hz, cut-off 6 Hz; velocity and acceleration within 0.5 % of the analytic amplitude.
    let fs = 100.0;
    let w = 2.0 * PI * 0.5;
    let x: Vec<f64> = (0..800).map(|i| (w * i as f64 / fs).sin()).collect();
    let d = smoothed_derivatives(&x, fs, 6.0).unwrap();
    let (v, a) = (d.velocity, d.acceleration);
    for i in 100..700 {
        let t = i as f64 / fs;
        assert!(
            (v[i] - w * (w * t).cos()).abs() < 5e-3 * w,
            "velocity at {i}"
        );
        assert!(
            (a[i] + w * w * (w * t).sin()).abs() < 5e-3 * w * w,
            "acceleration at {i}"
        );
    }
}

fn plate(rate: f64, n: usize, f: impl Fn(f64) -> (Vec3, Vec3, f64)) -> ForcePlate {
    let times: Vec<f64> = (0..n).map(|i| i as f64 / rate).collect();
    let (mut force, mut cop, mut tz) = (Vec::new(), Vec::new(), Vec::new());
    for &t in &times {
        let (fo, c, m) = f(t);
        force.push(fo);
        cop.push(c);
        tz.push(Vec3::new(0.0, 0.0, m));
    }
    ForcePlate {
        name: "FP1".into(),
        rate,
        times,
        force,
        cop,
        free_moment: tz,
        up: Vec3::z(),
        centre: Vec3::new(0.2, 0.3, 0.0),
        geometry: None,
    }
}

#[test]
fn resample_plate_to_marker_rate() {
    // Slow load and COP path at 2000 Hz plus a 430 Hz vibration that must not alias into 100 Hz data.
    let p = plate(2000.0, 6000, |t| {
        let fz = 600.0 + 100.0 * (2.0 * PI * 1.0 * t).sin() + 50.0 * (2.0 * PI * 430.0 * t).sin();
        (
            Vec3::new(20.0 * t, -10.0, fz),
            Vec3::new(0.25 + 0.05 * t, 0.3 - 0.02 * t, 0.0),
            1.5 * (2.0 * PI * 0.5 * t).sin(),
        )
    });
    let t_out: Vec<f64> = (0..300).map(|i| i as f64 / 100.0).collect();
    let r = resample_plate(&p, &t_out, 6.0, 20.0).unwrap();
    assert_eq!(r.n_samples(), 300);
    assert!((r.rate - 100.0).abs() < 1e-9);
    for i in 30..270 {
        let t = t_out[i];
        let fz = 600.0 + 100.0 * lowpass_gain(1.0, 6.0, 2000.0) * (2.0 * PI * t).sin();
        assert!(
            (r.force[i].z - fz).abs() < 0.5,
            "frame {i}: {} vs {fz}",
            r.force[i].z
        );
        assert!(
            (r.cop[i] - Vec3::new(0.25 + 0.05 * t, 0.3 - 0.02 * t, 0.0)).norm() < 1e-4,
            "frame {i} cop {}",
            r.cop[i]
        );
        assert!(
            (r.free_moment[i].z - 1.5 * (PI * t).sin()).abs() < 0.01,
            "frame {i}"
        );
    }
    // Without the anti-aliasing filter, sampling at 100 Hz folds 430 Hz onto 30 Hz with its full 50 N.
    let slow = |t: f64| 600.0 + 100.0 * lowpass_gain(1.0, 6.0, 2000.0) * (2.0 * PI * t).sin();
    let ripple = (30..270)
        .map(|i| (r.force[i].z - slow(t_out[i])).abs())
        .fold(0.0, f64::max);
    let raw_fz: Vec<f64> = p.force.iter().map(|f| f.z).collect();
    let naive = resample_linear(&p.times, &raw_fz, &t_out);
    let naive_ripple = (30..270)
        .map(|i| (naive[i] - 600.0 - 100.0 * (2.0 * PI * t_out[i]).sin()).abs())
        .fold(0.0, f64::max);
    assert!(
        naive_ripple > 20.0,
        "the test signal aliases without the filter: {naive_ripple}"
    );
    assert!(ripple < 0.5, "{ripple}");
}

#[test]
fn cop_guard_under_threshold() {
    // Loaded in the middle only; NaN COP in the unloaded part as some exporters write it.
    let mut p = plate(1000.0, 100, |t| {
        if (0.02..0.08).contains(&t) {
            (
                Vec3::new(1.0, 2.0, 500.0),
                Vec3::new(0.1 + t, 0.2, 0.0),
                0.3,
            )
        } else {
            (
                Vec3::new(0.1, 0.0, 3.0),
                Vec3::new(f64::NAN, f64::NAN, f64::NAN),
                0.0,
            )
        }
    });
    let below = guard_cop(&mut p, 20.0, CopPolicy::ZeroForce);
    assert_eq!(below, 40);
    assert!(p.cop.iter().all(|c| c.iter().all(|v| v.is_finite())));
    assert_eq!(p.cop[0], p.cop[20]);
    assert_eq!(p.cop[99], p.cop[79]);
    assert_eq!(p.force[0], Vec3::zeros());
    assert_eq!(p.force[50], Vec3::new(1.0, 2.0, 500.0));
    // A plate never loaded: COP at its centre.
    let mut z = plate(1000.0, 10, |_| {
        (Vec3::zeros(), Vec3::new(f64::NAN, 0.0, 0.0), 0.0)
    });
    guard_cop(&mut z, 20.0, CopPolicy::Hold);
    assert!(z.cop.iter().all(|c| *c == Vec3::new(0.2, 0.3, 0.0)));
}

#[test]
fn gaps_found_filled_or_left() {
    let n = 60;
    let truth: Vec<Vec3> = (0..n)
        .map(|i| {
            let t = i as f64 / 100.0;
            Vec3::new(
                (2.0 * PI * t).sin() * 0.1,
                0.5 + 0.2 * t,
                (2.0 * PI * 0.7 * t).cos() * 0.05,
            )
        })
        .collect();
    let mut traj: Vec<Option<Vec3>> = truth.iter().map(|p| Some(*p)).collect();
    for i in [0, 1] {
        traj[i] = None; // at the start: not fillable
    }
    for i in 10..14 {
        traj[i] = None; // short interior gap
    }
    for i in 30..45 {
        traj[i] = None; // long interior gap
    }
    let gaps = find_gaps(&traj);
    assert_eq!(
        gaps,
        vec![
            Gap {
                start: 0,
                len: 2,
                at_edge: true
            },
            Gap {
                start: 10,
                len: 4,
                at_edge: false
            },
            Gap {
                start: 30,
                len: 15,
                at_edge: false
            }
        ]
    );
    let filled = fill_gaps(&mut traj, 10);
    assert_eq!(filled, vec![gaps[1]]);
    for i in 10..14 {
        let e = (traj[i].unwrap() - truth[i]).norm();
        assert!(e < 2e-4, "frame {i}: spline error {e} m");
    }
    assert!(traj[0].is_none() && traj[1].is_none());
    assert!(traj[30..45].iter().all(Option::is_none));
    // Through MarkerData: the same gap, per marker.
    let mut m = MarkerData::empty(vec!["A".into(), "B".into()], 100.0, 0.0, n);
    m.set_trajectory(0, &truth.iter().map(|p| Some(*p)).collect::<Vec<_>>());
    m.set_trajectory(
        1,
        &traj
            .iter()
            .enumerate()
            .map(|(i, p)| if (20..23).contains(&i) { None } else { *p })
            .collect::<Vec<_>>(),
    );
    let mg = marker_gaps(&m);
    assert_eq!(mg.iter().filter(|(k, _)| *k == 1).count(), 3);
    let f = fill_marker_gaps(&mut m, 5);
    assert_eq!(
        f,
        vec![(
            1,
            Gap {
                start: 20,
                len: 3,
                at_edge: false
            }
        )]
    );
}

#[test]
fn filtering_markers_keeps_gaps() {
    let n = 200;
    let mut m = MarkerData::empty(vec!["A".into()], 100.0, 0.0, n);
    for f in 0..n {
        if !(90..95).contains(&f) {
            m.frames[f][0] = Some(Vec3::new((f as f64 * 0.05).sin(), 1.0, 0.0));
        }
    }
    let y = lowpass_markers(&m, 6.0).unwrap();
    assert!(y.frames[90..95].iter().all(|fr| fr[0].is_none()));
    assert!((y.frames[50][0].unwrap() - m.frames[50][0].unwrap()).norm() < 1e-3);
    assert!((y.frames[120][0].unwrap().y - 1.0).abs() < 1e-12);
}
