//! The report's sections that read their own files: run metadata
//! (`run.toml`), the FDK outputs (contact, ligament and muscle forces,
//! residuals and convergence) and the dynamic-MRI validation. Each returns
//! its HTML; a missing file makes the section say "Not yet computed", an
//! unreadable one shows its error there and the section goes on without it.

use std::fmt::Write;
use std::path::{Path, PathBuf};

use crate::curves::{band_series, mean_band};
use crate::svg::{self, escape, LineStyle, Plot, Series, SeriesKind};
use crate::{
    downward_phase, legend, read_num_csv, Inputs, NumTable, Problems, TrialResults, CONTACT_FORCES,
    FDK_STATUS, LIGAMENT_FORCES, MEASURES, MODEL_COLOR, MUSCLE_FORCES, PALETTE, PALETTE10,
    REFERENCE_COLOR, TRIAL_COLOR,
};

const FLEXION: &str = "TF_flexion_deg";
/// The section of the FDK status files.
const STATUS_ID: &str = "fdk_status";
const FLEXION_LABEL: &str = "TF flexion (deg)";

/// The contact sites of the files, in the order they first appear: the
/// prefixes of their `<site>_total_BW` columns (the model's contact pairs,
/// as the FDK stage names them).
pub fn contact_sites(tables: &[(&TrialResults, NumTable)]) -> Vec<String> {
    let mut sites: Vec<String> = Vec::new();
    for (_, tab) in tables {
        for h in &tab.header {
            if let Some(site) = h.strip_suffix("_total_BW") {
                if !sites.iter().any(|s| s == site) {
                    sites.push(site.to_string());
                }
            }
        }
    }
    sites
}
/// Force components in the tibial anatomical frame, with their colours.
pub const COMPONENTS: [(&str, &str, &str); 3] = [
    ("SI", "SI (+ superior)", "#1f77b4"),
    ("AP", "AP (+ anterior)", "#ff7f0e"),
    ("ML", "ML (+ lateral)", "#2ca02c"),
];

/// Ligament groups plotted (docs/method.md section 9): name and the ligaments summed.
/// The iliotibial band (pelvis to tibia) acts in the FDK knee too.
pub const TF_LIGAMENT_GROUPS: [(&str, &[&str]); 5] = [
    ("ACL", &["ACLam", "ACLpl"]),
    ("PCL", &["PCLal", "PCLpm"]),
    ("MCL", &["MCLs", "MCLd", "MCLp"]),
    ("LCL", &["LCL"]),
    ("ITB", &["ITB"]),
];
/// Patellofemoral ligament groups plotted: name and the ligaments summed.
pub const PF_LIGAMENT_GROUPS: [(&str, &[&str]); 2] =
    [("MPFL", &["mPFL"]), ("lateral PF", &["lPFL"])];

/// Dynamic-MRI conditions, in the order shown.
pub const MRI_CONDITIONS: [&str; 3] = ["passive", "elastic", "inertia"];

/// The trials whose `<trial><suffix>` exists.
fn trial_files<'a>(inputs: &'a Inputs, suffix: &str) -> Vec<(&'a TrialResults, PathBuf)> {
    inputs
        .trials
        .iter()
        .filter_map(|t| t.file(suffix).map(|p| (t, p)))
        .collect()
}

/// Reads every file; an unreadable one is noted in the section and left
/// out. The frames that are not valid hold NaN, except in the status files
/// (which show every frame).
fn load_all<'a>(
    files: Vec<(&'a TrialResults, PathBuf)>,
    section: &str,
    p: &mut Problems,
    h: &mut String,
) -> Vec<(&'a TrialResults, NumTable)> {
    let mut out = Vec::new();
    for (t, path) in files {
        match read_num_csv(&path) {
            Ok(tab) if tab.column(FLEXION).is_none() => {
                h.push_str(&p.note(section, format!("{}: no {FLEXION} column", path.display())))
            }
            Ok(tab) if section == STATUS_ID => out.push((t, tab)),
            Ok(tab) => out.push((t, t.masked(tab))),
            Err(e) => h.push_str(&p.note(section, e.to_string())),
        }
    }
    out
}

/// A plot with its legend underneath.
fn figure(plot: &Plot, items: &[(String, String)]) -> String {
    format!(
        "<figure>{}<figcaption>{}</figcaption></figure>",
        svg::render(plot),
        legend(items)
    )
}

/// A section's heading and its trials' `suffix` files, read; None (with
/// the heading and a "not yet computed" line) when no trial has one.
fn open_section<'a>(
    inputs: &'a Inputs,
    id: &str,
    title: &str,
    suffix: &str,
    p: &mut Problems,
) -> (String, Option<Vec<(&'a TrialResults, NumTable)>>) {
    let mut h = format!("<h2 id=\"{id}\">{title}</h2>");
    let files = trial_files(inputs, suffix);
    if files.is_empty() {
        h.push_str(&missing(&format!(
            "no <trial>{suffix} (needs the FDK stage)"
        )));
        return (h, None);
    }
    let tables = load_all(files, id, p, &mut h);
    (h, Some(tables))
}

pub(crate) fn missing(what: &str) -> String {
    format!(
        "<p class=\"missing\">Not yet computed: {}.</p>",
        escape(what)
    )
}

/// One quantity over the lunge trials as a mean band against flexion;
/// `value` picks the quantity from a trial's table.
fn lunge_band(
    tables: &[(&TrialResults, NumTable)],
    value: impl Fn(&NumTable) -> Option<Vec<f64>>,
    label: &str,
    color: &str,
) -> Vec<Series> {
    let data: Vec<(Vec<f64>, Vec<f64>)> = tables
        .iter()
        .filter(|(t, _)| t.is_lunge())
        .filter_map(|(_, tab)| Some((tab.column(FLEXION)?, value(tab)?)))
        .collect();
    if data.is_empty() {
        return Vec::new();
    }
    let views: Vec<(&[f64], &[f64])> = data
        .iter()
        .map(|(f, y)| (f.as_slice(), y.as_slice()))
        .collect();
    band_series(&mean_band(&views), label, color)
}

fn n_lunges(tables: &[(&TrialResults, NumTable)]) -> usize {
    tables.iter().filter(|(t, _)| t.is_lunge()).count()
}

const BAND_NOTE: &str = "Lunge trials: mean over the trials at each whole degree of TF flexion on the downward phase (line) with ± one SD across them (band, where two or more trials reach that degree).";

/// The x axis of a plot against time and its label: `time_s`, or the row
/// number where a file has no time column (so the label never claims seconds).
pub(crate) fn time_axis(tab: &NumTable) -> (Vec<f64>, &'static str) {
    match tab.column("time_s") {
        Some(t) => (t, "time (s)"),
        None => (
            (0..tab.rows.len()).map(|i| i as f64).collect(),
            "row of the file (no time_s column)",
        ),
    }
}

/// Contact forces per site in body weights: lunge bands against flexion
/// (SI, AP, ML), other trials' magnitudes against time.
pub fn contact_section(inputs: &Inputs, p: &mut Problems) -> String {
    let id = "contact_forces";
    let (mut h, tables) = open_section(inputs, id, "Contact forces", CONTACT_FORCES, p);
    let Some(tables) = tables else { return h };
    let _ = write!(h, "<p>Force of the femur on the tibia (tibiofemoral sites) or on the patella (patellofemoral sites), components in the tibial anatomical frame, in body weights. {BAND_NOTE} ({} lunge trials.) Other trials: the magnitude per site against time.</p>", n_lunges(&tables));
    let items: Vec<(String, String)> = COMPONENTS
        .iter()
        .map(|(_, l, c)| (l.to_string(), c.to_string()))
        .collect();
    h.push_str("<div class=\"plots\">");
    let sites = contact_sites(&tables);
    if n_lunges(&tables) > 0 {
        for site in &sites {
            let series: Vec<Series> = COMPONENTS
                .iter()
                .flat_map(|(c, label, color)| {
                    lunge_band(
                        &tables,
                        |t| t.column(&format!("{site}_{c}_BW")),
                        label,
                        color,
                    )
                })
                .collect();
            if series.is_empty() {
                continue;
            }
            h.push_str(&figure(
                &Plot::new(
                    format!("contact_{site}"),
                    format!("{}: contact force", site.replace('_', " ")),
                    FLEXION_LABEL,
                    "contact force (BW)",
                    series,
                ),
                &items,
            ));
        }
    }
    for (t, tab) in tables.iter().filter(|(t, _)| !t.is_lunge()) {
        let (time, time_label) = time_axis(tab);
        let mut items = Vec::new();
        let series = sites
            .iter()
            .enumerate()
            .filter_map(|(k, site)| {
                let y = tab.column(&format!("{site}_total_BW"))?;
                let color = PALETTE[k % PALETTE.len()];
                let name = site.replace('_', " ");
                items.push((name.clone(), color.to_string()));
                Some(Series::line(
                    name,
                    color,
                    time.iter().copied().zip(y).collect(),
                ))
            })
            .collect();
        h.push_str(&figure(
            &Plot::new(
                format!("contact_{}", t.key()),
                format!("contact forces: {}", t.name),
                time_label,
                "contact force magnitude (BW)",
                series,
            ),
            &items,
        ));
    }
    h.push_str("</div>\n");
    h
}

/// The sum of the `<ligament>_N` columns of a group that exist; None if none does.
pub fn group_sum(tab: &NumTable, ligaments: &[&str]) -> Option<Vec<f64>> {
    let cols: Vec<Vec<f64>> = ligaments
        .iter()
        .filter_map(|l| tab.column(&format!("{l}_N")))
        .collect();
    let first = cols.first()?;
    Some(
        (0..first.len())
            .map(|i| cols.iter().map(|c| c[i]).sum())
            .collect(),
    )
}

/// Tibiofemoral (ACL, PCL, MCL, LCL, ITB) and patellofemoral (MPFL, lateral)
/// ligament group forces: lunge bands against flexion, others against time.
pub fn ligament_section(inputs: &Inputs, p: &mut Problems) -> String {
    let id = "ligament_forces";
    let (mut h, tables) = open_section(inputs, id, "Ligament forces", LIGAMENT_FORCES, p);
    let Some(tables) = tables else { return h };
    let groups: Vec<(&str, &[&str])> = TF_LIGAMENT_GROUPS
        .iter()
        .chain(PF_LIGAMENT_GROUPS.iter())
        .copied()
        .collect();
    let described: Vec<String> = groups
        .iter()
        .map(|(g, ls)| format!("{g} = {}", ls.join(" + ")))
        .collect();
    let mut ungrouped: Vec<String> = tables
        .iter()
        .flat_map(|(_, t)| t.header.iter())
        .filter_map(|c| c.strip_suffix("_N"))
        .filter(|c| *c != "patellar_tendon" && !groups.iter().any(|(_, ls)| ls.contains(c)))
        .map(str::to_string)
        .collect();
    ungrouped.sort();
    ungrouped.dedup();
    let _ = write!(
        h,
        "<p>Tension summed over the bundles of each ligament and over the ligaments of each group ({}; a ligament missing from a file is left out of its sum). Not plotted here: {}. {BAND_NOTE} ({} lunge trials.)</p>",
        escape(&described.join(", ")),
        if ungrouped.is_empty() { "none".to_string() } else { escape(&ungrouped.join(", ")) },
        n_lunges(&tables)
    );
    h.push_str("<div class=\"plots\">");
    if n_lunges(&tables) > 0 {
        for (pid, title, set) in [
            (
                "ligaments_tf",
                "tibiofemoral ligaments",
                &TF_LIGAMENT_GROUPS[..],
            ),
            (
                "ligaments_pf",
                "patellofemoral ligaments",
                &PF_LIGAMENT_GROUPS[..],
            ),
        ] {
            let mut items = Vec::new();
            let mut series = Vec::new();
            for (k, (g, ls)) in set.iter().enumerate() {
                let s = lunge_band(&tables, |t| group_sum(t, ls), g, PALETTE[k]);
                if !s.is_empty() {
                    items.push((g.to_string(), PALETTE[k].to_string()));
                    series.extend(s);
                }
            }
            h.push_str(&figure(
                &Plot::new(pid, title, FLEXION_LABEL, "ligament force (N)", series),
                &items,
            ));
        }
    }
    for (t, tab) in tables.iter().filter(|(t, _)| !t.is_lunge()) {
        let (time, time_label) = time_axis(tab);
        let mut items = Vec::new();
        let series = groups
            .iter()
            .enumerate()
            .filter_map(|(k, (g, ls))| {
                let y = group_sum(tab, ls)?;
                items.push((g.to_string(), PALETTE[k].to_string()));
                Some(Series::line(
                    *g,
                    PALETTE[k],
                    time.iter().copied().zip(y).collect(),
                ))
            })
            .collect();
        h.push_str(&figure(
            &Plot::new(
                format!("ligaments_{}", t.key()),
                format!("ligament forces: {}", t.name),
                time_label,
                "ligament force (N)",
                series,
            ),
            &items,
        ));
    }
    h.push_str("</div>\n");
    h
}

/// The `count` muscles with the largest peak force over the trial: (column, peak), largest first.
pub fn largest_muscles(tab: &NumTable, count: usize) -> Vec<(String, f64)> {
    let mut peaks: Vec<(String, f64)> = tab
        .header
        .iter()
        .filter(|c| c.ends_with("_N"))
        .filter_map(|c| {
            let peak = tab
                .column(c)?
                .into_iter()
                .filter(|v| v.is_finite())
                .fold(f64::NEG_INFINITY, f64::max);
            peak.is_finite().then(|| (c.clone(), peak))
        })
        .collect();
    peaks.sort_by(|a, b| b.1.total_cmp(&a.1).then_with(|| a.0.cmp(&b.0)));
    peaks.truncate(count);
    peaks
}

/// The ten largest muscle forces of each trial.
pub fn muscle_section(inputs: &Inputs, p: &mut Problems) -> String {
    let id = "muscle_forces";
    let (mut h, tables) = open_section(inputs, id, "Muscle forces", MUSCLE_FORCES, p);
    let Some(tables) = tables else { return h };
    h.push_str("<p>Per trial, the ten muscles with the largest peak force over the trial (active + passive). Lunge trials against TF flexion on the downward phase, other trials against time. The legend gives each muscle's peak.</p><div class=\"plots\">");
    for (t, tab) in &tables {
        let top = largest_muscles(tab, 10);
        let flex = tab.column(FLEXION).unwrap_or_default();
        let (x, n, x_label) = if t.is_lunge() {
            (
                flex.clone(),
                downward_phase(&flex).min(flex.len()),
                FLEXION_LABEL,
            )
        } else {
            {
                let (t, label) = time_axis(tab);
                (t, tab.rows.len(), label)
            }
        };
        let mut items = Vec::new();
        let series = top
            .iter()
            .enumerate()
            .filter_map(|(k, (c, peak))| {
                let y = tab.column(c)?;
                let name = c.trim_end_matches("_N");
                items.push((format!("{name} ({peak:.0} N)"), PALETTE10[k].to_string()));
                Some(Series::line(
                    name,
                    PALETTE10[k],
                    x[..n].iter().copied().zip(y[..n].iter().copied()).collect(),
                ))
            })
            .collect();
        h.push_str(&figure(
            &Plot::new(
                format!("muscles_{}", t.key()),
                format!("ten largest muscle forces: {}", t.name),
                x_label,
                "muscle force (N)",
                series,
            ),
            &items,
        ));
    }
    h.push_str("</div>\n");
    h
}

/// Per-frame counts and extremes of one trial's FDK status.
#[derive(Debug, Clone, PartialEq)]
pub struct StatusSummary {
    /// Frames in the status file.
    pub frames: usize,
    /// Frames whose FDK converged.
    pub converged: usize,
    /// Mean FDK iterations per frame.
    pub mean_iterations: f64,
    /// Most FDK iterations in a frame.
    pub max_iterations: f64,
    /// Largest FDK force residual over the frames (N).
    pub max_residual_force_n: f64,
    /// Largest FDK moment residual over the frames (N m).
    pub max_residual_moment_nm: f64,
    /// Frames per recruitment status 0 solved, 1 overloaded, 2 infeasible, 3 other.
    pub recruitment: [usize; 4],
    /// Largest muscle activation over the frames.
    pub peak_activation: f64,
    /// Mean wall time per frame (ms), when the file has `elapsed_ms`.
    pub mean_elapsed_ms: f64,
    /// Valid frames (the `valid` column; without one, the converged frames).
    pub valid: usize,
    /// Frames per flag code of the `flag` column ([`FLAGS`]; index 0 valid).
    pub flags: [usize; FLAGS.len()],
}

/// The `flag` codes of `<trial>_fdk_status.csv` (genu_fdk::output), by code.
pub const FLAGS: [&str; 7] = [
    "valid",
    "failed",
    "not converged",
    "foot on the ground without a measured load",
    "pelvis residual force above its limit",
    "pelvis residual moment above its limit",
    "recruitment overloaded",
];

fn finite_max(v: &[f64]) -> f64 {
    v.iter()
        .copied()
        .filter(|x| x.is_finite())
        .fold(f64::NAN, f64::max)
}

/// Counts and extremes of one `<trial>_fdk_status.csv`; missing columns give NaN.
pub fn summarize_status(tab: &NumTable) -> StatusSummary {
    let col = |c: &str| {
        tab.column(c)
            .unwrap_or_else(|| vec![f64::NAN; tab.rows.len()])
    };
    let it: Vec<f64> = col("iterations")
        .into_iter()
        .filter(|v| v.is_finite())
        .collect();
    let mut recruitment = [0; 4];
    for s in col("recruitment_status") {
        if s.is_finite() {
            recruitment[(s.round().clamp(0.0, 3.0)) as usize] += 1;
        }
    }
    let mut flags = [0; FLAGS.len()];
    for s in col("flag") {
        if s.is_finite() {
            flags[(s.round().clamp(0.0, (FLAGS.len() - 1) as f64)) as usize] += 1;
        }
    }
    let converged = col("converged").iter().filter(|v| **v == 1.0).count();
    StatusSummary {
        frames: tab.rows.len(),
        converged,
        valid: tab
            .column("valid")
            .map_or(converged, |v| v.iter().filter(|v| **v == 1.0).count()),
        flags,
        mean_iterations: if it.is_empty() {
            f64::NAN
        } else {
            it.iter().sum::<f64>() / it.len() as f64
        },
        max_iterations: finite_max(&it),
        max_residual_force_n: finite_max(&col("residual_force_N")),
        max_residual_moment_nm: finite_max(&col("residual_moment_Nm")),
        recruitment,
        peak_activation: finite_max(&col("max_activation")),
        mean_elapsed_ms: {
            let e: Vec<f64> = col("elapsed_ms")
                .into_iter()
                .filter(|v| v.is_finite())
                .collect();
            if e.is_empty() {
                f64::NAN
            } else {
                e.iter().sum::<f64>() / e.len() as f64
            }
        },
    }
}

fn num(v: f64, decimals: usize) -> String {
    if v.is_finite() {
        format!("{v:.decimals$}")
    } else {
        "–".into()
    }
}

/// Residual against time with its tolerance dashed and the frames that did
/// not converge marked; log axis when every residual is positive.
fn residual_plot(
    id: String,
    title: String,
    y_label: &str,
    tab: &NumTable,
    value: &str,
    tolerance: &str,
) -> Plot {
    let (time, time_label) = time_axis(tab);
    let y = tab.column(value).unwrap_or_default();
    let conv = tab.column("converged").unwrap_or_default();
    let mut series = vec![Series::line(
        value,
        MODEL_COLOR,
        time.iter().copied().zip(y.iter().copied()).collect(),
    )];
    if let Some(tol) = tab.column(tolerance) {
        series.push(
            Series::line(
                "tolerance",
                TRIAL_COLOR,
                time.iter().copied().zip(tol).collect(),
            )
            .with_style(LineStyle::Dashed),
        );
    }
    series.extend(marked(&time, &y, &conv, "not converged", REFERENCE_COLOR));
    let finite: Vec<f64> = y.iter().copied().filter(|v| v.is_finite()).collect();
    let log_y = !finite.is_empty() && finite.iter().all(|v| *v > 0.0);
    Plot {
        log_y,
        ..Plot::new(id, title, time_label, y_label, series)
    }
}

/// The frames excluded from the summaries, per reason: "none", or e.g.
/// "12 not converged; 3 recruitment overloaded".
fn excluded(s: &StatusSummary) -> String {
    let parts: Vec<String> = FLAGS
        .iter()
        .zip(&s.flags)
        .skip(1)
        .filter(|(_, n)| **n > 0)
        .map(|(f, n)| format!("{n} {f}"))
        .collect();
    if parts.is_empty() && s.valid < s.frames {
        format!("{} not converged", s.frames - s.valid)
    } else if parts.is_empty() {
        "none".into()
    } else {
        parts.join("; ")
    }
}

/// The pelvis residual force or moment against time: in body weights
/// (`<bw>_BW` or `<bw>_BWm`, BW x m) with the limit (`<bw>_limit_...`)
/// dashed when the file has them, else the magnitude of `n_cols` in `unit`;
/// the frames excluded from the summaries as points.
fn pelvis_plot(
    tab: &NumTable,
    key: &str,
    name: &str,
    what: &str,
    bw: &str,
    n_cols: [&str; 3],
    unit: &str,
) -> Plot {
    let (time, time_label) = time_axis(tab);
    let suffix = if what == "force" { "BW" } else { "BWm" };
    let (y, label) = match tab.column(&format!("{bw}_{suffix}")) {
        Some(y) => (
            y,
            format!(
                "|pelvis residual {what}| ({})",
                if what == "force" { "BW" } else { "BW·m" }
            ),
        ),
        None => (
            magnitude(tab, n_cols).unwrap_or_default(),
            format!("|pelvis residual {what}| ({unit})"),
        ),
    };
    let mut series = vec![Series::line(
        "magnitude",
        MODEL_COLOR,
        time.iter().copied().zip(y.iter().copied()).collect(),
    )];
    if let Some(limit) = tab.column(&format!("{bw}_limit_{suffix}")) {
        series.push(
            Series::line(
                "limit",
                REFERENCE_COLOR,
                time.iter().copied().zip(limit).collect(),
            )
            .with_style(LineStyle::Dashed),
        );
    }
    if let Some(valid) = tab.column("valid") {
        series.extend(marked(&time, &y, &valid, "excluded", TRIAL_COLOR));
    }
    Plot::new(
        format!("pelvis_{what}_{key}"),
        format!("pelvis residual {what}: {name}"),
        time_label,
        label,
        series,
    )
}

/// The first finite value of a column, as text with `decimals` (a dash without one).
fn first_value(tabs: &[(&TrialResults, NumTable)], column: &str, decimals: usize) -> String {
    let v = tabs
        .iter()
        .filter_map(|(_, t)| t.column(column))
        .flatten()
        .find(|v| v.is_finite())
        .unwrap_or(f64::NAN);
    num(v, decimals)
}

/// The points (time, y) of the frames whose `flag` (converged, valid) is not 1, as
/// a series; None when there are none.
fn marked(time: &[f64], y: &[f64], flag: &[f64], label: &str, color: &str) -> Option<Series> {
    let points: Vec<(f64, f64)> = time
        .iter()
        .zip(y)
        .zip(flag)
        .filter(|(_, c)| **c != 1.0)
        .map(|((t, v), _)| (*t, *v))
        .collect();
    (!points.is_empty()).then(|| Series {
        label: label.into(),
        color: color.into(),
        kind: SeriesKind::Points(points),
        style: LineStyle::Normal,
    })
}

fn magnitude(tab: &NumTable, cols: [&str; 3]) -> Option<Vec<f64>> {
    let c: Vec<Vec<f64>> = cols.iter().map(|n| tab.column(n)).collect::<Option<_>>()?;
    Some(
        (0..tab.rows.len())
            .map(|i| (c[0][i].powi(2) + c[1][i].powi(2) + c[2][i].powi(2)).sqrt())
            .collect(),
    )
}

/// The convergence table and per-trial residual, iteration and pelvis plots.
pub fn status_section(inputs: &Inputs, p: &mut Problems) -> String {
    let id = STATUS_ID;
    let (mut h, tables) = open_section(
        inputs,
        id,
        "Residuals and convergence per frame",
        FDK_STATUS,
        p,
    );
    let Some(tables) = tables else { return h };
    h.push_str("<table id=\"convergence-table\"><tr><th class=\"l\">folder</th><th class=\"l\">trial</th><th>frames</th><th>converged</th><th>not converged</th><th>iterations mean</th><th>iterations max</th><th>max residual force (N)</th><th>max residual moment (N·m)</th><th>recruitment solved</th><th>overloaded</th><th>infeasible</th><th>other</th><th>peak activation</th><th>mean time per frame (ms)</th><th>valid</th><th class=\"l\">excluded from the summaries (why)</th></tr>");
    for (t, tab) in &tables {
        let s = summarize_status(tab);
        let _ = write!(
            h,
            "<tr class=\"convergence\" data-key=\"{}\"><td class=\"l\">{}</td><td class=\"l\">{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td class=\"l\">{}</td></tr>",
            escape(&t.key()),
            escape(&t.folder),
            escape(&t.name),
            s.frames,
            s.converged,
            s.frames - s.converged,
            num(s.mean_iterations, 1),
            num(s.max_iterations, 0),
            num(s.max_residual_force_n, 3),
            num(s.max_residual_moment_nm, 4),
            s.recruitment[0],
            s.recruitment[1],
            s.recruitment[2],
            s.recruitment[3],
            num(s.peak_activation, 3),
            num(s.mean_elapsed_ms, 1),
            s.valid,
            escape(&excluded(&s))
        );
    }
    h.push_str("</table>");
    h.push_str("<p>Per trial: the FDK residual force and moment at the end of each frame's iterations (tolerance dashed, frames that did not converge in red), the iterations per frame, and the pelvis residual (the force and moment the ground would have to apply to the pelvis; its size measures how far the motion and the measured loads are from dynamic consistency), in body weights (BW) and body weights times metres (BW·m), with the limit dashed.</p>");
    let _ = write!(h, "<p id=\"frame-checks\">A frame is valid when its FDK solve converged and no check flagged it; only valid frames enter the lunge bands, the other plots and peaks (excluded frames are gaps) and the evaluation. The checks: a foot on the ground (its lowest point within 30 mm of the lowest it comes in the trial and slower than 0.5 m/s) without 20 N of measured vertical load under it; a pelvis residual force above {} BW or moment above {} BW·m (a fraction of body weight times the leg length, pelvis to calcaneus; the defaults and why: genu_fdk::checks::Limits); an overloaded recruitment. The table's last column says how many frames each trial excluded and why.</p>", first_value(&tables, "pelvis_F_limit_BW", 2), first_value(&tables, "pelvis_M_limit_BWm", 3));
    h.push_str(&legend(&[
        ("residual".into(), MODEL_COLOR.into()),
        ("tolerance (dashed)".into(), TRIAL_COLOR.into()),
        ("frame not converged".into(), REFERENCE_COLOR.into()),
        (
            "pelvis residual limit (dashed)".into(),
            REFERENCE_COLOR.into(),
        ),
        (
            "frame excluded from the summaries".into(),
            TRIAL_COLOR.into(),
        ),
    ]));
    for (t, tab) in &tables {
        let _ = write!(
            h,
            "<h3>{} / {}</h3><div class=\"plots\">",
            escape(&t.folder),
            escape(&t.name)
        );
        let k = t.key();
        h.push_str(&svg::render(&residual_plot(
            format!("fdk_force_{k}"),
            format!("FDK residual force: {}", t.name),
            "residual force (N)",
            tab,
            "residual_force_N",
            "tolerance_force_N",
        )));
        h.push_str(&svg::render(&residual_plot(
            format!("fdk_moment_{k}"),
            format!("FDK residual moment: {}", t.name),
            "residual moment (N·m)",
            tab,
            "residual_moment_Nm",
            "tolerance_moment_Nm",
        )));
        let (time, time_label) = time_axis(tab);
        let it = tab.column("iterations").unwrap_or_default();
        h.push_str(&svg::render(&Plot::new(
            format!("fdk_iterations_{k}"),
            format!("FDK iterations: {}", t.name),
            time_label,
            "iterations per frame",
            vec![Series::line(
                "iterations",
                MODEL_COLOR,
                time.iter().copied().zip(it).collect(),
            )],
        )));
        for (what, bw, n_cols, unit) in [
            (
                "force",
                "pelvis_F",
                ["pelvis_Fx_N", "pelvis_Fy_N", "pelvis_Fz_N"],
                "N",
            ),
            (
                "moment",
                "pelvis_M",
                ["pelvis_Mx_Nm", "pelvis_My_Nm", "pelvis_Mz_Nm"],
                "N·m",
            ),
        ] {
            h.push_str(&svg::render(&pelvis_plot(
                tab, &k, &t.name, what, bw, n_cols, unit,
            )));
        }
        h.push_str("</div>\n");
    }
    h
}

/// A TOML value as plain text (strings without quotes; seconds to 0.01 s).
fn toml_text(key: &str, v: &toml::Value) -> String {
    match v {
        toml::Value::String(s) => s.clone(),
        toml::Value::Float(f) if key.ends_with("_s") => format!("{f:.2}"),
        other => other.to_string(),
    }
}

/// `run.toml` as two tables: the `[run]` keys and one row per `[[trial]]`.
fn run_toml_tables(path: &Path) -> Result<String, String> {
    let text = std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
    let doc: toml::Table = text
        .parse()
        .map_err(|e: toml::de::Error| format!("{}: {e}", path.display()))?;
    let mut h = String::from("<table id=\"run-table\">");
    let run = match doc.get("run") {
        Some(toml::Value::Table(t)) => t.clone(),
        Some(_) => return Err(format!("{}: [run] is not a table", path.display())),
        None => toml::Table::new(),
    };
    let known = [
        "genu_version",
        "started_utc",
        "wall_time_s",
        "threads",
        "model",
    ];
    let keys: Vec<&String> = known
        .iter()
        .filter_map(|k| run.get_key_value(*k).map(|(k, _)| k))
        .chain(run.keys().filter(|k| !known.contains(&k.as_str())))
        .collect();
    for k in keys {
        let _ = write!(
            h,
            "<tr><th class=\"l\">{}</th><td class=\"l\">{}</td></tr>",
            escape(k),
            escape(&toml_text(k, &run[k.as_str()]))
        );
    }
    h.push_str("</table>");
    let trials: Vec<&toml::Table> = match doc.get("trial") {
        Some(toml::Value::Array(a)) => a.iter().filter_map(|v| v.as_table()).collect(),
        Some(_) => {
            return Err(format!(
                "{}: trial is not an array of tables",
                path.display()
            ))
        }
        None => Vec::new(),
    };
    if !trials.is_empty() {
        let mut cols: Vec<String> = ["folder", "name", "frames", "converged", "mko_s", "fdk_s"]
            .iter()
            .map(|s| s.to_string())
            .collect();
        for t in &trials {
            for k in t.keys() {
                if !cols.contains(k) {
                    cols.push(k.clone());
                }
            }
        }
        // Text left, numbers right, headers as their column.
        let text_col = |c: &str| {
            trials
                .iter()
                .find_map(|t| t.get(c))
                .is_none_or(|v| v.is_str())
        };
        let align = |text: bool| if text { " class=\"l\"" } else { "" };
        h.push_str("<table id=\"run-trials-table\"><tr>");
        for c in &cols {
            let _ = write!(h, "<th{}>{}</th>", align(text_col(c)), escape(c));
        }
        h.push_str("</tr>");
        for t in &trials {
            h.push_str("<tr class=\"run-trial\">");
            for c in &cols {
                let cell = t
                    .get(c)
                    .map(|v| toml_text(c, v))
                    .unwrap_or_else(|| "–".into());
                let _ = write!(h, "<td{}>{}</td>", align(text_col(c)), escape(&cell));
            }
            h.push_str("</tr>");
        }
        h.push_str("</table>");
    }
    Ok(h)
}

/// The run metadata: report facts, `run.toml` and the trials found.
pub fn run_section(inputs: &Inputs, p: &mut Problems) -> String {
    let id = "metadata";
    let mut h = format!("<h2 id=\"{id}\">Run</h2><table>");
    let _ = write!(
        h,
        "<tr><th>report built</th><td class=\"l\">{}</td></tr>",
        crate::utc_now()
    );
    let _ = write!(
        h,
        "<tr><th>report by genu-report</th><td class=\"l\">{}</td></tr>",
        env!("CARGO_PKG_VERSION")
    );
    let _ = write!(
        h,
        "<tr><th>results folder</th><td class=\"l\">{}</td></tr>",
        escape(
            &inputs
                .results
                .file_name()
                .map(|n| n.to_string_lossy().into_owned())
                .unwrap_or_default()
        )
    );
    let reference = inputs
        .reference
        .as_ref()
        .map(|(p, _)| {
            p.file_name()
                .map(|n| n.to_string_lossy().into_owned())
                .unwrap_or_default()
        })
        .unwrap_or_else(|| "none".into());
    let _ = write!(
        h,
        "<tr><th>reference</th><td class=\"l\">{}</td></tr></table>",
        escape(&reference)
    );
    h.push_str("<h3>run.toml</h3>");
    let run = inputs.results.join("run.toml");
    if run.is_file() {
        match run_toml_tables(&run) {
            Ok(t) => h.push_str(&t),
            Err(e) => h.push_str(&p.note(id, e)),
        }
    } else {
        h.push_str(&missing("no run.toml in the results folder"));
    }
    h.push_str("<h3>Trials found</h3><table id=\"trials\"><tr><th class=\"l\">folder</th><th class=\"l\">trial</th><th>frames</th><th>time (s)</th><th>max TF flexion (deg)</th><th class=\"l\">evaluated against the lunge reference</th></tr>");
    for t in &inputs.trials {
        let (frames, span, maxf) = match &t.measures {
            Ok(m) => {
                let time = m.column("time_s").unwrap_or_default();
                let span = match (time.first(), time.last()) {
                    (Some(a), Some(b)) => format!("{a:.2} – {b:.2}"),
                    _ => "–".into(),
                };
                (
                    m.rows.len().to_string(),
                    span,
                    num(finite_max(&m.column(FLEXION).unwrap_or_default()), 1),
                )
            }
            Err(_) => ("–".into(), "–".into(), "–".into()),
        };
        let _ = write!(h, "<tr class=\"trial\"><td class=\"l\">{}</td><td class=\"l\">{}</td><td>{frames}</td><td>{span}</td><td>{maxf}</td><td class=\"l\">{}</td></tr>", escape(&t.folder), escape(&t.name), if t.is_lunge() { "yes" } else { "no" });
    }
    h.push_str("</table>\n");
    if trial_files(inputs, FDK_STATUS).is_empty() {
        h.push_str("<p class=\"note\">No FDK outputs in this results folder: the secondary tibiofemoral and patellar coordinates follow the MKO coupling curves (defaults), so the secondary kinematics below are not predictions of the model.</p>\n");
    }
    h
}

/// The columns of rms.csv the report reads, in this order.
const RMS_COLUMNS: [&str; 7] = [
    "condition",
    "joint",
    "measure",
    "unit",
    "rms",
    "mean_difference",
    "frames",
];

/// rms.csv's rows as the [`RMS_COLUMNS`] fields, in that order.
fn rms_fields(header: &[String], rows: &[Vec<String>]) -> Result<Vec<[String; 7]>, String> {
    let idx: Vec<usize> = RMS_COLUMNS
        .iter()
        .map(|name| {
            header
                .iter()
                .position(|h| h == name)
                .ok_or_else(|| format!("no column {name}"))
        })
        .collect::<Result<_, _>>()?;
    Ok(rows
        .iter()
        .map(|r| std::array::from_fn(|k| r[idx[k]].clone()))
        .collect())
}

/// The dynamic-MRI headline: per joint (TF, then PF) and measure, the RMS
/// range over the conditions, from rms.csv as read.
fn rms_headline(rows: &[[String; 7]]) -> String {
    let mut parts = Vec::new();
    for joint in ["TF", "PF"] {
        let mut keys: Vec<(&str, &str)> = Vec::new();
        for r in rows.iter().filter(|r| r[1] == joint) {
            if !keys.contains(&(r[2].as_str(), r[3].as_str())) {
                keys.push((&r[2], &r[3]));
            }
        }
        let cells: Vec<String> = keys
            .iter()
            .filter_map(|(m, u)| {
                let v: Vec<f64> = rows
                    .iter()
                    .filter(|r| r[1] == joint && r[2] == *m && r[3] == *u)
                    .filter_map(|r| r[4].parse::<f64>().ok())
                    .filter(|v| v.is_finite())
                    .collect();
                let lo = v.iter().copied().fold(f64::INFINITY, f64::min);
                let hi = v.iter().copied().fold(f64::NEG_INFINITY, f64::max);
                let (lo, hi) = (format!("{lo:.1}"), format!("{hi:.1}"));
                let range = if lo == hi { lo } else { format!("{lo}–{hi}") };
                (!v.is_empty()).then(|| format!("{m} {range} {u}"))
            })
            .collect();
        if !cells.is_empty() {
            parts.push(format!("{joint} {}", cells.join(", ")));
        }
    }
    format!(
        "<p class=\"note\" id=\"mri-headline\"><b>RMS of predicted − measured, range over the conditions:</b> {}.</p>",
        escape(&parts.join("; "))
    )
}

/// rms.csv as one row per measure and RMS, mean difference and frames per
/// condition, values as written (frames differ where measured values are
/// missing).
fn rms_table(rows: &[[String; 7]]) -> String {
    let (ic, ij, im, iu, ir, id, iframes) = (0, 1, 2, 3, 4, 5, 6);
    let mut conditions: Vec<&str> = MRI_CONDITIONS
        .iter()
        .copied()
        .filter(|c| rows.iter().any(|r| r[ic] == *c))
        .collect();
    for r in rows {
        if !conditions.contains(&r[ic].as_str()) {
            conditions.push(&r[ic]);
        }
    }
    let mut keys: Vec<(&str, &str, &str)> = Vec::new();
    for r in rows {
        let k = (r[ij].as_str(), r[im].as_str(), r[iu].as_str());
        if !keys.contains(&k) {
            keys.push(k);
        }
    }
    let mut h = String::from("<table id=\"mri-rms-table\"><tr><th class=\"l\" rowspan=\"2\">joint</th><th class=\"l\" rowspan=\"2\">measure</th><th class=\"l\" rowspan=\"2\">unit</th>");
    for c in &conditions {
        let _ = write!(h, "<th colspan=\"3\">{}</th>", escape(c));
    }
    h.push_str("</tr><tr>");
    for _ in &conditions {
        h.push_str("<th>RMS</th><th>mean difference</th><th>frames</th>");
    }
    h.push_str("</tr>");
    let shown = |v: &str| {
        if v.is_empty() || v.eq_ignore_ascii_case("nan") {
            "–".to_string()
        } else {
            escape(v)
        }
    };
    for (j, m, u) in keys {
        let _ = write!(h, "<tr class=\"mri-rms\" data-key=\"{}_{}\"><td class=\"l\">{}</td><td class=\"l\">{}</td><td class=\"l\">{}</td>", escape(j), escape(m), escape(j), escape(m), escape(u));
        for c in &conditions {
            match rows
                .iter()
                .find(|r| r[ic] == *c && r[ij] == j && r[im] == m && r[iu] == u)
            {
                Some(r) => {
                    let _ = write!(
                        h,
                        "<td>{}</td><td>{}</td><td>{}</td>",
                        shown(&r[ir]),
                        shown(&r[id]),
                        shown(&r[iframes])
                    );
                }
                None => h.push_str("<td>–</td><td>–</td><td>–</td>"),
            }
        }
        h.push_str("</tr>");
    }
    h.push_str("</table>");
    h
}

/// A CSV table as read, every field as written; rows for which `bold`
/// holds are set in bold.
pub(crate) fn text_table(
    header: &[String],
    rows: &[Vec<String>],
    bold: impl Fn(&[String]) -> bool,
) -> String {
    let mut h = String::from("<table><tr>");
    for c in header {
        let _ = write!(h, "<th>{}</th>", escape(c));
    }
    h.push_str("</tr>");
    for r in rows {
        h.push_str("<tr>");
        for v in r {
            if bold(r) {
                let _ = write!(h, "<td><b>{}</b></td>", escape(v));
            } else {
                let _ = write!(h, "<td>{}</td>", escape(v));
            }
        }
        h.push_str("</tr>");
    }
    h.push_str("</table>");
    h
}

/// A text CSV (header and fields as written), each row checked for its field count.
pub(crate) fn read_text_csv(path: &Path) -> Result<(Vec<String>, Vec<Vec<String>>), String> {
    let text = std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
    let (header, records) = crate::csv_records(&text);
    let mut rows = Vec::new();
    for (line, f) in records {
        if f.len() != header.len() {
            return Err(format!(
                "{}:{line}: {} fields, header has {}",
                path.display(),
                f.len(),
                header.len()
            ));
        }
        rows.push(f);
    }
    Ok((header, rows))
}

/// The dynamic-MRI validation: the RMS table and predicted against measured
/// curves per condition and measure.
pub fn mri_section(inputs: &Inputs, p: &mut Problems) -> String {
    let id = "dynamic_mri";
    let mut h = format!("<h2 id=\"{id}\">Dynamic MRI validation</h2>");
    let dir = inputs.results.join("dynamic_mri");
    if !dir.is_dir() {
        h.push_str(&missing("no dynamic_mri folder in the results"));
        return h;
    }
    h.push_str("<p><b>Validation</b>: the subject the model was built from, real imaging of the same knee. The Lenhart subject's knee flexed cyclically (about 5 to 45 deg) while lying supine, imaged by dynamic MRI: passive, against an elastic load and against an inertial load. Model predictions (line) and the measured poses (points) per imaging frame.</p>");
    h.push_str(&legend(&[
        ("predicted".into(), MODEL_COLOR.into()),
        ("measured".into(), REFERENCE_COLOR.into()),
    ]));
    h.push_str("<h3>RMS differences</h3>");
    let rms = dir.join("rms.csv");
    if rms.is_file() {
        match read_text_csv(&rms).and_then(|(header, rows)| {
            rms_fields(&header, &rows).map_err(|e| format!("{}: {e}", rms.display()))
        }) {
            Ok(rows) => {
                h.push_str(&rms_headline(&rows));
                h.push_str(&rms_table(&rows));
            }
            Err(e) => h.push_str(&p.note(id, e)),
        }
    } else {
        h.push_str(&missing("no dynamic_mri/rms.csv"));
    }
    for condition in MRI_CONDITIONS {
        let _ = write!(h, "<h3>{condition}</h3>");
        let path = dir.join(format!("{condition}_measures.csv"));
        if !path.is_file() {
            h.push_str(&missing(&format!(
                "no dynamic_mri/{condition}_measures.csv"
            )));
            continue;
        }
        let tab = match read_num_csv(&path) {
            Ok(t) => t,
            Err(e) => {
                h.push_str(&p.note(id, e.to_string()));
                continue;
            }
        };
        let frame = tab
            .column("frame")
            .unwrap_or_else(|| (0..tab.rows.len()).map(|i| i as f64).collect());
        let xy = |y: Vec<f64>| frame.iter().copied().zip(y).collect::<Vec<_>>();
        h.push_str("<div class=\"plots\">");
        if let Some(f) = tab.column(FLEXION) {
            h.push_str(&svg::render(&Plot::new(
                format!("mri_{condition}_TF_flexion"),
                format!("{condition}: measured TF flexion (drives the model)"),
                "imaging frame",
                FLEXION_LABEL,
                vec![Series::line("TF flexion", REFERENCE_COLOR, xy(f))],
            )));
        }
        let mut absent = Vec::new();
        for m in MEASURES.iter().filter(|m| m.joint != "PT") {
            let (joint, measure, unit, what) = (m.joint, m.name, m.unit, m.description);
            let c = m.column();
            let (pred, meas) = (
                tab.column(&format!("{c}_predicted")),
                tab.column(&format!("{c}_measured")),
            );
            if pred.is_none() && meas.is_none() {
                absent.push(c);
                continue;
            }
            let mut series = Vec::new();
            if let Some(y) = pred {
                series.push(Series::line("predicted", MODEL_COLOR, xy(y)));
            }
            if let Some(y) = meas {
                let pts = xy(y);
                series.push(
                    Series::line("measured", REFERENCE_COLOR, pts.clone())
                        .with_style(LineStyle::Thin),
                );
                series.push(Series {
                    label: "measured".into(),
                    color: REFERENCE_COLOR.into(),
                    kind: SeriesKind::Points(pts),
                    style: LineStyle::Normal,
                });
            }
            let short = measure.split('_').next().unwrap_or(measure);
            h.push_str(&svg::render(&Plot::new(
                format!("mri_{condition}_{c}"),
                format!("{condition}: {joint} {short} {what}"),
                "imaging frame",
                format!("{joint} {short} ({unit})"),
                series,
            )));
        }
        h.push_str("</div>");
        if !absent.is_empty() {
            h.push_str(&p.note(
                id,
                format!("{}: no columns for {}", path.display(), absent.join(", ")),
            ));
        }
    }
    h.push('\n');
    h
}

/// The fluoroscopy validation (`genu validate fluoroscopy`): its RMS table
/// as written, and the simulated mean cycle against the measured one for
/// every coordinate the cycles file holds (`measured_<c>_<unit>`,
/// `simulated_<c>_<unit>` against `percent`).
pub fn fluoroscopy_section(inputs: &Inputs, p: &mut Problems) -> String {
    let id = "fluoroscopy";
    let mut h = format!("<h2 id=\"{id}\">Fluoroscopy validation</h2>");
    let dir = inputs.results.join("fluoroscopy");
    if !dir.is_dir() {
        h.push_str(&missing(
            "no fluoroscopy folder in the results (genu validate fluoroscopy)",
        ));
        return h;
    }
    h.push_str("<p>The pose of the femoral component frame relative to the tibial component frame over the right gait cycles of the treadmill walking trial (heel strikes at a vertical-force threshold), converged FDK frames only: translations along the tibial component's axes and body-fixed x-y-z rotations. RMS differences to the measured mean cycle, for the simulated mean cycle (also offset-free: each curve without its mean over the cycle) and for each cycle.</p>");
    let rms = dir.join("rms.csv");
    match read_text_csv(&rms) {
        Ok((header, rows)) => h.push_str(&text_table(&header, &rows, |_| false)),
        Err(e) => h.push_str(&p.note(id, e)),
    }
    let cycles = dir.join("cycles.csv");
    let tab = match read_num_csv(&cycles) {
        Ok(t) => t,
        Err(e) => {
            h.push_str(&p.note(id, e.to_string()));
            return h;
        }
    };
    h.push_str(&legend(&[
        (
            "simulated mean (thin: each cycle)".into(),
            MODEL_COLOR.into(),
        ),
        ("measured".into(), REFERENCE_COLOR.into()),
    ]));
    let percent = tab.column("percent").unwrap_or_default();
    let xy = |y: Vec<f64>| percent.iter().copied().zip(y).collect::<Vec<_>>();
    h.push_str("<div class=\"plots\">");
    for m in tab
        .header
        .iter()
        .filter_map(|c| c.strip_prefix("measured_"))
    {
        let (Some(meas), Some(sim)) = (
            tab.column(&format!("measured_{m}")),
            tab.column(&format!("simulated_{m}")),
        ) else {
            continue;
        };
        let (name, unit) = m.rsplit_once('_').unwrap_or((m, ""));
        // Each simulated cycle (cycle<k>_<m>) thin behind the mean.
        let mut series: Vec<Series> = tab
            .header
            .iter()
            .filter(|c| {
                c.strip_prefix("cycle")
                    .and_then(|r| r.split_once('_'))
                    .is_some_and(|(k, rest)| rest == m && k.parse::<usize>().is_ok())
            })
            .filter_map(|c| tab.column(c))
            .map(|y| Series::line("", MODEL_COLOR, xy(y)).with_style(LineStyle::Thin))
            .collect();
        series
            .push(Series::line("simulated mean", MODEL_COLOR, xy(sim)).with_style(LineStyle::Bold));
        series.push(Series::line("measured", REFERENCE_COLOR, xy(meas)));
        h.push_str(&svg::render(&Plot::new(
            format!("fluoroscopy_{m}"),
            format!("femoral relative to tibial component: {name}"),
            "gait cycle (%)",
            format!("{name} ({unit})"),
            series,
        )));
    }
    h.push_str("</div>");
    h
}
