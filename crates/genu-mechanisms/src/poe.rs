//! Product-of-exponentials kinematics: unit twists, their exponentials and
//! the spatial (current-configuration) twists of a serial product.

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};

/// A twist `(omega, v)` in the fixed (femoral) frame: the velocity of a point
/// `p` moving with it is `omega x p + v`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Twist {
    /// Angular part (rad/s per unit rate; a unit axis for a revolute twist).
    pub omega: Vector3<f64>,
    /// Linear part: the velocity of the point at the frame's origin (m/s per unit rate).
    pub v: Vector3<f64>,
}

impl Twist {
    /// Unit revolute twist about `axis` (normalised) through `point`.
    pub fn revolute(axis: Vector3<f64>, point: Vector3<f64>) -> Twist {
        let w = axis.normalize();
        Twist {
            omega: w,
            v: -w.cross(&point),
        }
    }

    /// Velocity of the point `p` under this twist.
    pub fn point_velocity(&self, p: &Vector3<f64>) -> Vector3<f64> {
        self.omega.cross(p) + self.v
    }

    /// The twist carried by the rigid motion `g` (adjoint map).
    pub fn transformed(&self, g: &Isometry3<f64>) -> Twist {
        let w = g.rotation * self.omega;
        Twist {
            omega: w,
            v: g.rotation * self.v + g.translation.vector.cross(&w),
        }
    }

    /// `exp(xi theta)` for a unit rotational twist (|omega| = 1) or a pure
    /// translation (omega = 0).
    pub fn exp(&self, theta: f64) -> Isometry3<f64> {
        let n = self.omega.norm();
        if n == 0.0 {
            return Isometry3::from_parts(
                Translation3::from(self.v * theta),
                UnitQuaternion::identity(),
            );
        }
        let w = self.omega / n;
        let r = UnitQuaternion::from_scaled_axis(w * theta);
        let p = (nalgebra::Matrix3::identity() - r.to_rotation_matrix().into_inner())
            * w.cross(&self.v)
            + w * w.dot(&self.v) * theta;
        Isometry3::from_parts(Translation3::from(p), r)
    }
}

/// `exp(xi_1 theta_1) ... exp(xi_n theta_n)` and the spatial twists
/// `xi_i' = Ad(exp(xi_1 theta_1) ... exp(xi_{i-1} theta_{i-1})) xi_i`, the
/// columns of the spatial Jacobian.
pub fn product(twists: &[Twist], thetas: &[f64]) -> (Isometry3<f64>, Vec<Twist>) {
    let mut g = Isometry3::identity();
    let mut cols = Vec::with_capacity(twists.len());
    for (t, &th) in twists.iter().zip(thetas) {
        cols.push(t.transformed(&g));
        g *= t.exp(th);
    }
    (g, cols)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn revolute_exp_fixes_its_axis_and_matches_finite_difference() {
        let q = Vector3::new(0.1, -0.2, 0.3);
        let t = Twist::revolute(Vector3::new(1.0, 2.0, -0.5), q);
        let g = t.exp(0.7);
        assert!((g * nalgebra::Point3::from(q) - nalgebra::Point3::from(q)).norm() < 1e-15);
        let twists = [
            t,
            Twist::revolute(Vector3::z(), Vector3::new(0.0, 0.05, 0.0)),
        ];
        let th = [0.3, -0.4];
        let p = nalgebra::Point3::new(0.02, 0.01, -0.04);
        let (_, cols) = product(&twists, &th);
        let h = 1e-6;
        for k in 0..2 {
            let mut a = th;
            let mut b = th;
            a[k] += h;
            b[k] -= h;
            let fd = ((product(&twists, &a).0 * p) - (product(&twists, &b).0 * p)) / (2.0 * h);
            let an = cols[k].point_velocity(&(product(&twists, &th).0 * p).coords);
            assert!((fd - an).norm() < 1e-9, "{fd} {an}");
        }
    }
}
