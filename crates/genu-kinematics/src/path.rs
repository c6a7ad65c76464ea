//! Muscle and ligament paths: the current path (active points, wrap tangent
//! points), its length and its moment arms, as OpenSim's GeometryPath.
//!
//! The current path is built as OpenSim builds it: the active path points in
//! order (conditional points by their coordinate's range, moving points at
//! their functions' values), then each wrap object in turn, tried on every
//! segment of its point range; the first segment that must wrap (the
//! straight line crosses the surface) is taken, otherwise the one whose
//! wrapping changes the length least. Two tangent points, fixed in the wrap
//! object's body, are inserted; the length between them is the length on
//! the surface.
//!
//! Moment arms are -dL/dq (OpenSim's sign). Because each wrapped piece is a
//! shortest path, moving a tangent point along the surface does not change
//! the length to first order, so dL/dq is the sum, over the current points,
//! of the length gradient at the point (the unit vectors of its two straight
//! segments) times the velocity of the point as fixed in its body, tangent
//! points counting as fixed in the wrap object's body; moving points add
//! their functions' derivatives. Per body these gradients reduce to a force
//! and a moment, applied to the body's frame Jacobian ([`BodyJacobians`],
//! computed once per pose and shared by all paths).
//!
//! With [`WrapFidelity::OpenSim`] (see [`PathEvaluator::set_fidelity`]) the
//! wraps are OpenSim's own constructions, not shortest paths; the same sum
//! then gives OpenSim's computeMomentArm (a unit tension's generalised
//! force with the tangent points fixed in the wrap body), which is not the
//! derivative of that length.

use genu_model::{BodyId, GeometryPath, Model, PathPointKind};
use nalgebra::{Isometry3, Matrix6xX, Point3, Vector3};

use crate::pose::{frame_jacobian, Poses};
use crate::wrap::{self, Method, Quadrant, Status, WarmStart, Wrap, WrapError, WrapFidelity};

/// Why a path cannot be evaluated.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PathError {
    /// A wrap object of the path cannot be used.
    #[error("path of '{path}', wrap object '{wrap}': {source}")]
    Wrap {
        /// Name of the muscle or ligament.
        path: String,
        /// Name of the wrap object.
        wrap: String,
        /// What is wrong with it.
        source: WrapError,
    },
}

/// Where a point of the current path comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Origin {
    /// `GeometryPath::points[i]`.
    Point(usize),
    /// A tangent point of `GeometryPath::wraps[wrap]`: the first (`second ==
    /// false`) or the second along the path.
    Wrap {
        /// Index into `GeometryPath::wraps`.
        wrap: usize,
        /// Whether it is the second tangent point along the path.
        second: bool,
    },
}

/// A point of the current path.
#[derive(Debug, Clone, Copy)]
pub struct CurrentPoint {
    /// Where the point comes from.
    pub origin: Origin,
    /// The body the point is fixed in (the wrap object's body for tangent points).
    pub body: BodyId,
    /// Location in the body frame (m).
    pub local: Point3<f64>,
    /// Position in ground (m).
    pub ground: Point3<f64>,
}

/// A path's wrap, prepared once: shape parameters parsed, frame composed.
#[derive(Debug, Clone, Copy)]
struct PreparedWrap {
    object: usize,
    quadrant: Quadrant,
    method: Method,
    /// Wrap frame in its body's frame.
    body_from_wrap: Isometry3<f64>,
    body: BodyId,
    /// Range of path points (0-based, inclusive), as OpenSim's 1-based range.
    start: usize,
    end: usize,
}

/// The state of one wrap of a path after an evaluation.
#[derive(Debug, Clone, Copy)]
pub struct WrapState {
    /// OpenSim's code for the last segment tried (or the one taken).
    pub status: Status,
    /// Whether the path currently wraps over it.
    pub active: bool,
    /// The wrap of the segment taken (wrap frame).
    pub result: Wrap,
    warm: WarmStart,
    warm_segment: (Origin, Origin),
}

/// Evaluates one `GeometryPath`; keeps its buffers between evaluations so
/// that repeated evaluation does not allocate.
#[derive(Debug, Clone)]
pub struct PathEvaluator {
    wraps: Vec<PreparedWrap>,
    states: Vec<WrapState>,
    current: Vec<CurrentPoint>,
    grad: Vec<Vector3<f64>>,
    order: Vec<usize>,
    results: Vec<Status>,
    /// Distinct bodies of the path's points and wraps, with per-body
    /// (moment about the ground origin, force) of the length gradient.
    bodies: Vec<BodyId>,
    loads: Vec<(Vector3<f64>, Vector3<f64>)>,
    length: f64,
    fidelity: WrapFidelity,
}

fn point_location(pt: &genu_model::PathPoint, q: &[f64]) -> Point3<f64> {
    let mut p = Point3::from(pt.location);
    if let PathPointKind::Moving { x, y, z, coord_ids } = &pt.kind {
        for (k, comp) in [x, y, z].into_iter().enumerate() {
            if let (Some((_, f)), Some(c)) = (comp, coord_ids[k]) {
                p[k] = f.eval(q[c])[0];
            }
        }
    }
    p
}

/// OpenSim's ConditionalPathPoint: active within its range widened by 1e-5
/// (of the coordinate's unit) at both ends.
fn point_active(pt: &genu_model::PathPoint, q: &[f64]) -> bool {
    match &pt.kind {
        PathPointKind::Conditional {
            range, coord_id, ..
        } => {
            let v = q[*coord_id];
            v >= range[0] - 1e-5 && v <= range[1] + 1e-5
        }
        _ => true,
    }
}

impl PathEvaluator {
    /// Prepares the evaluation of `path`; `owner` names it in errors.
    pub fn new(
        model: &Model,
        owner: &str,
        path: &GeometryPath,
    ) -> Result<PathEvaluator, PathError> {
        let n = path.points.len();
        let mut wraps = Vec::with_capacity(path.wraps.len());
        for pw in &path.wraps {
            let obj = &model.wrap_objects[pw.wrap_id];
            let err = |source| PathError::Wrap {
                path: owner.to_string(),
                wrap: obj.name.clone(),
                source,
            };
            wrap::check_shape(&obj.shape).map_err(err)?;
            let quadrant = Quadrant::parse(&obj.quadrant).map_err(err)?;
            let method = Method::parse(&pw.method).map_err(err)?;
            let (start, end) = match pw.range {
                Some([a, b]) => (
                    if a < 1 { 0 } else { (a - 1) as usize },
                    if b < 1 {
                        n.saturating_sub(1)
                    } else {
                        (b - 1) as usize
                    },
                ),
                None => (0, n.saturating_sub(1)),
            };
            wraps.push(PreparedWrap {
                object: pw.wrap_id,
                quadrant,
                method,
                body_from_wrap: obj.frame.offset.isometry(),
                body: obj.frame.body_id,
                start: start.min(n.saturating_sub(1)),
                end: end.min(n.saturating_sub(1)),
            });
        }
        let mut bodies: Vec<BodyId> = path
            .points
            .iter()
            .map(|p| p.body_id)
            .chain(wraps.iter().map(|w| w.body))
            .collect();
        bodies.sort_unstable();
        bodies.dedup();
        let cap = n + 2 * wraps.len();
        let none = WrapState {
            status: Status::NoWrap,
            active: false,
            result: Wrap::none(Status::NoWrap),
            warm: WarmStart::default(),
            warm_segment: (Origin::Point(0), Origin::Point(0)),
        };
        Ok(PathEvaluator {
            states: vec![none; wraps.len()],
            order: (0..wraps.len()).collect(),
            results: vec![Status::NoWrap; wraps.len()],
            wraps,
            current: Vec::with_capacity(cap),
            grad: Vec::with_capacity(cap),
            loads: vec![(Vector3::zeros(), Vector3::zeros()); bodies.len()],
            bodies,
            length: 0.0,
            fidelity: WrapFidelity::Exact,
        })
    }

    /// Chooses the wrap construction for later evaluations ([`WrapFidelity`]).
    pub fn set_fidelity(&mut self, fidelity: WrapFidelity) {
        self.fidelity = fidelity;
        self.forget_warm_starts();
    }

    /// Forgets the wraps' warm starts, so that the next evaluation depends
    /// on its pose alone, not on the poses evaluated before (the ellipsoid
    /// solver's iterates, and so the last bits of its result, depend on
    /// where it starts).
    pub fn forget_warm_starts(&mut self) {
        for st in &mut self.states {
            st.warm.valid = false;
        }
    }

    /// The wrap construction in use.
    pub fn fidelity(&self) -> WrapFidelity {
        self.fidelity
    }

    /// The length after the last [`evaluate`](Self::evaluate) (m).
    pub fn length(&self) -> f64 {
        self.length
    }

    /// The current path after the last evaluation.
    pub fn current_points(&self) -> &[CurrentPoint] {
        &self.current
    }

    /// Per wrap of the path (in `GeometryPath::wraps` order), its state.
    pub fn wrap_states(&self) -> &[WrapState] {
        &self.states
    }

    /// Index into `Model::wrap_objects` of the path's `k`-th wrap.
    pub fn wrap_object(&self, k: usize) -> usize {
        self.wraps[k].object
    }

    /// The surface points of wrap `k` in ground (empty if it is not active).
    pub fn wrap_surface_points<'a>(
        &'a self,
        k: usize,
        poses: &'a Poses,
    ) -> impl Iterator<Item = Point3<f64>> + 'a {
        let st = &self.states[k];
        let to_ground = poses.body[self.wraps[k].body] * self.wraps[k].body_from_wrap;
        let n = if st.active { st.result.n_display } else { 0 };
        st.result.display[..n].iter().map(move |p| to_ground * p)
    }

    /// Builds the current path at the poses and returns its length (m).
    pub fn evaluate(
        &mut self,
        model: &Model,
        path: &GeometryPath,
        q: &[f64],
        poses: &Poses,
    ) -> f64 {
        self.current.clear();
        for (i, pt) in path.points.iter().enumerate() {
            if point_active(pt, q) {
                let local = point_location(pt, q);
                self.current.push(CurrentPoint {
                    origin: Origin::Point(i),
                    body: pt.body_id,
                    local,
                    ground: poses.point(pt.body_id, &local),
                });
            }
        }
        for st in &mut self.states {
            st.active = false;
            st.status = Status::NoWrap;
        }
        self.apply_wraps(model, path, q, poses);
        self.length = self.current_length();
        self.length
    }

    fn current_length(&self) -> f64 {
        let mut len = 0.0;
        for w in self.current.windows(2) {
            match (w[0].origin, w[1].origin) {
                (
                    Origin::Wrap {
                        wrap: a,
                        second: false,
                    },
                    Origin::Wrap {
                        wrap: b,
                        second: true,
                    },
                ) if a == b => len += self.states[a].result.surface_length,
                _ => len += (w[1].ground - w[0].ground).norm(),
            }
        }
        len
    }

    fn remove_wrap_points(&mut self, w: usize) {
        self.current
            .retain(|p| !matches!(p.origin, Origin::Wrap { wrap, .. } if wrap == w));
    }

    /// OpenSim's GeometryPath::applyWrapObjects.
    fn apply_wraps(&mut self, model: &Model, path: &GeometryPath, q: &[f64], poses: &Poses) {
        let n = self.wraps.len();
        if n == 0 {
            return;
        }
        for (i, o) in self.order.iter_mut().enumerate() {
            *o = i;
        }
        let max_iterations = if n < 2 { 1 } else { 8 };
        let mut last_length = f64::INFINITY;
        for kk in 0..max_iterations {
            for i in 0..n {
                let w = self.order[i];
                self.results[i] = Status::NoWrap;
                self.remove_wrap_points(w);
                self.states[w].active = false;
                let pw = self.wraps[w];
                let obj = &model.wrap_objects[pw.object];
                if !obj.active {
                    continue;
                }
                // First and last active points of the range, located in the current path.
                let Some(jf) = (pw.start..=pw.end).find(|&j| point_active(&path.points[j], q))
                else {
                    return;
                };
                let Some(jr) = (pw.start..=pw.end)
                    .rev()
                    .find(|&j| point_active(&path.points[j], q))
                else {
                    return;
                };
                let Some(start) = self
                    .current
                    .iter()
                    .position(|p| p.origin == Origin::Point(jf))
                else {
                    return;
                };
                let Some(end) = self
                    .current
                    .iter()
                    .position(|p| p.origin == Origin::Point(jr))
                else {
                    return;
                };
                let ground_from_wrap = poses.body[pw.body] * pw.body_from_wrap;
                let wrap_from_ground = ground_from_wrap.inverse();
                let mut best: Option<(usize, Wrap, WarmStart)> = None;
                let mut min_change = f64::INFINITY;
                for pt1 in start..end {
                    let (a, b) = (&self.current[pt1], &self.current[pt1 + 1]);
                    if let (Origin::Wrap { wrap: wa, .. }, Origin::Wrap { wrap: wb, .. }) =
                        (a.origin, b.origin)
                    {
                        if wa == wb {
                            continue;
                        }
                    }
                    let p1 = wrap_from_ground * a.ground;
                    let p2 = wrap_from_ground * b.ground;
                    let segment = (a.origin, b.origin);
                    let st = &self.states[w];
                    let mut warm = if st.warm_segment == segment {
                        st.warm
                    } else {
                        WarmStart::default()
                    };
                    let wr = wrap::wrap_segment_with(
                        self.fidelity,
                        &obj.shape,
                        pw.quadrant,
                        pw.method,
                        &p1,
                        &p2,
                        &mut warm,
                    );
                    self.results[i] = wr.status;
                    match wr.status {
                        Status::Mandatory => {
                            best = Some((pt1, wr, warm));
                            break;
                        }
                        Status::Wrapped => {
                            let change = wr.total_length(&p1, &p2) - (p2 - p1).norm();
                            if change < min_change {
                                min_change = change;
                                best = Some((pt1, wr, warm));
                            }
                        }
                        Status::NoWrap | Status::InsideRadius => {}
                    }
                }
                self.states[w].status = self.results[i];
                if let Some((pt1, wr, warm)) = best {
                    let segment = (self.current[pt1].origin, self.current[pt1 + 1].origin);
                    let st = &mut self.states[w];
                    st.active = true;
                    st.status = wr.status;
                    st.result = wr;
                    st.warm = warm;
                    st.warm_segment = segment;
                    let l1 = pw.body_from_wrap * wr.r1;
                    let l2 = pw.body_from_wrap * wr.r2;
                    let body = pw.body;
                    self.current.insert(
                        pt1 + 1,
                        CurrentPoint {
                            origin: Origin::Wrap {
                                wrap: w,
                                second: false,
                            },
                            body,
                            local: l1,
                            ground: ground_from_wrap * wr.r1,
                        },
                    );
                    self.current.insert(
                        pt1 + 2,
                        CurrentPoint {
                            origin: Origin::Wrap {
                                wrap: w,
                                second: true,
                            },
                            body,
                            local: l2,
                            ground: ground_from_wrap * wr.r2,
                        },
                    );
                } else {
                    self.states[w].warm.valid = false;
                }
            }
            let length = self.current_length();
            if (length - last_length).abs() < 0.0005 {
                break;
            }
            last_length = length;
            if kk == 0
                && n > 1
                && self.results[0] == Status::NoWrap
                && self.results[1] == Status::InsideRadius
            {
                // OpenSim retries with the first two wrap objects swapped.
                self.order[0] = 1;
                self.order[1] = 0;
                self.remove_wrap_points(0);
                self.states[0].active = false;
            }
        }
    }

    /// Moment arms for every coordinate, into `out` (one per coordinate), at
    /// the state of the last [`evaluate`](Self::evaluate): the generalised
    /// force of a unit tension along the current path with the tangent
    /// points fixed in their wrap bodies, negated (OpenSim's
    /// computeMomentArm). For exact wraps this is -dL/dq; in
    /// [`WrapFidelity::OpenSim`] mode it is OpenSim's value, not the
    /// derivative of its length;
    /// `jac` must hold the frame Jacobians at the same poses.
    pub fn moment_arms(
        &mut self,
        model: &Model,
        path: &GeometryPath,
        q: &[f64],
        poses: &Poses,
        jac: &BodyJacobians,
        out: &mut [f64],
    ) {
        let m = self.current.len();
        self.grad.clear();
        self.grad.resize(m, Vector3::zeros());
        for i in 0..m.saturating_sub(1) {
            let (a, b) = (&self.current[i], &self.current[i + 1]);
            if let (
                Origin::Wrap {
                    wrap: wa,
                    second: false,
                },
                Origin::Wrap {
                    wrap: wb,
                    second: true,
                },
            ) = (a.origin, b.origin)
            {
                if wa == wb {
                    continue;
                }
            }
            let d = a.ground - b.ground;
            let n = d.norm();
            if n > 0.0 {
                let u = d / n;
                self.grad[i] += u;
                self.grad[i + 1] -= u;
            }
        }
        for l in &mut self.loads {
            *l = (Vector3::zeros(), Vector3::zeros());
        }
        for (p, g) in self.current.iter().zip(&self.grad) {
            let k = self.bodies.binary_search(&p.body).unwrap_or(0);
            self.loads[k].0 += p.ground.coords.cross(g);
            self.loads[k].1 += g;
        }
        out.iter_mut().for_each(|v| *v = 0.0);
        for (k, &b) in self.bodies.iter().enumerate() {
            let (mo, f) = self.loads[k];
            if b == 0 || (mo.norm_squared() == 0.0 && f.norm_squared() == 0.0) {
                continue;
            }
            let Some(jb) = jac.get(b) else { continue };
            for (c, o) in out.iter_mut().enumerate() {
                let col = jb.column(c);
                *o += mo.x * col[0]
                    + mo.y * col[1]
                    + mo.z * col[2]
                    + f.x * col[3]
                    + f.y * col[4]
                    + f.z * col[5];
            }
        }
        // Moving points: their location in the body changes with coordinates.
        for (p, g) in self.current.iter().zip(&self.grad) {
            let Origin::Point(i) = p.origin else { continue };
            if let PathPointKind::Moving { x, y, z, coord_ids } = &path.points[i].kind {
                let r = poses.body[p.body].rotation;
                for (k, comp) in [x, y, z].into_iter().enumerate() {
                    if let (Some((_, f)), Some(c)) = (comp, coord_ids[k]) {
                        let axis = r * Vector3::ith(k, 1.0);
                        out[c] += g.dot(&axis) * f.eval(q[c])[1];
                    }
                }
            }
        }
        let _ = model;
        out.iter_mut().for_each(|v| *v = -*v);
    }
}

/// Frame Jacobians (at the ground origin) of the bodies paths attach to,
/// computed once per pose and shared by every path's moment arms.
#[derive(Debug, Clone)]
pub struct BodyJacobians {
    needed: Vec<bool>,
    jac: Vec<Option<Matrix6xX<f64>>>,
}

impl BodyJacobians {
    /// For the bodies of every muscle and ligament path and their wrap objects.
    pub fn new(model: &Model) -> BodyJacobians {
        let mut needed = vec![false; model.bodies.len()];
        for p in model
            .muscles
            .iter()
            .map(|m| &m.path)
            .chain(model.ligaments.iter().map(|l| &l.path))
        {
            for pt in &p.points {
                needed[pt.body_id] = true;
            }
            for w in &p.wraps {
                needed[model.wrap_objects[w.wrap_id].frame.body_id] = true;
            }
        }
        needed[0] = false;
        BodyJacobians {
            jac: vec![None; needed.len()],
            needed,
        }
    }

    /// Computes the Jacobians of the needed bodies at pose `q` (after `poses` is updated for it).
    pub fn update(&mut self, model: &Model, q: &[f64], poses: &Poses) {
        for (b, need) in self.needed.iter().enumerate() {
            if *need {
                self.jac[b] = Some(frame_jacobian(model, q, poses, b, &Point3::origin()));
            }
        }
    }

    /// Rows 0..3: angular velocity of body `b`; rows 3..6: velocity of its
    /// point at the ground origin; per unit coordinate rate.
    pub fn get(&self, b: BodyId) -> Option<&Matrix6xX<f64>> {
        self.jac.get(b).and_then(|j| j.as_ref())
    }
}

/// Whether a path is a muscle's or a ligament's.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PathKind {
    /// A muscle-tendon unit.
    Muscle,
    /// A ligament bundle.
    Ligament,
}

/// Every muscle and ligament path of a model (muscles first, in model
/// order), with lengths and moment arms after each evaluation.
#[derive(Debug, Clone)]
pub struct ModelPaths {
    /// One evaluator per path: muscles, then ligaments.
    pub evaluators: Vec<PathEvaluator>,
    /// Kind and index in `Model::muscles` or `Model::ligaments` of each path.
    pub kinds: Vec<(PathKind, usize)>,
    jac: BodyJacobians,
    /// Length per path (m).
    pub lengths: Vec<f64>,
    /// Moment arms, row-major: path k, coordinate c at `k * ncoords + c`.
    pub moment_arms: Vec<f64>,
    ncoords: usize,
}

impl ModelPaths {
    /// Every muscle and ligament path; the error names a path whose wrap object cannot be used.
    pub fn new(model: &Model) -> Result<ModelPaths, PathError> {
        let mut evaluators = Vec::new();
        let mut kinds = Vec::new();
        for (i, m) in model.muscles.iter().enumerate() {
            evaluators.push(PathEvaluator::new(model, &m.name, &m.path)?);
            kinds.push((PathKind::Muscle, i));
        }
        for (i, l) in model.ligaments.iter().enumerate() {
            evaluators.push(PathEvaluator::new(model, &l.name, &l.path)?);
            kinds.push((PathKind::Ligament, i));
        }
        let n = evaluators.len();
        let nc = model.coordinates.len();
        Ok(ModelPaths {
            evaluators,
            kinds,
            jac: BodyJacobians::new(model),
            lengths: vec![0.0; n],
            moment_arms: vec![0.0; n * nc],
            ncoords: nc,
        })
    }

    /// The muscles' paths only (in model order), for callers that know the
    /// ligaments' forces otherwise.
    pub fn muscles(model: &Model) -> Result<ModelPaths, PathError> {
        let mut p = ModelPaths::new(model)?;
        let n = model.muscles.len();
        p.evaluators.truncate(n);
        p.kinds.truncate(n);
        p.lengths.truncate(n);
        p.moment_arms.truncate(n * p.ncoords);
        Ok(p)
    }

    /// Number of paths.
    pub fn len(&self) -> usize {
        self.evaluators.len()
    }

    /// Chooses the wrap construction of every path ([`WrapFidelity`]; the
    /// default is `Exact`).
    pub fn set_fidelity(&mut self, fidelity: WrapFidelity) {
        for e in &mut self.evaluators {
            e.set_fidelity(fidelity);
        }
    }

    /// Whether the model has no paths.
    pub fn is_empty(&self) -> bool {
        self.evaluators.is_empty()
    }

    /// The geometry and name of path `k`.
    pub fn path<'m>(&self, model: &'m Model, k: usize) -> (&'m str, &'m GeometryPath) {
        match self.kinds[k] {
            (PathKind::Muscle, i) => (&model.muscles[i].name, &model.muscles[i].path),
            (PathKind::Ligament, i) => (&model.ligaments[i].name, &model.ligaments[i].path),
        }
    }

    /// Evaluates every path at `poses` (from `q`); moment arms too if asked.
    pub fn evaluate(&mut self, model: &Model, q: &[f64], poses: &Poses, with_moment_arms: bool) {
        if with_moment_arms {
            self.jac.update(model, q, poses);
        }
        for k in 0..self.evaluators.len() {
            let (_, path) = self.path(model, k);
            self.lengths[k] = self.evaluators[k].evaluate(model, path, q, poses);
            if with_moment_arms {
                let nc = self.ncoords;
                self.evaluators[k].moment_arms(
                    model,
                    path,
                    q,
                    poses,
                    &self.jac,
                    &mut self.moment_arms[k * nc..(k + 1) * nc],
                );
            }
        }
    }

    /// Evaluates the paths `which` only, with their moment arms.
    pub fn evaluate_some(&mut self, model: &Model, q: &[f64], poses: &Poses, which: &[usize]) {
        self.jac.update(model, q, poses);
        let nc = self.ncoords;
        for &k in which {
            let (_, path) = self.path(model, k);
            self.lengths[k] = self.evaluators[k].evaluate(model, path, q, poses);
            self.evaluators[k].moment_arms(
                model,
                path,
                q,
                poses,
                &self.jac,
                &mut self.moment_arms[k * nc..(k + 1) * nc],
            );
        }
    }

    /// Moment arm of path `k` about coordinate `c` after the last evaluation.
    pub fn moment_arm(&self, k: usize, c: usize) -> f64 {
        self.moment_arms[k * self.ncoords + c]
    }
}
