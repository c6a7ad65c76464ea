//! `genu analyze`: kinematics of a model along a coordinate file, as
//! OpenSim's BodyKinematics, PointKinematics and MuscleAnalysis write them.

use std::path::PathBuf;

use anyhow::{Context, Result};
use genu_kinematics::path::{ModelPaths, PathKind};
use genu_kinematics::wrap::WrapFidelity;
use genu_kinematics::{forward_kinematics, marker_positions, Poses};
use genu_model::xyz_angles;

#[derive(clap::Args)]
pub struct Args {
    /// Model folder; the embedded default (Lenhart 2015) when omitted.
    #[arg(long)]
    pub model: Option<PathBuf>,
    /// Coordinates (.mot or .sto, OpenSim format; degrees when its header says inDegrees=yes).
    pub motion: PathBuf,
    /// Output folder for the CSV files.
    #[arg(long, default_value = "results/analyze")]
    pub out: PathBuf,
    /// Wrapping: `exact` shortest paths (moment arms are -dL/dq), or `opensim`
    /// to reproduce OpenSim 4.6's approximate cylinder and ellipsoid paths.
    #[arg(long, default_value = "exact")]
    pub wrap: Wrap,
}

#[derive(Clone, Copy, clap::ValueEnum)]
pub enum Wrap {
    Exact,
    Opensim,
}

pub fn run(args: Args) -> Result<()> {
    let loaded = genu_pipeline::models::load(args.model.as_deref())?;
    let m = &loaded.model;
    let table = genu_io::opensim::read_sto(&args.motion)?;
    let qs = genu_kinematics::motion::coordinates_from_table(
        m,
        &table,
        &args.motion.display().to_string(),
    )?;
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("creating {}", args.out.display()))?;
    let nc = m.coordinates.len();
    let mut poses = Poses::new(m);
    let mut paths = ModelPaths::new(m)?;
    paths.set_fidelity(match args.wrap {
        Wrap::Exact => WrapFidelity::Exact,
        Wrap::Opensim => WrapFidelity::OpenSim,
    });
    let (mut bodies, mut markers, mut muscles, mut ligaments, mut measures) =
        (vec![], vec![], vec![], vec![], vec![]);
    let mut arms: Vec<Vec<Vec<f64>>> = vec![Vec::new(); nc];
    for (t, q) in table.time.iter().zip(&qs) {
        forward_kinematics(m, q, &mut poses);
        let mut row = vec![*t];
        for iso in &poses.body[1..] {
            row.extend(iso.translation.vector.iter());
            row.extend(
                xyz_angles(&iso.rotation.to_rotation_matrix())
                    .iter()
                    .map(|a| a.to_degrees()),
            );
        }
        bodies.push(row);
        let mut row = vec![*t];
        for p in marker_positions(m, &poses) {
            row.extend(p.coords.iter());
        }
        markers.push(row);
        paths.evaluate(m, q, &poses, true);
        let lengths = |kind: PathKind| {
            std::iter::once(*t)
                .chain(
                    (0..paths.len())
                        .filter(|&k| paths.kinds[k].0 == kind)
                        .map(|k| paths.lengths[k]),
                )
                .collect::<Vec<f64>>()
        };
        muscles.push(lengths(PathKind::Muscle));
        ligaments.push(lengths(PathKind::Ligament));
        for (c, rows) in arms.iter_mut().enumerate() {
            rows.push(
                std::iter::once(*t)
                    .chain((0..paths.len()).map(|k| paths.moment_arm(k, c)))
                    .collect(),
            );
        }
        if let Some(k) = &m.knee {
            let cm = genu_eval::clinical_measures(k, &poses);
            let (tf, pf, pt) = (cm.tf, cm.pf, cm.pt);
            let mm = 1e3;
            measures.push(vec![
                *t,
                tf.flexion.to_degrees(),
                tf.ml * mm,
                tf.ap * mm,
                tf.si * mm,
                tf.aa.to_degrees(),
                tf.ie.to_degrees(),
                pf.ml * mm,
                pf.ap * mm,
                pf.si * mm,
                pf.fe.to_degrees(),
                pf.aa.to_degrees(),
                pf.ie.to_degrees(),
                pt.ml * mm,
                pt.ap * mm,
                pt.si * mm,
                pt.fe.to_degrees(),
                pt.aa.to_degrees(),
                pt.ie.to_degrees(),
            ]);
        }
    }
    let write = |name: &str, header: Vec<String>, rows: &[Vec<f64>]| -> Result<()> {
        let h: Vec<&str> = header.iter().map(String::as_str).collect();
        genu_io::csv::write_csv(args.out.join(name), &h, rows)?;
        Ok(())
    };
    let time = || vec!["time_s".to_string()];
    let mut h = time();
    for b in &m.bodies[1..] {
        for s in ["x_m", "y_m", "z_m", "ox_deg", "oy_deg", "oz_deg"] {
            h.push(format!("{}_{s}", b.name));
        }
    }
    write("body_poses.csv", h, &bodies)?;
    let mut h = time();
    for mk in &m.markers {
        for s in ["x_m", "y_m", "z_m"] {
            h.push(format!("{}_{s}", mk.name));
        }
    }
    write("marker_positions.csv", h, &markers)?;
    let names = |kind: PathKind| {
        time()
            .into_iter()
            .chain(
                (0..paths.len())
                    .filter(|&k| paths.kinds[k].0 == kind)
                    .map(|k| format!("{}_m", paths.path(m, k).0)),
            )
            .collect::<Vec<_>>()
    };
    write(
        "muscle_tendon_lengths.csv",
        names(PathKind::Muscle),
        &muscles,
    )?;
    write(
        "ligament_lengths.csv",
        names(PathKind::Ligament),
        &ligaments,
    )?;
    let mut arm_files = 0;
    for (c, rows) in arms.iter().enumerate() {
        if rows.iter().any(|r| r[1..].iter().any(|v| v.abs() > 1e-12)) {
            let h = time()
                .into_iter()
                .chain((0..paths.len()).map(|k| format!("{}_m", paths.path(m, k).0)))
                .collect();
            write(
                &format!("moment_arms_{}.csv", m.coordinates[c].name),
                h,
                rows,
            )?;
            arm_files += 1;
        }
    }
    if !measures.is_empty() {
        let h = [
            "time_s",
            "tf_flexion_deg",
            "tf_ml_mm",
            "tf_ap_mm",
            "tf_si_mm",
            "tf_aa_deg",
            "tf_ie_deg",
            "pf_ml_mm",
            "pf_ap_mm",
            "pf_si_mm",
            "pf_fe_deg",
            "pf_aa_deg",
            "pf_ie_deg",
            "pt_ml_mm",
            "pt_ap_mm",
            "pt_si_mm",
            "pt_fe_deg",
            "pt_aa_deg",
            "pt_ie_deg",
        ];
        write(
            "clinical_measures.csv",
            h.iter().map(|s| s.to_string()).collect(),
            &measures,
        )?;
    }
    genu_pipeline::say!(
        "{} rows of {} on {}: body poses, {} markers, {} muscle-tendon and {} ligament lengths, moment arms for {} coordinates -> {}",
        qs.len(),
        args.motion.display(),
        loaded.source,
        m.markers.len(),
        m.muscles.len(),
        m.ligaments.len(),
        arm_files,
        args.out.display()
    );
    Ok(())
}
