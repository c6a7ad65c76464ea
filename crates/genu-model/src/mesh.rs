//! Triangle meshes: STL reading (binary and ASCII) and binary STL writing.

use std::path::Path;

use nalgebra::Point3;

/// An indexed triangle mesh (vertices in metres, in the frame of its body).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct TriangleMesh {
    /// Vertex positions (m).
    pub vertices: Vec<Point3<f64>>,
    /// Vertex indices of each triangle, corners in the file's order.
    pub triangles: Vec<[u32; 3]>,
}

/// Why a mesh file could not be read.
#[derive(Debug, thiserror::Error)]
pub enum MeshError {
    /// The file cannot be read.
    #[error("{file}: cannot read: {source}")]
    Io {
        /// The file.
        file: String,
        /// The underlying I/O error.
        source: std::io::Error,
    },
    /// The file is not a well-formed STL.
    #[error("{file}: {message}")]
    Format {
        /// The file.
        file: String,
        /// What is malformed.
        message: String,
    },
}

impl TriangleMesh {
    /// Reads an STL file; coincident corners are merged into shared vertices.
    pub fn read_stl(path: &Path) -> Result<TriangleMesh, MeshError> {
        let bytes = std::fs::read(path).map_err(|source| MeshError::Io {
            file: path.display().to_string(),
            source,
        })?;
        TriangleMesh::from_stl_bytes(&bytes).map_err(|message| MeshError::Format {
            file: path.display().to_string(),
            message,
        })
    }

    /// Parses STL bytes (binary or ASCII); the error says what is malformed.
    pub fn from_stl_bytes(bytes: &[u8]) -> Result<TriangleMesh, String> {
        let corners = if is_binary(bytes) {
            binary_corners(bytes)?
        } else {
            ascii_corners(bytes)?
        };
        Ok(TriangleMesh::from_corners(&corners))
    }

    /// Builds an indexed mesh from triangle corners, merging exact duplicates.
    pub fn from_corners(corners: &[[f32; 3]]) -> TriangleMesh {
        let mut index = std::collections::HashMap::new();
        let mut mesh = TriangleMesh::default();
        let mut ids = Vec::with_capacity(corners.len());
        for c in corners {
            let key = c.map(f32::to_bits);
            let id = *index.entry(key).or_insert_with(|| {
                mesh.vertices
                    .push(Point3::new(c[0] as f64, c[1] as f64, c[2] as f64));
                (mesh.vertices.len() - 1) as u32
            });
            ids.push(id);
        }
        for t in ids.chunks_exact(3) {
            if t[0] != t[1] && t[1] != t[2] && t[0] != t[2] {
                mesh.triangles.push([t[0], t[1], t[2]]);
            }
        }
        mesh
    }

    /// Binary STL (single precision, as the format is).
    pub fn to_stl_bytes(&self, header: &str) -> Vec<u8> {
        let mut out = vec![0u8; 80];
        for (o, b) in out.iter_mut().zip(header.bytes()) {
            *o = b;
        }
        out.extend_from_slice(&(self.triangles.len() as u32).to_le_bytes());
        for t in &self.triangles {
            let [a, b, c] = t.map(|i| self.vertices[i as usize]);
            let n = (b - a)
                .cross(&(c - a))
                .try_normalize(0.0)
                .unwrap_or_default();
            for v in [n.x, n.y, n.z, a.x, a.y, a.z, b.x, b.y, b.z, c.x, c.y, c.z] {
                out.extend_from_slice(&(v as f32).to_le_bytes());
            }
            out.extend_from_slice(&[0, 0]);
        }
        out
    }
}

fn is_binary(bytes: &[u8]) -> bool {
    if bytes.len() < 84 {
        return false;
    }
    let n = u32::from_le_bytes([bytes[80], bytes[81], bytes[82], bytes[83]]) as usize;
    // Some binary files start with "solid" too: the size decides.
    bytes.len() == 84 + 50 * n || !bytes.starts_with(b"solid")
}

fn binary_corners(bytes: &[u8]) -> Result<Vec<[f32; 3]>, String> {
    let n = u32::from_le_bytes([bytes[80], bytes[81], bytes[82], bytes[83]]) as usize;
    // Fewer bytes: a truncated file. Whole triangles beyond the count: a
    // count that lost some (a few trailing bytes some writers add are fine).
    let held = bytes.len().saturating_sub(84) / 50;
    if held != n {
        return Err(format!(
            "binary STL header (bytes 80-83) declares {n} triangles but the file size ({} bytes) holds {held}",
            bytes.len()
        ));
    }
    let f = |o: usize| f32::from_le_bytes([bytes[o], bytes[o + 1], bytes[o + 2], bytes[o + 3]]);
    let mut out = Vec::with_capacity(3 * n);
    for t in 0..n {
        let base = 84 + 50 * t + 12;
        for k in 0..3 {
            let o = base + 12 * k;
            let p = [f(o), f(o + 4), f(o + 8)];
            if !p.iter().all(|v| v.is_finite()) {
                return Err(format!("triangle {t} has a non-finite vertex"));
            }
            out.push(p);
        }
    }
    Ok(out)
}

fn ascii_corners(bytes: &[u8]) -> Result<Vec<[f32; 3]>, String> {
    let text =
        std::str::from_utf8(bytes).map_err(|_| "neither binary STL nor ASCII text".to_string())?;
    let mut out = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let mut w = line.split_whitespace();
        if w.next() == Some("vertex") {
            let mut p = [0f32; 3];
            for v in &mut p {
                *v = w
                    .next()
                    .and_then(|t| t.parse().ok())
                    .ok_or_else(|| format!("line {}: bad vertex", i + 1))?;
            }
            out.push(p);
        }
    }
    if out.is_empty() || out.len() % 3 != 0 {
        return Err(format!(
            "ASCII STL with {} vertices (not whole triangles)",
            out.len()
        ));
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn binary_round_trip_keeps_the_mesh() {
        let m = TriangleMesh {
            vertices: vec![
                Point3::new(0.0, 0.0, 0.0),
                Point3::new(1.0, 0.0, 0.0),
                Point3::new(0.0, 1.0, 0.0),
                Point3::new(0.0, 0.0, 1.0),
            ],
            triangles: vec![[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]],
        };
        let back = TriangleMesh::from_stl_bytes(&m.to_stl_bytes("test")).unwrap();
        // Vertices are renumbered in order of appearance; the triangles' corners stay.
        let corners = |m: &TriangleMesh| {
            m.triangles
                .iter()
                .map(|t| t.map(|i| m.vertices[i as usize]))
                .collect::<Vec<_>>()
        };
        assert_eq!(back.vertices.len(), 4);
        assert_eq!(corners(&back), corners(&m));
    }

    #[test]
    fn truncated_binary_is_an_error() {
        let m = TriangleMesh {
            vertices: vec![
                Point3::origin(),
                Point3::new(1.0, 0.0, 0.0),
                Point3::new(0.0, 1.0, 0.0),
            ],
            triangles: vec![[0, 1, 2]],
        };
        let mut b = m.to_stl_bytes("x");
        b.truncate(b.len() - 10);
        assert!(TriangleMesh::from_stl_bytes(&b).is_err());
    }
}
