//! Triangle meshes for contact: conversion from the model's meshes (the
//! project's one STL reader, genu_model), duplicate vertex merging, and the
//! hygiene report the contact model relies on (docs/method.md section 6:
//! consistent normals, no slivers).

use crate::TissueError;
use nalgebra::{Point3, Vector3};
use std::collections::HashMap;
use std::path::Path;

/// An indexed triangle mesh in one body frame (metres). Triangles are
/// counter-clockwise seen from outside, so (b - a) x (c - a) points out.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Mesh {
    /// Vertices in the body frame (m).
    pub vertices: Vec<Point3<f64>>,
    /// Triangles as vertex indices.
    pub triangles: Vec<[u32; 3]>,
}

impl Mesh {
    /// Area-weighted normal of triangle `t` (length = twice its area);
    /// `None` if `t` or one of its vertex indices is out of range.
    pub fn scaled_normal(&self, t: usize) -> Option<Vector3<f64>> {
        let [a, b, c] = self.corners(t)?;
        Some((b - a).cross(&(c - a)))
    }

    /// The three corners of triangle `t`, if it and its indices exist.
    pub fn corners(&self, t: usize) -> Option<[Point3<f64>; 3]> {
        let tri = self.triangles.get(t)?;
        let v = |k: usize| self.vertices.get(tri[k] as usize).copied();
        Some([v(0)?, v(1)?, v(2)?])
    }

    /// Merges vertices closer than `tolerance` (m) on a grid of that
    /// spacing, and drops triangles that collapse or index missing
    /// vertices; returns how many were dropped. STL stores every triangle's
    /// corners separately; contact needs shared vertices to judge edges and
    /// orientation.
    pub fn merge_duplicate_vertices(&mut self, tolerance: f64) -> usize {
        let inv = 1.0 / tolerance;
        let key = |p: &Point3<f64>| {
            [
                (p.x * inv).round() as i64,
                (p.y * inv).round() as i64,
                (p.z * inv).round() as i64,
            ]
        };
        let mut map: HashMap<[i64; 3], u32> = HashMap::with_capacity(self.vertices.len());
        let mut new_vertices = Vec::new();
        let mut remap = Vec::with_capacity(self.vertices.len());
        for p in &self.vertices {
            let id = *map.entry(key(p)).or_insert_with(|| {
                new_vertices.push(*p);
                (new_vertices.len() - 1) as u32
            });
            remap.push(id);
        }
        self.vertices = new_vertices;
        let before = self.triangles.len();
        self.triangles = self
            .triangles
            .iter()
            .filter(|t| t.iter().all(|&i| (i as usize) < remap.len()))
            .map(|t| t.map(|i| remap[i as usize]))
            .filter(|t| t[0] != t[1] && t[1] != t[2] && t[0] != t[2])
            .collect();
        before - self.triangles.len()
    }

    /// Reverses every triangle's winding (flips all normals).
    pub fn flip(&mut self) {
        for t in &mut self.triangles {
            t.swap(1, 2);
        }
    }

    /// Total surface area (m^2).
    pub fn area(&self) -> f64 {
        (0..self.triangles.len())
            .filter_map(|t| self.scaled_normal(t))
            .map(|n| 0.5 * n.norm())
            .sum()
    }
}

/// Tolerance used to merge STL vertices: far below any triangle edge of the
/// knee meshes (0.1 mm and more), above single-precision round-off at 0.1 m.
pub const STL_MERGE_TOLERANCE: f64 = 1e-8;

/// The model's mesh as a contact mesh: the one conversion between the two
/// (the project's STL reader is genu_model's `TriangleMesh`).
impl From<genu_model::TriangleMesh> for Mesh {
    fn from(m: genu_model::TriangleMesh) -> Self {
        Mesh {
            vertices: m.vertices,
            triangles: m.triangles,
        }
    }
}

/// Reads a binary or ASCII STL file (coordinates taken as metres) with the
/// project's reader (genu_model, which merges bit-identical corners and
/// drops triangles with a repeated corner), then merges vertices closer
/// than [`STL_MERGE_TOLERANCE`].
pub fn read_stl(path: &Path) -> Result<Mesh, TissueError> {
    let mesh = genu_model::TriangleMesh::read_stl(path).map_err(|e| match e {
        genu_model::mesh::MeshError::Io { source, .. } => TissueError::Io {
            path: path.to_path_buf(),
            source,
        },
        genu_model::mesh::MeshError::Format { message, .. } => TissueError::Mesh {
            mesh: path.display().to_string(),
            message,
        },
    })?;
    let mut mesh = Mesh::from(mesh);
    let _collapsed = mesh.merge_duplicate_vertices(STL_MERGE_TOLERANCE);
    Ok(mesh)
}

/// Parses STL bytes with the project's reader; `path` only names the
/// source in errors (which give the line for ASCII files).
pub fn parse_stl(bytes: &[u8], path: &Path) -> Result<Mesh, TissueError> {
    genu_model::TriangleMesh::from_stl_bytes(bytes)
        .map(Mesh::from)
        .map_err(|message| TissueError::Mesh {
            mesh: path.display().to_string(),
            message,
        })
}

/// What the hygiene check found.
#[derive(Clone, Debug, PartialEq)]
pub struct MeshReport {
    /// Number of vertices.
    pub vertices: usize,
    /// Number of triangles.
    pub triangles: usize,
    /// Triangles indexing a missing vertex (skipped by the other checks).
    pub bad_indices: usize,
    /// Triangles of (near) zero area.
    pub degenerate: usize,
    /// Edges used by one triangle only (an open surface has some).
    pub boundary_edges: usize,
    /// Edges used by more than two triangles.
    pub non_manifold_edges: usize,
    /// Edges whose two triangles traverse them in the same direction: the
    /// neighbours' normals disagree.
    pub inconsistent_edges: usize,
    /// Signed enclosed volume (m^3) by the divergence theorem; positive for
    /// outward normals. An open mesh is measured about the centroid of its
    /// boundary vertices, which closes a single hole with a fan of zero
    /// volume: exact for one boundary loop, an estimate for several.
    pub signed_volume: f64,
    /// Triangles whose quality 4 sqrt(3) A / (sum of squared edges) is below
    /// the threshold given (1 for equilateral, 0 for a needle or cap).
    pub slivers: Vec<u32>,
    /// Lowest triangle quality.
    pub min_quality: f64,
    /// Shortest edge (m).
    pub min_edge: f64,
    /// Longest edge (m).
    pub max_edge: f64,
}

impl MeshReport {
    /// Closed, manifold, consistently wound, outward, no degenerate faces.
    pub fn is_clean_closed(&self) -> bool {
        self.bad_indices == 0
            && self.boundary_edges == 0
            && self.non_manifold_edges == 0
            && self.inconsistent_edges == 0
            && self.degenerate == 0
            && self.signed_volume > 0.0
    }
}

/// Hygiene report: orientation consistency across shared edges, outward
/// orientation (signed volume), and triangles of quality below
/// `sliver_quality` (e.g. 0.1).
pub fn check_mesh(mesh: &Mesh, sliver_quality: f64) -> MeshReport {
    let mut edges: HashMap<(u32, u32), (u32, u32)> = HashMap::new(); // (forward, backward)
    let mut slivers = Vec::new();
    let (mut degenerate, mut volume, mut bad_indices) = (0, 0.0, 0);
    let (mut min_q, mut min_e, mut max_e) = (f64::INFINITY, f64::INFINITY, 0.0f64);
    for (t, tri) in mesh.triangles.iter().enumerate() {
        let Some([a, b, c]) = mesh.corners(t) else {
            bad_indices += 1;
            continue;
        };
        let n = (b - a).cross(&(c - a));
        let area = 0.5 * n.norm();
        let e2 = [
            (b - a).norm_squared(),
            (c - b).norm_squared(),
            (a - c).norm_squared(),
        ];
        let sum = e2[0] + e2[1] + e2[2];
        let q = if sum > 0.0 {
            4.0 * 3f64.sqrt() * area / sum
        } else {
            0.0
        };
        min_q = min_q.min(q);
        for e in e2 {
            min_e = min_e.min(e.sqrt());
            max_e = max_e.max(e.sqrt());
        }
        if area <= 1e-14 * sum.max(1e-30) || area == 0.0 {
            degenerate += 1;
        }
        if q < sliver_quality {
            slivers.push(t as u32);
        }
        for k in 0..3 {
            let (i, j) = (tri[k], tri[(k + 1) % 3]);
            let entry = edges.entry((i.min(j), i.max(j))).or_insert((0, 0));
            if i < j {
                entry.0 += 1;
            } else {
                entry.1 += 1;
            }
        }
    }
    let (mut boundary, mut non_manifold, mut inconsistent) = (0, 0, 0);
    let (mut o, mut n_o) = (Vector3::zeros(), 0.0);
    for (&(i, j), &(f, b)) in &edges {
        match f + b {
            1 => {
                boundary += 1;
                o += mesh.vertices[i as usize].coords + mesh.vertices[j as usize].coords;
                n_o += 2.0;
            }
            2 => {
                if f != 1 {
                    inconsistent += 1
                }
            }
            _ => non_manifold += 1,
        }
    }
    if n_o > 0.0 {
        o /= n_o;
    }
    for t in 0..mesh.triangles.len() {
        if let Some([a, b, c]) = mesh.corners(t) {
            let (a, b, c) = (a.coords - o, b.coords - o, c.coords - o);
            volume += a.dot(&b.cross(&c)) / 6.0;
        }
    }
    MeshReport {
        vertices: mesh.vertices.len(),
        triangles: mesh.triangles.len(),
        bad_indices,
        degenerate,
        boundary_edges: boundary,
        non_manifold_edges: non_manifold,
        inconsistent_edges: inconsistent,
        signed_volume: volume,
        slivers,
        min_quality: min_q,
        min_edge: min_e,
        max_edge: max_e,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cube_ascii() -> String {
        // Unit cube, two triangles per face, outward winding, as ASCII STL.
        let v = |i: u32| Point3::new((i & 1) as f64, ((i >> 1) & 1) as f64, ((i >> 2) & 1) as f64);
        let faces: [[u32; 4]; 6] = [
            [0, 2, 3, 1],
            [4, 5, 7, 6],
            [0, 1, 5, 4],
            [2, 6, 7, 3],
            [0, 4, 6, 2],
            [1, 3, 7, 5],
        ];
        let mut s = String::from("solid cube\n");
        for f in faces {
            for tri in [[f[0], f[1], f[2]], [f[0], f[2], f[3]]] {
                s.push_str(" facet normal 0 0 0\n  outer loop\n");
                for i in tri {
                    let p = v(i);
                    s.push_str(&format!("   vertex {} {} {}\n", p.x, p.y, p.z));
                }
                s.push_str("  endloop\n endfacet\n");
            }
        }
        s.push_str("endsolid cube\n");
        s
    }

    fn to_binary(mesh: &Mesh) -> Vec<u8> {
        let mut b = vec![0u8; 80];
        b.extend_from_slice(&(mesh.triangles.len() as u32).to_le_bytes());
        for t in &mesh.triangles {
            b.extend_from_slice(&[0u8; 12]);
            for &i in t {
                let p = mesh.vertices[i as usize];
                for x in [p.x, p.y, p.z] {
                    b.extend_from_slice(&(x as f32).to_le_bytes());
                }
            }
            b.extend_from_slice(&[0u8; 2]);
        }
        b
    }

    #[test]
    fn ascii_and_binary_cube_merge_and_check() {
        let p = Path::new("cube.stl");
        let mut m = parse_stl(cube_ascii().as_bytes(), p).unwrap();
        // The reader shares bit-identical corners already.
        assert_eq!(m.vertices.len(), 8);
        assert_eq!(m.merge_duplicate_vertices(STL_MERGE_TOLERANCE), 0);
        assert_eq!(m.vertices.len(), 8);
        assert_eq!(m.triangles.len(), 12);
        let r = check_mesh(&m, 0.1);
        assert!(r.is_clean_closed(), "{r:?}");
        assert!((r.signed_volume - 1.0).abs() < 1e-12);
        let mut b = parse_stl(&to_binary(&m), p).unwrap();
        b.merge_duplicate_vertices(STL_MERGE_TOLERANCE);
        assert_eq!(b, m);
        // One flipped face is caught as three inconsistent edges; flipping
        // everything gives a negative volume.
        let mut bad = m.clone();
        bad.triangles[0].swap(1, 2);
        let r = check_mesh(&bad, 0.1);
        assert_eq!(r.inconsistent_edges, 3);
        bad.flip();
        bad.triangles[0].swap(1, 2);
        assert!(check_mesh(&bad, 0.1).signed_volume < 0.0);
    }

    #[test]
    fn sliver_is_reported() {
        let m = Mesh {
            vertices: vec![
                Point3::new(0.0, 0.0, 0.0),
                Point3::new(1.0, 0.0, 0.0),
                Point3::new(0.5, 0.01, 0.0),
                Point3::new(0.5, 0.8, 0.0),
            ],
            triangles: vec![[0, 1, 2], [0, 1, 3]],
        };
        let r = check_mesh(&m, 0.1);
        assert_eq!(r.slivers, vec![0]);
        assert_eq!(r.boundary_edges, 4);
        assert_eq!(r.inconsistent_edges, 1);
        // A triangle pointing at a missing vertex is counted, not a panic.
        let mut broken = m.clone();
        broken.triangles.push([0, 1, 9]);
        assert_eq!(check_mesh(&broken, 0.1).bad_indices, 1);
        assert_eq!(broken.merge_duplicate_vertices(1e-9), 1);
    }

    #[test]
    fn truncated_ascii_is_an_error_with_line() {
        let text = "solid x\n facet normal 0 0 1\n outer loop\n vertex 0 0 0\n vertex 1 0\n";
        match parse_stl(text.as_bytes(), Path::new("bad.stl")) {
            Err(TissueError::Mesh { mesh, message }) => {
                assert_eq!(mesh, "bad.stl");
                assert!(message.contains("line 5"), "{message}");
            }
            other => panic!("expected a parse error, got {other:?}"),
        }
    }
}
