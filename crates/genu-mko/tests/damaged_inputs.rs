//! The damaged-input suite (issue 16): damaged copies of the shipped trials
//! and model, written at test time into a scratch folder, each read by the
//! loader the pipeline uses. Every case must end in an error naming the
//! file, or in flagged frames; none may load cleanly, and none may take
//! longer than 5 times its undamaged case. The counts per input kind are
//! printed (`cargo test -p genu-mko --release --test damaged_inputs -- --nocapture`).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use genu_io::c3d::{read_c3d, write_c3d};
use genu_mko::{load_folder, TrialConfig};
use genu_model::{format, osim, Model, TriangleMesh};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("genu_damaged_{}_{name}", std::process::id()));
    std::fs::remove_dir_all(&d).ok();
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// The input kinds of the issue, in the order of the report.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
enum Kind {
    C3d,
    Trc,
    MotCoordinates,
    MotGrf,
    ExternalLoads,
    Osim,
    ModelToml,
    Stl,
    TrialToml,
}

/// A scratch copy of a folder; damages write into it through [`Folder`]'s
/// methods, which remember what to restore afterwards.
struct Folder {
    src: PathBuf,
    dir: PathBuf,
    touched: Vec<String>,
}

impl Folder {
    fn copy(src: &Path, name: &str) -> Folder {
        let dir = scratch(name);
        for e in std::fs::read_dir(src).unwrap() {
            let p = e.unwrap().path();
            if p.is_file() {
                std::fs::copy(&p, dir.join(p.file_name().unwrap())).unwrap();
            }
        }
        Folder {
            src: src.to_path_buf(),
            dir,
            touched: Vec::new(),
        }
    }
    fn path(&self, file: &str) -> PathBuf {
        self.dir.join(file)
    }
    fn read(&self, file: &str) -> Vec<u8> {
        std::fs::read(self.path(file)).unwrap()
    }
    fn text(&self, file: &str) -> String {
        String::from_utf8(self.read(file)).unwrap()
    }
    fn write(&mut self, file: &str, bytes: impl AsRef<[u8]>) {
        self.touched.push(file.to_string());
        std::fs::write(self.path(file), bytes).unwrap();
    }
    /// Replaces the `n`-th (0-based) occurrence of `old` in a text file; the
    /// damage must change something.
    fn replace_nth(&mut self, file: &str, old: &str, new: &str, n: usize) {
        let t = self.text(file);
        let at = t
            .match_indices(old)
            .nth(n)
            .unwrap_or_else(|| panic!("{file}: '{old}' #{n} not found"))
            .0;
        let out = format!("{}{new}{}", &t[..at], &t[at + old.len()..]);
        assert_ne!(out, t);
        self.write(file, out);
    }
    fn replace(&mut self, file: &str, old: &str, new: &str) {
        self.replace_nth(file, old, new, 0);
    }
    /// Applies `f` to the data lines (after the header of `header_lines` lines).
    fn edit_lines(&mut self, file: &str, header_lines: usize, f: impl Fn(&mut Vec<String>)) {
        let t = self.text(file);
        let mut lines: Vec<String> = t.lines().map(str::to_string).collect();
        let mut data = lines.split_off(header_lines);
        f(&mut data);
        lines.extend(data);
        let out = lines.join("\n") + "\n";
        assert_ne!(out, t);
        self.write(file, out);
    }
    fn remove(&mut self, file: &str) {
        self.touched.push(file.to_string());
        std::fs::remove_file(self.path(file)).unwrap();
    }
    fn restore(&mut self) {
        for f in self.touched.drain(..) {
            let src = self.src.join(&f);
            if src.exists() {
                std::fs::copy(src, self.dir.join(&f)).unwrap();
            } else {
                std::fs::remove_file(self.dir.join(&f)).ok();
            }
        }
    }
}

/// What a loader reports when it accepts its input: the number of frames it
/// flagged.
type Loaded = Result<usize, String>;

/// One damage: a name and what it does to the scratch folder.
type Damage = (&'static str, Box<dyn Fn(&mut Folder)>);

fn d(name: &'static str, f: impl Fn(&mut Folder) + 'static) -> Damage {
    (name, Box::new(f))
}

/// Damages that each replace the first occurrence of a string of `file`:
/// (name, old, new).
fn substitutions(
    file: &'static str,
    table: &[(&'static str, &'static str, &'static str)],
) -> Vec<Damage> {
    table
        .iter()
        .map(|&(name, old, new)| d(name, move |f| f.replace(file, old, new)))
        .collect()
}

/// The outcome of every case, for the report and the assertions.
struct Suite {
    results: Vec<(Kind, &'static str, Loaded, Duration, Duration)>,
}

impl Suite {
    /// Runs the undamaged folder through `load` (it must load cleanly), then
    /// every damage, each on a fresh copy of the folder.
    fn run(
        &mut self,
        kind: Kind,
        folder: &mut Folder,
        load: &dyn Fn(&Folder) -> Loaded,
        damages: Vec<Damage>,
    ) {
        let timed = |f: &Folder| {
            let t = Instant::now();
            let r = load(f);
            (r, t.elapsed())
        };
        let (base, _) = timed(folder);
        assert_eq!(
            base,
            Ok(0),
            "{kind:?}: the undamaged input must load cleanly"
        );
        // The undamaged time: the best of three (the first run warms caches).
        let base_t = (0..3).map(|_| timed(folder).1).min().unwrap();
        for (name, damage) in damages {
            damage(folder);
            let (r, t) = timed(folder);
            folder.restore();
            self.results.push((kind, name, r, t, base_t));
        }
    }

    fn report_and_check(&self) {
        let mut counts: BTreeMap<Kind, (usize, usize, usize)> = BTreeMap::new();
        let mut failures = Vec::new();
        for (kind, name, r, t, base) in &self.results {
            let c = counts.entry(*kind).or_default();
            match r {
                Err(msg) => {
                    c.0 += 1;
                    println!("{kind:?} {name}: error: {msg}");
                }
                Ok(n) if *n > 0 => {
                    c.1 += 1;
                    println!("{kind:?} {name}: {n} frames flagged");
                }
                Ok(_) => failures.push(format!("{kind:?} {name}: accepted without a flag")),
            }
            // Five times the undamaged case; 20 ms of slack for the timer's
            // noise on loads that take a few milliseconds.
            let limit = *base * 5 + Duration::from_millis(20);
            if *t > limit {
                failures.push(format!(
                    "{kind:?} {name}: took {t:?}, undamaged {base:?} (limit {limit:?})"
                ));
            }
            c.2 += 1;
        }
        println!("\ninput kind        cases  errors  flagged");
        for (k, (e, f, n)) in &counts {
            println!("{:<16} {n:>6} {e:>7} {f:>8}", format!("{k:?}"));
        }
        println!("total            {:>6}", self.results.len());
        for (kind, name, says) in WHY {
            match self.results.iter().find(|r| r.0 == *kind && r.1 == *name) {
                Some((_, _, Err(msg), _, _)) if msg.contains(says) => {}
                Some((_, _, r, _, _)) => {
                    failures.push(format!("{kind:?} {name}: {r:?} does not say '{says}'"))
                }
                None => failures.push(format!("{kind:?} {name}: no such case")),
            }
        }
        assert!(failures.is_empty(), "{}", failures.join("\n"));
        assert!(self.results.len() >= 150, "{} cases", self.results.len());
    }
}

/// The damaged inputs of issue 16's Why section (each once accepted with
/// exit code 0 and wrong numbers, or slow), with what their error must say.
const WHY: &[(Kind, &str, &str)] = &[
    (
        Kind::MotGrf,
        "nan_force",
        "force (-47.78925228, NaN, 55.56337037) is not finite",
    ),
    (Kind::MotGrf, "inf_force", "is not finite"),
    (Kind::C3d, "nan_force_channel", "is not finite"),
    (
        Kind::MotGrf,
        "times_never_overlap_later",
        "the times never overlap",
    ),
    (
        Kind::Trc,
        "units_m_on_millimetre_data",
        "is the unit wrong (millimetres?)",
    ),
    (
        Kind::Trc,
        "datarate_disagrees_with_time",
        "DataRate: 100 Hz, but the time column steps 0.005000 s",
    ),
    (Kind::Trc, "time_off_the_grid", "off the uniform grid"),
    (
        Kind::Trc,
        "duplicated_marker_label",
        "label 'R.Shoulder' appears twice",
    ),
    (
        Kind::C3d,
        "duplicated_marker_label",
        "POINT:LABELS: label 'RASI' appears twice",
    ),
    (
        Kind::MotGrf,
        "duplicated_column_label",
        "label 'ground_force_1_vx' appears twice",
    ),
    (
        Kind::MotCoordinates,
        "duplicated_column_label",
        "label 'hip_flex_r' appears twice",
    ),
    (
        Kind::MotCoordinates,
        "in_degrees_no_on_degree_data",
        "is the unit right (inDegrees)?",
    ),
    (
        Kind::MotCoordinates,
        "coordinate_at_1e300_deg",
        "far outside the range",
    ),
    (
        Kind::C3d,
        "point_rate_contradicts_analog_rate",
        "but POINT:RATE 50 Hz",
    ),
    (Kind::Osim, "nan_mass", "mass is NaN"),
    (
        Kind::Osim,
        "inf_max_isometric_force",
        "max_isometric_force is inf",
    ),
    (Kind::ModelToml, "nan_mass", "mass is NaN"),
    (
        Kind::ModelToml,
        "negative_mass",
        "mass is -6.841477871443622; it must be positive",
    ),
    (
        Kind::ModelToml,
        "unknown_key_in_a_body",
        "unknown key(s) bodies 'pelvis'.density",
    ),
    (
        Kind::Stl,
        "header_claims_half_its_triangles",
        "but the file size",
    ),
    (
        Kind::TrialToml,
        "two_dynamic_trials_of_one_name",
        "two trials are named 'overground_17'",
    ),
    (
        Kind::TrialToml,
        "missing_standing_section",
        "no [standing] trial to calibrate on",
    ),
    (
        Kind::C3d,
        "z_up_c3d_without_lab_frame",
        "is lab_frame in trial.toml right",
    ),
    // The four slow inputs: refused before any solving.
    (
        Kind::Trc,
        "units_m_on_millimetre_data",
        "no lab is that large",
    ),
    (
        Kind::C3d,
        "millimetre_values_declared_metres",
        "no lab is that large",
    ),
    (
        Kind::MotGrf,
        "force_1e30",
        "beyond any ground reaction of a person",
    ),
    (
        Kind::C3d,
        "force_1e30",
        "beyond any ground reaction of a person",
    ),
    (
        Kind::ExternalLoads,
        "duplicated_external_force",
        "label 'FP1' appears twice",
    ),
    (
        Kind::Trc,
        "time_not_monotonic",
        "the time column must increase",
    ),
    (
        Kind::MotGrf,
        "time_not_monotonic",
        "the time column must increase",
    ),
];

fn model() -> Model {
    format::load(&root().join("models/lenhart2015")).unwrap()
}

/// The pipeline's loader of a trial folder: trial.toml, every file it names,
/// the checks against the model; the number of frames flagged.
fn load_trial_folder(model: &Model, f: &Folder) -> Loaded {
    let cfg = TrialConfig::read(&f.dir).map_err(|e| e.to_string())?;
    let loaded = load_folder(model, &f.dir, &cfg).map_err(|e| e.to_string())?;
    Ok(loaded
        .dynamic
        .iter()
        .map(|(_, flags)| flags.iter().flatten().count())
        .sum())
}

/// Walking trial: TRC markers, GRF .mot, ExternalLoads XML.
const TRC: &str = "overground_17.trc";
const STATIC: &str = "static1.trc";
const GRF: &str = "overground_17_grf.mot";
const XML: &str = "overground_17_ext_loads.xml";
const TRC_HEADER: usize = 6;
const GRF_HEADER: usize = 7;

/// Sets field `col` of data line `k` (after `header` lines) of `file`.
fn set_cell(
    file: &'static str,
    header: usize,
    k: usize,
    col: usize,
    v: &'static str,
) -> impl Fn(&mut Folder) {
    move |f| f.edit_lines(file, header, |l| l[k] = set_field(&l[k], col, v))
}

/// Field `k` (0-based) of a tab-separated line set to `v`.
fn set_field(line: &str, k: usize, v: &str) -> String {
    let mut f: Vec<&str> = line.split('\t').collect();
    f[k] = v;
    f.join("\t")
}

fn trc_damages() -> Vec<Damage> {
    let mut v = substitutions(
        TRC,
        &[
            ("units_m_on_millimetre_data", "\tmm \t", "\tm \t"),
            (
                "datarate_disagrees_with_time",
                "  200.0 \t  200.0 ",
                "  100.0 \t  200.0 ",
            ),
            (
                "datarate_double_the_time_column",
                "  200.0 \t  200.0 ",
                "  400.0 \t  200.0 ",
            ),
            ("duplicated_marker_label", "R.Clavicle", "R.Shoulder"),
            ("num_markers_disagrees", "\t     40 \t", "\t     41 \t"),
            ("unknown_units", "\tmm \t", "\tft \t"),
            ("datarate_zero", "  200.0 \t  200.0 ", "  0 \t  200.0 "),
            (
                "datarate_negative",
                "  200.0 \t  200.0 ",
                "  -200 \t  200.0 ",
            ),
            ("no_path_file_type", "PathFileType", "PathFile"),
            ("axis_label_missing", "\tZ40", ""),
        ],
    );
    v.extend([
        d("static_units_m_on_millimetre_data", |f| {
            f.replace(STATIC, "mm", "m")
        }),
        d("metre_data_labelled_mm", |f| {
            let mut m = genu_io::opensim::read_trc(f.path(TRC)).unwrap();
            for p in m.frames.iter_mut().flatten().flatten() {
                *p /= 1000.0;
            }
            genu_io::opensim::write_trc(f.path(TRC), &m).unwrap();
            f.touched.push(TRC.into());
        }),
        d("time_column_in_milliseconds", |f| {
            f.edit_lines(TRC, TRC_HEADER, |l| {
                for line in l.iter_mut() {
                    let t: f64 = line.split('\t').nth(1).unwrap().parse().unwrap();
                    *line = set_field(line, 1, &format!("{}", t * 1000.0));
                }
            })
        }),
        d("time_not_monotonic", |f| {
            f.edit_lines(TRC, TRC_HEADER, |l| l.swap(100, 101))
        }),
        d("time_repeated", |f| {
            f.edit_lines(TRC, TRC_HEADER, |l| {
                let t = l[50].split('\t').nth(1).unwrap().to_string();
                l[51] = set_field(&l[51], 1, &t);
            })
        }),
        d("time_off_the_grid", |f| {
            // 0.6 of a 5 ms step late, still increasing: samples irregular.
            f.edit_lines(TRC, TRC_HEADER, |l| {
                let t: f64 = l[100].split('\t').nth(1).unwrap().parse().unwrap();
                l[100] = set_field(&l[100], 1, &format!("{}", t + 0.003));
            })
        }),
        d("time_nan", set_cell(TRC, TRC_HEADER, 10, 1, "NaN")),
        d("time_not_a_number", set_cell(TRC, TRC_HEADER, 10, 1, "t")),
        d("static_duplicated_marker_label", |f| {
            f.replace(STATIC, "R.Clavicle", "R.Shoulder")
        }),
        d("row_missing_a_column", |f| {
            f.edit_lines(TRC, TRC_HEADER, |l| {
                let n = l[20].rfind('\t').unwrap();
                l[20].truncate(n);
            })
        }),
        d("row_with_an_extra_value", |f| {
            f.edit_lines(TRC, TRC_HEADER, |l| l[20].push_str("\t12.5"))
        }),
        d(
            "value_not_a_number",
            set_cell(TRC, TRC_HEADER, 30, 4, "1O2.5"),
        ),
        d("header_only_three_lines", |f| {
            let t = f.text(TRC);
            let head: Vec<&str> = t.lines().take(3).collect();
            f.write(TRC, head.join("\n"))
        }),
        d("empty_file", |f| f.write(TRC, "")),
        d("no_frames", |f| {
            let t = f.text(TRC);
            let head: Vec<&str> = t.lines().take(TRC_HEADER).collect();
            f.write(TRC, head.join("\n") + "\n")
        }),
        d(
            "marker_glitch_a_kilometre_away",
            set_cell(TRC, TRC_HEADER, 200, 3, "1e6"),
        ),
        d("binary_garbage", |f| f.write(TRC, vec![0xffu8; 4096])),
        d("file_missing", |f| f.remove(TRC)),
        d("markers_below_the_floor", |f| {
            // The whole trial 0.5 m lower: the feet below the plates.
            let mut m = genu_io::opensim::read_trc(f.path(TRC)).unwrap();
            for p in m.frames.iter_mut().flatten().flatten() {
                p.y -= 0.5;
            }
            genu_io::opensim::write_trc(f.path(TRC), &m).unwrap();
            f.touched.push(TRC.into());
        }),
        d("some_frames_below_the_floor", |f| {
            let mut m = genu_io::opensim::read_trc(f.path(TRC)).unwrap();
            for fr in m.frames[100..120].iter_mut() {
                for p in fr.iter_mut().flatten() {
                    p.y -= 0.3;
                }
            }
            genu_io::opensim::write_trc(f.path(TRC), &m).unwrap();
            f.touched.push(TRC.into());
        }),
    ]);
    v
}

fn grf_damages() -> Vec<Damage> {
    let row = |k, col, v| set_cell(GRF, GRF_HEADER, k, col, v);
    let shift = |dt: f64| {
        move |f: &mut Folder| {
            f.edit_lines(GRF, GRF_HEADER, |l| {
                for line in l.iter_mut() {
                    let t: f64 = line.split('\t').next().unwrap().trim().parse().unwrap();
                    *line = set_field(line, 0, &format!("{:.8}", t + dt));
                }
            })
        }
    };
    let mut v = substitutions(
        GRF,
        &[
            (
                "duplicated_column_label",
                "ground_force_1_px",
                "ground_force_1_vx",
            ),
            (
                "force_column_missing",
                "ground_force_2_vy",
                "ground_force_2_vq",
            ),
            (
                "point_column_missing",
                "ground_force_1_pz",
                "ground_force_1_pq",
            ),
            (
                "torque_column_missing",
                "ground_torque_3_y",
                "ground_torque_3_q",
            ),
            ("no_endheader", "endheader", "end"),
            ("first_column_not_time", "time\t", "t\t"),
            ("ncolumns_disagrees", "nColumns  28", "nColumns  29"),
        ],
    );
    v.extend([
        d("nan_force", row(2000, 2, "NaN")),
        d("inf_force", row(2000, 2, "inf")),
        d("minus_inf_force", row(2000, 1, "-inf")),
        d("nan_torque", row(2000, 8, "nan")),
        d("inf_torque_plate_2", row(3000, 17, "inf")),
        d("force_1e30", row(2000, 2, "1e30")),
        d("force_1e6", row(2000, 11, "1e6")),
        d("times_never_overlap_later", shift(100.0)),
        d("times_never_overlap_earlier", shift(-100.0)),
        d("time_not_monotonic", |f| {
            f.edit_lines(GRF, GRF_HEADER, |l| l.swap(500, 501))
        }),
        d("time_repeated", |f| {
            f.edit_lines(GRF, GRF_HEADER, |l| l[600] = l[599].clone())
        }),
        d("time_nan", row(100, 0, "nan")),
        d("rows_cut_short_of_nrows", |f| {
            f.edit_lines(GRF, GRF_HEADER, |l| l.truncate(3000))
        }),
        d("row_missing_a_value", |f| {
            f.edit_lines(GRF, GRF_HEADER, |l| {
                let n = l[40].trim_end().rfind('\t').unwrap();
                l[40].truncate(n);
            })
        }),
        d("value_not_a_number", row(40, 5, "0,25")),
        d("empty_file", |f| f.write(GRF, "")),
        d("nothing_after_endheader", |f| {
            let t = f.text(GRF);
            let head: Vec<&str> = t.lines().take(GRF_HEADER - 1).collect();
            f.write(GRF, head.join("\n") + "\n")
        }),
        d("file_missing", |f| f.remove(GRF)),
    ]);
    v
}

fn xml_damages() -> Vec<Damage> {
    let mut v = substitutions(
        XML,
        &[
            (
                "same_columns_under_another_name",
                "<force_identifier>ground_force_2_v",
                "<force_identifier>ground_force_1_v",
            ),
            ("empty_force_identifier", "ground_force_1_v<", "<"),
            (
                "force_identifier_misspelt",
                "ground_force_1_v<",
                "ground_force1_v<",
            ),
            (
                "point_identifier_misspelt",
                "ground_force_2_p<",
                "ground_force_2_P<",
            ),
            (
                "torque_identifier_misspelt",
                "ground_torque_3_<",
                "ground_moment_3_<",
            ),
            (
                "force_expressed_in_a_body",
                "<force_expressed_in_body>ground",
                "<force_expressed_in_body>calcn_r",
            ),
            (
                "point_expressed_in_a_body",
                "<point_expressed_in_body>ground",
                "<point_expressed_in_body>tibia_r",
            ),
            (
                "datafile_missing_on_disk",
                "overground_17_grf.mot<",
                "overground_71_grf.mot<",
            ),
        ],
    );
    v.extend([
        d("duplicated_external_force", |f| {
            let t = f.text(XML);
            let a = t.find("\t\t\t<ExternalForce name=\"FP1\">").unwrap();
            let b = t[a..].find("</ExternalForce>").unwrap() + a + "</ExternalForce>\n".len();
            let out = format!("{}{}{}", &t[..b], &t[a..b], &t[b..]);
            f.write(XML, out)
        }),
        d("no_external_force", |f| {
            let t = f.text(XML);
            let a = t.find("<objects>").unwrap() + "<objects>".len();
            let b = t.find("</objects>").unwrap();
            f.write(XML, format!("{}{}", &t[..a], &t[b..]))
        }),
        d("no_datafile", |f| {
            let t = f.text(XML);
            let a = t.find("<datafile>").unwrap();
            let b = t.find("</datafile>").unwrap() + "</datafile>".len();
            f.write(XML, format!("{}<datafile />{}", &t[..a], &t[b..]))
        }),
        d("truncated_xml", |f| {
            let t = f.read(XML);
            f.write(XML, &t[..t.len() / 2])
        }),
        d("not_xml", |f| {
            f.write(XML, "FP1 calcn_l ground_force_1_v\n")
        }),
        d("empty_file", |f| f.write(XML, "")),
        d("file_missing", |f| f.remove(XML)),
    ]);
    v
}

#[test]
fn damaged_inputs_end_in_an_error_or_a_flag() {
    let model = model();
    let mut suite = Suite {
        results: Vec::new(),
    };
    let mut walk = walk_folder("walk");
    let load_walk = |f: &Folder| load_trial_folder(&model, f);
    suite.run(Kind::Trc, &mut walk, &load_walk, trc_damages());
    suite.run(Kind::MotGrf, &mut walk, &load_walk, grf_damages());
    suite.run(Kind::ExternalLoads, &mut walk, &load_walk, xml_damages());
    suite.run(Kind::TrialToml, &mut walk, &load_walk, walk_toml_damages());

    let mut lunge = lunge_folder();
    let load_lunge = |f: &Folder| load_trial_folder(&model, f);
    suite.run(Kind::C3d, &mut lunge, &load_lunge, c3d_damages());
    suite.run(
        Kind::TrialToml,
        &mut lunge,
        &load_lunge,
        lunge_toml_damages(),
    );

    let mut truth = Folder::copy(&root().join("trials/synthetic_lunges"), "truth");
    let load_truth = |f: &Folder| -> Loaded {
        let t = genu_io::opensim::read_sto(f.path(TRUTH)).map_err(|e| e.to_string())?;
        genu_kinematics::motion::coordinates_from_table(&model, &t, TRUTH)
            .map_err(|e| e.to_string())?;
        Ok(0)
    };
    suite.run(
        Kind::MotCoordinates,
        &mut truth,
        &load_truth,
        coordinate_damages(),
    );

    let mut models = Folder::copy(&root().join("models/lenhart2015"), "model");
    let load_model = |f: &Folder| -> Loaded {
        let text = f.text(format::MODEL_FILE);
        format::from_toml_str(&text, &f.path(format::MODEL_FILE)).map_err(|e| e.to_string())?;
        Ok(0)
    };
    suite.run(
        Kind::ModelToml,
        &mut models,
        &load_model,
        model_toml_damages(),
    );

    let mut meshes = Folder::copy(&root().join("models/lenhart2015/meshes"), "meshes");
    let load_mesh = |f: &Folder| -> Loaded {
        TriangleMesh::read_stl(&f.path(STL)).map_err(|e| e.to_string())?;
        Ok(0)
    };
    suite.run(Kind::Stl, &mut meshes, &load_mesh, stl_damages());

    // The .osim is read from the scratch copy but its meshes from the
    // shipped Geometry folder (import_str takes the file it names).
    let mut opensim = Folder::copy(&root().join("models/lenhart2015/opensim"), "osim");
    let shipped = root().join("models/lenhart2015/opensim").join(OSIM);
    let load_osim = |f: &Folder| -> Loaded {
        let text = std::fs::read_to_string(f.path(OSIM)).map_err(|e| e.to_string())?;
        osim::import_str(&text, &shipped).map_err(|e| e.to_string())?;
        Ok(0)
    };
    suite.run(Kind::Osim, &mut opensim, &load_osim, osim_damages());

    suite.report_and_check();
    for f in [&walk, &lunge, &truth, &models, &meshes, &opensim] {
        std::fs::remove_dir_all(&f.dir).ok();
    }
}

/// A scratch copy of the walking trial folder. It is one level deeper than
/// the trial: the model path of trial.toml is made absolute.
fn walk_folder(name: &str) -> Folder {
    let mut walk = Folder::copy(&root().join("trials/lenhart2015_walk"), name);
    let abs = root().join("models/lenhart2015");
    walk.replace(
        "trial.toml",
        "\"../../models/lenhart2015\"",
        &format!("{:?}", abs.display().to_string()),
    );
    walk.touched.clear();
    walk
}

/// Not damage: a 120 Hz time column rounded to whole milliseconds (steps
/// alternate 0.008 s and 0.009 s, as in the DM treadmill trial) is read at
/// its declared rate.
#[test]
fn time_column_rounded_to_milliseconds_is_accepted() {
    let model = model();
    let mut walk = walk_folder("rounded");
    walk.replace(TRC, "  200.0 \t  200.0 ", "  120.0 \t  120.0 ");
    walk.edit_lines(TRC, TRC_HEADER, |l| {
        let t0: f64 = l[0].split('\t').nth(1).unwrap().parse().unwrap();
        for (i, line) in l.iter_mut().enumerate() {
            *line = set_field(line, 1, &format!("{:.3}", t0 + i as f64 / 120.0));
        }
    });
    let steps: std::collections::BTreeSet<String> = {
        let m = genu_io::opensim::read_trc(walk.path(TRC)).unwrap();
        assert_eq!(m.rate, 120.0);
        m.times
            .windows(2)
            .map(|w| format!("{:.3}", w[1] - w[0]))
            .collect()
    };
    assert_eq!(steps.into_iter().collect::<Vec<_>>(), ["0.008", "0.009"]);
    let loaded = load_trial_folder(&model, &walk);
    std::fs::remove_dir_all(&walk.dir).ok();
    assert!(loaded.is_ok(), "{loaded:?}");
}

fn walk_toml_damages() -> Vec<Damage> {
    const T: &str = "trial.toml";
    let mut v = substitutions(
        T,
        &[
            (
                "standing_named_as_the_dynamic_trial",
                "name = \"static1\"",
                "name = \"overground_17\"",
            ),
            (
                "trial_name_with_a_slash",
                "name = \"overground_17\"",
                "name = \"../overground_17\"",
            ),
            (
                "unknown_top_level_key",
                "lab_frame =",
                "lab_frmae = \"y_up\"\nlab_frame =",
            ),
            (
                "unknown_key_in_mko",
                "cutoff_hz = 6.0",
                "cutoff_hz = 6.0\ncut_off = 8.0",
            ),
            (
                "unknown_key_in_a_trial",
                "grf = ",
                "forces = \"x.mot\"\ngrf = ",
            ),
            (
                "lab_frame_misspelt",
                "lab_frame = \"y_up\"",
                "lab_frame = \"yup\"",
            ),
            (
                "lab_frame_z_up_for_y_up_files",
                "lab_frame = \"y_up\"",
                "lab_frame = \"z_up\"",
            ),
            (
                "markers_file_misnamed",
                "markers = \"overground_17.trc\"",
                "markers = \"overground_18.trc\"",
            ),
            (
                "markers_file_of_another_format",
                "markers = \"overground_17.trc\"",
                "markers = \"overground_17_grf.mot\"",
            ),
            (
                "grf_without_external_loads",
                "external_loads = \"overground_17_ext_loads.xml\"",
                "",
            ),
            (
                "external_loads_misnamed",
                "_ext_loads.xml\"",
                "_extloads.xml\"",
            ),
            (
                "negative_weight",
                "[standing]",
                "[weights]\n\"R.Heel\" = -1.0\n\n[standing]",
            ),
            (
                "nan_weight",
                "[standing]",
                "[weights]\n\"R.Heel\" = nan\n\n[standing]",
            ),
            (
                "weight_of_an_unknown_marker",
                "[standing]",
                "[weights]\n\"R.Hell\" = 2.0\n\n[standing]",
            ),
            (
                "rename_to_an_unknown_marker",
                "[standing]",
                "[rename]\n\"R.Heel\" = \"R.Hell\"\n\n[standing]",
            ),
            (
                "negative_technical_weight",
                "technical_weight = 1.0",
                "technical_weight = -1.0",
            ),
            (
                "cutoff_above_nyquist",
                "cutoff_hz = 6.0",
                "cutoff_hz = 600.0",
            ),
            ("cutoff_negative", "cutoff_hz = 6.0", "cutoff_hz = -6.0"),
            (
                "hold_an_unknown_coordinate",
                "cutoff_hz = 6.0",
                "cutoff_hz = 6.0\nhold = [\"knee_flx_r\"]",
            ),
            (
                "coupling_table_missing",
                "cutoff_hz = 6.0",
                "cutoff_hz = 6.0\ncoupling_table = \"coupling.csv\"",
            ),
            (
                "marker_set_missing",
                "lab_frame =",
                "marker_set = \"markers.toml\"\nlab_frame =",
            ),
            ("toml_syntax_error", "[mko]", "[mko"),
            (
                "wrong_value_type",
                "cutoff_hz = 6.0",
                "cutoff_hz = \"6 Hz\"",
            ),
            (
                "negative_step_tolerance",
                "cutoff_hz = 6.0",
                "cutoff_hz = 6.0\nstep_tolerance = -1e-10",
            ),
            (
                "zero_iterations",
                "cutoff_hz = 6.0",
                "cutoff_hz = 6.0\nmax_iterations = 0",
            ),
            (
                "fluoroscopy_file_missing",
                "external_loads = \"overground_17_ext_loads.xml\"",
                "external_loads = \"overground_17_ext_loads.xml\"\n[dynamic.fluoroscopy]\nmeasured = \"fluoro.sto\"\nmoving_frame = \"femur_r\"\nreference_frame = \"tibia_r\"",
            ),
            (
                "fluoroscopy_negative_heel_strike_force",
                "external_loads = \"overground_17_ext_loads.xml\"",
                "external_loads = \"overground_17_ext_loads.xml\"\n[dynamic.fluoroscopy]\nmeasured = \"overground_17.trc\"\nmoving_frame = \"femur_r\"\nreference_frame = \"tibia_r\"\nheel_strike_force = -15.0",
            ),
            (
                "unknown_key_in_fluoroscopy",
                "external_loads = \"overground_17_ext_loads.xml\"",
                "external_loads = \"overground_17_ext_loads.xml\"\n[dynamic.fluoroscopy]\nmeasured = \"overground_17.trc\"\nmoving_frame = \"femur_r\"\nreference_frame = \"tibia_r\"\nthreshold = 15.0",
            ),
        ],
    );
    v.extend([
        d("two_dynamic_trials_of_one_name", |f| {
            let t = f.text(T);
            let a = t.find("[[dynamic]]").unwrap();
            let b = t.find("[calibration]").unwrap();
            let twice = format!("{}{}{}", &t[..b], &t[a..b], &t[b..]);
            f.write(T, twice)
        }),
        d("missing_standing_section", |f| {
            let t = f.text(T);
            let a = t.find("[standing]").unwrap();
            let b = t.find("[[dynamic]]").unwrap();
            f.write(T, format!("{}{}", &t[..a], &t[b..]))
        }),
        d("ignore_markers_dropped", |f| {
            let t = f.text(T);
            let a = t.find("ignore_markers").unwrap();
            let b = a + t[a..].find('\n').unwrap();
            f.write(T, format!("{}{}", &t[..a], &t[b..]))
        }),
        d("no_trials", |f| {
            let t = f.text(T);
            let a = t.find("[standing]").unwrap();
            let b = t.find("[calibration]").unwrap();
            f.write(T, format!("{}{}", &t[..a], &t[b..]))
        }),
        d("trial_toml_missing", |f| f.remove(T)),
    ]);
    v
}

/// The lunges with one dynamic trial (lunge_45): the C3D cases read the
/// standing trial and one lunge.
fn lunge_folder() -> Folder {
    let mut f = Folder::copy(&root().join("trials/synthetic_lunges"), "lunge");
    let t = f.text("trial.toml");
    let a = t.find("[[dynamic]]\nname = \"lunge_20\"").unwrap();
    let b = t.find("[[dynamic]]\nname = \"lunge_45\"").unwrap();
    let c = t.find("[[dynamic]]\nname = \"lunge_60\"").unwrap();
    let e = t.find("[calibration]").unwrap();
    let abs = root().join("models/lenhart2015");
    let out = format!("{}{}{}", &t[..a], &t[b..c], &t[e..]).replace(
        "\"../../models/lenhart2015\"",
        &format!("{:?}", abs.display().to_string()),
    );
    f.write("trial.toml", out);
    f.src = f.dir.join("pristine");
    std::fs::create_dir_all(&f.src).unwrap();
    for e in std::fs::read_dir(&f.dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_file() {
            std::fs::copy(&p, f.src.join(p.file_name().unwrap())).unwrap();
        }
    }
    f.touched.clear();
    f
}

const C3D: &str = "lunge_45.c3d";
const STANDING: &str = "standing.c3d";

/// Reads the lunge C3D, changes it in memory, writes it back.
fn rewrite_c3d(f: &mut Folder, file: &str, change: impl Fn(&mut genu_io::c3d::C3dTrial)) {
    let mut t = read_c3d(f.path(file)).unwrap();
    change(&mut t);
    write_c3d(f.path(file), &t.markers, Some(&t.analog), &t.plates).unwrap();
    f.touched.push(file.to_string());
}

/// Replaces the first occurrence of `old` after the header block of a
/// binary file (the C3D parameter section starts at byte 512).
fn patch_bytes(f: &mut Folder, file: &str, old: &[u8], new: &[u8]) {
    let mut b = f.read(file);
    let at = b[512..]
        .windows(old.len())
        .position(|w| w == old)
        .expect("pattern in the parameter section")
        + 512;
    b[at..at + new.len()].copy_from_slice(new);
    f.write(file, b);
}

fn c3d_damages() -> Vec<Damage> {
    let scale_markers = |k: f64| {
        move |f: &mut Folder| {
            rewrite_c3d(f, C3D, |t| {
                for p in t.markers.frames.iter_mut().flatten().flatten() {
                    *p *= k;
                }
            })
        }
    };
    let channel = |c: usize, s: usize, v: f64| {
        move |f: &mut Folder| rewrite_c3d(f, C3D, |t| t.analog.samples[c][s] = v)
    };
    vec![
        d("z_up_c3d_without_lab_frame", |f| {
            f.replace("trial.toml", "lab_frame = \"z_up\"\n", "")
        }),
        d("z_up_c3d_with_lab_frame_y_up", |f| {
            f.replace("trial.toml", "lab_frame = \"z_up\"", "lab_frame = \"y_up\"")
        }),
        d("millimetre_values_declared_metres", scale_markers(1000.0)),
        d("metre_values_declared_millimetres", scale_markers(1e-3)),
        d("point_rate_contradicts_analog_rate", |f| {
            patch_bytes(f, C3D, &100f32.to_le_bytes(), &50f32.to_le_bytes())
        }),
        d("analog_rate_contradicts_point_rate", |f| {
            patch_bytes(f, C3D, &2000f32.to_le_bytes(), &1000f32.to_le_bytes())
        }),
        d("standing_point_rate_contradicts_analog_rate", |f| {
            patch_bytes(f, STANDING, &100f32.to_le_bytes(), &200f32.to_le_bytes())
        }),
        d("nan_force_channel", channel(2, 500, f64::NAN)),
        d("inf_force_channel", channel(0, 700, f64::INFINITY)),
        d("nan_moment_channel", channel(4, 900, f64::NAN)),
        d("force_1e30", channel(2, 500, 1e30)),
        d("standing_nan_force", |f| {
            rewrite_c3d(f, STANDING, |t| t.analog.samples[2][10] = f64::NAN)
        }),
        d("duplicated_marker_label", |f| {
            rewrite_c3d(f, C3D, |t| t.markers.names[1] = t.markers.names[0].clone())
        }),
        d("marker_glitch_far_away", |f| {
            rewrite_c3d(f, C3D, |t| {
                t.markers.frames[50][0] = Some(genu_io::Vec3::new(0.0, 1e5, 0.0))
            })
        }),
        d("plate_upside_down", |f| {
            rewrite_c3d(f, C3D, |t| t.plates[0].corners.reverse())
        }),
        d("plate_corners_collapsed", |f| {
            rewrite_c3d(f, C3D, |t| {
                t.plates[0].corners = [t.plates[0].corners[0]; 4]
            })
        }),
        d("markers_below_the_floor", |f| {
            rewrite_c3d(f, C3D, |t| {
                for p in t.markers.frames.iter_mut().flatten().flatten() {
                    p.z -= 0.5;
                }
            })
        }),
        d("some_frames_below_the_floor", |f| {
            rewrite_c3d(f, C3D, |t| {
                for fr in t.markers.frames[200..230].iter_mut() {
                    for p in fr.iter_mut().flatten() {
                        p.z -= 0.4;
                    }
                }
            })
        }),
        d("truncated_by_half", |f| {
            let b = f.read(C3D);
            f.write(C3D, &b[..b.len() / 2])
        }),
        d("last_tenth_cut", |f| {
            let b = f.read(C3D);
            f.write(C3D, &b[..b.len() * 9 / 10])
        }),
        d("header_only", |f| {
            let b = f.read(C3D);
            f.write(C3D, &b[..300])
        }),
        d("not_a_c3d_signature", |f| {
            let mut b = f.read(C3D);
            b[1] = 0x51;
            f.write(C3D, b)
        }),
        d("parameter_block_zero", |f| {
            let mut b = f.read(C3D);
            b[0] = 0;
            f.write(C3D, b)
        }),
        d("unknown_processor_type", |f| {
            let mut b = f.read(C3D);
            let p = (b[0] as usize - 1) * 512 + 3;
            b[p] = 99;
            f.write(C3D, b)
        }),
        d("empty_file", |f| f.write(C3D, "")),
        d("garbage", |f| {
            f.write(
                C3D,
                (0..20000u32)
                    .map(|i| (i * 7919 % 251) as u8)
                    .collect::<Vec<_>>(),
            )
        }),
        d("file_missing", |f| f.remove(C3D)),
    ]
}

fn lunge_toml_damages() -> Vec<Damage> {
    const T: &str = "trial.toml";
    let mut v = substitutions(
        T,
        &[
            (
                "two_dynamic_trials_of_one_name",
                "[calibration]",
                "[[dynamic]]\nname = \"lunge_45\"\nmarkers = \"lunge_20.c3d\"\n\n[calibration]",
            ),
            (
                "truth_file_missing",
                "truth = \"lunge_45_truth.mot\"",
                "truth = \"lunge_46_truth.mot\"",
            ),
            (
                "marker_set_misnamed",
                "marker_set = \"markers.toml\"",
                "marker_set = \"marker.toml\"",
            ),
            (
                "unknown_key_in_calibration",
                "technical_weight = 0.0",
                "technical_weight = 0.0\ntechnical_weigth = 1.0",
            ),
        ],
    );
    v.extend([
        d("missing_standing_section", |f| {
            let t = f.text(T);
            let a = t.find("[standing]").unwrap();
            let b = t.find("[[dynamic]]").unwrap();
            f.write(T, format!("{}{}", &t[..a], &t[b..]))
        }),
        d("marker_set_on_an_unknown_body", |f| {
            f.replace_nth("markers.toml", "body = \"pelvis\"", "body = \"pelvic\"", 0)
        }),
    ]);
    v
}

const TRUTH: &str = "lunge_45_truth.mot";
const TRUTH_HEADER: usize = 7;

fn coordinate_damages() -> Vec<Damage> {
    let cell = |k, col, v| set_cell(TRUTH, TRUTH_HEADER, k, col, v);
    // Column 10 is knee_flex_r, 4 pelvis_tx.
    let scale_col = |col: usize, k: f64| {
        move |f: &mut Folder| {
            f.edit_lines(TRUTH, TRUTH_HEADER, |l| {
                for line in l.iter_mut() {
                    let v: f64 = line.split('\t').nth(col).unwrap().parse().unwrap();
                    *line = set_field(line, col, &format!("{}", v * k));
                }
            })
        }
    };
    let mut v = substitutions(
        TRUTH,
        &[
            (
                "in_degrees_no_on_degree_data",
                "inDegrees=yes",
                "inDegrees=no",
            ),
            ("in_degrees_missing_on_degree_data", "inDegrees=yes\n", ""),
            ("duplicated_column_label", "\thip_add_r", "\thip_flex_r"),
            ("unknown_column_label", "\tknee_flex_r", "\tknee_flexion_r"),
            ("no_endheader", "endheader", ""),
            ("first_column_not_time", "time\t", "frame\t"),
        ],
    );
    v.extend([
        d("coordinate_at_1e300_deg", cell(100, 10, "1e300")),
        d("coordinate_nan", cell(100, 10, "NaN")),
        d("coordinate_inf", cell(100, 2, "inf")),
        d("knee_flexion_beyond_twice_its_range", cell(100, 10, "500")),
        d("pelvis_translation_in_millimetres", scale_col(5, 1000.0)),
        d("knee_flexion_in_hundredths", scale_col(10, 100.0)),
        d("time_not_monotonic", |f| {
            f.edit_lines(TRUTH, TRUTH_HEADER, |l| l.swap(10, 11))
        }),
        d("time_repeated", |f| {
            f.edit_lines(TRUTH, TRUTH_HEADER, |l| {
                let t = l[20].split('\t').next().unwrap().to_string();
                l[21] = set_field(&l[21], 0, &t);
            })
        }),
        d("rows_cut_short_of_nrows", |f| {
            f.edit_lines(TRUTH, TRUTH_HEADER, |l| l.truncate(200))
        }),
        d("value_not_a_number", cell(30, 3, "-0.5.1")),
        d("row_missing_a_value", |f| {
            f.edit_lines(TRUTH, TRUTH_HEADER, |l| {
                let n = l[40].rfind('\t').unwrap();
                l[40].truncate(n);
            })
        }),
        d("empty_file", |f| f.write(TRUTH, "")),
    ]);
    v
}

fn model_toml_damages() -> Vec<Damage> {
    const M: &str = "model.toml";
    let mut v = substitutions(
        M,
        &[
            (
                "unknown_top_level_key",
                "gravity = ",
                "colour = \"red\"\ngravity = ",
            ),
            (
                "unknown_key_in_a_body",
                "mass = 6.841477871443622",
                "mass = 6.841477871443622\ndensity = 1000.0",
            ),
            (
                "unknown_key_in_a_muscle",
                "max_isometric_force = 303.7",
                "max_isometric_force = 303.7\nfiber_damping = 0.1",
            ),
            (
                "unknown_key_in_a_ligament",
                "linear_stiffness = 500.0",
                "linear_stiffness = 500.0\nstiffnes = 10.0",
            ),
            (
                "unknown_key_in_the_knee",
                "side = \"right\"",
                "side = \"right\"\nleg = \"left\"",
            ),
            (
                "unknown_key_in_a_contact_mesh",
                "poissons_ratio = 0.45",
                "poissons_ratio = 0.45\nyoungs_modulus = 1.0",
            ),
            (
                "negative_mass",
                "mass = 6.841477871443622",
                "mass = -6.841477871443622",
            ),
            ("zero_mass", "mass = 6.841477871443622", "mass = 0.0"),
            ("nan_mass", "mass = 6.841477871443622", "mass = nan"),
            (
                "inf_max_isometric_force",
                "max_isometric_force = 303.7",
                "max_isometric_force = inf",
            ),
            (
                "negative_max_isometric_force",
                "max_isometric_force = 303.7",
                "max_isometric_force = -303.7",
            ),
            (
                "negative_ligament_stiffness",
                "linear_stiffness = 500.0",
                "linear_stiffness = -500.0",
            ),
            (
                "zero_slack_length",
                "slack_length = 0.030749999999185186",
                "slack_length = 0.0",
            ),
            (
                "zero_optimal_fiber_length",
                "optimal_fiber_length = 0.10463770501577838",
                "optimal_fiber_length = 0.0",
            ),
            (
                "poissons_ratio_half",
                "poissons_ratio = 0.45",
                "poissons_ratio = 0.5",
            ),
            (
                "zero_elastic_modulus",
                "elastic_modulus = 5000000.0",
                "elastic_modulus = 0.0",
            ),
            (
                "negative_thickness",
                "thickness = 0.003",
                "thickness = -0.003",
            ),
            (
                "min_thickness_above_max",
                "min_thickness = 0.001",
                "min_thickness = 0.02",
            ),
            (
                "nan_max_thickness",
                "max_thickness = 0.01",
                "max_thickness = nan",
            ),
            (
                "min_proximity_above_max",
                "min_proximity = 0.0",
                "min_proximity = 0.05",
            ),
            (
                "negative_spring_viscosity",
                "viscosity = 0.1",
                "viscosity = -0.1",
            ),
            (
                "negative_wrap_dimension",
                "dimensions = [0.06218437929280677",
                "dimensions = [-0.06218437929280677",
            ),
            (
                "coordinate_range_inverted",
                "range = [-0.174532925199433, 2.79252680319093]",
                "range = [2.79252680319093, -0.174532925199433]",
            ),
            (
                "nan_in_a_mass_center",
                "mass_center = [-0.10678971290091625",
                "mass_center = [nan",
            ),
            (
                "inf_in_a_marker_location",
                "location = [",
                "location = [inf, ",
            ),
            (
                "zero_gravity",
                "gravity = [0.0, -9.80665, 0.0]",
                "gravity = [0.0, 0.0, 0.0]",
            ),
            (
                "duplicated_body_name",
                "name = \"femur_r\"",
                "name = \"pelvis\"",
            ),
            (
                "joint_on_an_unknown_body",
                "body = \"pelvis\"",
                "body = \"pelvic\"",
            ),
            (
                "wrong_value_type",
                "mass = 6.841477871443622",
                "mass = \"heavy\"",
            ),
        ],
    );
    v.extend([
        d("truncated", |f| {
            let t = f.text(M);
            f.write(M, &t[..t.len() / 2])
        }),
        d("empty_file", |f| f.write(M, "")),
    ]);
    v
}

const STL: &str = "lenhart2015-R-patella-cartilage.stl";

fn stl_damages() -> Vec<Damage> {
    let count = |k: f64| {
        move |f: &mut Folder| {
            let mut b = f.read(STL);
            let n = u32::from_le_bytes([b[80], b[81], b[82], b[83]]);
            b[80..84].copy_from_slice(&((n as f64 * k) as u32).to_le_bytes());
            f.write(STL, b)
        }
    };
    let vertex = |v: f32| {
        move |f: &mut Folder| {
            let mut b = f.read(STL);
            let o = 84 + 50 * 100 + 12 + 4;
            b[o..o + 4].copy_from_slice(&v.to_le_bytes());
            f.write(STL, b)
        }
    };
    vec![
        d("header_claims_half_its_triangles", count(0.5)),
        d("header_claims_twice_its_triangles", count(2.0)),
        d("header_claims_no_triangle", count(0.0)),
        d("truncated_mid_triangle", |f| {
            let b = f.read(STL);
            f.write(STL, &b[..b.len() - 25])
        }),
        d("truncated_to_the_header", |f| {
            let b = f.read(STL);
            f.write(STL, &b[..84])
        }),
        d("nan_vertex", vertex(f32::NAN)),
        d("inf_vertex", vertex(f32::INFINITY)),
        d("empty_file", |f| f.write(STL, "")),
        d("fifty_bytes", |f| f.write(STL, [7u8; 50])),
        d("ascii_partial_triangle", |f| {
            f.write(STL, "solid x\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\nendloop\nendfacet\nendsolid x\n")
        }),
        d("ascii_bad_number", |f| {
            f.write(STL, "solid x\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\nvertex 0 l 0\nendloop\nendfacet\nendsolid x\n")
        }),
        d("binary_data_behind_a_solid_header", |f| {
            let mut b = f.read(STL);
            b[..5].copy_from_slice(b"solid");
            b.truncate(b.len() - 50);
            f.write(STL, b)
        }),
        d("file_missing", |f| f.remove(STL)),
    ]
}

const OSIM: &str = "lenhart2015.osim";

fn osim_damages() -> Vec<Damage> {
    let mut v = substitutions(
        OSIM,
        &[
            (
                "nan_mass",
                "<mass>6.8414778714436224</mass>",
                "<mass>NaN</mass>",
            ),
            (
                "negative_mass",
                "<mass>8.2746970495258143</mass>",
                "<mass>-8.27</mass>",
            ),
            (
                "inf_max_isometric_force",
                "<max_isometric_force>303.69999999999999<",
                "<max_isometric_force>inf<",
            ),
            (
                "negative_max_isometric_force",
                "<max_isometric_force>303.69999999999999<",
                "<max_isometric_force>-303.7<",
            ),
            (
                "nan_mass_center",
                "<mass_center>0 -0.1500352601468932 0<",
                "<mass_center>0 nan 0<",
            ),
            (
                "nan_inertia",
                "<inertia>0.12023256811614236 ",
                "<inertia>nan ",
            ),
            (
                "negative_inertia",
                "<inertia>0.12023256811614236 ",
                "<inertia>-0.12 ",
            ),
            (
                "negative_ligament_stiffness",
                "<linear_stiffness>500<",
                "<linear_stiffness>-500<",
            ),
            (
                "inf_ligament_slack_length",
                "<slack_length>0.030749999999185186<",
                "<slack_length>inf<",
            ),
            (
                "negative_optimal_fiber_length",
                "<optimal_fiber_length>0.10463770501577838<",
                "<optimal_fiber_length>-0.1<",
            ),
            (
                "pennation_beyond_ninety_degrees",
                "<pennation_angle_at_optimal>0.106465084372<",
                "<pennation_angle_at_optimal>2.0<",
            ),
            (
                "zero_tendon_slack_length",
                "<tendon_slack_length>0.036536929006479354<",
                "<tendon_slack_length>0<",
            ),
            (
                "negative_elastic_modulus",
                "<elastic_modulus>5000000<",
                "<elastic_modulus>-5000000<",
            ),
            (
                "poissons_ratio_above_half",
                "<poissons_ratio>0.45000000000000001<",
                "<poissons_ratio>0.7<",
            ),
            (
                "coordinate_range_inverted",
                "<range>-4.7123889803849996 4.7123889803849996</range>",
                "<range>4.71 -4.71</range>",
            ),
            (
                "nan_default_value",
                "<default_value>0</default_value>",
                "<default_value>nan</default_value>",
            ),
            (
                "zero_gravity",
                "<gravity>0 -9.8066499999999994 0</gravity>",
                "<gravity>0 0 0</gravity>",
            ),
            (
                "nan_gravity",
                "<gravity>0 -9.8066499999999994 0</gravity>",
                "<gravity>0 nan 0</gravity>",
            ),
            (
                "parent_frame_unknown",
                "<socket_parent_frame>/ground</socket_parent_frame>",
                "<socket_parent_frame>/grund</socket_parent_frame>",
            ),
            (
                "duplicated_body_name",
                "<Body name=\"femur_r\">",
                "<Body name=\"pelvis\">",
            ),
        ],
    );
    v.extend([
        d("contact_mesh_file_missing", |f| {
            // The second mention: the contact mesh (the first is a display geometry).
            f.replace_nth(
                OSIM,
                "<mesh_file>lenhart2015-R-patella-cartilage.stl<",
                "<mesh_file>lenhart2015-R-patela-cartilage.stl<",
                1,
            )
        }),
        d("truncated_xml", |f| {
            let t = f.read(OSIM);
            f.write(OSIM, &t[..t.len() / 3])
        }),
        d("not_xml", |f| f.write(OSIM, "Body pelvis 6.84 kg\n")),
        d("empty_file", |f| f.write(OSIM, "")),
    ]);
    v
}
