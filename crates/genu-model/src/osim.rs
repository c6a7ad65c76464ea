//! OpenSim 4 `.osim` import: the XML tree is read into the project's model.
//! Frames (offset frames of joints and bodies) are folded into the body
//! frames of the components that use them. Unknown component types are
//! reported as warnings, never silently dropped; a malformed or unsupported
//! element that the kinematics needs is an error naming element and line.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use nalgebra::{Isometry3, Point3};

use crate::function::Function;
use crate::model::*;
use crate::xml::{self, Element};

/// Why an `.osim` file could not be imported.
#[derive(Debug, thiserror::Error)]
pub enum ImportError {
    /// The file cannot be read.
    #[error("{file}: cannot read: {source}")]
    Io {
        /// The `.osim` file.
        file: PathBuf,
        /// The underlying I/O error.
        source: std::io::Error,
    },
    /// The file is not well-formed XML.
    #[error("{file}:{line}: {message}")]
    Xml {
        /// The `.osim` file.
        file: PathBuf,
        /// Line of the error (1-based).
        line: usize,
        /// What the XML reader reports.
        message: String,
    },
    /// An element is malformed or unsupported where the kinematics needs it.
    #[error("{file}:{line}: {element}: {message}")]
    Element {
        /// The `.osim` file.
        file: PathBuf,
        /// Line of the element's start tag (1-based).
        line: usize,
        /// The element as `<tag name="...">`.
        element: String,
        /// What is wrong with it.
        message: String,
    },
    /// The imported model is inconsistent.
    #[error("{file}: {source}")]
    Model {
        /// The `.osim` file.
        file: PathBuf,
        /// The inconsistency.
        source: ModelError,
    },
    /// A contact mesh's file is not found beside the model.
    #[error("{file}: contact mesh '{mesh}' names the mesh file '{mesh_file}', which is not in {searched}")]
    MissingContactMesh {
        /// The `.osim` file.
        file: PathBuf,
        /// Name of the contact mesh.
        mesh: String,
        /// The mesh file it names.
        mesh_file: String,
        /// The folder searched.
        searched: String,
    },
}

/// The imported model, the files it needs, and what was left out.
#[derive(Debug)]
pub struct Imported {
    /// The model, finished (names resolved).
    pub model: Model,
    /// Mesh files named by contact meshes, as found on disk (name in model -> path).
    pub mesh_files: Vec<(String, PathBuf)>,
    /// Components left out or changed by the import, one message each.
    pub warnings: Vec<String>,
}

struct Ctx<'a> {
    file: &'a Path,
    /// Frame path -> (parent frame path or None for a body/ground, offset).
    frames: HashMap<String, (Option<String>, Isometry3<f64>)>,
    warnings: Vec<String>,
}

impl Ctx<'_> {
    fn err(&self, e: &Element, message: impl Into<String>) -> ImportError {
        ImportError::Element {
            file: self.file.to_path_buf(),
            line: e.line,
            element: e.label(),
            message: message.into(),
        }
    }

    fn text<'e>(&self, e: &'e Element, tag: &str) -> Result<&'e str, ImportError> {
        e.child_text(tag)
            .ok_or_else(|| self.err(e, format!("missing <{tag}>")))
    }

    fn numbers(&self, e: &Element, tag: &str) -> Result<Vec<f64>, ImportError> {
        let child = e
            .child(tag)
            .ok_or_else(|| self.err(e, format!("missing <{tag}>")))?;
        numbers_of(child).map_err(|m| self.err(child, m))
    }

    fn number(&self, e: &Element, tag: &str) -> Result<f64, ImportError> {
        let v = self.numbers(e, tag)?;
        match v.as_slice() {
            [x] => Ok(*x),
            _ => Err(self.err(
                e.child(tag).unwrap_or(e),
                format!("expected one number, found {}", v.len()),
            )),
        }
    }

    fn number_or(&self, e: &Element, tag: &str, default: f64) -> Result<f64, ImportError> {
        if e.child(tag).is_some() {
            self.number(e, tag)
        } else {
            Ok(default)
        }
    }

    fn vec3(&self, e: &Element, tag: &str) -> Result<[f64; 3], ImportError> {
        let v = self.numbers(e, tag)?;
        v.as_slice().try_into().map_err(|_| {
            self.err(
                e.child(tag).unwrap_or(e),
                format!("expected 3 numbers, found {}", v.len()),
            )
        })
    }

    fn vec3_or(&self, e: &Element, tag: &str, default: [f64; 3]) -> Result<[f64; 3], ImportError> {
        if e.child(tag).is_some() {
            self.vec3(e, tag)
        } else {
            Ok(default)
        }
    }

    fn flag(&self, e: &Element, tag: &str, default: bool) -> bool {
        match e.child_text(tag) {
            Some(t) => t.eq_ignore_ascii_case("true") || t == "1",
            None => default,
        }
    }

    /// Resolves a frame path to its body and the frame's pose in that body.
    fn body_frame(&self, path: &str, at: &Element) -> Result<BodyFrame, ImportError> {
        let mut iso = Isometry3::identity();
        let mut p = path.to_string();
        for _ in 0..64 {
            let (parent, off) = self
                .frames
                .get(&p)
                .ok_or_else(|| self.err(at, format!("unknown frame '{path}'")))?;
            iso = off * iso;
            match parent {
                None => {
                    let body = p.rsplit('/').next().unwrap_or(&p).to_string();
                    return Ok(BodyFrame::new(&body, Offset::from_isometry(&iso)));
                }
                Some(q) => p = q.clone(),
            }
        }
        Err(self.err(
            at,
            format!("frame '{path}' is part of a cycle of offset frames"),
        ))
    }

    /// Resolves a socket value given the path of the component that owns it.
    fn resolve(&self, socket: &str, owner: &str, at: &Element) -> Result<String, ImportError> {
        let joined = if socket.starts_with('/') {
            socket.to_string()
        } else {
            format!("{owner}/{socket}")
        };
        let mut parts: Vec<&str> = Vec::new();
        for s in joined.split('/') {
            match s {
                "" | "." => {}
                ".." => {
                    parts.pop();
                }
                s => parts.push(s),
            }
        }
        let norm = format!("/{}", parts.join("/"));
        if self.frames.contains_key(&norm) {
            return Ok(norm);
        }
        // OpenSim 3-style bare body names.
        let last = socket.rsplit('/').next().unwrap_or(socket);
        for candidate in [format!("/bodyset/{last}"), format!("/{last}")] {
            if self.frames.contains_key(&candidate) {
                return Ok(candidate);
            }
        }
        Err(self.err(at, format!("unknown frame '{socket}'")))
    }
}

fn numbers_of(e: &Element) -> Result<Vec<f64>, String> {
    e.text
        .split_whitespace()
        .map(|t| {
            t.parse::<f64>()
                .map_err(|_| format!("'{t}' is not a number"))
        })
        .collect()
}

fn offset_iso(ctx: &Ctx, e: &Element) -> Result<Isometry3<f64>, ImportError> {
    Ok(Offset {
        translation: ctx.vec3_or(e, "translation", [0.0; 3])?,
        orientation: ctx.vec3_or(e, "orientation", [0.0; 3])?,
    }
    .isometry())
}

/// Registers the PhysicalOffsetFrames below `container` (a `<frames>` or
/// `<components>` list) owned by the component at `owner`.
fn collect_frames(
    ctx: &mut Ctx,
    container: Option<&Element>,
    owner: &str,
) -> Result<(), ImportError> {
    let Some(container) = container else {
        return Ok(());
    };
    for f in container.children_named("PhysicalOffsetFrame") {
        let name = f
            .name
            .clone()
            .ok_or_else(|| ctx.err(f, "frame without a name"))?;
        let path = format!("{owner}/{name}");
        let parent = ctx.text(f, "socket_parent")?.to_string();
        // The parent socket is relative to the frame itself.
        let parent_path = if parent.starts_with('/') {
            parent
        } else {
            format!("{path}/{parent}")
        };
        let iso = offset_iso(ctx, f)?;
        ctx.frames.insert(path.clone(), (Some(parent_path), iso));
        collect_frames(ctx, f.child("components"), &path)?;
    }
    Ok(())
}

/// Normalises the parent paths registered by `collect_frames` once all frames are known.
fn normalise_frames(ctx: &mut Ctx, root: &Element) -> Result<(), ImportError> {
    let keys: Vec<String> = ctx.frames.keys().cloned().collect();
    for k in keys {
        if let Some((Some(parent), iso)) = ctx.frames.get(&k).cloned() {
            let owner = k.rsplit_once('/').map(|x| x.0).unwrap_or("");
            // `parent` was written relative to the frame: resolve against the frame path itself.
            let rel = parent.strip_prefix(&format!("{k}/")).map(|s| s.to_string());
            let resolved = match rel {
                Some(r) => ctx
                    .resolve(&r, &k, root)
                    .or_else(|_| ctx.resolve(&r, owner, root))?,
                None => ctx.resolve(&parent, owner, root)?,
            };
            ctx.frames.insert(k, (Some(resolved), iso));
        }
    }
    Ok(())
}

/// The PhysicalOffsetFrames owned by bodies (at any depth below them), by
/// name; a name two bodies share is kept for neither, so that a frame name
/// always means one frame.
fn body_frames(ctx: &Ctx, root: &Element) -> Result<Vec<NamedFrame>, ImportError> {
    let mut paths: Vec<&String> = ctx
        .frames
        .iter()
        .filter(|(p, (parent, _))| p.starts_with("/bodyset/") && parent.is_some())
        .map(|(p, _)| p)
        .collect();
    paths.sort();
    let name = |p: &str| p.rsplit('/').next().unwrap_or(p).to_string();
    let mut out = Vec::new();
    for p in &paths {
        let n = name(p);
        if paths.iter().filter(|q| name(q) == n).count() > 1 {
            continue;
        }
        out.push(NamedFrame {
            name: n,
            frame: ctx.body_frame(p, root)?,
        });
    }
    Ok(out)
}

fn function_of(ctx: &Ctx, owner: &Element) -> Result<Function, ImportError> {
    let f = owner
        .children
        .iter()
        .find(|c| {
            matches!(
                c.tag.as_str(),
                "LinearFunction"
                    | "Constant"
                    | "SimmSpline"
                    | "PiecewiseLinearFunction"
                    | "MultiplierFunction"
                    | "PolynomialFunction"
                    | "NaturalCubicSpline"
                    | "GCVSpline"
                    | "PiecewiseConstantFunction"
                    | "StepFunction"
                    | "Sine"
                    | "function"
            )
        })
        .ok_or_else(|| ctx.err(owner, "missing function"))?;
    parse_function(ctx, f)
}

fn parse_function(ctx: &Ctx, f: &Element) -> Result<Function, ImportError> {
    let func = match f.tag.as_str() {
        "Constant" => Function::Constant {
            value: ctx.number(f, "value")?,
        },
        "LinearFunction" => {
            let c = ctx.numbers(f, "coefficients")?;
            match c.as_slice() {
                [slope, intercept] => Function::Linear {
                    slope: *slope,
                    intercept: *intercept,
                },
                _ => {
                    return Err(ctx.err(
                        f,
                        format!("LinearFunction needs 2 coefficients, has {}", c.len()),
                    ))
                }
            }
        }
        "SimmSpline" | "NaturalCubicSpline" | "GCVSpline" => {
            if f.tag != "SimmSpline" {
                // Not bit-identical to OpenSim's own spline; say so rather than hide it.
                return Err(ctx.err(f, "only SimmSpline, PiecewiseLinearFunction, LinearFunction, Constant, MultiplierFunction and PolynomialFunction are supported"));
            }
            let x = ctx.numbers(f, "x")?;
            let y = ctx.numbers(f, "y")?;
            Function::simm_spline(x, y).map_err(|e| ctx.err(f, e.to_string()))?
        }
        "PiecewiseLinearFunction" => {
            let mut func = Function::PiecewiseLinear {
                x: ctx.numbers(f, "x")?,
                y: ctx.numbers(f, "y")?,
            };
            func.prepare().map_err(|e| ctx.err(f, e.to_string()))?;
            func
        }
        "MultiplierFunction" => {
            let inner = f
                .child("function")
                .ok_or_else(|| ctx.err(f, "missing <function>"))?;
            let inner_f = inner
                .children
                .first()
                .ok_or_else(|| ctx.err(inner, "empty <function>"))?;
            Function::Multiplier {
                scale: ctx.number_or(f, "scale", 1.0)?,
                function: Box::new(parse_function(ctx, inner_f)?),
            }
        }
        "PolynomialFunction" => {
            let mut func = Function::Polynomial {
                coefficients: ctx.numbers(f, "coefficients")?,
            };
            func.prepare().map_err(|e| ctx.err(f, e.to_string()))?;
            func
        }
        // OpenSim 3 wraps the function in <function>.
        "function" => {
            let inner = f
                .children
                .first()
                .ok_or_else(|| ctx.err(f, "empty <function>"))?;
            parse_function(ctx, inner)?
        }
        other => return Err(ctx.err(f, format!("unsupported function type {other}"))),
    };
    Ok(func)
}

fn coordinate_name(socket: &str) -> String {
    socket.rsplit('/').next().unwrap_or(socket).to_string()
}

fn parse_joint(
    ctx: &mut Ctx,
    j: &Element,
    coords: &mut Vec<Coordinate>,
) -> Result<Joint, ImportError> {
    let name = j
        .name
        .clone()
        .ok_or_else(|| ctx.err(j, "joint without a name"))?;
    let path = format!("/jointset/{name}");
    let parent_socket = ctx.text(j, "socket_parent_frame")?.to_string();
    let child_socket = ctx.text(j, "socket_child_frame")?.to_string();
    let parent = ctx.resolve(&parent_socket, &path, j)?;
    let child = ctx.resolve(&child_socket, &path, j)?;
    let parent_frame = ctx.body_frame(&parent, j)?;
    let child_frame = ctx.body_frame(&child, j)?;
    let mut own_coords = Vec::new();
    if let Some(cs) = j.child("coordinates") {
        for c in cs.children_named("Coordinate") {
            let cname = c
                .name
                .clone()
                .ok_or_else(|| ctx.err(c, "coordinate without a name"))?;
            let range = ctx
                .numbers(c, "range")
                .unwrap_or_else(|_| vec![-f64::INFINITY, f64::INFINITY]);
            if range.len() != 2 {
                return Err(ctx.err(c, format!("<range> needs 2 numbers, has {}", range.len())));
            }
            own_coords.push(Coordinate {
                name: cname,
                joint: name.clone(),
                motion: MotionType::Rotational,
                default_value: ctx.number_or(c, "default_value", 0.0)?,
                range: [range[0], range[1]],
                clamped: ctx.flag(c, "clamped", false),
                locked: ctx.flag(c, "locked", false),
            });
        }
    }
    let kind = match j.tag.as_str() {
        "CustomJoint" => {
            let st = j
                .child("SpatialTransform")
                .ok_or_else(|| ctx.err(j, "missing <SpatialTransform>"))?;
            let mut axes = Vec::new();
            for (k, tag) in [
                "rotation1",
                "rotation2",
                "rotation3",
                "translation1",
                "translation2",
                "translation3",
            ]
            .iter()
            .enumerate()
            {
                let ta = st
                    .children_named("TransformAxis")
                    .find(|t| t.name.as_deref() == Some(tag))
                    .ok_or_else(|| ctx.err(st, format!("missing TransformAxis {tag}")))?;
                let cnames: Vec<String> = ta
                    .child_text("coordinates")
                    .unwrap_or("")
                    .split_whitespace()
                    .map(coordinate_name)
                    .collect();
                if cnames.len() > 1 {
                    return Err(ctx.err(
                        ta,
                        "transform axes of more than one coordinate are not supported",
                    ));
                }
                let coordinate = cnames.into_iter().next();
                let function = if ta
                    .children
                    .iter()
                    .any(|c| c.tag != "coordinates" && c.tag != "axis")
                {
                    function_of(ctx, ta)?
                } else {
                    Function::Linear {
                        slope: 1.0,
                        intercept: 0.0,
                    }
                };
                if let Some(c) = &coordinate {
                    let Some(oc) = own_coords.iter_mut().find(|oc| &oc.name == c) else {
                        return Err(ctx.err(
                            ta,
                            format!("coordinate '{c}' is not a coordinate of this joint"),
                        ));
                    };
                    // As OpenSim 4.6 reports it: rotational when the coordinate
                    // drives any rotation axis, even if splines of it also translate.
                    if k >= 3 && !oc_seen(&axes, c) {
                        oc.motion = MotionType::Translational;
                    }
                }
                axes.push(TransformAxis {
                    axis: ctx.vec3(ta, "axis")?,
                    coordinate,
                    function,
                    coord_id: None,
                });
            }
            JointKind::Custom { axes }
        }
        "PinJoint" => {
            // A pin is a rotation about the z axis of the joint frames.
            let c = own_coords
                .first()
                .ok_or_else(|| ctx.err(j, "PinJoint without a coordinate"))?
                .name
                .clone();
            let mut axes = vec![TransformAxis {
                axis: [0.0, 0.0, 1.0],
                coordinate: Some(c),
                function: Function::Linear {
                    slope: 1.0,
                    intercept: 0.0,
                },
                coord_id: None,
            }];
            for ax in [
                [1.0, 0.0, 0.0],
                [0.0, 1.0, 0.0],
                [1.0, 0.0, 0.0],
                [0.0, 1.0, 0.0],
                [0.0, 0.0, 1.0],
            ] {
                axes.push(TransformAxis {
                    axis: ax,
                    coordinate: None,
                    function: Function::Constant { value: 0.0 },
                    coord_id: None,
                });
            }
            JointKind::Custom { axes }
        }
        "WeldJoint" => JointKind::Weld,
        other => {
            return Err(ctx.err(
                j,
                format!(
                    "unsupported joint type {other} (supported: CustomJoint, PinJoint, WeldJoint)"
                ),
            ))
        }
    };
    coords.extend(own_coords);
    Ok(Joint {
        name,
        parent_frame,
        child_frame,
        kind,
    })
}

fn oc_seen(axes: &[TransformAxis], c: &str) -> bool {
    axes.iter().any(|a| a.coordinate.as_deref() == Some(c))
}

/// A frame-relative location folded into the frame's body.
fn located(
    ctx: &Ctx,
    socket: &str,
    owner: &str,
    location: [f64; 3],
    at: &Element,
) -> Result<(String, [f64; 3]), ImportError> {
    let f = ctx.body_frame(&ctx.resolve(socket, owner, at)?, at)?;
    let p = f.offset.isometry() * Point3::from(location);
    Ok((f.body, p.coords.into()))
}

fn parse_path(ctx: &Ctx, owner_path: &str, gp: &Element) -> Result<GeometryPath, ImportError> {
    let gp_path = format!(
        "{owner_path}/{}",
        gp.name.clone().unwrap_or_else(|| "geometrypath".into())
    );
    let mut points = Vec::new();
    let pps = gp
        .child("PathPointSet")
        .ok_or_else(|| ctx.err(gp, "missing <PathPointSet>"))?;
    for p in pps.objects() {
        let socket = p
            .child_text("socket_parent_frame")
            .or_else(|| p.child_text("body"))
            .ok_or_else(|| ctx.err(p, "missing <socket_parent_frame>"))?;
        let pt_path = format!("{gp_path}/{}", p.name.clone().unwrap_or_default());
        let loc = ctx.vec3_or(p, "location", [0.0; 3])?;
        let (body, location) = located(ctx, socket, &pt_path, loc, p)?;
        let kind = match p.tag.as_str() {
            "PathPoint" => PathPointKind::Fixed,
            "ConditionalPathPoint" => {
                let c = p
                    .child_text("socket_coordinate")
                    .or_else(|| p.child_text("coordinate"))
                    .ok_or_else(|| ctx.err(p, "missing <socket_coordinate>"))?;
                let r = ctx.numbers(p, "range")?;
                if r.len() != 2 {
                    return Err(ctx.err(p, format!("<range> needs 2 numbers, has {}", r.len())));
                }
                PathPointKind::Conditional {
                    coordinate: coordinate_name(c),
                    range: [r[0], r[1]],
                    coord_id: 0,
                }
            }
            "MovingPathPoint" => {
                let mut comps: [Option<(String, Function)>; 3] = [None, None, None];
                for (k, axis) in ["x", "y", "z"].iter().enumerate() {
                    if let Some(fe) = p.child(&format!("{axis}_location")) {
                        let c = p
                            .child_text(&format!("socket_{axis}_coordinate"))
                            .or_else(|| p.child_text(&format!("{axis}_coordinate")))
                            .ok_or_else(|| {
                                ctx.err(p, format!("missing <socket_{axis}_coordinate>"))
                            })?;
                        let f = fe
                            .children
                            .first()
                            .ok_or_else(|| ctx.err(fe, "empty function"))?;
                        comps[k] = Some((coordinate_name(c), parse_function(ctx, f)?));
                    }
                }
                let frame = ctx.body_frame(&ctx.resolve(socket, &pt_path, p)?, p)?;
                if frame.offset != Offset::IDENTITY {
                    return Err(ctx.err(p, "moving path points on offset frames are not supported"));
                }
                let [x, y, z] = comps;
                PathPointKind::Moving {
                    x,
                    y,
                    z,
                    coord_ids: [None; 3],
                }
            }
            other => return Err(ctx.err(p, format!("unsupported path point type {other}"))),
        };
        points.push(PathPoint {
            body,
            location,
            kind,
            body_id: 0,
        });
    }
    let mut wraps = Vec::new();
    if let Some(ws) = gp.child("PathWrapSet") {
        for w in ws.objects() {
            let range = match w.child("range") {
                Some(r) => {
                    let v = numbers_of(r).map_err(|m| ctx.err(r, m))?;
                    match v.as_slice() {
                        [a, b] if *a == -1.0 && *b == -1.0 => None,
                        [a, b] => Some([*a as i32, *b as i32]),
                        _ => return Err(ctx.err(r, "<range> needs 2 numbers")),
                    }
                }
                None => None,
            };
            wraps.push(PathWrap {
                wrap_object: ctx.text(w, "wrap_object")?.to_string(),
                method: w.child_text("method").unwrap_or("hybrid").to_string(),
                range,
                wrap_id: 0,
            });
        }
    }
    Ok(GeometryPath { points, wraps })
}

fn find_mesh(dir: &Path, file: &str) -> Option<PathBuf> {
    [
        dir.join("Geometry").join(file),
        dir.join(file),
        dir.join("geometry").join(file),
    ]
    .into_iter()
    .find(|p| p.is_file())
}

const MUSCLES: &[&str] = &[
    "Millard2012EquilibriumMuscle",
    "Millard2012AccelerationMuscle",
    "Thelen2003Muscle",
    "DeGrooteFregly2016Muscle",
    "RigidTendonMuscle",
];

/// Reads an OpenSim 4 model file.
pub fn import(file: &Path) -> Result<Imported, ImportError> {
    let text = std::fs::read_to_string(file).map_err(|source| ImportError::Io {
        file: file.to_path_buf(),
        source,
    })?;
    import_str(&text, file)
}

impl Imported {
    /// Gives a contact mesh the bone surface under it (for cartilage thickness),
    /// where the `.osim` names none or one that is not available.
    pub fn set_back_mesh(&mut self, mesh: &str, file: &Path) -> Result<(), String> {
        let c = self
            .model
            .contact_meshes
            .iter_mut()
            .find(|c| c.name == mesh)
            .ok_or_else(|| format!("no contact mesh '{mesh}'"))?;
        if !file.is_file() {
            return Err(format!("back mesh file {} not found", file.display()));
        }
        let name = file
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        c.back_mesh_file = Some(name.clone());
        self.mesh_files.push((name, file.to_path_buf()));
        Ok(())
    }
}

/// Reads an OpenSim 4 model from text; `file` names it in messages and locates meshes.
pub fn import_str(text: &str, file: &Path) -> Result<Imported, ImportError> {
    let doc = xml::parse(text).map_err(|e| ImportError::Xml {
        file: file.to_path_buf(),
        line: e.line,
        message: e.message,
    })?;
    let mut ctx = Ctx {
        file,
        frames: HashMap::new(),
        warnings: Vec::new(),
    };
    let m = doc
        .child("Model")
        .ok_or_else(|| ctx.err(&doc, "no <Model>"))?;
    let dir = file.parent().unwrap_or(Path::new("."));

    // Frames: ground, bodies and every offset frame, by path.
    ctx.frames
        .insert("/ground".into(), (None, Isometry3::identity()));
    let mut bodies = vec![Body {
        name: "ground".into(),
        mass: 0.0,
        mass_center: [0.0; 3],
        inertia: [0.0; 6],
    }];
    let body_set: Vec<Element> = m
        .child("BodySet")
        .map(|b| b.objects().to_vec())
        .unwrap_or_default();
    for b in &body_set {
        let name = b
            .name
            .clone()
            .ok_or_else(|| ctx.err(b, "body without a name"))?;
        ctx.frames
            .insert(format!("/bodyset/{name}"), (None, Isometry3::identity()));
    }
    if let Some(g) = m.child("Ground") {
        collect_frames(&mut ctx, g.child("components"), "/ground")?;
    }
    collect_frames(&mut ctx, m.child("components"), "")?;
    for b in &body_set {
        let name = b.name.clone().unwrap_or_default();
        collect_frames(&mut ctx, b.child("components"), &format!("/bodyset/{name}"))?;
    }
    let joint_set: Vec<Element> = m
        .child("JointSet")
        .map(|j| j.objects().to_vec())
        .unwrap_or_default();
    for j in &joint_set {
        let name = j
            .name
            .clone()
            .ok_or_else(|| ctx.err(j, "joint without a name"))?;
        collect_frames(&mut ctx, j.child("frames"), &format!("/jointset/{name}"))?;
    }
    normalise_frames(&mut ctx, m)?;

    // Bodies and their wrap objects; display meshes are only checked.
    let mut wrap_objects = Vec::new();
    let mut missing_display = Vec::new();
    for b in &body_set {
        if b.tag != "Body" {
            ctx.warnings.push(format!(
                "{}:{}: body type {} read as Body",
                file.display(),
                b.line,
                b.tag
            ));
        }
        let name = b.name.clone().unwrap_or_default();
        bodies.push(Body {
            name: name.clone(),
            mass: ctx.number(b, "mass")?,
            mass_center: ctx.vec3(b, "mass_center")?,
            inertia: {
                let v = ctx.numbers(b, "inertia")?;
                v.as_slice().try_into().map_err(|_| {
                    ctx.err(b, format!("<inertia> needs 6 numbers, has {}", v.len()))
                })?
            },
        });
        if let Some(g) = b.child("attached_geometry") {
            for mesh in g.children_named("Mesh") {
                if let Some(f) = mesh.child_text("mesh_file") {
                    if find_mesh(dir, f).is_none() {
                        missing_display.push(f.to_string());
                    }
                }
            }
        }
        if let Some(ws) = b.child("WrapObjectSet") {
            for w in ws.objects() {
                let wname = w
                    .name
                    .clone()
                    .ok_or_else(|| ctx.err(w, "wrap object without a name"))?;
                let shape = match w.tag.as_str() {
                    "WrapEllipsoid" => WrapShape::Ellipsoid {
                        dimensions: ctx.vec3(w, "dimensions")?,
                    },
                    "WrapCylinder" => WrapShape::Cylinder {
                        radius: ctx.number(w, "radius")?,
                        length: ctx.number_or(w, "length", 1.0)?,
                    },
                    "WrapSphere" => WrapShape::Sphere {
                        radius: ctx.number(w, "radius")?,
                    },
                    "WrapTorus" => WrapShape::Torus {
                        inner_radius: ctx.number(w, "inner_radius")?,
                        outer_radius: ctx.number(w, "outer_radius")?,
                    },
                    other => {
                        return Err(ctx.err(w, format!("unsupported wrap object type {other}")))
                    }
                };
                let offset = Offset {
                    translation: ctx.vec3_or(w, "translation", [0.0; 3])?,
                    orientation: ctx.vec3_or(w, "xyz_body_rotation", [0.0; 3])?,
                };
                wrap_objects.push(WrapObject {
                    name: wname,
                    frame: BodyFrame::new(&name, offset),
                    shape,
                    quadrant: w.child_text("quadrant").unwrap_or("all").to_string(),
                    active: ctx.flag(w, "active", true),
                });
            }
        }
    }
    if !missing_display.is_empty() {
        missing_display.sort();
        missing_display.dedup();
        let shown: Vec<&str> = missing_display.iter().take(8).map(|s| s.as_str()).collect();
        let more = if missing_display.len() > 8 {
            format!(" and {} more", missing_display.len() - 8)
        } else {
            String::new()
        };
        ctx.warnings.push(format!(
            "{} display-only meshes not found (not needed for computation): {}{more}",
            missing_display.len(),
            shown.join(", ")
        ));
    }

    let mut coordinates = Vec::new();
    let mut joints = Vec::new();
    for j in &joint_set {
        joints.push(parse_joint(&mut ctx, j, &mut coordinates)?);
    }

    let mut markers = Vec::new();
    if let Some(ms) = m.child("MarkerSet") {
        for mk in ms.objects() {
            let name = mk
                .name
                .clone()
                .ok_or_else(|| ctx.err(mk, "marker without a name"))?;
            let socket = mk
                .child_text("socket_parent_frame")
                .or_else(|| mk.child_text("body"))
                .ok_or_else(|| ctx.err(mk, "missing <socket_parent_frame>"))?;
            let (body, location) = located(
                &ctx,
                socket,
                &format!("/markerset/{name}"),
                ctx.vec3(mk, "location")?,
                mk,
            )?;
            markers.push(Marker {
                name,
                body,
                location,
                fixed: ctx.flag(mk, "fixed", false),
                body_id: 0,
            });
        }
    }

    let mut contact_meshes = Vec::new();
    let mut mesh_files = Vec::new();
    if let Some(cg) = m.child("ContactGeometrySet") {
        for c in cg.objects() {
            let name = c.name.clone().unwrap_or_default();
            if c.tag != "Smith2018ContactMesh" {
                ctx.warnings.push(format!(
                    "{}:{}: contact geometry {} '{}' is not supported and was left out",
                    file.display(),
                    c.line,
                    c.tag,
                    name
                ));
                continue;
            }
            let socket = ctx.text(c, "socket_frame")?;
            let f = ctx.body_frame(
                &ctx.resolve(socket, &format!("/contactgeometryset/{name}"), c)?,
                c,
            )?;
            let own = Offset {
                translation: ctx.vec3_or(c, "location", [0.0; 3])?,
                orientation: ctx.vec3_or(c, "orientation", [0.0; 3])?,
            }
            .isometry();
            let frame =
                BodyFrame::new(&f.body, Offset::from_isometry(&(f.offset.isometry() * own)));
            let scale = ctx.vec3_or(c, "scale_factors", [1.0; 3])?;
            if scale != [1.0; 3] {
                ctx.warnings.push(format!(
                    "{}:{}: contact mesh '{}' has scale factors {:?}, which are ignored",
                    file.display(),
                    c.line,
                    name,
                    scale
                ));
            }
            let mesh_file = ctx.text(c, "mesh_file")?.to_string();
            let path =
                find_mesh(dir, &mesh_file).ok_or_else(|| ImportError::MissingContactMesh {
                    file: file.to_path_buf(),
                    mesh: name.clone(),
                    mesh_file: mesh_file.clone(),
                    searched: dir.join("Geometry").display().to_string(),
                })?;
            mesh_files.push((mesh_file.clone(), path));
            let mut back_mesh_file = c
                .child_text("mesh_back_file")
                .filter(|s| !s.is_empty())
                .map(|s| s.to_string());
            let use_variable_thickness = ctx.flag(c, "use_variable_thickness", false);
            if let Some(b) = back_mesh_file.clone() {
                match find_mesh(dir, &b) {
                    Some(p) => mesh_files.push((b, p)),
                    None => {
                        ctx.warnings.push(format!("contact mesh '{name}': back mesh '{b}' not found; uniform thickness will be used unless another back surface is given"));
                        back_mesh_file = None;
                    }
                }
            }
            contact_meshes.push(ContactMesh {
                name,
                frame,
                mesh_file,
                elastic_modulus: ctx.number(c, "elastic_modulus")?,
                poissons_ratio: ctx.number(c, "poissons_ratio")?,
                thickness: ctx.number(c, "thickness")?,
                use_variable_thickness,
                back_mesh_file,
                min_thickness: ctx.number_or(c, "min_thickness", 0.0)?,
                max_thickness: ctx.number_or(c, "max_thickness", f64::INFINITY)?,
                missed_thickness: MissedThickness::MinThickness,
            });
        }
    }

    let mut muscles = Vec::new();
    let mut ligaments = Vec::new();
    let mut contact_pairs = Vec::new();
    let mut coordinate_springs = Vec::new();
    let mut unknown: Vec<String> = Vec::new();
    if let Some(fs) = m.child("ForceSet") {
        for f in fs.objects() {
            let name = f.name.clone().unwrap_or_default();
            let owner = format!("/forceset/{name}");
            let tag = f.tag.as_str();
            if MUSCLES.contains(&tag) {
                let gp = f
                    .child("GeometryPath")
                    .ok_or_else(|| ctx.err(f, "missing <GeometryPath>"))?;
                muscles.push(Muscle {
                    name,
                    max_isometric_force: ctx.number(f, "max_isometric_force")?,
                    optimal_fiber_length: ctx.number(f, "optimal_fiber_length")?,
                    tendon_slack_length: ctx.number(f, "tendon_slack_length")?,
                    pennation_angle_at_optimal: ctx.number_or(
                        f,
                        "pennation_angle_at_optimal",
                        0.0,
                    )?,
                    max_contraction_velocity: ctx.number_or(f, "max_contraction_velocity", 10.0)?,
                    path: parse_path(&ctx, &owner, gp)?,
                });
            } else if tag == "Blankevoort1991Ligament" {
                let gp = f
                    .child("GeometryPath")
                    .ok_or_else(|| ctx.err(f, "missing <GeometryPath>"))?;
                ligaments.push(Ligament {
                    name,
                    linear_stiffness: ctx.number(f, "linear_stiffness")?,
                    slack_length: ctx.number(f, "slack_length")?,
                    transition_strain: ctx.number_or(f, "transition_strain", 0.06)?,
                    damping_coefficient: ctx.number_or(f, "damping_coefficient", 0.003)?,
                    law: crate::model::DEFAULT_LIGAMENT_LAW.to_string(),
                    parameters: Default::default(),
                    path: parse_path(&ctx, &owner, gp)?,
                });
            } else if tag == "Smith2018ArticularContactForce" {
                let mesh = |sock: &str| -> Result<String, ImportError> {
                    Ok(coordinate_name(ctx.text(f, sock)?))
                };
                contact_pairs.push(ContactPair {
                    name: name.clone(),
                    casting: mesh("socket_casting_mesh")?,
                    target: mesh("socket_target_mesh")?,
                    min_proximity: ctx.number_or(f, "min_proximity", 0.0)?,
                    max_proximity: ctx.number_or(f, "max_proximity", 0.01)?,
                    formulation: match f
                        .child_text("elastic_foundation_formulation")
                        .unwrap_or("linear")
                    {
                        "linear" => ContactFormulation::Linear,
                        "nonlinear" => ContactFormulation::Nonlinear,
                        other => {
                            return Err(ctx.err(
                                f,
                                format!("elastic_foundation_formulation '{other}' is neither linear nor nonlinear"),
                            ))
                        }
                    },
                    layers: if ctx.flag(f, "use_lumped_contact_model", true) {
                        ContactLayers::Lumped
                    } else {
                        ContactLayers::PerMesh
                    },
                    split: None,
                    casting_id: 0,
                    target_id: 0,
                });
            } else if tag == "SpringGeneralizedForce" {
                coordinate_springs.push(CoordinateSpring {
                    name,
                    coordinate: coordinate_name(ctx.text(f, "coordinate")?),
                    stiffness: ctx.number_or(f, "stiffness", 0.0)?,
                    rest_length: ctx.number_or(f, "rest_length", 0.0)?,
                    viscosity: ctx.number_or(f, "viscosity", 0.0)?,
                    coord_id: 0,
                });
            } else {
                unknown.push(format!("{tag} '{name}' (line {})", f.line));
            }
        }
    }
    if !unknown.is_empty() {
        ctx.warnings.push(format!(
            "{} force components of unsupported types were left out: {}",
            unknown.len(),
            unknown.join(", ")
        ));
    }
    for set in ["ConstraintSet", "ControllerSet", "ProbeSet"] {
        if let Some(s) = m.child(set) {
            let items: Vec<String> = s
                .objects()
                .iter()
                .map(|o| {
                    format!(
                        "{} '{}' (line {})",
                        o.tag,
                        o.name.clone().unwrap_or_default(),
                        o.line
                    )
                })
                .collect();
            if !items.is_empty() {
                ctx.warnings.push(format!(
                    "{set}: {} components of unsupported types were left out: {}",
                    items.len(),
                    items.join(", ")
                ));
            }
        }
    }

    let gravity = if m.child("gravity").is_some() {
        ctx.vec3(m, "gravity")?
    } else {
        [0.0, -9.80665, 0.0]
    };
    let model = Model {
        name: m.name.clone().unwrap_or_else(|| "model".into()),
        gravity,
        credits: m.child_text("credits").unwrap_or("").to_string(),
        bodies,
        joints,
        coordinates,
        markers,
        wrap_objects,
        muscles,
        ligaments,
        contact_meshes,
        contact_pairs,
        coordinate_springs,
        frames: body_frames(&ctx, m)?,
        knee: None,
        index: Default::default(),
    }
    .finish()
    .map_err(|source| ImportError::Model {
        file: file.to_path_buf(),
        source,
    })?;
    Ok(Imported {
        model,
        mesh_files,
        warnings: ctx.warnings,
    })
}
