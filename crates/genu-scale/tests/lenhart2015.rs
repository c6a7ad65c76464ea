//! The published scaling chain of the Lenhart 2015 model (OpenSim-JAM's
//! scale_generic_model): genu scales the unscaled model with OpenSim's own
//! settings and standing trial and must land on what OpenSim's ScaleTool
//! wrote. Expected values: tests/fixtures/scale/lenhart2015_scaled_expected.json
//! (scripts/scale_fixtures.py, read from the OpenSim files without genu).

use std::path::{Path, PathBuf};

use genu_model::{Function, JointKind, Model, WrapShape};
use genu_scale::place::{static_frame, StaticFrame};
use genu_scale::{
    compute_factors, place_markers, read_marker_set, scale_model, with_markers, Factors,
    InertiaRule, Scaled, Settings,
};
use nalgebra::{Matrix3, Vector3};
use serde_json::Value;

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn expected() -> Value {
    let p = root().join("tests/fixtures/scale/lenhart2015_scaled_expected.json");
    serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap()
}

fn v3(v: &Value) -> [f64; 3] {
    let a = v.as_array().unwrap();
    [0, 1, 2].map(|k| a[k].as_f64().unwrap())
}

fn dist(a: [f64; 3], b: [f64; 3]) -> f64 {
    (0..3).map(|k| (a[k] - b[k]).powi(2)).sum::<f64>().sqrt()
}

struct Chain {
    unscaled: Model,
    settings: Settings,
    trial: genu_io::MarkerData,
    factors: Factors,
    scaled: Scaled,
}

fn chain() -> Chain {
    let osim = root().join("models/lenhart2015/opensim");
    let imported = genu_model::osim::import(&osim.join("lenhart2015_unscaled.osim")).unwrap();
    let mut settings = Settings::load(&osim.join("scale_settings.xml")).unwrap();
    // OpenSim-JAM's ScaleTool (OpenSim 4.0-4.1) left the moments of inertia
    // of the pelvis and torso, scaled by unequal factors, as they were.
    settings.nonuniform_inertia = InertiaRule::Unchanged;
    let markers = read_marker_set(settings.marker_set.as_ref().unwrap()).unwrap();
    let unscaled = with_markers(&imported.model, markers).unwrap();
    let trial =
        genu_io::read_markers(root().join("tests/fixtures/scale/static1_0.95-1.15s.trc")).unwrap();
    let factors = compute_factors(&unscaled, &settings, &trial, "static1").unwrap();
    let scaled = scale_model(&unscaled, &factors.bodies, &settings.options(62.0)).unwrap();
    Chain {
        unscaled,
        settings,
        trial,
        factors,
        scaled,
    }
}

/// Acceptance 1: the factors of scale_factors.xml, at the full precision the
/// scaled model carries them.
#[test]
fn factors_are_opensims() {
    let c = chain();
    let e = expected();
    let mut worst = (0.0, String::new());
    for (body, f) in e["factors"].as_object().unwrap() {
        let want = v3(f);
        let got = c.factors.of(&c.unscaled, body).expect(body);
        for k in 0..3 {
            let rel = (got[k] - want[k]).abs() / want[k];
            if rel > worst.0 {
                worst = (rel, format!("{body} axis {k}: {} vs {}", got[k], want[k]));
            }
        }
    }
    println!(
        "worst factor difference (relative): {:.2e} ({})",
        worst.0, worst.1
    );
    assert!(worst.0 < 1e-6, "{}", worst.1);
}

/// The rounding of a number the ScaleTool printed with 6 significant digits
/// ("0.0621844": 5e-8); 0 for one printed in full.
fn half_unit(text: &str) -> f64 {
    let digits = text.trim().split(['e', 'E']).next().unwrap();
    let significant = digits.trim_start_matches(['-', '0', '.']).replace('.', "");
    let v: f64 = text.trim().parse().unwrap();
    if significant.len() > 6 || v == 0.0 {
        return 0.0;
    }
    0.5 * 10f64.powi(v.abs().log10().floor() as i32 - 5)
}

/// Acceptance 2: the scaled model matches lenhart2015_scaled_no_marker_movement.osim.
#[test]
fn scaled_model_is_opensims() {
    let c = chain();
    let m = &c.scaled.model;
    let e = &expected()["scaled"];

    // Bodies: mass and inertia relative, mass centre in metres.
    let (mut mass, mut inertia, mut com) = (0.0f64, 0.0f64, 0.0f64);
    for (name, b) in e["bodies"].as_object().unwrap() {
        let body = &m.bodies[m.body(name).expect(name)];
        let want_mass = b["mass"].as_f64().unwrap();
        mass = mass.max((body.mass - want_mass).abs() / want_mass);
        com = com.max(dist(body.mass_center, v3(&b["mass_center"])));
        let want: Vec<f64> = b["inertia"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_f64().unwrap())
            .collect();
        let scale = want.iter().fold(0.0f64, |a, v| a.max(v.abs()));
        for (got, want) in body.inertia.iter().zip(&want) {
            inertia = inertia.max((got - want).abs() / scale);
        }
    }
    println!("bodies: mass {mass:.2e}, inertia {inertia:.2e} relative; mass centre {com:.2e} m");
    assert!(mass < 1e-9 && inertia < 1e-9 && com < 1e-9);

    // Joint frames and the scale of each translational transform axis.
    let (mut frames, mut axes) = (0.0f64, 0.0f64);
    for (name, j) in e["joints"].as_object().unwrap() {
        let joint = &m.joints[m.index.joints[name]];
        for (side, frame) in [
            ("parent", &joint.parent_frame),
            ("child", &joint.child_frame),
        ] {
            assert_eq!(
                frame.body,
                j[side]["body"].as_str().unwrap(),
                "{name} {side}"
            );
            frames = frames.max(dist(frame.offset.translation, v3(&j[side]["translation"])));
            assert!(dist(frame.offset.orientation, v3(&j[side]["orientation"])) < 1e-12);
        }
        if let (JointKind::Custom { axes: ax }, Some(want)) =
            (&joint.kind, e["transform_scales"].get(name))
        {
            for k in 0..3 {
                let got = match &ax[3 + k].function {
                    Function::Multiplier { scale, .. } => *scale,
                    _ => 1.0,
                };
                axes = axes.max((got - want[k].as_f64().unwrap()).abs());
            }
        }
    }
    println!("joint frames {frames:.2e} m; transform axis scales {axes:.2e}");
    assert!(frames < 1e-9 && axes < 1e-12);

    // Wrap objects: translations; dimensions within 1e-9 m or the rounding
    // of the digits the ScaleTool printed (6 significant for some).
    let (mut wt, mut wd, mut printed) = (0.0f64, 0.0f64, 0.0f64);
    for (name, w) in e["wraps"].as_object().unwrap() {
        let wrap = &m.wrap_objects[m.index.wrap_objects[name]];
        assert_eq!(wrap.frame.body, w["body"].as_str().unwrap());
        wt = wt.max(dist(wrap.frame.offset.translation, v3(&w["translation"])));
        let got: Vec<(f64, &str)> = match &wrap.shape {
            WrapShape::Ellipsoid { dimensions } => {
                dimensions.iter().map(|d| (*d, "dimensions")).collect()
            }
            WrapShape::Cylinder { radius, length } => {
                vec![(*radius, "radius"), (*length, "length")]
            }
            WrapShape::Sphere { radius } => vec![(*radius, "radius")],
            WrapShape::Torus {
                inner_radius,
                outer_radius,
            } => vec![
                (*inner_radius, "inner_radius"),
                (*outer_radius, "outer_radius"),
            ],
        };
        let mut idx = std::collections::HashMap::new();
        for (value, key) in got {
            let k = idx.entry(key).or_insert(0usize);
            let want = w[key][*k].as_f64().unwrap();
            let text = w[format!("{key}_text")]
                .as_str()
                .unwrap()
                .split_whitespace()
                .nth(*k)
                .unwrap()
                .to_string();
            *k += 1;
            let tol = half_unit(&text).max(1e-9);
            printed = printed.max(half_unit(&text));
            let d = (value - want).abs();
            assert!(
                d <= tol * (1.0 + 1e-9),
                "wrap {name} {key}: {value} vs {text}"
            );
            wd = wd.max(d / tol);
        }
    }
    println!("wrap objects: translations {wt:.2e} m; dimensions within {wd:.2} of their tolerance (printed rounding up to {printed:.1e} m)");
    assert!(wt < 1e-9);

    // Path points of every muscle and ligament.
    let mut pp = 0.0f64;
    let mut n = 0;
    for (owner, pts) in e["paths"].as_object().unwrap() {
        let path = match m.index.muscles.get(owner) {
            Some(&k) => &m.muscles[k].path,
            None => &m.ligaments[m.index.ligaments[owner]].path,
        };
        let pts = pts.as_array().unwrap();
        assert_eq!(path.points.len(), pts.len(), "{owner}");
        for (p, q) in path.points.iter().zip(pts) {
            assert_eq!(p.body, q["body"].as_str().unwrap());
            pp = pp.max(dist(p.location, v3(&q["location"])));
            n += 1;
        }
    }
    println!("{n} path points: {pp:.2e} m");
    assert!(pp < 1e-9);

    // Contact meshes: on the unscaled knee bodies, nothing to scale.
    for cm in &m.contact_meshes {
        let before = &c.unscaled.contact_meshes[c
            .unscaled
            .contact_meshes
            .iter()
            .position(|x| x.name == cm.name)
            .unwrap()];
        assert_eq!(cm.frame, before.frame, "{}", cm.name);
    }
    assert!(
        c.scaled.mesh_scales.is_empty(),
        "{:?}",
        c.scaled.mesh_scales
    );

    // Muscle and ligament lengths.
    let (mut lm, mut ll, mut worst) = (0.0f64, 0.0f64, String::new());
    for (name, mu) in e["muscles"].as_object().unwrap() {
        let got = &m.muscles[m.index.muscles[name]];
        for (g, key) in [
            (got.optimal_fiber_length, "optimal_fiber_length"),
            (got.tendon_slack_length, "tendon_slack_length"),
        ] {
            let d = (g - mu[key].as_f64().unwrap()).abs();
            if d > lm {
                lm = d;
                worst = format!("{name} {key}");
            }
        }
    }
    for (name, l) in e["ligaments"].as_object().unwrap() {
        let got = &m.ligaments[m.index.ligaments[name]];
        ll = ll.max((got.slack_length - l.as_f64().unwrap()).abs());
    }
    println!("muscle lengths {lm:.2e} m ({worst}); ligament slack lengths {ll:.2e} m");
    assert!(lm < 1e-7 && ll < 1e-7);

    // Markers, scaled with their bodies.
    let mut mk = 0.0f64;
    for (name, w) in e["markers"].as_object().unwrap() {
        let got = &m.markers[m.index.markers[name]];
        assert_eq!(got.body, w["body"].as_str().unwrap());
        mk = mk.max(dist(got.location, v3(&w["location"])));
    }
    println!("markers {mk:.2e} m");
    assert!(mk < 1e-9);
}

fn placed_difference(e: &Value, model: &Model) -> Vec<(f64, String)> {
    let mut rows: Vec<(f64, String)> = e["placed_markers"]
        .as_object()
        .unwrap()
        .iter()
        .filter_map(|(name, w)| {
            let k = model.index.markers.get(name)?;
            Some((
                dist(model.markers[*k].location, v3(&w["location"])),
                name.clone(),
            ))
        })
        .collect();
    rows.sort_by(|a, b| b.0.total_cmp(&a.0));
    rows
}

/// Weighted squared marker error of the static fit at pose `q`.
fn cost(model: &Model, frame: &StaticFrame, settings: &Settings, q: &[f64]) -> f64 {
    let mut poses = genu_kinematics::Poses::new(model);
    genu_kinematics::forward_kinematics(model, q, &mut poses);
    frame
        .markers
        .iter()
        .zip(&frame.positions)
        .filter_map(|(m, p)| {
            let w = settings
                .placement
                .weights
                .get(&m.name)
                .copied()
                .unwrap_or(1.0);
            let x = poses.point(m.body_id, &genu_model::point(m.location));
            p.map(|p| w * (x.coords - p).norm_squared())
        })
        .sum()
}

/// The rigid transform taking points `a` onto `b` in the least-squares sense
/// (Kabsch): its rotation angle (rad), translation (m) and largest residual (m).
fn rigid_fit(a: &[Vector3<f64>], b: &[Vector3<f64>]) -> (f64, f64, f64) {
    let n = a.len() as f64;
    let ca = a.iter().sum::<Vector3<f64>>() / n;
    let cb = b.iter().sum::<Vector3<f64>>() / n;
    let mut h = Matrix3::zeros();
    for (x, y) in a.iter().zip(b) {
        h += (x - ca) * (y - cb).transpose();
    }
    let svd = h.svd(true, true);
    let (u, vt) = (svd.u.unwrap(), svd.v_t.unwrap());
    let mut d = Matrix3::identity();
    if (vt.transpose() * u.transpose()).determinant() < 0.0 {
        d[(2, 2)] = -1.0;
    }
    let r = vt.transpose() * d * u.transpose();
    let t = cb - r * ca;
    let residual = a
        .iter()
        .zip(b)
        .map(|(x, y)| (r * x + t - y).norm())
        .fold(0.0, f64::max);
    let angle = ((r.trace() - 1.0) / 2.0).clamp(-1.0, 1.0).acos();
    (angle, t.norm(), residual)
}

/// Acceptance 3: marker placement on the scaled model against the markers of
/// lenhart2015.osim, the model the published chain ends with.
///
/// OpenSim's markers are the trial's mean over 1-1.1 s expressed in each body
/// at OpenSim's fitted pose, genu's the same at genu's: per body the two sets
/// differ by one rigid motion, the difference of the two static poses, and by
/// nothing else (checked on every body with three or more moved markers).
/// The poses differ because OpenSim's optimiser stopped in the flat valley of
/// the arms' rotations, which the arm markers barely see (genu's pose has the
/// lower cost), which moves the trunk and pelvis a little too. (The static
/// pose OpenSim wrote, static1.mot, is not the one its markers were placed
/// at: moving the markers at it misses them by 1.5-70 mm; its cost is
/// compared all the same.)
#[test]
fn placed_markers_are_opensims() {
    let c = chain();
    let m = &c.scaled.model;
    let e = expected();
    let range = c.settings.placement.time_range.or(c.settings.time_range);
    let frame = static_frame(m, &c.trial, "static1", range).unwrap();
    let pose =
        genu_io::opensim::read_sto(root().join("tests/fixtures/scale/static1_opensim_pose.mot"))
            .unwrap();
    let q_opensim: Vec<f64> = m
        .coordinates
        .iter()
        .map(|k| {
            pose.column(&format!("/jointset/{}/{}/value", k.joint, k.name))
                .unwrap()[0]
        })
        .collect();

    let p = place_markers(m, &c.trial, "static1", &c.settings.placement, range).unwrap();
    let (own, theirs) = (
        cost(m, &frame, &c.settings, &p.q),
        cost(m, &frame, &c.settings, &q_opensim),
    );
    println!(
        "static fit cost (sum of weight x squared error, m^2): genu {own:.5e}, OpenSim's static1.mot {theirs:.5e}; fit rms {:.2} mm",
        p.fit.rms * 1e3
    );
    assert!(own <= theirs, "genu's static fit is worse than OpenSim's");
    let rows = placed_difference(&e, &p.model);
    println!(
        "{} markers: largest difference from OpenSim's {:.2} mm ({})",
        rows.len(),
        rows[0].0 * 1e3,
        rows[0].1
    );
    assert!(rows.len() >= 39);

    // Fixed markers stay; every moved marker sits on the data at genu's pose.
    let mut poses = genu_kinematics::Poses::new(&p.model);
    genu_kinematics::forward_kinematics(&p.model, &p.q, &mut poses);
    let mut worst = 0.0f64;
    for (mk, pos) in frame.markers.iter().zip(&frame.positions) {
        let placed = &p.model.markers[p.model.index.markers[&mk.name]];
        let x = poses.point(placed.body_id, &genu_model::point(placed.location));
        if mk.fixed {
            assert_eq!(placed.location, mk.location, "{} is fixed", mk.name);
            let theirs = v3(&e["placed_markers"][&mk.name]["location"]);
            assert!(dist(placed.location, theirs) < 1e-12, "{}", mk.name);
        } else if let Some(pos) = pos {
            worst = worst.max((x.coords - pos).norm());
        }
    }
    println!(
        "{} markers moved; each within {worst:.1e} m of the data at the fitted pose",
        p.moved.len()
    );
    assert!(worst < 1e-9 && p.moved.len() > 20);

    // Per body, genu's and OpenSim's moved markers differ by one rigid motion.
    let mut explained = 0;
    for body in &m.bodies {
        let (mut a, mut b) = (Vec::new(), Vec::new());
        for mk in p
            .model
            .markers
            .iter()
            .filter(|k| k.body == body.name && !k.fixed)
        {
            a.push(Vector3::from(mk.location));
            b.push(Vector3::from(
                v3(&e["placed_markers"][&mk.name]["location"]),
            ));
        }
        if a.len() >= 3 {
            let (angle, shift, residual) = rigid_fit(&a, &b);
            println!(
                "  {:<10} {} markers: poses {:.2} deg and {:.2} mm apart; beyond that {:.1e} mm",
                body.name,
                a.len(),
                angle.to_degrees(),
                shift * 1e3,
                residual * 1e3
            );
            assert!(
                residual < 1e-4,
                "{}: {:.3} mm left",
                body.name,
                residual * 1e3
            );
        } else if !a.is_empty() {
            println!(
                "  {:<10} {} marker(s): any difference is a pose difference",
                body.name,
                a.len()
            );
        }
        explained += a.len();
    }
    assert_eq!(explained, p.moved.len());
}
