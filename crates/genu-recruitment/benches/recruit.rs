//! Acceptance 5: the fast solver on a model-sized problem (44 muscles, 12
//! equations, 6 free columns), cold and warm, and Clarabel on the same one.

use criterion::{criterion_group, criterion_main, Criterion};
use genu_recruitment::{FastSolver, Recruiter, ReferenceSolver, Sensitivity, Solution, Status};
use std::hint::black_box;

#[path = "../tests/common/mod.rs"]
mod common;

fn bench(c: &mut Criterion) {
    let problem = common::model_sized(1);
    // The next frame: loads and moment arms changed by about 1 %.
    let mut next = problem.clone();
    next.r *= 1.01;
    next.c *= 0.995;
    let mut out = Solution::default();
    let mut fast = FastSolver::default();
    fast.solve_into(&problem, &mut out).unwrap();
    assert_eq!(out.status, Status::Solved);
    println!(
        "cold start: {} Newton steps, active muscles {}",
        out.iterations,
        out.activations.iter().filter(|&&a| a > 0.0).count()
    );

    c.bench_function("fast cold (44 muscles, 12 equations, 6 free)", |b| {
        b.iter(|| {
            fast.reset();
            fast.solve_into(black_box(&problem), &mut out).unwrap();
        })
    });
    let lambda = {
        fast.reset();
        fast.solve(&problem).unwrap().multipliers
    };
    fast.set_warm_start(lambda.as_slice());
    fast.solve_into(&next, &mut out).unwrap();
    println!(
        "warm start from the previous frame: {} Newton steps",
        out.iterations
    );
    c.bench_function("fast warm from the previous frame", |b| {
        b.iter(|| {
            fast.set_warm_start(lambda.as_slice());
            fast.solve_into(black_box(&next), &mut out).unwrap();
        })
    });
    let mut reference = ReferenceSolver::default();
    c.bench_function("clarabel power cones (same problem)", |b| {
        b.iter(|| reference.solve_into(black_box(&problem), &mut out).unwrap())
    });
    fast.reset();
    let s = fast.solve(&problem).unwrap();
    c.bench_function("sensitivity: factor + d/dr", |b| {
        b.iter(|| Sensitivity::new(black_box(&problem), &s).unwrap().wrt_rhs())
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
