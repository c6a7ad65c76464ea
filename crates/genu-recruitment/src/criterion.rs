//! Which criterion a caller's problems carry: genu's volume-weighted
//! polynomial or OpenSim-JAM COMAK's volume-weighted squared activations,
//! and how a reserve actuator (a signed, unbounded coordinate actuator) is
//! priced in either.

use crate::problem::{RecruitError, DEFAULT_POWER, POWERS};

/// The recruitment criterion, in the weights V_i and power p of a
/// [`crate::Problem`] and the weight of a reserve actuator.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Criterion {
    /// sum_i V_i (f_i / N_i)^p with V_i the muscle's volume (genu's
    /// default, p = 3: docs/method.md section 7); a reserve weighs as the
    /// median muscle.
    VolumeWeighted {
        /// The power p, within [`POWERS`].
        power: f64,
    },
    /// COMAK's: sum_i (V_i / V_max) a_i^2 + sum_r a_r^2, the muscles'
    /// volumes (F_max l_opt over a specific tension) normalised by the
    /// largest, a reserve's activation its generalised force over its
    /// optimal force with weight 1 (its settings' activation exponent 2
    /// and cost function weights 1).
    Comak,
}

impl Default for Criterion {
    fn default() -> Self {
        Criterion::VolumeWeighted {
            power: DEFAULT_POWER,
        }
    }
}

impl Criterion {
    /// The power p.
    pub fn power(&self) -> f64 {
        match self {
            Criterion::VolumeWeighted { power } => *power,
            Criterion::Comak => 2.0,
        }
    }

    /// The reserves' weight on the scale of the muscles' weights (their
    /// volumes, m^3): the median muscle's (genu), or the largest muscle's,
    /// whose normalised volume is 1 (COMAK).
    pub fn reserve_weight(&self, muscle_weights: &[f64]) -> f64 {
        let mut sorted = muscle_weights.to_vec();
        sorted.sort_by(f64::total_cmp);
        let pick = match self {
            Criterion::VolumeWeighted { .. } => sorted.get(sorted.len() / 2),
            Criterion::Comak => sorted.last(),
        };
        pick.copied().unwrap_or(1.0)
    }

    /// Checks the power (within [`POWERS`]).
    pub fn validate(&self) -> Result<(), RecruitError> {
        let p = self.power();
        if POWERS.contains(&p) {
            Ok(())
        } else {
            Err(RecruitError::Power(p))
        }
    }
}

/// A reserve actuator of optimal force F and weight V as a pair of bounded
/// columns (+e and -e) of a problem: returns their strength S and weight
/// V (S / F)^p, which price a generalised force g as V |g / F|^p exactly as
/// long as it stays below S. `reach` bounds what the reserve could have to
/// carry in its equation (|r_j| plus sum_i |C_ji| N_i: the equation fixes
/// the reserve to r_j less the muscles'), so neither column reaches S and at
/// the optimum at most one of the pair carries force.
pub fn reserve_columns(optimal_force: f64, weight: f64, reach: f64, power: f64) -> (f64, f64) {
    let s = optimal_force + reach;
    (s, weight * (s / optimal_force).powf(power))
}
