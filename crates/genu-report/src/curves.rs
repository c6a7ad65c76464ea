//! Curves over trials at whole degrees of TF flexion: each trial sampled where
//! its flexion first rises through each whole degree on the downward phase
//! (the sampling genu-eval uses at 20, 45, 60 and 90 deg), then the mean and
//! sample SD over the trials that reach that degree.

use crate::downward_phase;
use crate::svg::{LineStyle, Series, SeriesKind};

/// `y` at every whole degree of TF flexion that `flexion` rises through on
/// its downward phase, linearly interpolated between frames: (degree, value).
/// Only the first rising crossing of a degree counts.
pub fn at_whole_degrees(flexion: &[f64], y: &[f64]) -> Vec<(i64, f64)> {
    let n = downward_phase(flexion).min(y.len());
    let mut out: Vec<(i64, f64)> = Vec::new();
    for i in 1..n {
        let (f0, f1) = (flexion[i - 1], flexion[i]);
        if !(f0.is_finite() && f1.is_finite()) || f1 <= f0 {
            continue;
        }
        let mut b = f0.ceil() as i64;
        while (b as f64) < f1 {
            if !out.iter().any(|(d, _)| *d == b) {
                let s = (b as f64 - f0) / (f1 - f0);
                out.push((b, y[i - 1] + s * (y[i] - y[i - 1])));
            }
            b += 1;
        }
    }
    out.sort_by_key(|(d, _)| *d);
    out
}

/// One whole degree of the band.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BandPoint {
    /// The flexion degree (deg).
    pub flexion_deg: f64,
    /// Mean over the trials at this degree, in the measure's unit.
    pub mean: f64,
    /// Sample SD over trials; NaN with a single trial.
    pub sd: f64,
    /// Trials with a finite value at this degree.
    pub n: usize,
}

/// Mean and SD over trials at each whole degree any of them reaches; each
/// trial given as (flexion per frame, value per frame).
pub fn mean_band(trials: &[(&[f64], &[f64])]) -> Vec<BandPoint> {
    let sampled: Vec<Vec<(i64, f64)>> =
        trials.iter().map(|(f, y)| at_whole_degrees(f, y)).collect();
    let mut degrees: Vec<i64> = sampled.iter().flatten().map(|(d, _)| *d).collect();
    degrees.sort_unstable();
    degrees.dedup();
    degrees
        .into_iter()
        .filter_map(|d| {
            let v: Vec<f64> = sampled
                .iter()
                .filter_map(|s| s.iter().find(|(k, _)| *k == d).map(|(_, v)| *v))
                .filter(|v| v.is_finite())
                .collect();
            if v.is_empty() {
                return None;
            }
            let n = v.len() as f64;
            let mean = v.iter().sum::<f64>() / n;
            let sd = if v.len() > 1 {
                (v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt()
            } else {
                f64::NAN
            };
            Some(BandPoint {
                flexion_deg: d as f64,
                mean,
                sd,
                n: v.len(),
            })
        })
        .collect()
}

/// The band (mean +- SD, where two or more trials contribute) and the bold
/// mean line as plot series.
pub fn band_series(band: &[BandPoint], label: &str, color: &str) -> Vec<Series> {
    let area = band
        .iter()
        .map(|b| {
            if b.sd.is_finite() {
                (b.flexion_deg, b.mean - b.sd, b.mean + b.sd)
            } else {
                (b.flexion_deg, f64::NAN, f64::NAN)
            }
        })
        .collect();
    vec![
        Series {
            label: format!("{label} ± SD"),
            color: color.into(),
            kind: SeriesKind::Band(area),
            style: LineStyle::Normal,
        },
        Series::line(
            format!("{label} mean"),
            color,
            band.iter().map(|b| (b.flexion_deg, b.mean)).collect(),
        )
        .with_style(LineStyle::Bold),
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn whole_degrees_are_interpolated_on_the_first_rise_only() {
        // Rises 0 -> 3.2 along y = 2 f, dips, rises again to 3.5 (the peak), then falls.
        let f = [0.0, 1.5, 3.2, 2.0, 3.5, 1.0];
        let y = [0.0, 3.0, 6.4, 100.0, 7.0, 0.0];
        let s = at_whole_degrees(&f, &y);
        // The second rise through 2 and 3 does not count, nor does the way back down.
        assert_eq!(s.iter().map(|(d, _)| *d).collect::<Vec<_>>(), [0, 1, 2, 3]);
        for (d, v) in s {
            assert!((v - 2.0 * d as f64).abs() < 1e-12, "{d}: {v}");
        }
    }

    #[test]
    fn the_band_is_the_mean_and_sample_sd_of_the_trials_reaching_each_degree() {
        let f1 = [0.0, 10.0];
        let y1 = [0.0, 10.0];
        let f2 = [0.0, 5.0, 4.0];
        let y2 = [2.0, 7.0, 0.0];
        let band = mean_band(&[(&f1, &y1), (&f2, &y2)]);
        // Trial 1 covers 0..=9, trial 2 0..=4 (its peak is at 5).
        assert_eq!(band.len(), 10);
        let b3 = band[3];
        assert_eq!((b3.flexion_deg, b3.n), (3.0, 2));
        assert!((b3.mean - 4.0).abs() < 1e-12, "{b3:?}");
        // Values 3 and 5: sample SD sqrt(2).
        assert!((b3.sd - 2f64.sqrt()).abs() < 1e-12, "{b3:?}");
        let b7 = band[7];
        assert_eq!(b7.n, 1);
        assert!((b7.mean - 7.0).abs() < 1e-12 && b7.sd.is_nan());
    }
}
