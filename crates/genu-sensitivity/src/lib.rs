//! Global sensitivity analysis for genu's studies: which uncertain model
//! parameters decide a predicted measure.
//!
//! A [`ParameterSpace`] states the parameters and their distributions (a
//! TOML file); a [`SamplePlan`] (Saltelli or Latin hypercube) gives each run
//! its point, row by row, so that a study splits into shards
//! ([`SamplePlan::shard`]) whose rows equal those of the whole; the outputs
//! of the rows give Sobol indices ([`sobol_indices`]), PRCC ([`prcc`]) and
//! bands ([`band`]); [`noise::standard_normal`] gives a row its own random
//! draws. The method is in docs/method.md section 11.

pub mod indices;
pub mod noise;
pub mod plan;
pub mod space;
pub mod summary;

pub use indices::{prcc, sobol_indices, SobolIndices};
pub use plan::{Role, SamplePlan};
pub use space::{Distribution, Parameter, ParameterSpace};
pub use summary::{band, Band};

/// What can go wrong in a study's set-up or statistics.
#[derive(Debug, thiserror::Error)]
pub enum SensitivityError {
    /// The parameter space is not valid.
    #[error("parameter space: {message}")]
    Space {
        /// What is wrong, naming the parameter.
        message: String,
    },
    /// A file could not be read or parsed.
    #[error("{}: {message}", path.display())]
    File {
        /// The file.
        path: std::path::PathBuf,
        /// What is wrong.
        message: String,
    },
    /// The sample plan or its outputs are not valid.
    #[error("sample plan: {message}")]
    Plan {
        /// What is wrong.
        message: String,
    },
}
