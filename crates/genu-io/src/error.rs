use std::path::PathBuf;

/// A file could not be read or written. Every variant names the file and, where
/// it applies, the place in it (line, frame, parameter, element).
#[derive(Debug, thiserror::Error)]
pub enum IoError {
    /// The file cannot be opened, read or written.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The underlying I/O error.
        source: std::io::Error,
    },
    /// The content is wrong or incomplete; `location` says where (e.g. "frame 12",
    /// "line 7, marker 'R.Knee'", "parameter FORCE_PLATFORM:CORNERS").
    #[error("{path}: {location}: {message}")]
    Format {
        /// The file.
        path: PathBuf,
        /// Where in the file (line, frame, parameter, element).
        location: String,
        /// What is wrong there.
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
    /// The low-pass cut-off is not positive or not below the Nyquist frequency.
    #[error(
        "cut-off {cutoff_hz} Hz must be positive and below the Nyquist frequency {nyquist_hz} Hz"
    )]
    CutOff {
        /// Cut-off asked for (Hz).
        cutoff_hz: f64,
        /// Half the sampling rate (Hz).
        nyquist_hz: f64,
    },
    /// The sampling rate (Hz) is not positive or not finite.
    #[error("sampling rate {0} Hz must be positive and finite")]
    Rate(f64),
    /// A sample to filter is NaN or infinite.
    #[error("sample {index} is not finite ({value}); filter each gap-free segment on its own")]
    NotFinite {
        /// Index of the sample.
        index: usize,
        /// Its value.
        value: f64,
    },
    /// Too few samples for the operation.
    #[error("{what}: {n} samples given, at least {min} needed")]
    TooShort {
        /// What was asked (the operation).
        what: &'static str,
        /// Samples given.
        n: usize,
        /// Samples needed.
        min: usize,
    },
    /// Arguments the tool cannot use, with the reason.
    #[error("{0}")]
    Invalid(String),
}
