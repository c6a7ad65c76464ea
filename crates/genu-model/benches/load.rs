//! Loading the default model (TOML parse, name resolution, spline set-up).

use std::path::Path;

use criterion::{criterion_group, criterion_main, Criterion};

fn load(c: &mut Criterion) {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models/lenhart2015");
    let text = std::fs::read_to_string(dir.join("model.toml")).unwrap();
    c.bench_function("load lenhart2015 model.toml (parse + resolve)", |b| {
        b.iter(|| {
            genu_model::format::from_toml_str(std::hint::black_box(&text), Path::new("model.toml"))
                .unwrap()
        })
    });
    c.bench_function("import lenhart2015.osim", |b| {
        b.iter(|| genu_model::osim::import(&dir.join("opensim/lenhart2015.osim")).unwrap())
    });
}

criterion_group!(benches, load);
criterion_main!(benches);
