//! Acceptance 1: the fast solver agrees with the Clarabel reference on
//! random model-shaped problems.

mod common;

use genu_recruitment::Problem;
use genu_recruitment::{
    FastOptions, FastSolver, Method, Recruiter, ReferenceSolver, Solution, Status,
};
use nalgebra::{DMatrix, DVector};
use rand::RngExt;

#[test]
fn fast_and_clarabel_agree_on_1000_random_problems() {
    let mut g = common::rng(20261213);
    let mut fast = FastSolver::default();
    let mut reference = ReferenceSolver::default();
    let (mut fs, mut rs) = (Solution::default(), Solution::default());
    let (mut worst_obj, mut worst_f, mut worst_kkt, mut worst_ref_kkt) =
        (0.0_f64, 0.0_f64, 0.0_f64, 0.0_f64);
    let mut newton_steps = 0;
    let mut numerically_zero = 0;
    let mut interior_phase = 0;
    for case in 0..1000 {
        let m = g.random_range(6..=30);
        let k = g.random_range(0..=6.min(m / 2));
        let amax = g.random_range(0.1..0.9);
        let p = 3.0;
        let problem = common::random_problem(&mut g, 44, m, k, amax)
            .with_power(p)
            .unwrap();
        // Cold start each time: the warm path is exercised by the benchmarks
        // and the sequence test below.
        fast.reset();
        fast.solve_into(&problem, &mut fs).unwrap();
        reference.solve_into(&problem, &mut rs).unwrap();
        assert_eq!(
            fs.status,
            Status::Solved,
            "case {case} (m {m}, k {k}, p {p}): fast {:?}",
            fs.status
        );
        assert_eq!(
            rs.status,
            Status::Solved,
            "case {case}: reference {:?}",
            rs.status
        );
        // The fast figures must be the dual Newton's own, not a fallback.
        assert_eq!(
            fs.method,
            Method::DualNewton,
            "case {case}: fast solver fell back to {:?}",
            fs.method
        );
        assert_eq!(rs.method, Method::Clarabel);
        newton_steps += fs.iterations;
        if fs.iterations > 25 {
            interior_phase += 1;
        }
        let obj = (fs.objective - rs.objective).abs() / rs.objective.abs().max(f64::MIN_POSITIVE);
        let (df, zeros) = common::force_difference(&problem, &fs, &rs);
        numerically_zero += zeros;
        worst_obj = worst_obj.max(obj);
        worst_f = worst_f.max(df);
        worst_kkt = worst_kkt.max(fs.kkt.max());
        worst_ref_kkt = worst_ref_kkt.max(rs.kkt.max());
        assert!(
            obj <= 1e-6,
            "case {case} (m {m}, k {k}, p {p}): objective {} vs {} (rel {obj:e})",
            fs.objective,
            rs.objective
        );
        assert!(
            df <= 1e-4,
            "case {case} (m {m}, k {k}, p {p}): forces differ by {df:e} N"
        );
        assert!(
            fs.kkt.max() <= 1e-8,
            "case {case} (m {m}, k {k}, p {p}): fast KKT {:?}",
            fs.kkt
        );
        assert!(
            rs.kkt.max() <= 1e-8,
            "case {case} (m {m}, k {k}, p {p}): reference KKT {:?}",
            rs.kkt
        );
        // The fast solver may not be worse than the reference.
        assert!(
            fs.objective <= rs.objective * (1.0 + 1e-9),
            "case {case}: fast objective above the reference"
        );
    }
    println!(
        "1000 problems: worst objective rel {worst_obj:e}, forces {worst_f:e} N, fast KKT {worst_kkt:e}, \
         reference KKT {worst_ref_kkt:e}, mean Newton steps {:.1}, \
         {numerically_zero} numerically-zero muscles differing by more than 1e-4 N, \
         {interior_phase} solves needed the interior-point phase",
        newton_steps as f64 / 1000.0
    );
}

#[test]
fn warm_start_along_a_smooth_sequence() {
    // Frames of a motion: r and C change a little from one to the next.
    let mut g = common::rng(7);
    let base = common::random_problem(&mut g, 44, 12, 6, 0.5);
    let mut fast = FastSolver::default();
    let mut reference = ReferenceSolver::default();
    let mut total = 0;
    for frame in 0..50 {
        let t = frame as f64 * 0.05;
        let mut problem = base.clone();
        problem.r *= 1.0 + 0.3 * t.sin();
        problem.c *= 1.0 + 0.05 * t.cos();
        let fs = fast.solve(&problem).unwrap();
        let rs = reference.solve(&problem).unwrap();
        assert_eq!(fs.status, Status::Solved);
        assert_eq!(fs.method, Method::DualNewton);
        assert!(
            common::force_difference(&problem, &fs, &rs).0 <= 1e-4,
            "frame {frame}"
        );
        assert!(fs.kkt.max() <= 1e-8, "frame {frame}: {:?}", fs.kkt);
        total += fs.iterations;
    }
    // Warm starts must pay off: a cold start takes several steps.
    println!(
        "warm sequence: {:.1} Newton steps per frame",
        total as f64 / 50.0
    );
    assert!(total <= 50 * 4, "{total} Newton steps over 50 warm frames");
}

#[test]
fn other_powers_agree() {
    let mut g = common::rng(99);
    let mut fast = FastSolver::default();
    let mut reference = ReferenceSolver::default();
    for &p in &[2.0, 2.5, 4.0, 5.0] {
        let mut zeros = 0;
        let mut worst_plain: f64 = 0.0;
        for case in 0..100 {
            let m = g.random_range(6..=30);
            let k = g.random_range(0..=6.min(m / 2));
            let amax = g.random_range(0.1..0.9);
            let problem = common::random_problem(&mut g, 44, m, k, amax)
                .with_power(p)
                .unwrap();
            fast.reset();
            let fs = fast.solve(&problem).unwrap();
            let rs = reference.solve(&problem).unwrap();
            assert_eq!(
                (fs.status, rs.status),
                (Status::Solved, Status::Solved),
                "p {p} case {case}"
            );
            assert_eq!(
                fs.method,
                Method::DualNewton,
                "p {p} case {case}: fell back"
            );
            let obj = (fs.objective - rs.objective).abs() / rs.objective;
            let (df, z) = common::force_difference(&problem, &fs, &rs);
            zeros += z;
            worst_plain = worst_plain.max(df);
            assert!(obj <= 1e-6, "p {p} case {case}: objective rel {obj:e}");
            assert!(df <= 1e-4, "p {p} case {case}: forces differ by {df:e} N");
            assert!(fs.kkt.max() <= 1e-8, "p {p} case {case}: {:?}", fs.kkt);
        }
        println!(
            "p {p}: 100 problems agree; largest force difference {worst_plain:e} N; \
             {zeros} numerically-zero muscles differ by more than 1e-4 N"
        );
    }
}

#[test]
fn mixed_row_scales_and_reserve_actuators_agree() {
    // Model rows mix forces (direction cosines, ~1) with moments (~0.05 m),
    // and reserve actuators (unit arm on one row, 5 N m, volume weight ten
    // times the largest muscle's) sit beside 5000 N muscles.
    let mut g = common::rng(77);
    let mut fast = FastSolver::default();
    let mut reference = ReferenceSolver::default();
    for case in 0..100 {
        let m = g.random_range(6..=30);
        let k = g.random_range(0..=6.min(m / 2));
        let base = common::random_problem(&mut g, 44, m, k, 0.6);
        let n = base.muscles();
        let mut c = DMatrix::zeros(m, n + m);
        c.columns_mut(0, n).copy_from(&base.c);
        for row in 0..g.random_range(0..=m / 2) {
            for i in 0..n {
                c[(row, i)] *= 10.0;
            }
        }
        for row in 0..m {
            c[(row, n + row)] = 1.0;
        }
        let a = DVector::from_fn(n, |_, _| g.random_range(0.0..0.6));
        let r = c.columns(0, n) * a.component_mul(&base.strength)
            + &base.d * DVector::from_element(k, 30.0);
        let strength = DVector::from_fn(n + m, |i, _| if i < n { base.strength[i] } else { 5.0 });
        let vmax = base.volume.max();
        let volume = DVector::from_fn(
            n + m,
            |i, _| if i < n { base.volume[i] } else { 10.0 * vmax },
        );
        let problem = Problem::new(c, base.d.clone(), r, strength, volume).unwrap();
        fast.reset();
        let fs = fast.solve(&problem).unwrap();
        let rs = reference.solve(&problem).unwrap();
        assert_eq!(
            (fs.status, fs.method, rs.status),
            (Status::Solved, Method::DualNewton, Status::Solved),
            "case {case}"
        );
        let (df, _) = common::force_difference(&problem, &fs, &rs);
        assert!(df <= 1e-4, "case {case}: forces differ by {df:e} N");
        assert!(
            (fs.objective - rs.objective).abs() <= 1e-6 * rs.objective,
            "case {case}"
        );
        assert!(fs.kkt.max() <= 1e-8, "case {case}: {:?}", fs.kkt);
    }
}

#[test]
fn dual_newton_alone_solves_2000_random_problems() {
    // With the Clarabel fallback off, the fast solver by itself (dual
    // Newton, interior-point phase, active-set finish) must solve every
    // problem to the KKT tolerance, at every power.
    let mut g = common::rng(123456);
    let mut fast = FastSolver::new(FastOptions {
        fallback: false,
        warm_start: false,
        ..FastOptions::default()
    });
    let mut steps = [0usize; 4];
    for case in 0..2000 {
        let p = [2.0, 3.0, 4.0, 5.0][case % 4];
        let m = g.random_range(6..=30);
        let k = g.random_range(0..=6.min(m / 2));
        let amax = g.random_range(0.1..0.95);
        let problem = common::random_problem(&mut g, 44, m, k, amax)
            .with_power(p)
            .unwrap();
        let s = fast.solve(&problem).unwrap();
        assert_eq!(
            s.status,
            Status::Solved,
            "case {case} p {p} m {m} k {k}: {:?} after {} steps",
            s.kkt,
            s.iterations
        );
        assert!(s.kkt.max() <= 1e-8, "case {case} p {p}: {:?}", s.kkt);
        steps[case % 4] += s.iterations;
    }
    println!(
        "mean steps at p = 2, 3, 4, 5: {:?}",
        steps.map(|s| s as f64 / 500.0)
    );
}
