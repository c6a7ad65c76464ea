//! Force-dependent kinematics of the knee (docs/method.md section 8).
//!
//! Per frame, knee flexion and every driven coordinate (pelvis, hips,
//! ankles, ...) come from MKO; the knee's other coordinates z are solved so
//! that the generalised force left in their directions after muscle
//! recruitment vanishes. z holds the five tibiofemoral coordinates (add,
//! rot, tx, ty, tz) and the patella: its five parameters under the rigid
//! patellar tendon (the 11-DOF knee, [`genu_kinematics::knee`]) or, with
//! [`genu_passive::PatellaMode::ElasticTendon`], its six coordinates with
//! the tendon's bundles as elastic ligaments (12-DOF).
//!
//! # Equations
//! U is the matrix of generalised directions (one column per model
//! coordinate): e_c for each driven equation, for knee flexion the flexion
//! coordinate with the patella following through its tendon parameters
//! (dq/d(flexion) at fixed z in the 11-DOF knee; which is how the
//! quadriceps extend the knee), and G = dq/dz for z. With R the muscles'
//! moment arms (-dl/dq), Q the knee's ligament and contact generalised
//! forces ([`genu_passive::KneeForces`]) and tau the inverse dynamics at
//! (q, qdot, qddot) with the knee's secondary velocities and accelerations
//! zero (quasi-static):
//!
//!   A = U^T R,  P = U^T Q,  T = U^T tau;  rows d (driven), z (FDK).
//!   recruitment: min sum V_i (f_i/N_i)^3,  A_d f + E g + D w = T_d - P_d - A_d f_p,
//!   residual:    R(z) = A_z (f + f_p) + P_z - T_z,
//!
//! with D the pelvis residuals (free, not in the cost), E the reserve
//! actuators g ([`FdkOptions::reserves`], in the cost) and f_p the passive
//! muscle forces; [`FdkOptions::criterion`] chooses COMAK's squared
//! activations (p = 2, reserves weighted as the largest muscle) instead.
//! Muscle strength N and passive force f_p are evaluated at the MKO pose of the frame and held while z moves (mm and a few degrees
//! change fibre lengths by well under 1 %), so that the residual does not
//! depend on the start. An overloaded recruitment is solved as described at
//! `Fdk::recruit` (private): min/max, then the cubic optimum within it.
//!
//! # Newton
//! genu_passive::newton: steps clipped to 1 cm and 0.1 rad, backtracking
//! line search, Levenberg-Marquardt fallback, iteration (50) and time
//! (5 s) limits; a stalled frame is finished with its contacts held and
//! judged by a fresh evaluation; no Jacobian is assembled at a point that
//! already converges. Whole trials start each frame from the extrapolation
//! of the two before it, fall back to the last solution and to
//! continuation, and reach the first frame from the model's pose in steps
//! of flexion ([`trial::solve_trial`]). A solution farther than 3 cm or
//! 1.6 rad from the model's pose is flagged ([`FdkOptions::range`]).
//!
//! # Jacobian
//! dR/dz_i = dA_z/dz_i (f + f_p) + A_z df/dz_i + dP_z/dz_i - dT_z/dz_i, where
//! * dP/dz = U^T E (E: the analytic ligament dF/dl and contact stiffness of
//!   genu_passive) plus the geometric part at frozen tensions and contact
//!   wrenches,
//! * df/dz_i comes from the recruitment's sensitivity (implicit
//!   differentiation of its KKT system, genu_recruitment::Sensitivity)
//!   along dA_d/dz_i and dr_d/dz_i,
//! * the geometric parts (dA/dz: moment arms; U, the body Jacobians and
//!   dT/dz: inverse dynamics at fixed loads) are forward differences
//!   (step 1e-6) of kinematic quantities only: no contact search and no
//!   recruitment.
//!
//! # Tolerance
//! A frame converges when every force component of R (tibiofemoral and, in
//! the 12-DOF knee, patellar translations) is below
//! `newton.force_tolerance` (default 0.01 N) and every moment component
//! below `newton.moment_tolerance` (default 0.001 N m), both raised in
//! proportion to the contact load beyond 5e-4 of it: max(0.01 N, 5e-4 F)
//! and max(0.001 N m, 5e-5 m x F) for a contact load F (sum of the four
//! sites' force magnitudes). The contact acts on smooth surfaces
//! (genu_passive::CONTACT_SMOOTHING), so R is continuously differentiable
//! and Newton converges quadratically to any tolerance (1e-7 N in the
//! offset-start test); the relative part is a cost trade-off (on the lunge
//! to 90 deg, 5e-5 of the load takes 1.1 instead of 0.8 iterations per
//! frame), set with `--relative-tolerance`: on that lunge, 1e-5 instead of
//! 5e-4 changed no clinical measure by more than 0.11 deg (TF IE) or
//! 0.01 mm (TF AP). The tolerances reached are reported per frame
//! (`_fdk_status.csv`).

pub mod checks;
mod inputs;
pub mod output;
pub mod trial;

use std::time::{Duration, Instant};

use genu_dynamics::{residuals, root_joint, ExternalLoad, InverseDynamics, Residuals, RootJoint};
use genu_kinematics::path::ModelPaths;
use genu_kinematics::wrap::WrapFidelity;
use genu_kinematics::{forward_kinematics, Poses};
use genu_model::{CoordId, CoordinateSpring, Model, TriangleMesh};
use genu_muscle::{joint_coordinates, muscle_state, spanned_coordinates, StrengthModel};
pub use genu_passive::newton::StopReason;
use genu_passive::newton::{self, NewtonPoint};
use genu_passive::{KneeForces, KneeWorkspace, PassiveKnee, PatellaMode, SiteLoad, SolveOptions};
use genu_recruitment::{Criterion, FastSolver, Problem, Recruiter, Sensitivity, Solution, Status};
pub use inputs::MuscleInput;
use inputs::{fixed_activation, fixed_force};
use nalgebra::{DMatrix, DVector, Point3, Vector3};

/// Why FDK cannot be set up or a frame cannot be evaluated.
#[derive(Debug, thiserror::Error)]
pub enum FdkError {
    #[error("model: {0}")]
    /// The model lacks what FDK needs (a knee, a joint, a coordinate).
    Model(String),
    #[error(transparent)]
    /// The knee cannot be built or evaluated.
    Knee(#[from] genu_passive::PassiveError),
    #[error(transparent)]
    /// Inverse dynamics failed.
    Dynamics(#[from] genu_dynamics::DynamicsError),
    #[error(transparent)]
    /// The recruitment problem is malformed.
    Recruitment(#[from] genu_recruitment::RecruitError),
    #[error("frame input: {0}")]
    /// A frame's input does not fit the model (sizes, non-finite values).
    Input(String),
    /// An option out of its range, by field name ([`FdkOptions::validate`]).
    #[error("option {field} = {value}: {message}")]
    Option {
        /// The field, as [`FdkOptions`] names it (`newton.` for the solve's).
        field: String,
        /// Its value.
        value: String,
        /// What it must be.
        message: &'static str,
    },
}

/// Options of the per-frame solve.
#[derive(Debug, Clone)]
pub struct FdkOptions {
    /// Tolerances, iteration and time limits, step clipping (m or rad).
    pub newton: SolveOptions,
    /// The recruitment criterion: genu's volume-weighted cubic (default)
    /// or COMAK's volume-weighted squares.
    pub criterion: Criterion,
    /// Reserve actuators: signed coordinate actuators on driven (recruited)
    /// coordinates, in the criterion with the criterion's reserve weight
    /// ([`Criterion::reserve_weight`]) and their optimal force as strength, unbounded (OpenSim's
    /// CoordinateActuator with unlimited control). Empty by default.
    pub reserves: Vec<ReserveActuator>,
    /// How muscle strength depends on fibre length and velocity.
    pub strength: StrengthModel,
    /// The patella under its rigid tendon (11 DOF) or elastic tendon (12 DOF).
    pub patella: PatellaMode,
    /// Forward-difference step of the geometric Jacobian terms (m or rad).
    pub difference_step: f64,
    /// A solution farther than this from the model's default pose in any
    /// FDK translation (m) or angle (rad) is flagged, whatever its residual:
    /// without ligaments or contact, muscles alone can balance a dislocated
    /// knee (found 0.32 m away), which is no answer.
    pub range: (f64, f64),
    /// The driven coordinates whose equations the muscles must satisfy, by
    /// name; None: all of them (a free subject, whose pelvis residuals are
    /// free reactions). The motion of the other driven coordinates is
    /// prescribed by something outside the model (a device, a support) that
    /// supplies their generalised forces; with Some(empty), no muscle is
    /// recruited and only the passive muscle forces act.
    pub recruited: Option<Vec<String>>,
    /// Activation every muscle has besides the recruited one (muscle tone:
    /// its force tone x strength acts with the passive forces); default 0.
    pub tone: f64,
    /// The model's coordinate springs and dampers (OpenSim
    /// SpringGeneralizedForce) act: off by default. They are the
    /// reference's numerical dampers for forward integration (OpenSim-JAM's
    /// knee: 5 N m s/rad on the tibia's rotations, 200 N s/m on its
    /// translations), with no tissue behind them. On, a quasi-static
    /// coordinate's speed is its change from the previous frame's solution
    /// over the time between them ([`FrameData::previous`]; COMAK sets the
    /// secondary speeds so), a driven one's its measured speed.
    pub coordinate_springs: bool,
    /// The wrap construction of the muscles' and ligaments' paths: genu's
    /// shortest paths (default) or OpenSim's own ([`WrapFidelity`]).
    pub wrap: WrapFidelity,
}

impl Default for FdkOptions {
    fn default() -> Self {
        FdkOptions {
            // Translations clipped to 1 cm per step (docs/method.md section
            // 8); rotations and patellar angles to 0.1 rad, genu's own
            // choice, since fast motion needs several degrees between
            // frames. The tolerance grows with 5e-4 of the contact load
            // (2 N at 4 kN): see the crate docs, Tolerance.
            newton: SolveOptions {
                max_iterations: 50,
                max_angle_step: 0.1,
                relative_tolerance: 5e-4,
                // The one default of the per-frame wall-time limit (the
                // command line overrides it only when asked): a frame still
                // unsolved after 5 s is flagged rather than holding up a trial.
                time_limit: Some(Duration::from_secs(5)),
                ..SolveOptions::default()
            },
            criterion: Criterion::default(),
            reserves: Vec::new(),
            strength: StrengthModel::ForceLengthVelocity,
            patella: PatellaMode::RigidTendon,
            difference_step: 1e-6,
            range: (0.03, 1.6),
            recruited: None,
            tone: 0.0,
            coordinate_springs: false,
            wrap: WrapFidelity::Exact,
        }
    }
}

impl FdkOptions {
    /// Checks every option: the Newton solve's
    /// ([`SolveOptions::validate`]), the criterion's power within
    /// [`genu_recruitment::POWERS`], the difference step, the range and
    /// every reserve's optimal force finite and positive, the tone in
    /// [0, 1). The error names the field and its value.
    pub fn validate(&self) -> Result<(), FdkError> {
        self.newton.validate().map_err(|e| match e {
            genu_passive::PassiveError::Option {
                field,
                value,
                message,
            } => FdkError::Option {
                field: format!("newton.{field}"),
                value,
                message,
            },
            e => e.into(),
        })?;
        let positive = |v: f64| v.is_finite() && v > 0.0;
        for (field, value, ok, message) in [
            (
                "criterion.power".to_string(),
                self.criterion.power(),
                self.criterion.validate().is_ok(),
                "must be within 2..=5",
            ),
            (
                "difference_step".to_string(),
                self.difference_step,
                positive(self.difference_step),
                "must be finite and positive",
            ),
            (
                "range.0".to_string(),
                self.range.0,
                positive(self.range.0),
                "must be finite and positive",
            ),
            (
                "range.1".to_string(),
                self.range.1,
                positive(self.range.1),
                "must be finite and positive",
            ),
            (
                "tone".to_string(),
                self.tone,
                (0.0..1.0).contains(&self.tone),
                "must be in [0, 1)",
            ),
        ]
        .into_iter()
        .chain(self.reserves.iter().enumerate().map(|(k, r)| {
            (
                format!("reserves[{k}].optimal_force ({})", r.coordinate),
                r.optimal_force,
                positive(r.optimal_force),
                "must be finite and positive",
            )
        })) {
            if !ok {
                return Err(FdkError::Option {
                    field,
                    value: value.to_string(),
                    message,
                });
            }
        }
        Ok(())
    }
}

/// A reserve actuator of [`FdkOptions::reserves`].
#[derive(Debug, Clone, PartialEq)]
pub struct ReserveActuator {
    /// The coordinate it acts on, by name (a driven, recruited one).
    pub coordinate: String,
    /// Its generalised force at activation 1 (N m or N).
    pub optimal_force: f64,
}

/// One frame's driven motion and loads (model coordinate order, SI).
#[derive(Debug, Clone, Copy)]
pub struct FrameData<'a> {
    /// Coordinates (m or rad).
    pub q: &'a [f64],
    /// Their velocities.
    pub qd: &'a [f64],
    /// Their accelerations.
    pub qdd: &'a [f64],
    /// Measured external loads (ground reactions).
    pub loads: &'a [ExternalLoad],
    /// Prescribed muscle inputs (model muscle index, input), instead of the
    /// tone; only without recruitment (see [`MuscleInput`]). Usually empty.
    pub muscle_inputs: &'a [(usize, MuscleInput)],
    /// The previous frame's solution, for the speed of the quasi-static
    /// coordinates under [`FdkOptions::coordinate_springs`]; None: at rest.
    pub previous: Option<Previous<'a>>,
}

/// The previous frame's solution (see [`FrameData::previous`]).
#[derive(Debug, Clone, Copy)]
pub struct Previous<'a> {
    /// Every model coordinate (m or rad).
    pub q: &'a [f64],
    /// Time from it to this frame (s).
    pub dt: f64,
}

/// A solved (or flagged) frame.
#[derive(Debug, Clone)]
pub struct FrameResult {
    /// Whether the residual met the tolerances (within the FDK range).
    pub converged: bool,
    /// Why the solve stopped when it did not converge.
    pub stop: Option<StopReason>,
    /// Newton iterations taken.
    pub iterations: usize,
    /// Residual evaluations.
    pub evaluations: usize,
    /// The FDK coordinates at the solution.
    pub z: Vec<f64>,
    /// Every model coordinate at the solution.
    pub q: Vec<f64>,
    /// Largest force component of the FDK residual (N).
    pub residual_force: f64,
    /// Largest moment component of the residual (N m).
    pub residual_moment: f64,
    /// The force tolerance at the solution's contact load (N).
    pub tolerance_force: f64,
    /// The moment tolerance there (N m).
    pub tolerance_moment: f64,
    /// The recruitment's outcome at the solution.
    pub recruitment: Status,
    /// Per model muscle: total force (active + passive, N) and activation.
    pub muscle_forces: Vec<f64>,
    /// Activation per model muscle.
    pub activations: Vec<f64>,
    /// Largest activation.
    pub max_activation: f64,
    /// Per [`FdkOptions::reserves`] entry, its generalised force (N m or N).
    pub reserve_forces: Vec<f64>,
    /// Pelvis residuals of the frame (from the driven equations' free reactions).
    pub pelvis: Residuals,
    /// Per bundle of [`Fdk::bundle_names`] (N).
    pub bundle_forces: Vec<f64>,
    /// Tension of the patellar tendon (N), muscles' pull included.
    pub tendon_force: f64,
    /// Contact sites in the tibial anatomical frame.
    pub sites: Vec<SiteLoad>,
    /// Clinical measures of the knee at the solution.
    pub measures: genu_kinematics::measures::ClinicalMeasures,
    /// Wall time of the solve.
    pub elapsed: Duration,
}

/// One evaluation of the residual.
#[derive(Clone)]
struct Point {
    residual: DVector<f64>,
    jacobian: Option<DMatrix<f64>>,
    load: f64,
    knee: KneeForces,
    solution: Solution,
    /// beta (largest activation allowed) when the recruitment is overloaded
    /// and solved in the relaxed box (see [`Fdk::recruit`]).
    overload: Option<f64>,
}

impl NewtonPoint for Point {
    fn residual(&self) -> &DVector<f64> {
        &self.residual
    }
    fn jacobian(&self) -> Option<&DMatrix<f64>> {
        self.jacobian.as_ref()
    }
    fn load(&self) -> f64 {
        self.load
    }
}

/// The frame's held quantities: driven motion with quasi-static knee, strengths.
struct Held {
    flexion: f64,
    qd: Vec<f64>,
    qdd: Vec<f64>,
    strength: DVector<f64>,
    /// The forces recruitment does not choose: passive, plus tone.
    passive: DVector<f64>,
    /// Moment arms at the MKO pose: those of the muscles that do not span
    /// the knee do not depend on z.
    moment_arms: DMatrix<f64>,
    /// The frame's prescribed muscle inputs.
    muscle_inputs: Vec<(usize, MuscleInput)>,
    /// The previous frame's coordinates and the time since (s).
    previous: Option<(Vec<f64>, f64)>,
}

/// Whether an evaluation assembles the Jacobian.
#[derive(Clone, Copy)]
enum Jacobian<'a> {
    No,
    Yes,
    /// Newton's: none at a point that already meets these tolerances (most
    /// frames started from the predictor), where it would go unused.
    UnlessConverged(&'a SolveOptions),
}

/// The FDK knee of one model: an immutable description, solved frame by
/// frame with an [`FdkWorkspace`] ([`Fdk::workspace`]; one per trial or
/// thread) that holds everything a solve changes.
pub struct Fdk {
    knee: PassiveKnee,
    options: FdkOptions,
    root: RootJoint,
    /// The pelvis coordinates (indices into root.coordinates) with a free
    /// reaction, in the order of the recruitment's free variables.
    free_root: Vec<usize>,
    /// Driven equations (model coordinates; knee flexion among them).
    rows: Vec<CoordId>,
    /// Coordinates whose velocity and acceleration are zero (the knee's
    /// secondary and patellofemoral ones).
    quasi_static: Vec<CoordId>,
    /// Muscles whose moment arms depend on z (they span the knee).
    knee_muscles: Vec<usize>,
    /// The muscles' paths as prepared (each workspace evaluates a copy).
    paths: ModelPaths,
    /// The criterion's weight per muscle.
    weight: DVector<f64>,
    /// Per reserve: its driven row and optimal force.
    reserves: Vec<(usize, f64)>,
    /// The reserves' weight: the median muscle weight.
    reserve_weight: f64,
    /// The coordinate springs that act ([`FdkOptions::coordinate_springs`]).
    springs: Vec<CoordinateSpring>,
    d: DMatrix<f64>,
}

/// Everything a solve of an [`Fdk`] changes: the knee's workspace at the
/// evaluated z and another for the perturbed z of the Jacobian (so that
/// the evaluated pose is never perturbed and restored), the muscle paths,
/// the MKO pose's body poses, the inverse dynamics' and the recruitment's
/// buffers, and the Jacobian kept while a frame's recruitment is
/// overloaded. The muscle paths' wrap warm starts and the recruitment's
/// solver state carry over from one evaluation to the next, as in one
/// trial's sequence of frames.
pub struct FdkWorkspace {
    knee: KneeWorkspace,
    probe: KneeWorkspace,
    paths: ModelPaths,
    /// Body poses of the frame's MKO pose.
    poses: Poses,
    id: InverseDynamics,
    solver: FastSolver,
    /// The Jacobian of the frame's first overloaded evaluation.
    overload_jacobian: Option<DMatrix<f64>>,
}

impl Fdk {
    /// Builds the FDK knee; `mesh` reads a mesh file named in the model.
    pub fn new(
        model: &Model,
        mesh: impl FnMut(&str) -> Result<TriangleMesh, String>,
        options: FdkOptions,
    ) -> Result<Fdk, FdkError> {
        options.validate()?;
        if options.patella == PatellaMode::Held {
            return Err(FdkError::Model(
                "FDK needs the patella free (rigid or elastic tendon)".into(),
            ));
        }
        let mut knee = PassiveKnee::with_patella(model, mesh, 0.0, options.patella)?;
        // The iliotibial band: in the Lenhart model it runs from the pelvis
        // over the hip to the tibia and resists internal rotation of the
        // tibia (without it the dynamic-MRI knee sat 7-10 deg more
        // internally rotated than measured).
        knee.add_multi_joint_ligaments()?;
        let model = &knee.model;
        let root = root_joint(model)?;
        let k = model
            .knee
            .as_ref()
            .ok_or_else(|| FdkError::Model("the model defines no knee".into()))?;
        let joint = |name: &str| {
            model
                .index
                .joints
                .get(name)
                .copied()
                .ok_or_else(|| FdkError::Model(format!("no joint '{name}'")))
        };
        let mut quasi_static: Vec<CoordId> =
            joint_coordinates(model, joint(&k.tibiofemoral_joint)?)
                .into_iter()
                .filter(|&c| c != knee.flexion)
                .collect();
        quasi_static.extend(joint_coordinates(model, joint(&k.patellofemoral_joint)?));
        let mut rows: Vec<CoordId> = (0..model.muscles.len())
            .flat_map(|m| spanned_coordinates(model, m))
            .collect();
        rows.extend_from_slice(&root.coordinates);
        rows.push(knee.flexion);
        rows.sort_unstable();
        rows.dedup();
        rows.retain(|c| !quasi_static.contains(c));
        if let Some(names) = &options.recruited {
            let ids = names
                .iter()
                .map(|n| {
                    model
                        .coordinate(n)
                        .filter(|c| rows.contains(c))
                        .ok_or_else(|| {
                            FdkError::Model(format!(
                                "'{n}' is not a driven coordinate of the model"
                            ))
                        })
                })
                .collect::<Result<Vec<_>, _>>()?;
            rows.retain(|c| ids.contains(c));
        }
        let knee_muscles = (0..model.muscles.len())
            .filter(|&m| {
                spanned_coordinates(model, m)
                    .iter()
                    .any(|c| quasi_static.contains(c) || *c == knee.flexion)
            })
            .collect();
        // A free reaction per pelvis coordinate whose equation is among the rows.
        let free_root: Vec<usize> = (0..root.coordinates.len())
            .filter(|&j| rows.contains(&root.coordinates[j]))
            .collect();
        let mut d = DMatrix::zeros(rows.len(), free_root.len());
        for (col, &j) in free_root.iter().enumerate() {
            if let Some(r) = rows.iter().position(|x| *x == root.coordinates[j]) {
                d[(r, col)] = 1.0;
            }
        }
        let mut paths = ModelPaths::muscles(model).map_err(|e| FdkError::Model(e.to_string()))?;
        paths.set_fidelity(options.wrap);
        let weight = DVector::from_iterator(
            model.muscles.len(),
            model.muscles.iter().map(genu_muscle::volume),
        );
        let reserves = options
            .reserves
            .iter()
            .map(|r| {
                let row = model
                    .coordinate(&r.coordinate)
                    .and_then(|c| rows.iter().position(|x| *x == c))
                    .ok_or_else(|| {
                        FdkError::Model(format!(
                            "reserve on '{}': not a driven, recruited coordinate of the model",
                            r.coordinate
                        ))
                    })?;
                Ok((row, r.optimal_force))
            })
            .collect::<Result<Vec<_>, FdkError>>()?;
        let reserve_weight = options.criterion.reserve_weight(weight.as_slice());
        Ok(Fdk {
            root,
            free_root,
            rows,
            quasi_static,
            knee_muscles,
            paths,
            weight,
            reserves,
            reserve_weight,
            springs: if options.coordinate_springs {
                model.coordinate_springs.clone()
            } else {
                Vec::new()
            },
            d,
            options,
            knee,
        })
    }

    /// A workspace for solving frames of this knee (as it is now: a knee
    /// changed by [`Fdk::without_ligaments_and_contact`] needs a new one).
    pub fn workspace(&self) -> FdkWorkspace {
        let model = &self.knee.model;
        let knee = || {
            let mut ws = self.knee.workspace();
            ws.set_wrap_fidelity(self.options.wrap);
            ws
        };
        FdkWorkspace {
            knee: knee(),
            probe: knee(),
            paths: self.paths.clone(),
            poses: Poses::new(model),
            id: InverseDynamics::new(model),
            solver: FastSolver::default(),
            overload_jacobian: None,
        }
    }

    /// The model the knee was built from.
    pub fn model(&self) -> &Model {
        &self.knee.model
    }

    /// The options it solves with.
    pub fn options(&self) -> &FdkOptions {
        &self.options
    }

    /// The knee flexion coordinate (driven).
    pub fn flexion_coordinate(&self) -> CoordId {
        self.knee.flexion
    }

    /// Number of FDK coordinates (10, or 11 with the elastic tendon).
    pub fn free_count(&self) -> usize {
        self.knee.free_count()
    }

    /// The FDK coordinates of the model's default pose (a first frame's start).
    pub fn default_free(&self) -> Vec<f64> {
        self.knee.default_free()
    }

    /// Ligament bundle names, in the order of [`FrameResult::bundle_forces`].
    pub fn bundle_names(&self) -> Vec<String> {
        self.knee.bundles.iter().map(|b| b.name.clone()).collect()
    }

    /// Contact site names, in the order of [`FrameResult::sites`].
    pub fn site_names(&self) -> Vec<String> {
        self.knee.site_names()
    }

    /// Whether FDK coordinate i is a translation (its residual a force).
    pub fn is_force(&self, i: usize) -> bool {
        self.knee.is_force(i)
    }

    /// Removes every ligament bundle and the cartilage contact: a model that
    /// cannot reach equilibrium (for tests of the limits).
    pub fn without_ligaments_and_contact(&mut self) {
        self.knee.bundles.clear();
        self.knee.disable_contact();
    }

    /// The frame's held quantities; sets the workspace's base pose.
    fn hold(&self, ws: &mut FdkWorkspace, frame: &FrameData) -> Result<Held, FdkError> {
        let model = &self.knee.model;
        let nc = model.coordinates.len();
        for (what, v) in [("q", frame.q), ("qdot", frame.qd), ("qddot", frame.qdd)] {
            if v.len() != nc {
                return Err(FdkError::Input(format!(
                    "{what} has {} values for {nc} coordinates",
                    v.len()
                )));
            }
            if let Some(i) = v.iter().position(|x| !x.is_finite()) {
                return Err(FdkError::Input(format!(
                    "{what} of coordinate '{}' is not finite",
                    model.coordinates[i].name
                )));
            }
        }
        self.check_muscle_inputs(frame.muscle_inputs)?;
        if let Some(p) = &frame.previous {
            if p.q.len() != nc || !(p.dt.is_finite() && p.dt > 0.0) {
                return Err(FdkError::Input(format!(
                    "the previous frame has {} coordinates for {nc} and dt {} s (expected > 0)",
                    p.q.len(),
                    p.dt
                )));
            }
        }
        forward_kinematics(model, frame.q, &mut ws.poses);
        ws.paths.evaluate(model, frame.q, &ws.poses, true);
        let state = muscle_state(model, &ws.paths, frame.qd, self.options.strength);
        let (mut qd, mut qdd) = (frame.qd.to_vec(), frame.qdd.to_vec());
        for &c in &self.quasi_static {
            qd[c] = 0.0;
            qdd[c] = 0.0;
        }
        ws.knee.set_base_pose(frame.q);
        ws.probe.set_base_pose(frame.q);
        Ok(Held {
            flexion: frame.q[self.knee.flexion],
            qd,
            qdd,
            passive: DVector::from_iterator(
                state.passive.len(),
                state
                    .passive
                    .iter()
                    .zip(&state.strength)
                    .enumerate()
                    .map(|(m, (p, n))| {
                        fixed_force(frame.muscle_inputs, self.options.tone, m, *p, *n)
                    }),
            ),
            strength: DVector::from_vec(state.strength),
            moment_arms: state.moment_arms,
            muscle_inputs: frame.muscle_inputs.to_vec(),
            previous: frame.previous.map(|p| (p.q.to_vec(), p.dt)),
        })
    }

    /// U (coordinates x (driven rows + z)) at the knee's pose in `kw`.
    fn directions(&self, kw: &KneeWorkspace, z: &[f64]) -> DMatrix<f64> {
        let nc = self.knee.model.coordinates.len();
        let nd = self.rows.len();
        let g = self.knee.coordinate_map(kw, z);
        let mut u = DMatrix::zeros(nc, nd + g.ncols());
        for (k, &c) in self.rows.iter().enumerate() {
            if c == self.knee.flexion {
                u.set_column(k, &self.knee.flexion_map(kw, z));
            } else {
                u[(c, k)] = 1.0;
            }
        }
        u.columns_mut(nd, g.ncols()).copy_from(&g);
        u
    }

    /// Muscle moment arms (coordinates x muscles) at the knee's pose in
    /// `kw`: the knee-spanning muscles' evaluated there, the others' taken
    /// from `base` (they do not depend on z).
    fn moment_arms(
        &self,
        paths: &mut ModelPaths,
        kw: &KneeWorkspace,
        base: DMatrix<f64>,
    ) -> DMatrix<f64> {
        let (q, poses) = kw.state();
        let model = &self.knee.model;
        paths.evaluate_some(model, q, poses, &self.knee_muscles);
        let mut r = base;
        for &m in &self.knee_muscles {
            for c in 0..r.nrows() {
                r[(c, m)] = paths.moment_arm(m, c);
            }
        }
        r
    }

    /// Inverse dynamics at the knee's pose in `kw`.
    fn inverse_dynamics(
        &self,
        id: &mut InverseDynamics,
        kw: &KneeWorkspace,
        held: &Held,
        loads: &[ExternalLoad],
    ) -> Result<DVector<f64>, FdkError> {
        let (q, _) = kw.state();
        let tau = id.solve(&self.knee.model, q, &held.qd, &held.qdd, loads)?;
        Ok(DVector::from_column_slice(tau))
    }

    /// The coordinate springs' generalised forces at `q` and their
    /// derivative along each coordinate (the diagonal of d/dq): -k (q -
    /// rest) - c v, v the driven coordinates' measured speed or a
    /// quasi-static one's change from the previous frame over dt (zero
    /// without one). None when no spring acts, so that the default
    /// evaluation does no work for them.
    fn spring_forces(&self, q: &[f64], held: &Held) -> Option<(DVector<f64>, DVector<f64>)> {
        if self.springs.is_empty() {
            return None;
        }
        let nc = q.len();
        let (mut f, mut df) = (DVector::zeros(nc), DVector::zeros(nc));
        for s in &self.springs {
            let c = s.coord_id;
            let (v, dv) = if self.quasi_static.contains(&c) {
                held.previous
                    .as_ref()
                    .map_or((0.0, 0.0), |(qp, dt)| ((q[c] - qp[c]) / dt, 1.0 / dt))
            } else {
                (held.qd[c], 0.0)
            };
            f[c] -= s.stiffness * (q[c] - s.rest_length) + s.viscosity * v;
            df[c] -= s.stiffness + s.viscosity * dv;
        }
        Some((f, df))
    }

    /// The driven rows' columns of the recruitment: the muscles' (the
    /// first rows of `a`) and, when `with_reserves`, each reserve's pair
    /// (+1, -1 in its row; zero for a derivative, since they do not move).
    fn columns(&self, a: &DMatrix<f64>, with_reserves: bool) -> DMatrix<f64> {
        let (nd, nm) = (self.rows.len(), a.ncols());
        let mut c = DMatrix::zeros(nd, nm + 2 * self.reserves.len());
        c.columns_mut(0, nm).copy_from(&a.rows(0, nd));
        if with_reserves {
            for (k, &(row, _)) in self.reserves.iter().enumerate() {
                c[(row, nm + 2 * k)] = 1.0;
                c[(row, nm + 2 * k + 1)] = -1.0;
            }
        }
        c
    }

    /// The recruitment problem of the driven rows, the reserves priced by
    /// [`genu_recruitment::reserve_columns`].
    fn problem(
        &self,
        a: &DMatrix<f64>,
        rhs: &DVector<f64>,
        held: &Held,
    ) -> Result<Problem, FdkError> {
        let nd = self.rows.len();
        let nm = held.strength.len();
        let c = self.columns(a, true);
        let r = rhs.rows(0, nd) - c.columns(0, nm) * &held.passive;
        let power = self.options.criterion.power();
        let n = nm + 2 * self.reserves.len();
        let mut strength = DVector::zeros(n);
        let mut weight = DVector::zeros(n);
        strength.rows_mut(0, nm).copy_from(&held.strength);
        weight.rows_mut(0, nm).copy_from(&self.weight);
        for (k, &(row, force)) in self.reserves.iter().enumerate() {
            let reach: f64 = (0..nm).map(|i| c[(row, i)].abs() * held.strength[i]).sum();
            let (s, v) = genu_recruitment::reserve_columns(
                force,
                self.reserve_weight,
                r[row].abs() + reach,
                power,
            );
            strength.rows_mut(nm + 2 * k, 2).fill(s);
            weight.rows_mut(nm + 2 * k, 2).fill(v);
        }
        Ok(Problem::new(c, self.d.clone(), r, strength, weight)?.with_power(power)?)
    }

    /// The residual at z (and its Jacobian when asked).
    fn evaluate(
        &self,
        ws: &mut FdkWorkspace,
        held: &Held,
        loads: &[ExternalLoad],
        z: &[f64],
        want: Jacobian,
    ) -> Result<Point, FdkError> {
        let nd = self.rows.len();
        let nz = z.len();
        let kf =
            self.knee
                .knee_forces(&mut ws.knee, held.flexion, z, !matches!(want, Jacobian::No));
        let u = self.directions(&ws.knee, z);
        let r_m = self.moment_arms(&mut ws.paths, &ws.knee, held.moment_arms.clone());
        let tau = self.inverse_dynamics(&mut ws.id, &ws.knee, held, loads)?;
        let a = u.tr_mul(&r_m);
        let springs = self.spring_forces(ws.knee.state().0, held);
        let p = match &springs {
            Some((f, _)) => u.tr_mul(&(&kf.generalised + f)),
            None => u.tr_mul(&kf.generalised),
        };
        let t = u.tr_mul(&tau);
        let problem = self.problem(&a, &(&t - &p), held)?;
        let (problem, solution, overload) = Self::recruit(&mut ws.solver, problem)?;
        let f_total = solution.forces.rows(0, held.passive.len()) + &held.passive;
        let a_z = a.rows(nd, nz);
        let residual = a_z * &f_total + p.rows(nd, nz) - t.rows(nd, nz);
        let load = kf.contact.sites().map(|s| s.force().norm()).sum();
        // An overloaded recruitment's derivative costs two min/max solves
        // per FDK coordinate: within a frame, the first one is kept for the
        // iterations that follow while overloaded (a chord method; kept
        // across frames it cost more iterations than it saved).
        let overloaded = solution.status != Status::Solved;
        let with_jacobian = match want {
            Jacobian::No => false,
            Jacobian::Yes => true,
            Jacobian::UnlessConverged(options) => {
                let (f, m) = newton::residual_norms(&residual, &|i| self.knee.is_force(i));
                let (ft, mt) = newton::tolerances(options, load);
                f > ft || m > mt
            }
        };
        let jacobian = match (with_jacobian, &kf.elastic) {
            (true, _) if overloaded && ws.overload_jacobian.is_some() => {
                ws.overload_jacobian.clone()
            }
            (true, Some(e)) => {
                // The springs' own stiffness along z joins the tissues'
                // (their forces are frozen with the tissues' in the
                // differences): diag(dQ/dq) G, G the z columns of U.
                let with_springs;
                let elastic = match &springs {
                    Some((_, df)) => {
                        let mut g = u.columns(nd, nz).into_owned();
                        for (mut row, d) in g.row_iter_mut().zip(df.iter()) {
                            row *= *d;
                        }
                        with_springs = e + g;
                        &with_springs
                    }
                    None => e,
                };
                let j = self.jacobian(
                    ws,
                    held,
                    loads,
                    z,
                    &kf,
                    springs.as_ref().map(|(f, _)| f),
                    &u.tr_mul(elastic),
                    (&a, &p, &t),
                    &problem,
                    &solution,
                )?;
                if overloaded {
                    ws.overload_jacobian = Some(j.clone());
                }
                Some(j)
            }
            _ => None,
        };
        Ok(Point {
            residual,
            jacobian,
            load,
            knee: kf,
            solution,
            overload,
        })
    }

    /// The recruitment of the driven rows. In overload the min/max criterion
    /// gives beta*, the least largest activation; the forces are then the
    /// cubic criterion's optimum among those with f_i <= beta* (1 + 1e-3) N_i:
    /// a min/max solution (within 0.1 % of beta*) picked uniquely, which
    /// meets the feasible recruitment continuously where overload begins
    /// (the min/max optimum itself is usually not unique, and its interior-
    /// point choice jumps there), and whose KKT sensitivity is that of a
    /// smooth problem. Returns the problem solved, its solution, and beta*
    /// (1 + 1e-3) when overloaded; a relaxed problem that does not solve
    /// leaves the min/max solution.
    fn recruit(
        solver: &mut FastSolver,
        problem: Problem,
    ) -> Result<(Problem, Solution, Option<f64>), FdkError> {
        let solution = solver.solve(&problem)?;
        if solution.status != Status::Overloaded
            || !(solution.max_activation.is_finite() && solution.max_activation > 1.0)
        {
            return Ok((problem, solution, None));
        }
        let beta = solution.max_activation * (1.0 + 1e-3);
        let mut relaxed = problem.clone();
        relaxed.strength *= beta;
        let cubic = solver.solve(&relaxed)?;
        if cubic.status == Status::Solved {
            Ok((relaxed, cubic, Some(beta)))
        } else {
            Ok((problem, solution, None))
        }
    }

    #[allow(clippy::too_many_arguments)]
    fn jacobian(
        &self,
        ws: &mut FdkWorkspace,
        held: &Held,
        loads: &[ExternalLoad],
        z: &[f64],
        kf: &KneeForces,
        springs: Option<&DVector<f64>>,
        elastic: &DMatrix<f64>,
        base: (&DMatrix<f64>, &DVector<f64>, &DVector<f64>),
        problem: &Problem,
        solution: &Solution,
    ) -> Result<DMatrix<f64>, FdkError> {
        let (a, p0, t0) = base;
        let nd = self.rows.len();
        let nz = z.len();
        let h = self.options.difference_step;
        // Only a solved recruitment has a smooth solution map; an
        // overloaded (min/max) frame is solved with the forces frozen.
        let sens = if solution.status == Status::Solved {
            Sensitivity::new(problem, solution).ok()
        } else {
            None
        };
        let nm = held.passive.len();
        let f_total = solution.forces.rows(0, nm) + &held.passive;
        let a_z = a.rows(nd, nz).into_owned();
        let mut jac = DMatrix::zeros(nz, nz);
        let mut zp = z.to_vec();
        // The knee's bundle paths go with the perturbed poses and come back
        // (genu_passive::KneeWorkspace::swap_paths).
        ws.knee.swap_paths(&mut ws.probe);
        for i in 0..nz {
            // Forward differences from the evaluation at z (its frozen
            // generalised forces are its own, and only the knee-spanning
            // muscles' moment arms move): truncation error of order h.
            // The perturbed pose in the probe workspace: the evaluated one
            // stays as it is.
            zp[i] = z[i] + h;
            let mut frozen = self.knee.frozen_generalised(
                &mut ws.probe,
                held.flexion,
                &zp,
                &kf.forces,
                &kf.wrenches,
            );
            if let Some(f) = springs {
                frozen += f;
            }
            let u = self.directions(&ws.probe, &zp);
            let r_m = self.moment_arms(&mut ws.paths, &ws.probe, held.moment_arms.clone());
            let tau = self.inverse_dynamics(&mut ws.id, &ws.probe, held, loads)?;
            let (ap, php, tp) = (u.tr_mul(&r_m), u.tr_mul(&frozen), u.tr_mul(&tau));
            zp[i] = z[i];
            let da = (ap - a) / h;
            let dp = (php - p0) / h + elastic.column(i);
            let dt = (tp - t0) / h;
            let mut col = da.rows(nd, nz) * &f_total + dp.rows(nd, nz) - dt.rows(nd, nz);
            let da_d = self.columns(&da, false);
            let dr = (dt.rows(0, nd) - dp.rows(0, nd) - da_d.columns(0, nm) * &held.passive)
                .into_owned();
            let df = match &sens {
                Some(s) => {
                    s.along_matrix(&da_d, None)
                        .map_err(|e| FdkError::Model(e.to_string()))?
                        .forces
                        + s.along_rhs(&dr)
                            .map_err(|e| FdkError::Model(e.to_string()))?
                            .forces
                }
                // No smooth KKT system (overload: min/max, or a degenerate
                // active set): central differences of the recruitment
                // itself along the same changes of C and r (central: the
                // solver's own tolerance would spoil a forward difference).
                None => {
                    let solve = |x: f64| -> Result<DVector<f64>, FdkError> {
                        let mut p = problem.clone();
                        p.c += &da_d * x;
                        p.r += &dr * x;
                        let mut solver = ws.solver.clone();
                        Ok(solver.solve(&p)?.forces)
                    };
                    (solve(h)? - solve(-h)?) / (2.0 * h)
                }
            };
            col += &a_z * df.rows(0, nm);
            jac.set_column(i, &col);
        }
        ws.knee.swap_paths(&mut ws.probe);
        Ok(jac)
    }

    /// The muscles' pull on the patella along the rigid tendon at the
    /// knee's pose in the workspace (N): the part of the tendon's tension
    /// that genu_passive, which has no muscles, does not see. Zero with the
    /// elastic tendon, whose tension is its bundles' (genu_passive).
    fn muscle_pull_along_tendon(&self, ws: &mut FdkWorkspace, forces: &[f64]) -> f64 {
        if self.knee.elastic_tendon {
            return 0.0;
        }
        let (patella, dir) = self.knee.tendon_direction(&ws.knee);
        let (q, poses) = ws.knee.state();
        ws.paths
            .evaluate_some(&self.knee.model, q, poses, &self.knee_muscles);
        let mut pull = Vector3::zeros();
        for &m in &self.knee_muscles {
            let pts = ws.paths.evaluators[m].current_points();
            if !pts.iter().any(|p| p.body == patella) || !forces[m].is_finite() {
                continue;
            }
            let ground: Vec<Point3<f64>> = pts.iter().map(|p| p.ground).collect();
            let (_, f) = genu_tissue::path_point_forces(&ground, forces[m]);
            for (p, fp) in pts.iter().zip(f) {
                if p.body == patella {
                    pull += fp;
                }
            }
        }
        pull.dot(&dir)
    }

    /// The residual R(z) of a frame (for tests).
    pub fn residual(
        &self,
        ws: &mut FdkWorkspace,
        frame: &FrameData,
        z: &[f64],
    ) -> Result<DVector<f64>, FdkError> {
        let held = self.hold(ws, frame)?;
        Ok(self
            .evaluate(ws, &held, frame.loads, z, Jacobian::No)?
            .residual)
    }

    /// The residual and the assembled Jacobian at z (for tests).
    pub fn residual_and_jacobian(
        &self,
        ws: &mut FdkWorkspace,
        frame: &FrameData,
        z: &[f64],
    ) -> Result<(DVector<f64>, DMatrix<f64>), FdkError> {
        let held = self.hold(ws, frame)?;
        ws.overload_jacobian = None;
        let p = self.evaluate(ws, &held, frame.loads, z, Jacobian::Yes)?;
        Ok((
            p.residual,
            p.jacobian.unwrap_or_else(|| DMatrix::zeros(0, 0)),
        ))
    }

    /// Holds the contact faces at (frame, z) for the workspace's
    /// evaluations that follow (the smooth branch, for finite-difference
    /// checks), or releases them.
    pub fn hold_contact_faces(
        &self,
        ws: &mut FdkWorkspace,
        at: Option<(&FrameData, &[f64])>,
    ) -> Result<(), FdkError> {
        match at {
            Some((frame, z)) => {
                let held = self.hold(ws, frame)?;
                self.knee
                    .hold_contact_faces(&mut ws.knee, Some((held.flexion, z)));
            }
            None => self.knee.hold_contact_faces(&mut ws.knee, None),
        }
        Ok(())
    }

    /// Newton's method on the frame's residual from `start`; an evaluation
    /// that fails (bad input) ends it with that error.
    fn newton(
        &self,
        ws: &mut FdkWorkspace,
        held: &Held,
        loads: &[ExternalLoad],
        start: &[f64],
        is_force: &[bool],
        options: &SolveOptions,
    ) -> Result<newton::Outcome<Point>, FdkError> {
        let mut failure = None;
        let outcome = newton::solve(start, &|i| is_force[i], options, |z, jac| {
            match self.evaluate(
                ws,
                held,
                loads,
                z,
                if jac {
                    Jacobian::UnlessConverged(options)
                } else {
                    Jacobian::No
                },
            ) {
                Ok(p) => p,
                Err(e) => {
                    failure.get_or_insert(e);
                    Point {
                        residual: DVector::from_element(z.len(), f64::NAN),
                        jacobian: None,
                        load: 0.0,
                        knee: self.knee.knee_forces(&mut ws.knee, held.flexion, z, false),
                        solution: Solution::default(),
                        overload: None,
                    }
                }
            }
        });
        match failure {
            Some(e) => Err(e),
            None => Ok(outcome),
        }
    }

    /// A solve that stalled is finished with its last contacts held (the
    /// casting triangles in contact stay the only ones, so no pressure kink
    /// at zero depth is crossed; on a faceted target also their faces); the
    /// polished point is then evaluated afresh, and only that residual
    /// decides convergence. Returns the better of the two.
    fn polish(
        &self,
        ws: &mut FdkWorkspace,
        held: &Held,
        loads: &[ExternalLoad],
        outcome: newton::Outcome<Point>,
        is_force: &[bool],
        options: &SolveOptions,
    ) -> Result<newton::Outcome<Point>, FdkError> {
        self.knee
            .hold_contact_faces(&mut ws.knee, Some((held.flexion, outcome.z.as_slice())));
        let branch = self.newton(ws, held, loads, outcome.z.as_slice(), is_force, options);
        self.knee.hold_contact_faces(&mut ws.knee, None);
        let branch = branch?;
        if !branch.converged {
            return Ok(outcome);
        }
        let fresh = self.evaluate(ws, held, loads, branch.z.as_slice(), Jacobian::No)?;
        let (force, moment) = newton::residual_norms(&fresh.residual, &|i| is_force[i]);
        let (ft, mt) = newton::tolerances(options, fresh.load);
        let converged = force <= ft && moment <= mt;
        if !converged && force.max(moment * ft / mt) >= outcome.force.max(outcome.moment * ft / mt)
        {
            return Ok(outcome);
        }
        Ok(newton::Outcome {
            z: branch.z,
            point: fresh,
            converged,
            iterations: outcome.iterations + branch.iterations,
            evaluations: outcome.evaluations + branch.evaluations + 1,
            force,
            moment,
            force_tolerance: ft,
            moment_tolerance: mt,
            stop: if converged { None } else { outcome.stop },
        })
    }

    /// Solves one frame from `start` (e.g. the previous frame's z) in the
    /// workspace. A frame that does not converge is returned flagged with
    /// its residual.
    pub fn solve_frame(
        &self,
        ws: &mut FdkWorkspace,
        frame: &FrameData,
        start: &[f64],
    ) -> Result<FrameResult, FdkError> {
        self.solve_frame_within(ws, frame, start, self.options.newton.max_iterations)
    }

    /// [`Fdk::solve_frame`] with at most `max_iterations` Newton iterations
    /// (a try from a guess that is given up early when it is poor).
    pub fn solve_frame_within(
        &self,
        ws: &mut FdkWorkspace,
        frame: &FrameData,
        start: &[f64],
        max_iterations: usize,
    ) -> Result<FrameResult, FdkError> {
        let t0 = Instant::now();
        if start.len() != self.free_count() {
            return Err(FdkError::Input(format!(
                "{} FDK coordinates given, {} expected",
                start.len(),
                self.free_count()
            )));
        }
        let held = self.hold(ws, frame)?;
        ws.overload_jacobian = None;
        let mut options = self.options.newton.clone();
        options.max_iterations = options.max_iterations.min(max_iterations);
        let knee = &self.knee;
        let is_force: Vec<bool> = (0..start.len()).map(|i| knee.is_force(i)).collect();
        let outcome = self.newton(ws, &held, frame.loads, start, &is_force, &options)?;
        let mut outcome = if outcome.converged {
            outcome
        } else {
            self.polish(ws, &held, frame.loads, outcome, &is_force, &options)?
        };
        let home = self.knee.default_free();
        let (dt, da) = self.options.range;
        // A converged point outside the range is flagged; an unconverged
        // one keeps the reason Newton stopped.
        if outcome.converged
            && outcome
                .z
                .iter()
                .zip(&home)
                .enumerate()
                .any(|(i, (z, h))| (z - h).abs() > if is_force[i] { dt } else { da })
        {
            outcome.converged = false;
            outcome.stop = Some(StopReason::OutsideRange);
        }
        let z = outcome.z.as_slice().to_vec();
        self.knee.place(&mut ws.knee, held.flexion, &z);
        let q = ws.knee.state().0.to_vec();
        let model = &self.knee.model;
        let p = &outcome.point;
        let sol = &p.solution;
        let nm = model.muscles.len();
        let muscle_forces: Vec<f64> = (0..nm)
            .map(|i| sol.forces.get(i).copied().unwrap_or(f64::NAN) + held.passive[i])
            .collect();
        // Activations relative to the muscles' own strength (a relaxed
        // overload solution's are relative to beta times it).
        let scale = p.overload.unwrap_or(1.0);
        let activations: Vec<f64> = (0..nm)
            .map(|i| {
                let recruited = sol.activations.get(i).copied().unwrap_or(f64::NAN) * scale;
                fixed_activation(&held.muscle_inputs, self.options.tone, i, recruited)
            })
            .collect();
        // Pelvis residuals: the free reactions as the generalised forces of
        // the six root coordinates, turned into a force and moment.
        // NaN when the pelvis is prescribed (FdkOptions::recruited).
        let mut tau_root = vec![0.0; model.coordinates.len()];
        for &c in &self.root.coordinates {
            tau_root[c] = f64::NAN;
        }
        for (col, &j) in self.free_root.iter().enumerate() {
            tau_root[self.root.coordinates[j]] = sol.free.get(col).copied().unwrap_or(f64::NAN);
        }
        let poses = ws.knee.state().1;
        let pelvis = residuals(model, &self.root, &q, poses, &tau_root)?;
        let measures = genu_kinematics::measures::clinical_measures(self.knee.knee(), poses);
        let sites = self.knee.sites_in_tibia(&ws.knee, &p.knee.contact);
        let tendon_force = p.knee.tendon_force + self.muscle_pull_along_tendon(ws, &muscle_forces);
        Ok(FrameResult {
            converged: outcome.converged,
            stop: outcome.stop,
            iterations: outcome.iterations,
            evaluations: outcome.evaluations,
            z,
            q,
            residual_force: outcome.force,
            residual_moment: outcome.moment,
            tolerance_force: outcome.force_tolerance,
            tolerance_moment: outcome.moment_tolerance,
            recruitment: if p.overload.is_some() {
                Status::Overloaded
            } else {
                sol.status
            },
            max_activation: sol.max_activation * scale + self.options.tone,
            reserve_forces: (0..self.reserves.len())
                .map(|k| {
                    let pair = |j: usize| sol.forces.get(nm + 2 * k + j).map_or(f64::NAN, |x| *x);
                    pair(0) - pair(1)
                })
                .collect(),
            muscle_forces,
            activations,
            pelvis,
            bundle_forces: p.knee.forces.clone(),
            tendon_force,
            sites,
            measures,
            elapsed: t0.elapsed(),
        })
    }
}
