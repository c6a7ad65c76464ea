//! Coordinate trajectories to and from OpenSim motion tables (.mot/.sto):
//! rotational coordinates in degrees where the table says `inDegrees=yes`.

use genu_io::opensim::Table;
use genu_model::{Model, MotionType};

/// Why a motion table does not fit the model.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MotionError {
    /// Columns that are not coordinates of the model.
    #[error("{file}: columns {unknown:?} are not coordinates of model '{model}' (its coordinates: {known})")]
    UnknownColumns {
        /// The motion file.
        file: String,
        /// Name of the model.
        model: String,
        /// The unknown column labels.
        unknown: Vec<String>,
        /// The model's coordinate names, comma separated.
        known: String,
    },
    /// A value that cannot be the coordinate's: not finite, or far outside its range.
    #[error("{file}: row {row} (time {time} s), column '{column}': {message}")]
    Value {
        /// The motion file.
        file: String,
        /// Data row (1-based, after the header).
        row: usize,
        /// Time of the row (s).
        time: f64,
        /// The column.
        column: String,
        /// What is wrong with the value.
        message: String,
    },
}

/// One coordinate vector per row (model order, rad and m). Coordinates the
/// table lacks keep their defaults; columns the model lacks are an error,
/// except OpenSim's derived columns (speeds, accelerations, forces).
pub fn coordinates_from_table(
    model: &Model,
    table: &Table,
    file: &str,
) -> Result<Vec<Vec<f64>>, MotionError> {
    let degrees = table.in_degrees.unwrap_or(false);
    let mut map = Vec::new();
    let mut unknown = Vec::new();
    for (col, label) in table.labels.iter().enumerate() {
        // OpenSim writes coordinates by name or by path (/jointset/knee_r/knee_flex_r/value).
        let name = label
            .strip_suffix("/value")
            .unwrap_or(label)
            .rsplit('/')
            .next()
            .unwrap_or(label);
        match model.coordinate(name) {
            Some(c) => map.push((col, c)),
            None if label.ends_with("/speed")
                || label.ends_with("_u")
                || label.contains("force")
                || label.contains("moment") => {}
            None => unknown.push(label.clone()),
        }
    }
    if !unknown.is_empty() {
        let known = model
            .coordinates
            .iter()
            .map(|c| c.name.as_str())
            .collect::<Vec<_>>()
            .join(", ");
        return Err(MotionError::UnknownColumns {
            file: file.into(),
            model: model.name.clone(),
            unknown,
            known,
        });
    }
    let mut out = Vec::with_capacity(table.rows.len());
    for (r, row) in table.rows.iter().enumerate() {
        let mut q = model.default_coordinates();
        for &(col, c) in &map {
            let v = row[col];
            let coord = &model.coordinates[c];
            q[c] = if degrees && coord.motion == MotionType::Rotational {
                v.to_radians()
            } else {
                v
            };
            coord
                .check_value(q[c])
                .map_err(|message| MotionError::Value {
                    file: file.into(),
                    row: r + 1,
                    time: table.time.get(r).copied().unwrap_or(f64::NAN),
                    column: table.labels[col].clone(),
                    message,
                })?;
        }
        out.push(q);
    }
    Ok(out)
}

/// A motion table of every coordinate, rotational ones in degrees, as the
/// OpenSim GUI reads it.
pub fn table_from_coordinates(model: &Model, name: &str, times: &[f64], qs: &[Vec<f64>]) -> Table {
    let mut t = Table::new(
        name,
        model.coordinates.iter().map(|c| c.name.clone()).collect(),
        Some(true),
    );
    t.time = times.to_vec();
    t.rows = qs
        .iter()
        .map(|q| {
            model
                .coordinates
                .iter()
                .zip(q)
                .map(|(c, v)| {
                    if c.motion == MotionType::Rotational {
                        v.to_degrees()
                    } else {
                        *v
                    }
                })
                .collect()
        })
        .collect();
    t
}
