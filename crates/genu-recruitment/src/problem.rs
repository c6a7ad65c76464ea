//! The recruitment problem and its validation.

use nalgebra::{DMatrix, DVector};

/// Why a problem or a request cannot be solved at all (as opposed to a solver
/// outcome such as overload, which is a [`crate::Status`]).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RecruitError {
    /// An input's size does not match C (m rows, n muscles).
    #[error("{what} has {found} {unit}, expected {expected}")]
    Dimension {
        /// Which input ("D", "r", "strength", "volume").
        what: &'static str,
        /// What is counted ("rows", "entries").
        unit: &'static str,
        /// Size C implies.
        expected: usize,
        /// Size given.
        found: usize,
    },
    /// A strength N_i is not finite and positive.
    #[error("muscle {index}: strength {value} N must be finite and positive")]
    Strength {
        /// Muscle index.
        index: usize,
        /// The strength (N).
        value: f64,
    },
    /// A volume weight V_i is not finite and positive.
    #[error("muscle {index}: volume {value} must be finite and positive")]
    Volume {
        /// Muscle index.
        index: usize,
        /// The weight.
        value: f64,
    },
    /// The power p is outside 2..=5.
    #[error("power {0} is outside 2..=5")]
    Power(f64),
    /// C, D or r holds a NaN or infinite entry.
    #[error("non-finite entry in {what} at row {row}, column {col}")]
    NonFinite {
        /// Which matrix or vector.
        what: &'static str,
        /// Row of the entry.
        row: usize,
        /// Column of the entry (0 for r).
        col: usize,
    },
    /// Clarabel could not set the problem up, with its message.
    #[error("Clarabel refused the problem: {0}")]
    Clarabel(String),
    /// A solver option out of its range, by field name.
    #[error("option {field} = {value}: {message}")]
    Option {
        /// The option's field name.
        field: &'static str,
        /// Its value as given.
        value: String,
        /// What the value must be.
        message: &'static str,
    },
}

/// The powers of the criterion a problem may have.
pub const POWERS: std::ops::RangeInclusive<f64> = 2.0..=5.0;

/// A tolerance must be finite and positive and an iteration limit at
/// least 1: the error names the field otherwise.
pub(crate) fn check_limits(
    tol: (&'static str, f64),
    max_iter: (&'static str, usize),
) -> Result<(), RecruitError> {
    if !(tol.1.is_finite() && tol.1 > 0.0) {
        return Err(RecruitError::Option {
            field: tol.0,
            value: tol.1.to_string(),
            message: "must be finite and positive",
        });
    }
    if max_iter.1 == 0 {
        return Err(RecruitError::Option {
            field: max_iter.0,
            value: "0".into(),
            message: "must be at least 1",
        });
    }
    Ok(())
}

/// min sum_i V_i (f_i / N_i)^p  s.t.  C f + D w = r,  0 <= f_i <= N_i.
///
/// `w` are the free variables (joint reactions, pelvis residuals): unbounded
/// and not in the cost. Fields are public so that a caller can refill `c`,
/// `r` (and the rest) frame after frame without reallocating; every solve
/// validates them again.
#[derive(Debug, Clone, PartialEq)]
pub struct Problem {
    /// m x n: moment arms (or unit force directions) of the n muscles in the m equations.
    pub c: DMatrix<f64>,
    /// m x k: columns of the free variables.
    pub d: DMatrix<f64>,
    /// m: generalised forces to balance.
    pub r: DVector<f64>,
    /// n: strengths N_i > 0 (N).
    pub strength: DVector<f64>,
    /// n: volume weights V_i > 0.
    pub volume: DVector<f64>,
    /// The polynomial power p, 2 <= p <= 5 (3 by default).
    pub power: f64,
}

/// The default polynomial power of the criterion.
pub const DEFAULT_POWER: f64 = 3.0;

impl Problem {
    /// A validated problem with power 3. `d` may have zero columns.
    pub fn new(
        c: DMatrix<f64>,
        d: DMatrix<f64>,
        r: DVector<f64>,
        strength: DVector<f64>,
        volume: DVector<f64>,
    ) -> Result<Self, RecruitError> {
        let p = Problem {
            c,
            d,
            r,
            strength,
            volume,
            power: DEFAULT_POWER,
        };
        p.validate()?;
        Ok(p)
    }

    /// The same problem with another power.
    pub fn with_power(mut self, power: f64) -> Result<Self, RecruitError> {
        self.power = power;
        self.validate()?;
        Ok(self)
    }

    /// Number of muscles n.
    pub fn muscles(&self) -> usize {
        self.c.ncols()
    }

    /// Number of equations m.
    pub fn equations(&self) -> usize {
        self.c.nrows()
    }

    /// Number of free variables k.
    pub fn free(&self) -> usize {
        self.d.ncols()
    }

    /// Checks shapes, signs and finiteness (O(m (n + k)), cheap next to a solve).
    pub fn validate(&self) -> Result<(), RecruitError> {
        let m = self.c.nrows();
        let n = self.c.ncols();
        let dim = |what, unit, expected, found| {
            if expected == found {
                Ok(())
            } else {
                Err(RecruitError::Dimension {
                    what,
                    unit,
                    expected,
                    found,
                })
            }
        };
        dim("D", "rows", m, self.d.nrows())?;
        dim("r", "entries", m, self.r.len())?;
        dim("strength", "entries", n, self.strength.len())?;
        dim("volume", "entries", n, self.volume.len())?;
        if !POWERS.contains(&self.power) {
            return Err(RecruitError::Power(self.power));
        }
        for (i, &s) in self.strength.iter().enumerate() {
            if !(s.is_finite() && s > 0.0) {
                return Err(RecruitError::Strength { index: i, value: s });
            }
        }
        for (i, &v) in self.volume.iter().enumerate() {
            if !(v.is_finite() && v > 0.0) {
                return Err(RecruitError::Volume { index: i, value: v });
            }
        }
        finite("C", &self.c)?;
        finite("D", &self.d)?;
        for (row, x) in self.r.iter().enumerate() {
            if !x.is_finite() {
                return Err(RecruitError::NonFinite {
                    what: "r",
                    row,
                    col: 0,
                });
            }
        }
        Ok(())
    }

    /// The median of the volumes V_i (the upper one for an even count; 1
    /// without muscles): the solvers' unit of cost. Unlike the largest volume
    /// it does not follow the few reserve actuators, whose volumes
    /// genu-muscle makes 1e10 times a muscle's and more. By counting, O(n^2)
    /// but without allocation (the fast solver must not allocate), which is
    /// little next to a solve's O(n m^2).
    pub(crate) fn median_volume(&self) -> f64 {
        let v = self.volume.as_slice();
        let half = v.len() / 2;
        v.iter()
            .copied()
            .find(|&x| {
                let below = v.iter().filter(|&&y| y < x).count();
                let equal = v.iter().filter(|&&y| y == x).count();
                below <= half && half < below + equal
            })
            .unwrap_or(1.0)
    }

    /// The criterion sum V_i (f_i/N_i)^p at the given forces.
    pub fn objective(&self, forces: &[f64]) -> f64 {
        forces
            .iter()
            .zip(self.strength.iter().zip(self.volume.iter()))
            .map(|(&f, (&s, &v))| v * pow((f / s).max(0.0), self.power))
            .sum()
    }
}

/// x^p with the integer powers of the criterion done by multiplication
/// (powf is several times slower and this sits in every solve).
#[inline]
pub(crate) fn pow(x: f64, p: f64) -> f64 {
    if p == p.trunc() && (0.0..=8.0).contains(&p) {
        x.powi(p as i32)
    } else {
        x.powf(p)
    }
}

fn finite(what: &'static str, a: &DMatrix<f64>) -> Result<(), RecruitError> {
    // The common case in one pass; locate the entry only on failure.
    if a.as_slice().iter().all(|x| x.is_finite()) {
        return Ok(());
    }
    for col in 0..a.ncols() {
        for row in 0..a.nrows() {
            if !a[(row, col)].is_finite() {
                return Err(RecruitError::NonFinite { what, row, col });
            }
        }
    }
    Ok(())
}
