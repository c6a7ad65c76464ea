//! The virtual lab: the committed trials are what the code makes, and the
//! written C3D gives back the markers, the plate and a centre of pressure
//! under the foot.

use std::path::{Path, PathBuf};

use genu_synth::SynthConfig;

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn model() -> genu_model::Model {
    genu_model::format::load(&root().join("models/lenhart2015")).unwrap()
}

#[test]
fn committed_trials_are_reproduced_from_the_seed() {
    let model = model();
    let lab = genu_synth::generate(&model, &SynthConfig::default()).unwrap();
    let dir = std::env::temp_dir().join(format!("genu_synth_{}", std::process::id()));
    genu_synth::write(&model, &lab, &dir).unwrap();
    let shipped = root().join("trials/synthetic_lunges");
    let mut n = 0;
    for e in std::fs::read_dir(&dir).unwrap() {
        let name = e.unwrap().file_name();
        let a = std::fs::read(dir.join(&name)).unwrap();
        let b = std::fs::read(shipped.join(&name)).unwrap_or_default();
        assert!(a == b, "{} differs from the committed file: regenerate with `genu synth lunge --out trials/synthetic_lunges`", name.to_string_lossy());
        n += 1;
    }
    assert_eq!(n, 12);
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn written_c3d_gives_back_markers_plate_and_cop_under_the_foot() {
    let model = model();
    let cfg = SynthConfig {
        peaks_deg: vec![90.0],
        ..Default::default()
    };
    let lab = genu_synth::generate(&model, &cfg).unwrap();
    let t = &lab.trials[1];
    let path = std::env::temp_dir().join(format!("genu_synth_{}_lunge.c3d", std::process::id()));
    genu_io::c3d::write_c3d(
        &path,
        &t.markers,
        Some(&t.analog),
        std::slice::from_ref(&t.plate),
    )
    .unwrap();
    let back = genu_io::c3d::read_c3d(&path).unwrap();
    std::fs::remove_file(&path).ok();
    assert_eq!(back.markers.names, t.markers.names);
    assert_eq!(back.markers.rate, 100.0);
    let worst = back
        .markers
        .frames
        .iter()
        .zip(&t.markers.frames)
        .flat_map(|(a, b)| a.iter().zip(b))
        .map(|(a, b)| match (a, b) {
            (Some(a), Some(b)) => (a - b).norm(),
            (None, None) => 0.0,
            _ => f64::INFINITY,
        })
        .fold(0.0, f64::max);
    assert!(worst < 1e-6, "{worst}");
    assert_eq!(back.forces.len(), 1);
    let plate = &back.forces[0];
    assert_eq!(plate.rate, 2000.0);
    assert_eq!(plate.n_samples(), t.force.len());
    let weight = model.total_mass() * 9.80665;
    let fz: Vec<f64> = plate.vertical_force();
    let share_still = fz[..500].iter().sum::<f64>() / 500.0 / weight;
    let share_max = fz.iter().copied().fold(0.0, f64::max) / weight;
    println!(
        "vertical force: {:.2} of body weight standing still, {:.2} at most",
        share_still, share_max
    );
    assert!((share_still - 0.5).abs() < 0.02, "{share_still}");
    assert!(share_max > 0.75 && share_max < 0.95, "{share_max}");
    // The centre of pressure lies between the heel and the metatarsal heads.
    let heel = t.markers.index("RHEE").unwrap();
    let mt1 = t.markers.index("RMT1").unwrap();
    let mt5 = t.markers.index("RMT5").unwrap();
    for (f, fr) in t.markers.frames.iter().enumerate().step_by(10) {
        let c = plate.cop[f * 20];
        let (h, m1, m5) = (fr[heel].unwrap(), fr[mt1].unwrap(), fr[mt5].unwrap());
        assert!(
            c.x > h.x && c.x < m1.x.max(m5.x),
            "frame {f}: cop x {} outside heel {} .. toe {}",
            c.x,
            h.x,
            m1.x
        );
        assert!(
            c.y > m5.y.min(m1.y) - 0.01 && c.y < m5.y.max(m1.y) + 0.01,
            "frame {f}: cop y {}",
            c.y
        );
        assert!(c.z.abs() < 1e-6);
    }
}
