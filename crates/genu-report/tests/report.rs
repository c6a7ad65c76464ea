//! The report built from a small synthetic results folder written by the
//! tests: one plot per clinical measure with the model band, the evaluation
//! table taken from the file, the FDK sections (contact, ligament and muscle
//! forces, residuals and convergence), run metadata and the dynamic-MRI
//! validation when their files exist, "Not yet computed" when they do not,
//! and a broken file shown in its own section without stopping the rest.

use std::f64::consts::PI;
use std::path::{Path, PathBuf};

use genu_report::sections::{group_sum, largest_muscles, MRI_CONDITIONS};

/// The contact sites the synthetic FDK files carry: the report plots what
/// the files name (here a fifth site as a model with a fifth pair has).
const CONTACT_SITES: [&str; 5] = [
    "tf_medial",
    "tf_lateral",
    "pf_contact",
    "patella_bone",
    "fifth_pair",
];
use genu_report::{write_report, NumTable, MEASURES};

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

/// The trials: (folder, name, peak flexion (deg), frames, offset added to
/// every measure). Peaks between whole degrees so that the number of whole
/// degrees reached is unambiguous (0..=95 and 0..=70).
const TRIALS: [(&str, &str, f64, usize, f64); 3] = [
    ("lunges", "lunge_a", 95.5, 21, 0.0),
    ("lunges", "lunge_b", 70.5, 15, 1.0),
    ("walk", "overground", 60.0, 11, 0.0),
];

/// Twelve muscles; muscle k has peak force proportional to k + 1, so the
/// ten largest are m12 down to m3.
const MUSCLES: usize = 12;

fn write_csv(path: &Path, header: &[String], rows: &[Vec<f64>]) {
    let mut s = header.join(",") + "\n";
    for r in rows {
        s += &(r
            .iter()
            .map(|v| v.to_string())
            .collect::<Vec<_>>()
            .join(",")
            + "\n");
    }
    std::fs::write(path, s).unwrap();
}

fn flexion(peak: f64, n: usize, i: usize) -> f64 {
    peak * (PI * i as f64 / (n - 1) as f64).sin()
}

fn strings(v: &[&str]) -> Vec<String> {
    v.iter().map(|s| s.to_string()).collect()
}

/// The FDK outputs of one trial in the formats the FDK stage writes.
fn write_fdk(dir: &Path, name: &str, peak: f64, n: usize) {
    let frames: Vec<(f64, f64)> = (0..n)
        .map(|i| (i as f64 * 0.01, flexion(peak, n, i)))
        .collect();
    let base = strings(&["time_s", "TF_flexion_deg"]);

    let mut header = base.clone();
    for s in CONTACT_SITES {
        for c in [
            "AP_N",
            "SI_N",
            "ML_N",
            "AP_BW",
            "SI_BW",
            "ML_BW",
            "total_BW",
            "COP_AP_mm",
            "COP_SI_mm",
            "COP_ML_mm",
            "area_mm2",
        ] {
            header.push(format!("{s}_{c}"));
        }
    }
    let rows: Vec<Vec<f64>> = frames
        .iter()
        .map(|(t, f)| {
            let mut r = vec![*t, *f];
            for k in 0..CONTACT_SITES.len() {
                let (ap, si, ml) = (
                    0.1 * f / 90.0,
                    (1.0 + k as f64) * f / 90.0,
                    -0.05 * f / 90.0,
                );
                r.extend([
                    ap * 700.0,
                    si * 700.0,
                    ml * 700.0,
                    ap,
                    si,
                    ml,
                    (ap * ap + si * si + ml * ml).sqrt(),
                    f64::NAN,
                    f64::NAN,
                    f64::NAN,
                    100.0,
                ]);
            }
            r
        })
        .collect();
    write_csv(
        &dir.join(format!("{name}_contact_forces.csv")),
        &header,
        &rows,
    );

    // MCLp absent: the MCL group sums the two bundles that exist.
    let ligaments = [
        "ACLam", "ACLpl", "PCLal", "PCLpm", "MCLs", "MCLd", "LCL", "PFL", "pCAP", "mPFL", "lPFL",
    ];
    let mut header = base.clone();
    header.extend(ligaments.iter().map(|l| format!("{l}_N")));
    header.push("patellar_tendon_N".into());
    let rows: Vec<Vec<f64>> = frames
        .iter()
        .map(|(t, f)| {
            [*t, *f]
                .into_iter()
                .chain((0..ligaments.len()).map(|k| (k + 1) as f64 * (1.0 + f)))
                .chain([1000.0 + f])
                .collect()
        })
        .collect();
    write_csv(
        &dir.join(format!("{name}_ligament_forces.csv")),
        &header,
        &rows,
    );

    let mut header = base.clone();
    header.extend((1..=MUSCLES).map(|k| format!("m{k}_N")));
    let rows: Vec<Vec<f64>> = frames
        .iter()
        .map(|(t, f)| {
            [*t, *f]
                .into_iter()
                .chain((1..=MUSCLES).map(|k| k as f64 * 10.0 * (1.0 + f / 100.0)))
                .collect()
        })
        .collect();
    write_csv(
        &dir.join(format!("{name}_muscle_forces.csv")),
        &header,
        &rows,
    );

    let mut header = base;
    header.extend(strings(&[
        "converged",
        "iterations",
        "residual_force_N",
        "residual_moment_Nm",
        "tolerance_force_N",
        "tolerance_moment_Nm",
        "recruitment_status",
        "max_activation",
        "pelvis_Fx_N",
        "pelvis_Fy_N",
        "pelvis_Fz_N",
        "pelvis_Mx_Nm",
        "pelvis_My_Nm",
        "pelvis_Mz_Nm",
        "elapsed_ms",
    ]));
    // Frame 5 does not converge (and its recruitment is overloaded).
    let rows: Vec<Vec<f64>> = frames
        .iter()
        .enumerate()
        .map(|(i, (t, f))| {
            let bad = i == 5;
            vec![
                *t,
                *f,
                if bad { 0.0 } else { 1.0 },
                if bad { 20.0 } else { 3.0 + (i % 3) as f64 },
                if bad { 2.0 } else { 1e-3 * (1.0 + i as f64) },
                if bad { 0.3 } else { 1e-4 },
                0.5,
                0.05,
                if bad { 1.0 } else { 0.0 },
                0.2 + f / 200.0,
                3.0,
                4.0,
                0.0,
                1.0,
                2.0,
                2.0,
                10.0 + i as f64,
            ]
        })
        .collect();
    write_csv(&dir.join(format!("{name}_fdk_status.csv")), &header, &rows);
}

const RUN_TOML: &str = r#"[run]
genu_version = "0.1.0-test"
started_utc = "2026-12-13T22:00:00Z"
wall_time_s = 123.456
threads = 2
model = "lenhart2015"

[[trial]]
folder = "lunges"
name = "lunge_a"
frames = 21
converged = 20
mko_s = 1.5
fdk_s = 30.25

[[trial]]
folder = "lunges"
name = "lunge_b"
frames = 15
converged = 14
mko_s = 1.0
fdk_s = 20.0

[[trial]]
folder = "walk"
name = "overground"
frames = 11
converged = 10
mko_s = 0.5
fdk_s = 10.0
"#;

/// Dynamic-MRI predictions and measurements for two of the three conditions
/// (inertia missing) and their RMS table.
fn write_mri(root: &Path) {
    let dir = root.join("dynamic_mri");
    std::fs::create_dir_all(&dir).unwrap();
    let measures: Vec<String> = MEASURES
        .iter()
        .filter(|m| m.joint != "PT")
        .map(|m| m.column())
        .collect();
    let mut header = strings(&["frame", "TF_flexion_deg"]);
    for m in &measures {
        header.push(format!("{m}_predicted"));
        header.push(format!("{m}_measured"));
    }
    for c in ["passive", "elastic"] {
        let rows: Vec<Vec<f64>> = (0..12)
            .map(|i| {
                let f = 5.0 + 40.0 * (PI * i as f64 / 11.0).sin();
                let mut r = vec![i as f64, f];
                for k in 0..measures.len() {
                    r.push(0.1 * k as f64 * f);
                    r.push(0.1 * k as f64 * f + 0.5);
                }
                r
            })
            .collect();
        write_csv(&dir.join(format!("{c}_measures.csv")), &header, &rows);
    }
    let mut rms = String::from("condition,joint,measure,unit,rms,mean_difference,frames\n");
    for c in ["passive", "elastic"] {
        for m in &measures {
            let (j, rest) = m.split_once('_').unwrap();
            let (name, unit) = rest.split_once('_').unwrap();
            if c == "passive" && m == "PF_IE_deg" {
                rms += &format!("{c},{j},{name},{unit},NaN,NaN,0\n");
                continue;
            }
            let v = if c == "passive" { 0.5 } else { 0.6 };
            rms += &format!("{c},{j},{name},{unit},{v:.4},{:.4},12\n", -v);
        }
    }
    std::fs::write(dir.join("rms.csv"), rms).unwrap();
}

/// Two lunges (down to a peak, then up) and a walk, with marker errors; with
/// `fdk`, also every FDK output, run.toml and the dynamic-MRI files.
fn synthetic_results(tag: &str, fdk: bool) -> PathBuf {
    let root = temp_dir(tag);
    let header: Vec<String> = std::iter::once("time_s".to_string())
        .chain(std::iter::once("TF_flexion_deg".to_string()))
        .chain(MEASURES.iter().map(|m| m.column()))
        .collect();
    for (folder, name, peak, n, offset) in TRIALS {
        let dir = root.join(folder);
        std::fs::create_dir_all(dir.join("mko")).unwrap();
        let mut sto = format!("{name}_mko_marker_errors\nversion=1\nnRows={n}\nnColumns=5\ninDegrees=no\nendheader\ntime\tmarker_error_RMS\tmarker_error_max\tmarkers_used\tflagged\n");
        let mut rows = Vec::new();
        for i in 0..n {
            let t = i as f64 * 0.01;
            let flex = flexion(peak, n, i);
            rows.push(
                [t, flex]
                    .into_iter()
                    .chain((0..MEASURES.len()).map(|k| 0.1 * (k + 1) as f64 * flex + offset))
                    .collect::<Vec<f64>>(),
            );
            sto += &format!("{t}\t{}\t{}\t15\t0\n", 0.0005 + 1e-5 * i as f64, 0.001);
        }
        write_csv(
            &dir.join(format!("{name}_clinical_measures.csv")),
            &header,
            &rows,
        );
        std::fs::write(
            dir.join("mko")
                .join(format!("{name}_mko_marker_errors.sto")),
            sto,
        )
        .unwrap();
        if fdk {
            write_fdk(&dir, name, peak, n);
        }
    }
    std::fs::write(root.join("evaluation.csv"), EVAL).unwrap();
    if fdk {
        std::fs::write(root.join("run.toml"), RUN_TOML).unwrap();
        write_mri(&root);
    }
    root
}

fn reference_file(root: &Path) -> PathBuf {
    let mut text = String::from("joint,measure,condition,mean,sd\n");
    for &genu_eval::measures::Measure {
        joint: j, name: m, ..
    } in MEASURES
    {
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

/// Every SVG plot's id.
fn plot_ids(html: &str) -> Vec<String> {
    html.split(r#"<svg class="plot" data-plot=""#)
        .skip(1)
        .map(|s| s.split('"').next().unwrap().to_string())
        .collect()
}

/// The number of points in each path of an SVG whose class is `class`.
fn paths(svg: &str, class: &str) -> Vec<usize> {
    svg.split(&format!(r#"<path class="{class}""#))
        .skip(1)
        .map(|p| {
            let d = p
                .split(r#" d=""#)
                .nth(1)
                .unwrap_or("")
                .split('"')
                .next()
                .unwrap_or("");
            d.split_whitespace()
                .filter(|s| s.starts_with('M') || s.starts_with('L'))
                .count()
        })
        .collect()
}

/// The `d` attribute of the first path of `class` in an SVG.
fn path_d<'a>(svg: &'a str, class: &str) -> &'a str {
    svg.split(&format!(r#"<path class="{class}""#))
        .nth(1)
        .unwrap()
        .split(r#" d=""#)
        .nth(1)
        .unwrap()
        .split('"')
        .next()
        .unwrap()
}

/// A plot has data: a path with at least two points or at least one marker.
fn has_data(svg: &str) -> bool {
    let any_path = ["data", "data mean", "data thin", "data limit", "band"]
        .iter()
        .any(|c| paths(svg, c).iter().any(|n| *n >= 2));
    any_path || svg.contains("<circle")
}

/// The HTML of the section whose `<h2>` has `id`, up to the next `<h2`.
fn section<'a>(html: &'a str, id: &str) -> &'a str {
    let start = html
        .find(&format!(r#"<h2 id="{id}""#))
        .unwrap_or_else(|| panic!("no section {id}"));
    let rest = &html[start + 4..];
    let end = rest
        .find("<h2")
        .map(|e| start + 4 + e)
        .unwrap_or(html.len());
    &html[start..end]
}

/// Table rows `<tr class="{class}"...>` as cell texts.
fn table_rows(html: &str, class: &str) -> Vec<Vec<String>> {
    html.split(&format!(r#"<tr class="{class}""#))
        .skip(1)
        .map(|r| {
            let row = r.split("</tr>").next().unwrap();
            row.split("<td")
                .skip(1)
                .map(|c| {
                    c.split_once('>')
                        .unwrap()
                        .1
                        .split("</td>")
                        .next()
                        .unwrap()
                        .to_string()
                })
                .collect()
        })
        .collect()
}

/// Evaluation table rows as (data-key, cell texts).
fn eval_rows(html: &str) -> Vec<(String, Vec<String>)> {
    html.split(r#"<tr class="eval" data-key=""#)
        .skip(1)
        .map(|r| {
            let key = r.split('"').next().unwrap().to_string();
            let row = r.split("</tr>").next().unwrap();
            let cells = row
                .split("<td")
                .skip(1)
                .map(|c| {
                    c.split_once('>')
                        .unwrap()
                        .1
                        .split("</td>")
                        .next()
                        .unwrap()
                        .to_string()
                })
                .collect();
            (key, cells)
        })
        .collect()
}

fn assert_self_contained(html: &str) {
    assert!(html.starts_with("<!DOCTYPE html>") && html.trim_end().ends_with("</html>"));
    assert!(!html.contains("<script"));
    let without_ns = html.replace(r#"xmlns="http://www.w3.org/2000/svg""#, "");
    assert!(
        !without_ns.contains("http:") && !without_ns.contains("https:"),
        "the report links to the network"
    );
}

#[test]
fn every_measure_has_a_plot_with_a_model_band_and_the_table_has_every_row() {
    let root = synthetic_results("plots", false);
    let reference = reference_file(&root);
    let out = write_report(&root, Some(&reference)).unwrap();
    let html = std::fs::read_to_string(&out).unwrap();
    assert_self_contained(&html);

    assert_eq!(MEASURES.len(), 17);
    for measure in MEASURES {
        let id = measure.column();
        let svg = svg_of(&html, &id).unwrap_or_else(|| panic!("no plot {id}"));
        // Two lunge trials as thin lines, not the walk; the downward phase
        // only: up to the peak frame of a 21- and a 15-frame half sine
        // (frames 0..=10 and 0..=7).
        assert_eq!(paths(svg, "data thin"), vec![11, 8], "{id}");
        // The mean at every whole degree either trial reaches (0..=95).
        assert_eq!(paths(svg, "data mean"), vec![96], "{id}");
        // The band where both trials contribute (0..=70): along the top and back.
        assert_eq!(paths(svg, "band"), vec![2 * 71], "{id}");
        // Reference means with SD bars at 20/45/60/90 deg (ROM is not a point).
        let refs = svg
            .split(r#"<g class="ref""#)
            .nth(1)
            .expect("reference group");
        assert_eq!(
            refs.split("</g>")
                .next()
                .unwrap()
                .matches("<circle")
                .count(),
            4,
            "{id}"
        );
        assert!(svg.contains("TF flexion (deg)"));
        let unit = if measure.unit == "mm" {
            "(mm)"
        } else {
            "(deg)"
        };
        assert!(svg.contains(unit), "{id} has no unit");
    }
    // The walk: its measures against time, per joint translations and rotations.
    for (joint, n_mm, n_deg) in [("TF", 3, 3), ("PF", 3, 3), ("PT", 3, 3)] {
        let mm = svg_of(&html, &format!("measures_walk_overground_{joint}_mm")).unwrap();
        assert_eq!(paths(mm, "data"), vec![11; n_mm], "{joint}");
        assert!(mm.contains("time (s)") && mm.contains("(mm)"));
        // TF rotations: flexion, AA, IE.
        let deg = svg_of(&html, &format!("measures_walk_overground_{joint}_deg")).unwrap();
        assert_eq!(paths(deg, "data"), vec![11; n_deg], "{joint}");
    }
    assert!(svg_of(&html, "measures_walk_overground_TF_deg")
        .unwrap()
        .contains(r#"data-series="flexion""#));
    // One SVG per measure, six for the walk and one marker-error plot per trial, nothing else.
    assert_eq!(html.matches("<svg").count(), 17 + 6 + 3);
    for t in [
        "mko_lunges_lunge_a",
        "mko_lunges_lunge_b",
        "mko_walk_overground",
    ] {
        let pts = paths(svg_of(&html, t).unwrap(), "data");
        assert_eq!(pts.len(), 1, "{t}");
        assert!(pts[0] > 1, "{t}");
    }

    let rows = eval_rows(&html);
    let keys: Vec<&str> = rows.iter().map(|(k, _)| k.as_str()).collect();
    assert_eq!(keys, ["TF_ML_mm_20", "TF_AP_mm_45", "PF_FE_deg_ROM"]);
    assert_eq!(
        rows[0].1,
        [
            "TF", "ML", "mm", "20 deg", "2", "2.8607", "0.0100", "2.2900", "1.1800", "0.5707",
            "0.5900"
        ]
    );
    assert_eq!(rows[2].1[2], "deg");
    // A single trial has no SD: the empty field shows as a dash.
    assert_eq!(rows[1].1[6], "–");

    // Metadata: the three trials with their frame counts.
    assert_eq!(html.matches(r#"<tr class="trial">"#).count(), 3);
    assert!(
        html.contains("<td>21</td>")
            && html.contains("<td>15</td>")
            && html.contains("<td>11</td>")
    );
    assert!(html.contains("positive in adduction (varus)"));
    // Without FDK outputs: run.toml, contact, ligament and muscle forces,
    // residuals, dynamic MRI, fluoroscopy and OpenSim-JAM parity are each
    // not yet computed, in their own section; so is the offset-free table
    // this folder lacks.
    for id in [
        "metadata",
        "evaluation",
        "contact_forces",
        "ligament_forces",
        "muscle_forces",
        "fdk_status",
        "dynamic_mri",
        "fluoroscopy",
        "jam",
    ] {
        assert_eq!(
            section(&html, id).matches("Not yet computed").count(),
            1,
            "{id}"
        );
    }
    assert_eq!(html.matches("Not yet computed").count(), 9);
    assert!(!html.contains(r#"class="error""#));
    std::fs::remove_dir_all(&root).unwrap();
}

#[test]
fn changing_one_value_in_evaluation_csv_changes_the_table() {
    let root = synthetic_results("edit", false);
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
fn the_model_band_follows_a_change_in_one_trial() {
    let root = synthetic_results("band", false);
    let file = root.join("lunges").join("lunge_b_clinical_measures.csv");
    let html_before = std::fs::read_to_string(write_report(&root, None).unwrap()).unwrap();
    // Raise TF_AP_mm (third measure column) of lunge_b at frame 3 by 5 mm.
    let text = std::fs::read_to_string(&file).unwrap();
    let mut lines: Vec<String> = text.lines().map(str::to_string).collect();
    let col = lines[0].split(',').position(|c| c == "TF_AP_mm").unwrap();
    let mut f: Vec<f64> = lines[4].split(',').map(|v| v.parse().unwrap()).collect();
    f[col] += 5.0;
    lines[4] = f
        .iter()
        .map(|v| v.to_string())
        .collect::<Vec<_>>()
        .join(",");
    std::fs::write(&file, lines.join("\n") + "\n").unwrap();
    let html_after = std::fs::read_to_string(write_report(&root, None).unwrap()).unwrap();

    let (b, a) = (
        svg_of(&html_before, "TF_AP_mm").unwrap(),
        svg_of(&html_after, "TF_AP_mm").unwrap(),
    );
    assert_ne!(
        path_d(b, "band"),
        path_d(a, "band"),
        "the band ignores the edited trial"
    );
    assert_ne!(path_d(b, "data mean"), path_d(a, "data mean"));
    // The same number of degrees: only values moved.
    assert_eq!(paths(b, "band"), paths(a, "band"));
    // Other measures are untouched.
    let (b, a) = (
        svg_of(&html_before, "TF_ML_mm").unwrap(),
        svg_of(&html_after, "TF_ML_mm").unwrap(),
    );
    assert_eq!(b, a);
    std::fs::remove_dir_all(&root).unwrap();
}

#[test]
fn fdk_outputs_run_metadata_and_dynamic_mri_render_plots_with_data() {
    let root = synthetic_results("fdk", true);
    let reference = reference_file(&root);
    let html = std::fs::read_to_string(write_report(&root, Some(&reference)).unwrap()).unwrap();
    assert_self_contained(&html);
    assert!(
        !html.contains(r#"class="error""#),
        "unexpected error in the report"
    );

    let mut expected: Vec<String> = MEASURES.iter().map(|m| m.column()).collect();
    expected.extend(
        ["TF", "PF", "PT"]
            .iter()
            .flat_map(|j| ["mm", "deg"].map(|u| format!("measures_walk_overground_{j}_{u}"))),
    );
    let keys = ["lunges_lunge_a", "lunges_lunge_b", "walk_overground"];
    expected.extend(keys.iter().map(|k| format!("mko_{k}")));
    expected.extend(CONTACT_SITES.iter().map(|s| format!("contact_{s}")));
    expected.push("contact_walk_overground".into());
    expected
        .extend(["ligaments_tf", "ligaments_pf", "ligaments_walk_overground"].map(String::from));
    expected.extend(keys.iter().map(|k| format!("muscles_{k}")));
    for k in keys {
        expected.extend(
            [
                "fdk_force",
                "fdk_moment",
                "fdk_iterations",
                "pelvis_force",
                "pelvis_moment",
            ]
            .iter()
            .map(|p| format!("{p}_{k}")),
        );
    }
    for c in ["passive", "elastic"] {
        expected.push(format!("mri_{c}_TF_flexion"));
        expected.extend(
            MEASURES
                .iter()
                .filter(|m| m.joint != "PT")
                .map(|m| format!("mri_{c}_{}", m.column())),
        );
    }
    let mut found = plot_ids(&html);
    found.sort();
    expected.sort();
    assert_eq!(found, expected);
    for id in &found {
        let svg = svg_of(&html, id).unwrap();
        assert!(has_data(svg), "plot {id} has no data");
        assert!(!svg.contains(">no data<"), "plot {id} says no data");
    }

    // Contact: per site the three components as mean lines over 0..=95 deg with bands over 0..=70.
    for s in CONTACT_SITES {
        let svg = svg_of(&html, &format!("contact_{s}")).unwrap();
        assert_eq!(paths(svg, "data mean"), vec![96; 3], "{s}");
        assert_eq!(paths(svg, "band"), vec![2 * 71; 3], "{s}");
        assert!(svg.contains("(BW)"));
    }
    // Ligaments: four tibiofemoral groups (MCL from the two bundles present), two patellofemoral.
    assert_eq!(
        paths(svg_of(&html, "ligaments_tf").unwrap(), "data mean").len(),
        4
    );
    assert_eq!(
        paths(svg_of(&html, "ligaments_pf").unwrap(), "data mean").len(),
        2
    );
    assert_eq!(
        paths(svg_of(&html, "ligaments_walk_overground").unwrap(), "data").len(),
        6
    );
    assert!(section(&html, "ligament_forces").contains("Not plotted here: PFL, pCAP."));
    // Muscles: the ten largest, m12 down to m3, lunges against flexion on the way down.
    let svg = svg_of(&html, "muscles_lunges_lunge_a").unwrap();
    assert_eq!(paths(svg, "data"), vec![11; 10]);
    assert!(svg.contains("TF flexion (deg)") && svg.contains("muscle force (N)"));
    assert_eq!(
        paths(svg_of(&html, "muscles_walk_overground").unwrap(), "data"),
        vec![11; 10]
    );
    let muscles = section(&html, "muscle_forces");
    for k in 3..=MUSCLES {
        assert!(
            muscles.contains(&format!("data-series=\"m{k}\"")),
            "m{k} missing"
        );
    }
    assert!(!muscles.contains("data-series=\"m1\"") && !muscles.contains("data-series=\"m2\""));

    // Residuals: log axis (every residual positive), the tolerance dashed, the failed frame marked.
    let svg = svg_of(&html, "fdk_force_lunges_lunge_a").unwrap();
    assert!(svg.contains("residual force (N) [log]"));
    assert_eq!(paths(svg, "data limit"), vec![21]);
    assert_eq!(
        svg.split(r#"<g class="points""#)
            .nth(1)
            .unwrap()
            .split("</g>")
            .next()
            .unwrap()
            .matches("<circle")
            .count(),
        1
    );
    let conv = table_rows(&html, "convergence");
    assert_eq!(conv.len(), 3);
    // folder, trial, frames, converged, not converged, mean and max iterations, ...
    assert_eq!(conv[0][..5], ["lunges", "lunge_a", "21", "20", "1"]);
    assert_eq!(conv[0][6], "20");
    assert_eq!(conv[0][9..13], ["20", "1", "0", "0"]);
    assert_eq!(conv[2][..5], ["walk", "overground", "11", "10", "1"]);
    // Mean of 10 + i ms over frames 0..=20 and 0..=10.
    assert_eq!(conv[0][14], "20.0");
    assert_eq!(conv[2][14], "15.0");

    // Run metadata from run.toml.
    let run = section(&html, "metadata");
    for text in [
        "0.1.0-test",
        "2026-12-13T22:00:00Z",
        "123.46",
        "lenhart2015",
    ] {
        assert!(run.contains(&format!(">{text}<")), "run table lacks {text}");
    }
    let trials = table_rows(run, "run-trial");
    assert_eq!(trials.len(), 3);
    assert_eq!(
        trials[0],
        ["lunges", "lunge_a", "21", "20", "1.50", "30.25"]
    );
    assert!(!run.contains("Not yet computed"));
    assert!(!run.contains("No FDK outputs"));

    // Dynamic MRI: the RMS table as written, inertia not yet computed.
    let mri = section(&html, "dynamic_mri");
    let rms = table_rows(mri, "mri-rms");
    // One row per measure, RMS and mean difference per condition in the file.
    assert_eq!(rms.len(), 11);
    assert_eq!(
        rms[0],
        ["TF", "ML", "mm", "0.5000", "-0.5000", "12", "0.6000", "-0.6000", "12"]
    );
    // A measure without finite differences shows dashes.
    assert_eq!(rms[10][3..6], ["–", "–", "0"]);
    // The headline: TF and PF RMS ranges over the conditions (PF IE has a
    // finite RMS in the elastic condition only).
    let headline = mri.split(r#"id="mri-headline""#).nth(1).unwrap();
    let headline = headline.split("</p>").next().unwrap();
    for part in [
        "TF ML 0.5–0.6 mm",
        "AA 0.5–0.6 deg",
        "; PF ML 0.5–0.6 mm",
        "IE 0.6 deg.",
    ] {
        assert!(headline.contains(part), "{part} not in {headline}");
    }
    assert!(!section(&html, "dynamic_mri").contains(">inertia</th>"));
    assert_eq!(MRI_CONDITIONS.len(), 3);
    assert_eq!(mri.matches("Not yet computed").count(), 1);
    assert!(mri.contains("inertia_measures.csv"));
    let svg = svg_of(&html, "mri_elastic_PF_FE_deg").unwrap();
    assert_eq!(paths(svg, "data"), vec![12]);
    assert_eq!(svg.matches("<circle").count(), 12);
    assert!(svg.contains("imaging frame") && svg.contains("(deg)"));
    std::fs::remove_dir_all(&root).unwrap();
}

#[test]
fn a_broken_file_shows_its_error_in_its_section_while_the_rest_renders() {
    let root = synthetic_results("broken", true);
    let lunges = root.join("lunges");
    let contact = lunges.join("lunge_b_contact_forces.csv");
    let text = std::fs::read_to_string(&contact).unwrap();
    let mut lines: Vec<&str> = text.lines().collect();
    lines[3] = "0.02,not-a-number";
    std::fs::write(&contact, lines.join("\n")).unwrap();
    std::fs::write(root.join("run.toml"), "[run\ngenu_version = 1").unwrap();
    std::fs::write(
        root.join("evaluation.csv"),
        EVAL.replace("TF,AP_mm,45,1,", "TF,AP_mm,45,"),
    )
    .unwrap();
    std::fs::write(
        root.join("dynamic_mri").join("rms.csv"),
        "condition,joint\npassive\n",
    )
    .unwrap();

    let html = std::fs::read_to_string(write_report(&root, None).unwrap()).unwrap();
    // Each error sits in its section, naming the file and line.
    let contact_section = section(&html, "contact_forces");
    assert!(
        contact_section.contains("lunge_b_contact_forces.csv:4"),
        "{contact_section}"
    );
    assert!(section(&html, "evaluation").contains("evaluation.csv:3"));
    assert!(section(&html, "metadata").contains("run.toml"));
    assert!(
        section(&html, "metadata")
            .matches(r#"class="error""#)
            .count()
            == 1
    );
    assert!(section(&html, "dynamic_mri").contains("rms.csv:2"));
    assert_eq!(html.matches(r#"class="error""#).count(), 4);
    // ... and in the list of problems at the top, linked to the section.
    let problems = html
        .split(r#"id="problems""#)
        .nth(1)
        .unwrap()
        .split("</div>")
        .next()
        .unwrap();
    assert_eq!(problems.matches("<li>").count(), 4);
    assert!(problems.contains(r##"<a href="#contact_forces">Contact forces</a>: lunges/lunge_b_contact_forces.csv:4: not a number"##), "{problems}");
    // File names relative to the results folder, not machine paths.
    assert!(!html.contains(&root.display().to_string()));
    // The rest renders: contact plots from lunge_a alone (no band with one
    // trial), the other sections complete.
    let svg = svg_of(&html, "contact_tf_medial").unwrap();
    assert_eq!(paths(svg, "data mean"), vec![96; 3]);
    assert!(paths(svg, "band").is_empty());
    assert_eq!(
        paths(svg_of(&html, "contact_walk_overground").unwrap(), "data").len(),
        CONTACT_SITES.len()
    );
    for id in [
        "TF_AP_mm",
        "ligaments_tf",
        "muscles_lunges_lunge_b",
        "fdk_force_lunges_lunge_b",
        "mri_passive_TF_AP_mm",
    ] {
        assert!(
            has_data(svg_of(&html, id).unwrap_or_else(|| panic!("no plot {id}"))),
            "{id}"
        );
    }
    assert_eq!(table_rows(&html, "convergence").len(), 3);
    std::fs::remove_dir_all(&root).unwrap();
}

fn table(header: &[&str], rows: Vec<Vec<f64>>) -> NumTable {
    NumTable {
        header: strings(header),
        rows,
    }
}

#[test]
fn ligament_groups_sum_the_columns_that_exist() {
    let t = table(
        &["time_s", "MCLs_N", "MCLp_N", "LCL_N"],
        vec![vec![0.0, 1.0, 2.0, 5.0], vec![0.1, 3.0, f64::NAN, 6.0]],
    );
    let mcl = group_sum(&t, &["MCLs", "MCLd", "MCLp"]).unwrap();
    assert_eq!(mcl[0], 3.0);
    assert!(
        mcl[1].is_nan(),
        "a NaN bundle makes its frame's sum unknown"
    );
    assert_eq!(group_sum(&t, &["LCL"]).unwrap(), vec![5.0, 6.0]);
    assert!(group_sum(&t, &["ACLam", "ACLpl"]).is_none());
}

#[test]
fn the_largest_muscles_are_ranked_by_their_peak() {
    let t = table(
        &["time_s", "TF_flexion_deg", "a_N", "b_N", "c_N"],
        vec![
            vec![0.0, 5.0, 10.0, 1.0, f64::NAN],
            vec![0.1, 50.0, 2.0, 30.0, 20.0],
        ],
    );
    assert_eq!(
        largest_muscles(&t, 2),
        vec![("b_N".to_string(), 30.0), ("c_N".to_string(), 20.0)]
    );
    assert_eq!(largest_muscles(&t, 10).len(), 3);
}

/// The walk's FDK status with the frame checks' columns: frames 2-4 have a
/// foot on the ground without a measured load, frame 5 did not converge.
/// The pelvis residual plot is in BW with the limit dashed, the text states
/// the limits, the table counts the excluded frames by reason, and the walk's
/// contact plot leaves the four frames out.
#[test]
fn excluded_frames_are_left_out_and_the_pelvis_limit_is_drawn() {
    let root = synthetic_results("checks", true);
    let status = root.join("walk").join("overground_fdk_status.csv");
    let text = std::fs::read_to_string(&status).unwrap();
    let mut lines = text.lines();
    let mut out = lines.next().unwrap().to_string()
        + ",valid,flag,pelvis_F_BW,pelvis_M_BWm,pelvis_F_limit_BW,pelvis_M_limit_BWm\n";
    for (i, l) in lines.enumerate() {
        let (valid, flag) = match i {
            2..=4 => (0, 3),
            5 => (0, 2),
            _ => (1, 0),
        };
        out += &format!(
            "{l},{valid},{flag},{},0.01,0.1,0.09\n",
            0.05 + 0.02 * i as f64
        );
    }
    std::fs::write(&status, out).unwrap();
    let html = std::fs::read_to_string(write_report(&root, None).unwrap()).unwrap();

    let pelvis = svg_of(&html, "pelvis_force_walk_overground").unwrap();
    assert!(pelvis.contains("(BW)"), "pelvis force not in BW");
    assert!(pelvis.contains(r#"data-series="limit""#), "no limit line");
    assert_eq!(paths(pelvis, "data limit"), [11]);
    let moment = svg_of(&html, "pelvis_moment_walk_overground").unwrap();
    assert!(moment.contains("(BW·m)") && moment.contains(r#"data-series="limit""#));
    let checks = section(&html, "fdk_status");
    assert!(
        checks.contains("force above 0.10 BW or moment above 0.090 BW·m"),
        "limits not stated"
    );
    let conv = table_rows(&html, "convergence");
    assert_eq!(
        conv[2][15..],
        [
            "7",
            "1 not converged; 3 foot on the ground without a measured load"
        ]
    );
    // Files without the checks' columns: every converged frame counts.
    assert_eq!(conv[0][15..], ["20", "1 not converged"]);
    let contact = svg_of(&html, "contact_walk_overground").unwrap();
    assert!(paths(contact, "data").iter().all(|n| *n == 7), "{contact}");
}

/// Lunge trials as the FDK stage's measures: trial k reaches `peak` deg,
/// every measure is (k + 1) * 0.1 per degree of flexion plus an offset
/// of 5 mm or deg (which the offset-free table must cancel).
fn lunge_measures(peak: f64, k: usize) -> Vec<genu_eval::ClinicalMeasures> {
    let n = 121;
    (0..n)
        .map(|i| {
            let f = flexion(peak, n, i);
            let v = 5.0 + 0.1 * (k + 1) as f64 * f;
            let (mm, rad) = (v * 1e-3, v.to_radians());
            let pat = genu_eval::Patellar {
                ml: mm,
                ap: mm,
                si: mm,
                fe: rad,
                aa: rad,
                ie: rad,
            };
            genu_eval::ClinicalMeasures {
                tf: genu_eval::Tibiofemoral {
                    flexion: f.to_radians(),
                    ml: mm,
                    ap: mm,
                    si: mm,
                    aa: rad,
                    ie: rad,
                },
                pf: pat,
                pt: pat,
            }
        })
        .collect()
}

/// Table rows as (data-key, cell texts).
type KeyedRows = Vec<(String, Vec<String>)>;

/// The two evaluation files from `trials`, then the report; returns its
/// absolute and offset-free table rows.
fn evaluated_report(
    root: &Path,
    trials: &[Vec<genu_eval::ClinicalMeasures>],
) -> (KeyedRows, KeyedRows) {
    use genu_eval::evaluation as ev;
    let reference = reference_file(root);
    let rows = ev::read_reference(&reference).unwrap();
    std::fs::write(
        root.join(genu_report::EVALUATION_FILE),
        ev::to_csv(&ev::evaluate(trials, &rows, 4)),
    )
    .unwrap();
    std::fs::write(
        root.join(genu_report::OFFSET_FREE_FILE),
        ev::offset_free_to_csv(&ev::evaluate_offset_free(trials, &rows, 4)),
    )
    .unwrap();
    let html = std::fs::read_to_string(write_report(root, Some(&reference)).unwrap()).unwrap();
    let keyed = |class: &str| -> KeyedRows {
        let marker = format!(r#"<tr class="{class}" data-key=""#);
        let keys = html
            .split(&marker)
            .skip(1)
            .map(|r| r.split('"').next().unwrap().to_string());
        keys.zip(table_rows(&html, class)).collect()
    };
    (keyed("eval"), keyed("offset-free"))
}

/// Acceptance: one predicted value changed at 45 deg (TF AP of one lunge
/// where it passes 45 deg) changes that measure's 45 deg entry in both the
/// absolute and the offset-free table, and no entry of another measure or
/// condition (ROM aside, which spans the condition means).
#[test]
fn one_changed_value_at_45_deg_changes_both_tables_and_nothing_else() {
    let root = synthetic_results("offset_free", false);
    let trials = vec![lunge_measures(95.5, 0), lunge_measures(70.5, 1)];
    let (abs0, free0) = evaluated_report(&root, &trials);
    let html = std::fs::read_to_string(root.join("report.html")).unwrap();
    let ev = section(&html, "evaluation");
    for (id, kind) in [
        ("evaluation", "plausibility"),
        ("dynamic_mri", "validation"),
    ] {
        assert!(
            ev.contains(&format!(r##"data-kind="{kind}"><b>"##))
                && ev.contains(&format!(r##"href="#{id}""##)),
            "{id} not said to be {kind}"
        );
    }
    assert!(ev.find("evaluation-table") < ev.find("offset-free-table"));
    // Every measure has its 45, 60 and 90 deg rows in the offset-free table.
    assert_eq!(free0.len(), MEASURES.len() * 3);
    let cell = |rows: &KeyedRows, key: &str, col: usize| {
        rows.iter()
            .find(|(k, _)| k == key)
            .unwrap_or_else(|| panic!("no row {key}"))
            .1[col]
            .clone()
    };
    // Cells: joint, measure, unit, condition, then the file's columns:
    // absolute difference 9; offset-free model change 6, difference 10.
    let key = "TF_AP_mm_45";
    // The offset of 5 mm cancels: lunge_a changes 0.1 mm/deg, lunge_b 0.2,
    // over 25 deg: mean 3.75 mm; the reference changes 0.05 mm/deg: 1.25.
    assert_eq!(cell(&free0, key, 6), "3.7500");
    assert_eq!(cell(&free0, key, 10), "2.5000");

    let mut changed = trials.clone();
    let at = 45f64.to_radians();
    let k = changed[0]
        .windows(2)
        .position(|w| w[0].tf.flexion <= at && w[1].tf.flexion > at)
        .unwrap();
    for f in &mut changed[0][k..k + 2] {
        f.tf.ap += 2e-3;
    }
    let (abs1, free1) = evaluated_report(&root, &changed);
    for (col, before, after) in [(9, &abs0, &abs1), (10, &free0, &free1), (6, &free0, &free1)] {
        let (b, a) = (cell(before, key, col), cell(after, key, col));
        let shift: f64 = a.parse::<f64>().unwrap() - b.parse::<f64>().unwrap();
        // One of two trials moved by 2 mm: the mean by 1 mm.
        assert!((shift - 1.0).abs() < 1e-3, "{key} column {col}: {b} -> {a}");
    }
    for (before, after) in [(&abs0, &abs1), (&free0, &free1)] {
        assert_eq!(before.len(), after.len());
        for (b, a) in before.iter().zip(after.iter()) {
            if b.0 != key && b.0 != "TF_AP_mm_ROM" {
                assert_eq!(b, a, "{} changed", b.0);
            }
        }
    }
    std::fs::remove_dir_all(&root).unwrap();
}

#[test]
fn the_fluoroscopy_section_shows_its_table_and_each_cycle_behind_the_mean() {
    use genu_eval::fluoroscopy as fl;
    let root = synthetic_results("fluoro", false);
    let dir = root.join("fluoroscopy");
    std::fs::create_dir_all(&dir).unwrap();
    let cycle = |shift: f64| -> Vec<fl::ImplantPose> {
        (0..fl::CYCLE_POINTS)
            .map(|k| {
                let s = (k as f64 / 100.0 * std::f64::consts::TAU).sin();
                [0.004 * s + shift, 0.043, 0.0, 0.0, 0.1 * s, -0.5 + 0.4 * s]
            })
            .collect()
    };
    let cycles = [cycle(0.001), cycle(-0.001)];
    let c = fl::compare(
        &(0..=200).map(|k| k as f64 / 100.0).collect::<Vec<_>>(),
        &[cycles[0].clone(), cycles[1][1..].to_vec()].concat(),
        &[0.0, 1.0, 2.0],
        &cycle(0.0),
        0.05,
    );
    assert_eq!(c.per_cycle.len(), 2);
    std::fs::write(dir.join("rms.csv"), fl::rms_csv(&c.rows)).unwrap();
    std::fs::write(
        dir.join("cycles.csv"),
        fl::cycles_csv(&cycle(0.0), &c.simulated, &c.per_cycle),
    )
    .unwrap();
    let html = std::fs::read_to_string(write_report(&root, None).unwrap()).unwrap();
    let s = section(&html, "fluoroscopy");
    assert!(!s.contains("Not yet computed"), "{s}");
    for row in [
        "<td>mean</td>",
        "<td>mean_offset_free</td>",
        "<td>1</td>",
        "<td>2</td>",
    ] {
        assert!(s.contains(row), "{row}");
    }
    // One plot per coordinate; each with its two cycles thin behind the mean.
    for (name, translation) in fl::COORDINATES {
        let id = format!(
            "fluoroscopy_{name}_{}",
            if translation { "mm" } else { "deg" }
        );
        let svg = svg_of(s, &id).unwrap_or_else(|| panic!("no plot {id}"));
        assert_eq!(paths(svg, "data thin").len(), 2, "{id}");
        assert!(
            paths(svg, "data mean")
                .iter()
                .all(|n| *n == fl::CYCLE_POINTS),
            "{id}"
        );
    }
    std::fs::remove_dir_all(&root).unwrap();
}

/// The OpenSim-JAM section reads `jam/rms.csv` (a row outside its bound in
/// bold) and plots every predicted/reference pair of a case's series file,
/// the compared frames as points.
#[test]
fn the_jam_section_shows_the_table_and_one_plot_per_quantity() {
    let root = synthetic_results("jam", false);
    let dir = root.join(genu_report::jam::JAM_DIR);
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(
        dir.join("rms.csv"),
        "case,quantity,unit,frames,rms,mean_difference,reference_peak,bound,within\n\
         walking_comak,knee_rot_r,deg,3,0.956,-0.100,7.262,2.000,true\n\
         walking_comak,tibant_r,% F_max,3,7.250,+1.000,33.227,5.000,false\n",
    )
    .unwrap();
    std::fs::write(
        dir.join(format!("walking_comak{}", genu_report::jam::COMPARED_SUFFIX)),
        "time,converged,compared,knee_rot_r_deg_predicted,knee_rot_r_deg_reference,tibant_r_%_predicted,tibant_r_%_reference\n\
         1.21,1,1,-1.0,-1.2,10.0,15.1\n\
         1.22,1,0,-1.5,-1.6,11.0,16.0\n\
         1.23,1,1,-2.0,-1.9,12.0,14.0\n",
    )
    .unwrap();
    let html = std::fs::read_to_string(write_report(&root, None).unwrap()).unwrap();
    let s = section(&html, "jam");
    assert!(!s.contains("Not yet computed"), "{s}");
    assert!(
        s.contains("<td><b>tibant_r</b></td>"),
        "the row outside in bold"
    );
    assert!(
        s.contains("<td>knee_rot_r</td>"),
        "the row within as written"
    );
    for plot in ["jam_walking_comak_knee_rot_r", "jam_walking_comak_tibant_r"] {
        let svg = svg_of(s, plot).unwrap_or_else(|| panic!("no plot {plot}"));
        assert!(has_data(svg), "{plot} is empty");
        assert_eq!(
            svg.matches("<circle").count(),
            2,
            "{plot}: the two compared frames"
        );
    }
    assert!(s.contains("tibant_r (% F_max)"));
    std::fs::remove_dir_all(&root).unwrap();
}
