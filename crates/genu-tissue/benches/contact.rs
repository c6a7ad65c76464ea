//! One evaluation of the four natural-knee contact sites (medial and
//! lateral tibiofemoral, patellofemoral cartilage, patella on femoral
//! subchondral bone) with stiffness, on the full Lenhart 2015 meshes.

use criterion::{criterion_group, criterion_main, Criterion};
use genu_tissue::contact::{ContactOptions, PressureLaw};
use genu_tissue::mesh::read_stl;
use genu_tissue::KneeContact;
use nalgebra::{Isometry3, Vector3};
use std::hint::black_box;
use std::path::PathBuf;

fn load(name: &str) -> genu_tissue::Mesh {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../models/lenhart2015/opensim/Geometry")
        .join(format!("lenhart2015-R-{name}.stl"));
    read_stl(&path).expect("Lenhart mesh")
}

fn four_sites(c: &mut Criterion) {
    let mut knee = KneeContact::new(
        &load("femur-cartilage"),
        &load("femur-subchondral-bone"),
        &load("tibia-cartilage"),
        &load("patella-cartilage"),
        &Vector3::z(),
        &PressureLaw::default_linear(),
        ContactOptions::default(),
    )
    .expect("knee contact");
    // Tibia 0.3 mm into the femur, patella 0.5 mm into the trochlea.
    let x_tf = Isometry3::new(Vector3::new(0.0, 3e-4, 0.0), Vector3::new(0.0, 0.01, 0.0));
    let x_pf = Isometry3::translation(0.053 - 5e-4, 0.005, 0.004);
    let r = knee.evaluate(&x_tf, &x_pf, true);
    let n: Vec<usize> = r.sites().iter().map(|s| s.triangles_in_contact).collect();
    eprintln!("triangles in contact (medial, lateral, pf, patella-bone): {n:?}");
    c.bench_function("four knee contact sites with stiffness", |b| {
        b.iter(|| black_box(knee.evaluate(black_box(&x_tf), black_box(&x_pf), true)))
    });
    // Patella deep enough to reach the femoral bone: all four sites loaded.
    let x_deep = Isometry3::translation(0.053 - 3.1e-3, 0.005, 0.004);
    let r = knee.evaluate(&x_tf, &x_deep, true);
    let n: Vec<usize> = r.sites().iter().map(|s| s.triangles_in_contact).collect();
    eprintln!("deep patella, triangles in contact: {n:?}");
    c.bench_function("four knee contact sites, all loaded", |b| {
        b.iter(|| black_box(knee.evaluate(black_box(&x_tf), black_box(&x_deep), true)))
    });
}

criterion_group!(benches, four_sites);
criterion_main!(benches);
