//! Sample plans on the unit cube, row by row, so that any row can be
//! computed alone: a shard of a study, on any machine, computes its rows and
//! gets the same values as the whole study would.
//!
//! - Saltelli: from a scrambled Sobol sequence of 2k dimensions, base point j
//!   gives the rows A_j (its first k coordinates), B_j (the next k) and AB_j^i
//!   (A_j with coordinate i taken from B_j), i = 1..k: N (k + 2) rows, for
//!   Sobol first-order and total indices.
//! - Latin hypercube: each dimension's N strata visited once, in an order
//!   drawn from the seed; for PRCC and for bands.

use std::ops::Range;

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::SensitivityError;

/// Longest Sobol sequence the generator provides (points).
pub const MAX_SOBOL_POINTS: usize = 1 << 16;
/// Most dimensions the generator provides (a Saltelli plan uses 2 per parameter).
pub const MAX_SOBOL_DIMENSIONS: usize = 256;

/// What a row of a Saltelli plan is.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Role {
    /// Row A_j.
    A(usize),
    /// Row B_j.
    B(usize),
    /// Row AB_j^i: A_j with parameter i from B_j (base point, parameter).
    AB(usize, usize),
    /// A Latin hypercube sample.
    Sample(usize),
}

#[derive(Clone, Debug, PartialEq)]
enum Design {
    Saltelli {
        base: usize,
    },
    LatinHypercube {
        order: Vec<Vec<u32>>,
        jitter: Vec<Vec<f64>>,
    },
}

/// A sample plan: its design, dimensions and seed.
#[derive(Clone, Debug, PartialEq)]
pub struct SamplePlan {
    design: Design,
    dims: usize,
    seed: u32,
}

impl SamplePlan {
    /// A Saltelli plan of `base` base points over `dims` parameters.
    pub fn saltelli(base: usize, dims: usize, seed: u32) -> Result<Self, SensitivityError> {
        let bad = |message: String| SensitivityError::Plan { message };
        if !(2..=MAX_SOBOL_POINTS).contains(&base) {
            return Err(bad(format!(
                "a Saltelli plan needs 2 to {MAX_SOBOL_POINTS} base points, not {base}"
            )));
        }
        if dims == 0 || 2 * dims > MAX_SOBOL_DIMENSIONS {
            return Err(bad(format!(
                "a Saltelli plan takes 1 to {} parameters, not {dims}",
                MAX_SOBOL_DIMENSIONS / 2
            )));
        }
        Ok(Self {
            design: Design::Saltelli { base },
            dims,
            seed,
        })
    }

    /// A Latin hypercube of `samples` rows over `dims` parameters.
    pub fn latin_hypercube(
        samples: usize,
        dims: usize,
        seed: u32,
    ) -> Result<Self, SensitivityError> {
        if samples < 2 || samples > u32::MAX as usize || dims == 0 {
            return Err(SensitivityError::Plan {
                message: format!(
                    "a Latin hypercube needs at least 2 samples and 1 parameter, not {samples} and {dims}"
                ),
            });
        }
        let mut rng = ChaCha8Rng::seed_from_u64(u64::from(seed));
        let mut order = Vec::with_capacity(dims);
        let mut jitter = Vec::with_capacity(dims);
        for _ in 0..dims {
            // Fisher-Yates: a uniform permutation of the strata.
            let mut p: Vec<u32> = (0..samples as u32).collect();
            for i in (1..samples).rev() {
                p.swap(i, rng.random_range(0..=i));
            }
            order.push(p);
            jitter.push((0..samples).map(|_| rng.random::<f64>()).collect());
        }
        Ok(Self {
            design: Design::LatinHypercube { order, jitter },
            dims,
            seed,
        })
    }

    /// The number of parameters.
    pub fn dims(&self) -> usize {
        self.dims
    }

    /// The seed.
    pub fn seed(&self) -> u32 {
        self.seed
    }

    /// The number of rows (model runs) of the plan.
    pub fn rows(&self) -> usize {
        match &self.design {
            Design::Saltelli { base } => base * (self.dims + 2),
            Design::LatinHypercube { order, .. } => order[0].len(),
        }
    }

    /// The base points of a Saltelli plan, the samples of a Latin hypercube.
    pub fn base(&self) -> usize {
        match &self.design {
            Design::Saltelli { base } => *base,
            Design::LatinHypercube { order, .. } => order[0].len(),
        }
    }

    /// True for a Saltelli plan (Sobol indices can be estimated).
    pub fn is_saltelli(&self) -> bool {
        matches!(self.design, Design::Saltelli { .. })
    }

    /// What row `row` is.
    pub fn role(&self, row: usize) -> Role {
        match self.design {
            Design::Saltelli { .. } => {
                let (j, m) = (row / (self.dims + 2), row % (self.dims + 2));
                match m {
                    0 => Role::A(j),
                    1 => Role::B(j),
                    i => Role::AB(j, i - 2),
                }
            }
            Design::LatinHypercube { .. } => Role::Sample(row),
        }
    }

    /// The row of a role (inverse of [`SamplePlan::role`]).
    pub fn row_of(&self, role: Role) -> usize {
        let w = self.dims + 2;
        match role {
            Role::A(j) => j * w,
            Role::B(j) => j * w + 1,
            Role::AB(j, i) => j * w + 2 + i,
            Role::Sample(j) => j,
        }
    }

    /// The rows that are independent draws of the parameters (A rows of a
    /// Saltelli plan, every row of a Latin hypercube): what bands summarise.
    pub fn draws(&self) -> Vec<usize> {
        match self.design {
            Design::Saltelli { base } => (0..base).map(|j| self.row_of(Role::A(j))).collect(),
            Design::LatinHypercube { .. } => (0..self.rows()).collect(),
        }
    }

    /// Row `row` as a point of the open unit cube (one coordinate per
    /// parameter).
    pub fn point(&self, row: usize) -> Vec<f64> {
        match &self.design {
            Design::Saltelli { .. } => {
                let sobol = |j: usize, d: usize| {
                    // The generator's values are multiples of 2^-24 in [0, 1):
                    // the half-step shift keeps them off 0, where a normal's
                    // quantile is infinite.
                    f64::from(sobol_burley::sample(j as u32, d as u32, self.seed)) + 2f64.powi(-25)
                };
                let k = self.dims;
                match self.role(row) {
                    Role::A(j) => (0..k).map(|d| sobol(j, d)).collect(),
                    Role::B(j) => (0..k).map(|d| sobol(j, k + d)).collect(),
                    Role::AB(j, i) => (0..k)
                        .map(|d| if d == i { sobol(j, k + d) } else { sobol(j, d) })
                        .collect(),
                    Role::Sample(_) => unreachable!("a Saltelli plan has no such row"),
                }
            }
            Design::LatinHypercube { order, jitter } => {
                let n = order[0].len() as f64;
                (0..self.dims)
                    .map(|d| {
                        // Jitter in [0, 1) kept off the stratum's lower edge
                        // for the same reason as above.
                        let u = jitter[d][row].max(f64::EPSILON);
                        (f64::from(order[d][row]) + u) / n
                    })
                    .collect()
            }
        }
    }

    /// The rows of shard `k` of `n` (1-based), contiguous and as even as the
    /// row count allows; the shards of 1..=n cover the plan once.
    pub fn shard(&self, k: usize, n: usize) -> Result<Range<usize>, SensitivityError> {
        if n == 0 || k == 0 || k > n {
            return Err(SensitivityError::Plan {
                message: format!("shard {k}/{n}: K must be 1 to N and N at least 1"),
            });
        }
        let r = self.rows();
        Ok((k - 1) * r / n..k * r / n)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn saltelli_rows_mix_a_and_b_one_column_at_a_time() {
        let p = SamplePlan::saltelli(8, 3, 7).unwrap();
        assert_eq!(p.rows(), 40);
        let (a, b) = (p.point(p.row_of(Role::A(5))), p.point(p.row_of(Role::B(5))));
        assert_ne!(a, b);
        for i in 0..3 {
            let ab = p.point(p.row_of(Role::AB(5, i)));
            for d in 0..3 {
                assert_eq!(ab[d], if d == i { b[d] } else { a[d] });
            }
        }
        for r in 0..p.rows() {
            assert_eq!(p.row_of(p.role(r)), r);
            assert!(p.point(r).iter().all(|&u| u > 0.0 && u < 1.0));
        }
    }

    #[test]
    fn latin_hypercube_visits_every_stratum_once_and_repeats_with_its_seed() {
        let p = SamplePlan::latin_hypercube(50, 4, 3).unwrap();
        for d in 0..4 {
            let mut strata: Vec<usize> = (0..50).map(|r| (p.point(r)[d] * 50.0) as usize).collect();
            strata.sort_unstable();
            assert_eq!(strata, (0..50).collect::<Vec<_>>());
        }
        assert_eq!(p, SamplePlan::latin_hypercube(50, 4, 3).unwrap());
        assert_ne!(
            p.point(0),
            SamplePlan::latin_hypercube(50, 4, 4).unwrap().point(0)
        );
    }

    #[test]
    fn shards_cover_the_plan_once() {
        let p = SamplePlan::saltelli(13, 5, 0).unwrap();
        for n in [1, 2, 3, 4, 7, 91, 100] {
            let mut next = 0;
            for k in 1..=n {
                let s = p.shard(k, n).unwrap();
                assert_eq!(s.start, next);
                next = s.end;
            }
            assert_eq!(next, p.rows());
        }
        assert!(p.shard(0, 4).is_err() && p.shard(5, 4).is_err());
    }
}
