//! The knee is what its model file says: a model file with a fifth contact
//! pair and a second ligament law is written, read back, built into a knee
//! and solved, and both act as the file states.

use genu_model::{ContactFormulation, ContactPair, Model};
use genu_passive::{PassiveKnee, SolveOptions};
use genu_tissue::{BundleLaw, LigamentLaw};
use std::path::{Path, PathBuf};

fn model_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../models/lenhart2015")
}

/// The Lenhart model with the tibial cartilage also against the femoral
/// bone (a fifth site) and the superficial MCL's bundles under the cadaver
/// study's fibre law with toe shape `toe_fraction`, written to `dir` and
/// read back from there.
fn edited_model(dir: &Path, toe_fraction: f64) -> Model {
    let mut m = genu_model::format::load(&model_dir()).unwrap();
    m.contact_pairs.push(ContactPair {
        name: "tibia_bone".into(),
        casting: "tibia_cartilage".into(),
        target: "femur_bone".into(),
        min_proximity: 0.0,
        max_proximity: 0.02,
        formulation: ContactFormulation::Linear,
        layers: genu_model::ContactLayers::Casting,
        split: None,
        casting_id: 0,
        target_id: 0,
    });
    for l in m
        .ligaments
        .iter_mut()
        .filter(|l| l.name.starts_with("MCLs"))
    {
        // K = k / l0 and Delta_t = eps_t l0: with a toe fraction of 1/2
        // the fibre law is Blankevoort's, with 1/3 a stiffer-ending cubic toe.
        l.law = "cadaver_fibre".into();
        l.parameters = [
            ("stiffness", l.linear_stiffness / l.slack_length),
            (
                "transition_elongation",
                l.transition_strain * l.slack_length,
            ),
            ("toe_fraction", toe_fraction),
        ]
        .into_iter()
        .map(|(k, v)| (k.to_string(), v))
        .collect();
    }
    std::fs::create_dir_all(dir).unwrap();
    genu_model::format::save(&m, dir).unwrap();
    genu_model::format::load(dir).unwrap()
}

fn knee(model: &Model) -> PassiveKnee {
    let dir = model_dir();
    PassiveKnee::new(
        model,
        |f| genu_model::format::load_mesh(&dir, f).map_err(|e| e.to_string()),
        10.0,
        true,
    )
    .unwrap()
}

/// Equilibrium at 0 and then 5 deg of flexion from the model's pose, then
/// polished to a tolerance tight enough that the equilibrium is one point
/// (the default one leaves the patella's soft direction free by a few
/// tenths of a millimetre).
fn solve(k: &PassiveKnee) -> genu_passive::Equilibrium {
    let o = SolveOptions::default();
    let tight = SolveOptions {
        force_tolerance: 1e-7,
        moment_tolerance: 1e-8,
        relative_tolerance: 0.0,
        ..SolveOptions::default()
    };
    let mut ws = k.workspace();
    let e0 = k.solve(&mut ws, 0.0, &k.default_free(), &o).unwrap();
    let e5 = k.solve(&mut ws, 5f64.to_radians(), &e0.z, &o).unwrap();
    k.solve(&mut ws, 5f64.to_radians(), &e5.z, &tight).unwrap()
}

#[test]
fn a_fifth_contact_pair_and_a_second_ligament_law_from_the_model_file() {
    let tmp = std::env::temp_dir().join(format!("genu_model_file_{}", std::process::id()));
    let original = genu_model::format::load(&model_dir()).unwrap();
    let plain = knee(&original);
    let reference = solve(&plain);

    // Blankevoort's law restated as a fibre law: the same knee.
    let same = edited_model(&tmp.join("half"), 0.5);
    let k = knee(&same);
    let names: Vec<String> = k.site_names();
    assert_eq!(
        names,
        [
            "tf_medial",
            "tf_lateral",
            "pf_contact",
            "patella_bone",
            "tibia_bone"
        ]
    );
    let mcl: Vec<usize> = (0..k.bundles.len())
        .filter(|&i| k.bundles[i].name.starts_with("MCLs"))
        .collect();
    assert!(!mcl.is_empty());
    assert!(mcl
        .iter()
        .all(|&i| matches!(k.bundles[i].law, BundleLaw::CadaverFibre(_))));
    let e = solve(&k);
    assert_eq!(e.sites.len(), 5);
    assert_eq!(e.sites[4].name, "tibia_bone");
    let dz =
        e.z.iter()
            .zip(&reference.z)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
    eprintln!(
        "fibre law with a toe fraction of 1/2 against Blankevoort's: largest z difference {dz:.2e}"
    );
    assert!(dz < 1e-7, "{dz}");

    // Its cubic toe: the MCL pulls differently, and the knee moves.
    let cubic = edited_model(&tmp.join("third"), 1.0 / 3.0);
    let k = knee(&cubic);
    let e = solve(&k);
    let law = k.bundles[mcl[0]].law;
    let l = e.bundle_lengths[mcl[0]];
    assert!(l > law.slack_length(), "the bundle is taut");
    assert!((e.bundle_forces[mcl[0]] - law.evaluate(l, 0.0).force).abs() < 1e-9);
    let dz =
        e.z.iter()
            .zip(&reference.z)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
    eprintln!("with the cubic toe: largest z difference {dz:.2e}");
    assert!(dz > 1e-6, "{dz}");
    let _ = std::fs::remove_dir_all(&tmp);
}
