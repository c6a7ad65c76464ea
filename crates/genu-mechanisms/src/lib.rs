//! The classic knee mechanisms of docs/method.md section 10 as small, exact models.
//!
//! * [`davies`]: a generic statics solver by the Davies cut-set method
//!   (action graph -> cut-set matrix -> unit network action matrix ->
//!   primary/secondary partition), used by the four-bar and usable by any
//!   other rigid-body network.
//! * [`four_bar`]: the sagittal cross four-bar (cruciates as links):
//!   Freudenstein positions, Davies statics, an independent Newton-Euler
//!   check and the elastic correction.
//! * [`sphere_fit`]: least-squares sphere fitting (algebraic start, geometric
//!   Gauss-Newton refinement).
//! * [`spatial`]: the one-DOF spatial knee mechanism from the feature points
//!   (product of exponentials, isometric ACL), ligament lengths, rotation and
//!   static equilibrium.
//! * [`six_dof`]: ligament lengths, strains and moment arms about the
//!   instantaneous helical axis along a six-DOF tibial path.
//!
//! SI units inside (m, N, rad); the tables at the edges are in mm and deg.

// `!(x > 0.0)` is used on purpose: it also rejects NaN.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

pub mod data;
pub mod davies;
pub mod four_bar;
pub mod poe;
pub mod six_dof;
pub mod spatial;
pub mod sphere_fit;
pub mod table;

pub use table::Table;

/// Everything that can go wrong in this crate, naming the file, line,
/// mechanism or angle concerned.
#[derive(Debug, thiserror::Error)]
pub enum MechError {
    /// A data file's line is malformed.
    #[error("{file}:{line}: {msg}")]
    Data {
        /// The file.
        file: String,
        /// Line number (1-based; 0 for the file as a whole).
        line: usize,
        /// What is wrong.
        msg: String,
    },
    /// The action graph is malformed (too few bodies, a coupling to an unknown body, a wrong wrench dimension).
    #[error("action graph: {0}")]
    Graph(String),
    /// The mechanism cannot be assembled at a flexion angle.
    #[error("{mechanism} does not assemble at {angle_deg:.3} deg: {why}")]
    Assembly {
        /// Which mechanism.
        mechanism: &'static str,
        /// The flexion angle (deg).
        angle_deg: f64,
        /// Why.
        why: String,
    },
    /// The position solve did not converge at a flexion angle.
    #[error("{mechanism}: no convergence at {angle_deg:.3} deg (residual {residual:.3e})")]
    NoConvergence {
        /// Which mechanism.
        mechanism: &'static str,
        /// The flexion angle (deg).
        angle_deg: f64,
        /// The residual left (NaN when the solver has none to report).
        residual: f64,
    },
    /// A linear system is singular.
    #[error("{what}: {why}")]
    Singular {
        /// What was solved.
        what: String,
        /// Why.
        why: String,
    },
    /// A CSV file cannot be read or written.
    #[error("{path}: {source}")]
    Csv {
        /// The file.
        path: String,
        /// The CSV error.
        source: csv::Error,
    },
    /// A file cannot be read or written.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: String,
        /// The underlying I/O error.
        source: std::io::Error,
    },
}

/// This crate's result type.
pub type Result<T> = std::result::Result<T, MechError>;

/// Millimetres per metre, for the table edges.
pub const MM: f64 = 1e3;
