//! Muscles for recruitment (docs/method.md section 7): strength with a rigid tendon
//! and volume weights ([`strength`]), the coordinates a muscle spans and the
//! pipeline's layouts ([`layout`]), and the per-frame problem for
//! genu-recruitment: moment arms and free reaction directions in C and D,
//! reserves, and the generalised forces r ([`assembly`]).
//!
//! Moment arms are an input (model coordinates x muscles, OpenSim's sign
//! -dl/dq), so any path model can supply them.

pub mod assembly;
pub mod layout;
pub mod millard;
pub mod paths;
pub mod strength;

pub use assembly::{assemble, recruit, unpack, Coupled, FrameInput, Layout, Recruited, Reserve};
pub use layout::{joint_coordinates, layout_with_held, spanned_coordinates};
pub use paths::{muscle_state, MuscleState};
pub use strength::{strength, volume, Fibre, Strength, StrengthModel, SPECIFIC_TENSION};

/// Why a frame's problem cannot be built or solved.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MuscleError {
    /// An input has the wrong length.
    #[error("{what}: {found} given, {expected} expected")]
    Dimension {
        /// Which input.
        what: &'static str,
        /// Length expected.
        expected: usize,
        /// Length given.
        found: usize,
    },
    /// The layout breaks its rules (an index outside the model, a free reaction or reserve without equation, a coordinate coupled twice).
    #[error("layout: {0}")]
    Layout(String),
    /// The recruitment problem cannot be built or solved.
    #[error(transparent)]
    Recruit(#[from] genu_recruitment::RecruitError),
}
