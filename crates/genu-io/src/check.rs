//! What every reader checks once the numbers are in: labels unique, times
//! finite, increasing and at the declared rate, marker magnitudes that fit the
//! declared unit, ground reactions finite and of a size a person can produce.
//! Each failure names the file, the field and the frame.

use std::path::Path;

use crate::{ForcePlate, IoError, MarkerData};

/// No lab is larger: a marker farther from the origin (m) means a wrong unit.
pub const MAX_MARKER_DISTANCE_M: f64 = 50.0;
/// A body's markers span at least this much (m); less means a wrong unit.
pub const MIN_MARKER_SPAN_M: f64 = 0.02;
/// Far above any ground reaction of a person (about 10 body weights of a
/// heavy subject); more means a wrong unit or a broken channel.
pub const MAX_GROUND_FORCE_N: f64 = 1e5;
/// Relative difference allowed between a declared rate and the time column.
pub const RATE_TOLERANCE: f64 = 0.01;

/// The first label that appears twice, as an error at `location`.
pub(crate) fn unique_labels(path: &Path, location: &str, labels: &[String]) -> Result<(), IoError> {
    for (i, l) in labels.iter().enumerate() {
        if let Some(j) = labels[..i].iter().position(|k| k == l) {
            return Err(IoError::format(
                path,
                location,
                format!(
                    "label '{l}' appears twice (entries {} and {}); which one is meant?",
                    j + 1,
                    i + 1
                ),
            ));
        }
    }
    Ok(())
}

/// Times finite and strictly increasing; with `rate`, their mean step at
/// that rate (within [`RATE_TOLERANCE`]) and every time within half a step
/// of the uniform grid `t0 + i * mean step`. The mean, not the median: exporters round the time
/// column (to whole milliseconds, say, so that 120 Hz steps alternate
/// 0.008 s and 0.009 s), and the grid still catches files whose samples are
/// irregular. The samples themselves are uniform, so derivatives taken at
/// the declared rate are right; only the printed times are rounded.
/// `frame` turns a 0-based row into its name in the file.
pub(crate) fn times(
    path: &Path,
    times: &[f64],
    rate: Option<(&str, f64)>,
    frame: impl Fn(usize) -> String,
) -> Result<(), IoError> {
    if let Some(r) = times.iter().position(|t| !t.is_finite()) {
        return Err(IoError::format(
            path,
            frame(r),
            format!("time {} is not a finite number", times[r]),
        ));
    }
    if let Some(r) = times.windows(2).position(|w| w[1] <= w[0]) {
        return Err(IoError::format(
            path,
            frame(r + 1),
            format!(
                "time {} s does not follow {} s: the time column must increase",
                times[r + 1],
                times[r]
            ),
        ));
    }
    let Some((field, rate)) = rate else {
        return Ok(());
    };
    let Some(dt) = mean_step(times) else {
        return Ok(());
    };
    if ((1.0 / dt) - rate).abs() > RATE_TOLERANCE * rate {
        return Err(IoError::format(
            path,
            field,
            format!(
                "{rate} Hz, but the time column steps {dt:.6} s on average ({:.3} Hz)",
                1.0 / dt
            ),
        ));
    }
    // Off the grid by more than half a step: samples dropped or repeated.
    let off = |i: usize| times[i] - (times[0] + i as f64 * dt);
    if let Some(i) = (0..times.len()).find(|&i| off(i).abs() > 0.5 * dt) {
        return Err(IoError::format(
            path,
            frame(i),
            format!(
                "time {} s is {:.6} s off the uniform grid of the time column's mean step {dt:.6} s (more than half a step): are samples missing or repeated?",
                times[i],
                off(i)
            ),
        ));
    }
    Ok(())
}

/// The median time step, for files without a declared rate (exported
/// ground reactions sometimes end on an uneven step).
pub(crate) fn median_step(times: &[f64]) -> Option<f64> {
    let mut steps: Vec<f64> = times.windows(2).map(|w| w[1] - w[0]).collect();
    steps.sort_by(f64::total_cmp);
    steps.get(steps.len() / 2).copied()
}

/// The mean time step over the column (robust to a time column rounded to
/// fewer digits than the step needs).
pub(crate) fn mean_step(times: &[f64]) -> Option<f64> {
    match times {
        [first, .., last] => Some((last - first) / (times.len() - 1) as f64),
        _ => None,
    }
}

/// Marker magnitudes against the unit the file declares (`unit_field` names
/// where it says so): millimetres read as metres put markers kilometres
/// away, metres read as millimetres squeeze a body into a few millimetres.
pub(crate) fn marker_magnitudes(
    path: &Path,
    markers: &MarkerData,
    unit_field: &str,
    unit: &str,
) -> Result<(), IoError> {
    let mut lo = [f64::INFINITY; 3];
    let mut hi = [f64::NEG_INFINITY; 3];
    let mut seen = vec![false; markers.n_markers()];
    for (f, fr) in markers.frames.iter().enumerate() {
        for (m, p) in fr.iter().enumerate() {
            let Some(p) = p else { continue };
            if p.norm() > MAX_MARKER_DISTANCE_M {
                return Err(IoError::format(
                    path,
                    format!("frame {}, marker '{}'", f + 1, markers.names[m]),
                    format!(
                        "{:.0} m from the origin with {unit_field} '{unit}'; no lab is that large: is the unit wrong (millimetres?)",
                        p.norm()
                    ),
                ));
            }
            seen[m] = true;
            for k in 0..3 {
                lo[k] = lo[k].min(p[k]);
                hi[k] = hi[k].max(p[k]);
            }
        }
    }
    let span = (0..3).map(|k| hi[k] - lo[k]).fold(0.0, f64::max);
    if seen.iter().filter(|s| **s).count() >= 3 && span < MIN_MARKER_SPAN_M {
        return Err(IoError::format(
            path,
            unit_field,
            format!(
                "'{unit}', but all markers lie within {:.4} m of each other over the whole trial: is the unit wrong (metres?)",
                span
            ),
        ));
    }
    Ok(())
}

/// A ground reaction: finite forces and moments, forces of a size a person
/// can produce, at every sample. `sample` names a 0-based sample in the file.
/// (The free moment's size is not bounded: on an unloaded plate it follows
/// a centre of pressure that noise can put anywhere.)
pub(crate) fn ground_reaction(
    path: &Path,
    plate: &ForcePlate,
    sample: impl Fn(usize) -> String,
) -> Result<(), IoError> {
    let checks: [(&str, &[crate::Vec3], f64); 2] = [
        ("force", &plate.force, MAX_GROUND_FORCE_N),
        ("free moment", &plate.free_moment, f64::INFINITY),
    ];
    for (what, values, limit) in checks {
        for (s, v) in values.iter().enumerate() {
            let bad = if !v.iter().all(|x| x.is_finite()) {
                Some(format!("{what} ({}, {}, {}) is not finite", v.x, v.y, v.z))
            } else if v.norm() > limit {
                Some(format!(
                    "{what} of {:.3e} N is beyond any ground reaction of a person (limit {limit:e} N): wrong unit or a broken channel?",
                    v.norm()
                ))
            } else {
                None
            };
            if let Some(message) = bad {
                return Err(IoError::format(
                    path,
                    format!("plate '{}', {}", plate.name, sample(s)),
                    message,
                ));
            }
        }
    }
    Ok(())
}
