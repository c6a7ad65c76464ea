//! Writes a small synthetic trial in every format genu-io writes (C3D with a
//! type-2 plate, TRC, GRF MOT with its ExternalLoads XML, a coordinates STO, CSV)
//! so that other tools can be checked to open them:
//!
//!     cargo run -p genu-io --release --example io_samples -- OUT_DIR
//!     python3 scripts/io_opensim_check.py OUT_DIR
//!
//! The lab frame is OpenSim's (Y up); the plate's own z axis points down (-Y).

use std::f64::consts::PI;

use genu_io::c3d::{plate_channels_from_reaction, read_c3d, write_c3d};
use genu_io::opensim::{
    external_loads_for, grf_table, write_external_loads, write_sto, write_trc, Table,
};
use genu_io::{AnalogData, MarkerData, PlateGeometry, Vec3};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let out = std::path::PathBuf::from(std::env::args().nth(1).ok_or("usage: io_samples OUT_DIR")?);
    std::fs::create_dir_all(&out)?;
    let nf = 100;
    let rate = 100.0;
    let mut m = MarkerData::empty(
        vec!["RASI".into(), "RKNE".into(), "RANK".into()],
        rate,
        0.0,
        nf,
    );
    for f in 0..nf {
        let t = f as f64 / rate;
        m.frames[f][0] = Some(Vec3::new(0.3 + 0.1 * t, 0.95 - 0.05 * (PI * t).sin(), 0.12));
        m.frames[f][1] = (!(40..44).contains(&f)).then(|| Vec3::new(0.35 + 0.05 * t, 0.5, 0.1));
        m.frames[f][2] = Some(Vec3::new(0.3, 0.08, 0.1 + 0.01 * t));
    }
    // Plate axes in the lab: x = X, y = Z, z = -Y (down). Corners +x+y, -x+y, -x-y, +x-y.
    let rot = nalgebra::Matrix3::from_columns(&[Vec3::x(), Vec3::z(), -Vec3::y()]);
    let centre = Vec3::new(0.3, 0.0, 0.25);
    let local = [
        Vec3::new(0.2, 0.3, 0.0),
        Vec3::new(-0.2, 0.3, 0.0),
        Vec3::new(-0.2, -0.3, 0.0),
        Vec3::new(0.2, -0.3, 0.0),
    ];
    let geom = PlateGeometry {
        plate_type: 2,
        corners: local.map(|c| rot * c + centre),
        origin: Vec3::new(0.0, 0.0, -0.04),
        channels: [0, 1, 2, 3, 4, 5],
        cal_matrix: None,
    };
    let arate = 1000.0;
    let ns = nf * 10;
    let (mut force, mut cop, mut tz) = (Vec::new(), Vec::new(), Vec::new());
    for s in 0..ns {
        let t = s as f64 / arate;
        let w = if s < 50 { 0.0 } else { 1.0 };
        force.push(
            Vec3::new(
                15.0 * (2.0 * PI * t).sin(),
                650.0 + 80.0 * (2.0 * PI * 0.5 * t).sin(),
                -10.0,
            ) * w,
        );
        cop.push(Vec3::new(0.3 + 0.02 * t, 0.0, 0.22 + 0.05 * t));
        tz.push(Vec3::new(0.0, 1.2 * (2.0 * PI * t).cos(), 0.0) * w);
    }
    let (ch, units) = plate_channels_from_reaction(&geom, &force, &cop, &tz);
    let analog = AnalogData {
        names: ["Fx1", "Fy1", "Fz1", "Mx1", "My1", "Mz1"]
            .iter()
            .map(|s| s.to_string())
            .collect(),
        units: units.iter().map(|s| s.to_string()).collect(),
        rate: arate,
        samples: ch.to_vec(),
    };
    write_c3d(out.join("trial.c3d"), &m, Some(&analog), &[geom])?;
    write_trc(out.join("trial.trc"), &m)?;
    let back = read_c3d(out.join("trial.c3d"))?;
    let grf = grf_table(&back.forces, "ground_force_", "ground_torque_")?;
    write_sto(out.join("trial_grf.mot"), &grf)?;
    write_external_loads(
        out.join("trial_ext_loads.xml"),
        &external_loads_for(
            &["calcn_r"],
            "ground_force_",
            "ground_torque_",
            "trial_grf.mot",
        ),
    )?;
    let mut q = Table::new(
        "coordinates",
        vec!["knee_angle_r".into(), "pelvis_ty".into()],
        Some(true),
    );
    for f in 0..nf {
        let t = f as f64 / rate;
        q.time.push(t);
        q.rows.push(vec![-45.0 * (PI * t).sin(), 0.93]);
    }
    write_sto(out.join("trial_coordinates.mot"), &q)?;
    genu_io::csv::write_markers_csv(out.join("trial_markers.csv"), &m)?;
    // A trial longer than the 16-bit header frame count.
    let nl = 70_001;
    let mut long = MarkerData::empty(vec!["A".into()], 1000.0, 0.0, nl);
    for f in 0..nl {
        long.frames[f][0] = Some(Vec3::new(f as f64 * 1e-5, 0.0, 1.0));
    }
    write_c3d(out.join("long.c3d"), &long, None, &[])?;
    println!("wrote long.c3d, trial.c3d, trial.trc, trial_grf.mot, trial_ext_loads.xml, trial_coordinates.mot, trial_markers.csv to {}", out.display());
    Ok(())
}
