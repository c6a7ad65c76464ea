//! The one-DOF spatial knee mechanism built from the feature points.
//!
//! **Constraint set (5 constraints, 1 DOF).** The femur is fixed; the tibia
//! moves relative to it.
//! 1. *Medial condyle: spherical pair at B (3 constraints).* The medial
//!    femoral condyle is a sphere about B that contacts the tibia at the
//!    tibial point A, and the tibial surface at A is tangent to that sphere
//!    (its normal is A -> B). A sphere that stays tangent to the tibia at the
//!    same tibial point keeps its centre fixed in the tibia, so B is a point
//!    of both bones: a ball joint, the medial pivot of the knee. Only the
//!    direction A -> B matters, not the radius (|AB| = 27.1 mm in the data,
//!    larger than the fitted condyle radius of docs/method.md section 10, 21-22 mm; the
//!    difference is consistent with cartilage and meniscus between the
//!    condyle surface and the tibial bone point, and does not enter the
//!    kinematics).
//! 2. *Lateral condyle on the lateral plateau (1 constraint).* The lateral
//!    sphere about B' stays tangent to a tibial plane. The plane is parallel
//!    to the medial tangent plane at A (one plateau slope for both
//!    compartments) and touches the fitted lateral sphere at full
//!    extension; the constraint keeps B' at the lateral radius from it (the
//!    radius value again does not change the motion, only where the contact
//!    is).
//! 3. *Isometric ACL (1 constraint):* |C D| constant.
//!
//! **Kinematics by product of exponentials.** Three unit revolute twists
//! through B: e1 = flexion axis (the medial direction of B' -> B, projected
//! normal to the tibial long axis), e2 = e3 x e1 (posterior: valgus, i.e.
//! abduction of the tibia, positive), e3 = tibial long axis (z of the data,
//! proximal: internal rotation of the tibia positive for this right knee).
//! Tibial pose `T = exp(xi1 th1) exp(xi2 th2) exp(xi3 th3)` from the
//! full-extension data pose; th1 is the flexion (driven), th2 and th3 close
//! the two scalar constraints (2 and 3) by Newton's method with the spatial
//! Jacobian. Since every axis passes through B, constraint 1 holds exactly
//! by construction.
//!
//! **Statics.** Along the path the tibia is loaded by the ACL (tension,
//! unknown), the lateral contact (normal force along the plateau normal,
//! unknown), the medial pair (a force through B, 3 unknowns), a flexion
//! moment about e1 (unknown: what holds the angle) and the PCL, MCL and LCL
//! as tension-only linear springs `F = k max(0, L - L_ext + delta)`. The ACL
//! pretension P fixes `delta`: at full extension the ACL carries P, and the
//! three springs share one pre-elongation delta; the moment balance about B
//! at extension (3 equations) gives delta, the lateral contact force and
//! the holding moment there. At every other angle the moment balance about B
//! gives ACL tension, lateral contact force and flexion moment; the force
//! balance gives the medial reaction.

use crate::data::{AclVariant, FeaturePoints};
use crate::poe::{self, Twist};
use crate::sphere_fit::{fit_sphere, sample_cap, Sphere};
use crate::{MechError, Result, Table, MM};
use nalgebra::{Isometry3, Matrix2, Matrix3, Point3, Vector2, Vector3};

/// The condyle radii of docs/method.md section 10 used to sample the condyle surfaces (m).
pub const MEDIAL_RADIUS: f64 = 21.5e-3;
/// Lateral condyle radius (m).
pub const LATERAL_RADIUS: f64 = 23.5e-3;
/// Spring stiffnesses (N/m).
pub const K_PCL: f64 = 192.85e3;
/// MCL spring stiffness (N/m).
pub const K_MCL: f64 = 260.55e3;
/// LCL spring stiffness (N/m).
pub const K_LCL: f64 = 29.03e3;
/// ACL pretensions of the statics (N).
pub const PRETENSIONS: [f64; 4] = [20.0, 40.0, 60.0, 80.0];

/// The assembled mechanism: feature points, fitted condyles, twists.
#[derive(Debug, Clone)]
pub struct Mechanism {
    /// The feature points (m).
    pub pts: FeaturePoints,
    /// The fitted medial condyle sphere.
    pub medial: Sphere,
    /// The fitted lateral condyle sphere.
    pub lateral: Sphere,
    /// e1 (flexion, medial), e2 (valgus, posterior), e3 (internal, proximal).
    pub axes: [Vector3<f64>; 3],
    /// Unit twists of the three rotations about `axes`.
    pub twists: [Twist; 3],
    /// ACL length, constant along the path (m).
    pub acl_length: f64,
    /// Tibial plateau normal (tibia to femur) at full extension.
    pub normal: Vector3<f64>,
    /// A point of the lateral plateau plane at full extension (tibial).
    pub lateral_plane_point: Vector3<f64>,
}

/// One pose of the mechanism.
#[derive(Debug, Clone, Copy)]
pub struct Pose {
    /// th1, th2, th3 (rad).
    pub flexion: f64,
    /// Valgus rotation th2 (rad).
    pub valgus: f64,
    /// Internal rotation th3 (rad).
    pub internal: f64,
    /// Tibia relative to the femur (maps full-extension tibial points).
    pub tibia: Isometry3<f64>,
    /// Largest constraint residual (m).
    pub residual: f64,
}

fn tp(g: &Isometry3<f64>, p: &Vector3<f64>) -> Vector3<f64> {
    (g * Point3::from(*p)).coords
}

impl Mechanism {
    /// Builds the mechanism; the condyle spheres are fitted to surface points
    /// sampled on their posterior-distal caps about the given centres.
    pub fn new(pts: FeaturePoints, acl: Option<AclVariant>) -> Result<Self> {
        let mut pts = pts;
        if let Some(v) = acl {
            pts.c = v.c;
            pts.d = v.d;
        }
        let cap_axis = Vector3::new(0.0, 1.0, -1.0); // posterior-distal
        let medial = fit_sphere(&sample_cap(pts.b, MEDIAL_RADIUS, cap_axis, 1.0, 400))?;
        let lateral = fit_sphere(&sample_cap(pts.b_lat, LATERAL_RADIUS, cap_axis, 1.0, 400))?;
        let e3 = Vector3::z();
        let ml = medial.centre - lateral.centre;
        let e1 = (ml - e3 * e3.dot(&ml)).normalize();
        let e2 = e3.cross(&e1);
        let b = medial.centre;
        let twists = [
            Twist::revolute(e1, b),
            Twist::revolute(e2, b),
            Twist::revolute(e3, b),
        ];
        let normal = (medial.centre - pts.a).normalize();
        let lateral_plane_point = lateral.centre - normal * lateral.radius;
        Ok(Mechanism {
            acl_length: (pts.c - pts.d).norm(),
            pts,
            medial,
            lateral,
            axes: [e1, e2, e3],
            twists,
            normal,
            lateral_plane_point,
        })
    }

    /// Constraint residuals (ACL length error, lateral height error) and
    /// their Jacobian with respect to (th2, th3).
    fn closure(&self, th: [f64; 3]) -> (Isometry3<f64>, Vector2<f64>, Matrix2<f64>) {
        let (g, cols) = poe::product(&self.twists, &th);
        let c = tp(&g, &self.pts.c);
        let dc = c - self.pts.d;
        let len = dc.norm();
        let u = dc / len;
        let n = g.rotation * self.normal;
        let q = tp(&g, &self.lateral_plane_point);
        let bl = self.lateral.centre;
        let r = Vector2::new(
            len - self.acl_length,
            n.dot(&(bl - q)) - self.lateral.radius,
        );
        let mut j = Matrix2::zeros();
        for k in 0..2 {
            let t = &cols[k + 1];
            j[(0, k)] = u.dot(&t.point_velocity(&c));
            j[(1, k)] = t.omega.cross(&n).dot(&(bl - q)) - n.dot(&t.point_velocity(&q));
        }
        (g, r, j)
    }

    /// Closes the mechanism at `flexion` by Newton's method from `guess`
    /// (valgus, internal).
    pub fn solve(&self, flexion: f64, guess: (f64, f64)) -> Result<Pose> {
        let mut x = Vector2::new(guess.0, guess.1);
        let mut last = f64::INFINITY;
        for _ in 0..60 {
            let (g, r, j) = self.closure([flexion, x[0], x[1]]);
            let res = r.amax();
            if res < 1e-14 {
                return Ok(Pose {
                    flexion,
                    valgus: x[0],
                    internal: x[1],
                    tibia: g,
                    residual: res,
                });
            }
            last = res;
            let step = j.lu().solve(&(-r)).ok_or_else(|| MechError::Singular {
                what: format!(
                    "spatial closure Jacobian at {:.2} deg",
                    flexion.to_degrees()
                ),
                why: "the two closing constraints are dependent".into(),
            })?;
            x += step;
        }
        Err(MechError::NoConvergence {
            mechanism: "spatial",
            angle_deg: flexion.to_degrees(),
            residual: last,
        })
    }

    /// The path from 0 to `max_deg` in `step_deg` steps by continuation.
    pub fn path(&self, max_deg: f64, step_deg: f64) -> Result<Vec<Pose>> {
        let n = (max_deg / step_deg).round() as usize;
        let mut out = Vec::with_capacity(n + 1);
        let mut guess = (0.0, 0.0);
        for i in 0..=n {
            let p = self.solve((step_deg * i as f64).to_radians(), guess)?;
            guess = (p.valgus, p.internal);
            out.push(p);
        }
        Ok(out)
    }

    /// Current femoral and tibial attachments of the springs PCL, MCL, LCL.
    fn springs(&self, pose: &Pose) -> [(Vector3<f64>, Vector3<f64>, f64); 3] {
        let g = &pose.tibia;
        [
            (self.pts.f, tp(g, &self.pts.e), K_PCL),
            (self.pts.m, tp(g, &self.pts.n), K_MCL),
            (self.pts.h, tp(g, &self.pts.g), K_LCL),
        ]
    }

    /// Lengths (m) of ACL, PCL, MCL, LCL at a pose.
    pub fn lengths(&self, pose: &Pose) -> [f64; 4] {
        let s = self.springs(pose);
        [
            (tp(&pose.tibia, &self.pts.c) - self.pts.d).norm(),
            (s[0].0 - s[0].1).norm(),
            (s[1].0 - s[1].1).norm(),
            (s[2].0 - s[2].1).norm(),
        ]
    }

    /// Posterior travel of the lateral contact over the tibial plateau from
    /// full extension, in tibial (full-extension) coordinates.
    pub fn lateral_contact_on_tibia(&self, pose: &Pose) -> Vector3<f64> {
        let (q, _) = self.lateral_contact(pose);
        (pose.tibia.inverse() * Point3::from(q)).coords - self.lateral_plane_point
    }

    /// Lateral contact point on the tibia (current position) and the plateau
    /// normal.
    fn lateral_contact(&self, pose: &Pose) -> (Vector3<f64>, Vector3<f64>) {
        let n = pose.tibia.rotation * self.normal;
        (self.lateral.centre - n * self.lateral.radius, n)
    }
}

/// Unit moment about B of a unit force along `dir` through `p`.
fn moment_about(b: &Vector3<f64>, p: &Vector3<f64>, dir: &Vector3<f64>) -> Vector3<f64> {
    (p - b).cross(dir)
}

/// Forces on the tibia at one pose (N, N m).
#[derive(Debug, Clone, Copy)]
pub struct Equilibrium {
    /// ACL tension (N).
    pub acl: f64,
    /// Spring tensions of PCL, MCL and LCL (N).
    pub springs: [f64; 3],
    /// Lateral contact force along the plateau normal (N).
    pub lateral_contact: f64,
    /// Force of the medial condyle on the tibia through B.
    pub medial_force: Vector3<f64>,
    /// Its compressive component along the plateau normal.
    pub medial_contact: f64,
    /// Flexion moment that holds the pose (N m).
    pub flexion_moment: f64,
}

/// The spring pre-elongation delta (m) that balances the pretension at full
/// extension, with the lateral contact force and holding moment there.
pub fn pretension_balance(m: &Mechanism, ext: &Pose, pretension: f64) -> Result<(f64, f64, f64)> {
    let b = m.medial.centre;
    let c = tp(&ext.tibia, &m.pts.c);
    let ua = (m.pts.d - c).normalize();
    let (q, n) = m.lateral_contact(ext);
    let mut spring_unit = Vector3::zeros();
    for (fem, tib, k) in m.springs(ext) {
        spring_unit += moment_about(&b, &tib, &(fem - tib).normalize()) * k;
    }
    let a = Matrix3::from_columns(&[spring_unit, moment_about(&b, &q, &(-n)), m.axes[0]]);
    let rhs = -moment_about(&b, &c, &ua) * pretension;
    let x = a.lu().solve(&rhs).ok_or_else(|| MechError::Singular {
        what: "spatial pretension balance".into(),
        why: "singular moment system".into(),
    })?;
    Ok((x[0], x[1], x[2]))
}

/// Equilibrium of the tibia at `pose` with spring pre-elongation `delta`.
pub fn equilibrium(
    m: &Mechanism,
    ext_lengths: &[f64; 4],
    pose: &Pose,
    delta: f64,
) -> Result<Equilibrium> {
    let b = m.medial.centre;
    let c = tp(&pose.tibia, &m.pts.c);
    let ua = (m.pts.d - c).normalize();
    let (q, n) = m.lateral_contact(pose);
    let mut springs = [0.0; 3];
    let mut known_m = Vector3::zeros();
    let mut known_f = Vector3::zeros();
    for (i, (fem, tib, k)) in m.springs(pose).into_iter().enumerate() {
        let l = (fem - tib).norm();
        let f = k * (l - ext_lengths[i + 1] + delta).max(0.0);
        springs[i] = f;
        let u = (fem - tib) / l;
        known_m += moment_about(&b, &tib, &u) * f;
        known_f += u * f;
    }
    let a = Matrix3::from_columns(&[
        moment_about(&b, &c, &ua),
        moment_about(&b, &q, &(-n)),
        m.axes[0],
    ]);
    let x = a
        .lu()
        .solve(&(-known_m))
        .ok_or_else(|| MechError::Singular {
            what: format!(
                "spatial equilibrium at {:.2} deg",
                pose.flexion.to_degrees()
            ),
            why: "singular moment system".into(),
        })?;
    let medial_force = -(known_f + ua * x[0] - n * x[1]);
    Ok(Equilibrium {
        acl: x[0],
        springs,
        lateral_contact: x[1],
        medial_force,
        medial_contact: -medial_force.dot(&n),
        flexion_moment: x[2],
    })
}

/// Full six-component wrench residual on the tibia about the origin (N and
/// N m summed as magnitudes), computed from scratch for the tests.
pub fn wrench_residual(m: &Mechanism, pose: &Pose, e: &Equilibrium) -> f64 {
    let c = tp(&pose.tibia, &m.pts.c);
    let ua = (m.pts.d - c).normalize();
    let (q, n) = m.lateral_contact(pose);
    let mut forces: Vec<(Vector3<f64>, Vector3<f64>)> = vec![
        (c, ua * e.acl),
        (q, -n * e.lateral_contact),
        (m.medial.centre, e.medial_force),
    ];
    for (i, (fem, tib, _)) in m.springs(pose).into_iter().enumerate() {
        forces.push((tib, (fem - tib).normalize() * e.springs[i]));
    }
    let f: Vector3<f64> = forces.iter().map(|(_, f)| f).sum();
    let mo: Vector3<f64> =
        forces.iter().map(|(p, f)| p.cross(f)).sum::<Vector3<f64>>() + m.axes[0] * e.flexion_moment;
    f.norm().max(mo.norm())
}

/// Min, max and full-extension value of a series.
fn stats(v: &[f64]) -> (f64, f64, f64) {
    (
        v.iter().cloned().fold(f64::INFINITY, f64::min),
        v.iter().cloned().fold(f64::NEG_INFINITY, f64::max),
        v[0],
    )
}

/// Summary of one variant: (min, max, extension) lengths of PCL, MCL, LCL (m)
/// and the internal rotation range (min, max, rad), and the ACL length drift.
#[derive(Debug, Clone, Copy)]
pub struct Summary {
    /// (min, max, full extension) lengths of PCL, MCL and LCL (m).
    pub lengths: [(f64, f64, f64); 3],
    /// Internal rotation range (min, max; rad).
    pub internal: (f64, f64),
    /// Valgus rotation range (min, max; rad).
    pub valgus: (f64, f64),
    /// Largest minus smallest ACL length along the path (m).
    pub acl_drift: f64,
}

/// The summary of a variant's path.
pub fn summarise(m: &Mechanism, path: &[Pose]) -> Summary {
    let ls: Vec<[f64; 4]> = path.iter().map(|p| m.lengths(p)).collect();
    let col = |k: usize| ls.iter().map(|l| l[k]).collect::<Vec<_>>();
    let ie: Vec<f64> = path.iter().map(|p| p.internal).collect();
    let va: Vec<f64> = path.iter().map(|p| p.valgus).collect();
    let acl = col(0);
    let (amin, amax, _) = stats(&acl);
    let (imin, imax, _) = stats(&ie);
    let (vmin, vmax, _) = stats(&va);
    Summary {
        lengths: [stats(&col(1)), stats(&col(2)), stats(&col(3))],
        internal: (imin, imax),
        valgus: (vmin, vmax),
        acl_drift: amax - amin,
    }
}

/// The closing note: min, max and full-extension lengths of PCL, MCL, LCL and
/// the rotation range, for the base ACL and the spread over the variants.
fn closing_note(base: &Summary, lo: &Summary, hi: &Summary, range: (f64, f64), n: usize) -> String {
    let mm = |v: f64| format!("{:.2}", v * MM);
    let deg = |v: f64| crate::table::fixed(v.to_degrees(), 2);
    let mut s = String::from(
        "Closing note (0-90 deg, lengths in mm, rotation in deg, internal positive):\n",
    );
    for (k, name) in ["PCL", "MCL", "LCL"].iter().enumerate() {
        let (a, b, c) = base.lengths[k];
        s.push_str(&format!(
            "  {name}: base min {} max {} extension {}",
            mm(a),
            mm(b),
            mm(c)
        ));
        if n > 0 {
            s.push_str(&format!(
                "; over {n} ACL variants min {}..{}, max {}..{}, extension {}..{}",
                mm(lo.lengths[k].0),
                mm(hi.lengths[k].0),
                mm(lo.lengths[k].1),
                mm(hi.lengths[k].1),
                mm(lo.lengths[k].2),
                mm(hi.lengths[k].2)
            ));
        }
        s.push('\n');
    }
    s.push_str(&format!(
        "  tibial rotation: base {} to {} (range {})",
        deg(base.internal.0),
        deg(base.internal.1),
        deg(base.internal.1 - base.internal.0)
    ));
    if n > 0 {
        s.push_str(&format!(
            "; over the variants min {}..{}, max {}..{}, range {}..{}",
            deg(lo.internal.0),
            deg(hi.internal.0),
            deg(lo.internal.1),
            deg(hi.internal.1),
            deg(range.0),
            deg(range.1)
        ));
    }
    s.push_str(&format!(
        "\n  ACL length drift: base {:.1e} mm",
        base.acl_drift * MM
    ));
    if n > 0 {
        s.push_str(&format!(", variants at most {:.1e} mm", hi.acl_drift * MM));
    }
    s.push('\n');
    s
}

/// The tables of `genu mechanism spatial` and its closing note.
pub fn tables(pts: FeaturePoints, variants: &[AclVariant]) -> Result<(Vec<Table>, String)> {
    let base = Mechanism::new(pts, None)?;
    let mut fit = Table::new(
        "spatial_sphere_fit",
        &[
            "condyle",
            "given_x_mm",
            "given_y_mm",
            "given_z_mm",
            "fit_x_mm",
            "fit_y_mm",
            "fit_z_mm",
            "sampled_radius_mm",
            "fit_radius_mm",
            "rms_mm",
        ],
    );
    for (name, given, r, s) in [
        ("medial", pts.b, MEDIAL_RADIUS, base.medial),
        ("lateral", pts.b_lat, LATERAL_RADIUS, base.lateral),
    ] {
        let mut row = vec![name.to_string()];
        row.extend(
            [
                given.x, given.y, given.z, s.centre.x, s.centre.y, s.centre.z, r, s.radius,
            ]
            .iter()
            .map(|v| crate::table::fixed(v * MM, 6)),
        );
        row.push(format!("{:.1e}", s.rms * MM));
        fit.push_cells(row);
    }
    let path = base.path(90.0, 1.0)?;
    let mut kin = Table::new(
        "spatial_kinematics",
        &[
            "flexion_deg",
            "valgus_deg",
            "internal_rotation_deg",
            "acl_mm",
            "pcl_mm",
            "mcl_mm",
            "lcl_mm",
            "lateral_contact_posterior_mm",
            "acl_error_mm",
            "closure_residual_mm",
        ],
    );
    for p in path.iter().step_by(5) {
        let l = base.lengths(p);
        let mut row: Vec<String> = [
            p.flexion.to_degrees(),
            p.valgus.to_degrees(),
            p.internal.to_degrees(),
        ]
        .iter()
        .map(|v| crate::table::fixed(*v, 4))
        .collect();
        row.extend(l.iter().map(|v| crate::table::fixed(v * MM, 4)));
        row.push(crate::table::fixed(
            base.lateral_contact_on_tibia(p).dot(&base.axes[1]) * MM,
            4,
        ));
        row.push(format!("{:.1e}", (l[0] - base.acl_length) * MM));
        row.push(format!("{:.1e}", p.residual * MM));
        kin.push_cells(row);
    }
    let ext_l = base.lengths(&path[0]);
    let mut st = Table::new(
        "spatial_statics",
        &[
            "pretension_N",
            "flexion_deg",
            "acl_tension_N",
            "pcl_N",
            "mcl_N",
            "lcl_N",
            "lateral_contact_N",
            "medial_contact_N",
            "flexion_moment_Nm",
            "spring_pre_elongation_mm",
            "residual",
        ],
    );
    for &pt in &PRETENSIONS {
        let (delta, _, _) = pretension_balance(&base, &path[0], pt)?;
        for p in path.iter().step_by(10) {
            let e = equilibrium(&base, &ext_l, p, delta)?;
            let mut row: Vec<String> = [
                pt,
                p.flexion.to_degrees(),
                e.acl,
                e.springs[0],
                e.springs[1],
                e.springs[2],
                e.lateral_contact,
                e.medial_contact,
                e.flexion_moment,
            ]
            .iter()
            .map(|v| crate::table::fixed(*v, 3))
            .collect();
            row.push(crate::table::fixed(delta * MM, 4));
            row.push(format!("{:.1e}", wrench_residual(&base, p, &e)));
            st.push_cells(row);
        }
    }
    let mut sum = Table::new(
        "spatial_summary",
        &[
            "acl_variant",
            "pcl_min_mm",
            "pcl_max_mm",
            "pcl_ext_mm",
            "mcl_min_mm",
            "mcl_max_mm",
            "mcl_ext_mm",
            "lcl_min_mm",
            "lcl_max_mm",
            "lcl_ext_mm",
            "internal_min_deg",
            "internal_max_deg",
            "internal_range_deg",
            "valgus_min_deg",
            "valgus_max_deg",
            "acl_drift_mm",
        ],
    );
    let mut all = vec![("base".to_string(), summarise(&base, &path))];
    let mut note = closing_note(&all[0].1, &all[0].1, &all[0].1, (0.0, 0.0), 0);
    for v in variants {
        let m = Mechanism::new(pts, Some(*v))?;
        let p = m.path(90.0, 1.0)?;
        all.push((format!("group{}", v.group), summarise(&m, &p)));
    }
    let push = |t: &mut Table, name: &str, s: &Summary| {
        let mut row = vec![name.to_string()];
        for (a, b, c) in s.lengths {
            row.extend([a, b, c].iter().map(|v| crate::table::fixed(v * MM, 4)));
        }
        row.extend(
            [
                s.internal.0,
                s.internal.1,
                s.internal.1 - s.internal.0,
                s.valgus.0,
                s.valgus.1,
            ]
            .iter()
            .map(|v| crate::table::fixed(v.to_degrees(), 4)),
        );
        row.push(format!("{:.1e}", s.acl_drift * MM));
        t.push_cells(row);
    };
    for (n, s) in &all {
        push(&mut sum, n, s);
    }
    // Spread over the five variants: min and max of each column.
    let vs: Vec<&Summary> = all.iter().skip(1).map(|(_, s)| s).collect();
    if !vs.is_empty() {
        let pick = |f: &dyn Fn(&Summary) -> f64| {
            let v: Vec<f64> = vs.iter().map(|s| f(s)).collect();
            (
                v.iter().cloned().fold(f64::INFINITY, f64::min),
                v.iter().cloned().fold(f64::NEG_INFINITY, f64::max),
            )
        };
        let mut lo = Summary { ..*vs[0] };
        let mut hi = Summary { ..*vs[0] };
        for k in 0..3 {
            let a = pick(&|s: &Summary| s.lengths[k].0);
            let b = pick(&|s: &Summary| s.lengths[k].1);
            let c = pick(&|s: &Summary| s.lengths[k].2);
            lo.lengths[k] = (a.0, b.0, c.0);
            hi.lengths[k] = (a.1, b.1, c.1);
        }
        let i0 = pick(&|s: &Summary| s.internal.0);
        let i1 = pick(&|s: &Summary| s.internal.1);
        let v0 = pick(&|s: &Summary| s.valgus.0);
        let v1 = pick(&|s: &Summary| s.valgus.1);
        let d = pick(&|s: &Summary| s.acl_drift);
        lo.internal = (i0.0, i1.0);
        hi.internal = (i0.1, i1.1);
        lo.valgus = (v0.0, v1.0);
        hi.valgus = (v0.1, v1.1);
        lo.acl_drift = d.0;
        hi.acl_drift = d.1;
        push(&mut sum, "variants_min", &lo);
        push(&mut sum, "variants_max", &hi);
        // The range column of these two rows holds the smallest and largest
        // of the variants' own rotation ranges.
        let r = pick(&|s: &Summary| s.internal.1 - s.internal.0);
        note = closing_note(&all[0].1, &lo, &hi, r, vs.len());
        if let Some(row) = sum.rows.iter_mut().rev().nth(1) {
            row[12] = crate::table::fixed(r.0.to_degrees(), 4);
        }
        if let Some(row) = sum.rows.last_mut() {
            row[12] = crate::table::fixed(r.1.to_degrees(), 4);
        }
    }
    Ok((vec![fit, kin, st, sum], note))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::data;

    fn base() -> Mechanism {
        Mechanism::new(data::points().unwrap(), None).unwrap()
    }

    #[test]
    fn fitted_condyles_recover_the_given_centres() {
        let m = base();
        let p = data::points().unwrap();
        assert!((m.medial.centre - p.b).norm() < 1e-12);
        assert!((m.lateral.centre - p.b_lat).norm() < 1e-12);
        assert!((m.medial.radius - MEDIAL_RADIUS).abs() < 1e-12);
    }

    #[test]
    fn acl_variants_are_isometric_too() {
        let pts = data::points().unwrap();
        for v in data::acl_variants().unwrap() {
            let m = Mechanism::new(pts, Some(v)).unwrap();
            for p in m.path(90.0, 1.0).unwrap() {
                let drift = (m.lengths(&p)[0] - m.acl_length) * MM;
                assert!(drift.abs() < 1e-9, "group {}: {drift} mm", v.group);
            }
        }
    }

    #[test]
    fn acl_is_isometric_and_the_mechanism_closes() {
        let m = base();
        let path = m.path(90.0, 1.0).unwrap();
        for p in &path {
            let l = m.lengths(p);
            assert!(
                ((l[0] - m.acl_length) * MM).abs() < 1e-9,
                "ACL drift {} mm at {} deg",
                (l[0] - m.acl_length) * MM,
                p.flexion.to_degrees()
            );
            assert!(p.residual < 1e-12);
            // Medial pair: B is fixed by both bones.
            assert!((tp(&p.tibia, &m.medial.centre) - m.medial.centre).norm() < 1e-15);
            // Lateral: B' at the lateral radius from the moved plane.
            let n = p.tibia.rotation * m.normal;
            let h = n.dot(&(m.lateral.centre - tp(&p.tibia, &m.lateral_plane_point)));
            assert!((h - m.lateral.radius).abs() < 1e-12);
        }
        // One DOF that is not a hinge: the tibia rotates axially with flexion.
        assert!(path[90].internal.abs() > 1f64.to_radians());
    }

    #[test]
    fn static_equilibrium_residual_vanishes() {
        let m = base();
        let path = m.path(90.0, 5.0).unwrap();
        let ext = m.lengths(&path[0]);
        for &pt in &PRETENSIONS {
            let (delta, _, _) = pretension_balance(&m, &path[0], pt).unwrap();
            let e0 = equilibrium(&m, &ext, &path[0], delta).unwrap();
            assert!((e0.acl - pt).abs() < 1e-9 * pt, "{} vs {pt}", e0.acl);
            for p in &path {
                let e = equilibrium(&m, &ext, p, delta).unwrap();
                assert!(
                    wrench_residual(&m, p, &e) < 1e-9,
                    "{}",
                    wrench_residual(&m, p, &e)
                );
            }
        }
    }
}
