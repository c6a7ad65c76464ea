//! Acceptance 1, closed forms: one equation sum c_i f_i = r.
//!
//! Stationarity p V_i f_i^(p-1) / N_i^p = lambda c_i gives, for c_i > 0 and
//! no bound active, f_i = kappa w_i with w_i = (c_i N_i^p / V_i)^(1/(p-1))
//! and kappa fixed by the equation: kappa = r / sum c_i w_i; muscles with
//! c_i <= 0 stay at zero. With upper bounds, f_i = min(N_i, kappa w_i) and
//! sum c_i min(N_i, kappa w_i) = r is piecewise linear and increasing in
//! kappa, solved exactly on its segment between breakpoints N_i / w_i.

mod common;

use genu_recruitment::{FastSolver, Method, Problem, Recruiter, ReferenceSolver, Solution, Status};
use nalgebra::{DMatrix, DVector};
use rand::RngExt;

/// Agreement with the closed form: 1e-8 N, about 1e-12 of the largest
/// strength (both solvers stop at the rounding floor of their residuals).
const TOL: f64 = 1e-8;

/// Closed-form forces of one equation with upper bounds.
fn water_filling(c: &[f64], n: &[f64], v: &[f64], p: f64, r: f64) -> Vec<f64> {
    let w: Vec<f64> = (0..c.len())
        .map(|i| {
            if c[i] > 0.0 {
                (c[i] * n[i].powf(p) / v[i]).powf(1.0 / (p - 1.0))
            } else {
                0.0
            }
        })
        .collect();
    let mut breaks: Vec<(f64, usize)> = (0..c.len())
        .filter(|&i| c[i] > 0.0)
        .map(|i| (n[i] / w[i], i))
        .collect();
    breaks.sort_by(|a, b| a.0.total_cmp(&b.0));
    // Walk the segments: saturated muscles contribute c N, the rest c kappa w.
    let mut sat = 0.0;
    let mut slope: f64 = breaks.iter().map(|&(_, i)| c[i] * w[i]).sum();
    let mut kappa = r / slope;
    for &(kb, i) in &breaks {
        if sat + slope * kb >= r {
            kappa = (r - sat) / slope;
            break;
        }
        sat += c[i] * n[i];
        slope -= c[i] * w[i];
        kappa = (r - sat) / slope;
    }
    (0..c.len())
        .map(|i| {
            if c[i] > 0.0 {
                (kappa * w[i]).min(n[i])
            } else {
                0.0
            }
        })
        .collect()
}

fn one_equation(seed: u64, p: f64, fraction: f64) -> (Problem, Vec<f64>) {
    let mut g = common::rng(seed);
    let n = 44;
    let c: Vec<f64> = (0..n).map(|_| g.random_range(-0.05..0.1)).collect();
    let s: Vec<f64> = (0..n).map(|_| g.random_range(100.0..5000.0)).collect();
    let v: Vec<f64> = (0..n)
        .map(|i| s[i] * g.random_range(0.05..0.3) / 2.7e5)
        .collect();
    let capacity: f64 = (0..n).filter(|&i| c[i] > 0.0).map(|i| c[i] * s[i]).sum();
    let r = fraction * capacity;
    let problem = Problem::new(
        DMatrix::from_row_slice(1, n, &c),
        DMatrix::zeros(1, 0),
        DVector::from_element(1, r),
        DVector::from_vec(s.clone()),
        DVector::from_vec(v.clone()),
    )
    .unwrap()
    .with_power(p)
    .unwrap();
    let f = water_filling(&c, &s, &v, p, r);
    (problem, f)
}

fn check(problem: &Problem, expected: &[f64], tol: f64, what: &str) {
    let mut solvers: [(&str, Box<dyn Recruiter>); 2] = [
        ("fast", Box::new(FastSolver::default())),
        ("clarabel", Box::new(ReferenceSolver::default())),
    ];
    for (name, solver) in solvers.iter_mut() {
        let s: Solution = solver.solve(problem).unwrap();
        assert_eq!(s.status, Status::Solved, "{what} {name}");
        let expected_method = if *name == "fast" {
            Method::DualNewton
        } else {
            Method::Clarabel
        };
        assert_eq!(s.method, expected_method, "{what} {name}: fell back");
        for (i, &e) in expected.iter().enumerate() {
            assert!(
                (s.forces[i] - e).abs() <= tol,
                "{what} {name}: muscle {i} {} N vs closed form {} N",
                s.forces[i],
                e
            );
        }
    }
}

#[test]
fn single_equation_no_bound_active() {
    for (seed, &p) in [2.0, 3.0, 4.0, 5.0, 2.5].iter().enumerate() {
        let (problem, f) = one_equation(seed as u64, p, 0.02);
        let saturated = f
            .iter()
            .zip(problem.strength.iter())
            .filter(|(f, n)| **f >= **n)
            .count();
        assert_eq!(saturated, 0, "the case must have no bound active");
        assert!(f.iter().filter(|&&x| x > 0.0).count() > 20);
        check(&problem, &f, TOL, &format!("p {p}"));
    }
}

#[test]
fn single_equation_with_upper_bounds_active() {
    for (seed, &p) in [2.0, 3.0, 4.0, 5.0].iter().enumerate() {
        let (problem, f) = one_equation(10 + seed as u64, p, 0.9);
        let saturated = f
            .iter()
            .zip(problem.strength.iter())
            .filter(|(f, n)| **f >= **n)
            .count();
        assert!(saturated >= 2, "p {p}: only {saturated} saturated muscles");
        check(&problem, &f, TOL, &format!("p {p} bounded"));
    }
}

#[test]
fn free_columns_reduce_to_one_equation() {
    // Two equations; a free column [1, 1] leaves only row 1 - row 2 for the
    // muscles, whose closed form is the one-equation solution with
    // c = c_1 - c_2 and r = r_1 - r_2. A second, dependent free column
    // [2, 2] must change nothing.
    let (single, f) = one_equation(42, 3.0, 0.5);
    let n = single.muscles();
    let mut g = common::rng(43);
    let c2: Vec<f64> = (0..n).map(|_| g.random_range(-0.1..0.1)).collect();
    let mut c = DMatrix::zeros(2, n);
    for i in 0..n {
        c[(0, i)] = single.c[(0, i)] + c2[i];
        c[(1, i)] = c2[i];
    }
    let r2 = 37.0;
    let r = DVector::from_vec(vec![single.r[0] + r2, r2]);
    for d in [
        DMatrix::from_row_slice(2, 1, &[1.0, 1.0]),
        DMatrix::from_row_slice(2, 2, &[1.0, 2.0, 1.0, 2.0]),
    ] {
        let problem = Problem::new(
            c.clone(),
            d.clone(),
            r.clone(),
            single.strength.clone(),
            single.volume.clone(),
        )
        .unwrap();
        check(&problem, &f, TOL, &format!("free columns {}", d.ncols()));
        // The free value closes row 2: w (sum of the columns' entries) = r2 - c2^T f.
        let s = FastSolver::default().solve(&problem).unwrap();
        let w_total: f64 = (0..d.ncols()).map(|j| d[(1, j)] * s.free[j]).sum();
        let c2f: f64 = (0..n).map(|i| c2[i] * f[i]).sum();
        assert!(
            (w_total - (r2 - c2f)).abs() <= 1e-9,
            "{w_total} vs {}",
            r2 - c2f
        );
    }
}
