//! Evaluation: the knee's clinical measures (computed below the solvers,
//! in genu_kinematics::measures) compared with imaging references.

pub mod dynamic_mri;
pub mod evaluation;
pub mod fluoroscopy;

/// The clinical measures, as genu_kinematics computes them.
pub use genu_kinematics::measures;
pub use genu_kinematics::measures::{clinical_measures, ClinicalMeasures, Patellar, Tibiofemoral};
