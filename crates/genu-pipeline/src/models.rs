//! Where the commands find models: a folder, or the default (Lenhart 2015)
//! embedded in the binary so that it works from any folder.

use std::path::{Path, PathBuf};

use genu_model::{Model, TriangleMesh};

use crate::{PipelineError, Result, ResultExt};

/// A loaded model and where it came from.
pub struct LoadedModel {
    /// The model.
    pub model: Model,
    /// A folder, or "embedded default".
    pub source: String,
    /// The model folder; None for the embedded default.
    pub dir: Option<PathBuf>,
}

impl LoadedModel {
    /// A mesh file named in the model (relative to the model folder).
    pub fn mesh(&self, file: &str) -> Result<TriangleMesh> {
        match &self.dir {
            Some(d) => genu_model::format::load_mesh(d, file)
                .step(|| format!("mesh {file} of the model in {}", d.display())),
            None => {
                let bytes = DEFAULT_MESHES
                    .iter()
                    .find(|(n, _)| *n == file)
                    .map(|(_, b)| *b)
                    .ok_or_else(|| {
                        PipelineError::Input(format!("the embedded model has no mesh '{file}'"))
                    })?;
                TriangleMesh::from_stl_bytes(bytes)
                    .map_err(|e| PipelineError::Input(format!("embedded mesh {file}: {e}")))
            }
        }
    }
}

/// The model in `dir`, or the embedded default (Lenhart 2015) when `None`.
pub fn load(dir: Option<&Path>) -> Result<LoadedModel> {
    match dir {
        Some(d) => Ok(LoadedModel {
            model: genu_model::format::load(d)
                .step(|| format!("loading the model in {}", d.display()))?,
            source: d.display().to_string(),
            dir: Some(d.to_path_buf()),
        }),
        None => Ok(LoadedModel {
            model: genu_model::format::from_toml_str(
                DEFAULT_MODEL_TOML,
                Path::new("embedded:lenhart2015/model.toml"),
            )
            .step(|| "the embedded default model")?,
            source: "embedded default (lenhart2015)".into(),
            dir: None,
        }),
    }
}

/// The model for a trial folder: `explicit` (--model) if given, else the
/// folder named by the trial's `model` entry (relative to the trial folder),
/// else the embedded default. A named folder without a model is an error,
/// never a silent switch to the default.
pub fn load_for_trial(
    explicit: Option<&Path>,
    trial_dir: &Path,
    trial_model: Option<&str>,
) -> Result<LoadedModel> {
    if explicit.is_some() {
        return load(explicit);
    }
    match trial_model.map(|m| (m, trial_dir.join(m))) {
        Some((_, d)) if d.join(genu_model::format::MODEL_FILE).is_file() => load(Some(&d)),
        Some((m, d)) => Err(PipelineError::Input(format!(
            "{}: model = \"{m}\" names {}, which has no {} (give --model, or remove the entry for the embedded default)",
            trial_dir.join("trial.toml").display(),
            d.display(),
            genu_model::format::MODEL_FILE
        ))),
        None => load(None),
    }
}

/// The default model, embedded so that the binary works from any folder.
const DEFAULT_MODEL_TOML: &str = include_str!("../../../models/lenhart2015/model.toml");

macro_rules! mesh {
    ($name:literal) => {
        (
            concat!("meshes/", $name),
            include_bytes!(concat!("../../../models/lenhart2015/meshes/", $name)) as &[u8],
        )
    };
}

const DEFAULT_MESHES: &[(&str, &[u8])] = &[
    mesh!("lenhart2015-R-femur-cartilage.stl"),
    mesh!("lenhart2015-R-femur-subchondral-bone.stl"),
    mesh!("lenhart2015-R-patella-bone.stl"),
    mesh!("lenhart2015-R-patella-cartilage.stl"),
    mesh!("lenhart2015-R-tibia-bone.stl"),
    mesh!("lenhart2015-R-tibia-cartilage.stl"),
];

#[cfg(test)]
mod tests {
    use super::*;

    /// Every mesh the embedded model names is embedded.
    #[test]
    fn embedded_model_has_its_meshes() {
        let m = load(None).unwrap();
        for c in &m.model.contact_meshes {
            for f in std::iter::once(&c.mesh_file).chain(c.back_mesh_file.iter()) {
                let mesh = m.mesh(f).unwrap();
                assert!(mesh.triangles.len() > 1000, "{f}");
            }
        }
    }

    /// A trial.toml naming a folder without a model is an error naming
    /// trial.toml and the folder, not a run of the embedded default.
    #[test]
    fn a_mistyped_model_folder_is_an_error() {
        let dir = std::env::temp_dir();
        let err = load_for_trial(None, &dir, Some("no_such_model_folder"))
            .err()
            .expect("an error");
        let text = err.to_string();
        assert!(text.contains("trial.toml"), "{text}");
        assert!(text.contains("no_such_model_folder"), "{text}");
    }
}
