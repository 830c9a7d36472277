//! Connected pieces of a triangle mesh: triangles are joined when they share an edge (both vertices of a
//! welded mesh) and a group label. Used for "each ring is one band" here and "each half is one piece" in
//! `flyover-split`.

use std::sync::atomic::{AtomicU32, Ordering};

use flyover_mesh::SurfaceMesh;
use rayon::prelude::*;

/// The pieces of a mesh's triangles, each within one group.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Pieces {
    /// Piece of each triangle, numbered in order of each piece's first triangle.
    pub piece: Vec<u32>,
    /// Group of each piece.
    pub group: Vec<u32>,
}

impl Pieces {
    /// Number of pieces.
    pub fn count(&self) -> usize {
        self.group.len()
    }

    /// Number of pieces of each group `0..groups` (groups beyond are not counted).
    pub fn per_group(&self, groups: usize) -> Vec<u32> {
        let mut counts = vec![0u32; groups];
        for &g in &self.group {
            if let Some(c) = counts.get_mut(g as usize) {
                *c += 1;
            }
        }
        counts
    }
}

/// Splits the triangles of `mesh` into pieces joined through shared edges, never joining triangles of
/// different groups; `group(t)` labels triangle `t`.
///
/// Each triangle looks, in parallel, at the triangles around its vertices for those sharing an edge, and
/// joins their sets in a lock-free union–find that always hangs the larger root under the smaller: every
/// set's root is its lowest triangle, whatever order the joins came in, so pieces are numbered by their
/// first triangle on any number of threads.
pub fn connected_pieces(mesh: &SurfaceMesh, group: impl Fn(usize) -> u32 + Sync) -> Pieces {
    let triangles = mesh.triangles();
    let group: Vec<u32> = (0..triangles.len()).into_par_iter().map(&group).collect();
    let around = VertexTriangles::new(triangles, mesh.vertex_count());
    let sets = DisjointSets::new(triangles.len());
    (0..triangles.len()).into_par_iter().for_each(|t| {
        let tri = triangles[t];
        for e in 0..3 {
            let (a, b) = (tri[e], tri[(e + 1) % 3]);
            for &u in around.of(a) {
                let u = u as usize;
                if u > t && group[u] == group[t] && triangles[u].contains(&b) {
                    sets.union(t as u32, u as u32);
                }
            }
        }
    });
    let root: Vec<u32> = (0..triangles.len() as u32).into_par_iter().map(|t| sets.find(t)).collect();
    // Roots are their sets' lowest triangles: numbering roots in order numbers pieces by first triangle.
    let mut piece_of_root = vec![u32::MAX; triangles.len()];
    let mut groups = Vec::new();
    for (t, &r) in root.iter().enumerate() {
        if r as usize == t {
            piece_of_root[t] = groups.len() as u32;
            groups.push(group[t]);
        }
    }
    let piece = root.par_iter().map(|&r| piece_of_root[r as usize]).collect();
    Pieces { piece, group: groups }
}

/// The triangles around each vertex, in compressed rows.
struct VertexTriangles {
    start: Vec<u32>,
    triangles: Vec<u32>,
}

impl VertexTriangles {
    fn new(triangles: &[[u32; 3]], vertex_count: usize) -> Self {
        let mut start = vec![0u32; vertex_count + 1];
        for &v in triangles.iter().flatten() {
            start[v as usize + 1] += 1;
        }
        for v in 0..vertex_count {
            start[v + 1] += start[v];
        }
        let mut fill = start.clone();
        let mut around = vec![0u32; 3 * triangles.len()];
        for (t, tri) in triangles.iter().enumerate() {
            for &v in tri {
                around[fill[v as usize] as usize] = t as u32;
                fill[v as usize] += 1;
            }
        }
        Self { start, triangles: around }
    }

    fn of(&self, v: u32) -> &[u32] {
        &self.triangles[self.start[v as usize] as usize..self.start[v as usize + 1] as usize]
    }
}

/// Lock-free union–find: every parent is at most its child, so roots are the sets' smallest elements and
/// no cycle can form; finds halve the paths they walk.
struct DisjointSets {
    parent: Vec<AtomicU32>,
}

impl DisjointSets {
    fn new(n: usize) -> Self {
        Self { parent: (0..n as u32).map(AtomicU32::new).collect() }
    }

    fn find(&self, mut x: u32) -> u32 {
        loop {
            let p = self.parent[x as usize].load(Ordering::Acquire);
            if p == x {
                return x;
            }
            let grand = self.parent[p as usize].load(Ordering::Acquire);
            // Halving: point past the parent. Losing the race only leaves a longer path.
            let _ = self.parent[x as usize].compare_exchange(p, grand, Ordering::AcqRel, Ordering::Relaxed);
            x = grand;
        }
    }

    fn union(&self, a: u32, b: u32) {
        let (mut a, mut b) = (a, b);
        loop {
            (a, b) = (self.find(a), self.find(b));
            if a == b {
                return;
            }
            let (lo, hi) = (a.min(b), a.max(b));
            // Hang `hi` under `lo` only while `hi` is still a root; else retry from the new roots.
            if self.parent[hi as usize].compare_exchange(hi, lo, Ordering::AcqRel, Ordering::Relaxed).is_ok()
            {
                return;
            }
        }
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    /// A strip of four triangles in the plane z = 0: 0-1 and 1-2 share an edge, 2-3 only a vertex.
    fn strip() -> SurfaceMesh {
        let positions: Vec<[f32; 3]> =
            [[0.0, 0.0], [1.0, 0.0], [0.0, 1.0], [1.0, 1.0], [2.0, 1.0], [3.0, 1.0], [2.0, 2.0]]
                .iter()
                .map(|&[x, y]| [x, y, 0.0])
                .collect();
        let normals = vec![[0.0, 0.0, 1.0]; positions.len()];
        SurfaceMesh::new(positions, normals, vec![[0, 1, 2], [1, 3, 2], [3, 4, 2], [4, 5, 6]]).unwrap()
    }

    #[test]
    fn edges_join_vertices_do_not() {
        let p = connected_pieces(&strip(), |_| 0);
        assert_eq!(p.piece, vec![0, 0, 0, 1]);
        assert_eq!(p.group, vec![0, 0]);
        assert_eq!(p.per_group(1), vec![2]);
    }

    #[test]
    fn groups_are_never_joined() {
        let p = connected_pieces(&strip(), |t| (t % 2) as u32);
        assert_eq!(p.piece, vec![0, 1, 2, 3]);
        assert_eq!(p.per_group(2), vec![2, 2]);
        let p = connected_pieces(&strip(), |t| u32::from(t >= 2));
        assert_eq!(p.count(), 3);
        assert_eq!(p.group, vec![0, 1, 1]);
    }
}
