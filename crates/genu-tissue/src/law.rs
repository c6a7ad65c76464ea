//! Pressure-depth laws of articular cartilage layers (docs/method.md
//! section 6): Smith et al. 2018's elastic foundation on two layers, the
//! casting triangle's and the target's under its hit point, with the
//! combinations an OpenSim-JAM model file states:
//!
//! * formulation: linear (Bei and Fregly 2004, p = K d / h) or nonlinear
//!   (Blankevoort et al. 1991, p = -K ln(1 - d / h)), with the aggregate
//!   modulus K = (1 - nu) E / ((1 + nu)(1 - 2 nu));
//! * layers ([`ContactLayers`]): lumped, one layer of thickness h_C + h_T
//!   with the two meshes' mean E and mean nu; per mesh, the two layers in
//!   series, each with its own K_i and h_i, sharing the depth
//!   d = d_C + d_T at one pressure; or the casting layer alone (K_C, h_C)
//!   on a rigid target.
//!
//! Every law gives the pressure, its derivatives by the depth and by the
//! target thickness (exact, for a Newton solver) and the elastic energy per
//! unit area. The nonlinear laws are stiffer without bound as d approaches
//! the total thickness; beyond [`NONLINEAR_STRAIN_LIMIT`] of it they
//! continue along their tangent (pressure and slope continuous), so no
//! depth gives NaN or infinity.

use genu_model::{ContactFormulation, ContactLayers};

/// Strain d / h (h the thickness the law compresses) beyond which a nonlinear law continues linearly.
/// There p = -K ln(0.05) = 3.0 K (57 MPa for the Lenhart cartilage), far
/// above physiological cartilage pressures, so the limit changes no
/// realistic contact; it keeps the law finite where the logarithm is not.
pub const NONLINEAR_STRAIN_LIMIT: f64 = 0.95;

/// An elastic layer at one triangle.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Layer {
    /// Young's modulus E (Pa).
    pub young: f64,
    /// Poisson's ratio nu (below 0.5).
    pub poisson: f64,
    /// Thickness h (m).
    pub thickness: f64,
}

impl Layer {
    /// The aggregate (confined compression) modulus
    /// K = (1 - nu) E / ((1 + nu)(1 - 2 nu)) (Pa).
    pub fn aggregate_modulus(&self) -> f64 {
        aggregate_modulus(self.young, self.poisson)
    }
}

/// K = (1 - nu) E / ((1 + nu)(1 - 2 nu)) of a layer bonded to a rigid
/// base (Pa).
pub fn aggregate_modulus(young: f64, poisson: f64) -> f64 {
    (1.0 - poisson) * young / ((1.0 + poisson) * (1.0 - 2.0 * poisson))
}

/// The pressure of one triangle at one depth, with its derivatives.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Pressure {
    /// p (Pa).
    pub pressure: f64,
    /// dp/dd (Pa/m).
    pub by_depth: f64,
    /// dp/dh_T, by the target layer's thickness (Pa/m).
    pub by_target_thickness: f64,
    /// Elastic energy per unit area, the integral of p over the depth (J/m^2).
    pub energy: f64,
}

/// One articular layer law: formulation and layers.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ArticularLaw {
    /// Linear or nonlinear pressure-depth relation.
    pub formulation: ContactFormulation,
    /// Lumped, per mesh, or the casting layer alone.
    pub layers: ContactLayers,
}

impl ArticularLaw {
    /// Whether the target layer enters the law (its thickness is then
    /// needed under each hit).
    pub fn uses_target(&self) -> bool {
        self.layers != ContactLayers::Casting
    }

    /// The pressure at depth `d` (m, positive in contact) between the
    /// casting layer and the target layer (ignored when the casting layer
    /// is alone).
    pub fn pressure(&self, d: f64, casting: &Layer, target: &Layer) -> Pressure {
        let one_layer = |k: f64, h: f64, by_h: f64| match self.formulation {
            ContactFormulation::Linear => Pressure {
                pressure: k * d / h,
                by_depth: k / h,
                by_target_thickness: -by_h * k * d / (h * h),
                energy: 0.5 * k * d * d / h,
            },
            ContactFormulation::Nonlinear => {
                let p = single_nonlinear(k, h, d);
                Pressure {
                    by_target_thickness: by_h * p.by_target_thickness,
                    ..p
                }
            }
        };
        match self.layers {
            // dh/dh_T = 1 for the lumped layer, 0 for the casting one.
            ContactLayers::Lumped => one_layer(
                aggregate_modulus(
                    0.5 * (casting.young + target.young),
                    0.5 * (casting.poisson + target.poisson),
                ),
                casting.thickness + target.thickness,
                1.0,
            ),
            ContactLayers::Casting => {
                one_layer(casting.aggregate_modulus(), casting.thickness, 0.0)
            }
            ContactLayers::PerMesh => {
                let (kc, kt) = (casting.aggregate_modulus(), target.aggregate_modulus());
                match self.formulation {
                    ContactFormulation::Linear => {
                        // Springs in series: compliance s = h_C / K_C + h_T / K_T.
                        let s = casting.thickness / kc + target.thickness / kt;
                        Pressure {
                            pressure: d / s,
                            by_depth: 1.0 / s,
                            by_target_thickness: -d / (s * s * kt),
                            energy: 0.5 * d * d / s,
                        }
                    }
                    ContactFormulation::Nonlinear => {
                        series_nonlinear(d, [kc, kt], [casting.thickness, target.thickness])
                    }
                }
            }
        }
    }
}

/// p = -K ln(1 - d / h), continued along its tangent beyond the strain
/// limit; `by_target_thickness` holds dp/dh.
fn single_nonlinear(k: f64, h: f64, d: f64) -> Pressure {
    let dm = NONLINEAR_STRAIN_LIMIT * h;
    if d <= dm {
        let r = 1.0 - d / h;
        return Pressure {
            pressure: -k * r.ln(),
            by_depth: k / (h - d),
            by_target_thickness: -k * d / (h * (h - d)),
            energy: -k * ((d - h) * r.ln() - d),
        };
    }
    // p = p_m + p'_m (d - d_m) with d_m = a h, p_m = -K ln(1 - a) and
    // p'_m = K / ((1 - a) h): dp/dh = -p'_m ((d - d_m) / h + a).
    let a = NONLINEAR_STRAIN_LIMIT;
    let pm = -k * (1.0 - a).ln();
    let slope = k / ((1.0 - a) * h);
    let em = -k * ((dm - h) * (1.0 - a).ln() - dm);
    let e = d - dm;
    Pressure {
        pressure: pm + slope * e,
        by_depth: slope,
        by_target_thickness: -slope * (e / h + a),
        energy: em + pm * e + 0.5 * slope * e * e,
    }
}

/// Two nonlinear layers in series at one pressure p: each is compressed by
/// d_i = h_i (1 - exp(-p / K_i)) and d = d_C + d_T. D(p) = sum d_i is
/// increasing and concave, so Newton's method started below the root
/// (at the pressure of one layer with the smaller K and the total
/// thickness) climbs to it monotonically. Beyond the strain limit of the
/// total thickness the law continues along its tangent.
fn series_nonlinear(d: f64, k: [f64; 2], h: [f64; 2]) -> Pressure {
    let total = h[0] + h[1];
    let dm = NONLINEAR_STRAIN_LIMIT * total;
    let at = |depth: f64| -> (f64, f64, f64) {
        // Returns p, dD/dp at p, and dD/dh_T at p.
        let kmin = k[0].min(k[1]);
        let mut p = -kmin * (1.0 - depth / total).ln();
        let depth_of = |p: f64| -> (f64, f64) {
            let e = [(-p / k[0]).exp(), (-p / k[1]).exp()];
            (
                h[0] * (1.0 - e[0]) + h[1] * (1.0 - e[1]),
                h[0] / k[0] * e[0] + h[1] / k[1] * e[1],
            )
        };
        for _ in 0..100 {
            let (dd, slope) = depth_of(p);
            let step = (depth - dd) / slope;
            p += step;
            if !(step.abs() > 1e-15 * p.abs()) {
                break;
            }
        }
        let (_, slope) = depth_of(p);
        (p, slope, 1.0 - (-p / k[1]).exp())
    };
    // Energy of a layer compressed by d_i: -K_i h_i ((s - 1) ln(1 - s) - s)
    // with s = d_i / h_i (the integral of p over d_i).
    let energy = |p: f64| -> f64 {
        (0..2)
            .map(|i| {
                let s = 1.0 - (-p / k[i]).exp();
                -k[i] * h[i] * ((s - 1.0) * (1.0 - s).ln() - s)
            })
            .sum()
    };
    if d <= dm {
        let (p, slope, dh) = at(d);
        // Implicit function: D(p, h_T) = d, so dp/dd = 1 / D_p and
        // dp/dh_T = -D_h / D_p.
        return Pressure {
            pressure: p,
            by_depth: 1.0 / slope,
            by_target_thickness: -dh / slope,
            energy: energy(p),
        };
    }
    // The tangent at d_m = a (h_C + h_T). Its h_T-derivative needs the
    // second derivatives of p at d_m: p_m' = dp/dd, and
    // d(p_m)/dh_T = p_dd a + p_h, d(p_m')/dh_T = p_ddd a + p_dh, from
    // D_pp (d/dp of D_p) by the implicit function rule.
    let a = NONLINEAR_STRAIN_LIMIT;
    let (pm, slope, dh) = at(dm);
    let e = [(-pm / k[0]).exp(), (-pm / k[1]).exp()];
    let d_pp = -(h[0] / (k[0] * k[0]) * e[0] + h[1] / (k[1] * k[1]) * e[1]);
    let d_ph = e[1] / k[1];
    let p_d = 1.0 / slope;
    let p_h = -dh / slope;
    // d(p_d)/dd = -D_pp p_d^3; d(p_d)/dh = -(D_pp p_h + D_ph) p_d^2.
    let p_dd = -d_pp * p_d.powi(3);
    let p_dh = -(d_pp * p_h + d_ph) * p_d * p_d;
    let dpm_dh = p_d * a + p_h;
    let dslope_dh = p_dd * a + p_dh;
    let x = d - dm;
    Pressure {
        pressure: pm + p_d * x,
        by_depth: p_d,
        by_target_thickness: dpm_dh + dslope_dh * x - p_d * a,
        energy: energy(pm) + pm * x + 0.5 * p_d * x * x,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn layers() -> (Layer, Layer) {
        (
            Layer {
                young: 5e6,
                poisson: 0.45,
                thickness: 2e-3,
            },
            Layer {
                young: 10e6,
                poisson: 0.4,
                thickness: 3.5e-3,
            },
        )
    }

    fn laws() -> Vec<ArticularLaw> {
        let mut v = Vec::new();
        for formulation in [ContactFormulation::Linear, ContactFormulation::Nonlinear] {
            for layers in [
                ContactLayers::Lumped,
                ContactLayers::PerMesh,
                ContactLayers::Casting,
            ] {
                v.push(ArticularLaw {
                    formulation,
                    layers,
                });
            }
        }
        v
    }

    /// Closed forms: the lumped laws with the mean E and nu over h_C + h_T;
    /// the per-mesh laws' layers carry the same pressure and their depths
    /// add up to d; the casting layer alone ignores the target.
    #[test]
    fn pressures_match_the_closed_forms() {
        let (c, t) = layers();
        let d = 1.5e-3;
        let k = aggregate_modulus(7.5e6, 0.425);
        let h = 5.5e-3;
        let lin = ArticularLaw {
            formulation: ContactFormulation::Linear,
            layers: ContactLayers::Lumped,
        };
        let exact = k * d / h;
        assert!((lin.pressure(d, &c, &t).pressure - exact).abs() < 1e-12 * exact);
        let non = ArticularLaw {
            formulation: ContactFormulation::Nonlinear,
            layers: ContactLayers::Lumped,
        };
        let p = non.pressure(d, &c, &t).pressure;
        let exact = -k * (1.0 - d / h).ln();
        assert!((p - exact).abs() < 1e-12 * exact, "{p} vs {exact}");
        let (kc, kt) = (c.aggregate_modulus(), t.aggregate_modulus());
        let series = ArticularLaw {
            formulation: ContactFormulation::Linear,
            layers: ContactLayers::PerMesh,
        };
        let p = series.pressure(d, &c, &t).pressure;
        assert!((p / kc * c.thickness + p / kt * t.thickness - d).abs() < 1e-15);
        let series = ArticularLaw {
            formulation: ContactFormulation::Nonlinear,
            layers: ContactLayers::PerMesh,
        };
        let p = series.pressure(d, &c, &t).pressure;
        let dc = c.thickness * (1.0 - (-p / kc).exp());
        let dt = t.thickness * (1.0 - (-p / kt).exp());
        assert!((dc + dt - d).abs() < 1e-15, "{dc} + {dt} vs {d}");
        // Each layer alone obeys -K_i ln(1 - d_i / h_i) at the shared p.
        assert!((-kc * (1.0 - dc / c.thickness).ln() - p).abs() < 1e-6 * p);
        assert!((-kt * (1.0 - dt / t.thickness).ln() - p).abs() < 1e-6 * p);
        // With equal layers, per mesh equals lumped.
        let p_same = series.pressure(d, &c, &c).pressure;
        let p_lump = non.pressure(d, &c, &c).pressure;
        assert!(
            (p_same - p_lump).abs() < 1e-9 * p_lump,
            "{p_same} vs {p_lump}"
        );
        // The casting layer alone: K_C and h_C, whatever the target.
        for (formulation, exact) in [
            (ContactFormulation::Linear, kc * d / c.thickness),
            (
                ContactFormulation::Nonlinear,
                -kc * (1.0 - d / c.thickness).ln(),
            ),
        ] {
            let alone = ArticularLaw {
                formulation,
                layers: ContactLayers::Casting,
            };
            for target in [t, c] {
                let p = alone.pressure(d, &c, &target);
                assert!(
                    (p.pressure - exact).abs() < 1e-12 * exact,
                    "{formulation:?}"
                );
                assert_eq!(p.by_target_thickness, 0.0);
            }
        }
    }

    /// Derivatives by depth and by target thickness and the energy's
    /// derivative against central differences, below and beyond the strain
    /// limit, for every law.
    #[test]
    fn derivatives_match_finite_differences() {
        let (c, t) = layers();
        let total = c.thickness + t.thickness;
        for law in laws() {
            for strain in [0.05, 0.4, 0.9, 0.97, 1.0, 1.3] {
                let d = strain * total;
                let at = |d: f64, ht: f64| law.pressure(d, &c, &Layer { thickness: ht, ..t });
                let p = at(d, t.thickness);
                assert!(
                    p.pressure.is_finite() && p.pressure > 0.0,
                    "{law:?} {strain}"
                );
                let s = 1e-9;
                let dd =
                    (at(d + s, t.thickness).pressure - at(d - s, t.thickness).pressure) / (2.0 * s);
                let dh =
                    (at(d, t.thickness + s).pressure - at(d, t.thickness - s).pressure) / (2.0 * s);
                let de =
                    (at(d + s, t.thickness).energy - at(d - s, t.thickness).energy) / (2.0 * s);
                let tol = 1e-5;
                assert!(
                    (dd - p.by_depth).abs() <= tol * p.by_depth.abs(),
                    "{law:?} at strain {strain}: dp/dd {} vs {dd}",
                    p.by_depth
                );
                assert!(
                    (dh - p.by_target_thickness).abs() <= tol * p.by_depth.abs(),
                    "{law:?} at strain {strain}: dp/dh {} vs {dh}",
                    p.by_target_thickness
                );
                assert!(
                    (de - p.pressure).abs() <= tol * p.pressure,
                    "{law:?} at strain {strain}: de/dd {de} vs p {}",
                    p.pressure
                );
            }
        }
    }
}
