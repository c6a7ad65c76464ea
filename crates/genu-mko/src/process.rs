//! Whole trials: the frame loop with warm start, smoothed derivatives, the
//! standing calibration of a folder and the output files.

use std::path::Path;
use std::time::Instant;

use genu_io::opensim::{write_sto, Table};
use genu_io::MarkerData;
use genu_model::{Model, MotionType};

use crate::calibrate::{calibrate, Calibration};
use crate::lab::check_lab;
use crate::markerset::{self, MarkerDef};
use crate::solver::{CoordinateSpec, FrameFit, Problem, SolverSettings, Workspace};
use crate::trial::{frames_in_set_order, load_trial, TrialConfig, TrialData};
use crate::MkoError;

/// The coordinates of a trial, frame by frame.
#[derive(Debug, Clone)]
pub struct TrialFit {
    /// Trial name (from trial.toml).
    pub name: String,
    /// Time of each frame (s).
    pub times: Vec<f64>,
    /// Marker frames per second.
    pub rate: f64,
    /// Full coordinate vector per frame (rad, m).
    pub q: Vec<Vec<f64>>,
    /// Fit quality per frame.
    pub frames: Vec<FrameFit>,
    /// Names of the problem's markers (the order of `FrameFit::errors`).
    pub marker_names: Vec<String>,
    /// Wall time of the frame loop alone (s).
    pub solve_seconds: f64,
}

impl TrialFit {
    /// Frames solved per second of wall time.
    pub fn frames_per_second(&self) -> f64 {
        self.q.len() as f64 / self.solve_seconds
    }
    /// Indices of the flagged frames.
    pub fn flagged(&self) -> Vec<usize> {
        self.frames
            .iter()
            .enumerate()
            .filter(|(_, f)| f.flag.is_some())
            .map(|(i, _)| i)
            .collect()
    }
    /// Mean and largest per-frame marker RMS (m), over frames with markers.
    pub fn rms_summary(&self) -> (f64, f64) {
        let v: Vec<f64> = self
            .frames
            .iter()
            .map(|f| f.rms)
            .filter(|r| r.is_finite())
            .collect();
        (
            v.iter().sum::<f64>() / v.len().max(1) as f64,
            v.iter().copied().fold(0.0, f64::max),
        )
    }
    /// One coordinate over the trial.
    pub fn coordinate(&self, c: usize) -> Vec<f64> {
        self.q.iter().map(|q| q[c]).collect()
    }
}

/// Solves every frame of `frames` (problem marker order, model ground), each
/// warm-started from the two before (linear extrapolation, which saves a few
/// iterations at motion-capture rates; from the one before when that was
/// flagged, and for the second frame, whose one predecessor is all there
/// is); the first from the model's default pose.
pub fn solve_frames(
    model: &Model,
    problem: &Problem,
    name: &str,
    times: &[f64],
    rate: f64,
    frames: &[Vec<Option<crate::Vec3>>],
    settings: &SolverSettings,
) -> TrialFit {
    let mut ws = Workspace::new(model, problem);
    let mut x = problem.initial_x();
    let mut q = vec![0.0; model.coordinates.len()];
    let mut out_q = Vec::with_capacity(frames.len());
    let mut fits = Vec::with_capacity(frames.len());
    let t0 = Instant::now();
    let mut x_prev: Option<Vec<f64>> = None;
    for (f, meas) in frames.iter().enumerate() {
        let iters = if f == 0 {
            settings.first_frame_iterations
        } else {
            settings.max_iterations
        };
        let x_now = x.clone();
        if let Some(p) = &x_prev {
            for (v, (a, b)) in x.iter_mut().zip(x_now.iter().zip(p)) {
                *v = 2.0 * a - b;
            }
            problem.clamp(&mut x);
        }
        let fit = if f == 0 {
            let (start, fit) = solve_first_frame(model, problem, meas, &mut ws, settings, iters);
            x = start;
            fit
        } else {
            problem.solve_frame(model, meas, &mut x, &mut ws, settings, iters)
        };
        // The first frame's start is the default pose, no solution: an
        // extrapolation through it sent a subject facing 180 deg from the
        // model's default (the DM treadmill trials) onto the equivalent
        // Euler branch of the pelvis, then 180 deg further every frame.
        x_prev = if fit.flag.is_none() && f > 0 {
            Some(x_now)
        } else {
            None
        };
        problem.full_q(&x, &mut q);
        out_q.push(q.clone());
        fits.push(fit);
    }
    let solve_seconds = t0.elapsed().as_secs_f64();
    TrialFit {
        name: name.to_string(),
        times: times.to_vec(),
        rate,
        q: out_q,
        frames: fits,
        marker_names: problem.markers.iter().map(|m| m.name.clone()).collect(),
        solve_seconds,
    }
}

/// The free, unclamped rotations of joints on ground (indices into the
/// free vector): the directions a subject may face in the lab.
fn ground_rotations(model: &Model, problem: &Problem) -> Vec<usize> {
    problem
        .free
        .iter()
        .enumerate()
        .filter(|(_, &c)| {
            let coord = &model.coordinates[c];
            coord.motion == MotionType::Rotational
                && !coord.clamped
                && model
                    .joints
                    .iter()
                    .any(|j| j.name == coord.joint && j.parent_frame.body_id == 0)
        })
        .map(|(i, _)| i)
        .collect()
}

/// RMS (m) a turned start of the first frame must gain over the default
/// pose's to be kept.
const TURNED_START_GAIN_M: f64 = 1e-3;

/// Solves a trial's first frame from the model's default pose and from the
/// same with each of `turns` (see [`ground_rotations`]) turned by a quarter,
/// half and three quarters of a turn, keeping the least RMS (a turned start
/// only when it gains [`TURNED_START_GAIN_M`]: an Euler-equivalent pose of
/// the same RMS is no gain), its angles then wrapped into (-180, 180] deg (the same
/// pose). A subject may face any way in the lab: from the default pose
/// alone, the DM crouch trial (facing about 180 deg from it) ended in a
/// local minimum 83 mm RMS from the markers, against 19 mm so.
fn solve_first_frame(
    model: &Model,
    problem: &Problem,
    meas: &[Option<crate::Vec3>],
    ws: &mut Workspace,
    settings: &SolverSettings,
    iters: usize,
) -> (Vec<f64>, FrameFit) {
    use std::f64::consts::{FRAC_PI_2, PI, TAU};
    let turns = ground_rotations(model, problem);
    let x0 = problem.initial_x();
    let starts = std::iter::once(x0.clone()).chain(turns.iter().flat_map(|&i| {
        let x0 = x0.clone();
        (1..4).map(move |k| {
            let mut x = x0.clone();
            x[i] += k as f64 * FRAC_PI_2;
            x
        })
    }));
    let mut best: Option<(Vec<f64>, FrameFit)> = None;
    for mut x in starts {
        problem.clamp(&mut x);
        let fit = problem.solve_frame(model, meas, &mut x, ws, settings, iters);
        if best
            .as_ref()
            .is_none_or(|(_, b)| fit.rms < b.rms - TURNED_START_GAIN_M)
        {
            best = Some((x, fit));
        }
    }
    let (mut x, fit) = best.expect("the default pose is a start");
    for &i in &turns {
        x[i] -= TAU * ((x[i] - PI) / TAU).ceil();
    }
    (x, fit)
}

/// [`solve_frames`] for marker data whose names are those of the problem's markers.
pub fn solve_trial(
    model: &Model,
    problem: &Problem,
    name: &str,
    data: &MarkerData,
    settings: &SolverSettings,
) -> TrialFit {
    let frames = frames_in_set_order(data, &problem.markers);
    solve_frames(
        model,
        problem,
        name,
        &data.times,
        data.rate,
        &frames,
        settings,
    )
}

/// Low-passed coordinates and their first two derivatives (`[c][frame]`).
#[derive(Debug, Clone)]
pub struct Kinematics {
    /// Coordinates per coordinate and frame (rad or m).
    pub q: Vec<Vec<f64>>,
    /// First time derivatives (rad/s or m/s).
    pub qdot: Vec<Vec<f64>>,
    /// Second time derivatives (rad/s^2 or m/s^2).
    pub qddot: Vec<Vec<f64>>,
}

/// Smoothed differentiation of every coordinate (zero-lag Butterworth at
/// `cutoff_hz`, then central differences). Flagged frames are replaced by
/// linear interpolation between their unflagged neighbours first, so that a
/// doubtful frame does not ring through the filter.
pub fn kinematics(fit: &TrialFit, cutoff_hz: f64) -> Result<Kinematics, MkoError> {
    let n = fit.q.first().map_or(0, Vec::len);
    let good: Vec<usize> = (0..fit.q.len())
        .filter(|&f| fit.frames[f].flag.is_none())
        .collect();
    let mut k = Kinematics {
        q: Vec::new(),
        qdot: Vec::new(),
        qddot: Vec::new(),
    };
    for c in 0..n {
        let mut x = fit.coordinate(c);
        if !good.is_empty() && good.len() < x.len() {
            let tg: Vec<f64> = good.iter().map(|&f| fit.times[f]).collect();
            let xg: Vec<f64> = good.iter().map(|&f| x[f]).collect();
            x = genu_io::signal::resample_linear(&tg, &xg, &fit.times);
        }
        let d = genu_io::signal::smoothed_derivatives(&x, fit.rate, cutoff_hz)?;
        k.q.push(d.value);
        k.qdot.push(d.velocity);
        k.qddot.push(d.acceleration);
    }
    Ok(k)
}

fn to_file_units(model: &Model, c: usize, v: f64) -> f64 {
    match model.coordinates[c].motion {
        MotionType::Rotational => v.to_degrees(),
        MotionType::Translational => v,
    }
}

fn coordinate_table(model: &Model, name: &str, times: &[f64], per_coord: &[Vec<f64>]) -> Table {
    let labels = model.coordinates.iter().map(|c| c.name.clone()).collect();
    let mut t = Table::new(name, labels, Some(true));
    t.time = times.to_vec();
    t.rows = (0..times.len())
        .map(|f| {
            (0..per_coord.len())
                .map(|c| to_file_units(model, c, per_coord[c][f]))
                .collect()
        })
        .collect();
    t
}

/// Writes `<name>_mko.mot` (coordinates as solved, degrees for rotational
/// ones, inDegrees=yes as OpenSim writes them), `<name>_mko_marker_errors.sto`
/// (marker_error_RMS and marker_error_max in m as OpenSim's IK, markers_used,
/// flagged 0/1) and, with `kin`, `<name>_mko_filtered.mot`,
/// `<name>_mko_speeds.sto`, `<name>_mko_accelerations.sto` (deg/s, deg/s^2).
pub fn write_outputs(
    model: &Model,
    fit: &TrialFit,
    kin: Option<&Kinematics>,
    dir: &Path,
) -> Result<(), MkoError> {
    std::fs::create_dir_all(dir).map_err(|e| MkoError::Config {
        file: dir.to_path_buf(),
        message: e.to_string(),
    })?;
    let n = model.coordinates.len();
    let per: Vec<Vec<f64>> = (0..n).map(|c| fit.coordinate(c)).collect();
    write_sto(
        dir.join(format!("{}_mko.mot", fit.name)),
        &coordinate_table(model, &format!("{}_mko", fit.name), &fit.times, &per),
    )?;
    let mut e = Table::new(
        &format!("{}_mko_marker_errors", fit.name),
        vec![
            "marker_error_RMS".into(),
            "marker_error_max".into(),
            "markers_used".into(),
            "flagged".into(),
        ],
        Some(false),
    );
    e.time = fit.times.clone();
    e.rows = fit
        .frames
        .iter()
        .map(|f| {
            vec![
                f.rms,
                f.max,
                f.used as f64,
                if f.flag.is_some() { 1.0 } else { 0.0 },
            ]
        })
        .collect();
    write_sto(dir.join(format!("{}_mko_marker_errors.sto", fit.name)), &e)?;
    if let Some(k) = kin {
        write_sto(
            dir.join(format!("{}_mko_filtered.mot", fit.name)),
            &coordinate_table(
                model,
                &format!("{}_mko_filtered", fit.name),
                &fit.times,
                &k.q,
            ),
        )?;
        write_sto(
            dir.join(format!("{}_mko_speeds.sto", fit.name)),
            &coordinate_table(
                model,
                &format!("{}_mko_speeds", fit.name),
                &fit.times,
                &k.qdot,
            ),
        )?;
        write_sto(
            dir.join(format!("{}_mko_accelerations.sto", fit.name)),
            &coordinate_table(
                model,
                &format!("{}_mko_accelerations", fit.name),
                &fit.times,
                &k.qddot,
            ),
        )?;
    }
    let flagged = fit.flagged();
    if !flagged.is_empty() {
        let text: String = flagged
            .iter()
            .map(|&f| {
                format!(
                    "frame {} (t = {:.4} s): {}\n",
                    f + 1,
                    fit.times[f],
                    fit.frames[f].flag.as_deref().unwrap_or("")
                )
            })
            .collect();
        let p = dir.join(format!("{}_mko_flagged.txt", fit.name));
        std::fs::write(&p, text).map_err(|e| MkoError::Config {
            file: p,
            message: e.to_string(),
        })?;
    }
    Ok(())
}

/// A processed trial folder.
#[derive(Debug, Clone)]
pub struct Processed {
    /// The standing trial's calibration, when there is one and calibration is enabled.
    pub calibration: Option<Calibration>,
    /// The marker set used for the dynamic trials (calibrated when a standing
    /// trial was calibrated).
    pub markers: Vec<MarkerDef>,
    /// Each dynamic trial: its data, its fit and its smoothed kinematics.
    pub trials: Vec<(TrialData, TrialFit, Kinematics)>,
}

/// A trial folder read and checked, nothing solved yet: every file it
/// names has been read and checked against the model, so that a damaged
/// input fails before any solving.
#[derive(Debug, Clone)]
pub struct LoadedFolder {
    /// The marker set (nominal).
    pub set: Vec<MarkerDef>,
    /// Coordinate roles, coupling table included.
    pub spec: CoordinateSpec,
    /// The standing trial, when the folder has one.
    pub standing: Option<TrialData>,
    /// Each dynamic trial with its frames' lab flags ([`check_lab`]).
    pub dynamic: Vec<(TrialData, Vec<Option<String>>)>,
}

/// Reads every trial of a folder and checks it: the lab against the model
/// ([`check_lab`]), plates usable, truth tables in the model's coordinates,
/// weights, cut-off and coordinate roles valid.
pub fn load_folder(model: &Model, dir: &Path, cfg: &TrialConfig) -> Result<LoadedFolder, MkoError> {
    let set = cfg.marker_set(model, dir)?;
    let spec = cfg
        .mko
        .with_coupling_table(model, dir)?
        .coordinate_spec(model);
    let config = |message: String| MkoError::Config {
        file: dir.join(crate::trial::TRIAL_FILE),
        message,
    };
    cfg.mko.solver.check().map_err(config)?;
    let tw = cfg.calibration.technical_weight;
    if !(tw.is_finite() && tw >= 0.0) {
        return Err(config(format!(
            "[calibration] technical_weight is {tw}; it must be finite and not negative"
        )));
    }
    let load = |entry, standing: bool| -> Result<(TrialData, Vec<Option<String>>), MkoError> {
        let mut data = load_trial(cfg, dir, entry, &set)?;
        let fail = |message: String| MkoError::Trial {
            trial: data.name.clone(),
            message,
        };
        if let Some(e) = data.plate_errors.first() {
            return Err(fail(format!("a force plate cannot be used: {e}")));
        }
        if let Some(t) = &data.truth {
            let file = dir.join(entry.truth.as_deref().unwrap_or_default());
            genu_kinematics::motion::coordinates_from_table(model, t, &file.display().to_string())
                .map_err(|e| fail(e.to_string()))?;
        }
        let weights = cfg.weights_for(&set, &data.markers.names)?;
        Problem::new(model, set.clone(), weights, &spec)?;
        let flags = check_lab(model, &data, standing)?;
        if !standing {
            let nyquist = data.markers.rate / 2.0;
            let fc = cfg.mko.cutoff_hz;
            if !(fc > 0.0 && fc < nyquist) {
                return Err(fail(format!("[mko] cutoff_hz {fc} Hz must be positive and below the Nyquist frequency {nyquist} Hz of its markers")));
            }
            if cfg.mko.fill_gaps > 0 {
                genu_io::signal::fill_marker_gaps(&mut data.markers, cfg.mko.fill_gaps);
            }
        }
        Ok((data, flags))
    };
    let standing = match &cfg.standing {
        Some(st) => Some(load(st, true)?.0),
        None => None,
    };
    let dynamic = cfg
        .dynamic
        .iter()
        .map(|e| load(e, false))
        .collect::<Result<Vec<_>, _>>()?;
    Ok(LoadedFolder {
        set,
        spec,
        standing,
        dynamic,
    })
}

/// Processes a trial folder: reads and checks every trial ([`load_folder`]),
/// calibrates on the standing trial (when configured), solves every dynamic
/// trial (frames flagged by the lab checks stay flagged) and differentiates.
pub fn process_folder(model: &Model, dir: &Path, cfg: &TrialConfig) -> Result<Processed, MkoError> {
    process_loaded(model, cfg, load_folder(model, dir, cfg)?)
}

/// Processes a folder already read ([`load_folder`]): what
/// [`process_folder`] does after reading, for callers that change the
/// markers in between (a sensitivity study's marker offsets and noise).
pub fn process_loaded(
    model: &Model,
    cfg: &TrialConfig,
    loaded: LoadedFolder,
) -> Result<Processed, MkoError> {
    let (set, spec) = (&loaded.set, &loaded.spec);
    let settings = cfg.mko.solver;
    let mut markers = set.clone();
    let mut calibration = None;
    if let (Some(data), true) = (&loaded.standing, cfg.calibration.enabled) {
        let weights = cfg.weights_for(set, &data.markers.names)?;
        let frames = frames_in_set_order(&data.markers, set);
        let cal = calibrate(
            model,
            &data.name,
            set,
            &weights,
            spec,
            &frames,
            cfg.calibration.technical_weight,
            &settings,
        )?;
        markers = cal.markers.clone();
        calibration = Some(cal);
    }
    let mut trials = Vec::new();
    for (data, lab_flags) in loaded.dynamic {
        let weights = cfg.weights_for(&markers, &data.markers.names)?;
        let problem = Problem::new(model, markers.clone(), weights, spec)?;
        let mut fit = solve_trial(model, &problem, &data.name, &data.markers, &settings);
        for (frame, reason) in fit.frames.iter_mut().zip(lab_flags) {
            if let Some(r) = reason {
                frame.flag = Some(match frame.flag.take() {
                    Some(f) => format!("{f}; {r}"),
                    None => r,
                });
            }
        }
        let kin = kinematics(&fit, cfg.mko.cutoff_hz).map_err(|e| MkoError::Trial {
            trial: data.name.clone(),
            message: format!("smoothed derivatives: {e}"),
        })?;
        trials.push((data, fit, kin));
    }
    Ok(Processed {
        calibration,
        markers,
        trials,
    })
}

/// Writes every output of a processed folder into `out` (and the calibrated
/// marker set as `calibrated_markers.toml`).
pub fn write_processed(model: &Model, p: &Processed, out: &Path) -> Result<(), MkoError> {
    for (_, fit, kin) in &p.trials {
        write_outputs(model, fit, Some(kin), out)?;
    }
    if p.calibration.is_some() {
        markerset::write(
            &out.join("calibrated_markers.toml"),
            "marker set calibrated on the standing trial",
            &p.markers,
        )?;
    }
    Ok(())
}
