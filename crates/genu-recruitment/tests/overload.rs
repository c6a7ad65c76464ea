//! Acceptance 2: overload is detected, flagged and solved by min/max, with
//! the equations met within 1e-8.

mod common;

use genu_recruitment::{
    solve_min_max, FastSolver, Method, Problem, Recruiter, ReferenceOptions, ReferenceSolver,
    Solution, Status,
};
use nalgebra::{DMatrix, DVector};
use rand::RngExt;

fn both(problem: &Problem) -> [(&'static str, Solution); 2] {
    [
        ("fast", FastSolver::default().solve(problem).unwrap()),
        (
            "clarabel",
            ReferenceSolver::default().solve(problem).unwrap(),
        ),
    ]
}

#[test]
fn single_equation_overload_matches_min_max_closed_form() {
    // sum c_i f_i = r beyond the capacity sum_{c_i > 0} c_i N_i: min/max
    // puts every muscle with c_i > 0 at the same activation
    // beta = r / capacity (any lower one would raise another above beta) and
    // the others at zero.
    let mut g = common::rng(5);
    let n = 44;
    let c: Vec<f64> = (0..n).map(|_| g.random_range(-0.05..0.1)).collect();
    let s: Vec<f64> = (0..n).map(|_| g.random_range(100.0..5000.0)).collect();
    let v: Vec<f64> = (0..n).map(|i| s[i] * 0.1 / 2.7e5).collect();
    let capacity: f64 = (0..n).filter(|&i| c[i] > 0.0).map(|i| c[i] * s[i]).sum();
    let r = 1.3 * capacity;
    let problem = Problem::new(
        DMatrix::from_row_slice(1, n, &c),
        DMatrix::zeros(1, 0),
        DVector::from_element(1, r),
        DVector::from_vec(s.clone()),
        DVector::from_vec(v),
    )
    .unwrap();
    for (name, sol) in both(&problem) {
        assert_eq!(sol.status, Status::Overloaded, "{name}");
        assert_eq!(sol.method, Method::MinMax, "{name}");
        assert!(
            (sol.max_activation - 1.3).abs() <= 1e-9,
            "{name}: beta {}",
            sol.max_activation
        );
        assert!(
            sol.kkt.primal <= 1e-8,
            "{name}: |C f - r| = {:e}",
            sol.kkt.primal
        );
        for i in 0..n {
            let expected = if c[i] > 0.0 { 1.3 * s[i] } else { 0.0 };
            // Clarabel solves the LP to a gap of 1e-10 in beta. One muscle
            // may sit below beta by delta only if the others rise by about
            // delta / (number of them), so each activation is fixed to about
            // n 1e-10.
            let tol = n as f64 * 1e-10 * s[i];
            assert!(
                (sol.forces[i] - expected).abs() <= tol,
                "{name} muscle {i}: {} vs {expected}",
                sol.forces[i]
            );
        }
    }
}

#[test]
fn random_overloaded_problems_are_flagged_and_balanced() {
    // min/max is positively homogeneous in r: beta(s r) = s beta(r). Scaling
    // a feasible r by 1.5 / beta(r) gives a problem whose min/max optimum is
    // exactly 1.5, so it is overloaded by construction; scaling by
    // 0.97 / beta(r) gives a nearly saturated problem that still fits.
    let mut g = common::rng(11);
    for case in 0..40 {
        let m = g.random_range(6..=30);
        let k = g.random_range(0..=6.min(m / 2));
        let base = common::random_problem(&mut g, 44, m, k, 0.6);
        let mut mm = Solution::default();
        solve_min_max(&base, &ReferenceOptions::default(), &mut mm).unwrap();
        let beta0 = mm.max_activation;
        assert!(beta0 > 0.0 && beta0 <= 1.0, "case {case}: beta {beta0}");

        // Just over (where the dual ascent is slowest to prove it) and well over.
        for beta in [1.001, 1.01, 1.5] {
            let mut over = base.clone();
            over.r *= beta / beta0;
            for (name, sol) in both(&over) {
                assert_eq!(
                    sol.status,
                    Status::Overloaded,
                    "case {case} {name} beta {beta}"
                );
                assert!(
                    (sol.max_activation - beta).abs() <= 1e-6,
                    "case {case} {name}: beta {} instead of {beta}",
                    sol.max_activation
                );
                assert!(
                    sol.kkt.primal <= 1e-8,
                    "case {case} {name}: |C f + D w - r| = {:e}",
                    sol.kkt.primal
                );
                assert!(
                    sol.forces.iter().all(|&f| f >= 0.0),
                    "case {case} {name}: negative force"
                );
            }
        }

        for fraction in [0.97, 0.999] {
            let mut tight = base.clone();
            tight.r *= fraction / beta0;
            let [(_, fs), (_, rs)] = both(&tight);
            assert_eq!(
                (fs.status, rs.status),
                (Status::Solved, Status::Solved),
                "case {case} at {fraction} of saturation"
            );
            let (df, _) = common::force_difference(&tight, &fs, &rs);
            assert!(
                df <= 1e-4,
                "case {case} at {fraction}: forces differ by {df:e} N"
            );
            assert!(
                fs.kkt.max() <= 1e-8,
                "case {case} at {fraction}: {:?}",
                fs.kkt
            );
        }
    }
}

#[test]
fn unbalanceable_problems_are_infeasible() {
    // All moment arms positive but r negative: no nonnegative forces balance it.
    let n = 5;
    let p1 = Problem::new(
        DMatrix::from_element(1, n, 0.05),
        DMatrix::zeros(1, 0),
        DVector::from_element(1, -10.0),
        DVector::from_element(n, 1000.0),
        DVector::from_element(n, 1e-4),
    )
    .unwrap();
    // A row that no muscle and no free column spans, with a load on it.
    let mut c = DMatrix::from_element(2, n, 0.05);
    c.row_mut(1).fill(0.0);
    let p2 = Problem::new(
        c,
        DMatrix::zeros(2, 0),
        DVector::from_vec(vec![10.0, 3.0]),
        DVector::from_element(n, 1000.0),
        DVector::from_element(n, 1e-4),
    )
    .unwrap();
    for (what, problem) in [("negative load", &p1), ("unspanned row", &p2)] {
        for (name, sol) in both(problem) {
            assert_eq!(sol.status, Status::Infeasible, "{what} {name}");
            assert!(
                sol.forces.iter().all(|f| f.is_nan()),
                "{what} {name}: forces must not look valid"
            );
        }
    }
}

#[test]
fn fast_solver_at_the_edge_of_saturation_for_every_power() {
    // beta(r) = 1.0005, 1.02 (overloaded) and 0.9995 (fits, nearly every
    // muscle close to its bound) at p = 2..5, the fast solver alone.
    let mut g = common::rng(99);
    for case in 0..100 {
        let p = [2.0, 3.0, 4.0, 5.0][case % 4];
        let m = g.random_range(6..=30);
        let k = g.random_range(0..=6.min(m / 2));
        let base = common::random_problem(&mut g, 44, m, k, 0.6)
            .with_power(p)
            .unwrap();
        let mut mm = Solution::default();
        solve_min_max(&base, &ReferenceOptions::default(), &mut mm).unwrap();
        for beta in [1.0005, 1.02, 0.9995] {
            let mut q = base.clone();
            q.r *= beta / mm.max_activation;
            let s = FastSolver::default().solve(&q).unwrap();
            let what = format!(
                "case {case} p {p} beta {beta}: {:?} {:?} {:?}",
                s.status, s.method, s.kkt
            );
            assert!(s.kkt.primal <= 1e-8, "{what}");
            if beta > 1.0 {
                assert_eq!(s.status, Status::Overloaded, "{what}");
                assert!(
                    (s.max_activation - beta).abs() <= 1e-6,
                    "{what}: beta {}",
                    s.max_activation
                );
            } else {
                assert_eq!(
                    (s.status, s.method),
                    (Status::Solved, Method::DualNewton),
                    "{what}"
                );
                assert!(s.kkt.max() <= 1e-8, "{what}");
            }
        }
    }
}
