//! The fast default: Newton ascent on the concave dual of the criterion.
//!
//! Work in activations a_i = f_i / N_i with the cost scaled by 1 / V_ref,
//! V_ref the median volume: min sum v_i a_i^p, v_i = V_i / V_ref, s.t.
//! sum_i N_i c_i a_i + D w = r. (Scaled by the largest volume instead, a
//! reserve actuator's, 1e10 times a muscle's, the muscles' gradients sink
//! below the stopping tests and the solver stops short of the optimum.)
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
//! The dual is only once differentiable where a muscle switches on (for
//! p > 2 its curvature jumps from 0 to infinity at g = 0), and on problems
//! with nearly as many unbounded muscles as equations Newton can crawl,
//! switching muscles on and off. After 25 steps without convergence (12
//! above p = 3) a primal-dual interior-point phase (same d x d systems)
//! finds the neighbourhood of the solution, and a primal-dual Newton with
//! the active set it implies finishes to full accuracy; dual Newton takes
//! over again if that set proves wrong. About 3 % of random 44-muscle
//! problems with 6 to 30 equations need it at p = 3, a third at p = 4 and
//! 5, almost none of the model-sized ones (12 equations, 6 free).
//!
//! Overload certificate: every feasible a has cost <= sum v_i (since a <= 1),
//! so by weak duality phi(mu) > sum v_i proves that no point within the
//! bounds satisfies the equations. The min/max programme then runs.

use crate::dense::{cholesky, cholesky_solve, dot, norm_inf, PivotedQr};
use crate::problem::{pow, Problem, RecruitError};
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

impl FastOptions {
    /// Checks the options: `tol` finite and positive, `max_iter` at least
    /// 1; the error names the field and its value.
    pub fn validate(&self) -> Result<(), RecruitError> {
        crate::problem::check_limits(("tol", self.tol), ("max_iter", self.max_iter))
    }
}

/// Dual Newton recruitment with a preallocated workspace: after the first
/// solve of a given shape (n, m, k), solving does not allocate (except on
/// the overload and fallback paths, which call Clarabel).
#[derive(Debug, Clone, Default)]
pub struct FastSolver {
    /// Tolerances, iteration limit, warm start and fallback.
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
    /// m x d: orthonormal basis of the null space of D^T.
    q2: Vec<f64>,
    zl: Vec<f64>,
    zu: Vec<f64>,
    dzl: Vec<f64>,
    dzu: Vec<f64>,
    sig: Vec<f64>,
    rho: Vec<f64>,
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
            &mut self.zl,
            &mut self.zu,
            &mut self.dzl,
            &mut self.dzu,
            &mut self.sig,
            &mut self.rho,
        ] {
            v.resize(n, 0.0);
        }
        self.h.resize(m * m, 0.0);
        self.hfac.resize(m * m, 0.0);
        self.q2.resize(m * m, 0.0);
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
    /// A solver with these options and an empty workspace.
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
        let vref = problem.median_volume();
        let mut vsum = 0.0;
        for i in 0..n {
            ws.v[i] = problem.volume[i] / vref;
            vsum += ws.v[i];
        }
        // The null-space basis Q2 (m x d) explicitly: the reduced columns are
        // then short dot products, cheaper than m reflections per muscle.
        for l in 0..d {
            let q = &mut ws.q2[l * m..(l + 1) * m];
            q.fill(0.0);
            q[rank + l] = 1.0;
            ws.qr.apply_q(q);
        }
        // Reduced, strength-scaled columns b_i and right-hand side r~.
        let mut floor: f64 = 0.0;
        ws.dreg[..d].fill(0.0);
        let cs = problem.c.as_slice();
        for i in 0..n {
            let ni = problem.strength[i];
            let col = &cs[i * m..(i + 1) * m];
            let s = 1.0 / ((pw.p - 1.0) * pw.p * ws.v[i]);
            for l in 0..d {
                let bl = if rank == 0 {
                    col[l] * ni
                } else {
                    ni * dot(&ws.q2[l * m..(l + 1) * m], col)
                };
                ws.b[i * d + l] = bl;
                ws.dreg[l] += s * bl * bl;
            }
        }
        for l in 0..d {
            let s: f64 = (0..n).map(|i| ws.b[i * d + l].abs()).sum();
            floor = floor.max(s);
        }
        for l in 0..d {
            ws.rt[l] = dot(&ws.q2[l * m..(l + 1) * m], problem.r.as_slice());
        }
        let rnorm = norm_inf(problem.r.as_slice());
        let tol_abs = (opts.tol * (1.0 + rnorm)).max(16.0 * f64::EPSILON * (floor + rnorm));

        // Starting multipliers.
        if warm {
            for l in 0..d {
                ws.mu[l] = dot(&ws.q2[l * m..(l + 1) * m], &self.last_lambda) / vref;
            }
        } else {
            cold_start(ws, pw);
        }

        let max_first = opts.max_iter.min(newton_budget(pw.p));
        let (mut outcome, mut iterations) = newton(ws, pw, vsum, tol_abs, max_first);
        if matches!(outcome, Outcome::Failed) && opts.max_iter > max_first {
            // Slow progress (muscles switching on and off across many
            // steps): an interior-point phase finds the neighbourhood of the
            // solution, from which Newton converges fast.
            iterations += interior_point(ws, pw, tol_abs);
            let (finished, it) = active_set_newton(ws, pw, tol_abs);
            iterations += it;
            if finished && gap_closed(ws, pw) {
                outcome = Outcome::Converged;
            } else {
                let (o, it) = newton(ws, pw, vsum, tol_abs, opts.max_iter - max_first);
                outcome = o;
                iterations += it;
            }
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
        let lam = out.multipliers.as_mut_slice();
        lam.fill(0.0);
        for l in 0..d {
            let s = ws.mu[l] * vref;
            for (x, q) in lam.iter_mut().zip(&ws.q2[l * m..(l + 1) * m]) {
                *x += s * q;
            }
        }
        outcome
    }
}

/// Newton steps allowed before the interior-point phase takes over. Above
/// p = 3 the dual map a = (g / (p v))^(1/(p-1)) bends so sharply near zero
/// that slow Newton runs are common (a third of random 44-muscle problems at
/// p = 4 and 5 against 3 % at p = 3): hand over sooner there.
fn newton_budget(p: f64) -> usize {
    if p > 3.0 {
        12
    } else {
        25
    }
}

/// Safeguarded Newton ascent on the dual from `ws.mu`; leaves the last
/// iterate (and its activations and residual) in the workspace.
fn newton(
    ws: &mut Workspace,
    pw: Power,
    vsum: f64,
    tol_abs: f64,
    max_iter: usize,
) -> (Outcome, usize) {
    let (n, d) = (ws.n, ws.d);
    let mut phi = evaluate(
        &ws.b,
        d,
        &ws.v,
        pw,
        &ws.rt,
        &ws.mu,
        &mut ws.a,
        &mut ws.ap,
        &mut ws.res,
    );
    let mut delta = 1e-6;
    let mut outcome = Outcome::Failed;
    let mut iterations = 0;
    for _ in 0..max_iter {
        let rn = norm_inf(&ws.res[..d]);
        if rn.is_nan() {
            break;
        }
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
            (delta * 2.0).min(1.0)
        };
    }
    if matches!(outcome, Outcome::Failed) && norm_inf(&ws.res[..d]) <= tol_abs {
        outcome = Outcome::Converged;
    }
    (outcome, iterations)
}

/// Primal-dual interior point on the reduced problem
/// min sum v_i a_i^p, B a = r~, 0 <= a <= 1, from the current multipliers
/// and clamped activations. Each step eliminates the bound multipliers per
/// muscle and solves the d x d system (sum b_i b_i^T / S_i) dmu = ..., with
/// S_i = p (p-1) v_i a_i^(p-2) + z_lo/a + z_up/(1-a). It stops in the
/// neighbourhood of the solution (complementarity 1e-10) and leaves mu there
/// for Newton to finish; returns the number of steps.
fn interior_point(ws: &mut Workspace, pw: Power, tol_abs: f64) -> usize {
    let (n, d) = (ws.n, ws.d);
    let p = pw.p;
    for i in 0..n {
        ws.a[i] = ws.a[i].clamp(0.02, 0.98);
        ws.zl[i] = 1.0;
        ws.zu[i] = 1.0;
    }
    let sigma = 0.1;
    let mut steps = 0;
    for _ in 0..100 {
        // Residuals and the barrier parameter.
        ws.res[..d].copy_from_slice(&ws.rt[..d]);
        let mut tau = 0.0;
        let mut rd_max: f64 = 0.0;
        for i in 0..n {
            let bi = &ws.b[i * d..(i + 1) * d];
            for (r, bk) in ws.res[..d].iter_mut().zip(bi) {
                *r -= ws.a[i] * bk;
            }
            let g = dot(bi, &ws.mu[..d]);
            let grad = p * ws.v[i] * pow(ws.a[i], p - 1.0);
            ws.rho[i] = grad - g; // stationarity without the bound multipliers
            rd_max = rd_max.max((grad - g - ws.zl[i] + ws.zu[i]).abs());
            tau += ws.zl[i] * ws.a[i] + ws.zu[i] * (1.0 - ws.a[i]);
        }
        tau /= 2.0 * n as f64;
        let rp = norm_inf(&ws.res[..d]);
        if tau <= 1e-10 && rd_max <= 1e-9 && rp <= 1e3 * tol_abs {
            break;
        }
        steps += 1;
        let st = sigma * tau;
        ws.h[..d * d].fill(0.0);
        ws.tmp[..d].copy_from_slice(&ws.res[..d]);
        for i in 0..n {
            let a = ws.a[i];
            let s = p * (p - 1.0) * ws.v[i] * pow(a, p - 2.0) + ws.zl[i] / a + ws.zu[i] / (1.0 - a);
            ws.sig[i] = s;
            let rho = -ws.rho[i] + st / a - st / (1.0 - a);
            ws.rho[i] = rho;
            let bi = &ws.b[i * d..(i + 1) * d];
            let w = 1.0 / s;
            for c in 0..d {
                let wc = w * bi[c];
                ws.tmp[c] -= wc * rho;
                let hc = &mut ws.h[c * d..(c + 1) * d];
                for row in c..d {
                    hc[row] += wc * bi[row];
                }
            }
        }
        let trace: f64 = (0..d).map(|l| ws.h[l * d + l]).sum();
        for l in 0..d {
            ws.h[l * d + l] += 1e-14 * trace / d as f64 + f64::MIN_POSITIVE;
        }
        if !cholesky(&mut ws.h[..d * d], d) {
            break;
        }
        cholesky_solve(&ws.h[..d * d], d, &mut ws.tmp[..d]);
        // Directions and the step to the boundary.
        let mut alpha: f64 = 1.0;
        for i in 0..n {
            let (a, zl, zu) = (ws.a[i], ws.zl[i], ws.zu[i]);
            let da = (ws.rho[i] + dot(&ws.b[i * d..(i + 1) * d], &ws.tmp[..d])) / ws.sig[i];
            let dzl = (st - zl * a - zl * da) / a;
            let dzu = (st - zu * (1.0 - a) + zu * da) / (1.0 - a);
            ws.rho[i] = da;
            ws.dzl[i] = dzl;
            ws.dzu[i] = dzu;
            if da < 0.0 {
                alpha = alpha.min(-a / da);
            } else if da > 0.0 {
                alpha = alpha.min((1.0 - a) / da);
            }
            if dzl < 0.0 {
                alpha = alpha.min(-zl / dzl);
            }
            if dzu < 0.0 {
                alpha = alpha.min(-zu / dzu);
            }
        }
        let alpha = (0.995 * alpha).min(1.0);
        for i in 0..n {
            // Keep 1 - a representable: an overloaded problem drives a to 1.
            ws.a[i] = (ws.a[i] + alpha * ws.rho[i]).clamp(f64::MIN_POSITIVE, 1.0 - f64::EPSILON);
            ws.zl[i] += alpha * ws.dzl[i];
            ws.zu[i] += alpha * ws.dzu[i];
        }
        if !alpha.is_finite() || ws.mu[..d].iter().any(|x| !x.is_finite()) {
            break;
        }
        for l in 0..d {
            ws.mu[l] += alpha * ws.tmp[l];
        }
    }
    steps
}

/// Finishes from the interior-point iterate with the active set it implies
/// (a muscle is unbounded when its activation exceeds both bound
/// multipliers' complementary slack): primal-dual Newton on
///   p v_i a_i^(p-1) - b_i^T mu = 0 (i unbounded),  B a = r~
/// in Schur form (sum over unbounded b_i b_i^T / H_i) dmu = ..., H_i the
/// curvature. Unlike the dual map a(mu), a_i is a variable here, so a muscle
/// with a barely positive gradient is not switched off by rounding. A muscle
/// whose step crosses a bound is fixed there; one whose multiplier has the
/// wrong sign at convergence is freed again (a few rounds). Returns whether
/// it converged to an optimal point and its steps.
fn active_set_newton(ws: &mut Workspace, pw: Power, tol_abs: f64) -> (bool, usize) {
    let (n, d) = (ws.n, ws.d);
    let p = pw.p;
    // ap > 0 marks the unbounded muscles; bounded ones snap to their bound.
    for i in 0..n {
        let a = ws.a[i];
        if ws.zl[i] >= a {
            ws.a[i] = 0.0;
            ws.ap[i] = 0.0;
        } else if ws.zu[i] >= 1.0 - a {
            ws.a[i] = 1.0;
            ws.ap[i] = 0.0;
        } else {
            ws.ap[i] = 1.0;
        }
    }
    let mut steps = 0;
    for _round in 0..6 {
        let mut converged = false;
        for _ in 0..20 {
            ws.res[..d].copy_from_slice(&ws.rt[..d]);
            let mut stat: f64 = 0.0;
            for i in 0..n {
                let bi = &ws.b[i * d..(i + 1) * d];
                for (r, bk) in ws.res[..d].iter_mut().zip(bi) {
                    *r -= ws.a[i] * bk;
                }
                if ws.ap[i] > 0.0 {
                    let g = dot(bi, &ws.mu[..d]);
                    let e = p * ws.v[i] * pow(ws.a[i], p - 1.0) - g;
                    ws.rho[i] = e;
                    stat = stat.max(e.abs() / (1.0 + g.abs() / p));
                }
            }
            let rp = norm_inf(&ws.res[..d]);
            // A muscle of median volume has gradients up to p: 1e-13 p is
            // their rounding floor with a margin (a tighter test can stall
            // near saturation); larger gradients (large volumes, reserves)
            // are measured relative to their size.
            if rp <= tol_abs && stat <= 1e-13 * p {
                converged = true;
                break;
            }
            steps += 1;
            // (B_I H^-1 B_I^T) dmu = rp + B_I H^-1 e,  da = (b^T dmu - e) / H.
            ws.h[..d * d].fill(0.0);
            ws.tmp[..d].copy_from_slice(&ws.res[..d]);
            for i in 0..n {
                if ws.ap[i] == 0.0 {
                    continue;
                }
                let hi = p * (p - 1.0) * ws.v[i] * pow(ws.a[i], p - 2.0);
                ws.sig[i] = hi;
                let w = 1.0 / hi;
                let bi = &ws.b[i * d..(i + 1) * d];
                for c in 0..d {
                    let wc = w * bi[c];
                    ws.tmp[c] += wc * ws.rho[i];
                    let hc = &mut ws.h[c * d..(c + 1) * d];
                    for row in c..d {
                        hc[row] += wc * bi[row];
                    }
                }
            }
            if !cholesky(&mut ws.h[..d * d], d) {
                return (false, steps);
            }
            cholesky_solve(&ws.h[..d * d], d, &mut ws.tmp[..d]);
            for i in 0..n {
                if ws.ap[i] == 0.0 {
                    continue;
                }
                let da = (dot(&ws.b[i * d..(i + 1) * d], &ws.tmp[..d]) - ws.rho[i]) / ws.sig[i];
                let next = ws.a[i] + da;
                if next <= 0.0 {
                    ws.a[i] = 0.0;
                    ws.ap[i] = 0.0;
                } else if next >= 1.0 {
                    ws.a[i] = 1.0;
                    ws.ap[i] = 0.0;
                } else {
                    ws.a[i] = next;
                }
            }
            for l in 0..d {
                ws.mu[l] += ws.tmp[l];
            }
        }
        if !converged {
            return (false, steps);
        }
        // Optimal only if every bounded muscle's multiplier has the right
        // sign; free the ones that do not and go on.
        let mut changed = false;
        for i in 0..n {
            if ws.ap[i] > 0.0 {
                continue;
            }
            let g = dot(&ws.b[i * d..(i + 1) * d], &ws.mu[..d]);
            let pv = p * ws.v[i];
            let wrong = if ws.a[i] == 0.0 {
                g > 1e-12 * pv
            } else {
                g < pv * (1.0 - 1e-12)
            };
            if wrong {
                let (a, _, _) = pw.muscle(g.max(0.0), ws.v[i]);
                ws.a[i] = a.clamp(1e-9, 1.0 - 1e-9);
                ws.ap[i] = 1.0;
                changed = true;
            }
        }
        if !changed {
            return (true, steps);
        }
    }
    (false, steps)
}

/// Whether the active-set point (feasible: its stopping test holds the
/// equations) is the optimum: its criterion within 1e-9 (relative) of the
/// dual at its multipliers, a lower bound on the optimum. Its stationarity
/// test alone has let a point 4e-5 above the optimum through.
fn gap_closed(ws: &mut Workspace, pw: Power) -> bool {
    let (n, d) = (ws.n, ws.d);
    let phi = evaluate(
        &ws.b,
        d,
        &ws.v[..n],
        pw,
        &ws.rt,
        &ws.mu,
        &mut ws.a_try,
        &mut ws.ap_try,
        &mut ws.res_try,
    );
    let primal: f64 = (0..n).map(|i| ws.v[i] * pow(ws.a[i], pw.p)).sum();
    primal - phi <= 1e-9 * primal.abs() + f64::MIN_POSITIVE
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
        self.options.validate()?;
        problem.validate()?;
        out.resize_for(problem);
        let mut outcome = self.run(problem, out);
        if matches!(outcome, Outcome::Converged)
            && !(out
                .activations
                .iter()
                .chain(out.free.iter())
                .chain(out.multipliers.iter())
                .all(|x| x.is_finite()))
        {
            outcome = Outcome::Failed;
        }
        match outcome {
            Outcome::Converged => {
                out.status = Status::Solved;
                out.method = Method::DualNewton;
                out.finish(problem);
                self.last_lambda.clear();
                self.last_lambda
                    .extend_from_slice(out.multipliers.as_slice());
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
