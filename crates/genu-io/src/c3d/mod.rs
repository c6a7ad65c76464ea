//! C3D files: markers (POINT), analog channels (ANALOG) and force plates
//! (FORCE_PLATFORM types 2 and 4), read and written by hand so that optional
//! parameters may be absent, empty or odd (ezc3d, btk, Vicon, Motion Analysis
//! files all differ there), and every failure names the frame or parameter.
//!
//! Reading supports Intel, DEC and MIPS processor types, integer and float
//! data. Writing produces Intel float files with POINT:UNITS "mm".

mod params;
mod read;
mod write;

pub use params::{ParamValue, Parameter, Parameters};
pub use read::{read_c3d, read_c3d_bytes};
pub use write::{plate_channels_from_reaction, write_c3d, write_c3d_bytes};

use crate::{AnalogData, ForcePlate, MarkerData, PlateGeometry};

/// Everything a trial's C3D holds that the pipeline uses, as [`read_c3d`] returns it
/// ([`write_c3d`] takes the markers, analog channels and plate geometry).
#[derive(Clone, Debug)]
pub struct C3dTrial {
    /// Markers in metres (POINT:UNITS and POINT:SCALE applied).
    pub markers: MarkerData,
    /// Analog channels after ANALOG scale, offset and general scale (file units).
    pub analog: AnalogData,
    /// FORCE_PLATFORM geometry per plate (m).
    pub plates: Vec<PlateGeometry>,
    /// Ground reaction on the subject per plate of `plates`, at the analog rate,
    /// COP held where the vertical force is zero (named FP1, FP2, ... by plate number).
    pub forces: Vec<ForcePlate>,
    /// Plates of FORCE_PLATFORM that could not be used (unsupported type,
    /// inconsistent parameters), each naming the plate; the rest of the file is read.
    pub plate_errors: Vec<String>,
    /// All parameters as read.
    pub parameters: Parameters,
}
