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
    /// CPU time per frame at most (s, the solving thread's).
    pub frame_time_limit: Option<f64>,
    /// Worker threads; None: all cores.
    pub threads: Option<usize>,
}

impl FdkSettings {
    /// The library's options with these overrides, validated
    /// ([`FdkOptions::validate`]): an error names a bad setting.
    pub fn options(&self) -> Result<FdkOptions> {
        let mut o = FdkOptions::default();
        let n = &mut o.newton;
        for (value, into) in [
            (self.force_tolerance, &mut n.force_tolerance),
            (self.moment_tolerance, &mut n.moment_tolerance),
            (self.relative_tolerance, &mut n.relative_tolerance),
        ] {
            if let Some(v) = value {
                *into = v;
            }
        }
        if let Some(limit) = self.frame_time_limit {
            // A duration holds no negative or non-finite time: checked where
            // the seconds become one.
            let t = std::time::Duration::try_from_secs_f64(limit).map_err(|_| {
                PipelineError::Input(format!(
                    "the frame time limit must be a positive number of seconds, not {limit}"
                ))
            })?;
            n.time_limit = Some(t);
        }
        if let Some(m) = self.max_iterations {
            n.max_iterations = m;
        }
        if self.elastic_tendon {
            o.patella = PatellaMode::ElasticTendon;
        }
        o.validate()
            .map_err(|e| PipelineError::Input(format!("FDK settings: {e}")))?;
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
        for (bad, field) in [
            (
                FdkSettings {
                    force_tolerance: Some(f64::NAN),
                    ..Default::default()
                },
                "newton.force_tolerance = NaN",
            ),
            (
                FdkSettings {
                    max_iterations: Some(0),
                    ..Default::default()
                },
                "newton.max_iterations = 0",
            ),
            (
                FdkSettings {
                    frame_time_limit: Some(0.0),
                    ..Default::default()
                },
                "newton.time_limit",
            ),
        ] {
            let e = bad.options().expect_err("an error").to_string();
            assert!(e.contains(field), "{e}");
        }
    }
}
