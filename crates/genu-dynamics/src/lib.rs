//! Inverse dynamics of a `genu_model::Model` (METHOD section 4): body
//! velocities and accelerations from the coordinates ([`motion`]), the
//! generalised force of every coordinate under gravity and external loads at
//! the centre of pressure with free moment ([`inverse`]), the six pelvis
//! residuals, and the trial plumbing from OpenSim coordinate and
//! ExternalLoads files ([`trial`]).
//!
//! Sign convention: tau is the generalised force actuators must apply for the
//! given motion (OpenSim's InverseDynamicsTool output).

pub mod inverse;
pub mod motion;
pub mod trial;

use std::path::{Path, PathBuf};

pub use inverse::{inverse_dynamics, residuals, root_joint, ExternalLoad, InverseDynamics, Residuals, RootJoint};
pub use motion::{body_motions, BodyMotion};
pub use trial::{bind_loads, kinematics_from_table, loads_at, BoundLoad, Kinematics, Smoothing, DEFAULT_CUTOFF_HZ};

/// Why inverse dynamics cannot be computed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DynamicsError {
    #[error("{what} has {found} entries, the model has {expected} coordinates")]
    Dimension { what: &'static str, expected: usize, found: usize },
    #[error("{what} of coordinate '{coordinate}' is not finite")]
    NonFinite { what: &'static str, coordinate: String },
    #[error("external load on body index {0}, which the model lacks")]
    UnknownBody(usize),
    #[error("the model has no six-coordinate joint from ground (pelvis)")]
    NoRootJoint,
    #[error("the root joint's Jacobian is singular (gimbal lock?)")]
    SingularRoot,
    #[error("{path}: {location}: {message}")]
    Trial { path: PathBuf, location: String, message: String },
}

impl DynamicsError {
    pub(crate) fn trial(path: &Path, location: impl Into<String>, message: impl Into<String>) -> Self {
        DynamicsError::Trial { path: path.to_path_buf(), location: location.into(), message: message.into() }
    }
}
