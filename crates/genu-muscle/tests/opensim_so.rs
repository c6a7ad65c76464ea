//! Recruitment against OpenSim 4.6 StaticOptimization (issue 5, acceptance 4)
//! on the fixture's frames of the walking trial overground_17.
//! Fixtures: tests/fixtures/opensim/so, written by scripts/opensim/gen_so.py:
//! activation exponent 3, muscle physiology off (muscle force = a F_max),
//! minimum activation 0, knee secondary and pf coordinates locked, ligaments
//! and springs off, the model's reserve actuators (optimal force 1 on the
//! coordinates muscles cross, 10000 on the others, none on locked ones).
//!
//! genu's side: unit volumes, strength N_i = F_max, power 3, the same
//! reserves priced like muscles. The equations are those of the seven
//! coordinates muscles cross; every other unlocked coordinate is carried by
//! its reserve alone, whatever its price, so it does not change the muscles.
//! With the patella locked to the femur the quadriceps span only the locked
//! pf_r coordinates: no knee moment arm in either tool, and (the vasti) no
//! moment arm in any equation, so their force is not compared.

// Frames and coordinates index several per-frame tables in step.
#![allow(clippy::needless_range_loop)]

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use genu_dynamics::{bind_loads, loads_at, InverseDynamics};
use genu_kinematics::path::ModelPaths;
use genu_model::Model;
use genu_muscle::{assemble, muscle_state, unpack, FrameInput, Layout, Reserve, StrengthModel};
use genu_recruitment::{FastSolver, Recruiter, ReferenceSolver, Status};
use nalgebra::DMatrix;

fn project(rel: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../..")
        .join(rel)
}

fn fixture(name: &str) -> PathBuf {
    project("tests/fixtures/opensim/so").join(name)
}

fn model() -> Model {
    genu_model::format::load(&project("models/lenhart2015")).expect("model")
}

fn lines(path: &Path) -> Vec<Vec<String>> {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    text.lines()
        .filter(|l| !l.trim().is_empty())
        .map(|l| l.split(',').map(str::to_string).collect())
        .collect()
}

fn num(s: &str) -> f64 {
    s.trim()
        .parse()
        .unwrap_or_else(|_| panic!("not a number: {s}"))
}

/// One frame of the fixture problem.
struct Frame {
    time: f64,
    /// (coordinate, generalised force, reserve optimal force, moment arm per model muscle)
    rows: Vec<(usize, f64, f64, Vec<f64>)>,
}

fn problem_frames(m: &Model) -> Vec<Frame> {
    let rows = lines(&fixture("overground_17_so_problem.csv"));
    let header = &rows[0];
    assert_eq!(
        &header[..4],
        [
            "time",
            "coordinate",
            "generalized_force",
            "reserve_optimal_force"
        ]
    );
    let cols: Vec<usize> = m
        .muscles
        .iter()
        .map(|mu| {
            header
                .iter()
                .position(|h| h == &mu.name)
                .unwrap_or_else(|| panic!("problem lacks {}", mu.name))
        })
        .collect();
    let mut frames: Vec<Frame> = Vec::new();
    for r in &rows[1..] {
        let t = num(&r[0]);
        let c = m
            .coordinate(&r[1])
            .unwrap_or_else(|| panic!("coordinate {}", r[1]));
        let arms = cols.iter().map(|&k| num(&r[k])).collect();
        match frames.last_mut() {
            Some(f) if f.time == t => f.rows.push((c, num(&r[2]), num(&r[3]), arms)),
            _ => frames.push(Frame {
                time: t,
                rows: vec![(c, num(&r[2]), num(&r[3]), arms)],
            }),
        }
    }
    frames
}

/// OpenSim's muscle forces per frame, model muscle order.
fn opensim_forces(m: &Model) -> (Vec<f64>, Vec<Vec<f64>>) {
    let sto = genu_io::opensim::read_sto(fixture("overground_17_so_force.sto")).expect("so force");
    let cols: Vec<usize> = m
        .muscles
        .iter()
        .map(|mu| {
            sto.index(&mu.name)
                .unwrap_or_else(|| panic!("force lacks {}", mu.name))
        })
        .collect();
    (
        sto.time.clone(),
        sto.rows
            .iter()
            .map(|r| cols.iter().map(|&k| r[k]).collect())
            .collect(),
    )
}

/// genu's kinematics and inverse dynamics in place of the fixture's moment
/// arms and generalised forces: moment arms from genu-kinematics' paths at
/// the fixture's q, r from genu-dynamics with its q, u, udot and the trial's
/// ground reactions.
#[test]
fn static_optimisation_with_genu_moment_arms_and_dynamics() {
    let m = model();
    let (nc, nm) = (m.coordinates.len(), m.muscles.len());
    let frames = problem_frames(&m);
    let (_, theirs) = opensim_forces(&m);
    let kin = so_kinematics(&m);
    let xml = project("trials/lenhart2015_walk/overground_17_ext_loads.xml");
    let (ext, plates) = genu_io::opensim::read_external_loads_with_data(&xml).expect("loads");
    let bound = bind_loads(&m, &ext, plates, &xml).expect("bind");
    let loads = loads_at(&bound, &kin.0);
    let mut id = InverseDynamics::new(&m);
    let mut paths = ModelPaths::new(&m).expect("paths");
    let strength: Vec<f64> = m.muscles.iter().map(|mu| mu.max_isometric_force).collect();
    let volume = vec![1.0; nm];
    let mut solver = FastSolver::default();
    let mut diffs = vec![Vec::new(); nm];
    let mut diffs_conv = vec![Vec::new(); nm];
    let mut diffs_scipy = vec![Vec::new(); nm];
    let (converged, _) = opensim_converged(&m, &frames, &theirs);
    let reference_rows = lines(&fixture("overground_17_so_reference.csv"));
    let ref_cols: Vec<usize> = m
        .muscles
        .iter()
        .map(|mu| {
            reference_rows[0]
                .iter()
                .position(|h| h == &mu.name)
                .expect("reference muscle")
        })
        .collect();
    let mut worst_arm = (0.0, String::new());
    for (k, fr) in frames.iter().enumerate() {
        let (q, u, a) = (&kin.1[k], &kin.2[k], &kin.3[k]);
        let tau = id.solve(&m, q, u, a, &loads[k]).expect("id").to_vec();
        paths.evaluate(&m, q, &id.poses, true);
        let state = muscle_state(&m, &paths, u, StrengthModel::MaxIsometric);
        let mut layout = Layout {
            muscles: (0..nm).collect(),
            ..Default::default()
        };
        for (c, _, opt, arms) in &fr.rows {
            layout.equations.push(*c);
            layout.reserves.push(Reserve {
                coordinate: *c,
                optimal_force: *opt,
                volume: 1.0,
            });
            for i in 0..nm {
                let d = (state.moment_arms[(*c, i)] - arms[i]).abs();
                if d > worst_arm.0 {
                    worst_arm = (
                        d,
                        format!(
                            "{} about {} at {:.3} s",
                            m.muscles[i].name, m.coordinates[*c].name, fr.time
                        ),
                    );
                }
            }
        }
        assert_eq!(state.moment_arms.nrows(), nc);
        let input = FrameInput {
            moment_arms: &state.moment_arms,
            generalised_forces: &tau,
            applied: &[],
            strength: &strength,
            passive: &[],
            volume: &volume,
            coupling_slopes: &[],
        };
        let problem = assemble(&m, &layout, &input, 3.0).expect("problem");
        let sol = solver.solve(&problem).expect("solve");
        assert_eq!(sol.status, Status::Solved, "frame {k}");
        let rec = unpack(&layout, &problem, &sol);
        for i in 0..nm {
            let d = (rec.forces[i] - theirs[k][i]) / strength[i];
            diffs[i].push(d);
            if converged[k] {
                diffs_conv[i].push(d);
            }
            diffs_scipy[i].push(rec.activations[i] - num(&reference_rows[k + 1][ref_cols[i]]));
        }
    }
    println!(
        "largest moment-arm difference genu vs OpenSim: {:.2e} m ({})",
        worst_arm.0, worst_arm.1
    );
    let worst_all = print_rms(
        &m,
        &[
            ("vs SciPy", &diffs_scipy),
            ("vs OpenSim", &diffs),
            ("vs OpenSim conv", &diffs_conv),
        ],
    );
    let acting = acting_muscles(&frames, nm);
    let w_scipy = worst_acting(&m, &acting, &[&diffs_scipy]);
    let w_conv = worst_acting(&m, &acting, &[&diffs_conv]);
    println!("with genu's moment arms and dynamics: worst of any column {} at {:.4} %; worst acting muscle vs the SciPy re-solve {} at {:.4} %, vs OpenSim on its {} converged frames {} at {:.4} % of F_max RMS", worst_all.1, worst_all.0, w_scipy.1, w_scipy.0, converged.iter().filter(|c| **c).count(), w_conv.1, w_conv.0);
    assert!(
        w_scipy.0 < 1.0,
        "{} differs from the re-solve by {:.3} % of F_max RMS",
        w_scipy.1,
        w_scipy.0
    );
    assert!(
        w_conv.0 < 1.0,
        "{} differs from OpenSim by {:.3} % of F_max RMS",
        w_conv.1,
        w_conv.0
    );
}

/// Muscles with a moment arm in some equation of some frame of the fixture
/// (with the patella locked the vasti have none: their force is arbitrary
/// to within the flat cost in either tool and is not compared).
fn acting_muscles(frames: &[Frame], nm: usize) -> Vec<bool> {
    let mut acting = vec![false; nm];
    for fr in frames {
        for (_, _, _, arms) in &fr.rows {
            for (i, a) in arms.iter().enumerate() {
                if a.abs() > 1e-12 {
                    acting[i] = true;
                }
            }
        }
    }
    acting
}

/// Per frame: whether OpenSim's IPOPT converged (objective within 1e-6 of the
/// fixture's SciPy re-solve, its point meeting the equations within 1e-4 N m).
fn opensim_converged(m: &Model, frames: &[Frame], theirs: &[Vec<f64>]) -> (Vec<bool>, f64) {
    let reference_rows = lines(&fixture("overground_17_so_reference.csv"));
    let rh = &reference_rows[0];
    let col = |name: &str| {
        rh.iter()
            .position(|h| h == name)
            .unwrap_or_else(|| panic!("reference lacks {name}"))
    };
    let (obj_ref_col, obj_os_col) = (col("objective_reference"), col("objective_opensim"));
    let force_sto =
        genu_io::opensim::read_sto(fixture("overground_17_so_force.sto")).expect("so force");
    let mut worst_miss: f64 = 0.0;
    let flags = frames
        .iter()
        .enumerate()
        .map(|(k, fr)| {
            let mut miss: f64 = 0.0;
            for (c, t, _, arms) in &fr.rows {
                let reserve = force_sto.rows[k][force_sto
                    .index(&format!("{}_reserve", m.coordinates[*c].name))
                    .expect("reserve column")];
                let lhs: f64 =
                    arms.iter().zip(&theirs[k]).map(|(a, f)| a * f).sum::<f64>() + reserve;
                miss = miss.max((lhs - t).abs());
            }
            worst_miss = worst_miss.max(miss);
            let rr = &reference_rows[k + 1];
            let (obj_ref, obj_os) = (num(&rr[obj_ref_col]), num(&rr[obj_os_col]));
            miss < 1e-4 && (obj_os - obj_ref).abs() <= 1e-6 * obj_ref.abs().max(1e-12)
        })
        .collect();
    (flags, worst_miss)
}

/// The worst RMS (% of F_max) over acting muscles.
fn worst_acting(m: &Model, acting: &[bool], sets: &[&Vec<Vec<f64>>]) -> (f64, String) {
    let mut w = (0.0, String::new());
    for set in sets {
        for (i, d) in set.iter().enumerate() {
            let v = (d.iter().map(|x| x * x).sum::<f64>() / d.len().max(1) as f64).sqrt() * 100.0;
            if acting[i] && v > w.0 {
                w = (v, m.muscles[i].name.clone());
            }
        }
    }
    w
}

/// RMS per muscle (% of F_max) of each set of differences; prints a table
/// and returns the worst (value, muscle).
fn print_rms(m: &Model, sets: &[(&str, &Vec<Vec<f64>>)]) -> (f64, String) {
    let rms = |d: &Vec<f64>| (d.iter().map(|x| x * x).sum::<f64>() / d.len() as f64).sqrt() * 100.0;
    print!("{:<14}", "muscle");
    for (name, _) in sets {
        print!(" {name:>16}");
    }
    println!("   (RMS over the frames of genu - the named result, % of F_max)");
    let mut worst = (0.0, String::new());
    for (i, mu) in m.muscles.iter().enumerate() {
        print!("{:<14}", mu.name);
        for (_, d) in sets {
            let v = rms(&d[i]);
            print!(" {v:>16.4}");
            if v > worst.0 {
                worst = (v, mu.name.clone());
            }
        }
        println!();
    }
    worst
}

/// The fixture's kinematics: (times, q, u, udot), model order.
#[allow(clippy::type_complexity)]
fn so_kinematics(m: &Model) -> (Vec<f64>, Vec<Vec<f64>>, Vec<Vec<f64>>, Vec<Vec<f64>>) {
    let rows = lines(&fixture("overground_17_so_kinematics.csv"));
    let header = &rows[0];
    let col = |p: &str, c: &str| {
        header
            .iter()
            .position(|h| h == &format!("{p}_{c}"))
            .unwrap_or_else(|| panic!("kinematics lacks {p}_{c}"))
    };
    let times = rows[1..].iter().map(|r| num(&r[0])).collect();
    let get = |p: &str| {
        rows[1..]
            .iter()
            .map(|r| {
                m.coordinates
                    .iter()
                    .map(|c| num(&r[col(p, &c.name)]))
                    .collect()
            })
            .collect()
    };
    (times, get("q"), get("u"), get("udot"))
}

/// genu on the fixture's own problem (OpenSim's moment arms and generalised
/// forces) against OpenSim's result and against the fixture's independent
/// SciPy re-solve of the same problem (scripts/opensim/gen_so.py).
///
/// OpenSim's IPOPT does not reach the optimum in every frame: in some its
/// objective is well above the re-solve's, in others its point misses the
/// equations (both printed). The comparison with OpenSim is therefore made
/// on the frames where it converged: objective within 1e-6 (relative) of the
/// re-solve and equations met within 1e-4 N m. With the patella locked the
/// vasti span no equation, so genu's fast solver gives them exactly zero;
/// OpenSim, and genu's own Clarabel reference (an interior-point method, like
/// IPOPT), leave them at small activations where the cost a^3 is flat.
#[test]
fn static_optimisation_forces_agree_with_opensim() {
    let m = model();
    let nm = m.muscles.len();
    let nc = m.coordinates.len();
    // F_max and bounds as OpenSim had them.
    let mus = lines(&fixture("muscles.csv"));
    let fmax: HashMap<&str, (f64, f64, f64)> = mus[1..]
        .iter()
        .map(|r| (r[0].as_str(), (num(&r[1]), num(&r[2]), num(&r[3]))))
        .collect();
    for mu in &m.muscles {
        let (f, lo, hi) = fmax[mu.name.as_str()];
        assert!(
            (f - mu.max_isometric_force).abs() < 1e-9 * f,
            "{}: F_max {} vs {}",
            mu.name,
            f,
            mu.max_isometric_force
        );
        assert_eq!((lo, hi), (0.0, 1.0), "{}: activation bounds", mu.name);
    }
    let frames = problem_frames(&m);
    let (times, theirs) = opensim_forces(&m);
    assert!(frames.len() >= 5, "{} frames", frames.len());
    assert_eq!(times.len(), frames.len());
    let strength: Vec<f64> = m.muscles.iter().map(|mu| mu.max_isometric_force).collect();
    let volume = vec![1.0; nm];
    let reference_rows = lines(&fixture("overground_17_so_reference.csv"));
    let rh = &reference_rows[0];
    let rcol = |name: &str| {
        rh.iter()
            .position(|h| h == name)
            .unwrap_or_else(|| panic!("reference lacks {name}"))
    };
    let (obj_ref_col, obj_os_col, res_col) = (
        rcol("objective_reference"),
        rcol("objective_opensim"),
        rcol("max_constraint_residual"),
    );
    let ref_cols: Vec<usize> = m.muscles.iter().map(|mu| rcol(&mu.name)).collect();
    let force_sto =
        genu_io::opensim::read_sto(fixture("overground_17_so_force.sto")).expect("so force");
    let mut fast = FastSolver::default();
    let mut clarabel = ReferenceSolver::default();
    // [solver][muscle] -> per-frame differences / F_max
    let mut vs_scipy = [vec![Vec::new(); nm], vec![Vec::new(); nm]];
    let mut vs_opensim = [vec![Vec::new(); nm], vec![Vec::new(); nm]];
    let mut vs_opensim_converged = [vec![Vec::new(); nm], vec![Vec::new(); nm]];
    let (mut worst_eq, mut worst_opensim_eq, mut worst_objective_excess) =
        (0.0f64, 0.0f64, f64::NEG_INFINITY);
    let mut converged = 0;
    for (k, fr) in frames.iter().enumerate() {
        assert!((times[k] - fr.time).abs() < 1e-9);
        let rr = &reference_rows[k + 1];
        assert!((num(&rr[0]) - fr.time).abs() < 1e-9);
        let mut ma = DMatrix::zeros(nc, nm);
        let mut tau = vec![0.0; nc];
        let mut layout = Layout {
            muscles: (0..nm).collect(),
            ..Default::default()
        };
        for (c, t, opt, arms) in &fr.rows {
            tau[*c] = *t;
            for (i, &arm) in arms.iter().enumerate() {
                ma[(*c, i)] = arm;
            }
            layout.equations.push(*c);
            layout.reserves.push(Reserve {
                coordinate: *c,
                optimal_force: *opt,
                volume: 1.0,
            });
        }
        layout.validate(&m).expect("layout");
        let input = FrameInput {
            moment_arms: &ma,
            generalised_forces: &tau,
            applied: &[],
            strength: &strength,
            passive: &[],
            volume: &volume,
            coupling_slopes: &[],
        };
        let problem = assemble(&m, &layout, &input, 3.0).expect("problem");
        // How well OpenSim's own point meets these equations, and whether it is optimal.
        let mut miss: f64 = 0.0;
        for (row, (c, t, _, _)) in fr.rows.iter().enumerate() {
            let reserve = force_sto.rows[k][force_sto
                .index(&format!("{}_reserve", m.coordinates[*c].name))
                .expect("reserve column")];
            let lhs: f64 = (0..nm)
                .map(|i| problem.c[(row, i)] * theirs[k][i])
                .sum::<f64>()
                + reserve;
            miss = miss.max((lhs - t).abs());
        }
        worst_opensim_eq = worst_opensim_eq.max(miss);
        let (obj_ref, obj_os) = (num(&rr[obj_ref_col]), num(&rr[obj_os_col]));
        let opensim_converged =
            miss < 1e-4 && (obj_os - obj_ref).abs() <= 1e-6 * obj_ref.abs().max(1e-12);
        converged += usize::from(opensim_converged);
        for (s, solver) in [
            &mut fast as &mut dyn Recruiter,
            &mut clarabel as &mut dyn Recruiter,
        ]
        .into_iter()
        .enumerate()
        {
            let sol = solver.solve(&problem).expect("solve");
            assert_eq!(sol.status, Status::Solved, "frame {k}");
            let rec = unpack(&layout, &problem, &sol);
            worst_eq = worst_eq.max(rec.equation_residual);
            if s == 0 {
                // The re-solve's point misses the equations by up to e; a point
                // that far off can be cheaper than the optimum by up to
                // sum_j |lambda_j| e (lambda: the objective's sensitivity to r).
                let slack =
                    sol.multipliers.iter().map(|l| l.abs()).sum::<f64>() * num(&rr[res_col]);
                worst_objective_excess = worst_objective_excess
                    .max((rec.objective - obj_ref - slack) / obj_ref.abs().max(1e-12));
            }
            for i in 0..nm {
                vs_scipy[s][i].push(rec.activations[i] - num(&rr[ref_cols[i]]));
                let d = (rec.forces[i] - theirs[k][i]) / strength[i];
                vs_opensim[s][i].push(d);
                if opensim_converged {
                    vs_opensim_converged[s][i].push(d);
                }
            }
        }
    }
    println!("{} frames; OpenSim converged in {converged} (objective within 1e-6 of the re-solve, equations within 1e-4 N m); its point misses the equations by up to {worst_opensim_eq:.2e} N m", frames.len());
    let w_scipy = print_rms(
        &m,
        &[
            ("fast-SciPy", &vs_scipy[0]),
            ("Clarabel-SciPy", &vs_scipy[1]),
        ],
    );
    let w_all = print_rms(
        &m,
        &[
            ("fast-OpenSim", &vs_opensim[0]),
            ("Clarabel-OpenSim", &vs_opensim[1]),
        ],
    );
    let w_conv = print_rms(
        &m,
        &[
            ("fast-OpenSim conv", &vs_opensim_converged[0]),
            ("Clarabel-OpenSim conv", &vs_opensim_converged[1]),
        ],
    );
    println!(
        "worst muscle, genu vs the SciPy re-solve (all frames): {} at {:.4} % of F_max RMS",
        w_scipy.1, w_scipy.0
    );
    println!(
        "worst muscle, genu vs OpenSim (all frames): {} at {:.4} % of F_max RMS",
        w_all.1, w_all.0
    );
    println!("worst muscle, genu vs OpenSim (its {converged} converged frames): {} at {:.4} % of F_max RMS", w_conv.1, w_conv.0);
    let acting = acting_muscles(&frames, nm);
    let idle: Vec<&str> = (0..nm)
        .filter(|&i| !acting[i])
        .map(|i| m.muscles[i].name.as_str())
        .collect();
    let w_conv_acting = worst_acting(
        &m,
        &acting,
        &[&vs_opensim_converged[0], &vs_opensim_converged[1]],
    );
    println!("muscles with no moment arm in any equation (not compared): {idle:?}");
    println!(
        "worst acting muscle, genu vs OpenSim (converged frames): {} at {:.4} % of F_max RMS",
        w_conv_acting.1, w_conv_acting.0
    );
    println!("largest equation residual {worst_eq:.2e}; fast solver's objective relative to the re-solve's, worst frame: {worst_objective_excess:+.3e}");
    assert!(worst_eq < 1e-6, "equations: {worst_eq:e}");
    assert!(
        worst_objective_excess < 1e-9,
        "genu's optimum is worse than the re-solve's by {worst_objective_excess:e}"
    );
    assert!(
        w_scipy.0 < 1.0,
        "{} differs from the re-solve by {:.3} % of F_max RMS",
        w_scipy.1,
        w_scipy.0
    );
    assert!(
        2 * converged >= frames.len(),
        "OpenSim converged in only {converged} of {} frames",
        frames.len()
    );
    assert!(
        idle.iter().all(|n| n.starts_with("vas")),
        "only the vasti span no equation: {idle:?}"
    );
    assert!(
        w_conv_acting.0 < 1.0,
        "{} differs from OpenSim by {:.3} % of F_max RMS on its converged frames",
        w_conv_acting.1,
        w_conv_acting.0
    );
}

/// The right-hand side r of the fixture (OpenSim's inverse dynamics with the
/// accelerations static optimisation uses) from genu-dynamics, on the
/// kinematics the fixture gives and the trial's ground reactions.
#[test]
fn generalised_forces_of_the_problem_agree_with_genu_inverse_dynamics() {
    let m = model();
    let (times, qs, us, acc) = so_kinematics(&m);
    let xml = project("trials/lenhart2015_walk/overground_17_ext_loads.xml");
    let (ext, plates) = genu_io::opensim::read_external_loads_with_data(&xml).expect("loads");
    let bound = bind_loads(&m, &ext, plates, &xml).expect("bind");
    let loads = loads_at(&bound, &times);
    let frames = problem_frames(&m);
    let mut id = InverseDynamics::new(&m);
    let mut worst: f64 = 0.0;
    for k in 0..times.len() {
        let tau = id
            .solve(&m, &qs[k], &us[k], &acc[k], &loads[k])
            .expect("solve");
        assert!((frames[k].time - times[k]).abs() < 1e-12);
        for (c, t, _, _) in &frames[k].rows {
            worst = worst.max((tau[*c] - t).abs());
        }
    }
    println!("genu inverse dynamics vs the fixture's generalised forces: worst {worst:.2e} N m");
    assert!(worst < 1e-6, "{worst:e}");
}
