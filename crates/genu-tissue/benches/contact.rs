//! One evaluation of the Lenhart 2015 knee's four contact sites (medial and
//! lateral tibiofemoral, patellofemoral cartilage, patella on femoral
//! subchondral bone) with stiffness, on the full meshes, built from the
//! model file's contact pairs.

use criterion::{criterion_group, criterion_main, Criterion};
use genu_tissue::contact::{ContactOptions, PairResult};
use genu_tissue::ModelContact;
use nalgebra::{Isometry3, Vector3};
use std::hint::black_box;
use std::path::PathBuf;

#[path = "support/cpu_time.rs"]
mod cpu_time;
use cpu_time::CpuTime;

/// The knee's pairs: the tibia against the femoral cartilage, the
/// patella against the femoral cartilage and bone.
struct Knee(ModelContact, genu_tissue::ContactWorkspace);

impl Knee {
    fn evaluate(
        &mut self,
        x_tf: &Isometry3<f64>,
        x_pf: &Isometry3<f64>,
        stiff: bool,
    ) -> Vec<PairResult> {
        let poses = [x_tf, x_pf, x_pf];
        self.0
            .pairs
            .iter()
            .zip(&mut self.1.pairs)
            .zip(poses)
            .map(|((p, s), x)| p.pair.evaluate(s, x, stiff))
            .collect()
    }
}

fn triangles(r: &[PairResult]) -> Vec<usize> {
    r.iter()
        .flat_map(|p| p.sites.iter().map(|s| s.triangles_in_contact))
        .collect()
}

fn knee() -> Knee {
    knee_with(ContactOptions::default())
}

fn knee_with(options: ContactOptions) -> Knee {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../models/lenhart2015");
    let model = genu_model::format::load(&dir).expect("Lenhart model");
    let mesh = |f: &str| genu_model::format::load_mesh(&dir, f).map_err(|e| e.to_string());
    let contact = ModelContact::new(&model, mesh, &options).expect("knee contact");
    let workspace = contact.workspace();
    Knee(contact, workspace)
}

/// Tibia 0.3 mm into the femur and patella 0.5 mm into the trochlea; and the
/// patella 3.1 mm in, deep enough to reach the femoral bone.
fn poses() -> (Isometry3<f64>, Isometry3<f64>, Isometry3<f64>) {
    (
        Isometry3::new(Vector3::new(0.0, 3e-4, 0.0), Vector3::new(0.0, 0.01, 0.0)),
        Isometry3::translation(0.053 - 5e-4, 0.005, 0.004),
        Isometry3::translation(0.053 - 3.1e-3, 0.005, 0.004),
    )
}

fn four_sites(c: &mut Criterion) {
    let mut knee = knee();
    let (x_tf, x_pf, x_deep) = poses();
    for (what, x_p) in [("", &x_pf), ("deep patella, ", &x_deep)] {
        let r = knee.evaluate(&x_tf, x_p, true);
        let n = triangles(&r);
        eprintln!("{what}triangles in contact (medial, lateral, pf, patella-bone): {n:?}");
    }
    c.bench_function("four knee contact sites with stiffness", |b| {
        b.iter(|| black_box(knee.evaluate(black_box(&x_tf), black_box(&x_pf), true)))
    });
    c.bench_function("four knee contact sites, all loaded", |b| {
        b.iter(|| black_box(knee.evaluate(black_box(&x_tf), black_box(&x_deep), true)))
    });
    // The knee's smooth femoral surfaces (support 3 mm, as genu-passive).
    let mut smooth = knee_with(ContactOptions {
        smoothing: Some(3e-3),
        ..ContactOptions::default()
    });
    let r = smooth.evaluate(&x_tf, &x_pf, true);
    eprintln!("smooth: triangles in contact {:?}", triangles(&r));
    c.bench_function("four smooth knee contact sites with stiffness", |b| {
        b.iter(|| black_box(smooth.evaluate(black_box(&x_tf), black_box(&x_pf), true)))
    });
    c.bench_function("four smooth knee contact sites without stiffness", |b| {
        b.iter(|| black_box(smooth.evaluate(black_box(&x_tf), black_box(&x_pf), false)))
    });
}

fn four_sites_cpu(c: &mut Criterion<CpuTime>) {
    let mut knee = knee();
    let (x_tf, x_pf, x_deep) = poses();
    c.bench_function("four knee contact sites with stiffness, CPU time", |b| {
        b.iter(|| black_box(knee.evaluate(black_box(&x_tf), black_box(&x_pf), true)))
    });
    c.bench_function("four knee contact sites, all loaded, CPU time", |b| {
        b.iter(|| black_box(knee.evaluate(black_box(&x_tf), black_box(&x_deep), true)))
    });
}

criterion_group!(benches, four_sites);
criterion_group! {
    name = cpu;
    config = Criterion::default().with_measurement(CpuTime);
    targets = four_sites_cpu
}
criterion_main!(benches, cpu);
