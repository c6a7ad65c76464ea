//! Strength curves, fibre kinematics, volumes and spanned coordinates.

use std::path::Path;

use genu_model::Model;
use genu_muscle::strength::{
    active_force_length, force_velocity, passive_force_length, rigid_tendon_fibre,
    ECCENTRIC_PLATEAU, MIN_STRENGTH_FRACTION,
};
use genu_muscle::{spanned_coordinates, strength, volume, StrengthModel};

fn model() -> Model {
    genu_model::format::load(
        &Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models/lenhart2015"),
    )
    .expect("model")
}

#[test]
fn curves_have_their_defining_values() {
    assert_eq!(active_force_length(1.0), 1.0);
    assert!(active_force_length(0.5) < 1.0 && active_force_length(1.5) < 1.0);
    assert_eq!(passive_force_length(1.0), 0.0);
    assert!(
        (passive_force_length(1.6) - 1.0).abs() < 1e-12,
        "one F_max at 60 % strain"
    );
    assert_eq!(force_velocity(0.0), 1.0);
    assert_eq!(force_velocity(-1.0), 0.0);
    assert_eq!(force_velocity(-2.0), 0.0);
    assert!((force_velocity(1e6) - ECCENTRIC_PLATEAU).abs() < 1e-4);
    // Slope continuous at zero velocity.
    let h = 1e-7;
    let left = (force_velocity(0.0) - force_velocity(-h)) / h;
    let right = (force_velocity(h) - force_velocity(0.0)) / h;
    assert!((left - right).abs() < 1e-5 * left, "{left} vs {right}");
    // Monotone in velocity.
    let mut last = 0.0;
    for k in -100..=100 {
        let v = force_velocity(k as f64 / 50.0);
        assert!(v >= last);
        last = v;
    }
}

#[test]
fn fibre_is_optimal_at_the_optimal_muscle_tendon_length() {
    let m = model();
    for mu in &m.muscles {
        let l_mt =
            mu.tendon_slack_length + mu.optimal_fiber_length * mu.pennation_angle_at_optimal.cos();
        let f = rigid_tendon_fibre(mu, l_mt, 0.0);
        assert!((f.norm_length - 1.0).abs() < 1e-12, "{}", mu.name);
        assert!(
            (f.cos_pennation - mu.pennation_angle_at_optimal.cos()).abs() < 1e-12,
            "{}",
            mu.name
        );
        let s = strength(mu, StrengthModel::ForceLengthVelocity, l_mt, 0.0);
        assert!(
            (s.strength - mu.max_isometric_force * mu.pennation_angle_at_optimal.cos()).abs()
                < 1e-9 * mu.max_isometric_force
        );
        // At l~ = 1 up to rounding: no passive force to speak of.
        assert!(
            s.passive.abs() < 1e-9 * mu.max_isometric_force,
            "{}",
            s.passive
        );
        // Fibre velocity is the path velocity projected on the tendon: check by differences.
        let (v, h) = (0.05, 1e-7);
        let d = (rigid_tendon_fibre(mu, l_mt + v * h, 0.0).length
            - rigid_tendon_fibre(mu, l_mt - v * h, 0.0).length)
            / (2.0 * h);
        assert!(
            (rigid_tendon_fibre(mu, l_mt, v).velocity - d).abs() < 1e-7,
            "{}",
            mu.name
        );
        // Shortening at maximum velocity: no strength left but the floor.
        let vmax = mu.max_contraction_velocity * mu.optimal_fiber_length / f.cos_pennation;
        let s = strength(mu, StrengthModel::ForceLengthVelocity, l_mt, -1.01 * vmax);
        assert_eq!(s.strength, MIN_STRENGTH_FRACTION * mu.max_isometric_force);
        assert_eq!(
            strength(mu, StrengthModel::MaxIsometric, l_mt, -vmax).strength,
            mu.max_isometric_force
        );
    }
}

#[test]
fn volume_is_pcsa_times_optimal_fibre_length() {
    let m = model();
    let mut mu = m.muscles[0].clone();
    // 27 N at 27 N/cm^2 is 1 cm^2; times 0.1 m is 1e-5 m^3.
    mu.max_isometric_force = 27.0;
    mu.optimal_fiber_length = 0.1;
    assert!((volume(&mu) - 1e-5).abs() < 1e-12 * 1e-5, "{}", volume(&mu));
}

/// Every coordinate on which OpenSim gives a muscle a moment arm is among the
/// coordinates genu says the muscle spans.
#[test]
fn spanned_coordinates_cover_opensim_moment_arms() {
    let m = model();
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../tests/fixtures/opensim/kinematics/moment_arms.csv");
    let text = std::fs::read_to_string(&path).expect("moment arms fixture");
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().expect("header").split(',').collect();
    let mut checked = 0;
    for l in lines {
        let r: Vec<&str> = l.split(',').collect();
        let Some(&mi) = m.index.muscles.get(r[1]) else {
            continue;
        };
        let spanned = spanned_coordinates(&m, mi);
        for (h, v) in header.iter().zip(&r).skip(2) {
            let v: f64 = v.parse().expect("number");
            if v.abs() > 1e-9 {
                let c = m.coordinate(h).expect("coordinate");
                assert!(
                    spanned.contains(&c),
                    "{} has moment arm {v} on {h}, not spanned",
                    r[1]
                );
                checked += 1;
            }
        }
    }
    assert!(checked > 1000, "{checked} nonzero moment arms checked");
    let name = |c: usize| m.coordinates[c].name.as_str();
    let vasmed: Vec<&str> = spanned_coordinates(&m, m.index.muscles["vasmed_r"])
        .into_iter()
        .map(name)
        .collect();
    assert!(
        vasmed.iter().all(|c| c.starts_with("pf_")),
        "the vasti run femur to patella: {vasmed:?}"
    );
}
