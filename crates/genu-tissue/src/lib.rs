//! Knee soft tissues for genu: ligament force laws (docs/method.md section 5),
//! elastic-foundation articular contact with its analytic stiffness
//! (section 6), and the hygiene checks the contact meshes must pass.
//!
//! Everything works on plain data: triangle meshes as vertex arrays in a
//! body frame (metres) and rigid transforms (`Isometry3<f64>`) between
//! bodies. The model crate supplies the meshes and frames; nothing here
//! knows about joints or coordinates.

// Negated comparisons (`!(x > 0.0)`) are deliberate: they also reject NaN.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

pub mod contact;
pub mod law;
pub mod ligament;
pub mod mesh;
pub mod model_contact;
pub mod smooth;

pub use contact::{
    change_frame, target_stiffness, thickness_along_normals, ContactMesh, ContactOptions,
    ContactPair, ForceDirection, MeshLayer, PairResult, PairScratch, PressureLaw, Regulariser,
    RegulariserLoad, SiteResult, Thickness, TriangleContact,
};
pub use law::{ArticularLaw, Layer, Pressure};
pub use ligament::{
    path_point_forces, read_passive_flexion_fibres, Blankevoort1991, BundleLaw, CadaverFibre,
    FibreRow, LigamentForce, LigamentLaw,
};
pub use mesh::{check_mesh, read_stl, Mesh, MeshReport};
pub use model_contact::{ContactResult, ContactWorkspace, MeshFrame, ModelContact, ModelPair};

use std::path::PathBuf;

/// Errors of this crate; each names the file, line or element at fault.
#[derive(Debug, thiserror::Error)]
pub enum TissueError {
    /// A file cannot be read.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The system's reason.
        #[source]
        source: std::io::Error,
    },
    /// A line of a file cannot be parsed.
    #[error("{path}: line {line}: {message}")]
    Parse {
        /// The file.
        path: PathBuf,
        /// The line (1-based).
        line: usize,
        /// What is wrong.
        message: String,
    },
    /// A mesh is unusable.
    #[error("mesh {mesh}: {message}")]
    Mesh {
        /// The mesh (file or name).
        mesh: String,
        /// What is wrong.
        message: String,
    },
    /// The model's tissue description is inconsistent.
    #[error("model: {0}")]
    Model(String),
    /// A parameter or option is out of its range.
    #[error("invalid parameter {name} = {value}: {message}")]
    Parameter {
        /// The parameter, as its struct names it.
        name: String,
        /// Its value.
        value: f64,
        /// What it must be.
        message: String,
    },
}
