//! Scale settings: the project's TOML, or OpenSim's ScaleTool XML read into
//! the same structure.
//!
//! ```toml
//! description = "Lenhart 2015 subject, as OpenSim-JAM scaled it"
//! marker_set = "markers.xml"     # optional, relative to this file: replaces or adds
//!                                # model markers before scaling (genu marker set TOML
//!                                # or OpenSim MarkerSet XML)
//! time_range = [1.0, 1.1]        # s; default: the whole standing trial
//! order = ["measurements", "manual"]   # default: measurements, then manual
//! preserve_mass_distribution = true    # false: masses scale with volume first
//! nonuniform_inertia = "cylinder"      # or "unchanged" (OpenSim 4.0-4.1)
//! unscaled_bodies = ["femur_distal_r"] # held at scale 1 whatever else says
//!
//! [[measurements]]
//! name = "pelvis_x"
//! pairs = [["R.ASIS", "L.ASIS"], ["R.PSIS", "L.PSIS"]]
//! bodies = [{ body = "pelvis", axes = "X" }]
//!
//! [[manual]]
//! body = "torso"
//! factors = [1.0, 0.95, 1.0]
//!
//! [placement]                    # marker placement after scaling
//! apply = true
//! time_range = [1.0, 1.1]        # default: the scaling time range
//! weights = { "S2" = 10.0 }      # default 1; 0: moved but not fitted
//! hold = ["knee_add_r"]          # coordinates held at their default in the fit
//! ```

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use genu_model::xml::{self, Element};
use serde::{Deserialize, Serialize};

use crate::{InertiaRule, ScaleError};

/// Which scaling step, in the order given.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Step {
    /// Factors from marker-pair distances.
    Measurements,
    /// Factors given in `[[manual]]`.
    Manual,
}

/// A body scaled by a measurement along some of its axes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BodyAxes {
    /// Body name.
    pub body: String,
    /// Axes of the body frame, any of "X", "Y", "Z" (e.g. "X Y Z" or "XZ").
    pub axes: String,
}

/// One measurement: the mean over its marker pairs of the ratio of the pair's
/// distance in the standing trial (mean over the time range) to its distance
/// on the model in its default pose, applied to the listed bodies' axes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Measurement {
    /// Name (in messages and the factor report).
    pub name: String,
    /// Marker pairs (model marker names, which are the trial's labels).
    pub pairs: Vec<[String; 2]>,
    /// Bodies and axes the factor applies to.
    pub bodies: Vec<BodyAxes>,
}

/// Factors given by hand for one body.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ManualScale {
    /// Body name.
    pub body: String,
    /// Factors along the body's x, y, z axes.
    pub factors: [f64; 3],
}

/// Marker placement on the scaled model.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PlacementSettings {
    /// Whether markers are placed.
    pub apply: bool,
    /// Frames averaged for the static fit (s); default: the scaling range.
    pub time_range: Option<[f64; 2]>,
    /// Weight of each marker in the fit (default 1).
    pub weights: BTreeMap<String, f64>,
    /// Coordinates held at their default value in the fit.
    pub hold: Vec<String>,
}

impl Default for PlacementSettings {
    fn default() -> Self {
        PlacementSettings {
            apply: true,
            time_range: None,
            weights: BTreeMap::new(),
            hold: Vec::new(),
        }
    }
}

fn default_order() -> Vec<Step> {
    vec![Step::Measurements, Step::Manual]
}

fn yes() -> bool {
    true
}

/// Everything `genu scale` needs besides the model, the trial and the mass.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Settings {
    /// What these settings are for.
    #[serde(default)]
    pub description: String,
    /// Marker set file applied to the model before scaling (after loading:
    /// an absolute path or one relative to the working folder).
    #[serde(default)]
    pub marker_set: Option<PathBuf>,
    /// Time range of the standing trial (s); default: all of it.
    #[serde(default)]
    pub time_range: Option<[f64; 2]>,
    /// Scaling steps in order; a later step overwrites an earlier one's factors.
    #[serde(default = "default_order")]
    pub order: Vec<Step>,
    /// Body masses keep their proportions (true) or first scale with the
    /// product of their factors (false); either way the total becomes the
    /// subject's mass.
    #[serde(default = "yes")]
    pub preserve_mass_distribution: bool,
    /// Inertia of bodies scaled by unequal factors.
    #[serde(default)]
    pub nonuniform_inertia: InertiaRule,
    /// Bodies held at scale 1.
    #[serde(default)]
    pub unscaled_bodies: Vec<String>,
    /// Measurements.
    #[serde(default)]
    pub measurements: Vec<Measurement>,
    /// Manual factors.
    #[serde(default)]
    pub manual: Vec<ManualScale>,
    /// Marker placement.
    #[serde(default)]
    pub placement: PlacementSettings,
}

impl Default for Settings {
    fn default() -> Self {
        Settings {
            description: String::new(),
            marker_set: None,
            time_range: None,
            order: default_order(),
            preserve_mass_distribution: true,
            nonuniform_inertia: InertiaRule::default(),
            unscaled_bodies: Vec::new(),
            measurements: Vec::new(),
            manual: Vec::new(),
            placement: PlacementSettings::default(),
        }
    }
}

/// The axes of an `axes` string as indices 0..3.
pub fn parse_axes(axes: &str) -> Option<Vec<usize>> {
    let mut out = Vec::new();
    for c in axes.chars().filter(|c| !c.is_whitespace() && *c != ',') {
        let k = match c.to_ascii_uppercase() {
            'X' => 0,
            'Y' => 1,
            'Z' => 2,
            _ => return None,
        };
        if !out.contains(&k) {
            out.push(k);
        }
    }
    (!out.is_empty()).then_some(out)
}

impl Settings {
    /// The options of [`crate::scale_model`] for a subject of `mass` kg.
    pub fn options(&self, mass: f64) -> crate::ScaleOptions {
        crate::ScaleOptions {
            mass,
            preserve_mass_distribution: self.preserve_mass_distribution,
            nonuniform_inertia: self.nonuniform_inertia,
        }
    }

    /// Reads a settings file: `.xml` as OpenSim ScaleTool settings, else TOML.
    /// A marker set file it names is resolved relative to its folder.
    pub fn load(path: &Path) -> Result<Settings, ScaleError> {
        let text = std::fs::read_to_string(path).map_err(|source| ScaleError::Io {
            file: path.to_path_buf(),
            source,
        })?;
        let is_xml = path
            .extension()
            .is_some_and(|e| e.eq_ignore_ascii_case("xml"));
        let mut s = if is_xml {
            Settings::from_opensim_xml(&text, path)?
        } else {
            toml::from_str(&text).map_err(|e| ScaleError::Settings {
                file: path.to_path_buf(),
                message: e.to_string(),
            })?
        };
        let dir = path.parent().unwrap_or(Path::new(""));
        s.marker_set = s.marker_set.map(|m| dir.join(m));
        s.check(path)?;
        Ok(s)
    }

    /// Checks what can be checked without the model: axes, factors, ranges.
    pub fn check(&self, file: &Path) -> Result<(), ScaleError> {
        let err = |message: String| ScaleError::Settings {
            file: file.to_path_buf(),
            message,
        };
        for m in &self.measurements {
            if m.pairs.is_empty() {
                return Err(err(format!("measurement '{}' has no marker pair", m.name)));
            }
            for b in &m.bodies {
                if parse_axes(&b.axes).is_none() {
                    return Err(err(format!(
                        "measurement '{}', body '{}': axes '{}' are not among X, Y, Z",
                        m.name, b.body, b.axes
                    )));
                }
            }
        }
        for s in &self.manual {
            if s.factors.iter().any(|f| !(f.is_finite() && *f > 0.0)) {
                return Err(err(format!(
                    "manual factors of body '{}' must be positive: {:?}",
                    s.body, s.factors
                )));
            }
        }
        for (what, r) in [
            ("time_range", self.time_range),
            ("placement.time_range", self.placement.time_range),
        ] {
            if let Some([a, b]) = r {
                if a.is_nan() || b.is_nan() || a > b {
                    return Err(err(format!("{what} [{a}, {b}]: start after end")));
                }
            }
        }
        Ok(())
    }

    /// OpenSim ScaleTool settings (`<ScaleTool>`): the ModelScaler's scaling
    /// order, measurements (those applied), manual scales, time range and
    /// mass distribution flag; the GenericModelMaker's marker set file; the
    /// MarkerPlacer's apply flag, time range, marker weights (IKMarkerTask)
    /// and the coordinates its IKCoordinateTasks hold at their defaults.
    /// Files named for the model and trials are the command line's business
    /// and are ignored.
    pub fn from_opensim_xml(text: &str, file: &Path) -> Result<Settings, ScaleError> {
        let err = |line: usize, message: String| ScaleError::Settings {
            file: file.to_path_buf(),
            message: format!("line {line}: {message}"),
        };
        let doc = xml::parse(text).map_err(|e| err(e.line, e.message))?;
        let tool = doc
            .child("ScaleTool")
            .ok_or_else(|| err(doc.line, "no <ScaleTool>".into()))?;
        let flag = |e: &Element, tag: &str| {
            e.child_text(tag)
                .map(|t| t.trim().eq_ignore_ascii_case("true"))
        };
        let numbers = |e: &Element, tag: &str| -> Result<Option<Vec<f64>>, ScaleError> {
            match e.child(tag) {
                None => Ok(None),
                Some(c) => c
                    .text
                    .split_whitespace()
                    .map(|v| v.parse::<f64>())
                    .collect::<Result<Vec<_>, _>>()
                    .map(Some)
                    .map_err(|_| err(c.line, format!("<{tag}>: not numbers: '{}'", c.text))),
            }
        };
        let range = |e: &Element| -> Result<Option<[f64; 2]>, ScaleError> {
            match numbers(e, "time_range")? {
                None => Ok(None),
                Some(v) if v.len() == 2 => Ok(Some([v[0], v[1]])),
                Some(v) => Err(err(
                    e.line,
                    format!("<time_range> needs 2 numbers, has {}", v.len()),
                )),
            }
        };
        let mut s = Settings {
            description: format!(
                "read from OpenSim ScaleTool settings '{}'",
                tool.name.clone().unwrap_or_default()
            ),
            ..Settings::default()
        };
        if let Some(g) = tool.child("GenericModelMaker") {
            s.marker_set = g
                .child_text("marker_set_file")
                .map(str::trim)
                .filter(|f| !f.is_empty() && *f != "Unassigned")
                .map(PathBuf::from);
        }
        if let Some(ms) = tool.child("ModelScaler") {
            if flag(ms, "apply") == Some(false) {
                s.order.clear();
            } else {
                if let Some(o) = ms.child("scaling_order") {
                    s.order = o
                        .text
                        .split_whitespace()
                        .map(|w| match w {
                            "measurements" => Ok(Step::Measurements),
                            "manualScale" => Ok(Step::Manual),
                            other => Err(err(o.line, format!("unknown scaling step '{other}'"))),
                        })
                        .collect::<Result<_, _>>()?;
                }
                s.time_range = range(ms)?;
                if let Some(p) = flag(ms, "preserve_mass_distribution") {
                    s.preserve_mass_distribution = p;
                }
                for m in ms
                    .child("MeasurementSet")
                    .map(|e| e.objects())
                    .unwrap_or_default()
                {
                    if flag(m, "apply") == Some(false) {
                        continue;
                    }
                    let name = m.name.clone().unwrap_or_default();
                    let mut pairs = Vec::new();
                    for p in m
                        .child("MarkerPairSet")
                        .map(|e| e.objects())
                        .unwrap_or_default()
                    {
                        let names: Vec<&str> = p
                            .child_text("markers")
                            .unwrap_or("")
                            .split_whitespace()
                            .collect();
                        match names.as_slice() {
                            [a, b] => pairs.push([a.to_string(), b.to_string()]),
                            _ => {
                                return Err(err(
                                    p.line,
                                    format!(
                                    "measurement '{name}': a marker pair needs 2 names, has {:?}",
                                    names
                                ),
                                ))
                            }
                        }
                    }
                    let bodies = m
                        .child("BodyScaleSet")
                        .map(|e| e.objects())
                        .unwrap_or_default()
                        .iter()
                        .map(|b| BodyAxes {
                            body: b.name.clone().unwrap_or_default(),
                            axes: b.child_text("axes").unwrap_or("").trim().to_string(),
                        })
                        .collect();
                    s.measurements.push(Measurement {
                        name,
                        pairs,
                        bodies,
                    });
                }
                for sc in ms
                    .child("ScaleSet")
                    .map(|e| e.objects())
                    .unwrap_or_default()
                {
                    if flag(sc, "apply") == Some(false) {
                        continue;
                    }
                    let f = numbers(sc, "scales")?.unwrap_or_default();
                    let factors: [f64; 3] = f.as_slice().try_into().map_err(|_| {
                        err(
                            sc.line,
                            format!("<scales> needs 3 numbers, has {}", f.len()),
                        )
                    })?;
                    s.manual.push(ManualScale {
                        body: sc.child_text("segment").unwrap_or("").trim().to_string(),
                        factors,
                    });
                }
            }
        }
        if let Some(mp) = tool.child("MarkerPlacer") {
            s.placement.apply = flag(mp, "apply").unwrap_or(true);
            s.placement.time_range = range(mp)?;
            for t in mp
                .child("IKTaskSet")
                .map(|e| e.objects())
                .unwrap_or_default()
            {
                let name = t.name.clone().unwrap_or_default();
                let applied = flag(t, "apply").unwrap_or(true);
                let weight = numbers(t, "weight")?
                    .and_then(|v| v.first().copied())
                    .unwrap_or(1.0);
                match t.tag.as_str() {
                    "IKMarkerTask" => {
                        s.placement
                            .weights
                            .insert(name, if applied { weight } else { 0.0 });
                    }
                    // A coordinate task towards the default value: held there.
                    "IKCoordinateTask"
                        if applied
                            && weight > 0.0
                            && t.child_text("value_type").map(str::trim)
                                == Some("default_value") =>
                    {
                        s.placement.hold.push(name)
                    }
                    _ => {}
                }
            }
        }
        Ok(s)
    }
}
