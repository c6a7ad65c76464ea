//! The OpenSim-JAM section (`genu validate jam`, in the results' `jam`
//! folder): its RMS table as `rms.csv` has it, and per case the predicted
//! against the reference's series of every quantity its
//! `<case>_compared.csv` holds (`<quantity>_<unit>_predicted` and
//! `_reference` against `time`, the compared frames marked), in the
//! order of the file. Cases and quantities come from the files.

use std::fmt::Write;

use crate::sections::{missing, read_text_csv, text_table};
use crate::svg::{self, escape, LineStyle, Plot, Series, SeriesKind};
use crate::{legend, read_num_csv, Inputs, Problems, MODEL_COLOR, REFERENCE_COLOR};

/// The results' subfolder `genu validate jam` writes into in the main job.
pub const JAM_DIR: &str = "jam";

/// Suffix of the per-case series files.
pub const COMPARED_SUFFIX: &str = "_compared.csv";

/// The section: RMS table, then one block of plots per case.
pub fn jam_section(inputs: &Inputs, p: &mut Problems) -> String {
    let id = "jam";
    let mut h = format!("<h2 id=\"{id}\">OpenSim-JAM parity</h2>");
    let dir = inputs.results.join(JAM_DIR);
    if !dir.is_dir() {
        h.push_str(&missing(&format!(
            "no {JAM_DIR} folder in the results (genu validate jam)"
        )));
        return h;
    }
    h.push_str("<p><b>Parity</b>: the reference implementation's own simulations of the same knee (OpenSim-JAM's ForsimTool cases and COMAK's walk), solved by genu with the reference's boundary conditions. RMS of predicted − reference over the compared frames (quasi-static frames of the ForsimTool runs; COMAK's frames), against the issue's bounds; bold: outside its bound.</p>");
    let rms = dir.join("rms.csv");
    let mut cases: Vec<String> = Vec::new();
    match read_text_csv(&rms) {
        Ok((header, rows)) => {
            let col = |name: &str| header.iter().position(|c| c == name);
            let within = col("within");
            h.push_str(&text_table(&header, &rows, |r| {
                within.is_some_and(|i| r[i] == "false")
            }));
            if let Some(i) = col("case") {
                for r in &rows {
                    if !cases.contains(&r[i]) {
                        cases.push(r[i].clone());
                    }
                }
            }
        }
        Err(e) => h.push_str(&p.note(id, e)),
    }
    // Cases with a series file that rms.csv does not name, after its own.
    if let Ok(entries) = std::fs::read_dir(&dir) {
        let mut extra: Vec<String> = entries
            .filter_map(|e| {
                let name = e.ok()?.file_name().to_string_lossy().into_owned();
                Some(name.strip_suffix(COMPARED_SUFFIX)?.to_string())
            })
            .filter(|c| !cases.contains(c))
            .collect();
        extra.sort();
        cases.extend(extra);
    }
    h.push_str(&legend(&[
        ("predicted".into(), MODEL_COLOR.into()),
        (
            "reference (points: compared frames)".into(),
            REFERENCE_COLOR.into(),
        ),
    ]));
    for case in &cases {
        let _ = write!(h, "<h3>{}</h3>", escape(case));
        let path = dir.join(format!("{case}{COMPARED_SUFFIX}"));
        if !path.is_file() {
            h.push_str(&missing(&format!("no {JAM_DIR}/{case}{COMPARED_SUFFIX}")));
            continue;
        }
        let tab = match read_num_csv(&path) {
            Ok(t) => t,
            Err(e) => {
                h.push_str(&p.note(id, e.to_string()));
                continue;
            }
        };
        let (Some(time), Some(compared)) = (tab.column("time"), tab.column("compared")) else {
            h.push_str(&p.note(
                id,
                format!("{}: no time or compared column", path.display()),
            ));
            continue;
        };
        h.push_str("<div class=\"plots\">");
        for key in tab
            .header
            .iter()
            .filter_map(|c| c.strip_suffix("_predicted"))
        {
            let (Some(pred), Some(refv)) = (
                tab.column(&format!("{key}_predicted")),
                tab.column(&format!("{key}_reference")),
            ) else {
                continue;
            };
            let (quantity, unit) = key.rsplit_once('_').unwrap_or((key, ""));
            let unit = if unit == "%" { "% F_max" } else { unit };
            let xy = |y: &[f64]| time.iter().copied().zip(y.iter().copied()).collect();
            let marked: Vec<(f64, f64)> = (0..time.len())
                .filter(|&k| compared[k] == 1.0)
                .map(|k| (time[k], refv[k]))
                .collect();
            let series = vec![
                Series::line("reference", REFERENCE_COLOR, xy(&refv)).with_style(LineStyle::Thin),
                Series {
                    label: "compared".into(),
                    color: REFERENCE_COLOR.into(),
                    kind: SeriesKind::Points(marked),
                    style: LineStyle::Normal,
                },
                Series::line("predicted", MODEL_COLOR, xy(&pred)),
            ];
            h.push_str(&svg::render(&Plot::new(
                format!("jam_{case}_{quantity}"),
                format!("{case}: {quantity}"),
                "time (s)",
                format!("{quantity} ({unit})"),
                series,
            )));
        }
        h.push_str("</div>");
    }
    h.push('\n');
    h
}
