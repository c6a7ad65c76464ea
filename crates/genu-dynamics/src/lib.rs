//! Inverse dynamics of a `genu_model::Model` (docs/method.md section 4): body
//! velocities and accelerations from the coordinates ([`motion`]), the
//! generalised force of every coordinate under gravity and external loads at
//! the centre of pressure with free moment ([`inverse`]), the six pelvis
//! residuals, and the trial plumbing from OpenSim coordinate and
//! ExternalLoads files ([`trial`]).
//!
//! Sign convention: tau is the generalised force actuators must apply for the
//! given motion (OpenSim's InverseDynamicsTool output).
//!
//! Agreement with OpenSim 4.6 (tests/opensim_id.rs): on OpenSim's own
//! filtered q, u, udot and loads, every coordinate agrees to 1e-12 N m except
//! those the left knee's motion reaches. The Lenhart model's knee_l turns
//! about two axes by splines of knee_flex_l, and Simbody's angular
//! acceleration of the tibia there is not the time derivative of its own
//! angular velocity (it misses a term quadratic in the knee rate; genu's
//! matches OpenSim's own finite differences), which puts up to 0.5 N m into
//! the pelvis and left-leg coordinates. From the IK file with
//! [`Smoothing::OpenSim`] every joint moment is within 0.12 N m RMS of the
//! tool; with genu-io's Butterworth ([`Smoothing::Butterworth`]) the right
//! leg is within 0.71 N m RMS and the left hip 1.46 N m (the filters differ).

pub mod inverse;
pub mod motion;
pub mod trial;

use std::path::{Path, PathBuf};

pub use inverse::{
    inverse_dynamics, residuals, root_joint, ExternalLoad, InverseDynamics, LoadFrame, Residuals,
    RootJoint,
};
pub use motion::{body_motions, BodyMotion};
pub use trial::{
    bind_loads, kinematics_from_table, loads_at, BoundLoad, Kinematics, Smoothing,
    DEFAULT_CUTOFF_HZ,
};

/// Why inverse dynamics cannot be computed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DynamicsError {
    /// A coordinate vector has the wrong length.
    #[error("{what} has {found} entries, the model has {expected} coordinates")]
    Dimension {
        /// Which vector: "q", "qdot" or "qddot".
        what: &'static str,
        /// Number of model coordinates.
        expected: usize,
        /// Number of entries given.
        found: usize,
    },
    /// A coordinate value, rate or second rate is NaN or infinite.
    #[error("{what} of coordinate '{coordinate}' is not finite")]
    NonFinite {
        /// Which vector: "q", "qdot" or "qddot".
        what: &'static str,
        /// Name of the coordinate.
        coordinate: String,
    },
    /// An external load names a body index beyond the model's bodies.
    #[error("external load on body index {0}, which the model lacks")]
    UnknownBody(usize),
    /// No joint from ground is driven by six distinct coordinates, so there are no pelvis residuals.
    #[error("the model has no six-coordinate joint from ground (pelvis)")]
    NoRootJoint,
    /// The root joint's Jacobian cannot be inverted at this pose (gimbal lock).
    #[error("the root joint's Jacobian is singular (gimbal lock?)")]
    SingularRoot,
    /// A trial file (coordinates or ExternalLoads) is wrong or does not fit the model.
    #[error("{path}: {location}: {message}")]
    Trial {
        /// The file.
        path: PathBuf,
        /// Where in it (column, row, force).
        location: String,
        /// What is wrong.
        message: String,
    },
}

impl DynamicsError {
    pub(crate) fn trial(
        path: &Path,
        location: impl Into<String>,
        message: impl Into<String>,
    ) -> Self {
        DynamicsError::Trial {
            path: path.to_path_buf(),
            location: location.into(),
            message: message.into(),
        }
    }
}
