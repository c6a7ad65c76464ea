//! Anatomical landmarks and frames of femur, tibia and patella, derived from
//! the model's cartilage and bone meshes at the default pose by fixed rules
//! (docs/method.md section 2), and the rigid patellar tendon of the 11-DOF knee.
//!
//! Rules (side-aware: "lateral" is +z for a right knee, -z for a left one):
//! - femoral epicondyles: the most medial and most lateral vertices along
//!   the femur body's z axis of its cartilage and back (bone) meshes (kept
//!   as landmarks; the shipped meshes end below the true epicondyles);
//! - femoral condyle centres: centres of the spheres fitted (algebraic
//!   least squares) to the posterior half (x below the median) of the
//!   femoral contact mesh, medial and lateral of the midpoint of the
//!   epicondyles. Their line (the geometric centre axis) is the femur's ML
//!   axis and their midpoint its origin: it lies on the flexion axis far more
//!   closely than the widest condylar points do;
//! - hip centre: the origin of the first non-weld joint above the femur;
//! - tibial plateau edges: the most medial and most lateral vertices of the
//!   tibial cartilage mesh;
//! - ankle centre: the origin of the first non-weld joint below the tibia;
//! - patellar medial and lateral points: extreme vertices along z of the
//!   patellar meshes; superior pole: the vertex of greatest y.
//!
//! Frames keep x anterior, y superior, z right: femur and tibia take SI from
//! the ankle/hip line, then ML orthogonalised to it; the patella takes ML
//! from its two points, then SI orthogonalised towards the superior pole.

use std::path::Path;

use genu_model::{
    BodyFrame, BodyId, JointKind, Knee, Landmark, Model, Offset, PatellarTendon, Side, TriangleMesh,
};
use nalgebra::{Isometry3, Matrix3, Point3, Rotation3, Translation3, UnitQuaternion, Vector3};

use crate::pose::{forward_kinematics, Poses};

/// Why the knee's anatomical frames cannot be derived.
#[derive(Debug, thiserror::Error)]
pub enum AnatomyError {
    /// A joint, body, bundle or landmark the rules need is missing or degenerate.
    #[error("knee: {0}")]
    Definition(String),
    /// A cartilage or bone mesh cannot be read.
    #[error(transparent)]
    Mesh(#[from] genu_model::format::FormatError),
}

/// What to derive: the knee's side, joints and patellar-tendon bundles.
#[derive(Debug, Clone)]
pub struct KneeSpec {
    /// Which leg.
    pub side: Side,
    /// Name of the tibiofemoral joint (femur to tibia).
    pub tibiofemoral_joint: String,
    /// Name of the patellofemoral joint (femur to patella).
    pub patellofemoral_joint: String,
    /// Ligament bundles that make the rigid patellar tendon.
    pub tendon_bundles: Vec<String>,
}

impl KneeSpec {
    /// The right knee of an OpenSim-JAM style model: `knee_r`, `pf_r` and
    /// the ligament bundles named PT1, PT2, ...
    pub fn right(model: &Model) -> KneeSpec {
        let tendon_bundles = model
            .ligaments
            .iter()
            .map(|l| l.name.clone())
            .filter(|n| {
                n.strip_prefix("PT")
                    .is_some_and(|d| !d.is_empty() && d.chars().all(|c| c.is_ascii_digit()))
            })
            .collect();
        KneeSpec {
            side: Side::Right,
            tibiofemoral_joint: "knee_r".into(),
            patellofemoral_joint: "pf_r".into(),
            tendon_bundles,
        }
    }
}

/// Vertices (body frame) of the meshes on `body`; `with_back` adds back meshes.
fn body_vertices(
    model: &Model,
    dir: &Path,
    body: BodyId,
    with_back: bool,
) -> Result<(Vec<Point3<f64>>, Vec<String>), AnatomyError> {
    let mut pts = Vec::new();
    let mut files = Vec::new();
    let on_body = || {
        model
            .contact_meshes
            .iter()
            .filter(|c| c.frame.body_id == body)
    };
    // A contact mesh that is another's bone (a target for the patella, say)
    // belongs to the back meshes, not to the cartilage surface.
    let backs: Vec<&String> = on_body()
        .filter_map(|c| c.back_mesh_file.as_ref())
        .collect();
    for c in on_body().filter(|c| !backs.contains(&&c.mesh_file)) {
        let iso = c.frame.offset.isometry();
        let mut names = vec![c.mesh_file.clone()];
        if with_back {
            names.extend(c.back_mesh_file.clone());
        }
        for f in names {
            let mesh: TriangleMesh = genu_model::format::load_mesh(dir, &f)?;
            pts.extend(mesh.vertices.iter().map(|v| iso * v));
            files.push(f);
        }
    }
    if pts.is_empty() {
        return Err(AnatomyError::Definition(format!(
            "body '{}' has no contact mesh to take landmarks from",
            model.bodies[body].name
        )));
    }
    Ok((pts, files))
}

fn extreme(pts: &[Point3<f64>], key: impl Fn(&Point3<f64>) -> f64) -> Point3<f64> {
    *pts.iter()
        .max_by(|a, b| key(a).total_cmp(&key(b)))
        .expect("non-empty")
}

/// Bodies welded (directly or through other welds) to `body`, itself included.
fn weld_group(model: &Model, body: BodyId) -> Vec<BodyId> {
    let mut group = vec![body];
    let mut grew = true;
    while grew {
        grew = false;
        for j in &model.joints {
            if matches!(j.kind, JointKind::Weld) {
                let (p, c) = (j.parent_frame.body_id, j.child_frame.body_id);
                for (a, b) in [(p, c), (c, p)] {
                    if group.contains(&a) && !group.contains(&b) {
                        group.push(b);
                        grew = true;
                    }
                }
            }
        }
    }
    group
}

/// A frame from its origin and its primary and secondary axes (ground).
fn frame(origin: Point3<f64>, x: Vector3<f64>, y: Vector3<f64>, z: Vector3<f64>) -> Isometry3<f64> {
    let r = Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[x, y, z]));
    Isometry3::from_parts(
        Translation3::from(origin.coords),
        UnitQuaternion::from_rotation_matrix(&r),
    )
}

/// Derives the knee definition of `model` (its meshes are read from `dir`).
pub fn derive_knee(model: &Model, dir: &Path, spec: &KneeSpec) -> Result<Knee, AnatomyError> {
    let joint = |name: &str| {
        model
            .index
            .joints
            .get(name)
            .map(|&j| &model.joints[j])
            .ok_or_else(|| AnatomyError::Definition(format!("no joint '{name}'")))
    };
    let tf = joint(&spec.tibiofemoral_joint)?;
    let pf = joint(&spec.patellofemoral_joint)?;
    let (femur, tibia, patella) = (
        tf.parent_frame.body_id,
        tf.child_frame.body_id,
        pf.child_frame.body_id,
    );
    let s = spec.side.lateral_sign();
    let mut poses = Poses::new(model);
    forward_kinematics(model, &model.default_coordinates(), &mut poses);
    let to_ground = |b: BodyId, p: &Point3<f64>| poses.body[b] * p;
    let name = |b: BodyId| model.bodies[b].name.clone();

    // Hip centre: origin of the first joint above the femur that is not a weld.
    let mut b = femur;
    let hip = loop {
        let ji = model.index.joint_of_body[b]
            .ok_or_else(|| AnatomyError::Definition("no hip joint above the femur".into()))?;
        let j = &model.joints[ji];
        match j.kind {
            JointKind::Weld => b = j.parent_frame.body_id,
            JointKind::Custom { .. } => {
                break poses.body[j.child_frame.body_id]
                    * Point3::from(j.child_frame.offset.translation)
            }
        }
    };
    let tibia_group = weld_group(model, tibia);
    let ankle_joint = model
        .joints
        .iter()
        .find(|j| {
            j.name != tf.name
                && matches!(j.kind, JointKind::Custom { .. })
                && tibia_group.contains(&j.parent_frame.body_id)
                && j.child_frame.body_id != patella
        })
        .ok_or_else(|| AnatomyError::Definition("no ankle joint below the tibia".into()))?;
    let ankle = poses.joint_frame[model.index.joints[&ankle_joint.name]] * Point3::origin();

    let (fv, ffiles) = body_vertices(model, dir, femur, true)?;
    let (tv, tfiles) = body_vertices(model, dir, tibia, false)?;
    let (pv, pfiles) = body_vertices(model, dir, patella, true)?;
    let epi_l = extreme(&fv, |p| s * p.z);
    let epi_m = extreme(&fv, |p| -s * p.z);
    let (cv, _) = body_vertices(model, dir, femur, false)?;
    let (cond_l, cond_m) = condyle_centres(&cv, 0.5 * (epi_l.z + epi_m.z), s)?;
    let plat_l = extreme(&tv, |p| s * p.z);
    let plat_m = extreme(&tv, |p| -s * p.z);
    let pat_l = extreme(&pv, |p| s * p.z);
    let pat_m = extreme(&pv, |p| -s * p.z);
    let pat_sup = extreme(&pv, |p| p.y);

    // Frames, built in ground and stored in their bodies.
    let g = |b: BodyId, p: &Point3<f64>| to_ground(b, p);
    let right = |v: Vector3<f64>| v * s; // lateral direction -> model +z
    let femur_frame = {
        let o = nalgebra::center(&g(femur, &cond_m), &g(femur, &cond_l));
        let y = (hip - o).normalize();
        let ml = right(g(femur, &cond_l) - g(femur, &cond_m));
        let z = (ml - y * ml.dot(&y)).normalize();
        frame(o, y.cross(&z), y, z)
    };
    let tibia_frame = {
        let o = nalgebra::center(&g(tibia, &plat_m), &g(tibia, &plat_l));
        let y = (o - ankle).normalize();
        let ml = right(g(tibia, &plat_l) - g(tibia, &plat_m));
        let z = (ml - y * ml.dot(&y)).normalize();
        frame(o, y.cross(&z), y, z)
    };
    let patella_frame = {
        let o = nalgebra::center(&g(patella, &pat_m), &g(patella, &pat_l));
        let z = right(g(patella, &pat_l) - g(patella, &pat_m)).normalize();
        let up = g(patella, &pat_sup) - o;
        let y = (up - z * up.dot(&z)).normalize();
        frame(o, y.cross(&z), y, z)
    };
    let in_body = |b: BodyId, f: &Isometry3<f64>| BodyFrame {
        body: name(b),
        offset: Offset::from_isometry(&(poses.body[b].inverse() * f)),
        body_id: b,
    };

    let lm = |n: &str, b: BodyId, p: Point3<f64>, rule: String| Landmark {
        name: n.into(),
        body: name(b),
        location: p.coords.into(),
        rule,
    };
    let (lat, med) = if s > 0.0 { ("+z", "-z") } else { ("-z", "+z") };
    let (hip_b, ankle_b) = (
        poses.body[femur].inverse() * hip,
        poses.body[tibia].inverse() * ankle,
    );
    let landmarks = vec![
        lm(
            "lateral_epicondyle",
            femur,
            epi_l,
            format!("vertex furthest to {lat} of {}", ffiles.join(" + ")),
        ),
        lm(
            "medial_epicondyle",
            femur,
            epi_m,
            format!("vertex furthest to {med} of {}", ffiles.join(" + ")),
        ),
        lm(
            "lateral_condyle_centre",
            femur,
            cond_l,
            "centre of the sphere fitted to the posterior lateral half of the femoral contact mesh"
                .into(),
        ),
        lm(
            "medial_condyle_centre",
            femur,
            cond_m,
            "centre of the sphere fitted to the posterior medial half of the femoral contact mesh"
                .into(),
        ),
        lm(
            "hip_centre",
            femur,
            hip_b,
            "origin of the first non-weld joint above the femur".into(),
        ),
        lm(
            "lateral_plateau_edge",
            tibia,
            plat_l,
            format!("vertex furthest to {lat} of {}", tfiles.join(" + ")),
        ),
        lm(
            "medial_plateau_edge",
            tibia,
            plat_m,
            format!("vertex furthest to {med} of {}", tfiles.join(" + ")),
        ),
        lm(
            "ankle_centre",
            tibia,
            ankle_b,
            format!("origin of joint {}", ankle_joint.name),
        ),
        lm(
            "patella_lateral",
            patella,
            pat_l,
            format!("vertex furthest to {lat} of {}", pfiles.join(" + ")),
        ),
        lm(
            "patella_medial",
            patella,
            pat_m,
            format!("vertex furthest to {med} of {}", pfiles.join(" + ")),
        ),
        lm(
            "patella_superior_pole",
            patella,
            pat_sup,
            format!("vertex of greatest y of {}", pfiles.join(" + ")),
        ),
    ];

    let patellar_tendon = patellar_tendon(model, &poses, tibia, patella, &spec.tendon_bundles)?;
    Ok(Knee {
        side: spec.side,
        tibiofemoral_joint: tf.name.clone(),
        patellofemoral_joint: pf.name.clone(),
        femur: in_body(femur, &femur_frame),
        tibia: in_body(tibia, &tibia_frame),
        patella: in_body(patella, &patella_frame),
        landmarks,
        patellar_tendon,
        anatomical_frames: Default::default(),
    })
}

/// Centres of the spheres fitted to the posterior condyles (vertices behind
/// the median x), lateral and medial of `z_mid`: (lateral, medial).
fn condyle_centres(
    pts: &[Point3<f64>],
    z_mid: f64,
    s: f64,
) -> Result<(Point3<f64>, Point3<f64>), AnatomyError> {
    let mut xs: Vec<f64> = pts.iter().map(|p| p.x).collect();
    xs.sort_by(f64::total_cmp);
    let x_median = xs[xs.len() / 2];
    let side = |lateral: bool| -> Result<Point3<f64>, AnatomyError> {
        let part: Vec<&Point3<f64>> = pts
            .iter()
            .filter(|p| p.x < x_median && ((s * (p.z - z_mid) > 0.0) == lateral))
            .collect();
        fit_sphere(&part).ok_or_else(|| {
            AnatomyError::Definition(format!(
                "no sphere fits the {} posterior condyle ({} vertices)",
                if lateral { "lateral" } else { "medial" },
                part.len()
            ))
        })
    };
    Ok((side(true)?, side(false)?))
}

/// Algebraic least-squares sphere centre: |p|^2 = 2 c.p + k for all points.
fn fit_sphere(pts: &[&Point3<f64>]) -> Option<Point3<f64>> {
    if pts.len() < 4 {
        return None;
    }
    let a = nalgebra::DMatrix::from_fn(
        pts.len(),
        4,
        |i, j| if j < 3 { 2.0 * pts[i][j] } else { 1.0 },
    );
    let b = nalgebra::DVector::from_fn(pts.len(), |i, _| pts[i].coords.norm_squared());
    let x = a.svd(true, true).solve(&b, 1e-12).ok()?;
    Some(Point3::new(x[0], x[1], x[2]))
}

/// Mean tibial and patellar attachments of the tendon bundles (their first
/// and last path points), and their distance at the pose `poses`.
fn patellar_tendon(
    model: &Model,
    poses: &Poses,
    tibia: BodyId,
    patella: BodyId,
    bundles: &[String],
) -> Result<PatellarTendon, AnatomyError> {
    if bundles.is_empty() {
        return Err(AnatomyError::Definition(
            "no patellar-tendon bundles".into(),
        ));
    }
    let (mut on_tibia, mut on_patella) = (Vector3::zeros(), Vector3::zeros());
    for b in bundles {
        let l = model
            .index
            .ligaments
            .get(b)
            .map(|&i| &model.ligaments[i])
            .ok_or_else(|| AnatomyError::Definition(format!("no ligament bundle '{b}'")))?;
        let ends = [l.path.points.first(), l.path.points.last()];
        let mut found = (false, false);
        for p in ends.into_iter().flatten() {
            let world = poses.body[p.body_id] * Point3::from(p.location);
            if weld_group(model, tibia).contains(&p.body_id) {
                on_tibia += (poses.body[tibia].inverse() * world).coords;
                found.0 = true;
            } else if p.body_id == patella {
                on_patella += Vector3::from(p.location);
                found.1 = true;
            }
        }
        if found != (true, true) {
            return Err(AnatomyError::Definition(format!(
                "bundle '{b}' does not run from the patella to the tibia"
            )));
        }
    }
    let n = bundles.len() as f64;
    let (t, p) = (Point3::from(on_tibia / n), Point3::from(on_patella / n));
    let length = (poses.body[tibia] * t - poses.body[patella] * p).norm();
    Ok(PatellarTendon {
        bundles: bundles.to_vec(),
        tibia_point: t.coords.into(),
        patella_point: p.coords.into(),
        length,
    })
}

/// The medial and lateral tibiofemoral compartments as a split of the
/// model's contact pair that the knee's tibia casts onto its femur: the ML
/// plane through the tibial body's origin, its normal the tibia frame's
/// lateral axis (z times the side's lateral sign, in OpenSim's body axes).
/// Sets it on that pair and returns the pair's name; None when no pair
/// joins the two bodies.
pub fn split_tibiofemoral_compartments(model: &mut Model, knee: &Knee) -> Option<String> {
    let (femur, tibia) = (knee.femur.body_id, knee.tibia.body_id);
    let body = |mesh: usize| model.contact_meshes[mesh].frame.body_id;
    let i = model
        .contact_pairs
        .iter()
        .position(|p| body(p.casting_id) == tibia && body(p.target_id) == femur)?;
    model.contact_pairs[i].split = Some(genu_model::ContactSplit {
        normal: [0.0, 0.0, knee.side.lateral_sign()],
        sites: ["tf_medial".into(), "tf_lateral".into()],
    });
    Some(model.contact_pairs[i].name.clone())
}
