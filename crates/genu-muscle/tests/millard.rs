//! OpenSim's Millard 2012 curves (genu_muscle::millard): their defining
//! points, and OpenSim's own values (tests/fixtures/opensim/millard, written
//! by scripts/opensim/millard_curves.py with the opensim Python package).

use std::path::{Path, PathBuf};

use genu_model::{GeometryPath, Muscle};
use genu_muscle::millard::Millard2012;
use genu_muscle::{strength, StrengthModel};

fn fixture(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../tests/fixtures/opensim/millard")
        .join(name)
}

fn rows(name: &str) -> Vec<Vec<String>> {
    let text = std::fs::read_to_string(fixture(name)).expect("fixture");
    text.lines()
        .skip(1)
        .filter(|l| !l.is_empty())
        .map(|l| l.split(',').map(str::to_string).collect())
        .collect()
}

fn num(s: &str) -> f64 {
    s.parse().expect("number")
}

fn close(a: f64, b: f64, tol: f64) -> bool {
    (a - b).abs() <= tol * (1.0 + b.abs())
}

#[test]
fn curves_have_their_defining_values() {
    let c = Millard2012::default();
    // Active force-length: 1 with zero slope at the optimal length, the
    // minimum value at and beyond both ends.
    let (f, s) = c.active_force_length(1.0);
    assert!(close(f, 1.0, 1e-14) && s.abs() < 1e-12, "{f} {s}");
    for l in [
        0.2,
        c.min_norm_active_fiber_length,
        c.max_norm_active_fiber_length,
        2.5,
    ] {
        let (f, s) = c.active_force_length(l);
        assert!(
            close(f, c.minimum_value, 1e-14) && s.abs() < 1e-12,
            "f_L({l}) = {f}, {s}"
        );
    }
    // The shallow ascending limb's slope between the transition and the shoulder.
    let (_, s) = c.active_force_length(0.5 * (c.transition_norm_fiber_length + 0.95));
    assert!(close(s, c.shallow_ascending_slope, 1e-12), "{s}");
    // Passive force-length: 0 up to 1 + e0, 1 at 1 + e1 with slope k_iso,
    // then the line.
    assert_eq!(c.passive_force_length(0.9), (0.0, 0.0));
    assert_eq!(c.passive_force_length(1.0).0, 0.0);
    let (f, s) = c.passive_force_length(1.7);
    assert!(close(f, 1.0, 1e-14), "{f}");
    assert!(close(s, c.stiffness_at_one_norm_force, 1e-12), "{s}");
    let (f, _) = c.passive_force_length(1.9);
    assert!(
        close(f, 1.0 + 0.2 * c.stiffness_at_one_norm_force, 1e-14),
        "{f}"
    );
    // Force-velocity: 1 at rest with the isometric slope, 0 at the
    // maximum shortening velocity and beyond, the eccentric plateau at and
    // beyond the maximum lengthening velocity.
    let (f, s) = c.force_velocity(0.0);
    assert!(
        close(f, 1.0, 1e-14) && close(s, c.isometric_slope, 1e-12),
        "{f} {s}"
    );
    assert!(c.force_velocity(-1.0).0.abs() < 1e-14);
    assert!(c.force_velocity(-3.0).0.abs() < 1e-14);
    for v in [1.0, 1.5, 10.0] {
        let (f, s) = c.force_velocity(v);
        assert!(close(f, 1.4, 1e-14) && s.abs() < 1e-12, "f_V({v}) = {f}");
    }
    // Towards the eccentric maximum the curve rises to 1.4 from below.
    assert!(c.force_velocity(0.99).0 < 1.4 && c.force_velocity(0.99).0 > 1.39);
}

#[test]
fn curves_are_continuous_smooth_and_monotone_where_they_should_be() {
    let c = Millard2012::default();
    let check = |name: &str, f: &dyn Fn(f64) -> (f64, f64), lo: f64, hi: f64, sign: f64| {
        let n = 4000;
        let mut last = f(lo);
        for k in 1..=n {
            let x = lo + (hi - lo) * k as f64 / n as f64;
            let y = f(x);
            let dx = (hi - lo) / n as f64;
            // Continuity of value and slope: the step agrees with the slopes.
            let mean = 0.5 * (y.1 + last.1);
            assert!(
                ((y.0 - last.0) - mean * dx).abs()
                    < 1e-3 * dx.max(1e-9) * (1.0 + mean.abs()) + 1e-9,
                "{name} at {x}: step {} vs {}",
                y.0 - last.0,
                mean * dx
            );
            if sign != 0.0 {
                assert!(
                    sign * (y.0 - last.0) >= -1e-15,
                    "{name} not monotone at {x}"
                );
            }
            last = y;
        }
    };
    let l0 = c.min_norm_active_fiber_length;
    let l3 = c.max_norm_active_fiber_length;
    check(
        "f_L ascending",
        &|x| c.active_force_length(x),
        l0 - 0.1,
        1.0,
        1.0,
    );
    check(
        "f_L descending",
        &|x| c.active_force_length(x),
        1.0,
        l3 + 0.1,
        -1.0,
    );
    check("f_PE", &|x| c.passive_force_length(x), 0.8, 2.0, 1.0);
    check("f_V", &|x| c.force_velocity(x), -1.5, 1.5, 1.0);
}

#[test]
fn curves_match_opensim() {
    let c = Millard2012::default();
    let damped = c.damped_muscle();
    assert_eq!(
        damped.minimum_value, 0.0,
        "OpenSim's damped model has no minimum"
    );
    let mut n = 0;
    for r in rows("curves.csv") {
        let (x, value, slope) = (num(&r[1]), num(&r[2]), num(&r[3]));
        let (f, s) = match r[0].as_str() {
            "active" => c.active_force_length(x),
            "active_min0" => damped.active_force_length(x),
            "passive" => c.passive_force_length(x),
            "velocity" => c.force_velocity(x),
            other => panic!("curve {other}"),
        };
        assert!(
            close(f, value, 1e-10),
            "{} at {x}: {f} vs OpenSim {value}",
            r[0]
        );
        assert!(
            close(s, slope, 1e-8),
            "{} slope at {x}: {s} vs OpenSim {slope}",
            r[0]
        );
        n += 1;
    }
    assert!(n > 80, "{n} rows");
}

#[test]
fn rigid_tendon_force_matches_opensim() {
    // The fixture's muscle: F_max 1000 N, l_opt 0.1 m, l_TS 0.2 m,
    // alpha_opt 0.3 rad, v_max 10 l_opt/s.
    let m = Muscle {
        name: "m".into(),
        max_isometric_force: 1000.0,
        optimal_fiber_length: 0.1,
        tendon_slack_length: 0.2,
        pennation_angle_at_optimal: 0.3,
        max_contraction_velocity: 10.0,
        path: GeometryPath {
            points: Vec::new(),
            wraps: Vec::new(),
        },
    };
    let mut n = 0;
    for r in rows("muscle.csv") {
        let v: Vec<f64> = r.iter().map(|s| num(s)).collect();
        let (l_mt, v_mt, a, force, active) = (v[0], v[1], v[2], v[3], v[4]);
        let s = strength(&m, StrengthModel::Millard2012, l_mt, v_mt);
        let total = (a * s.strength + s.passive).max(0.0);
        // Where OpenSim's fibre is clamped (at its minimum length) genu's
        // strength keeps its floor, MIN_STRENGTH_FRACTION F_max.
        let floor = if force == 0.0 {
            a * 1e-6 * 1000.0 * (1.0 + 1e-9)
        } else {
            0.0
        };
        assert!(
            (total - force).abs() < 1e-9 * (1.0 + force.abs()) + floor,
            "l_mt {l_mt} v_mt {v_mt}: {total} vs OpenSim {force}"
        );
        if force > 0.0 {
            assert!(
                (a * s.strength - active).abs() < 1e-9 * (1.0 + active),
                "active at l_mt {l_mt} v_mt {v_mt}: {} vs OpenSim {active}",
                a * s.strength
            );
            let passive = v[5] + v[6];
            assert!(
                (s.passive - passive).abs() < 1e-9 * (1.0 + passive.abs()),
                "passive at l_mt {l_mt} v_mt {v_mt}: {} vs OpenSim {passive}",
                s.passive
            );
        }
        n += 1;
    }
    assert_eq!(n, 30);
}
