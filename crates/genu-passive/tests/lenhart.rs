//! The passive knee on the Lenhart 2015 model.

use genu_passive::{sweep, PassiveKnee, SolveOptions};
use std::path::PathBuf;

fn model_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../models/lenhart2015")
}

fn knee(free_patella: bool) -> PassiveKnee {
    let dir = model_dir();
    let model = genu_model::format::load(&dir).unwrap();
    PassiveKnee::new(&model, |f| genu_model::format::load_mesh(&dir, f).map_err(|e| e.to_string()), 10.0, free_patella).unwrap()
}

#[test]
fn explore() {
    let mut k = knee(std::env::var("FIXED").is_err());
    let t = std::time::Instant::now();
    let z0 = k.default_free();
    let e = k.solve(0.0, &z0, &SolveOptions::default());
    match &e {
        Ok(e) => eprintln!("0 deg: {} it {} ev z {:?} forces f {:.2e} m {:.2e} {:?}", e.iterations, e.evaluations, e.z, e.residual_force, e.residual_moment, e.sites),
        Err(err) => eprintln!("{err}"),
    }
    eprintln!("{:?}", t.elapsed());
    let mut o = SolveOptions::default();
    let t1 = std::time::Instant::now();
    for _ in 0..20 { let _ = k.residual_and_stiffness(0.0, &z0, false); }
    eprintln!("eval+stiffness no geo {:?}", t1.elapsed() / 20);
    let t1 = std::time::Instant::now();
    for _ in 0..20 { let _ = k.residual_and_stiffness(0.0, &z0, true); }
    eprintln!("eval+stiffness geo {:?}", t1.elapsed() / 20);
    o.geometric_stiffness = std::env::var("GEO").is_ok();
    let s = sweep::sweep(&mut k, 0.0, std::env::var("TO").map(|s| s.parse().unwrap()).unwrap_or(130.0), 1.0, &o);
    eprintln!("{:?}", t.elapsed());
    eprintln!("{:?}", s.failure);
    eprintln!("{}", sweep::summary(&k, &s.poses)); std::fs::write("/tmp/passive_kin.csv", sweep::kinematics_table(&k, &s.poses)).unwrap();
}
