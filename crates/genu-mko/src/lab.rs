//! Physical sanity of a trial in the model's ground, before any solving: the
//! plates face the model's vertical (minus gravity), a standing subject
//! stands along it, and no marker sinks below the floor. A lab frame set
//! wrongly (a Z-up C3D read as Y-up) fails here with a hint, instead of
//! fitting a subject lying on its side.

use genu_model::Model;

use crate::trial::TrialData;
use crate::{MkoError, Vec3};

/// Smallest cosine between a plate's upward normal and the model's vertical
/// (about 25 degrees: floors are level, lab axes are not half-way rotated).
pub const MIN_PLATE_ALIGNMENT: f64 = 0.9;
/// A standing subject spans at least this fraction of its largest
/// horizontal extent along the vertical (a person lying down spans far less).
pub const MIN_STANDING_ASPECT: f64 = 0.5;
/// How far below the floor (m) a marker may appear before its frame is
/// flagged (markers sit on the skin, above the sole).
pub const FLOOR_TOLERANCE_M: f64 = 0.03;

const HINT: &str =
    "is lab_frame in trial.toml right (\"y_up\" for OpenSim files, \"z_up\" for most C3D labs)?";

/// The model's vertical: the unit vector against gravity.
pub fn vertical(model: &Model) -> Vec3 {
    -Vec3::from(model.gravity).normalize()
}

/// Checks `data` (a trial as [`crate::load_trial`] returns it) against the
/// model's vertical. Returns, per marker frame, why it is doubtful (a marker
/// below the floor), or an error when the whole trial contradicts the
/// model's vertical: a plate facing elsewhere, a standing subject lying
/// down, most frames below the floor.
pub fn check_lab(
    model: &Model,
    data: &TrialData,
    standing: bool,
) -> Result<Vec<Option<String>>, MkoError> {
    let up = vertical(model);
    let fail = |message: String| MkoError::Trial {
        trial: data.name.clone(),
        message,
    };
    for p in &data.plates {
        let c = p.up.dot(&up);
        if c < MIN_PLATE_ALIGNMENT {
            return Err(fail(format!(
                "plate '{}' faces ({:.2}, {:.2}, {:.2}) in the model's ground, {:.0} deg from the model's vertical ({:.2}, {:.2}, {:.2}): {HINT}",
                p.name,
                p.up.x,
                p.up.y,
                p.up.z,
                c.clamp(-1.0, 1.0).acos().to_degrees(),
                up.x,
                up.y,
                up.z
            )));
        }
    }
    if standing {
        let n = data.markers.n_markers();
        let mean = crate::calibrate::mean_frame(&data.markers.frames, n);
        let pts: Vec<Vec3> = mean.into_iter().flatten().collect();
        let heights: Vec<f64> = pts.iter().map(|p| p.dot(&up)).collect();
        let tall = heights.iter().copied().fold(f64::NEG_INFINITY, f64::max)
            - heights.iter().copied().fold(f64::INFINITY, f64::min);
        let wide = pts
            .iter()
            .enumerate()
            .flat_map(|(i, a)| pts[..i].iter().map(move |b| a - b))
            .map(|d| (d - up * d.dot(&up)).norm())
            .fold(0.0, f64::max);
        if pts.len() >= 3 && tall < MIN_STANDING_ASPECT * wide {
            return Err(fail(format!(
                "the standing subject's markers span {tall:.2} m along the model's vertical but {wide:.2} m across it: the subject lies down; {HINT}"
            )));
        }
    }
    let mut flags = vec![None; data.markers.n_frames()];
    if data.plates.is_empty() {
        return Ok(flags);
    }
    // The floor: the plates' surfaces.
    let floor =
        data.plates.iter().map(|p| p.centre.dot(&up)).sum::<f64>() / data.plates.len() as f64;
    for (f, fr) in data.markers.frames.iter().enumerate() {
        let lowest = fr
            .iter()
            .enumerate()
            .filter_map(|(m, p)| p.map(|p| (m, p.dot(&up) - floor)))
            .min_by(|a, b| a.1.total_cmp(&b.1));
        if let Some((m, h)) = lowest.filter(|(_, h)| *h < -FLOOR_TOLERANCE_M) {
            flags[f] = Some(format!(
                "marker '{}' {:.3} m below the floor (the plates' surface)",
                data.markers.names[m], -h
            ));
        }
    }
    let below = flags.iter().filter(|f| f.is_some()).count();
    if 2 * below > flags.len() {
        let first = flags.iter().flatten().next().cloned().unwrap_or_default();
        return Err(fail(format!(
            "{below} of {} frames have a marker below the floor (first: {first}): {HINT}",
            flags.len()
        )));
    }
    Ok(flags)
}
