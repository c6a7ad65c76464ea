//! Muscle and ligament lengths and moment arms against OpenSim 4.6 at the
//! 121 fixture poses (tests/fixtures/opensim/kinematics, made by
//! scripts/opensim/gen_kinematics.py), in both wrap modes.
//!
//! OpenSim mode ([`WrapFidelity::OpenSim`]) reproduces OpenSim's own wrap
//! constructions (cylinder: slid first-guess tangent points and the
//! unrolled helix; ellipsoid: the plane section through p1, p2 and c1 with
//! OpenSim's chord-summed arc). There every path must meet the acceptance
//! tolerances: lengths within 1e-5 m and moment arms (every fixture column)
//! within 1e-4 m where no ellipsoid is active, cylinder-wrapped paths
//! included, and ellipsoid-wrapped lengths within 0.5 mm. The fixture's
//! moment arms are OpenSim's computeMomentArm, which is the generalised
//! force of a unit tension along the current path with the tangent points
//! fixed in the wrap body (its MomentArmSolver, from the path's point force
//! directions), not -dL/dq: over the capsule cylinder it differs from
//! OpenSim's own -dL/dq (moment_arms_fd.csv) by up to 0.9 mm; our OpenSim
//! mode matches computeMomentArm, and both differences are printed.
//!
//! Exact mode (the default) is the shortest path on the side OpenSim
//! picks; its differences are printed. Over a cylinder it is shorter than
//! OpenSim's path (by up to 0.139 mm) and never longer. Over an ellipsoid
//! it is shorter too, except by OpenSim's discretisation (it sums 1 mm
//! chords of its arc, which shortens it); the one large difference is
//! MCLp4 at pose 15, where OpenSim's plane passes near the tip of the thin
//! Med_LigP_r and its path (37.31 mm) is 6.1 mm longer than the shortest
//! one on the same side of the segment (31.23 mm); the other stationary
//! path, over the tip as OpenSim's goes, is 38.79 mm (not a shortest path).
//! No geodesic comes within 0.5 mm of OpenSim there, so the 0.5 mm
//! acceptance bound is asserted in OpenSim mode only.

mod common;
use common::*;
use std::collections::HashMap;

use genu_kinematics::path::ModelPaths;
use genu_kinematics::wrap::WrapFidelity;
use genu_kinematics::{forward_kinematics, Poses};
use genu_model::Model;

#[derive(Default, Clone, Copy)]
struct Worst {
    value: f64,
    pose: usize,
}

impl Worst {
    fn see(&mut self, v: f64, pose: usize) {
        if v.abs() > self.value.abs() {
            *self = Worst { value: v, pose };
        }
    }
}

/// Differences (ours - OpenSim) over the fixture poses in one mode.
struct Comparison {
    /// Without an active wrap: worst length, worst moment arm per coordinate.
    plain_len: Worst,
    plain_ma: Vec<Worst>,
    plain_count: usize,
    /// Cylinder-wrapped (no ellipsoid): worst length, worst moment arm per
    /// coordinate (against computeMomentArm) and knee moment arm against
    /// OpenSim's own -dL/dq; largest amount by which ours is longer.
    cyl_len: Worst,
    cyl_ma: Vec<Worst>,
    cyl_ma_fd: Worst,
    cyl_longer: f64,
    cyl_count: usize,
    /// OpenSim's computeMomentArm against its own -dL/dq where a cylinder wraps.
    cyl_os_inconsistency: f64,
    /// Per path with an active ellipsoid: worst length, worst moment arms,
    /// poses, poses where ours is shorter.
    ell: HashMap<String, (Worst, Vec<Worst>, usize, usize)>,
    ell_all: Vec<(usize, String, f64)>,
    state_mismatch: Vec<(usize, String, String)>,
    warm_vs_cold: f64,
    by_path: HashMap<String, (Worst, Worst, String)>,
}

fn compare(model: &Model, fidelity: WrapFidelity) -> (Comparison, Vec<String>) {
    let qs = poses_q(model);
    assert!(qs.len() >= 100);
    let mut paths = ModelPaths::new(model).unwrap();
    paths.set_fidelity(fidelity);
    assert_eq!(paths.len(), 120, "44 muscles and 76 ligaments");
    let index: HashMap<String, usize> = (0..paths.len())
        .map(|k| (paths.path(model, k).0.to_string(), k))
        .collect();

    let (_, prow) = csv("paths.csv");
    let (mhead, mrow) = csv("moment_arms.csv");
    let ma_coords: Vec<(String, usize)> = mhead[2..]
        .iter()
        .map(|c| (c.clone(), model.coordinate(c).unwrap()))
        .collect();
    let mut ma: HashMap<(usize, usize), Vec<f64>> = HashMap::new();
    for r in &mrow {
        ma.insert(
            (r[0].parse().unwrap(), index[&r[1]]),
            r[2..].iter().map(|v| v.parse().unwrap()).collect(),
        );
    }
    let mut by_pose: Vec<Vec<&Vec<String>>> = vec![Vec::new(); qs.len()];
    for r in &prow {
        by_pose[r[0].parse::<usize>().unwrap()].push(r);
    }
    let (_, fdrow) = csv("moment_arms_fd.csv");
    let fd_os: HashMap<(usize, usize), f64> = fdrow
        .iter()
        .map(|r| ((r[0].parse().unwrap(), index[&r[1]]), r[2].parse().unwrap()))
        .collect();

    let nma = ma_coords.len();
    let mut c = Comparison {
        plain_len: Worst::default(),
        plain_ma: vec![Worst::default(); nma],
        plain_count: 0,
        cyl_len: Worst::default(),
        cyl_ma: vec![Worst::default(); nma],
        cyl_ma_fd: Worst::default(),
        cyl_longer: f64::NEG_INFINITY,
        cyl_count: 0,
        cyl_os_inconsistency: 0.0,
        ell: HashMap::new(),
        ell_all: Vec::new(),
        state_mismatch: Vec::new(),
        warm_vs_cold: 0.0,
        by_path: HashMap::new(),
    };
    let mut poses = Poses::new(model);
    for (i, q) in qs.iter().enumerate() {
        forward_kinematics(model, q, &mut poses);
        paths.evaluate(model, q, &poses, true);
        // The ellipsoid solver starts from the previous pose's solution when
        // it can: the result must not depend on it.
        let mut cold = ModelPaths::new(model).unwrap();
        cold.set_fidelity(fidelity);
        cold.evaluate(model, q, &poses, false);
        for (a, b) in paths.lengths.iter().zip(&cold.lengths) {
            c.warm_vs_cold = c.warm_vs_cold.max((a - b).abs());
        }
        for r in &by_pose[i] {
            let k = index[&r[1]];
            let l_os: f64 = r[3].parse().unwrap();
            let types = &r[5];
            let names: Vec<&str> = if r[4].is_empty() {
                vec![]
            } else {
                r[4].split(';').collect()
            };
            let ev = &paths.evaluators[k];
            let ours: Vec<&str> = (0..ev.wrap_states().len())
                .filter(|&w| ev.wrap_states()[w].active)
                .map(|w| model.wrap_objects[ev.wrap_object(w)].name.as_str())
                .collect();
            if ours != names {
                c.state_mismatch.push((
                    i,
                    r[1].clone(),
                    format!("OpenSim {names:?}, ours {ours:?}"),
                ));
            }
            let dl = paths.lengths[k] - l_os;
            let dma: Vec<f64> = ma_coords
                .iter()
                .zip(&ma[&(i, k)])
                .map(|((_, cc), os)| paths.moment_arm(k, *cc) - os)
                .collect();
            if !types.contains("WrapEllipsoid") {
                let e = c.by_path.entry(r[1].clone()).or_insert((
                    Worst::default(),
                    Worst::default(),
                    String::new(),
                ));
                e.0.see(dl, i);
                e.1.see(dma[0], i);
                if !types.is_empty() {
                    e.2 = types.to_string();
                }
            }
            if types.contains("WrapEllipsoid") {
                let e = c.ell.entry(r[1].clone()).or_insert((
                    Worst::default(),
                    vec![Worst::default(); nma],
                    0,
                    0,
                ));
                e.0.see(dl, i);
                c.ell_all.push((i, r[1].clone(), dl));
                for (w, d) in e.1.iter_mut().zip(&dma) {
                    w.see(*d, i);
                }
                e.2 += 1;
                if dl < 0.0 {
                    e.3 += 1;
                }
            } else if !types.is_empty() {
                c.cyl_len.see(dl, i);
                for (w, d) in c.cyl_ma.iter_mut().zip(&dma) {
                    w.see(*d, i);
                }
                c.cyl_longer = c.cyl_longer.max(dl);
                c.cyl_count += 1;
                let fd: f64 = fd_os[&(i, k)];
                c.cyl_ma_fd.see(paths.moment_arm(k, ma_coords[0].1) - fd, i);
                c.cyl_os_inconsistency = c.cyl_os_inconsistency.max((ma[&(i, k)][0] - fd).abs());
            } else {
                c.plain_len.see(dl, i);
                for (w, d) in c.plain_ma.iter_mut().zip(&dma) {
                    w.see(*d, i);
                }
                c.plain_count += 1;
            }
        }
    }
    (c, ma_coords.into_iter().map(|x| x.0).collect())
}

fn print(mode: &str, c: &Comparison, coords: &[String]) {
    println!("== {mode} mode (ours - OpenSim) ==");
    println!(
        "{} path-poses without an active wrap: worst length {:+.3e} m (pose {})",
        c.plain_count, c.plain_len.value, c.plain_len.pose
    );
    for (name, w) in coords.iter().zip(&c.plain_ma) {
        println!(
            "  moment arm {name:>13}: worst {:+.3e} m (pose {})",
            w.value, w.pose
        );
    }
    println!(
        "{} cylinder-wrapped path-poses: worst length {:+.3e} m (pose {}); ours longer by at most {:+.3e} m; knee_flex_r moment arm vs OpenSim's -dL/dq (moment_arms_fd.csv) {:+.3e} m (pose {}); OpenSim's computeMomentArm vs its own -dL/dq differ by up to {:.3e} m",
        c.cyl_count, c.cyl_len.value, c.cyl_len.pose, c.cyl_longer, c.cyl_ma_fd.value, c.cyl_ma_fd.pose, c.cyl_os_inconsistency
    );
    for (name, w) in coords.iter().zip(&c.cyl_ma).take(3) {
        println!(
            "  moment arm {name:>13} (computeMomentArm): worst {:+.3e} m (pose {})",
            w.value, w.pose
        );
    }
    let worst_cyl_ma = c.cyl_ma.iter().map(|w| w.value.abs()).fold(0.0, f64::max);
    println!(
        "  worst cylinder-wrapped moment arm over all {} coordinates: {worst_cyl_ma:.3e} m",
        coords.len()
    );
    let mut plain: Vec<_> = c.by_path.iter().collect();
    plain.sort_by(|a, b| b.1 .0.value.abs().total_cmp(&a.1 .0.value.abs()));
    for (n, (l, m, t)) in plain.iter().take(6) {
        println!("  largest without ellipsoid: {n:>9} ({t}): length {:+.3e} m (pose {}), knee_flex_r moment arm {:+.3e} m (pose {})", l.value, l.pose, m.value, m.pose);
    }
    let mut names: Vec<_> = c.ell.keys().cloned().collect();
    names.sort();
    println!("paths with an active ellipsoid ('shorter' = poses where ours is shorter):");
    for n in &names {
        let (l, m, count, shorter) = &c.ell[n];
        println!(
            "  {n:>9}: {count:3} poses, ours shorter at {shorter:3}; worst length {:+.3e} m (pose {}); moment arms knee {:+.2e} hip {:+.2e} ankle {:+.2e} m",
            l.value, l.pose, m[0].value, m[1].value, m[2].value
        );
    }
    let worst_ell = c.ell_all.iter().map(|x| x.2.abs()).fold(0.0, f64::max);
    println!("worst ellipsoid length difference {worst_ell:.3e} m");
    let longest = c
        .ell_all
        .iter()
        .map(|x| x.2)
        .fold(f64::NEG_INFINITY, f64::max);
    println!("ours longer than OpenSim by at most {longest:.3e} m where an ellipsoid wraps");
    for s in c.state_mismatch.iter().take(20) {
        println!("wrap state differs: {s:?}");
    }
    println!(
        "{} path-poses where the active wraps differ",
        c.state_mismatch.len()
    );
    println!(
        "largest length difference between warm-started and fresh evaluation: {:.3e} m",
        c.warm_vs_cold
    );
}

/// Checks common to both modes: paths without wraps, wrap states, warm start.
fn assert_common(c: &Comparison, coords: &[String]) {
    assert!(
        c.warm_vs_cold < 1e-9,
        "lengths depend on the solver's warm start by {} m",
        c.warm_vs_cold
    );
    assert!(
        c.plain_len.value.abs() < 1e-5,
        "length differs by {} m at pose {}",
        c.plain_len.value,
        c.plain_len.pose
    );
    for (name, w) in coords.iter().zip(&c.plain_ma) {
        assert!(
            w.value.abs() < 1e-4,
            "moment arm about {name} differs by {} m at pose {}",
            w.value,
            w.pose
        );
    }
}

#[test]
fn lengths_and_moment_arms_match_opensim() {
    let model = genu_model::format::load(&project("models/lenhart2015")).unwrap();
    let (os, coords) = compare(&model, WrapFidelity::OpenSim);
    print("OpenSim", &os, &coords);
    let (ex, _) = compare(&model, WrapFidelity::Exact);
    print("Exact", &ex, &coords);
    println!(
        "geodesic solves without a solution: {}",
        genu_kinematics::wrap::ellipsoid::unconverged_count()
    );

    // OpenSim mode: the acceptance tolerances, cylinder-wrapped paths included.
    assert_common(&os, &coords);
    assert!(
        os.cyl_len.value.abs() < 1e-5,
        "OpenSim mode: cylinder-wrapped length differs by {} m at pose {}",
        os.cyl_len.value,
        os.cyl_len.pose
    );
    for (name, w) in coords.iter().zip(&os.cyl_ma) {
        assert!(
            w.value.abs() < 1e-4,
            "OpenSim mode: cylinder-wrapped moment arm about {name} differs by {} m at pose {}",
            w.value,
            w.pose
        );
    }
    assert!(
        os.state_mismatch.is_empty(),
        "OpenSim mode: active wraps differ from OpenSim: {:?}",
        os.state_mismatch
    );
    let over: Vec<_> = os.ell_all.iter().filter(|x| x.2.abs() >= 5e-4).collect();
    assert!(
        over.is_empty(),
        "OpenSim mode: ellipsoid-wrapped lengths differ from OpenSim's by 0.5 mm or more: {over:?}"
    );

    // Exact mode: the shortest paths. Where a cylinder wraps ours must be
    // shorter than OpenSim's (never longer), its slid tangent points not
    // being the shortest path's.
    assert_common(&ex, &coords);
    assert!(
        ex.cyl_longer < 1e-9,
        "Exact mode: a cylinder-wrapped path is longer than OpenSim's by {} m",
        ex.cyl_longer
    );
    // Over an ellipsoid the geodesic may be longer than OpenSim's path only
    // by OpenSim's chord discretisation; where they differ by 0.5 mm or
    // more (MCLp4 at pose 15, explained above) it must be the shorter one.
    let far: Vec<_> = ex.ell_all.iter().filter(|x| x.2.abs() >= 5e-4).collect();
    println!("Exact mode: ellipsoid-wrapped path-poses 0.5 mm or more from OpenSim: {far:?}");
    assert!(
        far.iter().all(|x| x.2 < 0.0),
        "Exact mode: a geodesic is 0.5 mm or more longer than OpenSim's path: {far:?}"
    );
}
