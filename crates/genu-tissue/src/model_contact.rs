//! A model's contact pairs as contact sites (docs/method.md section 6): every
//! pair of [`genu_model::Model::contact_pairs`] with its meshes, pressure law
//! and sites, nothing named in code. A pair is one site named after it, or
//! two where the model splits its casting mesh by a plane (the medial and
//! lateral tibiofemoral compartments); a new site is a new pair in the model
//! file.
//!
//! Each pair's pose is its casting mesh frame in its target mesh frame, and
//! its wrench and stiffness are in the target mesh frame
//! ([`crate::contact`]'s conventions).

use crate::contact::{
    ContactMesh, ContactOptions, ContactPair, MeshLayer, PairResult, PairScratch, PressureLaw,
    SiteResult, Thickness,
};
use crate::law::ArticularLaw;
use crate::mesh::{Mesh, STL_MERGE_TOLERANCE};
use crate::TissueError;
use genu_model::{BodyId, MissedThickness, Model, TriangleMesh};
use nalgebra::{Isometry3, Point3, Vector3};
use std::sync::Arc;

/// A mesh's frame: its body and its pose in the body.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MeshFrame {
    /// The body the mesh moves with.
    pub body: BodyId,
    /// The mesh frame in the body frame.
    pub offset: Isometry3<f64>,
}

/// One contact pair of the model, ready to evaluate.
#[derive(Clone, Debug)]
pub struct ModelPair {
    /// The pair's name in the model.
    pub name: String,
    /// Casting triangles against the target surface, with its sites.
    pub pair: ContactPair,
    /// Frame of the casting mesh.
    pub casting: MeshFrame,
    /// Frame of the target mesh.
    pub target: MeshFrame,
}

/// Every contact pair of a model, in the model's order; immutable once
/// built (its evaluations' buffers are a [`ContactWorkspace`]).
#[derive(Clone, Debug)]
pub struct ModelContact {
    /// The pairs, in [`Model::contact_pairs`] order.
    pub pairs: Vec<ModelPair>,
}

/// The evaluation buffers of every pair of a [`ModelContact`], in its
/// order ([`ModelContact::workspace`]); after an evaluation of pair k,
/// `pairs[k]` holds its triangles in contact.
#[derive(Clone, Debug, Default)]
pub struct ContactWorkspace {
    /// One scratch per pair.
    pub pairs: Vec<PairScratch>,
}

/// Loads of one evaluation of every pair, in [`ModelContact::pairs`] order.
#[derive(Clone, Debug, PartialEq)]
pub struct ContactResult {
    /// One result per pair, in the target mesh frame of its pair.
    pub pairs: Vec<PairResult>,
}

impl ContactResult {
    /// Every site of every pair, in [`ModelContact::site_names`] order.
    pub fn sites(&self) -> impl Iterator<Item = &SiteResult> {
        self.pairs.iter().flat_map(|p| p.sites.iter())
    }
}

/// A model mesh for contact, with the duplicate-vertex merge of
/// [`crate::read_stl`].
fn tissue_mesh(m: TriangleMesh) -> Mesh {
    let mut mesh = Mesh::from(m);
    mesh.merge_duplicate_vertices(STL_MERGE_TOLERANCE);
    mesh
}

/// A mesh's layer: its modulus and Poisson's ratio, and its thickness per
/// triangle measured to its bone when the model asks for variable
/// thickness and names a bone (back) mesh: the distance along the inward
/// normal from the centroid to the first crossing of the bone, raised to
/// `min_thickness` when thinner; where the normal meets no bone within
/// `max_thickness` (e.g. at the rim), `min_thickness` as OpenSim-JAM's
/// Smith2018ContactMesh sets it, or the median of the measured ones, as
/// the model's `missed_thickness` says. Else the constant `thickness`.
fn mesh_layer(
    desc: &genu_model::ContactMesh,
    cartilage: &Mesh,
    bone: Option<&Mesh>,
) -> Result<MeshLayer, TissueError> {
    let layer = |thickness| MeshLayer {
        young: desc.elastic_modulus,
        poisson: desc.poissons_ratio,
        thickness,
    };
    let Some(bone) = bone.filter(|_| desc.use_variable_thickness) else {
        return Ok(layer(Thickness::Constant(desc.thickness)));
    };
    let c = ContactMesh::new(desc.name.clone(), cartilage)?;
    let b = ContactMesh::new(format!("{} bone", desc.name), bone)?;
    let h = crate::thickness_along_normals(&c, &b, desc.max_thickness);
    let missed = match desc.missed_thickness {
        MissedThickness::MinThickness => desc.min_thickness,
        MissedThickness::Median => {
            let mut found: Vec<f64> = h.iter().flatten().copied().collect();
            found.sort_by(f64::total_cmp);
            found
                .get(found.len() / 2)
                .copied()
                .unwrap_or(desc.thickness)
        }
    };
    Ok(layer(Thickness::PerTriangle(
        h.iter()
            .map(|h| h.unwrap_or(missed).max(desc.min_thickness))
            .collect(),
    )))
}

impl ModelContact {
    /// Builds every pair of `model`. `mesh` reads a mesh file named in the
    /// model (relative to the model folder); each mesh is read and its BVH
    /// built once, however many pairs use it. `options` apply to every pair.
    pub fn new(
        model: &Model,
        mut mesh: impl FnMut(&str) -> Result<TriangleMesh, String>,
        options: &ContactOptions,
    ) -> Result<Self, TissueError> {
        let n = model.contact_meshes.len();
        let mut surfaces: Vec<Option<(Arc<ContactMesh>, Mesh)>> = vec![None; n];
        let mut layers: Vec<Option<MeshLayer>> = vec![None; n];
        let mut read = |file: &str| {
            mesh(file)
                .map(tissue_mesh)
                .map_err(|message| TissueError::Mesh {
                    mesh: file.to_string(),
                    message,
                })
        };
        let mut pairs = Vec::with_capacity(model.contact_pairs.len());
        for p in &model.contact_pairs {
            for id in [p.casting_id, p.target_id] {
                if surfaces[id].is_none() {
                    let desc = &model.contact_meshes[id];
                    let m = read(&desc.mesh_file)?;
                    surfaces[id] = Some((Arc::new(ContactMesh::new(desc.name.clone(), &m)?), m));
                }
            }
            let law = ArticularLaw {
                formulation: p.formulation,
                layers: p.layers,
            };
            // The target's layer only where the law compresses it.
            let layered = if law.uses_target() {
                vec![p.casting_id, p.target_id]
            } else {
                vec![p.casting_id]
            };
            for id in layered {
                if layers[id].is_none() {
                    let desc = &model.contact_meshes[id];
                    let bone = desc.back_mesh_file.as_deref().map(&mut read).transpose()?;
                    let cartilage = &surfaces[id].as_ref().expect("read above").1;
                    layers[id] = Some(mesh_layer(desc, cartilage, bone.as_ref())?);
                }
            }
            let surface = |id: usize| surfaces[id].as_ref().expect("read above").0.clone();
            let casting_layer = layers[p.casting_id].clone().expect("made above");
            let law = PressureLaw::Articular {
                law,
                target: layers[p.target_id]
                    .clone()
                    .unwrap_or_else(|| casting_layer.clone()),
                casting: casting_layer,
            };
            let mut pair = ContactPair::new(
                &p.name,
                surface(p.casting_id),
                surface(p.target_id),
                &law,
                options.clone(),
            )
            .map_err(|e| TissueError::Model(format!("contact pair {}: {e}", p.name)))?;
            let frame = |id: usize| {
                let f = &model.contact_meshes[id].frame;
                MeshFrame {
                    body: f.body_id,
                    offset: f.offset.isometry(),
                }
            };
            let casting = frame(p.casting_id);
            if let Some(split) = &p.split {
                // The plane through the casting body's origin, in the mesh frame.
                let normal = casting.offset.rotation.inverse() * Vector3::from(split.normal);
                if !(normal.norm() > 0.0) || !normal.iter().all(|x| x.is_finite()) {
                    return Err(TissueError::Model(format!(
                        "contact pair {}: the split's normal {:?} is not a direction",
                        p.name, split.normal
                    )));
                }
                let point = casting.offset.inverse() * Point3::origin();
                pair.split_by_plane(&point, &normal, [&split.sites[0], &split.sites[1]]);
            }
            pairs.push(ModelPair {
                name: p.name.clone(),
                pair,
                casting,
                target: frame(p.target_id),
            });
        }
        let contact = ModelContact { pairs };
        let names = contact.site_names();
        if let Some(dup) = names
            .iter()
            .enumerate()
            .find(|(i, n)| names[..*i].contains(n))
        {
            return Err(TissueError::Model(format!(
                "two contact sites are named '{}'",
                dup.1
            )));
        }
        Ok(contact)
    }

    /// Buffers for evaluating these pairs.
    pub fn workspace(&self) -> ContactWorkspace {
        ContactWorkspace {
            pairs: self.pairs.iter().map(|p| p.pair.scratch()).collect(),
        }
    }

    /// The sites' names, pair by pair.
    pub fn site_names(&self) -> Vec<String> {
        self.pairs
            .iter()
            .flat_map(|p| p.pair.site_names().iter().cloned())
            .collect()
    }
}
