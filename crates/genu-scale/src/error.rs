use std::path::PathBuf;

/// Why a model could not be scaled. Every variant names the file, setting,
/// measurement, marker or body concerned.
#[derive(Debug, thiserror::Error)]
pub enum ScaleError {
    /// A file could not be read.
    #[error("{file}: cannot read: {source}")]
    Io {
        /// The file.
        file: PathBuf,
        /// What the system said.
        source: std::io::Error,
    },
    /// A settings or marker set file is malformed or impossible.
    #[error("{file}: {message}")]
    Settings {
        /// The file.
        file: PathBuf,
        /// What is wrong, with the element or line.
        message: String,
    },
    /// The settings name a body the model lacks.
    #[error("{context} names body '{body}', which the model lacks")]
    UnknownBody {
        /// Where the settings name it.
        context: String,
        /// The body.
        body: String,
    },
    /// A measurement names a marker the model lacks.
    #[error("measurement '{measurement}': marker '{marker}' is not a marker of the model")]
    UnknownMarker {
        /// The measurement.
        measurement: String,
        /// The marker.
        marker: String,
    },
    /// A measurement names a marker the standing trial lacks.
    #[error(
        "measurement '{measurement}': marker '{marker}' is missing from the standing trial {trial}"
    )]
    MissingInTrial {
        /// The measurement.
        measurement: String,
        /// The marker.
        marker: String,
        /// The trial.
        trial: String,
    },
    /// A pair's markers are never seen together in the time range.
    #[error("measurement '{measurement}': markers '{a}' and '{b}' are never both seen in {trial} between {t0} and {t1} s")]
    NoData {
        /// The measurement.
        measurement: String,
        /// First marker.
        a: String,
        /// Second marker.
        b: String,
        /// The trial.
        trial: String,
        /// Start of the frames searched (s).
        t0: f64,
        /// End of the frames searched (s).
        t1: f64,
    },
    /// A marker pair whose distance is zero (a ratio cannot be formed).
    #[error("measurement '{measurement}': the marker pair ('{a}', '{b}') has zero length {on}")]
    ZeroLength {
        /// The measurement.
        measurement: String,
        /// First marker.
        a: String,
        /// Second marker.
        b: String,
        /// "on the model" or "in" the trial.
        on: String,
    },
    /// The subject's mass is not a positive number (kg).
    #[error("the subject's mass must be positive and finite, not {0} kg")]
    Mass(f64),
    /// The model's bodies weigh nothing.
    #[error("the model's bodies have no mass to scale to the subject's")]
    NoMass,
    /// The time range misses the trial.
    #[error("{trial}: time range {t0}-{t1} s: {message}")]
    TimeRange {
        /// The trial.
        trial: String,
        /// Start (s).
        t0: f64,
        /// End (s).
        t1: f64,
        /// What is wrong.
        message: String,
    },
    /// The scaled model does not check out.
    #[error("the scaled model is inconsistent: {0}")]
    Model(#[from] genu_model::ModelError),
    /// A muscle or ligament path cannot be evaluated.
    #[error("muscle and ligament paths: {0}")]
    Path(#[from] genu_kinematics::path::PathError),
    /// The static fit of marker placement failed.
    #[error("marker placement: {0}")]
    Placement(#[from] genu_mko::MkoError),
}
