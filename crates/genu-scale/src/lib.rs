//! Scaling a model to a subject from a standing trial, as OpenSim's
//! ScaleTool does (docs/scaling.md):
//!
//! 1. [`compute_factors`]: scale factors per body from measurements (the
//!    mean ratio of marker-pair distances in the trial to those on the model
//!    in its default pose), manual factors, bodies held at 1 ([`settings`]).
//! 2. [`scale_model`]: everything fixed in a body scaled with it, masses to
//!    the subject's, muscle and ligament lengths by their path's length change.
//! 3. [`place_markers`]: a static fit of the scaled model to the trial's mean
//!    frame, then the markers not flagged `fixed` moved to where the trial saw
//!    them.
//!
//! The result is a plain [`genu_model::Model`].

mod apply;
mod error;
pub mod measure;
pub mod place;
pub mod settings;

use std::path::Path;

pub use apply::{
    default_path_lengths, scale_inertia, scale_mesh, scale_model, InertiaRule, ScaleOptions, Scaled,
};
pub use error::ScaleError;
pub use measure::{compute_factors, Factors, MeasurementResult, PairResult};
pub use place::{place_markers, Placement};
pub use settings::{BodyAxes, ManualScale, Measurement, PlacementSettings, Settings, Step};

use genu_model::{Marker, Model};

/// Markers of a marker set file: genu's TOML (`[[markers]]`, as genu-mko
/// reads them) or an OpenSim MarkerSet XML (markers on bodies, `fixed` flag).
pub fn read_marker_set(path: &Path) -> Result<Vec<Marker>, ScaleError> {
    let text = std::fs::read_to_string(path).map_err(|source| ScaleError::Io {
        file: path.to_path_buf(),
        source,
    })?;
    let err = |message: String| ScaleError::Settings {
        file: path.to_path_buf(),
        message,
    };
    if !path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("xml"))
    {
        let set: genu_mko::markerset::MarkerSetFile =
            toml::from_str(&text).map_err(|e| err(e.to_string()))?;
        return Ok(set.markers);
    }
    let doc = genu_model::xml::parse(&text)
        .map_err(|e| err(format!("line {}: {}", e.line, e.message)))?;
    let set = doc
        .child("MarkerSet")
        .ok_or_else(|| err("no <MarkerSet>".into()))?;
    let mut out = Vec::new();
    for m in set.objects() {
        let name = m.name.clone().unwrap_or_default();
        let frame = m
            .child_text("socket_parent_frame")
            .or_else(|| m.child_text("body"))
            .unwrap_or("")
            .trim();
        let body = frame.strip_prefix("/bodyset/").unwrap_or(frame);
        if body.contains('/') || body.is_empty() {
            return Err(err(format!(
                "line {}: marker '{name}': frame '{frame}' is not a body",
                m.line
            )));
        }
        let v: Vec<f64> = m
            .child_text("location")
            .unwrap_or("")
            .split_whitespace()
            .map(str::parse)
            .collect::<Result<_, _>>()
            .map_err(|_| err(format!("line {}: marker '{name}': bad <location>", m.line)))?;
        let location: [f64; 3] = v.as_slice().try_into().map_err(|_| {
            err(format!(
                "line {}: marker '{name}': <location> needs 3 numbers",
                m.line
            ))
        })?;
        out.push(Marker {
            name,
            body: body.to_string(),
            location,
            fixed: m
                .child_text("fixed")
                .is_some_and(|t| t.trim().eq_ignore_ascii_case("true")),
            body_id: 0,
        });
    }
    Ok(out)
}

/// `model` with `markers` in place of its markers of the same name, the
/// others appended (OpenSim's Model::updateMarkerSet).
pub fn with_markers(model: &Model, markers: Vec<Marker>) -> Result<Model, ScaleError> {
    let mut m = model.clone();
    for mk in markers {
        match m.markers.iter_mut().find(|x| x.name == mk.name) {
            Some(x) => *x = mk,
            None => m.markers.push(mk),
        }
    }
    Ok(m.finish()?)
}
