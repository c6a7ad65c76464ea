//! COMAK's criterion (squared activations weighted by the muscles'
//! volumes normalised by the largest, reserve actuators weight 1 and
//! priced by their optimal force) against its closed form on one
//! equation: with b = (c_1 N_1, c_2 N_2, F), weights w and no bound
//! active, stationarity 2 w_i a_i = lambda b_i and the equation
//! sum b_i a_i = r give a_i = (b_i / w_i) r / sum_j (b_j^2 / w_j) (the
//! reserve's activation a_r = g / F).

use genu_recruitment::{reserve_columns, Criterion, FastSolver, Problem, Recruiter, Status};
use nalgebra::{DMatrix, DVector};

/// Two muscles (moment arms 4 and 2 cm, strengths 1000 and 500 N, volumes
/// that differ fourfold) and a reserve of 1 N m on one equation, r = 20 N m.
const VOLUME: [f64; 2] = [4e-4, 1e-4];

fn problem(criterion: Criterion) -> Problem {
    let (arms, strength) = ([0.04, 0.02], [1000.0, 500.0]);
    let (force, r) = (1.0, 20.0);
    let reach: f64 = arms.iter().zip(&strength).map(|(c, n)| c * n).sum();
    let p = criterion.power();
    let (s, v) = reserve_columns(force, criterion.reserve_weight(&VOLUME), r + reach, p);
    let c = DMatrix::from_row_slice(1, 4, &[arms[0], arms[1], 1.0, -1.0]);
    Problem::new(
        c,
        DMatrix::zeros(1, 0),
        DVector::from_vec(vec![r]),
        DVector::from_vec(vec![strength[0], strength[1], s, s]),
        DVector::from_vec(vec![VOLUME[0], VOLUME[1], v, v]),
    )
    .and_then(|x| x.with_power(p))
    .expect("valid problem")
}

#[test]
fn comaks_criterion_with_a_reserve_matches_the_closed_form() {
    let b = [40.0, 10.0, 1.0];
    // Normalised volumes, and the reserve's weight 1.
    let w = [1.0, 0.25, 1.0];
    let sum: f64 = b.iter().zip(&w).map(|(b, w)| b * b / w).sum();
    let expected: Vec<f64> = b.iter().zip(&w).map(|(b, w)| b / w * 20.0 / sum).collect();
    let p = problem(Criterion::Comak);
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
    // The criterion itself, on the volumes' scale: V_max sum w_i a_i^2.
    let cost: f64 = VOLUME[0] * expected.iter().zip(&w).map(|(a, w)| w * a * a).sum::<f64>();
    assert!(
        (s.objective - cost).abs() < 1e-9 * cost,
        "{} against {cost}",
        s.objective
    );
    // The volume-weighted cubic criterion shares the load otherwise: the
    // test tells the two apart.
    let cubic = FastSolver::default()
        .solve(&problem(Criterion::default()))
        .expect("solves");
    assert!((cubic.forces[0] / 1000.0 - expected[0]).abs() > 1e-3);
}

#[test]
fn criteria_name_their_power_and_reserve_weight() {
    assert_eq!(Criterion::Comak.power(), 2.0);
    assert_eq!(Criterion::Comak.reserve_weight(&[1e-4, 3e-4, 2e-4]), 3e-4);
    assert_eq!(Criterion::default().power(), 3.0);
    assert_eq!(
        Criterion::default().reserve_weight(&[1e-4, 3e-4, 2e-4]),
        2e-4
    );
    assert!(Criterion::VolumeWeighted { power: 1.5 }.validate().is_err());
    assert!(Criterion::Comak.validate().is_ok());
}
