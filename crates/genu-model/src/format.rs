//! The project's own model format: a folder with `model.toml` (every
//! component, SI units, names for references) and `meshes/` (binary STL in
//! metres, each in the frame of its contact mesh).

use std::path::{Path, PathBuf};

use crate::mesh::TriangleMesh;
use crate::model::{Model, ModelError};
use crate::osim::Imported;

/// Name of the model file in a model folder.
pub const MODEL_FILE: &str = "model.toml";

/// Why a model folder could not be read or written.
#[derive(Debug, thiserror::Error)]
pub enum FormatError {
    /// A file cannot be read or written.
    #[error("{file}: cannot read or write: {source}")]
    Io {
        /// The file.
        file: PathBuf,
        /// The underlying I/O error.
        source: std::io::Error,
    },
    /// `model.toml` is not valid TOML, does not match the model format, or has unknown keys.
    #[error("{file}: {message}")]
    Parse {
        /// The file.
        file: PathBuf,
        /// What the parser reports.
        message: String,
    },
    /// The model is read but inconsistent.
    #[error("{file}: {source}")]
    Model {
        /// The file.
        file: PathBuf,
        /// The inconsistency.
        source: ModelError,
    },
    /// The model cannot be turned into TOML (a value TOML cannot hold).
    #[error("cannot write the model: {0}")]
    Serialise(String),
    /// A mesh file of the folder cannot be read.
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
