//! Cost of the three mechanisms' main computations.

use criterion::{criterion_group, criterion_main, Criterion};
use genu_mechanisms::{data, four_bar, six_dof, spatial};
use std::hint::black_box;

fn benches(c: &mut Criterion) {
    let fb = four_bar::FourBar::default();
    c.bench_function("four_bar_assemble_and_davies", |b| {
        b.iter(|| {
            let p = fb.assemble(black_box(0.7)).unwrap();
            four_bar::statics_davies(&p, 66.0).unwrap()
        })
    });
    c.bench_function("four_bar_elastic", |b| {
        b.iter(|| four_bar::elastic(&fb, black_box(0.7), 110.0, 1e-9).unwrap())
    });
    let pts = data::points().unwrap();
    let m = spatial::Mechanism::new(pts, None).unwrap();
    c.bench_function("spatial_path_0_90_by_1deg", |b| {
        b.iter(|| m.path(black_box(90.0), 1.0).unwrap())
    });
    let (path, frame) = six_dof::default_path(pts, 150.0).unwrap();
    let att = six_dof::attachments(&pts);
    c.bench_function("six_dof_moment_arms", |b| {
        b.iter(|| six_dof::lengths_and_moment_arms(&path, &frame, &att, black_box(1.0)).unwrap())
    });
}

criterion_group!(mech, benches);
criterion_main!(mech);
