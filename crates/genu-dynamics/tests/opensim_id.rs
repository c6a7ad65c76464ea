//! Inverse dynamics against OpenSim 4.6's InverseDynamicsTool on the
//! Lenhart 2015 walking trial overground_17 (issue 5, acceptance 3).
//! Fixtures: tests/fixtures/opensim/id, written by scripts/opensim/gen_id.py
//! with the knee secondary, pf_r and pf_l coordinates locked, muscles,
//! ligaments and springs off, coordinates low-passed at 6 Hz.

// Frames and coordinates index several per-frame tables in step.
#![allow(clippy::needless_range_loop)]

use std::path::{Path, PathBuf};

use genu_dynamics::{
    bind_loads, kinematics_from_table, loads_at, residuals, root_joint, ExternalLoad,
    InverseDynamics, LoadFrame, Smoothing, DEFAULT_CUTOFF_HZ,
};
use genu_model::{Function, JointKind, Model, MotionType};
use nalgebra::{Point3, Vector3};

fn project(rel: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../..")
        .join(rel)
}

fn model() -> Model {
    genu_model::format::load(&project("models/lenhart2015")).expect("model")
}

/// A CSV fixture: header and rows of numbers.
fn csv(path: &Path) -> (Vec<String>, Vec<Vec<f64>>) {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut lines = text.lines();
    let header = lines
        .next()
        .expect("header")
        .split(',')
        .map(str::to_string)
        .collect();
    let rows = lines
        .filter(|l| !l.trim().is_empty())
        .map(|l| l.split(',').map(|v| v.parse().expect("number")).collect())
        .collect();
    (header, rows)
}

fn fixture(name: &str) -> PathBuf {
    project("tests/fixtures/opensim/id").join(name)
}

/// Per-frame coordinate vectors (model order) from a q/u/udot fixture;
/// every model coordinate must be in it.
fn per_frame(model: &Model, name: &str) -> Vec<Vec<f64>> {
    let (header, rows) = csv(&fixture(name));
    let cols: Vec<usize> = model
        .coordinates
        .iter()
        .map(|c| {
            header
                .iter()
                .position(|h| h == &c.name)
                .unwrap_or_else(|| panic!("{name} lacks {}", c.name))
        })
        .collect();
    rows.iter()
        .map(|r| cols.iter().map(|&k| r[k]).collect())
        .collect()
}

/// OpenSim's output column of a coordinate.
fn id_label(model: &Model, c: usize) -> String {
    let co = &model.coordinates[c];
    format!(
        "{}_{}",
        co.name,
        if co.motion == MotionType::Rotational {
            "moment"
        } else {
            "force"
        }
    )
}

/// The ground reactions as OpenSim applied them at the frames.
fn fixture_loads(model: &Model) -> Vec<Vec<ExternalLoad>> {
    let (header, rows) = csv(&fixture("overground_17_grf_at_frames.csv"));
    // Columns NAME_BODY_{F,p,T}{x,y,z} per ExternalForce, in order.
    let mut forces = Vec::new();
    for h in header.iter().skip(1).filter(|h| h.ends_with("_Fx")) {
        let stem = &h[..h.len() - 3];
        let body = stem.split_once('_').map(|(_, b)| b).expect("NAME_BODY");
        let col = |s: &str| {
            header
                .iter()
                .position(|x| x == &format!("{stem}_{s}"))
                .expect("column")
        };
        forces.push((
            model.body(body).expect("body"),
            col("Fx"),
            col("px"),
            col("Tx"),
        ));
    }
    assert_eq!(forces.len(), 3, "three ExternalForces in the trial");
    rows.iter()
        .map(|r| {
            forces
                .iter()
                .map(|&(body, f, p, t)| ExternalLoad {
                    body,
                    force: Vector3::new(r[f], r[f + 1], r[f + 2]),
                    point: Point3::new(r[p], r[p + 1], r[p + 2]),
                    torque: Vector3::new(r[t], r[t + 1], r[t + 2]),
                    frame: LoadFrame::Ground,
                })
                .collect()
        })
        .collect()
}

/// OpenSim's generalised forces per frame, in model order, from a table.
fn reference(model: &Model, header: &[String], rows: &[Vec<f64>]) -> Vec<Vec<f64>> {
    let cols: Vec<usize> = (0..model.coordinates.len())
        .map(|c| {
            let l = id_label(model, c);
            header
                .iter()
                .position(|h| h == &l)
                .unwrap_or_else(|| panic!("reference lacks {l}"))
        })
        .collect();
    rows.iter()
        .map(|r| cols.iter().map(|&k| r[k]).collect())
        .collect()
}

/// RMS over frames of genu - OpenSim, per coordinate.
fn rms_per_coordinate(ours: &[Vec<f64>], theirs: &[Vec<f64>]) -> Vec<f64> {
    let n = ours[0].len();
    (0..n)
        .map(|c| {
            (ours
                .iter()
                .zip(theirs)
                .map(|(a, b)| (a[c] - b[c]).powi(2))
                .sum::<f64>()
                / ours.len() as f64)
                .sqrt()
        })
        .collect()
}

fn print_table(model: &Model, title: &str, rms: &[f64], max: &[f64]) {
    println!("{title}");
    println!("{:<24} {:>14} {:>14}", "coordinate", "RMS", "max |diff|");
    for c in 0..rms.len() {
        println!(
            "{:<24} {:>14.3e} {:>14.3e}",
            id_label(model, c),
            rms[c],
            max[c]
        );
    }
}

fn max_per_coordinate(ours: &[Vec<f64>], theirs: &[Vec<f64>]) -> Vec<f64> {
    let n = ours[0].len();
    (0..n)
        .map(|c| {
            ours.iter()
                .zip(theirs)
                .map(|(a, b)| (a[c] - b[c]).abs())
                .fold(0.0, f64::max)
        })
        .collect()
}

/// Coordinates whose generalised force depends on the motion of a body
/// below a joint that turns about two or more axes by non-linear functions of
/// one coordinate (in this model knee_l, whose adduction and rotation are
/// splines of knee_flex_l), and the joint's coupled coordinate itself.
fn coupled_rotation_coordinates(model: &Model) -> (Vec<bool>, Vec<usize>) {
    let mut couplers = Vec::new();
    let mut subtree = vec![false; model.bodies.len()];
    for (ji, j) in model.joints.iter().enumerate() {
        if let JointKind::Custom { axes } = &j.kind {
            let curved: Vec<usize> = axes[..3]
                .iter()
                .filter(|a| {
                    !matches!(
                        a.function,
                        Function::Linear { .. } | Function::Constant { .. }
                    )
                })
                .filter_map(|a| a.coord_id)
                .collect();
            if curved.len() >= 2 {
                couplers.push(ji);
                subtree[j.child_frame.body_id] = true;
            }
        }
    }
    // Joints are sorted parent first: one pass marks every descendant.
    for j in &model.joints {
        if subtree[j.parent_frame.body_id] {
            subtree[j.child_frame.body_id] = true;
        }
    }
    let q = model.default_coordinates();
    let mut poses = genu_kinematics::Poses::new(model);
    genu_kinematics::forward_kinematics(model, &q, &mut poses);
    let mut affected = vec![false; model.coordinates.len()];
    for b in (0..model.bodies.len()).filter(|&b| subtree[b]) {
        let p = poses.body[b] * Point3::from(model.bodies[b].mass_center);
        let jac = genu_kinematics::frame_jacobian(model, &q, &poses, b, &p);
        for c in 0..model.coordinates.len() {
            if jac.column(c).norm() > 0.0 {
                affected[c] = true;
            }
        }
    }
    (affected, couplers)
}

/// genu on exactly the q, u, udot and loads OpenSim used.
///
/// Every coordinate agrees to round-off except those that the left knee's
/// motion reaches. There OpenSim is the one that is off: its knee_l is a
/// CustomJoint whose second and third rotations are SimmSplines of
/// knee_flex_l, and Simbody's angular acceleration of tibia_l is not the time
/// derivative of its own angular velocity. Checked with OpenSim 4.6 at
/// knee_flex_l = 0.6 rad, rate 6 rad/s, every other coordinate at its default
/// and at rest: SimbodyMatterSubsystem::calcBodyAccelerationFromUDot(udot = 0)
/// gives alpha_z = -0.1731 rad/s^2 for tibia_l, while central differences of
/// tibia_l's getVelocityInGround (h = 1e-6 s) give +0.00668, which is genu's
/// value (the origin accelerations agree to all digits). The error is
/// quadratic in knee_flex_l's rate, so it vanishes where that rate does: the
/// test checks that too. tests/motion_fd.rs checks genu's accelerations
/// against differences of its Jacobian velocities for every body.
#[test]
fn identical_kinematics_agree_with_opensim_to_solver_precision() {
    let m = model();
    let q = per_frame(&m, "overground_17_id_q.csv");
    let u = per_frame(&m, "overground_17_id_u.csv");
    let a = per_frame(&m, "overground_17_id_udot.csv");
    let loads = fixture_loads(&m);
    let (h, rows) = csv(&fixture("overground_17_id_full_precision.csv"));
    let theirs = reference(&m, &h, &rows);
    assert_eq!(q.len(), 515);
    assert_eq!(loads.len(), q.len());
    let mut id = InverseDynamics::new(&m);
    let ours: Vec<Vec<f64>> = (0..q.len())
        .map(|f| {
            id.solve(&m, &q[f], &u[f], &a[f], &loads[f])
                .expect("solve")
                .to_vec()
        })
        .collect();
    let rms = rms_per_coordinate(&ours, &theirs);
    let max = max_per_coordinate(&ours, &theirs);
    print_table(
        &m,
        "genu vs OpenSim InverseDynamicsSolver, OpenSim's own q, u, udot and loads (N m, N):",
        &rms,
        &max,
    );
    let (affected, couplers) = coupled_rotation_coordinates(&m);
    let names: Vec<&str> = couplers
        .iter()
        .map(|&j| m.joints[j].name.as_str())
        .collect();
    assert_eq!(
        names,
        ["knee_l"],
        "the joints with coupled spline rotations"
    );
    let worst_clean = (0..m.coordinates.len())
        .filter(|&c| !affected[c])
        .map(|c| max[c])
        .fold(0.0, f64::max);
    let worst_coupled = (0..m.coordinates.len())
        .filter(|&c| affected[c])
        .map(|c| max[c])
        .fold(0.0, f64::max);
    let n_clean = affected.iter().filter(|a| !**a).count();
    println!("worst |diff| over the {n_clean} coordinates the left knee does not reach: {worst_clean:.3e}");
    println!("worst |diff| over the {} coordinates it reaches (OpenSim's coupled-rotation acceleration): {worst_coupled:.3e}", m.coordinates.len() - n_clean);
    // OpenSim's fixture script found its tool and its solver on these
    // kinematics 5e-9 apart; the rest is floating-point summation order.
    assert!(n_clean >= 30, "most coordinates are outside the left leg");
    assert!(worst_clean < 1e-6, "worst difference {worst_clean:e}");
    // Where knee_flex_l is nearly at rest the coupled-rotation error (~ rate^2) is gone too.
    let kl = m.coordinate("knee_flex_l").expect("knee_flex_l");
    let slow: Vec<usize> = (0..q.len()).filter(|&f| u[f][kl].abs() < 0.1).collect();
    assert!(slow.len() >= 3, "frames with the left knee at rest");
    let worst_slow = slow
        .iter()
        .flat_map(|&f| {
            (0..m.coordinates.len())
                .filter(|&c| affected[c])
                .map(move |c| (f, c))
        })
        .map(|(f, c)| (ours[f][c] - theirs[f][c]).abs())
        .fold(0.0, f64::max);
    println!("worst |diff| of those at the {} frames where |knee_flex_l rate| < 0.1 rad/s: {worst_slow:.3e}", slow.len());
    assert!(
        worst_slow < 1e-3,
        "left-leg difference where the left knee rests: {worst_slow:e}"
    );
    assert!(
        worst_coupled > 100.0 * worst_slow,
        "the left-leg difference grows with the knee rate"
    );
}

/// OpenSim's filtered coordinates differentiated by genu's central
/// differences: isolates the differentiation from the filter.
#[test]
fn central_differences_of_opensim_filtered_coordinates() {
    let m = model();
    let q = per_frame(&m, "overground_17_id_q.csv");
    let (h, rows) = csv(&fixture("overground_17_id_q.csv"));
    let mut table = genu_io::opensim::Table::new("q", h[1..].to_vec(), Some(false));
    table.time = rows.iter().map(|r| r[0]).collect();
    table.rows = rows.iter().map(|r| r[1..].to_vec()).collect();
    let kin = kinematics_from_table(
        &m,
        &table,
        Path::new("overground_17_id_q.csv"),
        Smoothing::None,
    )
    .expect("kinematics");
    assert_eq!(kin.q, q);
    let loads = fixture_loads(&m);
    let (h, rows) = csv(&fixture("overground_17_id_full_precision.csv"));
    let theirs = reference(&m, &h, &rows);
    let mut id = InverseDynamics::new(&m);
    let ours: Vec<Vec<f64>> = (0..q.len())
        .map(|f| {
            id.solve(&m, &kin.q[f], &kin.qd[f], &kin.qdd[f], &loads[f])
                .expect("solve")
                .to_vec()
        })
        .collect();
    let rms = rms_per_coordinate(&ours, &theirs);
    let max = max_per_coordinate(&ours, &theirs);
    print_table(
        &m,
        "genu central differences of OpenSim's filtered q vs OpenSim (N m, N):",
        &rms,
        &max,
    );
    let root = root_joint(&m).expect("root");
    let worst = (0..m.coordinates.len())
        .filter(|&c| {
            m.coordinates[c].motion == MotionType::Rotational && !root.coordinates.contains(&c)
        })
        .map(|c| (rms[c], id_label(&m, c)))
        .fold((0.0, String::new()), |a, b| if b.0 > a.0 { b } else { a });
    println!("worst joint-moment RMS: {:.3} N m ({})", worst.0, worst.1);
    assert!(worst.0 < 1.0, "{} {:.3}", worst.1, worst.0);
}

/// genu's whole path from OpenSim's IK file and the trial's ExternalLoads:
/// smoothing, differentiation, loads, inverse dynamics. Returns the RMS per
/// coordinate against the tool's output and the worst (RMS, label) of the
/// right leg's and of all joint moments (every rotational coordinate but
/// the pelvis).
fn own_pipeline(smoothing: Smoothing, title: &str) -> (Vec<f64>, (f64, String), (f64, String)) {
    let m = model();
    let mot = project("tests/fixtures/opensim/ik/overground_17_ik.mot");
    let table = genu_io::opensim::read_sto(&mot).expect("ik mot");
    let kin = kinematics_from_table(&m, &table, &mot, smoothing).expect("kinematics");
    assert!(
        kin.missing.is_empty(),
        "the IK file holds every coordinate: {:?}",
        kin.missing
    );
    let xml = project("trials/lenhart2015_walk/overground_17_ext_loads.xml");
    let (ext, plates) = genu_io::opensim::read_external_loads_with_data(&xml).expect("loads");
    let bound = bind_loads(&m, &ext, plates, &xml).expect("bind");
    let loads = loads_at(&bound, &kin.times);
    let sto = genu_io::opensim::read_sto(fixture("overground_17_id.sto")).expect("id sto");
    let rows: Vec<Vec<f64>> = sto
        .rows
        .iter()
        .map(|r| std::iter::once(0.0).chain(r.iter().copied()).collect())
        .collect();
    let header: Vec<String> = std::iter::once("time".to_string())
        .chain(sto.labels.iter().cloned())
        .collect();
    let theirs = reference(&m, &header, &rows);
    assert_eq!(sto.time.len(), kin.times.len());
    let root = root_joint(&m).expect("root");
    assert_eq!(m.bodies[root.body].name, "pelvis");
    let mut id = InverseDynamics::new(&m);
    let mut ours = Vec::new();
    let mut worst_residual_force: f64 = 0.0;
    let mut worst_balance: f64 = 0.0;
    for f in 0..kin.times.len() {
        let tau = id
            .solve(&m, &kin.q[f], &kin.qd[f], &kin.qdd[f], &loads[f])
            .expect("solve")
            .to_vec();
        let res = residuals(&m, &root, &kin.q[f], &id.poses, &tau).expect("residuals");
        worst_residual_force = worst_residual_force.max(res.force.norm());
        // Internal joint forces cancel: the residual wrench is the whole
        // body's rate of momentum minus gravity and the ground reactions.
        let (mut force, mut moment) = (Vector3::zeros(), Vector3::zeros());
        let g = Vector3::from(m.gravity);
        for (b, body) in m.bodies.iter().enumerate().skip(1) {
            let x = &id.poses.body[b];
            let origin = Point3::from(x.translation.vector);
            let com = x * Point3::from(body.mass_center);
            let mo = &id.motions[b];
            let rot = x.rotation.to_rotation_matrix();
            let inertia = rot.matrix() * body.inertia_matrix() * rot.matrix().transpose();
            let w = mo.angular_velocity;
            let fb = body.mass * (mo.point_acceleration(&origin, &com) - g);
            force += fb;
            moment += inertia * mo.angular_acceleration
                + w.cross(&(inertia * w))
                + (com - res.point).cross(&fb);
        }
        for l in &loads[f] {
            force -= l.force;
            moment -= l.torque + (l.point - res.point).cross(&l.force);
        }
        worst_balance = worst_balance
            .max((force - res.force).norm())
            .max((moment - res.moment).norm());
        ours.push(tau);
    }
    let rms = rms_per_coordinate(&ours, &theirs);
    let max = max_per_coordinate(&ours, &theirs);
    print_table(&m, title, &rms, &max);
    println!("largest pelvis residual force: {worst_residual_force:.1} N; residual wrench vs whole-body momentum balance: {worst_balance:.2e}");
    assert!(
        worst_balance < 1e-8,
        "residuals against Newton-Euler of the whole body: {worst_balance:e}"
    );
    let root = root_joint(&m).expect("root");
    let worst_of = |keep: &dyn Fn(usize) -> bool| {
        let mut w = (0.0, String::new());
        for c in (0..m.coordinates.len())
            .filter(|&c| keep(c) && m.coordinates[c].motion == MotionType::Rotational)
        {
            if rms[c] > w.0 {
                w = (rms[c], id_label(&m, c));
            }
        }
        w
    };
    let right_leg = |c: usize| {
        m.coordinates[c].name.ends_with("_r")
            && !m.coordinates[c].name.starts_with("arm")
            && !["elbow_flex_r", "pro_sup_r", "wrist_flex_r"]
                .contains(&m.coordinates[c].name.as_str())
    };
    let joints = |c: usize| !root.coordinates.contains(&c);
    let right = worst_of(&right_leg);
    let all = worst_of(&joints);
    println!(
        "worst right-leg joint-moment RMS: {:.3} N m ({})",
        right.0, right.1
    );
    println!(
        "worst joint-moment RMS of any joint: {:.3} N m ({})",
        all.0, all.1
    );
    (rms, right, all)
}

/// genu-io's 4th-order zero-lag Butterworth at 6 Hz (the pipeline's
/// smoothing) against the tool.
#[test]
fn own_filtering_agrees_with_the_inverse_dynamics_tool() {
    let (_, right, all) = own_pipeline(Smoothing::Butterworth { cutoff_hz: DEFAULT_CUTOFF_HZ }, &format!("genu ({DEFAULT_CUTOFF_HZ} Hz genu-io Butterworth, central differences) vs OpenSim InverseDynamicsTool (N m, N):"));
    // The right leg is the one the pipeline studies. Elsewhere genu-io's
    // 4th-order Butterworth differs from OpenSim's 3rd-order filter run both
    // ways by more (left hip about 1.5 N m RMS); with OpenSim's filter
    // (next test) every joint is within 1 N m, so the filter, not the
    // dynamics, makes the difference.
    assert!(
        right.0 < 1.0,
        "right-leg joint moments within 1 N m RMS: {} has {:.3}",
        right.1,
        right.0
    );
    assert!(all.0 < 2.0, "{} {:.3}", all.1, all.0);
}

/// OpenSim's smoothing recipe (padding, 3rd-order Butterworth both ways) at
/// 6 Hz: the coordinates are OpenSim's to round-off, and every joint moment
/// agrees with the tool within 1 N m RMS (the rest is central differences
/// against quintic-spline derivatives, worst at the record's ends).
#[test]
fn opensim_smoothing_agrees_with_the_inverse_dynamics_tool_at_every_joint() {
    let m = model();
    let mot = project("tests/fixtures/opensim/ik/overground_17_ik.mot");
    let table = genu_io::opensim::read_sto(&mot).expect("ik mot");
    let kin = kinematics_from_table(
        &m,
        &table,
        &mot,
        Smoothing::OpenSim {
            cutoff_hz: DEFAULT_CUTOFF_HZ,
        },
    )
    .expect("kinematics");
    let q = per_frame(&m, "overground_17_id_q.csv");
    let worst_q = kin
        .q
        .iter()
        .zip(&q)
        .flat_map(|(a, b)| a.iter().zip(b).map(|(x, y)| (x - y).abs()))
        .fold(0.0, f64::max);
    println!("OpenSim smoothing: largest coordinate difference from OpenSim's filtered q {worst_q:.2e} (rad or m)");
    assert!(worst_q < 1e-9, "{worst_q:e}");
    let (_, right, all) = own_pipeline(Smoothing::OpenSim { cutoff_hz: DEFAULT_CUTOFF_HZ }, &format!("genu ({DEFAULT_CUTOFF_HZ} Hz OpenSim smoothing, central differences) vs OpenSim InverseDynamicsTool (N m, N):"));
    assert!(
        right.0 < 1.0 && all.0 < 1.0,
        "joint moments within 1 N m RMS: {} has {:.3}",
        all.1,
        all.0
    );
}
