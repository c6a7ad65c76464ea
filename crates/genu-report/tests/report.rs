//! The report built from a small synthetic results folder: one plot per
//! clinical measure with data, the evaluation table taken from the file, and
//! FDK sections that appear only when their outputs exist.

use std::path::{Path, PathBuf};

use genu_report::{write_report, MEASURES};

/// A fresh folder under the system temp dir, unique per test.
fn temp_dir(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("genu-report-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

const EVAL: &str = "joint,measure,condition,n_model,model_mean,model_sd,reference_mean,reference_sd,difference,standard_error
TF,ML_mm,20,2,2.8607,0.0100,2.2900,1.1800,0.5707,0.5900
TF,AP_mm,45,1,3.8760,,1.3000,2.5700,2.5760,1.2850
PF,FE_deg,ROM,2,40.0000,1.0000,45.0000,5.0000,-5.0000,2.5000
";

/// Two lunges (down to a peak, then up) and a walk, with marker errors.
fn synthetic_results(tag: &str) -> PathBuf {
    let root = temp_dir(tag);
    let header: Vec<String> = std::iter::once("time_s".to_string()).chain(std::iter::once("TF_flexion_deg".to_string())).chain(MEASURES.iter().map(|(j, m, ..)| format!("{j}_{m}"))).collect();
    let write_trial = |folder: &str, name: &str, peak: f64, n: usize| {
        let dir = root.join(folder);
        std::fs::create_dir_all(dir.join("mko")).unwrap();
        let mut csv = header.join(",") + "\n";
        let mut sto = format!("{name}_mko_marker_errors\nversion=1\nnRows={n}\nnColumns=5\ninDegrees=no\nendheader\ntime\tmarker_error_RMS\tmarker_error_max\tmarkers_used\tflagged\n");
        for i in 0..n {
            let t = i as f64 * 0.01;
            let flex = peak * (std::f64::consts::PI * i as f64 / (n - 1) as f64).sin();
            let row: Vec<String> = [t, flex].into_iter().chain((0..MEASURES.len()).map(|k| 0.1 * (k + 1) as f64 * flex)).map(|v| v.to_string()).collect();
            csv += &(row.join(",") + "\n");
            sto += &format!("{t}\t{}\t{}\t15\t0\n", 0.0005 + 1e-5 * i as f64, 0.001);
        }
        std::fs::write(dir.join(format!("{name}_clinical_measures.csv")), csv).unwrap();
        std::fs::write(dir.join("mko").join(format!("{name}_mko_marker_errors.sto")), sto).unwrap();
    };
    write_trial("lunges", "lunge_a", 95.0, 21);
    write_trial("lunges", "lunge_b", 70.0, 15);
    write_trial("walk", "overground", 60.0, 11);
    std::fs::write(root.join("evaluation.csv"), EVAL).unwrap();
    root
}

fn reference_file(root: &Path) -> PathBuf {
    let mut text = String::from("joint,measure,condition,mean,sd\n");
    for (j, m, ..) in MEASURES {
        for c in [20, 45, 60, 90] {
            text += &format!("{j},{m},{c},{},{}\n", c as f64 * 0.05, 1.5);
        }
        text += &format!("{j},{m},ROM,3.0,1.0\n");
    }
    let p = root.join("reference.csv");
    std::fs::write(&p, text).unwrap();
    p
}

/// The `<svg ...>...</svg>` element whose data-plot is `id`.
fn svg_of<'a>(html: &'a str, id: &str) -> Option<&'a str> {
    let start = html.find(&format!(r#"data-plot="{id}""#))?;
    let open = html[..start].rfind("<svg")?;
    let end = html[open..].find("</svg>")? + open + 6;
    Some(&html[open..end])
}

/// The number of points in each data path of an SVG.
fn path_points(svg: &str) -> Vec<usize> {
    svg.split(r#"<path class="data""#).skip(1).map(|p| {
        let d = p.split(r#" d=""#).nth(1).unwrap_or("").split('"').next().unwrap_or("");
        d.split_whitespace().filter(|s| s.starts_with('M') || s.starts_with('L')).count()
    }).collect()
}

/// Evaluation table rows as (data-key, cell texts).
fn eval_rows(html: &str) -> Vec<(String, Vec<String>)> {
    html.split(r#"<tr class="eval" data-key=""#).skip(1).map(|r| {
        let key = r.split('"').next().unwrap().to_string();
        let row = r.split("</tr>").next().unwrap();
        let cells = row.split("<td").skip(1).map(|c| c.split_once('>').unwrap().1.split("</td>").next().unwrap().to_string()).collect();
        (key, cells)
    }).collect()
}

#[test]
fn every_measure_has_a_plot_with_data_and_the_table_has_every_row() {
    let root = synthetic_results("plots");
    let reference = reference_file(&root);
    let out = write_report(&root, Some(&reference)).unwrap();
    let html = std::fs::read_to_string(&out).unwrap();
    assert!(html.starts_with("<!DOCTYPE html>") && html.trim_end().ends_with("</html>"));
    // Self-contained: no scripts, no external resources.
    assert!(!html.contains("<script"));
    let without_ns = html.replace(r#"xmlns="http://www.w3.org/2000/svg""#, "");
    assert!(!without_ns.contains("http:") && !without_ns.contains("https:"), "the report links to the network");

    assert_eq!(MEASURES.len(), 17);
    for (j, m, ..) in MEASURES {
        let id = format!("{j}_{m}");
        let svg = svg_of(&html, &id).unwrap_or_else(|| panic!("no plot {id}"));
        let pts = path_points(svg);
        // Two lunge trials, not the walk; the downward phase only: up to the peak
        // frame of a 21- and a 15-frame half sine (frames 0..=10 and 0..=7).
        assert_eq!(pts, vec![11, 8], "{id}");
        // Reference means with SD bars at 20/45/60/90 deg (ROM is not a point).
        let refs = svg.split(r#"<g class="ref""#).nth(1).expect("reference group");
        assert_eq!(refs.split("</g>").next().unwrap().matches("<circle").count(), 4, "{id}");
        assert!(svg.contains("TF flexion (deg)"));
        let unit = if m.ends_with("_mm") { "(mm)" } else { "(deg)" };
        assert!(svg.contains(unit), "{id} has no unit");
    }
    // One SVG per measure plus one marker-error plot per trial, nothing else.
    assert_eq!(html.matches("<svg").count(), 17 + 3);
    for t in ["mko_lunges_lunge_a", "mko_lunges_lunge_b", "mko_walk_overground"] {
        let pts = path_points(svg_of(&html, t).unwrap());
        assert_eq!(pts.len(), 1, "{t}");
        assert!(pts[0] > 1, "{t}");
    }

    let rows = eval_rows(&html);
    let keys: Vec<&str> = rows.iter().map(|(k, _)| k.as_str()).collect();
    assert_eq!(keys, ["TF_ML_mm_20", "TF_AP_mm_45", "PF_FE_deg_ROM"]);
    assert_eq!(rows[0].1, ["TF", "ML", "mm", "20 deg", "2", "2.8607", "0.0100", "2.2900", "1.1800", "0.5707", "0.5900"]);
    assert_eq!(rows[2].1[2], "deg");
    // A single trial has no SD: the empty field shows as a dash.
    assert_eq!(rows[1].1[6], "–");

    // Metadata: the three trials with their frame counts; FDK not yet computed.
    assert_eq!(html.matches(r#"<tr class="trial">"#).count(), 3);
    assert!(html.contains("<td>21</td>") && html.contains("<td>15</td>") && html.contains("<td>11</td>"));
    assert_eq!(html.matches("Not yet computed").count(), 3);
    assert!(html.contains("positive in adduction (varus)"));
    std::fs::remove_dir_all(&root).unwrap();
}

#[test]
fn changing_one_value_in_evaluation_csv_changes_the_table() {
    let root = synthetic_results("edit");
    let before = std::fs::read_to_string(write_report(&root, None).unwrap()).unwrap();
    let edited = EVAL.replace("2.5760,1.2850", "9.8765,1.2850");
    assert_ne!(edited, EVAL);
    std::fs::write(root.join("evaluation.csv"), edited).unwrap();
    let after = std::fs::read_to_string(write_report(&root, None).unwrap()).unwrap();
    let (b, a) = (eval_rows(&before), eval_rows(&after));
    assert_eq!(b[1].1[9], "2.5760");
    assert_eq!(a[1].1[9], "9.8765");
    // Only that cell changed.
    assert_eq!(b[0], a[0]);
    assert_eq!(b[2], a[2]);
    std::fs::remove_dir_all(&root).unwrap();
}

#[test]
fn fdk_sections_appear_when_their_files_exist() {
    let root = synthetic_results("fdk");
    std::fs::write(root.join("lunges").join("lunge_a_contact_forces.csv"), "time_s,TF_medial_SI_BW,TF_lateral_SI_BW\n0,1.0,0.8\n0.01,1.5,1.1\n0.02,2.0,1.3\n").unwrap();
    let html = std::fs::read_to_string(write_report(&root, None).unwrap()).unwrap();
    let svg = svg_of(&html, "contact_forces_lunge_a").expect("contact forces plot");
    assert_eq!(path_points(svg), vec![3, 3]);
    // Ligament and muscle forces still missing.
    assert_eq!(html.matches("Not yet computed").count(), 2);
    std::fs::remove_dir_all(&root).unwrap();
}

#[test]
fn a_malformed_evaluation_file_is_an_error_naming_the_line() {
    let root = synthetic_results("bad");
    std::fs::write(root.join("evaluation.csv"), EVAL.replace("TF,AP_mm,45,1,", "TF,AP_mm,45,")).unwrap();
    let e = write_report(&root, None).unwrap_err().to_string();
    assert!(e.contains("evaluation.csv:3"), "{e}");
    std::fs::remove_dir_all(&root).unwrap();
}
