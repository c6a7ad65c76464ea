//! The model's data: immutable after loading, shared by reference. Components
//! refer to each other by name in files; `Model::finish` resolves the names to
//! indices once, so that algorithms index plain vectors.

use std::collections::{BTreeMap, HashMap};

use nalgebra::{Isometry3, Matrix3, Point3, Rotation3, Translation3, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

use crate::function::{Function, FunctionError};

/// Index of a body in `Model::bodies` (0 is ground).
pub type BodyId = usize;
/// Index of a coordinate in `Model::coordinates`.
pub type CoordId = usize;

/// A frame fixed in a body: translation (m) and body-fixed X-Y-Z rotation
/// angles (rad), as OpenSim's PhysicalOffsetFrame.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
pub struct Offset {
    /// Translation of the frame's origin in the body frame (m).
    pub translation: [f64; 3],
    /// Body-fixed X-Y-Z rotation angles of the frame relative to the body (rad).
    pub orientation: [f64; 3],
}

impl Offset {
    /// No translation, no rotation: the body frame itself.
    pub const IDENTITY: Offset = Offset {
        translation: [0.0; 3],
        orientation: [0.0; 3],
    };

    /// The frame's pose in its body: x_body = R x_frame + t.
    pub fn isometry(&self) -> Isometry3<f64> {
        Isometry3::from_parts(
            Translation3::from(Vector3::from(self.translation)),
            UnitQuaternion::from_rotation_matrix(&xyz_body_fixed(self.orientation)),
        )
    }

    /// The offset whose isometry is `iso` (angles recovered as body-fixed X-Y-Z).
    pub fn from_isometry(iso: &Isometry3<f64>) -> Offset {
        Offset {
            translation: iso.translation.vector.into(),
            orientation: xyz_angles(&iso.rotation.to_rotation_matrix()),
        }
    }
}

/// Rotation for body-fixed X-Y-Z angles: R = Rx(a) Ry(b) Rz(c) (OpenSim's
/// convention for frame orientations and wrap objects).
pub fn xyz_body_fixed(a: [f64; 3]) -> Rotation3<f64> {
    Rotation3::from_axis_angle(&Vector3::x_axis(), a[0])
        * Rotation3::from_axis_angle(&Vector3::y_axis(), a[1])
        * Rotation3::from_axis_angle(&Vector3::z_axis(), a[2])
}

/// Inverse of [`xyz_body_fixed`].
pub fn xyz_angles(r: &Rotation3<f64>) -> [f64; 3] {
    let m: &Matrix3<f64> = r.matrix();
    let b = m[(0, 2)].clamp(-1.0, 1.0).asin();
    let a = (-m[(1, 2)]).atan2(m[(2, 2)]);
    let c = (-m[(0, 1)]).atan2(m[(0, 0)]);
    [a, b, c]
}

/// A frame attached to a body.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BodyFrame {
    /// Name of the body the frame is fixed in.
    pub body: String,
    /// Pose of the frame in that body.
    #[serde(flatten)]
    pub offset: Offset,
    /// Index of `body`, resolved by `Model::finish` (0 until then).
    #[serde(skip)]
    pub body_id: BodyId,
}

impl BodyFrame {
    /// A frame in the body named `body` (its index resolved later by `Model::finish`).
    pub fn new(body: &str, offset: Offset) -> BodyFrame {
        BodyFrame {
            body: body.to_string(),
            offset,
            body_id: 0,
        }
    }
}

/// A named frame fixed in a body: an OpenSim PhysicalOffsetFrame owned by a
/// body (DM.osim's femur_implant and tibia_implant, the implant components'
/// frames), kept by the import so that measures can be taken in it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct NamedFrame {
    /// The frame's own name (the last element of its OpenSim path).
    pub name: String,
    /// Its body and its pose in that body.
    #[serde(flatten)]
    pub frame: BodyFrame,
}

/// A rigid body: mass (kg), centre of mass (m, body frame), inertia about the
/// centre of mass in the body frame [Ixx, Iyy, Izz, Ixy, Ixz, Iyz] (kg m^2).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Body {
    /// Unique body name (OpenSim's).
    pub name: String,
    /// Mass (kg).
    pub mass: f64,
    /// Centre of mass in the body frame (m).
    pub mass_center: [f64; 3],
    /// Inertia about the centre of mass in the body frame, [Ixx, Iyy, Izz, Ixy, Ixz, Iyz] (kg m^2).
    pub inertia: [f64; 6],
}

impl Body {
    /// The symmetric 3x3 inertia tensor about the centre of mass, in the body frame (kg m^2).
    pub fn inertia_matrix(&self) -> Matrix3<f64> {
        let i = self.inertia;
        Matrix3::new(i[0], i[3], i[4], i[3], i[1], i[5], i[4], i[5], i[2])
    }
}

/// Whether a coordinate is an angle (rad) or a length (m).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum MotionType {
    /// An angle (rad).
    Rotational,
    /// A length (m).
    Translational,
}

/// A generalised coordinate.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Coordinate {
    /// Unique coordinate name (OpenSim's, e.g. `knee_flex_r`).
    pub name: String,
    /// The joint whose transform it drives.
    pub joint: String,
    /// Whether values are angles (rad) or lengths (m).
    pub motion: MotionType,
    /// Value of the default pose (rad or m).
    pub default_value: f64,
    /// Allowed range [min, max] (rad or m).
    pub range: [f64; 2],
    /// Whether the value is kept within `range`.
    #[serde(default)]
    pub clamped: bool,
    /// Whether the value is held at `default_value`.
    #[serde(default)]
    pub locked: bool,
}

/// One of the six axes of a CustomJoint's SpatialTransform: a unit axis and
/// the function of (at most one) coordinate giving the angle (rad) or the
/// displacement (m) along it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TransformAxis {
    /// The axis, in the joint's parent frame for translations and body-fixed for rotations.
    pub axis: [f64; 3],
    /// The driving coordinate; none for a constant axis.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub coordinate: Option<String>,
    /// The angle (rad) or displacement (m) as a function of the coordinate's value.
    pub function: Function,
    /// Index of `coordinate`, resolved by `Model::finish`.
    #[serde(skip)]
    pub coord_id: Option<CoordId>,
}

/// How the child moves in the parent frame.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "type", rename_all = "snake_case")]
pub enum JointKind {
    /// OpenSim CustomJoint: rotations 1..3 applied body-fixed in order, then
    /// translations 4..6 along the parent-frame axes.
    Custom {
        /// The six transform axes: three rotations, then three translations.
        axes: Vec<TransformAxis>,
    },
    /// No relative motion: the child frame coincides with the parent frame.
    Weld,
}

/// A joint: the child body's frame `child_frame` moves relative to the
/// parent's `parent_frame` by the joint transform.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Joint {
    /// Unique joint name (OpenSim's, e.g. `knee_r`).
    pub name: String,
    /// The frame in the parent body the joint moves from.
    pub parent_frame: BodyFrame,
    /// The frame in the child body that is moved by the joint transform.
    pub child_frame: BodyFrame,
    /// The joint's type and transform axes.
    #[serde(flatten)]
    pub kind: JointKind,
}

/// A marker fixed in a body (m).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Marker {
    /// Unique marker name as in the trials' files.
    pub name: String,
    /// Name of the body the marker is fixed in.
    pub body: String,
    /// Position in the body frame (m).
    pub location: [f64; 3],
    /// An anatomical landmark: calibration and marker placement keep its
    /// location (OpenSim's `fixed`); other markers are technical ones.
    #[serde(default)]
    pub fixed: bool,
    /// Index of `body`, resolved by `Model::finish`.
    #[serde(skip)]
    pub body_id: BodyId,
}

/// Shape of a wrap object (m).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "shape", rename_all = "snake_case")]
pub enum WrapShape {
    /// An ellipsoid centred at the frame's origin, axes along the frame's axes.
    Ellipsoid {
        /// Semi-axis lengths along x, y and z (m).
        dimensions: [f64; 3],
    },
    /// A cylinder along the frame's z axis, centred at its origin.
    Cylinder {
        /// Radius (m).
        radius: f64,
        /// Length along the axis (m).
        length: f64,
    },
    /// A sphere centred at the frame's origin.
    Sphere {
        /// Radius (m).
        radius: f64,
    },
    /// A torus about the frame's z axis, centred at its origin.
    Torus {
        /// Inner radius (m, OpenSim WrapTorus's inner_radius).
        inner_radius: f64,
        /// Outer radius (m, OpenSim WrapTorus's outer_radius).
        outer_radius: f64,
    },
}

/// A wrap surface fixed in a body. `quadrant` restricts wrapping to one side
/// ("all", "x", "-x", "y", ...), as in OpenSim.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct WrapObject {
    /// Unique wrap object name; paths refer to it.
    pub name: String,
    /// The body and the surface's frame in it.
    pub frame: BodyFrame,
    /// The surface.
    #[serde(flatten)]
    pub shape: WrapShape,
    /// The side the path is kept on: "all", "x", "-x", "y", "-y", "z" or "-z".
    pub quadrant: String,
    /// Whether paths wrap over it (inactive objects are ignored).
    #[serde(default = "yes")]
    pub active: bool,
}

fn yes() -> bool {
    true
}

/// A point of a muscle or ligament path.
// A moving point holds its three functions inline: paths have a few
// hundred points, built once, so boxing would buy nothing.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "type", rename_all = "snake_case")]
pub enum PathPointKind {
    /// Fixed in its body at `location`.
    Fixed,
    /// Active only while `coordinate` is within `range` (OpenSim ConditionalPathPoint).
    Conditional {
        /// Name of the coordinate that switches the point on.
        coordinate: String,
        /// Range [min, max] of the coordinate (rad or m) in which the point is used.
        range: [f64; 2],
        /// Index of `coordinate`, resolved by `Model::finish`.
        #[serde(skip)]
        coord_id: CoordId,
    },
    /// Location components are functions of coordinates (OpenSim MovingPathPoint);
    /// a missing component keeps `location`'s value.
    Moving {
        /// The x component (m) as a function of the named coordinate.
        x: Option<(String, Function)>,
        /// The y component (m) as a function of the named coordinate.
        y: Option<(String, Function)>,
        /// The z component (m) as a function of the named coordinate.
        z: Option<(String, Function)>,
        /// Indices of the three coordinates, resolved by `Model::finish`.
        #[serde(skip)]
        coord_ids: [Option<CoordId>; 3],
    },
}

/// A point of a geometry path: fixed, conditional or moving in its body.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PathPoint {
    /// Name of the body the point is in.
    pub body: String,
    /// Position in the body frame (m); for a moving point, the value of components without a function.
    pub location: [f64; 3],
    /// Fixed, conditional or moving.
    #[serde(flatten)]
    pub kind: PathPointKind,
    /// Index of `body`, resolved by `Model::finish`.
    #[serde(skip)]
    pub body_id: BodyId,
}

/// A wrap object a path may wrap over, between path points `range` (1-based,
/// inclusive, as OpenSim; None for the whole path).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PathWrap {
    /// Name of the wrap object.
    pub wrap_object: String,
    /// OpenSim's wrap method for ellipsoids: "hybrid" (or empty), "midpoint" or "axial".
    pub method: String,
    /// First and last path point (1-based, inclusive) between which it wraps; None for the whole path.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub range: Option<[i32; 2]>,
    /// Index of `wrap_object` in `Model::wrap_objects`, resolved by `Model::finish`.
    #[serde(skip)]
    pub wrap_id: usize,
}

/// A path through points, wrapping over wrap objects in the order given.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GeometryPath {
    /// The path points, origin to insertion.
    pub points: Vec<PathPoint>,
    /// The wrap objects the path may wrap over, applied in this order.
    #[serde(default)]
    pub wraps: Vec<PathWrap>,
}

/// A Hill-type muscle-tendon unit (Millard 2012 parameters, SI).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Muscle {
    /// Unique muscle name (OpenSim's, e.g. `vasmed_r`).
    pub name: String,
    /// Maximum isometric force (N).
    pub max_isometric_force: f64,
    /// Optimal fibre length (m).
    pub optimal_fiber_length: f64,
    /// Tendon slack length (m).
    pub tendon_slack_length: f64,
    /// Pennation angle at optimal fibre length (rad).
    pub pennation_angle_at_optimal: f64,
    /// Maximum contraction velocity in optimal fibre lengths per second.
    pub max_contraction_velocity: f64,
    /// The muscle-tendon path, origin to insertion.
    pub path: GeometryPath,
}

/// The force law of a ligament bundle that has none named: OpenSim-JAM's
/// Blankevoort1991Ligament.
pub const DEFAULT_LIGAMENT_LAW: &str = "blankevoort1991";

fn default_ligament_law() -> String {
    DEFAULT_LIGAMENT_LAW.to_string()
}

fn is_default_ligament_law(law: &str) -> bool {
    law == DEFAULT_LIGAMENT_LAW
}

/// A ligament bundle: a path and a force law. Every law has a slack length;
/// Blankevoort 1991's parameters (stiffness in N per unit strain, transition
/// strain, damping) are fields as OpenSim-JAM names them, the parameters of
/// other laws go in `parameters` (genu_tissue's ligament laws say which).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Ligament {
    /// Unique bundle name (OpenSim-JAM's, e.g. `ACLam1`).
    pub name: String,
    /// The force law by name (genu_tissue knows which); default
    /// [`DEFAULT_LIGAMENT_LAW`].
    #[serde(
        default = "default_ligament_law",
        skip_serializing_if = "is_default_ligament_law"
    )]
    pub law: String,
    /// Blankevoort stiffness (N per unit strain).
    pub linear_stiffness: f64,
    /// Slack length: the length at which the bundle starts to carry force (m).
    pub slack_length: f64,
    /// Strain at which the toe region turns linear (dimensionless).
    pub transition_strain: f64,
    /// Normalised damping (OpenSim-JAM's damping_coefficient, N s per unit strain rate).
    pub damping_coefficient: f64,
    /// Parameters of a law other than Blankevoort's, by name (SI units).
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub parameters: BTreeMap<String, f64>,
    /// The bundle's path, origin to insertion.
    pub path: GeometryPath,
}

/// A cartilage or implant surface for elastic-foundation contact.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ContactMesh {
    /// Unique mesh name; contact pairs refer to it.
    pub name: String,
    /// The body and the mesh's frame in it.
    pub frame: BodyFrame,
    /// Mesh file (binary STL, metres, in `frame`), relative to the model folder.
    pub mesh_file: String,
    /// Elastic modulus of the layer (Pa).
    pub elastic_modulus: f64,
    /// Poisson's ratio of the layer (dimensionless).
    pub poissons_ratio: f64,
    /// Uniform thickness (m), used unless a variable thickness is computed
    /// from `back_mesh_file`.
    pub thickness: f64,
    /// Whether the thickness per triangle is measured to `back_mesh_file` rather than uniform.
    #[serde(default)]
    pub use_variable_thickness: bool,
    /// The bone (back) surface under the cartilage, relative to the model folder.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub back_mesh_file: Option<String>,
    /// Lower bound of the variable thickness (m).
    pub min_thickness: f64,
    /// Upper bound of the variable thickness (m).
    pub max_thickness: f64,
    /// The variable thickness of a triangle whose inward normal meets no
    /// bone within `max_thickness` (e.g. at the rim).
    #[serde(default, skip_serializing_if = "MissedThickness::is_default")]
    pub missed_thickness: MissedThickness,
}

/// The variable thickness where a triangle's inward normal meets no bone
/// within `max_thickness`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum MissedThickness {
    /// `min_thickness`, as OpenSim-JAM's Smith2018ContactMesh sets it.
    #[default]
    MinThickness,
    /// The median of the mesh's measured thicknesses.
    Median,
}

impl MissedThickness {
    fn is_default(&self) -> bool {
        *self == Self::default()
    }
}

/// Pressure-depth law of an elastic-foundation contact pair (OpenSim-JAM's
/// elastic_foundation_formulation).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ContactFormulation {
    /// Bei and Fregly's thin layer: pressure proportional to depth.
    Linear,
    /// Blankevoort 1991's layer: pressure grows as -ln(1 - depth/thickness).
    Nonlinear,
}

/// Which elastic layers a contact pair's pressure law has.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ContactLayers {
    /// One layer as thick as the two meshes' together, with their mean
    /// elastic modulus and Poisson's ratio (OpenSim-JAM's
    /// use_lumped_contact_model = true, its default).
    #[default]
    Lumped,
    /// Each mesh's own layer, in series at one pressure
    /// (use_lumped_contact_model = false).
    PerMesh,
    /// The casting mesh's layer alone on a rigid target (Bei and Fregly's
    /// single layer; not an OpenSim-JAM option).
    Casting,
}

/// Two contact sites of one pair: the casting triangles on either side of a
/// plane through the casting body's origin (e.g. the medial and lateral
/// tibiofemoral compartments divided by the tibia's ML plane).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ContactSplit {
    /// The plane's normal in the casting body's frame.
    pub normal: [f64; 3],
    /// Names of the sites behind and in front of the plane.
    pub sites: [String; 2],
}

/// A contact pair: triangles of `casting` are tested against `target`. Its
/// loads are one contact site named after the pair, or two with `split`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ContactPair {
    /// Unique pair name; names its contact site unless `split` names two.
    pub name: String,
    /// Name of the mesh whose triangles are cast.
    pub casting: String,
    /// Name of the mesh they are tested against.
    pub target: String,
    /// Least penetration depth the ray casting looks for (m; OpenSim-JAM's min_proximity).
    pub min_proximity: f64,
    /// Greatest penetration depth the ray casting looks for (m; OpenSim-JAM's max_proximity).
    pub max_proximity: f64,
    /// The pressure-depth law.
    pub formulation: ContactFormulation,
    /// The elastic layers the law compresses.
    #[serde(default)]
    pub layers: ContactLayers,
    /// The plane dividing the pair into two contact sites, if any.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub split: Option<ContactSplit>,
    /// Index of `casting` in `Model::contact_meshes`, resolved by `Model::finish`.
    #[serde(skip)]
    pub casting_id: usize,
    /// Index of `target` in `Model::contact_meshes`, resolved by `Model::finish`.
    #[serde(skip)]
    pub target_id: usize,
}

impl ContactPair {
    /// The names of its contact sites: the split's two, else the pair's own.
    pub fn site_names(&self) -> Vec<String> {
        match &self.split {
            Some(s) => s.sites.to_vec(),
            None => vec![self.name.clone()],
        }
    }
}

/// A linear spring-damper on a coordinate (OpenSim SpringGeneralizedForce).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CoordinateSpring {
    /// Unique spring name.
    pub name: String,
    /// Name of the coordinate it acts on.
    pub coordinate: String,
    /// Stiffness (N m/rad for a rotational coordinate, N/m for a translational one).
    pub stiffness: f64,
    /// Coordinate value at which the spring is relaxed (rad or m).
    pub rest_length: f64,
    /// Damping (N m s/rad or N s/m).
    pub viscosity: f64,
    /// Index of `coordinate`, resolved by `Model::finish`.
    #[serde(skip)]
    pub coord_id: CoordId,
}

/// A complete model.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Model {
    /// Model name.
    pub name: String,
    /// Gravity in the ground frame (m/s^2).
    pub gravity: [f64; 3],
    /// Authors and sources, as the file gives them.
    #[serde(default)]
    pub credits: String,
    /// Bodies; the first is ground.
    pub bodies: Vec<Body>,
    /// Joints, each parent before its children.
    pub joints: Vec<Joint>,
    /// Generalised coordinates, in the order of every coordinate vector q.
    pub coordinates: Vec<Coordinate>,
    /// Markers fixed in bodies.
    #[serde(default)]
    pub markers: Vec<Marker>,
    /// Wrap surfaces fixed in bodies.
    #[serde(default)]
    pub wrap_objects: Vec<WrapObject>,
    /// Muscle-tendon units.
    #[serde(default)]
    pub muscles: Vec<Muscle>,
    /// Ligament bundles.
    #[serde(default)]
    pub ligaments: Vec<Ligament>,
    /// Cartilage and implant surfaces.
    #[serde(default)]
    pub contact_meshes: Vec<ContactMesh>,
    /// Mesh pairs in contact.
    #[serde(default)]
    pub contact_pairs: Vec<ContactPair>,
    /// Spring-dampers on coordinates.
    #[serde(default)]
    pub coordinate_springs: Vec<CoordinateSpring>,
    /// Named frames fixed in bodies (see [`NamedFrame`]).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub frames: Vec<NamedFrame>,
    /// The knee the pipeline studies (anatomical frames, patellar tendon);
    /// derived at import, see `genu_kinematics::anatomy`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub knee: Option<Knee>,
    /// Name lookups and tree structure, built by `Model::finish`.
    #[serde(skip)]
    pub index: Index,
}

/// Which leg.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Side {
    /// The right leg.
    Right,
    /// The left leg.
    Left,
}

impl Side {
    /// +1 when the model's +z axis points lateral (right leg), -1 otherwise.
    pub fn lateral_sign(self) -> f64 {
        match self {
            Side::Right => 1.0,
            Side::Left => -1.0,
        }
    }
}

/// A named anatomical point in a body, with the rule that placed it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Landmark {
    /// Landmark name.
    pub name: String,
    /// Name of the body it is fixed in.
    pub body: String,
    /// Position in the body frame (m).
    pub location: [f64; 3],
    /// How the landmark was placed, as text (e.g. the mesh vertex furthest
    /// to one side, or a joint's origin).
    pub rule: String,
}

/// The rigid patellar tendon of the 11-DOF knee: one distance constraint
/// between the mean tibial and the mean patellar attachment of `bundles`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PatellarTendon {
    /// Names of the ligament bundles that make the tendon.
    pub bundles: Vec<String>,
    /// Mean attachment on the tibia, in the tibia body frame (m).
    pub tibia_point: [f64; 3],
    /// Mean attachment on the patella, in the patella body frame (m).
    pub patella_point: [f64; 3],
    /// Distance between the two at the model's default pose (m).
    pub length: f64,
}

/// The knee of interest: its joints, bodies, anatomical frames and tendon.
///
/// Anatomical frames keep the model's axis directions (x anterior, y
/// superior, z to the right), so they are proper rotations on either side;
/// clinical measures turn z into "lateral" with `side.lateral_sign()`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Knee {
    /// Which leg the knee is on.
    pub side: Side,
    /// Name of the tibiofemoral joint (femur to tibia).
    pub tibiofemoral_joint: String,
    /// Name of the patellofemoral joint (femur to patella).
    pub patellofemoral_joint: String,
    /// Femoral anatomical frame.
    pub femur: BodyFrame,
    /// Tibial anatomical frame.
    pub tibia: BodyFrame,
    /// Patellar anatomical frame.
    pub patella: BodyFrame,
    /// Anatomical points the frames were built from.
    pub landmarks: Vec<Landmark>,
    /// The rigid patellar tendon of the 11-DOF knee.
    pub patellar_tendon: PatellarTendon,
    /// Named model frames ([`NamedFrame`]) that replace the derived
    /// `femur`, `tibia` or `patella` frame when the model is loaded, e.g.
    /// `anatomical_frames = { femur = "femur_implant", tibia = "tibia_implant" }`.
    /// The clinical measures read the axes as x anterior, y superior, z to
    /// the right, so a frame named here must have them (DM.osim's implant
    /// frames are turned half a turn about y from the bones': x posterior,
    /// z to the left, so they are not named in its model.toml).
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub anatomical_frames: BTreeMap<String, String>,
}

/// Name lookups and the tree structure, derived by `Model::finish`.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Index {
    /// Body index by name.
    pub bodies: HashMap<String, BodyId>,
    /// Coordinate index by name.
    pub coordinates: HashMap<String, CoordId>,
    /// Marker index by name.
    pub markers: HashMap<String, usize>,
    /// Muscle index by name.
    pub muscles: HashMap<String, usize>,
    /// Ligament index by name.
    pub ligaments: HashMap<String, usize>,
    /// Wrap object index by name.
    pub wrap_objects: HashMap<String, usize>,
    /// Joint index by name.
    pub joints: HashMap<String, usize>,
    /// For each body, the joint that moves it (None for ground).
    pub joint_of_body: Vec<Option<usize>>,
    /// For each body, its parent body (None for ground).
    pub parent_of_body: Vec<Option<BodyId>>,
}

/// Why a model is inconsistent.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ModelError {
    /// A component names another that the model does not have.
    #[error("{what} '{owner}' refers to unknown {kind} '{name}'")]
    Unknown {
        /// Kind of the component that refers (e.g. "marker").
        what: &'static str,
        /// Name of that component.
        owner: String,
        /// Kind of the missing component (e.g. "body").
        kind: &'static str,
        /// The missing name.
        name: String,
    },
    /// Two components of one kind share a name.
    #[error("duplicate {kind} name '{name}'")]
    Duplicate {
        /// Kind of component (e.g. "body").
        kind: &'static str,
        /// The name given twice.
        name: String,
    },
    /// The joint tree is broken (a closed loop, a parent not connected to
    /// ground) or a custom joint has not six transform axes.
    #[error("joint '{joint}': {message}")]
    Joint {
        /// Name of the joint.
        joint: String,
        /// What is wrong with it.
        message: String,
    },
    /// A body that no joint connects to the tree.
    #[error("body '{body}' is moved by no joint")]
    Unattached {
        /// Name of the body.
        body: String,
    },
    /// A function of the model (a joint axis or a moving path point) is invalid.
    #[error("function of {owner}: {source}")]
    Function {
        /// The component the function belongs to.
        owner: String,
        /// What is wrong with the function.
        source: FunctionError,
    },
    /// A value without physical sense (NaN, a negative mass, an inverted range).
    #[error("{component}: {field} {message}")]
    Invalid {
        /// Name of the component.
        component: String,
        /// The offending field.
        field: String,
        /// What is wrong with its value.
        message: String,
    },
}

fn index_names<'a>(
    kind: &'static str,
    names: impl Iterator<Item = &'a str>,
) -> Result<HashMap<String, usize>, ModelError> {
    let mut map = HashMap::new();
    for (i, n) in names.enumerate() {
        if map.insert(n.to_string(), i).is_some() {
            return Err(ModelError::Duplicate {
                kind,
                name: n.to_string(),
            });
        }
    }
    Ok(map)
}

fn lookup(
    map: &HashMap<String, usize>,
    what: &'static str,
    owner: &str,
    kind: &'static str,
    name: &str,
) -> Result<usize, ModelError> {
    map.get(name).copied().ok_or_else(|| ModelError::Unknown {
        what,
        owner: owner.to_string(),
        kind,
        name: name.to_string(),
    })
}

impl Model {
    /// The named frame `name` (see [`NamedFrame`]).
    pub fn frame(&self, name: &str) -> Option<&BodyFrame> {
        self.frames
            .iter()
            .find(|f| f.name == name)
            .map(|f| &f.frame)
    }

    /// Checks the model, sorts joints parent-first, resolves names to indices
    /// and prepares functions. Every constructor of a model ends here.
    pub fn finish(mut self) -> Result<Model, ModelError> {
        crate::validate::check(&self)?;
        let bodies = index_names("body", self.bodies.iter().map(|b| b.name.as_str()))?;
        let coordinates = index_names(
            "coordinate",
            self.coordinates.iter().map(|c| c.name.as_str()),
        )?;
        let nb = self.bodies.len();

        // Sort joints so that every parent body is placed before its children.
        let mut placed = vec![false; nb];
        placed[0] = true;
        let mut remaining: Vec<Joint> = std::mem::take(&mut self.joints);
        let mut sorted = Vec::with_capacity(remaining.len());
        while !remaining.is_empty() {
            let before = remaining.len();
            let mut rest = Vec::new();
            for mut j in remaining {
                j.parent_frame.body_id =
                    lookup(&bodies, "joint", &j.name, "body", &j.parent_frame.body)?;
                j.child_frame.body_id =
                    lookup(&bodies, "joint", &j.name, "body", &j.child_frame.body)?;
                if placed[j.parent_frame.body_id] {
                    if placed[j.child_frame.body_id] {
                        return Err(ModelError::Joint {
                            joint: j.name.clone(),
                            message: format!(
                                "body '{}' already has a joint (closed loops are not supported)",
                                j.child_frame.body
                            ),
                        });
                    }
                    placed[j.child_frame.body_id] = true;
                    sorted.push(j);
                } else {
                    rest.push(j);
                }
            }
            if rest.len() == before {
                return Err(ModelError::Joint {
                    joint: rest[0].name.clone(),
                    message: format!(
                        "parent body '{}' is not connected to ground",
                        rest[0].parent_frame.body
                    ),
                });
            }
            remaining = rest;
        }
        self.joints = sorted;
        if let Some(b) = placed.iter().position(|p| !p) {
            return Err(ModelError::Unattached {
                body: self.bodies[b].name.clone(),
            });
        }
        let joints = index_names("joint", self.joints.iter().map(|j| j.name.as_str()))?;
        let mut joint_of_body = vec![None; nb];
        let mut parent_of_body = vec![None; nb];
        for (ji, j) in self.joints.iter_mut().enumerate() {
            joint_of_body[j.child_frame.body_id] = Some(ji);
            parent_of_body[j.child_frame.body_id] = Some(j.parent_frame.body_id);
            if let JointKind::Custom { axes } = &mut j.kind {
                if axes.len() != 6 {
                    return Err(ModelError::Joint {
                        joint: j.name.clone(),
                        message: format!(
                            "a custom joint needs 6 transform axes, has {}",
                            axes.len()
                        ),
                    });
                }
                for (k, ax) in axes.iter_mut().enumerate() {
                    ax.function
                        .prepare()
                        .map_err(|source| ModelError::Function {
                            owner: format!("joint '{}' axis {}", j.name, k + 1),
                            source,
                        })?;
                    let n = Vector3::from(ax.axis).norm();
                    if !(n > 0.0) {
                        return Err(ModelError::Joint {
                            joint: j.name.clone(),
                            message: format!("axis {} is zero", k + 1),
                        });
                    }
                    ax.axis = (Vector3::from(ax.axis) / n).into();
                    ax.coord_id = match &ax.coordinate {
                        Some(c) => Some(lookup(&coordinates, "joint", &j.name, "coordinate", c)?),
                        None => None,
                    };
                }
            }
        }
        for c in &self.coordinates {
            lookup(&joints, "coordinate", &c.name, "joint", &c.joint)?;
        }
        for m in &mut self.markers {
            m.body_id = lookup(&bodies, "marker", &m.name, "body", &m.body)?;
        }
        for w in &mut self.wrap_objects {
            w.frame.body_id = lookup(&bodies, "wrap object", &w.name, "body", &w.frame.body)?;
        }
        let wrap_objects = index_names(
            "wrap object",
            self.wrap_objects.iter().map(|w| w.name.as_str()),
        )?;
        let resolve_path = |owner: &str, p: &mut GeometryPath| -> Result<(), ModelError> {
            for pt in &mut p.points {
                pt.body_id = lookup(&bodies, "path of", owner, "body", &pt.body)?;
                match &mut pt.kind {
                    PathPointKind::Fixed => {}
                    PathPointKind::Conditional {
                        coordinate,
                        coord_id,
                        ..
                    } => {
                        *coord_id =
                            lookup(&coordinates, "path of", owner, "coordinate", coordinate)?
                    }
                    PathPointKind::Moving { x, y, z, coord_ids } => {
                        for (k, comp) in [x, y, z].into_iter().enumerate() {
                            if let Some((c, f)) = comp {
                                f.prepare().map_err(|source| ModelError::Function {
                                    owner: format!("moving path point of '{owner}'"),
                                    source,
                                })?;
                                coord_ids[k] =
                                    Some(lookup(&coordinates, "path of", owner, "coordinate", c)?);
                            }
                        }
                    }
                }
            }
            for w in &mut p.wraps {
                w.wrap_id = lookup(
                    &wrap_objects,
                    "path of",
                    owner,
                    "wrap object",
                    &w.wrap_object,
                )?;
            }
            Ok(())
        };
        for m in &mut self.muscles {
            resolve_path(&m.name, &mut m.path)?;
        }
        for l in &mut self.ligaments {
            resolve_path(&l.name, &mut l.path)?;
        }
        for c in &mut self.contact_meshes {
            c.frame.body_id = lookup(&bodies, "contact mesh", &c.name, "body", &c.frame.body)?;
        }
        let meshes = index_names(
            "contact mesh",
            self.contact_meshes.iter().map(|m| m.name.as_str()),
        )?;
        for p in &mut self.contact_pairs {
            p.casting_id = lookup(&meshes, "contact pair", &p.name, "contact mesh", &p.casting)?;
            p.target_id = lookup(&meshes, "contact pair", &p.name, "contact mesh", &p.target)?;
        }
        for s in &mut self.coordinate_springs {
            s.coord_id = lookup(&coordinates, "spring", &s.name, "coordinate", &s.coordinate)?;
        }
        index_names("frame", self.frames.iter().map(|f| f.name.as_str()))?;
        for f in &mut self.frames {
            f.frame.body_id = lookup(&bodies, "frame", &f.name, "body", &f.frame.body)?;
        }
        if let Some(k) = &mut self.knee {
            for (role, name) in &k.anatomical_frames {
                let slot = match role.as_str() {
                    "femur" => &mut k.femur,
                    "tibia" => &mut k.tibia,
                    "patella" => &mut k.patella,
                    _ => {
                        return Err(ModelError::Unknown {
                            what: "knee",
                            owner: "anatomical_frames".into(),
                            kind: "role (femur, tibia, patella)",
                            name: role.clone(),
                        })
                    }
                };
                let named = self.frames.iter().find(|f| &f.name == name);
                *slot = named
                    .map(|f| f.frame.clone())
                    .ok_or_else(|| ModelError::Unknown {
                        what: "knee",
                        owner: format!("anatomical_frames.{role}"),
                        kind: "frame",
                        name: name.clone(),
                    })?;
            }
            for f in [&mut k.femur, &mut k.tibia, &mut k.patella] {
                f.body_id = lookup(&bodies, "knee", "anatomical frame", "body", &f.body)?;
            }
            for j in [&k.tibiofemoral_joint, &k.patellofemoral_joint] {
                lookup(&joints, "knee", "definition", "joint", j)?;
            }
        }
        self.index = Index {
            markers: index_names("marker", self.markers.iter().map(|m| m.name.as_str()))?,
            muscles: index_names("muscle", self.muscles.iter().map(|m| m.name.as_str()))?,
            ligaments: index_names("ligament", self.ligaments.iter().map(|m| m.name.as_str()))?,
            bodies,
            coordinates,
            wrap_objects,
            joints,
            joint_of_body,
            parent_of_body,
        };
        Ok(self)
    }

    /// Index of the body named `name`, if any.
    pub fn body(&self, name: &str) -> Option<BodyId> {
        self.index.bodies.get(name).copied()
    }
    /// Index of the coordinate named `name`, if any.
    pub fn coordinate(&self, name: &str) -> Option<CoordId> {
        self.index.coordinates.get(name).copied()
    }
    /// The default value of every coordinate.
    pub fn default_coordinates(&self) -> Vec<f64> {
        self.coordinates.iter().map(|c| c.default_value).collect()
    }
    /// Sum of the body masses (kg).
    pub fn total_mass(&self) -> f64 {
        self.bodies.iter().map(|b| b.mass).sum()
    }
}

/// Point helper for body-frame locations.
pub fn point(a: [f64; 3]) -> Point3<f64> {
    Point3::from(a)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn xyz_angles_invert_the_rotation() {
        for a in [[0.1, -0.4, 1.2], [-2.0, 0.3, 0.7], [0.0, 1.4, -3.0]] {
            let back = xyz_angles(&xyz_body_fixed(a));
            let r1 = xyz_body_fixed(a);
            let r2 = xyz_body_fixed(back);
            assert!(
                (r1.matrix() - r2.matrix()).norm() < 1e-14,
                "{a:?} -> {back:?}"
            );
        }
    }
}
