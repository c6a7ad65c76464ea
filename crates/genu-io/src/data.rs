use nalgebra::{Matrix3, Matrix6};

/// A 3-D point or vector in the lab frame (m, N or N m).
pub type Vec3 = nalgebra::Vector3<f64>;

/// Marker trajectories: `frames[f][m]` is marker `names[m]` at `times[f]`, in
/// metres in the lab frame, `None` where the marker was not seen (occluded,
/// NaN or a negative C3D residual). Missing is data, not an error: the MKO
/// gives such a marker weight 0 in that frame.
#[derive(Clone, Debug, PartialEq)]
pub struct MarkerData {
    /// Marker labels, in column order.
    pub names: Vec<String>,
    /// Frames per second.
    pub rate: f64,
    /// Time of each frame (s).
    pub times: Vec<f64>,
    /// `frames[f][m]`: position of marker `m` at frame `f` (m, lab frame), `None` where missing.
    pub frames: Vec<Vec<Option<Vec3>>>,
}

impl MarkerData {
    /// Frames at `rate` starting at `t0`, all markers missing.
    pub fn empty(names: Vec<String>, rate: f64, t0: f64, n_frames: usize) -> Self {
        let n = names.len();
        MarkerData {
            names,
            rate,
            times: (0..n_frames).map(|f| t0 + f as f64 / rate).collect(),
            frames: vec![vec![None; n]; n_frames],
        }
    }
    /// Number of frames.
    pub fn n_frames(&self) -> usize {
        self.frames.len()
    }
    /// Number of markers.
    pub fn n_markers(&self) -> usize {
        self.names.len()
    }
    /// Index of a marker by its exact name.
    pub fn index(&self, name: &str) -> Option<usize> {
        self.names.iter().position(|n| n == name)
    }
    /// One marker over all frames.
    pub fn trajectory(&self, marker: usize) -> Vec<Option<Vec3>> {
        self.frames
            .iter()
            .map(|fr| fr.get(marker).copied().flatten())
            .collect()
    }
    /// Replace one marker's trajectory (length must equal the frame count; extra
    /// entries are ignored, missing ones leave the frame unchanged).
    pub fn set_trajectory(&mut self, marker: usize, traj: &[Option<Vec3>]) {
        for (fr, p) in self.frames.iter_mut().zip(traj) {
            if let Some(slot) = fr.get_mut(marker) {
                *slot = *p;
            }
        }
    }
    /// The same markers in another frame: `p' = rot * p + shift` (e.g. a Z-up lab
    /// into OpenSim's Y-up ground).
    pub fn transformed(&self, rot: &Matrix3<f64>, shift: &Vec3) -> MarkerData {
        let mut out = self.clone();
        for fr in out.frames.iter_mut() {
            for p in fr.iter_mut().flatten() {
                *p = rot * *p + shift;
            }
        }
        out
    }
    /// Number of markers seen in each frame.
    pub fn visible_per_frame(&self) -> Vec<usize> {
        self.frames
            .iter()
            .map(|fr| fr.iter().filter(|p| p.is_some()).count())
            .collect()
    }
}

/// Analog channels as stored in a C3D after scale, offset and general scale,
/// in the units the file gives per channel (`units`, e.g. "N", "Nmm", "V").
#[derive(Clone, Debug, PartialEq)]
pub struct AnalogData {
    /// Channel labels.
    pub names: Vec<String>,
    /// Unit of each channel as the file gives it (e.g. "N", "Nmm", "V").
    pub units: Vec<String>,
    /// Samples per second.
    pub rate: f64,
    /// `samples[channel][sample]`.
    pub samples: Vec<Vec<f64>>,
}

impl AnalogData {
    /// Number of samples per channel.
    pub fn n_samples(&self) -> usize {
        self.samples.first().map_or(0, Vec::len)
    }
    /// Index of a channel by its exact label.
    pub fn index(&self, name: &str) -> Option<usize> {
        self.names.iter().position(|n| n == name)
    }
}

/// Where a plate is and how its channels map to force and moment: the C3D
/// FORCE_PLATFORM parameters of one plate, converted to metres.
#[derive(Clone, Debug, PartialEq)]
pub struct PlateGeometry {
    /// C3D plate type: 2 (six channels Fx Fy Fz Mx My Mz) or 4 (same, through `cal_matrix`).
    pub plate_type: u8,
    /// Corners in the lab (m), numbered as in C3D: the +x+y, -x+y, -x-y, +x-y
    /// quadrants of the plate's own frame.
    pub corners: [Vec3; 4],
    /// FORCE_PLATFORM:ORIGIN (m, plate frame) as stored in the file: the offset
    /// between the transducer origin and the centre of the working surface.
    /// Its sign follows the file; see [`PlateGeometry::surface_from_sensor`].
    pub origin: Vec3,
    /// Analog channel indices (0-based) of Fx, Fy, Fz, Mx, My, Mz.
    pub channels: [usize; 6],
    /// Type 4 only: maps the six raw channels to forces and moments.
    pub cal_matrix: Option<Matrix6<f64>>,
}

impl PlateGeometry {
    /// A level type-2 plate with its surface centre at `centre`, its own x axis
    /// along `forward` (projected onto the floor), z down (against `up`),
    /// `length` along x and `width` along y (m), the transducer `thickness` (m)
    /// below the surface, channels `first_channel..first_channel + 6`.
    pub fn level(
        centre: Vec3,
        up: Vec3,
        forward: Vec3,
        length: f64,
        width: f64,
        thickness: f64,
        first_channel: usize,
    ) -> PlateGeometry {
        let z = -up.normalize();
        let x = (forward - z * forward.dot(&z)).normalize();
        let y = z.cross(&x);
        let rot = Matrix3::from_columns(&[x, y, z]);
        let (a, b) = (length / 2.0, width / 2.0);
        let c = |sx: f64, sy: f64| centre + rot * Vec3::new(sx * a, sy * b, 0.0);
        PlateGeometry {
            plate_type: 2,
            corners: [c(1.0, 1.0), c(-1.0, 1.0), c(-1.0, -1.0), c(1.0, -1.0)],
            origin: Vec3::new(0.0, 0.0, -thickness),
            channels: std::array::from_fn(|k| first_channel + k),
            cal_matrix: None,
        }
    }
    /// Plate frame axes in the lab (columns x, y, z), from the corners as ezc3d
    /// and btk do: x from corner 2 to 1, y from corner 4 to 1, z = x cross y.
    pub fn rotation(&self) -> Matrix3<f64> {
        let c = &self.corners;
        let x = c[0] - c[1];
        let y0 = c[0] - c[3];
        let z = x.cross(&y0);
        let y = z.cross(&x);
        Matrix3::from_columns(&[x.normalize(), y.normalize(), z.normalize()])
    }
    /// Centre of the working surface in the lab (mean of the corners).
    pub fn centre(&self) -> Vec3 {
        self.corners.iter().sum::<Vec3>() / 4.0
    }
    /// Vector from the transducer origin to the surface centre in plate
    /// coordinates. Files disagree on the sign of ORIGIN; as in ezc3d and btk the
    /// surface is taken to lie above the transducer (negative plate z, the plate
    /// z axis pointing down into the plate), so a positive z flips the vector.
    pub fn surface_from_sensor(&self) -> Vec3 {
        if self.origin.z > 0.0 {
            -self.origin
        } else {
            self.origin
        }
    }
    /// Upward unit normal of the surface in the lab: minus the plate z axis.
    pub fn up(&self) -> Vec3 {
        -self.rotation().column(2).into_owned()
    }
}

/// Ground reaction of one plate per sample, in the lab frame: `force` is the
/// force the plate exerts on the subject (N; upward when standing, as in an
/// OpenSim GRF file), applied at `cop` (m, on the plate surface), with the free
/// moment `free_moment` (N m, along `up`, also acting on the subject).
/// `cop` is never NaN: where the vertical force is too small to define it, it
/// is held (see [`crate::signal::guard_cop`]).
#[derive(Clone, Debug, PartialEq)]
pub struct ForcePlate {
    /// Plate name: "FP1", "FP2", ... for C3D plates, the ExternalForce's name for OpenSim loads.
    pub name: String,
    /// Samples per second.
    pub rate: f64,
    /// Time of each sample (s).
    pub times: Vec<f64>,
    /// Force on the subject per sample (N, lab frame).
    pub force: Vec<Vec3>,
    /// Centre of pressure per sample (m, lab frame, on the surface).
    pub cop: Vec<Vec3>,
    /// Free moment on the subject per sample (N m, lab frame, along `up`).
    pub free_moment: Vec<Vec3>,
    /// Upward unit normal of the plate surface in the lab.
    pub up: Vec3,
    /// A point of the plate surface (its centre for C3D plates).
    pub centre: Vec3,
    /// The C3D geometry, when the plate came from a C3D file.
    pub geometry: Option<PlateGeometry>,
}

impl ForcePlate {
    /// Number of samples.
    pub fn n_samples(&self) -> usize {
        self.force.len()
    }
    /// Force component along the upward normal (N).
    pub fn vertical_force(&self) -> Vec<f64> {
        self.force.iter().map(|f| f.dot(&self.up)).collect()
    }
    /// Free moment about the upward normal (N m).
    pub fn free_moment_vertical(&self) -> Vec<f64> {
        self.free_moment.iter().map(|t| t.dot(&self.up)).collect()
    }
    /// The same plate in another frame: points `rot * p + shift`, vectors `rot * v`.
    /// The C3D geometry is dropped (it describes the file's own lab).
    pub fn transformed(&self, rot: &Matrix3<f64>, shift: &Vec3) -> ForcePlate {
        ForcePlate {
            force: self.force.iter().map(|f| rot * f).collect(),
            cop: self.cop.iter().map(|c| rot * c + shift).collect(),
            free_moment: self.free_moment.iter().map(|t| rot * t).collect(),
            up: rot * self.up,
            centre: rot * self.centre + shift,
            geometry: None,
            ..self.clone()
        }
    }
    /// Moment of the whole ground reaction about a lab point `p` (N m).
    pub fn moment_about(&self, p: &Vec3) -> Vec<Vec3> {
        self.force
            .iter()
            .zip(&self.cop)
            .zip(&self.free_moment)
            .map(|((f, c), t)| (c - p).cross(f) + t)
            .collect()
    }
}
