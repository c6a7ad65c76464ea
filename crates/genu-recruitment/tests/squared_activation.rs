//! COMAK's criterion (sum of squared activations, every weight 1, reserve
//! actuators priced by their optimal force) against its closed form on one
//! equation: with b = (c_1 N_1, c_2 N_2, F) and no bound active,
//! stationarity 2 a_i = lambda b_i and the equation sum b_i a_i = r give
//! a_i = b_i r / |b|^2 (the reserve's activation a_r = g / F).

use genu_recruitment::{reserve_columns, Criterion, FastSolver, Problem, Recruiter, Status};
use nalgebra::{DMatrix, DVector};

/// Two muscles (moment arms 4 and 2 cm, strengths 1000 and 500 N, volumes
/// that differ fourfold) and a reserve of 1 N m on one equation, r = 20 N m.
fn problem(criterion: Criterion) -> Problem {
    let (arms, strength, volume) = ([0.04, 0.02], [1000.0, 500.0], [4e-4, 1e-4]);
    let (force, r) = (1.0, 20.0);
    let reach: f64 = arms.iter().zip(&strength).map(|(c, n)| c * n).sum();
    let p = criterion.power();
    let (s, v) = reserve_columns(force, criterion.weight(1.0), r + reach, p);
    let c = DMatrix::from_row_slice(1, 4, &[arms[0], arms[1], 1.0, -1.0]);
    let w = volume.map(|x| criterion.weight(x));
    Problem::new(
        c,
        DMatrix::zeros(1, 0),
        DVector::from_vec(vec![r]),
        DVector::from_vec(vec![strength[0], strength[1], s, s]),
        DVector::from_vec(vec![w[0], w[1], v, v]),
    )
    .and_then(|x| x.with_power(p))
    .expect("valid problem")
}

#[test]
fn squared_activations_with_a_reserve_match_the_closed_form() {
    let b = [40.0, 10.0, 1.0];
    let norm2: f64 = b.iter().map(|x| x * x).sum();
    let expected: Vec<f64> = b.iter().map(|x| x * 20.0 / norm2).collect();
    let p = problem(Criterion::SquaredActivation);
    let s = FastSolver::default().solve(&p).expect("solves");
    assert_eq!(s.status, Status::Solved);
    let a = [
        s.forces[0] / 1000.0,
        s.forces[1] / 500.0,
        (s.forces[2] - s.forces[3]) / 1.0,
    ];
    for (i, (x, e)) in a.iter().zip(&expected).enumerate() {
        assert!((x - e).abs() < 1e-9, "activation {i}: {x} against {e}");
    }
    // The criterion itself: the sum of the three squared activations.
    let cost: f64 = expected.iter().map(|x| x * x).sum();
    assert!((s.objective - cost).abs() < 1e-9 * cost, "{}", s.objective);
    // The volume-weighted cubic criterion shares the load otherwise: the
    // test tells the two apart.
    let cubic = FastSolver::default()
        .solve(&problem(Criterion::default()))
        .expect("solves");
    assert!((cubic.forces[0] / 1000.0 - expected[0]).abs() > 1e-3);
}

#[test]
fn criteria_name_their_power_and_weights() {
    assert_eq!(Criterion::SquaredActivation.power(), 2.0);
    assert_eq!(Criterion::SquaredActivation.weight(3e-4), 1.0);
    assert_eq!(Criterion::default().power(), 3.0);
    assert_eq!(Criterion::default().weight(3e-4), 3e-4);
    assert!(Criterion::VolumeWeighted { power: 1.5 }.validate().is_err());
    assert!(Criterion::SquaredActivation.validate().is_ok());
}
