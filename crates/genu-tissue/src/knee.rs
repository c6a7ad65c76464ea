//! The four contact sites of the natural knee (METHOD.md section 6):
//! medial and lateral tibiofemoral (the tibial cartilage split by the ML
//! plane through the tibial origin), patellofemoral cartilage, and the
//! patellar cartilage against the femoral subchondral bone (trochlea).
//!
//! The tibial and patellar cartilages cast (they have fewer triangles than
//! the femoral cartilage and bone in the Lenhart model, as METHOD.md's rule
//! asks); poses are those of the tibia and patella frames in the femur
//! frame, and every wrench and stiffness is in the femur frame (see
//! [`crate::contact`] for the conventions).

use crate::contact::{ContactMesh, ContactOptions, ContactPair, PairResult, PressureLaw};
use crate::mesh::Mesh;
use crate::TissueError;
use nalgebra::{Isometry3, Point3, Vector3};
use std::sync::Arc;

/// Site names, in the order of [`KneeContactResult::sites`].
pub const SITE_NAMES: [&str; 4] = [
    "tf_medial",
    "tf_lateral",
    "pf_cartilage",
    "patella_femoral_bone",
];

/// The natural knee's contact pairs; the femoral cartilage BVH is shared.
#[derive(Clone, Debug)]
pub struct KneeContact {
    pub tibiofemoral: ContactPair,
    pub patellofemoral: ContactPair,
    pub patella_bone: ContactPair,
}

/// Loads of one evaluation: the tibia's pair (two sites) and the patella's
/// two pairs.
#[derive(Clone, Debug, PartialEq)]
pub struct KneeContactResult {
    pub tibiofemoral: PairResult,
    pub patellofemoral: PairResult,
    pub patella_bone: PairResult,
}

impl KneeContactResult {
    /// The four sites in [`SITE_NAMES`] order.
    pub fn sites(&self) -> [&crate::contact::SiteResult; 4] {
        [
            &self.tibiofemoral.sites[0],
            &self.tibiofemoral.sites[1],
            &self.patellofemoral.sites[0],
            &self.patella_bone.sites[0],
        ]
    }
}

impl KneeContact {
    /// Builds the pairs from meshes in their body frames (femur meshes in
    /// the femur frame, tibial cartilage in the tibia frame, patellar
    /// cartilage in the patella frame). `ml_axis` is the tibia frame's
    /// medial-to-lateral direction (+z for a right knee in OpenSim models).
    /// `tibia_law` applies to the tibial cartilage's triangles, `patella_law`
    /// to the patellar cartilage's (in both patellar pairs), so per-triangle
    /// layer thicknesses can differ between the two.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        femur_cartilage: &Mesh,
        femur_bone: &Mesh,
        tibia_cartilage: &Mesh,
        patella_cartilage: &Mesh,
        ml_axis: &Vector3<f64>,
        tibia_law: &PressureLaw,
        patella_law: &PressureLaw,
        options: ContactOptions,
    ) -> Result<Self, TissueError> {
        let fem = Arc::new(ContactMesh::new("femur cartilage", femur_cartilage)?);
        let bone = Arc::new(ContactMesh::new("femur subchondral bone", femur_bone)?);
        let tib = Arc::new(ContactMesh::new("tibia cartilage", tibia_cartilage)?);
        let pat = Arc::new(ContactMesh::new("patella cartilage", patella_cartilage)?);
        let mut tibiofemoral =
            ContactPair::new("tf", tib, fem.clone(), tibia_law, options.clone())?;
        tibiofemoral.split_by_plane(&Point3::origin(), ml_axis, [SITE_NAMES[0], SITE_NAMES[1]]);
        let patellofemoral = ContactPair::new(
            SITE_NAMES[2],
            pat.clone(),
            fem,
            patella_law,
            options.clone(),
        )?;
        let patella_bone = ContactPair::new(SITE_NAMES[3], pat, bone, patella_law, options)?;
        Ok(Self {
            tibiofemoral,
            patellofemoral,
            patella_bone,
        })
    }

    /// All four sites at the tibia pose `x_femur_tibia` and patella pose
    /// `x_femur_patella` (both in the femur frame). The tibial and the two
    /// patellar pairs are searched concurrently (rayon).
    pub fn evaluate(
        &mut self,
        x_femur_tibia: &Isometry3<f64>,
        x_femur_patella: &Isometry3<f64>,
        with_stiffness: bool,
    ) -> KneeContactResult {
        KneeContactResult {
            tibiofemoral: self.tibiofemoral.evaluate(x_femur_tibia, with_stiffness),
            patellofemoral: self
                .patellofemoral
                .evaluate(x_femur_patella, with_stiffness),
            patella_bone: self.patella_bone.evaluate(x_femur_patella, with_stiffness),
        }
    }
}
