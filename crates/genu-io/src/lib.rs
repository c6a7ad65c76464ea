//! Trials in: marker trajectories and force plates from C3D and OpenSim files,
//! out again as C3D, TRC, MOT/STO and CSV, plus the signal tools that sit
//! between the lab and the MKO (zero-lag Butterworth, smoothed derivatives,
//! resampling of plate data, centre-of-pressure guard, gap handling).
//!
//! Everything in memory is SI (m, N, N m, s) in the lab frame of the file;
//! millimetres and degrees appear only when a file format says so.
//!
//! A trial as the MKO and inverse dynamics take it:
//!
//! ```no_run
//! use genu_io::{c3d, signal};
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! let trial = c3d::read_c3d("trials/synthetic_lunges/lunge_45.c3d")?;
//! let mut markers = trial.markers;
//! // Short gaps (here up to 10 frames) filled; longer ones stay missing (weight 0).
//! signal::fill_marker_gaps(&mut markers, 10);
//! let cut = signal::CutOffs::default();
//! let smooth = signal::lowpass_markers(&markers, cut.markers_hz)?;
//! // The plate at the marker frames, anti-aliased, COP held below 20 N.
//! let grf = signal::resample_plate(&trial.forces[0], &smooth.times, cut.forces_hz, signal::DEFAULT_COP_THRESHOLD_N)?;
//! # let _ = grf; Ok(()) }
//! ```

pub mod c3d;
pub mod check;
pub mod csv;
mod data;
mod error;
pub mod opensim;
pub mod signal;

pub use data::{AnalogData, ForcePlate, MarkerData, PlateGeometry, Vec3};
pub use error::{IoError, SignalError};

/// What a motion-capture file holds for a trial: markers, and the ground
/// reactions recorded with them (C3D plates; none for TRC, whose reactions
/// come from an ExternalLoads file).
#[derive(Clone, Debug)]
pub struct Recording {
    /// Markers in metres, in the file's lab axes.
    pub markers: MarkerData,
    /// Ground reaction on the subject per usable plate, in the file's lab axes.
    pub plates: Vec<ForcePlate>,
    /// Plates that could not be used, each naming the plate and why.
    pub plate_errors: Vec<String>,
}

/// A motion-capture file, its format chosen by extension (.c3d or .trc). A
/// new marker file format is one more arm here and a reader in this crate.
pub fn read_recording(path: impl AsRef<std::path::Path>) -> Result<Recording, IoError> {
    let path = path.as_ref();
    match path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase)
        .as_deref()
    {
        Some("c3d") => {
            let t = c3d::read_c3d(path)?;
            Ok(Recording {
                markers: t.markers,
                plates: t.forces,
                plate_errors: t.plate_errors,
            })
        }
        Some("trc") => Ok(Recording {
            markers: opensim::read_trc(path)?,
            plates: Vec::new(),
            plate_errors: Vec::new(),
        }),
        _ => Err(IoError::format(
            path,
            "file name",
            "expected a .c3d or .trc file",
        )),
    }
}

/// Markers from a C3D or TRC file, chosen by extension.
pub fn read_markers(path: impl AsRef<std::path::Path>) -> Result<MarkerData, IoError> {
    Ok(read_recording(path)?.markers)
}
