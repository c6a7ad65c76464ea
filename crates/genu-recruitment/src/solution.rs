//! The outcome of a recruitment and its optimality measures.

use nalgebra::DVector;

use crate::problem::{pow, Problem};

/// What the solver achieved.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Status {
    /// The polynomial criterion is solved within the bounds.
    Solved,
    /// No point satisfies the equations within the bounds: the result is the
    /// min/max solution (min beta s.t. f_i/N_i <= beta, f >= 0, equations),
    /// with `max_activation` = beta > 1.
    Overloaded,
    /// The iteration limit was reached (and the fallback to the reference
    /// was off or failed); the fields hold the last iterate.
    MaxIterations,
    /// Not even the min/max problem has a solution: the equations cannot be
    /// met with nonnegative muscle forces (e.g. r outside the range of [C D]).
    /// Forces, free values and multipliers are NaN so that they cannot be
    /// mistaken for a result.
    Infeasible,
    /// The solver stopped on a numerical failure.
    NumericalError,
    /// The solver returned a point within the bounds that it cannot vouch
    /// for as the optimum: Clarabel's reduced-accuracy stop (AlmostSolved),
    /// or a point whose equations or duality gap miss the tolerances of
    /// [`crate::ReferenceSolver`]. The fields hold that point.
    Inaccurate,
    /// No solve has filled this value yet.
    #[default]
    Unsolved,
}

/// Which algorithm produced a [`Solution`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Method {
    /// Dual Newton on the equality multipliers.
    #[default]
    DualNewton,
    /// Clarabel with power cones.
    Clarabel,
    /// Clarabel on the min/max linear programme (overload).
    MinMax,
}

/// KKT residuals, all measured on the returned (f, w, lambda).
///
/// The stationarity condition of muscle i is
/// p V_i a_i^(p-1) / N_i - c_i^T lambda = z_lo_i - z_up_i with bound
/// multipliers z_lo, z_up >= 0. It is made dimensionless by writing it in
/// activation space (multiply by N_i) and dividing by p V_ref, V_ref the
/// median volume, so the figures are comparable across models; see
/// [`kkt_residuals`]. (The largest volume would be a reserve actuator's when
/// there are reserves, and would hide the muscles' residuals.)
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Kkt {
    /// max |C f + D w - r| in the units of r (N, N m): absolute.
    pub primal: f64,
    /// max over free columns j of |d_j^T lambda| (scaled like a muscle of
    /// strength max N), and over muscles of the bound violations
    /// max(0, -f_i), max(0, f_i - N_i) divided by N_i.
    pub dual: f64,
    /// max over muscles of z_lo_i a_i and z_up_i (1 - a_i), with z_lo, z_up
    /// the nonnegative parts of the scaled stationarity residual: zero when
    /// interior muscles are stationary and bound multipliers have the right sign.
    pub complementarity: f64,
}

impl Kkt {
    /// The largest of the three measures.
    /// NaN if any measure is NaN.
    pub fn max(&self) -> f64 {
        nan_max(nan_max(self.primal, self.dual), self.complementarity)
    }
}

/// A recruitment result. Vectors keep their allocation when a solver fills
/// the same value again (see [`crate::Recruiter::solve_into`]).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Solution {
    /// How the solve ended.
    pub status: Status,
    /// Which algorithm produced the result.
    pub method: Method,
    /// n muscle forces (N).
    pub forces: DVector<f64>,
    /// k free-variable values (reactions, residuals), in the units of their columns.
    pub free: DVector<f64>,
    /// n activations f_i / N_i.
    pub activations: DVector<f64>,
    /// sum V_i (f_i/N_i)^p at the returned forces.
    pub objective: f64,
    /// max_i f_i / N_i (beta of the min/max criterion when overloaded).
    pub max_activation: f64,
    /// m equality multipliers lambda: the criterion's gradient is C^T lambda
    /// on unbounded muscles. For an overloaded result they belong to the
    /// min/max programme instead.
    pub multipliers: DVector<f64>,
    /// Newton steps (fast solver) or interior-point iterations (Clarabel),
    /// summed over every stage that ran.
    pub iterations: usize,
    /// KKT residuals of the returned point.
    pub kkt: Kkt,
}

impl Solution {
    /// Sizes every vector for the problem (no allocation when already sized).
    pub(crate) fn resize_for(&mut self, problem: &Problem) {
        let (n, m, k) = (problem.muscles(), problem.equations(), problem.free());
        fn fit(v: &mut DVector<f64>, len: usize) {
            if v.len() != len {
                *v = DVector::zeros(len);
            }
        }
        fit(&mut self.forces, n);
        fit(&mut self.activations, n);
        fit(&mut self.free, k);
        fit(&mut self.multipliers, m);
    }

    /// Forces of the stored activations.
    pub(crate) fn forces_of(&self, problem: &Problem) -> DVector<f64> {
        self.activations.component_mul(&problem.strength)
    }

    /// Fills forces, objective, max activation and KKT from the activations,
    /// free values and multipliers already stored.
    pub(crate) fn finish(&mut self, problem: &Problem) {
        for i in 0..problem.muscles() {
            self.forces[i] = self.activations[i] * problem.strength[i];
        }
        self.objective = problem.objective(self.forces.as_slice());
        self.max_activation = self.activations.iter().copied().fold(0.0, nan_max);
        self.kkt = kkt_residuals(
            problem,
            self.forces.as_slice(),
            self.free.as_slice(),
            self.multipliers.as_slice(),
        );
    }
}

/// KKT residuals of the polynomial criterion at (f, w, lambda), as defined
/// on [`Kkt`]. O(m (n + k)), no allocation.
pub fn kkt_residuals(problem: &Problem, forces: &[f64], free: &[f64], lambda: &[f64]) -> Kkt {
    let (n, m, k) = (problem.muscles(), problem.equations(), problem.free());
    let p = problem.power;
    let nmax = problem.strength.iter().copied().fold(0.0, f64::max);
    let scale = 1.0 / (p * problem.median_volume());
    let (cs, ds) = (problem.c.as_slice(), problem.d.as_slice());
    // Row maxima of C f + D w - r, accumulated column by column; the row
    // sums are formed one row at a time to stay allocation-free.
    let mut primal: f64 = 0.0;
    for row in 0..m {
        let mut s = -problem.r[row];
        for i in 0..n {
            s += cs[i * m + row] * forces[i];
        }
        for j in 0..k {
            s += ds[j * m + row] * free[j];
        }
        primal = nan_max(primal, s.abs());
    }
    let mut dual: f64 = 0.0;
    for j in 0..k {
        let s: f64 = ds[j * m..(j + 1) * m]
            .iter()
            .zip(lambda)
            .map(|(d, l)| d * l)
            .sum();
        dual = nan_max(dual, (s * nmax * scale).abs());
    }
    let mut comp: f64 = 0.0;
    for i in 0..n {
        let ni = problem.strength[i];
        let a = forces[i] / ni;
        dual = nan_max(nan_max(dual, -a), a - 1.0);
        let ac = a.clamp(0.0, 1.0);
        let g: f64 = cs[i * m..(i + 1) * m]
            .iter()
            .zip(lambda)
            .map(|(c, l)| c * l)
            .sum();
        // d/da_i of the Lagrangian, scaled to be dimensionless.
        let s = (p * problem.volume[i] * pow(ac, p - 1.0) - ni * g) * scale;
        if s.is_nan() {
            comp = f64::NAN;
        }
        let z_lo = s.max(0.0);
        let z_up = (-s).max(0.0);
        comp = nan_max(nan_max(comp, z_lo * ac), z_up * (1.0 - ac));
    }
    Kkt {
        primal,
        dual,
        complementarity: comp,
    }
}

/// max that lets NaN through (f64::max drops it), so that a broken result
/// never reports small residuals.
#[inline]
pub(crate) fn nan_max(a: f64, b: f64) -> f64 {
    if a.is_nan() || b.is_nan() {
        f64::NAN
    } else {
        a.max(b)
    }
}
