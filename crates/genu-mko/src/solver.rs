//! The per-frame problem: min over q of sum_m w_m |x_m(q) - x_m^meas|^2.
//!
//! Coordinates fall in three roles. *Free* ones are solved; *coupled* ones
//! follow a curve of a driver coordinate (the knee's secondary and patellar
//! coordinates as functions of knee flexion), so the driver's Jacobian column
//! gains `J_c f_c'(q_driver)`; *held* ones stay at a value (locked, unseen by
//! any marker, or held by the configuration). The solver is Levenberg-Marquardt
//! (Marquardt's diagonal scaling) on the analytic Jacobian of
//! `genu_kinematics::point_jacobian`, warm-started from the previous frame, with
//! the ranges of clamped coordinates as bounds: a step is clamped to them, and a
//! coordinate sitting on a bound with the gradient pushing outwards is left out
//! of the step (projected, active-set LM).

use genu_kinematics::{forward_kinematics, point_jacobian, Poses};
use genu_model::{CoordId, Function, Model};
use nalgebra::{DMatrix, DVector, Point3};
use serde::{Deserialize, Serialize};

use crate::markerset::MarkerDef;
use crate::{MkoError, Vec3};

/// A coordinate that follows a function of another one (the driver), e.g.
/// `knee_add_r = f(knee_flex_r)`. The function is the model's own function type
/// (TOML: `function = { type = "simm_spline", x = [...], y = [...] }`, radians
/// and metres).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Coupling {
    /// The coupled coordinate.
    pub coordinate: String,
    /// The coordinate it follows.
    pub driver: String,
    /// Its value (rad or m) as a function of the driver's.
    pub function: Function,
}

/// What each coordinate does in the MKO.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct CoordinateSpec {
    /// Coordinates held at their default value although markers see them.
    #[serde(default)]
    pub hold: Vec<String>,
    /// Coordinates that follow a curve of a free coordinate.
    #[serde(default)]
    pub couplings: Vec<Coupling>,
}

/// Solver controls.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct SolverSettings {
    /// Iteration cap for a warm-started frame.
    pub max_iterations: usize,
    /// Iteration cap for the first frame (started from the default pose).
    pub first_frame_iterations: usize,
    /// Converged when no coordinate moves more than this in a step (rad or m).
    pub step_tolerance: f64,
    /// Also converged when a step lowers the cost by less than this fraction
    /// of it. 0 (the default) waits for the step criterion; weakly seen
    /// coordinates (forearm rotation under a wrist marker near its axis)
    /// converge linearly in this large-residual problem, so 1e-12 saves about
    /// half the iterations of a full-body trial at the price of their last
    /// digits (around 1e-3 rad for pronation; the legs are unaffected).
    pub cost_tolerance: f64,
    /// A frame with fewer markers than this is flagged (it is still solved).
    pub min_markers: usize,
}

impl Default for SolverSettings {
    fn default() -> Self {
        SolverSettings {
            max_iterations: 100,
            first_frame_iterations: 1000,
            step_tolerance: 1e-10,
            cost_tolerance: 0.0,
            min_markers: 4,
        }
    }
}

impl SolverSettings {
    /// Settings the solver can honour: at least one iteration, finite
    /// tolerances not negative (a negative one never stops a frame before
    /// its iteration cap).
    pub fn check(&self) -> Result<(), String> {
        for (name, v) in [
            ("step_tolerance", self.step_tolerance),
            ("cost_tolerance", self.cost_tolerance),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(format!(
                    "[mko] {name} is {v}; it must be finite and not negative"
                ));
            }
        }
        for (name, v) in [
            ("max_iterations", self.max_iterations),
            ("first_frame_iterations", self.first_frame_iterations),
        ] {
            if v == 0 {
                return Err(format!("[mko] {name} is 0; the solver needs at least one"));
            }
        }
        Ok(())
    }
}

/// The role of one coordinate.
#[derive(Debug, Clone, PartialEq)]
pub enum Role {
    /// Solved; the index into the free vector.
    Free(usize),
    /// Follows a function of another coordinate.
    Coupled {
        /// The driving coordinate.
        driver: CoordId,
        /// Value (rad or m) as a function of the driver's.
        function: Function,
    },
    /// Held at this value (rad or m).
    Held(f64),
}

/// A fully resolved MKO problem for one model and marker set.
#[derive(Debug, Clone)]
pub struct Problem {
    /// The markers fitted, with their locations (nominal or calibrated).
    pub markers: Vec<MarkerDef>,
    /// Weight of each marker (0: not fitted).
    pub weights: Vec<f64>,
    /// Coordinates solved, in the order of the free vector.
    pub free: Vec<CoordId>,
    /// The role of every model coordinate (model order).
    pub roles: Vec<Role>,
    lower: Vec<f64>,
    upper: Vec<f64>,
    /// Full coordinate vector with the held values in place.
    base: Vec<f64>,
    /// (coordinate, driver, function) of every coupling.
    coupled: Vec<(CoordId, CoordId, Function)>,
    /// Per free coordinate: indices into `coupled` that it drives.
    driven: Vec<Vec<usize>>,
    /// Per marker: the free coordinates that can move it (its Jacobian's
    /// non-zero columns), so that J^T J is built marker by marker.
    marker_cols: Vec<Vec<usize>>,
}

/// Result of one frame.
#[derive(Debug, Clone, PartialEq)]
pub struct FrameFit {
    /// Unweighted RMS and maximum of the distances of the markers used (m).
    pub rms: f64,
    /// Largest distance (m).
    pub max: f64,
    /// Number of markers used (seen and weighted).
    pub used: usize,
    /// Levenberg-Marquardt iterations taken.
    pub iterations: usize,
    /// Why the frame is doubtful (too few markers, a coordinate no marker
    /// sees in this frame); the frame is solved all the same.
    pub flag: Option<String>,
    /// Distance of each problem marker (None when not used).
    pub errors: Vec<Option<f64>>,
}

/// Buffers reused from frame to frame (no allocation in the loop but the
/// kinematics' own Jacobian columns).
pub struct Workspace {
    poses: Poses,
    q: Vec<f64>,
    dcoup: Vec<f64>,
    /// Gauss-Newton matrix J^T J and gradient J^T r at the current point and
    /// at the trial point.
    h: DMatrix<f64>,
    g: DVector<f64>,
    h_try: DMatrix<f64>,
    g_try: DVector<f64>,
    cols: Vec<nalgebra::Vector3<f64>>,
}

impl Workspace {
    /// Buffers sized for `model` and `problem`.
    pub fn new(model: &Model, problem: &Problem) -> Workspace {
        let nf = problem.free.len();
        Workspace {
            poses: Poses::new(model),
            q: problem.base.clone(),
            dcoup: vec![0.0; problem.coupled.len()],
            h: DMatrix::zeros(nf, nf),
            g: DVector::zeros(nf),
            h_try: DMatrix::zeros(nf, nf),
            g_try: DVector::zeros(nf),
            cols: Vec::with_capacity(nf),
        }
    }
    /// The poses of the last evaluation.
    pub fn poses(&self) -> &Poses {
        &self.poses
    }
}

/// Coordinates that move some body carrying a marker of `markers` with a
/// positive weight.
pub fn seen_coordinates(model: &Model, markers: &[MarkerDef], weights: &[f64]) -> Vec<bool> {
    let mut seen = vec![false; model.coordinates.len()];
    let mut body_done = vec![false; model.bodies.len()];
    for (m, &w) in markers.iter().zip(weights) {
        if w <= 0.0 {
            continue;
        }
        let mut b = m.body_id;
        while !body_done[b] {
            body_done[b] = true;
            let Some(ji) = model.index.joint_of_body[b] else {
                break;
            };
            let j = &model.joints[ji];
            if let genu_model::JointKind::Custom { axes } = &j.kind {
                for ax in axes {
                    if let Some(c) = ax.coord_id {
                        seen[c] = true;
                    }
                }
            }
            b = j.parent_frame.body_id;
        }
    }
    seen
}

impl Problem {
    /// Sets up the roles: locked and `spec.hold` coordinates are held at their
    /// default, couplings follow their driver, coordinates that no weighted
    /// marker sees are held at their default, the rest is free.
    pub fn new(
        model: &Model,
        markers: Vec<MarkerDef>,
        weights: Vec<f64>,
        spec: &CoordinateSpec,
    ) -> Result<Problem, MkoError> {
        let n = model.coordinates.len();
        let find = |name: &str, context: &str| {
            model
                .coordinate(name)
                .ok_or_else(|| MkoError::UnknownCoordinate {
                    context: context.to_string(),
                    name: name.to_string(),
                })
        };
        let mut held = vec![false; n];
        for (c, coord) in model.coordinates.iter().enumerate() {
            held[c] = coord.locked;
        }
        for h in &spec.hold {
            held[find(h, "hold")?] = true;
        }
        let mut coupled_of = vec![None; n];
        for cp in &spec.couplings {
            let c = find(&cp.coordinate, "coupling")?;
            let d = find(&cp.driver, &format!("coupling of '{}'", cp.coordinate))?;
            let mut f = cp.function.clone();
            f.prepare().map_err(|e| MkoError::Coupling {
                coordinate: cp.coordinate.clone(),
                message: e.to_string(),
            })?;
            if coupled_of[c].is_some() {
                return Err(MkoError::Coupling {
                    coordinate: cp.coordinate.clone(),
                    message: "coupled twice".into(),
                });
            }
            coupled_of[c] = Some((d, f));
        }
        for cp in &spec.couplings {
            let d = find(&cp.driver, "coupling")?;
            if coupled_of[d].is_some() {
                return Err(MkoError::Coupling {
                    coordinate: cp.coordinate.clone(),
                    message: format!("its driver '{}' is itself coupled", cp.driver),
                });
            }
        }
        let seen = seen_coordinates(model, &markers, &weights);
        let mut roles = Vec::with_capacity(n);
        let mut free = Vec::new();
        let mut base = model.default_coordinates();
        for c in 0..n {
            let role = if let Some((d, f)) = coupled_of[c].take() {
                Role::Coupled {
                    driver: d,
                    function: f,
                }
            } else if held[c] || !seen[c] {
                Role::Held(base[c])
            } else {
                free.push(c);
                Role::Free(free.len() - 1)
            };
            roles.push(role);
        }
        let mut coupled = Vec::new();
        let mut driven = vec![Vec::new(); free.len()];
        for (c, r) in roles.iter().enumerate() {
            if let Role::Coupled { driver, function } = r {
                if let Role::Free(i) = roles[*driver] {
                    driven[i].push(coupled.len());
                }
                base[c] = function.eval(base[*driver])[0];
                coupled.push((c, *driver, function.clone()));
            }
        }
        let lower = free
            .iter()
            .map(|&c| {
                if model.coordinates[c].clamped {
                    model.coordinates[c].range[0]
                } else {
                    f64::NEG_INFINITY
                }
            })
            .collect();
        let upper = free
            .iter()
            .map(|&c| {
                if model.coordinates[c].clamped {
                    model.coordinates[c].range[1]
                } else {
                    f64::INFINITY
                }
            })
            .collect();
        if weights.len() != markers.len() {
            return Err(MkoError::Config {
                file: "marker weights".into(),
                message: format!("{} weights for {} markers", weights.len(), markers.len()),
            });
        }
        // Free coordinates moving each marker: those on its body's chain, and
        // the drivers of coupled coordinates on it.
        let marker_cols = markers
            .iter()
            .map(|m| {
                let on_chain = seen_coordinates(model, std::slice::from_ref(m), &[1.0]);
                (0..free.len())
                    .filter(|&i| {
                        on_chain[free[i]] || driven[i].iter().any(|&k| on_chain[coupled[k].0])
                    })
                    .collect()
            })
            .collect();
        Ok(Problem {
            markers,
            weights,
            free,
            roles,
            lower,
            upper,
            base,
            coupled,
            driven,
            marker_cols,
        })
    }

    /// Names of the free coordinates.
    pub fn free_names<'a>(&self, model: &'a Model) -> Vec<&'a str> {
        self.free
            .iter()
            .map(|&c| model.coordinates[c].name.as_str())
            .collect()
    }

    /// The free vector at the model's default pose (clamped into range).
    pub fn initial_x(&self) -> Vec<f64> {
        self.free
            .iter()
            .enumerate()
            .map(|(i, &c)| self.base[c].clamp(self.lower[i], self.upper[i]))
            .collect()
    }

    /// The free vector taken from a full coordinate vector.
    pub fn x_from_q(&self, q: &[f64]) -> Vec<f64> {
        self.free
            .iter()
            .enumerate()
            .map(|(i, &c)| q[c].clamp(self.lower[i], self.upper[i]))
            .collect()
    }

    /// Clamps a free vector into the bounds.
    pub fn clamp(&self, x: &mut [f64]) {
        for (i, v) in x.iter_mut().enumerate() {
            *v = v.clamp(self.lower[i], self.upper[i]);
        }
    }

    /// The full coordinate vector for a free vector.
    pub fn full_q(&self, x: &[f64], q: &mut [f64]) {
        q.copy_from_slice(&self.base);
        for (i, &c) in self.free.iter().enumerate() {
            q[c] = x[i];
        }
        for (c, d, f) in &self.coupled {
            q[*c] = f.eval(q[*d])[0];
        }
    }

    /// Index of each measured marker name in the problem's markers.
    pub fn index_of(&self, name: &str) -> Option<usize> {
        self.markers.iter().position(|m| m.name == name)
    }

    /// The weighted cost at `x` and, when `jac`, the Gauss-Newton matrix and
    /// gradient there (into the `try` buffers).
    fn evaluate(
        &self,
        model: &Model,
        x: &[f64],
        meas: &[Option<Vec3>],
        ws: &mut Workspace,
        jac: bool,
    ) -> f64 {
        self.full_q(x, &mut ws.q);
        forward_kinematics(model, &ws.q, &mut ws.poses);
        for (k, (_, d, f)) in self.coupled.iter().enumerate() {
            ws.dcoup[k] = f.eval(ws.q[*d])[1];
        }
        if jac {
            ws.h_try.fill(0.0);
            ws.g_try.fill(0.0);
        }
        let mut cost = 0.0;
        for (k, m) in self.markers.iter().enumerate() {
            let w = self.weights[k];
            let Some(target) = meas[k] else { continue };
            if w <= 0.0 {
                continue;
            }
            let p = ws.poses.point(m.body_id, &Point3::from(m.location));
            let e = p.coords - target;
            cost += w * e.norm_squared();
            if jac {
                let jf = point_jacobian(model, &ws.q, &ws.poses, m.body_id, &p);
                let idx = &self.marker_cols[k];
                ws.cols.clear();
                for &i in idx {
                    let mut col = jf.column(self.free[i]).into_owned();
                    for &d in &self.driven[i] {
                        col += jf.column(self.coupled[d].0) * ws.dcoup[d];
                    }
                    ws.cols.push(col);
                }
                for (a, &ia) in idx.iter().enumerate() {
                    ws.g_try[ia] += w * ws.cols[a].dot(&e);
                    for (b, &ib) in idx.iter().enumerate().skip(a) {
                        let v = w * ws.cols[a].dot(&ws.cols[b]);
                        ws.h_try[(ia, ib)] += v;
                        if ib != ia {
                            ws.h_try[(ib, ia)] += v;
                        }
                    }
                }
            }
        }
        cost
    }

    fn accept(ws: &mut Workspace) {
        std::mem::swap(&mut ws.h, &mut ws.h_try);
        std::mem::swap(&mut ws.g, &mut ws.g_try);
    }

    /// Solves one frame, starting from (and updating) `x`. `meas[k]` is the
    /// measured position of problem marker `k` in the model's ground (None:
    /// missing). `max_iterations` caps the Levenberg-Marquardt iterations.
    pub fn solve_frame(
        &self,
        model: &Model,
        meas: &[Option<Vec3>],
        x: &mut [f64],
        ws: &mut Workspace,
        settings: &SolverSettings,
        max_iterations: usize,
    ) -> FrameFit {
        let nf = self.free.len();
        let used = self
            .markers
            .iter()
            .enumerate()
            .filter(|(k, _)| meas[*k].is_some() && self.weights[*k] > 0.0)
            .count();
        let mut flag = None;
        if used < settings.min_markers || 3 * used < nf {
            flag = Some(format!("{used} markers for {nf} free coordinates"));
        }
        let mut cost = self.evaluate(model, x, meas, ws, true);
        Self::accept(ws);
        let mut lambda = 1e-6;
        let mut iterations = 0;
        let mut x_try = x.to_vec();
        let mut active = vec![false; nf];
        if used > 0 && nf > 0 {
            for it in 0..max_iterations {
                iterations = it + 1;
                let h = ws.h.clone();
                let g = ws.g.clone();
                if it == 0 && flag.is_none() {
                    let unseen: Vec<usize> = (0..nf).filter(|&i| h[(i, i)] <= 1e-24).collect();
                    if !unseen.is_empty() {
                        let names: Vec<&str> = unseen
                            .iter()
                            .map(|&i| model.coordinates[self.free[i]].name.as_str())
                            .collect();
                        flag = Some(format!("no marker of this frame sees {names:?}"));
                    }
                }
                for i in 0..nf {
                    active[i] = (x[i] <= self.lower[i] && g[i] > 0.0)
                        || (x[i] >= self.upper[i] && g[i] < 0.0);
                }
                let hmax = (0..nf).map(|i| h[(i, i)]).fold(0.0, f64::max);
                let floor = 1e-12 * (1.0 + hmax);
                let mut accepted = false;
                let mut step = 0.0;
                while lambda < 1e16 {
                    let mut a = h.clone();
                    let mut b = -g.clone();
                    for i in 0..nf {
                        if active[i] {
                            for k in 0..nf {
                                a[(i, k)] = 0.0;
                                a[(k, i)] = 0.0;
                            }
                            a[(i, i)] = 1.0;
                            b[i] = 0.0;
                        } else {
                            a[(i, i)] += lambda * h[(i, i)] + floor;
                        }
                    }
                    let Some(chol) = a.cholesky() else {
                        lambda *= 10.0;
                        continue;
                    };
                    let delta = chol.solve(&b);
                    step = 0.0;
                    for i in 0..nf {
                        x_try[i] = (x[i] + delta[i]).clamp(self.lower[i], self.upper[i]);
                        step = f64::max(step, (x_try[i] - x[i]).abs());
                    }
                    let c_try = self.evaluate(model, &x_try, meas, ws, true);
                    if c_try <= cost {
                        Self::accept(ws);
                        x.copy_from_slice(&x_try);
                        if cost - c_try <= settings.cost_tolerance * cost {
                            step = 0.0;
                        }
                        cost = c_try;
                        lambda = (lambda * 0.1).max(1e-12);
                        accepted = true;
                        break;
                    }
                    lambda *= 10.0;
                    if step < settings.step_tolerance {
                        break;
                    }
                }
                if !accepted || step < settings.step_tolerance {
                    break;
                }
            }
        }
        // Unweighted errors at the solution.
        self.full_q(x, &mut ws.q);
        forward_kinematics(model, &ws.q, &mut ws.poses);
        let mut errors = vec![None; self.markers.len()];
        let (mut sum, mut max) = (0.0, 0.0f64);
        for (k, m) in self.markers.iter().enumerate() {
            if let (Some(t), true) = (meas[k], self.weights[k] > 0.0) {
                let d = (ws.poses.point(m.body_id, &Point3::from(m.location)).coords - t).norm();
                errors[k] = Some(d);
                sum += d * d;
                max = max.max(d);
            }
        }
        let rms = if used > 0 {
            (sum / used as f64).sqrt()
        } else {
            f64::NAN
        };
        if used == 0 {
            flag = Some("no marker in this frame".into());
        }
        FrameFit {
            rms,
            max,
            used,
            iterations,
            flag,
            errors,
        }
    }
}
