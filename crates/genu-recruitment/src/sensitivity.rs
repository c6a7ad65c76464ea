//! Derivatives of a solved recruitment with respect to its data, for FDK.
//!
//! With the active set fixed (muscles at 0 or at N_i stay there), the KKT
//! conditions of the unbounded muscles I, the free variables and the
//! equations are
//!   p V_i f_i^(p-1) / N_i^p - c_i^T lambda = 0   (i in I)
//!   D^T lambda = 0
//!   C f + D w = r.
//! Differentiating: df_i = s_i (c_i^T dlambda + dc_i^T lambda) on I (zero
//! elsewhere), s_i = 1 / (p (p-1) V_i f_i^(p-2) / N_i^p) the inverse
//! curvature; D^T dlambda = -dD^T lambda; C df + D dw = dr - dC f - dD w.
//! With lambda = Q1 y + Q2 mu (Q1 spanning range(D), Q2 its complement) the
//! second condition fixes y, and projecting the third on Q2 gives the
//! reduced system H dmu = ..., H = Q2^T C_I S C_I^T Q2, the same matrix as
//! the negative dual Hessian of the fast solver. dw follows from the Q1
//! part through R. It is exact for the linearised problem; a change of the
//! active set (a muscle switching on or saturating) is a kink where only
//! one-sided derivatives exist.

use nalgebra::{Cholesky, DMatrix, DVector, Dyn};

use crate::dense::PivotedQr;
use crate::problem::{Problem, RecruitError};
use crate::solution::{Solution, Status};

/// Why no derivative is returned.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SensitivityError {
    /// The solution is not a solved polynomial criterion (overloaded, infeasible, ...).
    #[error("the solution is {0:?}: derivatives exist only for a solved polynomial criterion")]
    NotSolved(Status),
    /// The reduced KKT matrix is singular: fewer unbounded muscles than independent equations.
    #[error(
        "the reduced KKT matrix is singular: fewer unbounded muscles than independent equations"
    )]
    Singular,
    /// The problem itself is invalid.
    #[error(transparent)]
    Problem(#[from] RecruitError),
    /// A direction or matrix given has the wrong shape.
    #[error("{what} is {rows}x{cols}, expected {er}x{ec}")]
    Shape {
        /// Which argument.
        what: &'static str,
        /// Its rows.
        rows: usize,
        /// Its columns.
        cols: usize,
        /// Rows expected.
        er: usize,
        /// Columns expected.
        ec: usize,
    },
}

/// Activations strictly between these are treated as unbounded.
const ACTIVE_EPS: f64 = 1e-9;

/// The factorised KKT system of one solution; reuse it for several
/// right-hand sides and directions.
#[derive(Debug, Clone)]
pub struct Sensitivity {
    /// n: which muscles are unbounded (their forces move).
    pub unbounded: Vec<bool>,
    c: DMatrix<f64>,
    d: DMatrix<f64>,
    /// n: inverse curvature s_i on unbounded muscles, 0 elsewhere.
    s: DVector<f64>,
    q1: DMatrix<f64>,
    q2: DMatrix<f64>,
    qr: PivotedQr,
    chol: Option<Cholesky<f64, Dyn>>,
    forces: DVector<f64>,
    free: DVector<f64>,
    lambda: DVector<f64>,
}

/// d(solution)/dr: column j is the derivative with respect to r_j.
#[derive(Debug, Clone, PartialEq)]
pub struct RhsSensitivity {
    /// n x m.
    pub forces: DMatrix<f64>,
    /// k x m (basic solution if D has dependent columns).
    pub free: DMatrix<f64>,
    /// m x m.
    pub multipliers: DMatrix<f64>,
}

/// A directional derivative of the solution.
#[derive(Debug, Clone, PartialEq)]
pub struct Directional {
    /// n: derivative of the muscle forces (N per unit of the direction).
    pub forces: DVector<f64>,
    /// k: derivative of the free variables.
    pub free: DVector<f64>,
    /// m: derivative of the equality multipliers.
    pub multipliers: DVector<f64>,
}

impl Sensitivity {
    /// Factorises the KKT system at `solution` (which must be `Solved`, from
    /// either solver) for `problem`.
    pub fn new(problem: &Problem, solution: &Solution) -> Result<Self, SensitivityError> {
        problem.validate()?;
        if solution.status != Status::Solved {
            return Err(SensitivityError::NotSolved(solution.status));
        }
        let (n, m, k) = (problem.muscles(), problem.equations(), problem.free());
        let p = problem.power;
        let mut unbounded = vec![false; n];
        let mut s = DVector::zeros(n);
        for i in 0..n {
            let a = solution.forces[i] / problem.strength[i];
            if a > ACTIVE_EPS && a < 1.0 - ACTIVE_EPS {
                unbounded[i] = true;
                let ni = problem.strength[i];
                // d f / d g with g = c_i^T lambda = p V a^(p-1) / N.
                s[i] = ni * ni * a.powf(2.0 - p) / ((p - 1.0) * p * problem.volume[i]);
            }
        }
        let mut qr = PivotedQr::default();
        qr.resize(m, k);
        qr.factor(problem.d.as_slice());
        let rank = qr.rank;
        let mut q = DMatrix::<f64>::identity(m, m);
        for j in 0..m {
            qr.apply_q(q.column_mut(j).as_mut_slice());
        }
        let q1 = q.columns(0, rank).into_owned();
        let q2 = q.columns(rank, m - rank).into_owned();
        let cs = &q2.transpose() * &problem.c; // d x n
        let mut h = DMatrix::<f64>::zeros(m - rank, m - rank);
        for i in 0..n {
            if unbounded[i] {
                let col = cs.column(i);
                h.ger(s[i], &col, &col, 1.0);
            }
        }
        let chol = if m - rank == 0 {
            None
        } else {
            Some(h.cholesky().ok_or(SensitivityError::Singular)?)
        };
        Ok(Sensitivity {
            unbounded,
            c: problem.c.clone(),
            d: problem.d.clone(),
            s,
            q1,
            q2,
            qr,
            chol,
            forces: solution.forces.clone(),
            free: solution.free.clone(),
            lambda: solution.multipliers.clone(),
        })
    }

    /// Solves the linearised KKT system for a right-hand side perturbation
    /// `e` of the equations and a prescribed `y` part of dlambda (in range(D)):
    /// C_I S (C_I^T dlambda + u) + D dw = e, dlambda = q1 y + q2 mu,
    /// where `u` is the extra stationarity term (dC^T lambda).
    fn linear(&self, e: &DVector<f64>, u: &DVector<f64>, lam_y: &DVector<f64>) -> Directional {
        let n = self.c.ncols();
        let m = self.c.nrows();
        let k = self.d.ncols();
        // Part of dlambda fixed by D^T dlambda.
        let lp = &self.q1 * lam_y;
        let mut base = DVector::<f64>::zeros(n); // S (C^T lp + u)
        let ctl = self.c.tr_mul(&lp);
        for i in 0..n {
            base[i] = self.s[i] * (ctl[i] + u[i]);
        }
        let rhs = self.q2.tr_mul(&(e - &self.c * &base));
        let mu = match &self.chol {
            Some(ch) => ch.solve(&rhs),
            None => DVector::zeros(0),
        };
        let dlambda = lp + &self.q2 * &mu;
        let ctd = self.c.tr_mul(&dlambda);
        let mut df = DVector::<f64>::zeros(n);
        for i in 0..n {
            df[i] = self.s[i] * (ctd[i] + u[i]);
        }
        // D dw = e - C df (consistent by construction on the Q2 part).
        let mut y: Vec<f64> = (e - &self.c * &df).iter().copied().collect();
        self.qr.apply_qt(&mut y);
        let mut dw = vec![0.0; k];
        let mut tmp = vec![0.0; m.max(1)];
        self.qr.solve_r(&y, &mut dw, &mut tmp);
        Directional {
            forces: df,
            free: DVector::from_vec(dw),
            multipliers: dlambda,
        }
    }

    /// The derivative with respect to r (all m columns).
    pub fn wrt_rhs(&self) -> RhsSensitivity {
        let n = self.c.ncols();
        let m = self.c.nrows();
        let k = self.d.ncols();
        let mut out = RhsSensitivity {
            forces: DMatrix::zeros(n, m),
            free: DMatrix::zeros(k, m),
            multipliers: DMatrix::zeros(m, m),
        };
        let zero_u = DVector::zeros(n);
        let zero_y = DVector::zeros(self.q1.ncols());
        for j in 0..m {
            let mut e = DVector::zeros(m);
            e[j] = 1.0;
            let dj = self.linear(&e, &zero_u, &zero_y);
            out.forces.set_column(j, &dj.forces);
            out.free.set_column(j, &dj.free);
            out.multipliers.set_column(j, &dj.multipliers);
        }
        out
    }

    /// The derivative along a change `dr` of the right-hand side.
    pub fn along_rhs(&self, dr: &DVector<f64>) -> Result<Directional, SensitivityError> {
        let m = self.c.nrows();
        shape("dr", dr.nrows(), 1, m, 1)?;
        Ok(self.linear(
            dr,
            &DVector::zeros(self.c.ncols()),
            &DVector::zeros(self.q1.ncols()),
        ))
    }

    /// The derivative along a change `dc` (m x n) of the muscle matrix C and,
    /// optionally, `dd` (m x k) of the free columns D, with r fixed.
    pub fn along_matrix(
        &self,
        dc: &DMatrix<f64>,
        dd: Option<&DMatrix<f64>>,
    ) -> Result<Directional, SensitivityError> {
        let (m, n, k) = (self.c.nrows(), self.c.ncols(), self.d.ncols());
        shape("dC", dc.nrows(), dc.ncols(), m, n)?;
        let mut e = -(dc * &self.forces);
        let u = dc.tr_mul(&self.lambda);
        let mut lam_y = DVector::zeros(self.q1.ncols());
        if let Some(dd) = dd {
            shape("dD", dd.nrows(), dd.ncols(), m, k)?;
            e -= dd * &self.free;
            // D^T dlambda = -dD^T lambda on the independent columns:
            // (D P)^T Q1 y = R^T y = -(dD P)^T lambda.
            let g = dd.tr_mul(&self.lambda);
            let mut v: Vec<f64> = (0..self.qr.rank).map(|j| -g[self.qr.perm[j]]).collect();
            self.qr.solve_rt(&mut v);
            lam_y = DVector::from_vec(v);
        }
        Ok(self.linear(&e, &u, &lam_y))
    }
}

fn shape(
    what: &'static str,
    rows: usize,
    cols: usize,
    er: usize,
    ec: usize,
) -> Result<(), SensitivityError> {
    if (rows, cols) == (er, ec) {
        Ok(())
    } else {
        Err(SensitivityError::Shape {
            what,
            rows,
            cols,
            er,
            ec,
        })
    }
}
