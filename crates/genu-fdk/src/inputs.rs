//! Prescribed muscle inputs: a muscle's activation or total force given per
//! frame instead of its tone (OpenSim-JAM ForsimTool's actuator inputs: a
//! muscle's control, activation or force over time), with no muscle
//! recruited.

use crate::{Fdk, FdkError};

/// What is prescribed for one muscle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum MuscleInput {
    /// Its activation, instead of [`crate::FdkOptions::tone`]: force
    /// activation x strength plus the passive force.
    Activation(f64),
    /// Its total force (N), passive force included.
    Force(f64),
}

impl Fdk {
    /// Checks a frame's prescribed muscle inputs (model muscle index and
    /// input): only without recruitment (`FdkOptions::recruited =
    /// Some(vec![])`), since a prescribed muscle is no recruitment variable;
    /// indices in the model, activations in [0, 1], forces finite.
    pub(crate) fn check_muscle_inputs(
        &self,
        inputs: &[(usize, MuscleInput)],
    ) -> Result<(), FdkError> {
        let nm = self.knee.model.muscles.len();
        if !inputs.is_empty() && !self.rows.is_empty() {
            return Err(FdkError::Model(
                "prescribed muscle inputs need recruitment off (no recruited coordinate)".into(),
            ));
        }
        if let Some((m, _)) = inputs.iter().find(|(m, _)| *m >= nm) {
            return Err(FdkError::Input(format!(
                "muscle index {m} of a prescribed input: the model has {nm} muscles"
            )));
        }
        if let Some((m, i)) = inputs.iter().find(|(_, i)| match i {
            MuscleInput::Activation(a) => !(0.0..=1.0).contains(a),
            MuscleInput::Force(f) => !f.is_finite(),
        }) {
            return Err(FdkError::Input(format!(
                "muscle '{}': prescribed {i:?} is not a finite force or an activation in [0, 1]",
                self.knee.model.muscles[*m].name
            )));
        }
        Ok(())
    }
}

/// The force muscle `m` has besides the recruited one, with passive force
/// `passive` and strength `strength` (N): its prescribed input, else the tone.
/// A fibre pulls: passive + a N is kept at or above zero, as OpenSim's
/// rigid-tendon Millard muscle saturates its damping (the passive force of
/// genu_muscle's Millard2012 model includes the fibre damping, negative
/// while shortening; with the other models both terms are nonnegative).
pub(crate) fn fixed_force(
    inputs: &[(usize, MuscleInput)],
    tone: f64,
    m: usize,
    passive: f64,
    strength: f64,
) -> f64 {
    match inputs.iter().find(|(i, _)| *i == m) {
        Some((_, MuscleInput::Activation(a))) => pulling(passive + a * strength),
        Some((_, MuscleInput::Force(f))) => *f,
        None => pulling(passive + tone * strength),
    }
}

/// `f` kept at or above zero (NaN stays NaN).
fn pulling(f: f64) -> f64 {
    if f < 0.0 {
        0.0
    } else {
        f
    }
}

/// Muscle `m`'s activation, `recruited` its recruited part: a prescribed
/// activation, NaN for a prescribed force, else recruited + tone.
pub(crate) fn fixed_activation(
    inputs: &[(usize, MuscleInput)],
    tone: f64,
    m: usize,
    recruited: f64,
) -> f64 {
    match inputs.iter().find(|(i, _)| *i == m) {
        Some((_, MuscleInput::Activation(a))) => *a,
        Some((_, MuscleInput::Force(_))) => f64::NAN,
        None => recruited + tone,
    }
}
