use std::path::Path;

use crate::{AnalogData, IoError, MarkerData, PlateGeometry, Vec3};

enum Data {
    Chars(Vec<usize>, Vec<u8>),
    Ints(Vec<usize>, Vec<i16>),
    FloatsOwned(Vec<usize>, Vec<f32>),
}

fn strings(list: &[String]) -> Data {
    let len = list.iter().map(|s| s.len()).max().unwrap_or(0).max(1);
    let mut b = Vec::with_capacity(len * list.len());
    for s in list {
        let mut v = s.as_bytes().to_vec();
        v.resize(len, b' ');
        b.extend(v);
    }
    Data::Chars(vec![len, list.len()], b)
}

fn string(s: &str) -> Data {
    Data::Chars(vec![s.len()], s.as_bytes().to_vec())
}

struct Group {
    name: &'static str,
    params: Vec<(&'static str, Data)>,
}

fn push_record(out: &mut Vec<u8>, name: &str, id: i8, body: &[u8], last: bool) {
    out.push(name.len() as u8);
    out.push(id as u8);
    out.extend(name.as_bytes());
    let next: i16 = if last { 0 } else { (2 + body.len()) as i16 };
    out.extend(next.to_le_bytes());
    out.extend(body);
}

fn param_body(d: &Data, desc: &str) -> Vec<u8> {
    let mut b = Vec::new();
    let (t, dims, data): (i8, &Vec<usize>, Vec<u8>) = match d {
        Data::Chars(dims, v) => (-1, dims, v.clone()),
        Data::Ints(dims, v) => (2, dims, v.iter().flat_map(|x| x.to_le_bytes()).collect()),
        Data::FloatsOwned(dims, v) => (4, dims, v.iter().flat_map(|x| x.to_le_bytes()).collect()),
    };
    b.push(t as u8);
    b.push(dims.len() as u8);
    b.extend(dims.iter().map(|&d| d as u8));
    b.extend(data);
    b.push(desc.len() as u8);
    b.extend(desc.as_bytes());
    b
}

/// The six channel values of a type-2 plate (Fx Fy Fz in N, Mx My Mz in N mm
/// about the transducer origin, plate frame) that make the reader give back
/// the ground reaction `force` on the subject at `cop` with `free_moment`
/// (lab frame, N, m, N m). The synthetic lab uses it to write its plates.
/// Returns the channels and their units ("N", "Nmm").
pub fn plate_channels_from_reaction(
    g: &PlateGeometry,
    force: &[Vec3],
    cop: &[Vec3],
    free_moment: &[Vec3],
) -> ([Vec<f64>; 6], [&'static str; 6]) {
    let rot = g.rotation();
    let rt = rot.transpose();
    let centre = g.centre();
    let s_from_o = g.surface_from_sensor();
    let mut ch: [Vec<f64>; 6] = Default::default();
    for ((r, c), t) in force.iter().zip(cop).zip(free_moment) {
        let f = rt * -r;
        let mut cl = rt * (c - centre);
        cl.z = 0.0;
        let tl = rt * -t;
        let ms = cl.cross(&f) + tl;
        let m0 = ms - f.cross(&s_from_o);
        let mut raw = nalgebra::Vector6::new(f.x, f.y, f.z, m0.x * 1e3, m0.y * 1e3, m0.z * 1e3);
        if let Some(cal) = &g.cal_matrix {
            // The calibration acts on the stored channel values (N, N mm) as they are.
            if let Some(inv) = cal.try_inverse() {
                raw = inv * raw;
            }
        }
        for k in 0..6 {
            ch[k].push(raw[k]);
        }
    }
    (ch, ["N", "N", "N", "Nmm", "Nmm", "Nmm"])
}

/// Write a C3D (Intel, float data, POINT:UNITS "mm") with the markers, the
/// analog channels (their `rate` must be a whole multiple of the marker rate and
/// they must hold exactly that many samples per frame) and the plates' geometry
/// (FORCE_PLATFORM types 2 and 4; their channels index into `analog`).
pub fn write_c3d(
    path: impl AsRef<Path>,
    markers: &MarkerData,
    analog: Option<&AnalogData>,
    plates: &[PlateGeometry],
) -> Result<(), IoError> {
    let path = path.as_ref();
    let bytes = write_c3d_bytes(markers, analog, plates, path)?;
    std::fs::write(path, bytes).map_err(|e| IoError::io(path, e))
}

/// [`write_c3d`] into memory; `path` only names the target in errors.
pub fn write_c3d_bytes(
    markers: &MarkerData,
    analog: Option<&AnalogData>,
    plates: &[PlateGeometry],
    path: &Path,
) -> Result<Vec<u8>, IoError> {
    let err = |loc: &str, msg: String| IoError::format(path, loc, msg);
    let nf = markers.n_frames();
    let np = markers.n_markers();
    if nf > u32::MAX as usize {
        return Err(err("POINT:FRAMES", format!("{nf} frames is too many")));
    }
    // Labels of more than 255 markers or channels need LABELS2 continuation
    // parameters, which this writer does not produce.
    if np > 255 {
        return Err(err(
            "POINT:USED",
            format!("{np} markers; this writer stops at 255"),
        ));
    }
    if markers.rate.is_nan() || markers.rate <= 0.0 {
        return Err(err(
            "POINT:RATE",
            format!("marker rate {} is not positive", markers.rate),
        ));
    }
    for (f, fr) in markers.frames.iter().enumerate() {
        if fr.len() != np {
            return Err(err(
                &format!("frame {}", f + 1),
                format!("{} points for {np} marker names", fr.len()),
            ));
        }
    }
    let empty = AnalogData {
        names: vec![],
        units: vec![],
        rate: markers.rate,
        samples: vec![],
    };
    let analog = analog.unwrap_or(&empty);
    let na = analog.samples.len();
    if na > 255 {
        return Err(err(
            "ANALOG:USED",
            format!("{na} analog channels; this writer stops at 255"),
        ));
    }
    if analog.names.len() != na {
        return Err(err(
            "ANALOG:LABELS",
            format!("{} names for {na} channels", analog.names.len()),
        ));
    }
    let spf = if na == 0 {
        0
    } else {
        let r = analog.rate / markers.rate;
        if (r - r.round()).abs() > 1e-9 || r.round() < 1.0 {
            return Err(err(
                "ANALOG:RATE",
                format!(
                    "analog rate {} is not a whole multiple of the marker rate {}",
                    analog.rate, markers.rate
                ),
            ));
        }
        r.round() as usize
    };
    for (c, s) in analog.samples.iter().enumerate() {
        if s.len() != nf * spf {
            let name = analog.names.get(c).map_or("?", |s| s.as_str());
            return Err(err(
                &format!("analog channel {} '{name}'", c + 1),
                format!("{} samples, {nf} frames x {spf} need {}", s.len(), nf * spf),
            ));
        }
    }
    for (i, p) in plates.iter().enumerate() {
        if p.plate_type != 2 && p.plate_type != 4 {
            return Err(err(
                &format!("plate {}", i + 1),
                format!("type {} cannot be written (2 and 4 can)", p.plate_type),
            ));
        }
        if p.plate_type == 4 && p.cal_matrix.is_none() {
            return Err(err(
                &format!("plate {}", i + 1),
                "type 4 needs a calibration matrix".into(),
            ));
        }
        if let Some(&c) = p.channels.iter().find(|&&c| c >= na) {
            return Err(err(
                &format!("plate {}", i + 1),
                format!("channel index {c} but only {na} analog channels"),
            ));
        }
    }

    let mm = 1000.0;
    let mut names = markers.names.clone();
    names.iter_mut().for_each(|n| n.truncate(255));
    let mut groups = vec![Group {
        name: "POINT",
        params: vec![
            ("USED", Data::Ints(vec![], vec![np as u16 as i16])),
            // Saturated past 16 bits; LONG_FRAMES and TRIAL then carry the count.
            (
                "FRAMES",
                Data::Ints(vec![], vec![nf.min(65535) as u16 as i16]),
            ),
            ("SCALE", Data::FloatsOwned(vec![], vec![-0.01])),
            ("RATE", Data::FloatsOwned(vec![], vec![markers.rate as f32])),
            ("DATA_START", Data::Ints(vec![], vec![0])), // patched below
            ("UNITS", string("mm")),
            ("LABELS", strings(&names)),
            ("DESCRIPTIONS", strings(&vec![String::new(); np])),
        ],
    }];
    if nf > 65535 {
        groups[0]
            .params
            .push(("LONG_FRAMES", Data::FloatsOwned(vec![], vec![nf as f32])));
    }
    let mut aunits = analog.units.clone();
    aunits.resize(na, String::new());
    groups.push(Group {
        name: "ANALOG",
        params: vec![
            ("USED", Data::Ints(vec![], vec![na as i16])),
            ("LABELS", strings(&analog.names)),
            ("DESCRIPTIONS", strings(&vec![String::new(); na])),
            ("GEN_SCALE", Data::FloatsOwned(vec![], vec![1.0])),
            ("SCALE", Data::FloatsOwned(vec![na], vec![1.0; na])),
            ("OFFSET", Data::Ints(vec![na], vec![0; na])),
            ("UNITS", strings(&aunits)),
            ("RATE", Data::FloatsOwned(vec![], vec![analog.rate as f32])),
            ("FORMAT", string("SIGNED")),
            ("BITS", Data::Ints(vec![], vec![16])),
        ],
    });
    let npl = plates.len();
    let mut fp = vec![
        ("USED", Data::Ints(vec![], vec![npl as i16])),
        (
            "TYPE",
            Data::Ints(
                vec![npl],
                plates.iter().map(|p| p.plate_type as i16).collect(),
            ),
        ),
        ("ZERO", Data::Ints(vec![2], vec![1, 0])),
        (
            "CORNERS",
            Data::FloatsOwned(
                vec![3, 4, npl],
                plates
                    .iter()
                    .flat_map(|p| {
                        p.corners
                            .iter()
                            .flat_map(|c| c.iter().map(|v| (v * mm) as f32).collect::<Vec<_>>())
                            .collect::<Vec<_>>()
                    })
                    .collect(),
            ),
        ),
        (
            "ORIGIN",
            Data::FloatsOwned(
                vec![3, npl],
                plates
                    .iter()
                    .flat_map(|p| p.origin.iter().map(|v| (v * mm) as f32).collect::<Vec<_>>())
                    .collect(),
            ),
        ),
        (
            "CHANNEL",
            Data::Ints(
                vec![6, npl],
                plates
                    .iter()
                    .flat_map(|p| p.channels.iter().map(|&c| c as i16 + 1).collect::<Vec<_>>())
                    .collect(),
            ),
        ),
    ];
    if plates.iter().any(|p| p.cal_matrix.is_some()) {
        let v: Vec<f32> = plates
            .iter()
            .flat_map(|p| {
                let m = p.cal_matrix.unwrap_or_else(nalgebra::Matrix6::identity);
                (0..36).map(move |k| m[(k % 6, k / 6)] as f32)
            })
            .collect();
        fp.push(("CAL_MATRIX", Data::FloatsOwned(vec![6, 6, npl], v)));
    }
    groups.push(Group {
        name: "FORCE_PLATFORM",
        params: fp,
    });
    // The header counts frames in 16 bits; longer trials give the range in TRIAL
    // (two words, low first), as Vicon and ezc3d do.
    if nf > 65535 {
        let words = |v: usize| vec![(v & 0xFFFF) as u16 as i16, (v >> 16) as u16 as i16];
        groups.push(Group {
            name: "TRIAL",
            params: vec![
                ("ACTUAL_START_FIELD", Data::Ints(vec![2], words(1))),
                ("ACTUAL_END_FIELD", Data::Ints(vec![2], words(nf))),
            ],
        });
    }

    let build = |data_start: u16| -> Vec<u8> {
        let mut sec = Vec::new();
        let total: usize = groups.iter().map(|g| 1 + g.params.len()).sum();
        let mut k = 0;
        for (gi, g) in groups.iter().enumerate() {
            let id = (gi + 1) as i8;
            k += 1;
            push_record(&mut sec, g.name, -id, &[0u8], k == total);
            for (name, d) in &g.params {
                k += 1;
                let body = if *name == "DATA_START" && g.name == "POINT" {
                    param_body(&Data::Ints(vec![], vec![data_start as i16]), "")
                } else {
                    param_body(d, "")
                };
                push_record(&mut sec, name, id, &body, k == total);
            }
        }
        sec
    };
    let sec = build(0);
    let nblocks = (4 + sec.len()).div_ceil(512);
    if nblocks > 255 {
        return Err(err(
            "parameter section",
            format!("{nblocks} blocks; at most 255 fit the header byte"),
        ));
    }
    let data_start = 2 + nblocks;
    let sec = build(data_start as u16);

    let mut out = vec![0u8; 512];
    out[0] = 2;
    out[1] = 0x50;
    let put_u16 = |out: &mut Vec<u8>, word: usize, v: u16| {
        out[2 * word..2 * word + 2].copy_from_slice(&v.to_le_bytes())
    };
    put_u16(&mut out, 1, np as u16);
    put_u16(&mut out, 2, (na * spf) as u16);
    put_u16(&mut out, 3, 1);
    put_u16(&mut out, 4, nf.clamp(1, 65535) as u16);
    put_u16(&mut out, 5, 10);
    out[12..16].copy_from_slice(&(-0.01f32).to_le_bytes());
    put_u16(&mut out, 8, data_start as u16);
    put_u16(&mut out, 9, spf as u16);
    out[20..24].copy_from_slice(&(markers.rate as f32).to_le_bytes());
    let mut ps = vec![1u8, 0x50, nblocks as u8, 84];
    ps.extend(sec);
    ps.resize(nblocks * 512, 0);
    out.extend(ps);
    for f in 0..nf {
        for p in &markers.frames[f] {
            match p {
                Some(p) => {
                    for v in p.iter() {
                        out.extend(((v * mm) as f32).to_le_bytes());
                    }
                    out.extend(0f32.to_le_bytes());
                }
                None => {
                    for _ in 0..3 {
                        out.extend(0f32.to_le_bytes());
                    }
                    out.extend((-1f32).to_le_bytes());
                }
            }
        }
        for s in 0..spf {
            for ch in &analog.samples {
                out.extend((ch[f * spf + s] as f32).to_le_bytes());
            }
        }
    }
    // Pad to whole blocks, except past 65535 frames: there ezc3d counts frames
    // from the file length, and padding would read as extra empty frames.
    if nf <= 65535 {
        let len = out.len().div_ceil(512) * 512;
        out.resize(len, 0);
    }
    Ok(out)
}
