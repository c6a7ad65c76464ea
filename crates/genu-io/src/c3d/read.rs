use std::path::Path;

use nalgebra::Matrix6;

use super::params::{ParamValue, Parameter, Parameters};
use super::C3dTrial;
use crate::{AnalogData, ForcePlate, IoError, MarkerData, PlateGeometry, Vec3};

/// Byte order and float encoding, from the processor-type byte of the parameter section.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) enum Processor {
    Intel,
    Dec,
    Mips,
}

impl Processor {
    fn u16(self, b: [u8; 2]) -> u16 {
        match self {
            Processor::Mips => u16::from_be_bytes(b),
            _ => u16::from_le_bytes(b),
        }
    }
    fn i16(self, b: [u8; 2]) -> i16 {
        self.u16(b) as i16
    }
    fn f32(self, b: [u8; 4]) -> f32 {
        match self {
            Processor::Intel => f32::from_le_bytes(b),
            Processor::Mips => f32::from_be_bytes(b),
            // DEC F-float: words swapped against IEEE little-endian, exponent bias 2 higher.
            Processor::Dec => f32::from_le_bytes([b[2], b[3], b[0], b[1]]) / 4.0,
        }
    }
}

/// Read a C3D file: markers in metres, analog channels scaled, force plates of
/// types 2 and 4 turned into ground reaction force, centre of pressure and free
/// moment in the lab frame.
pub fn read_c3d(path: impl AsRef<Path>) -> Result<C3dTrial, IoError> {
    let path = path.as_ref();
    let bytes = std::fs::read(path).map_err(|e| IoError::io(path, e))?;
    read_c3d_bytes(&bytes, path)
}

/// [`read_c3d`] on bytes already in memory; `path` only names the source in errors.
pub fn read_c3d_bytes(bytes: &[u8], path: &Path) -> Result<C3dTrial, IoError> {
    let err = |loc: &str, msg: String| IoError::format(path, loc, msg);
    if bytes.len() < 512 {
        return Err(err(
            "header",
            format!(
                "file has {} bytes, a C3D header alone needs 512",
                bytes.len()
            ),
        ));
    }
    if bytes[1] != 0x50 {
        return Err(err(
            "header",
            format!("byte 2 is 0x{:02x}, a C3D file has 0x50 there", bytes[1]),
        ));
    }
    let param_block = bytes[0] as usize;
    if param_block == 0 {
        return Err(err("header", "parameter section block number is 0".into()));
    }
    let pstart = (param_block - 1) * 512;
    if bytes.len() < pstart + 4 {
        return Err(err(
            "parameter section",
            format!(
                "starts at byte {pstart} beyond the end of the file ({} bytes)",
                bytes.len()
            ),
        ));
    }
    let proc = match bytes[pstart + 3] {
        84 => Processor::Intel,
        85 => Processor::Dec,
        86 => Processor::Mips,
        other => {
            return Err(err(
                "parameter section",
                format!("unknown processor type {other} (84 Intel, 85 DEC, 86 MIPS)"),
            ))
        }
    };
    let n_blocks = bytes[pstart + 2] as usize;
    let params = parse_parameters(bytes, pstart, n_blocks, proc, path)?;

    let w = |i: usize| proc.u16([bytes[2 * i], bytes[2 * i + 1]]);
    let hdr_points = w(1) as usize;
    let hdr_analog_per_frame = w(2) as usize;
    let hdr_first = w(3) as usize;
    let hdr_last = w(4) as usize;
    let hdr_scale = proc.f32([bytes[12], bytes[13], bytes[14], bytes[15]]) as f64;
    let hdr_data_start = w(8) as usize;
    let hdr_rate = proc.f32([bytes[20], bytes[21], bytes[22], bytes[23]]) as f64;

    let n_points = params
        .first_unsigned("POINT", "USED")
        .map_or(hdr_points, |v| v as usize);
    let rate = params
        .first_number("POINT", "RATE")
        .filter(|r| *r > 0.0)
        .unwrap_or(hdr_rate);
    if !(rate > 0.0 && rate.is_finite()) {
        return Err(err(
            "parameter POINT:RATE",
            format!("frame rate {rate} is not positive"),
        ));
    }
    let scale = params.first_number("POINT", "SCALE").unwrap_or(hdr_scale);
    let is_float = scale < 0.0;
    let data_start = params
        .first_unsigned("POINT", "DATA_START")
        .map_or(hdr_data_start, |v| v as usize);
    if data_start == 0 {
        return Err(err(
            "parameter POINT:DATA_START",
            "data start block is 0".into(),
        ));
    }
    let mut n_frames = (hdr_last + 1).saturating_sub(hdr_first.max(1));
    for name in ["FRAMES", "LONG_FRAMES"] {
        if let Some(f) = params.first_unsigned("POINT", name) {
            if f as usize > n_frames {
                n_frames = f as usize;
            }
        }
    }
    // Files longer than 65535 frames carry the true range in TRIAL (two words, low first).
    let trial_range = |name: &str| {
        let v = params.get("TRIAL", name)?.unsigned();
        (v.len() >= 2).then(|| v[0] as usize + 65536 * v[1] as usize)
    };
    if let (Some(s), Some(e)) = (
        trial_range("ACTUAL_START_FIELD"),
        trial_range("ACTUAL_END_FIELD"),
    ) {
        if e >= s && e + 1 - s > n_frames {
            n_frames = e + 1 - s;
        }
    }
    let first_frame = hdr_first.max(1);

    let unit_factor = |u: &str| -> Option<f64> {
        match u.trim().to_ascii_lowercase().as_str() {
            "mm" => Some(1e-3),
            "cm" => Some(1e-2),
            "m" => Some(1.0),
            "dm" => Some(0.1),
            "in" | "inch" | "inches" => Some(0.0254),
            _ => None,
        }
    };
    // A missing or empty POINT:UNITS is taken as mm, the unit of nearly every lab file.
    let point_units = params
        .first_string("POINT", "UNITS")
        .unwrap_or_else(|| "mm".into());
    let to_m = unit_factor(&point_units).ok_or_else(|| {
        err(
            "parameter POINT:UNITS",
            format!("unknown length unit '{point_units}' (mm, cm, m, in)"),
        )
    })?;

    let mut names = params.labels("POINT", "LABELS");
    names.truncate(n_points);
    while names.len() < n_points {
        names.push(format!("unlabelled{}", names.len() + 1));
    }
    // Blank labels (unlabelled trajectories) are named by their place, so
    // that only labels a person gave twice are refused.
    for (i, n) in names.iter_mut().enumerate() {
        if n.is_empty() {
            *n = format!("unlabelled{}", i + 1);
        }
    }
    crate::check::unique_labels(path, "parameter POINT:LABELS", &names)?;

    // Analog layout.
    let n_analog = params
        .first_unsigned("ANALOG", "USED")
        .map_or(0, |v| v as usize);
    let analog_rate = params.first_number("ANALOG", "RATE").unwrap_or(0.0);
    let spf = if n_analog == 0 {
        0
    } else if hdr_analog_per_frame > 0 && hdr_analog_per_frame % n_analog == 0 {
        hdr_analog_per_frame / n_analog
    } else if analog_rate > 0.0 {
        (analog_rate / rate).round() as usize
    } else {
        return Err(err(
            "parameter ANALOG:RATE",
            format!("{n_analog} analog channels but no analog rate"),
        ));
    };
    if analog_rate > 0.0 && spf > 0 {
        let implied = rate * spf as f64;
        if (analog_rate - implied).abs() > crate::check::RATE_TOLERANCE * analog_rate {
            return Err(err(
                "parameter ANALOG:RATE",
                format!("{analog_rate} Hz, but POINT:RATE {rate} Hz with {spf} analog samples per frame means {implied} Hz"),
            ));
        }
    }
    let analog_rate = if analog_rate > 0.0 {
        analog_rate
    } else {
        rate * spf as f64
    };

    let word = if is_float { 4 } else { 2 };
    let frame_bytes = (4 * n_points + spf * n_analog) * word;
    let dstart = (data_start - 1) * 512;
    if frame_bytes > 0 {
        let needed = dstart + n_frames * frame_bytes;
        if bytes.len() < needed {
            let complete = bytes.len().saturating_sub(dstart) / frame_bytes;
            return Err(err(
                &format!("frame {}", first_frame + complete),
                format!(
                    "file truncated: {n_frames} frames of {frame_bytes} bytes from byte {dstart} need {needed} bytes, the file has {} ({complete} complete frames)",
                    bytes.len()
                ),
            ));
        }
    }
    if frame_bytes == 0 && n_frames > 1 << 24 {
        return Err(err(
            "header",
            format!("{n_frames} frames without any point or analog data"),
        ));
    }
    let rd = |off: usize| -> f64 {
        if is_float {
            proc.f32([bytes[off], bytes[off + 1], bytes[off + 2], bytes[off + 3]]) as f64
        } else {
            proc.i16([bytes[off], bytes[off + 1]]) as f64
        }
    };

    let analog_unsigned = params
        .first_string("ANALOG", "FORMAT")
        .is_some_and(|f| f.eq_ignore_ascii_case("UNSIGNED"));
    let gen_scale = params.first_number("ANALOG", "GEN_SCALE").unwrap_or(1.0);
    let scales = params.numbers("ANALOG", "SCALE");
    let offsets: Vec<f64> = match params.get("ANALOG", "OFFSET") {
        Some(p) if analog_unsigned => p.unsigned().iter().map(|&v| v as f64).collect(),
        Some(p) => p.numbers(),
        None => Vec::new(),
    };

    let abs_scale = if scale == 0.0 { 1.0 } else { scale.abs() };
    let t0 = (first_frame - 1) as f64 / rate;
    let mut markers = MarkerData {
        names,
        rate,
        times: (0..n_frames).map(|f| t0 + f as f64 / rate).collect(),
        frames: Vec::with_capacity(n_frames),
    };
    let mut samples = vec![Vec::with_capacity(n_frames * spf); n_analog];
    for f in 0..n_frames {
        let base = dstart + f * frame_bytes;
        let mut frame = Vec::with_capacity(n_points);
        for m in 0..n_points {
            let o = base + 4 * m * word;
            let (x, y, z) = (rd(o), rd(o + word), rd(o + 2 * word));
            // The fourth word: camera mask (high byte) and residual (low byte); negative = invalid.
            let res = if is_float {
                rd(o + 3 * word)
            } else {
                proc.i16([bytes[o + 6], bytes[o + 7]]) as f64
            };
            let k = if is_float { 1.0 } else { abs_scale };
            let p = Vec3::new(x * k, y * k, z * k) * to_m;
            frame.push((res >= 0.0 && p.iter().all(|v| v.is_finite())).then_some(p));
        }
        markers.frames.push(frame);
        let abase = base + 4 * n_points * word;
        for s in 0..spf {
            for (c, ch) in samples.iter_mut().enumerate() {
                let o = abase + (s * n_analog + c) * word;
                let raw = if !is_float && analog_unsigned {
                    proc.u16([bytes[o], bytes[o + 1]]) as f64
                } else {
                    rd(o)
                };
                let sc = scales.get(c).copied().unwrap_or(1.0);
                let off = offsets.get(c).copied().unwrap_or(0.0);
                ch.push((raw - off) * sc * gen_scale);
            }
        }
    }
    let mut anames = params.labels("ANALOG", "LABELS");
    anames.truncate(n_analog);
    while anames.len() < n_analog {
        anames.push(format!("channel{}", anames.len() + 1));
    }
    let mut aunits = params.labels("ANALOG", "UNITS");
    aunits.resize(n_analog, String::new());
    let analog = AnalogData {
        names: anames,
        units: aunits,
        rate: analog_rate,
        samples,
    };

    crate::check::marker_magnitudes(path, &markers, "parameter POINT:UNITS", &point_units)?;
    let mut plates = Vec::new();
    let mut forces = Vec::new();
    let mut plate_errors = Vec::new();
    for (i, g) in plate_geometry(&params, to_m, n_analog, path) {
        match g {
            Ok(g) => {
                let plate = plate_reaction(&g, &analog, to_m, t0, &format!("FP{}", i + 1));
                crate::check::ground_reaction(path, &plate, |s| {
                    format!(
                        "analog sample {} (frame {})",
                        s + 1,
                        first_frame + s / spf.max(1)
                    )
                })?;
                forces.push(plate);
                plates.push(g);
            }
            Err(e) => plate_errors.push(e.to_string()),
        }
    }
    Ok(C3dTrial {
        markers,
        analog,
        plates,
        forces,
        plate_errors,
        parameters: params,
    })
}

fn parse_parameters(
    bytes: &[u8],
    pstart: usize,
    n_blocks: usize,
    proc: Processor,
    path: &Path,
) -> Result<Parameters, IoError> {
    // Trust the block count only as far as the file goes; some writers leave it 0 or wrong.
    let declared_end = pstart + n_blocks.max(1) * 512;
    let end = if n_blocks == 0 {
        bytes.len()
    } else {
        declared_end.min(bytes.len())
    };
    let mut groups: Vec<(i8, String)> = Vec::new();
    let mut raw: Vec<(i8, String, Parameter)> = Vec::new();
    let mut p = pstart + 4;
    let trunc = |what: &str, at: usize| {
        IoError::format(
            path,
            "parameter section",
            format!("record {what} at byte {at} runs past the end of the section ({end})"),
        )
    };
    loop {
        if p + 2 > end {
            break;
        }
        let nlen = (bytes[p] as i8).unsigned_abs() as usize;
        if nlen == 0 {
            break;
        }
        let id = bytes[p + 1] as i8;
        if p + 2 + nlen + 2 > end {
            return Err(trunc("name", p));
        }
        let name = String::from_utf8_lossy(&bytes[p + 2..p + 2 + nlen])
            .trim()
            .to_ascii_uppercase();
        let q0 = p + 2 + nlen;
        let next = proc.i16([bytes[q0], bytes[q0 + 1]]);
        let mut q = q0 + 2;
        let desc = |q: usize| -> Result<String, IoError> {
            if q >= end {
                return Ok(String::new());
            }
            let l = bytes[q] as usize;
            if q + 1 + l > end {
                return Err(trunc(&format!("'{name}' description"), q));
            }
            Ok(String::from_utf8_lossy(&bytes[q + 1..q + 1 + l])
                .trim()
                .to_string())
        };
        if id < 0 {
            groups.push((-id, name.clone()));
        } else if id > 0 {
            if q + 2 > end {
                return Err(trunc(&format!("'{name}' type"), q));
            }
            let dtype = bytes[q] as i8;
            let ndims = bytes[q + 1] as usize;
            q += 2;
            if q + ndims > end {
                return Err(trunc(&format!("'{name}' dimensions"), q));
            }
            let dims: Vec<usize> = bytes[q..q + ndims].iter().map(|&d| d as usize).collect();
            q += ndims;
            let count: usize = dims.iter().product();
            let size = dtype.unsigned_abs() as usize;
            if ![1, 2, 4].contains(&size) {
                return Err(IoError::format(
                    path,
                    format!("parameter '{name}'"),
                    format!("unknown data type {dtype}"),
                ));
            }
            let nbytes = count * size;
            if q + nbytes > end {
                return Err(trunc(&format!("'{name}' data"), q));
            }
            let d = &bytes[q..q + nbytes];
            let value = match dtype {
                -1 => ParamValue::Char(d.to_vec()),
                1 => ParamValue::Byte(d.to_vec()),
                2 => ParamValue::Int(d.chunks(2).map(|c| proc.i16([c[0], c[1]])).collect()),
                _ => ParamValue::Float(
                    d.chunks(4)
                        .map(|c| proc.f32([c[0], c[1], c[2], c[3]]))
                        .collect(),
                ),
            };
            let description = desc(q + nbytes)?;
            raw.push((
                id,
                name,
                Parameter {
                    dims,
                    value,
                    description,
                },
            ));
        }
        if next == 0 {
            break;
        }
        let np = q0 as isize + next as isize;
        if np <= p as isize {
            return Err(IoError::format(
                path,
                "parameter section",
                format!("record at byte {p} points backwards (offset {next})"),
            ));
        }
        p = np as usize;
    }
    let mut out = Parameters::default();
    for (id, name, param) in raw {
        let group = groups
            .iter()
            .find(|(g, _)| *g == id)
            .map_or_else(|| format!("GROUP{id}"), |(_, n)| n.clone());
        out.map.insert((group, name), param);
    }
    Ok(out)
}

/// The plates of FORCE_PLATFORM, each either its geometry or why it cannot be
/// used (unsupported type, parameters too short): one bad plate does not stop
/// the markers or the other plates from being read.
fn plate_geometry(
    params: &Parameters,
    to_m: f64,
    n_analog: usize,
    path: &Path,
) -> Vec<(usize, Result<PlateGeometry, IoError>)> {
    let used = params.first_unsigned("FORCE_PLATFORM", "USED").unwrap_or(0) as usize;
    let err = |i: usize, name: &str, msg: String| {
        IoError::format(
            path,
            format!("parameter FORCE_PLATFORM:{name}, plate {}", i + 1),
            msg,
        )
    };
    let types = params.numbers("FORCE_PLATFORM", "TYPE");
    let corners = params.numbers("FORCE_PLATFORM", "CORNERS");
    let origins = params.numbers("FORCE_PLATFORM", "ORIGIN");
    let chan_p = params.get("FORCE_PLATFORM", "CHANNEL");
    let chans = chan_p.map(Parameter::numbers).unwrap_or_default();
    let chan_stride = chan_p
        .and_then(|p| p.dims.first().copied())
        .unwrap_or(6)
        .max(6);
    let cal_p = params.get("FORCE_PLATFORM", "CAL_MATRIX");
    let one = |i: usize| -> Result<PlateGeometry, IoError> {
        let t = *types.get(i).ok_or_else(|| {
            err(
                i,
                "TYPE",
                format!("{} values for {used} plates", types.len()),
            )
        })? as i64;
        if t != 2 && t != 4 {
            return Err(err(
                i,
                "TYPE",
                format!("plate type {t} is not supported (types 2 and 4 are)"),
            ));
        }
        let c = corners.get(12 * i..12 * i + 12).ok_or_else(|| {
            err(
                i,
                "CORNERS",
                format!(
                    "{} values, plate {} needs 12 from index {}",
                    corners.len(),
                    i + 1,
                    12 * i
                ),
            )
        })?;
        let corner = |k: usize| Vec3::new(c[3 * k], c[3 * k + 1], c[3 * k + 2]) * to_m;
        // A missing ORIGIN means a plate without thickness.
        let o = origins
            .get(3 * i..3 * i + 3)
            .map_or(Vec3::zeros(), |o| Vec3::new(o[0], o[1], o[2]) * to_m);
        let ch = chans
            .get(chan_stride * i..chan_stride * i + 6)
            .ok_or_else(|| {
                err(
                    i,
                    "CHANNEL",
                    format!(
                        "{} values, plate {} needs 6 from index {}",
                        chans.len(),
                        i + 1,
                        chan_stride * i
                    ),
                )
            })?;
        let mut channels = [0usize; 6];
        for (k, &v) in ch.iter().enumerate() {
            let v = v as i64;
            if v < 1 || v as usize > n_analog {
                return Err(err(
                    i,
                    "CHANNEL",
                    format!(
                        "channel number {v} for component {} is outside 1..={n_analog}",
                        ["Fx", "Fy", "Fz", "Mx", "My", "Mz"][k]
                    ),
                ));
            }
            channels[k] = v as usize - 1;
        }
        let cal_matrix = if t == 4 {
            let p = cal_p
                .ok_or_else(|| err(i, "CAL_MATRIX", "missing; a type-4 plate needs it".into()))?;
            let v = p.numbers();
            if v.is_empty() {
                // Motion Analysis writes an empty CAL_MATRIX for calibrated channels.
                Some(Matrix6::identity())
            } else {
                let skip =
                    p.dims.first().copied().unwrap_or(6) * p.dims.get(1).copied().unwrap_or(6);
                let m = v.get(skip * i..skip * i + 36).ok_or_else(|| {
                    err(
                        i,
                        "CAL_MATRIX",
                        format!(
                            "{} values, plate {} needs 36 from index {}",
                            v.len(),
                            i + 1,
                            skip * i
                        ),
                    )
                })?;
                // Stored first index fastest: element (row r, column c) at r + 6 c.
                Some(Matrix6::from_fn(|r, cc| m[r + 6 * cc]))
            }
        } else {
            None
        };
        let corners = [corner(0), corner(1), corner(2), corner(3)];
        let g = PlateGeometry {
            plate_type: t as u8,
            corners,
            origin: o,
            channels,
            cal_matrix,
        };
        let r = g.rotation();
        if !r.iter().all(|v| v.is_finite()) {
            return Err(err(i, "CORNERS", "corners do not span a plane".into()));
        }
        Ok(g)
    };
    (0..used).map(|i| (i, one(i))).collect()
}

/// Conversion factor to N m for a moment channel unit; `None` when unknown.
fn moment_factor(unit: &str) -> Option<f64> {
    let u: String = unit
        .chars()
        .filter(|c| !matches!(c, ' ' | '.' | '*' | '\u{b7}' | '-' | '_'))
        .collect::<String>()
        .to_ascii_lowercase();
    match u.as_str() {
        "nm" => Some(1.0),
        "nmm" => Some(1e-3),
        "ncm" => Some(1e-2),
        "knm" => Some(1e3),
        _ => None,
    }
}

fn force_factor(unit: &str) -> f64 {
    match unit.trim().to_ascii_lowercase().as_str() {
        "kn" => 1e3,
        _ => 1.0,
    }
}

/// Ground reaction on the subject from one plate's six channels.
pub(crate) fn plate_reaction(
    g: &PlateGeometry,
    analog: &AnalogData,
    to_m: f64,
    t0: f64,
    name: &str,
) -> ForcePlate {
    let rot = g.rotation();
    let centre = g.centre();
    let s_from_o = g.surface_from_sensor();
    let ff: Vec<f64> = g.channels[..3]
        .iter()
        .map(|&c| force_factor(&analog.units[c]))
        .collect();
    // Without a recognised unit a moment channel is taken as N times the point unit (as ezc3d does).
    let mf: Vec<f64> = g.channels[3..]
        .iter()
        .map(|&c| moment_factor(&analog.units[c]).unwrap_or(to_m))
        .collect();
    let n = analog.n_samples();
    let mut plate = ForcePlate {
        name: name.to_string(),
        rate: analog.rate,
        times: (0..n).map(|s| t0 + s as f64 / analog.rate).collect(),
        force: Vec::with_capacity(n),
        cop: Vec::with_capacity(n),
        free_moment: Vec::with_capacity(n),
        up: -rot.column(2).into_owned(),
        centre,
        geometry: Some(g.clone()),
    };
    let mut last_cop: Option<Vec3> = None;
    let mut pending = 0usize;
    for s in 0..n {
        let mut raw = nalgebra::Vector6::from_fn(|k, _| analog.samples[g.channels[k]][s]);
        if let Some(cal) = &g.cal_matrix {
            raw = cal * raw;
        }
        let f = Vec3::new(raw[0] * ff[0], raw[1] * ff[1], raw[2] * ff[2]);
        let m0 = Vec3::new(raw[3] * mf[0], raw[4] * mf[1], raw[5] * mf[2]);
        // Moment about the surface centre, then the point on the surface where it has no horizontal part.
        let ms = m0 + f.cross(&s_from_o);
        let (cop_local, t_local) = if f.z.abs() > 1e-9 {
            let c = Vec3::new(-ms.y / f.z, ms.x / f.z, 0.0);
            (Some(c), ms + f.cross(&c))
        } else {
            (None, Vec3::new(0.0, 0.0, ms.z))
        };
        // Reaction on the subject: minus the load measured by the plate.
        plate.force.push(-(rot * f));
        plate.free_moment.push(-(rot * t_local));
        match cop_local {
            Some(c) => {
                let cop = rot * c + centre;
                // Unloaded samples before the first loaded one take its COP.
                for k in s - pending..s {
                    plate.cop[k] = cop;
                }
                pending = 0;
                last_cop = Some(cop);
                plate.cop.push(cop);
            }
            None => {
                if last_cop.is_none() {
                    pending += 1;
                }
                plate.cop.push(last_cop.unwrap_or(centre));
            }
        }
    }
    plate
}
