use std::path::PathBuf;

/// Why a model could not be scaled. Every variant names the file, setting,
/// measurement, marker or body concerned.
#[derive(Debug, thiserror::Error)]
pub enum ScaleError {
    #[error("{file}: cannot read: {source}")]
    Io {
        file: PathBuf,
        source: std::io::Error,
    },
    #[error("{file}: {message}")]
    Settings { file: PathBuf, message: String },
    #[error("{context} names body '{body}', which the model lacks")]
    UnknownBody { context: String, body: String },
    #[error("measurement '{measurement}': marker '{marker}' is not a marker of the model")]
    UnknownMarker { measurement: String, marker: String },
    #[error(
        "measurement '{measurement}': marker '{marker}' is missing from the standing trial {trial}"
    )]
    MissingInTrial {
        measurement: String,
        marker: String,
        trial: String,
    },
    #[error("measurement '{measurement}': markers '{a}' and '{b}' are never both seen in {trial} between {t0} and {t1} s")]
    NoData {
        measurement: String,
        a: String,
        b: String,
        trial: String,
        t0: f64,
        t1: f64,
    },
    #[error("measurement '{measurement}': the marker pair ('{a}', '{b}') has zero length {on}")]
    ZeroLength {
        measurement: String,
        a: String,
        b: String,
        on: String,
    },
    #[error("the subject's mass must be positive and finite, not {0} kg")]
    Mass(f64),
    #[error("the model's bodies have no mass to scale to the subject's")]
    NoMass,
    #[error("{trial}: time range {t0}-{t1} s: {message}")]
    TimeRange {
        trial: String,
        t0: f64,
        t1: f64,
        message: String,
    },
    #[error("the scaled model is inconsistent: {0}")]
    Model(#[from] genu_model::ModelError),
    #[error("muscle and ligament paths: {0}")]
    Path(#[from] genu_kinematics::path::PathError),
    #[error("marker placement: {0}")]
    Placement(#[from] genu_mko::MkoError),
}
