//! The model scaled by per-body factors, as OpenSim's `Model::scale` does it:
//! everything fixed in a body scales with that body's factors (x, y, z of
//! its frame), then masses go to the subject's mass, then the muscles'
//! and ligaments' lengths follow their paths' length change in the default
//! pose.

use genu_kinematics::path::ModelPaths;
use genu_kinematics::wrap::WrapFidelity;
use genu_kinematics::{forward_kinematics, Poses};
use genu_model::{
    point, xyz_body_fixed, Body, Function, GeometryPath, JointKind, Model, PathPointKind,
    TriangleMesh, WrapShape,
};
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use crate::ScaleError;

/// A scaled model with what the scaling did besides the factors.
#[derive(Debug, Clone)]
pub struct Scaled {
    /// The scaled model.
    pub model: Model,
    /// Per muscle then ligament (model order): name and the ratio of its path
    /// length in the default pose after to before scaling.
    pub path_ratios: Vec<(String, f64)>,
    /// Contact mesh files (as the model names them, back meshes too) whose
    /// vertices must be scaled, with their body's factors.
    pub mesh_scales: Vec<(String, [f64; 3])>,
    /// Total mass before the masses were set to the subject's (kg).
    pub mass_before: f64,
}

fn mul(a: [f64; 3], s: [f64; 3]) -> [f64; 3] {
    [a[0] * s[0], a[1] * s[1], a[2] * s[2]]
}

/// SimTK's isNumericallyEqual at its default tolerance (SignificantReal).
fn numerically_equal(a: f64, b: f64) -> bool {
    let tol = f64::EPSILON.powf(0.875);
    (a - b).abs() <= a.abs().max(b.abs()).max(1.0) * tol
}

/// How the inertia of a body scaled by unequal factors changes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum InertiaRule {
    /// The body taken as a cylinder along its axis of least inertia, radius
    /// and length scaled by the factors across and along it (OpenSim 4.2 on,
    /// and 3.3).
    #[default]
    Cylinder,
    /// Moments and products kept (before the mass factor): what OpenSim 4.0
    /// and 4.1 did (its issue 2871), and so the published OpenSim-JAM
    /// scaling of the Lenhart model.
    Unchanged,
}

/// The subject and the rules of [`scale_model`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ScaleOptions {
    /// The subject's mass (kg).
    pub mass: f64,
    /// Body masses keep their proportions (else they first scale with the
    /// product of their factors).
    pub preserve_mass_distribution: bool,
    /// Inertia of bodies scaled by unequal factors.
    pub nonuniform_inertia: InertiaRule,
}

/// Mass and inertia of a body scaled by `s` (OpenSim's
/// Body::scaleInertialProperties): with equal factors the inertia scales by
/// s^2 (and the mass by s^3 if asked); otherwise as `rule` says, for
/// [`InertiaRule::Cylinder`] with products of inertia scaled by the two
/// factors they involve.
pub fn scale_inertia(body: &mut Body, s: [f64; 3], scale_mass: bool, rule: InertiaRule) {
    let unscaled_mass = body.mass;
    let mass_factor = (s[0] * s[1] * s[2]).abs();
    if scale_mass {
        body.mass *= mass_factor;
    }
    let m = body.mass;
    let i = &mut body.inertia;
    if m <= f64::EPSILON {
        *i = [0.0; 6];
    } else if numerically_equal(s[0], s[1]) && numerically_equal(s[1], s[2]) {
        let f = if scale_mass { mass_factor } else { 1.0 } * s[0] * s[0];
        for v in i.iter_mut() {
            *v *= f;
        }
    } else if rule == InertiaRule::Cylinder {
        let axis = if i[0] <= i[1] {
            if i[0] <= i[2] {
                0
            } else {
                2
            }
        } else if i[1] <= i[2] {
            1
        } else {
            2
        };
        let term = 2.0 * i[axis] / unscaled_mass;
        let radius = if term < 0.0 { 0.0 } else { term.sqrt() };
        let other = if axis == 0 { 1 } else { 0 };
        let term = 12.0 * (i[other] - 0.25 * unscaled_mass * radius * radius) / unscaled_mass;
        let length = if term < 0.0 { 0.0 } else { term.sqrt() } * s[axis];
        let (a, b) = match axis {
            0 => (1, 2),
            1 => (0, 2),
            _ => (0, 1),
        };
        let rad_sqr = radius * s[a] * radius * s[b];
        let across = m * (length * length / 12.0 + 0.25 * rad_sqr);
        for (k, v) in i.iter_mut().take(3).enumerate() {
            *v = if k == axis { 0.5 * m * rad_sqr } else { across };
        }
        let f = if scale_mass { mass_factor } else { 1.0 };
        i[3] *= s[0] * s[1] * f;
        i[4] *= s[0] * s[2] * f;
        i[5] *= s[1] * s[2] * f;
    }
}

/// How much a shape fixed in a body with rotation `orientation` (body-fixed
/// X-Y-Z angles) stretches along each of its own axes under body factors
/// `s`: the norm of each axis, expressed in the body, times the factors.
fn local_stretch(orientation: [f64; 3], s: [f64; 3]) -> [f64; 3] {
    let r = xyz_body_fixed(orientation);
    let f = Vector3::from(s);
    let mut out = [0.0; 3];
    for (k, o) in out.iter_mut().enumerate() {
        *o = r.matrix().column(k).component_mul(&f).norm();
    }
    out
}

/// `function` times `scale`, as OpenSim wraps a scaled function: an existing
/// multiplier's scale is multiplied, anything else is wrapped.
fn multiplied(function: &Function, scale: f64) -> Function {
    match function {
        Function::Multiplier { scale: s, function } => Function::Multiplier {
            scale: s * scale,
            function: function.clone(),
        },
        f => Function::Multiplier {
            scale,
            function: Box::new(f.clone()),
        },
    }
}

fn scale_path(path: &mut GeometryPath, factors: &[[f64; 3]]) {
    for p in &mut path.points {
        let s = factors[p.body_id];
        p.location = mul(p.location, s);
        if let PathPointKind::Moving { x, y, z, .. } = &mut p.kind {
            for (k, comp) in [x, y, z].into_iter().enumerate() {
                if let Some((_, f)) = comp {
                    *f = multiplied(f, s[k]);
                }
            }
        }
    }
}

/// Path lengths of every muscle then ligament in the model's default pose,
/// wrapped as OpenSim wraps them (its ellipsoid and cylinder constructions
/// differ from the shortest path by up to micrometres, which would show in
/// the length ratios).
pub fn default_path_lengths(model: &Model) -> Result<Vec<f64>, ScaleError> {
    let q = model.default_coordinates();
    let mut poses = Poses::new(model);
    forward_kinematics(model, &q, &mut poses);
    let mut paths = ModelPaths::new(model)?;
    paths.set_fidelity(WrapFidelity::OpenSim);
    paths.evaluate(model, &q, &poses, false);
    Ok(paths.lengths)
}

/// Scales `model` by `factors` (one per body, model order) to a subject of
/// `options.mass` kg.
///
/// As OpenSim: joint frames, markers, path points (moving ones' functions
/// too), wrap objects (translation; dimensions by the stretch of their own
/// axes: an ellipsoid per axis, a cylinder's radius by the mean of x and y
/// and its length by z, a sphere's radius by the mean factor, a torus's radii
/// by the mean of x and y) and contact meshes scale with the body they are
/// fixed in; translational transform axes of custom joints (other than a
/// coordinate's own identity function) are multiplied by the parent body's
/// factors along their axis; mass centres scale, inertias as
/// [`scale_inertia`], body masses by the product of their factors unless
/// `preserve_mass_distribution`, then all by one factor to the subject's;
/// each muscle's optimal fibre and tendon slack length and each ligament's
/// slack length scale by its path's length after / before in the default
/// pose. The knee definition (anatomical frames, landmarks, patellar tendon
/// points) scales with its bodies and the tendon length is measured again.
pub fn scale_model(
    model: &Model,
    factors: &[[f64; 3]],
    options: &ScaleOptions,
) -> Result<Scaled, ScaleError> {
    let mass = options.mass;
    if !(mass.is_finite() && mass > 0.0) {
        return Err(ScaleError::Mass(mass));
    }
    assert_eq!(factors.len(), model.bodies.len(), "one factor per body");
    let before = default_path_lengths(model)?;
    let mut m = model.clone();

    for j in &mut m.joints {
        let parent = factors[j.parent_frame.body_id];
        j.parent_frame.offset.translation = mul(j.parent_frame.offset.translation, parent);
        j.child_frame.offset.translation = mul(
            j.child_frame.offset.translation,
            factors[j.child_frame.body_id],
        );
        if let JointKind::Custom { axes } = &mut j.kind {
            for ax in axes.iter_mut().skip(3) {
                let identity = matches!(ax.function, Function::Linear { slope, intercept } if slope == 1.0 && intercept == 0.0);
                if !identity {
                    let s: f64 = (0..3).map(|k| ax.axis[k].abs() * parent[k]).sum();
                    ax.function = multiplied(&ax.function, s);
                }
            }
        }
    }
    for mk in &mut m.markers {
        mk.location = mul(mk.location, factors[mk.body_id]);
    }
    for w in &mut m.wrap_objects {
        let s = factors[w.frame.body_id];
        w.frame.offset.translation = mul(w.frame.offset.translation, s);
        let l = local_stretch(w.frame.offset.orientation, s);
        match &mut w.shape {
            WrapShape::Ellipsoid { dimensions } => *dimensions = mul(*dimensions, l),
            WrapShape::Cylinder { radius, length } => {
                *radius *= 0.5 * (l[0] + l[1]);
                *length *= l[2];
            }
            WrapShape::Sphere { radius } => *radius *= s.iter().sum::<f64>() / 3.0,
            WrapShape::Torus {
                inner_radius,
                outer_radius,
            } => {
                *inner_radius *= 0.5 * (l[0] + l[1]);
                *outer_radius *= 0.5 * (l[0] + l[1]);
            }
        }
    }
    for mu in &mut m.muscles {
        scale_path(&mut mu.path, factors);
    }
    for l in &mut m.ligaments {
        scale_path(&mut l.path, factors);
    }
    let mut mesh_scales = Vec::new();
    for c in &mut m.contact_meshes {
        let s = factors[c.frame.body_id];
        c.frame.offset.translation = mul(c.frame.offset.translation, s);
        if s != [1.0; 3] {
            for f in std::iter::once(&c.mesh_file).chain(c.back_mesh_file.iter()) {
                if !mesh_scales.iter().any(|(g, _)| g == f) {
                    mesh_scales.push((f.clone(), s));
                }
            }
        }
    }

    for (b, body) in m.bodies.iter_mut().enumerate() {
        body.mass_center = mul(body.mass_center, factors[b]);
        scale_inertia(
            body,
            factors[b],
            !options.preserve_mass_distribution,
            options.nonuniform_inertia,
        );
    }
    let mass_before = m.total_mass();
    if mass_before.is_nan() || mass_before <= 0.0 {
        return Err(ScaleError::NoMass);
    }
    let f = mass / mass_before;
    for body in &mut m.bodies {
        body.mass *= f;
        for v in body.inertia.iter_mut() {
            *v *= f;
        }
    }

    if let Some(k) = &mut m.knee {
        for frame in [&mut k.femur, &mut k.tibia, &mut k.patella] {
            frame.offset.translation = mul(frame.offset.translation, factors[frame.body_id]);
        }
        for l in &mut k.landmarks {
            let b = model.body(&l.body).ok_or_else(|| ScaleError::UnknownBody {
                context: format!("knee landmark '{}'", l.name),
                body: l.body.clone(),
            })?;
            l.location = mul(l.location, factors[b]);
        }
        let (tibia, patella) = (k.tibia.body_id, k.patella.body_id);
        k.patellar_tendon.tibia_point = mul(k.patellar_tendon.tibia_point, factors[tibia]);
        k.patellar_tendon.patella_point = mul(k.patellar_tendon.patella_point, factors[patella]);
    }

    // New functions need preparing; names and structure are unchanged.
    let mut m = m.finish()?;
    if let Some(k) = &m.knee {
        let mut poses = Poses::new(&m);
        forward_kinematics(&m, &m.default_coordinates(), &mut poses);
        let t = poses.point(k.tibia.body_id, &point(k.patellar_tendon.tibia_point));
        let p = poses.point(k.patella.body_id, &point(k.patellar_tendon.patella_point));
        let length = (t - p).norm();
        if let Some(k) = &mut m.knee {
            k.patellar_tendon.length = length;
        }
    }

    let after = default_path_lengths(&m)?;
    let mut path_ratios = Vec::with_capacity(after.len());
    let nm = m.muscles.len();
    for (k, (&b, &a)) in before.iter().zip(&after).enumerate() {
        let ratio = if b > 0.0 { a / b } else { 1.0 };
        if k < nm {
            let mu = &mut m.muscles[k];
            mu.optimal_fiber_length *= ratio;
            mu.tendon_slack_length *= ratio;
            path_ratios.push((mu.name.clone(), ratio));
        } else {
            let l = &mut m.ligaments[k - nm];
            l.slack_length *= ratio;
            path_ratios.push((l.name.clone(), ratio));
        }
    }
    Ok(Scaled {
        model: m,
        path_ratios,
        mesh_scales,
        mass_before,
    })
}

/// A mesh with its vertices scaled by `s` in its own frame (as OpenSim scales
/// attached geometry).
pub fn scale_mesh(mesh: &TriangleMesh, s: [f64; 3]) -> TriangleMesh {
    let mut out = mesh.clone();
    for v in &mut out.vertices {
        v.coords.component_mul_assign(&Vector3::from(s));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cylinder(m: f64, r2: f64, l: f64) -> [f64; 6] {
        let across = m * (l * l / 12.0 + 0.25 * r2);
        [across, 0.5 * m * r2, across, 0.0, 0.0, 0.0]
    }

    /// A cylinder along y scaled by unequal factors is the scaled cylinder:
    /// radius squared times sx sz, length times sy (mass kept).
    #[test]
    fn unequal_factors_scale_a_cylinder() {
        let (m, r, l) = (3.0, 0.04, 0.4);
        let mut b = Body {
            name: "shank".into(),
            mass: m,
            mass_center: [0.0; 3],
            inertia: cylinder(m, r * r, l),
        };
        let s = [1.1, 0.9, 1.2];
        scale_inertia(&mut b, s, false, InertiaRule::Cylinder);
        let want = cylinder(m, r * r * s[0] * s[2], l * s[1]);
        for k in 0..6 {
            assert!(
                (b.inertia[k] - want[k]).abs() < 1e-15,
                "{k}: {:?} vs {want:?}",
                b.inertia
            );
        }
        let mut u = Body {
            inertia: cylinder(m, r * r, l),
            ..b.clone()
        };
        scale_inertia(&mut u, s, false, InertiaRule::Unchanged);
        assert_eq!(u.inertia, cylinder(m, r * r, l));
        // Equal factors: s^2, and s^5 with the mass scaled.
        let mut e = Body {
            inertia: cylinder(m, r * r, l),
            ..b
        };
        scale_inertia(&mut e, [1.1; 3], true, InertiaRule::Cylinder);
        assert!((e.mass - m * 1.1f64.powi(3)).abs() < 1e-12);
        assert!((e.inertia[1] - cylinder(m, r * r, l)[1] * 1.1f64.powi(5)).abs() < 1e-15);
    }
}
