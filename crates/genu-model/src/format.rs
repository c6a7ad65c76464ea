//! The project's own model format: a folder with `model.toml` (every
//! component, SI units, names for references) and `meshes/` (binary STL in
//! metres, each in the frame of its contact mesh).

use std::path::{Path, PathBuf};

use crate::mesh::TriangleMesh;
use crate::model::{Model, ModelError};
use crate::osim::Imported;

pub const MODEL_FILE: &str = "model.toml";

#[derive(Debug, thiserror::Error)]
pub enum FormatError {
    #[error("{file}: cannot read or write: {source}")]
    Io {
        file: PathBuf,
        source: std::io::Error,
    },
    #[error("{file}: {message}")]
    Parse { file: PathBuf, message: String },
    #[error("{file}: {source}")]
    Model { file: PathBuf, source: ModelError },
    #[error("cannot write the model: {0}")]
    Serialise(String),
    #[error(transparent)]
    Mesh(#[from] crate::mesh::MeshError),
}

const HEADER: &str = "# genu model. SI units: m, kg, N, rad, s. Coordinates of rotational\n\
# motion are radians, translational ones metres. Frames: translation (m) and\n\
# body-fixed X-Y-Z orientation angles (rad) in the named body.\n\n";

/// The model as TOML text.
pub fn to_toml_string(model: &Model) -> Result<String, FormatError> {
    let body = toml::to_string(model).map_err(|e| FormatError::Serialise(e.to_string()))?;
    Ok(format!("{HEADER}{body}"))
}

/// Reads a model from TOML text; `origin` names the source in messages.
/// Keys the model does not read are refused (as trial.toml does), so that a
/// misspelt field is not silently replaced by its default.
pub fn from_toml_str(text: &str, origin: &Path) -> Result<Model, FormatError> {
    let parse = |message: String| FormatError::Parse {
        file: origin.to_path_buf(),
        message,
    };
    let model: Model = toml::from_str(text).map_err(|e| parse(e.to_string()))?;
    let input: toml::Value = toml::from_str(text).map_err(|e| parse(e.to_string()))?;
    let echo = toml::Value::try_from(&model).map_err(|e| FormatError::Serialise(e.to_string()))?;
    let unknown = crate::validate::unknown_keys(&input, &echo);
    if !unknown.is_empty() {
        return Err(parse(format!(
            "unknown key(s) {}: not fields of the model format (misspelt?)",
            unknown.join(", ")
        )));
    }
    model.finish().map_err(|source| FormatError::Model {
        file: origin.to_path_buf(),
        source,
    })
}

/// Loads `dir/model.toml`.
pub fn load(dir: &Path) -> Result<Model, FormatError> {
    let file = dir.join(MODEL_FILE);
    let text = std::fs::read_to_string(&file).map_err(|source| FormatError::Io {
        file: file.clone(),
        source,
    })?;
    from_toml_str(&text, &file)
}

/// Writes `dir/model.toml` (meshes are left as they are).
pub fn save(model: &Model, dir: &Path) -> Result<(), FormatError> {
    let file = dir.join(MODEL_FILE);
    std::fs::write(&file, to_toml_string(model)?).map_err(|source| FormatError::Io { file, source })
}

/// Loads a contact mesh file named in the model, relative to the model folder.
pub fn load_mesh(dir: &Path, mesh_file: &str) -> Result<TriangleMesh, FormatError> {
    Ok(TriangleMesh::read_stl(&dir.join(mesh_file))?)
}

fn mesh_name(file: &str) -> String {
    let stem = Path::new(file)
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| file.to_string());
    let clean: String = stem
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' || c == '_' {
                c
            } else {
                '_'
            }
        })
        .collect();
    format!("meshes/{clean}.stl")
}

/// Writes an imported model as a model folder: `model.toml` plus its meshes
/// rewritten as binary STL under `meshes/`.
pub fn write_imported(imported: &Imported, dir: &Path) -> Result<(), FormatError> {
    let mut model = imported.model.clone();
    let meshes_dir = dir.join("meshes");
    std::fs::create_dir_all(&meshes_dir).map_err(|source| FormatError::Io {
        file: meshes_dir.clone(),
        source,
    })?;
    for (name, path) in &imported.mesh_files {
        let mesh = TriangleMesh::read_stl(path)?;
        let out = dir.join(mesh_name(name));
        std::fs::write(&out, mesh.to_stl_bytes(&format!("genu mesh {name}"))).map_err(
            |source| FormatError::Io {
                file: out.clone(),
                source,
            },
        )?;
    }
    for c in &mut model.contact_meshes {
        c.mesh_file = mesh_name(&c.mesh_file);
        c.back_mesh_file = c.back_mesh_file.as_deref().map(mesh_name);
    }
    let file = dir.join(MODEL_FILE);
    std::fs::write(&file, to_toml_string(&model)?)
        .map_err(|source| FormatError::Io { file, source })
}
