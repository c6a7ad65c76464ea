//! The pipeline's error: the library crates' errors with what the pipeline
//! was doing, and the user's mistakes it finds itself.

use std::path::{Path, PathBuf};

/// Why a pipeline command could not run to its end.
#[derive(Debug, thiserror::Error)]
pub enum PipelineError {
    /// A file or folder could not be read, written, created or renamed.
    #[error("{action} {}", path.display())]
    Io {
        /// What was being done ("writing", "renaming", ...).
        action: &'static str,
        /// The file or folder.
        path: PathBuf,
        /// The system's reason.
        #[source]
        source: std::io::Error,
    },
    /// The request itself cannot be met: a folder or trial that does not
    /// exist, an output path that cannot hold the results, a bad setting.
    #[error("{0}")]
    Input(String),
    /// A step failed in a library crate; `context` says which step, the
    /// source why.
    #[error("{context}")]
    Step {
        /// The step, naming its file or trial.
        context: String,
        /// The library's error.
        #[source]
        source: Box<dyn std::error::Error + Send + Sync + 'static>,
    },
}

/// The pipeline's result.
pub type Result<T, E = PipelineError> = std::result::Result<T, E>;

/// Puts a library error under the step that met it.
pub trait ResultExt<T> {
    /// The error as the cause of a [`PipelineError::Step`] described by `context`.
    fn step<C: Into<String>>(self, context: impl FnOnce() -> C) -> Result<T>;
}

impl<T, E: std::error::Error + Send + Sync + 'static> ResultExt<T> for std::result::Result<T, E> {
    fn step<C: Into<String>>(self, context: impl FnOnce() -> C) -> Result<T> {
        self.map_err(|e| PipelineError::Step {
            context: context().into(),
            source: Box::new(e),
        })
    }
}

/// The I/O error of `action` on `path`.
pub(crate) fn io(
    action: &'static str,
    path: &Path,
) -> impl FnOnce(std::io::Error) -> PipelineError {
    let path = path.to_path_buf();
    move |source| PipelineError::Io {
        action,
        path,
        source,
    }
}
