//! The evaluation report (docs/method.md section 9): one self-contained `report.html`
//! built from a results folder written by the main job. It reads only the
//! files on disk, so `genu report` rebuilds it without recomputing, and the
//! table shown is the one in `evaluation.csv`, not a copy held elsewhere.
//!
//! Layout read from the results folder (any of it may be missing: its
//! section then says "Not yet computed"; a file that cannot be read shows its
//! error in its section and in the list of problems at the top, and the rest
//! of the report is still built):
//! - `run.toml` (run metadata and per-trial timings)
//! - `<trial folder>/<trial>_clinical_measures.csv` (time_s, TF_flexion_deg, ...)
//! - `<trial folder>/mko/<trial>_mko_marker_errors.sto`
//! - `evaluation.csv` and `evaluation_offset_free.csv` (from genu-eval)
//! - FDK outputs `<trial folder>/<trial>_{contact_forces,ligament_forces,muscle_forces,fdk_status}.csv`
//! - `dynamic_mri/<condition>_measures.csv` and `dynamic_mri/rms.csv`
//! - `fluoroscopy/rms.csv` and `fluoroscopy/cycles.csv` (`genu validate fluoroscopy`)
//! - `jam/rms.csv` and `jam/<case>_compared.csv` (`genu validate jam`)

pub mod curves;
pub mod jam;
pub mod sections;
pub mod svg;

use std::fmt::Write;
use std::path::{Path, PathBuf};

use genu_eval::evaluation::{Condition, ReferenceRow};
use genu_eval::measures::Measure;
use svg::{escape, LineStyle, Plot, Series, SeriesKind};

/// Why a results file cannot be read.
#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    /// The file cannot be read.
    #[error("{file}: {source}")]
    Io {
        /// The file.
        file: String,
        /// The underlying I/O error.
        source: std::io::Error,
    },
    /// A line of a CSV file is malformed.
    #[error("{file}:{line}: {message}")]
    Format {
        /// The file.
        file: String,
        /// Line number (1-based).
        line: usize,
        /// What is wrong with it.
        message: String,
    },
    /// An OpenSim table (marker errors) cannot be read.
    #[error(transparent)]
    Sto(#[from] genu_io::IoError),
}

fn io_err(path: &Path) -> impl FnOnce(std::io::Error) -> ReportError + '_ {
    move |source| ReportError::Io {
        file: path.display().to_string(),
        source,
    }
}

/// The 17 clinical measures plotted against TF flexion (the measures'
/// one list, genu_kinematics::measures, without flexion).
pub const MEASURES: &[Measure] = genu_eval::measures::SECONDARY_MEASURES;

/// The file that marks a results folder incomplete (being written, or left
/// by a stopped run): such a folder never enters the report.
pub const INCOMPLETE_MARKER: &str = "INCOMPLETE";

/// Per-trial files by name suffix; a trial is any `<trial><suffix>` found.
pub const CLINICAL_MEASURES: &str = "_clinical_measures.csv";
/// Suffix of a trial's contact forces.
pub const CONTACT_FORCES: &str = "_contact_forces.csv";
/// Suffix of a trial's ligament forces (bundles summed per ligament).
pub const LIGAMENT_FORCES: &str = "_ligament_forces.csv";
/// Suffix of a trial's muscle forces.
pub const MUSCLE_FORCES: &str = "_muscle_forces.csv";
/// Suffix of a trial's FDK status (convergence, residuals, validity).
pub const FDK_STATUS: &str = "_fdk_status.csv";
/// Every per-trial file suffix the report reads.
pub const TRIAL_FILES: [&str; 5] = [
    CLINICAL_MEASURES,
    CONTACT_FORCES,
    LIGAMENT_FORCES,
    MUSCLE_FORCES,
    FDK_STATUS,
];

pub(crate) const PALETTE: [&str; 8] = [
    "#1f77b4", "#ff7f0e", "#2ca02c", "#9467bd", "#8c564b", "#e377c2", "#17becf", "#7f7f7f",
];
/// Ten distinguishable colours for the ten largest muscle forces.
pub(crate) const PALETTE10: [&str; 10] = [
    "#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2", "#7f7f7f",
    "#bcbd22", "#17becf",
];
pub(crate) const REFERENCE_COLOR: &str = "#d62728";
pub(crate) const MODEL_COLOR: &str = "#1f77b4";
pub(crate) const TRIAL_COLOR: &str = "#555555";

/// A numeric CSV table with a header line.
#[derive(Debug, Clone, PartialEq)]
pub struct NumTable {
    /// Column names, in order.
    pub header: Vec<String>,
    /// Rows of values (NaN for empty cells and `NaN`).
    pub rows: Vec<Vec<f64>>,
}

impl NumTable {
    /// The column named `name`, if present.
    pub fn column(&self, name: &str) -> Option<Vec<f64>> {
        let i = self.header.iter().position(|h| h == name)?;
        Some(
            self.rows
                .iter()
                .map(|r| r.get(i).copied().unwrap_or(f64::NAN))
                .collect(),
        )
    }
}

/// A CSV text split into its header and its non-empty records, each with
/// its line number (fields trimmed; no quoting, as genu writes them).
pub(crate) fn csv_records(text: &str) -> (Vec<String>, Vec<(usize, Vec<String>)>) {
    let mut lines = text.lines();
    let header = lines
        .next()
        .unwrap_or("")
        .split(',')
        .map(|s| s.trim().to_string())
        .collect();
    let records = lines
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty())
        .map(|(i, l)| (i + 2, l.split(',').map(|s| s.trim().to_string()).collect()))
        .collect();
    (header, records)
}

/// Reads a numeric CSV (header, then numbers; `NaN` allowed).
pub fn read_num_csv(path: &Path) -> Result<NumTable, ReportError> {
    let text = std::fs::read_to_string(path).map_err(io_err(path))?;
    let file = path.display().to_string();
    let (header, records) = csv_records(&text);
    let mut rows = Vec::new();
    for (line, fields) in records {
        // An empty cell is a missing value (as spreadsheets and genu_io's
        // CSV writer have it for NaN).
        let row: Result<Vec<f64>, _> = fields
            .iter()
            .map(|s| {
                if s.is_empty() {
                    Ok(f64::NAN)
                } else {
                    s.parse::<f64>()
                }
            })
            .collect();
        let row = row.map_err(|e| ReportError::Format {
            file: file.clone(),
            line,
            message: format!("not a number: {e}"),
        })?;
        if row.len() != header.len() {
            return Err(ReportError::Format {
                file: file.clone(),
                line,
                message: format!("{} fields, header has {}", row.len(), header.len()),
            });
        }
        rows.push(row);
    }
    Ok(NumTable { header, rows })
}

/// One trial's outputs found in the results folder.
#[derive(Debug, Clone)]
pub struct TrialResults {
    /// The trial folder name (e.g. `synthetic_lunges`).
    pub folder: String,
    /// The trial name (e.g. `lunge_45`).
    pub name: String,
    /// The trial folder inside the results folder.
    pub dir: PathBuf,
    /// The clinical measures, or why they are not there (missing or
    /// unreadable); frames that are not valid hold NaN.
    pub measures: Result<NumTable, String>,
    /// `mko/<trial>_mko_marker_errors.sto`, if present.
    pub marker_errors: Option<PathBuf>,
    /// Per frame, whether it is valid: the `valid` column of its FDK status
    /// file (None without one, or in files written before the checks: every
    /// frame counts).
    pub valid: Option<Vec<bool>>,
}

impl TrialResults {
    /// Lunge trials are the ones evaluated against the lunge reference.
    pub fn is_lunge(&self) -> bool {
        self.name.starts_with("lunge")
    }

    /// The trial's `<trial><suffix>` file when it exists.
    pub fn file(&self, suffix: &str) -> Option<PathBuf> {
        let p = self.dir.join(format!("{}{suffix}", self.name));
        p.is_file().then_some(p)
    }

    /// A short key for plot ids: `<folder>_<trial>`.
    pub fn key(&self) -> String {
        format!("{}_{}", self.folder, self.name)
    }

    /// `tab` (one row per frame) with every value but time and flexion NaN
    /// in the frames that are not valid, so that bands, lines and peaks
    /// leave them out (a line breaks there).
    pub fn masked(&self, mut tab: NumTable) -> NumTable {
        let Some(valid) = &self.valid else {
            return tab;
        };
        let keep: Vec<bool> = tab
            .header
            .iter()
            .map(|h| h == "time_s" || h == "TF_flexion_deg")
            .collect();
        for (row, ok) in tab.rows.iter_mut().zip(valid) {
            if !ok {
                for (v, k) in row.iter_mut().zip(&keep) {
                    if !k {
                        *v = f64::NAN;
                    }
                }
            }
        }
        tab
    }
}

/// Every trial with at least one of the per-trial files in a sub-folder of
/// the results folder, sorted by folder and name; folders marked
/// [`INCOMPLETE_MARKER`] are left out.
pub fn find_trials(results: &Path) -> Result<Vec<TrialResults>, ReportError> {
    let mut folders: Vec<PathBuf> = std::fs::read_dir(results)
        .map_err(io_err(results))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.is_dir() && !p.join(INCOMPLETE_MARKER).exists())
        .collect();
    folders.sort();
    let mut out = Vec::new();
    for dir in folders {
        let folder = dir
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        let mut names: Vec<String> = std::fs::read_dir(&dir)
            .map_err(io_err(&dir))?
            .filter_map(|e| e.ok().map(|e| e.file_name().to_string_lossy().into_owned()))
            .filter_map(|f| {
                TRIAL_FILES
                    .iter()
                    .find_map(|s| f.strip_suffix(s).map(str::to_string))
            })
            .collect();
        names.sort();
        names.dedup();
        for name in names {
            let cm = dir.join(format!("{name}{CLINICAL_MEASURES}"));
            let status = dir.join(format!("{name}{FDK_STATUS}"));
            // An unreadable status file shows its error in its own section.
            let valid = read_num_csv(&status)
                .ok()
                .and_then(|t| t.column("valid"))
                .map(|v| v.iter().map(|x| *x == 1.0).collect());
            let mut trial = TrialResults {
                folder: folder.clone(),
                name,
                dir: dir.clone(),
                measures: Err(format!("{}: not yet computed", cm.display())),
                marker_errors: None,
                valid,
            };
            if cm.is_file() {
                trial.measures = read_num_csv(&cm)
                    .map(|t| trial.masked(t))
                    .map_err(|e| e.to_string());
            }
            let me = dir
                .join("mko")
                .join(format!("{}_mko_marker_errors.sto", trial.name));
            trial.marker_errors = me.is_file().then_some(me);
            out.push(trial);
        }
    }
    Ok(out)
}

/// One row of `evaluation.csv`, kept as text so the report shows what the
/// file says.
#[derive(Debug, Clone, PartialEq)]
pub struct EvalRow {
    /// TF, PF or PT.
    pub joint: String,
    /// The measure with its unit (e.g. `AP_mm`).
    pub measure: String,
    /// The condition: a flexion angle (deg) or ROM.
    pub condition: String,
    /// The remaining columns, as the file writes them.
    pub fields: Vec<String>,
}

/// The evaluation files of a results folder and their headers (as genu-eval writes them).
pub const EVALUATION_FILE: &str = "evaluation.csv";
/// The header of [`EVALUATION_FILE`].
pub const EVAL_HEADER: &str = genu_eval::evaluation::CSV_HEADER;
/// The offset-free evaluation: each measure's change from the reference's
/// first flexion condition against the reference's change.
pub const OFFSET_FREE_FILE: &str = "evaluation_offset_free.csv";
/// The header of [`OFFSET_FREE_FILE`].
pub const OFFSET_FREE_HEADER: &str = genu_eval::evaluation::OFFSET_FREE_CSV_HEADER;

/// Reads an evaluation table whose first three columns are joint, measure
/// and condition and whose header must be `header`.
pub fn read_evaluation(path: &Path, header: &str) -> Result<Vec<EvalRow>, ReportError> {
    let text = std::fs::read_to_string(path).map_err(io_err(path))?;
    let file = path.display().to_string();
    let expected: Vec<&str> = header.split(',').collect();
    let (found, records) = csv_records(&text);
    if found != expected {
        return Err(ReportError::Format {
            file,
            line: 1,
            message: format!("expected header {header}"),
        });
    }
    let mut rows = Vec::new();
    for (line, f) in records {
        if f.len() != expected.len() {
            return Err(ReportError::Format {
                file: file.clone(),
                line,
                message: format!("{} fields, expected {}", f.len(), expected.len()),
            });
        }
        rows.push(EvalRow {
            joint: f[0].clone(),
            measure: f[1].clone(),
            condition: f[2].clone(),
            fields: f[3..].to_vec(),
        });
    }
    Ok(rows)
}

/// Frames of the downward phase: from the start to the first frame of
/// maximum flexion (the evaluation also samples flexion on its way up).
pub fn downward_phase(flexion: &[f64]) -> usize {
    let mut best = 0;
    for (i, f) in flexion.iter().enumerate() {
        if f.is_finite() && (!flexion[best].is_finite() || *f > flexion[best]) {
            best = i;
        }
    }
    best + 1
}

/// What the report is built from. Files other than the clinical measures,
/// the evaluation and the reference are read by their sections.
#[derive(Debug, Clone)]
pub struct Inputs {
    /// The results folder.
    pub results: PathBuf,
    /// Every trial found in the results folder.
    pub trials: Vec<TrialResults>,
    /// `evaluation.csv`, if present: its rows or why they could not be read.
    pub evaluation: Option<Result<Vec<EvalRow>, String>>,
    /// `evaluation_offset_free.csv`, likewise.
    pub offset_free: Option<Result<Vec<EvalRow>, String>>,
    /// The reference table named (its path) and its rows, or why they could not be read.
    pub reference: Option<(PathBuf, Result<Vec<ReferenceRow>, String>)>,
}

/// Reads everything the report shows from `results` and the optional
/// reference table. Fails only when the results folder itself cannot be read.
pub fn gather(results: &Path, reference: Option<&Path>) -> Result<Inputs, ReportError> {
    let trials = find_trials(results)?;
    let table = |name: &str, header: &str| {
        let path = results.join(name);
        path.is_file()
            .then(|| read_evaluation(&path, header).map_err(|e| e.to_string()))
    };
    let evaluation = table(EVALUATION_FILE, EVAL_HEADER);
    let offset_free = table(OFFSET_FREE_FILE, OFFSET_FREE_HEADER);
    let reference = reference.map(|p| {
        (
            p.to_path_buf(),
            genu_eval::evaluation::read_reference(p).map_err(|e| e.to_string()),
        )
    });
    Ok(Inputs {
        results: results.to_path_buf(),
        trials,
        evaluation,
        offset_free,
        reference,
    })
}

pub(crate) fn unit_of(measure: &str) -> &str {
    if measure.ends_with("_mm") {
        "mm"
    } else if measure.ends_with("_deg") {
        "deg"
    } else {
        ""
    }
}

/// Days since 1970-01-01 to a civil date (proleptic Gregorian).
fn civil_from_days(z: i64) -> (i64, u32, u32) {
    let z = z + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = (doy - (153 * mp + 2) / 5 + 1) as u32;
    let m = if mp < 10 { mp + 3 } else { mp - 9 } as u32;
    (yoe + era * 400 + if m <= 2 { 1 } else { 0 }, m, d)
}

/// The current UTC date and seconds of the day.
fn utc_parts() -> ((i64, u32, u32), i64) {
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_secs() as i64)
        .unwrap_or(0);
    (
        civil_from_days(secs.div_euclid(86_400)),
        secs.rem_euclid(86_400),
    )
}

/// The current UTC time as `YYYY-MM-DD HH:MM UTC`.
pub fn utc_now() -> String {
    let ((y, m, d), s) = utc_parts();
    format!(
        "{y:04}-{m:02}-{d:02} {:02}:{:02} UTC",
        s / 3600,
        (s % 3600) / 60
    )
}

/// The current UTC time in RFC 3339 (`YYYY-MM-DDTHH:MM:SSZ`).
pub fn utc_rfc3339() -> String {
    let ((y, m, d), s) = utc_parts();
    format!(
        "{y:04}-{m:02}-{d:02}T{:02}:{:02}:{:02}Z",
        s / 3600,
        (s % 3600) / 60,
        s % 60
    )
}

/// The sign conventions, as in the README's "Units and conventions".
const CONVENTIONS: &str = "<p>SI inside (m, kg, N, rad, s); millimetres and degrees only in reports and where a file format says so.</p>
<p>Clinical measures (right knee; a left knee is mirrored so that every sign keeps its clinical meaning). Anatomical frames: x anterior, y superior, z lateral for a right knee.</p>
<ul><li>Tibiofemoral (Grood and Suntay): e1 femoral ML axis, e3 tibial SI axis, e2 = e3 &times; e1. Flexion positive in flexion; AA (about e2) positive in adduction (varus); IE (about e3) positive in internal rotation. ML and AP: the tibial origin relative to the femoral origin along e1 (lateral positive) and e2 (anterior positive); SI: the femoral origin's height above the tibial origin along e3.</li>
<li>Patellofemoral and patellotibial: the patellar origin in the femoral and tibial frames (ML lateral, AP anterior, SI superior positive) and Cardan angles FE (about ML, right-hand rule: patellar flexion relative to the femur is negative), AA (floating axis), IE (patellar long axis).</li></ul>";

pub(crate) fn legend(items: &[(String, String)]) -> String {
    let mut o = String::from(r#"<p class="legend">"#);
    for (label, color) in items {
        let _ = write!(
            o,
            r#"<span><i style="background:{}"></i>{}</span>"#,
            escape(color),
            escape(label)
        );
    }
    o.push_str("</p>");
    o
}

/// Problems met while building the report: (section id, message). Each is
/// shown in its section and listed at the top; file names are shown relative
/// to the results folder.
#[derive(Debug, Default)]
pub struct Problems {
    /// (section id, message) of every problem, in the order met.
    pub list: Vec<(String, String)>,
    /// The results folder as text with a trailing separator, cut from messages.
    prefix: String,
}

impl Problems {
    /// No problems yet; messages will show file names relative to `results`.
    pub fn new(results: &Path) -> Self {
        Problems {
            list: Vec::new(),
            prefix: format!("{}{}", results.display(), std::path::MAIN_SEPARATOR),
        }
    }

    /// Records the problem and returns its HTML for the section.
    pub fn note(&mut self, section: &str, message: impl Into<String>) -> String {
        let m = message.into();
        let m = if self.prefix.len() > 1 {
            m.replace(&self.prefix, "")
        } else {
            m
        };
        let html = format!("<p class=\"error\">{}</p>", escape(&m));
        self.list.push((section.to_string(), m));
        html
    }
}

/// Section ids and titles, in report order (the navigation bar).
const SECTIONS: [(&str, &str); 12] = [
    ("metadata", "Run"),
    ("conventions", "Conventions"),
    ("measures", "Clinical measures"),
    ("evaluation", "Evaluation"),
    ("mko", "MKO"),
    ("contact_forces", "Contact forces"),
    ("ligament_forces", "Ligament forces"),
    ("muscle_forces", "Muscle forces"),
    ("fdk_status", "Residuals and convergence"),
    ("dynamic_mri", "Dynamic MRI"),
    ("fluoroscopy", "Fluoroscopy"),
    ("jam", "OpenSim-JAM"),
];

/// The lunge trials' clinical measures that could be read.
fn lunge_measures(inputs: &Inputs) -> Vec<(&TrialResults, &NumTable)> {
    inputs
        .trials
        .iter()
        .filter(|t| t.is_lunge())
        .filter_map(|t| t.measures.as_ref().ok().map(|m| (t, m)))
        .collect()
}

/// The plot of one measure against TF flexion: the model mean over lunge
/// trials with a +-SD band at whole degrees of the downward phase, each
/// trial's downward phase as a thin line, and the reference means with SD
/// bars at the flexion conditions.
pub fn measure_plot(inputs: &Inputs, joint: &str, measure: &str, unit: &str, what: &str) -> Plot {
    let column = format!("{joint}_{measure}");
    let mut trials: Vec<(Vec<f64>, Vec<f64>)> = Vec::new();
    let mut series = Vec::new();
    for (t, m) in lunge_measures(inputs) {
        let (Some(flex), Some(y)) = (m.column("TF_flexion_deg"), m.column(&column)) else {
            continue;
        };
        let n = downward_phase(&flex).min(y.len());
        series.push(
            Series::line(
                t.name.clone(),
                TRIAL_COLOR,
                flex[..n]
                    .iter()
                    .copied()
                    .zip(y[..n].iter().copied())
                    .collect(),
            )
            .with_style(LineStyle::Thin),
        );
        trials.push((flex, y));
    }
    let views: Vec<(&[f64], &[f64])> = trials
        .iter()
        .map(|(f, y)| (f.as_slice(), y.as_slice()))
        .collect();
    series.extend(curves::band_series(
        &curves::mean_band(&views),
        "model",
        MODEL_COLOR,
    ));
    if let Some((_, Ok(rows))) = &inputs.reference {
        let pts: Vec<(f64, f64, f64)> = rows
            .iter()
            .filter(|r| r.joint == joint && r.measure == measure)
            .filter_map(|r| match r.condition {
                Condition::FlexionDeg(c) => Some((c, r.mean, r.sd)),
                Condition::Rom => None,
            })
            .collect();
        if !pts.is_empty() {
            series.push(Series {
                label: "reference mean ± SD".into(),
                color: REFERENCE_COLOR.into(),
                kind: SeriesKind::PointsSd(pts),
                style: LineStyle::Normal,
            });
        }
    }
    let short = measure.split('_').next().unwrap_or(measure);
    Plot::new(
        column.clone(),
        format!("{joint} {short}: {what}"),
        "TF flexion (deg)",
        format!("{joint} {short} ({unit})"),
        series,
    )
}

const STYLE: &str = "body{font-family:sans-serif;margin:1.5em auto;max-width:1200px;color:#222}
h1{font-size:1.5em}h2{font-size:1.2em;border-bottom:1px solid #ccc;margin-top:1.6em}h3{font-size:1em;margin:1em 0 .3em}
.plots{display:flex;flex-wrap:wrap;gap:8px}
figure{margin:0;width:382px}figcaption{font-size:11px}figcaption .legend{margin:2px 0}
svg.plot{background:#fff;border:1px solid #ddd}
svg .title{font-size:12px;font-weight:bold}svg .axis{font-size:11px}svg .tick{font-size:10px;fill:#444}
table{border-collapse:collapse;font-size:12px;margin:.4em 0}td,th{border:1px solid #ccc;padding:2px 6px;text-align:right}
th{background:#f3f3f3}td.l,th.l{text-align:left}.note{background:#fff8e0;border-left:4px solid #e0b000;padding:6px 10px}
.error{background:#fdecea;border-left:4px solid #d62728;padding:6px 10px;font-family:monospace;font-size:12px;white-space:pre-wrap}
.legend span{display:inline-block;margin-right:12px;font-size:12px}.legend i{display:inline-block;width:14px;height:3px;vertical-align:middle;margin-right:4px}
.missing{color:#888;font-style:italic}nav{margin-bottom:1em}nav a{margin-right:10px;font-size:13px}";

/// The whole report as one HTML string.
pub fn render(inputs: &Inputs) -> String {
    let mut p = Problems::new(&inputs.results);
    let mut body = String::new();
    body.push_str(&sections::run_section(inputs, &mut p));
    body.push_str("<h2 id=\"conventions\">Units and sign conventions</h2>");
    body.push_str(CONVENTIONS);
    body.push_str(&measures_section(inputs, &mut p));
    body.push_str(&evaluation_section(inputs, &mut p));
    body.push_str(&mko_section(inputs, &mut p));
    body.push_str(&sections::contact_section(inputs, &mut p));
    body.push_str(&sections::ligament_section(inputs, &mut p));
    body.push_str(&sections::muscle_section(inputs, &mut p));
    body.push_str(&sections::status_section(inputs, &mut p));
    body.push_str(&sections::mri_section(inputs, &mut p));
    body.push_str(&sections::fluoroscopy_section(inputs, &mut p));
    body.push_str(&jam::jam_section(inputs, &mut p));

    let mut h = String::new();
    h.push_str("<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>genu evaluation report</title><style>");
    h.push_str(STYLE);
    h.push_str("</style></head><body>\n<h1>genu evaluation report</h1>\n<nav>");
    for (id, title) in SECTIONS {
        let _ = write!(h, "<a href=\"#{id}\">{title}</a>");
    }
    h.push_str("</nav>\n");
    if !p.list.is_empty() {
        let _ = write!(h, "<div class=\"note\" id=\"problems\"><b>{} file(s) could not be read</b>; their sections show the error, the rest of the report is complete:<ul>", p.list.len());
        for (section, m) in &p.list {
            let title = SECTIONS
                .iter()
                .find(|(id, _)| id == section)
                .map(|(_, t)| *t)
                .unwrap_or(section);
            let _ = write!(
                h,
                "<li><a href=\"#{}\">{}</a>: {}</li>",
                escape(section),
                escape(title),
                escape(m.lines().next().unwrap_or(""))
            );
        }
        h.push_str("</ul></div>\n");
    }
    h.push_str(&body);
    h.push_str("</body></html>\n");
    h
}

fn measures_section(inputs: &Inputs, p: &mut Problems) -> String {
    let mut h = String::from(
        "\n<h2 id=\"measures\">Clinical measures against TF flexion (downward phase)</h2>",
    );
    let lunges = lunge_measures(inputs);
    for t in inputs.trials.iter().filter(|t| t.is_lunge()) {
        if let Err(e) = &t.measures {
            h.push_str(&p.note("measures", e.clone()));
        }
    }
    if lunges.is_empty() {
        h.push_str("<p class=\"missing\">Not yet computed: no lunge trial with clinical measures in this results folder.</p>");
    }
    if let Some((_, Err(e))) = &inputs.reference {
        h.push_str(&p.note("measures", e.clone()));
    }
    let _ = write!(h, "<p>Model: mean over the {} lunge trials at each whole degree of TF flexion they reach on the way down (sampled where flexion first rises through it, as in the evaluation), with a band of ± one SD across the trials where two or more reach that degree; thin grey lines: the single trials. The mean steps where a trial drops out (its peak flexion).</p>", lunges.len());
    let mut items: Vec<(String, String)> = vec![
        ("model mean".into(), MODEL_COLOR.into()),
        (
            "model ± SD across trials".into(),
            "rgba(31,119,180,0.3)".into(),
        ),
        ("single lunge trials".into(), TRIAL_COLOR.into()),
    ];
    if matches!(inputs.reference, Some((_, Ok(_)))) {
        items.push(("reference mean ± SD".into(), REFERENCE_COLOR.into()));
    }
    h.push_str(&legend(&items));
    for joint in ["TF", "PF", "PT"] {
        h.push_str("<div class=\"plots\">");
        for m in MEASURES.iter().filter(|m| m.joint == joint) {
            h.push_str(&svg::render(&measure_plot(
                inputs,
                m.joint,
                m.name,
                m.unit,
                m.description,
            )));
        }
        h.push_str("</div>\n");
    }
    h.push_str(&other_trials_measures(inputs, p));
    h
}

/// The clinical measures of trials that are not lunges (walking, crouch
/// gait: no reference here) against time, one plot per joint and unit.
fn other_trials_measures(inputs: &Inputs, p: &mut Problems) -> String {
    let others: Vec<&TrialResults> = inputs.trials.iter().filter(|t| !t.is_lunge()).collect();
    if others.is_empty() {
        return String::new();
    }
    let mut h = String::from("<h3>Other trials (not evaluated against the lunge reference)</h3><p>Clinical measures against time, per joint: translations (mm) and rotations (deg, with TF flexion among the TF rotations).</p>");
    for t in others {
        let m = match &t.measures {
            Ok(m) => m,
            Err(e) => {
                h.push_str(&p.note("measures", e.clone()));
                continue;
            }
        };
        let (time, time_label) = sections::time_axis(m);
        let _ = write!(
            h,
            "<p><b>{} / {}</b></p><div class=\"plots\">",
            escape(&t.folder),
            escape(&t.name)
        );
        for joint in ["TF", "PF", "PT"] {
            for (unit, kind) in [("mm", "translations"), ("deg", "rotations")] {
                let mut columns: Vec<(String, String)> = MEASURES
                    .iter()
                    .filter(|m| m.joint == joint && m.unit == unit)
                    .map(|m| {
                        (
                            m.column(),
                            m.name.split('_').next().unwrap_or(m.name).to_string(),
                        )
                    })
                    .collect();
                if joint == "TF" && unit == "deg" {
                    columns.insert(0, ("TF_flexion_deg".into(), "flexion".into()));
                }
                let mut items = Vec::new();
                let series = columns
                    .iter()
                    .enumerate()
                    .filter_map(|(k, (c, label))| {
                        let y = m.column(c)?;
                        items.push((label.clone(), PALETTE[k % PALETTE.len()].to_string()));
                        Some(Series::line(
                            label.clone(),
                            PALETTE[k % PALETTE.len()],
                            time.iter().copied().zip(y).collect(),
                        ))
                    })
                    .collect();
                let plot = Plot::new(
                    format!("measures_{}_{joint}_{unit}", t.key()),
                    format!("{joint} {kind}: {}", t.name),
                    time_label,
                    format!("{joint} {kind} ({unit})"),
                    series,
                );
                let _ = write!(
                    h,
                    "<figure>{}<figcaption>{}</figcaption></figure>",
                    svg::render(&plot),
                    legend(&items)
                );
            }
        }
        h.push_str("</div>\n");
    }
    h
}

/// What each comparison of the report can show: (section id, kind, what is
/// compared). Validation compares the model with the same subject's own
/// imaging; plausibility compares a virtual subject with a population.
pub const COMPARISONS: [(&str, &str, &str); 4] = [
    ("evaluation", "plausibility", "the synthetic lunges against the biplanar X-ray lunge reference: a virtual subject (the model driven by synthetic markers) against other people, measured in their own anatomical frames. Absolute differences therefore include offsets that come from the frame definitions, not from the kinematics; an offset that stays the same at every condition cancels in the offset-free table and in the ROM rows. Agreement says the model moves like a population's knees, not that it predicts one knee."),
    ("dynamic_mri", "validation", "the dynamic MRI of the Lenhart subject: the subject the model was built from, real imaging of the same knee."),
    ("fluoroscopy", "validation", "the fluoroscopy of the DM subject (when the results hold it): the subject the model was built from, real imaging of the same knee."),
    ("jam", "parity", "OpenSim-JAM, the reference implementation of the same knee model, on its own problems with its boundary conditions (when the results hold them): agreement says genu solves the model as the reference does, not that either matches a knee."),
];

/// The list of [`COMPARISONS`] as HTML.
fn comparisons() -> String {
    let mut h = String::from(
        r#"<div class="note" id="comparison-kinds"><b>What the comparisons can show.</b><ul>"#,
    );
    for (id, kind, what) in COMPARISONS {
        let _ = write!(
            h,
            r##"<li class="comparison" data-kind="{kind}"><b>{}</b>: <a href="#{id}">{}</a></li>"##,
            escape(&kind[..1].to_uppercase()) + &kind[1..],
            escape(what)
        );
    }
    h.push_str("</ul></div>");
    h
}

/// One evaluation file as a table: joint, measure, unit and condition, then
/// the file's other columns under `titles`, as written (a dash where empty).
fn eval_table(rows: &[EvalRow], id: &str, class: &str, titles: &[&str]) -> String {
    let mut h = format!(
        "<table id=\"{id}\"><tr><th>joint</th><th>measure</th><th>unit</th><th>condition</th>"
    );
    for t in titles {
        let _ = write!(h, "<th>{}</th>", escape(t));
    }
    h.push_str("</tr>");
    for r in rows {
        let name = r.measure.split('_').next().unwrap_or(&r.measure);
        let cond = if r.condition.parse::<f64>().is_ok() {
            format!("{} deg", r.condition)
        } else {
            r.condition.clone()
        };
        let _ = write!(h, "<tr class=\"{class}\" data-key=\"{}_{}_{}\"><td class=\"l\">{}</td><td class=\"l\">{}</td><td class=\"l\">{}</td><td>{}</td>", escape(&r.joint), escape(&r.measure), escape(&r.condition), escape(&r.joint), escape(name), unit_of(&r.measure), escape(&cond));
        for f in &r.fields {
            // An empty or NaN field (e.g. the SD of a single trial) shows as a dash.
            let shown = if f.is_empty() || f.eq_ignore_ascii_case("nan") {
                "–"
            } else {
                f.as_str()
            };
            let _ = write!(h, "<td>{}</td>", escape(shown));
        }
        h.push_str("</tr>");
    }
    h.push_str("</table>\n");
    h
}

fn evaluation_section(inputs: &Inputs, p: &mut Problems) -> String {
    let mut h = String::from("<h2 id=\"evaluation\">Evaluation against the reference</h2>");
    h.push_str(&comparisons());
    h.push_str("<h3 id=\"evaluation-absolute\">Absolute differences (evaluation.csv)</h3>");
    match &inputs.evaluation {
        None => h.push_str("<p class=\"missing\">evaluation.csv: Not yet computed.</p>"),
        Some(Err(e)) => h.push_str(&p.note("evaluation", e.clone())),
        Some(Ok(rows)) => {
            h.push_str("<p>A dash: not defined (the SD of a single trial). Difference = model mean − reference mean; standard error of the difference over trials and reference subjects. Conditions in degrees of TF flexion on the downward phase; ROM: the range of the condition means.</p>");
            h.push_str(&eval_table(
                rows,
                "evaluation-table",
                "eval",
                &[
                    "n model",
                    "model mean",
                    "model SD",
                    "reference mean",
                    "reference SD",
                    "difference",
                    "standard error",
                ],
            ));
        }
    }
    h.push_str("<h3 id=\"evaluation-offset-free\">Offset-free differences (evaluation_offset_free.csv)</h3>");
    match &inputs.offset_free {
        None => {
            h.push_str("<p class=\"missing\">evaluation_offset_free.csv: Not yet computed.</p>")
        }
        Some(Err(e)) => h.push_str(&p.note("evaluation", e.clone())),
        Some(Ok(rows)) => {
            h.push_str("<p>Each measure's change from the first reference condition (the “from” column) to the condition, so that a constant offset between model and reference cancels. Model change: the mean over the trials that reach both conditions of each trial's own change, with its SD across them. Reference change: the difference of the two condition means. Its SD is not in the reference table (it would need each subject's pair of values): the column gives the two conditions' SDs combined in quadrature, exact for uncorrelated conditions and an upper estimate when a subject's values at the two angles are positively correlated, as they usually are; the standard error built from it is an upper estimate too. Difference = model change − reference change.</p>");
            h.push_str(&eval_table(
                rows,
                "offset-free-table",
                "offset-free",
                &[
                    "from (deg)",
                    "n model",
                    "model change",
                    "model change SD",
                    "reference change",
                    "reference change SD (upper estimate)",
                    "difference",
                    "standard error (upper estimate)",
                ],
            ));
        }
    }
    h
}

fn mko_section(inputs: &Inputs, p: &mut Problems) -> String {
    let mut h = String::from("<h2 id=\"mko\">MKO marker RMS error per frame</h2>");
    if inputs.trials.iter().all(|t| t.marker_errors.is_none()) {
        h.push_str("<p class=\"missing\">Not yet computed: no mko/&lt;trial&gt;_mko_marker_errors.sto.</p>");
        return h;
    }
    h.push_str("<div class=\"plots\">");
    for t in inputs.trials.iter() {
        let Some(path) = &t.marker_errors else {
            continue;
        };
        let series = match genu_io::opensim::read_sto(path) {
            Ok(tab) => match tab.column("marker_error_RMS") {
                Some(rms) => vec![Series::line(
                    t.name.clone(),
                    MODEL_COLOR,
                    tab.time
                        .iter()
                        .copied()
                        .zip(rms.iter().map(|v| v * 1e3))
                        .collect(),
                )],
                None => {
                    h.push_str(&p.note(
                        "mko",
                        format!("{}: no column marker_error_RMS", path.display()),
                    ));
                    Vec::new()
                }
            },
            Err(e) => {
                h.push_str(&p.note("mko", e.to_string()));
                Vec::new()
            }
        };
        h.push_str(&svg::render(&Plot::new(
            format!("mko_{}", t.key()),
            format!("{} / {}", t.folder, t.name),
            "time (s)",
            "marker RMS error (mm)",
            series,
        )));
    }
    h.push_str("</div>\n");
    h
}

/// Builds `results/report.html` from the files in `results`; returns its
/// path. Unreadable result files show as errors inside the report; this
/// fails only when the results folder cannot be listed or the report written.
pub fn write_report(results: &Path, reference: Option<&Path>) -> Result<PathBuf, ReportError> {
    let inputs = gather(results, reference)?;
    let out = results.join("report.html");
    std::fs::write(&out, render(&inputs)).map_err(io_err(&out))?;
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_empty_cell_is_a_missing_value() {
        let f = std::env::temp_dir().join(format!("genu_report_empty_{}.csv", std::process::id()));
        std::fs::write(&f, "time_s,cop_mm\n0.5,\n1.0,2.5\n").expect("write");
        let t = read_num_csv(&f).expect("read");
        let _ = std::fs::remove_file(&f);
        assert!(t.rows[0][1].is_nan());
        assert_eq!(t.rows[1], vec![1.0, 2.5]);
    }

    /// A trial folder marked incomplete (a stopped run's) is not a trial of
    /// the report; its complete sibling is.
    #[test]
    fn folders_marked_incomplete_are_left_out() {
        let root = std::env::temp_dir().join(format!("genu_report_marked_{}", std::process::id()));
        for (folder, marked) in [("done", false), ("done.incomplete", true)] {
            let d = root.join(folder);
            std::fs::create_dir_all(&d).expect("folder");
            std::fs::write(
                d.join(format!("walk{FDK_STATUS}")),
                "time_s,converged\n0,1\n",
            )
            .expect("status");
            if marked {
                std::fs::write(d.join(INCOMPLETE_MARKER), "").expect("marker");
            }
        }
        let folders: Vec<String> = find_trials(&root)
            .expect("trials")
            .into_iter()
            .map(|t| t.folder)
            .collect();
        let _ = std::fs::remove_dir_all(&root);
        assert_eq!(folders, ["done"]);
    }

    #[test]
    fn civil_dates() {
        assert_eq!(civil_from_days(0), (1970, 1, 1));
        // 2000-03-01 is day 11017.
        assert_eq!(civil_from_days(11_017), (2000, 3, 1));
    }

    #[test]
    fn downward_phase_ends_at_the_first_maximum() {
        assert_eq!(downward_phase(&[0.0, 10.0, 30.0, 30.0, 20.0]), 3);
        assert_eq!(downward_phase(&[f64::NAN, 1.0, 0.5]), 2);
    }
}
