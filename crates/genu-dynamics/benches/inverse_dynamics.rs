//! One inverse-dynamics frame of the Lenhart 2015 model (all 25 bodies, 52 coordinates).

use criterion::{criterion_group, criterion_main, Criterion};
use genu_dynamics::{ExternalLoad, InverseDynamics, LoadFrame};
use nalgebra::{Point3, Vector3};

fn bench(c: &mut Criterion) {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models/lenhart2015");
    let model = genu_model::format::load(&dir).expect("model");
    let n = model.coordinates.len();
    let q = model.default_coordinates();
    let qd: Vec<f64> = (0..n).map(|i| 0.1 * (i as f64).sin()).collect();
    let qdd: Vec<f64> = (0..n).map(|i| (i as f64).cos()).collect();
    let foot = model.body("calcn_r").expect("calcn_r");
    let loads = [ExternalLoad {
        body: foot,
        force: Vector3::new(10.0, 700.0, 5.0),
        point: Point3::new(0.1, 0.0, 0.1),
        torque: Vector3::new(0.0, 2.0, 0.0),
        frame: LoadFrame::Ground,
    }];
    let mut id = InverseDynamics::new(&model);
    c.bench_function("inverse_dynamics_frame", |b| {
        b.iter(|| {
            id.solve(&model, &q, &qd, &qdd, &loads)
                .map(|t| t[0])
                .unwrap_or(0.0)
        })
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
