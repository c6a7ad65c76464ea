//! Whole trials: the frames of an MKO result with their ground reactions,
//! solved in order with warm starts.

use std::path::Path;

use genu_dynamics::{loads_at, BoundLoad, ExternalLoad};
use genu_model::{Model, Side};

use crate::{Fdk, FdkError, FdkWorkspace, FrameData, FrameResult, Previous};

/// One trial's driven motion and loads, per frame (model order, SI).
#[derive(Debug, Clone)]
pub struct TrialInput {
    /// The trial's name.
    pub name: String,
    /// Frame times (s).
    pub times: Vec<f64>,
    /// Coordinates per frame.
    pub q: Vec<Vec<f64>>,
    /// Their velocities.
    pub qd: Vec<Vec<f64>>,
    /// Their accelerations.
    pub qdd: Vec<Vec<f64>>,
    /// External loads per frame.
    pub loads: Vec<Vec<ExternalLoad>>,
    /// Prescribed muscle inputs per frame ([`crate::FrameData::muscle_inputs`]);
    /// empty when none is prescribed.
    pub muscle_inputs: Vec<Vec<(usize, crate::MuscleInput)>>,
}

impl TrialInput {
    /// Number of frames.
    pub fn frames(&self) -> usize {
        self.times.len()
    }

    /// The frames `ks` alone (in that order), e.g. a few frames of a long
    /// trial for a quick study.
    pub fn select(&self, ks: &[usize]) -> TrialInput {
        let pick = |v: &Vec<Vec<f64>>| ks.iter().map(|&k| v[k].clone()).collect();
        TrialInput {
            name: self.name.clone(),
            times: ks.iter().map(|&k| self.times[k]).collect(),
            q: pick(&self.q),
            qd: pick(&self.qd),
            qdd: pick(&self.qdd),
            loads: ks.iter().map(|&k| self.loads[k].clone()).collect(),
            // Empty stays empty (none prescribed).
            muscle_inputs: match self.muscle_inputs.is_empty() {
                true => Vec::new(),
                false => ks
                    .iter()
                    .map(|&k| self.muscle_inputs.get(k).cloned().unwrap_or_default())
                    .collect(),
            },
        }
    }

    /// Frame k's motion and loads.
    pub fn frame(&self, k: usize) -> FrameData<'_> {
        FrameData {
            q: &self.q[k],
            qd: &self.qd[k],
            qdd: &self.qdd[k],
            loads: &self.loads[k],
            muscle_inputs: self.muscle_inputs.get(k).map_or(&[], Vec::as_slice),
            previous: None,
        }
    }
}

/// The body a trial's force plates act on: the studied knee's calcaneus.
pub fn plate_body(model: &Model) -> &'static str {
    match model.knee.as_ref().map(|k| k.side) {
        Some(Side::Left) => "calcn_l",
        _ => "calcn_r",
    }
}

/// A trial's input from its MKO result (coordinates and their smoothed
/// derivatives) and its ground reactions: the OpenSim ExternalLoads file
/// `external_loads` when given, else the trial's force plates (low-passed
/// at `cutoff_hz`, as the kinematics, on the studied knee's calcaneus);
/// both are taken at the frames' times.
pub fn trial_input(
    model: &Model,
    data: &genu_mko::TrialData,
    fit: &genu_mko::TrialFit,
    kin: &genu_mko::Kinematics,
    cutoff_hz: f64,
    external_loads: Option<&Path>,
) -> Result<TrialInput, FdkError> {
    let bound = match external_loads {
        Some(xml) => {
            let (ext, plates) = genu_io::opensim::read_external_loads_with_data(xml)
                .map_err(|e| FdkError::Input(e.to_string()))?;
            genu_dynamics::bind_loads(model, &ext, plates, xml)?
        }
        None => {
            let body_name = plate_body(model);
            let body = model.body(body_name).ok_or_else(|| {
                FdkError::Model(format!("plate body '{body_name}' is not in the model"))
            })?;
            let mut bound = Vec::new();
            for p in &data.plates {
                let plate = genu_io::signal::resample_plate(
                    p,
                    &fit.times,
                    cutoff_hz,
                    genu_io::signal::DEFAULT_COP_THRESHOLD_N,
                )
                .map_err(|e| {
                    FdkError::Input(format!("{}: plate {}: {e}", data.file.display(), p.name))
                })?;
                bound.push(BoundLoad {
                    name: p.name.clone(),
                    body,
                    plate,
                    frame: genu_dynamics::LoadFrame::Ground,
                });
            }
            bound
        }
    };
    // genu_mko keeps [coordinate][frame]; frames are rows here.
    let rows = |c: &[Vec<f64>]| {
        (0..fit.times.len())
            .map(|k| c.iter().map(|x| x[k]).collect())
            .collect()
    };
    Ok(TrialInput {
        name: fit.name.clone(),
        times: fit.times.clone(),
        q: rows(&kin.q),
        qd: rows(&kin.qdot),
        qdd: rows(&kin.qddot),
        loads: loads_at(&bound, &fit.times),
        muscle_inputs: Vec::new(),
    })
}

/// Solves every frame in order. The start of a frame is the linear
/// extrapolation of the two frames before it when both converged (the
/// secondary coordinates move smoothly with the driven motion, so this
/// predictor saves most Newton iterations in fast flexion: on the faceted
/// lunge to 90 deg it cut 2.7 iterations per frame to 1.1; it is given up
/// after 8 iterations), else the last converged solution (the first
/// frame's from `start`; without one, from the model's pose with the knee
/// flexion raised to the frame's in steps). A frame that does not converge
/// from the predictor is tried from the last solution, then by
/// continuation from the previous frame: through the motion and loads
/// halfway (linear interpolation), then through quarters, and last from
/// the model's pose as a first frame is; after the pass,
/// a frame still flagged before a converged one is tried from that one's
/// solution the same way (backwards). A frame whose input is bad is an
/// `Err` in its slot; the trial goes on. `progress` is called after each
/// frame. The trial is one run with its own workspace.
pub fn solve_trial(
    fdk: &Fdk,
    input: &TrialInput,
    start: Option<&[f64]>,
    mut progress: impl FnMut(usize),
) -> Vec<Result<FrameResult, FdkError>> {
    let ws = &mut fdk.workspace();
    let fresh = fdk.default_free();
    let mut z = start
        .map(<[f64]>::to_vec)
        .unwrap_or_else(|| fdk.default_free());
    // The solution of the frame before the last, when the two last converged.
    let mut before: Option<Vec<f64>> = None;
    let mut out: Vec<Result<FrameResult, FdkError>> = Vec::with_capacity(input.frames());
    let springs = fdk.options().coordinate_springs;
    // The last converged frame's coordinates and time, when the model's
    // coordinate dampers act (FdkOptions::coordinate_springs).
    let previous_of = |out: &[Result<FrameResult, FdkError>], k: usize| {
        if !springs {
            return None;
        }
        out[..k]
            .iter()
            .enumerate()
            .rev()
            .find_map(|(j, r)| r.as_ref().ok().filter(|f| f.converged).map(|f| (j, f)))
            .map(|(j, f)| (f.q.clone(), input.times[k] - input.times[j]))
    };
    for k in 0..input.frames() {
        let previous = previous_of(&out, k);
        let frame = FrameData {
            previous: previous.as_ref().map(|(q, dt)| Previous { q, dt: *dt }),
            ..input.frame(k)
        };
        let previous_converged = k > 0 && out[k - 1].as_ref().is_ok_and(|f| f.converged);
        let predicted = before.as_ref().map(|b| {
            z.iter()
                .zip(b)
                .map(|(a, b)| 2.0 * a - b)
                .collect::<Vec<f64>>()
        });
        let mut r = match predicted
            .map(|guess| fdk.solve_frame_within(ws, &frame, &guess, PREDICTOR_ITERATIONS))
        {
            Some(Ok(f)) if !f.converged => fdk.solve_frame(ws, &frame, &z),
            Some(other) => other,
            None if k == 0 && start.is_none() => settle(fdk, ws, &frame, &z),
            None => fdk.solve_frame(ws, &frame, &z),
        };
        if previous_converged && r.as_ref().is_ok_and(|f| !f.converged) {
            if let Some(f) = continuation(fdk, ws, input, k - 1, k, &frame, &z) {
                r = Ok(f);
            }
        }
        // Last resort: a fresh start, as for a first frame. Without it a
        // wrong turn is carried on: the treadmill trial's first stance
        // (0.45-1.8 s, 163 frames) failed from the last converged
        // solution, a late-swing one, yet converged on every frame solved
        // from the model's pose.
        let settled_already = k == 0 && start.is_none();
        if !settled_already && r.as_ref().is_ok_and(|f| !f.converged) {
            if let Ok(f) = settle(fdk, ws, &frame, &fresh) {
                if f.converged {
                    r = Ok(f);
                }
            }
        }
        match &r {
            Ok(f) if f.converged => {
                let last = std::mem::replace(&mut z, f.z.clone());
                before = previous_converged.then_some(last);
            }
            _ => before = None,
        }
        out.push(r);
        progress(k);
    }
    // Backward: a frame left flagged before a converged one (the first
    // frames, when the model's pose is a poor start for them) is tried
    // again from its successor's solution, directly, then by continuation.
    for k in (0..input.frames().saturating_sub(1)).rev() {
        let Ok(next) = &out[k + 1] else { continue };
        if !next.converged || !out[k].as_ref().is_ok_and(|f| !f.converged) {
            continue;
        }
        let z = next.z.clone();
        let previous = previous_of(&out, k);
        let frame = FrameData {
            previous: previous.as_ref().map(|(q, dt)| Previous { q, dt: *dt }),
            ..input.frame(k)
        };
        let retried = match fdk.solve_frame(ws, &frame, &z) {
            Ok(f) if f.converged => Some(f),
            _ => continuation(fdk, ws, input, k + 1, k, &frame, &z),
        };
        if let Some(f) = retried {
            out[k] = Ok(f);
        }
    }
    out
}

type Motion = (Vec<f64>, Vec<f64>, Vec<f64>, Vec<ExternalLoad>);

/// Newton iterations granted to a start from the predictor: it converges in
/// about one when it is good; a poor one (walking: two frames near heel
/// strike went 42 and 50 iterations, 2.5 s each, before the last solution
/// was tried) is given up early.
const PREDICTOR_ITERATIONS: usize = 8;

/// Largest knee flexion step (rad) from the model's pose to the first frame.
const SETTLE_STEP: f64 = 5.0 * std::f64::consts::PI / 180.0;

/// Frame `k` from `z` (the model's pose of the knee; a first frame, or a
/// fresh start): its motion and
/// loads with the knee flexion raised from the model's default in steps of
/// at most 5 deg (at rest), each solved from the last, then the frame
/// itself. The model's pose is an equilibrium near its own flexion only;
/// straight from it, a first frame at 26 deg (the dynamic MRI) took 50
/// iterations and failed. Returns the last solve's result, converged or
/// not (an intermediate failure leaves the frame solved from there).
fn settle(
    fdk: &Fdk,
    ws: &mut FdkWorkspace,
    frame: &FrameData,
    z: &[f64],
) -> Result<FrameResult, FdkError> {
    let fc = fdk.flexion_coordinate();
    let (from, to) = (fdk.model().default_coordinates()[fc], frame.q[fc]);
    let steps = ((to - from).abs() / SETTLE_STEP).ceil() as usize;
    let mut z = z.to_vec();
    let rest = vec![0.0; frame.q.len()];
    for j in 1..steps {
        let mut q = frame.q.to_vec();
        q[fc] = from + (to - from) * j as f64 / steps as f64;
        match fdk.solve_frame(
            ws,
            &FrameData {
                q: &q,
                qd: &rest,
                qdd: &rest,
                loads: frame.loads,
                muscle_inputs: frame.muscle_inputs,
                previous: None,
            },
            &z,
        ) {
            Ok(f) if f.converged => z = f.z,
            _ => return fdk.solve_frame(ws, frame, &z),
        }
    }
    fdk.solve_frame(ws, frame, &z)
}

/// Solves frame `to` of `input` (as `frame`) from `z` (the solution of its
/// neighbour `from`) through the motions and loads between them (at
/// rest): halfway, then in quarters; the converged result, or None.
fn continuation(
    fdk: &Fdk,
    ws: &mut FdkWorkspace,
    input: &TrialInput,
    from: usize,
    to: usize,
    frame: &FrameData,
    z: &[f64],
) -> Option<FrameResult> {
    [2usize, 4].into_iter().find_map(|steps| {
        let mut z = z.to_vec();
        for j in 1..steps {
            let m = between(input, from, to, j as f64 / steps as f64)?;
            let f = fdk
                .solve_frame(
                    ws,
                    &FrameData {
                        q: &m.0,
                        qd: &m.1,
                        qdd: &m.2,
                        loads: &m.3,
                        muscle_inputs: frame.muscle_inputs,
                        previous: None,
                    },
                    &z,
                )
                .ok()?;
            if !f.converged {
                return None;
            }
            z = f.z;
        }
        fdk.solve_frame(ws, frame, &z).ok().filter(|f| f.converged)
    })
}

/// The motion and loads a fraction `t` of the way from frame `from` to
/// frame `to` (linear interpolation; None when their loads do not pair up).
fn between(input: &TrialInput, from: usize, to: usize, t: f64) -> Option<Motion> {
    let mix = |a: &[f64], b: &[f64]| {
        a.iter()
            .zip(b)
            .map(|(x, y)| x + t * (y - x))
            .collect::<Vec<f64>>()
    };
    let (la, lb) = (&input.loads[from], &input.loads[to]);
    if la.len() != lb.len()
        || la
            .iter()
            .zip(lb)
            .any(|(a, b)| a.body != b.body || a.frame != b.frame)
    {
        return None;
    }
    let loads = la
        .iter()
        .zip(lb)
        .map(|(a, b)| ExternalLoad {
            body: a.body,
            force: a.force + (b.force - a.force) * t,
            point: a.point + (b.point - a.point) * t,
            torque: a.torque + (b.torque - a.torque) * t,
            frame: a.frame,
        })
        .collect();
    Some((
        mix(&input.q[from], &input.q[to]),
        mix(&input.qd[from], &input.qd[to]),
        mix(&input.qdd[from], &input.qdd[to]),
        loads,
    ))
}
