//! Recruitment against OpenSim 4.6 StaticOptimization (issue 5, acceptance 4)
//! on five frames (1.50 to 1.52 s) of the walking trial overground_17.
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
//! pf_r coordinates: no knee moment arm in either tool, and no moment arm in
//! any equation. genu's solvers then give them exactly zero force; OpenSim's
//! IPOPT (and the fixture's own SciPy re-solve) leave them at small
//! activations (up to 0.012) because the cost a^3 is flat near zero, and
//! that is most of the difference below (about 0.85 % of F_max RMS for the
//! vasti). OpenSim's objective is lower than genu's by up to 5e-7
//! (relative) because its point misses the equations by up to about 1e-3 N m
//! (computed and printed below); the fixture's SciPy re-solve, which meets them
//! to 2e-6, is within what that miss allows of genu's, and the test checks
//! that genu's objective is no higher than that one's less the allowance.

// Frames and coordinates index several per-frame tables in step.
#![allow(clippy::needless_range_loop)]

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use genu_dynamics::{bind_loads, loads_at, InverseDynamics};
use genu_model::Model;
use genu_kinematics::path::ModelPaths;
use genu_muscle::{assemble, muscle_state, unpack, FrameInput, Layout, Reserve, StrengthModel};
use genu_recruitment::{FastSolver, Recruiter, ReferenceSolver, Status};
use nalgebra::DMatrix;

fn project(rel: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..").join(rel)
}

fn fixture(name: &str) -> PathBuf {
    project("tests/fixtures/opensim/so").join(name)
}

fn model() -> Model {
    genu_model::format::load(&project("models/lenhart2015")).expect("model")
}

fn lines(path: &Path) -> Vec<Vec<String>> {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    text.lines().filter(|l| !l.trim().is_empty()).map(|l| l.split(',').map(str::to_string).collect()).collect()
}

fn num(s: &str) -> f64 {
    s.trim().parse().unwrap_or_else(|_| panic!("not a number: {s}"))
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
    assert_eq!(&header[..4], ["time", "coordinate", "generalized_force", "reserve_optimal_force"]);
    let cols: Vec<usize> = m.muscles.iter().map(|mu| header.iter().position(|h| h == &mu.name).unwrap_or_else(|| panic!("problem lacks {}", mu.name))).collect();
    let mut frames: Vec<Frame> = Vec::new();
    for r in &rows[1..] {
        let t = num(&r[0]);
        let c = m.coordinate(&r[1]).unwrap_or_else(|| panic!("coordinate {}", r[1]));
        let arms = cols.iter().map(|&k| num(&r[k])).collect();
        match frames.last_mut() {
            Some(f) if f.time == t => f.rows.push((c, num(&r[2]), num(&r[3]), arms)),
            _ => frames.push(Frame { time: t, rows: vec![(c, num(&r[2]), num(&r[3]), arms)] }),
        }
    }
    frames
}

/// OpenSim's muscle forces per frame, model muscle order.
fn opensim_forces(m: &Model) -> (Vec<f64>, Vec<Vec<f64>>) {
    let sto = genu_io::opensim::read_sto(fixture("overground_17_so_force.sto")).expect("so force");
    let cols: Vec<usize> = m.muscles.iter().map(|mu| sto.index(&mu.name).unwrap_or_else(|| panic!("force lacks {}", mu.name))).collect();
    (sto.time.clone(), sto.rows.iter().map(|r| cols.iter().map(|&k| r[k]).collect()).collect())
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
    let mut worst_arm = (0.0, String::new());
    for (k, fr) in frames.iter().enumerate() {
        let (q, u, a) = (&kin.1[k], &kin.2[k], &kin.3[k]);
        let tau = id.solve(&m, q, u, a, &loads[k]).expect("id").to_vec();
        paths.evaluate(&m, q, &id.poses, true);
        let state = muscle_state(&m, &paths, u, StrengthModel::MaxIsometric);
        let mut layout = Layout { muscles: (0..nm).collect(), ..Default::default() };
        for (c, _, opt, arms) in &fr.rows {
            layout.equations.push(*c);
            layout.reserves.push(Reserve { coordinate: *c, optimal_force: *opt, volume: 1.0 });
            for i in 0..nm {
                let d = (state.moment_arms[(*c, i)] - arms[i]).abs();
                if d > worst_arm.0 {
                    worst_arm = (d, format!("{} about {} at {:.3} s", m.muscles[i].name, m.coordinates[*c].name, fr.time));
                }
            }
        }
        assert_eq!(state.moment_arms.nrows(), nc);
        let input = FrameInput { moment_arms: &state.moment_arms, generalised_forces: &tau, applied: &[], strength: &strength, passive: &[], volume: &volume };
        let problem = assemble(&m, &layout, &input, 3.0).expect("problem");
        let sol = solver.solve(&problem).expect("solve");
        assert_eq!(sol.status, Status::Solved, "frame {k}");
        let rec = unpack(&layout, &problem, &sol);
        for i in 0..nm {
            diffs[i].push((rec.forces[i] - theirs[k][i]) / strength[i]);
        }
    }
    println!("largest moment-arm difference genu vs OpenSim: {:.2e} m ({})", worst_arm.0, worst_arm.1);
    let worst = print_rms(&m, &[("genu paths + ID", &diffs)]);
    println!("worst muscle with genu's moment arms and dynamics: {} at {:.4} % of F_max RMS", worst.1, worst.0);
    assert!(worst.0 < 1.0, "{} differs by {:.3} % of F_max RMS", worst.1, worst.0);
}

/// RMS per muscle (% of F_max) of each set of differences; prints a table
/// and returns the worst (value, muscle).
fn print_rms(m: &Model, sets: &[(&str, &Vec<Vec<f64>>)]) -> (f64, String) {
    let rms = |d: &Vec<f64>| (d.iter().map(|x| x * x).sum::<f64>() / d.len() as f64).sqrt() * 100.0;
    print!("{:<14}", "muscle");
    for (name, _) in sets {
        print!(" {name:>16}");
    }
    println!("   (RMS over the frames of genu - OpenSim, % of F_max)");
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
    let col = |p: &str, c: &str| header.iter().position(|h| h == &format!("{p}_{c}")).unwrap_or_else(|| panic!("kinematics lacks {p}_{c}"));
    let times = rows[1..].iter().map(|r| num(&r[0])).collect();
    let get = |p: &str| rows[1..].iter().map(|r| m.coordinates.iter().map(|c| num(&r[col(p, &c.name)])).collect()).collect();
    (times, get("q"), get("u"), get("udot"))
}

#[test]
fn static_optimisation_forces_agree_with_opensim() {
    let m = model();
    let nm = m.muscles.len();
    let nc = m.coordinates.len();
    // F_max and bounds as OpenSim had them.
    let mus = lines(&fixture("muscles.csv"));
    let fmax: HashMap<&str, (f64, f64, f64)> = mus[1..].iter().map(|r| (r[0].as_str(), (num(&r[1]), num(&r[2]), num(&r[3])))).collect();
    for mu in &m.muscles {
        let (f, lo, hi) = fmax[mu.name.as_str()];
        assert!((f - mu.max_isometric_force).abs() < 1e-9 * f, "{}: F_max {} vs {}", mu.name, f, mu.max_isometric_force);
        assert_eq!((lo, hi), (0.0, 1.0), "{}: activation bounds", mu.name);
    }
    let frames = problem_frames(&m);
    let (times, theirs) = opensim_forces(&m);
    assert_eq!(frames.len(), 5);
    assert_eq!(times.len(), frames.len());
    let strength: Vec<f64> = m.muscles.iter().map(|mu| mu.max_isometric_force).collect();
    let volume = vec![1.0; nm];
    let mut fast = FastSolver::default();
    let mut reference = ReferenceSolver::default();
    let mut diff_fast = vec![Vec::new(); nm];
    let mut diff_ref = vec![Vec::new(); nm];
    let mut worst_eq: f64 = 0.0;
    let reference_rows = lines(&fixture("overground_17_so_reference.csv"));
    let objective_col = reference_rows[0].iter().position(|h| h == "objective_reference").expect("objective_reference");
    let residual_col = reference_rows[0].iter().position(|h| h == "max_constraint_residual").expect("max_constraint_residual");
    let force_sto = genu_io::opensim::read_sto(fixture("overground_17_so_force.sto")).expect("so force");
    let mut worst_opensim_eq: f64 = 0.0;
    let mut worst_objective_excess = f64::NEG_INFINITY;
    for (k, fr) in frames.iter().enumerate() {
        assert!((times[k] - fr.time).abs() < 1e-9);
        let mut ma = DMatrix::zeros(nc, nm);
        let mut tau = vec![0.0; nc];
        let mut layout = Layout { muscles: (0..nm).collect(), ..Default::default() };
        for (c, t, opt, arms) in &fr.rows {
            tau[*c] = *t;
            for i in 0..nm {
                ma[(*c, i)] = arms[i];
            }
            layout.equations.push(*c);
            layout.reserves.push(Reserve { coordinate: *c, optimal_force: *opt, volume: 1.0 });
        }
        layout.validate(&m).expect("layout");
        let input = FrameInput { moment_arms: &ma, generalised_forces: &tau, applied: &[], strength: &strength, passive: &[], volume: &volume };
        let problem = assemble(&m, &layout, &input, 3.0).expect("problem");
        // How well OpenSim's own point meets these equations.
        for (row, (c, t, _, _)) in fr.rows.iter().enumerate() {
            let reserve = force_sto.rows[k][force_sto.index(&format!("{}_reserve", m.coordinates[*c].name)).expect("reserve column")];
            let lhs: f64 = (0..nm).map(|i| problem.c[(row, i)] * theirs[k][i]).sum::<f64>() + reserve;
            worst_opensim_eq = worst_opensim_eq.max((lhs - t).abs());
        }
        for (solver, diffs) in [(&mut fast as &mut dyn Recruiter, &mut diff_fast), (&mut reference as &mut dyn Recruiter, &mut diff_ref)] {
            let sol = solver.solve(&problem).expect("solve");
            assert_eq!(sol.status, Status::Solved, "frame {k}");
            let rec = unpack(&layout, &problem, &sol);
            worst_eq = worst_eq.max(rec.equation_residual);
            // The SciPy re-solve's objective over the same actuators (muscles and these reserves).
            // Its point misses the equations by up to e; a point that far off
            // can be cheaper than the optimum by up to sum_j |lambda_j| e
            // (lambda: genu's multipliers, the objective's sensitivity to r).
            let theirs_objective = num(&reference_rows[k + 1][objective_col]);
            let slack = sol.multipliers.iter().map(|l| l.abs()).sum::<f64>() * num(&reference_rows[k + 1][residual_col]);
            worst_objective_excess = worst_objective_excess.max((rec.objective - theirs_objective - slack) / theirs_objective);
            for i in 0..nm {
                diffs[i].push((rec.forces[i] - theirs[k][i]) / strength[i]);
            }
        }
    }
    let worst = print_rms(&m, &[("fast", &diff_fast), ("Clarabel", &diff_ref)]);
    println!("worst muscle with the fixture's moment arms: {} at {:.4} % of F_max RMS; largest equation residual {:.2e}", worst.1, worst.0, worst_eq);
    println!("genu objective relative to the fixture's SciPy re-solve, worst frame: {worst_objective_excess:+.3e}");
    println!("OpenSim's own point misses the equations by up to {worst_opensim_eq:.2e} N m");
    assert!(worst_eq < 1e-6, "equations: {worst_eq:e}");
    assert!(worst_objective_excess < 1e-9, "genu's optimum is worse than OpenSim's by {worst_objective_excess:e}");
    assert!(worst.0 < 1.0, "{} differs by {:.3} % of F_max RMS", worst.1, worst.0);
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
        let tau = id.solve(&m, &qs[k], &us[k], &acc[k], &loads[k]).expect("solve");
        assert!((frames[k].time - times[k]).abs() < 1e-12);
        for (c, t, _, _) in &frames[k].rows {
            worst = worst.max((tau[*c] - t).abs());
        }
    }
    println!("genu inverse dynamics vs the fixture's generalised forces: worst {worst:.2e} N m");
    assert!(worst < 1e-6, "{worst:e}");
}
