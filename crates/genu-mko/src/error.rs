use std::path::PathBuf;

/// Why a trial could not be set up or processed. Every variant names the file,
/// trial, marker or coordinate concerned.
#[derive(Debug, thiserror::Error)]
pub enum MkoError {
    /// A trial file cannot be read.
    #[error(transparent)]
    Io(#[from] genu_io::IoError),
    /// trial.toml, a marker set file or a coupling table cannot be read or is wrong.
    #[error("{file}: {message}")]
    Config {
        /// The file.
        file: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// Names used by the trial that the marker set lacks; both name sets are
    /// listed so that the user can write the `[rename]` table.
    #[error("{context}: marker(s) {missing:?} are not in the marker set.\n  marker set ({n_set}): {set:?}\n  trial file ({n_file}): {file:?}\n  (map names with [rename] or list them in ignore_markers in trial.toml)", n_set = set.len(), n_file = file.len())]
    UnknownMarkers {
        /// The trial and file concerned.
        context: String,
        /// Trial labels (after `rename`) not in the marker set.
        missing: Vec<String>,
        /// Names of the marker set.
        set: Vec<String>,
        /// Labels of the trial file.
        file: Vec<String>,
    },
    /// A marker of the set is on a body the model lacks.
    #[error("marker set: marker '{marker}' is on body '{body}', which the model lacks")]
    UnknownBody {
        /// The marker.
        marker: String,
        /// The body it names.
        body: String,
    },
    /// A coordinate named in trial.toml is not in the model.
    #[error("{context}: coordinate '{name}' is not in the model")]
    UnknownCoordinate {
        /// Where it is named (e.g. `[mko] hold`).
        context: String,
        /// The coordinate.
        name: String,
    },
    /// A coupling curve cannot be used (coupled twice, a driver that is itself
    /// coupled, an invalid function).
    #[error("coupling of '{coordinate}': {message}")]
    Coupling {
        /// The coupled coordinate.
        coordinate: String,
        /// What is wrong.
        message: String,
    },
    /// The standing trial cannot be calibrated.
    #[error("standing trial '{trial}': {message}")]
    Calibration {
        /// The standing trial's name.
        trial: String,
        /// Why.
        message: String,
    },
    /// A trial's data cannot be used (no marker frames, plates that miss the
    /// markers' times, an unusable plate, a lab frame the data contradict, ...).
    #[error("trial '{trial}': {message}")]
    Trial {
        /// The trial's name.
        trial: String,
        /// Why.
        message: String,
    },
    /// A signal tool (filter, differentiation) refused the trial's data.
    #[error(transparent)]
    Signal(#[from] genu_io::SignalError),
}
