//! Elastic-foundation articular contact (docs/method.md section 6) with its
//! analytic stiffness.
//!
//! # Model
//! A [`ContactPair`] couples a *casting* mesh C (the one with fewer
//! triangles, by docs/method.md's rule; see [`ContactPair::with_fewer_casting`])
//! and a *target* mesh T, each fixed in its own body frame. Both meshes must
//! have outward normals. For each casting triangle with centroid c, outward
//! unit normal n and area A (all moved into the target frame), the
//! penetration depth d is measured *along the casting normal*: the line
//! c - s n (s >= 0) is followed back to its first crossing with the target
//! surface. The triangle is in contact when that first crossing leaves the
//! target (the target face's outward normal m has n . m < 0), i.e. c lies
//! inside the target; then d = (c - q) . m / (n . m) > 0 for the hit face's
//! plane (point q, unit normal m). Depths beyond `max_depth` are not seen.
//!
//! Why a ray along the casting normal rather than a signed distance: it is
//! the elastic-foundation definition (the layer is compressed along the
//! casting surface's normal; it reproduces the closed-form sphere-on-plane
//! force), and d is a smooth function of the pose while the hit stays on one
//! target face (a signed distance switches between face, edge and vertex
//! regions with different formulas). Across a target edge d is continuous
//! and its gradient jumps by the dihedral angle.
//!
//! # Smooth target surface
//! With [`ContactOptions::smoothing`] = Some(h) the target is represented by
//! the smooth signed distance f of [`crate::smooth::SmoothSurface`]
//! (support radius h) instead of its facets: a casting triangle is in
//! contact when its centroid c is inside (d = -f(c) > 0, the triangle facing
//! the surface), and its force p A acts through c along grad f, the
//! energy's gradient. Force and stiffness are then continuous in the pose
//! (only the pressure's slope jumps, where a triangle enters contact at zero
//! depth). The knee (genu-passive) uses h = 3 mm.
//!
//! # Forces: exactly minus the gradient of the energy
//! The contact energy is E = sum_i A_i e_i(d_i) with e = integral of p, so
//! E = sum k_i d_i^2 A_i / 2 for the linear laws (the articular laws'
//! energies are in [`crate::law`]). The generalised force
//! is Q = -dE/dxi (xi the relative twist below), so the contact is
//! conservative and the stiffness is the derivative of an exact gradient.
//! Per triangle this is a force of magnitude p A / |n . m| along the target
//! face's outward normal m, acting at the hit point x = c - d n on the
//! target surface (rather than p A n at the centroid, which is not the
//! gradient of any energy; the two differ to first order in the angle
//! between n and -m and in d).
//!
//! Consequences for a solver: the energy is a merit function for line
//! searches; the stiffness is the exact derivative on the smooth branch
//! where every contacting triangle keeps its hit face. On a faceted target
//! the energy has a kink where a hit point crosses a target edge, so the
//! wrench jumps there by about p A times the dihedral angle for that one
//! triangle (about 1e-4 of the load on the Lenhart meshes); a triangle
//! entering or leaving contact does so at zero pressure, continuously.
//!
//! # Conventions (for chaining with joint Jacobians)
//! * Pose: `x_tc` maps casting-frame coordinates to target-frame ones
//!   (p_T = x_tc * p_C): the pose of the casting body in the target frame.
//! * Twist xi = (omega, v), angular part first, in target-frame
//!   coordinates, of the casting body relative to the target, with v the
//!   velocity of the casting-body point at the target-frame origin: a
//!   casting point at p_T moves by omega x p_T + v. (A spatial twist in the
//!   target frame; perturbed pose exp(xi) * x_tc.)
//! * Wrench Q = (moment, force), moment first, on the casting body, in
//!   target-frame coordinates, moment about the target-frame origin. It is
//!   conjugate to xi: the power is Q . xi. The wrench on the target body is
//!   -Q (same point, same frame).
//! * Stiffness K = dQ/dxi (6x6, same orderings), evaluated with the target
//!   fixed. It is not symmetric in general: Q is a load whose point of
//!   application moves with the body. With joint coordinates q, xi = J(q) dq
//!   gives the generalised forces tau = J^T Q and
//!   dtau/dq = J^T K J + (dJ^T/dq) Q.
//!   [`change_frame`] re-expresses Q and K in another fixed frame;
//!   [`target_stiffness`] gives dQ/dxi for a twist of the target body.
//!
//! # Search
//! Each mesh's triangle BVH (parry3d) is built once. The casting mesh also
//! gets, once, a BVH over its search segments c .. c - max_depth n (body
//! frame). An evaluation runs one simultaneous traversal of the two trees
//! (casting boxes carried into the target frame and re-boxed; at casting
//! leaves the segment itself is slab-tested), then one ray-triangle test per
//! surviving (casting triangle, target triangle) pair, keeping the nearest
//! crossing. The result is a function of the pose alone: no state from
//! earlier evaluations changes it. A per-ray warm start (test last
//! evaluation's hit face first) does not pay here, because the traversal
//! that proves the other triangles out of contact dominates the cost and is
//! needed anyway; the reuse that does help is
//! [`ContactPair::evaluate_on_faces`], which skips the search and evaluates
//! the smooth branch through the faces of an earlier evaluation (for
//! Jacobian differences, or inner iterations of a solver that re-searches
//! once per outer step).

use crate::law::{ArticularLaw, Layer, Pressure};
use crate::mesh::Mesh;
use crate::smooth::{NearPatches, SmoothSurface};
use crate::TissueError;
use genu_model::ContactFormulation;
use nalgebra::{Isometry3, Matrix3, Matrix6, Point3, Vector3, Vector6};
use parry3d_f64::bounding_volume::Aabb;
use parry3d_f64::math::{Mat3 as GMat, Vector as GVec};
use parry3d_f64::partitioning::{Bvh, BvhBuildStrategy, BvhNode};
use std::sync::Arc;

fn to_glam(v: &Vector3<f64>) -> GVec {
    GVec::new(v.x, v.y, v.z)
}

fn skew(v: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -v.z, v.y, v.z, 0.0, -v.x, -v.y, v.x, 0.0)
}

/// Pressure-depth law of the elastic foundation.
#[derive(Clone, Debug, PartialEq)]
pub enum PressureLaw {
    /// p = k d with pressure module k (N/m^3).
    Linear {
        /// k (N/m^3).
        modulus: f64,
    },
    /// Bei and Fregly layer: p = K d / h with K = (1 - nu) E / ((1 + nu)(1 - 2 nu))
    /// (Pa) and one thickness h (m) for every casting triangle.
    Layer {
        /// K (Pa).
        bulk_modulus: f64,
        /// h (m).
        thickness: f64,
    },
    /// Layer law with a thickness (m) per casting triangle.
    LayerPerTriangle {
        /// K (Pa).
        bulk_modulus: f64,
        /// h per casting triangle (m).
        thickness: Vec<f64>,
    },
    /// Smith 2018's articular law ([`crate::law`]): each casting
    /// triangle's layer against the target's layer under its hit (the hit
    /// face on a faceted target; the smooth interpolation of the target's
    /// thickness at the casting centroid on a smooth one), linear or
    /// nonlinear, lumped, per mesh or the casting layer alone.
    Articular {
        /// Formulation and layers.
        law: ArticularLaw,
        /// The casting mesh's layer.
        casting: MeshLayer,
        /// The target mesh's layer (unused by the casting layer alone).
        target: MeshLayer,
    },
}

/// The elastic layer of one contact mesh.
#[derive(Clone, Debug, PartialEq)]
pub struct MeshLayer {
    /// Young's modulus E (Pa).
    pub young: f64,
    /// Poisson's ratio nu, in [0, 0.5).
    pub poisson: f64,
    /// Thickness (m): one value for every triangle, or one per triangle.
    pub thickness: Thickness,
}

/// A mesh's layer thickness.
#[derive(Clone, Debug, PartialEq)]
pub enum Thickness {
    /// The same thickness (m) under every triangle.
    Constant(f64),
    /// One thickness (m) per triangle, in the mesh's order.
    PerTriangle(Vec<f64>),
}

impl MeshLayer {
    /// The layers of `n` triangles, checked: E positive, nu in [0, 0.5),
    /// thicknesses positive, one per triangle when given per triangle.
    fn layers(&self, n: usize, role: &str) -> Result<Vec<Layer>, TissueError> {
        let bad = |name: &str, value: f64, message: &str| TissueError::Parameter {
            name: format!("{role} {name}"),
            value,
            message: message.into(),
        };
        if !(self.young > 0.0 && self.young.is_finite()) {
            return Err(bad(
                "elastic modulus",
                self.young,
                "must be positive and finite",
            ));
        }
        if !(self.poisson >= 0.0 && self.poisson < 0.5) {
            return Err(bad("Poisson's ratio", self.poisson, "must be in [0, 0.5)"));
        }
        let h = match &self.thickness {
            Thickness::Constant(h) => vec![*h; n],
            Thickness::PerTriangle(h) if h.len() == n => h.clone(),
            Thickness::PerTriangle(h) => {
                return Err(bad(
                    "thickness count",
                    h.len() as f64,
                    &format!("expected one per triangle ({n})"),
                ))
            }
        };
        h.iter()
            .map(|&thickness| {
                if thickness > 0.0 && thickness.is_finite() {
                    Ok(Layer {
                        young: self.young,
                        poisson: self.poisson,
                        thickness,
                    })
                } else {
                    Err(bad("thickness", thickness, "must be positive and finite"))
                }
            })
            .collect()
    }
}

/// A pair's pressure law per casting triangle, ready to evaluate
/// (immutable model data).
#[derive(Clone, Debug)]
enum TriangleLaw {
    /// p = k_i d, k_i per casting triangle (N/m^3): the linear laws that
    /// do not depend on the target layer.
    Linear(Vec<f64>),
    /// The casting triangles' layers against the target triangles' layers.
    Articular {
        law: ArticularLaw,
        casting: Vec<Layer>,
        target: Vec<Layer>,
    },
}

impl TriangleLaw {
    /// Casting triangle i at depth d against a target layer of thickness
    /// `target_thickness` (ignored by the laws without a target layer).
    fn at(&self, i: usize, d: f64, target_thickness: f64) -> Pressure {
        match self {
            TriangleLaw::Linear(k) => Pressure {
                pressure: k[i] * d,
                by_depth: k[i],
                by_target_thickness: 0.0,
                energy: 0.5 * k[i] * d * d,
            },
            TriangleLaw::Articular {
                law,
                casting,
                target,
            } => {
                let target = target.first().map_or(casting[i], |t| Layer {
                    thickness: target_thickness,
                    ..*t
                });
                law.pressure(d, &casting[i], &target)
            }
        }
    }

    /// Whether the law needs the target layer's thickness under each hit.
    fn uses_target(&self) -> bool {
        matches!(self, TriangleLaw::Articular { law, .. } if law.uses_target())
    }

    /// The target layer's thickness under target triangle j (zero for the
    /// laws without a target layer).
    fn target_thickness(&self, j: usize) -> f64 {
        match self {
            TriangleLaw::Articular { law, target, .. } if law.uses_target() => target[j].thickness,
            _ => 0.0,
        }
    }
}

impl PressureLaw {
    /// The lunge study's pressure module (N/m^3).
    pub const DEFAULT_MODULUS: f64 = 9.26e9;
    /// Lenhart model cartilage: E = 5 MPa, nu = 0.45.
    pub const LENHART_YOUNG: f64 = 5e6;
    /// Lenhart model cartilage's Poisson's ratio.
    pub const LENHART_POISSON: f64 = 0.45;

    /// p = 9.26e9 d.
    pub fn default_linear() -> Self {
        PressureLaw::Linear {
            modulus: Self::DEFAULT_MODULUS,
        }
    }

    /// Bulk (aggregate) modulus K of a thin bonded layer.
    pub fn layer_bulk_modulus(young: f64, poisson: f64) -> f64 {
        (1.0 - poisson) * young / ((1.0 + poisson) * (1.0 - 2.0 * poisson))
    }

    /// Bei-Fregly layer law with constant thickness.
    pub fn bei_fregly(young: f64, poisson: f64, thickness: f64) -> Self {
        PressureLaw::Layer {
            bulk_modulus: Self::layer_bulk_modulus(young, poisson),
            thickness,
        }
    }

    /// The law per triangle for `n` casting and `m` target triangles.
    fn triangle_law(&self, n: usize, m: usize) -> Result<TriangleLaw, TissueError> {
        let PressureLaw::Articular {
            law,
            casting,
            target,
        } = self
        else {
            return self.moduli(n).map(TriangleLaw::Linear);
        };
        let casting = casting.layers(n, "casting mesh")?;
        if !law.uses_target() && law.formulation == ContactFormulation::Linear {
            // p = K_C d / h_C: one modulus per triangle, as the layer laws.
            return Ok(TriangleLaw::Linear(
                casting
                    .iter()
                    .map(|l| l.aggregate_modulus() / l.thickness)
                    .collect(),
            ));
        }
        Ok(TriangleLaw::Articular {
            law: *law,
            casting,
            target: if law.uses_target() {
                target.layers(m, "target mesh")?
            } else {
                Vec::new() // the casting layer alone: no target layer
            },
        })
    }

    /// Per-triangle modulus dp/dd (N/m^3) of the linear laws for `n`
    /// casting triangles.
    fn moduli(&self, n: usize) -> Result<Vec<f64>, TissueError> {
        let check = |name: &str, v: f64| {
            if v > 0.0 && v.is_finite() {
                Ok(v)
            } else {
                Err(TissueError::Parameter {
                    name: name.into(),
                    value: v,
                    message: "must be positive and finite".into(),
                })
            }
        };
        match self {
            PressureLaw::Linear { modulus } => Ok(vec![check("pressure modulus", *modulus)?; n]),
            PressureLaw::Layer {
                bulk_modulus,
                thickness,
            } => Ok(vec![
                check("bulk modulus", *bulk_modulus)?
                    / check("cartilage thickness", *thickness)?;
                n
            ]),
            PressureLaw::LayerPerTriangle {
                bulk_modulus,
                thickness,
            } => {
                if thickness.len() != n {
                    return Err(TissueError::Parameter {
                        name: "thickness count".into(),
                        value: thickness.len() as f64,
                        message: format!("expected one per casting triangle ({n})"),
                    });
                }
                let k = check("bulk modulus", *bulk_modulus)?;
                thickness
                    .iter()
                    .map(|&h| Ok(k / check("cartilage thickness", h)?))
                    .collect()
            }
            PressureLaw::Articular { .. } => unreachable!("handled by triangle_law"),
        }
    }
}

/// A contact mesh in its body frame with the per-triangle data and the BVH
/// both built once. Share it between pairs with `Arc`.
#[derive(Clone, Debug)]
pub struct ContactMesh {
    /// The mesh's name (in errors and reports).
    pub name: String,
    vertices: Vec<Vector3<f64>>,
    triangles: Vec<[u32; 3]>,
    centroids: Vec<Vector3<f64>>,
    normals: Vec<Vector3<f64>>,
    areas: Vec<f64>,
    bvh: Bvh,
}

impl ContactMesh {
    /// Builds the per-triangle data and the triangle BVH; rejects empty
    /// meshes, bad indices and zero-area triangles (their normal is
    /// undefined).
    pub fn new(name: impl Into<String>, mesh: &Mesh) -> Result<Self, TissueError> {
        let name = name.into();
        let bad = |message: String| TissueError::Mesh {
            mesh: name.clone(),
            message,
        };
        if mesh.triangles.is_empty() {
            return Err(bad("no triangles".into()));
        }
        let vertices: Vec<Vector3<f64>> = mesh.vertices.iter().map(|p| p.coords).collect();
        let mut centroids = Vec::with_capacity(mesh.triangles.len());
        let mut normals = Vec::with_capacity(mesh.triangles.len());
        let mut areas = Vec::with_capacity(mesh.triangles.len());
        let mut boxes = Vec::with_capacity(mesh.triangles.len());
        for (t, tri) in mesh.triangles.iter().enumerate() {
            if tri.iter().any(|&i| i as usize >= vertices.len()) {
                return Err(bad(format!("triangle {t} indexes a missing vertex")));
            }
            let [a, b, c] = tri.map(|i| vertices[i as usize]);
            let sn = (b - a).cross(&(c - a));
            let norm = sn.norm();
            if !(norm > 0.0) {
                return Err(bad(format!("triangle {t} has zero area")));
            }
            centroids.push((a + b + c) / 3.0);
            normals.push(sn / norm);
            areas.push(0.5 * norm);
            let lo = a.inf(&b).inf(&c);
            let hi = a.sup(&b).sup(&c);
            boxes.push(Aabb::new(to_glam(&lo), to_glam(&hi)));
        }
        let bvh = Bvh::from_leaves(BvhBuildStrategy::Binned, &boxes);
        Ok(Self {
            name,
            vertices,
            triangles: mesh.triangles.clone(),
            centroids,
            normals,
            areas,
            bvh,
        })
    }

    /// Number of triangles.
    pub fn triangle_count(&self) -> usize {
        self.triangles.len()
    }

    /// Triangle centroids in the body frame (for plotting pressures).
    pub fn centroids(&self) -> &[Vector3<f64>] {
        &self.centroids
    }

    /// Unit outward triangle normals in the body frame.
    pub fn normals(&self) -> &[Vector3<f64>] {
        &self.normals
    }

    /// Triangle areas (m^2).
    pub fn areas(&self) -> &[f64] {
        &self.areas
    }
}

/// Cartilage thickness under each triangle of `cartilage`: the distance
/// along the inward normal from the centroid to the first crossing of
/// `bone` (both meshes in the same body frame), up to `max` (m); `None`
/// where nothing is crossed (e.g. the rim, or the bone-side faces). Feeds
/// [`PressureLaw::LayerPerTriangle`].
pub fn thickness_along_normals(
    cartilage: &ContactMesh,
    bone: &ContactMesh,
    max: f64,
) -> Vec<Option<f64>> {
    (0..cartilage.triangle_count())
        .map(|i| {
            let o = cartilage.centroids[i];
            let dir = -cartilage.normals[i];
            let ray = parry3d_f64::query::Ray::new(to_glam(&o), to_glam(&dir));
            bone.bvh
                .cast_ray(&ray, max, |j, best| {
                    let [a, b, c] = bone.triangles[j as usize].map(|v| &bone.vertices[v as usize]);
                    ray_triangle(&o, &dir, a, b, c, best)
                })
                .map(|(_, s)| s)
        })
        .collect()
}

/// A weak 6-DOF spring between the two bodies (translation at the casting
/// origin, N/m; rotation, N m/rad) towards a reference relative pose, so
/// that a solver keeps a well-posed problem when the surfaces separate.
#[derive(Clone, Debug, PartialEq)]
pub struct Regulariser {
    /// Translational stiffness (N/m).
    pub linear: f64,
    /// Rotational stiffness (N m/rad).
    pub angular: f64,
    /// Reference pose of the casting body in the target frame.
    pub reference: Isometry3<f64>,
    /// Act only when no triangle of the pair is in contact (the default);
    /// otherwise always. The switch makes the load jump by the spring's
    /// force at first contact (small when the reference pose is near
    /// contact); with `false` the loads stay continuous and the spring's
    /// share, always reported, biases the equilibrium by that much.
    pub only_without_contact: bool,
}

impl Regulariser {
    /// About 5e4 N/m (docs/method.md section 6), rotation 5e4 N/m times (20 mm)^2.
    pub fn weak(reference: Isometry3<f64>) -> Self {
        Self {
            linear: 5e4,
            angular: 5e4 * 0.02 * 0.02,
            reference,
            only_without_contact: true,
        }
    }

    /// Energy, wrench and stiffness in the pair's conventions. The
    /// rotational energy is k_a (3 - tr(R R_ref^T)) / 2 (= k_a theta^2 / 2
    /// for small angles), smooth everywhere.
    fn load(&self, x_tc: &Isometry3<f64>) -> RegulariserLoad {
        let t = x_tc.translation.vector;
        let e = t - self.reference.translation.vector;
        let k = self.linear;
        let f = -k * e;
        let m = (x_tc.rotation * self.reference.rotation.inverse())
            .to_rotation_matrix()
            .into_inner();
        let a = Vector3::new(
            m[(2, 1)] - m[(1, 2)],
            m[(0, 2)] - m[(2, 0)],
            m[(1, 0)] - m[(0, 1)],
        );
        let ka = self.angular;
        let mut wrench = Vector6::zeros();
        wrench
            .fixed_rows_mut::<3>(0)
            .copy_from(&(t.cross(&f) - 0.5 * ka * a));
        wrench.fixed_rows_mut::<3>(3).copy_from(&f);
        let (st, sf) = (skew(&t), skew(&f));
        let mut stiffness = Matrix6::zeros();
        let rot = -0.5 * ka * (Matrix3::identity() * m.trace() - m);
        stiffness
            .fixed_view_mut::<3, 3>(0, 0)
            .copy_from(&(sf * st + k * st * st + rot));
        stiffness
            .fixed_view_mut::<3, 3>(0, 3)
            .copy_from(&(-sf - k * st));
        stiffness.fixed_view_mut::<3, 3>(3, 0).copy_from(&(k * st));
        stiffness
            .fixed_view_mut::<3, 3>(3, 3)
            .copy_from(&(-k * Matrix3::identity()));
        RegulariserLoad {
            energy: 0.5 * k * e.norm_squared() + 0.5 * ka * (3.0 - m.trace()),
            wrench,
            stiffness,
        }
    }
}

/// What the regularising spring carried in one evaluation.
#[derive(Clone, Debug, PartialEq)]
pub struct RegulariserLoad {
    /// The spring's energy (J).
    pub energy: f64,
    /// Its wrench on the casting body, target frame (moment, force).
    pub wrench: Vector6<f64>,
    /// Its stiffness dQ/dxi.
    pub stiffness: Matrix6<f64>,
}

/// Options of a contact pair.
#[derive(Clone, Debug, PartialEq)]
pub struct ContactOptions {
    /// Largest penetration depth searched for (m). Deeper casting triangles
    /// are treated as out of contact.
    pub max_depth: f64,
    /// A weak spring to a reference pose ([`Regulariser`]), or none.
    pub regulariser: Option<Regulariser>,
    /// The direction of each triangle's force.
    pub force_direction: ForceDirection,
    /// Support radius (m) of the target's smooth surface
    /// ([`crate::smooth::SmoothSurface`]), or None for the faceted target
    /// and ray casting. With it, a casting triangle's depth is minus the
    /// smooth signed distance of its centroid, and its force (p A along the
    /// surface's gradient) is continuous with continuous stiffness.
    pub smoothing: Option<f64>,
}

impl Default for ContactOptions {
    fn default() -> Self {
        Self {
            max_depth: 3e-3,
            regulariser: None,
            force_direction: ForceDirection::TargetNormal,
            smoothing: None,
        }
    }
}

impl ContactOptions {
    /// Checks the options: `max_depth` and `smoothing` finite and positive,
    /// a regulariser's stiffnesses finite and not negative; the error names
    /// the field and its value.
    pub fn validate(&self) -> Result<(), TissueError> {
        let bad = |name: &str, value: f64, message: &str| {
            Err(TissueError::Parameter {
                name: name.into(),
                value,
                message: message.into(),
            })
        };
        if !(self.max_depth.is_finite() && self.max_depth > 0.0) {
            return bad("max_depth", self.max_depth, "must be finite and positive");
        }
        if let Some(h) = self.smoothing.filter(|h| !(h.is_finite() && *h > 0.0)) {
            return bad("smoothing", h, "must be finite and positive");
        }
        if let Some(r) = &self.regulariser {
            for (name, value) in [
                ("regulariser.linear", r.linear),
                ("regulariser.angular", r.angular),
            ] {
                if !(value.is_finite() && value >= 0.0) {
                    return bad(name, value, "must be finite and not negative");
                }
            }
        }
        Ok(())
    }
}

/// The direction of each casting triangle's contact force.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ForceDirection {
    /// p A / |n . m| along the target face's normal m at the hit point: the
    /// exact gradient of the contact energy (conservative, symmetric
    /// stiffness), but it jumps where a hit point crosses a target edge.
    TargetNormal,
    /// p A along the casting triangle's own normal -n at its centroid
    /// (docs/method.md section 6): continuous across target edges (only its
    /// derivative jumps there), so an equilibrium solver is not stalled by
    /// the faceting; not the gradient of an energy, and its stiffness is
    /// not symmetric.
    CastingNormal,
}

/// One casting triangle in contact.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TriangleContact {
    /// Index of the casting triangle.
    pub casting_triangle: u32,
    /// Index of the target face it hit (`u32::MAX` on a smooth surface).
    pub target_triangle: u32,
    /// Index of its site in the pair.
    pub site: u16,
    /// Penetration depth (m).
    pub depth: f64,
    /// Pressure (Pa).
    pub pressure: f64,
}

/// Loads of one contact site (the pair, or one part of it after a split).
#[derive(Clone, Debug, PartialEq)]
pub struct SiteResult {
    /// The site's name.
    pub name: String,
    /// (moment about the target-frame origin, force) on the casting body,
    /// target-frame coordinates.
    pub wrench: Vector6<f64>,
    /// dQ/dxi (zero when not requested).
    pub stiffness: Matrix6<f64>,
    /// Elastic energy sum A e(d) (J).
    pub energy: f64,
    /// Summed area of the casting triangles in contact (m^2).
    pub contact_area: f64,
    /// Largest pressure (Pa).
    pub peak_pressure: f64,
    /// Total normal load sum p A over the contact area (Pa).
    pub mean_pressure: f64,
    /// Casting triangles in contact.
    pub triangles_in_contact: usize,
    /// Pressure-weighted mean of the hit points, target frame.
    pub centre_of_pressure: Option<Point3<f64>>,
}

impl SiteResult {
    /// A site that carries nothing.
    pub fn empty(name: &str) -> Self {
        Self {
            name: name.to_string(),
            wrench: Vector6::zeros(),
            stiffness: Matrix6::zeros(),
            energy: 0.0,
            contact_area: 0.0,
            peak_pressure: 0.0,
            mean_pressure: 0.0,
            triangles_in_contact: 0,
            centre_of_pressure: None,
        }
    }

    /// Force on the casting body, target frame (N).
    pub fn force(&self) -> Vector3<f64> {
        self.wrench.fixed_rows::<3>(3).into_owned()
    }

    /// Moment on the casting body about `point` (target frame, N m).
    pub fn moment_about(&self, point: &Point3<f64>) -> Vector3<f64> {
        self.wrench.fixed_rows::<3>(0) - point.coords.cross(&self.force())
    }
}

/// All sites of a pair after one evaluation.
#[derive(Clone, Debug, PartialEq)]
pub struct PairResult {
    /// Each site's loads, in the pair's site order.
    pub sites: Vec<SiteResult>,
    /// The regularising spring's load when it acted in this evaluation.
    pub regulariser: Option<RegulariserLoad>,
}

impl PairResult {
    /// Sum of the sites and the regulariser: what a solver applies.
    pub fn total_wrench(&self) -> Vector6<f64> {
        let mut w: Vector6<f64> = self.sites.iter().map(|s| s.wrench).sum();
        if let Some(r) = &self.regulariser {
            w += r.wrench;
        }
        w
    }

    /// Sum of the sites' and the regulariser's stiffness.
    pub fn total_stiffness(&self) -> Matrix6<f64> {
        let mut k: Matrix6<f64> = self.sites.iter().map(|s| s.stiffness).sum();
        if let Some(r) = &self.regulariser {
            k += r.stiffness;
        }
        k
    }

    /// Sum of the sites' and the regulariser's energy (J).
    pub fn total_energy(&self) -> f64 {
        self.sites.iter().map(|s| s.energy).sum::<f64>()
            + self.regulariser.as_ref().map_or(0.0, |r| r.energy)
    }
}

/// Re-expresses a wrench and stiffness from the target frame T in another
/// fixed frame F, given `x_ft` (p_F = x_ft * p_T): moments then act about
/// F's origin and twists are taken at F's origin in F's axes.
pub fn change_frame(
    x_ft: &Isometry3<f64>,
    wrench: &Vector6<f64>,
    stiffness: &Matrix6<f64>,
) -> (Vector6<f64>, Matrix6<f64>) {
    // xi_F = Ad xi_T with Ad = [[R, 0], [[p] R, R]]; Q_T = Ad^T Q_F.
    let r = x_ft.rotation.to_rotation_matrix().into_inner();
    let p = x_ft.translation.vector;
    let mut ad = Matrix6::zeros();
    ad.fixed_view_mut::<3, 3>(0, 0).copy_from(&r);
    ad.fixed_view_mut::<3, 3>(3, 3).copy_from(&r);
    ad.fixed_view_mut::<3, 3>(3, 0).copy_from(&(skew(&p) * r));
    let ad_inv = {
        let mut m = Matrix6::zeros();
        let rt = r.transpose();
        m.fixed_view_mut::<3, 3>(0, 0).copy_from(&rt);
        m.fixed_view_mut::<3, 3>(3, 3).copy_from(&rt);
        m.fixed_view_mut::<3, 3>(3, 0).copy_from(&(-rt * skew(&p)));
        m
    };
    let q = ad_inv.transpose() * wrench;
    let k = ad_inv.transpose() * stiffness * ad_inv;
    (q, k)
}

/// Derivative of the casting body's wrench `wrench` (target frame, as
/// returned) with respect to a twist of the *target* body (same convention:
/// angular part first, target-frame axes, velocity at the target-frame
/// origin; the frame is held where the target was), the casting body held
/// fixed. Loads depend only on the relative pose, and a common rigid motion
/// of both bodies carries the wrench along with it, so
/// `dQ/dxi_target = D(Q) - K` with `D(Q) = [[-M^, -F^], [-F^, 0]]`, where
/// `v^` is the cross-product matrix of v and Q = (M, F).
/// With both bodies driven by coordinates, dQ = K xi_casting + dQ/dxi_target xi_target.
pub fn target_stiffness(wrench: &Vector6<f64>, stiffness: &Matrix6<f64>) -> Matrix6<f64> {
    let m = skew(&wrench.fixed_rows::<3>(0).into_owned());
    let f = skew(&wrench.fixed_rows::<3>(3).into_owned());
    let mut d = Matrix6::zeros();
    d.fixed_view_mut::<3, 3>(0, 0).copy_from(&(-m));
    d.fixed_view_mut::<3, 3>(0, 3).copy_from(&(-f));
    d.fixed_view_mut::<3, 3>(3, 0).copy_from(&(-f));
    d - stiffness
}

/// Möller-Trumbore: distance s >= 0 along `dir` to triangle (a, b, c), or None.
#[inline]
fn ray_triangle(
    o: &Vector3<f64>,
    dir: &Vector3<f64>,
    a: &Vector3<f64>,
    b: &Vector3<f64>,
    c: &Vector3<f64>,
    s_max: f64,
) -> Option<f64> {
    let e1 = b - a;
    let e2 = c - a;
    let p = dir.cross(&e2);
    let det = e1.dot(&p);
    if det.abs() < 1e-300 {
        return None;
    }
    let inv = 1.0 / det;
    let tv = o - a;
    let u = tv.dot(&p) * inv;
    if !(0.0..=1.0).contains(&u) {
        return None;
    }
    let q = tv.cross(&e1);
    let v = dir.dot(&q) * inv;
    if v < 0.0 || u + v > 1.0 {
        return None;
    }
    let s = e2.dot(&q) * inv;
    (s >= 0.0 && s <= s_max).then_some(s)
}

/// A casting mesh against a target mesh, split into one or more sites.
#[derive(Clone, Debug)]
pub struct ContactPair {
    casting: Arc<ContactMesh>,
    target: Arc<ContactMesh>,
    /// Boxes of the search segments c .. c - max_depth n, casting frame.
    casting_bvh: Bvh,
    law: TriangleLaw,
    site_of: Vec<u16>,
    site_names: Vec<String>,
    options: ContactOptions,
    smooth: Option<Arc<SmoothSurface>>,
}

/// The buffers of one [`ContactPair`]'s evaluations, apart from the pair
/// (which stays immutable, so that one pair can serve several threads):
/// each evaluation overwrites them (apart from the smooth surface's
/// search cache, which changes no result), so no result depends on what
/// was evaluated before; they are kept only to avoid allocation and
/// searches. After an
/// evaluation they hold its triangles in contact.
#[derive(Clone, Debug, Default)]
pub struct PairScratch {
    /// Casting centroids and normals in the target frame.
    c_t: Vec<Vector3<f64>>,
    n_t: Vec<Vector3<f64>>,
    seg: Vec<(GVec, GVec)>,
    best: Vec<(f64, u32)>,
    touched: Vec<u32>,
    hits: Vec<(u32, u32)>,
    contacts: Vec<TriangleContact>,
    /// Per casting triangle, the smooth surface's patches near it at an
    /// earlier evaluation (a search cache: the triangles move little
    /// between the evaluations of a solve, and results do not depend on it).
    near: Vec<NearPatches>,
    found: Vec<(u32, Vector3<f64>, f64, f64)>,
}

impl PairScratch {
    /// Per casting triangle in contact at the last evaluation (for plots,
    /// and for [`ContactPair::evaluate_on_faces`]).
    pub fn triangle_contacts(&self) -> &[TriangleContact] {
        &self.contacts
    }

    /// Sized for `n` casting triangles (a scratch made for another pair is
    /// resized, never misread).
    fn fit(&mut self, n: usize) {
        if self.c_t.len() != n {
            self.c_t = vec![Vector3::zeros(); n];
            self.n_t = vec![Vector3::zeros(); n];
            self.seg = vec![(GVec::ZERO, GVec::ZERO); n];
            self.best = vec![(f64::INFINITY, u32::MAX); n];
            self.near = vec![NearPatches::default(); n];
        }
    }
}

impl ContactPair {
    /// A pair with an explicit casting mesh; one site named `name`.
    pub fn new(
        name: &str,
        casting: Arc<ContactMesh>,
        target: Arc<ContactMesh>,
        law: &PressureLaw,
        options: ContactOptions,
    ) -> Result<Self, TissueError> {
        options.validate()?;
        let n = casting.triangle_count();
        let law = law.triangle_law(n, target.triangle_count())?;
        // The smooth surface carries the target's thickness as a field
        // where the law uses it.
        let smooth = options.smoothing.map(|h| {
            let surface = (&target.centroids, &target.normals, &target.areas);
            Arc::new(if law.uses_target() {
                let thickness: Vec<f64> = (0..target.triangle_count())
                    .map(|j| law.target_thickness(j))
                    .collect();
                SmoothSurface::with_values(surface.0, surface.1, surface.2, &thickness, h)
            } else {
                SmoothSurface::new(surface.0, surface.1, surface.2, h)
            })
        });
        let boxes: Vec<Aabb> = (0..n)
            .map(|i| {
                let c = casting.centroids[i];
                let e = c - options.max_depth * casting.normals[i];
                Aabb::new(to_glam(&c.inf(&e)), to_glam(&c.sup(&e)))
            })
            .collect();
        let casting_bvh = Bvh::from_leaves(BvhBuildStrategy::Binned, &boxes);
        Ok(Self {
            casting,
            target,
            casting_bvh,
            law,
            site_of: vec![0; n],
            site_names: vec![name.to_string()],
            options,
            smooth,
        })
    }

    /// docs/method.md's rule: the mesh with fewer triangles casts. Returns the
    /// pair and whether `a` is the casting mesh (else poses and wrenches
    /// are those of `b` relative to `a`).
    pub fn with_fewer_casting(
        name: &str,
        a: Arc<ContactMesh>,
        b: Arc<ContactMesh>,
        law: &PressureLaw,
        options: ContactOptions,
    ) -> Result<(Self, bool), TissueError> {
        if a.triangle_count() <= b.triangle_count() {
            Ok((Self::new(name, a, b, law, options)?, true))
        } else {
            Ok((Self::new(name, b, a, law, options)?, false))
        }
    }

    /// The casting mesh.
    pub fn casting(&self) -> &ContactMesh {
        &self.casting
    }

    /// The target mesh.
    pub fn target(&self) -> &ContactMesh {
        &self.target
    }

    /// The sites' names.
    pub fn site_names(&self) -> &[String] {
        &self.site_names
    }

    /// Splits the pair into two sites by a plane fixed in the casting frame
    /// (point, normal): casting triangles whose centroid lies on the
    /// negative side go to `names[0]`, the rest to `names[1]`. Fixing the
    /// plane in the casting body keeps each triangle's site constant, so the
    /// site loads stay smooth (e.g. the medial/lateral tibiofemoral split by
    /// the ML plane through the tibial origin, the tibia casting).
    pub fn split_by_plane(&mut self, point: &Point3<f64>, normal: &Vector3<f64>, names: [&str; 2]) {
        for (i, c) in self.casting.centroids.iter().enumerate() {
            self.site_of[i] = u16::from((c - point.coords).dot(normal) >= 0.0);
        }
        self.site_names = names.iter().map(|s| s.to_string()).collect();
    }

    /// Buffers for this pair's evaluations.
    pub fn scratch(&self) -> PairScratch {
        let mut scratch = PairScratch::default();
        scratch.fit(self.casting.triangle_count());
        scratch
    }

    /// Contact loads at relative pose `x_tc` (casting frame to target
    /// frame); the stiffness only when `with_stiffness`. `scratch` holds
    /// the buffers (and afterwards the triangles in contact).
    pub fn evaluate(
        &self,
        scratch: &mut PairScratch,
        x_tc: &Isometry3<f64>,
        with_stiffness: bool,
    ) -> PairResult {
        scratch.fit(self.casting.triangle_count());
        let rot = x_tc.rotation.to_rotation_matrix().into_inner();
        let tr = x_tc.translation.vector;
        if self.smooth.is_some() {
            scratch.hits.clear();
            for i in 0..self.casting.centroids.len() {
                scratch.c_t[i] = rot * self.casting.centroids[i] + tr;
                scratch.n_t[i] = rot * self.casting.normals[i];
                scratch.hits.push((i as u32, u32::MAX));
            }
            return self.accumulate(scratch, x_tc, with_stiffness);
        }
        let depth_max = self.options.max_depth;
        for i in 0..self.casting.centroids.len() {
            let c = rot * self.casting.centroids[i] + tr;
            let n = rot * self.casting.normals[i];
            scratch.c_t[i] = c;
            scratch.n_t[i] = n;
            // Search segment c + s (e - c), s in [0, 1], as origin and
            // reciprocal direction for the slab test (no division per test;
            // a zero component becomes a huge reciprocal, which keeps the
            // test conservative).
            let d = -depth_max * n;
            let inv = d.map(|x| if x.abs() < 1e-300 { 1e300 } else { 1.0 / x });
            scratch.seg[i] = (to_glam(&c), to_glam(&inv));
        }
        {
            let (seg, c_t, n_t) = (&scratch.seg, &scratch.c_t, &scratch.n_t);
            let g_rot = GMat::from_cols(
                to_glam(&rot.column(0).into_owned()),
                to_glam(&rot.column(1).into_owned()),
                to_glam(&rot.column(2).into_owned()),
            );
            let g_abs = GMat::from_cols(g_rot.x_axis.abs(), g_rot.y_axis.abs(), g_rot.z_axis.abs());
            let g_tr = to_glam(&tr);
            let check = |nc: &BvhNode, nt: &BvhNode| -> bool {
                if let Some(i) = nc.leaf_data() {
                    // The casting leaf is a segment: slab test against nt.
                    let (o, inv) = seg[i as usize];
                    let a = (nt.mins() - o) * inv;
                    let b = (nt.maxs() - o) * inv;
                    let t0 = a.min(b).max_element().max(0.0);
                    let t1 = a.max(b).min_element().min(1.0);
                    t0 <= t1
                } else {
                    // Casting box moved into the target frame, enclosed in
                    // an axis-aligned box.
                    let (lo, hi) = (nc.mins(), nc.maxs());
                    let centre = g_rot * ((lo + hi) * 0.5) + g_tr;
                    let half = g_abs * ((hi - lo) * 0.5);
                    (centre + half).cmpge(nt.mins()).all() && (centre - half).cmple(nt.maxs()).all()
                }
            };
            let target = &*self.target;
            for (i, j) in self.casting_bvh.leaf_pairs(&target.bvh, check) {
                let (iu, ju) = (i as usize, j as usize);
                let [a, b, c] = target.triangles[ju].map(|v| &target.vertices[v as usize]);
                let dir = -n_t[iu];
                if let Some(s) = ray_triangle(&c_t[iu], &dir, a, b, c, depth_max) {
                    let slot = &mut scratch.best[iu];
                    if slot.1 == u32::MAX {
                        scratch.touched.push(i);
                    }
                    if s < slot.0 || slot.1 == u32::MAX {
                        *slot = (s, j);
                    }
                }
            }
        }
        scratch.touched.sort_unstable();
        scratch.hits.clear();
        for &i in &scratch.touched {
            let (_, j) = scratch.best[i as usize];
            scratch.best[i as usize] = (f64::INFINITY, u32::MAX);
            scratch.hits.push((i, j));
        }
        scratch.touched.clear();
        self.accumulate(scratch, x_tc, with_stiffness)
    }

    /// Loads at `x_tc` with each casting triangle's target face taken from
    /// `faces` (e.g. the contacts of an earlier evaluation) instead of
    /// searched: the smooth branch of the model around that evaluation,
    /// with each face's plane extended past its edges. Casting triangles not
    /// listed are out of contact; entries naming triangles these meshes do
    /// not have are ignored. Used to check the stiffness against
    /// finite differences without the force jumps that occur where a hit
    /// point crosses a target edge.
    pub fn evaluate_on_faces(
        &self,
        scratch: &mut PairScratch,
        x_tc: &Isometry3<f64>,
        faces: &[TriangleContact],
        with_stiffness: bool,
    ) -> PairResult {
        scratch.fit(self.casting.triangle_count());
        let rot = x_tc.rotation.to_rotation_matrix().into_inner();
        let tr = x_tc.translation.vector;
        scratch.hits.clear();
        let (n_cast, n_target) = (self.casting.triangle_count(), self.target.triangle_count());
        for f in faces {
            let i = f.casting_triangle as usize;
            if i >= n_cast || (self.smooth.is_none() && f.target_triangle as usize >= n_target) {
                continue; // not a face pair of this pair's meshes
            }
            scratch.c_t[i] = rot * self.casting.centroids[i] + tr;
            scratch.n_t[i] = rot * self.casting.normals[i];
            scratch.hits.push((
                f.casting_triangle,
                if self.smooth.is_some() {
                    u32::MAX
                } else {
                    f.target_triangle
                },
            ));
        }
        self.accumulate(scratch, x_tc, with_stiffness)
    }

    /// Chooses the direction of the triangles' forces (default: the target
    /// normal, the energy's gradient).
    pub fn set_force_direction(&mut self, direction: ForceDirection) {
        self.options.force_direction = direction;
    }

    /// The loads of the casting triangles in `scratch.hits` on the smooth
    /// target surface: depth d = -f(c) at the centroid c, in contact when
    /// 0 < d <= max_depth and the triangle faces the surface (n . grad f <
    /// 0). With g = grad f, w = dd/dxi = -(c x g, g): the load -p A w is p A
    /// along g through c, and dw/dxi follows from dc/dxi = [-[c], I] and
    /// d(grad d)/dxi = -H dc/dxi (H the Hessian of f).
    fn accumulate_smooth(
        &self,
        scratch: &mut PairScratch,
        surface: &SmoothSurface,
        sites: &mut [SiteResult],
        cop: &mut [(Vector3<f64>, f64)],
        with_stiffness: bool,
    ) {
        for &(i, _) in &scratch.hits {
            let iu = i as usize;
            let c = scratch.c_t[iu];
            // Most casting triangles near the target are not in it: their
            // value alone says so.
            if !surface.may_be_inside(&c) {
                continue;
            }
            let max_depth = self.options.max_depth;
            let Some(sample) = surface.sample_near(
                &c,
                with_stiffness,
                &mut scratch.near[iu],
                &mut scratch.found,
                |f| f < 0.0 && -f <= max_depth,
            ) else {
                continue;
            };
            let d = -sample.value;
            let g = sample.gradient;
            if d <= 0.0 || d > self.options.max_depth || scratch.n_t[iu].dot(&g) >= 0.0 {
                continue;
            }
            // The target's thickness at c and its gradient, where the law
            // uses it.
            let (ht, grad_ht) = if self.law.uses_target() {
                surface.field(&c).unwrap_or((0.0, Vector3::zeros()))
            } else {
                (0.0, Vector3::zeros())
            };
            let pr = self.law.at(iu, d, ht);
            let (p, k) = (pr.pressure, pr.by_depth);
            let area = self.casting.areas[iu];
            let cg = c.cross(&g);
            let w = -Vector6::new(cg.x, cg.y, cg.z, g.x, g.y, g.z);
            // dp/dxi: through the depth, and through the target thickness
            // at c (dc/dxi = [-[c], I], so dh_T/dxi = (c x grad h_T, grad h_T)).
            let ch = c.cross(&grad_ht);
            let gp = k * w
                + pr.by_target_thickness
                    * Vector6::new(ch.x, ch.y, ch.z, grad_ht.x, grad_ht.y, grad_ht.z);
            let s = self.site_of[iu] as usize;
            let site = &mut sites[s];
            site.wrench -= (p * area) * w;
            site.energy += pr.energy * area;
            site.contact_area += area;
            site.peak_pressure = site.peak_pressure.max(p);
            site.triangles_in_contact += 1;
            // The surface point nearest c (f is about the signed distance).
            cop[s].0 += (p * area) * (c + d * g);
            cop[s].1 += p * area;
            if with_stiffness {
                let mut dc = nalgebra::Matrix3x6::zeros();
                dc.fixed_view_mut::<3, 3>(0, 0).copy_from(&(-skew(&c)));
                dc.fixed_view_mut::<3, 3>(0, 3)
                    .copy_from(&Matrix3::identity());
                let dgrad = -sample.hessian * dc;
                let top = skew(&g) * dc + skew(&c) * dgrad;
                let mut dw = Matrix6::zeros();
                dw.fixed_view_mut::<3, 6>(0, 0).copy_from(&top);
                dw.fixed_view_mut::<3, 6>(3, 0).copy_from(&dgrad);
                site.stiffness -= area * (w * gp.transpose() + p * dw);
            }
            scratch.contacts.push(TriangleContact {
                casting_triangle: i,
                target_triangle: u32::MAX,
                site: s as u16,
                depth: d,
                pressure: p,
            });
        }
    }

    /// Sums the loads of the casting triangles in `scratch.hits` (casting
    /// triangle, first target face crossed), with `c_t`, `n_t` current.
    fn accumulate(
        &self,
        scratch: &mut PairScratch,
        x_tc: &Isometry3<f64>,
        with_stiffness: bool,
    ) -> PairResult {
        let mut sites: Vec<SiteResult> = self
            .site_names
            .iter()
            .map(|n| SiteResult::empty(n))
            .collect();
        let mut cop: Vec<(Vector3<f64>, f64)> = vec![(Vector3::zeros(), 0.0); sites.len()];
        scratch.contacts.clear();
        if let Some(surface) = &self.smooth {
            self.accumulate_smooth(scratch, surface, &mut sites, &mut cop, with_stiffness);
        }
        for &(i, j) in scratch.hits.iter().filter(|h| h.1 != u32::MAX) {
            let iu = i as usize;
            let m = self.target.normals[j as usize];
            let n = scratch.n_t[iu];
            let nm = n.dot(&m);
            if nm >= 0.0 {
                continue; // the first crossing enters the target: a gap
            }
            let c = scratch.c_t[iu];
            let q = self.target.vertices[self.target.triangles[j as usize][0] as usize];
            let d = (c - q).dot(&m) / nm;
            if d <= 0.0 {
                continue;
            }
            // On a faceted target the target layer is the hit face's: its
            // thickness is constant on the branch, dp/dxi = (dp/dd) w.
            let pr = self.law.at(iu, d, self.law.target_thickness(j as usize));
            let (p, k) = (pr.pressure, pr.by_depth);
            let area = self.casting.areas[iu];
            let x = c - d * n;
            let a = 1.0 / nm;
            // w = dd/dxi = a (x cross m, m): a unit force along m at x.
            let xm = x.cross(&m);
            let w = Vector6::new(a * xm.x, a * xm.y, a * xm.z, a * m.x, a * m.y, a * m.z);
            let s = self.site_of[iu] as usize;
            let site = &mut sites[s];
            let casting_normal = self.options.force_direction == ForceDirection::CastingNormal;
            // F = -p A n at the centroid c (casting normal), or the energy's
            // gradient -p A w: p A / |n.m| along m at the hit point x.
            let f = -(p * area) * n;
            let (load, at) = if casting_normal {
                let cf = c.cross(&f);
                (Vector6::new(cf.x, cf.y, cf.z, f.x, f.y, f.z), c)
            } else {
                (-(p * area) * w, x)
            };
            site.wrench += load;
            site.energy += pr.energy * area;
            site.contact_area += area;
            site.peak_pressure = site.peak_pressure.max(p);
            site.triangles_in_contact += 1;
            cop[s].0 += (p * area) * at;
            cop[s].1 += p * area;
            if with_stiffness && casting_normal {
                // With dd/dxi = w (as above), dc/dxi = [-[c], I] and
                // dn/dxi = [-[n], 0]: dF/dxi = -k A n w^T + p A [[n], 0] and
                // d(c x F)/dxi = -[F] dc/dxi + [c] dF/dxi.
                let mut df = -(k * area) * n * w.transpose();
                let mut ang = df.fixed_view_mut::<3, 3>(0, 0);
                ang += (p * area) * skew(&n);
                let mut dc = nalgebra::Matrix3x6::zeros();
                dc.fixed_view_mut::<3, 3>(0, 0).copy_from(&(-skew(&c)));
                dc.fixed_view_mut::<3, 3>(0, 3)
                    .copy_from(&Matrix3::identity());
                let dm = -skew(&f) * dc + skew(&c) * df;
                let mut k6 = Matrix6::zeros();
                k6.fixed_view_mut::<3, 6>(0, 0).copy_from(&dm);
                k6.fixed_view_mut::<3, 6>(3, 0).copy_from(&df);
                site.stiffness += k6;
            } else if with_stiffness {
                // dw/dxi = -a w (n x m; 0)^T - a (n x m; 0) w^T
                //          + a [[x m^T - (m.x) I, -[m]], [0, 0]].
                let nxm = n.cross(&m);
                let mut nxm6 = Vector6::zeros();
                nxm6.fixed_rows_mut::<3>(0).copy_from(&nxm);
                let mut dw = -a * (w * nxm6.transpose() + nxm6 * w.transpose());
                let top_left = x * m.transpose() - Matrix3::identity() * m.dot(&x);
                let mut tl = dw.fixed_view_mut::<3, 3>(0, 0);
                tl += a * top_left;
                let mut tr_ = dw.fixed_view_mut::<3, 3>(0, 3);
                tr_ -= a * skew(&m);
                site.stiffness -= area * (k * w * w.transpose() + p * dw);
            }
            scratch.contacts.push(TriangleContact {
                casting_triangle: i,
                target_triangle: j,
                site: s as u16,
                depth: d,
                pressure: p,
            });
        }
        for (site, (num, den)) in sites.iter_mut().zip(cop) {
            if den > 0.0 {
                site.centre_of_pressure = Some(Point3::from(num / den));
                site.mean_pressure = den / site.contact_area;
            }
        }
        let regulariser = self.options.regulariser.as_ref().and_then(|r| {
            (!r.only_without_contact || scratch.contacts.is_empty()).then(|| {
                let mut load = r.load(x_tc);
                if !with_stiffness {
                    load.stiffness = Matrix6::zeros();
                }
                load
            })
        });
        PairResult { sites, regulariser }
    }
}

/// Mesh generators shared by the tests and benchmarks.
#[doc(hidden)]
pub mod testing {
    use crate::mesh::Mesh;
    use nalgebra::Point3;

    /// Square of side `side` in z = 0 centred at the origin, `n` x `n`
    /// cells, normals +z.
    pub fn flat(side: f64, n: usize) -> Mesh {
        let mut m = Mesh::default();
        let h = side / n as f64;
        for j in 0..=n {
            for i in 0..=n {
                m.vertices.push(Point3::new(
                    -0.5 * side + i as f64 * h,
                    -0.5 * side + j as f64 * h,
                    0.0,
                ));
            }
        }
        let id = |i: usize, j: usize| (j * (n + 1) + i) as u32;
        for j in 0..n {
            for i in 0..n {
                m.triangles.push([id(i, j), id(i + 1, j), id(i + 1, j + 1)]);
                m.triangles.push([id(i, j), id(i + 1, j + 1), id(i, j + 1)]);
            }
        }
        m
    }

    /// Cap of a sphere of radius `r` centred at the origin around its -z
    /// pole, polar angles up to `theta_max`, outward normals, `rings` rings
    /// of `segments` segments.
    pub fn sphere_cap(r: f64, theta_max: f64, rings: usize, segments: usize) -> Mesh {
        let mut m = Mesh::default();
        m.vertices.push(Point3::new(0.0, 0.0, -r));
        for k in 1..=rings {
            let th = theta_max * k as f64 / rings as f64;
            for s in 0..segments {
                let ph = std::f64::consts::TAU * s as f64 / segments as f64;
                m.vertices.push(Point3::new(
                    r * th.sin() * ph.cos(),
                    r * th.sin() * ph.sin(),
                    -r * th.cos(),
                ));
            }
        }
        let id = |k: usize, s: usize| (1 + (k - 1) * segments + s % segments) as u32;
        for s in 0..segments {
            // Seen from below (outside), counter-clockwise.
            m.triangles.push([0, id(1, s + 1), id(1, s)]);
        }
        for k in 1..rings {
            for s in 0..segments {
                m.triangles.push([id(k, s), id(k, s + 1), id(k + 1, s + 1)]);
                m.triangles.push([id(k, s), id(k + 1, s + 1), id(k + 1, s)]);
            }
        }
        m
    }
}

#[cfg(test)]
mod tests {
    use super::testing::*;
    use super::*;
    use crate::mesh::check_mesh;
    use genu_model::ContactLayers;
    use nalgebra::Translation3;

    fn pair(flat_n: usize, rings: usize, segs: usize, law: &PressureLaw) -> ContactPair {
        let f = Arc::new(ContactMesh::new("flat", &flat(0.012, flat_n)).unwrap());
        let s = Arc::new(ContactMesh::new("sphere", &sphere_cap(0.02, 0.35, rings, segs)).unwrap());
        ContactPair::new("site", f, s, law, ContactOptions::default()).unwrap()
    }

    /// Pose of the flat (casting) in the sphere (target) frame with the
    /// sphere penetrating by `delta`.
    fn pressed(delta: f64) -> Isometry3<f64> {
        Isometry3::from_parts(
            Translation3::new(0.0, 0.0, -0.02 + delta),
            nalgebra::UnitQuaternion::identity(),
        )
    }

    #[test]
    fn generated_meshes_are_outward() {
        let r = check_mesh(&sphere_cap(0.02, 0.35, 10, 24), 0.05);
        assert_eq!(r.inconsistent_edges, 0);
        // Outward on the cap means the -z pole's normal points down.
        let m = sphere_cap(0.02, 0.35, 10, 24);
        assert!(m.scaled_normal(0).unwrap().z < 0.0);
        assert!(flat(1.0, 2).scaled_normal(0).unwrap().z > 0.0);
    }

    #[test]
    fn sphere_on_flat_matches_closed_form_and_converges() {
        // F = k * integral over the contact disc of the depth along the
        // flat's normal, delta - (R - sqrt(R^2 - r^2)), r < a with
        // a^2 = 2 R delta - delta^2: F = k pi (R delta^2 - delta^3 / 3).
        let (r, delta, k): (f64, f64, f64) = (0.02, 5e-4, PressureLaw::DEFAULT_MODULUS);
        let exact = k * std::f64::consts::PI * (r * delta * delta - delta.powi(3) / 3.0);
        // Both meshes are refined together: the flat's centroid sampling of
        // the kinked depth field at the contact edge and the sphere's
        // inscribed facets (they under-measure the depth by about a third of
        // the chord sag) are the two discretisation errors.
        let mut errors = Vec::new();
        for (n, rings, segs) in [(30, 40, 120), (60, 80, 240), (120, 160, 480)] {
            let p = pair(n, rings, segs, &PressureLaw::default_linear());
            let res = p.evaluate(&mut p.scratch(), &pressed(delta), false);
            let f = res.sites[0].force();
            // The flat is pushed down, away from the sphere; the side load is
            // only the triangulation's asymmetry.
            assert!(f.z < 0.0);
            assert!(f.x.hypot(f.y) < 1e-4 * f.z.abs(), "side load {f:?}");
            errors.push(((-f.z - exact) / exact).abs());
        }
        eprintln!("sphere on flat: closed form {exact:.4} N, relative errors {errors:?}");
        assert!(errors[2] < 0.01, "{errors:?}");
        assert!(errors[2] < errors[1] && errors[1] < errors[0], "{errors:?}");
    }

    fn tilted() -> Isometry3<f64> {
        Isometry3::new(
            Vector3::new(4e-4, -3e-4, -0.02 + 4e-4),
            Vector3::new(0.05, -0.08, 0.3),
        )
    }

    fn perturbed(x: &Isometry3<f64>, i: usize, h: f64) -> Isometry3<f64> {
        let mut xi = Vector6::zeros();
        xi[i] = h;
        Isometry3::new(
            xi.fixed_rows::<3>(3).into_owned(),
            xi.fixed_rows::<3>(0).into_owned(),
        ) * x
    }

    #[test]
    fn force_is_minus_energy_gradient() {
        let p = pair(60, 40, 120, &PressureLaw::default_linear());
        let x = tilted();
        let q = p.evaluate(&mut p.scratch(), &x, false).sites[0].wrench;
        assert!(q.norm() > 1.0);
        let h = 1e-8;
        // Units-consistent scale: moments divided by a length of the
        // contact (10 mm), as in the stiffness comparison.
        let len = 0.01;
        let scale = q
            .fixed_rows::<3>(3)
            .norm()
            .max(q.fixed_rows::<3>(0).norm() / len);
        for i in 0..6 {
            let ep = p
                .evaluate(&mut p.scratch(), &perturbed(&x, i, h), false)
                .total_energy();
            let em = p
                .evaluate(&mut p.scratch(), &perturbed(&x, i, -h), false)
                .total_energy();
            let g = -(ep - em) / (2.0 * h);
            let unit = if i < 3 { len } else { 1.0 };
            assert!(
                (g - q[i]).abs() / unit <= 1e-6 * scale,
                "component {i}: -dE {g} vs Q {}",
                q[i]
            );
        }
    }

    /// A wrench and its stiffness at a pose.
    pub(crate) type WrenchAt<'a> = dyn FnMut(&Isometry3<f64>) -> (Vector6<f64>, Matrix6<f64>) + 'a;

    /// Relative error of a stiffness against central differences of the
    /// wrench, with rotations scaled by `length` so that all blocks share
    /// units (N/m): max |K_fd - K| / max |K|.
    pub(crate) fn stiffness_error(
        eval: &mut WrenchAt<'_>,
        x: &Isometry3<f64>,
        length: f64,
        h: f64,
    ) -> f64 {
        let (_, k) = eval(x);
        let mut fd = Matrix6::zeros();
        for j in 0..6 {
            let step = if j < 3 { h / length } else { h };
            let qp = eval(&perturbed(x, j, step)).0;
            let qm = eval(&perturbed(x, j, -step)).0;
            fd.set_column(j, &((qp - qm) / (2.0 * step)));
        }
        let mut s = Matrix6::identity();
        for i in 0..3 {
            s[(i, i)] = 1.0 / length;
        }
        let (ks, fds) = (s * k * s, s * fd * s);
        (ks - fds).abs().max() / ks.abs().max()
    }

    #[test]
    fn stiffness_matches_finite_differences_on_sphere() {
        for law in [
            PressureLaw::default_linear(),
            PressureLaw::bei_fregly(5e6, 0.45, 2e-3),
        ] {
            let p = pair(60, 40, 120, &law);
            let mut eval = |x: &Isometry3<f64>| {
                let r = p.evaluate(&mut p.scratch(), x, true);
                (r.total_wrench(), r.total_stiffness())
            };
            let err = stiffness_error(&mut eval, &tilted(), 0.01, 1e-9);
            assert!(err < 1e-5, "relative stiffness error {err}");
        }
    }

    fn smooth_pair(h: f64) -> ContactPair {
        let f = Arc::new(ContactMesh::new("flat", &flat(0.012, 60)).unwrap());
        let s = Arc::new(ContactMesh::new("sphere", &sphere_cap(0.02, 0.35, 40, 120)).unwrap());
        ContactPair::new(
            "site",
            f,
            s,
            &PressureLaw::default_linear(),
            ContactOptions {
                smoothing: Some(h),
                ..ContactOptions::default()
            },
        )
        .unwrap()
    }

    /// The smooth target surface: the sphere-on-flat force approaches the
    /// exact value as the support radius shrinks (its surface lies about
    /// 0.1 h^2 / R outside a convex target, which deepens the contact), the
    /// stiffness is the derivative of the wrench, and the wrench has no
    /// jumps: along a sliding path the stiffness predicts each step's force
    /// change (the faceted target's force jumps at its face edges).
    #[test]
    fn smooth_surface_contact_force_stiffness_and_continuity() {
        // Depth is the distance to the sphere here (not along the flat's
        // normal) and the force is along the sphere's normal: vertical force
        // k int d(rho) cos(theta) 2 pi rho drho with the distance
        // d = R - s, s = sqrt(rho^2 + (R - delta)^2), cos(theta) = (R - delta) / s,
        // over rho < a (midpoint rule).
        let (r, delta, k): (f64, f64, f64) = (0.02, 5e-4, PressureLaw::DEFAULT_MODULUS);
        let a = (2.0 * r * delta - delta * delta).sqrt();
        let steps = 100_000;
        let exact: f64 = (0..steps)
            .map(|i| {
                let rho = a * (i as f64 + 0.5) / steps as f64;
                let s = (rho * rho + (r - delta).powi(2)).sqrt();
                k * (r - s) * (r - delta) / s * std::f64::consts::TAU * rho * a / steps as f64
            })
            .sum();
        let errors: Vec<f64> = [3e-3, 2e-3, 1e-3]
            .iter()
            .map(|&h| {
                let f = {
                    let p = smooth_pair(h);
                    p.evaluate(&mut p.scratch(), &pressed(delta), false)
                }
                .sites[0]
                    .force();
                (-f.z - exact) / exact
            })
            .collect();
        eprintln!(
            "smooth sphere on flat: exact {exact:.4} N, relative errors {errors:?} at h 3, 2, 1 mm"
        );
        assert!(
            errors[2].abs() < errors[1].abs()
                && errors[1].abs() < errors[0].abs()
                && errors[2].abs() < 0.01,
            "{errors:?}"
        );
        let p = smooth_pair(1e-3);
        let mut eval = |x: &Isometry3<f64>| {
            let r = p.evaluate(&mut p.scratch(), x, true);
            (r.total_wrench(), r.total_stiffness())
        };
        let err = stiffness_error(&mut eval, &tilted(), 0.01, 1e-9);
        assert!(err < 1e-5, "relative stiffness error {err}");
        // Along a sliding path the wrench change per step against the
        // stiffness' prediction K dxi: the smooth surface's misprediction is
        // second order in the step, the faceted one's jumps at face edges.
        let misprediction = |p: &mut ContactPair| {
            let step = Vector6::new(0.0, 0.0, 0.0, 1e-5, 4e-6, 0.0);
            let at = |i: usize| {
                Translation3::new(1e-5 * i as f64, 4e-6 * i as f64, 0.0) * pressed(delta)
            };
            let (mut worst, mut scale) = (0.0f64, 0.0f64);
            for i in 0..300 {
                let r0 = p.evaluate(&mut p.scratch(), &at(i), true);
                let (w0, k0) = (r0.total_wrench(), r0.total_stiffness());
                let w1 = p
                    .evaluate(&mut p.scratch(), &at(i + 1), false)
                    .total_wrench();
                let predicted = k0 * step;
                worst = worst.max((w1 - w0 - predicted).fixed_rows::<3>(3).norm());
                scale = scale.max(predicted.fixed_rows::<3>(3).norm());
            }
            worst / scale
        };
        let smooth = misprediction(&mut smooth_pair(1e-3));
        let faceted = misprediction(&mut pair(60, 40, 120, &PressureLaw::default_linear()));
        eprintln!("largest misprediction of a 11 um step's force change, relative: smooth {smooth:.3}, faceted {faceted:.3}");
        assert!(
            smooth < 0.05 && faceted > 10.0 * smooth,
            "smooth {smooth}, faceted {faceted}"
        );
    }

    /// A flat casting layer (side 12 mm, normal +z, z = 0) under a larger
    /// flat target whose surface lies at z = -d, facing it: every casting
    /// triangle is compressed by d. Target triangles' thickness is `h_left`
    /// where their centroid has x < 0, else `h_right`.
    fn flat_indenter(
        law: ArticularLaw,
        casting: Thickness,
        h_left: f64,
        h_right: f64,
        smoothing: Option<f64>,
    ) -> (ContactPair, Vec<Layer>, Vec<Layer>) {
        let c = Arc::new(ContactMesh::new("layer", &flat(0.012, 12)).unwrap());
        let mut t = flat(0.03, 30);
        for tri in &mut t.triangles {
            tri.swap(1, 2); // facing -z
        }
        let t = Arc::new(ContactMesh::new("indenter", &t).unwrap());
        let target_h = t
            .centroids()
            .iter()
            .map(|x| if x.x < 0.0 { h_left } else { h_right })
            .collect();
        let (cl, tl) = (
            MeshLayer {
                young: 5e6,
                poisson: 0.45,
                thickness: casting,
            },
            MeshLayer {
                young: 12e6,
                poisson: 0.3,
                thickness: Thickness::PerTriangle(target_h),
            },
        );
        let layers = (
            cl.layers(c.triangle_count(), "c").unwrap(),
            tl.layers(t.triangle_count(), "t").unwrap(),
        );
        let pair = ContactPair::new(
            "site",
            c,
            t,
            &PressureLaw::Articular {
                law,
                casting: cl,
                target: tl,
            },
            ContactOptions {
                smoothing,
                ..ContactOptions::default()
            },
        )
        .unwrap();
        (pair, layers.0, layers.1)
    }

    /// A flat indenter on a layer: the force is sum p A over the casting
    /// triangles, each at the known depth, with the pressure of the law's
    /// closed form (written out here independently of crate::law), for
    /// every formulation, lumped, per mesh and the casting layer alone,
    /// constant and variable thickness, the target's thickness taken under
    /// each hit.
    #[test]
    fn flat_indenter_force_is_the_laws_closed_form() {
        let d = 1.2e-3;
        let agg = |e: f64, v: f64| (1.0 - v) * e / ((1.0 + v) * (1.0 - 2.0 * v));
        let (ec, vc, et, vt) = (5e6, 0.45, 12e6, 0.3);
        let closed =
            |f: genu_model::ContactFormulation, layers: ContactLayers, hc: f64, ht: f64| {
                use genu_model::ContactFormulation::*;
                use ContactLayers::*;
                let (kc, kt) = (agg(ec, vc), agg(et, vt));
                match (f, layers) {
                    (Linear, Lumped) => agg(0.5 * (ec + et), 0.5 * (vc + vt)) * d / (hc + ht),
                    (Nonlinear, Lumped) => {
                        -agg(0.5 * (ec + et), 0.5 * (vc + vt)) * (1.0 - d / (hc + ht)).ln()
                    }
                    (Linear, Casting) => kc * d / hc,
                    (Nonlinear, Casting) => -kc * (1.0 - d / hc).ln(),
                    (Linear, PerMesh) => d / (hc / kc + ht / kt),
                    (Nonlinear, PerMesh) => {
                        // Bisection on d = sum h_i (1 - exp(-p / K_i)).
                        let depth =
                            |p: f64| hc * (1.0 - (-p / kc).exp()) + ht * (1.0 - (-p / kt).exp());
                        let (mut lo, mut hi) = (0.0, 1e9);
                        for _ in 0..200 {
                            let mid = 0.5 * (lo + hi);
                            if depth(mid) < d {
                                lo = mid
                            } else {
                                hi = mid
                            }
                        }
                        0.5 * (lo + hi)
                    }
                }
            };
        let pose = Isometry3::translation(0.0, 0.0, 0.0);
        for formulation in [
            genu_model::ContactFormulation::Linear,
            genu_model::ContactFormulation::Nonlinear,
        ] {
            for layers in [
                ContactLayers::Lumped,
                ContactLayers::PerMesh,
                ContactLayers::Casting,
            ] {
                let law = ArticularLaw {
                    formulation,
                    layers,
                };
                let mut forces = Vec::new();
                for (name, casting, smoothing) in [
                    ("constant", Thickness::Constant(2e-3), None),
                    (
                        "constant, smooth target",
                        Thickness::Constant(2e-3),
                        Some(3e-3),
                    ),
                    ("variable", Thickness::PerTriangle(Vec::new()), None),
                ] {
                    let casting = match casting {
                        Thickness::PerTriangle(_) => Thickness::PerTriangle(
                            ContactMesh::new("layer", &flat(0.012, 12))
                                .unwrap()
                                .centroids()
                                .iter()
                                .map(|x| 2e-3 + 0.1 * x.x)
                                .collect(),
                        ),
                        c => c,
                    };
                    // The smooth target's thickness field is one value.
                    let ht_right = if smoothing.is_some() { 3e-3 } else { 4e-3 };
                    let (pair, cl, _) = flat_indenter(law, casting, 3e-3, ht_right, smoothing);
                    let moved = Isometry3::translation(0.0, 0.0, d) * pose;
                    let r = pair.evaluate(&mut pair.scratch(), &moved, false);
                    let f = -r.sites[0].force().z;
                    let cm = pair.casting();
                    let exact: f64 = (0..cm.triangle_count())
                        .map(|i| {
                            let ht = if cm.centroids()[i].x < 0.0 {
                                3e-3
                            } else {
                                ht_right
                            };
                            closed(formulation, layers, cl[i].thickness, ht) * cm.areas()[i]
                        })
                        .sum();
                    assert_eq!(r.sites[0].triangles_in_contact, cm.triangle_count());
                    eprintln!(
                        "flat indenter, {formulation:?} {layers:?}, {name}: {f:.4} N, closed form {exact:.4} N"
                    );
                    assert!((f - exact).abs() < 1e-9 * exact, "{name}: {f} vs {exact}");
                    forces.push(f);
                }
                // Variable thickness changes the force (thinner on x < 0).
                assert!((forces[2] - forces[0]).abs() > 1e-3 * forces[0]);
            }
        }
    }

    /// The linear layer of the casting mesh alone is the Bei-Fregly layer
    /// law with a thickness per casting triangle, to the last bit (the main
    /// job's law, stated in the model file, keeps its results).
    #[test]
    fn casting_layer_alone_is_the_layer_law() {
        let f = Arc::new(ContactMesh::new("flat", &flat(0.012, 60)).unwrap());
        let s = Arc::new(ContactMesh::new("sphere", &sphere_cap(0.02, 0.35, 40, 120)).unwrap());
        let h: Vec<f64> = f.centroids().iter().map(|c| 2e-3 + 0.05 * c.x).collect();
        let layer = |thickness| MeshLayer {
            young: 5e6,
            poisson: 0.45,
            thickness,
        };
        let articular = PressureLaw::Articular {
            law: ArticularLaw {
                formulation: genu_model::ContactFormulation::Linear,
                layers: ContactLayers::Casting,
            },
            casting: layer(Thickness::PerTriangle(h.clone())),
            target: layer(Thickness::Constant(1e-3)),
        };
        let per_triangle = PressureLaw::LayerPerTriangle {
            bulk_modulus: PressureLaw::layer_bulk_modulus(5e6, 0.45),
            thickness: h,
        };
        for smoothing in [None, Some(2e-3)] {
            let options = ContactOptions {
                smoothing,
                ..ContactOptions::default()
            };
            let [a, b] = [&articular, &per_triangle].map(|law| {
                let p =
                    ContactPair::new("site", f.clone(), s.clone(), law, options.clone()).unwrap();
                p.evaluate(&mut p.scratch(), &tilted(), true)
            });
            assert!(a.sites[0].triangles_in_contact > 50);
            assert_eq!(a, b, "smoothing {smoothing:?}");
        }
    }

    /// The nonlinear per-mesh law's stiffness on a sphere, faceted and
    /// smooth, with the target's thickness varying over its surface (the
    /// smooth target's thickness field enters dp/dxi).
    #[test]
    fn articular_stiffness_matches_finite_differences() {
        let f = Arc::new(ContactMesh::new("flat", &flat(0.012, 60)).unwrap());
        let s = Arc::new(ContactMesh::new("sphere", &sphere_cap(0.02, 0.35, 40, 120)).unwrap());
        let law = PressureLaw::Articular {
            law: ArticularLaw {
                formulation: genu_model::ContactFormulation::Nonlinear,
                layers: ContactLayers::PerMesh,
            },
            casting: MeshLayer {
                young: 5e6,
                poisson: 0.45,
                thickness: Thickness::Constant(1e-3),
            },
            target: MeshLayer {
                young: 8e6,
                poisson: 0.4,
                thickness: Thickness::PerTriangle(
                    s.centroids()
                        .iter()
                        .map(|c| 1e-3 + 0.1 * c.x + 0.05 * c.y)
                        .collect(),
                ),
            },
        };
        for smoothing in [None, Some(2e-3)] {
            let options = ContactOptions {
                smoothing,
                ..ContactOptions::default()
            };
            let p = ContactPair::new("site", f.clone(), s.clone(), &law, options).unwrap();
            let x = tilted();
            let mut scratch = p.scratch();
            let faces = p.evaluate(&mut scratch, &x, false);
            assert!(faces.sites[0].triangles_in_contact > 50);
            let faces = scratch.triangle_contacts().to_vec();
            let mut eval = |x: &Isometry3<f64>| {
                let r = p.evaluate_on_faces(&mut scratch, x, &faces, true);
                (r.total_wrench(), r.total_stiffness())
            };
            let err = stiffness_error(&mut eval, &x, 0.01, 1e-9);
            eprintln!(
                "nonlinear per-mesh stiffness, smoothing {smoothing:?}: relative error {err:.2e}"
            );
            assert!(
                err < 1e-5,
                "smoothing {smoothing:?}: relative stiffness error {err}"
            );
        }
    }

    #[test]
    fn regulariser_acts_without_contact_and_its_stiffness_is_exact() {
        let reference = pressed(0.0);
        let opts = ContactOptions {
            regulariser: Some(Regulariser::weak(reference)),
            ..ContactOptions::default()
        };
        let f = Arc::new(ContactMesh::new("flat", &flat(0.012, 20)).unwrap());
        let s = Arc::new(ContactMesh::new("sphere", &sphere_cap(0.02, 0.35, 20, 60)).unwrap());
        let p = ContactPair::new("site", f, s, &PressureLaw::default_linear(), opts).unwrap();
        // Separated by 1 mm and twisted: only the spring acts.
        let x = Isometry3::new(
            Vector3::new(1e-3, 2e-3, -0.021),
            Vector3::new(0.1, 0.2, -0.3),
        );
        let r = p.evaluate(&mut p.scratch(), &x, true);
        let load = r.regulariser.clone().expect("spring must act when apart");
        assert!(r.sites[0].triangles_in_contact == 0);
        assert!(load.wrench.fixed_rows::<3>(3).norm() > 10.0);
        let mut eval = |x: &Isometry3<f64>| {
            let r = p.evaluate(&mut p.scratch(), x, true);
            (r.total_wrench(), r.total_stiffness())
        };
        let err = stiffness_error(&mut eval, &x, 0.02, 1e-7);
        assert!(err < 1e-5, "regulariser stiffness error {err}");
        // In contact it stands aside.
        assert!(p
            .evaluate(&mut p.scratch(), &pressed(3e-4), false)
            .regulariser
            .is_none());
    }

    #[test]
    fn target_stiffness_matches_moving_the_target() {
        let p = pair(60, 40, 120, &PressureLaw::default_linear());
        let x = tilted();
        let r = p.evaluate(&mut p.scratch(), &x, true);
        let kt = target_stiffness(&r.total_wrench(), &r.total_stiffness());
        // Move the target by exp(zeta) in its own (then fixed) frame: the
        // relative pose becomes exp(zeta)^-1 x, and the wrench comes back in
        // the moved frame, so carry it into the fixed one.
        let mut eval = |x_moved: &Isometry3<f64>| {
            let g = x_moved * x.inverse(); // exp(zeta) as built by `perturbed`
            let r = p.evaluate(&mut p.scratch(), &(g.inverse() * x), true);
            let (q, _) = change_frame(&g, &r.total_wrench(), &Matrix6::zeros());
            (q, kt)
        };
        let err = stiffness_error(&mut eval, &x, 0.01, 1e-9);
        assert!(err < 1e-5, "target stiffness error {err}");
    }

    #[test]
    fn thickness_to_a_parallel_bone_surface() {
        let cart = ContactMesh::new("cart", &flat(0.01, 8)).unwrap();
        let mut bone_mesh = flat(0.012, 5);
        for v in &mut bone_mesh.vertices {
            v.z = -2e-3 + 0.1 * v.x; // tilted: thickness varies with x
        }
        let bone = ContactMesh::new("bone", &bone_mesh).unwrap();
        let h = thickness_along_normals(&cart, &bone, 5e-3);
        for (i, h) in h.iter().enumerate() {
            let x = cart.centroids()[i].x;
            assert!((h.unwrap() - (2e-3 - 0.1 * x)).abs() < 1e-12);
        }
        // Beyond the search distance nothing is found.
        assert!(thickness_along_normals(&cart, &bone, 1e-3)
            .iter()
            .all(|h| h.is_none()));
    }

    #[test]
    fn split_sites_sum_to_the_whole() {
        let whole = pair(60, 40, 120, &PressureLaw::default_linear());
        let mut split = pair(60, 40, 120, &PressureLaw::default_linear());
        split.split_by_plane(
            &Point3::new(1e-3, 0.0, 0.0),
            &Vector3::x(),
            ["medial", "lateral"],
        );
        let x = tilted();
        let a = whole.evaluate(&mut whole.scratch(), &x, true);
        let b = split.evaluate(&mut split.scratch(), &x, true);
        assert_eq!(b.sites.len(), 2);
        assert!(b.sites.iter().all(|s| s.triangles_in_contact > 0));
        assert!((a.total_wrench() - b.total_wrench()).norm() < 1e-9 * a.total_wrench().norm());
        assert_eq!(
            a.sites[0].triangles_in_contact,
            b.sites[0].triangles_in_contact + b.sites[1].triangles_in_contact
        );
        // Centre of pressure of each half lies on its side of the plane.
        assert!(
            b.sites[0].centre_of_pressure.unwrap().x < b.sites[1].centre_of_pressure.unwrap().x
        );
    }

    #[test]
    fn change_frame_keeps_power_and_moves_moments() {
        let p = pair(30, 20, 60, &PressureLaw::default_linear());
        let x = tilted();
        let r = p.evaluate(&mut p.scratch(), &x, true);
        let (q, k) = (r.total_wrench(), r.total_stiffness());
        let x_ft = Isometry3::new(
            Vector3::new(0.01, -0.02, 0.03),
            Vector3::new(0.3, 0.1, -0.2),
        );
        let (qf, kf) = change_frame(&x_ft, &q, &k);
        // Force rotates; moment about F's origin from the shift rule.
        let f_t = q.fixed_rows::<3>(3).into_owned();
        assert!((qf.fixed_rows::<3>(3) - x_ft.rotation * f_t).norm() < 1e-9 * f_t.norm());
        let origin_f_in_t = x_ft.inverse() * Point3::origin();
        let m_t = r.sites[0].moment_about(&origin_f_in_t);
        assert!((qf.fixed_rows::<3>(0) - x_ft.rotation * m_t).norm() < 1e-9 * m_t.norm().max(1e-3));
        // Re-evaluating in frame F (target moved by x_ft) gives kf.
        let mut eval_f = |x_fc: &Isometry3<f64>| {
            let r = p.evaluate(&mut p.scratch(), &(x_ft.inverse() * x_fc), true);
            change_frame(&x_ft, &r.total_wrench(), &r.total_stiffness())
        };
        let (q2, k2) = eval_f(&(x_ft * x));
        assert!((q2 - qf).norm() < 1e-9 * qf.norm() && (k2 - kf).norm() < 1e-9 * kf.norm());
        let err = stiffness_error(&mut eval_f, &(x_ft * x), 0.01, 1e-9);
        assert!(err < 1e-5, "stiffness in frame F {err}");
    }

    /// A bad option is an error naming the field and its value when the
    /// pair is built; the defaults are valid.
    #[test]
    fn bad_options_are_errors_naming_the_field() {
        assert!(ContactOptions::default().validate().is_ok());
        let flat = Arc::new(ContactMesh::new("flat", &testing::flat(0.02, 4)).unwrap());
        let law = PressureLaw::default_linear();
        for (options, field) in [
            (
                ContactOptions {
                    max_depth: 0.0,
                    ..ContactOptions::default()
                },
                "max_depth = 0",
            ),
            (
                ContactOptions {
                    smoothing: Some(f64::INFINITY),
                    ..ContactOptions::default()
                },
                "smoothing = inf",
            ),
            (
                ContactOptions {
                    regulariser: Some(Regulariser {
                        linear: -1.0,
                        ..Regulariser::weak(Isometry3::identity())
                    }),
                    ..ContactOptions::default()
                },
                "regulariser.linear = -1",
            ),
        ] {
            let e = ContactPair::new("p", flat.clone(), flat.clone(), &law, options)
                .expect_err("refused")
                .to_string();
            assert!(e.contains(field), "{e}");
        }
    }
}
