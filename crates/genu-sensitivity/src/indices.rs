//! Global sensitivity indices from a plan's outputs.
//!
//! Sobol indices (Saltelli et al. 2010, Comput Phys Commun 181:259): with V
//! the variance of the outputs of rows A and B,
//! - first order S_i = mean_j[ f(B_j) (f(AB_j^i) - f(A_j)) ] / V,
//! - total S_Ti = mean_j[ (f(A_j) - f(AB_j^i))^2 ] / (2 V) (Jansen 1999).
//!
//! PRCC (partial rank correlation, Marino et al. 2008, J Theor Biol 254:178):
//! the correlation of the ranks of parameter i and of the output once the
//! ranks of the other parameters are regressed out of both, read off the
//! inverse of the rank correlation matrix.

use nalgebra::DMatrix;

use crate::plan::{Role, SamplePlan};
use crate::SensitivityError;

/// Sobol indices of one output, per parameter in plan order.
#[derive(Clone, Debug, PartialEq)]
pub struct SobolIndices {
    /// First-order indices S_i.
    pub first: Vec<f64>,
    /// Total indices S_Ti.
    pub total: Vec<f64>,
    /// Variance of the output over rows A and B (output unit squared).
    pub variance: f64,
    /// The base points the estimates are over: those whose every row has
    /// an output.
    pub base_points: usize,
}

/// Sobol indices of the output `y` (one value per row of `plan`, row order).
/// A constant output has no variance to apportion: every index is then 0.
/// A non-finite output marks a run that failed: the base points with one
/// among their rows (A, B and the AB rows) are left out, which keeps the
/// estimators' pairs intact; fewer than two left is an error.
pub fn sobol_indices(plan: &SamplePlan, y: &[f64]) -> Result<SobolIndices, SensitivityError> {
    if !plan.is_saltelli() {
        return Err(SensitivityError::Plan {
            message: "Sobol indices need a Saltelli plan (a Latin hypercube gives PRCC)".into(),
        });
    }
    check_outputs(plan, y)?;
    let k = plan.dims();
    let at = |role| y[plan.row_of(role)];
    let complete: Vec<usize> = (0..plan.base())
        .filter(|&j| {
            [Role::A(j), Role::B(j)]
                .into_iter()
                .chain((0..k).map(|i| Role::AB(j, i)))
                .all(|r| at(r).is_finite())
        })
        .collect();
    let n = complete.len();
    if n < 2 {
        return Err(SensitivityError::Plan {
            message: format!(
                "{n} of {} base points have an output in every row: too few for Sobol indices",
                plan.base()
            ),
        });
    }
    let ab: Vec<f64> = complete
        .iter()
        .flat_map(|&j| [at(Role::A(j)), at(Role::B(j))])
        .collect();
    let mean = ab.iter().sum::<f64>() / ab.len() as f64;
    let variance = ab.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (ab.len() - 1) as f64;
    let mut first = vec![0.0; k];
    let mut total = vec![0.0; k];
    if variance > 0.0 {
        for i in 0..k {
            let (mut s, mut t) = (0.0, 0.0);
            for &j in &complete {
                let (a, b, abi) = (at(Role::A(j)), at(Role::B(j)), at(Role::AB(j, i)));
                s += b * (abi - a);
                t += (a - abi).powi(2);
            }
            first[i] = s / n as f64 / variance;
            total[i] = t / (2.0 * n as f64) / variance;
        }
    }
    Ok(SobolIndices {
        first,
        total,
        variance,
        base_points: n,
    })
}

/// PRCC of each parameter with the output `y`, from the plan's draws (every
/// row of a Latin hypercube, the A rows of a Saltelli plan) that have an
/// output (a non-finite one marks a failed run, left out). 0 where a
/// parameter or the output does not vary.
pub fn prcc(plan: &SamplePlan, y: &[f64]) -> Result<Vec<f64>, SensitivityError> {
    check_outputs(plan, y)?;
    let rows: Vec<usize> = plan
        .draws()
        .into_iter()
        .filter(|&r| y[r].is_finite())
        .collect();
    let k = plan.dims();
    if rows.len() < k + 3 {
        return Err(SensitivityError::Plan {
            message: format!(
                "PRCC over {k} parameters needs at least {} draws, the plan has {}",
                k + 3,
                rows.len()
            ),
        });
    }
    // Columns: the k parameters' ranks, then the output's.
    let mut ranked: Vec<Vec<f64>> = (0..k)
        .map(|d| ranks(&rows.iter().map(|&r| plan.point(r)[d]).collect::<Vec<_>>()))
        .collect();
    ranked.push(ranks(&rows.iter().map(|&r| y[r]).collect::<Vec<_>>()));
    let c = correlation(&ranked);
    let out = k;
    let Some(inv) = c.clone().try_inverse() else {
        return Err(SensitivityError::Plan {
            message: "PRCC: the rank correlation matrix is singular (a parameter or the output is constant or two are tied)".into(),
        });
    };
    Ok((0..k)
        .map(|i| {
            let d = inv[(i, i)] * inv[(out, out)];
            if d > 0.0 {
                -inv[(i, out)] / d.sqrt()
            } else {
                0.0
            }
        })
        .collect())
}

fn check_outputs(plan: &SamplePlan, y: &[f64]) -> Result<(), SensitivityError> {
    if y.len() != plan.rows() {
        return Err(SensitivityError::Plan {
            message: format!("{} outputs for a plan of {} rows", y.len(), plan.rows()),
        });
    }
    Ok(())
}

/// Ranks 1..n, ties sharing their mean rank.
fn ranks(v: &[f64]) -> Vec<f64> {
    let mut idx: Vec<usize> = (0..v.len()).collect();
    idx.sort_by(|&a, &b| v[a].total_cmp(&v[b]));
    let mut r = vec![0.0; v.len()];
    let mut i = 0;
    while i < idx.len() {
        let mut j = i;
        while j + 1 < idx.len() && v[idx[j + 1]] == v[idx[i]] {
            j += 1;
        }
        let mean = (i + j) as f64 / 2.0 + 1.0;
        for &m in &idx[i..=j] {
            r[m] = mean;
        }
        i = j + 1;
    }
    r
}

/// Pearson correlation matrix of the columns.
fn correlation(columns: &[Vec<f64>]) -> DMatrix<f64> {
    let centred: Vec<Vec<f64>> = columns
        .iter()
        .map(|c| {
            let m = c.iter().sum::<f64>() / c.len() as f64;
            c.iter().map(|v| v - m).collect()
        })
        .collect();
    let dot = |a: &[f64], b: &[f64]| a.iter().zip(b).map(|(x, y)| x * y).sum::<f64>();
    let n = columns.len();
    DMatrix::from_fn(n, n, |i, j| {
        let d = (dot(&centred[i], &centred[i]) * dot(&centred[j], &centred[j])).sqrt();
        if d > 0.0 {
            dot(&centred[i], &centred[j]) / d
        } else if i == j {
            1.0
        } else {
            0.0
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ties_share_their_mean_rank() {
        assert_eq!(ranks(&[3.0, 1.0, 3.0, 2.0]), vec![3.5, 1.0, 3.5, 2.0]);
    }

    #[test]
    fn outputs_must_match_the_plan() {
        let p = SamplePlan::saltelli(4, 2, 0).unwrap();
        assert!(sobol_indices(&p, &[0.0; 15]).is_err());
        assert!(prcc(&p, &[0.0; 15]).is_err());
    }

    /// A failed run (NaN) leaves out its base point whole: one missing row
    /// of base point 2 or all of its rows give the same indices, over one
    /// base point fewer, and not those of the complete outputs; with one
    /// base point left there are no indices.
    #[test]
    fn a_failed_run_leaves_out_its_base_point() {
        let (n, k) = (8, 2);
        let p = SamplePlan::saltelli(n, k, 7).unwrap();
        let y: Vec<f64> = (0..p.rows())
            .map(|r| {
                let x = p.point(r);
                x[0] + 2.0 * x[1] * x[1]
            })
            .collect();
        let full = sobol_indices(&p, &y).unwrap();
        assert_eq!(full.base_points, n);
        let rows_of_2: Vec<usize> = [Role::A(2), Role::B(2), Role::AB(2, 0), Role::AB(2, 1)]
            .into_iter()
            .map(|r| p.row_of(r))
            .collect();
        let mut one = y.clone();
        one[rows_of_2[2]] = f64::NAN;
        let mut all = y.clone();
        for &r in &rows_of_2 {
            all[r] = f64::NAN;
        }
        let (a, b) = (
            sobol_indices(&p, &one).unwrap(),
            sobol_indices(&p, &all).unwrap(),
        );
        assert_eq!(a, b);
        assert_eq!(a.base_points, n - 1);
        assert_ne!(a.total, full.total);
        let mut most = vec![f64::NAN; p.rows()];
        for r in [Role::A(0), Role::B(0), Role::AB(0, 0), Role::AB(0, 1)] {
            most[p.row_of(r)] = y[p.row_of(r)];
        }
        assert!(sobol_indices(&p, &most).is_err());
    }
}
