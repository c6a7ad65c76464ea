//! Clinical measures of the knee (docs/method.md section 9), from the anatomical
//! frames stored in the model (x anterior, y superior, z to the right).
//!
//! Tibiofemoral (Grood and Suntay): e1 = femoral ML axis, e3 = tibial SI
//! axis, e2 = e3 x e1 (floating, anterior). Flexion is positive when the
//! knee flexes; adduction (AA, about e2) and internal rotation (IE, about e3)
//! are positive by the right-hand rule for a right knee. ML and AP are the
//! tibial origin relative to the femoral origin along e1 (lateral positive)
//! and e2 (anterior positive); SI is the femoral origin's height above the
//! tibial origin along e3 (positive when the femur sits on the tibia).
//!
//! Patellofemoral and patellotibial: the patellar origin in the femoral and
//! in the tibial frame (ML lateral, AP anterior, SI superior), and the
//! Cardan angles of the patella in that frame in the sequence FE (about ML,
//! right-hand rule: patellar flexion in the femur is negative), AA (floating
//! axis), IE (patellar long axis).
//!
//! A left knee is mirrored through the sagittal plane: ML, AA and IE change
//! sign so that every measure keeps its clinical meaning on both sides.

use crate::Poses;
use genu_model::{BodyFrame, Knee};
use nalgebra::{Isometry3, Point3, Vector3};

/// Tibiofemoral measures (m, rad).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Tibiofemoral {
    /// Flexion about the femoral ML axis e1 (rad, positive flexing).
    pub flexion: f64,
    /// Medio-lateral translation of the tibial origin along e1 (m, lateral positive).
    pub ml: f64,
    /// Antero-posterior translation along e2 (m, anterior positive).
    pub ap: f64,
    /// Height of the femoral origin above the tibial one along e3 (m).
    pub si: f64,
    /// Adduction about the floating axis e2 (rad, adduction positive).
    pub aa: f64,
    /// Internal rotation about the tibial axis e3 (rad, internal positive).
    pub ie: f64,
}

/// Patellar origin translations (m) and Cardan angles (rad) in a bone frame.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Patellar {
    /// Medio-lateral position of the patellar origin (m, lateral positive).
    pub ml: f64,
    /// Antero-posterior position (m, anterior positive).
    pub ap: f64,
    /// Supero-inferior position (m, superior positive).
    pub si: f64,
    /// Flexion about the bone's ML axis (rad; patellar flexion in the femur is negative).
    pub fe: f64,
    /// Adduction-abduction about the floating axis (rad).
    pub aa: f64,
    /// Internal-external rotation about the patellar long axis (rad).
    pub ie: f64,
}

/// The 17 clinical measures (plus flexion) at one pose.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ClinicalMeasures {
    /// Tibiofemoral measures (Grood and Suntay).
    pub tf: Tibiofemoral,
    /// Patella in the femoral frame.
    pub pf: Patellar,
    /// Patella in the tibial frame.
    pub pt: Patellar,
}

/// One clinical measure as the outputs name it: `<joint>_<name>` (e.g.
/// TF_AP_mm), in report units (mm, deg).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Measure {
    /// "TF" (tibiofemoral), "PF" (patellofemoral) or "PT" (patellotibial).
    pub joint: &'static str,
    /// The measure and its unit, e.g. "AP_mm".
    pub name: &'static str,
    /// "mm" or "deg".
    pub unit: &'static str,
    /// What it is, for plot titles.
    pub description: &'static str,
}

impl Measure {
    /// The column name `<joint>_<name>`.
    pub fn column(&self) -> String {
        format!("{}_{}", self.joint, self.name)
    }
}

const fn measure(
    joint: &'static str,
    name: &'static str,
    unit: &'static str,
    description: &'static str,
) -> Measure {
    Measure {
        joint,
        name,
        unit,
        description,
    }
}

/// Every measure the outputs carry, TF flexion first: the one list that
/// output headers, evaluation and report read.
pub const MEASURES: [Measure; 18] = [
    measure("TF", "flexion_deg", "deg", "flexion"),
    measure("TF", "ML_mm", "mm", "medial-lateral translation"),
    measure("TF", "AP_mm", "mm", "anterior-posterior translation"),
    measure("TF", "SI_mm", "mm", "superior-inferior translation"),
    measure("TF", "AA_deg", "deg", "adduction-abduction"),
    measure("TF", "IE_deg", "deg", "internal-external rotation"),
    measure("PF", "ML_mm", "mm", "medial-lateral translation"),
    measure("PF", "AP_mm", "mm", "anterior-posterior translation"),
    measure("PF", "SI_mm", "mm", "superior-inferior translation"),
    measure("PF", "FE_deg", "deg", "flexion-extension"),
    measure("PF", "AA_deg", "deg", "adduction-abduction (tilt)"),
    measure("PF", "IE_deg", "deg", "internal-external rotation"),
    measure("PT", "ML_mm", "mm", "medial-lateral translation"),
    measure("PT", "AP_mm", "mm", "anterior-posterior translation"),
    measure("PT", "SI_mm", "mm", "superior-inferior translation"),
    measure("PT", "FE_deg", "deg", "flexion-extension"),
    measure("PT", "AA_deg", "deg", "adduction-abduction (tilt)"),
    measure("PT", "IE_deg", "deg", "internal-external rotation"),
];

/// The measures other than TF flexion (the abscissa of most plots).
pub const SECONDARY_MEASURES: &[Measure] = match MEASURES.split_first() {
    Some((_, rest)) => rest,
    None => &[],
};

impl ClinicalMeasures {
    /// The value of measure `name` (e.g. "AP_mm") of `joint` ("TF", "PF",
    /// "PT") in report units (mm, deg); None for an unknown one.
    pub fn value(&self, joint: &str, name: &str) -> Option<f64> {
        let patellar = |p: &Patellar| match name {
            "ML_mm" => Some(p.ml * 1e3),
            "AP_mm" => Some(p.ap * 1e3),
            "SI_mm" => Some(p.si * 1e3),
            "FE_deg" => Some(p.fe.to_degrees()),
            "AA_deg" => Some(p.aa.to_degrees()),
            "IE_deg" => Some(p.ie.to_degrees()),
            _ => None,
        };
        match joint {
            "TF" => match name {
                "flexion_deg" => Some(self.tf.flexion.to_degrees()),
                "ML_mm" => Some(self.tf.ml * 1e3),
                "AP_mm" => Some(self.tf.ap * 1e3),
                "SI_mm" => Some(self.tf.si * 1e3),
                "AA_deg" => Some(self.tf.aa.to_degrees()),
                "IE_deg" => Some(self.tf.ie.to_degrees()),
                _ => None,
            },
            "PF" => patellar(&self.pf),
            "PT" => patellar(&self.pt),
            _ => None,
        }
    }

    /// The values of [`MEASURES`], in its order.
    pub fn row(&self) -> [f64; 18] {
        MEASURES.map(|m| {
            self.value(m.joint, m.name)
                .expect("every listed measure has a value")
        })
    }
}

fn frame_in_ground(poses: &Poses, f: &BodyFrame) -> Isometry3<f64> {
    poses.body[f.body_id] * f.offset.isometry()
}

/// The floating-axis (Cardan z-x-y) angles of frame `b` relative to frame
/// `a`: about a's z, then the floating axis, then b's y.
fn floating_angles(
    a: &Isometry3<f64>,
    b: &Isometry3<f64>,
) -> (f64, f64, f64, Vector3<f64>, Vector3<f64>) {
    let (xa, za) = (a.rotation * Vector3::x(), a.rotation * Vector3::z());
    let (xb, yb) = (b.rotation * Vector3::x(), b.rotation * Vector3::y());
    let e1 = za;
    let e3 = yb;
    let e2 = e3.cross(&e1).normalize();
    let about = |from: Vector3<f64>, to: Vector3<f64>, axis: Vector3<f64>| {
        from.cross(&to).dot(&axis).atan2(from.dot(&to))
    };
    let first = about(xa, e2, e1);
    let second = about(e1.cross(&e2), e3, e2);
    let third = about(e2, xb, e3);
    (first, second, third, e2, e1)
}

fn patellar(bone: &Isometry3<f64>, patella: &Isometry3<f64>, s: f64) -> Patellar {
    let p = bone.inverse() * Point3::from(patella.translation.vector);
    let (fe, aa, ie, _, _) = floating_angles(bone, patella);
    Patellar {
        ml: s * p.z,
        ap: p.x,
        si: p.y,
        fe,
        aa: s * aa,
        ie: s * ie,
    }
}

/// The clinical measures of `knee` at `poses`.
pub fn clinical_measures(knee: &Knee, poses: &Poses) -> ClinicalMeasures {
    let s = knee.side.lateral_sign();
    let f = frame_in_ground(poses, &knee.femur);
    let t = frame_in_ground(poses, &knee.tibia);
    let p = frame_in_ground(poses, &knee.patella);
    let (a, b, c, e2, e1) = floating_angles(&f, &t);
    let e3 = t.rotation * Vector3::y();
    let d = t.translation.vector - f.translation.vector;
    let tf = Tibiofemoral {
        flexion: -a,
        ml: s * d.dot(&e1),
        ap: d.dot(&e2),
        si: -d.dot(&e3),
        aa: s * b,
        ie: s * c,
    };
    ClinicalMeasures {
        tf,
        pf: patellar(&f, &p, s),
        pt: patellar(&t, &p, s),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use genu_model::{Offset, PatellarTendon, Side};
    use nalgebra::{Matrix3, Rotation3, Translation3, UnitQuaternion};

    fn model() -> genu_model::Model {
        genu_model::format::load(
            &std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models/lenhart2015"),
        )
        .unwrap()
    }

    /// A knee whose anatomical frames are the body frames of three bodies.
    fn knee(m: &genu_model::Model, side: Side) -> Knee {
        let bf = |n: &str| BodyFrame {
            body: n.into(),
            offset: Offset::IDENTITY,
            body_id: m.body(n).unwrap(),
        };
        Knee {
            side,
            tibiofemoral_joint: "knee_r".into(),
            patellofemoral_joint: "pf_r".into(),
            femur: bf("femur_distal_r"),
            tibia: bf("tibia_proximal_r"),
            patella: bf("patella_r"),
            landmarks: vec![],
            patellar_tendon: PatellarTendon {
                bundles: vec![],
                tibia_point: [0.0; 3],
                patella_point: [0.0; 3],
                length: 0.0,
            },
            anatomical_frames: Default::default(),
        }
    }

    fn rzxy(a: f64, b: f64, c: f64) -> UnitQuaternion<f64> {
        UnitQuaternion::from_axis_angle(&Vector3::z_axis(), a)
            * UnitQuaternion::from_axis_angle(&Vector3::x_axis(), b)
            * UnitQuaternion::from_axis_angle(&Vector3::y_axis(), c)
    }

    struct Truth {
        tf: Tibiofemoral,
        pf: Patellar,
    }

    /// Poses of a right knee built from known measures, femur frame `f`.
    fn build(m: &genu_model::Model, k: &Knee, f: Isometry3<f64>, truth: &Truth) -> Poses {
        let mut poses = Poses::new(m);
        let tf = truth.tf;
        let rt = f.rotation * rzxy(-tf.flexion, tf.aa, tf.ie);
        let (e1, e3) = (f.rotation * Vector3::z(), rt * Vector3::y());
        let e2 = e3.cross(&e1).normalize();
        // Solve d . e1 = ML, d . e2 = AP, d . e3 = -SI.
        let a = Matrix3::from_rows(&[e1.transpose(), e2.transpose(), e3.transpose()]);
        let d = a.try_inverse().unwrap() * Vector3::new(tf.ml, tf.ap, -tf.si);
        let t = Isometry3::from_parts(Translation3::from(f.translation.vector + d), rt);
        let pf = truth.pf;
        let p = f * Isometry3::from_parts(
            Translation3::new(pf.ap, pf.si, pf.ml),
            rzxy(pf.fe, pf.aa, pf.ie),
        );
        poses.body[k.femur.body_id] = f;
        poses.body[k.tibia.body_id] = t;
        poses.body[k.patella.body_id] = p;
        poses
    }

    fn truth() -> Truth {
        Truth {
            tf: Tibiofemoral {
                flexion: 0.9,
                ml: 0.0023,
                ap: 0.011,
                si: 0.037,
                aa: -0.04,
                ie: 0.15,
            },
            pf: Patellar {
                ml: 0.004,
                ap: 0.035,
                si: -0.03,
                fe: -0.5,
                aa: -0.05,
                ie: 0.06,
            },
        }
    }

    fn femur_pose() -> Isometry3<f64> {
        Isometry3::from_parts(
            Translation3::new(0.1, 0.5, 0.08),
            UnitQuaternion::from_euler_angles(0.2, -0.3, 0.4),
        )
    }

    fn assert_close(a: &[f64], b: &[f64], what: &str) {
        for (x, y) in a.iter().zip(b) {
            assert!((x - y).abs() < 1e-9, "{what}: {a:?} vs {b:?}");
        }
    }

    fn tf_vec(t: &Tibiofemoral) -> [f64; 6] {
        [t.flexion, t.ml, t.ap, t.si, t.aa, t.ie]
    }
    fn p_vec(p: &Patellar) -> [f64; 6] {
        [p.ml, p.ap, p.si, p.fe, p.aa, p.ie]
    }

    #[test]
    fn known_measures_are_recovered() {
        let m = model();
        let k = knee(&m, Side::Right);
        let truth = truth();
        let poses = build(&m, &k, femur_pose(), &truth);
        let cm = clinical_measures(&k, &poses);
        assert_close(&tf_vec(&cm.tf), &tf_vec(&truth.tf), "tibiofemoral");
        assert_close(&p_vec(&cm.pf), &p_vec(&truth.pf), "patellofemoral");
        // Patellotibial: the patella in the tibial frame, from the same poses.
        let t = poses.body[k.tibia.body_id];
        let rel = t.inverse() * poses.body[k.patella.body_id];
        assert_close(
            &[cm.pt.ap, cm.pt.si, cm.pt.ml],
            &[rel.translation.x, rel.translation.y, rel.translation.z],
            "patellotibial translations",
        );
    }

    #[test]
    fn mirrored_left_knee_keeps_the_clinical_values() {
        let m = model();
        let right = knee(&m, Side::Right);
        let left = knee(&m, Side::Left);
        let truth = truth();
        let poses = build(&m, &right, femur_pose(), &truth);
        // Mirror every body through the sagittal plane z = 0.
        let mirror = Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, -1.0));
        let mut mirrored = poses.clone();
        for b in [
            right.femur.body_id,
            right.tibia.body_id,
            right.patella.body_id,
        ] {
            let iso = poses.body[b];
            let r = mirror * iso.rotation.to_rotation_matrix().matrix() * mirror;
            mirrored.body[b] = Isometry3::from_parts(
                Translation3::from(mirror * iso.translation.vector),
                UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(r)),
            );
        }
        let r = clinical_measures(&right, &poses);
        let l = clinical_measures(&left, &mirrored);
        assert_close(&tf_vec(&l.tf), &tf_vec(&r.tf), "left tibiofemoral");
        assert_close(&p_vec(&l.pf), &p_vec(&r.pf), "left patellofemoral");
        assert_close(&p_vec(&l.pt), &p_vec(&r.pt), "left patellotibial");
        // Read as a right knee, the mirrored pose flips exactly ML, AA and IE.
        let wrong = clinical_measures(&right, &mirrored);
        assert_close(
            &tf_vec(&wrong.tf),
            &[r.tf.flexion, -r.tf.ml, r.tf.ap, r.tf.si, -r.tf.aa, -r.tf.ie],
            "mirror read as right",
        );
    }
}
