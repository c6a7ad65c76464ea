//! Evaluation against an imaging reference (docs/method.md section 9): the clinical
//! measures at fixed tibiofemoral flexion conditions on the downward phase,
//! model mean against reference mean, with the standard error of the
//! difference and ranges of motion.
//!
//! Each trial contributes, per condition it reaches, the measures linearly
//! interpolated where its flexion first rises through the condition angle.
//! Difference = model mean - reference mean; its standard error combines
//! both spreads: sqrt(s_model^2 / n_model + sd_ref^2 / n_ref). ROM is the
//! range of the condition means over the conditions.

use std::path::Path;

use crate::measures::{ClinicalMeasures, Patellar};

/// One reference row: joint (TF, PF, PT), measure (e.g. `AP_mm`), condition
/// (flexion in degrees, or ROM), mean and SD in the measure's unit.
#[derive(Debug, Clone, PartialEq)]
pub struct ReferenceRow {
    /// TF, PF or PT.
    pub joint: String,
    /// The measure with its unit (e.g. `AP_mm`, `IE_deg`).
    pub measure: String,
    /// The flexion condition or ROM.
    pub condition: Condition,
    /// Reference mean, in the measure's unit.
    pub mean: f64,
    /// Reference standard deviation, in the measure's unit.
    pub sd: f64,
}

/// A row's condition: a tibiofemoral flexion angle or the range of motion.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Condition {
    /// At this tibiofemoral flexion (deg) on the downward phase.
    FlexionDeg(f64),
    /// Range of the condition means over the conditions.
    Rom,
}

impl std::fmt::Display for Condition {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Condition::FlexionDeg(d) => write!(f, "{d}"),
            Condition::Rom => write!(f, "ROM"),
        }
    }
}

/// Why a reference table cannot be read.
#[derive(Debug, thiserror::Error)]
pub enum EvaluationError {
    /// The file cannot be read.
    #[error("{file}: {source}")]
    Io {
        /// The file.
        file: String,
        /// The underlying I/O error.
        source: std::io::Error,
    },
    /// A line of the table is malformed.
    #[error("{file}:{line}: {message}")]
    Format {
        /// The file.
        file: String,
        /// Line number (1-based).
        line: usize,
        /// What is wrong with it.
        message: String,
    },
}

/// Reads a reference table (`joint,measure,condition,mean,sd`).
pub fn read_reference(path: &Path) -> Result<Vec<ReferenceRow>, EvaluationError> {
    let file = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|source| EvaluationError::Io {
        file: file.clone(),
        source,
    })?;
    parse_reference(&text, &file)
}

/// Parses a reference table's text (`joint,measure,condition,mean,sd`); `file` names it in errors.
pub fn parse_reference(text: &str, file: &str) -> Result<Vec<ReferenceRow>, EvaluationError> {
    let mut rows = Vec::new();
    let mut lines = text.lines().enumerate();
    let header = lines.next().map(|(_, l)| l.trim()).unwrap_or("");
    if header != "joint,measure,condition,mean,sd" {
        return Err(EvaluationError::Format {
            file: file.into(),
            line: 1,
            message: format!(
                "expected the header joint,measure,condition,mean,sd, found '{header}'"
            ),
        });
    }
    for (i, line) in lines {
        if line.trim().is_empty() {
            continue;
        }
        let f: Vec<&str> = line.split(',').map(str::trim).collect();
        let bad = |m: String| EvaluationError::Format {
            file: file.into(),
            line: i + 1,
            message: m,
        };
        if f.len() != 5 {
            return Err(bad(format!("expected 5 fields, found {}", f.len())));
        }
        if measure_value(f[0], f[1], &ClinicalMeasures::default()).is_none() {
            return Err(bad(format!("unknown measure {} {}", f[0], f[1])));
        }
        let condition = if f[2].eq_ignore_ascii_case("ROM") {
            Condition::Rom
        } else {
            Condition::FlexionDeg(f[2].parse().map_err(|_| {
                bad(format!(
                    "condition '{}' is neither a flexion angle nor ROM",
                    f[2]
                ))
            })?)
        };
        let num = |s: &str| {
            s.parse::<f64>()
                .map_err(|_| bad(format!("'{s}' is not a number")))
        };
        rows.push(ReferenceRow {
            joint: f[0].into(),
            measure: f[1].into(),
            condition,
            mean: num(f[3])?,
            sd: num(f[4])?,
        });
    }
    Ok(rows)
}

/// The value of `measure` (e.g. "AP_mm") of `joint` in report units
/// ([`ClinicalMeasures::value`]).
pub fn measure_value(joint: &str, measure: &str, m: &ClinicalMeasures) -> Option<f64> {
    m.value(joint, measure)
}

/// The measures where flexion (rad) first rises through `angle` (rad),
/// linearly interpolated between frames; None if the trial never gets there.
pub fn at_flexion(series: &[ClinicalMeasures], angle: f64) -> Option<ClinicalMeasures> {
    let w = series
        .windows(2)
        .find(|w| w[0].tf.flexion <= angle && w[1].tf.flexion > angle)?;
    let s = (angle - w[0].tf.flexion) / (w[1].tf.flexion - w[0].tf.flexion);
    let lerp = |a: f64, b: f64| a + s * (b - a);
    let lp = |a: &Patellar, b: &Patellar| Patellar {
        ml: lerp(a.ml, b.ml),
        ap: lerp(a.ap, b.ap),
        si: lerp(a.si, b.si),
        fe: lerp(a.fe, b.fe),
        aa: lerp(a.aa, b.aa),
        ie: lerp(a.ie, b.ie),
    };
    let (a, b) = (&w[0], &w[1]);
    Some(ClinicalMeasures {
        tf: crate::measures::Tibiofemoral {
            flexion: angle,
            ml: lerp(a.tf.ml, b.tf.ml),
            ap: lerp(a.tf.ap, b.tf.ap),
            si: lerp(a.tf.si, b.tf.si),
            aa: lerp(a.tf.aa, b.tf.aa),
            ie: lerp(a.tf.ie, b.tf.ie),
        },
        pf: lp(&a.pf, &b.pf),
        pt: lp(&a.pt, &b.pt),
    })
}

/// One row of the evaluation table.
#[derive(Debug, Clone, PartialEq)]
pub struct EvaluationRow {
    /// TF, PF or PT.
    pub joint: String,
    /// The measure with its unit (e.g. `AP_mm`).
    pub measure: String,
    /// The flexion condition or ROM.
    pub condition: Condition,
    /// Trials that reached the condition.
    pub n_model: usize,
    /// Mean over the trials, in the measure's unit.
    pub model_mean: f64,
    /// Standard deviation over the trials.
    pub model_sd: f64,
    /// The reference's mean.
    pub reference_mean: f64,
    /// The reference's standard deviation.
    pub reference_sd: f64,
    /// Model mean - reference mean.
    pub difference: f64,
    /// Standard error of the difference (NaN when neither spread is known).
    pub standard_error: f64,
}

fn mean_sd(v: &[f64]) -> (f64, f64) {
    let n = v.len() as f64;
    let mean = v.iter().sum::<f64>() / n;
    let sd = if v.len() > 1 {
        (v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt()
    } else {
        f64::NAN
    };
    (mean, sd)
}

/// The flexion conditions (deg) of the reference, ascending.
fn flexion_conditions(reference: &[ReferenceRow]) -> Vec<f64> {
    let mut c: Vec<f64> = reference
        .iter()
        .filter_map(|r| match r.condition {
            Condition::FlexionDeg(d) => Some(d),
            Condition::Rom => None,
        })
        .collect();
    c.sort_by(f64::total_cmp);
    c.dedup();
    c
}

/// Per trial, the measures at each condition it reaches.
fn sample(
    trials: &[Vec<ClinicalMeasures>],
    conditions: &[f64],
) -> Vec<Vec<Option<ClinicalMeasures>>> {
    trials
        .iter()
        .map(|t| {
            conditions
                .iter()
                .map(|&c| at_flexion(t, c.to_radians()))
                .collect()
        })
        .collect()
}

/// Standard error of a difference of means: sqrt(s_m^2 / n_m + s_r^2 / n_r);
/// an unknown model spread (one trial) counts as zero, NaN when neither is known.
fn standard_error(s_m: f64, n_m: usize, s_r: f64, n_reference: usize) -> f64 {
    if n_m == 0 || !(s_m.is_finite() || s_r > 0.0) {
        return f64::NAN;
    }
    let a = if s_m.is_finite() {
        s_m * s_m / n_m as f64
    } else {
        0.0
    };
    (a + s_r * s_r / n_reference.max(1) as f64).sqrt()
}

/// Evaluates trials (each a series of measures over its frames) against the
/// reference; `n_reference` is the number of subjects behind the reference.
pub fn evaluate(
    trials: &[Vec<ClinicalMeasures>],
    reference: &[ReferenceRow],
    n_reference: usize,
) -> Vec<EvaluationRow> {
    let mut rows = Vec::new();
    let conditions = flexion_conditions(reference);
    let at = sample(trials, &conditions);
    for r in reference {
        let (values, rom_means): (Vec<f64>, Vec<f64>) = match r.condition {
            Condition::FlexionDeg(d) => {
                let k = conditions
                    .iter()
                    .position(|&c| c == d)
                    .expect("condition listed");
                (
                    at.iter()
                        .filter_map(|t| t[k].as_ref())
                        .filter_map(|m| measure_value(&r.joint, &r.measure, m))
                        .collect(),
                    vec![],
                )
            }
            Condition::Rom => {
                // Range of the condition means over the conditions.
                let means: Vec<f64> = (0..conditions.len())
                    .filter_map(|k| {
                        let v: Vec<f64> = at
                            .iter()
                            .filter_map(|t| t[k].as_ref())
                            .filter_map(|m| measure_value(&r.joint, &r.measure, m))
                            .collect();
                        (!v.is_empty()).then(|| mean_sd(&v).0)
                    })
                    .collect();
                (vec![], means)
            }
        };
        let (n, mean, sd) = match r.condition {
            Condition::Rom if rom_means.len() >= 2 => {
                let (lo, hi) = rom_means
                    .iter()
                    .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), &v| {
                        (l.min(v), h.max(v))
                    });
                (rom_means.len(), hi - lo, f64::NAN)
            }
            Condition::FlexionDeg(_) if !values.is_empty() => {
                let (m, s) = mean_sd(&values);
                (values.len(), m, s)
            }
            _ => (0, f64::NAN, f64::NAN),
        };
        rows.push(EvaluationRow {
            joint: r.joint.clone(),
            measure: r.measure.clone(),
            condition: r.condition,
            n_model: n,
            model_mean: mean,
            model_sd: sd,
            reference_mean: r.mean,
            reference_sd: r.sd,
            difference: mean - r.mean,
            standard_error: standard_error(sd, n, r.sd, n_reference),
        });
    }
    rows
}

/// One row of the offset-free table: a measure's change from the first
/// (lowest) flexion condition of the reference to a later one, the model's
/// against the reference's. A constant offset between the model and the
/// reference (e.g. from different anatomical frame definitions) cancels.
#[derive(Debug, Clone, PartialEq)]
pub struct OffsetFreeRow {
    /// Joint (TF, PF, PT).
    pub joint: String,
    /// Measure with its unit (e.g. `AP_mm`).
    pub measure: String,
    /// The later condition (deg of TF flexion).
    pub condition: f64,
    /// The first condition the changes are taken from (deg).
    pub base: f64,
    /// Trials that reached both conditions.
    pub n_model: usize,
    /// Mean over those trials of value(condition) - value(base).
    pub model_change: f64,
    /// SD of the trials' changes (NaN for one trial).
    pub model_change_sd: f64,
    /// Reference mean(condition) - mean(base).
    pub reference_change: f64,
    /// Upper estimate of the SD of the reference's change: the two
    /// conditions' SDs combined in quadrature (exact for uncorrelated
    /// conditions; the paired SD is not in the table, and a subject's values
    /// at two angles are usually positively correlated, which makes it smaller).
    pub reference_change_sd_max: f64,
    /// model_change - reference_change.
    pub difference: f64,
    /// Standard error of the difference from model_change_sd and
    /// reference_change_sd_max, so also an upper estimate.
    pub standard_error_max: f64,
}

/// The offset-free evaluation: per measure of the reference and each of its
/// flexion conditions after the first, the change from the first condition
/// (paired within each trial) against the reference's change.
pub fn evaluate_offset_free(
    trials: &[Vec<ClinicalMeasures>],
    reference: &[ReferenceRow],
    n_reference: usize,
) -> Vec<OffsetFreeRow> {
    let conditions = flexion_conditions(reference);
    let Some(&base) = conditions.first() else {
        return Vec::new();
    };
    let at = sample(trials, &conditions);
    let flexion_row = |r: &ReferenceRow, d: f64| {
        reference.iter().find(|b| {
            b.joint == r.joint && b.measure == r.measure && b.condition == Condition::FlexionDeg(d)
        })
    };
    let mut rows = Vec::new();
    for r in reference {
        let Condition::FlexionDeg(d) = r.condition else {
            continue;
        };
        let Some(b) = flexion_row(r, base).filter(|_| d != base) else {
            continue;
        };
        let k = conditions
            .iter()
            .position(|&c| c == d)
            .expect("condition listed");
        let value = |m: &Option<ClinicalMeasures>| {
            m.as_ref()
                .and_then(|m| measure_value(&r.joint, &r.measure, m))
        };
        let changes: Vec<f64> = at
            .iter()
            .filter_map(|t| Some(value(&t[k])? - value(&t[0])?))
            .collect();
        let (model_change, model_change_sd) = if changes.is_empty() {
            (f64::NAN, f64::NAN)
        } else {
            mean_sd(&changes)
        };
        let reference_change = r.mean - b.mean;
        let reference_change_sd_max = r.sd.hypot(b.sd);
        rows.push(OffsetFreeRow {
            joint: r.joint.clone(),
            measure: r.measure.clone(),
            condition: d,
            base,
            n_model: changes.len(),
            model_change,
            model_change_sd,
            reference_change,
            reference_change_sd_max,
            difference: model_change - reference_change,
            standard_error_max: standard_error(
                model_change_sd,
                changes.len(),
                reference_change_sd_max,
                n_reference,
            ),
        });
    }
    rows
}

/// A number as a CSV cell: four decimals, empty when not finite.
fn cell(v: f64) -> String {
    if v.is_finite() {
        format!("{v:.4}")
    } else {
        String::new()
    }
}

/// CSV text: the header, then one line per row of cells.
fn csv_text(header: &str, rows: impl Iterator<Item = Vec<String>>) -> String {
    let mut s = format!("{header}\n");
    for r in rows {
        s.push_str(&r.join(","));
        s.push('\n');
    }
    s
}

/// The header of [`to_csv`].
pub const CSV_HEADER: &str = "joint,measure,condition,n_model,model_mean,model_sd,reference_mean,reference_sd,difference,standard_error";

/// The table as CSV text.
pub fn to_csv(rows: &[EvaluationRow]) -> String {
    csv_text(
        CSV_HEADER,
        rows.iter().map(|r| {
            let mut c = vec![
                r.joint.clone(),
                r.measure.clone(),
                r.condition.to_string(),
                r.n_model.to_string(),
            ];
            c.extend(
                [
                    r.model_mean,
                    r.model_sd,
                    r.reference_mean,
                    r.reference_sd,
                    r.difference,
                    r.standard_error,
                ]
                .map(cell),
            );
            c
        }),
    )
}

/// The header of [`offset_free_to_csv`].
pub const OFFSET_FREE_CSV_HEADER: &str = "joint,measure,condition,base_condition,n_model,model_change,model_change_sd,reference_change,reference_change_sd_max,difference,standard_error_max";

/// The offset-free table as CSV text (`evaluation_offset_free.csv`):
/// conditions in degrees, changes in the measure's unit, empty cells where
/// not defined.
pub fn offset_free_to_csv(rows: &[OffsetFreeRow]) -> String {
    csv_text(
        OFFSET_FREE_CSV_HEADER,
        rows.iter().map(|r| {
            let mut c = vec![
                r.joint.clone(),
                r.measure.clone(),
                r.condition.to_string(),
                r.base.to_string(),
                r.n_model.to_string(),
            ];
            c.extend(
                [
                    r.model_change,
                    r.model_change_sd,
                    r.reference_change,
                    r.reference_change_sd_max,
                    r.difference,
                    r.standard_error_max,
                ]
                .map(cell),
            );
            c
        }),
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::measures::Tibiofemoral;

    const REFERENCE: &str = "joint,measure,condition,mean,sd\nTF,AP_mm,20,1.3,2.57\nTF,AP_mm,45,6.86,3.94\nTF,AP_mm,ROM,12.75,2.43\nPF,FE_deg,45,-16.75,6.74\n";

    /// A lunge to `depth` degrees and back, with AP = 0.2 mm per degree + offset.
    fn lunge(depth: f64, offset_mm: f64) -> Vec<ClinicalMeasures> {
        let n = 101;
        (0..n)
            .map(|i| {
                let phase = i as f64 / (n - 1) as f64;
                let flex = depth * (std::f64::consts::PI * phase).sin();
                ClinicalMeasures {
                    tf: Tibiofemoral {
                        flexion: flex.to_radians(),
                        ap: (0.2 * flex + offset_mm) * 1e-3,
                        ..Default::default()
                    },
                    pf: Patellar {
                        fe: (-0.4 * flex).to_radians(),
                        ..Default::default()
                    },
                    ..Default::default()
                }
            })
            .collect()
    }

    #[test]
    fn table_follows_the_outputs() {
        let reference = parse_reference(REFERENCE, "ref.csv").unwrap();
        let trials = vec![lunge(50.0, 0.0), lunge(90.0, 1.0)];
        let rows = evaluate(&trials, &reference, 4);
        let ap20 = &rows[0];
        assert_eq!(ap20.n_model, 2);
        assert!((ap20.model_mean - 4.5).abs() < 1e-3, "{}", ap20.model_mean);
        assert!((ap20.difference - 3.2).abs() < 1e-3);
        let se = ((0.5f64.powi(2) * 2.0) / 2.0 + 2.57f64.powi(2) / 4.0).sqrt();
        assert!(
            (ap20.standard_error - se).abs() < 1e-3,
            "{} vs {se}",
            ap20.standard_error
        );
        // ROM over the condition means (20 and 45 deg): 45*0.2+0.5 - (20*0.2+0.5) = 5.
        assert!(
            (rows[2].model_mean - 5.0).abs() < 1e-3,
            "{}",
            rows[2].model_mean
        );
        assert!((rows[3].model_mean - -18.0).abs() < 1e-3);

        // Change one output value: the frame where the second trial passes 20 deg.
        let mut changed = trials.clone();
        let k = changed[1]
            .windows(2)
            .position(|w| {
                w[0].tf.flexion <= 20f64.to_radians() && w[1].tf.flexion > 20f64.to_radians()
            })
            .unwrap();
        changed[1][k].tf.ap += 0.01;
        changed[1][k + 1].tf.ap += 0.01;
        let rows2 = evaluate(&changed, &reference, 4);
        assert!(
            (rows2[0].model_mean - (ap20.model_mean + 5.0)).abs() < 1e-6,
            "the table must follow the outputs"
        );
        assert_eq!(rows2[1], rows[1], "other conditions unchanged");
    }

    /// A constant offset of the model cancels in the offset-free table;
    /// the changes are paired within each trial.
    #[test]
    fn offset_free_changes_cancel_a_constant_offset() {
        let reference = parse_reference(REFERENCE, "ref.csv").unwrap();
        let rows = evaluate_offset_free(&[lunge(50.0, 0.0), lunge(90.0, 7.0)], &reference, 4);
        // Only TF AP has both 20 and 45 deg; PF FE has no 20 deg row.
        assert_eq!(rows.len(), 1, "{rows:?}");
        let r = &rows[0];
        assert_eq!((r.condition, r.base, r.n_model), (45.0, 20.0, 2));
        // 0.2 mm per degree over 25 deg, whatever each trial's offset.
        assert!((r.model_change - 5.0).abs() < 1e-3, "{}", r.model_change);
        assert!(r.model_change_sd.abs() < 1e-3);
        assert!((r.reference_change - 5.56).abs() < 1e-9);
        assert!((r.difference - (5.0 - 5.56)).abs() < 1e-3);
        assert!((r.reference_change_sd_max - 2.57f64.hypot(3.94)).abs() < 1e-9);
        let csv = offset_free_to_csv(&rows);
        assert!(csv.starts_with(OFFSET_FREE_CSV_HEADER), "{csv}");
        assert!(csv.contains("TF,AP_mm,45,20,2,5.0000,"), "{csv}");
    }

    #[test]
    fn unknown_measure_is_rejected_with_its_line() {
        let err = parse_reference(
            "joint,measure,condition,mean,sd\nTF,XX_mm,20,1,1\n",
            "r.csv",
        )
        .unwrap_err()
        .to_string();
        assert!(err.contains("r.csv:2") && err.contains("XX_mm"), "{err}");
    }
}
