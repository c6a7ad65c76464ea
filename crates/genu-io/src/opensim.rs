//! OpenSim files: TRC marker trajectories, MOT/STO tables and ExternalLoads XML,
//! read with the tolerance real files need (tabs or spaces, `key=value` or
//! `key value` headers, version 1 or 2/3 headers, missing nRows, DataType and
//! OpenSimVersion lines) and written in the form the OpenSim GUI opens.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use crate::{ForcePlate, IoError, MarkerData, Vec3};

fn read_text(path: &Path) -> Result<String, IoError> {
    let bytes = std::fs::read(path).map_err(|e| IoError::io(path, e))?;
    Ok(String::from_utf8_lossy(&bytes).into_owned())
}

/// Split a data line: on tabs when it has any (empty fields kept, they mean
/// missing), else on runs of spaces.
fn fields(line: &str) -> Vec<&str> {
    if line.contains('\t') {
        line.split('\t').map(str::trim).collect()
    } else {
        line.split_whitespace().collect()
    }
}

fn parse_f64(s: &str) -> Option<f64> {
    let t = s.trim();
    match t.to_ascii_lowercase().as_str() {
        // The last two as Microsoft's C runtime prints NaN.
        "nan" | "-nan" | "1.#qnan" | "-1.#ind" | "nan(ind)" | "-nan(ind)" => Some(f64::NAN),
        _ => t.parse().ok(),
    }
}

fn length_factor(unit: &str) -> Option<f64> {
    match unit.trim().to_ascii_lowercase().as_str() {
        "mm" => Some(1e-3),
        "cm" => Some(1e-2),
        "m" => Some(1.0),
        _ => None,
    }
}

/// Read a TRC file. Empty fields, NaN and samples at exactly (0, 0, 0) become
/// missing markers (exporters write gaps as zeros, and a marker never recorded
/// sits at the origin in every frame); a row with fewer columns than the
/// header declares is an error naming the line, frame and marker.
pub fn read_trc(path: impl AsRef<Path>) -> Result<MarkerData, IoError> {
    let path = path.as_ref();
    let text = read_text(path)?;
    let lines: Vec<&str> = text.lines().collect();
    let err = |line: usize, msg: String| IoError::format(path, format!("line {line}"), msg);
    if lines.len() < 5 {
        return Err(err(lines.len(), "a TRC needs 5 header lines".into()));
    }
    if !lines[0].starts_with("PathFileType") {
        return Err(err(1, "does not start with PathFileType".into()));
    }
    let keys = fields(lines[1]);
    let vals = fields(lines[2]);
    let get = |k: &str| {
        keys.iter()
            .position(|x| x.eq_ignore_ascii_case(k))
            .and_then(|i| vals.get(i))
            .map(|s| s.trim())
    };
    let rate = get("DataRate")
        .and_then(parse_f64)
        .filter(|r| *r > 0.0)
        .ok_or_else(|| err(3, "no positive DataRate".into()))?;
    let units = get("Units").unwrap_or("mm");
    let to_m = length_factor(units)
        .ok_or_else(|| err(3, format!("unknown Units '{units}' (mm, cm, m)")))?;
    let names: Vec<String> = fields(lines[3])
        .iter()
        .skip(2)
        .filter(|s| !s.is_empty())
        .map(|s| s.to_string())
        .collect();
    if let Some(n) = get("NumMarkers").and_then(|s| s.parse::<usize>().ok()) {
        if n != names.len() {
            return Err(err(
                4,
                format!(
                    "NumMarkers is {n} but the name row has {} names",
                    names.len()
                ),
            ));
        }
    }
    crate::check::unique_labels(path, "line 4 (marker names)", &names)?;
    let nm = names.len();
    let axes = fields(lines[4])
        .into_iter()
        .filter(|s| !s.is_empty())
        .count();
    if axes != 3 * nm {
        return Err(err(
            5,
            format!("{axes} coordinate labels (X1 Y1 Z1 ...) for {nm} marker names"),
        ));
    }
    let want = 2 + 3 * nm;
    let mut times = Vec::new();
    let mut frames = Vec::new();
    let mut frame_lines = Vec::new();
    for (i, line) in lines.iter().enumerate().skip(5) {
        if line.trim().is_empty() {
            continue;
        }
        let lno = i + 1;
        let f = fields(line);
        let frame_no = f.first().copied().unwrap_or("?");
        if f.len() < want {
            let missing = f.len().saturating_sub(2);
            let (m, axis) = (missing / 3, ["X", "Y", "Z"][missing % 3]);
            let marker = names.get(m).map_or("?", |s| s.as_str());
            return Err(IoError::format(
                path,
                format!("line {lno}, frame {frame_no}"),
                format!("{} columns, {want} expected (Frame#, Time, 3 x {nm} markers): column {axis} of marker '{marker}' is missing", f.len()),
            ));
        }
        if let Some(extra) = f[want..].iter().find(|s| !s.is_empty()) {
            return Err(IoError::format(
                path,
                format!("line {lno}, frame {frame_no}"),
                format!("more columns than the {nm} markers declare (extra value '{extra}')"),
            ));
        }
        let t = parse_f64(f[1]).ok_or_else(|| {
            IoError::format(
                path,
                format!("line {lno}, frame {frame_no}"),
                format!("time '{}' is not a number", f[1]),
            )
        })?;
        let mut fr = Vec::with_capacity(nm);
        for (m, name) in names.iter().enumerate() {
            let mut v = [0.0; 3];
            let mut ok = true;
            for k in 0..3 {
                let s = f[2 + 3 * m + k];
                if s.is_empty() {
                    ok = false;
                    continue;
                }
                match parse_f64(s) {
                    Some(x) if x.is_finite() => v[k] = x * to_m,
                    Some(_) => ok = false,
                    None => {
                        return Err(IoError::format(
                            path,
                            format!("line {lno}, frame {frame_no}, marker '{name}'"),
                            format!("'{s}' is not a number"),
                        ))
                    }
                }
            }
            fr.push((ok && v != [0.0; 3]).then(|| Vec3::new(v[0], v[1], v[2])));
        }
        times.push(t);
        frames.push(fr);
        frame_lines.push(lno);
    }
    let row = |r: usize| format!("line {}, frame {}", frame_lines[r], r + 1);
    crate::check::times(path, &times, Some(("line 3, DataRate", rate)), row)?;
    let markers = MarkerData {
        names,
        rate,
        times,
        frames,
    };
    crate::check::marker_magnitudes(path, &markers, "line 3, Units", units)?;
    Ok(markers)
}

/// Write a TRC in millimetres (missing markers as empty fields, as motion-capture
/// exports and OpenSim do).
pub fn write_trc(path: impl AsRef<Path>, markers: &MarkerData) -> Result<(), IoError> {
    let path = path.as_ref();
    let file = path
        .file_name()
        .map_or_else(String::new, |s| s.to_string_lossy().into_owned());
    let nf = markers.n_frames();
    let nm = markers.n_markers();
    let mut s = String::new();
    let r = markers.rate;
    let _ = writeln!(s, "PathFileType\t4\t(X/Y/Z)\t{file}");
    s.push_str("DataRate\tCameraRate\tNumFrames\tNumMarkers\tUnits\tOrigDataRate\tOrigDataStartFrame\tOrigNumFrames\n");
    let _ = writeln!(s, "{r}\t{r}\t{nf}\t{nm}\tmm\t{r}\t1\t{nf}");
    s.push_str("Frame#\tTime");
    for n in &markers.names {
        let _ = write!(s, "\t{n}\t\t");
    }
    s.push_str("\n\t");
    for m in 1..=nm {
        let _ = write!(s, "\tX{m}\tY{m}\tZ{m}");
    }
    s.push_str("\n\n");
    for (f, fr) in markers.frames.iter().enumerate() {
        let t = markers.times.get(f).copied().unwrap_or(f as f64 / r);
        let _ = write!(s, "{}\t{:?}", f + 1, t);
        for p in fr {
            match p {
                Some(p) => {
                    let _ = write!(s, "\t{:?}\t{:?}\t{:?}", p.x * 1e3, p.y * 1e3, p.z * 1e3);
                }
                None => s.push_str("\t\t\t"),
            }
        }
        s.push('\n');
    }
    std::fs::write(path, s).map_err(|e| IoError::io(path, e))
}

/// A MOT or STO table: a time column and named data columns.
#[derive(Clone, Debug, PartialEq)]
pub struct Table {
    /// The first header line when it is a name (not `key=value`).
    pub name: String,
    /// Header entries other than the ones given their own fields, in order.
    pub header: Vec<(String, String)>,
    /// `inDegrees` when the header gives it: angles in the file are in degrees.
    pub in_degrees: Option<bool>,
    /// Column labels after the time column.
    pub labels: Vec<String>,
    /// Time of each row (s).
    pub time: Vec<f64>,
    /// `rows[r][c]` for label `c`.
    pub rows: Vec<Vec<f64>>,
}

impl Table {
    /// An empty table named `name` with the given column labels.
    pub fn new(name: &str, labels: Vec<String>, in_degrees: Option<bool>) -> Self {
        Table {
            name: name.to_string(),
            header: Vec::new(),
            in_degrees,
            labels,
            time: Vec::new(),
            rows: Vec::new(),
        }
    }
    /// Index of a column by its exact label.
    pub fn index(&self, label: &str) -> Option<usize> {
        self.labels.iter().position(|l| l == label)
    }
    /// One column by label.
    pub fn column(&self, label: &str) -> Option<Vec<f64>> {
        let i = self.index(label)?;
        Some(self.rows.iter().map(|r| r[i]).collect())
    }
}

/// Read a MOT or STO file (any OpenSim header version).
pub fn read_sto(path: impl AsRef<Path>) -> Result<Table, IoError> {
    let path = path.as_ref();
    let text = read_text(path)?;
    let mut lines = text.lines().enumerate();
    let mut table = Table::new("", Vec::new(), None);
    let mut n_rows: Option<usize> = None;
    let mut n_cols: Option<usize> = None;
    let mut first = true;
    let mut found_end = false;
    for (_, line) in lines.by_ref() {
        let l = line.trim();
        if l.eq_ignore_ascii_case("endheader") {
            found_end = true;
            break;
        }
        let (k, v) = if let Some((k, v)) = l.split_once('=') {
            (k.trim(), v.trim())
        } else if let Some((k, v)) = l.split_once(char::is_whitespace) {
            (k.trim(), v.trim())
        } else {
            (l, "")
        };
        let key = k.to_ascii_lowercase();
        let known = [
            "nrows",
            "datarows",
            "ncolumns",
            "datacolumns",
            "indegrees",
            "version",
            "datatype",
            "opensimversion",
        ]
        .contains(&key.as_str());
        if first && !l.contains('=') && !known {
            // Version-1 files and the GUI's exports start with the table's name.
            table.name = l.to_string();
        } else {
            match key.as_str() {
                "nrows" | "datarows" => n_rows = v.parse().ok(),
                "ncolumns" | "datacolumns" => n_cols = v.parse().ok(),
                "indegrees" => {
                    table.in_degrees =
                        Some(v.eq_ignore_ascii_case("yes") || v.eq_ignore_ascii_case("true"))
                }
                _ if !l.is_empty() => table.header.push((k.to_string(), v.to_string())),
                _ => {}
            }
        }
        first = false;
    }
    if !found_end {
        return Err(IoError::format(path, "header", "no 'endheader' line"));
    }
    let (lab_line, labels) = loop {
        match lines.next() {
            Some((i, l)) if !l.trim().is_empty() => {
                break (
                    i + 1,
                    fields(l.trim_end())
                        .into_iter()
                        .filter(|s| !s.is_empty())
                        .map(str::to_string)
                        .collect::<Vec<_>>(),
                )
            }
            Some(_) => continue,
            None => return Err(IoError::format(path, "after endheader", "no column labels")),
        }
    };
    if !labels
        .first()
        .is_some_and(|l| l.eq_ignore_ascii_case("time"))
    {
        return Err(IoError::format(
            path,
            format!("line {lab_line}"),
            format!(
                "first column is '{}', expected 'time'",
                labels.first().map_or("", |s| s.as_str())
            ),
        ));
    }
    if let Some(nc) = n_cols {
        if nc != labels.len() {
            return Err(IoError::format(
                path,
                format!("line {lab_line}"),
                format!("nColumns is {nc} but {} labels are given", labels.len()),
            ));
        }
    }
    table.labels = labels[1..].to_vec();
    crate::check::unique_labels(path, &format!("line {lab_line} (column labels)"), &labels)?;
    let nc = labels.len();
    let mut row_lines = Vec::new();
    for (i, line) in lines {
        if line.trim().is_empty() {
            continue;
        }
        let f: Vec<&str> = line.split_whitespace().collect();
        if f.len() != nc {
            return Err(IoError::format(
                path,
                format!("line {}", i + 1),
                format!("{} values, {nc} columns expected", f.len()),
            ));
        }
        let mut row = Vec::with_capacity(nc);
        for (c, s) in f.iter().enumerate() {
            row.push(parse_f64(s).ok_or_else(|| {
                IoError::format(
                    path,
                    format!("line {}, column '{}'", i + 1, labels[c]),
                    format!("'{s}' is not a number"),
                )
            })?);
        }
        table.time.push(row[0]);
        table.rows.push(row[1..].to_vec());
        row_lines.push(i + 1);
    }
    crate::check::times(path, &table.time, None, |r| {
        format!("line {}, column 'time'", row_lines[r])
    })?;
    if let Some(nr) = n_rows {
        if table.rows.len() < nr {
            return Err(IoError::format(
                path,
                format!("line {}", text.lines().count()),
                format!(
                    "nRows is {nr} but only {} rows follow: file truncated",
                    table.rows.len()
                ),
            ));
        }
    }
    Ok(table)
}

/// Write a table as an OpenSim version-1 STO/MOT (the header the GUI and every
/// OpenSim 3 and 4 reader accept): name, version=1, nRows, nColumns, inDegrees, endheader.
pub fn write_sto(path: impl AsRef<Path>, table: &Table) -> Result<(), IoError> {
    let path = path.as_ref();
    for (r, row) in table.rows.iter().enumerate() {
        if row.len() != table.labels.len() {
            return Err(IoError::format(
                path,
                format!("row {}", r + 1),
                format!("{} values for {} labels", row.len(), table.labels.len()),
            ));
        }
    }
    if table.time.len() != table.rows.len() {
        return Err(IoError::format(
            path,
            "time",
            format!("{} times for {} rows", table.time.len(), table.rows.len()),
        ));
    }
    let mut s = String::new();
    let name = if table.name.is_empty() {
        path.file_stem()
            .map_or("table".into(), |s| s.to_string_lossy().into_owned())
    } else {
        table.name.clone()
    };
    let _ = writeln!(s, "{name}");
    s.push_str("version=1\n");
    let _ = writeln!(s, "nRows={}", table.rows.len());
    let _ = writeln!(s, "nColumns={}", table.labels.len() + 1);
    let _ = writeln!(
        s,
        "inDegrees={}",
        if table.in_degrees.unwrap_or(false) {
            "yes"
        } else {
            "no"
        }
    );
    for (k, v) in &table.header {
        if !k.eq_ignore_ascii_case("version")
            && !k.eq_ignore_ascii_case("datatype")
            && !k.eq_ignore_ascii_case("opensimversion")
        {
            let _ = writeln!(s, "{k}={v}");
        }
    }
    s.push_str("endheader\ntime");
    for l in &table.labels {
        let _ = write!(s, "\t{l}");
    }
    s.push('\n');
    for (t, row) in table.time.iter().zip(&table.rows) {
        // Shortest representation that reads back to the same f64.
        let _ = write!(s, "{t:?}");
        for v in row {
            let _ = write!(s, "\t{v:?}");
        }
        s.push('\n');
    }
    std::fs::write(path, s).map_err(|e| IoError::io(path, e))
}

/// One `<ExternalForce>` of an ExternalLoads file.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ExternalForce {
    /// Name of the force.
    pub name: String,
    /// Body the force acts on (e.g. "calcn_r").
    pub applied_to_body: String,
    /// Frame the force vector is expressed in (usually "ground").
    pub force_expressed_in_body: String,
    /// Frame the point of application is expressed in (usually "ground").
    pub point_expressed_in_body: String,
    /// Column prefix of the force (e.g. "ground_force_1_v" for _vx _vy _vz).
    pub force_identifier: String,
    /// Column prefix of the point of application (e.g. "ground_force_1_p" for _px _py _pz).
    pub point_identifier: String,
    /// Column prefix of the torque (e.g. "ground_torque_1_" for _x _y _z).
    pub torque_identifier: String,
    /// The force's own data source, if named (OpenSim's data_source_name).
    pub data_source_name: Option<String>,
}

/// An OpenSim ExternalLoads file.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ExternalLoads {
    /// The forces, in file order.
    pub forces: Vec<ExternalForce>,
    /// The data file as written in the XML (relative to the XML's folder unless absolute).
    pub datafile: Option<String>,
    /// OpenSim's external_loads_model_kinematics_file, as written (not read by genu).
    pub external_loads_model_kinematics_file: Option<String>,
    /// OpenSim's lowpass_cutoff_frequency_for_load_kinematics (Hz), as written.
    pub lowpass_cutoff_frequency_for_load_kinematics: Option<f64>,
}

/// Read an ExternalLoads XML.
pub fn read_external_loads(path: impl AsRef<Path>) -> Result<ExternalLoads, IoError> {
    use quick_xml::events::Event;
    let path = path.as_ref();
    let text = read_text(path)?;
    let mut reader = quick_xml::Reader::from_str(&text);
    let mut loads = ExternalLoads::default();
    let mut stack: Vec<String> = Vec::new();
    let mut current: Option<ExternalForce> = None;
    let mut buf = String::new();
    let xml_err = |reader: &quick_xml::Reader<&[u8]>, e: String| {
        IoError::format(path, format!("byte {}", reader.buffer_position()), e)
    };
    loop {
        let ev = reader
            .read_event()
            .map_err(|e| xml_err(&reader, e.to_string()))?;
        match ev {
            Event::Start(e) => {
                let name = e.name().as_ref().to_string();
                if name == "ExternalForce" {
                    let n = e
                        .try_get_attribute("name")
                        .map_err(|x| xml_err(&reader, x.to_string()))?
                        .map(|a| a.value.into_owned())
                        .unwrap_or_default();
                    current = Some(ExternalForce {
                        name: n,
                        force_expressed_in_body: "ground".into(),
                        point_expressed_in_body: "ground".into(),
                        ..Default::default()
                    });
                }
                stack.push(name);
                buf.clear();
            }
            Event::Empty(_) => {}
            Event::Text(t) => buf.push_str(&t),
            Event::GeneralRef(r) => match &*r {
                "amp" => buf.push('&'),
                "lt" => buf.push('<'),
                "gt" => buf.push('>'),
                "quot" => buf.push('"'),
                "apos" => buf.push('\''),
                _ => {}
            },
            Event::End(_) => {
                let name = stack.pop().unwrap_or_default();
                let v = buf.trim().to_string();
                let parent = stack.last().map_or("", |s| s.as_str());
                if let Some(f) = current.as_mut() {
                    if parent == "ExternalForce" {
                        match name.as_str() {
                            "applied_to_body" => f.applied_to_body = v.clone(),
                            "force_expressed_in_body" => f.force_expressed_in_body = v.clone(),
                            "point_expressed_in_body" => f.point_expressed_in_body = v.clone(),
                            "force_identifier" => f.force_identifier = v.clone(),
                            "point_identifier" => f.point_identifier = v.clone(),
                            "torque_identifier" => f.torque_identifier = v.clone(),
                            "data_source_name" => {
                                f.data_source_name = Some(v.clone()).filter(|s| !s.is_empty())
                            }
                            _ => {}
                        }
                    }
                }
                if name == "ExternalForce" {
                    if let Some(f) = current.take() {
                        loads.forces.push(f);
                    }
                } else if parent == "ExternalLoads" {
                    match name.as_str() {
                        "datafile" => loads.datafile = Some(v.clone()).filter(|s| !s.is_empty()),
                        "external_loads_model_kinematics_file" => {
                            loads.external_loads_model_kinematics_file =
                                Some(v.clone()).filter(|s| !s.is_empty())
                        }
                        "lowpass_cutoff_frequency_for_load_kinematics" => {
                            loads.lowpass_cutoff_frequency_for_load_kinematics = v.parse().ok()
                        }
                        _ => {}
                    }
                }
                buf.clear();
            }
            Event::Eof => break,
            _ => {}
        }
    }
    if loads.forces.is_empty() {
        return Err(IoError::format(
            path,
            "ExternalLoads",
            "no ExternalForce entries",
        ));
    }
    // A force listed twice acts twice: the load doubles.
    for (field, key) in [
        (
            "name",
            (|f: &ExternalForce| f.name.clone()) as fn(&ExternalForce) -> String,
        ),
        ("force_identifier", |f| f.force_identifier.clone()),
    ] {
        let keys: Vec<String> = loads.forces.iter().map(key).collect();
        crate::check::unique_labels(path, &format!("ExternalForce {field}"), &keys)?;
    }
    for f in &loads.forces {
        if f.force_identifier.is_empty() {
            return Err(IoError::format(
                path,
                format!("ExternalForce '{}'", f.name),
                "no force_identifier",
            ));
        }
    }
    Ok(loads)
}

/// Ground reactions from an ExternalLoads XML and its data file (resolved next to
/// the XML), one [`ForcePlate`] per ExternalForce, named by it. Points and
/// forces must be expressed in ground (the case for plate data); the vertical
/// is OpenSim's +Y. Returns the loads as read too, for the bodies.
pub fn read_external_loads_with_data(
    xml: impl AsRef<Path>,
) -> Result<(ExternalLoads, Vec<ForcePlate>), IoError> {
    read_loads_with_data(xml.as_ref(), false)
}

/// Loads of an ExternalLoads XML and its data file, as
/// [`read_external_loads_with_data`], where each force, its point and its
/// torque may also be expressed in the body the force is applied to (a hand
/// or a device on a segment, as OpenSim's ExternalForce allows: a
/// `force_expressed_in_body` and `point_expressed_in_body` naming the
/// `applied_to_body`). Such a load is no ground reaction: its "plate" holds
/// the time series in that body's frame (`up` and `centre` mean nothing).
/// A force and point in different frames, or in another body, are an error
/// naming the force.
pub fn read_applied_loads_with_data(
    xml: impl AsRef<Path>,
) -> Result<(ExternalLoads, Vec<ForcePlate>), IoError> {
    read_loads_with_data(xml.as_ref(), true)
}

/// The loads and their data; `in_body`: forces may be expressed in the body
/// they are applied to.
fn read_loads_with_data(
    xml: &Path,
    in_body: bool,
) -> Result<(ExternalLoads, Vec<ForcePlate>), IoError> {
    let loads = read_external_loads(xml)?;
    let file = loads
        .datafile
        .clone()
        .or_else(|| loads.forces.iter().find_map(|f| f.data_source_name.clone()));
    let file = file.ok_or_else(|| IoError::format(xml, "ExternalLoads", "no datafile"))?;
    let p = PathBuf::from(&file);
    let data_path = if p.is_absolute() {
        p
    } else {
        xml.parent().unwrap_or(Path::new("")).join(p)
    };
    let table = read_sto(&data_path)?;
    let plates = loads
        .forces
        .iter()
        .map(|f| load_from_table(&table, f, &data_path, in_body))
        .collect::<Result<Vec<_>, _>>()?;
    Ok((loads, plates))
}

/// One ExternalForce's columns of a GRF table as a [`ForcePlate`].
pub fn plate_from_table(
    table: &Table,
    f: &ExternalForce,
    path: &Path,
) -> Result<ForcePlate, IoError> {
    load_from_table(table, f, path, false)
}

/// [`plate_from_table`]; `in_body`: the force, point and torque may instead
/// all be expressed in the body the force is applied to.
fn load_from_table(
    table: &Table,
    f: &ExternalForce,
    path: &Path,
    in_body: bool,
) -> Result<ForcePlate, IoError> {
    let (fe, pe) = (&f.force_expressed_in_body, &f.point_expressed_in_body);
    let in_applied_body = in_body && fe == &f.applied_to_body && pe == &f.applied_to_body;
    if !(in_applied_body || (fe == "ground" && pe == "ground")) {
        let allowed = if in_body {
            format!(
                "both in ground or both in the body it is applied to ('{}')",
                f.applied_to_body
            )
        } else {
            "only ground is supported".to_string()
        };
        return Err(IoError::format(
            path,
            format!("ExternalForce '{}'", f.name),
            format!("force expressed in '{fe}', point in '{pe}'; {allowed}"),
        ));
    }
    let col3 = |prefix: &str, required: bool| -> Result<Option<[Vec<f64>; 3]>, IoError> {
        let mut out: [Vec<f64>; 3] = Default::default();
        for (k, ax) in ["x", "y", "z"].iter().enumerate() {
            match table.column(&format!("{prefix}{ax}")) {
                Some(c) => out[k] = c,
                None if required => {
                    return Err(IoError::format(
                        path,
                        format!("ExternalForce '{}'", f.name),
                        format!("column '{prefix}{ax}' not in the table"),
                    ))
                }
                None => return Ok(None),
            }
        }
        Ok(Some(out))
    };
    let zip = |c: &[Vec<f64>; 3]| -> Vec<Vec3> {
        (0..table.rows.len())
            .map(|r| Vec3::new(c[0][r], c[1][r], c[2][r]))
            .collect()
    };
    let force = zip(&col3(&f.force_identifier, true)?.unwrap_or_default());
    let n = force.len();
    // An identifier given is a promise: its columns must be there (a
    // misspelt one would silently put the force at the origin, without torque).
    let mut cop = match col3(&f.point_identifier, !f.point_identifier.is_empty())? {
        Some(c) => zip(&c),
        None => vec![Vec3::zeros(); n],
    };
    let free_moment = match col3(&f.torque_identifier, !f.torque_identifier.is_empty())? {
        Some(c) => zip(&c),
        None => vec![Vec3::zeros(); n],
    };
    let up = Vec3::new(0.0, 1.0, 0.0);
    // NaN COPs (some exporters write them while unloaded) are held like any unloaded sample.
    for c in cop.iter_mut() {
        if !c.iter().all(|v| v.is_finite()) {
            *c = Vec3::new(f64::NAN, f64::NAN, f64::NAN);
        }
    }
    let loaded: Vec<&Vec3> = cop
        .iter()
        .zip(&force)
        .filter(|(c, fo)| c.x.is_finite() && fo.dot(&up) > 1.0)
        .map(|(c, _)| c)
        .collect();
    let centre = if loaded.is_empty() {
        Vec3::zeros()
    } else {
        loaded.iter().copied().sum::<Vec3>() / loaded.len() as f64
    };
    let rate = crate::check::median_step(&table.time).map_or(0.0, |dt| 1.0 / dt);
    let mut plate = ForcePlate {
        name: f.name.clone(),
        rate,
        times: table.time.clone(),
        force,
        cop,
        free_moment,
        up,
        centre,
        geometry: None,
    };
    crate::check::ground_reaction(path, &plate, |r| {
        format!("row {} (time {} s)", r + 1, table.time[r])
    })?;
    if in_applied_body {
        // No ground reaction: its point is given, whatever the force's direction.
        if let Some(r) = plate
            .cop
            .iter()
            .position(|c| !c.iter().all(|v| v.is_finite()))
        {
            return Err(IoError::format(
                path,
                format!(
                    "ExternalForce '{}', row {} (time {} s)",
                    f.name,
                    r + 1,
                    table.time[r]
                ),
                "point is not finite",
            ));
        }
    } else {
        crate::signal::hold_nan_cop(&mut plate);
    }
    Ok(plate)
}

/// Ground reactions as an OpenSim GRF table (forces N, points m, torques N m):
/// columns `{prefix}{i}_v{x,y,z}`, `{prefix}{i}_p{x,y,z}` and
/// `{torque_prefix}{i}_{x,y,z}` for plate i = 1, 2, ... (OpenSim's
/// "ground_force_" / "ground_torque_" naming). All plates must share their times.
pub fn grf_table(
    plates: &[ForcePlate],
    force_prefix: &str,
    torque_prefix: &str,
) -> Result<Table, String> {
    let Some(first) = plates.first() else {
        return Err("no plates".into());
    };
    let n = first.n_samples();
    let mut labels = Vec::new();
    for i in 1..=plates.len() {
        for a in ["x", "y", "z"] {
            labels.push(format!("{force_prefix}{i}_v{a}"));
        }
        for a in ["x", "y", "z"] {
            labels.push(format!("{force_prefix}{i}_p{a}"));
        }
        for a in ["x", "y", "z"] {
            labels.push(format!("{torque_prefix}{i}_{a}"));
        }
    }
    let mut t = Table::new("GRF", labels, Some(false));
    for p in plates {
        if p.n_samples() != n || p.times != first.times {
            return Err(format!(
                "plate '{}' has other times than plate '{}'",
                p.name, first.name
            ));
        }
    }
    t.time = first.times.clone();
    for s in 0..n {
        let mut row = Vec::with_capacity(9 * plates.len());
        for p in plates {
            row.extend(p.force[s].iter());
            row.extend(p.cop[s].iter());
            row.extend(p.free_moment[s].iter());
        }
        t.rows.push(row);
    }
    Ok(t)
}

/// The ExternalLoads entries that go with [`grf_table`]: plate i applied to
/// `bodies[i]`, everything expressed in ground, data file `datafile`.
pub fn external_loads_for(
    bodies: &[&str],
    force_prefix: &str,
    torque_prefix: &str,
    datafile: &str,
) -> ExternalLoads {
    ExternalLoads {
        forces: bodies
            .iter()
            .enumerate()
            .map(|(k, b)| ExternalForce {
                name: format!("FP{}", k + 1),
                applied_to_body: b.to_string(),
                force_expressed_in_body: "ground".into(),
                point_expressed_in_body: "ground".into(),
                force_identifier: format!("{force_prefix}{}_v", k + 1),
                point_identifier: format!("{force_prefix}{}_p", k + 1),
                torque_identifier: format!("{torque_prefix}{}_", k + 1),
                data_source_name: None,
            })
            .collect(),
        datafile: Some(datafile.to_string()),
        external_loads_model_kinematics_file: None,
        lowpass_cutoff_frequency_for_load_kinematics: Some(-1.0),
    }
}

fn xml_escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// Write an ExternalLoads XML in OpenSim 4's layout.
pub fn write_external_loads(path: impl AsRef<Path>, loads: &ExternalLoads) -> Result<(), IoError> {
    let path = path.as_ref();
    let mut s = String::from("<?xml version=\"1.0\" encoding=\"UTF-8\" ?>\n<OpenSimDocument Version=\"40000\">\n\t<ExternalLoads>\n\t\t<objects>\n");
    for f in &loads.forces {
        let _ = writeln!(s, "\t\t\t<ExternalForce name=\"{}\">", xml_escape(&f.name));
        for (tag, v) in [
            ("applied_to_body", &f.applied_to_body),
            ("force_expressed_in_body", &f.force_expressed_in_body),
            ("point_expressed_in_body", &f.point_expressed_in_body),
            ("force_identifier", &f.force_identifier),
            ("point_identifier", &f.point_identifier),
            ("torque_identifier", &f.torque_identifier),
        ] {
            let _ = writeln!(s, "\t\t\t\t<{tag}>{}</{tag}>", xml_escape(v));
        }
        if let Some(d) = &f.data_source_name {
            let _ = writeln!(
                s,
                "\t\t\t\t<data_source_name>{}</data_source_name>",
                xml_escape(d)
            );
        }
        s.push_str("\t\t\t</ExternalForce>\n");
    }
    s.push_str("\t\t</objects>\n\t\t<groups />\n");
    let _ = writeln!(
        s,
        "\t\t<datafile>{}</datafile>",
        xml_escape(loads.datafile.as_deref().unwrap_or(""))
    );
    match &loads.external_loads_model_kinematics_file {
        Some(k) => {
            let _ = writeln!(s, "\t\t<external_loads_model_kinematics_file>{}</external_loads_model_kinematics_file>", xml_escape(k));
        }
        None => s.push_str("\t\t<external_loads_model_kinematics_file />\n"),
    }
    let _ = writeln!(s, "\t\t<lowpass_cutoff_frequency_for_load_kinematics>{}</lowpass_cutoff_frequency_for_load_kinematics>", loads.lowpass_cutoff_frequency_for_load_kinematics.unwrap_or(-1.0));
    s.push_str("\t</ExternalLoads>\n</OpenSimDocument>\n");
    std::fs::write(path, s).map_err(|e| IoError::io(path, e))
}
