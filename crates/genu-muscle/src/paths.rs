//! Muscle moment arms, lengths and strengths of a pose from the model's
//! paths (genu-kinematics), in the shapes [`crate::FrameInput`] takes.

use genu_kinematics::path::{ModelPaths, PathKind};
use genu_model::Model;
use nalgebra::DMatrix;

use crate::strength::{strength, StrengthModel};

/// Per-pose muscle quantities, model order.
#[derive(Debug, Clone, PartialEq)]
pub struct MuscleState {
    /// R (model coordinates x muscles), -dl/dq.
    pub moment_arms: DMatrix<f64>,
    /// Muscle-tendon lengths (m).
    pub lengths: Vec<f64>,
    /// Muscle-tendon velocities (m/s), dl/dt = -sum_c R_ci qdot_c.
    pub velocities: Vec<f64>,
    /// Strength N_i per muscle (N, along the tendon).
    pub strength: Vec<f64>,
    /// Passive fibre force per muscle (N, along the tendon).
    pub passive: Vec<f64>,
}

/// Reads the muscles' moment arms and lengths from `paths` (evaluated with
/// moment arms at the pose of `qd`'s frame) and computes strengths.
pub fn muscle_state(
    model: &Model,
    paths: &ModelPaths,
    qd: &[f64],
    strength_model: StrengthModel,
) -> MuscleState {
    let (nc, nm) = (model.coordinates.len(), model.muscles.len());
    let mut out = MuscleState {
        moment_arms: DMatrix::zeros(nc, nm),
        lengths: vec![0.0; nm],
        velocities: vec![0.0; nm],
        strength: vec![0.0; nm],
        passive: vec![0.0; nm],
    };
    for (k, &(kind, i)) in paths.kinds.iter().enumerate() {
        if kind != PathKind::Muscle {
            continue;
        }
        out.lengths[i] = paths.lengths[k];
        let mut v = 0.0;
        for (c, &rate) in qd.iter().enumerate().take(nc) {
            let r = paths.moment_arm(k, c);
            out.moment_arms[(c, i)] = r;
            v -= r * rate;
        }
        out.velocities[i] = v;
        let s = strength(&model.muscles[i], strength_model, out.lengths[i], v);
        out.strength[i] = s.strength;
        out.passive[i] = s.passive;
    }
    out
}
