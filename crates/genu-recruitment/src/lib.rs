//! Muscle recruitment (docs/method.md section 7): the polynomial criterion
//!
//! ```text
//! min sum_i V_i (f_i / N_i)^p   s.t.  C f + D w = r,  0 <= f_i <= N_i
//! ```
//!
//! with free variables w (reactions, residuals) and p in 2..=5: genu's
//! volume-weighted cubic criterion or COMAK's volume-weighted squared activations
//! ([`Criterion`]; reserve actuators priced by [`reserve_columns`]). Two solvers
//! implement [`Recruiter`]: [`FastSolver`] (dual Newton, the default) and
//! [`ReferenceSolver`] (Clarabel with power cones). Overload is detected and
//! answered with the min/max criterion ([`solve_min_max`]). [`Sensitivity`]
//! gives the derivatives of a solution with respect to r, C and D for the
//! force-dependent kinematics (section 8).
//!
//! The crate knows nothing of the model: callers assemble C, D, r, N and V.
//!
//! ```
//! use genu_recruitment::{FastSolver, Problem, Recruiter, Sensitivity, Solution, Status};
//! use nalgebra::{DMatrix, DVector};
//!
//! // Two muscles across one joint (moment arms in m) and a residual moment
//! // that is free in the second equation only.
//! let c = DMatrix::from_row_slice(2, 2, &[0.04, 0.02, 0.01, -0.03]);
//! let d = DMatrix::from_row_slice(2, 1, &[0.0, 1.0]);
//! let r = DVector::from_vec(vec![12.0, 0.0]);
//! let strength = DVector::from_vec(vec![1500.0, 800.0]);
//! let volume = DVector::from_vec(vec![4e-4, 2e-4]);
//! let problem = Problem::new(c, d, r, strength, volume)?;
//!
//! let mut solver = FastSolver::default(); // keep one per thread: it holds the workspace
//! let mut out = Solution::default();
//! solver.solve_into(&problem, &mut out)?; // warm-starts from the previous solve
//! assert_eq!(out.status, Status::Solved);
//! assert!(out.kkt.primal < 1e-9);
//!
//! // d(forces, free)/dr for force-dependent kinematics.
//! let sens = Sensitivity::new(&problem, &out)?;
//! let jac = sens.wrt_rhs();
//! assert_eq!(jac.forces.shape(), (2, 2));
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

// Dense numeric kernels index several arrays in step; iterator chains would
// hide that.
#![allow(clippy::needless_range_loop)]

mod criterion;
mod dense;
mod fast;
mod problem;
mod reference;
mod sensitivity;
mod solution;

pub use criterion::{reserve_columns, Criterion};
pub use fast::{FastOptions, FastSolver};
pub use problem::{Problem, RecruitError, DEFAULT_POWER, POWERS};
pub use reference::{solve_min_max, ReferenceOptions, ReferenceSolver};
pub use sensitivity::{Directional, RhsSensitivity, Sensitivity, SensitivityError};
pub use solution::{kkt_residuals, Kkt, Method, Solution, Status};

/// A recruitment solver.
pub trait Recruiter {
    /// Solves `problem` into `out`, reusing `out`'s vectors when their sizes
    /// already fit. An `Err` means the problem itself is malformed; solver
    /// outcomes (overload, iteration limit) are in `out.status`.
    fn solve_into(&mut self, problem: &Problem, out: &mut Solution) -> Result<(), RecruitError>;

    /// As [`Recruiter::solve_into`], into a new [`Solution`].
    fn solve(&mut self, problem: &Problem) -> Result<Solution, RecruitError> {
        let mut out = Solution::default();
        self.solve_into(problem, &mut out)?;
        Ok(out)
    }
}

/// Either solver, chosen at run time (e.g. from a command-line flag).
// The fast variant carries its workspace inline on purpose: one per thread.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone)]
pub enum Solver {
    /// The dual Newton solver.
    Fast(FastSolver),
    /// The Clarabel power-cone reference.
    Reference(ReferenceSolver),
}

impl Default for Solver {
    fn default() -> Self {
        Solver::Fast(FastSolver::default())
    }
}

impl Recruiter for Solver {
    fn solve_into(&mut self, problem: &Problem, out: &mut Solution) -> Result<(), RecruitError> {
        match self {
            Solver::Fast(s) => s.solve_into(problem, out),
            Solver::Reference(s) => s.solve_into(problem, out),
        }
    }
}
