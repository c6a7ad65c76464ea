//! Evaluation: the clinical measures of the knee from body poses, and their
//! comparison with imaging references.

pub mod dynamic_mri;
pub mod evaluation;
pub mod fluoroscopy;
pub mod measures;

pub use measures::{clinical_measures, ClinicalMeasures, Patellar, Tibiofemoral};
