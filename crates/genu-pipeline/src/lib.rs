//! The runs behind the `genu` command line, so that the binary only parses
//! arguments:
//!
//! - [`models`]: a model folder or the embedded default (Lenhart 2015), and
//!   the model a trial folder names;
//! - [`settings`]: the FDK settings every FDK command shares (overrides of
//!   [`genu_fdk::FdkOptions`]' defaults, which stay the only defaults);
//! - [`jobs`]: calibration and MKO of a trial folder, FDK jobs run in
//!   parallel, the per-trial files;
//! - [`trial`]: `genu run` and `genu fdk` on one trial folder;
//! - [`main_job`]: every trial folder, the evaluation, the dynamic-MRI and
//!   fluoroscopy validations, `run.toml` and the report;
//! - [`dynamic_mri`]: `genu validate dynamic-mri`;
//! - [`fluoroscopy`]: `genu validate fluoroscopy`, the implant pose of a
//!   gait trial's cycles against the fluoroscopy recorded with it;
//! - [`jam`]: `genu validate jam`, OpenSim-JAM's ForsimTool cases, and
//!   [`jam_walking`], its COMAK walk;
//! - [`mko`]: `genu mko` on one trial folder;
//! - [`mko_results`]: MKO results read back for `genu fdk` and `genu recruit`;
//! - [`sensitivity`]: `genu sensitivity`, a global sensitivity study of one
//!   trial's FDK outputs, in shards and merged;
//! - [`report`]: `genu report`, with the reference the results name;
//! - [`results`]: atomic results folders (written aside, marked incomplete,
//!   renamed into place when complete);
//! - [`summary`]: flagged frames and the outcome a command's exit code
//!   reports;
//! - [`log`]: `--quiet` and `--verbose`.

pub mod dynamic_mri;
mod error;
pub mod fluoroscopy;
pub mod jam;
pub mod jam_walking;
pub mod jobs;
pub mod log;
pub mod main_job;
pub mod mko;
pub mod mko_results;
pub mod models;
pub mod report;
pub mod results;
pub mod sensitivity;
pub mod settings;
pub mod summary;
pub mod trial;

pub use error::{PipelineError, Result, ResultExt};
pub use settings::FdkSettings;
pub use summary::Outcome;
