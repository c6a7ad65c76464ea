//! Ligament lengths, strains and moment arms along a six-DOF tibial path.
//!
//! **Path format** (CSV, one header line, one row per flexion sample, flexion
//! strictly increasing): `flexion_deg, valgus_deg, internal_deg, tx_mm,
//! ty_mm, tz_mm`. The tibial pose relative to the femur is
//! `x' = O + t + R (x - O)` for a tibial point `x` given at the full-extension
//! pose, with `R = Rot(e1, flexion) Rot(e2, valgus) Rot(e3, internal)` and
//! `t = tx f1 + ty f2 + tz f3` along the translation axes f (f = e in the
//! default frame). By default axes and origin are those of the
//! spatial mechanism's frame: e1 medial flexion axis, e2 = e3 x e1
//! posterior, e3 the tibial long axis (proximal), O the midpoint of the
//! condyle centres B and B', and the attachment points are the feature
//! points (ACL D-C, PCL F-E, MCL M-N, LCL H-G). Another model's path comes
//! with its own [`Frame`] file (rotation and translation axes may then
//! differ, e.g. an OpenSim knee) and [`parse_attachments`] file. Between
//! samples each column is a cubic spline in the flexion column (clamped to
//! third-order end slopes), which also gives the pose derivatives.
//!
//! **Default path**: the spatial one-DOF mechanism (isometric ACL, medial
//! ball, lateral plateau) closed from 0 to 150 deg and written in this format
//! every degree. Its ACL is isometric by construction, so its ACL moment arm
//! is zero; another path (e.g. a model's passive flexion) is read with
//! `--path`.
//!
//! **Moment arm**: the tibia's instantaneous twist along the path has angular
//! rate `|omega|` about the instantaneous helical axis; the moment arm of a
//! ligament is `dL/dphi = (dL/dflexion) / |omega|` with `dL/dflexion` the
//! attachment velocity projected on the ligament (positive: the ligament
//! lengthens as the knee flexes).
//!
//! **Strain** is `(L - L_0) / L_0` with `L_0` the length at the first row
//! (full extension).
//!
//! **Restraint**: linear springs (ACL, PCL 100 N/mm; MCL, LCL 65 N/mm),
//! slack at their full-extension length, tension only; the moment a ligament
//! exerts about the helical axis is `F r`. Per 30-deg interval the ligaments
//! are ranked by the mean `|F r|` (ties, e.g. all slack, by the mean
//! `k r^2`, the stiffness they would add when taut).

use crate::data::FeaturePoints;
use crate::spatial::Mechanism;
use crate::{MechError, Result, Table, MM};
use nalgebra::{Rotation3, Unit, Vector3};

/// The four ligaments, in the order of attachments and stiffnesses.
pub const NAMES: [&str; 4] = ["ACL", "PCL", "MCL", "LCL"];
/// Spring stiffnesses (N/m).
pub const STIFFNESS: [f64; 4] = [100e3, 100e3, 65e3, 65e3];
/// Flexion step of the finite-difference check (rad).
pub const FD_STEP: f64 = 1e-4;

/// Cubic spline through (x_i, y_i), clamped at both ends to the slope of the
/// cubic through the four end points (third-order end slopes; a natural end
/// condition would force a zero second derivative there and bias the end
/// derivatives, hence the moment arms at 0 and 150 deg).
#[derive(Debug, Clone)]
struct Spline {
    x: Vec<f64>,
    y: Vec<f64>,
    m: Vec<f64>, // second derivatives
}

/// Derivative at `x[k]` of the polynomial interpolating the given points.
fn lagrange_slope(x: &[f64], y: &[f64], k: usize) -> f64 {
    let n = x.len();
    let mut d = 0.0;
    for j in 0..n {
        let w = if j == k {
            (0..n)
                .filter(|&m| m != k)
                .map(|m| 1.0 / (x[k] - x[m]))
                .sum::<f64>()
        } else {
            let num: f64 = (0..n)
                .filter(|&m| m != j && m != k)
                .map(|m| x[k] - x[m])
                .product();
            let den: f64 = (0..n).filter(|&m| m != j).map(|m| x[j] - x[m]).product();
            num / den
        };
        d += w * y[j];
    }
    d
}

impl Spline {
    fn new(x: &[f64], y: &[f64]) -> Spline {
        let n = x.len();
        let e = n.min(4);
        let s0 = lagrange_slope(&x[..e], &y[..e], 0);
        let s1 = lagrange_slope(&x[n - e..], &y[n - e..], e - 1);
        // Tridiagonal system a M[i-1] + b M[i] + c M[i+1] = r, Thomas algorithm.
        let mut a = vec![0.0; n];
        let mut b = vec![0.0; n];
        let mut c = vec![0.0; n];
        let mut r = vec![0.0; n];
        let h0 = x[1] - x[0];
        b[0] = h0 / 3.0;
        c[0] = h0 / 6.0;
        r[0] = (y[1] - y[0]) / h0 - s0;
        let hl = x[n - 1] - x[n - 2];
        a[n - 1] = hl / 6.0;
        b[n - 1] = hl / 3.0;
        r[n - 1] = s1 - (y[n - 1] - y[n - 2]) / hl;
        for i in 1..n - 1 {
            let ha = x[i] - x[i - 1];
            let hb = x[i + 1] - x[i];
            a[i] = ha / 6.0;
            b[i] = (ha + hb) / 3.0;
            c[i] = hb / 6.0;
            r[i] = (y[i + 1] - y[i]) / hb - (y[i] - y[i - 1]) / ha;
        }
        for i in 1..n {
            let w = a[i] / b[i - 1];
            b[i] -= w * c[i - 1];
            r[i] -= w * r[i - 1];
        }
        let mut m = vec![0.0; n];
        m[n - 1] = r[n - 1] / b[n - 1];
        for i in (0..n - 1).rev() {
            m[i] = (r[i] - c[i] * m[i + 1]) / b[i];
        }
        Spline {
            x: x.to_vec(),
            y: y.to_vec(),
            m,
        }
    }

    /// Value and first derivative at `t` (clamped to the data range).
    fn eval(&self, t: f64) -> (f64, f64) {
        let n = self.x.len();
        let t = t.clamp(self.x[0], self.x[n - 1]);
        let mut i = self.x.partition_point(|&v| v <= t).saturating_sub(1);
        i = i.min(n - 2);
        let h = self.x[i + 1] - self.x[i];
        let a = (self.x[i + 1] - t) / h;
        let b = (t - self.x[i]) / h;
        let (m0, m1) = (self.m[i], self.m[i + 1]);
        let v = a * self.y[i]
            + b * self.y[i + 1]
            + ((a * a * a - a) * m0 + (b * b * b - b) * m1) * h * h / 6.0;
        let dv = (self.y[i + 1] - self.y[i]) / h
            + (-(3.0 * a * a - 1.0) * m0 + (3.0 * b * b - 1.0) * m1) * h / 6.0;
        (v, dv)
    }
}

/// A six-DOF tibial path: rows in SI (rad, m) and their splines.
#[derive(Debug, Clone)]
pub struct Path {
    /// flexion, valgus, internal (rad), tx, ty, tz (m).
    pub rows: Vec<[f64; 6]>,
    splines: Vec<Spline>,
}

/// Frame of a path: rotation axes e1, e2, e3 (applied as a body-fixed
/// sequence), translation axes (fixed in the femur) and the origin O, all in
/// the femoral coordinates of the attachment points.
#[derive(Debug, Clone, Copy)]
pub struct Frame {
    /// Rotation axes e1, e2, e3 (unit, femoral coordinates).
    pub axes: [Vector3<f64>; 3],
    /// Translation axes (femoral coordinates).
    pub translation_axes: [Vector3<f64>; 3],
    /// Origin O (m, femoral coordinates).
    pub origin: Vector3<f64>,
}

impl Frame {
    /// Parses a frame file: header, then rows `name,x,y,z` named `rot1`,
    /// `rot2`, `rot3` (rotation axes, normalised here), `trans1`, `trans2`,
    /// `trans3` (translation axes) and `origin_mm` (mm). An OpenSim
    /// CustomJoint such as the Lenhart knee_r (rotations about z, x, y;
    /// translations along x, y, z) is written this way with the origin at the
    /// joint centre and the points in the joint's parent and child frames.
    pub fn parse(source: &str, text: &str) -> Result<Frame> {
        let mut rows: Vec<(String, Vector3<f64>, usize)> = Vec::new();
        for (i, line) in text.lines().enumerate().skip(1) {
            if line.trim().is_empty() {
                continue;
            }
            let c: Vec<&str> = line.split(',').map(str::trim).collect();
            if c.len() != 4 {
                return Err(data_err(
                    source,
                    i + 1,
                    format!("expected 4 columns, found {}", c.len()),
                ));
            }
            let v = parse3(source, i + 1, &c[1..])?;
            rows.push((c[0].to_string(), v, i + 1));
        }
        let get = |name: &str| {
            rows.iter()
                .find(|r| r.0 == name)
                .map(|r| (r.1, r.2))
                .ok_or_else(|| data_err(source, 0, format!("row {name} missing")))
        };
        let mut axes = [Vector3::zeros(); 3];
        let mut translation_axes = [Vector3::zeros(); 3];
        for k in 0..3 {
            for (name, out) in [("rot", &mut axes[k]), ("trans", &mut translation_axes[k])] {
                let (v, line) = get(&format!("{name}{}", k + 1))?;
                if !(v.norm() > 0.0) {
                    return Err(data_err(
                        source,
                        line,
                        format!("{name}{} is a zero axis", k + 1),
                    ));
                }
                *out = v.normalize();
            }
        }
        let origin = get("origin_mm")?.0 * 1e-3;
        Ok(Frame {
            axes,
            translation_axes,
            origin,
        })
    }
}

fn data_err(file: &str, line: usize, msg: String) -> MechError {
    MechError::Data {
        file: file.into(),
        line,
        msg,
    }
}

fn parse3(file: &str, line: usize, c: &[&str]) -> Result<Vector3<f64>> {
    let mut v = [0.0; 3];
    for k in 0..3 {
        v[k] = c[k]
            .parse()
            .map_err(|_| data_err(file, line, format!("not a number: {:?}", c[k])))?;
    }
    Ok(Vector3::from(v))
}

/// Parses an attachments file: header, then rows
/// `ligament,femur_x_mm,femur_y_mm,femur_z_mm,tibia_x_mm,tibia_y_mm,tibia_z_mm`
/// for ACL, PCL, MCL and LCL (any order; tibial points at the zero pose of
/// the path).
pub fn parse_attachments(source: &str, text: &str) -> Result<[(Vector3<f64>, Vector3<f64>); 4]> {
    let mut out: [Option<(Vector3<f64>, Vector3<f64>)>; 4] = [None; 4];
    for (i, line) in text.lines().enumerate().skip(1) {
        if line.trim().is_empty() {
            continue;
        }
        let c: Vec<&str> = line.split(',').map(str::trim).collect();
        if c.len() != 7 {
            return Err(data_err(
                source,
                i + 1,
                format!("expected 7 columns, found {}", c.len()),
            ));
        }
        let k = NAMES
            .iter()
            .position(|n| n.eq_ignore_ascii_case(c[0]))
            .ok_or_else(|| {
                data_err(
                    source,
                    i + 1,
                    format!("unknown ligament {:?} (ACL, PCL, MCL, LCL)", c[0]),
                )
            })?;
        out[k] = Some((
            parse3(source, i + 1, &c[1..4])? * 1e-3,
            parse3(source, i + 1, &c[4..7])? * 1e-3,
        ));
    }
    let mut att = [(Vector3::zeros(), Vector3::zeros()); 4];
    for k in 0..4 {
        att[k] = out[k].ok_or_else(|| data_err(source, 0, format!("{} missing", NAMES[k])))?;
    }
    Ok(att)
}

impl Path {
    /// A path through `rows` (at least three, flexion strictly increasing); `source` names it in errors.
    pub fn new(rows: Vec<[f64; 6]>, source: &str) -> Result<Path> {
        if rows.len() < 3 {
            return Err(MechError::Data {
                file: source.into(),
                line: 0,
                msg: "a path needs at least 3 rows".into(),
            });
        }
        for (i, w) in rows.windows(2).enumerate() {
            if !(w[1][0] > w[0][0]) {
                return Err(MechError::Data {
                    file: source.into(),
                    line: i + 3,
                    msg: "flexion must increase strictly".into(),
                });
            }
        }
        let x: Vec<f64> = rows.iter().map(|r| r[0]).collect();
        let splines = (1..6)
            .map(|k| Spline::new(&x, &rows.iter().map(|r| r[k]).collect::<Vec<_>>()))
            .collect();
        Ok(Path { rows, splines })
    }

    /// Parses the CSV format of the module doc (degrees and mm).
    pub fn parse(source: &str, text: &str) -> Result<Path> {
        let mut rows = Vec::new();
        for (i, line) in text.lines().enumerate().skip(1) {
            if line.trim().is_empty() {
                continue;
            }
            let c: Vec<&str> = line.split(',').collect();
            if c.len() != 6 {
                return Err(MechError::Data {
                    file: source.into(),
                    line: i + 1,
                    msg: format!("expected 6 columns, found {}", c.len()),
                });
            }
            let mut r = [0.0; 6];
            for k in 0..6 {
                let v: f64 = c[k].trim().parse().map_err(|_| MechError::Data {
                    file: source.into(),
                    line: i + 1,
                    msg: format!("not a number: {:?}", c[k]),
                })?;
                r[k] = if k < 3 { v.to_radians() } else { v * 1e-3 };
            }
            rows.push(r);
        }
        Path::new(rows, source)
    }

    /// The CSV text of this path.
    pub fn to_csv(&self) -> String {
        let mut s = String::from("flexion_deg,valgus_deg,internal_deg,tx_mm,ty_mm,tz_mm\n");
        for r in &self.rows {
            s.push_str(&format!(
                "{:.6},{:.9},{:.9},{:.9},{:.9},{:.9}\n",
                r[0].to_degrees(),
                r[1].to_degrees(),
                r[2].to_degrees(),
                r[3] * MM,
                r[4] * MM,
                r[5] * MM
            ));
        }
        s
    }

    /// First and last flexion of the path (rad).
    pub fn range(&self) -> (f64, f64) {
        (self.rows[0][0], self.rows[self.rows.len() - 1][0])
    }

    /// Coordinates and their flexion derivatives at `flexion`.
    fn coords(&self, flexion: f64) -> ([f64; 6], [f64; 6]) {
        let mut q = [flexion, 0.0, 0.0, 0.0, 0.0, 0.0];
        let mut dq = [1.0, 0.0, 0.0, 0.0, 0.0, 0.0];
        for (k, s) in self.splines.iter().enumerate() {
            let (v, d) = s.eval(flexion);
            q[k + 1] = v;
            dq[k + 1] = d;
        }
        (q, dq)
    }
}

fn rot(axis: &Vector3<f64>, a: f64) -> Rotation3<f64> {
    Rotation3::from_axis_angle(&Unit::new_normalize(*axis), a)
}

/// Pose at `flexion`: rotation, translation (x' = O + t + R (x - O)), the
/// spatial angular velocity omega and translation rate per unit flexion.
pub fn pose(
    path: &Path,
    frame: &Frame,
    flexion: f64,
) -> (Rotation3<f64>, Vector3<f64>, Vector3<f64>, Vector3<f64>) {
    let (q, dq) = path.coords(flexion);
    let [e1, e2, e3] = frame.axes;
    let r1 = rot(&e1, q[0]);
    let r2 = rot(&e2, q[1]);
    let r3 = rot(&e3, q[2]);
    let r = r1 * r2 * r3;
    let omega = e1 * dq[0] + r1 * e2 * dq[1] + (r1 * r2) * e3 * dq[2];
    let [t1, t2, t3] = frame.translation_axes;
    let t = t1 * q[3] + t2 * q[4] + t3 * q[5];
    let dt = t1 * dq[3] + t2 * dq[4] + t3 * dq[5];
    (r, t, omega, dt)
}

/// Ligament attachments (femoral, tibial at full extension), in NAMES order.
pub fn attachments(p: &FeaturePoints) -> [(Vector3<f64>, Vector3<f64>); 4] {
    [(p.d, p.c), (p.f, p.e), (p.m, p.n), (p.h, p.g)]
}

/// Length of each ligament and its moment arm about the instantaneous
/// helical axis at `flexion`; also |omega| (rad per rad of flexion).
pub fn lengths_and_moment_arms(
    path: &Path,
    frame: &Frame,
    att: &[(Vector3<f64>, Vector3<f64>); 4],
    flexion: f64,
) -> Result<([f64; 4], [f64; 4], f64)> {
    let (r, t, omega, dt) = pose(path, frame, flexion);
    let w = omega.norm();
    if !(w > 1e-12) {
        return Err(MechError::Singular {
            what: format!("six-dof path at {:.2} deg", flexion.to_degrees()),
            why: "no rotation: moment arm undefined".into(),
        });
    }
    let mut l = [0.0; 4];
    let mut ma = [0.0; 4];
    for (i, (fem, tib)) in att.iter().enumerate() {
        let rel = r * (tib - frame.origin);
        let x = frame.origin + t + rel;
        let v = omega.cross(&rel) + dt;
        let d = x - fem;
        l[i] = d.norm();
        ma[i] = d.dot(&v) / l[i] / w;
    }
    Ok((l, ma, w))
}

/// Finite-difference moment arms: central change of length over the rotation
/// angle of the relative motion between flexion -+ h, Richardson-extrapolated
/// from steps h and 2h (fourth order), so that the nearly isometric ACL's
/// small arm is resolved without cancellation error.
pub fn moment_arms_fd(
    path: &Path,
    frame: &Frame,
    att: &[(Vector3<f64>, Vector3<f64>); 4],
    flexion: f64,
    h: f64,
) -> [f64; 4] {
    let at = |f: f64| {
        let (r, t, _, _) = pose(path, frame, f);
        let l: Vec<f64> = att
            .iter()
            .map(|(fem, tib)| (frame.origin + t + r * (tib - frame.origin) - fem).norm())
            .collect();
        (r, l)
    };
    let central = |h: f64| {
        let (ra, la) = at(flexion - h);
        let (rb, lb) = at(flexion + h);
        let phi = (rb * ra.inverse()).angle();
        let mut out = [0.0; 4];
        for i in 0..4 {
            out[i] = (lb[i] - la[i]) / phi;
        }
        out
    };
    let (d1, d2) = (central(h), central(2.0 * h));
    let mut out = [0.0; 4];
    for i in 0..4 {
        out[i] = (4.0 * d1[i] - d2[i]) / 3.0;
    }
    out
}

/// The spatial mechanism's path from 0 to `max_deg`, in the path format.
pub fn default_path(pts: FeaturePoints, max_deg: f64) -> Result<(Path, Frame)> {
    let m = Mechanism::new(pts, None)?;
    let frame = Frame {
        axes: m.axes,
        translation_axes: m.axes,
        origin: (m.medial.centre + m.lateral.centre) * 0.5,
    };
    let poses = m.path(max_deg, 1.0)?;
    let rows = poses
        .iter()
        .map(|p| {
            // Rotation about B: x' = B + R (x - B) = O + t + R (x - O) with
            // t = (I - R)(B - O).
            let r = rot(&m.axes[0], p.flexion)
                * rot(&m.axes[1], p.valgus)
                * rot(&m.axes[2], p.internal);
            let bo = m.medial.centre - frame.origin;
            let t = bo - r * bo;
            [
                p.flexion,
                p.valgus,
                p.internal,
                t.dot(&m.axes[0]),
                t.dot(&m.axes[1]),
                t.dot(&m.axes[2]),
            ]
        })
        .collect();
    Ok((Path::new(rows, "spatial mechanism path")?, frame))
}

/// The frame of the default path, for reading a path file in the same frame.
pub fn default_frame(pts: FeaturePoints) -> Result<Frame> {
    let m = Mechanism::new(pts, None)?;
    Ok(Frame {
        axes: m.axes,
        translation_axes: m.axes,
        origin: (m.medial.centre + m.lateral.centre) * 0.5,
    })
}

/// The tables of `genu mechanism six-dof` over 0-150 deg (or the path's range).
pub fn tables(
    path: &Path,
    frame: &Frame,
    att: &[(Vector3<f64>, Vector3<f64>); 4],
) -> Result<Vec<Table>> {
    let att = *att;
    let (lo, hi) = path.range();
    let (l0, _, _) = lengths_and_moment_arms(path, frame, &att, lo)?;
    let mut t = Table::new(
        "six_dof_ligaments",
        &[
            "flexion_deg",
            "acl_mm",
            "pcl_mm",
            "mcl_mm",
            "lcl_mm",
            "acl_strain",
            "pcl_strain",
            "mcl_strain",
            "lcl_strain",
            "acl_arm_mm",
            "pcl_arm_mm",
            "mcl_arm_mm",
            "lcl_arm_mm",
            "acl_N",
            "pcl_N",
            "mcl_N",
            "lcl_N",
            "max_rel_fd_error",
        ],
    );
    let n = ((hi - lo).to_degrees().round()) as usize;
    let mut samples = Vec::new();
    for i in 0..=n {
        let f = (lo + (i as f64).to_radians()).min(hi);
        let (l, ma, _) = lengths_and_moment_arms(path, frame, &att, f)?;
        let fd = moment_arms_fd(
            path,
            frame,
            &att,
            f.clamp(lo + FD_STEP * 2.0, hi - FD_STEP * 2.0),
            FD_STEP,
        );
        let fd_at = if (lo + 2.0 * FD_STEP..=hi - 2.0 * FD_STEP).contains(&f) {
            Some(fd)
        } else {
            None
        };
        let force: Vec<f64> = (0..4)
            .map(|k| STIFFNESS[k] * (l[k] - l0[k]).max(0.0))
            .collect();
        samples.push((f, ma, force.clone()));
        if i % 5 == 0 {
            let mut row = vec![crate::table::fixed(f.to_degrees(), 1)];
            row.extend(l.iter().map(|v| crate::table::fixed(v * MM, 4)));
            row.extend((0..4).map(|k| crate::table::fixed((l[k] - l0[k]) / l0[k], 5)));
            row.extend(ma.iter().map(|v| crate::table::fixed(v * MM, 4)));
            row.extend(force.iter().map(|v| crate::table::fixed(*v, 2)));
            row.push(match fd_at {
                Some(fd) => format!(
                    "{:.1e}",
                    (0..4).map(|k| rel_err(ma[k], fd[k])).fold(0.0, f64::max)
                ),
                None => "-".into(),
            });
            t.push_cells(row);
        }
    }
    let mut rank = Table::new(
        "six_dof_restraint_ranking",
        &[
            "interval_deg",
            "rank1",
            "rank2",
            "rank3",
            "rank4",
            "acl_mean_moment_Nm",
            "pcl_mean_moment_Nm",
            "mcl_mean_moment_Nm",
            "lcl_mean_moment_Nm",
            "acl_k_r2_Nm_per_rad",
            "pcl_k_r2_Nm_per_rad",
            "mcl_k_r2_Nm_per_rad",
            "lcl_k_r2_Nm_per_rad",
        ],
    );
    let mut a = lo;
    while a < hi - 1e-9 {
        let b = (a + 30f64.to_radians()).min(hi);
        let sel: Vec<_> = samples
            .iter()
            .filter(|s| s.0 >= a - 1e-12 && s.0 <= b + 1e-12)
            .collect();
        let cnt = sel.len().max(1) as f64;
        let mom: Vec<f64> = (0..4)
            .map(|k| sel.iter().map(|s| (s.2[k] * s.1[k]).abs()).sum::<f64>() / cnt)
            .collect();
        let stiff: Vec<f64> = (0..4)
            .map(|k| {
                sel.iter()
                    .map(|s| STIFFNESS[k] * s.1[k] * s.1[k])
                    .sum::<f64>()
                    / cnt
            })
            .collect();
        let mut order: Vec<usize> = (0..4).collect();
        // Moments within 1e-9 N m (round-off of an isometric ligament's force)
        // are ties, broken by the stiffness.
        let key = |k: usize| (mom[k] * 1e9).round();
        order.sort_by(|&i, &j| {
            key(j)
                .total_cmp(&key(i))
                .then(stiff[j].total_cmp(&stiff[i]))
        });
        let mut row = vec![format!("{:.0}-{:.0}", a.to_degrees(), b.to_degrees())];
        row.extend(order.iter().map(|&k| NAMES[k].to_string()));
        row.extend(mom.iter().map(|v| crate::table::fixed(*v, 4)));
        row.extend(stiff.iter().map(|v| crate::table::fixed(*v, 4)));
        rank.push_cells(row);
        a = b;
    }
    Ok(vec![t, rank])
}

/// Moment arms below this (1 um) count as vanishing: the relative check
/// becomes an absolute one at 1e-6 um. This matters for the ACL on the default
/// path, which is isometric by construction (its arm, about 0.01 um, is the
/// spline's interpolation error), where a relative error only measures the
/// round-off of a length change of 1e-12 m.
pub const ARM_FLOOR: f64 = 1e-6;

/// Relative error of two moment arms with the [`ARM_FLOOR`].
pub fn rel_err(a: f64, b: f64) -> f64 {
    (a - b).abs() / a.abs().max(b.abs()).max(ARM_FLOOR)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::data;

    #[test]
    fn spline_reproduces_a_cubic() {
        // With cubic end slopes the clamped spline reproduces any cubic,
        // value and derivative, on uneven knots and at the ends.
        let x: Vec<f64> = (0..10)
            .map(|i| i as f64 * 0.3 + 0.01 * (i * i) as f64)
            .collect();
        let f = |t: f64| 0.5 * t * t * t - t * t + 2.0 * t - 1.0;
        let df = |t: f64| 1.5 * t * t - 2.0 * t + 2.0;
        let y: Vec<f64> = x.iter().map(|&v| f(v)).collect();
        let s = Spline::new(&x, &y);
        for t in [0.0, 0.05, 1.234, 2.0, x[9]] {
            let (v, d) = s.eval(t);
            assert!(
                (v - f(t)).abs() < 1e-12 && (d - df(t)).abs() < 1e-11,
                "{t}: {v} {d}"
            );
        }
    }

    #[test]
    fn moment_arms_match_finite_differences() {
        let pts = data::points().unwrap();
        let (path, frame) = default_path(pts, 150.0).unwrap();
        let att = attachments(&pts);
        // Between and at the path's knots (every degree).
        for deg in [0.5, 10.3, 33.0, 61.7, 90.0, 120.9, 149.5] {
            let f = f64::to_radians(deg);
            let (_, ma, _) = lengths_and_moment_arms(&path, &frame, &att, f).unwrap();
            let fd = moment_arms_fd(&path, &frame, &att, f, FD_STEP);
            for k in 0..4 {
                assert!(
                    rel_err(ma[k], fd[k]) < 1e-6,
                    "{} at {deg}: {} vs {}",
                    NAMES[k],
                    ma[k],
                    fd[k]
                );
            }
        }
    }

    #[test]
    fn moment_arms_match_finite_differences_on_a_coupled_path() {
        // A path with all six coordinates moving, so that no arm vanishes.
        let rows: Vec<[f64; 6]> = (0..=75)
            .map(|i| {
                let f = (2.0 * i as f64).to_radians();
                [
                    f,
                    0.05 * f.sin(),
                    0.3 * f - 0.1 * f * f,
                    0.002 * f,
                    -0.01 * f.sin(),
                    0.003 * (1.0 - f.cos()),
                ]
            })
            .collect();
        let path = Path::new(rows, "test").unwrap();
        let pts = data::points().unwrap();
        let frame = default_frame(pts).unwrap();
        let att = attachments(&pts);
        let mut smallest = f64::INFINITY;
        for deg in [1.1, 20.0, 47.3, 88.8, 121.0, 148.2] {
            let f = f64::to_radians(deg);
            let (_, ma, _) = lengths_and_moment_arms(&path, &frame, &att, f).unwrap();
            let fd = moment_arms_fd(&path, &frame, &att, f, FD_STEP);
            for k in 0..4 {
                smallest = smallest.min(ma[k].abs());
                assert!(
                    (ma[k] - fd[k]).abs() / ma[k].abs() < 1e-6,
                    "{} at {deg}: {} vs {}",
                    NAMES[k],
                    ma[k],
                    fd[k]
                );
            }
        }
        assert!(
            smallest > ARM_FLOOR,
            "an arm vanished ({smallest}); the check would be vacuous"
        );
    }

    #[test]
    fn analytic_screw_path_has_known_arms() {
        // A pure rotation about x through the origin: the arm of a ligament
        // from femoral point p to moving tibial point q is
        // dL/dphi = (p x q).x / L.
        let xyz = [Vector3::x(), Vector3::y(), Vector3::z()];
        let frame = Frame {
            axes: xyz,
            translation_axes: xyz,
            origin: Vector3::zeros(),
        };
        let rows: Vec<[f64; 6]> = (0..=30)
            .map(|i| [(i as f64 * 5.0).to_radians(), 0.0, 0.0, 0.0, 0.0, 0.0])
            .collect();
        let path = Path::new(rows, "test").unwrap();
        let fem = Vector3::new(0.0, 0.01, 0.02);
        let tib = Vector3::new(0.0, 0.0, -0.03);
        let att = [(fem, tib); 4];
        let f = 0.7;
        let (l, ma, w) = lengths_and_moment_arms(&path, &frame, &att, f).unwrap();
        assert!((w - 1.0).abs() < 1e-12);
        let q = rot(&Vector3::x(), f) * tib;
        let expect = fem.cross(&q).x / l[0];
        assert!((ma[0] - expect).abs() < 1e-12, "{} vs {expect}", ma[0]);
    }

    /// Equilibrium along the path: the spring forces' wrench on the tibia,
    /// paired with the unit twist about the helical axis, is the moment that
    /// must hold the tibia on the path; it equals minus the sum of the
    /// ligament moments F r. The wrench is summed here from the forces and
    /// attachment points directly, independent of the moment arms.
    #[test]
    fn spring_wrench_balances_the_sum_of_ligament_moments() {
        let pts = data::points().unwrap();
        let (path, frame) = default_path(pts, 150.0).unwrap();
        let att = attachments(&pts);
        let (l0, _, _) = lengths_and_moment_arms(&path, &frame, &att, 0.0).unwrap();
        for deg in [12.5, 45.0, 77.7, 133.3] {
            let f = f64::to_radians(deg);
            let (l, ma, w) = lengths_and_moment_arms(&path, &frame, &att, f).unwrap();
            let (r, t, omega, dt) = pose(&path, &frame, f);
            // Twist as (omega, velocity of the point at the femoral origin).
            let v0 = dt - omega.cross(&(frame.origin + t));
            let (mut force, mut moment) = (Vector3::zeros(), Vector3::zeros());
            let mut sum_fr = 0.0;
            for k in 0..4 {
                let x = frame.origin + t + r * (att[k].1 - frame.origin);
                let fk = STIFFNESS[k] * (l[k] - l0[k]).max(0.0);
                let on_tibia = (att[k].0 - x).normalize() * fk;
                force += on_tibia;
                moment += x.cross(&on_tibia);
                sum_fr += fk * ma[k];
            }
            let power_per_rad = (force.dot(&v0) + moment.dot(&omega)) / w;
            assert!(sum_fr.abs() > 1e-3, "vacuous at {deg}");
            assert!(
                (power_per_rad + sum_fr).abs() < 1e-12 * sum_fr.abs().max(1.0),
                "{deg}: {power_per_rad} vs {sum_fr}"
            );
        }
    }

    /// Closure of the default path: the medial centre B stays fixed (the
    /// mechanism's ball joint) and the ACL stays isometric between the 1-deg
    /// knots to within the spline's interpolation error (of order
    /// h^4 max|q^(4)| / 384 with h = 1 deg, far below 1 nm on the attachments).
    #[test]
    fn default_path_keeps_the_mechanism_closed_between_knots() {
        let pts = data::points().unwrap();
        let (path, frame) = default_path(pts, 150.0).unwrap();
        let att = attachments(&pts);
        let (l0, _, _) = lengths_and_moment_arms(&path, &frame, &att, 0.0).unwrap();
        for i in 0..150 {
            let f = f64::to_radians(i as f64 + 0.5);
            let (r, t, _, _) = pose(&path, &frame, f);
            let b = frame.origin + t + r * (pts.b - frame.origin);
            assert!(
                (b - pts.b).norm() < 1e-9,
                "B moved {} m at {}",
                (b - pts.b).norm(),
                i
            );
            let (l, _, _) = lengths_and_moment_arms(&path, &frame, &att, f).unwrap();
            assert!(
                (l[0] - l0[0]).abs() < 1e-9,
                "ACL drift {} m at {} deg",
                l[0] - l0[0],
                i as f64 + 0.5
            );
        }
    }

    #[test]
    fn frame_and_attachment_files() {
        let f = Frame::parse(
            "f.csv",
            "name,x,y,z\nrot1,0,0,2\nrot2,1,0,0\nrot3,0,1,0\ntrans1,1,0,0\ntrans2,0,1,0\ntrans3,0,0,1\norigin_mm,1,2,3\n",
        )
        .unwrap();
        assert_eq!(f.axes[0], Vector3::z());
        assert_eq!(f.translation_axes[2], Vector3::z());
        assert!((f.origin - Vector3::new(1e-3, 2e-3, 3e-3)).norm() < 1e-15);
        let e = Frame::parse("f.csv", "name,x,y,z\nrot1,0,0,0\n").unwrap_err();
        assert!(e.to_string().starts_with("f.csv:2:"), "{e}");
        let att = parse_attachments(
            "a.csv",
            "ligament,fx,fy,fz,tx,ty,tz\nLCL,1,2,3,4,5,6\nacl,0,0,1,0,0,0\nPCL,0,0,2,0,0,0\nMCL,0,0,3,0,0,0\n",
        )
        .unwrap();
        assert!((att[3].1 - Vector3::new(4e-3, 5e-3, 6e-3)).norm() < 1e-15);
        assert!(parse_attachments("a.csv", "h\nACL,0,0,1,0,0,0\n").is_err());
    }

    /// The translation axes are used as given: permuting them together with
    /// the path's translation columns changes nothing.
    #[test]
    fn permuted_translation_axes_give_the_same_mechanics() {
        let pts = data::points().unwrap();
        let (path, frame) = default_path(pts, 60.0).unwrap();
        let rows: Vec<[f64; 6]> = path
            .rows
            .iter()
            .map(|r| [r[0], r[1], r[2], r[5], r[3], r[4]])
            .collect();
        let moved = Path::new(rows, "permuted").unwrap();
        let a = frame.axes;
        let permuted = Frame {
            translation_axes: [a[2], a[0], a[1]],
            ..frame
        };
        let att = attachments(&pts);
        for deg in [7.3, 30.0, 52.1] {
            let f = f64::to_radians(deg);
            let (l1, m1, _) = lengths_and_moment_arms(&path, &frame, &att, f).unwrap();
            let (l2, m2, _) = lengths_and_moment_arms(&moved, &permuted, &att, f).unwrap();
            for k in 0..4 {
                assert!((l1[k] - l2[k]).abs() < 1e-15 && (m1[k] - m2[k]).abs() < 1e-15);
            }
        }
    }

    /// The default inputs: the Lenhart knee's passive-flexion path.
    #[test]
    fn lenhart_passive_path_moment_arms_agree_with_finite_differences() {
        use crate::data::{LENHART_ATTACHMENTS_CSV, LENHART_FRAME_CSV, LENHART_PATH_CSV};
        let path = Path::parse("path.csv", LENHART_PATH_CSV).unwrap();
        let frame = Frame::parse("frame.csv", LENHART_FRAME_CSV).unwrap();
        let att = parse_attachments("attachments.csv", LENHART_ATTACHMENTS_CSV).unwrap();
        assert_eq!(path.range().1.to_degrees().round(), 130.0);
        let mut checked = 0;
        for deg in [10.5, 33.3, 61.0, 88.8, 117.2] {
            let f = f64::to_radians(deg);
            let (_, ma, _) = lengths_and_moment_arms(&path, &frame, &att, f).unwrap();
            let fd = moment_arms_fd(&path, &frame, &att, f, FD_STEP);
            for k in 0..4 {
                if ma[k].abs() > ARM_FLOOR {
                    assert!(
                        rel_err(ma[k], fd[k]) < 1e-6,
                        "{} at {deg}: {} vs {}",
                        NAMES[k],
                        ma[k],
                        fd[k]
                    );
                    checked += 1;
                } else {
                    assert!((ma[k] - fd[k]).abs() < 1e-12, "{} at {deg}", NAMES[k]);
                }
            }
        }
        assert!(checked >= 16, "{checked} moment arms above the floor");
        let t = tables(&path, &frame, &att).unwrap();
        assert_eq!(t[1].rows.len(), 5, "five 30-degree intervals up to 130 deg");
    }

    #[test]
    fn fixture_files_parse_and_agree_with_finite_differences() {
        let path = Path::parse(
            "example_path.csv",
            include_str!("../../../tests/fixtures/mechanisms/example_path.csv"),
        )
        .unwrap();
        let frame = Frame::parse(
            "example_frame.csv",
            include_str!("../../../tests/fixtures/mechanisms/example_frame.csv"),
        )
        .unwrap();
        let att = parse_attachments(
            "example_attachments.csv",
            include_str!("../../../tests/fixtures/mechanisms/example_attachments.csv"),
        )
        .unwrap();
        assert_eq!(path.range().1.to_degrees().round(), 90.0);
        for deg in [12.0, 44.4, 71.0] {
            let f = f64::to_radians(deg);
            let (_, ma, _) = lengths_and_moment_arms(&path, &frame, &att, f).unwrap();
            let fd = moment_arms_fd(&path, &frame, &att, f, FD_STEP);
            for k in 0..4 {
                assert!(
                    ma[k].abs() > ARM_FLOOR && rel_err(ma[k], fd[k]) < 1e-6,
                    "{} at {deg}: {} vs {}",
                    NAMES[k],
                    ma[k],
                    fd[k]
                );
            }
        }
        let t = tables(&path, &frame, &att).unwrap();
        assert_eq!(t[1].rows.len(), 3);
    }

    #[test]
    fn path_file_roundtrip_and_errors() {
        let pts = data::points().unwrap();
        let (path, _) = default_path(pts, 20.0).unwrap();
        let back = Path::parse("p.csv", &path.to_csv()).unwrap();
        assert_eq!(back.rows.len(), path.rows.len());
        assert!((back.rows[7][2] - path.rows[7][2]).abs() < 1e-10);
        let e = Path::parse("p.csv", "h\n0,0,0,0,0,0\n0,0,0,0,0,0\n1,0,0,0,0,0\n").unwrap_err();
        assert!(e.to_string().starts_with("p.csv:3:"), "{e}");
    }
}
