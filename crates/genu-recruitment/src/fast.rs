//! The fast default: Newton ascent on the concave dual of the criterion.
//!
//! Work in activations a_i = f_i / N_i with the cost scaled by 1 / max V:
//! min sum v_i a_i^p, v_i = V_i / max V, s.t. sum_i N_i c_i a_i + D w = r.
//! Stationarity in w gives D^T lambda = 0, so lambda = Q2 mu with Q2 a basis
//! of the null space of D^T (pivoted Householder QR of D); the equations
//! projected on it, B a = r~ with b_i = Q2^T N_i c_i and r~ = Q2^T r, no
//! longer involve w. For fixed mu each muscle minimises v a^p - g a over
//! [0, 1], g = b_i^T mu, in closed form: a_i = clamp((g / (p v_i))^(1/(p-1)), 0, 1).
//! The dual phi(mu) = mu^T r~ - sum h_i(g_i), h_i the conjugate of the
//! bounded cost, is concave with gradient r~ - B a(mu) (the primal residual)
//! and negative Hessian sum over unbounded muscles of a_i' b_i b_i^T,
//! a_i' = a_i / ((p - 1) g_i). Newton with a Levenberg term and an Armijo
//! line search on phi converges globally; near the solution the active set
//! is fixed and convergence is quadratic.
//!
//! Overload certificate: every feasible a has cost <= sum v_i (since a <= 1),
//! so by weak duality phi(mu) > sum v_i proves that no point within the
//! bounds satisfies the equations. The min/max programme then runs.

use crate::dense::{cholesky, cholesky_solve, dot, norm_inf, PivotedQr};
use crate::problem::{Problem, RecruitError};
use crate::reference::{solve_min_max, ReferenceOptions, ReferenceSolver};
use crate::solution::{Method, Solution, Status};
use crate::Recruiter;

/// Settings of the dual Newton solver.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FastOptions {
    /// Stop when |C f + D w - r|_inf <= tol (1 + |r|_inf), or at the
    /// rounding floor of that residual if it is higher.
    pub tol: f64,
    /// Newton steps before giving up.
    pub max_iter: usize,
    /// Start from the multipliers of the previous solve with the same shape.
    pub warm_start: bool,
    /// When Newton fails on a problem that is not overloaded, solve it with
    /// the Clarabel reference instead of returning `MaxIterations`.
    pub fallback: bool,
}

impl Default for FastOptions {
    fn default() -> Self {
        FastOptions {
            tol: 1e-12,
            max_iter: 100,
            warm_start: true,
            fallback: true,
        }
    }
}

/// Dual Newton recruitment with a preallocated workspace: after the first
/// solve of a given shape (n, m, k), solving does not allocate (except on
/// the overload and fallback paths, which call Clarabel).
#[derive(Debug, Clone, Default)]
pub struct FastSolver {
    pub options: FastOptions,
    ws: Workspace,
    /// Multipliers of the last successful solve (original units), for warm start.
    last_lambda: Vec<f64>,
    have_last: bool,
}

#[derive(Debug, Clone, Default)]
struct Workspace {
    n: usize,
    m: usize,
    k: usize,
    d: usize,
    qr: PivotedQr,
    /// d x n, column i = b_i.
    b: Vec<f64>,
    rt: Vec<f64>,
    v: Vec<f64>,
    /// Levenberg scaling: diagonal of sum_i s_i b_i b_i^T with s_i the
    /// curvature a muscle has at full activation.
    dreg: Vec<f64>,
    mu: Vec<f64>,
    mu_try: Vec<f64>,
    dmu: Vec<f64>,
    res: Vec<f64>,
    res_try: Vec<f64>,
    a: Vec<f64>,
    a_try: Vec<f64>,
    ap: Vec<f64>,
    ap_try: Vec<f64>,
    h: Vec<f64>,
    hfac: Vec<f64>,
    tmp: Vec<f64>,
    tmp2: Vec<f64>,
}

impl Workspace {
    fn shape(&mut self, n: usize, m: usize, k: usize) {
        if (self.n, self.m, self.k) == (n, m, k) && !self.tmp.is_empty() {
            return;
        }
        self.n = n;
        self.m = m;
        self.k = k;
        self.qr.resize(m, k);
        self.b.resize(m * n, 0.0);
        for v in [
            &mut self.rt,
            &mut self.dreg,
            &mut self.mu,
            &mut self.mu_try,
            &mut self.dmu,
            &mut self.res,
            &mut self.res_try,
            &mut self.tmp,
            &mut self.tmp2,
        ] {
            v.resize(m.max(1), 0.0);
        }
        for v in [
            &mut self.v,
            &mut self.a,
            &mut self.a_try,
            &mut self.ap,
            &mut self.ap_try,
        ] {
            v.resize(n, 0.0);
        }
        self.h.resize(m * m, 0.0);
        self.hfac.resize(m * m, 0.0);
    }
}

/// The per-muscle closed form: activation, its derivative with respect to
/// g, and the conjugate h(g) = max over [0, 1] of g a - v a^p.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Power {
    p: f64,
    inv_pm1: f64,
}

impl Power {
    pub(crate) fn new(p: f64) -> Self {
        Power {
            p,
            inv_pm1: 1.0 / (p - 1.0),
        }
    }

    #[inline]
    fn root(&self, u: f64) -> f64 {
        // u^(1/(p-1)), with the integer powers done without powf.
        if self.p == 3.0 {
            u.sqrt()
        } else if self.p == 2.0 {
            u
        } else if self.p == 4.0 {
            u.cbrt()
        } else if self.p == 5.0 {
            u.sqrt().sqrt()
        } else {
            u.powf(self.inv_pm1)
        }
    }

    #[inline]
    pub(crate) fn muscle(&self, g: f64, v: f64) -> (f64, f64, f64) {
        if g <= 0.0 {
            return (0.0, 0.0, 0.0);
        }
        let a = self.root(g / (self.p * v));
        if a >= 1.0 {
            (1.0, 0.0, g - v)
        } else {
            (a, a * self.inv_pm1 / g, g * a * (1.0 - 1.0 / self.p))
        }
    }
}

/// phi(mu) with the activations, their slopes and the residual r~ - B a.
#[allow(clippy::too_many_arguments)]
#[inline]
fn evaluate(
    b: &[f64],
    d: usize,
    v: &[f64],
    pw: Power,
    rt: &[f64],
    mu: &[f64],
    a: &mut [f64],
    ap: &mut [f64],
    res: &mut [f64],
) -> f64 {
    res[..d].copy_from_slice(&rt[..d]);
    let mut phi = dot(&mu[..d], &rt[..d]);
    for i in 0..v.len() {
        let bi = &b[i * d..(i + 1) * d];
        let g = dot(bi, &mu[..d]);
        let (ai, api, hi) = pw.muscle(g, v[i]);
        a[i] = ai;
        ap[i] = api;
        phi -= hi;
        if ai != 0.0 {
            for (r, bk) in res[..d].iter_mut().zip(bi) {
                *r -= ai * bk;
            }
        }
    }
    phi
}

enum Outcome {
    Converged,
    Overloaded,
    Failed,
}

impl FastSolver {
    pub fn new(options: FastOptions) -> Self {
        FastSolver {
            options,
            ..Default::default()
        }
    }

    /// Forgets the multipliers kept for warm start: the next solve starts cold.
    pub fn reset(&mut self) {
        self.have_last = false;
    }

    /// Sets the multipliers the next solve starts from (length m, in the
    /// units of [`Solution::multipliers`]).
    pub fn set_warm_start(&mut self, lambda: &[f64]) {
        self.last_lambda.clear();
        self.last_lambda.extend_from_slice(lambda);
        self.have_last = true;
    }

    fn run(&mut self, problem: &Problem, out: &mut Solution) -> Outcome {
        let (n, m, k) = (problem.muscles(), problem.equations(), problem.free());
        let pw = Power::new(problem.power);
        let opts = self.options;
        let warm = opts.warm_start && self.have_last && self.last_lambda.len() == m;
        let ws = &mut self.ws;
        ws.shape(n, m, k);
        ws.qr.factor(problem.d.as_slice());
        let rank = ws.qr.rank;
        let d = m - rank;
        ws.d = d;
        let vmax = problem.volume.iter().copied().fold(0.0, f64::max);
        let mut vsum = 0.0;
        for i in 0..n {
            ws.v[i] = problem.volume[i] / vmax;
            vsum += ws.v[i];
        }
        // Reduced, strength-scaled columns b_i and right-hand side r~.
        let mut floor: f64 = 0.0;
        ws.dreg[..d].fill(0.0);
        for i in 0..n {
            let ni = problem.strength[i];
            let col = problem.c.column(i);
            for row in 0..m {
                ws.tmp[row] = col[row] * ni;
            }
            ws.qr.apply_qt(&mut ws.tmp[..m]);
            let s = 1.0 / ((pw.p - 1.0) * pw.p * ws.v[i]);
            for l in 0..d {
                let bl = ws.tmp[rank + l];
                ws.b[i * d + l] = bl;
                ws.dreg[l] += s * bl * bl;
            }
        }
        for l in 0..d {
            let s: f64 = (0..n).map(|i| ws.b[i * d + l].abs()).sum();
            floor = floor.max(s);
        }
        ws.tmp[..m].copy_from_slice(problem.r.as_slice());
        ws.qr.apply_qt(&mut ws.tmp[..m]);
        ws.rt[..d].copy_from_slice(&ws.tmp[rank..m]);
        let rnorm = norm_inf(problem.r.as_slice());
        let tol_abs = (opts.tol * (1.0 + rnorm)).max(16.0 * f64::EPSILON * (floor + rnorm));

        // Starting multipliers.
        if warm {
            ws.tmp[..m].copy_from_slice(&self.last_lambda);
            ws.qr.apply_qt(&mut ws.tmp[..m]);
            for l in 0..d {
                ws.mu[l] = ws.tmp[rank + l] / vmax;
            }
        } else {
            cold_start(ws, pw);
        }

        let mut phi = evaluate(
            &ws.b, d, &ws.v, pw, &ws.rt, &ws.mu, &mut ws.a, &mut ws.ap, &mut ws.res,
        );
        let mut delta = 1e-6;
        let mut outcome = Outcome::Failed;
        let mut iterations = 0;
        for _ in 0..opts.max_iter {
            let rn = norm_inf(&ws.res[..d]);
            if rn <= tol_abs {
                outcome = Outcome::Converged;
                break;
            }
            let mr = dot(&ws.mu[..d], &ws.rt[..d]).abs();
            if phi > vsum + 1e-9 * (vsum + mr + phi.abs()) {
                outcome = Outcome::Overloaded;
                break;
            }
            iterations += 1;
            // Negative Hessian (lower triangle) of the unbounded muscles.
            ws.h[..d * d].fill(0.0);
            for i in 0..n {
                let api = ws.ap[i];
                if api == 0.0 {
                    continue;
                }
                let bi = &ws.b[i * d..(i + 1) * d];
                for c in 0..d {
                    let s = api * bi[c];
                    let hc = &mut ws.h[c * d..(c + 1) * d];
                    for row in c..d {
                        hc[row] += s * bi[row];
                    }
                }
            }
            // Levenberg term, enlarged until the factorisation succeeds.
            let mut factored = false;
            for _ in 0..20 {
                ws.hfac[..d * d].copy_from_slice(&ws.h[..d * d]);
                for l in 0..d {
                    ws.hfac[l * d + l] += delta * ws.dreg[l].max(f64::MIN_POSITIVE);
                }
                if cholesky(&mut ws.hfac[..d * d], d) {
                    factored = true;
                    break;
                }
                delta *= 100.0;
            }
            if !factored {
                break;
            }
            ws.dmu[..d].copy_from_slice(&ws.res[..d]);
            cholesky_solve(&ws.hfac[..d * d], d, &mut ws.dmu[..d]);
            let slope = dot(&ws.res[..d], &ws.dmu[..d]);
            // Backtracking on phi, with quadratic interpolation.
            let mut t = 1.0;
            let mut accepted = false;
            let tiny_slope = slope <= 1e-13 * (1.0 + phi.abs());
            for _ in 0..60 {
                for l in 0..d {
                    ws.mu_try[l] = ws.mu[l] + t * ws.dmu[l];
                }
                let phi_t = evaluate(
                    &ws.b,
                    d,
                    &ws.v,
                    pw,
                    &ws.rt,
                    &ws.mu_try,
                    &mut ws.a_try,
                    &mut ws.ap_try,
                    &mut ws.res_try,
                );
                let armijo = phi_t >= phi + 1e-4 * t * slope;
                // At the rounding floor of phi, a smaller residual is the only
                // usable sign of progress.
                let smaller = tiny_slope && norm_inf(&ws.res_try[..d]) < 0.5 * rn;
                if phi_t.is_finite() && (armijo || smaller) {
                    phi = phi_t;
                    std::mem::swap(&mut ws.mu, &mut ws.mu_try);
                    std::mem::swap(&mut ws.a, &mut ws.a_try);
                    std::mem::swap(&mut ws.ap, &mut ws.ap_try);
                    std::mem::swap(&mut ws.res, &mut ws.res_try);
                    accepted = true;
                    break;
                }
                // Maximiser of the parabola through phi(0), phi'(0), phi(t).
                let dec = phi - phi_t + slope * t;
                let t_q = if dec > 0.0 && dec.is_finite() {
                    0.5 * slope * t * t / dec
                } else {
                    0.1 * t
                };
                t = t_q.clamp(0.1 * t, 0.5 * t);
            }
            if !accepted {
                // No progress possible: accept as converged only near the floor.
                if rn <= 1e3 * tol_abs {
                    outcome = Outcome::Converged;
                }
                break;
            }
            delta = if t == 1.0 {
                (delta * 0.1).max(1e-14)
            } else {
                (delta * 10.0).min(1e4)
            };
        }
        out.iterations = iterations;
        // Recover f, w, lambda from the last iterate (the solution when converged).
        for i in 0..n {
            out.activations[i] = ws.a[i];
        }
        for row in 0..m {
            let mut s = problem.r[row];
            for i in 0..n {
                s -= problem.c[(row, i)] * problem.strength[i] * ws.a[i];
            }
            ws.tmp[row] = s;
        }
        ws.qr.apply_qt(&mut ws.tmp[..m]);
        ws.qr
            .solve_r(&ws.tmp[..m], out.free.as_mut_slice(), &mut ws.tmp2[..m]);
        ws.tmp[..rank].fill(0.0);
        for l in 0..d {
            ws.tmp[rank + l] = ws.mu[l] * vmax;
        }
        ws.qr.apply_q(&mut ws.tmp[..m]);
        out.multipliers.as_mut_slice().copy_from_slice(&ws.tmp[..m]);
        outcome
    }
}

/// Cold start: the multipliers of the unbounded, sign-free p = 2 problem
/// (a = B^T mu / (2 v)), then scaled so that a typical muscle gets the
/// activation it had there under the actual power.
fn cold_start(ws: &mut Workspace, pw: Power) {
    let (n, d) = (ws.n, ws.d);
    if d == 0 {
        return;
    }
    ws.h[..d * d].fill(0.0);
    let mut trace = 0.0;
    for i in 0..n {
        let s = 0.5 / ws.v[i];
        let bi = &ws.b[i * d..(i + 1) * d];
        for c in 0..d {
            for row in c..d {
                ws.h[c * d + row] += s * bi[c] * bi[row];
            }
            trace += s * bi[c] * bi[c];
        }
    }
    let reg = 1e-10 * trace / d as f64 + f64::MIN_POSITIVE;
    for l in 0..d {
        ws.h[l * d + l] += reg;
    }
    ws.mu[..d].copy_from_slice(&ws.rt[..d]);
    if !cholesky(&mut ws.h[..d * d], d) {
        ws.mu[..d].fill(0.0);
        return;
    }
    cholesky_solve(&ws.h[..d * d], d, &mut ws.mu[..d]);
    // RMS of the positive activations of that solution.
    let (mut s2, mut cnt) = (0.0, 0usize);
    for i in 0..n {
        let g = dot(&ws.b[i * d..(i + 1) * d], &ws.mu[..d]);
        if g > 0.0 {
            let a = g / (2.0 * ws.v[i]);
            s2 += a * a;
            cnt += 1;
        }
    }
    if cnt == 0 {
        return;
    }
    let abar = (s2 / cnt as f64).sqrt().clamp(1e-3, 1.0);
    let scale = 0.5 * pw.p * abar.powf(pw.p - 2.0);
    for l in 0..d {
        ws.mu[l] *= scale;
    }
}

impl Recruiter for FastSolver {
    fn solve_into(&mut self, problem: &Problem, out: &mut Solution) -> Result<(), RecruitError> {
        problem.validate()?;
        out.resize_for(problem);
        match self.run(problem, out) {
            Outcome::Converged => {
                out.status = Status::Solved;
                out.method = Method::DualNewton;
                out.finish(problem);
                self.last_lambda.clear();
                self.last_lambda.extend_from_slice(out.multipliers.as_slice());
                self.have_last = true;
                Ok(())
            }
            Outcome::Overloaded => {
                let newton = out.iterations;
                solve_min_max(problem, &ReferenceOptions::default(), out)?;
                out.iterations += newton;
                Ok(())
            }
            Outcome::Failed => {
                // Keep the last iterate unless the problem is overloaded or
                // the reference can solve it.
                let newton = out.iterations;
                out.status = Status::MaxIterations;
                out.method = Method::DualNewton;
                out.finish(problem);
                let mut other = Solution::default();
                solve_min_max(problem, &ReferenceOptions::default(), &mut other)?;
                if matches!(other.status, Status::Overloaded | Status::Infeasible) {
                    other.iterations += newton;
                    *out = other;
                } else if self.options.fallback {
                    ReferenceSolver::default().solve_into(problem, &mut other)?;
                    if other.status == Status::Solved {
                        other.iterations += newton;
                        *out = other;
                        self.set_warm_start(out.multipliers.as_slice());
                    }
                }
                Ok(())
            }
        }
    }
}
