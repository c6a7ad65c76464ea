//! Muscle strength with a rigid tendon (docs/method.md section 7):
//!
//!   N = F_max f_L(l~) f_V(v~) cos(alpha)
//!
//! and the passive fibre force F_max f_PE(l~) cos(alpha) along the tendon.
//!
//! Fibre kinematics. With a rigid tendon the fibre spans what the tendon
//! leaves of the muscle-tendon length, x = l_MT - l_TS, measured along the
//! tendon. Pennation follows the constant-thickness model (OpenSim's
//! Millard and Thelen muscles): the fibre's height h = l_opt sin(alpha_opt)
//! stays constant, so l_M = sqrt(x^2 + h^2), cos(alpha) = x / l_M, and the
//! fibre velocity is v_M = cos(alpha) v_MT. Normalised: l~ = l_M / l_opt,
//! v~ = v_M / (v_max l_opt), lengthening positive.
//!
//! Curves. Simpler than Millard's quintic Bezier curves, and documented here:
//! - active force-length: the Gaussian of Thelen (2003),
//!   f_L = exp(-(l~ - 1)^2 / gamma), gamma = 0.45;
//! - passive force-length: Thelen (2003),
//!   f_PE = (exp(k_PE (l~ - 1) / eps0) - 1) / (exp(k_PE) - 1) for l~ > 1,
//!   else 0, with k_PE = 4, eps0 = 0.6 (f_PE = 1 at 60 % strain);
//! - force-velocity: Hill's hyperbola while shortening,
//!   f_V = (1 + v~) / (1 - v~ / A), A = 0.25, zero at and beyond v~ = -1;
//!   while lengthening f_V = (1 + s F_ecc v~) / (1 + s v~), rising to the
//!   eccentric plateau F_ecc = 1.8 with s = (1 + 1/A) / (F_ecc - 1), which
//!   makes the slope continuous at v~ = 0.
//!
//! Millard 2012. [`StrengthModel::Millard2012`] takes the default curves of
//! OpenSim's Millard2012EquilibriumMuscle instead ([`crate::millard`]), as
//! the muscle computes them with a rigid tendon: the fibre clamped at its
//! minimum length (max(l0 l_opt, h / sin(alpha_max))) carries nothing, and
//! the fibre damping beta v~ F_max (OpenSim's default beta = 0.1) is part of
//! the passive force, which may then be negative while the fibre shortens;
//! OpenSim keeps the total fibre force at or above zero (genu_fdk applies
//! that to the held forces).
//!
//! Volume. V = F_max l_opt / sigma with the specific tension
//! sigma = 27 N/cm^2 ([`SPECIFIC_TENSION`]): PCSA (F_max / sigma) times the
//! optimal fibre length, in m^3.

use std::sync::OnceLock;

use genu_model::Muscle;

use crate::millard::{Millard2012, MillardCurves};

/// Specific tension sigma (Pa): 27 N/cm^2.
pub const SPECIFIC_TENSION: f64 = 27.0e4;
/// Width parameter gamma of the Gaussian active force-length curve.
pub const FORCE_LENGTH_GAMMA: f64 = 0.45;
/// Shape k_PE of the passive force-length curve.
pub const PASSIVE_SHAPE: f64 = 4.0;
/// Fibre strain eps0 at which the passive force reaches F_max.
pub const PASSIVE_STRAIN_AT_ONE: f64 = 0.6;
/// Hill's curvature A of the concentric force-velocity branch.
pub const HILL_CURVATURE: f64 = 0.25;
/// Eccentric plateau of the force-velocity curve (multiples of F_max).
pub const ECCENTRIC_PLATEAU: f64 = 1.8;
/// Strength never drops below this fraction of F_max, so that the
/// recruitment criterion stays defined for a muscle shortening at its
/// maximum velocity or folded past its tendon slack length (it then costs
/// so much per newton that it carries practically nothing).
pub const MIN_STRENGTH_FRACTION: f64 = 1e-6;

/// The volume weight V = F_max l_opt / sigma (m^3).
pub fn volume(m: &Muscle) -> f64 {
    m.max_isometric_force * m.optimal_fiber_length / SPECIFIC_TENSION
}

/// Active force-length multiplier f_L(l~).
pub fn active_force_length(l_norm: f64) -> f64 {
    (-(l_norm - 1.0).powi(2) / FORCE_LENGTH_GAMMA).exp()
}

/// Passive force-length multiplier f_PE(l~).
pub fn passive_force_length(l_norm: f64) -> f64 {
    if l_norm <= 1.0 {
        return 0.0;
    }
    ((PASSIVE_SHAPE * (l_norm - 1.0) / PASSIVE_STRAIN_AT_ONE).exp() - 1.0)
        / (PASSIVE_SHAPE.exp() - 1.0)
}

/// Force-velocity multiplier f_V(v~), v~ in maximum contraction velocities,
/// lengthening positive.
pub fn force_velocity(v_norm: f64) -> f64 {
    if v_norm <= -1.0 {
        0.0
    } else if v_norm <= 0.0 {
        (1.0 + v_norm) / (1.0 - v_norm / HILL_CURVATURE)
    } else {
        let s = (1.0 + 1.0 / HILL_CURVATURE) / (ECCENTRIC_PLATEAU - 1.0);
        (1.0 + s * ECCENTRIC_PLATEAU * v_norm) / (1.0 + s * v_norm)
    }
}

/// The fibre of a rigid-tendon muscle at a muscle-tendon length and velocity.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Fibre {
    /// Fibre length l_M (m); the fibre height when the path is shorter than the tendon.
    pub length: f64,
    /// Fibre velocity v_M (m/s, lengthening positive).
    pub velocity: f64,
    /// cos(alpha); 0 when the path is no longer than the tendon slack length.
    pub cos_pennation: f64,
    /// Normalised fibre length l_M / l_opt.
    pub norm_length: f64,
    /// Normalised fibre velocity v_M / (v_max l_opt).
    pub norm_velocity: f64,
}

/// Fibre kinematics from the muscle-tendon length `l_mt` (m) and velocity `v_mt` (m/s).
pub fn rigid_tendon_fibre(m: &Muscle, l_mt: f64, v_mt: f64) -> Fibre {
    let h = m.optimal_fiber_length * m.pennation_angle_at_optimal.sin();
    let x = (l_mt - m.tendon_slack_length).max(0.0);
    let length = x.hypot(h);
    let cos_pennation = if length > 0.0 { x / length } else { 0.0 };
    let velocity = cos_pennation * v_mt;
    Fibre {
        length,
        velocity,
        cos_pennation,
        norm_length: length / m.optimal_fiber_length,
        norm_velocity: velocity / (m.max_contraction_velocity * m.optimal_fiber_length),
    }
}

/// What a muscle can do at one instant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Strength {
    /// N_i (N, along the tendon): the force at full activation less the passive part.
    pub strength: f64,
    /// Passive fibre force along the tendon (N), carried whatever the activation.
    pub passive: f64,
    /// The fibre's length, velocity and pennation.
    pub fibre: Fibre,
}

/// How strength is modelled.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum StrengthModel {
    /// N = F_max f_L f_V cos(alpha), with the passive force: the curves above.
    #[default]
    ForceLengthVelocity,
    /// N = F_max f_L f_V cos(alpha) with the default curves of OpenSim's
    /// Millard2012EquilibriumMuscle, damped, rigid tendon ([`crate::millard`]);
    /// passive F_max (f_PE + beta v~) cos(alpha).
    Millard2012,
    /// N = F_max, no passive force: the comparison with OpenSim's static
    /// optimisation with muscle physiology off.
    MaxIsometric,
}

/// Strength and passive force of `m` at muscle-tendon length `l_mt` and velocity `v_mt`.
pub fn strength(m: &Muscle, model: StrengthModel, l_mt: f64, v_mt: f64) -> Strength {
    let fibre = rigid_tendon_fibre(m, l_mt, v_mt);
    let f_max = m.max_isometric_force;
    match model {
        StrengthModel::MaxIsometric => Strength {
            strength: f_max,
            passive: 0.0,
            fibre,
        },
        StrengthModel::Millard2012 => millard_strength(m, fibre),
        StrengthModel::ForceLengthVelocity => {
            let active = f_max
                * active_force_length(fibre.norm_length)
                * force_velocity(fibre.norm_velocity)
                * fibre.cos_pennation;
            Strength {
                strength: active.max(MIN_STRENGTH_FRACTION * f_max),
                passive: f_max * passive_force_length(fibre.norm_length) * fibre.cos_pennation,
                fibre,
            }
        }
    }
}

/// OpenSim's default Millard2012EquilibriumMuscle curves as its damped
/// muscle uses them, built once.
fn default_millard() -> &'static (Millard2012, MillardCurves) {
    static CURVES: OnceLock<(Millard2012, MillardCurves)> = OnceLock::new();
    CURVES.get_or_init(|| {
        let p = Millard2012::default().damped_muscle();
        (p, p.curves())
    })
}

fn millard_strength(m: &Muscle, fibre: Fibre) -> Strength {
    let (p, curves) = default_millard();
    let f_max = m.max_isometric_force;
    let floor = MIN_STRENGTH_FRACTION * f_max;
    // OpenSim's minimum fibre length: the active curve's start, or where the
    // pennation reaches its maximum.
    let h = m.optimal_fiber_length * m.pennation_angle_at_optimal.sin();
    let pennation_min = if m.pennation_angle_at_optimal > f64::EPSILON {
        h / p.maximum_pennation_angle.sin()
    } else {
        0.01 * m.optimal_fiber_length
    };
    let l_min = (p.min_norm_active_fiber_length * m.optimal_fiber_length).max(pennation_min);
    // At (or below) it the fibre is clamped: OpenSim sets its velocity to
    // zero and its force to nothing (the tendon, shorter than its slack
    // length, buckles).
    if fibre.length <= l_min {
        return Strength {
            strength: floor,
            passive: 0.0,
            fibre,
        };
    }
    let f_l = curves.active_force_length(fibre.norm_length).0;
    let f_v = curves.force_velocity(fibre.norm_velocity).0;
    let f_pe = curves.passive_force_length(fibre.norm_length).0;
    Strength {
        strength: (f_max * f_l * f_v * fibre.cos_pennation).max(floor),
        passive: f_max * (f_pe + p.fiber_damping * fibre.norm_velocity) * fibre.cos_pennation,
        fibre,
    }
}
