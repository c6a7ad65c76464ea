//! Fluoroscopy of an implanted knee during gait (the Grand Challenge subject
//! DM): the pose of the femoral component frame relative to the tibial
//! component frame over one mean gait cycle, against the same pose from a
//! simulation, cycle by cycle.
//!
//! The measured file ("Fluoroscopic Gait Data.sto") has 101 rows at 0..100 %
//! of the cycle (its time column is the percent) and six columns in this
//! order whatever their labels say: the translations along the tibial
//! component's x, y, z axes (m; AP, SI, ML) and the body-fixed x-y-z
//! rotations (rad; x varus-valgus, y internal-external, z flexion). Its
//! labels (knee_flex_r for the x rotation, ...) are not the physical meaning
//! and are not used.
//!
//! Gait cycles run from one right heel strike to the next; a heel strike is
//! the first sample at or above a vertical-force threshold after one below it.

use std::path::Path;

use genu_io::opensim::{read_sto, ExternalLoads};
use genu_io::ForcePlate;
use genu_model::{BodyFrame, BodyId, Model, Offset};
use nalgebra::Isometry3;

/// The six coordinates of an implant pose: names (translations along x, y,
/// z; rotations about x, y, z) and whether each is a translation.
pub const COORDINATES: [(&str, bool); 6] = [
    ("AP", true),
    ("SI", true),
    ("ML", true),
    ("VV", false),
    ("IE", false),
    ("FE", false),
];

/// Points of a normalised cycle (0, 1, .., 100 % of the cycle).
pub const CYCLE_POINTS: usize = 101;

/// An implant pose: x, y, z translations (m) then body-fixed x-y-z rotations (rad).
pub type ImplantPose = [f64; 6];

/// Why fluoroscopy data or a comparison could not be made.
#[derive(Debug, thiserror::Error)]
pub enum FluoroError {
    /// The file could not be read as an OpenSim table.
    #[error(transparent)]
    Io(#[from] genu_io::IoError),
    /// The file was read but does not hold one cycle of six coordinates.
    #[error("{file}: {message}")]
    Format {
        /// The file.
        file: String,
        /// What is wrong.
        message: String,
    },
}

/// Reads the measured mean cycle: [`CYCLE_POINTS`] poses.
pub fn read_fluoroscopy(path: &Path) -> Result<Vec<ImplantPose>, FluoroError> {
    let t = read_sto(path)?;
    let err = |message: String| FluoroError::Format {
        file: path.display().to_string(),
        message,
    };
    if t.labels.len() != 6 {
        return Err(err(format!(
            "{} columns after time, 6 expected (3 translations, 3 rotations)",
            t.labels.len()
        )));
    }
    if t.rows.len() != CYCLE_POINTS {
        return Err(err(format!(
            "{} rows, {CYCLE_POINTS} expected (0..100 % of one cycle)",
            t.rows.len()
        )));
    }
    t.rows
        .iter()
        .enumerate()
        .map(|(r, row)| {
            if (t.time[r] - r as f64).abs() > 1e-6 {
                return Err(err(format!(
                    "row {}: percent of cycle {} where {r} is expected",
                    r + 1,
                    t.time[r]
                )));
            }
            let mut p = [0.0; 6];
            for (k, v) in row.iter().enumerate() {
                if !v.is_finite() {
                    return Err(err(format!(
                        "row {}, column '{}': not finite",
                        r + 1,
                        t.labels[k]
                    )));
                }
                p[k] = *v;
            }
            Ok(p)
        })
        .collect()
}

/// The pose of `moving` relative to `reference` (both frames fixed in bodies
/// whose poses in ground are `bodies`, as `genu_kinematics::Poses::body`):
/// translation of its origin along the reference axes and body-fixed x-y-z
/// rotations.
pub fn relative_pose(
    bodies: &[Isometry3<f64>],
    moving: &BodyFrame,
    reference: &BodyFrame,
) -> ImplantPose {
    let world = |f: &BodyFrame| bodies[f.body_id] * f.offset.isometry();
    let o = Offset::from_isometry(&(world(reference).inverse() * world(moving)));
    let (t, r) = (o.translation, o.orientation);
    [t[0], t[1], t[2], r[0], r[1], r[2]]
}

/// Right heel strikes: times where `force` first reaches `threshold` after
/// a sample below it.
pub fn heel_strikes(times: &[f64], force: &[f64], threshold: f64) -> Vec<f64> {
    (1..force.len().min(times.len()))
        .filter(|&i| force[i - 1] < threshold && force[i] >= threshold)
        .map(|i| times[i])
        .collect()
}

/// The cycles between consecutive heel strikes, as (start, end) times.
pub fn cycles(strikes: &[f64]) -> Vec<(f64, f64)> {
    strikes.windows(2).map(|w| (w[0], w[1])).collect()
}

/// `poses` at `times` resampled on [`CYCLE_POINTS`] points of the cycle
/// `(t0, t1)` by straight lines between samples; None when the samples do
/// not cover the cycle (a gap longer than `max_gap` seconds, or an end).
pub fn normalise_cycle(
    times: &[f64],
    poses: &[ImplantPose],
    cycle: (f64, f64),
    max_gap: f64,
) -> Option<Vec<ImplantPose>> {
    let (t0, t1) = cycle;
    (0..CYCLE_POINTS)
        .map(|k| {
            let t = t0 + (t1 - t0) * k as f64 / (CYCLE_POINTS - 1) as f64;
            let j = times.partition_point(|&s| s < t);
            if j < times.len() && times[j] == t {
                return Some(poses[j]);
            }
            if j == 0 || j == times.len() || times[j] - times[j - 1] > max_gap {
                return None;
            }
            let a = (t - times[j - 1]) / (times[j] - times[j - 1]);
            let mut p = [0.0; 6];
            for (c, v) in p.iter_mut().enumerate() {
                *v = poses[j - 1][c] + a * (poses[j][c] - poses[j - 1][c]);
            }
            Some(p)
        })
        .collect()
}

/// The point-by-point mean of cycles of equal length.
pub fn mean_cycle(cycles: &[Vec<ImplantPose>]) -> Vec<ImplantPose> {
    let n = cycles.len().max(1) as f64;
    (0..cycles.first().map_or(0, Vec::len))
        .map(|k| {
            let mut p = [0.0; 6];
            for (c, v) in p.iter_mut().enumerate() {
                *v = cycles.iter().map(|cy| cy[k][c]).sum::<f64>() / n;
            }
            p
        })
        .collect()
}

/// RMS difference per coordinate between two cycles of equal length (m, rad).
pub fn rms(a: &[ImplantPose], b: &[ImplantPose]) -> [f64; 6] {
    let mut out = [0.0; 6];
    for (c, v) in out.iter_mut().enumerate() {
        let s: f64 = a.iter().zip(b).map(|(x, y)| (x[c] - y[c]).powi(2)).sum();
        *v = (s / a.len().max(1) as f64).sqrt();
    }
    out
}

/// One row of the RMS table: a cycle ("mean" or its number from 1) and the
/// RMS per coordinate in mm and deg.
#[derive(Debug, Clone, PartialEq)]
pub struct RmsRow {
    /// "mean" for the mean cycle, else the cycle's number.
    pub cycle: String,
    /// Start and end of the cycle (s); NaN for the mean.
    pub start_s: f64,
    /// End of the cycle (s).
    pub end_s: f64,
    /// RMS per coordinate of [`COORDINATES`] (mm for translations, deg for rotations).
    pub rms: [f64; 6],
}

/// `rms` (m, rad) in the table's units (mm, deg).
pub fn to_table_units(rms: [f64; 6]) -> [f64; 6] {
    let mut out = rms;
    for (v, (_, translation)) in out.iter_mut().zip(COORDINATES) {
        *v = if translation {
            *v * 1e3
        } else {
            v.to_degrees()
        };
    }
    out
}

/// The RMS table as CSV: `cycle,start_s,end_s,AP_mm,SI_mm,ML_mm,VV_deg,IE_deg,FE_deg`.
pub fn rms_csv(rows: &[RmsRow]) -> String {
    let mut s = String::from("cycle,start_s,end_s");
    for (n, translation) in COORDINATES {
        s.push_str(&format!(",{n}_{}", if translation { "mm" } else { "deg" }));
    }
    s.push('\n');
    for r in rows {
        s.push_str(&format!("{},{:.4},{:.4}", r.cycle, r.start_s, r.end_s));
        for v in r.rms {
            s.push_str(&format!(",{v:.3}"));
        }
        s.push('\n');
    }
    s
}

/// Cycles as CSV for plots: `percent`, then per coordinate the measured,
/// the simulated mean and each simulated cycle (`cycle<k>_<c>_<unit>`,
/// numbered from 1 as in the RMS table; mm, deg).
pub fn cycles_csv(
    measured: &[ImplantPose],
    simulated: &[ImplantPose],
    per_cycle: &[Vec<ImplantPose>],
) -> String {
    let mut s = String::from("percent");
    for (n, translation) in COORDINATES {
        let u = if translation { "mm" } else { "deg" };
        s.push_str(&format!(",measured_{n}_{u},simulated_{n}_{u}"));
        for k in 1..=per_cycle.len() {
            s.push_str(&format!(",cycle{k}_{n}_{u}"));
        }
    }
    s.push('\n');
    for (k, (m, p)) in measured.iter().zip(simulated).enumerate() {
        s.push_str(&k.to_string());
        let (m, p) = (to_table_units(*m), to_table_units(*p));
        let cycles: Vec<[f64; 6]> = per_cycle.iter().map(|c| to_table_units(c[k])).collect();
        for c in 0..6 {
            s.push_str(&format!(",{:.4},{:.4}", m[c], p[c]));
            for cy in &cycles {
                s.push_str(&format!(",{:.4}", cy[c]));
            }
        }
        s.push('\n');
    }
    s
}

/// `poses` with their mean over the cycle subtracted, per coordinate.
pub fn without_mean(poses: &[ImplantPose]) -> Vec<ImplantPose> {
    let n = poses.len().max(1) as f64;
    let mean: [f64; 6] = std::array::from_fn(|c| poses.iter().map(|p| p[c]).sum::<f64>() / n);
    poses
        .iter()
        .map(|p| std::array::from_fn(|c| p[c] - mean[c]))
        .collect()
}

/// The vertical ground reaction (N) under the bodies below `body` in the
/// model tree (the foot of the knee's leg when `body` is its tibia): the sum
/// of every external force of `loads` applied to one of them, at the times of
/// the first such plate. None when no force acts below `body`.
pub fn vertical_force_below(
    model: &Model,
    body: BodyId,
    loads: &ExternalLoads,
    plates: &[ForcePlate],
) -> Option<(Vec<f64>, Vec<f64>)> {
    let below = |mut b: BodyId| loop {
        if b == body {
            return true;
        }
        match model.index.parent_of_body[b] {
            Some(p) => b = p,
            None => return false,
        }
    };
    let mut out: Option<(Vec<f64>, Vec<f64>)> = None;
    for (f, p) in loads.forces.iter().zip(plates) {
        let Some(&b) = model.index.bodies.get(&f.applied_to_body) else {
            continue;
        };
        if !below(b) {
            continue;
        }
        let v = p.vertical_force();
        match &mut out {
            None => out = Some((p.times.clone(), v)),
            Some((_, sum)) => sum.iter_mut().zip(v).for_each(|(s, x)| *s += x),
        }
    }
    out
}

/// The `converged` column of an FDK status file (`<trial>_fdk_status.csv`):
/// true where it is 1.
pub fn read_converged(path: &Path) -> Result<Vec<bool>, FluoroError> {
    let err = |message: String| FluoroError::Format {
        file: path.display().to_string(),
        message,
    };
    let text = std::fs::read_to_string(path).map_err(|e| err(e.to_string()))?;
    let mut lines = text.lines().filter(|l| !l.trim().is_empty());
    let header = lines.next().ok_or_else(|| err("empty file".into()))?;
    let col = header
        .split(',')
        .position(|h| h.trim() == "converged")
        .ok_or_else(|| err("no column 'converged'".into()))?;
    lines
        .enumerate()
        .map(|(r, l)| {
            let v = l.split(',').nth(col).map(str::trim).unwrap_or("");
            match v {
                "1" => Ok(true),
                "0" | "NaN" | "nan" => Ok(false),
                _ => Err(err(format!("row {}: converged is '{v}'", r + 2))),
            }
        })
        .collect()
}

/// A simulation compared with the measured mean cycle.
#[derive(Debug, Clone)]
pub struct Comparison {
    /// The mean cycle's row first ("mean"), then the same without either
    /// cycle's mean over the cycle ("mean_offset_free": the shape of the
    /// curves, apart from a constant offset such as a frame placed
    /// differently), then one per cycle compared.
    pub rows: Vec<RmsRow>,
    /// The simulated mean cycle.
    pub simulated: Vec<ImplantPose>,
    /// Each cycle compared, normalised, in the order of the rows.
    pub per_cycle: Vec<Vec<ImplantPose>>,
    /// Cycles left out (start, end) because their frames do not cover them.
    pub skipped: Vec<(f64, f64)>,
}

/// Compares simulated poses (`times`, `poses`: frames that converged, in
/// time order) with the measured mean cycle, cycle by cycle of `strikes`.
/// Cycles with a gap of more than `max_gap` seconds between simulated frames
/// are skipped; the mean is over the others.
pub fn compare(
    times: &[f64],
    poses: &[ImplantPose],
    strikes: &[f64],
    measured: &[ImplantPose],
    max_gap: f64,
) -> Comparison {
    let mut per = Vec::new();
    let mut skipped = Vec::new();
    for c in cycles(strikes) {
        match normalise_cycle(times, poses, c, max_gap) {
            Some(p) => per.push((c, p)),
            None => skipped.push(c),
        }
    }
    let all: Vec<Vec<ImplantPose>> = per.iter().map(|(_, p)| p.clone()).collect();
    let simulated = mean_cycle(&all);
    let mut rows = Vec::new();
    if !all.is_empty() {
        rows.push(RmsRow {
            cycle: "mean".into(),
            start_s: f64::NAN,
            end_s: f64::NAN,
            rms: to_table_units(rms(&simulated, measured)),
        });
        rows.push(RmsRow {
            cycle: "mean_offset_free".into(),
            start_s: f64::NAN,
            end_s: f64::NAN,
            rms: to_table_units(rms(&without_mean(&simulated), &without_mean(measured))),
        });
    }
    for (k, ((t0, t1), p)) in per.iter().enumerate() {
        rows.push(RmsRow {
            cycle: (k + 1).to_string(),
            start_s: *t0,
            end_s: *t1,
            rms: to_table_units(rms(p, measured)),
        });
    }
    Comparison {
        rows,
        simulated,
        per_cycle: all,
        skipped,
    }
}
