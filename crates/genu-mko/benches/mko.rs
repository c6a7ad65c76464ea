//! Frames per second of the MKO on the Lenhart walking trial (515 frames, 39
//! markers, the OpenSim comparison problem of tests/opensim_ik.rs). OpenSim
//! 4.6's InverseKinematicsTool ran this trial at 8.0 frames/s on the project's
//! machine (tests/fixtures/opensim/ik/ik_summary.json).

use std::path::Path;

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use genu_mko::{markerset, solve_trial, trial, MkoConfig, Problem, SolverSettings};

fn walking(c: &mut Criterion) {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let model = genu_model::format::load(&root.join("models/lenhart2015")).expect("model");
    let dir = root.join("trials/lenhart2015_walk");
    let cfg = trial::TrialConfig::read(&dir).expect("trial.toml");
    let set = markerset::from_model(&model);
    let data = trial::load_trial(&cfg, &dir, &cfg.dynamic[0], &set).expect("trial");
    let problem = Problem::new(
        &model,
        set.clone(),
        vec![1.0; set.len()],
        &MkoConfig::default().coordinate_spec(&model),
    )
    .expect("problem");
    let settings = SolverSettings::default();
    let mut g = c.benchmark_group("mko");
    g.sample_size(10);
    g.throughput(Throughput::Elements(data.markers.n_frames() as u64));
    g.bench_function("overground_17 (515 frames)", |b| {
        b.iter(|| solve_trial(&model, &problem, "overground_17", &data.markers, &settings))
    });
    g.finish();
}

criterion_group!(benches, walking);
criterion_main!(benches);
