//! Ligament force laws (docs/method.md section 5).
//!
//! A law maps the current path length `l` (m) and lengthening speed `v`
//! (m/s) of one bundle or fibre to its tension (N), with the derivatives a
//! Newton solver needs: dF/dl and dF/dv. Path geometry (via points, wrapping)
//! belongs to the model crate: the force acts along the path at its end and
//! contact points.

use crate::TissueError;
use nalgebra::{Point3, Vector3};
use std::path::Path;

/// Length of a piecewise-straight ligament path through `points` (origin,
/// via or wrap contact points, insertion; one frame), and the forces a
/// tension `tension` applies at each point: at an end, `tension` along the
/// segment towards its neighbour; at an inner point, the sum of the two
/// segment pulls. The forces are minus the gradient of tension x length, so
/// they sum to zero and do the virtual work -tension * dl. Coincident
/// points give an undefined direction: such a segment contributes no force.
pub fn path_point_forces(points: &[Point3<f64>], tension: f64) -> (f64, Vec<Vector3<f64>>) {
    let mut forces = vec![Vector3::zeros(); points.len()];
    let mut length = 0.0;
    for k in 1..points.len() {
        let d = points[k] - points[k - 1];
        let l = d.norm();
        length += l;
        if l > 0.0 {
            let u = d / l;
            forces[k - 1] += tension * u;
            forces[k] -= tension * u;
        }
    }
    (length, forces)
}

/// Tension of one ligament bundle and its derivatives.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LigamentForce {
    /// Total tension (N), never negative.
    pub force: f64,
    /// Strain (l - l0) / l0.
    pub strain: f64,
    /// Elastic part of the tension (N).
    pub spring_force: f64,
    /// Damping part of the tension (N).
    pub damping_force: f64,
    /// dF/dl at constant lengthening speed (N/m).
    pub df_dl: f64,
    /// dF/dv at constant length (N s/m).
    pub df_dv: f64,
}

/// A ligament force law: tension from length and lengthening speed.
pub trait LigamentLaw {
    /// Slack length l0 (m): the length at which the tension starts.
    fn slack_length(&self) -> f64;
    /// Tension at path length `length` (m) and lengthening speed `speed` (m/s).
    fn evaluate(&self, length: f64, speed: f64) -> LigamentForce;
}

/// Smooth quintic step 0 -> 1 on x in [0, 1] with zero first and second
/// derivatives at both ends (the step OpenSim-JAM uses to phase damping in).
fn quintic_step(x: f64) -> (f64, f64) {
    if x <= 0.0 {
        (0.0, 0.0)
    } else if x >= 1.0 {
        (1.0, 0.0)
    } else {
        let x2 = x * x;
        let x3 = x2 * x;
        (
            x3 * (10.0 - 15.0 * x + 6.0 * x2),
            30.0 * x2 * (1.0 - 2.0 * x + x2),
        )
    }
}

/// Smooth cubic step 0 -> 1 on x in [0, 1] (C1 at both ends).
fn cubic_step(x: f64) -> (f64, f64) {
    if x <= 0.0 {
        (0.0, 0.0)
    } else if x >= 1.0 {
        (1.0, 0.0)
    } else {
        (x * x * (3.0 - 2.0 * x), 6.0 * x * (1.0 - x))
    }
}

/// Blankevoort and Huiskes (1991) ligament, as in OpenSim-JAM's
/// Blankevoort1991Ligament: F = 0 for eps < 0, k eps^2 / (2 eps_t) in the
/// toe region, k (eps - eps_t/2) beyond; k is in N (force per unit strain).
///
/// Damping, when `damping` > 0, follows the same implementation:
/// F_d = c * deps/dt, only while lengthening (deps/dt > 0) and in tension
/// (eps > 0), phased in by a smooth quintic step of the strain over
/// [0, 0.01]; c is in N s (force per unit strain rate).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Blankevoort1991 {
    /// Linear stiffness k (N per unit strain).
    pub stiffness: f64,
    /// Transition strain eps_t between toe and linear regions.
    pub transition_strain: f64,
    /// Slack length l0 (m).
    pub slack_length: f64,
    /// Damping coefficient c (N s per unit strain rate).
    pub damping: f64,
}

/// Strain over which OpenSim-JAM phases the damping in.
const DAMPING_PHASE_STRAIN: f64 = 0.01;

impl Blankevoort1991 {
    /// Default transition strain (OpenSim-JAM).
    pub const DEFAULT_TRANSITION_STRAIN: f64 = 0.06;

    /// A bundle from its reference length `l_ref` (m) at the reference pose
    /// and reference strain there: l0 = l_ref / (1 + eps_ref).
    pub fn from_reference_strain(
        stiffness: f64,
        l_ref: f64,
        eps_ref: f64,
    ) -> Result<Self, TissueError> {
        if !(l_ref > 0.0) {
            return Err(TissueError::Parameter {
                name: "reference length".into(),
                value: l_ref,
                message: "must be positive".into(),
            });
        }
        if !(eps_ref > -1.0) {
            return Err(TissueError::Parameter {
                name: "reference strain".into(),
                value: eps_ref,
                message: "must exceed -1".into(),
            });
        }
        Ok(Self {
            stiffness,
            transition_strain: Self::DEFAULT_TRANSITION_STRAIN,
            slack_length: l_ref / (1.0 + eps_ref),
            damping: 0.0,
        })
    }
}

impl LigamentLaw for Blankevoort1991 {
    fn slack_length(&self) -> f64 {
        self.slack_length
    }

    fn evaluate(&self, length: f64, speed: f64) -> LigamentForce {
        let l0 = self.slack_length;
        let k = self.stiffness;
        let et = self.transition_strain;
        let eps = (length - l0) / l0;
        let rate = speed / l0;
        let (fs, dfs_deps) = if eps <= 0.0 {
            (0.0, 0.0)
        } else if eps < et {
            (0.5 * k * eps * eps / et, k * eps / et)
        } else {
            (k * (eps - 0.5 * et), k)
        };
        let (mut fd, mut dfd_deps, mut dfd_drate) = (0.0, 0.0, 0.0);
        if self.damping > 0.0 && eps > 0.0 && rate > 0.0 {
            let (s, ds) = quintic_step(eps / DAMPING_PHASE_STRAIN);
            fd = self.damping * rate * s;
            dfd_deps = self.damping * rate * ds / DAMPING_PHASE_STRAIN;
            dfd_drate = self.damping * s;
        }
        LigamentForce {
            force: fs + fd,
            strain: eps,
            spring_force: fs,
            damping_force: fd,
            df_dl: (dfs_deps + dfd_deps) / l0,
            df_dv: dfd_drate / l0,
        }
    }
}

/// One fibre of the passive-flexion cadaver study's multi-fibre knee:
/// tension-only, a cubic-spline toe region f*(u) over the elongation
/// u = l - l0 in [0, Delta_t], linear stiffness K beyond, a parallel damper
/// c_d, and the bundle force shared by its n fibres (F = (f_e + f_d) / n).
///
/// The study's tabulated toe splines are not in the shipped data; the toe
/// here is the cubic Hermite segment that is C1 with the slack region
/// (f = f' = 0 at u = 0) and with the linear region (f' = K at Delta_t),
/// with f(Delta_t) = alpha K Delta_t: alpha = 1/3 (the default) makes the
/// toe a pure cubic K u^3 / (3 Delta_t^2), also C2 at the slack length;
/// alpha = 1/2 recovers Blankevoort's quadratic toe. alpha must lie in
/// [1/3, 2/3] for a convex toe. The damper is phased in over the toe by the
/// smooth cubic step S(u / Delta_t), so the total stays C1 in length.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CadaverFibre {
    /// Slack length l0 (m).
    pub slack_length: f64,
    /// Transition elongation Delta_t (m).
    pub transition: f64,
    /// Linear stiffness K (N/m) of the bundle.
    pub stiffness: f64,
    /// Toe-end force as a fraction of K Delta_t.
    pub toe_fraction: f64,
    /// Parallel damping c_d (N s/m).
    pub damping: f64,
    /// Fibre count n dividing the bundle force.
    pub fibres: f64,
}

impl CadaverFibre {
    /// The study's damping, 1.5 N s/mm.
    pub const DEFAULT_DAMPING: f64 = 1500.0;
    /// Default toe shape: the pure cubic.
    pub const DEFAULT_TOE_FRACTION: f64 = 1.0 / 3.0;

    /// Elastic tension before dividing by n, and its derivative.
    fn elastic(&self, u: f64) -> (f64, f64) {
        let (dt, k, a) = (self.transition, self.stiffness, self.toe_fraction);
        if u <= 0.0 {
            (0.0, 0.0)
        } else if u < dt {
            let x = u / dt;
            let c2 = 3.0 * a - 1.0;
            let c3 = 1.0 - 2.0 * a;
            (
                k * dt * x * x * (c2 + c3 * x),
                k * x * (2.0 * c2 + 3.0 * c3 * x),
            )
        } else {
            (k * (u - dt) + a * k * dt, k)
        }
    }
}

impl LigamentLaw for CadaverFibre {
    fn slack_length(&self) -> f64 {
        self.slack_length
    }

    fn evaluate(&self, length: f64, speed: f64) -> LigamentForce {
        let u = length - self.slack_length;
        let (fe, dfe) = self.elastic(u);
        let (s, ds) = cubic_step(u / self.transition);
        let fd = self.damping * speed * s;
        let dfd_dl = self.damping * speed * ds / self.transition;
        let n = self.fibres;
        let total = (fe + fd) / n;
        let strain = u / self.slack_length;
        if total <= 0.0 {
            // Tension only: a shortening fibre whose damper outweighs its
            // spring goes slack.
            return LigamentForce {
                force: 0.0,
                strain,
                spring_force: fe / n,
                damping_force: -fe / n,
                df_dl: 0.0,
                df_dv: 0.0,
            };
        }
        LigamentForce {
            force: total,
            strain,
            spring_force: fe / n,
            damping_force: fd / n,
            df_dl: (dfe + dfd_dl) / n,
            df_dv: self.damping * s / n,
        }
    }
}

/// One row of the cadaver study's fibre table
/// (trials/reference/passive_flexion_fibres.csv), in SI units.
#[derive(Clone, Debug, PartialEq)]
pub struct FibreRow {
    /// The fibre's name in the study.
    pub fibre: String,
    /// The group whose spline it follows.
    pub spline_group: String,
    /// Length at full extension l_e (m).
    pub extension_length: f64,
    /// l0 / l_e (fraction, not percent).
    pub slack_ratio: f64,
    /// Transition elongation Delta_t (m).
    pub transition: f64,
    /// Linear stiffness K (N/m).
    pub stiffness: f64,
    /// Fibre count n as tabulated (e.g. "2", or "2/3").
    pub fibres_text: String,
    /// Fibre count n used to divide the force. For "a/b" (the sMCL) this is
    /// b: the six sMCL fibres form two rows of three (sMCL1-3 share one
    /// l0/l_e, sMCL4-6 another), as every other group's n equals the number
    /// of its fibres. This reading is an interpretation of the table.
    pub fibres: f64,
}

impl FibreRow {
    /// The fibre's law with the study's damping and the default toe shape.
    pub fn law(&self) -> CadaverFibre {
        CadaverFibre {
            slack_length: self.extension_length * self.slack_ratio,
            transition: self.transition,
            stiffness: self.stiffness,
            toe_fraction: CadaverFibre::DEFAULT_TOE_FRACTION,
            damping: CadaverFibre::DEFAULT_DAMPING,
            fibres: self.fibres,
        }
    }
}

/// Reads the cadaver study's fibre table (mm, %, N/mm) into SI rows.
pub fn read_passive_flexion_fibres(path: &Path) -> Result<Vec<FibreRow>, TissueError> {
    let err = |line: usize, message: String| TissueError::Parse {
        path: path.to_path_buf(),
        line,
        message,
    };
    let mut reader = csv::Reader::from_path(path).map_err(|e| err(0, e.to_string()))?;
    let headers = reader.headers().map_err(|e| err(1, e.to_string()))?.clone();
    let col = |name: &str| {
        headers
            .iter()
            .position(|h| h == name)
            .ok_or_else(|| err(1, format!("missing column {name}")))
    };
    let c_fibre = col("fibre")?;
    let c_group = col("spline_group")?;
    let c_le = col("l_e_mm")?;
    let c_ratio = col("l0_over_le_pct")?;
    let c_dt = col("delta_t_mm")?;
    let c_k = col("K_N_per_mm")?;
    let c_n = col("n")?;
    let mut rows = Vec::new();
    for (i, rec) in reader.records().enumerate() {
        let line = i + 2;
        let rec = rec.map_err(|e| err(line, e.to_string()))?;
        let field = |c: usize| rec.get(c).unwrap_or("").trim();
        let num = |c: usize| -> Result<f64, TissueError> {
            field(c).parse::<f64>().map_err(|e| {
                err(
                    line,
                    format!("column {}: {e}", headers.get(c).unwrap_or("?")),
                )
            })
        };
        let n_text = field(c_n).to_string();
        let n_last = n_text.rsplit('/').next().unwrap_or("");
        let fibres: f64 = n_last
            .parse()
            .map_err(|e| err(line, format!("fibre count {n_text:?}: {e}")))?;
        if !(fibres >= 1.0) {
            return Err(err(line, format!("fibre count {n_text:?} below 1")));
        }
        rows.push(FibreRow {
            fibre: field(c_fibre).to_string(),
            spline_group: field(c_group).to_string(),
            extension_length: num(c_le)? * 1e-3,
            slack_ratio: num(c_ratio)? * 1e-2,
            transition: num(c_dt)? * 1e-3,
            stiffness: num(c_k)? * 1e3,
            fibres_text: n_text,
            fibres,
        });
    }
    Ok(rows)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ligament(law: &str, parameters: &[(&str, f64)]) -> genu_model::Ligament {
        genu_model::Ligament {
            name: "MCLs1".into(),
            law: law.into(),
            linear_stiffness: 2000.0,
            slack_length: 0.05,
            transition_strain: 0.06,
            damping_coefficient: 0.003,
            parameters: parameters
                .iter()
                .map(|(k, v)| (k.to_string(), *v))
                .collect(),
            path: genu_model::GeometryPath {
                points: Vec::new(),
                wraps: Vec::new(),
            },
        }
    }

    /// Each law by its name; a wrong name, parameter or value is an error
    /// naming the ligament and what is wrong.
    #[test]
    fn bundle_law_from_the_model() {
        let b = BundleLaw::of(&ligament("blankevoort1991", &[])).unwrap();
        assert!(
            matches!(b, BundleLaw::Blankevoort1991(l) if l.stiffness == 2000.0 && l.slack_length == 0.05)
        );
        let c = BundleLaw::of(&ligament(
            "cadaver_fibre",
            &[("stiffness", 4e4), ("transition_elongation", 3e-3)],
        ))
        .unwrap();
        let BundleLaw::CadaverFibre(f) = c else {
            panic!("{c:?}")
        };
        assert_eq!((f.stiffness, f.transition, f.fibres), (4e4, 3e-3, 1.0));
        assert_eq!(f.toe_fraction, CadaverFibre::DEFAULT_TOE_FRACTION);
        for (l, says) in [
            (ligament("hooke", &[]), "unknown law 'hooke'"),
            (
                ligament("blankevoort1991", &[("stiffness", 1.0)]),
                "has no parameter 'stiffness'",
            ),
            (
                ligament("cadaver_fibre", &[("stiffness", 4e4)]),
                "needs parameter 'transition_elongation'",
            ),
            (
                ligament(
                    "cadaver_fibre",
                    &[
                        ("stiffness", 4e4),
                        ("transition_elongation", 3e-3),
                        ("toe_fraction", 0.9),
                    ],
                ),
                "must lie in [1/3, 2/3]",
            ),
            (
                ligament(
                    "cadaver_fibre",
                    &[("stiffness", -1.0), ("transition_elongation", 3e-3)],
                ),
                "must be positive",
            ),
        ] {
            let e = BundleLaw::of(&l).unwrap_err().to_string();
            assert!(e.contains("MCLs1") && e.contains(says), "{e}");
        }
    }

    /// Checks value and slope continuity of `f` at `x` by one-sided
    /// differences on both sides, and that the law's own derivative agrees.
    fn assert_c1(law: &dyn LigamentLaw, l: f64, v: f64, what: &str) {
        let h = 1e-9 * l;
        let left = law.evaluate(l - h, v);
        let right = law.evaluate(l + h, v);
        let mid = law.evaluate(l, v);
        // Slopes are compared against the law's slope scale (its slope a
        // little beyond the boundary), not the possibly zero local slope.
        let scale = mid
            .df_dl
            .abs()
            .max(law.evaluate(1.1 * l, v).df_dl.abs())
            .max(1.0);
        // Value continuity: the jump over 2h must be what the slope explains.
        let jump = right.force - left.force;
        assert!(
            (jump - 2.0 * h * mid.df_dl).abs() <= 1e-6 * scale * h + 1e-12,
            "{what}: value jump {jump} vs slope {}",
            mid.df_dl
        );
        // Slope continuity.
        assert!(
            (right.df_dl - left.df_dl).abs() <= 1e-5 * scale,
            "{what}: slope jump {} -> {}",
            left.df_dl,
            right.df_dl
        );
        // The analytic derivative agrees with a central difference away
        // from the boundary on each side.
        for side in [-1.0, 1.0] {
            let x = l + side * 1e-4 * l;
            let d = 1e-8 * l;
            let fd = (law.evaluate(x + d, v).force - law.evaluate(x - d, v).force) / (2.0 * d);
            let an = law.evaluate(x, v).df_dl;
            assert!(
                (fd - an).abs() <= 1e-5 * scale,
                "{what}: dF/dl {an} vs central difference {fd} at side {side}"
            );
            if v == 0.0 {
                // Blankevoort damping acts only while lengthening: dF/dv
                // has a kink at v = 0 by design.
                continue;
            }
            let dv = 1e-6;
            let fdv = (law.evaluate(x, v + dv).force - law.evaluate(x, v - dv).force) / (2.0 * dv);
            let anv = law.evaluate(x, v).df_dv;
            assert!(
                (fdv - anv).abs() <= 1e-6 * anv.abs().max(1.0),
                "{what}: dF/dv {anv} vs {fdv}"
            );
        }
    }

    #[test]
    fn path_forces_balance_and_do_the_virtual_work() {
        let pts = [
            Point3::new(0.0, 0.0, 0.0),
            Point3::new(0.01, 0.02, 0.0),
            Point3::new(0.015, 0.04, 0.005),
        ];
        let (l, f) = path_point_forces(&pts, 50.0);
        let expect = (pts[1] - pts[0]).norm() + (pts[2] - pts[1]).norm();
        assert!((l - expect).abs() < 1e-15);
        assert!(f.iter().sum::<Vector3<f64>>().norm() < 1e-12);
        // Moving the via point along x changes the length by dl; the work of
        // its force is -tension * dl.
        let h = 1e-7;
        let (mut plus, mut minus) = (pts, pts);
        plus[1].x += h;
        minus[1].x -= h;
        let dl = 0.5 * (path_point_forces(&plus, 0.0).0 - path_point_forces(&minus, 0.0).0);
        assert!((f[1].x * h + 50.0 * dl).abs() < 1e-6 * 50.0 * h);
    }

    #[test]
    fn blankevoort_values_and_c1_boundaries() {
        let law = Blankevoort1991::from_reference_strain(2000.0, 0.033, 0.02).unwrap();
        let l0 = 0.033 / 1.02;
        assert!((law.slack_length - l0).abs() < 1e-15);
        // Closed-form values in each region.
        assert_eq!(law.evaluate(0.99 * l0, 0.0).force, 0.0);
        let e = 0.03;
        let f = law.evaluate(l0 * (1.0 + e), 0.0).force;
        assert!((f - 2000.0 * e * e / 0.12).abs() < 1e-9);
        let e = 0.1;
        let f = law.evaluate(l0 * (1.0 + e), 0.0).force;
        assert!((f - 2000.0 * (e - 0.03)).abs() < 1e-9);
        // C1 at the slack length and at the transition strain, static and
        // while lengthening with damping.
        let damped = Blankevoort1991 {
            damping: 5.0,
            ..law
        };
        for (l, w) in [(damped, 0.0), (damped, 0.01), (law, 0.0)] {
            assert_c1(&l, l0, w, "slack");
            assert_c1(&l, l0 * 1.06, w, "transition");
            assert_c1(&l, l0 * 1.01, w, "damping phase end");
        }
        // Damping only while lengthening.
        assert_eq!(damped.evaluate(l0 * 1.1, -0.01).damping_force, 0.0);
        let fd = damped.evaluate(l0 * 1.1, 0.01).damping_force;
        assert!((fd - 5.0 * 0.01 / l0).abs() < 1e-9);
    }

    #[test]
    fn cadaver_fibre_c1_for_every_toe_shape() {
        for a in [1.0 / 3.0, 0.5, 0.6] {
            let law = CadaverFibre {
                slack_length: 0.04,
                transition: 0.0015,
                stiffness: 20e3,
                toe_fraction: a,
                damping: CadaverFibre::DEFAULT_DAMPING,
                fibres: 2.0,
            };
            for v in [0.0, 0.002] {
                assert_c1(&law, 0.04, v, "slack");
                assert_c1(&law, 0.0415, v, "transition");
            }
            // Linear region: slope K/n and the toe-end force alpha K dt / n.
            let f = law.evaluate(0.045, 0.0);
            assert!((f.df_dl - 10e3).abs() < 1e-9);
            let expect = (20e3 * (0.005 - 0.0015) + a * 20e3 * 0.0015) / 2.0;
            assert!((f.force - expect).abs() < 1e-9);
        }
    }

    #[test]
    fn cadaver_table_reads_in_si() {
        let path = Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../../trials/reference/passive_flexion_fibres.csv");
        let rows = read_passive_flexion_fibres(&path).unwrap();
        assert_eq!(rows.len(), 24);
        let acl1 = &rows[0];
        assert_eq!(acl1.fibre, "ACL1");
        assert!((acl1.law().slack_length - 0.04379 * 0.971).abs() < 1e-12);
        assert!((acl1.stiffness - 19090.0).abs() < 1e-9);
        let smcl = rows.iter().find(|r| r.fibre == "sMCL1").unwrap();
        assert_eq!(smcl.fibres_text, "2/3");
        assert_eq!(smcl.fibres, 3.0);
    }
}

/// A bundle's force law as its model names it ([`genu_model::Ligament::law`]):
/// the one place that maps law names to laws, so a new law is added here
/// alone.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum BundleLaw {
    /// "blankevoort1991": the ligament's own stiffness, transition strain
    /// and damping fields.
    Blankevoort1991(Blankevoort1991),
    /// "cadaver_fibre": parameters `stiffness` (N/m), `transition_elongation`
    /// (m), and optionally `damping` (N s/m, default the study's 1500),
    /// `fibres` (default 1) and `toe_fraction` (default 1/3).
    CadaverFibre(CadaverFibre),
}

impl BundleLaw {
    /// The law of the model's ligament `l`; an unknown law, a missing or
    /// unknown parameter or a non-positive one is an error naming the
    /// ligament.
    pub fn of(l: &genu_model::Ligament) -> Result<Self, TissueError> {
        let bad = |name: &str, value: f64, message: &str| TissueError::Parameter {
            name: format!("ligament {} {name}", l.name),
            value,
            message: message.into(),
        };
        let positive = |name: &str, value: f64| {
            if value > 0.0 && value.is_finite() {
                Ok(value)
            } else {
                Err(bad(name, value, "must be positive and finite"))
            }
        };
        let slack_length = positive("slack_length", l.slack_length)?;
        let known: &[&str] = match l.law.as_str() {
            "blankevoort1991" => &[],
            "cadaver_fibre" => &[
                "stiffness",
                "transition_elongation",
                "damping",
                "fibres",
                "toe_fraction",
            ],
            other => {
                return Err(TissueError::Model(format!(
                    "ligament {}: unknown law '{other}' (known: blankevoort1991, cadaver_fibre)",
                    l.name
                )))
            }
        };
        if let Some(k) = l.parameters.keys().find(|k| !known.contains(&k.as_str())) {
            return Err(TissueError::Model(format!(
                "ligament {}: law {} has no parameter '{k}'",
                l.name, l.law
            )));
        }
        let parameter = |name: &str, default: Option<f64>| match (l.parameters.get(name), default) {
            (Some(&v), _) => positive(name, v),
            (None, Some(v)) => Ok(v),
            (None, None) => Err(TissueError::Model(format!(
                "ligament {}: law {} needs parameter '{name}'",
                l.name, l.law
            ))),
        };
        Ok(match l.law.as_str() {
            "blankevoort1991" => BundleLaw::Blankevoort1991(Blankevoort1991 {
                stiffness: positive("linear_stiffness", l.linear_stiffness)?,
                transition_strain: positive("transition_strain", l.transition_strain)?,
                slack_length,
                damping: l.damping_coefficient,
            }),
            _ => {
                let toe_fraction =
                    parameter("toe_fraction", Some(CadaverFibre::DEFAULT_TOE_FRACTION))?;
                // A convex toe needs alpha in [1/3, 2/3] (see CadaverFibre).
                if !(1.0 / 3.0 - 1e-12..=2.0 / 3.0 + 1e-12).contains(&toe_fraction) {
                    return Err(bad("toe_fraction", toe_fraction, "must lie in [1/3, 2/3]"));
                }
                BundleLaw::CadaverFibre(CadaverFibre {
                    slack_length,
                    transition: parameter("transition_elongation", None)?,
                    stiffness: parameter("stiffness", None)?,
                    toe_fraction,
                    damping: parameter("damping", Some(CadaverFibre::DEFAULT_DAMPING))?,
                    fibres: parameter("fibres", Some(1.0))?,
                })
            }
        })
    }
}

impl BundleLaw {
    /// The same law with slack length `l0` (m), e.g. for calibration.
    pub fn with_slack_length(self, l0: f64) -> Self {
        match self {
            BundleLaw::Blankevoort1991(b) => BundleLaw::Blankevoort1991(Blankevoort1991 {
                slack_length: l0,
                ..b
            }),
            BundleLaw::CadaverFibre(c) => BundleLaw::CadaverFibre(CadaverFibre {
                slack_length: l0,
                ..c
            }),
        }
    }
}

impl LigamentLaw for BundleLaw {
    fn slack_length(&self) -> f64 {
        match self {
            BundleLaw::Blankevoort1991(b) => b.slack_length(),
            BundleLaw::CadaverFibre(c) => c.slack_length(),
        }
    }

    fn evaluate(&self, length: f64, speed: f64) -> LigamentForce {
        match self {
            BundleLaw::Blankevoort1991(b) => b.evaluate(length, speed),
            BundleLaw::CadaverFibre(c) => c.evaluate(length, speed),
        }
    }
}
