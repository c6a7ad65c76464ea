//! The uncertain parameters of a study and their distributions, as a TOML file
//! states them:
//!
//! ```toml
//! [[parameter]]
//! name = "acl_reference_strain"
//! distribution = "uniform"
//! low = -0.04
//! high = 0.04
//!
//! [[parameter]]
//! name = "contact_modulus_scale"
//! distribution = "normal"
//! mean = 1.0
//! sd = 0.1
//! ```
//!
//! A parameter's value is drawn from a point of the unit interval by the
//! inverse of its cumulative distribution, so that one sample plan on the unit
//! cube serves every distribution. An optional `apply` table says what the
//! value acts on, in terms the study's runner defines (this crate keeps it
//! as written), e.g. `apply = { to = "ligament_stiffness", bundles = ["ACL*"] }`.

use std::path::Path;

use serde::Deserialize;
use statrs::distribution::{ContinuousCDF, Normal};

use crate::SensitivityError;

/// A parameter's distribution.
#[derive(Clone, Debug, PartialEq)]
pub enum Distribution {
    /// Every value in `[low, high]` equally likely.
    Uniform {
        /// Lower bound, in the parameter's unit.
        low: f64,
        /// Upper bound, in the parameter's unit.
        high: f64,
    },
    /// Gaussian with mean `mean` and standard deviation `sd`.
    Normal {
        /// Mean, in the parameter's unit.
        mean: f64,
        /// Standard deviation, in the parameter's unit.
        sd: f64,
    },
}

impl Distribution {
    /// The value at cumulative probability `u` in (0, 1).
    pub fn quantile(&self, u: f64) -> f64 {
        match *self {
            Distribution::Uniform { low, high } => low + u * (high - low),
            Distribution::Normal { mean, sd } => {
                // Validated on construction: sd > 0 and finite.
                Normal::new(mean, sd).map_or(mean, |n| n.inverse_cdf(u))
            }
        }
    }

    fn check(&self) -> Result<(), String> {
        match *self {
            Distribution::Uniform { low, high } => {
                if !(low.is_finite() && high.is_finite() && low < high) {
                    return Err(format!(
                        "uniform needs finite low < high, not low = {low}, high = {high}"
                    ));
                }
            }
            Distribution::Normal { mean, sd } => {
                if !(mean.is_finite() && sd.is_finite() && sd > 0.0) {
                    return Err(format!(
                        "normal needs a finite mean and a positive finite sd, not mean = {mean}, sd = {sd}"
                    ));
                }
            }
        }
        Ok(())
    }
}

/// One uncertain parameter.
#[derive(Clone, Debug, PartialEq)]
pub struct Parameter {
    /// The name the study's runner knows it by (and the outputs print).
    pub name: String,
    /// Its distribution.
    pub distribution: Distribution,
    /// What the value acts on, as the study's runner reads it (the file's
    /// `apply` table; empty when absent).
    pub apply: toml::Table,
}

/// A `[[parameter]]` table as written: the distribution's name and the
/// numbers it needs.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct ParameterEntry {
    name: String,
    distribution: String,
    low: Option<f64>,
    high: Option<f64>,
    mean: Option<f64>,
    sd: Option<f64>,
    #[serde(default)]
    apply: toml::Table,
}

impl ParameterEntry {
    fn parameter(self) -> Result<Parameter, String> {
        let need = |v: Option<f64>, key: &str| {
            v.ok_or_else(|| {
                format!(
                    "parameter '{}': {} needs '{key}'",
                    self.name, self.distribution
                )
            })
        };
        let extra = |keys: &[(&str, Option<f64>)]| match keys.iter().find(|(_, v)| v.is_some()) {
            Some((k, _)) => Err(format!(
                "parameter '{}': '{k}' does not belong to a {} distribution",
                self.name, self.distribution
            )),
            None => Ok(()),
        };
        let distribution = match self.distribution.as_str() {
            "uniform" => {
                extra(&[("mean", self.mean), ("sd", self.sd)])?;
                Distribution::Uniform {
                    low: need(self.low, "low")?,
                    high: need(self.high, "high")?,
                }
            }
            "normal" => {
                extra(&[("low", self.low), ("high", self.high)])?;
                Distribution::Normal {
                    mean: need(self.mean, "mean")?,
                    sd: need(self.sd, "sd")?,
                }
            }
            other => {
                return Err(format!(
                    "parameter '{}': unknown distribution '{other}' (known: uniform, normal)",
                    self.name
                ))
            }
        };
        Ok(Parameter {
            name: self.name,
            distribution,
            apply: self.apply,
        })
    }
}

/// The parameters of a study, in file order (the order of the sample plan's
/// dimensions).
#[derive(Clone, Debug, PartialEq)]
pub struct ParameterSpace {
    parameters: Vec<Parameter>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct SpaceFile {
    parameter: Vec<ParameterEntry>,
}

impl ParameterSpace {
    /// A space of `parameters`: names unique, distributions valid.
    pub fn new(parameters: Vec<Parameter>) -> Result<Self, SensitivityError> {
        let bad = |message: String| SensitivityError::Space { message };
        if parameters.is_empty() {
            return Err(bad("no parameter: a study needs at least one".into()));
        }
        for (i, p) in parameters.iter().enumerate() {
            if parameters[..i].iter().any(|q| q.name == p.name) {
                return Err(bad(format!("parameter '{}' appears twice", p.name)));
            }
            p.distribution
                .check()
                .map_err(|m| bad(format!("parameter '{}': {m}", p.name)))?;
        }
        Ok(Self { parameters })
    }

    /// The space a TOML text states (`[[parameter]]` tables).
    pub fn from_toml(text: &str) -> Result<Self, SensitivityError> {
        let file: SpaceFile = toml::from_str(text).map_err(|e| SensitivityError::Space {
            message: e.to_string(),
        })?;
        let parameters = file
            .parameter
            .into_iter()
            .map(ParameterEntry::parameter)
            .collect::<Result<_, _>>()
            .map_err(|message| SensitivityError::Space { message })?;
        Self::new(parameters)
    }

    /// The space the TOML file at `path` states; errors name the file.
    pub fn read(path: &Path) -> Result<Self, SensitivityError> {
        let text = std::fs::read_to_string(path).map_err(|e| SensitivityError::File {
            path: path.to_path_buf(),
            message: e.to_string(),
        })?;
        Self::from_toml(&text).map_err(|e| SensitivityError::File {
            path: path.to_path_buf(),
            message: e.to_string(),
        })
    }

    /// The parameters, in dimension order.
    pub fn parameters(&self) -> &[Parameter] {
        &self.parameters
    }

    /// The number of parameters (dimensions).
    pub fn len(&self) -> usize {
        self.parameters.len()
    }

    /// Always false: a space has at least one parameter.
    pub fn is_empty(&self) -> bool {
        self.parameters.is_empty()
    }

    /// Parameter values of a point `u` of the unit cube (one coordinate per
    /// parameter, each in (0, 1)).
    pub fn values(&self, u: &[f64]) -> Vec<f64> {
        self.parameters
            .iter()
            .zip(u)
            .map(|(p, &u)| p.distribution.quantile(u))
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_file_gives_its_parameters_and_quantiles() {
        let s = ParameterSpace::from_toml(
            "[[parameter]]\nname = \"a\"\ndistribution = \"uniform\"\nlow = -1.0\nhigh = 3.0\n\
             [[parameter]]\nname = \"b\"\ndistribution = \"normal\"\nmean = 2.0\nsd = 0.5\n",
        )
        .unwrap();
        assert_eq!(s.len(), 2);
        assert!(s.parameters()[0].apply.is_empty());
        let v = s.values(&[0.25, 0.975]);
        assert!((v[0] - 0.0).abs() < 1e-15);
        // The 97.5 % quantile of N(2, 0.5): 2 + 1.959964 x 0.5.
        assert!(
            (v[1] - (2.0 + 1.959_963_985 * 0.5)).abs() < 1e-6,
            "{}",
            v[1]
        );
    }

    #[test]
    fn the_apply_table_is_kept_as_written() {
        let s = ParameterSpace::from_toml(
            "[[parameter]]\nname = \"k\"\ndistribution = \"uniform\"\nlow = 0.5\nhigh = 1.5\n\
             apply = { to = \"ligament_stiffness\", bundles = [\"ACL*\"] }\n",
        )
        .unwrap();
        let apply = &s.parameters()[0].apply;
        assert_eq!(apply["to"].as_str(), Some("ligament_stiffness"));
        assert_eq!(apply["bundles"][0].as_str(), Some("ACL*"));
    }

    #[test]
    fn bad_spaces_are_errors_naming_the_parameter() {
        let e = ParameterSpace::from_toml(
            "[[parameter]]\nname = \"k\"\ndistribution = \"uniform\"\nlow = 2.0\nhigh = 1.0\n",
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("'k'") && e.contains("low < high"), "{e}");
        let e = ParameterSpace::from_toml(
            "[[parameter]]\nname = \"k\"\ndistribution = \"normal\"\nmean = 0.0\nsd = 0.0\n",
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("positive finite sd"), "{e}");
        let e = ParameterSpace::from_toml(
            "[[parameter]]\nname = \"k\"\ndistribution = \"uniform\"\nlow = 0.0\nhigh = 1.0\n\
             [[parameter]]\nname = \"k\"\ndistribution = \"uniform\"\nlow = 0.0\nhigh = 1.0\n",
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("twice"), "{e}");
        let e = ParameterSpace::from_toml(
            "[[parameter]]\nname = \"k\"\ndistribution = \"uniform\"\nlow = 0.0\nhigh = 1.0\nhgh = 2.0\n",
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("hgh"), "{e}");
    }
}
