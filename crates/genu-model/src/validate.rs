//! The physical sense of a model's values, checked by `Model::finish` for
//! every source (model.toml, OpenSim import): no NaN anywhere, infinity only
//! where a field means "no bound", masses, lengths and stiffnesses positive,
//! ranges ordered. Each failure names the component and the field.

use std::f64::consts::FRAC_PI_2;

use crate::model::{Coordinate, Model, ModelError, WrapShape};

/// Fields where +inf is a value: "no upper bound".
const UNBOUNDED_FIELDS: &[&str] = &["max_thickness"];

/// A rule a value must obey, with the words that say it.
#[derive(Clone, Copy)]
enum Rule {
    Positive,
    NotNegative,
    /// `lo <= v < hi`.
    Within(f64, f64),
}

impl Rule {
    fn holds(self, v: f64) -> bool {
        match self {
            Rule::Positive => v > 0.0,
            Rule::NotNegative => v >= 0.0,
            Rule::Within(lo, hi) => (lo..hi).contains(&v),
        }
    }
    fn words(self) -> String {
        match self {
            Rule::Positive => "positive".into(),
            Rule::NotNegative => "zero or positive".into(),
            Rule::Within(lo, hi) => format!("in [{lo}, {hi})"),
        }
    }
}

fn invalid(component: String, field: &str, message: String) -> ModelError {
    ModelError::Invalid {
        component,
        field: field.to_string(),
        message,
    }
}

/// Every field's rule, by component: `fields` must obey their rules.
fn obey(component: impl Fn() -> String, fields: &[(&str, f64, Rule)]) -> Result<(), ModelError> {
    match fields.iter().find(|(_, v, rule)| !rule.holds(*v)) {
        Some((field, v, rule)) => Err(invalid(
            component(),
            field,
            format!("is {v}; it must be {}", rule.words()),
        )),
        None => Ok(()),
    }
}

/// `lo` (field `names[0]`) may not exceed `hi` (field `names[1]`).
fn ordered(
    component: impl Fn() -> String,
    names: [&str; 2],
    [lo, hi]: [f64; 2],
) -> Result<(), ModelError> {
    if lo > hi {
        return Err(invalid(
            component(),
            names[1],
            format!("{hi} is below {} {lo}", names[0]),
        ));
    }
    Ok(())
}

/// Every check; the first failure is returned.
pub(crate) fn check(model: &Model) -> Result<(), ModelError> {
    use Rule::{NotNegative, Positive, Within};
    finite_values(model)?;
    let g = nalgebra::Vector3::from(model.gravity).norm();
    if g.is_nan() || g <= 0.0 {
        return Err(invalid(
            format!("model '{}'", model.name),
            "gravity",
            "is zero: the model has no vertical".into(),
        ));
    }
    for (i, b) in model.bodies.iter().enumerate() {
        // Ground (the first body) carries no mass.
        let mass = if i == 0 { NotNegative } else { Positive };
        let [ixx, iyy, izz, ..] = b.inertia;
        obey(
            || format!("body '{}'", b.name),
            &[
                ("mass", b.mass, mass),
                ("inertia Ixx", ixx, NotNegative),
                ("inertia Iyy", iyy, NotNegative),
                ("inertia Izz", izz, NotNegative),
            ],
        )?;
    }
    for m in &model.muscles {
        obey(
            || format!("muscle '{}'", m.name),
            &[
                ("max_isometric_force", m.max_isometric_force, Positive),
                ("optimal_fiber_length", m.optimal_fiber_length, Positive),
                ("tendon_slack_length", m.tendon_slack_length, Positive),
                (
                    "pennation_angle_at_optimal",
                    m.pennation_angle_at_optimal,
                    Within(0.0, FRAC_PI_2),
                ),
                (
                    "max_contraction_velocity",
                    m.max_contraction_velocity,
                    Positive,
                ),
            ],
        )?;
    }
    for l in &model.ligaments {
        obey(
            || format!("ligament '{}'", l.name),
            &[
                ("linear_stiffness", l.linear_stiffness, Positive),
                ("slack_length", l.slack_length, Positive),
                ("transition_strain", l.transition_strain, Positive),
                ("damping_coefficient", l.damping_coefficient, NotNegative),
            ],
        )?;
    }
    for m in &model.contact_meshes {
        let c = || format!("contact mesh '{}'", m.name);
        obey(
            c,
            &[
                ("elastic_modulus", m.elastic_modulus, Positive),
                ("poissons_ratio", m.poissons_ratio, Within(0.0, 0.5)),
                ("thickness", m.thickness, Positive),
                ("min_thickness", m.min_thickness, NotNegative),
            ],
        )?;
        ordered(
            c,
            ["min_thickness", "max_thickness"],
            [m.min_thickness, m.max_thickness],
        )?;
    }
    for p in &model.contact_pairs {
        let c = || format!("contact pair '{}'", p.name);
        obey(c, &[("max_proximity", p.max_proximity, Positive)])?;
        ordered(
            c,
            ["min_proximity", "max_proximity"],
            [p.min_proximity, p.max_proximity],
        )?;
    }
    for s in &model.coordinate_springs {
        obey(
            || format!("coordinate spring '{}'", s.name),
            &[
                ("stiffness", s.stiffness, NotNegative),
                ("viscosity", s.viscosity, NotNegative),
            ],
        )?;
    }
    for w in &model.wrap_objects {
        let dims: Vec<(&str, f64, Rule)> = match &w.shape {
            WrapShape::Ellipsoid { dimensions } => dimensions
                .iter()
                .map(|d| ("dimensions", *d, Positive))
                .collect(),
            WrapShape::Cylinder { radius, length } => {
                vec![("radius", *radius, Positive), ("length", *length, Positive)]
            }
            WrapShape::Sphere { radius } => vec![("radius", *radius, Positive)],
            WrapShape::Torus {
                inner_radius,
                outer_radius,
            } => vec![
                ("inner_radius", *inner_radius, Positive),
                ("outer_radius", *outer_radius, Positive),
            ],
        };
        obey(|| format!("wrap object '{}'", w.name), &dims)?;
    }
    for c in &model.coordinates {
        ordered(
            || format!("coordinate '{}'", c.name),
            ["range[0]", "range[1]"],
            c.range,
        )?;
    }
    Ok(())
}

/// No NaN in any number of the model, and no infinity outside
/// [`UNBOUNDED_FIELDS`]: the model's own serialised form is walked, so
/// every field is covered, present and future.
fn finite_values(model: &Model) -> Result<(), ModelError> {
    let value = toml::Value::try_from(model).map_err(|e| {
        invalid(
            format!("model '{}'", model.name),
            "(all)",
            format!("cannot be walked: {e}"),
        )
    })?;
    walk(&value, &model.name, &mut Vec::new())
}

fn walk(v: &toml::Value, model_name: &str, path: &mut Vec<String>) -> Result<(), ModelError> {
    match v {
        toml::Value::Float(x) if !x.is_finite() => {
            let field = path.last().cloned().unwrap_or_default();
            let unbounded = UNBOUNDED_FIELDS.contains(&field.as_str()) && *x == f64::INFINITY;
            if !unbounded {
                let n = path.len().saturating_sub(1);
                let component = match n {
                    0 => format!("model '{}'", model_name),
                    _ => path[..n].join("."),
                };
                return Err(invalid(
                    component,
                    &field,
                    format!("is {x}; it must be a finite number"),
                ));
            }
            Ok(())
        }
        toml::Value::Table(t) => {
            for (k, x) in t {
                path.push(k.clone());
                walk(x, model_name, path)?;
                path.pop();
            }
            Ok(())
        }
        toml::Value::Array(a) => {
            let last = path.pop().unwrap_or_default();
            for (i, x) in a.iter().enumerate() {
                path.push(element(&last, i, x));
                walk(x, model_name, path)?;
                path.pop();
            }
            path.push(last);
            Ok(())
        }
        _ => Ok(()),
    }
}

/// Element `i` of the array `array`, named by its name when it has one.
fn element(array: &str, i: usize, x: &toml::Value) -> String {
    match x.get("name").and_then(|n| n.as_str()) {
        Some(n) => format!("{array} '{n}'"),
        None => format!("{array}[{i}]"),
    }
}

/// Keys of `input` (a parsed model.toml) that the model does not read: those
/// missing from `echo`, the model as it serialises itself. Table arrays are
/// compared element by element, so the path names the element.
pub(crate) fn unknown_keys(input: &toml::Value, echo: &toml::Value) -> Vec<String> {
    let mut out = Vec::new();
    compare(input, echo, &mut Vec::new(), &mut out);
    out
}

fn compare(input: &toml::Value, echo: &toml::Value, path: &mut Vec<String>, out: &mut Vec<String>) {
    match (input, echo) {
        (toml::Value::Table(a), toml::Value::Table(b)) => {
            for (k, x) in a {
                path.push(k.clone());
                match b.get(k) {
                    Some(y) => compare(x, y, path, out),
                    None => out.push(path.join(".")),
                }
                path.pop();
            }
        }
        (toml::Value::Array(a), toml::Value::Array(b)) => {
            let last = path.pop().unwrap_or_default();
            for (i, (x, y)) in a.iter().zip(b).enumerate() {
                path.push(element(&last, i, x));
                compare(x, y, path, out);
                path.pop();
            }
            path.push(last);
        }
        _ => {}
    }
}

impl Coordinate {
    /// Checks a value of this coordinate read from a motion file (rad or m):
    /// finite, and within its range widened by the range's width on either
    /// side. Files of other tools stray a little beyond the range, even of
    /// clamped coordinates; beyond the widened range the unit is wrong
    /// (degrees read as radians, millimetres as metres).
    pub fn check_value(&self, v: f64) -> Result<(), String> {
        if !v.is_finite() {
            return Err(format!("{v} is not a finite number"));
        }
        let [lo, hi] = self.range;
        let w = hi - lo;
        if v < lo - w || v > hi + w {
            let (unit, k) = match self.motion {
                crate::MotionType::Rotational => ("deg", 180.0 / std::f64::consts::PI),
                crate::MotionType::Translational => ("m", 1.0),
            };
            return Err(format!(
                "{} {unit} is far outside the range [{:.4}, {:.4}] {unit}: is the unit right (inDegrees)?",
                short(v * k),
                lo * k,
                hi * k
            ));
        }
        Ok(())
    }
}

/// A number for a message: four decimals, or an exponent when it is huge.
fn short(x: f64) -> String {
    if x.abs() < 1e6 {
        format!("{x:.4}")
    } else {
        format!("{x:.3e}")
    }
}
