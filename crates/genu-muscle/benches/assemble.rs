//! Assembling one frame's recruitment problem of model size
//! (44 muscles; the equations of the coordinates they span), and solving it
//! with the fast solver.

use criterion::{criterion_group, criterion_main, Criterion};
use genu_muscle::{assemble, layout_with_held, FrameInput};
use genu_recruitment::{FastSolver, Recruiter};
use nalgebra::DMatrix;

fn bench(c: &mut Criterion) {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models/lenhart2015");
    let model = genu_model::format::load(&dir).expect("model");
    let (nc, nm) = (model.coordinates.len(), model.muscles.len());
    let layout = layout_with_held(&model, &[], &[], Vec::new());
    // Moment arms of a few centimetres on every spanned coordinate.
    let mut ma = DMatrix::zeros(nc, nm);
    for m in 0..nm {
        for c in genu_muscle::spanned_coordinates(&model, m) {
            ma[(c, m)] = 0.03 * (((m * 7 + c * 3) % 11) as f64 / 5.0 - 1.0);
        }
    }
    let strength: Vec<f64> = model
        .muscles
        .iter()
        .map(|m| m.max_isometric_force)
        .collect();
    // Generalised forces that 20 % of every muscle's strength balances: feasible.
    let f0 = nalgebra::DVector::from_iterator(nm, strength.iter().map(|s| 0.2 * s));
    let tau: Vec<f64> = (&ma * f0).iter().copied().collect();
    let volume: Vec<f64> = model.muscles.iter().map(genu_muscle::volume).collect();
    let input = FrameInput {
        moment_arms: &ma,
        generalised_forces: &tau,
        applied: &[],
        strength: &strength,
        passive: &[],
        volume: &volume,
        coupling_slopes: &[],
    };
    c.bench_function("assemble_frame", |b| {
        b.iter(|| {
            assemble(&model, &layout, &input, 3.0)
                .map(|p| p.r[0])
                .unwrap_or(0.0)
        })
    });
    let problem = assemble(&model, &layout, &input, 3.0).expect("problem");
    let mut solver = FastSolver::default();
    let first = solver.solve(&problem).expect("solve");
    assert_eq!(first.status, genu_recruitment::Status::Solved);
    c.bench_function("solve_frame_fast", |b| {
        b.iter(|| solver.solve(&problem).map(|s| s.objective).unwrap_or(0.0))
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
