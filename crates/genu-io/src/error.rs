use std::path::PathBuf;

/// A file could not be read or written. Every variant names the file and, where
/// it applies, the place in it (line, frame, parameter, element).
#[derive(Debug, thiserror::Error)]
pub enum IoError {
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    /// The content is wrong or incomplete; `location` says where (e.g. "frame 12",
    /// "line 7, marker 'R.Knee'", "parameter FORCE_PLATFORM:CORNERS").
    #[error("{path}: {location}: {message}")]
    Format {
        path: PathBuf,
        location: String,
        message: String,
    },
}

impl IoError {
    pub(crate) fn format(
        path: &std::path::Path,
        location: impl Into<String>,
        message: impl Into<String>,
    ) -> Self {
        IoError::Format {
            path: path.to_path_buf(),
            location: location.into(),
            message: message.into(),
        }
    }
    pub(crate) fn io(path: &std::path::Path, source: std::io::Error) -> Self {
        IoError::Io {
            path: path.to_path_buf(),
            source,
        }
    }
}

/// A signal tool was given arguments it cannot honour.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum SignalError {
    #[error(
        "cut-off {cutoff_hz} Hz must be positive and below the Nyquist frequency {nyquist_hz} Hz"
    )]
    CutOff { cutoff_hz: f64, nyquist_hz: f64 },
    #[error("sampling rate {0} Hz must be positive and finite")]
    Rate(f64),
    #[error("sample {index} is not finite ({value}); filter each gap-free segment on its own")]
    NotFinite { index: usize, value: f64 },
    #[error("{what}: {n} samples given, at least {min} needed")]
    TooShort {
        what: &'static str,
        n: usize,
        min: usize,
    },
    #[error("{0}")]
    Invalid(String),
}
