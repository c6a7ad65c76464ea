//! The 11-DOF knee: the patella hangs on a rigid patellar tendon, so its six
//! joint coordinates reduce to five free parameters.
//!
//! Parameters s = [pf rotation 1, 2, 3 (the patellofemoral joint's own
//! rotation coordinates), alpha, beta]: the tendon leaves its tibial
//! attachment along u = (sin a cos b, cos a cos b, sin b) in the tibia body
//! frame (alpha tilts it anteriorly, beta to +z), with the tendon's length.
//! The patellofemoral translations then follow in closed form:
//! t = a + L R_ft u - R(theta) m, with a the tibial attachment and m the
//! patellar one in the patellofemoral joint frames.

use genu_model::{CoordId, Function, JointKind, Knee, Model};
use nalgebra::{Matrix3, Point3, SMatrix, UnitQuaternion, Vector3};

use crate::pose::{forward_kinematics, point_jacobian, Poses};

/// Why a knee cannot be parameterised.
#[derive(Debug, Clone, thiserror::Error)]
pub enum KneeError {
    /// The patellofemoral joint cannot be parameterised: not a custom joint,
    /// an axis without coordinate, a translation that is not the identity of
    /// its coordinate, dependent translation axes, or no tibia.
    #[error("knee: {0}")]
    Unsupported(String),
}

/// The coordinates of the patellofemoral joint: rotations then translations.
#[derive(Debug, Clone)]
pub struct PatellarParameterisation {
    /// Coordinates of the three rotation axes, in joint order.
    pub rotations: [CoordId; 3],
    /// Coordinates of the three translation axes, in joint order.
    pub translations: [CoordId; 3],
    /// Translation axes of the joint (columns), for solving t = A c.
    axes_inverse: Matrix3<f64>,
    /// Patellar attachment in the joint's moving frame M.
    m: Vector3<f64>,
    /// Joint's fixed frame F in its parent body, and the parent body.
    parent_offset: nalgebra::Isometry3<f64>,
    parent: usize,
    tibia: usize,
    tibia_point: Point3<f64>,
    length: f64,
    rotation_axes: [(Vector3<f64>, Function); 3],
}

fn linear_slope(f: &Function) -> Option<(f64, f64)> {
    match f {
        Function::Linear { slope, intercept } if *slope != 0.0 => Some((*slope, *intercept)),
        _ => None,
    }
}

impl PatellarParameterisation {
    /// The parameterisation of the model's patellofemoral joint; the error names the axis it cannot use.
    pub fn new(model: &Model, knee: &Knee) -> Result<Self, KneeError> {
        let ji = model.index.joints[&knee.patellofemoral_joint];
        let j = &model.joints[ji];
        let JointKind::Custom { axes } = &j.kind else {
            return Err(KneeError::Unsupported(format!(
                "joint '{}' is not a custom joint",
                j.name
            )));
        };
        let coord = |k: usize| {
            axes[k].coord_id.ok_or_else(|| {
                KneeError::Unsupported(format!("axis {} of '{}' has no coordinate", k + 1, j.name))
            })
        };
        let rotations = [coord(0)?, coord(1)?, coord(2)?];
        let translations = [coord(3)?, coord(4)?, coord(5)?];
        for k in 3..6 {
            // Translations must be the coordinate itself for the closed form.
            if linear_slope(&axes[k].function) != Some((1.0, 0.0)) {
                return Err(KneeError::Unsupported(format!(
                    "translation axis {} of '{}' is not the identity function of its coordinate",
                    k + 1,
                    j.name
                )));
            }
        }
        let a = Matrix3::from_columns(&[
            Vector3::from(axes[3].axis),
            Vector3::from(axes[4].axis),
            Vector3::from(axes[5].axis),
        ]);
        let axes_inverse = a.try_inverse().ok_or_else(|| {
            KneeError::Unsupported(format!("translation axes of '{}' are dependent", j.name))
        })?;
        let pt = &knee.patellar_tendon;
        let m = (j.child_frame.offset.isometry().inverse() * Point3::from(pt.patella_point)).coords;
        let tibia = model
            .body(&knee.tibia.body)
            .ok_or_else(|| KneeError::Unsupported("no tibia".into()))?;
        Ok(PatellarParameterisation {
            rotations,
            translations,
            axes_inverse,
            m,
            parent_offset: j.parent_frame.offset.isometry(),
            parent: j.parent_frame.body_id,
            tibia,
            tibia_point: Point3::from(pt.tibia_point),
            length: pt.length,
            rotation_axes: [0, 1, 2]
                .map(|k| (Vector3::from(axes[k].axis), axes[k].function.clone())),
        })
    }

    /// The tibial attachment and tibia orientation in the joint frame F.
    fn tibia_in_f(&self, poses: &Poses) -> (Point3<f64>, nalgebra::Rotation3<f64>) {
        let x_gf = poses.body[self.parent] * self.parent_offset;
        let a = x_gf.inverse() * (poses.body[self.tibia] * self.tibia_point);
        let r = (x_gf.rotation.inverse() * poses.body[self.tibia].rotation).to_rotation_matrix();
        (a, r)
    }

    fn rotation(&self, theta: &[f64; 3]) -> (UnitQuaternion<f64>, [Vector3<f64>; 3]) {
        // Rotation axes in F after the preceding rotations, scaled by f'.
        let mut r = UnitQuaternion::identity();
        let mut w = [Vector3::zeros(); 3];
        for k in 0..3 {
            let (a, f) = &self.rotation_axes[k];
            let [v, d1, _] = f.eval(theta[k]);
            w[k] = (r * a) * d1;
            r *= UnitQuaternion::from_axis_angle(&nalgebra::Unit::new_unchecked(*a), v);
        }
        (r, w)
    }

    fn direction(s: &[f64; 5]) -> (Vector3<f64>, Vector3<f64>, Vector3<f64>) {
        let (sa, ca, sb, cb) = (s[3].sin(), s[3].cos(), s[4].sin(), s[4].cos());
        (
            Vector3::new(sa * cb, ca * cb, sb),
            Vector3::new(ca * cb, -sa * cb, 0.0),
            Vector3::new(-sa * sb, -ca * sb, cb),
        )
    }

    /// Writes the six patellofemoral coordinates into `q` for parameters `s`,
    /// given the tibiofemoral pose already in `poses` (the patella's own pose
    /// in `poses` is not used).
    pub fn apply(&self, poses: &Poses, s: &[f64; 5], q: &mut [f64]) {
        let (a, r_ft) = self.tibia_in_f(poses);
        let (u, _, _) = Self::direction(s);
        let (r, _) = self.rotation(&[s[0], s[1], s[2]]);
        let t = a.coords + r_ft * u * self.length - r * self.m;
        let c = self.axes_inverse * t;
        for k in 0..3 {
            q[self.rotations[k]] = s[k];
            q[self.translations[k]] = c[k];
        }
    }

    /// The parameters that reproduce the patellofemoral rotations of `q`, and
    /// the tendon's stretch (m) there: zero when `q` satisfies the tendon.
    pub fn parameters_of(&self, poses: &Poses, q: &[f64]) -> ([f64; 5], f64) {
        let (a, r_ft) = self.tibia_in_f(poses);
        let theta = [
            q[self.rotations[0]],
            q[self.rotations[1]],
            q[self.rotations[2]],
        ];
        let (r, _) = self.rotation(&theta);
        let axes = self
            .axes_inverse
            .try_inverse()
            .unwrap_or_else(Matrix3::identity);
        let t = axes
            * Vector3::new(
                q[self.translations[0]],
                q[self.translations[1]],
                q[self.translations[2]],
            );
        let d = r_ft.inverse() * (t + r * self.m - a.coords);
        let u = d.normalize();
        let alpha = u.x.atan2(u.y);
        let beta = u.z.clamp(-1.0, 1.0).asin();
        (
            [theta[0], theta[1], theta[2], alpha, beta],
            d.norm() - self.length,
        )
    }

    /// d(patellofemoral translation coordinates)/d(s) (3 x 5) and
    /// d(.)/d(q) for the coordinates in `tf` (3 x tf.len()), at `poses`.
    pub fn jacobians(
        &self,
        model: &Model,
        q: &[f64],
        poses: &Poses,
        s: &[f64; 5],
        tf: &[CoordId],
    ) -> (SMatrix<f64, 3, 5>, nalgebra::Matrix3xX<f64>) {
        let (a, r_ft) = self.tibia_in_f(poses);
        let (u, du_da, du_db) = Self::direction(s);
        let (r, w) = self.rotation(&[s[0], s[1], s[2]]);
        let rm = r * self.m;
        let mut ds = SMatrix::<f64, 3, 5>::zeros();
        for k in 0..3 {
            ds.set_column(k, &(self.axes_inverse * -w[k].cross(&rm)));
        }
        ds.set_column(3, &(self.axes_inverse * (r_ft * du_da * self.length)));
        ds.set_column(4, &(self.axes_inverse * (r_ft * du_db * self.length)));
        // The tendon's patellar end is a tibia-fixed point for fixed s: its
        // velocity relative to F from the tibiofemoral coordinates.
        let x_gf = poses.body[self.parent] * self.parent_offset;
        let end_g = x_gf * (a + r_ft * u * self.length);
        let jt = point_jacobian(model, q, poses, self.tibia, &end_g);
        let jf = point_jacobian(model, q, poses, self.parent, &end_g);
        let rot_fg = x_gf.rotation.inverse();
        let mut dq = nalgebra::Matrix3xX::zeros(tf.len());
        for (i, &c) in tf.iter().enumerate() {
            let v = rot_fg * (jt.column(c) - jf.column(c));
            dq.set_column(i, &(self.axes_inverse * v));
        }
        (ds, dq)
    }
}

/// Convenience: poses with the patella placed by `s`.
pub fn pose_with_patella(
    model: &Model,
    param: &PatellarParameterisation,
    q: &mut [f64],
    s: &[f64; 5],
    poses: &mut Poses,
) {
    forward_kinematics(model, q, poses);
    param.apply(poses, s, q);
    forward_kinematics(model, q, poses);
}
