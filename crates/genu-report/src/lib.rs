//! The evaluation report (METHOD section 9): one self-contained `report.html`
//! built from a results folder written by the main job. It reads only the
//! files on disk, so `genu report` rebuilds it without recomputing, and the
//! table shown is the one in `evaluation.csv`, not a copy held elsewhere.
//!
//! Layout read from the results folder:
//! - `<trial folder>/<trial>_clinical_measures.csv` (time_s, TF_flexion_deg, ...)
//! - `<trial folder>/mko/<trial>_mko_marker_errors.sto`
//! - `evaluation.csv` (from genu-eval)
//! - FDK outputs `<trial folder>/<trial>_{contact,ligament,muscle}_forces.csv`:
//!   their sections appear when the files exist.

pub mod svg;

use std::fmt::Write;
use std::path::{Path, PathBuf};

use svg::{escape, Plot, Series, SeriesKind};

#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    #[error("{file}: {source}")]
    Io { file: String, source: std::io::Error },
    #[error("{file}:{line}: {message}")]
    Format { file: String, line: usize, message: String },
    #[error(transparent)]
    Sto(#[from] genu_io::IoError),
}

fn io_err(path: &Path) -> impl FnOnce(std::io::Error) -> ReportError + '_ {
    move |source| ReportError::Io { file: path.display().to_string(), source }
}

/// The 17 clinical measures plotted against TF flexion: (joint, column
/// measure, unit, plain-language name).
pub const MEASURES: [(&str, &str, &str, &str); 17] = [
    ("TF", "ML_mm", "mm", "medial-lateral translation"),
    ("TF", "AP_mm", "mm", "anterior-posterior translation"),
    ("TF", "SI_mm", "mm", "superior-inferior translation"),
    ("TF", "AA_deg", "deg", "adduction-abduction"),
    ("TF", "IE_deg", "deg", "internal-external rotation"),
    ("PF", "ML_mm", "mm", "medial-lateral translation"),
    ("PF", "AP_mm", "mm", "anterior-posterior translation"),
    ("PF", "SI_mm", "mm", "superior-inferior translation"),
    ("PF", "FE_deg", "deg", "flexion-extension"),
    ("PF", "AA_deg", "deg", "adduction-abduction (tilt)"),
    ("PF", "IE_deg", "deg", "internal-external rotation"),
    ("PT", "ML_mm", "mm", "medial-lateral translation"),
    ("PT", "AP_mm", "mm", "anterior-posterior translation"),
    ("PT", "SI_mm", "mm", "superior-inferior translation"),
    ("PT", "FE_deg", "deg", "flexion-extension"),
    ("PT", "AA_deg", "deg", "adduction-abduction (tilt)"),
    ("PT", "IE_deg", "deg", "internal-external rotation"),
];

/// FDK outputs per trial, by file-name suffix, with their section titles.
pub const FDK_OUTPUTS: [(&str, &str); 3] = [
    ("_contact_forces.csv", "Contact forces"),
    ("_ligament_forces.csv", "Ligament forces"),
    ("_muscle_forces.csv", "Muscle forces"),
];

const PALETTE: [&str; 8] = ["#1f77b4", "#ff7f0e", "#2ca02c", "#9467bd", "#8c564b", "#e377c2", "#17becf", "#7f7f7f"];
const REFERENCE_COLOR: &str = "#d62728";

/// A numeric CSV table with a header line.
#[derive(Debug, Clone, PartialEq)]
pub struct NumTable {
    pub header: Vec<String>,
    pub rows: Vec<Vec<f64>>,
}

impl NumTable {
    pub fn column(&self, name: &str) -> Option<Vec<f64>> {
        let i = self.header.iter().position(|h| h == name)?;
        Some(self.rows.iter().map(|r| r.get(i).copied().unwrap_or(f64::NAN)).collect())
    }
}

/// Reads a numeric CSV (header, then numbers; `NaN` allowed).
pub fn read_num_csv(path: &Path) -> Result<NumTable, ReportError> {
    let text = std::fs::read_to_string(path).map_err(io_err(path))?;
    let file = path.display().to_string();
    let mut lines = text.lines();
    let header: Vec<String> = lines.next().unwrap_or("").split(',').map(|s| s.trim().to_string()).collect();
    let mut rows = Vec::new();
    for (i, l) in lines.enumerate() {
        if l.trim().is_empty() {
            continue;
        }
        let row: Result<Vec<f64>, _> = l.split(',').map(|s| s.trim().parse::<f64>()).collect();
        let row = row.map_err(|e| ReportError::Format { file: file.clone(), line: i + 2, message: format!("not a number: {e}") })?;
        if row.len() != header.len() {
            return Err(ReportError::Format { file: file.clone(), line: i + 2, message: format!("{} fields, header has {}", row.len(), header.len()) });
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
    pub measures: NumTable,
    pub marker_errors: Option<PathBuf>,
    /// FDK output files that exist, by suffix.
    pub fdk: Vec<(&'static str, PathBuf)>,
}

impl TrialResults {
    /// Lunge trials are the ones evaluated against the lunge reference.
    pub fn is_lunge(&self) -> bool {
        self.name.starts_with("lunge")
    }
}

/// Every `<folder>/<trial>_clinical_measures.csv` in the results folder, sorted.
pub fn find_trials(results: &Path) -> Result<Vec<TrialResults>, ReportError> {
    let mut folders: Vec<PathBuf> = std::fs::read_dir(results).map_err(io_err(results))?.filter_map(|e| e.ok().map(|e| e.path())).filter(|p| p.is_dir()).collect();
    folders.sort();
    let mut out = Vec::new();
    for dir in folders {
        let folder = dir.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
        let mut files: Vec<PathBuf> = std::fs::read_dir(&dir).map_err(io_err(&dir))?.filter_map(|e| e.ok().map(|e| e.path())).collect();
        files.sort();
        for f in files {
            let Some(fname) = f.file_name().map(|n| n.to_string_lossy().into_owned()) else { continue };
            let Some(name) = fname.strip_suffix("_clinical_measures.csv") else { continue };
            let measures = read_num_csv(&f)?;
            let me = dir.join("mko").join(format!("{name}_mko_marker_errors.sto"));
            let fdk = FDK_OUTPUTS.iter().map(|(suffix, _)| (*suffix, dir.join(format!("{name}{suffix}")))).filter(|(_, p)| p.is_file()).collect();
            out.push(TrialResults { folder: folder.clone(), name: name.to_string(), measures, marker_errors: me.is_file().then_some(me), fdk });
        }
    }
    Ok(out)
}

/// One row of `evaluation.csv`, kept as text so the report shows what the
/// file says.
#[derive(Debug, Clone, PartialEq)]
pub struct EvalRow {
    pub joint: String,
    pub measure: String,
    pub condition: String,
    pub fields: Vec<String>,
}

pub const EVAL_HEADER: [&str; 10] = ["joint", "measure", "condition", "n_model", "model_mean", "model_sd", "reference_mean", "reference_sd", "difference", "standard_error"];

pub fn read_evaluation(path: &Path) -> Result<Vec<EvalRow>, ReportError> {
    let text = std::fs::read_to_string(path).map_err(io_err(path))?;
    let file = path.display().to_string();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap_or("").split(',').map(str::trim).collect();
    if header != EVAL_HEADER {
        return Err(ReportError::Format { file, line: 1, message: format!("expected header {}", EVAL_HEADER.join(",")) });
    }
    let mut rows = Vec::new();
    for (i, l) in lines.enumerate() {
        if l.trim().is_empty() {
            continue;
        }
        let f: Vec<String> = l.split(',').map(|s| s.trim().to_string()).collect();
        if f.len() != EVAL_HEADER.len() {
            return Err(ReportError::Format { file: file.clone(), line: i + 2, message: format!("{} fields, expected {}", f.len(), EVAL_HEADER.len()) });
        }
        rows.push(EvalRow { joint: f[0].clone(), measure: f[1].clone(), condition: f[2].clone(), fields: f[3..].to_vec() });
    }
    Ok(rows)
}

/// A reference row: joint, measure, condition (text: degrees or ROM), mean, sd.
#[derive(Debug, Clone, PartialEq)]
pub struct RefRow {
    pub joint: String,
    pub measure: String,
    pub condition: String,
    pub mean: f64,
    pub sd: f64,
}

pub fn read_reference(path: &Path) -> Result<Vec<RefRow>, ReportError> {
    let text = std::fs::read_to_string(path).map_err(io_err(path))?;
    let file = path.display().to_string();
    let mut rows = Vec::new();
    for (i, l) in text.lines().enumerate().skip(1) {
        if l.trim().is_empty() {
            continue;
        }
        let f: Vec<&str> = l.split(',').map(str::trim).collect();
        let num = |s: &str| s.parse::<f64>().map_err(|e| ReportError::Format { file: file.clone(), line: i + 1, message: format!("{s:?}: {e}") });
        if f.len() != 5 {
            return Err(ReportError::Format { file: file.clone(), line: i + 1, message: format!("{} fields, expected 5", f.len()) });
        }
        rows.push(RefRow { joint: f[0].into(), measure: f[1].into(), condition: f[2].into(), mean: num(f[3])?, sd: num(f[4])? });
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

/// What the report is built from.
#[derive(Debug, Clone)]
pub struct Inputs {
    pub results: PathBuf,
    pub trials: Vec<TrialResults>,
    pub evaluation: Option<Vec<EvalRow>>,
    pub reference: Option<(PathBuf, Vec<RefRow>)>,
}

/// Reads everything the report shows from `results` and the optional reference table.
pub fn gather(results: &Path, reference: Option<&Path>) -> Result<Inputs, ReportError> {
    let trials = find_trials(results)?;
    let ev = results.join("evaluation.csv");
    let evaluation = if ev.is_file() { Some(read_evaluation(&ev)?) } else { None };
    let reference = match reference {
        Some(p) => Some((p.to_path_buf(), read_reference(p)?)),
        None => None,
    };
    Ok(Inputs { results: results.to_path_buf(), trials, evaluation, reference })
}

fn unit_of(measure: &str) -> &str {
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

/// The current UTC time as `YYYY-MM-DD HH:MM UTC`.
pub fn utc_now() -> String {
    let secs = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map(|d| d.as_secs() as i64).unwrap_or(0);
    let (y, m, d) = civil_from_days(secs.div_euclid(86_400));
    let s = secs.rem_euclid(86_400);
    format!("{y:04}-{m:02}-{d:02} {:02}:{:02} UTC", s / 3600, (s % 3600) / 60)
}

const STYLE: &str = "body{font-family:sans-serif;margin:1.5em auto;max-width:1200px;color:#222}
h1{font-size:1.5em}h2{font-size:1.2em;border-bottom:1px solid #ccc;margin-top:1.6em}
.plots{display:flex;flex-wrap:wrap;gap:8px}
svg.plot{background:#fff;border:1px solid #ddd}
svg .title{font-size:12px;font-weight:bold}svg .axis{font-size:11px}svg .tick{font-size:10px;fill:#444}
table{border-collapse:collapse;font-size:12px}td,th{border:1px solid #ccc;padding:2px 6px;text-align:right}
th{background:#f3f3f3}td.l{text-align:left}.note{background:#fff8e0;border-left:4px solid #e0b000;padding:6px 10px}
.legend span{display:inline-block;margin-right:12px;font-size:12px}.legend i{display:inline-block;width:14px;height:3px;vertical-align:middle;margin-right:4px}
.missing{color:#888;font-style:italic}";

/// The sign conventions, as in the README's "Units and conventions".
const CONVENTIONS: &str = "<p>SI inside (m, kg, N, rad, s); millimetres and degrees only in reports and where a file format says so.</p>
<p>Clinical measures (right knee; a left knee is mirrored so that every sign keeps its clinical meaning). Anatomical frames: x anterior, y superior, z lateral for a right knee.</p>
<ul><li>Tibiofemoral (Grood and Suntay): e1 femoral ML axis, e3 tibial SI axis, e2 = e3 &times; e1. Flexion positive in flexion; AA (about e2) positive in adduction (varus); IE (about e3) positive in internal rotation. ML and AP: the tibial origin relative to the femoral origin along e1 (lateral positive) and e2 (anterior positive); SI: the femoral origin's height above the tibial origin along e3.</li>
<li>Patellofemoral and patellotibial: the patellar origin in the femoral and tibial frames (ML lateral, AP anterior, SI superior positive) and Cardan angles FE (about ML, right-hand rule: patellar flexion relative to the femur is negative), AA (floating axis), IE (patellar long axis).</li></ul>";

fn legend(items: &[(String, String)]) -> String {
    let mut o = String::from(r#"<p class="legend">"#);
    for (label, color) in items {
        let _ = write!(o, r#"<span><i style="background:{}"></i>{}</span>"#, escape(color), escape(label));
    }
    o.push_str("</p>");
    o
}

/// The plot of one measure against TF flexion: every lunge trial's downward
/// phase, and the reference means with SD bars at the flexion conditions.
pub fn measure_plot(inputs: &Inputs, joint: &str, measure: &str, unit: &str, what: &str) -> Plot {
    let mut series = Vec::new();
    for (k, t) in inputs.trials.iter().filter(|t| t.is_lunge()).enumerate() {
        let (Some(flex), Some(y)) = (t.measures.column("TF_flexion_deg"), t.measures.column(&format!("{joint}_{measure}"))) else { continue };
        let n = downward_phase(&flex);
        series.push(Series { label: t.name.clone(), color: PALETTE[k % PALETTE.len()].into(), kind: SeriesKind::Line(flex[..n].iter().copied().zip(y[..n].iter().copied()).collect()) });
    }
    if let Some((_, rows)) = &inputs.reference {
        let pts: Vec<(f64, f64, f64)> = rows.iter().filter(|r| r.joint == joint && r.measure == measure).filter_map(|r| r.condition.parse::<f64>().ok().map(|c| (c, r.mean, r.sd))).collect();
        if !pts.is_empty() {
            series.push(Series { label: "reference mean ± SD".into(), color: REFERENCE_COLOR.into(), kind: SeriesKind::PointsSd(pts) });
        }
    }
    let short = measure.split('_').next().unwrap_or(measure);
    Plot { id: format!("{joint}_{measure}"), title: format!("{joint} {short}: {what}"), x_label: "TF flexion (deg)".into(), y_label: format!("{joint} {short} ({unit})"), series }
}

/// The whole report as one HTML string.
pub fn render(inputs: &Inputs) -> String {
    let mut h = String::new();
    h.push_str("<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>genu evaluation report</title><style>");
    h.push_str(STYLE);
    h.push_str("</style></head><body>\n<h1>genu evaluation report</h1>\n");

    // Run metadata.
    h.push_str("<h2 id=\"metadata\">Run</h2><table>");
    let _ = write!(h, "<tr><th>report built</th><td class=\"l\">{}</td></tr>", utc_now());
    let _ = write!(h, "<tr><th>genu version</th><td class=\"l\">{}</td></tr>", env!("CARGO_PKG_VERSION"));
    let _ = write!(h, "<tr><th>results folder</th><td class=\"l\">{}</td></tr>", escape(&inputs.results.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default()));
    let reference = inputs.reference.as_ref().map(|(p, _)| p.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default()).unwrap_or_else(|| "none".into());
    let _ = write!(h, "<tr><th>reference</th><td class=\"l\">{}</td></tr></table>", escape(&reference));
    h.push_str("<table id=\"trials\"><tr><th>folder</th><th>trial</th><th>frames</th><th>time (s)</th><th>max TF flexion (deg)</th><th>evaluated against the lunge reference</th></tr>");
    for t in &inputs.trials {
        let time = t.measures.column("time_s").unwrap_or_default();
        let span = match (time.first(), time.last()) {
            (Some(a), Some(b)) => format!("{a:.2} – {b:.2}"),
            _ => "–".into(),
        };
        let maxf = t.measures.column("TF_flexion_deg").unwrap_or_default().iter().cloned().filter(|v| v.is_finite()).fold(f64::NAN, f64::max);
        let _ = write!(h, "<tr class=\"trial\"><td class=\"l\">{}</td><td class=\"l\">{}</td><td>{}</td><td>{span}</td><td>{maxf:.1}</td><td class=\"l\">{}</td></tr>", escape(&t.folder), escape(&t.name), t.measures.rows.len(), if t.is_lunge() { "yes" } else { "no" });
    }
    h.push_str("</table>\n");
    h.push_str("<p class=\"note\">Until the force-dependent kinematics (FDK) stage lands, the secondary tibiofemoral and patellar coordinates follow the MKO coupling curves (defaults): the secondary kinematics below are not yet predictions of the model.</p>\n");

    // Conventions.
    h.push_str("<h2 id=\"conventions\">Units and sign conventions</h2>");
    h.push_str(CONVENTIONS);

    // Measure plots.
    h.push_str("\n<h2 id=\"measures\">Clinical measures against TF flexion (downward phase)</h2>");
    let lunges: Vec<&TrialResults> = inputs.trials.iter().filter(|t| t.is_lunge()).collect();
    if lunges.is_empty() {
        h.push_str("<p class=\"missing\">No lunge trials in this results folder.</p>");
    }
    let mut items: Vec<(String, String)> = lunges.iter().enumerate().map(|(k, t)| (t.name.clone(), PALETTE[k % PALETTE.len()].to_string())).collect();
    if inputs.reference.is_some() {
        items.push(("reference mean ± SD".into(), REFERENCE_COLOR.into()));
    }
    h.push_str(&legend(&items));
    for joint in ["TF", "PF", "PT"] {
        h.push_str("<div class=\"plots\">");
        for (j, m, unit, what) in MEASURES.iter().filter(|(j, ..)| *j == joint) {
            h.push_str(&svg::render(&measure_plot(inputs, j, m, unit, what)));
        }
        h.push_str("</div>\n");
    }

    // Evaluation table.
    h.push_str("<h2 id=\"evaluation\">Evaluation against the reference</h2>");
    match &inputs.evaluation {
        None => h.push_str("<p class=\"missing\">evaluation.csv: not yet computed.</p>"),
        Some(rows) => {
            h.push_str("<p>From evaluation.csv. A dash: not defined (the SD of a single trial). Difference = model mean − reference mean; standard error of the difference over trials and reference subjects. Conditions in degrees of TF flexion on the downward phase.</p>");
            h.push_str("<table id=\"evaluation-table\"><tr><th>joint</th><th>measure</th><th>unit</th><th>condition</th><th>n model</th><th>model mean</th><th>model SD</th><th>reference mean</th><th>reference SD</th><th>difference</th><th>standard error</th></tr>");
            for r in rows {
                let name = r.measure.split('_').next().unwrap_or(&r.measure);
                let cond = if r.condition.parse::<f64>().is_ok() { format!("{} deg", r.condition) } else { r.condition.clone() };
                let _ = write!(h, "<tr class=\"eval\" data-key=\"{}_{}_{}\"><td class=\"l\">{}</td><td class=\"l\">{}</td><td class=\"l\">{}</td><td>{}</td>", escape(&r.joint), escape(&r.measure), escape(&r.condition), escape(&r.joint), escape(name), unit_of(&r.measure), escape(&cond));
                for f in &r.fields {
                    // An empty or NaN field (e.g. the SD of a single trial) shows as a dash.
                    let shown = if f.is_empty() || f.eq_ignore_ascii_case("nan") { "–" } else { f.as_str() };
                    let _ = write!(h, "<td>{}</td>", escape(shown));
                }
                h.push_str("</tr>");
            }
            h.push_str("</table>\n");
        }
    }

    // MKO marker errors.
    h.push_str("<h2 id=\"mko\">MKO marker RMS error per frame</h2><div class=\"plots\">");
    for t in &inputs.trials {
        let plot_id = format!("mko_{}_{}", t.folder, t.name);
        let series = match &t.marker_errors {
            Some(p) => match genu_io::opensim::read_sto(p) {
                Ok(tab) => match tab.column("marker_error_RMS") {
                    Some(rms) => vec![Series { label: t.name.clone(), color: PALETTE[0].into(), kind: SeriesKind::Line(tab.time.iter().copied().zip(rms.iter().map(|v| v * 1e3)).collect()) }],
                    None => Vec::new(),
                },
                Err(e) => {
                    let _ = write!(h, "<p class=\"missing\">{}</p>", escape(&e.to_string()));
                    Vec::new()
                }
            },
            None => Vec::new(),
        };
        h.push_str(&svg::render(&Plot { id: plot_id, title: format!("{} / {}", t.folder, t.name), x_label: "time (s)".into(), y_label: "marker RMS error (mm)".into(), series }));
    }
    h.push_str("</div>\n");

    // FDK outputs.
    for (suffix, title) in FDK_OUTPUTS {
        let _ = write!(h, "<h2 id=\"{}\">{title}</h2>", suffix.trim_start_matches('_').trim_end_matches(".csv"));
        let found: Vec<(&TrialResults, &PathBuf)> = inputs.trials.iter().filter_map(|t| t.fdk.iter().find(|(s, _)| *s == suffix).map(|(_, p)| (t, p))).collect();
        if found.is_empty() {
            h.push_str("<p class=\"missing\">Not yet computed (needs the FDK stage).</p>");
            continue;
        }
        h.push_str("<div class=\"plots\">");
        for (t, p) in found {
            h.push_str(&fdk_plot(t, p, title));
        }
        h.push_str("</div>\n");
    }
    h.push_str("</body></html>\n");
    h
}

/// An FDK output against time: every column after `time_s`. The columns are
/// whatever the FDK stage writes; the plot names them from the header.
fn fdk_plot(t: &TrialResults, path: &Path, title: &str) -> String {
    match read_num_csv(path) {
        Ok(tab) => {
            let time = tab.column("time_s").unwrap_or_else(|| (0..tab.rows.len()).map(|i| i as f64).collect());
            let series = tab.header.iter().enumerate().filter(|(_, c)| c.as_str() != "time_s").map(|(k, c)| Series { label: c.clone(), color: PALETTE[k % PALETTE.len()].into(), kind: SeriesKind::Line(time.iter().copied().zip(tab.rows.iter().map(|r| r[k])).collect()) }).collect();
            svg::render(&Plot { id: format!("{}_{}", title.to_lowercase().replace(' ', "_"), t.name), title: format!("{title}: {}", t.name), x_label: "time (s)".into(), y_label: "force (as in file)".into(), series })
        }
        Err(e) => format!("<p class=\"missing\">{}</p>", escape(&e.to_string())),
    }
}

/// Builds `results/report.html` from the files in `results`; returns its path.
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
