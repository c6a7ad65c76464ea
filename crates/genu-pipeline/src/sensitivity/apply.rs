//! What a study's parameters act on, read from each parameter's `apply`
//! table (crates/genu-sensitivity/parameters/default.toml lists the kinds):
//! the model's ligaments, contact layers and bodies (on a clone of the
//! model per sample), the muscle tone (an FDK option), and the markers
//! (their places on the bodies and measurement noise, before calibration and
//! MKO). Elements are named in the file, never in code.

use genu_kinematics::path::{ModelPaths, PathKind};
use genu_kinematics::{forward_kinematics, Poses};
use genu_mko::{LoadedFolder, MarkerDef};
use genu_model::{Model, DEFAULT_LIGAMENT_LAW};
use genu_sensitivity::ParameterSpace;
use nalgebra::Vector3;
use serde::Deserialize;

use crate::{PipelineError, Result};

/// An `apply` table as written.
#[derive(Deserialize)]
#[serde(tag = "to", rename_all = "snake_case", deny_unknown_fields)]
enum Written {
    LigamentReferenceStrain {
        bundles: Vec<String>,
    },
    LigamentStiffness {
        bundles: Vec<String>,
    },
    ContactModulus {
        meshes: Vec<String>,
    },
    MuscleTone,
    SegmentMass {
        bodies: Vec<String>,
    },
    MarkerOffset {
        markers: Vec<String>,
        axis: [f64; 3],
    },
    MarkerNoise {
        markers: Vec<String>,
    },
}

/// A parameter's target, resolved against the model and the marker set.
#[derive(Debug, Clone)]
enum Target {
    /// Added to the strain of these ligaments (model indices) at the
    /// model's default pose.
    ReferenceStrain(Vec<usize>),
    /// Factor on these ligaments' linear stiffness.
    Stiffness(Vec<usize>),
    /// Factor on these contact meshes' elastic modulus.
    Modulus(Vec<usize>),
    /// The muscle tone (activation).
    Tone,
    /// Factor on these bodies' mass and inertia.
    Mass(Vec<usize>),
    /// Metres along `axis` (unit, body frame) added to these markers' places.
    Offset(Vec<String>, Vector3<f64>),
    /// Standard deviation (m) of noise on these markers' measured positions.
    Noise(Vec<String>),
}

/// The parameters of a study, resolved: what each one changes.
#[derive(Debug, Clone)]
pub struct Applied {
    names: Vec<String>,
    targets: Vec<Target>,
    /// Per model ligament: its length at the model's default pose (m).
    reference_lengths: Vec<f64>,
}

/// Whether `name` is matched by `pattern`: equal, or beginning with what
/// comes before a final `*`.
fn matches(pattern: &str, name: &str) -> bool {
    match pattern.strip_suffix('*') {
        Some(prefix) => name.starts_with(prefix),
        None => name == pattern,
    }
}

impl Applied {
    /// Resolves every parameter of `space` (read from `file`) against the
    /// model and the trial's marker set: each name must match at least one
    /// element.
    pub fn new(
        space: &ParameterSpace,
        model: &Model,
        markers: &[MarkerDef],
        file: &str,
    ) -> Result<Applied> {
        let mut targets = Vec::new();
        for p in space.parameters() {
            let bad =
                |m: String| PipelineError::Input(format!("{file}: parameter '{}': {m}", p.name));
            if p.apply.is_empty() {
                return Err(bad(
                    "no `apply` table: it must say what the parameter acts on".into(),
                ));
            }
            let written: Written = toml::Value::Table(p.apply.clone())
                .try_into()
                .map_err(|e| bad(format!("apply: {e}")))?;
            let pick = |what: &str, patterns: &[String], names: Vec<&str>| -> Result<Vec<usize>> {
                if patterns.is_empty() {
                    return Err(bad(format!("apply names no {what}")));
                }
                for pat in patterns {
                    if !names.iter().any(|n| matches(pat, n)) {
                        return Err(bad(format!(
                            "no {what} '{pat}' (known: {})",
                            names.join(", ")
                        )));
                    }
                }
                Ok((0..names.len())
                    .filter(|&i| patterns.iter().any(|pat| matches(pat, names[i])))
                    .collect())
            };
            let ligaments = || model.ligaments.iter().map(|l| l.name.as_str()).collect();
            let marker_names = |patterns: &[String]| -> Result<Vec<String>> {
                let names: Vec<&str> = markers.iter().map(|m| m.name.as_str()).collect();
                Ok(pick("marker", patterns, names.clone())?
                    .into_iter()
                    .map(|i| names[i].to_string())
                    .collect())
            };
            targets.push(match written {
                Written::LigamentReferenceStrain { bundles } => {
                    Target::ReferenceStrain(pick("ligament bundle", &bundles, ligaments())?)
                }
                Written::LigamentStiffness { bundles } => {
                    let picked = pick("ligament bundle", &bundles, ligaments())?;
                    if let Some(&i) = picked
                        .iter()
                        .find(|&&i| model.ligaments[i].law != DEFAULT_LIGAMENT_LAW)
                    {
                        let l = &model.ligaments[i];
                        return Err(bad(format!(
                            "bundle {}'s law {} has no linear stiffness",
                            l.name, l.law
                        )));
                    }
                    Target::Stiffness(picked)
                }
                Written::ContactModulus { meshes } => Target::Modulus(pick(
                    "contact mesh",
                    &meshes,
                    model
                        .contact_meshes
                        .iter()
                        .map(|m| m.name.as_str())
                        .collect(),
                )?),
                Written::MuscleTone => Target::Tone,
                Written::SegmentMass { bodies } => Target::Mass(pick(
                    "body",
                    &bodies,
                    model.bodies.iter().map(|b| b.name.as_str()).collect(),
                )?),
                Written::MarkerOffset { markers, axis } => {
                    let axis = Vector3::from(axis);
                    if !(axis.norm() > 0.0 && axis.iter().all(|a| a.is_finite())) {
                        return Err(bad(format!("axis {axis:?} has no direction")));
                    }
                    Target::Offset(marker_names(&markers)?, axis.normalize())
                }
                Written::MarkerNoise { markers } => Target::Noise(marker_names(&markers)?),
            });
        }
        let reference_lengths = if targets
            .iter()
            .any(|t| matches!(t, Target::ReferenceStrain(_)))
        {
            ligament_lengths_at_default(model)?
        } else {
            Vec::new()
        };
        Ok(Applied {
            names: space.parameters().iter().map(|p| p.name.clone()).collect(),
            targets,
            reference_lengths,
        })
    }

    /// Whether a sample needs its own calibration and MKO (a marker parameter).
    pub fn needs_mko(&self) -> bool {
        self.targets
            .iter()
            .any(|t| matches!(t, Target::Offset(..) | Target::Noise(_)))
    }

    /// The unit of parameter `i`'s values, for column headers: m for the
    /// markers', 1 (dimensionless) for strains, factors and the tone.
    pub fn unit(&self, i: usize) -> &'static str {
        match self.targets[i] {
            Target::Offset(..) | Target::Noise(_) => "m",
            _ => "1",
        }
    }

    /// A clone of `base` with the model parameters' `values` applied, and
    /// the muscle tone when a parameter sets it. An error names the
    /// parameter and the value that cannot be applied.
    pub fn model(&self, base: &Model, values: &[f64]) -> Result<(Model, Option<f64>)> {
        let mut model = base.clone();
        let mut tone = None;
        for (i, (t, &v)) in self.targets.iter().zip(values).enumerate() {
            let bad =
                |m: &str| PipelineError::Input(format!("parameter '{}' = {v}: {m}", self.names[i]));
            let factor = || {
                if v.is_finite() && v > 0.0 {
                    Ok(v)
                } else {
                    Err(bad("a factor must be positive"))
                }
            };
            match t {
                Target::ReferenceStrain(ids) => {
                    for &l in ids {
                        let lig = &mut model.ligaments[l];
                        // l_ref / l0 = 1 + strain at the default pose.
                        let stretch = self.reference_lengths[l] / lig.slack_length + v;
                        if !(stretch > 0.0 && stretch.is_finite()) {
                            return Err(bad(&format!(
                                "bundle {} would have no positive slack length",
                                lig.name
                            )));
                        }
                        lig.slack_length = self.reference_lengths[l] / stretch;
                    }
                }
                Target::Stiffness(ids) => {
                    let f = factor()?;
                    for &l in ids {
                        model.ligaments[l].linear_stiffness *= f;
                    }
                }
                Target::Modulus(ids) => {
                    let f = factor()?;
                    for &m in ids {
                        model.contact_meshes[m].elastic_modulus *= f;
                    }
                }
                Target::Mass(ids) => {
                    let f = factor()?;
                    for &b in ids {
                        let body = &mut model.bodies[b];
                        body.mass *= f;
                        body.inertia.iter_mut().for_each(|x| *x *= f);
                    }
                }
                Target::Tone => {
                    if !(0.0..1.0).contains(&v) {
                        return Err(bad("the muscle tone must be in [0, 1)"));
                    }
                    tone = Some(v);
                }
                Target::Noise(_) if !(v >= 0.0 && v.is_finite()) => {
                    return Err(bad("a noise standard deviation must not be negative"));
                }
                Target::Offset(..) if !v.is_finite() => return Err(bad("not a number")),
                Target::Offset(..) | Target::Noise(_) => {}
            }
        }
        Ok((model, tone))
    }

    /// Applies the marker parameters' `values` to a trial folder read
    /// before MKO: offsets to the marker set, noise (drawn for `row` under
    /// `seed`, [`genu_sensitivity::noise::standard_normal`]) to every
    /// measured position of the standing and dynamic trials.
    pub fn markers(&self, loaded: &mut LoadedFolder, values: &[f64], seed: u32, row: usize) {
        for (i, (t, &v)) in self.targets.iter().zip(values).enumerate() {
            match t {
                Target::Offset(names, axis) => {
                    for m in loaded.set.iter_mut().filter(|m| names.contains(&m.name)) {
                        for (x, a) in m.location.iter_mut().zip(axis.iter()) {
                            *x += v * a;
                        }
                    }
                }
                Target::Noise(names) => {
                    let mut draws = genu_sensitivity::noise::standard_normal(seed, row, i);
                    let trials = loaded
                        .standing
                        .iter_mut()
                        .chain(loaded.dynamic.iter_mut().map(|(d, _)| d));
                    for data in trials {
                        let columns: Vec<usize> = (0..data.markers.names.len())
                            .filter(|&c| names.contains(&data.markers.names[c]))
                            .collect();
                        for frame in &mut data.markers.frames {
                            for &c in &columns {
                                if let Some(p) = &mut frame[c] {
                                    for x in p.iter_mut() {
                                        *x += v * draws.next().unwrap_or(0.0);
                                    }
                                }
                            }
                        }
                    }
                }
                _ => {}
            }
        }
    }
}

/// Every ligament's length at the model's default pose (m), by model index.
fn ligament_lengths_at_default(model: &Model) -> Result<Vec<f64>> {
    let mut paths =
        ModelPaths::new(model).map_err(|e| PipelineError::Input(format!("ligament paths: {e}")))?;
    let q = model.default_coordinates();
    let mut poses = Poses::new(model);
    forward_kinematics(model, &q, &mut poses);
    paths.evaluate(model, &q, &poses, false);
    let mut lengths = vec![0.0; model.ligaments.len()];
    for (k, &(kind, i)) in paths.kinds.iter().enumerate() {
        if kind == PathKind::Ligament {
            lengths[i] = paths.lengths[k];
        }
    }
    Ok(lengths)
}
