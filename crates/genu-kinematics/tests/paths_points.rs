//! Conditional and moving path points and wrap ranges (the Lenhart model
//! has none): a hamstring path given a conditional and a moving point and a
//! cylinder wrapping only its last segment, checked for the current path and
//! against central differences of its length.

use std::path::Path;

use genu_kinematics::path::{ModelPaths, Origin};
use genu_kinematics::{forward_kinematics, Poses};
use genu_model::{
    BodyFrame, Function, Model, Offset, PathPoint, PathPointKind, PathWrap, WrapObject, WrapShape,
};
use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};

fn lenhart() -> Model {
    genu_model::format::load(
        &Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models/lenhart2015"),
    )
    .unwrap()
}

/// bflh_r with points: pelvis origin, conditional (femur, knee flexion in
/// [0.6, 1.4] rad), moving (femur, x and z functions of knee flexion),
/// tibia insertion; optionally a cylinder over range `range`.
fn modified(range: Option<[i32; 2]>) -> (Model, usize) {
    let mut m = lenhart();
    let knee = m.coordinate("knee_flex_r").unwrap();
    let femur = m.body("femur_r").unwrap();
    let k = m.index.muscles["bflh_r"];
    let spline = Function::simm_spline(
        vec![0.0, 0.5, 1.0, 1.5, 2.0],
        vec![-0.02, -0.03, -0.035, -0.033, -0.028],
    )
    .unwrap();
    let moving = PathPoint {
        body: "femur_r".into(),
        location: [-0.03, -0.36, 0.03],
        kind: PathPointKind::Moving {
            x: Some(("knee_flex_r".into(), spline)),
            y: None,
            z: Some((
                "knee_flex_r".into(),
                Function::Linear {
                    slope: 0.004,
                    intercept: 0.03,
                },
            )),
            coord_ids: [Some(knee), None, Some(knee)],
        },
        body_id: femur,
    };
    let cond = PathPoint {
        body: "femur_r".into(),
        location: [-0.02, -0.2, 0.035],
        kind: PathPointKind::Conditional {
            coordinate: "knee_flex_r".into(),
            range: [0.6, 1.4],
            coord_id: knee,
        },
        body_id: femur,
    };
    let path = &mut m.muscles[k].path;
    path.points.insert(1, cond);
    path.points.insert(2, moving);
    if let Some(range) = range {
        // A cylinder across the moving point -> insertion segment at 1 rad of
        // knee flexion, its axis across the segment, passing 3 mm beside it.
        let mut q = m.default_coordinates();
        q[knee] = 1.0;
        let mut poses = Poses::new(&m);
        forward_kinematics(&m, &q, &mut poses);
        let pts = &m.muscles[k].path.points;
        let a = Point3::new(-0.035, -0.36, 0.034);
        let b_ground = poses.point(pts[3].body_id, &Point3::from(pts[3].location));
        let b = poses.body[femur].inverse() * b_ground;
        let d = (b - a).normalize();
        let axis = d.cross(&Vector3::x()).normalize();
        let side = axis.cross(&d);
        let centre = a + 0.5 * (b - a) + 0.003 * side;
        let rot = UnitQuaternion::rotation_between(&Vector3::z(), &axis).unwrap();
        let offset = Offset::from_isometry(&Isometry3::from_parts(
            Translation3::from(centre.coords),
            rot,
        ));
        m.wrap_objects.push(WrapObject {
            name: "test_cylinder".into(),
            frame: BodyFrame {
                body: "femur_r".into(),
                offset,
                body_id: femur,
            },
            shape: WrapShape::Cylinder {
                radius: 0.008,
                length: 0.1,
            },
            quadrant: "all".into(),
            active: true,
        });
        let id = m.wrap_objects.len() - 1;
        m.muscles[k].path.wraps.push(PathWrap {
            wrap_object: "test_cylinder".into(),
            method: "hybrid".into(),
            range: Some(range),
            wrap_id: id,
        });
    }
    (m, k)
}

fn at(m: &Model, knee: f64) -> (Vec<f64>, Poses) {
    let mut q = m.default_coordinates();
    q[m.coordinate("knee_flex_r").unwrap()] = knee;
    q[m.coordinate("hip_flex_r").unwrap()] = 0.5;
    let mut poses = Poses::new(m);
    forward_kinematics(m, &q, &mut poses);
    (q, poses)
}

#[test]
fn conditional_point_follows_its_range_and_moving_point_its_functions() {
    let (m, k) = modified(None);
    let mut paths = ModelPaths::new(&m).unwrap();
    for (knee, n) in [(0.3, 3), (1.0, 4), (1.6, 3)] {
        let (q, poses) = at(&m, knee);
        paths.evaluate(&m, &q, &poses, false);
        let cur = paths.evaluators[k].current_points();
        assert_eq!(cur.len(), n, "knee {knee}");
        let mv = cur.iter().find(|p| p.origin == Origin::Point(2)).unwrap();
        assert!((mv.local.z - (0.03 + 0.004 * knee)).abs() < 1e-15);
        assert_eq!(mv.local.y, -0.36);
    }
}

fn fd_check(m: &Model, k: usize, knee: f64) -> f64 {
    let mut paths = ModelPaths::new(m).unwrap();
    let (q, poses) = at(m, knee);
    paths.evaluate(m, &q, &poses, true);
    let mut worst = 0.0f64;
    let h = 1e-6;
    let mut probe = ModelPaths::new(m).unwrap();
    for c in 0..m.coordinates.len() {
        let mut l = [0.0; 2];
        for (j, sgn) in [1.0, -1.0].into_iter().enumerate() {
            let mut qq = q.clone();
            qq[c] += sgn * h;
            let mut pp = Poses::new(m);
            forward_kinematics(m, &qq, &mut pp);
            probe.evaluate(m, &qq, &pp, false);
            l[j] = probe.lengths[k];
        }
        let fd = -(l[0] - l[1]) / (2.0 * h);
        let ma = paths.moment_arm(k, c);
        worst = worst.max((ma - fd).abs() / ma.abs().max(1e-3));
    }
    worst
}

#[test]
fn moment_arms_with_moving_and_conditional_points_match_differences() {
    let (m, k) = modified(None);
    for knee in [0.3, 1.0] {
        let w = fd_check(&m, k, knee);
        assert!(w < 1e-6, "knee {knee}: relative difference {w}");
    }
}

#[test]
fn wrap_range_limits_the_segments_tried() {
    // Over points 3..4 the cylinder is crossed and must wrap; over 1..2 it
    // is out of reach.
    for (range, wraps) in [([3, 4], true), ([1, 2], false), ([-1, -1], true)] {
        let (m, k) = modified(Some(range));
        let mut paths = ModelPaths::new(&m).unwrap();
        let (q, poses) = at(&m, 1.0);
        paths.evaluate(&m, &q, &poses, true);
        let ev = &paths.evaluators[k];
        assert_eq!(ev.wrap_states()[0].active, wraps, "range {range:?}");
        if wraps {
            let cur = ev.current_points();
            let i = cur
                .iter()
                .position(|p| matches!(p.origin, Origin::Wrap { second: false, .. }))
                .unwrap();
            assert_eq!(
                cur[i - 1].origin,
                Origin::Point(2),
                "wrap inserted after the moving point"
            );
            let w = fd_check(&m, k, 1.0);
            assert!(w < 1e-6, "range {range:?}: relative difference {w}");
        }
    }
}
