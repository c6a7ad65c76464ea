use std::path::PathBuf;

/// Why a trial could not be set up or processed. Every variant names the file,
/// trial, marker or coordinate concerned.
#[derive(Debug, thiserror::Error)]
pub enum MkoError {
    #[error(transparent)]
    Io(#[from] genu_io::IoError),
    #[error("{file}: {message}")]
    Config { file: PathBuf, message: String },
    /// Names used by the trial that the marker set lacks; both name sets are
    /// listed so that the user can write the `[rename]` table.
    #[error("{context}: marker(s) {missing:?} are not in the marker set.\n  marker set ({n_set}): {set:?}\n  trial file ({n_file}): {file:?}\n  (map names with [rename] or list them in ignore_markers in trial.toml)", n_set = set.len(), n_file = file.len())]
    UnknownMarkers {
        context: String,
        missing: Vec<String>,
        set: Vec<String>,
        file: Vec<String>,
    },
    #[error("marker set: marker '{marker}' is on body '{body}', which the model lacks")]
    UnknownBody { marker: String, body: String },
    #[error("{context}: coordinate '{name}' is not in the model")]
    UnknownCoordinate { context: String, name: String },
    #[error("coupling of '{coordinate}': {message}")]
    Coupling { coordinate: String, message: String },
    #[error("standing trial '{trial}': {message}")]
    Calibration { trial: String, message: String },
    #[error("trial '{trial}': {message}")]
    Trial { trial: String, message: String },
    #[error(transparent)]
    Signal(#[from] genu_io::SignalError),
}
