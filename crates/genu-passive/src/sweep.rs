//! The passive-flexion sweep of the cadaver protocol (docs/method.md section 10,
//! last item) and its tables.
//!
//! Each degree starts from a linear extrapolation of the two previous
//! solutions (from the previous one alone at the first step, and again
//! when the extrapolated start fails); a degree that still fails is
//! approached in halved flexion steps.

use crate::{Equilibrium, KneeWorkspace, PassiveError, PassiveKnee, SolveOptions};
use std::fmt::Write as _;

/// A sweep's solved poses, and why it stopped early if it did.
#[derive(Debug)]
pub struct Sweep {
    /// The solved angles, in order.
    pub poses: Vec<Equilibrium>,
    /// Why the sweep stopped before its last angle, if it did.
    pub failure: Option<PassiveError>,
}

/// Solves every flexion angle from `from_deg` to `to_deg` (inclusive) by
/// `step_deg`, starting at the model's default pose; stops at the first
/// angle that does not converge and keeps what it solved. The sweep is one
/// run with its own workspace.
pub fn sweep(
    knee: &PassiveKnee,
    from_deg: f64,
    to_deg: f64,
    step_deg: f64,
    options: &SolveOptions,
) -> Sweep {
    let mut poses = Vec::new();
    let mut ws = knee.workspace();
    let failure = sweep_into(
        knee, &mut ws, from_deg, to_deg, step_deg, options, &mut poses,
    )
    .err();
    Sweep { poses, failure }
}

fn sweep_into(
    knee: &PassiveKnee,
    ws: &mut KneeWorkspace,
    from_deg: f64,
    to_deg: f64,
    step_deg: f64,
    options: &SolveOptions,
    out: &mut Vec<Equilibrium>,
) -> Result<(), PassiveError> {
    if !(step_deg > 0.0) || !(to_deg >= from_deg) {
        return Err(PassiveError::Model(format!("sweep {from_deg}..{to_deg} by {step_deg}: the step must be positive and the range increasing")));
    }
    let n = ((to_deg - from_deg) / step_deg + 1e-9).floor() as usize + 1;
    let start = knee.default_free();
    for i in 0..n {
        let flexion = (from_deg + step_deg * i as f64).to_radians();
        let eq = match out.len() {
            0 => knee.solve(ws, flexion, &start, options)?,
            len => {
                let prev = &out[len - 1];
                let guess: Vec<f64> = if len >= 2 {
                    let pp = &out[len - 2];
                    let t = (flexion - prev.flexion) / (prev.flexion - pp.flexion);
                    prev.z
                        .iter()
                        .zip(&pp.z)
                        .map(|(a, b)| a + t * (a - b))
                        .collect()
                } else {
                    prev.z.clone()
                };
                match knee.solve(ws, flexion, &guess, options) {
                    Ok(e) => e,
                    Err(_) => match knee.solve(ws, flexion, &prev.z.clone(), options) {
                        Ok(e) => e,
                        Err(_) => {
                            continuation(knee, ws, prev.flexion, prev.z.clone(), flexion, options)?
                        }
                    },
                }
            }
        };
        out.push(eq);
    }
    Ok(())
}

/// Halved flexion steps from a solved pose to `target`.
fn continuation(
    knee: &PassiveKnee,
    ws: &mut KneeWorkspace,
    from: f64,
    mut z: Vec<f64>,
    target: f64,
    options: &SolveOptions,
) -> Result<Equilibrium, PassiveError> {
    let mut at = from;
    let mut step = (target - from) / 2.0;
    let mut iterations = 0;
    let mut evaluations = 0;
    loop {
        let next = if (target - at).abs() <= step.abs() {
            target
        } else {
            at + step
        };
        match knee.solve(ws, next, &z, options) {
            Ok(mut e) => {
                iterations += e.iterations;
                evaluations += e.evaluations;
                if next == target {
                    e.iterations = iterations;
                    e.evaluations = evaluations;
                    return Ok(e);
                }
                at = next;
                z = e.z;
            }
            Err(err) => {
                step /= 2.0;
                if step.abs() < 1e-4_f64.to_radians() {
                    return Err(err);
                }
            }
        }
    }
}

/// The ligaments of the knee in bundle order (names without bundle
/// numbers), each with its bundle indices.
pub fn groups(knee: &PassiveKnee) -> Vec<(String, Vec<usize>)> {
    let mut out: Vec<(String, Vec<usize>)> = Vec::new();
    for (k, b) in knee.bundles.iter().enumerate() {
        match out.iter_mut().find(|(g, _)| *g == b.group) {
            Some((_, v)) => v.push(k),
            None => out.push((b.group.clone(), vec![k])),
        }
    }
    out
}

/// Sum of the bundle tensions of each ligament (N), in [`groups`] order.
pub fn group_forces(knee: &PassiveKnee, eq: &Equilibrium) -> Vec<f64> {
    groups(knee)
        .iter()
        .map(|(_, ks)| ks.iter().map(|&k| eq.bundle_forces[k]).sum())
        .collect()
}

/// Per-degree table: clinical tibiofemoral and patellofemoral measures (mm,
/// deg), solver figures, the rigid tendon's tension, contact forces per
/// site, and the tension of each ligament (sum over its bundles).
pub fn kinematics_table(knee: &PassiveKnee, sweep: &[Equilibrium]) -> String {
    let mut s = String::from("flexion_deg,tf_flexion_deg,tf_ml_mm,tf_ap_mm,tf_si_mm,tf_adduction_deg,tf_internal_rotation_deg,pf_ml_mm,pf_ap_mm,pf_si_mm,pf_flexion_deg,pf_tilt_deg,pf_rotation_deg,tibia_anterior_mm,tibia_superior_mm,tibia_right_mm,iterations,evaluations,residual_force_N,residual_moment_Nm,tendon_N");
    for name in knee.site_names() {
        let _ = write!(s, ",{name}_N,{name}_area_mm2,{name}_peak_MPa");
    }
    let gs = groups(knee);
    for (g, _) in &gs {
        let _ = write!(s, ",{g}_N");
    }
    s.push('\n');
    for e in sweep {
        let (t, p) = (&e.measures.tf, &e.measures.pf);
        let _ = write!(
            s,
            "{:.3},{:.4},{:.4},{:.4},{:.4},{:.4},{:.4},{:.4},{:.4},{:.4},{:.4},{:.4},{:.4},{:.4},{:.4},{:.4},{},{},{:.2e},{:.2e},{:.3}",
            e.flexion.to_degrees(),
            t.flexion.to_degrees(),
            t.ml * 1e3,
            t.ap * 1e3,
            t.si * 1e3,
            t.aa.to_degrees(),
            t.ie.to_degrees(),
            p.ml * 1e3,
            p.ap * 1e3,
            p.si * 1e3,
            p.fe.to_degrees(),
            p.aa.to_degrees(),
            p.ie.to_degrees(),
            e.tibia_translation.x * 1e3,
            e.tibia_translation.y * 1e3,
            e.tibia_translation.z * 1e3,
            e.iterations,
            e.evaluations,
            e.residual_force,
            e.residual_moment,
            e.tendon_force
        );
        for site in &e.sites {
            let _ = write!(
                s,
                ",{:.4},{:.3},{:.4}",
                site.force.norm(),
                site.contact_area * 1e6,
                site.peak_pressure * 1e-6
            );
        }
        for f in group_forces(knee, e) {
            let _ = write!(s, ",{f:.4}");
        }
        s.push('\n');
    }
    s
}

/// Per-degree tension of every bundle (N).
pub fn bundle_table(knee: &PassiveKnee, sweep: &[Equilibrium]) -> String {
    let mut s = String::from("flexion_deg");
    for b in &knee.bundles {
        let _ = write!(s, ",{}_N", b.name);
    }
    s.push('\n');
    for e in sweep {
        let _ = write!(s, "{:.3}", e.flexion.to_degrees());
        for f in &e.bundle_forces {
            let _ = write!(s, ",{f:.4}");
        }
        s.push('\n');
    }
    s
}

/// The coupling curves: knee flexion (deg) then every other knee and
/// patellofemoral coordinate of the model, by its model name, in the
/// model's units (rad for rotations, m for translations), so that a
/// coordinate table can be interpolated at any flexion.
pub fn coupling_table(knee: &PassiveKnee, sweep: &[Equilibrium]) -> String {
    let coords = coupled_coordinates(knee);
    let mut s = String::from("flexion_deg");
    for &c in &coords {
        let _ = write!(s, ",{}", knee.model.coordinates[c].name);
    }
    s.push('\n');
    for e in sweep {
        let _ = write!(s, "{:.3}", e.flexion.to_degrees());
        for &c in &coords {
            let _ = write!(s, ",{:.9e}", e.q[c]);
        }
        s.push('\n');
    }
    s
}

/// Knee secondary coordinates, then the patellofemoral ones.
pub fn coupled_coordinates(knee: &PassiveKnee) -> Vec<usize> {
    let mut v: Vec<usize> = knee.tibiofemoral.to_vec();
    v.extend(knee.patellar_coordinates());
    v
}

/// Range of a measure over the sweep: (min, at flexion deg, max, at deg).
pub fn range_of(sweep: &[Equilibrium], f: impl Fn(&Equilibrium) -> f64) -> (f64, f64, f64, f64) {
    let mut r = (f64::INFINITY, 0.0, f64::NEG_INFINITY, 0.0);
    for e in sweep {
        let v = f(e);
        if v < r.0 {
            r.0 = v;
            r.1 = e.flexion.to_degrees();
        }
        if v > r.2 {
            r.2 = v;
            r.3 = e.flexion.to_degrees();
        }
    }
    r
}

/// A short text summary: tibial internal rotation and anterior translation
/// (clinical, and from the flexion axis) over the range (relative to the
/// first pose, too), and the largest
/// tension of each ligament and of its strongest bundle.
pub fn summary(knee: &PassiveKnee, sweep: &[Equilibrium]) -> String {
    let mut s = String::new();
    let Some(first) = sweep.first() else { return s };
    let last = &sweep[sweep.len() - 1];
    let iterations: usize = sweep.iter().map(|e| e.iterations).sum();
    let worst_f = sweep.iter().map(|e| e.residual_force).fold(0.0, f64::max);
    let worst_m = sweep.iter().map(|e| e.residual_moment).fold(0.0, f64::max);
    let _ = writeln!(s, "{} poses from {:.1} to {:.1} deg, all converged; {} Newton iterations in all; largest residuals {:.2e} N, {:.2e} N m", sweep.len(), first.flexion.to_degrees(), last.flexion.to_degrees(), iterations, worst_f, worst_m);
    let ie = range_of(sweep, |e| e.measures.tf.ie.to_degrees());
    let ap = range_of(sweep, |e| e.measures.tf.ap * 1e3);
    let _ = writeln!(s, "tibial internal rotation: {:.2} deg at {:.0} deg flexion .. {:.2} deg at {:.0}; {:.2} at the start, {:.2} at the end (change {:+.2} deg)", ie.0, ie.1, ie.2, ie.3, first.measures.tf.ie.to_degrees(), last.measures.tf.ie.to_degrees(), (last.measures.tf.ie - first.measures.tf.ie).to_degrees());
    let _ = writeln!(s, "tibial anterior translation: {:.2} mm at {:.0} deg .. {:.2} mm at {:.0}; {:.2} at the start, {:.2} at the end (change {:+.2} mm)", ap.0, ap.1, ap.2, ap.3, first.measures.tf.ap * 1e3, last.measures.tf.ap * 1e3, (last.measures.tf.ap - first.measures.tf.ap) * 1e3);
    let at = range_of(sweep, |e| e.tibia_translation.x * 1e3);
    let _ = writeln!(s, "tibial anterior translation from the flexion axis (joint translation in tibial axes): {:.2} mm at {:.0} deg .. {:.2} mm at {:.0}; {:.2} at the start, {:.2} at the end (change {:+.2} mm)", at.0, at.1, at.2, at.3, first.tibia_translation.x * 1e3, last.tibia_translation.x * 1e3, (last.tibia_translation.x - first.tibia_translation.x) * 1e3);
    let _ = writeln!(
        s,
        "largest tension per ligament (sum of bundles), at flexion; strongest bundle:"
    );
    for (gi, (g, ks)) in groups(knee).iter().enumerate() {
        let (f, at) = sweep
            .iter()
            .map(|e| (group_forces(knee, e)[gi], e.flexion.to_degrees()))
            .fold((0.0, 0.0), |a, b| if b.0 > a.0 { b } else { a });
        let (bf, bk, bat) = ks
            .iter()
            .flat_map(|&k| {
                sweep
                    .iter()
                    .map(move |e| (e.bundle_forces[k], k, e.flexion.to_degrees()))
            })
            .fold((0.0, ks[0], 0.0), |a, b| if b.0 > a.0 { b } else { a });
        let _ = writeln!(
            s,
            "  {g:6} {f:8.2} N at {at:5.1} deg; {} {bf:.2} N at {bat:.1} deg",
            knee.bundles[bk].name
        );
    }
    let (tmin, _, tmax, tat) = range_of(sweep, |e| e.tendon_force);
    if knee.free_patella {
        let _ = writeln!(
            s,
            "  PT (rigid tendon reaction) {tmin:.2} .. {tmax:.2} N (largest at {tat:.1} deg)"
        );
    }
    s
}
