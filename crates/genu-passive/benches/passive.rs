//! Issue 4, acceptance 5: one equilibrium solve from the previous degree's
//! solution, and the whole 131-degree passive-flexion sweep, on the Lenhart
//! 2015 knee (full meshes, patella free, 10 N compression).

use criterion::measurement::{Measurement, ValueFormatter};
use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use genu_passive::{sweep, PassiveKnee, SolveOptions};
use std::hint::black_box;
use std::path::PathBuf;

fn knee() -> PassiveKnee {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../models/lenhart2015");
    let model = genu_model::format::load(&dir).expect("Lenhart model");
    PassiveKnee::new(&model, |f| genu_model::format::load_mesh(&dir, f).map_err(|e| e.to_string()), 10.0, true).expect("passive knee")
}

/// CPU time of this process's threads (Linux schedstat, ns): the machine
/// is shared, and wall time also counts waiting for a core.
struct CpuTime;

fn process_cpu_ns() -> f64 {
    let Ok(tasks) = std::fs::read_dir("/proc/self/task") else {
        return f64::NAN;
    };
    tasks
        .flatten()
        .filter_map(|t| std::fs::read_to_string(t.path().join("schedstat")).ok())
        .filter_map(|s| s.split_whitespace().next()?.parse::<f64>().ok())
        .sum()
}

struct CpuFormatter;

impl ValueFormatter for CpuFormatter {
    fn scale_values(&self, typical: f64, values: &mut [f64]) -> &'static str {
        let (factor, unit) = if typical >= 1e9 { (1e-9, "s (CPU)") } else { (1e-6, "ms (CPU)") };
        values.iter_mut().for_each(|v| *v *= factor);
        unit
    }
    fn scale_throughputs(&self, _: f64, _: &Throughput, _: &mut [f64]) -> &'static str {
        "ns (CPU)"
    }
    fn scale_for_machines(&self, _: &mut [f64]) -> &'static str {
        "ns"
    }
}

impl Measurement for CpuTime {
    type Intermediate = f64;
    type Value = f64;
    fn start(&self) -> f64 {
        process_cpu_ns()
    }
    fn end(&self, start: f64) -> f64 {
        process_cpu_ns() - start
    }
    fn add(&self, a: &f64, b: &f64) -> f64 {
        a + b
    }
    fn zero(&self) -> f64 {
        0.0
    }
    fn to_f64(&self, v: &f64) -> f64 {
        *v
    }
    fn formatter(&self) -> &dyn ValueFormatter {
        &CpuFormatter
    }
}

fn passive(c: &mut Criterion) {
    run(c, "");
}

fn passive_cpu(c: &mut Criterion<CpuTime>) {
    run(c, ", CPU time");
}

fn run<M: Measurement + 'static>(c: &mut Criterion<M>, what: &str) {
    let mut k = knee();
    let opts = SolveOptions::default();
    let s = sweep::sweep(&mut k, 0.0, 60.0, 1.0, &opts);
    assert!(s.failure.is_none());
    // 60 deg from the 59 deg solution (what the sweep does without its
    // extrapolated start).
    let prev = s.poses[59].z.clone();
    let target = 60f64.to_radians();
    let e = k.solve(target, &prev, &opts).expect("solve");
    eprintln!("60 deg from 59 deg: {} iterations, {} evaluations", e.iterations, e.evaluations);
    c.bench_function(&format!("equilibrium at 60 deg from the 59 deg solution{what}"), |b| {
        b.iter(|| black_box(k.solve(black_box(target), black_box(&prev), &opts).expect("solve")))
    });
    let mut group = c.benchmark_group("sweep");
    group.sample_size(10);
    group.bench_function(format!("passive flexion 0-130 deg by 1 deg{what}"), |b| {
        b.iter(|| {
            let s = sweep::sweep(&mut k, 0.0, 130.0, 1.0, &opts);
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
