//! Issue 4, acceptance 5: one equilibrium solve from the previous degree's
//! solution, and the whole 131-degree passive-flexion sweep, on the Lenhart
//! 2015 knee (full meshes, patella free, 10 N compression).

use criterion::measurement::Measurement;
use criterion::{criterion_group, criterion_main, Criterion};
use genu_passive::{sweep, PassiveKnee, SolveOptions};
use std::hint::black_box;
use std::path::PathBuf;

fn knee() -> PassiveKnee {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../models/lenhart2015");
    let model = genu_model::format::load(&dir).expect("Lenhart model");
    PassiveKnee::new(
        &model,
        |f| genu_model::format::load_mesh(&dir, f).map_err(|e| e.to_string()),
        10.0,
        true,
    )
    .expect("passive knee")
}

#[path = "../../genu-tissue/benches/support/cpu_time.rs"]
mod cpu_time;
use cpu_time::CpuTime;

fn passive(c: &mut Criterion) {
    run(c, "");
}

fn passive_cpu(c: &mut Criterion<CpuTime>) {
    run(c, ", CPU time");
}

fn run<M: Measurement + 'static>(c: &mut Criterion<M>, what: &str) {
    let k = knee();
    let opts = SolveOptions::default();
    let s = sweep::sweep(&k, 0.0, 60.0, 1.0, &opts);
    let mut ws = k.workspace();
    assert!(s.failure.is_none());
    // 60 deg from the 59 deg solution (what the sweep does without its
    // extrapolated start).
    let prev = s.poses[59].z.clone();
    let target = 60f64.to_radians();
    let e = k.solve(&mut ws, target, &prev, &opts).expect("solve");
    eprintln!(
        "60 deg from 59 deg: {} iterations, {} evaluations",
        e.iterations, e.evaluations
    );
    c.bench_function(
        &format!("equilibrium at 60 deg from the 59 deg solution{what}"),
        |b| {
            b.iter(|| {
                black_box(
                    k.solve(&mut ws, black_box(target), black_box(&prev), &opts)
                        .expect("solve"),
                )
            })
        },
    );
    let mut group = c.benchmark_group("sweep");
    group.sample_size(10);
    group.bench_function(format!("passive flexion 0-130 deg by 1 deg{what}"), |b| {
        b.iter(|| {
            let s = sweep::sweep(&k, 0.0, 130.0, 1.0, &opts);
            assert!(s.failure.is_none());
            black_box(s.poses.len())
        })
    });
    group.finish();
}

criterion_group!(benches, passive);
criterion_group! {
    name = cpu;
    config = Criterion::default().with_measurement(CpuTime);
    targets = passive_cpu
}
criterion_main!(benches, cpu);
