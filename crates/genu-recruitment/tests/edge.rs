//! Shapes at the edges: every equation free, no free columns, invalid data.

use genu_recruitment::{
    FastOptions, FastSolver, Method, Problem, RecruitError, Recruiter, ReferenceOptions,
    ReferenceSolver, Status,
};
use nalgebra::{DMatrix, DVector};

#[test]
fn all_equations_taken_by_free_columns() {
    // D = I: the free variables balance everything and no muscle is needed.
    let c = DMatrix::from_fn(3, 4, |r, c| 0.01 * (r as f64 + 1.0) * (c as f64 - 1.5));
    let r = DVector::from_vec(vec![5.0, -2.0, 1.0]);
    let problem = Problem::new(
        c,
        DMatrix::identity(3, 3),
        r.clone(),
        DVector::from_element(4, 500.0),
        DVector::from_element(4, 1e-4),
    )
    .unwrap();
    for s in [
        FastSolver::default().solve(&problem).unwrap(),
        ReferenceSolver::default().solve(&problem).unwrap(),
    ] {
        assert_eq!(s.status, Status::Solved);
        assert!(s.forces.amax() <= 1e-6, "{:?}", s.forces);
        assert!((&s.free - &r).amax() <= 1e-6, "{:?}", s.free);
    }
}

#[test]
fn invalid_problems_are_errors_naming_the_element() {
    let ok = || {
        Problem::new(
            DMatrix::from_element(2, 3, 0.05),
            DMatrix::zeros(2, 0),
            DVector::from_element(2, 1.0),
            DVector::from_element(3, 100.0),
            DVector::from_element(3, 1e-4),
        )
        .unwrap()
    };
    let mut p = ok();
    p.strength[1] = 0.0;
    assert_eq!(
        FastSolver::default().solve(&p).unwrap_err(),
        RecruitError::Strength {
            index: 1,
            value: 0.0
        }
    );
    let mut p = ok();
    p.volume[2] = -1.0;
    assert_eq!(
        ReferenceSolver::default().solve(&p).unwrap_err(),
        RecruitError::Volume {
            index: 2,
            value: -1.0
        }
    );
    let mut p = ok();
    p.c[(1, 2)] = f64::NAN;
    assert_eq!(
        p.validate().unwrap_err(),
        RecruitError::NonFinite {
            what: "C",
            row: 1,
            col: 2
        }
    );
    assert_eq!(ok().with_power(6.0).unwrap_err(), RecruitError::Power(6.0));
    let mut p = ok();
    p.r = DVector::from_element(3, 1.0);
    assert!(matches!(
        p.validate(),
        Err(RecruitError::Dimension { what: "r", .. })
    ));
}

#[test]
fn iteration_limit_is_reported_not_hidden() {
    // Without the fallback, a Newton budget of one step ends in
    // MaxIterations with the last iterate; with it, the reference solves.
    let c = DMatrix::from_fn(3, 6, |r, c| 0.02 * ((r * 7 + c * 3) % 5) as f64 + 0.01);
    let r = DVector::from_vec(vec![20.0, 15.0, 30.0]);
    let problem = Problem::new(
        c,
        DMatrix::zeros(3, 0),
        r,
        DVector::from_element(6, 1000.0),
        DVector::from_element(6, 1e-4),
    )
    .unwrap();
    let tight = FastOptions {
        max_iter: 1,
        fallback: false,
        warm_start: false,
        ..FastOptions::default()
    };
    let s = FastSolver::new(tight).solve(&problem).unwrap();
    assert_eq!(
        (s.status, s.method),
        (Status::MaxIterations, Method::DualNewton)
    );
    assert!(s.forces.iter().all(|f| f.is_finite()) && s.kkt.primal > 1e-8);
    let s = FastSolver::new(FastOptions {
        fallback: true,
        ..tight
    })
    .solve(&problem)
    .unwrap();
    assert_eq!((s.status, s.method), (Status::Solved, Method::Clarabel));
    let s = FastSolver::default().solve(&problem).unwrap();
    assert_eq!((s.status, s.method), (Status::Solved, Method::DualNewton));
}

/// A bad option is an error naming the field and its value, from either
/// solver, before any work; the defaults are valid.
#[test]
fn bad_options_are_errors_naming_the_field() {
    assert!(FastOptions::default().validate().is_ok());
    assert!(ReferenceOptions::default().validate().is_ok());
    let problem = Problem::new(
        DMatrix::from_element(1, 2, 1.0),
        DMatrix::zeros(1, 0),
        DVector::from_element(1, 10.0),
        DVector::from_element(2, 1000.0),
        DVector::from_element(2, 1e-4),
    )
    .unwrap();
    for (options, field, value) in [
        (
            FastOptions {
                tol: f64::NAN,
                ..FastOptions::default()
            },
            "tol",
            "NaN",
        ),
        (
            FastOptions {
                tol: -1e-12,
                ..FastOptions::default()
            },
            "tol",
            "-0.000000000001",
        ),
        (
            FastOptions {
                max_iter: 0,
                ..FastOptions::default()
            },
            "max_iter",
            "0",
        ),
    ] {
        let e = FastSolver::new(options)
            .solve(&problem)
            .unwrap_err()
            .to_string();
        assert!(e.contains(field) && e.contains(value), "{e}");
    }
    for (options, field) in [
        (
            ReferenceOptions {
                tol: 0.0,
                ..ReferenceOptions::default()
            },
            "tol",
        ),
        (
            ReferenceOptions {
                max_iter: 0,
                ..ReferenceOptions::default()
            },
            "max_iter",
        ),
    ] {
        let e = ReferenceSolver::new(options)
            .solve(&problem)
            .unwrap_err()
            .to_string();
        assert!(e.contains(&format!("option {field} = ")), "{e}");
    }
}
