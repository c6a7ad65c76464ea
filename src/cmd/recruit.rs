//! `genu recruit TRIAL_DIR`: inverse dynamics and cubic muscle recruitment
//! per frame with a revolute knee (docs/method.md sections 4 and 7).
//!
//! Input: the MKO results of the trial folder (`<trial>_mko_filtered.mot`,
//! `_speeds.sto`, `_accelerations.sto` in TRIAL_DIR/mko, as `genu mko`
//! writes them) with the trial's ground reactions, or any OpenSim
//! coordinates file with `--coordinates FILE.mot --loads EXTERNAL_LOADS.xml`
//! (low-passed at `--cutoff` Hz and differentiated). The knee flexes about
//! its flexion coordinate only: the tibiofemoral joint's other coordinates
//! and the patellofemoral ones are held by free reactions, as are the six
//! pelvis coordinates (the residuals). Every coordinate a muscle spans has an
//! equation, except those the trial's MKO couples to another coordinate
//! (`[mko] coupling` of trial.toml, e.g. the patella following flexion): they
//! are eliminated into their driver's equation by the chain rule, so muscles
//! acting on them act on the driver. Optional reserves (`--reserve-force`) add priced actuators to
//! the equations that have no free reaction.
//!
//! Output per trial in `--out` (default TRIAL_DIR/recruit):
//! `<trial>_muscle_forces.sto` (N, active plus passive), `<trial>_activations.sto`,
//! `<trial>_reactions.sto` (free reactions and reserves, N m or N, by
//! coordinate), `<trial>_residuals.sto` (pelvis: the six generalised forces
//! and the residual force (N) and moment (N m, about the pelvis origin) in
//! ground), `<trial>_inverse_dynamics.sto` (every coordinate, as OpenSim's
//! InverseDynamicsTool), `<trial>_recruitment.sto` (per frame: status
//! 0 solved, 1 overloaded (min/max), 2 infeasible, 3 other; the largest
//! activation, the criterion and the largest equation residual). Frames
//! without a valid recruitment are listed on stderr, and a trial with none
//! makes the command fail once every file is written.

use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};
use genu_dynamics::{
    bind_loads, kinematics_from_table, loads_at, residuals, root_joint, InverseDynamics, Smoothing,
};
use genu_io::opensim::{read_sto, write_sto, Table};
use genu_kinematics::path::ModelPaths;
use genu_model::{CoordId, JointKind, Model, MotionType};
use genu_muscle::{
    assemble, joint_coordinates, layout_with_held, muscle_state, unpack, FrameInput, Reserve,
    StrengthModel,
};
use genu_pipeline::mko_results::MkoTrial as TrialInput;
use genu_pipeline::Outcome;
use genu_recruitment::{FastSolver, Recruiter, ReferenceSolver, Solver, Status};

#[derive(clap::Args)]
pub struct Args {
    /// Trial folder with trial.toml (and its MKO results in TRIAL_DIR/mko).
    pub trial_dir: PathBuf,
    /// Model folder; else trial.toml's `model`, else the embedded default.
    #[arg(long)]
    pub model: Option<PathBuf>,
    /// Folder of the MKO results; default TRIAL_DIR/mko.
    #[arg(long)]
    pub mko: Option<PathBuf>,
    /// An OpenSim coordinates file to use instead of the MKO results.
    #[arg(long, requires = "loads")]
    pub coordinates: Option<PathBuf>,
    /// The ExternalLoads XML for `--coordinates` (its data file next to it).
    #[arg(long)]
    pub loads: Option<PathBuf>,
    /// Low-pass cut-off (Hz) for `--coordinates` before differentiation; 0 to use the values as they are.
    #[arg(long, default_value_t = genu_dynamics::DEFAULT_CUTOFF_HZ)]
    pub cutoff: f64,
    /// Smooth `--coordinates` as OpenSim's InverseDynamicsTool does (half-length
    /// padding, 3rd-order Butterworth both ways) instead of genu-io's 4th-order zero-lag Butterworth.
    #[arg(long)]
    pub opensim_filter: bool,
    /// Output folder; default TRIAL_DIR/recruit.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Polynomial power of the criterion (2 to 5).
    #[arg(long, default_value_t = 3.0)]
    pub power: f64,
    /// Recruitment solver: fast (dual Newton) or clarabel (the power-cone reference).
    #[arg(long, default_value = "fast")]
    pub solver: String,
    /// Strength N = F_max and unit volumes (the comparison with OpenSim's
    /// static optimisation, muscle physiology off) instead of
    /// F_max f_L f_V cos(alpha) and V = F_max l_opt / sigma.
    #[arg(long)]
    pub unit_strength: bool,
    /// Reserve actuators of this optimal force (N m or N) on every equation
    /// without a free reaction, priced like a muscle of average volume.
    #[arg(long)]
    pub reserve_force: Option<f64>,
    /// Body the force plates of a C3D trial act on; default the studied knee's calcaneus.
    #[arg(long)]
    pub plate_body: Option<String>,
}

pub fn run(args: Args) -> Result<Outcome> {
    let cfg = if args.coordinates.is_none() {
        Some(genu_mko::TrialConfig::read(&args.trial_dir)?)
    } else {
        None
    };
    let loaded = genu_pipeline::models::load_for_trial(
        args.model.as_deref(),
        &args.trial_dir,
        cfg.as_ref().and_then(|c| c.model.as_deref()),
    )?;
    let model = &loaded.model;
    let trials = match (&args.coordinates, &cfg) {
        (Some(coords), _) => vec![from_coordinates(
            model,
            coords,
            args.loads.as_deref(),
            args.cutoff,
            args.opensim_filter,
        )?],
        (None, Some(cfg)) => genu_pipeline::mko_results::from_mko(
            model,
            &args.trial_dir,
            args.mko.as_deref(),
            args.plate_body.as_deref(),
            cfg,
        )?,
        (None, None) => {
            unreachable!("a trial config is read whenever no coordinates file is given")
        }
    };
    let mut solver = match args.solver.as_str() {
        "fast" => Solver::Fast(FastSolver::default()),
        "clarabel" => Solver::Reference(ReferenceSolver::default()),
        other => bail!("unknown solver '{other}' (fast or clarabel)"),
    };
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| args.trial_dir.join("recruit"));
    let staged = genu_pipeline::results::Staged::begin(&out)?;
    genu_pipeline::say!("model: {}", loaded.source);
    let mut outcome = Outcome {
        trials: trials.len(),
        ..Outcome::default()
    };
    for t in &trials {
        if recruit_trial(model, t, &args, &mut solver, staged.dir())? == 0 {
            outcome.without_valid_frame.push(t.name.clone());
        }
    }
    let out = staged.commit()?;
    genu_pipeline::say!("wrote {}", out.display());
    Ok(outcome)
}

/// Frame numbers (ascending) as runs: "3-40, 55".
fn frame_runs(frames: &[usize]) -> String {
    let mut runs: Vec<(usize, usize)> = Vec::new();
    for &f in frames {
        match runs.last_mut() {
            Some((_, end)) if *end + 1 == f => *end = f,
            _ => runs.push((f, f)),
        }
    }
    runs.iter()
        .map(|&(a, b)| {
            if a == b {
                a.to_string()
            } else {
                format!("{a}-{b}")
            }
        })
        .collect::<Vec<_>>()
        .join(", ")
}

fn from_coordinates(
    model: &Model,
    coords: &Path,
    loads: Option<&Path>,
    cutoff: f64,
    opensim_filter: bool,
) -> Result<TrialInput> {
    let table = read_sto(coords)?;
    let smoothing = match (cutoff > 0.0, opensim_filter) {
        (false, _) => Smoothing::None,
        (true, false) => Smoothing::Butterworth { cutoff_hz: cutoff },
        (true, true) => Smoothing::OpenSim { cutoff_hz: cutoff },
    };
    let kin = kinematics_from_table(model, &table, coords, smoothing)?;
    let per_frame = match loads {
        Some(xml) => {
            let (ext, plates) = genu_io::opensim::read_external_loads_with_data(xml)?;
            loads_at(&bind_loads(model, &ext, plates, xml)?, &kin.times)
        }
        None => vec![Vec::new(); kin.times.len()],
    };
    let name = coords
        .file_stem()
        .and_then(|s| s.to_str())
        .unwrap_or("trial")
        .to_string();
    Ok(TrialInput {
        name,
        kin,
        loads: per_frame,
        couplings: Vec::new(),
    })
}

/// The knee's flexion coordinate and the coordinates held by reactions.
fn knee_coordinates(model: &Model) -> Result<(CoordId, Vec<CoordId>)> {
    let knee = model
        .knee
        .as_ref()
        .context("the model defines no studied knee ([knee] in model.toml)")?;
    let tf = *model
        .index
        .joints
        .get(&knee.tibiofemoral_joint)
        .with_context(|| {
            format!(
                "tibiofemoral joint '{}' not in the model",
                knee.tibiofemoral_joint
            )
        })?;
    let pf = *model
        .index
        .joints
        .get(&knee.patellofemoral_joint)
        .with_context(|| {
            format!(
                "patellofemoral joint '{}' not in the model",
                knee.patellofemoral_joint
            )
        })?;
    let JointKind::Custom { axes } = &model.joints[tf].kind else {
        bail!(
            "tibiofemoral joint '{}' is not a custom joint",
            knee.tibiofemoral_joint
        )
    };
    let flexion = axes[0].coord_id.with_context(|| {
        format!(
            "the first rotation of '{}' has no coordinate",
            knee.tibiofemoral_joint
        )
    })?;
    let mut held: Vec<CoordId> = joint_coordinates(model, tf)
        .into_iter()
        .filter(|&c| c != flexion)
        .collect();
    held.extend(joint_coordinates(model, pf));
    Ok((flexion, held))
}

/// Recruits one trial and writes its files; the number of frames with a
/// valid (Solved) recruitment. The flagged frames are listed on stderr.
fn recruit_trial(
    model: &Model,
    t: &TrialInput,
    args: &Args,
    solver: &mut Solver,
    out: &Path,
) -> Result<usize> {
    let nm = model.muscles.len();
    let root = root_joint(model)?;
    let (flexion, held) = knee_coordinates(model)?;
    let strength_model = if args.unit_strength {
        StrengthModel::MaxIsometric
    } else {
        StrengthModel::ForceLengthVelocity
    };
    let volume: Vec<f64> = if args.unit_strength {
        vec![1.0; nm]
    } else {
        model.muscles.iter().map(genu_muscle::volume).collect()
    };
    let coupled: Vec<CoordId> = t.couplings.iter().map(|c| c.0).collect();
    let held: Vec<CoordId> = held.into_iter().filter(|c| !coupled.contains(c)).collect();
    let mut layout = layout_with_held(model, &root.coordinates, &held, Vec::new());
    // Coupled coordinates (e.g. the patella following flexion) are eliminated
    // into their driver's equation.
    layout.equations.retain(|c| !coupled.contains(c));
    for &(c, d, _) in &t.couplings {
        if !layout.equations.contains(&d) {
            layout.equations.push(d);
        }
        layout.couplings.push(genu_muscle::Coupled {
            coordinate: c,
            driver: d,
        });
    }
    if let Some(f) = args.reserve_force {
        let v = volume.iter().sum::<f64>() / nm.max(1) as f64;
        layout.reserves = layout
            .equations
            .iter()
            .filter(|c| !layout.free.contains(c))
            .map(|&c| Reserve {
                coordinate: c,
                optimal_force: f,
                volume: v,
            })
            .collect();
    }
    layout.validate(model)?;
    let mut id = InverseDynamics::new(model);
    let mut paths = ModelPaths::new(model)?;
    let n_frames = t.kin.times.len();
    let name = |c: CoordId| model.coordinates[c].name.clone();
    let muscle_names: Vec<String> = model.muscles.iter().map(|m| m.name.clone()).collect();
    let mut forces = Table::new(
        &format!("{}_muscle_forces", t.name),
        muscle_names.clone(),
        Some(false),
    );
    let mut activations = Table::new(
        &format!("{}_activations", t.name),
        muscle_names,
        Some(false),
    );
    let reaction_labels: Vec<String> = layout
        .free
        .iter()
        .map(|&c| format!("{}_reaction", name(c)))
        .chain(
            layout
                .reserves
                .iter()
                .map(|r| format!("{}_reserve", name(r.coordinate))),
        )
        .collect();
    let mut reactions = Table::new(
        &format!("{}_reactions", t.name),
        reaction_labels,
        Some(false),
    );
    let res_labels: Vec<String> = root
        .coordinates
        .iter()
        .map(|&c| name(c))
        .chain(
            [
                "force_x", "force_y", "force_z", "moment_x", "moment_y", "moment_z",
            ]
            .map(String::from),
        )
        .collect();
    let mut res_table = Table::new(&format!("{}_residuals", t.name), res_labels, Some(false));
    let id_labels: Vec<String> = model
        .coordinates
        .iter()
        .map(|c| {
            format!(
                "{}_{}",
                c.name,
                if c.motion == MotionType::Rotational {
                    "moment"
                } else {
                    "force"
                }
            )
        })
        .collect();
    let mut id_table = Table::new(
        &format!("{}_inverse_dynamics", t.name),
        id_labels,
        Some(false),
    );
    let mut summary = Table::new(
        &format!("{}_recruitment", t.name),
        ["status", "max_activation", "criterion", "equation_residual"]
            .map(String::from)
            .to_vec(),
        Some(false),
    );
    let (mut solved, mut overloaded, mut failed) = (0, 0, 0);
    let mut flagged: Vec<(Status, usize)> = Vec::new();
    let (mut worst_eq, mut worst_act, mut worst_res_f, mut worst_res_m) =
        (0.0f64, 0.0f64, 0.0f64, 0.0f64);
    let mut knee_moment_rms = 0.0;
    for f in 0..n_frames {
        let (q, qd, qdd) = (&t.kin.q[f], &t.kin.qd[f], &t.kin.qdd[f]);
        let tau = id
            .solve(model, q, qd, qdd, &t.loads[f])
            .with_context(|| {
                format!(
                    "trial '{}', frame {} (t = {} s)",
                    t.name,
                    f + 1,
                    t.kin.times[f]
                )
            })?
            .to_vec();
        let res = residuals(model, &root, q, &id.poses, &tau)
            .with_context(|| format!("trial '{}', frame {}", t.name, f + 1))?;
        paths.evaluate(model, q, &id.poses, true);
        let state = muscle_state(model, &paths, qd, strength_model);
        let slopes: Vec<f64> = t
            .couplings
            .iter()
            .map(|(_, d, f)| f.eval(q[*d])[1])
            .collect();
        let input = FrameInput {
            moment_arms: &state.moment_arms,
            generalised_forces: &tau,
            applied: &[],
            strength: &state.strength,
            passive: &state.passive,
            volume: &volume,
            coupling_slopes: &slopes,
        };
        let problem = assemble(model, &layout, &input, args.power)
            .with_context(|| format!("trial '{}', frame {}", t.name, f + 1))?;
        let sol = solver
            .solve(&problem)
            .with_context(|| format!("trial '{}', frame {}", t.name, f + 1))?;
        let rec = unpack(&layout, &problem, &sol);
        match rec.status {
            Status::Solved => solved += 1,
            Status::Overloaded => overloaded += 1,
            _ => failed += 1,
        }
        if rec.status != Status::Solved {
            flagged.push((rec.status, f + 1));
        }
        let max_act = rec.activations.iter().copied().fold(0.0, f64::max);
        worst_act = worst_act.max(max_act);
        worst_eq = worst_eq.max(rec.equation_residual);
        worst_res_f = worst_res_f.max(res.force.norm());
        worst_res_m = worst_res_m.max(res.moment.norm());
        knee_moment_rms += tau[flexion] * tau[flexion];
        let time = t.kin.times[f];
        // Muscle forces include the passive part, which acts whatever the activation.
        let total: Vec<f64> = (0..nm).map(|i| rec.forces[i] + state.passive[i]).collect();
        for (table, row) in [
            (&mut forces, total),
            (&mut activations, rec.activations.clone()),
            (
                &mut reactions,
                rec.free.iter().chain(&rec.reserves).copied().collect(),
            ),
            (
                &mut res_table,
                res.generalised
                    .iter()
                    .copied()
                    .chain(res.force.iter().copied())
                    .chain(res.moment.iter().copied())
                    .collect(),
            ),
            (&mut id_table, tau.clone()),
            (
                &mut summary,
                vec![
                    genu_fdk::output::status_code(rec.status),
                    max_act,
                    rec.objective,
                    rec.equation_residual,
                ],
            ),
        ] {
            table.time.push(time);
            table.rows.push(row);
        }
    }
    for (suffix, table) in [
        ("muscle_forces", &forces),
        ("activations", &activations),
        ("reactions", &reactions),
        ("residuals", &res_table),
        ("inverse_dynamics", &id_table),
        ("recruitment", &summary),
    ] {
        let p = out.join(format!("{}_{suffix}.sto", t.name));
        write_sto(&p, table).with_context(|| format!("writing {}", p.display()))?;
    }
    genu_pipeline::say!(
        "{}: {} frames, {} solved, {} overloaded (min/max), {} not solved; largest activation {:.3}; largest equation residual {:.1e}; knee flexion moment RMS {:.1} N m; pelvis residual up to {:.0} N, {:.0} N m",
        t.name,
        n_frames,
        solved,
        overloaded,
        failed,
        worst_act,
        worst_eq,
        (knee_moment_rms / n_frames.max(1) as f64).sqrt(),
        worst_res_f,
        worst_res_m
    );
    if !flagged.is_empty() {
        flagged.sort_by_key(|&(s, f)| (s as u8, f));
        let mut groups = Vec::new();
        for g in flagged.chunk_by(|a, b| a.0 == b.0) {
            let frames: Vec<usize> = g.iter().map(|x| x.1).collect();
            groups.push(format!("{:?} at frames {}", g[0].0, frame_runs(&frames)));
        }
        eprintln!(
            "{}: {} of {} frames flagged (no valid recruitment): {}",
            t.name,
            flagged.len(),
            n_frames,
            groups.join("; ")
        );
    }
    Ok(solved)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn project(rel: &str) -> PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR")).join(rel)
    }

    /// `genu recruit` on the walking trial from OpenSim's IK result and its
    /// ExternalLoads, with reserves of 1 N m (or N), into `out`.
    fn walking_args(solver: &str, unit_strength: bool, out: &Path) -> Args {
        Args {
            trial_dir: project("trials/lenhart2015_walk"),
            model: Some(project("models/lenhart2015")),
            mko: None,
            coordinates: Some(project("tests/fixtures/opensim/ik/overground_17_ik.mot")),
            loads: Some(project(
                "trials/lenhart2015_walk/overground_17_ext_loads.xml",
            )),
            cutoff: genu_dynamics::DEFAULT_CUTOFF_HZ,
            opensim_filter: false,
            out: Some(out.to_path_buf()),
            power: 3.0,
            solver: solver.into(),
            unit_strength,
            reserve_force: Some(1.0),
            plate_body: None,
        }
    }

    /// The walking trial with unit strengths and reserves: every frame
    /// solves, forces are activations times F_max, the equations hold, and
    /// the residual file repeats the pelvis columns of the inverse dynamics.
    #[test]
    fn recruits_the_walking_trial_from_a_coordinates_file() {
        let out = std::env::temp_dir().join(format!("genu_recruit_test_{}", std::process::id()));
        assert!(
            run(walking_args("fast", true, &out))
                .expect("recruit")
                .success(),
            "every frame solves"
        );
        let read = |s: &str| read_sto(out.join(format!("overground_17_ik_{s}.sto"))).expect(s);
        let (summary, forces, act, res, id) = (
            read("recruitment"),
            read("muscle_forces"),
            read("activations"),
            read("residuals"),
            read("inverse_dynamics"),
        );
        assert_eq!(summary.rows.len(), 515);
        let status = summary.index("status").expect("status");
        let eq = summary.index("equation_residual").expect("residual");
        assert!(
            summary.rows.iter().all(|r| r[status] == 0.0),
            "every frame solved"
        );
        assert!(summary.rows.iter().all(|r| r[eq] < 1e-6), "equations hold");
        let model = genu_model::format::load(&project("models/lenhart2015")).expect("model");
        for (rf, ra) in forces.rows.iter().zip(&act.rows) {
            for (i, m) in model.muscles.iter().enumerate() {
                assert!(
                    (rf[i] - ra[i] * m.max_isometric_force).abs() < 1e-9 * m.max_isometric_force
                );
            }
        }
        for name in ["pelvis_tilt", "pelvis_ty"] {
            let c = &model.coordinates[model.coordinate(name).expect("coordinate")];
            let label = format!(
                "{name}_{}",
                if c.motion == MotionType::Rotational {
                    "moment"
                } else {
                    "force"
                }
            );
            assert_eq!(res.column(name), id.column(&label), "{name}");
        }
        let _ = std::fs::remove_dir_all(&out);
    }

    /// Clarabel against the fast solver on the walking trial with reserves
    /// (unit strengths and physiological ones): the criterion agrees within
    /// 1e-6 (relative) on at least 99 % of the frames, and a frame that does
    /// not is flagged (status not 0). With the cost measured in the largest
    /// volume, a reserve's, Clarabel missed on 202 of the 515 frames by up
    /// to 1.3e4 times and reported them solved.
    #[test]
    fn clarabel_reaches_the_fast_optimum_with_reserves() {
        for unit_strength in [true, false] {
            let criteria = |solver: &str| {
                let out = std::env::temp_dir().join(format!(
                    "genu_recruit_{solver}_{unit_strength}_{}",
                    std::process::id()
                ));
                run(walking_args(solver, unit_strength, &out)).expect("recruit");
                let t = read_sto(out.join("overground_17_ik_recruitment.sto")).expect("summary");
                let _ = std::fs::remove_dir_all(&out);
                let (s, c) = (t.index("status").unwrap(), t.index("criterion").unwrap());
                t.rows.iter().map(|r| (r[s], r[c])).collect::<Vec<_>>()
            };
            let (fast, clarabel) = (criteria("fast"), criteria("clarabel"));
            assert_eq!(fast.len(), 515);
            let (mut agree, mut worst) = (0, 0.0_f64);
            for (f, (&(_, cf), &(status, cc))) in fast.iter().zip(&clarabel).enumerate() {
                let gap = (cc - cf).abs() / cf.abs();
                if gap <= 1e-6 {
                    agree += 1;
                } else {
                    assert_ne!(
                        status,
                        0.0,
                        "frame {}: criterion {cc} against {cf}, status solved",
                        f + 1
                    );
                }
                if status == 0.0 {
                    worst = worst.max(gap);
                }
            }
            println!(
                "unit strength {unit_strength}: {agree} of {} frames within 1e-6, worst gap of a solved frame {worst:e}",
                fast.len()
            );
            assert!(
                agree * 100 >= fast.len() * 99,
                "{agree} of {} frames agree",
                fast.len()
            );
        }
    }

    /// The synthetic lunge to 20 deg overloads the model on every frame:
    /// `genu recruit` writes its files and then fails, naming the trial.
    #[test]
    fn a_trial_without_a_valid_frame_is_an_error() {
        let tmp = std::env::temp_dir().join(format!("genu_recruit_lunge_{}", std::process::id()));
        let trial = project("trials/synthetic_lunges");
        crate::cmd_mko::run(crate::cmd_mko::Args {
            trial_dir: trial.clone(),
            model: None,
            out: Some(tmp.join("mko")),
            timings: false,
        })
        .expect("mko");
        let outcome = run(Args {
            trial_dir: trial,
            model: None,
            mko: Some(tmp.join("mko")),
            coordinates: None,
            loads: None,
            cutoff: genu_dynamics::DEFAULT_CUTOFF_HZ,
            opensim_filter: false,
            out: Some(tmp.join("recruit")),
            power: 3.0,
            solver: "fast".into(),
            unit_strength: false,
            reserve_force: None,
            plate_body: None,
        })
        .expect("recruit");
        let written = tmp.join("recruit/lunge_20_recruitment.sto").exists();
        let _ = std::fs::remove_dir_all(&tmp);
        assert!(!outcome.success());
        assert!(
            outcome.without_valid_frame.iter().any(|t| t == "lunge_20"),
            "{:?}",
            outcome.without_valid_frame
        );
        assert!(
            written,
            "the outputs are written, the exit code says no valid frame"
        );
    }

    #[test]
    fn frame_runs_are_compact() {
        assert_eq!(frame_runs(&[1, 2, 3, 7, 9, 10]), "1-3, 7, 9-10");
        assert_eq!(frame_runs(&[]), "");
    }
}
