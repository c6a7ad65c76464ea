//! The musculoskeletal model: bodies, joints and coordinates, markers,
//! muscle-tendon units, ligament bundles, wrap objects and cartilage contact
//! meshes. Immutable after loading; algorithms live in other crates and take
//! `&Model`.
//!
//! Files: OpenSim `.osim` import ([`osim`]) and the project's own TOML
//! format ([`format`]), a folder with `model.toml` and binary STL meshes.

pub mod format;
pub mod function;
pub mod mesh;
pub mod model;
pub mod osim;
mod validate;
pub mod xml;

pub use function::Function;
pub use mesh::TriangleMesh;
pub use model::*;
