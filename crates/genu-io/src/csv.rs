//! Small CSV writers for results tables (comma-separated, a header line, `.` decimals).

use std::fmt::Write as _;
use std::path::Path;

use crate::{IoError, MarkerData};

fn quote(s: &str) -> String {
    if s.contains([',', '"', '\n']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

/// Write `header` and numeric `rows` (each as long as the header). NaN is written as an empty field.
pub fn write_csv(
    path: impl AsRef<Path>,
    header: &[&str],
    rows: &[Vec<f64>],
) -> Result<(), IoError> {
    let path = path.as_ref();
    let mut s = header
        .iter()
        .map(|h| quote(h))
        .collect::<Vec<_>>()
        .join(",");
    s.push('\n');
    for (r, row) in rows.iter().enumerate() {
        if row.len() != header.len() {
            return Err(IoError::format(
                path,
                format!("row {}", r + 1),
                format!("{} values for {} columns", row.len(), header.len()),
            ));
        }
        for (i, v) in row.iter().enumerate() {
            if i > 0 {
                s.push(',');
            }
            if v.is_finite() {
                let _ = write!(s, "{v}");
            }
        }
        s.push('\n');
    }
    std::fs::write(path, s).map_err(|e| IoError::io(path, e))
}

/// Markers as CSV: time, then name_x, name_y, name_z per marker in metres; missing markers empty.
pub fn write_markers_csv(path: impl AsRef<Path>, markers: &MarkerData) -> Result<(), IoError> {
    let mut header = vec!["time".to_string()];
    for n in &markers.names {
        for a in ["x", "y", "z"] {
            header.push(format!("{n}_{a}"));
        }
    }
    let rows: Vec<Vec<f64>> = markers
        .frames
        .iter()
        .zip(&markers.times)
        .map(|(fr, t)| {
            let mut row = vec![*t];
            for p in fr {
                match p {
                    Some(p) => row.extend(p.iter()),
                    None => row.extend([f64::NAN; 3]),
                }
            }
            row
        })
        .collect();
    let h: Vec<&str> = header.iter().map(String::as_str).collect();
    write_csv(path, &h, &rows)
}

/// A numeric CSV table: the header's labels and the rows (each as long as
/// the header; fields may be padded with spaces; an empty field is NaN).
/// An unreadable number is an error naming its row and column.
pub fn read_csv(path: impl AsRef<Path>) -> Result<(Vec<String>, Vec<Vec<f64>>), IoError> {
    let path = path.as_ref();
    let text = std::fs::read_to_string(path).map_err(|e| IoError::io(path, e))?;
    let mut lines = text.lines().filter(|l| !l.trim().is_empty());
    let header: Vec<String> = lines
        .next()
        .ok_or_else(|| IoError::format(path, "line 1", "no header"))?
        .split(',')
        .map(|h| h.trim().to_string())
        .collect();
    let mut rows = Vec::new();
    for (r, line) in lines.enumerate() {
        let fields: Vec<&str> = line.split(',').map(str::trim).collect();
        if fields.len() != header.len() {
            return Err(IoError::format(
                path,
                format!("row {}", r + 1),
                format!("{} values for {} columns", fields.len(), header.len()),
            ));
        }
        let row = fields
            .iter()
            .zip(&header)
            .map(|(f, h)| match *f {
                "" => Ok(f64::NAN),
                f => f.parse::<f64>().map_err(|_| {
                    IoError::format(
                        path,
                        format!("row {}, column '{h}'", r + 1),
                        format!("'{f}' is not a number"),
                    )
                }),
            })
            .collect::<Result<Vec<f64>, _>>()?;
        rows.push(row);
    }
    Ok((header, rows))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// What write_csv writes reads back (NaN as empty); a bad number names
    /// its row and column.
    #[test]
    fn read_csv_reads_what_write_csv_writes_and_names_bad_fields() {
        let dir = std::env::temp_dir().join(format!("genu_io_csv_{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("t.csv");
        let rows = vec![vec![0.0, 1.5], vec![0.01, f64::NAN]];
        write_csv(&p, &["time", "x_N"], &rows).unwrap();
        let (header, back) = read_csv(&p).unwrap();
        assert_eq!(header, ["time", "x_N"]);
        assert_eq!(back[0], rows[0]);
        assert!(back[1][1].is_nan() && back[1][0] == 0.01);
        std::fs::write(&p, "time, x_N\n   0.0,  1\n 0.01, one\n").unwrap();
        let e = read_csv(&p).unwrap_err().to_string();
        std::fs::remove_dir_all(&dir).ok();
        assert!(
            e.contains("row 2") && e.contains("x_N") && e.contains("one"),
            "{e}"
        );
    }
}
