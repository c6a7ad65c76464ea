//! Moment arms (-dL/dq, analytic) against central differences of our own
//! path lengths, for every path and every coordinate, at random poses.

use std::path::{Path, PathBuf};

use genu_kinematics::path::ModelPaths;
use genu_kinematics::{forward_kinematics, Poses};
use genu_model::Model;

fn project(rel: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../..")
        .join(rel)
}

/// Fixture poses (physiological), to draw random poses between.
fn fixture_poses(model: &Model) -> Vec<Vec<f64>> {
    let text =
        std::fs::read_to_string(project("tests/fixtures/opensim/kinematics/poses.csv")).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    lines
        .map(|l| {
            let mut q = model.default_coordinates();
            for (h, v) in header.iter().zip(l.split(',')).skip(1) {
                q[model.coordinate(h).unwrap()] = v.parse().unwrap();
            }
            q
        })
        .collect()
}

/// xorshift64*: reproducible uniform numbers in [0, 1).
struct Rng(u64);
impl Rng {
    fn next(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        (self.0.wrapping_mul(0x2545F4914F6CDD1D) >> 11) as f64 / (1u64 << 53) as f64
    }
}

fn active(paths: &ModelPaths) -> Vec<bool> {
    paths
        .evaluators
        .iter()
        .flat_map(|e| e.wrap_states().iter().map(|s| s.active))
        .collect()
}

#[test]
fn moment_arms_match_central_differences_of_length() {
    let model = genu_model::format::load(&project("models/lenhart2015")).unwrap();
    let fixture = fixture_poses(&model);
    let mut rng = Rng(0x9E3779B97F4A7C15);
    let mut paths = ModelPaths::new(&model).unwrap();
    let mut probe = ModelPaths::new(&model).unwrap();
    let mut poses = Poses::new(&model);
    let nc = model.coordinates.len();
    let h = 1e-6;
    let (mut worst_rel, mut worst_abs, mut compared, mut skipped) =
        (0.0f64, 0.0f64, 0usize, 0usize);
    let mut worst_at = String::new();
    for _ in 0..4 {
        let a = &fixture[1 + (rng.next() * (fixture.len() - 1) as f64) as usize];
        let b = &fixture[1 + (rng.next() * (fixture.len() - 1) as f64) as usize];
        let w = rng.next();
        let q: Vec<f64> = a.iter().zip(b).map(|(x, y)| x + w * (y - x)).collect();
        forward_kinematics(&model, &q, &mut poses);
        paths.evaluate(&model, &q, &poses, true);
        let state = active(&paths);
        for c in 0..nc {
            let mut lp = vec![0.0; paths.len()];
            let mut states = Vec::new();
            for (sign, out) in [(1.0, 0), (-1.0, 1)] {
                let mut qq = q.clone();
                qq[c] += sign * h;
                forward_kinematics(&model, &qq, &mut poses);
                probe.evaluate(&model, &qq, &poses, false);
                states.push(active(&probe));
                for (k, l) in lp.iter_mut().enumerate() {
                    if out == 0 {
                        *l = probe.lengths[k];
                    } else {
                        *l = -(*l - probe.lengths[k]) / (2.0 * h);
                    }
                }
            }
            // Per path: skip if a wrap switches on or off within the step.
            let mut offset = 0;
            for (k, &fd) in lp.iter().enumerate() {
                let nw = paths.evaluators[k].wrap_states().len();
                let same = (offset..offset + nw)
                    .all(|j| states[0][j] == state[j] && states[1][j] == state[j]);
                offset += nw;
                if !same {
                    skipped += 1;
                    continue;
                }
                let ma = paths.moment_arm(k, c);
                let err = (ma - fd).abs();
                let rel = err / ma.abs().max(1e-3);
                compared += 1;
                if rel > worst_rel {
                    worst_rel = rel;
                    worst_at = format!(
                        "{} / {}: analytic {ma:.12e}, differences {fd:.12e}",
                        paths.path(&model, k).0,
                        model.coordinates[c].name
                    );
                }
                worst_abs = worst_abs.max(err);
            }
        }
    }
    println!("{compared} moment arms compared ({skipped} skipped: a wrap switches within the step); worst relative difference {worst_rel:.3e} ({worst_at}), worst absolute {worst_abs:.3e} m");
    assert!(compared > 10000);
    assert!(
        worst_rel < 1e-6,
        "moment arm differs from -dL/dq by {worst_rel:.3e} (relative, floor 1 mm): {worst_at}"
    );
}
