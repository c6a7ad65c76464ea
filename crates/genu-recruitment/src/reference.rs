//! The reference: the criterion as a conic programme solved by Clarabel, and
//! the min/max linear programme used when the problem is overloaded.
//!
//! Each muscle is measured in its own cost unit: x_i = f_i / u_i with
//! u_i = N_i (V_ref / V_i)^(1/p), the force at which its cost V_i (f_i/N_i)^p
//! equals V_ref (the median volume), so that the criterion is
//! V_ref sum x_i^p with equal weights. Variables [x (n), w (k), t (n)]; the
//! epigraph t_i >= x_i^p is the 3-D power cone (t_i, 1, x_i) in K_pow(1/p),
//! i.e. t_i^(1/p) 1^(1 - 1/p) >= |x_i|; the bounds 0 <= x_i <= N_i / u_i are a
//! nonnegative cone and the equations a zero cone. Without the change of
//! variables a reserve actuator, which genu-muscle writes as a pair of
//! "muscles" of large strength S and volume V (S / F)^p, weighs 1e10 and
//! more against the muscles in the cost and 1e-4 in the activations:
//! Clarabel then stops at its tolerances with the muscles' share of the
//! criterion unresolved.

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettings, DefaultSolution, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
};
use nalgebra::{DMatrix, DVector};

use crate::dense::PivotedQr;
use crate::fast::Power;
use crate::problem::{Problem, RecruitError};
use crate::solution::{kkt_residuals, Kkt, Method, Solution, Status};
use crate::Recruiter;

/// Clarabel settings used by the reference and the min/max stage.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReferenceOptions {
    /// Clarabel's tol_gap_abs, tol_gap_rel and tol_feas.
    pub tol: f64,
    /// Clarabel's iteration limit.
    pub max_iter: u32,
    /// Project the equality residual left by the interior-point method onto
    /// the unbounded muscles and free variables (a minimum-norm correction).
    pub polish: bool,
}

impl Default for ReferenceOptions {
    fn default() -> Self {
        ReferenceOptions {
            tol: 1e-10,
            max_iter: 300,
            polish: true,
        }
    }
}

impl ReferenceOptions {
    /// Checks the options: `tol` finite and positive, `max_iter` at least
    /// 1; the error names the field and its value.
    pub fn validate(&self) -> Result<(), RecruitError> {
        crate::problem::check_limits(("tol", self.tol), ("max_iter", self.max_iter as usize))
    }
}

/// Clarabel power-cone recruitment. Builds the conic programme at every
/// solve (it allocates; it is the reference, not the hot path).
#[derive(Debug, Clone, Copy, Default)]
pub struct ReferenceSolver {
    /// Clarabel settings.
    pub options: ReferenceOptions,
}

impl ReferenceSolver {
    /// A solver with these settings.
    pub fn new(options: ReferenceOptions) -> Self {
        ReferenceSolver { options }
    }
}

fn settings(opts: &ReferenceOptions) -> DefaultSettings<f64> {
    DefaultSettings {
        verbose: false,
        max_iter: opts.max_iter,
        tol_gap_abs: opts.tol,
        tol_gap_rel: opts.tol,
        tol_feas: opts.tol,
        tol_ktratio: 1e-8,
        ..DefaultSettings::default()
    }
}

/// Triplets of the equality block [C diag(unit), D] starting at column 0:
/// muscle i's variable is f_i / unit_i.
fn equality_triplets(
    problem: &Problem,
    unit: &[f64],
    rows: &mut Vec<usize>,
    cols: &mut Vec<usize>,
    vals: &mut Vec<f64>,
) {
    let (n, m, k) = (problem.muscles(), problem.equations(), problem.free());
    for i in 0..n {
        for row in 0..m {
            let v = problem.c[(row, i)] * unit[i];
            if v != 0.0 {
                rows.push(row);
                cols.push(i);
                vals.push(v);
            }
        }
    }
    for j in 0..k {
        for row in 0..m {
            let v = problem.d[(row, j)];
            if v != 0.0 {
                rows.push(row);
                cols.push(n + j);
                vals.push(v);
            }
        }
    }
}

/// genu's reading of Clarabel's outcome: only a full-accuracy stop is
/// Solved. The polynomial criterion's result is then held to its duality
/// gap ([`certify`]) whatever Clarabel said.
fn map_status(s: SolverStatus) -> Status {
    match s {
        SolverStatus::Solved => Status::Solved,
        SolverStatus::AlmostSolved => Status::Inaccurate,
        SolverStatus::PrimalInfeasible | SolverStatus::AlmostPrimalInfeasible => Status::Infeasible,
        SolverStatus::MaxIterations | SolverStatus::MaxTime => Status::MaxIterations,
        _ => Status::NumericalError,
    }
}

impl Recruiter for ReferenceSolver {
    fn solve_into(&mut self, problem: &Problem, out: &mut Solution) -> Result<(), RecruitError> {
        self.options.validate()?;
        problem.validate()?;
        out.resize_for(problem);
        let (n, m, k) = (problem.muscles(), problem.equations(), problem.free());
        let vref = problem.median_volume();
        // Muscle i's cost unit u_i and its bound in that unit, N_i / u_i.
        let unit: Vec<f64> = (0..n)
            .map(|i| problem.strength[i] * (vref / problem.volume[i]).powf(1.0 / problem.power))
            .collect();
        let nx = 2 * n + k;
        let (mut rows, mut cols, mut vals) = (Vec::new(), Vec::new(), Vec::new());
        equality_triplets(problem, &unit, &mut rows, &mut cols, &mut vals);
        let mut b: Vec<f64> = problem.r.iter().copied().collect();
        let mut row = m;
        // 0 <= x_i  and  x_i <= N_i / u_i.
        for i in 0..n {
            rows.push(row);
            cols.push(i);
            vals.push(-1.0);
            b.push(0.0);
            row += 1;
        }
        for i in 0..n {
            rows.push(row);
            cols.push(i);
            vals.push(1.0);
            b.push(problem.strength[i] / unit[i]);
            row += 1;
        }
        // (t_i, 1, x_i) in K_pow(1/p).
        for i in 0..n {
            rows.push(row);
            cols.push(n + k + i);
            vals.push(-1.0);
            rows.push(row + 2);
            cols.push(i);
            vals.push(-1.0);
            b.extend_from_slice(&[0.0, 1.0, 0.0]);
            row += 3;
        }
        let a = CscMatrix::new_from_triplets(row, nx, rows, cols, vals);
        let p = CscMatrix::<f64>::zeros((nx, nx));
        let mut cones = Vec::with_capacity(n + 2);
        if m > 0 {
            cones.push(SupportedConeT::ZeroConeT(m));
        }
        cones.push(SupportedConeT::NonnegativeConeT(2 * n));
        for _ in 0..n {
            cones.push(SupportedConeT::PowerConeT(1.0 / problem.power));
        }
        // The cost sum_i t_i / scale.
        let solve = |scale: f64| -> Result<DefaultSolution<f64>, RecruitError> {
            let mut q = vec![0.0; nx];
            q[n + k..].fill(1.0 / scale);
            let mut solver = DefaultSolver::new(&p, &q, &a, &b, &cones, settings(&self.options))
                .map_err(|e| RecruitError::Clarabel(format!("{e:?}")))?;
            solver.solve();
            Ok(solver.solution)
        };
        let mut scale = 1.0;
        let mut sol = solve(scale)?;
        let mut iterations = sol.iterations as usize;
        // Clarabel stalls (InsufficientProgress) when the criterion is far
        // from one in its units (1e3 when reserves carry the load of
        // saturated muscles): solve again with the cost scaled by the
        // objective it reached.
        let far = !(0.1..=10.0).contains(&sol.obj_val) && sol.obj_val > 0.0;
        if map_status(sol.status) != Status::Solved && far && sol.obj_val.is_finite() {
            scale = sol.obj_val;
            sol = solve(scale)?;
            iterations += sol.iterations as usize;
        }
        let status = map_status(sol.status);
        out.iterations = iterations;
        if !matches!(status, Status::Solved | Status::Inaccurate) {
            // Infeasible within the bounds (overload), or Clarabel could not
            // decide: an overloaded power-cone programme is sometimes ended
            // by a numerical error instead of a certificate. The min/max LP
            // tells which.
            let ipm = out.iterations;
            let mut mm = Solution::default();
            solve_min_max(problem, &self.options, &mut mm)?;
            if matches!(mm.status, Status::Overloaded | Status::Infeasible) {
                *out = mm;
                out.iterations += ipm;
                return Ok(());
            }
            // It fits within the bounds: report Clarabel's own outcome.
            out.status = status;
            out.method = Method::Clarabel;
            out.activations.fill(f64::NAN);
            out.forces.fill(f64::NAN);
            out.free.fill(f64::NAN);
            out.multipliers.fill(f64::NAN);
            out.objective = f64::NAN;
            out.max_activation = f64::NAN;
            return Ok(());
        }
        out.status = status;
        out.method = Method::Clarabel;
        for i in 0..n {
            out.activations[i] = (sol.x[i] * unit[i] / problem.strength[i]).clamp(0.0, 1.0);
        }
        for j in 0..k {
            out.free[j] = sol.x[n + j];
        }
        // Clarabel's Lagrangian is q^T x + z^T (A x - b): lambda = -z on the
        // equality rows, times the cost units (V_ref, scale).
        for row in 0..m {
            out.multipliers[row] = -sol.z[row] * vref * scale;
        }
        if self.options.polish && !polish_kkt(problem, out) {
            // Without a trusted active set, at least meet the equations:
            // a minimum-norm correction on the unbounded muscles.
            let weights: Vec<f64> = out.activations.iter().map(|&a| a * (1.0 - a)).collect();
            polish(problem, &weights, out);
        }
        out.finish(problem);
        // Full or reduced accuracy, the status is the certificate's.
        out.status = if certify(problem, out) {
            Status::Solved
        } else {
            Status::Inaccurate
        };
        Ok(())
    }
}

/// Largest relative duality gap a Solved reference result may have.
const GAP_TOL: f64 = 1e-8;

/// Whether `out` is the optimum to within [`GAP_TOL`]: its equations hold
/// to 1e-9 (1 + |r|) and its criterion is within GAP_TOL (relative) of the
/// dual bound of its multipliers, which no point meeting the equations
/// within the bounds can go below (weak duality). Clarabel's own stopping
/// tests are on its scaled programme; this one is on the criterion itself.
fn certify(problem: &Problem, out: &Solution) -> bool {
    let feasible = out.kkt.primal <= 1e-9 * (1.0 + problem.r.amax());
    let bound = dual_bound(problem, out.multipliers.as_slice());
    feasible && out.objective - bound <= GAP_TOL * out.objective.abs() + f64::MIN_POSITIVE
}

/// The Lagrange dual of the criterion at the multipliers lambda, projected
/// onto the null space of D^T (where the dual is finite):
/// phi = lambda^T r - sum_i max over 0 <= a <= 1 of (N_i c_i^T lambda a - V_i a^p),
/// a lower bound on the optimal criterion. Each muscle's maximum is the
/// fast solver's closed form.
fn dual_bound(problem: &Problem, lambda: &[f64]) -> f64 {
    let (n, m, k) = (problem.muscles(), problem.equations(), problem.free());
    let pw = Power::new(problem.power);
    let mut lam = lambda.to_vec();
    if k > 0 {
        // lambda - its component in range(D): zero the first rank
        // coordinates in Q^T lambda.
        let mut qr = PivotedQr::default();
        qr.resize(m, k);
        qr.factor(problem.d.as_slice());
        qr.apply_qt(&mut lam);
        lam[..qr.rank].fill(0.0);
        qr.apply_q(&mut lam);
    }
    let mut phi: f64 = problem.r.iter().zip(&lam).map(|(r, l)| r * l).sum();
    for i in 0..n {
        let g = problem.strength[i]
            * problem
                .c
                .column(i)
                .iter()
                .zip(&lam)
                .map(|(c, l)| c * l)
                .sum::<f64>();
        phi -= pw.muscle(g, problem.volume[i]).2;
    }
    phi
}

/// Newton on the KKT equations with the active set that Clarabel's
/// multipliers imply (the polishing step of OSQP and others): Clarabel's
/// power cones stop near a relative gap of 1e-10, which leaves activations
/// wrong by about 1e-6 (forces by 1e-3 N); the active-set equations
///   p v_i a_i^(p-1) - N_i c_i^T l = 0 (i unbounded), D^T l = 0, C N a + D w = r
/// (l = lambda / V_ref) converge quadratically from there. The polished point
/// is kept only if it reduces the KKT residuals and keeps every unbounded
/// muscle inside (0, 1) and every bounded one with a multiplier of the
/// right sign; otherwise Clarabel's point stands and false is returned.
fn polish_kkt(problem: &Problem, out: &mut Solution) -> bool {
    let (n, m, k) = (problem.muscles(), problem.equations(), problem.free());
    let p = problem.power;
    let vref = problem.median_volume();
    let v: Vec<f64> = problem.volume.iter().map(|x| x / vref).collect();
    let mut an = problem.c.clone();
    for i in 0..n {
        let s = problem.strength[i];
        an.column_mut(i).scale_mut(s);
    }
    let mut lam: DVector<f64> = &out.multipliers / vref;
    // Active set from the multipliers: the closed-form minimiser per muscle.
    let g = an.tr_mul(&lam);
    let mut a = out.activations.clone();
    let mut free_idx = Vec::new();
    for i in 0..n {
        if g[i] <= 0.0 {
            a[i] = 0.0;
        } else if (g[i] / (p * v[i])).powf(1.0 / (p - 1.0)) >= 1.0 {
            a[i] = 1.0;
        } else {
            free_idx.push(i);
            if a[i] <= 0.0 {
                a[i] = (g[i] / (p * v[i])).powf(1.0 / (p - 1.0));
            }
        }
    }
    // Independent free columns; the dependent ones get w = 0.
    let mut qr = PivotedQr::default();
    qr.resize(m, k);
    qr.factor(problem.d.as_slice());
    let cols: Vec<usize> = qr.perm[..qr.rank].to_vec();
    let mut w = out.free.clone();
    for j in 0..k {
        if !cols.contains(&j) {
            w[j] = 0.0;
        }
    }
    let before = kkt_residuals(
        problem,
        out.forces_of(problem).as_slice(),
        out.free.as_slice(),
        out.multipliers.as_slice(),
    )
    .max();
    let mut settled = false;
    let a_zero = 1e-12_f64.powf(1.0 / (p - 1.0));
    // A few rounds of active-set correction: Clarabel's multipliers can put a
    // barely active muscle on the wrong side of its bound.
    for _round in 0..6 {
        let Some(converged) =
            kkt_newton(&an, problem, &v, &free_idx, &cols, &mut a, &mut w, &mut lam)
        else {
            return false;
        };
        let g = an.tr_mul(&lam);
        let mut changed = false;
        let mut next = Vec::with_capacity(n);
        for i in 0..n {
            let unbounded = free_idx.contains(&i);
            let closed = if g[i] > 0.0 {
                (g[i] / (p * v[i])).powf(1.0 / (p - 1.0))
            } else {
                0.0
            };
            if unbounded {
                // When Newton stalls, a muscle at the numerical zero
                // (gradient below rounding, a^(p-1) <= 1e-12) is taken to be
                // at its bound: double precision cannot tell.
                if a[i] <= 0.0 || g[i] <= 0.0 || (!converged && a[i] <= a_zero) {
                    a[i] = 0.0;
                    changed = true;
                } else if a[i] >= 1.0 {
                    a[i] = 1.0;
                    changed = true;
                } else {
                    next.push(i);
                }
            } else if (a[i] == 0.0 && g[i] > 1e-12 * p * v[i] && (converged || closed > a_zero))
                || (a[i] == 1.0 && closed < 1.0 - 1e-12)
            {
                a[i] = closed.clamp(1e-12, 1.0 - 1e-12);
                next.push(i);
                changed = true;
            }
        }
        free_idx = next;
        if !changed {
            // Newton may stall only because a muscle had to leave the set.
            settled = converged;
            break;
        }
    }
    if !settled {
        return false;
    }
    let lam_full = &lam * vref;
    let forces = a.component_mul(&problem.strength);
    let after = kkt_residuals(
        problem,
        forces.as_slice(),
        w.as_slice(),
        lam_full.as_slice(),
    )
    .max();
    if after <= before {
        out.activations = a;
        out.free = w;
        out.multipliers = lam_full;
        return true;
    }
    false
}

/// Newton on the active-set KKT equations of [`polish_kkt`] for the
/// unbounded muscles `set` and the independent free columns `cols` (the
/// others keep w = 0: they add nothing to the range). None if the Jacobian
/// is singular or the iterate breaks down, else whether Newton reached the
/// rounding floor (it cannot while a muscle in `set` belongs at a bound).
#[allow(clippy::too_many_arguments)]
fn kkt_newton(
    an: &DMatrix<f64>,
    problem: &Problem,
    v: &[f64],
    set: &[usize],
    cols: &[usize],
    a: &mut DVector<f64>,
    w: &mut DVector<f64>,
    lam: &mut DVector<f64>,
) -> Option<bool> {
    let m = problem.equations();
    let p = problem.power;
    let ni = set.len();
    let k = cols.len();
    let dim = ni + k + m;
    let dmax = problem.d.amax().max(f64::MIN_POSITIVE);
    let scale = 1.0 + problem.r.amax();
    let mut extra = 0;
    for _ in 0..20 {
        let mut f = DVector::<f64>::zeros(dim);
        let mut jac = DMatrix::<f64>::zeros(dim, dim);
        let eq = an * &*a + &problem.d * &*w - &problem.r;
        let gl = an.tr_mul(lam);
        let lmax = lam.amax();
        for (row, &i) in set.iter().enumerate() {
            f[row] = p * v[i] * a[i].powf(p - 1.0) - gl[i];
            jac[(row, row)] = p * (p - 1.0) * v[i] * a[i].powf(p - 2.0);
            for e in 0..m {
                jac[(row, ni + k + e)] = -an[(e, i)];
                jac[(ni + k + e, row)] = an[(e, i)];
            }
        }
        for (jj, &j) in cols.iter().enumerate() {
            f[ni + jj] = problem.d.column(j).dot(lam);
            for e in 0..m {
                jac[(ni + jj, ni + k + e)] = problem.d[(e, j)];
                jac[(ni + k + e, ni + jj)] = problem.d[(e, j)];
            }
        }
        for e in 0..m {
            f[ni + k + e] = eq[e];
        }
        // Stationarity to the rounding floor of a median muscle's gradient
        // (at most p), or relative to a larger one (reserves).
        let stationary = set
            .iter()
            .enumerate()
            .all(|(row, &i)| f[row].abs() <= 1e-13 * (p + gl[i].abs()));
        let converged = stationary
            && f.rows(ni, k).amax() <= 1e-14 * dmax * lmax
            && f.rows(ni + k, m).amax() <= 1e-14 * scale;
        // Two more steps once the residual is at the floor: the measure is
        // absolute, and a muscle with a small gradient (p = 5, low
        // activation) gains relative accuracy from them.
        if converged {
            extra += 1;
            if extra > 2 {
                return Some(true);
            }
        }
        let step = jac.lu().solve(&f)?;
        for (row, &i) in set.iter().enumerate() {
            let next = a[i] - step[row];
            // Stay positive: a^(p-1) is not defined below zero.
            a[i] = if next > 0.0 { next } else { 0.1 * a[i] };
        }
        for (jj, &j) in cols.iter().enumerate() {
            w[j] -= step[ni + jj];
        }
        for e in 0..m {
            lam[e] -= step[ni + k + e];
        }
        if !a.iter().chain(lam.iter()).all(|x| x.is_finite()) {
            return None;
        }
    }
    Some(extra > 0)
}

/// Minimum-norm correction of (a, w) that removes the equality residual:
/// min sum_i da_i^2 / omega_i + |dw|^2 s.t. [C N, D] (a + da, w + dw) = r.
/// omega_i = 0 keeps muscle i fixed (at a bound). Two rounds, dense m x m.
fn polish(problem: &Problem, weights: &[f64], out: &mut Solution) {
    let (n, m, k) = (problem.muscles(), problem.equations(), problem.free());
    if m == 0 {
        return;
    }
    let mut an = problem.c.clone();
    for i in 0..n {
        let s = problem.strength[i];
        an.column_mut(i).scale_mut(s);
    }
    let mut mat = DMatrix::<f64>::zeros(m, m);
    for i in 0..n {
        if weights[i] > 0.0 {
            let c = an.column(i);
            mat.ger(weights[i], &c, &c, 1.0);
        }
    }
    for j in 0..k {
        let c = problem.d.column(j);
        mat.ger(1.0, &c, &c, 1.0);
    }
    let reg = 1e-14 * mat.diagonal().max().max(f64::MIN_POSITIVE);
    for l in 0..m {
        mat[(l, l)] += reg;
    }
    let Some(chol) = mat.cholesky() else { return };
    for _ in 0..2 {
        let res: DVector<f64> = &problem.r - &an * &out.activations - &problem.d * &out.free;
        let y = chol.solve(&res);
        let da = an.tr_mul(&y);
        let dw = problem.d.tr_mul(&y);
        for i in 0..n {
            out.activations[i] = (out.activations[i] + weights[i] * da[i]).max(0.0);
        }
        out.free += dw;
    }
}

/// The min/max criterion, for overload: min beta s.t. 0 <= a_i <= beta,
/// [C N, D] (a, w) = r, an LP in Clarabel followed by the equality polish.
/// Sets `Status::Overloaded` when beta > 1, `Status::Solved` (method
/// `MinMax`) when the problem turns out to fit within the bounds
/// (`Status::Inaccurate` if Clarabel stopped at reduced accuracy), and
/// `Status::Infeasible` when no nonnegative forces balance r.
///
/// The KKT measures of the result are those of the LP: `primal` as usual,
/// `dual` the largest bound violation (negative force), `complementarity`
/// Clarabel's relative duality gap.
pub fn solve_min_max(
    problem: &Problem,
    options: &ReferenceOptions,
    out: &mut Solution,
) -> Result<(), RecruitError> {
    options.validate()?;
    problem.validate()?;
    out.resize_for(problem);
    let (n, m, k) = (problem.muscles(), problem.equations(), problem.free());
    let nx = n + k + 1;
    let (mut rows, mut cols, mut vals) = (Vec::new(), Vec::new(), Vec::new());
    equality_triplets(
        problem,
        problem.strength.as_slice(),
        &mut rows,
        &mut cols,
        &mut vals,
    );
    let mut b: Vec<f64> = problem.r.iter().copied().collect();
    for i in 0..n {
        rows.push(m + i);
        cols.push(i);
        vals.push(-1.0);
        b.push(0.0);
    }
    for i in 0..n {
        rows.extend_from_slice(&[m + n + i, m + n + i]);
        cols.extend_from_slice(&[i, n + k]);
        vals.extend_from_slice(&[1.0, -1.0]);
        b.push(0.0);
    }
    let a = CscMatrix::new_from_triplets(m + 2 * n, nx, rows, cols, vals);
    let p = CscMatrix::<f64>::zeros((nx, nx));
    let mut q = vec![0.0; nx];
    q[n + k] = 1.0;
    let mut cones = Vec::with_capacity(2);
    if m > 0 {
        cones.push(SupportedConeT::ZeroConeT(m));
    }
    cones.push(SupportedConeT::NonnegativeConeT(2 * n));
    let mut solver = DefaultSolver::new(&p, &q, &a, &b, &cones, settings(options))
        .map_err(|e| RecruitError::Clarabel(format!("{e:?}")))?;
    solver.solve();
    let sol = &solver.solution;
    out.iterations = sol.iterations as usize;
    out.method = Method::MinMax;
    let status = map_status(sol.status);
    if !matches!(status, Status::Solved | Status::Inaccurate) {
        out.status = status;
        out.activations.fill(f64::NAN);
        out.forces.fill(f64::NAN);
        out.free.fill(f64::NAN);
        out.multipliers.fill(f64::NAN);
        out.objective = f64::NAN;
        out.max_activation = f64::NAN;
        out.kkt = Kkt {
            primal: f64::NAN,
            dual: f64::NAN,
            complementarity: f64::NAN,
        };
        return Ok(());
    }
    for i in 0..n {
        out.activations[i] = sol.x[i].max(0.0);
    }
    for j in 0..k {
        out.free[j] = sol.x[n + j];
    }
    for row in 0..m {
        out.multipliers[row] = -sol.z[row];
    }
    if options.polish {
        // Interior-point LP solutions leave inactive variables at O(tol)
        // instead of zero: clear them before restoring the equations.
        let beta = out.activations.iter().copied().fold(0.0, f64::max);
        for a in out.activations.iter_mut() {
            if *a <= 1e-8 * beta.max(1.0) {
                *a = 0.0;
            }
        }
        let weights: Vec<f64> = out.activations.iter().copied().collect();
        polish(problem, &weights, out);
    }
    out.finish(problem);
    let beta = out.max_activation;
    // An overload stays an overload at reduced accuracy; a fit does not
    // become Solved.
    out.status = if beta > 1.0 + 1e-9 {
        Status::Overloaded
    } else {
        status
    };
    let kkt = kkt_residuals(
        problem,
        out.forces.as_slice(),
        out.free.as_slice(),
        out.multipliers.as_slice(),
    );
    let neg = out.activations.iter().fold(0.0_f64, |m, &a| m.max(-a));
    out.kkt = Kkt {
        primal: kkt.primal,
        dual: neg,
        complementarity: (sol.obj_val - sol.obj_val_dual).abs() / (1.0 + sol.obj_val.abs()),
    };
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn two_muscles() -> Problem {
        let c = DMatrix::from_row_slice(2, 3, &[0.04, 0.02, 0.03, 0.01, -0.03, 0.02]);
        let d = DMatrix::from_row_slice(2, 1, &[0.0, 1.0]);
        let r = DVector::from_vec(vec![12.0, 0.0]);
        let strength = DVector::from_vec(vec![1500.0, 800.0, 600.0]);
        let volume = DVector::from_vec(vec![4e-4, 2e-4, 1e-4]);
        Problem::new(c, d, r, strength, volume).unwrap()
    }

    /// The certificate accepts the optimum and rejects multipliers that are
    /// not the optimum's (their dual bound falls short) and a point that
    /// misses the equations.
    #[test]
    fn certificate_needs_the_gap_closed_and_the_equations_met() {
        let problem = two_muscles();
        let sol = ReferenceSolver::default().solve(&problem).unwrap();
        assert_eq!(sol.status, Status::Solved);
        assert!(certify(&problem, &sol));
        let bound = dual_bound(&problem, sol.multipliers.as_slice());
        assert!((sol.objective - bound).abs() <= 1e-9 * sol.objective);
        let mut off = sol.clone();
        off.multipliers *= 0.999;
        assert!(!certify(&problem, &off));
        let mut infeasible = sol.clone();
        infeasible.activations[0] *= 0.99;
        infeasible.finish(&problem);
        assert!(!certify(&problem, &infeasible));
    }

    /// Only a full-accuracy stop counts as Solved.
    #[test]
    fn clarabel_statuses_map_to_what_they_mean() {
        for (clarabel, genu) in [
            (SolverStatus::Solved, Status::Solved),
            (SolverStatus::AlmostSolved, Status::Inaccurate),
            (SolverStatus::PrimalInfeasible, Status::Infeasible),
            (SolverStatus::AlmostPrimalInfeasible, Status::Infeasible),
            (SolverStatus::MaxIterations, Status::MaxIterations),
            (SolverStatus::MaxTime, Status::MaxIterations),
            (SolverStatus::InsufficientProgress, Status::NumericalError),
            (SolverStatus::NumericalError, Status::NumericalError),
            (SolverStatus::DualInfeasible, Status::NumericalError),
        ] {
            assert_eq!(map_status(clarabel), genu, "{clarabel:?}");
        }
    }
}
