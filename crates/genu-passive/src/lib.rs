//! The passive knee (docs/method.md sections 5, 6 and 10, last item): the
//! knee-only quasi-static equilibrium under ligaments, cartilage contact and
//! an external load on the tibia, the passive-flexion sweep of the cadaver
//! protocol built on it, and the slack-length calibration of ligament groups.
//!
//! # The problem
//! Knee flexion is prescribed (the femur flexed about the model's flexion
//! axis, the transepicondylar axis in the Lenhart knee); every other body
//! outside the knee stays at its default pose and muscles are absent. The
//! free coordinates z are the five other tibiofemoral coordinates (add, rot,
//! tx, ty, tz) and, unless the patella is held out, the five parameters of
//! the patella under its rigid tendon
//! ([`genu_kinematics::knee::PatellarParameterisation`]). The residual is the
//! generalised force in z of
//! * every ligament bundle spanning only knee bodies (tension times the
//!   path's moment arms; the patellar tendon bundles are the rigid tendon
//!   and carry its reaction instead, see [`Equilibrium::tendon_force`]),
//! * the model's contact pairs (each pair's wrench on its casting mesh
//!   chained through the Jacobian of the casting body relative to the
//!   target mesh frame; [`genu_tissue::ModelContact`]),
//! * the external load: a compression of given magnitude along the tibial
//!   anatomical axis (a follower force on the tibia at its anatomical
//!   origin, pushing it towards the femur).
//!
//! With q(z) the full coordinate vector and G = dq/dz (identity on the
//! tibiofemoral and patellar rotation coordinates, the tendon's closed form
//! on the patellar translations), tau_z = G^T tau_q.
//!
//! # Newton's method
//! The stiffness H = d tau_z / dz has two parts. The force part is analytic:
//! sum_k (dF_k/dl) (G^T r_k)(G^T r_k)^T with the sign of r = -dl/dq, plus
//! (J G)^T K (J G) for each contact pair (K the pair's analytic stiffness).
//! The geometric part (changes of moment arms, of the body Jacobians and of
//! G at frozen forces, and of the follower load) is taken by central
//! differences of the frozen-force residual, which needs kinematics and the
//! taut bundles' paths only, never a contact search. So H is the exact
//! derivative to finite-difference precision of the geometric term, and
//! Newton converges quadratically on the smooth contact; it can be left
//! out ([`SolveOptions::geometric_stiffness`]) for a quasi-Newton method. Steps are
//! clipped to [`SolveOptions::max_step`] (m or rad per component), then a
//! backtracking line search on the scaled residual norm; a step that finds
//! no decrease is retried with Levenberg-Marquardt damping.
//!
//! # Tolerance
//! Converged when every force component of tau_z (the tibiofemoral
//! translations) is below [`SolveOptions::force_tolerance`] (default 1e-2 N,
//! 0.1% of the cadaver protocol's 10 N) and every moment component
//! (tibiofemoral rotations, patellar parameters, all angles) below
//! [`SolveOptions::moment_tolerance`] (default 1e-3 N m), both raised in
//! proportion to the contact load beyond 2e-4 of it
//! ([`SolveOptions::relative_tolerance`]; the Lenhart knee carries 100-300 N
//! of contact under 10 N compression because its ligaments are
//! pretensioned). On the faceted meshes that was the floor (the force
//! jumped by about 1e-4 of the load where a hit point crossed a femoral
//! edge); on the smooth surfaces the knee uses ([`CONTACT_SMOOTHING`])
//! Newton reaches tighter tolerances too.

#![allow(clippy::neg_cmp_op_on_partial_ord)]

pub mod calibrate;
pub mod newton;
pub mod sweep;

use genu_kinematics::knee::PatellarParameterisation;
use genu_kinematics::measures::ClinicalMeasures;
use genu_kinematics::path::{BodyJacobians, PathEvaluator};
use genu_kinematics::{forward_kinematics, frame_jacobian, Poses};
use genu_model::{BodyId, CoordId, Knee, Model, TriangleMesh};
use genu_tissue::{
    path_point_forces, BundleLaw, ContactOptions, ContactResult, ContactWorkspace, LigamentLaw,
    ModelContact, ModelPair,
};
use nalgebra::{DMatrix, DVector, Isometry3, Matrix6xX, Point3, Vector3, Vector6};

/// Why the passive knee cannot be built or solved.
#[derive(Debug, thiserror::Error)]
pub enum PassiveError {
    /// The model lacks what the knee needs, or an input does not fit it.
    #[error("model: {0}")]
    Model(String),
    /// A mesh file cannot be read.
    #[error("mesh {file}: {message}")]
    Mesh {
        /// The mesh file, as the model names it.
        file: String,
        /// What is wrong.
        message: String,
    },
    /// The knee's tissues (ligament laws, contact) cannot be built.
    #[error(transparent)]
    Tissue(#[from] genu_tissue::TissueError),
    /// An option of a solver is out of its range.
    #[error("option {field} = {value}: {message}")]
    Option {
        /// The field, as the options struct names it.
        field: &'static str,
        /// Its value.
        value: String,
        /// What it must be.
        message: &'static str,
    },
    /// Newton's method did not reach the equilibrium.
    #[error("equilibrium at knee flexion {flexion_deg:.2} deg not reached in {iterations} iterations: largest force residual {force:.3e} N, largest moment residual {moment:.3e} N m")]
    NotConverged {
        /// The prescribed flexion (deg).
        flexion_deg: f64,
        /// Iterations taken.
        iterations: usize,
        /// Largest force residual left (N).
        force: f64,
        /// Largest moment residual left (N m).
        moment: f64,
    },
}

/// `value` must be finite and positive (`> 0`), or with `zero_allowed`
/// finite and not negative: else the error naming `field`.
pub fn check_positive(
    field: &'static str,
    value: f64,
    zero_allowed: bool,
) -> Result<(), PassiveError> {
    let ok = value.is_finite() && (value > 0.0 || (zero_allowed && value == 0.0));
    if ok {
        Ok(())
    } else {
        Err(PassiveError::Option {
            field,
            value: value.to_string(),
            message: if zero_allowed {
                "must be finite and not negative"
            } else {
                "must be finite and positive"
            },
        })
    }
}

/// Options of one equilibrium solve.
#[derive(Debug, Clone)]
pub struct SolveOptions {
    /// Largest force residual accepted (N).
    pub force_tolerance: f64,
    /// Largest moment residual accepted (N m).
    pub moment_tolerance: f64,
    /// The tolerances grow with the contact load: force tolerance =
    /// max(force_tolerance, relative_tolerance * sum of site force
    /// magnitudes), the moment tolerance in the same proportion (on the
    /// faceted meshes, whose force jumped by about 1e-4 of the load at
    /// femoral edges, no tighter equilibrium existed).
    pub relative_tolerance: f64,
    /// Largest change of one free translation per Newton step (m).
    pub max_step: f64,
    /// Largest change of one free angle per Newton step (rad).
    pub max_angle_step: f64,
    /// Largest number of Newton iterations (at least 1).
    pub max_iterations: usize,
    /// Include the geometric stiffness (central differences at frozen
    /// forces; the default); without it the method is a quasi-Newton one.
    /// On the faceted meshes both took about 2.5 iterations per degree of
    /// the Lenhart sweep (the faceting floor was reached before the missing
    /// term mattered); on the smooth contact the quasi-Newton one converged
    /// only linearly at full extension (60 iterations, 4.7 N left) while the
    /// exact one converges quadratically.
    pub geometric_stiffness: bool,
    /// Limit of one solve's CPU time on its thread (positive); None for none.
    pub time_limit: Option<std::time::Duration>,
}

impl SolveOptions {
    /// Checks every field: tolerances and steps finite and positive (the
    /// relative tolerance may be zero), at least one iteration, a positive
    /// time limit. The error names the field and its value.
    pub fn validate(&self) -> Result<(), PassiveError> {
        check_positive("force_tolerance", self.force_tolerance, false)?;
        check_positive("moment_tolerance", self.moment_tolerance, false)?;
        check_positive("relative_tolerance", self.relative_tolerance, true)?;
        check_positive("max_step", self.max_step, false)?;
        check_positive("max_angle_step", self.max_angle_step, false)?;
        if self.max_iterations == 0 {
            return Err(PassiveError::Option {
                field: "max_iterations",
                value: "0".into(),
                message: "must be at least 1",
            });
        }
        if let Some(t) = self.time_limit.filter(|t| t.is_zero()) {
            return Err(PassiveError::Option {
                field: "time_limit",
                value: format!("{t:?}"),
                message: "must be positive (None for no limit)",
            });
        }
        Ok(())
    }
}

impl Default for SolveOptions {
    fn default() -> Self {
        Self {
            force_tolerance: 1e-2,
            moment_tolerance: 1e-3,
            relative_tolerance: 2e-4,
            max_iterations: 60,
            max_step: 1e-2,
            max_angle_step: 1e-2,
            geometric_stiffness: true,
            time_limit: None,
        }
    }
}

/// One ligament bundle of the knee.
#[derive(Debug, Clone)]
pub struct Bundle {
    /// Bundle name in the model (e.g. "MCLd3").
    pub name: String,
    /// Its ligament: the name without trailing digits (e.g. "MCLd").
    pub group: String,
    /// Index in `model.ligaments`.
    pub ligament: usize,
    /// Its force law, from the model.
    pub law: BundleLaw,
    /// Whether a path point lies on the patella.
    pub on_patella: bool,
    path: PathEvaluator,
}

/// The name of the ligament a bundle belongs to: its name without the
/// trailing bundle number.
pub fn group_of(name: &str) -> String {
    name.trim_end_matches(|c: char| c.is_ascii_digit())
        .to_string()
}

/// Loads of one contact site, in an anatomical frame (x anterior, y
/// superior, z right): the femur's in [`Equilibrium::sites`], the tibia's
/// from [`PassiveKnee::sites_in_tibia`].
#[derive(Debug, Clone, PartialEq)]
pub struct SiteLoad {
    /// The site's name (from the model's contact pair).
    pub name: String,
    /// Force on the tibia or patella (N).
    pub force: Vector3<f64>,
    /// Area of the casting triangles in contact (m^2).
    pub contact_area: f64,
    /// Largest pressure (Pa).
    pub peak_pressure: f64,
    /// Casting triangles in contact.
    pub triangles_in_contact: usize,
    /// Centre of pressure relative to the frame's origin (m).
    pub centre_of_pressure: Option<Vector3<f64>>,
}

/// A solved equilibrium.
#[derive(Debug, Clone)]
pub struct Equilibrium {
    /// Prescribed knee flexion coordinate (rad).
    pub flexion: f64,
    /// Full coordinate vector (model order).
    pub q: Vec<f64>,
    /// Free coordinates: tibiofemoral add, rot, tx, ty, tz, then the five
    /// patellar parameters when the patella is free.
    pub z: Vec<f64>,
    /// Patellar parameters used (free or held).
    pub patella: [f64; 5],
    /// Newton iterations taken.
    pub iterations: usize,
    /// Residual evaluations (each with a contact search).
    pub evaluations: usize,
    /// Largest force residual at the solution (N).
    pub residual_force: f64,
    /// Largest moment residual at the solution (N m).
    pub residual_moment: f64,
    /// Tension per bundle, in [`PassiveKnee::bundles`] order (N).
    pub bundle_forces: Vec<f64>,
    /// Bundle lengths (m).
    pub bundle_lengths: Vec<f64>,
    /// Contact sites in [`PassiveKnee::site_names`] order, in the femur's
    /// anatomical frame.
    pub sites: Vec<SiteLoad>,
    /// Tension of the rigid patellar tendon (N): the reaction that keeps
    /// the patella in equilibrium along the tendon (0 when the patella is
    /// held out).
    pub tendon_force: f64,
    /// Clinical measures of the knee at the solution.
    pub measures: ClinicalMeasures,
    /// Where the tibiofemoral joint's moving frame sits relative to pure
    /// rotation about the joint (its translation coordinates' vector),
    /// in the moving frame's own axes (tibia: x anterior, y superior, z
    /// right) (m). Unlike the clinical AP, which also carries the offset of
    /// the anatomical origins from the flexion axis (11.8 mm in the Lenhart
    /// femur), its x is the tibia's anterior translation in the sense of
    /// the cadaver study.
    pub tibia_translation: Vector3<f64>,
}

impl newton::NewtonPoint for Evaluation {
    fn residual(&self) -> &DVector<f64> {
        &self.tau
    }
    fn jacobian(&self) -> Option<&DMatrix<f64>> {
        self.stiffness.as_ref()
    }
    fn load(&self) -> f64 {
        self.contact.sites().map(|s| s.force().norm()).sum()
    }
}

/// Residual, stiffness and loads of one evaluation.
struct Evaluation {
    tau: DVector<f64>,
    stiffness: Option<DMatrix<f64>>,
    forces: Vec<f64>,
    lengths: Vec<f64>,
    contact: ContactResult,
    tendon_force: f64,
}

/// A body-fixed frame: its body and its pose in the body.
#[derive(Debug, Clone, Copy)]
struct Frame {
    body: BodyId,
    offset: Isometry3<f64>,
}

impl Frame {
    fn in_ground(&self, poses: &Poses) -> Isometry3<f64> {
        poses.body[self.body] * self.offset
    }

    fn of(mesh: &genu_tissue::MeshFrame) -> Self {
        Frame {
            body: mesh.body,
            offset: mesh.offset,
        }
    }
}

/// How the patella moves.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PatellaMode {
    /// Held out: it follows the rigid tendon with its reference parameters;
    /// its contact and ligaments do not act.
    Held,
    /// Five parameters under the rigid patellar tendon (the 11-DOF knee).
    RigidTendon,
    /// Its six patellofemoral coordinates free, the tendon's bundles elastic
    /// ligaments (the 12-DOF knee).
    ElasticTendon,
}

/// The knee's generalised forces at one pose, over all model coordinates.
#[derive(Debug, Clone)]
pub struct KneeForces {
    /// Q (one per model coordinate): ligaments, contact and the follower
    /// compression (N m or N).
    pub generalised: DVector<f64>,
    /// dQ/dz at frozen geometry (coordinates x free): the analytic ligament
    /// (dF/dl) and contact (K) stiffness; None when not asked for.
    pub elastic: Option<DMatrix<f64>>,
    /// Tension per bundle (N).
    pub forces: Vec<f64>,
    /// Bundle lengths (m).
    pub lengths: Vec<f64>,
    /// Every contact pair's loads, in its target mesh frame.
    pub contact: ContactResult,
    /// Contact wrench of each pair on its casting mesh, in its target mesh
    /// frame (moment, force): what [`PassiveKnee::frozen_generalised`] holds.
    pub wrenches: Vec<Vector6<f64>>,
    /// Rigid tendon's reaction (N); with the elastic tendon, its bundles' sum.
    pub tendon_force: f64,
}

/// Support radius of the femoral surfaces' smooth signed distance
/// (genu_tissue::smooth), 3 mm: the knee's contact forces are then
/// continuous in the pose, with continuous stiffness, so that equilibria
/// are isolated points Newton's method reaches to any tolerance (on the
/// faceted meshes the force jumps at every face edge, by about 2e-4 of the
/// load, and nearby starts ended 1e-3 to 4e-3 rad apart). The radius covers
/// the deepest penetrations (a point deeper than it would see no surface)
/// and about 30 patches of the femoral cartilage; the smooth surface lies
/// about 30 um outside the condyles' facets (0.1 h^2 / R for R = 20-30 mm),
/// which moves an equilibrium by as much along the contact normal and
/// leaves its forces unchanged.
pub const CONTACT_SMOOTHING: f64 = 3e-3;

/// The knee's bodies; a ligament of the knee alone has every point on
/// them, the femur's parent or a child of the tibia.
struct KneeBodies {
    femur: BodyId,
    tibia: BodyId,
    patella: BodyId,
}

impl KneeBodies {
    /// The tibia, its children and the patella: the side the knee moves.
    fn below(&self, model: &Model, b: BodyId) -> bool {
        b == self.tibia || b == self.patella || model.index.parent_of_body[b] == Some(self.tibia)
    }

    fn contains(&self, model: &Model, b: BodyId) -> bool {
        self.below(model, b) || b == self.femur || Some(b) == model.index.parent_of_body[self.femur]
    }
}

/// The bundle of the model's ligament i.
fn bundle(model: &Model, i: usize, patella: BodyId) -> Result<Bundle, PassiveError> {
    let l = &model.ligaments[i];
    let path = PathEvaluator::new(model, &l.name, &l.path)
        .map_err(|e| PassiveError::Model(e.to_string()))?;
    Ok(Bundle {
        name: l.name.clone(),
        group: group_of(&l.name),
        ligament: i,
        law: BundleLaw::of(l)?,
        on_patella: l.path.points.iter().any(|p| p.body_id == patella),
        path,
    })
}

/// The knee-only problem of one model: an immutable description (model,
/// coordinates, bundles, contact pairs, load), evaluated with a
/// [`KneeWorkspace`] that holds everything one evaluation changes (as
/// Pinocchio's Model and Data). Builder methods ([`PassiveKnee::with_patella`],
/// [`PassiveKnee::add_multi_joint_ligaments`],
/// [`PassiveKnee::disable_contact`], slack-length calibration) change it
/// before its workspaces are made; every evaluation takes `&self`, so one
/// knee can serve several threads, each with its own workspace, and no
/// result depends on what was evaluated before.
pub struct PassiveKnee {
    /// The model the knee was built from.
    pub model: Model,
    knee: Knee,
    /// The prescribed knee flexion coordinate.
    pub flexion: CoordId,
    tf_joint: usize,
    /// Tibiofemoral coordinates solved for (add, rot, tx, ty, tz).
    pub tibiofemoral: [CoordId; 5],
    param: PatellarParameterisation,
    /// Patellar parameters at the model's default pose.
    pub patella_reference: [f64; 5],
    /// Whether the patella is solved for; when not, it is held out: its
    /// contact and the ligaments on it do not act, and it follows the
    /// tendon with its reference parameters.
    pub free_patella: bool,
    /// The 12-DOF knee: the patella's six coordinates free and its tendon
    /// elastic (then `free_patella` is true too).
    pub elastic_tendon: bool,
    /// The ligament bundles that act on the knee.
    pub bundles: Vec<Bundle>,
    /// Compression along the tibial axis (N).
    pub compression: f64,
    /// The model's contact pairs.
    contact: ModelContact,
    /// The femur's body frame: the follower compression's wrench is taken
    /// there.
    femur: Frame,
    tibia_anatomical: Frame,
    femur_anatomical: Frame,
    /// The model's default coordinates with the patella on its tendon: the
    /// base pose of a new workspace.
    reference_q: Vec<f64>,
    /// Whether cartilage contact acts: an option of the knee, set when it
    /// is built (off only to test a knee that cannot reach equilibrium).
    contact_active: bool,
}

/// The coordinates, poses and path buffers of the knee at one pose.
#[derive(Clone)]
struct Placement {
    q: Vec<f64>,
    poses: Poses,
    jac: BodyJacobians,
    moment_arms: Vec<f64>,
    /// One per bundle of [`PassiveKnee::bundles`].
    paths: Vec<PathEvaluator>,
}

/// Everything an evaluation of a [`PassiveKnee`] changes: the pose of the
/// last evaluation (base pose, coordinates, body poses, Jacobians, bundle
/// paths and their wraps' warm starts, see
/// [`KneeWorkspace::forget_warm_starts`]), separate buffers for the
/// perturbed poses of the geometric stiffness (so that the pose of the
/// evaluation is never perturbed and restored; the paths go with them and
/// come back), the contact pairs' buffers, and the contact faces held for a
/// run ([`PassiveKnee::hold_contact_faces`]). Made by
/// [`PassiveKnee::workspace`] for one knee (after its builder steps; bundles
/// added or removed later are followed); one per thread.
#[derive(Clone)]
pub struct KneeWorkspace {
    at: Placement,
    probe: Placement,
    contact: ContactWorkspace,
    /// Contact faces held from one evaluation (the smooth branch), or
    /// None to search at every evaluation: a per-run decision.
    faces: Option<Vec<Vec<genu_tissue::TriangleContact>>>,
}

impl KneeWorkspace {
    /// Sets every coordinate outside the knee's free and flexion ones (the
    /// driven pose of a trial frame: pelvis, hip, ankle, ...); the knee's
    /// own coordinates are set by each evaluation. A new workspace starts
    /// at the model's default pose.
    pub fn set_base_pose(&mut self, q: &[f64]) {
        self.at.q.copy_from_slice(q);
        self.probe.q.copy_from_slice(q);
    }

    /// Starts the bundles' wraps afresh. Each evaluation's wraps start from
    /// the solution of the workspace's evaluation before (the perturbed
    /// poses of a stiffness included, in order, as before the workspace
    /// existed): the ellipsoid solver follows its geodesic, and the last
    /// bits of its result depend on that start. That warm start is the one
    /// history a workspace keeps; after this call an evaluation depends on
    /// its inputs alone. (Started afresh at every evaluation or solve
    /// instead, the results moved by at most 5e-6 deg and N, but the
    /// model-file knee's solve at 5 deg stalled at 0.03-0.05 N.)
    pub fn forget_warm_starts(&mut self) {
        for p in self.at.paths.iter_mut().chain(&mut self.probe.paths) {
            p.forget_warm_starts();
        }
    }

    /// Chooses the bundles' wrap construction ([`genu_kinematics::wrap::WrapFidelity`]).
    pub fn set_wrap_fidelity(&mut self, fidelity: genu_kinematics::wrap::WrapFidelity) {
        for p in self.at.paths.iter_mut().chain(&mut self.probe.paths) {
            p.set_fidelity(fidelity);
        }
    }

    /// Swaps the bundles' paths of the evaluated pose with those of the
    /// perturbed ones, so that one set of paths sees every evaluation in
    /// order.
    fn swap_paths_with_probe(&mut self) {
        std::mem::swap(&mut self.at.paths, &mut self.probe.paths);
    }

    /// Swaps the bundles' paths with `other`'s: a caller that evaluates
    /// perturbed poses in a second workspace lends it the paths for them
    /// and takes them back (FDK's Jacobian), so that the wraps' warm starts
    /// follow the evaluations in order.
    pub fn swap_paths(&mut self, other: &mut KneeWorkspace) {
        std::mem::swap(&mut self.at.paths, &mut other.at.paths);
    }

    /// The coordinate vector and body poses of the last evaluation or
    /// [`PassiveKnee::place`].
    pub fn state(&self) -> (&[f64], &Poses) {
        (&self.at.q, &self.at.poses)
    }
}

/// Whether free coordinate i is a translation: the tibiofemoral ones and,
/// in the 12-DOF knee, the patellar ones.
fn force_component(elastic_tendon: bool, i: usize) -> bool {
    (2..5).contains(&i) || (elastic_tendon && (8..11).contains(&i))
}

impl PassiveKnee {
    /// Builds the problem. `mesh` reads a mesh file named in the model
    /// (relative to the model folder). Contact: every contact pair of the
    /// model ([`genu_tissue::ModelContact`]: the casting mesh's layer law,
    /// its thickness measured to its bone where the model asks; the
    /// non-linear formulation evaluated with the linear layer law) on the
    /// target's smooth surface ([`CONTACT_SMOOTHING`]).
    pub fn new(
        model: &Model,
        mesh: impl FnMut(&str) -> Result<TriangleMesh, String>,
        compression: f64,
        free_patella: bool,
    ) -> Result<PassiveKnee, PassiveError> {
        Self::with_patella(
            model,
            mesh,
            compression,
            if free_patella {
                PatellaMode::RigidTendon
            } else {
                PatellaMode::Held
            },
        )
    }

    /// As [`PassiveKnee::new`], with the patella's mode.
    pub fn with_patella(
        model: &Model,
        mesh: impl FnMut(&str) -> Result<TriangleMesh, String>,
        compression: f64,
        mode: PatellaMode,
    ) -> Result<PassiveKnee, PassiveError> {
        let free_patella = mode != PatellaMode::Held;
        let elastic_tendon = mode == PatellaMode::ElasticTendon;
        let model = model.clone();
        let knee = model
            .knee
            .clone()
            .ok_or_else(|| PassiveError::Model("the model defines no knee".into()))?;
        let coord = |n: &str| {
            model
                .index
                .coordinates
                .get(n)
                .copied()
                .ok_or_else(|| PassiveError::Model(format!("no coordinate '{n}'")))
        };
        // The tibiofemoral joint's six coordinates, flexion first.
        let ji = *model
            .index
            .joints
            .get(&knee.tibiofemoral_joint)
            .ok_or_else(|| {
                PassiveError::Model(format!("no joint '{}'", knee.tibiofemoral_joint))
            })?;
        let genu_model::JointKind::Custom { axes } = &model.joints[ji].kind else {
            return Err(PassiveError::Model(format!(
                "joint '{}' is not a custom joint",
                knee.tibiofemoral_joint
            )));
        };
        let mut tf = Vec::new();
        for ax in axes.iter() {
            let name = ax.coordinate.as_deref().ok_or_else(|| {
                PassiveError::Model(format!(
                    "an axis of '{}' has no coordinate",
                    knee.tibiofemoral_joint
                ))
            })?;
            tf.push(coord(name)?);
        }
        if tf.len() != 6 {
            return Err(PassiveError::Model(format!(
                "joint '{}' has {} coordinates, 6 expected",
                knee.tibiofemoral_joint,
                tf.len()
            )));
        }
        let flexion = tf[0];
        let tibiofemoral = [tf[1], tf[2], tf[3], tf[4], tf[5]];
        let param = PatellarParameterisation::new(&model, &knee)
            .map_err(|e| PassiveError::Model(e.to_string()))?;

        // Ligaments spanning knee bodies only; the patellar tendon is rigid.
        let knee_bodies = [&knee.femur.body, &knee.tibia.body, &knee.patella.body].map(|b| {
            model
                .body(b)
                .ok_or_else(|| PassiveError::Model(format!("the knee names an unknown body '{b}'")))
        });
        let knee_bodies: Vec<BodyId> = knee_bodies.into_iter().collect::<Result<_, _>>()?;
        let bodies = KneeBodies {
            femur: knee_bodies[0],
            tibia: knee_bodies[1],
            patella: knee_bodies[2],
        };
        let mut bundles = Vec::new();
        for (i, l) in model.ligaments.iter().enumerate() {
            let tendon = knee.patellar_tendon.bundles.contains(&l.name);
            if (tendon && !elastic_tendon)
                || !l
                    .path
                    .points
                    .iter()
                    .all(|p| bodies.contains(&model, p.body_id))
            {
                continue;
            }
            bundles.push(bundle(&model, i, bodies.patella)?);
        }

        // Contact: every pair of the model, evaluated on the target's smooth surface.
        let options = ContactOptions {
            smoothing: Some(CONTACT_SMOOTHING),
            ..ContactOptions::default()
        };
        let contact = ModelContact::new(&model, mesh, &options)?;
        let frame = |f: &genu_model::BodyFrame| Frame {
            body: f.body_id,
            offset: f.offset.isometry(),
        };

        let mut q: Vec<f64> = model.coordinates.iter().map(|c| c.default_value).collect();
        let mut poses = Poses::new(&model);
        forward_kinematics(&model, &q, &mut poses);
        let (patella_reference, _) = param.parameters_of(&poses, &q);
        param.apply(&poses, &patella_reference, &mut q);
        Ok(PassiveKnee {
            tibia_anatomical: frame(&knee.tibia),
            femur_anatomical: frame(&knee.femur),
            knee,
            flexion,
            tf_joint: ji,
            tibiofemoral,
            param,
            patella_reference,
            free_patella,
            elastic_tendon,
            bundles,
            compression,
            contact,
            femur: Frame {
                body: bodies.femur,
                offset: Isometry3::identity(),
            },
            reference_q: q,
            contact_active: true,
            model,
        })
    }

    /// A workspace for evaluating this knee (as it is now), at the model's
    /// default pose.
    pub fn workspace(&self) -> KneeWorkspace {
        let mut poses = Poses::new(&self.model);
        forward_kinematics(&self.model, &self.reference_q, &mut poses);
        let at = Placement {
            q: self.reference_q.clone(),
            poses,
            jac: BodyJacobians::new(&self.model),
            moment_arms: vec![0.0; self.model.coordinates.len()],
            paths: self.bundles.iter().map(|b| b.path.clone()).collect(),
        };
        KneeWorkspace {
            probe: at.clone(),
            at,
            contact: self.contact.workspace(),
            faces: None,
        }
    }

    /// The patellofemoral joint's coordinates (rotations, translations).
    pub fn patellar_coordinates(&self) -> Vec<CoordId> {
        self.param
            .rotations
            .iter()
            .chain(self.param.translations.iter())
            .copied()
            .collect()
    }

    /// Number of free coordinates.
    pub fn free_count(&self) -> usize {
        match (self.free_patella, self.elastic_tendon) {
            (false, _) => 5,
            (true, false) => 10,
            (true, true) => 11,
        }
    }

    /// Whether free coordinate i is a translation (its residual a force).
    pub fn is_force(&self, i: usize) -> bool {
        force_component(self.elastic_tendon, i)
    }

    /// The free coordinates of the model's default pose.
    pub fn default_free(&self) -> Vec<f64> {
        let mut z: Vec<f64> = self
            .tibiofemoral
            .iter()
            .map(|&c| self.model.coordinates[c].default_value)
            .collect();
        if self.elastic_tendon {
            z.extend(
                self.patellar_coordinates()
                    .iter()
                    .map(|&c| self.reference_q[c]),
            );
        } else if self.free_patella {
            z.extend_from_slice(&self.patella_reference);
        }
        z
    }

    fn patella_of(&self, z: &[f64]) -> [f64; 5] {
        if self.free_patella && !self.elastic_tendon {
            [z[5], z[6], z[7], z[8], z[9]]
        } else {
            self.patella_reference
        }
    }

    /// Adds the ligaments that cross the knee and another joint too (in the
    /// Lenhart model the iliotibial band, from the pelvis over the hip to
    /// the tibia), whose force also depends on the driven pose
    /// ([`KneeWorkspace::set_base_pose`]). A knee on its own, as in a
    /// passive-flexion rig, has none; in the whole body (FDK) they act.
    /// Returns their names.
    pub fn add_multi_joint_ligaments(&mut self) -> Result<Vec<String>, PassiveError> {
        let model = &self.model;
        let bodies = KneeBodies {
            femur: self.knee.femur.body_id,
            tibia: self.knee.tibia.body_id,
            patella: self.knee.patella.body_id,
        };
        let mut added = Vec::new();
        for (i, l) in model.ligaments.iter().enumerate() {
            let points = &l.path.points;
            if points.iter().any(|p| bodies.below(model, p.body_id))
                && !points.iter().all(|p| bodies.contains(model, p.body_id))
                && !self.bundles.iter().any(|b| b.ligament == i)
            {
                added.push(bundle(model, i, bodies.patella)?);
            }
        }
        let names = added.iter().map(|b| b.name.clone()).collect();
        self.bundles.extend(added);
        Ok(names)
    }

    /// Sets the workspace's coordinates and poses for flexion and free
    /// coordinates z.
    pub fn place(&self, ws: &mut KneeWorkspace, flexion: f64, z: &[f64]) {
        self.place_at(&mut ws.at, flexion, z);
    }

    fn place_at(&self, at: &mut Placement, flexion: f64, z: &[f64]) {
        // Bundles added or removed since the workspace was made: their paths
        // afresh (each evaluation starts them afresh anyway).
        if at.paths.len() != self.bundles.len() {
            at.paths = self.bundles.iter().map(|b| b.path.clone()).collect();
        }
        at.q[self.flexion] = flexion;
        for (k, &c) in self.tibiofemoral.iter().enumerate() {
            at.q[c] = z[k];
        }
        if self.elastic_tendon {
            for (k, c) in self.patellar_coordinates().into_iter().enumerate() {
                at.q[c] = z[5 + k];
            }
            forward_kinematics(&self.model, &at.q, &mut at.poses);
            return;
        }
        let s = self.patella_of(z);
        forward_kinematics(&self.model, &at.q, &mut at.poses);
        self.param.apply(&at.poses, &s, &mut at.q);
        forward_kinematics(&self.model, &at.q, &mut at.poses);
    }

    /// Bundle k's length at the placement's pose (m), its path there (its
    /// wraps warm-started from the placement's last evaluation).
    fn bundle_path(&self, at: &mut Placement, k: usize) -> f64 {
        let b = &self.bundles[k];
        at.paths[k].evaluate(
            &self.model,
            &self.model.ligaments[b.ligament].path,
            &at.q,
            &at.poses,
        )
    }

    /// Bundle k's moment arms at the placement's pose, into
    /// `at.moment_arms` (after [`PassiveKnee::bundle_path`] and
    /// `at.jac.update`).
    fn bundle_moment_arms(&self, at: &mut Placement, k: usize) {
        let b = &self.bundles[k];
        at.paths[k].moment_arms(
            &self.model,
            &self.model.ligaments[b.ligament].path,
            &at.q,
            &at.poses,
            &at.jac,
            &mut at.moment_arms,
        );
    }

    /// G = dq/dz (coordinates x free) at the workspace's pose (of the last
    /// [`PassiveKnee::place`] with the same z).
    pub fn coordinate_map(&self, ws: &KneeWorkspace, z: &[f64]) -> DMatrix<f64> {
        self.coordinate_map_at(&ws.at, z)
    }

    fn coordinate_map_at(&self, at: &Placement, z: &[f64]) -> DMatrix<f64> {
        let nz = self.free_count();
        let mut g = DMatrix::zeros(self.model.coordinates.len(), nz);
        for i in 0..5 {
            g[(self.tibiofemoral[i], i)] = 1.0;
        }
        if self.elastic_tendon {
            for (k, c) in self.patellar_coordinates().into_iter().enumerate() {
                g[(c, 5 + k)] = 1.0;
            }
            return g;
        }
        let s = self.patella_of(z);
        let (ds, dq) = self
            .param
            .jacobians(&self.model, &at.q, &at.poses, &s, &self.tibiofemoral);
        for i in 0..5 {
            for j in 0..3 {
                g[(self.param.translations[j], i)] = dq[(j, i)];
            }
        }
        if self.free_patella {
            for k in 0..5 {
                if k < 3 {
                    g[(self.param.rotations[k], 5 + k)] = 1.0;
                }
                for j in 0..3 {
                    g[(self.param.translations[j], 5 + k)] = ds[(j, k)];
                }
            }
        }
        g
    }

    /// The direction of the flexion equation (one entry per model
    /// coordinate) at the workspace's pose: the flexion coordinate and the
    /// patellar translations that keep the patella's five tendon
    /// parameters, so that the quadriceps, which pull on the patella, act
    /// on knee flexion. Under the rigid tendon this is dq/d(flexion) at
    /// fixed z; with the elastic tendon the patella's coordinates are free,
    /// and the parameters are those of its current pose (the equilibrium is
    /// the same: the patellar equations, added in with these weights,
    /// vanish there).
    pub fn flexion_map(&self, ws: &KneeWorkspace, z: &[f64]) -> DVector<f64> {
        let at = &ws.at;
        let mut g = DVector::zeros(self.model.coordinates.len());
        g[self.flexion] = 1.0;
        let s = if self.elastic_tendon {
            self.param.parameters_of(&at.poses, &at.q).0
        } else {
            self.patella_of(z)
        };
        let (_, dq) = self
            .param
            .jacobians(&self.model, &at.q, &at.poses, &s, &[self.flexion]);
        for j in 0..3 {
            g[self.param.translations[j]] += dq[(j, 0)];
        }
        g
    }

    /// Twist Jacobian (6 x ncoords) of `body` relative to `frame`, in that
    /// frame's axes at its origin (genu_tissue's conventions with `frame`
    /// the target's), at the placement's pose.
    fn relative_jacobian(&self, at: &Placement, body: BodyId, frame: &Frame) -> Matrix6xX<f64> {
        let x_gf = frame.in_ground(&at.poses);
        let o = Point3::from(x_gf.translation.vector);
        let jb = frame_jacobian(&self.model, &at.q, &at.poses, body, &o);
        let jf = frame_jacobian(&self.model, &at.q, &at.poses, frame.body, &o);
        let r = x_gf.rotation.inverse().to_rotation_matrix();
        let mut j = jb - jf;
        for mut col in j.column_iter_mut() {
            let w = r * Vector3::new(col[0], col[1], col[2]);
            let v = r * Vector3::new(col[3], col[4], col[5]);
            col.copy_from_slice(&[w.x, w.y, w.z, v.x, v.y, v.z]);
        }
        j
    }

    /// Each pair's casting body relative to its target mesh frame
    /// ([`PassiveKnee::relative_jacobian`]), computed once for pairs that
    /// share both.
    fn pair_jacobians(&self, at: &Placement) -> Vec<Matrix6xX<f64>> {
        let mut out: Vec<Matrix6xX<f64>> = Vec::with_capacity(self.contact.pairs.len());
        for (k, p) in self.contact.pairs.iter().enumerate() {
            let same = self.contact.pairs[..k]
                .iter()
                .position(|o| o.casting.body == p.casting.body && o.target == p.target);
            let j = match same {
                Some(i) => out[i].clone(),
                None => self.relative_jacobian(at, p.casting.body, &Frame::of(&p.target)),
            };
            out.push(j);
        }
        out
    }

    /// Whether pair `p` acts: contact is on and, unless the patella is
    /// free, neither of its meshes is on the patella.
    fn pair_acts(&self, p: &ModelPair) -> bool {
        let patella = self.knee.patella.body_id;
        self.contact_active
            && (self.free_patella || (p.casting.body != patella && p.target.body != patella))
    }

    /// The follower compression on the tibia as a wrench in the femur's
    /// body frame (moment about its origin, force).
    fn external_wrench(&self, at: &Placement) -> Vector6<f64> {
        let x_f = self.femur.in_ground(&at.poses).inverse();
        let x_t = x_f * self.tibia_anatomical.in_ground(&at.poses);
        let f = x_t.rotation * Vector3::y() * self.compression;
        let p = x_t.translation.vector;
        let m = p.cross(&f);
        Vector6::new(m.x, m.y, m.z, f.x, f.y, f.z)
    }

    /// Generalised forces (one per model coordinate) at (flexion, z) of
    /// frozen bundle tensions `forces` and contact wrenches (tibia,
    /// patella): the geometric part of the stiffness is its derivative.
    /// Needs kinematics and the taut bundles' paths only, no contact search.
    /// Places the workspace at (flexion, z).
    pub fn frozen_generalised(
        &self,
        ws: &mut KneeWorkspace,
        flexion: f64,
        z: &[f64],
        forces: &[f64],
        wrenches: &[Vector6<f64>],
    ) -> DVector<f64> {
        self.frozen_at(&mut ws.at, flexion, z, forces, wrenches)
    }

    fn frozen_at(
        &self,
        at: &mut Placement,
        flexion: f64,
        z: &[f64],
        forces: &[f64],
        wrenches: &[Vector6<f64>],
    ) -> DVector<f64> {
        self.place_at(at, flexion, z);
        let nc = self.model.coordinates.len();
        let mut tau = DVector::zeros(nc);
        if forces.iter().any(|&f| f > 0.0) {
            at.jac.update(&self.model, &at.q, &at.poses);
        }
        for k in 0..self.bundles.len() {
            if forces[k] > 0.0 {
                self.bundle_path(at, k);
                self.bundle_moment_arms(at, k);
                for c in 0..nc {
                    tau[c] += forces[k] * at.moment_arms[c];
                }
            }
        }
        for ((p, j), w) in self
            .contact
            .pairs
            .iter()
            .zip(self.pair_jacobians(at))
            .zip(wrenches)
        {
            if self.pair_acts(p) {
                tau += j.transpose() * w;
            }
        }
        let jt = self.relative_jacobian(at, self.knee_tibia(), &self.femur);
        tau += jt.transpose() * self.external_wrench(at);
        tau
    }

    /// The knee's generalised forces at (flexion, z), with the analytic
    /// elastic stiffness when `with_stiffness`; leaves the workspace there.
    pub fn knee_forces(
        &self,
        ws: &mut KneeWorkspace,
        flexion: f64,
        z: &[f64],
        with_stiffness: bool,
    ) -> KneeForces {
        let at = &mut ws.at;
        self.place_at(at, flexion, z);
        let nc = self.model.coordinates.len();
        let nz = self.free_count();
        at.jac.update(&self.model, &at.q, &at.poses);
        let g = self.coordinate_map_at(at, z);
        let mut tau_q = DVector::zeros(nc);
        let mut elastic = DMatrix::zeros(nc, nz);
        let mut forces = vec![0.0; self.bundles.len()];
        let mut lengths = vec![0.0; self.bundles.len()];
        let patella = self.knee.patella.body_id;
        let x_gp = at.poses.body[patella];
        let mut patella_force = Vector3::zeros();
        let mut tendon_bundles = 0.0;
        for (k, b) in self.bundles.iter().enumerate() {
            let l = self.bundle_path(at, k);
            lengths[k] = l;
            if b.on_patella && !self.free_patella {
                continue;
            }
            let f = b.law.evaluate(l, 0.0);
            forces[k] = f.force;
            if self.knee.patellar_tendon.bundles.contains(&b.name) {
                tendon_bundles += f.force;
            }
            if f.force <= 0.0 && f.df_dl == 0.0 {
                continue;
            }
            self.bundle_moment_arms(at, k);
            let r = DVector::from_column_slice(&at.moment_arms);
            tau_q.axpy(f.force, &r, 1.0);
            if with_stiffness {
                // dF/dz = dF/dl dl/dz, dl/dz = -(G^T r).
                let rz = g.transpose() * &r;
                elastic.ger(-f.df_dl, &r, &rz, 1.0);
            }
            if b.on_patella && f.force > 0.0 && !self.elastic_tendon {
                // Force on the patella from this bundle (for the tendon's reaction).
                let points: Vec<_> = at.paths[k]
                    .current_points()
                    .iter()
                    .map(|p| (p.body, p.ground))
                    .collect();
                let pts: Vec<Point3<f64>> = points.iter().map(|p| p.1).collect();
                let (_, pf) = path_point_forces(&pts, f.force);
                for (i, (body, _)) in points.iter().enumerate() {
                    if *body == patella {
                        patella_force += pf[i];
                    }
                }
            }
        }
        // Contact, pair by pair: the casting mesh's pose in the target's.
        let mut results = Vec::with_capacity(self.contact.pairs.len());
        for (k, (p, scratch)) in self
            .contact
            .pairs
            .iter()
            .zip(&mut ws.contact.pairs)
            .enumerate()
        {
            if !self.pair_acts(p) {
                results.push(genu_tissue::PairResult {
                    sites: p
                        .pair
                        .site_names()
                        .iter()
                        .map(|n| genu_tissue::SiteResult::empty(n))
                        .collect(),
                    regulariser: None,
                });
                continue;
            }
            let x_gt = at.poses.body[p.target.body] * p.target.offset;
            let x_tc = x_gt.inverse() * (at.poses.body[p.casting.body] * p.casting.offset);
            results.push(match &ws.faces {
                Some(f) => p
                    .pair
                    .evaluate_on_faces(scratch, &x_tc, &f[k], with_stiffness),
                None => p.pair.evaluate(scratch, &x_tc, with_stiffness),
            });
        }
        let wrenches: Vec<Vector6<f64>> = results.iter().map(|r| r.total_wrench()).collect();
        let jacobians = self.pair_jacobians(at);
        // The patella's contact force in ground, for the tendon's reaction
        // (a pair's wrench acts on its casting mesh, its opposite on the target).
        let mut patella_contact = Vector3::zeros();
        for (k, p) in self.contact.pairs.iter().enumerate() {
            if !self.pair_acts(p) {
                continue;
            }
            tau_q += jacobians[k].transpose() * wrenches[k];
            if with_stiffness {
                let jz = &jacobians[k] * &g;
                elastic += jacobians[k].transpose() * (results[k].total_stiffness() * &jz);
            }
            let on_target = (at.poses.body[p.target.body] * p.target.offset).rotation
                * wrenches[k].fixed_rows::<3>(3).into_owned();
            if p.casting.body == patella {
                patella_contact += on_target;
            }
            if p.target.body == patella {
                patella_contact -= on_target;
            }
        }
        let jt = self.relative_jacobian(at, self.knee_tibia(), &self.femur);
        tau_q += jt.transpose() * self.external_wrench(at);
        // Tendon reaction: the patella's net force along the tendon.
        let mut tendon_force = tendon_bundles;
        if self.free_patella && !self.elastic_tendon {
            patella_force += patella_contact;
            let a = at.poses.body[self.knee_tibia()]
                * Point3::from(self.knee.patellar_tendon.tibia_point);
            let p = x_gp * Point3::from(self.knee.patellar_tendon.patella_point);
            tendon_force = patella_force.dot(&(p - a).normalize());
        }
        let contact = ContactResult { pairs: results };
        KneeForces {
            generalised: tau_q,
            elastic: with_stiffness.then_some(elastic),
            forces,
            lengths,
            contact,
            wrenches,
            tendon_force,
        }
    }

    /// Residual and stiffness at (flexion, z); the geometric stiffness's
    /// perturbed poses are evaluated in the workspace's own buffers, so
    /// the workspace is left at (flexion, z).
    fn evaluate(
        &self,
        ws: &mut KneeWorkspace,
        flexion: f64,
        z: &[f64],
        with_stiffness: bool,
        geometric: bool,
    ) -> Evaluation {
        let k = self.knee_forces(ws, flexion, z, with_stiffness);
        let g = self.coordinate_map_at(&ws.at, z);
        let tau = g.transpose() * &k.generalised;
        let stiffness = k.elastic.as_ref().map(|e| {
            let mut h = g.transpose() * e;
            if geometric {
                let step = 1e-6;
                // The paths go with the perturbed poses and come back.
                ws.swap_paths_with_probe();
                let probe = &mut ws.probe;
                let mut zp = z.to_vec();
                for i in 0..z.len() {
                    zp[i] = z[i] + step;
                    let plus = self.frozen_at(probe, flexion, &zp, &k.forces, &k.wrenches);
                    let gp = self.coordinate_map_at(probe, &zp);
                    zp[i] = z[i] - step;
                    let minus = self.frozen_at(probe, flexion, &zp, &k.forces, &k.wrenches);
                    let gm = self.coordinate_map_at(probe, &zp);
                    zp[i] = z[i];
                    h.set_column(
                        i,
                        &(h.column(i)
                            + (gp.transpose() * plus - gm.transpose() * minus) / (2.0 * step)),
                    );
                }
                ws.swap_paths_with_probe();
            }
            h
        });
        Evaluation {
            tau,
            stiffness,
            forces: k.forces,
            lengths: k.lengths,
            contact: k.contact,
            tendon_force: k.tendon_force,
        }
    }

    /// The patella's body and the unit direction (ground) from the tendon's
    /// tibial to its patellar attachment at the workspace's pose: a force
    /// on the patella along it is held by the rigid tendon's tension.
    pub fn tendon_direction(&self, ws: &KneeWorkspace) -> (BodyId, Vector3<f64>) {
        let poses = &ws.at.poses;
        let a = poses.body[self.knee_tibia()] * Point3::from(self.knee.patellar_tendon.tibia_point);
        let patella = self.knee.patella.body_id;
        let p = poses.body[patella] * Point3::from(self.knee.patellar_tendon.patella_point);
        (patella, (p - a).normalize())
    }

    fn knee_tibia(&self) -> BodyId {
        self.tibia_anatomical.body
    }

    /// Solves the equilibrium at knee flexion `flexion` (rad) from the free
    /// coordinates `start` (e.g. the previous degree's solution), with the
    /// workspace's base pose and held faces.
    pub fn solve(
        &self,
        ws: &mut KneeWorkspace,
        flexion: f64,
        start: &[f64],
        options: &SolveOptions,
    ) -> Result<Equilibrium, PassiveError> {
        options.validate()?;
        let nz = self.free_count();
        if start.len() != nz {
            return Err(PassiveError::Model(format!(
                "{} free coordinates given, {} expected",
                start.len(),
                nz
            )));
        }
        let elastic = self.elastic_tendon;
        let is_force = move |i: usize| force_component(elastic, i);
        let geometric = options.geometric_stiffness;
        let o = newton::solve(start, &is_force, options, |z, jac| {
            self.evaluate(ws, flexion, z, jac, jac && geometric)
        });
        if !o.converged {
            return Err(PassiveError::NotConverged {
                flexion_deg: flexion.to_degrees(),
                iterations: o.iterations,
                force: o.force,
                moment: o.moment,
            });
        }
        Ok(self.equilibrium(
            ws,
            flexion,
            o.z.as_slice(),
            o.point,
            o.iterations,
            o.evaluations,
            o.force,
            o.moment,
        ))
    }

    #[allow(clippy::too_many_arguments)]
    fn equilibrium(
        &self,
        ws: &mut KneeWorkspace,
        flexion: f64,
        z: &[f64],
        e: Evaluation,
        iterations: usize,
        evaluations: usize,
        fr: f64,
        mr: f64,
    ) -> Equilibrium {
        self.place(ws, flexion, z);
        let sites = self.site_loads(ws, &e.contact, &self.femur_anatomical);
        let poses = &ws.at.poses;
        Equilibrium {
            flexion,
            q: ws.at.q.clone(),
            z: z.to_vec(),
            patella: self.patella_of(z),
            iterations,
            evaluations,
            residual_force: fr,
            residual_moment: mr,
            bundle_forces: e.forces,
            bundle_lengths: e.lengths,
            sites,
            tendon_force: e.tendon_force,
            measures: genu_kinematics::measures::clinical_measures(&self.knee, poses),
            tibia_translation: {
                let j = &self.model.joints[self.tf_joint];
                let x_fm = poses.joint_frame[self.tf_joint].inverse()
                    * poses.body[j.child_frame.body_id]
                    * j.child_frame.offset.isometry();
                x_fm.rotation.inverse() * x_fm.translation.vector
            },
        }
    }

    /// The contact sites at the workspace's pose in the tibial anatomical
    /// frame (x anterior, y superior, z right): forces on the tibia or
    /// patella, centres of pressure from the tibial origin (m).
    pub fn sites_in_tibia(&self, ws: &KneeWorkspace, contact: &ContactResult) -> Vec<SiteLoad> {
        self.site_loads(ws, contact, &self.tibia_anatomical)
    }

    /// The contact sites at the workspace's pose in `frame`'s axes, centres
    /// of pressure from its origin.
    fn site_loads(
        &self,
        ws: &KneeWorkspace,
        contact: &ContactResult,
        frame: &Frame,
    ) -> Vec<SiteLoad> {
        let poses = &ws.at.poses;
        let x_ga = frame.in_ground(poses);
        let mut out = Vec::new();
        for (p, r) in self.contact.pairs.iter().zip(&contact.pairs) {
            let x_ta = (poses.body[p.target.body] * p.target.offset).inverse() * x_ga;
            out.extend(r.sites.iter().map(|s| SiteLoad {
                name: s.name.clone(),
                force: x_ta.rotation.inverse() * s.force(),
                contact_area: s.contact_area,
                peak_pressure: s.peak_pressure,
                triangles_in_contact: s.triangles_in_contact,
                centre_of_pressure: s.centre_of_pressure.map(|c| (x_ta.inverse() * c).coords),
            }));
        }
        out
    }

    /// The names of the contact sites, in the order of every site list.
    pub fn site_names(&self) -> Vec<String> {
        self.contact.site_names()
    }

    /// Turns the cartilage contact off for every evaluation of this knee (a
    /// builder option): with the ligaments removed, a knee that cannot
    /// reach equilibrium (tests of the solver's limits).
    pub fn disable_contact(&mut self) {
        self.contact_active = false;
    }

    /// The knee's anatomical description (frames, landmarks, tendon).
    pub fn knee(&self) -> &Knee {
        &self.knee
    }

    /// Residual and stiffness at (flexion, z), for tests of the Jacobian.
    pub fn residual_and_stiffness(
        &self,
        ws: &mut KneeWorkspace,
        flexion: f64,
        z: &[f64],
        geometric: bool,
    ) -> (DVector<f64>, DMatrix<f64>) {
        let e = self.evaluate(ws, flexion, z, true, geometric);
        (e.tau, e.stiffness.unwrap_or_else(|| DMatrix::zeros(0, 0)))
    }

    /// Holds the contact faces of an evaluation at (flexion, z) for the
    /// workspace's evaluations that follow (each casting triangle keeps its
    /// target face, planes extended past their edges: the smooth branch
    /// there), or with `None` searches again at every evaluation. For
    /// checking the stiffness against finite differences without the force
    /// jumps where a hit point crosses a femoral edge, and for finishing a
    /// stalled solve on one branch.
    pub fn hold_contact_faces(&self, ws: &mut KneeWorkspace, at: Option<(f64, &[f64])>) {
        ws.faces = None;
        if let Some((flexion, z)) = at {
            self.evaluate(ws, flexion, z, false, false);
            ws.faces = Some(
                ws.contact
                    .pairs
                    .iter()
                    .map(|s| s.triangle_contacts().to_vec())
                    .collect(),
            );
        }
    }

    /// Bundle lengths at the pose (flexion, z).
    pub fn bundle_lengths(&self, ws: &mut KneeWorkspace, flexion: f64, z: &[f64]) -> Vec<f64> {
        let at = &mut ws.at;
        self.place_at(at, flexion, z);
        (0..self.bundles.len())
            .map(|k| self.bundle_path(at, k))
            .collect()
    }

    /// The unit direction (ground) of each bundle's pull on the body of its
    /// last path point, at the pose (flexion, z).
    pub fn bundle_directions(
        &self,
        ws: &mut KneeWorkspace,
        flexion: f64,
        z: &[f64],
    ) -> Vec<Vector3<f64>> {
        let at = &mut ws.at;
        self.place_at(at, flexion, z);
        (0..self.bundles.len())
            .map(|k| {
                self.bundle_path(at, k);
                let p = at.paths[k].current_points();
                let n = p.len();
                if n < 2 {
                    Vector3::zeros()
                } else {
                    (p[n - 2].ground - p[n - 1].ground)
                        .try_normalize(0.0)
                        .unwrap_or_else(Vector3::zeros)
                }
            })
            .collect()
    }
}
