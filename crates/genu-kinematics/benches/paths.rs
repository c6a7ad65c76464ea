//! All 120 muscle and ligament paths of the Lenhart 2015 model at one pose:
//! lengths only, and lengths with moment arms about every coordinate.
//! "cold" evaluates with fresh solver state (no warm start), as for an
//! isolated pose; "warm" re-evaluates at the same pose, as consecutive
//! frames do.

use std::path::Path;

use criterion::{criterion_group, criterion_main, Criterion};
use genu_kinematics::path::ModelPaths;
use genu_kinematics::{forward_kinematics, Poses};

fn bench(c: &mut Criterion) {
    let model = genu_model::format::load(
        &Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models/lenhart2015"),
    )
    .unwrap();
    let mut q = model.default_coordinates();
    for (name, v) in [
        ("knee_flex_r", 0.6),
        ("hip_flex_r", 0.4),
        ("ankle_flex_r", -0.1),
    ] {
        q[model.coordinate(name).unwrap()] = v;
    }
    let mut poses = Poses::new(&model);
    forward_kinematics(&model, &q, &mut poses);
    let fresh = ModelPaths::new(&model).unwrap();
    let mut paths = fresh.clone();
    c.bench_function("paths/120 lengths, warm", |b| {
        b.iter(|| paths.evaluate(&model, &q, &poses, false))
    });
    c.bench_function("paths/120 lengths + moment arms, warm", |b| {
        b.iter(|| paths.evaluate(&model, &q, &poses, true))
    });
    c.bench_function("paths/120 lengths + moment arms, cold", |b| {
        b.iter_batched_ref(
            || fresh.clone(),
            |p| p.evaluate(&model, &q, &poses, true),
            criterion::BatchSize::SmallInput,
        )
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
