//! Which criterion a caller's problems carry: genu's volume-weighted
//! polynomial or COMAK's sum of squared activations, and how a reserve
//! actuator (a signed, unbounded coordinate actuator) is priced in either.

use crate::problem::{RecruitError, DEFAULT_POWER, POWERS};

/// The recruitment criterion, in the weights V_i and power p of a [`crate::Problem`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Criterion {
    /// sum_i V_i (f_i / N_i)^p with V_i the muscle's volume (genu's
    /// default, p = 3: docs/method.md section 7).
    VolumeWeighted {
        /// The power p, within [`POWERS`].
        power: f64,
    },
    /// OpenSim-JAM COMAK's: sum_i a_i^2 over the muscles and the reserve
    /// actuators alike, every weight 1 (its settings' activation exponent
    /// 2, no muscle weights), a reserve's activation its generalised force
    /// over its optimal force.
    SquaredActivation,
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
            Criterion::SquaredActivation => 2.0,
        }
    }

    /// A muscle's weight V_i from its volume (m^3).
    pub fn weight(&self, volume: f64) -> f64 {
        match self {
            Criterion::VolumeWeighted { .. } => volume,
            Criterion::SquaredActivation => 1.0,
        }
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
