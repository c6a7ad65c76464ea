//! The per-trial files of an FDK run (one row per frame; every CSV starts
//! with `time_s,TF_flexion_deg`). Flagged frames keep their row with
//! `converged` 0; a frame whose input was bad has NaN values.
//!
//! - `<trial>_coordinates.sto`: every model coordinate (OpenSim, degrees).
//! - `<trial>_clinical_measures.csv`: the 17 measures and flexion (mm, deg).
//! - `<trial>_contact_forces.csv`: per contact site of the model (a pair,
//!   or its two halves where the model splits it: for the Lenhart knee
//!   tf_medial, tf_lateral, pf_contact, patella_bone) the force of the
//!   target body on the casting one (femur on tibia or patella) in the
//!   tibial anatomical frame `_AP_N, _SI_N, _ML_N` (+ anterior,
//!   superior, lateral), in body weights `_AP_BW, _SI_BW, _ML_BW, _total_BW`,
//!   the centre of pressure from the tibial origin `_COP_AP_mm, _COP_SI_mm,
//!   _COP_ML_mm` (NaN without contact) and `_area_mm2`.
//! - `<trial>_ligament_forces.csv`: per ligament (bundles summed) `<name>_N`
//!   and `patellar_tendon_N`; `<trial>_ligament_bundle_forces.csv` per bundle.
//! - `<trial>_muscle_forces.csv` (N, active + passive), `<trial>_activations.csv`.
//! - `<trial>_fdk_status.csv`: converged, iterations, residual_force_N,
//!   residual_moment_Nm, tolerance_force_N, tolerance_moment_Nm,
//!   recruitment_status (0 solved, 1 overloaded (min/max), 2 infeasible,
//!   3 other), max_activation, pelvis residuals (ground) pelvis_Fx_N ..
//!   pelvis_Mz_Nm, elapsed_ms, then the frame's checks
//!   ([`crate::checks`]): valid (1 or 0), flag (0 valid, 1 failed, 2 not
//!   converged, 3 a foot on the ground without a measured load, 4 pelvis
//!   residual force above its limit, 5 pelvis residual moment above its
//!   limit, 6 overloaded recruitment), the pelvis residual's magnitudes in
//!   body weights pelvis_F_BW and pelvis_M_BWm (BW x m) and their limits
//!   pelvis_F_limit_BW and pelvis_M_limit_BWm. Summaries use valid frames only.
//! - `<trial>_fdk_flagged.txt`, when frames did not converge: one line per
//!   such frame with its reason ([`flagged_text`]).

use std::path::{Path, PathBuf};

use genu_io::opensim::write_sto;
use genu_model::Model;
use genu_recruitment::Status;

use crate::checks::{leg_length, Flag, Limits};
use crate::trial::TrialInput;
use crate::{FdkError, FrameResult};

/// Standard gravity (m/s^2) for body weight.
pub const GRAVITY: f64 = 9.80665;

/// The model's weight (N).
pub fn body_weight(model: &Model) -> f64 {
    model.bodies.iter().map(|b| b.mass).sum::<f64>() * GRAVITY
}

/// A recruitment status as a number for tables: 0 solved, 1 overloaded
/// (min/max), 2 infeasible, 3 other.
pub fn status_code(s: Status) -> f64 {
    match s {
        Status::Solved => 0.0,
        Status::Overloaded => 1.0,
        Status::Infeasible => 2.0,
        _ => 3.0,
    }
}

/// The ligaments of a knee's bundles ([`genu_passive::group_of`]), in the
/// order of their first bundle: the columns of `_ligament_forces.csv`
/// before `patellar_tendon_N`.
pub fn ligament_groups(bundle_names: &[String]) -> Vec<String> {
    let mut groups: Vec<String> = Vec::new();
    for g in bundle_names.iter().map(|b| genu_passive::group_of(b)) {
        if !groups.contains(&g) {
            groups.push(g);
        }
    }
    groups
}

/// A frame's force per ligament of `groups` (its bundles summed, N), then
/// the patellar tendon's.
pub fn ligament_forces(groups: &[String], bundle_names: &[String], r: &FrameResult) -> Vec<f64> {
    groups
        .iter()
        .map(|g| {
            bundle_names
                .iter()
                .zip(&r.bundle_forces)
                .filter(|(b, _)| &genu_passive::group_of(b) == g)
                .map(|(_, f)| f)
                .sum::<f64>()
        })
        .chain([r.tendon_force])
        .collect()
}

/// The clinical measures file's columns after time: TF flexion and the
/// 17 measures of [`genu_kinematics::measures::MEASURES`].
pub fn measure_columns() -> Vec<String> {
    genu_kinematics::measures::MEASURES
        .iter()
        .map(|m| m.column())
        .collect()
}

struct Csv {
    header: Vec<String>,
    rows: Vec<Vec<f64>>,
}

impl Csv {
    fn new(columns: impl IntoIterator<Item = String>) -> Csv {
        let header = ["time_s".to_string(), "TF_flexion_deg".to_string()]
            .into_iter()
            .chain(columns)
            .collect();
        Csv {
            header,
            rows: Vec::new(),
        }
    }

    fn push(&mut self, time: f64, flexion_deg: f64, values: impl IntoIterator<Item = f64>) {
        self.rows
            .push([time, flexion_deg].into_iter().chain(values).collect());
    }

    fn write(&self, path: &Path) -> Result<(), FdkError> {
        let h: Vec<&str> = self.header.iter().map(String::as_str).collect();
        genu_io::csv::write_csv(path, &h, &self.rows)
            .map_err(|e| FdkError::Input(format!("writing {}: {e}", path.display())))
    }
}

/// Writes the trial's files into `dir` with each frame's flag
/// ([`crate::checks::flag_frames`] under `limits`); returns their paths.
#[allow(clippy::too_many_arguments)]
pub fn write_trial(
    dir: &Path,
    model: &Model,
    bundle_names: &[String],
    site_names: &[String],
    input: &TrialInput,
    results: &[Result<FrameResult, FdkError>],
    flags: &[Option<Flag>],
    limits: &Limits,
) -> Result<Vec<PathBuf>, FdkError> {
    std::fs::create_dir_all(dir)
        .map_err(|e| FdkError::Input(format!("creating {}: {e}", dir.display())))?;
    let bw = body_weight(model);
    let nan = f64::NAN;
    // The model's contact sites, in the order of every frame's site list.
    let sites = site_names;
    let groups = ligament_groups(bundle_names);
    let muscles: Vec<String> = model.muscles.iter().map(|m| m.name.clone()).collect();
    let mut measures = Csv::new(measure_columns().into_iter().skip(1));
    let contact_cols = sites.iter().flat_map(|s| {
        [
            "AP_N",
            "SI_N",
            "ML_N",
            "AP_BW",
            "SI_BW",
            "ML_BW",
            "total_BW",
            "COP_AP_mm",
            "COP_SI_mm",
            "COP_ML_mm",
            "area_mm2",
        ]
        .map(|c| format!("{s}_{c}"))
    });
    let mut contact = Csv::new(contact_cols);
    let mut ligaments = Csv::new(
        groups
            .iter()
            .map(|g| format!("{g}_N"))
            .chain(["patellar_tendon_N".to_string()]),
    );
    let mut bundles = Csv::new(bundle_names.iter().map(|b| format!("{b}_N")));
    let mut forces = Csv::new(muscles.iter().map(|m| format!("{m}_N")));
    let mut activations = Csv::new(muscles.iter().cloned());
    let status_cols = [
        "converged",
        "iterations",
        "residual_force_N",
        "residual_moment_Nm",
        "tolerance_force_N",
        "tolerance_moment_Nm",
        "recruitment_status",
        "max_activation",
        "pelvis_Fx_N",
        "pelvis_Fy_N",
        "pelvis_Fz_N",
        "pelvis_Mx_Nm",
        "pelvis_My_Nm",
        "pelvis_Mz_Nm",
        "elapsed_ms",
        "valid",
        "flag",
        "pelvis_F_BW",
        "pelvis_M_BWm",
        "pelvis_F_limit_BW",
        "pelvis_M_limit_BWm",
    ];
    // The limits in body weights (force) and body weights x m (moment).
    let (force_limit, moment_limit) = (
        limits.pelvis_force_bw,
        limits.pelvis_moment_bw_leg * leg_length(model),
    );
    let flag_of = |k: usize| flags.get(k).cloned().flatten();
    let valid_code = |k: usize| match flag_of(k) {
        None => (1.0, 0.0),
        Some(f) => (0.0, f.code()),
    };
    let mut status = Csv::new(status_cols.iter().map(|s| s.to_string()));
    let mut qs = Vec::new();
    for (k, r) in results.iter().enumerate() {
        let t = input.times[k];
        let Ok(r) = r else {
            let fx = nan;
            measures.push(t, fx, vec![nan; 17]);
            contact.push(t, fx, vec![nan; contact.header.len() - 2]);
            ligaments.push(t, fx, vec![nan; groups.len() + 1]);
            bundles.push(t, fx, vec![nan; bundle_names.len()]);
            forces.push(t, fx, vec![nan; muscles.len()]);
            activations.push(t, fx, vec![nan; muscles.len()]);
            let (valid, flag) = valid_code(k);
            let mut row = vec![nan; status_cols.len()];
            let n = row.len();
            row[n - 6..].copy_from_slice(&[valid, flag, nan, nan, force_limit, moment_limit]);
            status.push(t, fx, row);
            qs.push(vec![nan; model.coordinates.len()]);
            continue;
        };
        let m = r.measures.row();
        let fx = m[0];
        measures.push(t, fx, m[1..].iter().copied());
        // Tibial frame: x anterior, y superior, z right; lateral = z for the right knee.
        let lat = model.knee.as_ref().map_or(1.0, |k| k.side.lateral_sign());
        contact.push(
            t,
            fx,
            r.sites.iter().flat_map(|s| {
                let f = s.force;
                let (ap, si, ml) = (f.x, f.y, lat * f.z);
                let cop = s
                    .centre_of_pressure
                    .map_or([nan; 3], |p| [p.x * 1e3, p.y * 1e3, lat * p.z * 1e3]);
                [
                    ap,
                    si,
                    ml,
                    ap / bw,
                    si / bw,
                    ml / bw,
                    f.norm() / bw,
                    cop[0],
                    cop[1],
                    cop[2],
                    s.contact_area * 1e6,
                ]
            }),
        );
        ligaments.push(t, fx, ligament_forces(&groups, bundle_names, r));
        bundles.push(t, fx, r.bundle_forces.iter().copied());
        forces.push(t, fx, r.muscle_forces.iter().copied());
        activations.push(t, fx, r.activations.iter().copied());
        let p = &r.pelvis;
        status.push(
            t,
            fx,
            [
                if r.converged { 1.0 } else { 0.0 },
                r.iterations as f64,
                r.residual_force,
                r.residual_moment,
                r.tolerance_force,
                r.tolerance_moment,
                status_code(r.recruitment),
                r.max_activation,
                p.force.x,
                p.force.y,
                p.force.z,
                p.moment.x,
                p.moment.y,
                p.moment.z,
                r.elapsed.as_secs_f64() * 1e3,
                valid_code(k).0,
                valid_code(k).1,
                p.force.norm() / bw,
                p.moment.norm() / bw,
                force_limit,
                moment_limit,
            ],
        );
        qs.push(r.q.clone());
    }
    let name = &input.name;
    let mut written = Vec::new();
    for (suffix, csv) in [
        ("clinical_measures", &measures),
        ("contact_forces", &contact),
        ("ligament_forces", &ligaments),
        ("ligament_bundle_forces", &bundles),
        ("muscle_forces", &forces),
        ("activations", &activations),
        ("fdk_status", &status),
    ] {
        let path = dir.join(format!("{name}_{suffix}.csv"));
        csv.write(&path)?;
        written.push(path);
    }
    let table = genu_kinematics::motion::table_from_coordinates(
        model,
        &format!("{name}_coordinates"),
        &input.times,
        &qs,
    );
    let path = dir.join(format!("{name}_coordinates.sto"));
    write_sto(&path, &table)
        .map_err(|e| FdkError::Input(format!("writing {}: {e}", path.display())))?;
    written.push(path);
    let flagged = flagged_text(input, results);
    if !flagged.is_empty() {
        let path = dir.join(format!("{name}_fdk_flagged.txt"));
        std::fs::write(&path, flagged)
            .map_err(|e| FdkError::Input(format!("writing {}: {e}", path.display())))?;
        written.push(path);
    }
    Ok(written)
}

/// One line per frame that did not converge: its number from 1, time and
/// why (the solver's stop reason with its residual and tolerance, or the
/// error of a frame whose input was bad).
pub fn flagged_text(input: &TrialInput, results: &[Result<FrameResult, FdkError>]) -> String {
    let mut s = String::new();
    for (k, r) in results.iter().enumerate() {
        let why = match r {
            Ok(r) if r.converged => continue,
            Ok(r) => format!(
                "{} (residual {:.3} N, {:.4} N m; tolerance {:.3} N, {:.4} N m; {} iterations)",
                r.stop
                    .map_or_else(|| "not converged".to_string(), |s| s.to_string()),
                r.residual_force,
                r.residual_moment,
                r.tolerance_force,
                r.tolerance_moment,
                r.iterations
            ),
            Err(e) => e.to_string(),
        };
        s.push_str(&format!(
            "frame {} (t = {:.4} s): {why}\n",
            k + 1,
            input.times[k]
        ));
    }
    s
}
