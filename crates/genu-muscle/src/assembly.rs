//! The per-frame recruitment problem (docs/method.md section 7)
//!
//!   min sum_i V_i (f_i / N_i)^p + sum_k V_k |g_k / F_k|^p
//!   s.t. C f + E g + D w = r,  0 <= f_i <= N_i,
//!
//! in the form genu-recruitment solves. Rows are the generalised-force
//! equations of chosen coordinates. C holds the muscles' moment arms
//! (OpenSim's sign, -dl/dq, so that a muscle force f contributes R f to the
//! coordinate's generalised force); D the unit directions of the free
//! reactions (pelvis residuals, coordinates held by the joint); E the unit
//! directions of reserve actuators, which are signed and priced like a muscle
//! of strength F_k (their optimal force) but unbounded, as in OpenSim's
//! static optimisation; r = tau - Q - R f_passive: the inverse-dynamics
//! generalised forces (inertia, gravity, external loads) less the known
//! generalised forces of ligaments and contact and of the passive muscle
//! forces.
//!
//! A reserve becomes two bounded "muscles" (+e and -e) of strength S, with S
//! larger than any force the reserve could need in that frame
//! (S = F_k + |r_j| + sum_i |C_ji| N_i: its row's equation fixes the reserve
//! to r_j - sum_i C_ji f_i), and volume V_k (S / F_k)^p, which prices it
//! exactly as V_k |g / F_k|^p. At the optimum at most one of the pair carries
//! force, and neither reaches its bound.

use genu_model::{CoordId, Model};
use genu_recruitment::{Problem, Recruiter, Solution, Status};
use nalgebra::{DMatrix, DVector};

use crate::MuscleError;

/// A signed actuator on one coordinate, in the cost like a muscle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Reserve {
    /// The coordinate it acts on.
    pub coordinate: CoordId,
    /// F_k: the generalised force (N m or N) at "activation" 1.
    pub optimal_force: f64,
    /// V_k: its weight in the criterion.
    pub volume: f64,
}

/// Which equations, muscles, free reactions and reserves a frame's problem has.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Layout {
    /// The coordinates whose equations are rows, in order.
    pub equations: Vec<CoordId>,
    /// Model muscle indices, the first columns of C.
    pub muscles: Vec<usize>,
    /// Coordinates with a free generalised reaction (each must be an equation).
    pub free: Vec<CoordId>,
    /// Reserve actuators (at most one per coordinate, each on an equation).
    pub reserves: Vec<Reserve>,
    /// Coordinates that follow a function of another one (a kinematic
    /// coupling, e.g. the patella following knee flexion): eliminated by the
    /// chain rule. With q_k = f(q_d), virtual work puts f'(q_d) times the
    /// coupled coordinate's generalised forces (moment arms, tau, known
    /// forces) into the driver's equation; the coupled coordinate has no
    /// equation of its own. Slopes f' per frame are in [`FrameInput`].
    pub couplings: Vec<Coupled>,
}

/// A coupled coordinate and the coordinate that drives it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Coupled {
    /// The coupled coordinate (no equation of its own).
    pub coordinate: CoordId,
    /// The coordinate whose function it is.
    pub driver: CoordId,
}

impl Layout {
    /// Checks indices against the model and the rules above.
    pub fn validate(&self, model: &Model) -> Result<(), MuscleError> {
        let nc = model.coordinates.len();
        let mut row_of = vec![None; nc];
        for (k, &c) in self.equations.iter().enumerate() {
            if c >= nc {
                return Err(MuscleError::Layout(format!(
                    "equation {k}: coordinate index {c} out of range"
                )));
            }
            if row_of[c].replace(k).is_some() {
                return Err(MuscleError::Layout(format!(
                    "coordinate '{}' has two equations",
                    model.coordinates[c].name
                )));
            }
        }
        for &m in &self.muscles {
            if m >= model.muscles.len() {
                return Err(MuscleError::Layout(format!(
                    "muscle index {m} out of range"
                )));
            }
        }
        for &c in &self.free {
            if c >= nc || row_of[c].is_none() {
                return Err(MuscleError::Layout(format!(
                    "free reaction on coordinate {c}, which has no equation"
                )));
            }
        }
        for k in &self.couplings {
            if k.coordinate >= nc || k.driver >= nc || row_of[k.driver].is_none() {
                return Err(MuscleError::Layout(format!(
                    "coupling {} -> {}: the driver needs an equation",
                    k.driver, k.coordinate
                )));
            }
            if row_of[k.coordinate].is_some()
                || self.free.contains(&k.coordinate)
                || self.couplings.iter().any(|o| o.driver == k.coordinate)
            {
                return Err(MuscleError::Layout(format!("coupled coordinate '{}' must have no equation, reaction or coupling of its own", model.coordinates[k.coordinate].name)));
            }
        }
        let mut has_reserve = vec![false; nc];
        for r in &self.reserves {
            let name = model
                .coordinates
                .get(r.coordinate)
                .map_or("?", |c| c.name.as_str());
            if r.coordinate >= nc || row_of[r.coordinate].is_none() {
                return Err(MuscleError::Layout(format!(
                    "reserve on coordinate '{name}', which has no equation"
                )));
            }
            if std::mem::replace(&mut has_reserve[r.coordinate], true) {
                return Err(MuscleError::Layout(format!(
                    "two reserves on coordinate '{name}'"
                )));
            }
            if !(r.optimal_force > 0.0
                && r.optimal_force.is_finite()
                && r.volume > 0.0
                && r.volume.is_finite())
            {
                return Err(MuscleError::Layout(format!(
                    "reserve on '{name}': optimal force and volume must be positive"
                )));
            }
        }
        Ok(())
    }

    /// Number of columns of C: the muscles and two per reserve.
    pub fn columns(&self) -> usize {
        self.muscles.len() + 2 * self.reserves.len()
    }
}

/// One frame's data, indexed by model coordinate and model muscle.
#[derive(Debug, Clone, Copy)]
pub struct FrameInput<'a> {
    /// Moment arms R (model coordinates x model muscles), OpenSim's sign -dl/dq.
    pub moment_arms: &'a DMatrix<f64>,
    /// tau: the generalised forces actuators must supply (inverse dynamics).
    pub generalised_forces: &'a [f64],
    /// Q: known generalised forces of ligaments, contact, springs; empty for none.
    pub applied: &'a [f64],
    /// N_i per model muscle (N).
    pub strength: &'a [f64],
    /// Passive muscle force along the path per model muscle (N); empty for none.
    pub passive: &'a [f64],
    /// V_i per model muscle.
    pub volume: &'a [f64],
    /// d q_coupled / d q_driver per layout coupling at this frame; empty when there are none.
    pub coupling_slopes: &'a [f64],
}

/// The recruitment problem of one frame (`power` p in 2..=5).
pub fn assemble(
    model: &Model,
    layout: &Layout,
    input: &FrameInput,
    power: f64,
) -> Result<Problem, MuscleError> {
    let nc = model.coordinates.len();
    let nm = model.muscles.len();
    let dim = |what: &'static str, found: usize, expected: usize| {
        if found == expected {
            Ok(())
        } else {
            Err(MuscleError::Dimension {
                what,
                expected,
                found,
            })
        }
    };
    dim("moment-arm rows", input.moment_arms.nrows(), nc)?;
    dim("moment-arm columns", input.moment_arms.ncols(), nm)?;
    dim("generalised forces", input.generalised_forces.len(), nc)?;
    dim("strengths", input.strength.len(), nm)?;
    dim("volumes", input.volume.len(), nm)?;
    if !input.applied.is_empty() {
        dim("applied generalised forces", input.applied.len(), nc)?;
    }
    if !input.passive.is_empty() {
        dim("passive forces", input.passive.len(), nm)?;
    }
    dim(
        "coupling slopes",
        input.coupling_slopes.len(),
        layout.couplings.len(),
    )?;
    let rows = layout.equations.len();
    let n = layout.muscles.len();
    let mut c = DMatrix::zeros(rows, layout.columns());
    let mut d = DMatrix::zeros(rows, layout.free.len());
    let mut r = DVector::zeros(rows);
    let mut strength = DVector::zeros(layout.columns());
    let mut volume = DVector::zeros(layout.columns());
    let mut row_of = vec![usize::MAX; nc];
    // The generalised force still to be supplied on a coordinate.
    let rhs_of = |coord: usize| {
        let mut rhs = input.generalised_forces[coord];
        if !input.applied.is_empty() {
            rhs -= input.applied[coord];
        }
        if !input.passive.is_empty() {
            for i in 0..nm {
                rhs -= input.moment_arms[(coord, i)] * input.passive[i];
            }
        }
        rhs
    };
    for (k, &coord) in layout.equations.iter().enumerate() {
        row_of[coord] = k;
        r[k] = rhs_of(coord);
        for (col, &i) in layout.muscles.iter().enumerate() {
            c[(k, col)] = input.moment_arms[(coord, i)];
        }
    }
    for (kc, cp) in layout.couplings.iter().enumerate() {
        let (row, slope) = (row_of[cp.driver], input.coupling_slopes[kc]);
        r[row] += slope * rhs_of(cp.coordinate);
        for (col, &i) in layout.muscles.iter().enumerate() {
            c[(row, col)] += slope * input.moment_arms[(cp.coordinate, i)];
        }
    }
    for (col, &i) in layout.muscles.iter().enumerate() {
        strength[col] = input.strength[i];
        volume[col] = input.volume[i];
    }
    for (j, &coord) in layout.free.iter().enumerate() {
        d[(row_of[coord], j)] = 1.0;
    }
    for (k, res) in layout.reserves.iter().enumerate() {
        let row = row_of[res.coordinate];
        let reach: f64 = (0..n).map(|col| c[(row, col)].abs() * strength[col]).sum();
        let (s, v) = genu_recruitment::reserve_columns(
            res.optimal_force,
            res.volume,
            r[row].abs() + reach,
            power,
        );
        for (sign, col) in [(1.0, n + 2 * k), (-1.0, n + 2 * k + 1)] {
            c[(row, col)] = sign;
            strength[col] = s;
            volume[col] = v;
        }
    }
    Problem::new(c, d, r, strength, volume)?
        .with_power(power)
        .map_err(MuscleError::from)
}

/// A frame's recruitment, back in model terms.
#[derive(Debug, Clone, PartialEq)]
pub struct Recruited {
    /// How the recruitment ended (solved, overloaded, infeasible, ...).
    pub status: Status,
    /// Per layout muscle (N).
    pub forces: Vec<f64>,
    /// f_i / N_i per layout muscle.
    pub activations: Vec<f64>,
    /// Per layout reserve: signed generalised force (N m or N).
    pub reserves: Vec<f64>,
    /// Per free reaction: the generalised force (N m or N).
    pub free: Vec<f64>,
    /// max |C f + E g + D w - r| (N m or N).
    pub equation_residual: f64,
    /// sum_i V_i a_i^p + sum_k V_k |g_k / F_k|^p.
    pub objective: f64,
}

/// Splits a solution of [`assemble`]'s problem into muscles, reserves and reactions.
pub fn unpack(layout: &Layout, problem: &Problem, solution: &Solution) -> Recruited {
    let n = layout.muscles.len();
    let f = &solution.forces;
    let reserves = (0..layout.reserves.len())
        .map(|k| f[n + 2 * k] - f[n + 2 * k + 1])
        .collect();
    let residual = (&problem.c * f + &problem.d * &solution.free - &problem.r).amax();
    Recruited {
        status: solution.status,
        forces: f.iter().take(n).copied().collect(),
        activations: (0..n).map(|i| f[i] / problem.strength[i]).collect(),
        reserves,
        free: solution.free.iter().copied().collect(),
        equation_residual: residual,
        objective: solution.objective,
    }
}

/// Assembles, solves with `solver` and unpacks one frame.
pub fn recruit(
    model: &Model,
    layout: &Layout,
    input: &FrameInput,
    power: f64,
    solver: &mut impl Recruiter,
) -> Result<Recruited, MuscleError> {
    let problem = assemble(model, layout, input, power)?;
    let solution = solver.solve(&problem)?;
    Ok(unpack(layout, &problem, &solution))
}
