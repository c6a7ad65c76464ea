//! The damped Newton method shared by the passive knee and FDK.
//!
//! Steps are clipped to [`SolveOptions::max_step`] (m, translations) and
//! [`SolveOptions::max_angle_step`] (rad, angles), then a backtracking line search on the scaled residual norm
//! (moments scaled by force tolerance over moment tolerance, so that both
//! weigh as their tolerances); a step that finds no decrease is retried with
//! Levenberg-Marquardt damping of growing weight. Iteration and CPU-time
//! limits end a solve that cannot converge: it returns its last point,
//! flagged, never hangs.

use cpu_time::ThreadTime;

use nalgebra::{DMatrix, DVector};

use crate::SolveOptions;

/// One evaluation of a residual, as Newton's method needs it.
pub trait NewtonPoint {
    /// The residual (N for force components, N m for the others).
    fn residual(&self) -> &DVector<f64>;
    /// Its Jacobian, when the evaluation was asked for one.
    fn jacobian(&self) -> Option<&DMatrix<f64>>;
    /// The load that sets the relative tolerance (sum of contact force magnitudes, N).
    fn load(&self) -> f64;
}

/// Why a solve stopped without converging.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum StopReason {
    /// The residual holds a NaN or an infinity.
    NotFinite,
    /// [`SolveOptions::max_iterations`] reached.
    IterationLimit,
    /// [`SolveOptions::time_limit`] reached.
    TimeLimit,
    /// Neither the line search nor damping found a smaller residual.
    NoDescent,
    /// Converged, but farther from the model's pose than a caller's range
    /// allows (FDK: a dislocated knee is no answer).
    OutsideRange,
}

impl std::fmt::Display for StopReason {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            StopReason::NotFinite => "the residual is not finite",
            StopReason::IterationLimit => "iteration limit",
            StopReason::TimeLimit => "time limit",
            StopReason::NoDescent => "no step decreases the residual",
            StopReason::OutsideRange => "outside the FDK range of the model's pose",
        })
    }
}

/// How a solve ended.
#[derive(Debug, Clone)]
pub struct Outcome<E> {
    /// The last iterate (the solution when converged).
    pub z: DVector<f64>,
    /// The evaluation at `z`.
    pub point: E,
    /// Whether the tolerances were met.
    pub converged: bool,
    /// Iterations taken.
    pub iterations: usize,
    /// Residual evaluations.
    pub evaluations: usize,
    /// Largest force component of the residual at `z` (N).
    pub force: f64,
    /// Largest moment component at `z` (N m).
    pub moment: f64,
    /// The force tolerance at `z` (N; grown with the load).
    pub force_tolerance: f64,
    /// The moment tolerance at `z` (N m).
    pub moment_tolerance: f64,
    /// Why it stopped when not converged.
    pub stop: Option<StopReason>,
}

/// Largest force and moment components of a residual.
pub fn residual_norms(tau: &DVector<f64>, is_force: &dyn Fn(usize) -> bool) -> (f64, f64) {
    let (mut f, mut m) = (0.0f64, 0.0f64);
    for (i, t) in tau.iter().enumerate() {
        if is_force(i) {
            f = f.max(t.abs());
        } else {
            m = m.max(t.abs());
        }
    }
    (f, m)
}

/// The tolerances (N, N m) at a load (N).
pub fn tolerances(options: &SolveOptions, load: f64) -> (f64, f64) {
    let grow = (options.relative_tolerance * load / options.force_tolerance).max(1.0);
    (
        options.force_tolerance * grow,
        options.moment_tolerance * grow,
    )
}

/// Solves residual(z) = 0 from `start`. `evaluate(z, with_jacobian)`
/// returns the residual there (with its Jacobian when asked).
pub fn solve<E: NewtonPoint>(
    start: &[f64],
    is_force: &dyn Fn(usize) -> bool,
    options: &SolveOptions,
    mut evaluate: impl FnMut(&[f64], bool) -> E,
) -> Outcome<E> {
    // The limit counts this thread's CPU time, not wall time, so a frame
    // fails on time alike on an idle and a loaded machine.
    let t0 = ThreadTime::now();
    let nz = start.len();
    let ratio = options.force_tolerance / options.moment_tolerance;
    let weights = DVector::from_fn(nz, |i, _| if is_force(i) { 1.0 } else { ratio });
    let merit = |tau: &DVector<f64>| tau.component_mul(&weights).norm_squared();
    let mut z = DVector::from_column_slice(start);
    let mut e = evaluate(z.as_slice(), true);
    let mut evaluations = 1;
    let mut iterations = 0;
    loop {
        let (fr, mr) = residual_norms(e.residual(), is_force);
        let (ft, mt) = tolerances(options, e.load());
        let finite = e.residual().iter().all(|x| x.is_finite());
        let stop = if !finite {
            Some(StopReason::NotFinite)
        } else if fr <= ft && mr <= mt {
            return Outcome {
                z,
                point: e,
                converged: true,
                iterations,
                evaluations,
                force: fr,
                moment: mr,
                force_tolerance: ft,
                moment_tolerance: mt,
                stop: None,
            };
        } else if iterations >= options.max_iterations {
            Some(StopReason::IterationLimit)
        } else if options.time_limit.is_some_and(|l| t0.elapsed() > l) {
            Some(StopReason::TimeLimit)
        } else {
            None
        };
        if stop.is_some() {
            return Outcome {
                z,
                point: e,
                converged: false,
                iterations,
                evaluations,
                force: fr,
                moment: mr,
                force_tolerance: ft,
                moment_tolerance: mt,
                stop,
            };
        }
        iterations += 1;
        let h = e
            .jacobian()
            .cloned()
            .unwrap_or_else(|| DMatrix::zeros(nz, nz));
        let tau = e.residual().clone();
        let m0 = merit(&tau);
        // Newton step, then Levenberg-Marquardt steps of growing damping on
        // the weighted system when it finds no decrease.
        let wh = DMatrix::from_fn(nz, nz, |i, j| weights[i] * h[(i, j)]);
        let wt = tau.component_mul(&weights);
        let scale = wh.norm_squared() / nz as f64;
        let mut accepted = None;
        for attempt in 0..6 {
            let dz = if attempt == 0 {
                h.clone().lu().solve(&(-&tau))
            } else {
                let mu = scale * 10f64.powi(2 * attempt - 8);
                let a = wh.transpose() * &wh + DMatrix::identity(nz, nz) * mu.max(1e-300);
                a.cholesky().map(|c| c.solve(&(-(wh.transpose() * &wt))))
            };
            let Some(mut dz) = dz.filter(|d| d.iter().all(|x| x.is_finite())) else {
                continue;
            };
            // Scaled so that no translation moves more than max_step and no
            // angle more than max_angle_step.
            let scale = (0..nz)
                .map(|i| if is_force(i) { options.max_step } else { options.max_angle_step } / dz[i].abs())
                .fold(1.0f64, f64::min);
            dz *= scale;
            // The full step is tried with the Jacobian (it is usually
            // accepted, and then serves the next iteration as is).
            let mut alpha = 1.0;
            for trial in 0..8 {
                let zt = &z + &dz * alpha;
                let full = trial == 0;
                let et = evaluate(zt.as_slice(), full);
                evaluations += 1;
                if merit(et.residual()) < (1.0 - 1e-4 * alpha) * m0 {
                    accepted = Some((zt, full.then_some(et)));
                    break;
                }
                alpha *= 0.5;
            }
            if accepted.is_some() {
                break;
            }
        }
        let Some((zn, en)) = accepted else {
            return Outcome {
                z,
                point: e,
                converged: false,
                iterations,
                evaluations,
                force: fr,
                moment: mr,
                force_tolerance: ft,
                moment_tolerance: mt,
                stop: Some(StopReason::NoDescent),
            };
        };
        z = zn;
        e = match en {
            Some(en) => en,
            None => {
                evaluations += 1;
                evaluate(z.as_slice(), true)
            }
        };
    }
}
