//! One evaluation of the four natural-knee contact sites (medial and
//! lateral tibiofemoral, patellofemoral cartilage, patella on femoral
//! subchondral bone) with stiffness, on the full Lenhart 2015 meshes.

use criterion::{criterion_group, criterion_main, Criterion};
use genu_tissue::contact::{ContactMesh, ContactOptions, ContactPair, PressureLaw};
use genu_tissue::mesh::read_stl;
use nalgebra::{Isometry3, Point3, Vector3};
use std::hint::black_box;
use std::path::PathBuf;
use std::sync::Arc;

fn load(name: &str) -> Arc<ContactMesh> {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../models/lenhart2015/opensim/Geometry")
        .join(format!("lenhart2015-R-{name}.stl"));
    let mesh = read_stl(&path).expect("Lenhart mesh");
    Arc::new(ContactMesh::new(name, &mesh).expect("contact mesh"))
}

fn four_sites(c: &mut Criterion) {
    let fem = load("femur-cartilage");
    let tib = load("tibia-cartilage");
    let pat = load("patella-cartilage");
    let bone = load("femur-subchondral-bone");
    let law = PressureLaw::default_linear();
    let depth: f64 = std::env::var("GENU_BENCH_MAX_DEPTH")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(3e-3);
    let opts = || ContactOptions {
        max_depth: depth,
        ..ContactOptions::default()
    };
    let mut tf = ContactPair::new("tf", tib, fem.clone(), &law, opts()).unwrap();
    tf.split_by_plane(
        &Point3::origin(),
        &Vector3::z(),
        ["tf_medial", "tf_lateral"],
    );
    let mut pf = ContactPair::new("pf", pat.clone(), fem, &law, opts()).unwrap();
    let mut pb = ContactPair::new("patella_bone", pat, bone, &law, opts()).unwrap();
    // Tibia 0.3 mm into the femur, patella 0.5 mm into the trochlea.
    let x_tf = Isometry3::new(Vector3::new(0.0, 3e-4, 0.0), Vector3::new(0.0, 0.01, 0.0));
    let x_pf = Isometry3::translation(0.053 - 5e-4, 0.005, 0.004);
    let r = (
        tf.evaluate(&x_tf, true),
        pf.evaluate(&x_pf, true),
        pb.evaluate(&x_pf, true),
    );
    eprintln!(
        "triangles in contact: medial {}, lateral {}, pf {}, patella-bone {}",
        r.0.sites[0].triangles_in_contact,
        r.0.sites[1].triangles_in_contact,
        r.1.sites[0].triangles_in_contact,
        r.2.sites[0].triangles_in_contact
    );
    c.bench_function("four knee contact sites with stiffness", |b| {
        b.iter(|| {
            let a = tf.evaluate(black_box(&x_tf), true);
            let p = pf.evaluate(black_box(&x_pf), true);
            let q = pb.evaluate(black_box(&x_pf), true);
            black_box((a, p, q))
        })
    });
    // Patella deep enough to reach the femoral bone: all four sites loaded.
    let x_deep = Isometry3::translation(0.053 - 3.1e-3, 0.005, 0.004);
    c.bench_function("four knee contact sites, patella on bone loaded", |b| {
        b.iter(|| {
            let a = tf.evaluate(black_box(&x_tf), true);
            let p = pf.evaluate(black_box(&x_deep), true);
            let q = pb.evaluate(black_box(&x_deep), true);
            black_box((a, p, q))
        })
    });
}

criterion_group!(benches, four_sites);
criterion_main!(benches);
