//! `SurfaceMesh`: the lumen surface artifact, a welded triangle mesh in mm (LPS), only constructible valid.

use std::sync::OnceLock;

use glam::DVec3;
use rayon::prelude::*;

use crate::{Adjacency, MeshError};

/// A mesh taken apart: positions, normals, triangles.
pub type MeshParts = (Vec<[f32; 3]>, Vec<[f32; 3]>, Vec<[u32; 3]>);

/// How far a vertex normal's length may stray from 1 (they are stored as `f32`).
const UNIT_TOLERANCE: f32 = 1e-3;

/// A triangle mesh of the lumen surface: positions in mm in the scan's LPS frame, unit vertex normals, and
/// triangles whose right-hand (counter-clockwise) winding faces into the lumen, towards the air where the
/// virtual cameras fly. Vertices are welded: a vertex is shared by every triangle that touches it.
///
/// Guaranteed by construction: at least one triangle, as many normals as positions, every coordinate
/// finite, every normal of unit length, every index in range, and no triangle repeating a vertex.
///
/// The mesh carries its triangle [`Adjacency`], found on first use and then shared by every user, so ring
/// bands, halves and unseen patches never redo it.
#[derive(Clone, Debug)]
pub struct SurfaceMesh {
    positions: Vec<[f32; 3]>,
    normals: Vec<[f32; 3]>,
    triangles: Vec<[u32; 3]>,
    adjacency: OnceLock<Adjacency>,
}

/// Meshes are equal when their data are: whether the adjacency was found yet does not matter.
impl PartialEq for SurfaceMesh {
    fn eq(&self, other: &Self) -> bool {
        (&self.positions, &self.normals, &self.triangles)
            == (&other.positions, &other.normals, &other.triangles)
    }
}

impl SurfaceMesh {
    /// Checks and wraps mesh data (positions mm, unit normals, counter-clockwise triangles).
    pub fn new(
        positions: Vec<[f32; 3]>,
        normals: Vec<[f32; 3]>,
        triangles: Vec<[u32; 3]>,
    ) -> Result<Self, MeshError> {
        if triangles.is_empty() {
            return Err(MeshError::EmptyMesh);
        }
        if positions.len() != normals.len() {
            return Err(MeshError::AttributeMismatch { positions: positions.len(), normals: normals.len() });
        }
        if let Some(vertex) = first_offender(&positions, |p| !p.iter().all(|c| c.is_finite())) {
            return Err(MeshError::NonFinitePosition { vertex });
        }
        let unit = |n: &[f32; 3]| {
            let len2 = n.iter().map(|c| c * c).sum::<f32>();
            len2.is_finite() && (len2.sqrt() - 1.0).abs() <= UNIT_TOLERANCE
        };
        if let Some(vertex) = first_offender(&normals, |n| !unit(n)) {
            return Err(MeshError::BadNormal { vertex });
        }
        let vertices = positions.len();
        let bad = |t: &[u32; 3]| {
            t.iter().any(|&v| v as usize >= vertices) || t[0] == t[1] || t[1] == t[2] || t[2] == t[0]
        };
        if let Some(triangle) = first_offender(&triangles, bad) {
            let t = triangles[triangle];
            if let Some(&index) = t.iter().find(|&&v| v as usize >= vertices) {
                return Err(MeshError::IndexOutOfRange { triangle, index, vertices });
            }
            return Err(MeshError::RepeatedVertex { triangle });
        }
        Ok(Self { positions, normals, triangles, adjacency: OnceLock::new() })
    }

    /// Which triangle lies across each edge of each triangle: found on the first call.
    pub fn adjacency(&self) -> &Adjacency {
        self.adjacency.get_or_init(|| Adjacency::new(self))
    }

    /// Vertex positions, mm, LPS.
    pub fn positions(&self) -> &[[f32; 3]] {
        &self.positions
    }

    /// Unit vertex normals, pointing into the lumen.
    pub fn normals(&self) -> &[[f32; 3]] {
        &self.normals
    }

    /// Triangles as vertex indices, counter-clockwise seen from inside the lumen.
    pub fn triangles(&self) -> &[[u32; 3]] {
        &self.triangles
    }

    /// Number of vertices.
    pub fn vertex_count(&self) -> usize {
        self.positions.len()
    }

    /// Number of triangles (at least one).
    pub fn triangle_count(&self) -> usize {
        self.triangles.len()
    }

    /// Position of vertex `v` in double precision, mm.
    pub fn position(&self, v: u32) -> DVec3 {
        DVec3::from(self.positions[v as usize].map(f64::from))
    }

    /// The three corners of triangle `t`, mm.
    pub fn corners(&self, t: usize) -> [DVec3; 3] {
        self.triangles[t].map(|v| self.position(v))
    }

    /// The right-hand normal of triangle `t` scaled to twice its area, mm² (into the lumen).
    pub fn face_area_vector(&self, t: usize) -> DVec3 {
        let [a, b, c] = self.corners(t);
        (b - a).cross(c - a)
    }

    /// Takes the mesh apart into positions, normals and triangles.
    pub fn into_parts(self) -> MeshParts {
        (self.positions, self.normals, self.triangles)
    }
}

/// The first item that is `bad`, as a serial scan would report it. Valid data is the common case, so the
/// items are first tested in parallel blocks, each folding its verdicts without an early exit (which
/// vectorises; rayon's `position_first` costs a few ns per item), and searched one by one only on failure.
fn first_offender<T: Sync>(items: &[T], bad: impl Fn(&T) -> bool + Sync) -> Option<usize> {
    const BLOCK: usize = 1 << 14;
    let any_bad = items.par_chunks(BLOCK).any(|block| block.iter().fold(false, |found, x| found | bad(x)));
    if any_bad { items.iter().position(bad) } else { None }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn square() -> MeshParts {
        let p = vec![[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 1.0, 0.0], [0.0, 1.0, 0.0]];
        let n = vec![[0.0, 0.0, 1.0]; 4];
        (p, n, vec![[0, 1, 2], [0, 2, 3]])
    }

    #[test]
    fn accepts_valid_and_measures_faces() {
        let (p, n, t) = square();
        let m = SurfaceMesh::new(p, n, t).expect("valid");
        assert_eq!((m.vertex_count(), m.triangle_count()), (4, 2));
        assert_eq!(m.face_area_vector(0), DVec3::new(0.0, 0.0, 1.0));
        assert_eq!(m.corners(1)[2], DVec3::new(0.0, 1.0, 0.0));
    }

    #[test]
    fn rejects_each_kind_of_bad_data() {
        let (p, n, t) = square();
        let err = |p, n, t| SurfaceMesh::new(p, n, t).expect_err("invalid");
        assert!(matches!(err(p.clone(), n.clone(), vec![]), MeshError::EmptyMesh));
        assert!(matches!(err(p.clone(), n[..3].to_vec(), t.clone()), MeshError::AttributeMismatch { .. }));
        let mut bad = p.clone();
        bad[2][1] = f32::NAN;
        assert!(matches!(err(bad, n.clone(), t.clone()), MeshError::NonFinitePosition { vertex: 2 }));
        let mut bad = n.clone();
        bad[3] = [0.0, 0.0, 2.0];
        assert!(matches!(err(p.clone(), bad, t.clone()), MeshError::BadNormal { vertex: 3 }));
        let e = err(p.clone(), n.clone(), vec![[0, 1, 4]]);
        assert!(matches!(e, MeshError::IndexOutOfRange { triangle: 0, index: 4, vertices: 4 }), "{e}");
        assert!(matches!(err(p, n, vec![[0, 1, 2], [3, 1, 3]]), MeshError::RepeatedVertex { triangle: 1 }));
    }
}
