//! The markers the MKO fits: name, body and location in the body frame. Either
//! the model's own markers or a marker set file of the trial folder (markers
//! placed by a lab protocol rather than by the model's author).

use std::path::Path;

use genu_model::Model;
use serde::{Deserialize, Serialize};

use crate::MkoError;

/// One marker of the set (m, body frame): the model's own marker type.
/// `fixed` markers are anatomical landmarks: calibration solves the standing
/// pose with them at full weight and never moves them; the others (technical
/// markers, e.g. clusters) get their location from the standing trial.
pub type MarkerDef = genu_model::Marker;

/// A marker set file: `[[markers]]` tables with name, body, location, fixed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
pub struct MarkerSetFile {
    /// Free text: where the set comes from.
    #[serde(default)]
    pub description: String,
    /// The markers.
    pub markers: Vec<MarkerDef>,
}

/// The model's markers as a marker set.
pub fn from_model(model: &Model) -> Vec<MarkerDef> {
    model.markers.clone()
}

/// Resolves body names against the model.
pub fn resolve(model: &Model, mut set: Vec<MarkerDef>) -> Result<Vec<MarkerDef>, MkoError> {
    for m in &mut set {
        m.body_id = model.body(&m.body).ok_or_else(|| MkoError::UnknownBody {
            marker: m.name.clone(),
            body: m.body.clone(),
        })?;
    }
    let mut seen = std::collections::HashSet::new();
    for m in &set {
        if !seen.insert(m.name.as_str()) {
            return Err(MkoError::Config {
                file: "marker set".into(),
                message: format!("marker '{}' is defined twice", m.name),
            });
        }
    }
    Ok(set)
}

/// Reads a marker set file and resolves it against the model.
pub fn read(model: &Model, path: &Path) -> Result<Vec<MarkerDef>, MkoError> {
    let text = std::fs::read_to_string(path).map_err(|e| MkoError::Config {
        file: path.to_path_buf(),
        message: e.to_string(),
    })?;
    let file: MarkerSetFile = toml::from_str(&text).map_err(|e| MkoError::Config {
        file: path.to_path_buf(),
        message: e.to_string(),
    })?;
    resolve(model, file.markers)
}

/// Writes a marker set file (e.g. the calibrated set).
pub fn write(path: &Path, description: &str, set: &[MarkerDef]) -> Result<(), MkoError> {
    let file = MarkerSetFile {
        description: description.to_string(),
        markers: set.to_vec(),
    };
    let text = toml::to_string(&file).map_err(|e| MkoError::Config {
        file: path.to_path_buf(),
        message: e.to_string(),
    })?;
    std::fs::write(
        path,
        format!("# genu marker set: locations in metres in the body frame.\n{text}"),
    )
    .map_err(|e| MkoError::Config {
        file: path.to_path_buf(),
        message: e.to_string(),
    })
}
