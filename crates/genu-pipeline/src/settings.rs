//! The FDK settings every command that runs FDK shares: overrides of
//! [`FdkOptions`]' defaults (the only defaults), checked before a run.

use genu_fdk::FdkOptions;
use genu_passive::PatellaMode;

use crate::{PipelineError, Result};

/// What the user asked to change in [`FdkOptions::default`]; `None` keeps
/// the library's value.
#[derive(Debug, Clone, Default)]
pub struct FdkSettings {
    /// The 12-DOF knee (elastic patellar tendon) instead of the rigid tendon.
    pub elastic_tendon: bool,
    /// Force tolerance of the FDK residual (N).
    pub force_tolerance: Option<f64>,
    /// Moment tolerance of the FDK residual (N m).
    pub moment_tolerance: Option<f64>,
    /// Fraction of the contact load beyond which the tolerances grow.
    pub relative_tolerance: Option<f64>,
    /// Newton iterations per frame at most.
    pub max_iterations: Option<usize>,
    /// Wall time per frame at most (s).
    pub frame_time_limit: Option<f64>,
    /// Worker threads; None: all cores.
    pub threads: Option<usize>,
}

impl FdkSettings {
    /// The library's options with these overrides; an error names a setting
    /// that is not a positive finite number.
    pub fn options(&self) -> Result<FdkOptions> {
        let mut o = FdkOptions::default();
        let positive = |name: &str, v: Option<f64>, into: &mut f64| -> Result<()> {
            match v {
                Some(v) if !(v.is_finite() && v > 0.0) => Err(PipelineError::Input(format!(
                    "{name} must be a positive number, not {v}"
                ))),
                Some(v) => {
                    *into = v;
                    Ok(())
                }
                None => Ok(()),
            }
        };
        positive(
            "the force tolerance",
            self.force_tolerance,
            &mut o.newton.force_tolerance,
        )?;
        positive(
            "the moment tolerance",
            self.moment_tolerance,
            &mut o.newton.moment_tolerance,
        )?;
        positive(
            "the relative tolerance",
            self.relative_tolerance,
            &mut o.newton.relative_tolerance,
        )?;
        if let Some(limit) = self.frame_time_limit {
            let mut seconds = 0.0;
            positive("the frame time limit", Some(limit), &mut seconds)?;
            o.newton.time_limit = Some(std::time::Duration::from_secs_f64(seconds));
        }
        match self.max_iterations {
            Some(0) => {
                return Err(PipelineError::Input(
                    "the iteration limit must be at least 1".into(),
                ))
            }
            Some(n) => o.newton.max_iterations = n,
            None => {}
        }
        if self.elastic_tendon {
            o.patella = PatellaMode::ElasticTendon;
        }
        Ok(o)
    }

    /// The worker threads a run uses.
    pub fn thread_count(&self) -> usize {
        self.threads.unwrap_or_else(rayon::current_num_threads)
    }

    /// The thread pool of a run.
    pub(crate) fn pool(&self) -> Result<rayon::ThreadPool> {
        rayon::ThreadPoolBuilder::new()
            .num_threads(self.threads.unwrap_or(0))
            .build()
            .map_err(|e| PipelineError::Input(format!("thread pool: {e}")))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Without overrides the options are the library's; a bad value is an
    /// error naming the setting.
    #[test]
    fn defaults_are_the_librarys_and_bad_values_are_errors() {
        let o = FdkSettings::default().options().expect("defaults");
        let d = FdkOptions::default();
        assert_eq!(o.newton.time_limit, d.newton.time_limit);
        assert_eq!(o.newton.force_tolerance, d.newton.force_tolerance);
        assert_eq!(o.newton.max_iterations, d.newton.max_iterations);
        let s = FdkSettings {
            frame_time_limit: Some(2.5),
            ..Default::default()
        };
        assert_eq!(
            s.options().expect("2.5 s").newton.time_limit,
            Some(std::time::Duration::from_millis(2500))
        );
        let bad = FdkSettings {
            frame_time_limit: Some(-1.0),
            ..Default::default()
        };
        let e = bad.options().expect_err("an error").to_string();
        assert!(e.contains("frame time limit"), "{e}");
    }
}
