//! The summaries of a whole study, from its `frames.csv` in passes that
//! hold one row's frames, or one block of frames over the draws, at a time
//! (memory bounded whatever the number of samples):
//!
//! - which frames converged in every sample (the "common" frames; a frame
//!   that did not converge in some sample is left out of every scalar, so
//!   that all samples' scalars are over the same frames); a missing row (no
//!   frame converged: its MKO failed, or every frame did) has no scalars,
//!   and the indices leave it out (`genu_sensitivity::sobol_indices`);
//! - `scalars.csv`: per row, two scalars of each output measure: its mean
//!   over the common frames (`<measure>_mean`) and its value at the common
//!   frame of largest TF flexion (`<measure>_at_peak_flexion`);
//! - `indices.csv`: per output measure and scalar, per parameter, the Sobol
//!   first-order and total indices (Saltelli plan) or the PRCC (Latin
//!   hypercube), and the parameter's rank (1: the largest total index or
//!   |PRCC|);
//! - `bands.csv`: per frame, over the draws whose frame converged (the A
//!   rows of a Saltelli plan, every row of a Latin hypercube), the count
//!   and each measure's mean, 5 % and 95 % quantiles.
//!
//! The output measures are every measure but TF flexion (driven by MKO).

use std::io::{BufRead, BufReader};
use std::path::Path;

use genu_sensitivity::{band, prcc, sobol_indices, ParameterSpace, Role, SamplePlan};

use super::{num, Study, FRAMES_FILE};
use crate::error::io;
use crate::{PipelineError, Result};

/// Per frame: mean and 5-95 % band of every measure.
pub const BANDS_FILE: &str = "bands.csv";
/// Per row: the scalars of every output measure.
pub const SCALARS_FILE: &str = "scalars.csv";
/// Per output measure and scalar: the parameters' indices and ranks.
pub const INDICES_FILE: &str = "indices.csv";
/// The scalars of a measure per sample, as `scalars.csv` and `indices.csv`
/// name them.
pub const STATISTICS: [&str; 2] = ["mean", "at_peak_flexion"];

/// Most measure values a band pass holds (8 bytes each): 64 MiB.
const BAND_VALUES: usize = 8 << 20;

/// One line of frames.csv.
struct Line {
    row: usize,
    frame: usize,
    time: f64,
    converged: bool,
    values: Vec<f64>,
}

/// The lines of a study's frames.csv, checked: the header the study
/// states, every row's frames in order, numbers everywhere.
fn lines(dir: &Path, study: &Study) -> Result<impl Iterator<Item = Result<Line>>> {
    let path = dir.join(FRAMES_FILE);
    let file = std::fs::File::open(&path).map_err(io("reading", &path))?;
    let mut reader = BufReader::new(file).lines();
    let expected = super::frames_header(study);
    let header = reader
        .next()
        .transpose()
        .map_err(io("reading", &path))?
        .unwrap_or_default();
    if header != expected.trim_end() {
        return Err(PipelineError::Input(format!(
            "{}: the header is not the study's measures",
            path.display()
        )));
    }
    let width = 5 + study.measures.len();
    let frames = study.frames;
    let mut next = 0usize;
    Ok(reader.enumerate().map(move |(i, line)| {
        let bad =
            |m: String| PipelineError::Input(format!("{}: line {}: {m}", path.display(), i + 2));
        let line = line.map_err(io("reading", &path))?;
        let fields: Vec<&str> = line.split(',').collect();
        if fields.len() != width {
            return Err(bad(format!("{} fields for {width} columns", fields.len())));
        }
        let number = |f: &str| -> Result<f64> {
            match f {
                "" => Ok(f64::NAN),
                f => f.parse().map_err(|_| bad(format!("'{f}' is not a number"))),
            }
        };
        let index = |f: &str| -> Result<usize> {
            f.parse().map_err(|_| bad(format!("'{f}' is not an index")))
        };
        let (row, frame) = (index(fields[0])?, index(fields[1])?);
        if (row, frame) != (next / frames, next % frames) {
            return Err(bad(format!(
                "row {row} frame {frame} where row {} frame {} was expected",
                next / frames,
                next % frames
            )));
        }
        next += 1;
        Ok(Line {
            row,
            frame,
            time: number(fields[2])?,
            converged: fields[3] == "1",
            values: fields[5..]
                .iter()
                .map(|f| number(f))
                .collect::<Result<_>>()?,
        })
    }))
}

fn write_text(path: &Path, text: &str) -> Result<()> {
    std::fs::write(path, text).map_err(io("writing", path))
}

/// Writes `bands.csv`, `scalars.csv` and `indices.csv` of the study in `dir`.
pub fn write(dir: &Path, study: &Study, space: &ParameterSpace, plan: &SamplePlan) -> Result<()> {
    let (rows, frames) = (study.rows, study.frames);
    let path = dir.join(FRAMES_FILE);
    // Pass 1: the frames that converged in every row, and the frames' times.
    let mut converged = vec![0usize; frames];
    let mut row_converged = vec![0usize; rows];
    let mut times = vec![f64::NAN; frames];
    let mut seen = 0usize;
    for line in lines(dir, study)? {
        let l = line?;
        converged[l.frame] += usize::from(l.converged);
        if let Some(c) = row_converged.get_mut(l.row) {
            *c += usize::from(l.converged);
        }
        if l.row == 0 {
            times[l.frame] = l.time;
        }
        seen += 1;
    }
    if seen != rows * frames {
        return Err(PipelineError::Input(format!(
            "{}: {seen} lines for {rows} rows of {frames} frames",
            path.display()
        )));
    }
    let missing: Vec<bool> = row_converged.iter().map(|&c| c == 0).collect();
    let ran = missing.iter().filter(|&&m| !m).count();
    let common: Vec<bool> = converged.iter().map(|&c| ran > 0 && c == ran).collect();
    let n_common = common.iter().filter(|&&c| c).count();
    let outputs = &study.measures[1..];
    // Pass 2: per row, the scalars of every output measure.
    let mut scalars: Vec<Vec<f64>> = Vec::with_capacity(rows);
    let mut peak_flexion = Vec::with_capacity(rows);
    let mut sum = vec![0.0; outputs.len()];
    let mut peak: Option<(f64, Vec<f64>)> = None;
    let mut finish = |sum: &mut Vec<f64>, peak: &mut Option<(f64, Vec<f64>)>| {
        let (flex, at) = peak
            .take()
            .unwrap_or((f64::NAN, vec![f64::NAN; outputs.len()]));
        let row_missing = missing[scalars.len()];
        peak_flexion.push(if row_missing { f64::NAN } else { flex });
        scalars.push(
            sum.iter()
                .zip(&at)
                .flat_map(|(s, a)| match row_missing {
                    true => [f64::NAN; 2],
                    false => [s / n_common as f64, *a],
                })
                .collect(),
        );
        sum.iter_mut().for_each(|s| *s = 0.0);
    };
    for line in lines(dir, study)? {
        let l = line?;
        if l.frame == 0 && l.row > 0 {
            finish(&mut sum, &mut peak);
        }
        if !common[l.frame] {
            continue;
        }
        for (s, v) in sum.iter_mut().zip(&l.values[1..]) {
            *s += v;
        }
        if peak.as_ref().is_none_or(|(f, _)| l.values[0] > *f) {
            peak = Some((l.values[0], l.values[1..].to_vec()));
        }
    }
    finish(&mut sum, &mut peak);
    let mut text = "row,peak_TF_flexion_deg".to_string();
    for m in outputs {
        for s in STATISTICS {
            text.push_str(&format!(",{m}_{s}"));
        }
    }
    text.push('\n');
    for (r, (vals, flex)) in scalars.iter().zip(&peak_flexion).enumerate() {
        text.push_str(&format!("{r},{}", num(*flex)));
        for v in vals {
            text.push(',');
            text.push_str(&num(*v));
        }
        text.push('\n');
    }
    write_text(&dir.join(SCALARS_FILE), &text)?;
    say_common(n_common, frames, &converged, rows);
    if ran < rows {
        eprintln!(
            "warning: {} of {rows} rows are missing (no frame converged): left out of the scalars and indices",
            rows - ran
        );
    }
    // A Saltelli estimate needs two base points whose every row ran.
    let k = space.len();
    let complete = match plan.is_saltelli() {
        true => (0..plan.base())
            .filter(|&j| {
                let mut roles = vec![Role::A(j), Role::B(j)];
                roles.extend((0..k).map(|i| Role::AB(j, i)));
                roles.into_iter().all(|r| !missing[plan.row_of(r)])
            })
            .count(),
        false => 0,
    };
    if plan.is_saltelli() && n_common > 0 && complete < 2 {
        eprintln!(
            "warning: {complete} of {} base points have every row: no Sobol indices (indices.csv not written)",
            plan.base()
        );
    } else if n_common > 0 {
        write_indices(dir, study, space, plan, &scalars)?;
    }
    write_bands(dir, study, plan, &times)
}

fn say_common(n_common: usize, frames: usize, converged: &[usize], rows: usize) {
    let missing: usize = converged.iter().map(|&c| rows - c).sum();
    crate::say!(
        "{n_common} of {frames} frames converged in every sample (the scalars' frames); {missing} of {} sample frames did not converge",
        rows * frames
    );
    if n_common == 0 {
        eprintln!("warning: no frame converged in every sample: no scalars, no indices (indices.csv not written)");
    }
}

fn write_indices(
    dir: &Path,
    study: &Study,
    space: &ParameterSpace,
    plan: &SamplePlan,
    scalars: &[Vec<f64>],
) -> Result<()> {
    let k = space.len();
    let saltelli = plan.is_saltelli();
    if !saltelli && plan.draws().len() < k + 3 {
        eprintln!(
            "warning: PRCC over {k} parameters needs at least {} samples, the study has {}: indices.csv not written",
            k + 3,
            plan.draws().len()
        );
        return Ok(());
    }
    let mut text = if saltelli {
        "measure,statistic,parameter,first_order,total,rank\n".to_string()
    } else {
        "measure,statistic,parameter,prcc,rank\n".to_string()
    };
    for (o, m) in study.measures[1..].iter().enumerate() {
        for (s, stat) in STATISTICS.iter().enumerate() {
            let y: Vec<f64> = scalars.iter().map(|r| r[2 * o + s]).collect();
            let fail = |e: genu_sensitivity::SensitivityError| {
                PipelineError::Input(format!("indices of {m} ({stat}): {e}"))
            };
            // Per parameter: the columns, and what it is ranked by.
            let (columns, key): (Vec<Vec<f64>>, Vec<f64>) = if saltelli {
                let ix = sobol_indices(plan, &y).map_err(fail)?;
                let key = ix.total.clone();
                (
                    ix.first
                        .iter()
                        .zip(&ix.total)
                        .map(|(a, b)| vec![*a, *b])
                        .collect(),
                    key,
                )
            } else {
                let r = prcc(plan, &y).map_err(fail)?;
                (
                    r.iter().map(|v| vec![*v]).collect(),
                    r.iter().map(|v| v.abs()).collect(),
                )
            };
            let mut order: Vec<usize> = (0..k).collect();
            order.sort_by(|&a, &b| key[b].total_cmp(&key[a]).then(a.cmp(&b)));
            let mut rank = vec![0; k];
            for (r, &i) in order.iter().enumerate() {
                rank[i] = r + 1;
            }
            for (i, p) in space.parameters().iter().enumerate() {
                text.push_str(&format!("{m},{stat},{}", p.name));
                for v in &columns[i] {
                    text.push(',');
                    text.push_str(&num(*v));
                }
                text.push_str(&format!(",{}\n", rank[i]));
            }
        }
    }
    write_text(&dir.join(INDICES_FILE), &text)
}

fn write_bands(dir: &Path, study: &Study, plan: &SamplePlan, times: &[f64]) -> Result<()> {
    let mut is_draw = vec![false; study.rows];
    for r in plan.draws() {
        is_draw[r] = true;
    }
    let draws = plan.draws().len();
    let width = study.measures.len();
    let block = (BAND_VALUES / (draws * width).max(1)).max(1);
    let mut text = "frame,time_s,converged_samples".to_string();
    for m in &study.measures {
        text.push_str(&format!(",{m}_mean,{m}_p05,{m}_p95"));
    }
    text.push('\n');
    for start in (0..study.frames).step_by(block) {
        let end = (start + block).min(study.frames);
        // values[frame - start][measure]: the draws' values.
        let mut values = vec![vec![Vec::with_capacity(draws); width]; end - start];
        for line in lines(dir, study)? {
            let l = line?;
            if l.converged && is_draw[l.row] && (start..end).contains(&l.frame) {
                for (column, v) in values[l.frame - start].iter_mut().zip(&l.values) {
                    column.push(*v);
                }
            }
        }
        for (f, per) in values.iter().enumerate() {
            text.push_str(&format!(
                "{},{},{}",
                start + f,
                num(times[start + f]),
                per[0].len()
            ));
            for column in per {
                let b = band(column);
                for v in b.map_or([f64::NAN; 3], |b| [b.mean, b.p05, b.p95]) {
                    text.push(',');
                    text.push_str(&num(v));
                }
            }
            text.push('\n');
        }
    }
    write_text(&dir.join(BANDS_FILE), &text)
}
