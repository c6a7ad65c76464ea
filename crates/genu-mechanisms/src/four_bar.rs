//! The sagittal cross four-bar of the knee (cruciates as links).
//!
//! **Frame and links.** The tibia is the frame link of the kinematics: the
//! tibial frame has its origin at `a` (PCL tibial attachment), x anterior
//! along the tibial link `a -> d` (d = ACL tibial attachment), y proximal,
//! viewed from the lateral side of a right knee (z lateral). The femur is
//! the coupler `b c` (b = PCL femoral, c = ACL femoral attachment). ACL =
//! `d c`, PCL = `a b`; the crossed assembly branch is used throughout.
//!
//! **Flexion angle.** Full extension is the configuration in which the
//! femoral link `b -> c` points posterior-proximal at 130 deg from the
//! tibial link `a -> d`: the femoral shaft (fixed in the coupler at 40 deg to
//! the femoral link, the usual inclination of the notch roof) is then
//! perpendicular to the tibial link, i.e. parallel to the tibial shaft.
//! Flexion is the rotation of the femur relative to the tibia from there,
//! positive when the femoral shaft turns posteriorly (counter-clockwise seen
//! from lateral): `flexion = angle(b -> c) - 130 deg`.
//!
//! **Positions** come from the Freudenstein equation with the PCL angle
//! `beta` (of `a -> b`) as input and the ACL angle `alpha` (of `d -> c`) as
//! output, solved in closed form; the PCL angle for a given flexion is found
//! by bisection on the closed-form coupler angle, so every position is a
//! Freudenstein solution and the link lengths are kept to round-off.
//!
//! **Statics.** For the statics the femur is the ground. The anterior
//! tibial load is a force on the tibia parallel to the tibial link, pointing
//! anteriorly (`a -> d`), applied at the midpoint of `a d` (the centre of the
//! plateau in this model). The one degree of freedom is held by a pure
//! flexion moment between femur and tibia (an unknown action, the muscles'
//! or the rig's). Action graph: femur(0), ACL(1), PCL(2), tibia(3); revolute
//! couplings c, d, b, a (2 actions each), the load (1, primary) and the
//! moment (1): 10 actions, 3 cuts of 3 equations, 1 primary.
//! Because the load is horizontal in the tibial frame, the cruciates'
//! proximal components must cancel, so one of the two links is in
//! compression (the rigid-link model carries what the articular contact
//! carries in the knee); forces are reported as tension positive.

use crate::davies::{self, ActionGraph, Coupling};
use crate::{MechError, Result, Table, MM};
use nalgebra::{Vector2, Vector3};
use std::f64::consts::PI;

/// Link lengths (m) and the femoral-shaft convention of the four-bar.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FourBar {
    /// ACL, d c.
    pub acl: f64,
    /// PCL, a b.
    pub pcl: f64,
    /// Femoral link, b c.
    pub femoral: f64,
    /// Tibial link, a d.
    pub tibial: f64,
    /// Angle of `b -> c` from `a -> d` at full extension (rad).
    pub extension_coupler_angle: f64,
}

impl Default for FourBar {
    /// docs/method.md section 10: cd 24.6, ab 25.7, bc 13, ad 22 mm.
    fn default() -> Self {
        FourBar {
            acl: 24.6e-3,
            pcl: 25.7e-3,
            femoral: 13.0e-3,
            tibial: 22.0e-3,
            extension_coupler_angle: 130f64.to_radians(),
        }
    }
}

/// Joint positions in the tibial frame (m).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pose {
    /// Flexion of the femur relative to the tibia from full extension (rad).
    pub flexion: f64,
    /// PCL angle (input of the Freudenstein equation).
    pub beta: f64,
    /// ACL angle (output).
    pub alpha: f64,
    /// PCL tibial attachment, the origin (m).
    pub a: Vector2<f64>,
    /// PCL femoral attachment (m).
    pub b: Vector2<f64>,
    /// ACL femoral attachment (m).
    pub c: Vector2<f64>,
    /// ACL tibial attachment (m).
    pub d: Vector2<f64>,
}

impl Pose {
    /// Point of application of the anterior tibial load: midpoint of a d.
    pub fn load_point(&self) -> Vector2<f64> {
        (self.a + self.d) * 0.5
    }
}

/// Wraps to (-pi, pi].
fn wrap(x: f64) -> f64 {
    let y = (x + PI).rem_euclid(2.0 * PI) - PI;
    if y <= -PI {
        y + 2.0 * PI
    } else {
        y
    }
}

impl FourBar {
    /// Freudenstein: `K1 cos(alpha) - K2 cos(beta) + K3 = cos(beta - alpha)`
    /// with K1 = ad/ab, K2 = ad/cd, K3 = (ab^2 - bc^2 + cd^2 + ad^2)/(2 ab cd).
    /// Returns the crossed-branch ACL angle, or None where the linkage does
    /// not assemble.
    pub fn freudenstein(&self, beta: f64) -> Option<f64> {
        let (a, b, c, d) = (self.pcl, self.femoral, self.acl, self.tibial);
        let k1 = d / a;
        let k2 = d / c;
        let k3 = (a * a - b * b + c * c + d * d) / (2.0 * a * c);
        // (cos beta - K1) cos alpha + sin beta sin alpha = K3 - K2 cos beta
        let p = beta.cos() - k1;
        let q = beta.sin();
        let r = k3 - k2 * beta.cos();
        let h = p.hypot(q);
        if h == 0.0 || r.abs() > h {
            return None;
        }
        Some(q.atan2(p) + (r / h).acos())
    }

    fn pose_at_beta(&self, beta: f64) -> Option<Pose> {
        let alpha = self.freudenstein(beta)?;
        let a = Vector2::zeros();
        let d = Vector2::new(self.tibial, 0.0);
        let b = Vector2::new(beta.cos(), beta.sin()) * self.pcl;
        let c = d + Vector2::new(alpha.cos(), alpha.sin()) * self.acl;
        let coupler = (c.y - b.y).atan2(c.x - b.x);
        Some(Pose {
            flexion: wrap(coupler - self.extension_coupler_angle),
            beta,
            alpha,
            a,
            b,
            c,
            d,
        })
    }

    /// Positions at a flexion angle (rad), by bisection on the PCL angle over
    /// the crossed branch.
    pub fn assemble(&self, flexion: f64) -> Result<Pose> {
        let err = |why: String| MechError::Assembly {
            mechanism: "four-bar",
            angle_deg: flexion.to_degrees(),
            why,
        };
        let g = |beta: f64| self.pose_at_beta(beta).map(|p| wrap(p.flexion - flexion));
        let n = 720;
        let mut prev: Option<(f64, f64)> = None;
        for i in 0..=n {
            let beta = PI * i as f64 / n as f64;
            let gi = g(beta);
            if let (Some((b0, g0)), Some(g1)) = (prev, gi) {
                if g0 <= 0.0 && g1 > 0.0 && g0 > -1.0 && g1 < 1.0 {
                    let (mut lo, mut hi) = (b0, beta);
                    for _ in 0..200 {
                        let mid = 0.5 * (lo + hi);
                        if mid <= lo || mid >= hi {
                            break;
                        }
                        match g(mid) {
                            Some(v) if v <= 0.0 => lo = mid,
                            Some(_) => hi = mid,
                            None => return Err(err("lost assembly inside a bracket".into())),
                        }
                    }
                    let (glo, ghi) = (
                        g(lo).unwrap_or(f64::MAX).abs(),
                        g(hi).unwrap_or(f64::MAX).abs(),
                    );
                    let beta = if glo <= ghi { lo } else { hi };
                    return self
                        .pose_at_beta(beta)
                        .ok_or_else(|| err("no assembly at the root".into()));
                }
            }
            prev = gi.map(|v| (beta, v));
        }
        Err(err(
            "no crossed-branch configuration reaches this flexion".into()
        ))
    }

    /// Largest deviation (m) of the four link lengths from their nominal values.
    pub fn length_error(&self, p: &Pose) -> f64 {
        [
            ((p.d - p.a).norm() - self.tibial),
            ((p.b - p.a).norm() - self.pcl),
            ((p.c - p.b).norm() - self.femoral),
            ((p.c - p.d).norm() - self.acl),
        ]
        .iter()
        .fold(0.0f64, |m, e| m.max(e.abs()))
    }
}

/// Instant centre of the femur relative to the tibia: the crossing of the
/// lines of the cruciates (tibial frame, m).
pub fn instant_centre(p: &Pose) -> Result<Vector2<f64>> {
    let (u, w) = (p.b - p.a, p.c - p.d);
    let det = u.x * w.y - u.y * w.x;
    if det.abs() < 1e-15 {
        return Err(MechError::Singular {
            what: format!("four-bar at {:.2} deg", p.flexion.to_degrees()),
            why: "parallel cruciates: no instant centre".into(),
        });
    }
    // a + s u = d + r w
    let dd = p.d - p.a;
    let s = (dd.x * w.y - dd.y * w.x) / det;
    Ok(p.a + u * s)
}

/// Forces of the four-bar under the anterior tibial load.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Statics {
    /// ACL axial force, tension positive (N).
    pub acl: f64,
    /// PCL axial force, tension positive (N).
    pub pcl: f64,
    /// Flexion moment of femur on tibia holding the position (N m, +z lateral).
    pub moment: f64,
}

/// The four-bar's action graph at a pose (tibial-frame coordinates).
pub fn action_graph(p: &Pose) -> ActionGraph {
    let pin = |q: Vector2<f64>| {
        vec![
            davies::planar_force([q.x, q.y], [1.0, 0.0]),
            davies::planar_force([q.x, q.y], [0.0, 1.0]),
        ]
    };
    let l = p.load_point();
    let cp = |name: &str, from, to, actions| Coupling {
        name: name.into(),
        from,
        to,
        actions,
    };
    ActionGraph {
        bodies: 4,
        lambda: 3,
        couplings: vec![
            cp("c", 0, 1, pin(p.c)),
            cp("d", 1, 3, pin(p.d)),
            cp("b", 0, 2, pin(p.b)),
            cp("a", 2, 3, pin(p.a)),
            cp(
                "load",
                0,
                3,
                vec![davies::planar_force([l.x, l.y], [1.0, 0.0])],
            ),
            cp("moment", 0, 3, vec![davies::planar_moment()]),
        ],
    }
}

/// Statics by the Davies cut-set method; returns the forces and the cut
/// residual.
pub fn statics_davies(p: &Pose, load: f64) -> Result<(Statics, f64)> {
    let g = action_graph(p);
    let idx = |n: &str, k| {
        g.action_index(n, k)
            .ok_or_else(|| MechError::Graph(format!("no action {n}[{k}]")))
    };
    let s = davies::solve(&g, &[(idx("load", 0)?, load)])?;
    let f_d = Vector2::new(s.actions[idx("d", 0)?], s.actions[idx("d", 1)?]);
    let f_a = Vector2::new(s.actions[idx("a", 0)?], s.actions[idx("a", 1)?]);
    let acl = f_d.dot(&(p.c - p.d).normalize());
    let pcl = f_a.dot(&(p.b - p.a).normalize());
    Ok((
        Statics {
            acl,
            pcl,
            moment: s.actions[idx("moment", 0)?],
        },
        s.residual,
    ))
}

/// Independent Newton-Euler solution: ACL and PCL are two-force members, so
/// the tibia's free body has three unknowns (two link tensions and the
/// moment), solved by Cramer's rule.
pub fn statics_newton_euler(p: &Pose, load: f64) -> Result<Statics> {
    let ua = (p.c - p.d).normalize();
    let up = (p.b - p.a).normalize();
    let cross = |r: Vector2<f64>, f: Vector2<f64>| r.x * f.y - r.y * f.x;
    // x: ua.x T_A + up.x T_P = -F ; y: ua.y T_A + up.y T_P = 0
    let det = ua.x * up.y - up.x * ua.y;
    if det.abs() < 1e-12 {
        return Err(MechError::Singular {
            what: "four-bar tibia free body".into(),
            why: "cruciates parallel".into(),
        });
    }
    let acl = (-load * up.y) / det;
    let pcl = (ua.x * 0.0 - ua.y * -load) / det;
    // Moments about the origin: the load acts along x through the load point.
    let l = p.load_point();
    let moment = -(cross(p.d, ua * acl) + cross(p.a, up * pcl) + cross(l, Vector2::new(load, 0.0)));
    Ok(Statics { acl, pcl, moment })
}

/// Result of the elastic correction at one flexion and load.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Elastic {
    /// The reassembled pose.
    pub pose: Pose,
    /// Cruciate forces and holding moment at that pose.
    pub forces: Statics,
    /// Stretched ACL length (m).
    pub acl_length: f64,
    /// Stretched PCL length (m).
    pub pcl_length: f64,
    /// Iterations until the positions settled.
    pub iterations: usize,
    /// Last change of the joint positions (m).
    pub last_step: f64,
}

/// Ligament stiffnesses of the elastic correction (N/m).
pub const K_ACL: f64 = 121.91e3;
/// PCL stiffness (N/m).
pub const K_PCL: f64 = 143.88e3;

/// Elastic correction: the cruciates stretch by force / stiffness, the
/// linkage is reassembled at the same flexion and the forces recomputed,
/// until the joint positions change less than `tol` (m).
pub fn elastic(fb: &FourBar, flexion: f64, load: f64, tol: f64) -> Result<Elastic> {
    let mut cur = *fb;
    let mut pose = fb.assemble(flexion)?;
    for it in 1..=200 {
        let (f, _) = statics_davies(&pose, load)?;
        cur.acl = fb.acl + f.acl / K_ACL;
        cur.pcl = fb.pcl + f.pcl / K_PCL;
        let next = cur.assemble(flexion)?;
        let step = [(next.b - pose.b).norm(), (next.c - pose.c).norm()]
            .iter()
            .fold(0.0f64, |m, v| m.max(*v));
        pose = next;
        if step < tol {
            let (forces, _) = statics_davies(&pose, load)?;
            return Ok(Elastic {
                pose,
                forces,
                acl_length: cur.acl,
                pcl_length: cur.pcl,
                iterations: it,
                last_step: step,
            });
        }
    }
    Err(MechError::NoConvergence {
        mechanism: "four-bar elastic correction",
        angle_deg: flexion.to_degrees(),
        residual: f64::NAN,
    })
}

/// Anterior tibial loads of the in situ analysis (N).
pub const LOADS: [f64; 5] = [22.0, 44.0, 66.0, 88.0, 110.0];

/// The tables of `genu mechanism four-bar`: positions 0-140 deg, rigid
/// statics (Davies and Newton-Euler) and the elastic correction at 0-90 deg.
pub fn tables(fb: &FourBar) -> Result<Vec<Table>> {
    let mut pos = Table::new(
        "four_bar_positions",
        &[
            "flexion_deg",
            "pcl_angle_deg",
            "acl_angle_deg",
            "bx_mm",
            "by_mm",
            "cx_mm",
            "cy_mm",
            "instant_centre_x_mm",
            "instant_centre_y_mm",
            "max_length_error_mm",
        ],
    );
    for i in 0..=14 {
        let f = (10.0 * i as f64).to_radians();
        let p = fb.assemble(f)?;
        let ic = instant_centre(&p)?;
        pos.push_numbers(
            &[
                p.flexion.to_degrees(),
                p.beta.to_degrees(),
                p.alpha.to_degrees(),
                p.b.x * MM,
                p.b.y * MM,
                p.c.x * MM,
                p.c.y * MM,
                ic.x * MM,
                ic.y * MM,
            ],
            4,
        );
        if let Some(r) = pos.rows.last_mut() {
            r.push(format!("{:.2e}", fb.length_error(&p) * MM));
        }
    }
    let mut st = Table::new(
        "four_bar_statics",
        &[
            "flexion_deg",
            "load_N",
            "acl_tension_N",
            "pcl_tension_N",
            "moment_Nm",
            "davies_minus_newton_euler_N",
            "acl_tension_elastic_N",
            "pcl_tension_elastic_N",
            "acl_length_mm",
            "pcl_length_mm",
            "anterior_tibial_translation_mm",
            "iterations",
        ],
    );
    for i in 0..=9 {
        let f = (10.0 * i as f64).to_radians();
        let p = fb.assemble(f)?;
        for &load in &LOADS {
            let (dv, _) = statics_davies(&p, load)?;
            let ne = statics_newton_euler(&p, load)?;
            let diff = (dv.acl - ne.acl).abs().max((dv.pcl - ne.pcl).abs());
            let el = elastic(fb, f, load, 1e-9)?;
            // Tibia relative to femur: minus the femoral link midpoint's shift.
            let shift = -(((el.pose.b + el.pose.c) - (p.b + p.c)) * 0.5).x;
            let mut row: Vec<String> = [f.to_degrees(), load, dv.acl, dv.pcl, dv.moment]
                .iter()
                .map(|v| crate::table::fixed(*v, 4))
                .collect();
            row.push(format!("{diff:.2e}"));
            row.extend(
                [
                    el.forces.acl,
                    el.forces.pcl,
                    el.acl_length * MM,
                    el.pcl_length * MM,
                    shift * MM,
                ]
                .iter()
                .map(|v| crate::table::fixed(*v, 4)),
            );
            row.push(el.iterations.to_string());
            st.push_cells(row);
        }
    }
    Ok(vec![pos, st])
}

/// The tibia's equilibrium residual (N, N m) for given forces: sum of the
/// link forces, the load and the moment on the tibia.
pub fn tibia_residual(p: &Pose, load: f64, s: &Statics) -> f64 {
    let ua = (p.c - p.d).normalize();
    let up = (p.b - p.a).normalize();
    let l = p.load_point();
    let f = ua * s.acl + up * s.pcl + Vector2::new(load, 0.0);
    let to3 = |v: Vector2<f64>| Vector3::new(v.x, v.y, 0.0);
    let m = to3(p.d).cross(&to3(ua * s.acl))
        + to3(p.a).cross(&to3(up * s.pcl))
        + to3(l).cross(&Vector3::new(load, 0.0, 0.0));
    f.norm().max((m.z + s.moment).abs())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn freudenstein_keeps_link_lengths_0_to_140() {
        let fb = FourBar::default();
        for i in 0..=140 {
            let f = (i as f64).to_radians();
            let p = fb.assemble(f).unwrap();
            assert!(
                (p.flexion - f).abs() < 1e-12,
                "flexion {} vs {}",
                p.flexion,
                f
            );
            let e = fb.length_error(&p) * MM;
            assert!(e < 1e-12, "length error {e:e} mm at {i} deg");
        }
    }

    #[test]
    fn instant_centre_has_no_velocity() {
        // The femur's points move (relative to the tibia) as a rotation about
        // the instant centre: velocities of b and c are normal to the rays.
        let fb = FourBar::default();
        let h = 1e-7;
        let (p0, p1) = (fb.assemble(0.6 - h).unwrap(), fb.assemble(0.6 + h).unwrap());
        let ic = instant_centre(&fb.assemble(0.6).unwrap()).unwrap();
        for (q0, q1) in [(p0.b, p1.b), (p0.c, p1.c)] {
            let v = (q1 - q0) / (2.0 * h);
            let r = (q0 + q1) * 0.5 - ic;
            assert!(
                v.dot(&r).abs() < 1e-6 * v.norm() * r.norm(),
                "{}",
                v.dot(&r)
            );
        }
    }

    #[test]
    fn extension_pose_matches_convention() {
        let fb = FourBar::default();
        let p = fb.assemble(0.0).unwrap();
        let bc = p.c - p.b;
        assert!((bc.y.atan2(bc.x) - 130f64.to_radians()).abs() < 1e-12);
        // Crossed: c posterior of b, both above the plateau.
        assert!(p.c.x < p.b.x && p.b.y > 0.0 && p.c.y > 0.0);
    }

    #[test]
    fn davies_equals_newton_euler_and_balances_the_tibia() {
        // Every degree 0-90, rigid and elastically corrected geometry.
        let fb = FourBar::default();
        for i in 0..=90 {
            let f = (i as f64).to_radians();
            let rigid = fb.assemble(f).unwrap();
            let stretched = elastic(&fb, f, 110.0, 1e-9).unwrap().pose;
            for (p, &load) in [rigid, stretched]
                .iter()
                .flat_map(|p| LOADS.iter().map(move |l| (p, l)))
            {
                let (dv, res) = statics_davies(p, load).unwrap();
                let ne = statics_newton_euler(p, load).unwrap();
                assert!(res < 1e-9);
                assert!((dv.acl - ne.acl).abs() < 1e-9, "{dv:?} {ne:?}");
                assert!((dv.pcl - ne.pcl).abs() < 1e-9);
                assert!((dv.moment - ne.moment).abs() < 1e-9);
                assert!(tibia_residual(p, load, &dv) < 1e-9);
                // The anterior drawer is resisted by ACL tension.
                assert!(dv.acl > 0.0);
            }
        }
    }

    #[test]
    fn davies_link_forces_are_axial() {
        // The pins at both ends of a cruciate must transmit a force along it:
        // the transverse component of the Davies joint force vanishes.
        let p = FourBar::default().assemble(0.5).unwrap();
        let g = action_graph(&p);
        // docs/method.md section 10: 3 cuts, 10 actions, 1 primary.
        assert_eq!(g.cutset_matrix().unwrap().nrows(), 3);
        assert_eq!(g.action_count(), 10);
        let s = davies::solve(&g, &[(g.action_index("load", 0).unwrap(), 50.0)]).unwrap();
        let f_d = Vector2::new(s.actions[2], s.actions[3]);
        let n = (p.c - p.d).normalize();
        assert!((f_d.x * n.y - f_d.y * n.x).abs() < 1e-9);
    }

    #[test]
    fn elastic_correction_converges_and_stretches_the_acl() {
        let fb = FourBar::default();
        let e = elastic(&fb, 30f64.to_radians(), 110.0, 1e-9).unwrap();
        assert!(e.last_step < 1e-9);
        // Fixed point: the forces at the converged pose give back its link
        // lengths to within the position tolerance.
        assert!(
            (e.acl_length - fb.acl - e.forces.acl / K_ACL).abs() < 1e-9,
            "{:e}",
            e.acl_length - fb.acl - e.forces.acl / K_ACL
        );
        assert!((e.pcl_length - fb.pcl - e.forces.pcl / K_PCL).abs() < 1e-9);
        assert!(e.acl_length > fb.acl);
    }
}
