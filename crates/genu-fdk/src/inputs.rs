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
    /// Prescribes muscles' inputs (model muscle index and input) for the
    /// frames solved next, replacing those set before; the other muscles
    /// keep the tone. Only without recruitment (`FdkOptions::recruited =
    /// Some(vec![])`): a prescribed muscle is no recruitment variable.
    pub fn set_muscle_inputs(&mut self, inputs: Vec<(usize, MuscleInput)>) -> Result<(), FdkError> {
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
        self.muscle_inputs = inputs;
        Ok(())
    }

    /// The force muscle `m` has besides the recruited one, with passive force
    /// `passive` and strength `strength` (N): its prescribed input, else the tone.
    pub(crate) fn fixed_force(&self, m: usize, passive: f64, strength: f64) -> f64 {
        match self.muscle_inputs.iter().find(|(i, _)| *i == m) {
            Some((_, MuscleInput::Activation(a))) => passive + a * strength,
            Some((_, MuscleInput::Force(f))) => *f,
            None => passive + self.options.tone * strength,
        }
    }

    /// Muscle `m`'s activation, `recruited` its recruited part: a prescribed
    /// activation, NaN for a prescribed force, else recruited + tone.
    pub(crate) fn fixed_activation(&self, m: usize, recruited: f64) -> f64 {
        match self.muscle_inputs.iter().find(|(i, _)| *i == m) {
            Some((_, MuscleInput::Activation(a))) => *a,
            Some((_, MuscleInput::Force(_))) => f64::NAN,
            None => recruited + self.options.tone,
        }
    }
}
