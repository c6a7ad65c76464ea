//! FDK per frame: one warm-started frame of the synthetic lunge to 90 deg
//! (from the previous frame's solution, as in a trial) at about 20, 45, 60
//! and 90 deg of flexion on the way down, single threaded; and one residual
//! with its Jacobian. Measured in CPU time, so that a machine shared with
//! other jobs does not count the waits for a core. Whole-trial timings:
//! `genu run --threads 1` prints FDK seconds per trial and ms per frame
//! (scripts/fdk_speed.sh).

use std::path::Path;

use criterion::{criterion_group, criterion_main, Criterion};

#[path = "../../genu-tissue/benches/support/cpu_time.rs"]
mod cpu_time;
use cpu_time::CpuTime;
use genu_fdk::trial::{solve_trial, trial_input, TrialInput};
use genu_fdk::{Fdk, FdkOptions};

fn setup() -> (Fdk, TrialInput) {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let mdir = root.join("models/lenhart2015");
    let model = genu_model::format::load(&mdir).expect("model");
    let dir = root.join("trials/synthetic_lunges");
    let cfg = genu_mko::TrialConfig::read(&dir).expect("trial.toml");
    let p = genu_mko::process_folder(&model, &dir, &cfg).expect("MKO");
    let (data, fit, kin) = p
        .trials
        .iter()
        .find(|t| t.1.name == "lunge_90")
        .expect("lunge_90");
    let input = trial_input(&model, data, fit, kin, cfg.mko.cutoff_hz, None).expect("input");
    let fdk = Fdk::new(
        &model,
        |f| genu_model::format::load_mesh(&mdir, f).map_err(|e| e.to_string()),
        FdkOptions::default(),
    )
    .expect("fdk");
    (fdk, input)
}

fn bench(c: &mut Criterion<CpuTime>) {
    let (fdk, input) = setup();
    let mut ws = fdk.workspace();
    let fc = fdk.flexion_coordinate();
    let flex = |k: usize| input.q[k][fc].to_degrees();
    let mut prev = None;
    let mut targets = vec![20.0, 45.0, 60.0, 90.0];
    // The trial up to its first frame at 90 deg.
    let n = (0..input.q.len())
        .find(|&k| flex(k) >= 90.0)
        .expect("a frame at 90 deg")
        + 1;
    let head = TrialInput {
        name: "head".into(),
        times: input.times[..n].to_vec(),
        q: input.q[..n].to_vec(),
        qd: input.qd[..n].to_vec(),
        qdd: input.qdd[..n].to_vec(),
        loads: input.loads[..n].to_vec(),
        muscle_inputs: Vec::new(),
    };
    let solved = solve_trial(&fdk, &head, None, |_| {});
    for k in 1..n {
        if let Some(&t) = targets.first() {
            if flex(k) >= t {
                let z = solved[k - 1].as_ref().expect("frame").z.clone();
                let frame = input.frame(k);
                let r = fdk.solve_frame(&mut ws, &frame, &z).expect("solve");
                eprintln!(
                    "frame {k} at {:.1} deg: {} iterations, {} evaluations",
                    flex(k),
                    r.iterations,
                    r.evaluations
                );
                c.bench_function(
                    &format!("fdk frame at {t:.0} deg (lunge_90 frame {k}, warm start)"),
                    |b| b.iter(|| fdk.solve_frame(&mut ws, &frame, &z).expect("solve")),
                );
                if prev.is_none() {
                    c.bench_function(&format!("fdk residual and Jacobian at {t:.0} deg"), |b| {
                        b.iter(|| {
                            fdk.residual_and_jacobian(&mut ws, &frame, &z)
                                .expect("jacobian")
                        })
                    });
                    c.bench_function(&format!("fdk residual alone at {t:.0} deg"), |b| {
                        b.iter(|| fdk.residual(&mut ws, &frame, &z).expect("residual"))
                    });
                    prev = Some(k);
                }
                targets.remove(0);
            }
        }
    }
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(20).with_measurement(CpuTime);
    targets = bench
}
criterion_main!(benches);
