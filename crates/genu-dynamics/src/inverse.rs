//! Generalised forces by the principle of virtual power on the body tree:
//!
//!   tau = sum_b J_b^T [ I_b alpha_b + w_b x I_b w_b ; m_b (a_b - g) ]
//!         - sum_e J_e^T [ T_e + 0 ; F_e ]
//!
//! J_b is the frame Jacobian of body b at its centre of mass (rows 0..3
//! angular velocity, 3..6 linear velocity per unit coordinate rate), I_b its
//! inertia about the centre of mass in ground, a_b the acceleration of the
//! centre of mass, g gravity; J_e the frame Jacobian of the loaded body at the
//! point of application of force F_e, with free moment T_e. Body accelerations
//! come from the outward pass in [`crate::motion`]; the sum over bodies is the
//! inward pass of recursive Newton-Euler written with Jacobians, which gives
//! every coordinate's generalised force at once (locked ones too, as OpenSim's
//! InverseDynamicsTool reports them).
//!
//! tau is what actuators on the coordinates would have to supply: the joint
//! moments and forces, and on the six ground-pelvis coordinates the residuals.

use genu_kinematics::{forward_kinematics, frame_jacobian, Poses};
use genu_model::{BodyId, CoordId, JointKind, Model};
use nalgebra::{Matrix6, Point3, Vector3, Vector6};

use crate::motion::{body_motions, BodyMotion};
use crate::DynamicsError;

/// A load on a body: a force through `point` and a free moment, all three
/// expressed in `frame`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ExternalLoad {
    /// The body the load acts on.
    pub body: BodyId,
    /// Force on the body (N, in `frame`).
    pub force: Vector3<f64>,
    /// Point of application (m, in `frame`).
    pub point: Point3<f64>,
    /// Free moment on the body (N m, in `frame`).
    pub torque: Vector3<f64>,
    /// The frame force, point and torque are expressed in.
    pub frame: LoadFrame,
}

/// The frame an [`ExternalLoad`]'s force, point and torque are expressed in.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum LoadFrame {
    /// Ground (force plates).
    #[default]
    Ground,
    /// The loaded body's own frame: the load moves with the body (a hand or
    /// a device on a segment; OpenSim's ExternalForce expressed in the body
    /// it is applied to).
    Body,
}

impl ExternalLoad {
    /// The same load expressed in ground at the body poses `poses`.
    pub fn in_ground(&self, poses: &Poses) -> ExternalLoad {
        match self.frame {
            LoadFrame::Ground => *self,
            LoadFrame::Body => {
                let x = poses.body[self.body];
                ExternalLoad {
                    force: x.rotation * self.force,
                    point: x * self.point,
                    torque: x.rotation * self.torque,
                    frame: LoadFrame::Ground,
                    ..*self
                }
            }
        }
    }
}

/// Workspace for repeated inverse dynamics on one model (no allocation per
/// frame besides the Jacobians).
#[derive(Debug, Clone)]
pub struct InverseDynamics {
    /// Body poses of the last solve.
    pub poses: Poses,
    /// Body velocities and accelerations of the last solve (ground).
    pub motions: Vec<BodyMotion>,
    /// Generalised forces of the last solve, one per model coordinate (N m or N).
    pub tau: Vec<f64>,
}

impl InverseDynamics {
    /// A workspace sized for `model`.
    pub fn new(model: &Model) -> InverseDynamics {
        InverseDynamics {
            poses: Poses::new(model),
            motions: Vec::with_capacity(model.bodies.len()),
            tau: vec![0.0; model.coordinates.len()],
        }
    }

    /// Generalised forces for coordinates `q`, rates `qd`, second rates `qdd`
    /// (model order, SI) under gravity and `loads` (a load expressed in its
    /// body moves with the body's pose at `q`). Leaves the poses and body
    /// motions of this state in `self` for callers that need them.
    pub fn solve(
        &mut self,
        model: &Model,
        q: &[f64],
        qd: &[f64],
        qdd: &[f64],
        loads: &[ExternalLoad],
    ) -> Result<&[f64], DynamicsError> {
        let n = model.coordinates.len();
        for (what, v) in [("q", q), ("qdot", qd), ("qddot", qdd)] {
            if v.len() != n {
                return Err(DynamicsError::Dimension {
                    what,
                    expected: n,
                    found: v.len(),
                });
            }
            if let Some(i) = v.iter().position(|x| !x.is_finite()) {
                return Err(DynamicsError::NonFinite {
                    what,
                    coordinate: model.coordinates[i].name.clone(),
                });
            }
        }
        for l in loads {
            if l.body >= model.bodies.len() {
                return Err(DynamicsError::UnknownBody(l.body));
            }
        }
        forward_kinematics(model, q, &mut self.poses);
        body_motions(model, q, qd, qdd, &self.poses, &mut self.motions);
        self.tau.clear();
        self.tau.resize(n, 0.0);
        let g = Vector3::from(model.gravity);
        for (b, body) in model.bodies.iter().enumerate().skip(1) {
            if body.mass == 0.0 && body.inertia.iter().all(|&i| i == 0.0) {
                continue;
            }
            let x = &self.poses.body[b];
            let origin = Point3::from(x.translation.vector);
            let com = x * Point3::from(body.mass_center);
            let m = &self.motions[b];
            let rot = x.rotation.to_rotation_matrix();
            let inertia = rot.matrix() * body.inertia_matrix() * rot.matrix().transpose();
            let w = m.angular_velocity;
            let moment = inertia * m.angular_acceleration + w.cross(&(inertia * w));
            let force = body.mass * (m.point_acceleration(&origin, &com) - g);
            let jac = frame_jacobian(model, q, &self.poses, b, &com);
            let wrench = Vector6::new(moment.x, moment.y, moment.z, force.x, force.y, force.z);
            for (c, t) in self.tau.iter_mut().enumerate() {
                *t += jac.column(c).dot(&wrench);
            }
        }
        for l in loads {
            let l = l.in_ground(&self.poses);
            let jac = frame_jacobian(model, q, &self.poses, l.body, &l.point);
            let wrench = Vector6::new(
                l.torque.x, l.torque.y, l.torque.z, l.force.x, l.force.y, l.force.z,
            );
            for (c, t) in self.tau.iter_mut().enumerate() {
                *t -= jac.column(c).dot(&wrench);
            }
        }
        Ok(&self.tau)
    }
}

/// Generalised forces in one call (see [`InverseDynamics::solve`]).
pub fn inverse_dynamics(
    model: &Model,
    q: &[f64],
    qd: &[f64],
    qdd: &[f64],
    loads: &[ExternalLoad],
) -> Result<Vec<f64>, DynamicsError> {
    let mut id = InverseDynamics::new(model);
    id.solve(model, q, qd, qdd, loads)?;
    Ok(id.tau)
}

/// The six-DOF joint between ground and the root body (the pelvis).
#[derive(Debug, Clone, PartialEq)]
pub struct RootJoint {
    /// Index of the joint in `Model::joints`.
    pub joint: usize,
    /// The root body (the pelvis).
    pub body: BodyId,
    /// Its six coordinates in transform-axis order (three rotations, three translations).
    pub coordinates: [CoordId; 6],
}

/// Finds the joint from ground that six distinct coordinates drive.
pub fn root_joint(model: &Model) -> Result<RootJoint, DynamicsError> {
    for (ji, j) in model.joints.iter().enumerate() {
        if j.parent_frame.body_id != 0 {
            continue;
        }
        if let JointKind::Custom { axes } = &j.kind {
            let ids: Vec<CoordId> = axes.iter().filter_map(|a| a.coord_id).collect();
            let mut uniq = ids.clone();
            uniq.sort_unstable();
            uniq.dedup();
            if ids.len() == 6 && uniq.len() == 6 {
                return Ok(RootJoint {
                    joint: ji,
                    body: j.child_frame.body_id,
                    coordinates: [ids[0], ids[1], ids[2], ids[3], ids[4], ids[5]],
                });
            }
        }
    }
    Err(DynamicsError::NoRootJoint)
}

/// The residual load on the root body: the generalised forces of its six
/// coordinates, and the same as one wrench in ground (force, and moment
/// about the root body's origin) that applied to the pelvis would balance
/// the motion.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Residuals {
    /// tau of the six root coordinates (N m for rotations, N for translations).
    pub generalised: [f64; 6],
    /// Residual force (N, ground).
    pub force: Vector3<f64>,
    /// Residual moment about `point` (N m, ground).
    pub moment: Vector3<f64>,
    /// Where `moment` is taken: the root body's origin (ground).
    pub point: Point3<f64>,
}

/// Residuals of a solve: `poses` and `tau` from [`InverseDynamics`].
///
/// A wrench W = [M; F] on the root body at its origin contributes J^T W to
/// the root coordinates' generalised forces, J the 6 x 6 block of its frame
/// Jacobian; so the wrench is J^-T tau_root.
pub fn residuals(
    model: &Model,
    root: &RootJoint,
    q: &[f64],
    poses: &Poses,
    tau: &[f64],
) -> Result<Residuals, DynamicsError> {
    let point = Point3::from(poses.body[root.body].translation.vector);
    let jac = frame_jacobian(model, q, poses, root.body, &point);
    let mut j6 = Matrix6::zeros();
    let mut t6 = Vector6::zeros();
    for (k, &c) in root.coordinates.iter().enumerate() {
        j6.set_column(k, &jac.column(c));
        t6[k] = tau[c];
    }
    let w = j6
        .transpose()
        .lu()
        .solve(&t6)
        .ok_or(DynamicsError::SingularRoot)?;
    Ok(Residuals {
        generalised: [t6[0], t6[1], t6[2], t6[3], t6[4], t6[5]],
        moment: Vector3::new(w[0], w[1], w[2]),
        force: Vector3::new(w[3], w[4], w[5]),
        point,
    })
}
