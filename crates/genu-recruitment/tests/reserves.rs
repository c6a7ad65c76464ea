//! Reserve actuators as genu-muscle writes them: a pair of "muscles" (+e, -e)
//! of strength S = F + |r_j| + sum_i |C_ji| N_i and volume V (S / F)^p on an
//! equation, 1e10 times a muscle's volume and more for F = 1. Both solvers
//! must reach the same criterion on such problems, or say they did not.

mod common;

use genu_recruitment::{FastSolver, Problem, Recruiter, ReferenceSolver, Status};
use nalgebra::{DMatrix, DVector};
use rand::RngExt;

/// `base` with a reserve pair of optimal force `force` on each of the first
/// `rows` equations, priced like a muscle of mean volume; r is raised on
/// those rows so that the reserves carry load.
fn with_reserves(base: Problem, rows: usize, force: f64, rng: &mut impl rand::Rng) -> Problem {
    let (m, n) = (base.equations(), base.muscles());
    let p = base.power;
    let v_mean = base.volume.mean();
    let mut r = base.r.clone();
    for row in 0..rows {
        r[row] += rng.random_range(-5.0..5.0) * force;
    }
    let mut c = DMatrix::zeros(m, n + 2 * rows);
    c.columns_mut(0, n).copy_from(&base.c);
    let mut strength = DVector::zeros(n + 2 * rows);
    let mut volume = DVector::zeros(n + 2 * rows);
    strength.rows_mut(0, n).copy_from(&base.strength);
    volume.rows_mut(0, n).copy_from(&base.volume);
    for row in 0..rows {
        let reach: f64 = (0..n)
            .map(|i| base.c[(row, i)].abs() * base.strength[i])
            .sum();
        let (s, v) = genu_recruitment::reserve_columns(force, v_mean, r[row].abs() + reach, p);
        for (sign, col) in [(1.0, n + 2 * row), (-1.0, n + 2 * row + 1)] {
            c[(row, col)] = sign;
            strength[col] = s;
            volume[col] = v;
        }
    }
    Problem::new(c, base.d, r, strength, volume)
        .and_then(|pr| pr.with_power(p))
        .expect("problem with reserves is valid")
}

/// 200 random model-shaped problems (44 muscles, 12 to 24 equations, up to 6
/// free columns) with 7 reserves of 1 N m: the criteria agree within 1e-6
/// (relative) on at least 99 % of them and every disagreement is flagged by
/// a status other than Solved. Before the solvers measured cost in the median
/// volume instead of the largest (a reserve's), Clarabel missed the fast
/// optimum by up to 1e4 times on such problems, reporting Solved.
#[test]
fn fast_and_clarabel_agree_with_reserves() {
    let mut g = common::rng(20261222);
    let cases = 200;
    let (mut agree, mut worst) = (0, 0.0_f64);
    for case in 0..cases {
        let m = g.random_range(12..=24);
        let k = g.random_range(0..=6);
        let amax = g.random_range(0.1..0.6);
        let base = common::random_problem(&mut g, 44, m, k, amax);
        let problem = with_reserves(base, 7, 1.0, &mut g);
        // New solvers: a cold start every time.
        let fs = FastSolver::default().solve(&problem).unwrap();
        let rs = ReferenceSolver::default().solve(&problem).unwrap();
        assert_eq!(fs.status, Status::Solved, "case {case}");
        let gap = (rs.objective - fs.objective).abs() / fs.objective;
        if gap <= 1e-6 {
            agree += 1;
        } else {
            assert_ne!(
                rs.status,
                Status::Solved,
                "case {case} (m {m}, k {k}): Clarabel {} vs fast {} (rel {gap:e}) reported Solved",
                rs.objective,
                fs.objective
            );
        }
        if rs.status == Status::Solved {
            worst = worst.max(gap);
        }
    }
    println!("{agree} of {cases} within 1e-6, worst gap of a Solved reference {worst:e}");
    assert!(
        agree * 100 >= cases * 99,
        "only {agree} of {cases} problems agree within 1e-6"
    );
}
