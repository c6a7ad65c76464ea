//! Sensitivity for FDK: implicit derivatives against central differences.

mod common;

use genu_recruitment::{
    FastOptions, FastSolver, Problem, Recruiter, Sensitivity, SensitivityError, Solution, Status,
};
use nalgebra::{DMatrix, DVector};
use rand::RngExt;

fn solver() -> FastSolver {
    FastSolver::new(FastOptions {
        warm_start: false,
        ..FastOptions::default()
    })
}

/// Unbounded muscles of a solution, as the sensitivity classifies them.
fn active_set(s: &Solution) -> Vec<bool> {
    s.activations
        .iter()
        .map(|&a| a > 1e-9 && a < 1.0 - 1e-9)
        .collect()
}

/// Solves at both ends of a central difference; None if the active set
/// changes within the step (a kink: no derivative to compare with).
fn central(
    plus: &Problem,
    minus: &Problem,
    base: &Solution,
    h: f64,
) -> Option<(DVector<f64>, DVector<f64>)> {
    let sp = solver().solve(plus).unwrap();
    let sm = solver().solve(minus).unwrap();
    assert_eq!((sp.status, sm.status), (Status::Solved, Status::Solved));
    let set = active_set(base);
    if active_set(&sp) != set || active_set(&sm) != set {
        return None;
    }
    Some((
        (&sp.forces - &sm.forces) / (2.0 * h),
        (&sp.free - &sm.free) / (2.0 * h),
    ))
}

/// Central differences have error O(h^2 f''') plus the solver's accuracy
/// over h. With h = 1e-4 of the data's scale both are near 1e-7 of the
/// derivative's scale; 1e-5 leaves room without hiding a wrong term (a
/// missing term is of the order of the derivative itself).
/// `scale` is that of the whole derivative (a column can be zero, e.g. for
/// an equation a free column takes up entirely).
fn close(what: &str, analytic: &DVector<f64>, fd: &DVector<f64>, scale: f64) {
    let scale = analytic.amax().max(fd.amax()).max(scale);
    let err = (analytic - fd).amax();
    assert!(
        err <= 1e-5 * scale,
        "{what}: analytic {analytic:?} vs finite differences {fd:?} (err {err:e}, scale {scale:e})"
    );
}

fn problems() -> Vec<Problem> {
    let mut g = common::rng(314);
    let mut out = Vec::new();
    for case in 0..12 {
        let m = g.random_range(6..=14);
        let k = if case % 3 == 0 {
            0
        } else {
            g.random_range(1..=4)
        };
        let p = [3.0, 2.0, 4.0][case % 3];
        out.push(
            common::random_problem(&mut g, 44, m, k, 0.8)
                .with_power(p)
                .unwrap(),
        );
    }
    out
}

#[test]
fn derivative_with_respect_to_r_matches_central_differences() {
    let (mut compared, mut skipped) = (0, 0);
    for (case, problem) in problems().iter().enumerate() {
        let base = solver().solve(problem).unwrap();
        assert_eq!(base.status, Status::Solved);
        let sens = Sensitivity::new(problem, &base).unwrap();
        let jac = sens.wrt_rhs();
        let h = 1e-4 * (1.0 + problem.r.amax());
        for j in 0..problem.equations() {
            let (mut plus, mut minus) = (problem.clone(), problem.clone());
            plus.r[j] += h;
            minus.r[j] -= h;
            let Some((df, dw)) = central(&plus, &minus, &base, h) else {
                skipped += 1;
                continue;
            };
            compared += 1;
            close(
                &format!("case {case} d f / d r_{j}"),
                &jac.forces.column(j).into_owned(),
                &df,
                jac.forces.amax(),
            );
            if problem.free() > 0 {
                close(
                    &format!("case {case} d w / d r_{j}"),
                    &jac.free.column(j).into_owned(),
                    &dw,
                    jac.free.amax(),
                );
            }
            // The directional form gives the same column.
            let mut e = DVector::zeros(problem.equations());
            e[j] = 1.0;
            let dir = sens.along_rhs(&e).unwrap();
            assert!(
                (&dir.forces - jac.forces.column(j)).amax() <= 1e-12 * (1.0 + dir.forces.amax())
            );
        }
    }
    println!("d/dr: {compared} columns compared, {skipped} skipped at an active-set change");
    assert!(
        compared >= 5 * skipped.max(1),
        "too few comparisons: {compared} vs {skipped} skipped"
    );
}

#[test]
fn directional_derivative_in_c_and_d_matches_central_differences() {
    let mut g = common::rng(2718);
    let (mut compared, mut skipped) = (0, 0);
    for (case, problem) in problems().iter().enumerate() {
        let base = solver().solve(problem).unwrap();
        let sens = Sensitivity::new(problem, &base).unwrap();
        let (m, n, k) = (problem.equations(), problem.muscles(), problem.free());
        // A change of moment arms of up to 1 cm where a muscle has one.
        let dc = DMatrix::from_fn(m, n, |r, c| {
            if problem.c[(r, c)] != 0.0 {
                g.random_range(-0.01..0.01)
            } else {
                0.0
            }
        });
        let dd = DMatrix::from_fn(m, k, |_, _| g.random_range(-0.1..0.1));
        for with_d in [false, true] {
            if with_d && k == 0 {
                continue;
            }
            let dir = sens.along_matrix(&dc, with_d.then_some(&dd)).unwrap();
            let h = 1e-4;
            let (mut plus, mut minus) = (problem.clone(), problem.clone());
            plus.c += &dc * h;
            minus.c -= &dc * h;
            if with_d {
                plus.d += &dd * h;
                minus.d -= &dd * h;
            }
            let Some((df, dw)) = central(&plus, &minus, &base, h) else {
                skipped += 1;
                continue;
            };
            compared += 1;
            close(
                &format!("case {case} dC (dD {with_d}): forces"),
                &dir.forces,
                &df,
                0.0,
            );
            if k > 0 {
                close(
                    &format!("case {case} dC (dD {with_d}): free"),
                    &dir.free,
                    &dw,
                    0.0,
                );
            }
        }
    }
    println!("d/dC: {compared} directions compared, {skipped} skipped at an active-set change");
    assert!(compared >= 10, "too few comparisons: {compared}");
}

#[test]
fn overloaded_solutions_have_no_derivative() {
    let problem = Problem::new(
        DMatrix::from_element(1, 3, 0.05),
        DMatrix::zeros(1, 0),
        DVector::from_element(1, 1000.0),
        DVector::from_element(3, 1000.0),
        DVector::from_element(3, 1e-4),
    )
    .unwrap();
    let s = FastSolver::default().solve(&problem).unwrap();
    assert_eq!(s.status, Status::Overloaded);
    assert_eq!(
        Sensitivity::new(&problem, &s).unwrap_err(),
        SensitivityError::NotSolved(Status::Overloaded)
    );
}

#[test]
fn reference_solutions_and_dependent_free_columns() {
    // The derivative depends only on the solution, not on which solver found
    // it; with a free column repeated (D rank-deficient) the forces' derivative
    // is unchanged and the free values' derivative is the basic one, whose
    // image D dw is the same.
    let mut g = common::rng(4242);
    let problem = common::random_problem(&mut g, 44, 12, 3, 0.7);
    let mut doubled = problem.clone();
    doubled.d = DMatrix::from_fn(12, 4, |r, c| problem.d[(r, c.min(2))]);
    let fast = solver().solve(&problem).unwrap();
    let reference = genu_recruitment::ReferenceSolver::default()
        .solve(&problem)
        .unwrap();
    let from_fast = Sensitivity::new(&problem, &fast).unwrap().wrt_rhs();
    let from_reference = Sensitivity::new(&problem, &reference).unwrap().wrt_rhs();
    let scale = from_fast.forces.amax();
    assert!((&from_fast.forces - &from_reference.forces).amax() <= 1e-6 * scale);
    let sd = solver().solve(&doubled).unwrap();
    let from_doubled = Sensitivity::new(&doubled, &sd).unwrap().wrt_rhs();
    assert!((&from_fast.forces - &from_doubled.forces).amax() <= 1e-9 * scale);
    let image = &problem.d * &from_fast.free;
    let image_doubled = &doubled.d * &from_doubled.free;
    assert!((&image - &image_doubled).amax() <= 1e-9 * (1.0 + image.amax()));
}
