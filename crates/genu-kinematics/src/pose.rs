//! Body poses and Jacobians for a coordinate vector.
//!
//! A CustomJoint moves its child frame M relative to its parent frame F by
//! X_FM(q) = [R1(f1) R2(f2) R3(f3), f4 a4 + f5 a5 + f6 a6]: three body-fixed
//! rotations about the axes a1..a3 in order, then translations along the
//! parent-frame axes a4..a6, each f_k a function of one coordinate.
//! A body's pose is X_G_child = X_G_parent X_parent_F X_FM (X_child_M)^-1.

use genu_model::{BodyId, JointKind, Model, TransformAxis};
use nalgebra::{
    Isometry3, Matrix3xX, Matrix6xX, Point3, Translation3, Unit, UnitQuaternion, Vector3,
};

/// Pose of every body in ground (`body[b]` maps body-frame points to ground).
#[derive(Debug, Clone)]
pub struct Poses {
    /// Per body: its pose in ground (identity for ground).
    pub body: Vec<Isometry3<f64>>,
    /// Per joint: the parent-side joint frame F in ground.
    pub joint_frame: Vec<Isometry3<f64>>,
    /// Per joint: its rotation axes in ground (after the preceding rotations)
    /// and its translation axes in ground; (axis, derivative of the function)
    /// for each of the six transform axes.
    axes: Vec<[(Vector3<f64>, f64); 6]>,
}

impl Poses {
    /// Identity poses for every body and joint, to be filled by `forward_kinematics`.
    pub fn new(model: &Model) -> Poses {
        Poses {
            body: vec![Isometry3::identity(); model.bodies.len()],
            joint_frame: vec![Isometry3::identity(); model.joints.len()],
            axes: vec![[(Vector3::zeros(), 0.0); 6]; model.joints.len()],
        }
    }

    /// A point fixed in `body` (body coordinates) in ground.
    pub fn point(&self, body: BodyId, local: &Point3<f64>) -> Point3<f64> {
        self.body[body] * local
    }

    /// The pose of `b` in the frame of `a` (maps b-frame points to a-frame).
    pub fn relative(&self, a: BodyId, b: BodyId) -> Isometry3<f64> {
        self.body[a].inverse() * self.body[b]
    }
}

fn axis_value(ax: &TransformAxis, q: &[f64]) -> [f64; 3] {
    ax.function.eval(ax.coord_id.map_or(0.0, |c| q[c]))
}

/// The joint transform X_FM(q) of one joint.
pub fn joint_transform(model: &Model, joint: usize, q: &[f64]) -> Isometry3<f64> {
    match &model.joints[joint].kind {
        JointKind::Weld => Isometry3::identity(),
        JointKind::Custom { axes } => {
            let mut r = UnitQuaternion::identity();
            for ax in &axes[..3] {
                r *= UnitQuaternion::from_axis_angle(
                    &Unit::new_unchecked(Vector3::from(ax.axis)),
                    axis_value(ax, q)[0],
                );
            }
            let t: Vector3<f64> = axes[3..]
                .iter()
                .map(|ax| Vector3::from(ax.axis) * axis_value(ax, q)[0])
                .sum();
            Isometry3::from_parts(Translation3::from(t), r)
        }
    }
}

/// Computes every body's pose in ground, and the joint axes the Jacobians use.
pub fn forward_kinematics(model: &Model, q: &[f64], poses: &mut Poses) {
    debug_assert_eq!(q.len(), model.coordinates.len());
    poses.body[0] = Isometry3::identity();
    for (ji, j) in model.joints.iter().enumerate() {
        let x_gf = poses.body[j.parent_frame.body_id] * j.parent_frame.offset.isometry();
        let x_fm = match &j.kind {
            JointKind::Weld => {
                poses.axes[ji] = [(Vector3::zeros(), 0.0); 6];
                Isometry3::identity()
            }
            JointKind::Custom { axes } => {
                let mut r = UnitQuaternion::identity();
                let mut t = Vector3::zeros();
                for (k, ax) in axes.iter().enumerate() {
                    let [v, d1, _] = axis_value(ax, q);
                    let a = Vector3::from(ax.axis);
                    if k < 3 {
                        // Body-fixed sequence: the k-th axis is turned by the rotations before it.
                        poses.axes[ji][k] = (
                            x_gf.rotation * (r * a),
                            if ax.coord_id.is_some() { d1 } else { 0.0 },
                        );
                        r *= UnitQuaternion::from_axis_angle(&Unit::new_unchecked(a), v);
                    } else {
                        poses.axes[ji][k] = (
                            x_gf.rotation * a,
                            if ax.coord_id.is_some() { d1 } else { 0.0 },
                        );
                        t += a * v;
                    }
                }
                Isometry3::from_parts(Translation3::from(t), r)
            }
        };
        poses.joint_frame[ji] = x_gf;
        poses.body[j.child_frame.body_id] = x_gf * x_fm * j.child_frame.offset.isometry().inverse();
    }
}

/// Adds, per coordinate, the angular velocity (rows 0..3) and the velocity of
/// the body-fixed point at `p` (rows 3..6) that a unit coordinate rate gives
/// `body` in ground.
fn accumulate(
    model: &Model,
    poses: &Poses,
    body: BodyId,
    p: &Point3<f64>,
    mut column: impl FnMut(usize, Vector3<f64>, Vector3<f64>),
) {
    let mut b = body;
    while let Some(ji) = model.index.joint_of_body[b] {
        let j = &model.joints[ji];
        if let JointKind::Custom { axes } = &j.kind {
            // Origin of the moving joint frame M in ground.
            let o_m =
                poses.body[j.child_frame.body_id] * Point3::from(j.child_frame.offset.translation);
            for (k, ax) in axes.iter().enumerate() {
                let Some(c) = ax.coord_id else { continue };
                let (a, d) = poses.axes[ji][k];
                if d == 0.0 {
                    continue;
                }
                if k < 3 {
                    let w = a * d;
                    column(c, w, w.cross(&(p - o_m)));
                } else {
                    column(c, Vector3::zeros(), a * d);
                }
            }
        }
        b = j.parent_frame.body_id;
    }
}

/// d p / d q for a point fixed in `body`, at `p_ground` (3 x ncoords).
pub fn point_jacobian(
    model: &Model,
    _q: &[f64],
    poses: &Poses,
    body: BodyId,
    p_ground: &Point3<f64>,
) -> Matrix3xX<f64> {
    let mut jac = Matrix3xX::zeros(model.coordinates.len());
    accumulate(model, poses, body, p_ground, |c, _w, v| {
        let mut col = jac.column_mut(c);
        col += v;
    });
    jac
}

/// Angular velocity of `body` (rows 0..3) and velocity of its point at
/// `p_ground` (rows 3..6) per unit coordinate rate (6 x ncoords).
pub fn frame_jacobian(
    model: &Model,
    _q: &[f64],
    poses: &Poses,
    body: BodyId,
    p_ground: &Point3<f64>,
) -> Matrix6xX<f64> {
    let mut jac = Matrix6xX::zeros(model.coordinates.len());
    accumulate(model, poses, body, p_ground, |c, w, v| {
        let mut col = jac.column_mut(c);
        col.fixed_rows_mut::<3>(0).add_assign(&w);
        col.fixed_rows_mut::<3>(3).add_assign(&v);
    });
    jac
}

/// Every marker's position in ground (model marker order).
pub fn marker_positions(model: &Model, poses: &Poses) -> Vec<Point3<f64>> {
    model
        .markers
        .iter()
        .map(|m| poses.point(m.body_id, &Point3::from(m.location)))
        .collect()
}

use std::ops::AddAssign;
