//! Where the command line finds models: a folder, or the embedded default.

use std::path::Path;

use anyhow::{Context, Result};
use genu_model::Model;

/// A loaded model and where it came from.
pub struct LoadedModel {
    pub model: Model,
    pub source: String,
}

/// The model in `dir`, or the embedded default (Lenhart 2015) when `None`.
pub fn load(dir: Option<&Path>) -> Result<LoadedModel> {
    match dir {
        Some(d) => Ok(LoadedModel { model: genu_model::format::load(d).with_context(|| format!("loading the model in {}", d.display()))?, source: d.display().to_string() }),
        None => {
            let model = genu_model::format::from_toml_str(DEFAULT_MODEL_TOML, Path::new("embedded:lenhart2015/model.toml"))?;
            Ok(LoadedModel { model, source: "embedded default".into() })
        }
    }
}

/// The default model, embedded so that the binary works from any folder.
pub const DEFAULT_MODEL_TOML: &str = include_str!("../models/lenhart2015/model.toml");
