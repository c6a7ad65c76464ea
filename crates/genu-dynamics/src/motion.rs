//! Body velocities and accelerations from coordinate values, rates and
//! second rates: the forward (outward) pass of recursive Newton-Euler.
//!
//! For a CustomJoint the child frame M turns relative to the parent-side
//! frame F by three body-fixed rotations theta_k = f_k(q) about the axes
//! a_1..a_3 and shifts by s = sum_k f_k(q) a_k (k = 4..6) along the axes of
//! F. With the rates theta_k' = f_k' q_c' and theta_k'' = f_k'' q_c'^2 +
//! f_k' q_c'' (q_c the driving coordinate), and e_k the k-th rotation axis in
//! ground after the rotations before it:
//!
//!   w_M     = w_P + sum_k e_k theta_k'
//!   alpha_M = alpha_P + sum_k (e_k theta_k'' + w_(k-1) x e_k theta_k')
//!
//! where w_(k-1) is the angular velocity of the frame the k-th axis is fixed
//! in (w_P plus the rotations before k). The origin of M moves with
//!
//!   v = v_F + w_P x R_F s + R_F s'
//!   a = a_F + alpha_P x R_F s + w_P x (w_P x R_F s) + 2 w_P x R_F s' + R_F s''
//!
//! All vectors are in ground.

use genu_kinematics::Poses;
use genu_model::{JointKind, Model};
use nalgebra::{Point3, Unit, UnitQuaternion, Vector3};

/// Motion of one body in ground: angular velocity and acceleration, and the
/// linear velocity and acceleration of the body frame's origin.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct BodyMotion {
    /// Angular velocity (rad/s, ground).
    pub angular_velocity: Vector3<f64>,
    /// Angular acceleration (rad/s^2, ground).
    pub angular_acceleration: Vector3<f64>,
    /// Velocity of the body frame's origin (m/s, ground).
    pub origin_velocity: Vector3<f64>,
    /// Acceleration of the body frame's origin (m/s^2, ground).
    pub origin_acceleration: Vector3<f64>,
}

impl BodyMotion {
    /// Velocity of the body-fixed point at `p`, the body origin being at `origin` (ground).
    pub fn point_velocity(&self, origin: &Point3<f64>, p: &Point3<f64>) -> Vector3<f64> {
        self.origin_velocity + self.angular_velocity.cross(&(p - origin))
    }

    /// Acceleration of the body-fixed point at `p`, the body origin being at `origin` (ground).
    pub fn point_acceleration(&self, origin: &Point3<f64>, p: &Point3<f64>) -> Vector3<f64> {
        let r = p - origin;
        let w = self.angular_velocity;
        self.origin_acceleration + self.angular_acceleration.cross(&r) + w.cross(&w.cross(&r))
    }
}

/// Fills `out` (one entry per body, ground first and at rest) with the
/// motion of every body. `poses` must come from
/// `genu_kinematics::forward_kinematics` at the same `q`. Slices must have
/// one entry per model coordinate (checked by the caller).
pub fn body_motions(
    model: &Model,
    q: &[f64],
    qd: &[f64],
    qdd: &[f64],
    poses: &Poses,
    out: &mut Vec<BodyMotion>,
) {
    out.clear();
    out.resize(model.bodies.len(), BodyMotion::default());
    for (ji, j) in model.joints.iter().enumerate() {
        let parent = j.parent_frame.body_id;
        let child = j.child_frame.body_id;
        let pm = out[parent];
        let x_gf = poses.joint_frame[ji];
        let o_f = Point3::from(x_gf.translation.vector);
        let o_p = Point3::from(poses.body[parent].translation.vector);
        let v_f = pm.point_velocity(&o_p, &o_f);
        let a_f = pm.point_acceleration(&o_p, &o_f);
        let (w, alpha, v_m, a_m) = match &j.kind {
            JointKind::Weld => (pm.angular_velocity, pm.angular_acceleration, v_f, a_f),
            JointKind::Custom { axes } => {
                let mut r = UnitQuaternion::identity();
                let mut w = pm.angular_velocity;
                let mut alpha = pm.angular_acceleration;
                let mut s = Vector3::zeros();
                let mut s_d = Vector3::zeros();
                let mut s_dd = Vector3::zeros();
                for (k, ax) in axes.iter().enumerate() {
                    let a = Vector3::from(ax.axis);
                    let (value, rate, rate2) = match ax.coord_id {
                        Some(c) => {
                            let [v, d1, d2] = ax.function.eval(q[c]);
                            (v, d1 * qd[c], d2 * qd[c] * qd[c] + d1 * qdd[c])
                        }
                        None => (ax.function.eval(0.0)[0], 0.0, 0.0),
                    };
                    if k < 3 {
                        let e = x_gf.rotation * (r * a);
                        alpha += e * rate2 + w.cross(&(e * rate));
                        w += e * rate;
                        r *= UnitQuaternion::from_axis_angle(&Unit::new_unchecked(a), value);
                    } else {
                        let e = x_gf.rotation * a;
                        s += e * value;
                        s_d += e * rate;
                        s_dd += e * rate2;
                    }
                }
                let wp = pm.angular_velocity;
                let v_m = v_f + wp.cross(&s) + s_d;
                let a_m = a_f
                    + pm.angular_acceleration.cross(&s)
                    + wp.cross(&wp.cross(&s))
                    + 2.0 * wp.cross(&s_d)
                    + s_dd;
                (w, alpha, v_m, a_m)
            }
        };
        // Origin of M in ground, then the child body's origin from it.
        let o_m = poses.body[child] * Point3::from(j.child_frame.offset.translation);
        let o_c = Point3::from(poses.body[child].translation.vector);
        let m = BodyMotion {
            angular_velocity: w,
            angular_acceleration: alpha,
            origin_velocity: v_m,
            origin_acceleration: a_m,
        };
        out[child] = BodyMotion {
            angular_velocity: w,
            angular_acceleration: alpha,
            origin_velocity: m.point_velocity(&o_m, &o_c),
            origin_acceleration: m.point_acceleration(&o_m, &o_c),
        };
    }
}
