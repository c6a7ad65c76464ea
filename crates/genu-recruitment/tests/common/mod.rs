//! Random recruitment problems shaped like the knee model, shared by the
//! tests and the benchmarks.
#![allow(dead_code)]

use genu_recruitment::Problem;
use nalgebra::{DMatrix, DVector};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Specific tension (N/m^2) for the volume weights V = F_max l_opt / sigma.
const SIGMA: f64 = 2.7e5;

pub fn rng(seed: u64) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(seed)
}

/// A feasible problem: n muscles, m equations, k free columns; moment arms
/// within +-0.1 m (each muscle crosses about 60 % of the equations),
/// strengths 100-5000 N, r made from activations in [0, `max_activation`]
/// (a quarter of them zero) and free values of +-100, so it is feasible by
/// construction.
pub fn random_problem(
    rng: &mut ChaCha8Rng,
    n: usize,
    m: usize,
    k: usize,
    max_activation: f64,
) -> Problem {
    let mut c = DMatrix::zeros(m, n);
    for i in 0..n {
        for row in 0..m {
            if rng.random::<f64>() < 0.6 {
                c[(row, i)] = rng.random_range(-0.1..0.1);
            }
        }
    }
    let mut d = DMatrix::zeros(m, k);
    for j in 0..k {
        if rng.random::<bool>() {
            // A residual or reaction along one generalised coordinate.
            d[(rng.random_range(0..m), j)] = 1.0;
        } else {
            for row in 0..m {
                d[(row, j)] = rng.random_range(-1.0..1.0);
            }
        }
    }
    let strength = DVector::from_fn(n, |_, _| rng.random_range(100.0..5000.0));
    let volume = DVector::from_fn(n, |i, _| strength[i] * rng.random_range(0.05..0.3) / SIGMA);
    let a = DVector::from_fn(n, |_, _| {
        if rng.random::<f64>() < 0.25 {
            0.0
        } else {
            rng.random_range(0.0..max_activation)
        }
    });
    let w = DVector::from_fn(k, |_, _| rng.random_range(-100.0..100.0));
    let r = &c * a.component_mul(&strength) + &d * w;
    Problem::new(c, d, r, strength, volume).expect("generated problem is valid")
}

/// The model-sized problem of the benchmarks: 44 muscles, 12 equations,
/// 6 free columns (pelvis residuals).
pub fn model_sized(seed: u64) -> Problem {
    let mut g = rng(seed);
    random_problem(&mut g, 44, 12, 6, 0.5)
}

/// Activation below which a muscle is at the lower bound to working
/// precision: its gradient p V a^(p-1) is then below 1e-12 of the gradient
/// p V at full activation, which is the size of the rounding error of
/// c_i^T lambda (a sum of terms of that size, amplified by the
/// conditioning of the reduced Hessian). Since a = (g / (p V))^(1/(p-1)),
/// the force of such a muscle is fixed only to N a0: 5e-3 N for p = 3 and
/// N = 5000 N. Two solvers at the rounding floor (KKT ~1e-17) were seen to
/// differ there, one putting 1e-7 activation where the other puts 0.
pub fn numerical_zero(p: f64) -> f64 {
    1e-12_f64.powf(1.0 / (p - 1.0))
}

/// Largest force difference over the muscles that are not numerically zero
/// in both solutions, and how many were numerically zero in both but differ
/// by more than 1e-4 N.
pub fn force_difference(
    problem: &Problem,
    a: &genu_recruitment::Solution,
    b: &genu_recruitment::Solution,
) -> (f64, usize) {
    let a0 = numerical_zero(problem.power);
    let mut worst: f64 = 0.0;
    let mut zeros = 0;
    for i in 0..problem.muscles() {
        let df = (a.forces[i] - b.forces[i]).abs();
        if a.activations[i] <= a0 && b.activations[i] <= a0 {
            if df > 1e-4 {
                zeros += 1;
            }
        } else {
            worst = worst.max(df);
        }
    }
    (worst, zeros)
}
