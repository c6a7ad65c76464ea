//! A printable, CSV-writable table: the output of every mechanism.

use crate::{MechError, Result};
use std::path::Path;

/// `v` with `decimals` places; a value that rounds to zero prints as an
/// unsigned zero.
pub fn fixed(v: f64, decimals: usize) -> String {
    let s = format!("{v:.decimals$}");
    match s.strip_prefix('-') {
        Some(rest) if rest.chars().all(|c| c == '0' || c == '.') => rest.to_string(),
        _ => s,
    }
}

/// Named columns of formatted cells; the file name is `<name>.csv`.
#[derive(Debug, Clone, PartialEq)]
pub struct Table {
    /// Table name; the file name is `<name>.csv`.
    pub name: String,
    /// Column headers.
    pub headers: Vec<String>,
    /// Formatted cells, row by row.
    pub rows: Vec<Vec<String>>,
}

impl Table {
    /// An empty table with these columns.
    pub fn new(name: &str, headers: &[&str]) -> Self {
        Table {
            name: name.to_string(),
            headers: headers.iter().map(|h| h.to_string()).collect(),
            rows: Vec::new(),
        }
    }

    /// Appends a row of numbers, each with `decimals` places.
    pub fn push_numbers(&mut self, cells: &[f64], decimals: usize) {
        self.rows
            .push(cells.iter().map(|v| fixed(*v, decimals)).collect());
    }

    /// Appends a row of formatted cells.
    pub fn push_cells(&mut self, cells: Vec<String>) {
        self.rows.push(cells);
    }

    /// Right-aligned text rendering for the terminal.
    pub fn render(&self) -> String {
        let n = self.headers.len();
        let mut width: Vec<usize> = self.headers.iter().map(|h| h.len()).collect();
        for r in &self.rows {
            for (i, c) in r.iter().enumerate().take(n) {
                width[i] = width[i].max(c.len());
            }
        }
        let line = |cells: &[String]| {
            cells
                .iter()
                .enumerate()
                .map(|(i, c)| format!("{:>w$}", c, w = width[i.min(n - 1)]))
                .collect::<Vec<_>>()
                .join("  ")
        };
        let mut s = format!("== {} ==\n{}\n", self.name, line(&self.headers));
        for r in &self.rows {
            s.push_str(&line(r));
            s.push('\n');
        }
        s
    }

    /// Writes `<dir>/<name>.csv`, creating `dir` if needed.
    pub fn write_csv(&self, dir: &Path) -> Result<std::path::PathBuf> {
        std::fs::create_dir_all(dir).map_err(|source| MechError::Io {
            path: dir.display().to_string(),
            source,
        })?;
        let path = dir.join(format!("{}.csv", self.name));
        let p = path.display().to_string();
        let mut w = csv::Writer::from_path(&path).map_err(|source| MechError::Csv {
            path: p.clone(),
            source,
        })?;
        w.write_record(&self.headers)
            .map_err(|source| MechError::Csv {
                path: p.clone(),
                source,
            })?;
        for r in &self.rows {
            w.write_record(r).map_err(|source| MechError::Csv {
                path: p.clone(),
                source,
            })?;
        }
        w.flush().map_err(|source| MechError::Io {
            path: p.clone(),
            source,
        })?;
        Ok(path)
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn rounded_zero_is_unsigned() {
        assert_eq!(super::fixed(-1e-9, 4), "0.0000");
        assert_eq!(super::fixed(-0.5, 1), "-0.5");
        assert_eq!(super::fixed(-0.0, 0), "0");
    }
}
