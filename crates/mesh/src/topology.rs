//! Triangle adjacency across edges, the edge counts it gives, and the connected pieces it defines: computed
//! once per mesh and shared by every stage that asks "which triangles touch" (ring bands, halves, unseen
//! patches); and the pieces joined through shared vertices, which need no adjacency (marching cubes'
//! specks, components).

use rayon::prelude::*;

use crate::SurfaceMesh;
use crate::march::split_at_starts;

/// No triangle across this edge: the mesh's boundary.
pub const NO_NEIGHBOUR: u32 = u32::MAX;

/// For every triangle and each of its edges `(t[e], t[e + 1])`, the triangle on the other side.
///
/// On a manifold edge that is the one other triangle sharing both vertices. Where three or more triangles
/// share an edge, each takes the lowest-numbered of the others, which still joins them all into one piece.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Adjacency {
    across: Vec<[u32; 3]>,
}

/// The mesh's undirected edges, counted by how its triangles use them.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub(crate) struct EdgeCounts {
    /// Undirected edges.
    pub(crate) edges: usize,
    /// Edges with one triangle.
    pub(crate) boundary: usize,
    /// Edges with more than two triangles.
    pub(crate) nonmanifold: usize,
    /// Two-triangle edges whose triangles run along them the same way.
    pub(crate) misoriented: usize,
}

impl EdgeCounts {
    fn sum(self, other: Self) -> Self {
        Self {
            edges: self.edges + other.edges,
            boundary: self.boundary + other.boundary,
            nonmanifold: self.nonmanifold + other.nonmanifold,
            misoriented: self.misoriented + other.misoriented,
        }
    }
}

/// What a triangle's side is to the triangle across it ([`Adjacency::edge_counts`]).
enum Side {
    /// No triangle across.
    Boundary,
    /// The triangle across names this side back; `same_way` when it runs along the edge as this one does.
    Pair { other: u32, same_way: bool },
    /// The triangle across, the edge's lowest, names another: its side `lowest` is on a non-manifold edge.
    Extra { lowest: (u32, usize) },
}

impl Adjacency {
    /// Finds the neighbours of `mesh`'s triangles through the triangles around each vertex: about
    /// 40 ms per million triangles on two cores, a third of sorting all edges.
    pub fn new(mesh: &SurfaceMesh) -> Self {
        let triangles = mesh.triangles();
        let around = VertexTriangles::new(triangles, mesh.vertex_count());
        let across = (0..triangles.len())
            .into_par_iter()
            .map(|t| {
                let tri = triangles[t];
                std::array::from_fn(|e| {
                    let (a, b) = (tri[e], tri[(e + 1) % 3]);
                    // Triangles around `a` are in increasing order: the first match is the lowest.
                    around
                        .of(a)
                        .iter()
                        .copied()
                        .find(|&u| u as usize != t && triangles[u as usize].contains(&b))
                        .unwrap_or(NO_NEIGHBOUR)
                })
            })
            .collect();
        Self { across }
    }

    /// The mesh's edges (those of `triangles`, this adjacency's mesh's), counted by how its triangles use
    /// them, from the neighbours alone. A side whose neighbour names it back pairs with it; on an edge of
    /// three or more triangles the two lowest pair, and every other side names the lowest but is not
    /// named back (an extra). So each edge is counted once: at a side without a neighbour (a boundary),
    /// or at the lower side of a pair; the edges with extras are the non-manifold ones, and a pair on any
    /// other edge is misoriented when both run along it the same way.
    pub(crate) fn edge_counts(&self, triangles: &[[u32; 3]]) -> EdgeCounts {
        let sides = (0..triangles.len()).into_par_iter().flat_map_iter(|t| (0..3).map(move |e| (t, e)));
        let (counts, mut nonmanifold) = sides
            .fold(
                || (EdgeCounts::default(), Vec::new()),
                |(mut counts, mut extras), (t, e)| {
                    match self.pair_of(triangles, t, e) {
                        Side::Boundary => {
                            counts.edges += 1;
                            counts.boundary += 1;
                        }
                        Side::Pair { other, same_way } => {
                            if t < other as usize {
                                counts.edges += 1;
                                counts.misoriented += usize::from(same_way);
                            }
                        }
                        Side::Extra { lowest } => extras.push(lowest),
                    }
                    (counts, extras)
                },
            )
            .reduce(
                || (EdgeCounts::default(), Vec::new()),
                |(a, mut extras), (b, more)| {
                    extras.extend(more);
                    (a.sum(b), extras)
                },
            );
        nonmanifold.sort_unstable();
        nonmanifold.dedup();
        // A non-manifold edge's pair was counted as misoriented when it runs the same way: only
        // two-triangle edges can be.
        let misoriented_pairs = (nonmanifold.iter())
            .filter(|&&(t, e)| {
                matches!(self.pair_of(triangles, t as usize, e), Side::Pair { same_way: true, .. })
            })
            .count();
        EdgeCounts {
            nonmanifold: nonmanifold.len(),
            misoriented: counts.misoriented - misoriented_pairs,
            ..counts
        }
    }

    /// What side `e` of triangle `t` is to its neighbour across it.
    fn pair_of(&self, triangles: &[[u32; 3]], t: usize, e: usize) -> Side {
        let other = self.across[t][e];
        if other == NO_NEIGHBOUR {
            return Side::Boundary;
        }
        let (a, b) = (triangles[t][e], triangles[t][(e + 1) % 3]);
        let o = triangles[other as usize];
        // The neighbour holds both ends: its side between them starts at one of them.
        let back = (0..3).find(|&n| (o[n] == a || o[n] == b) && (o[(n + 1) % 3] == a || o[(n + 1) % 3] == b));
        let back = back.expect("a neighbour shares the side's edge");
        if self.across[other as usize][back] == t as u32 {
            Side::Pair { other, same_way: o[back] == a }
        } else {
            Side::Extra { lowest: (other, back) }
        }
    }

    /// The triangles across the edges of triangle `t` ([`NO_NEIGHBOUR`] for a boundary edge).
    pub fn across(&self, t: usize) -> [u32; 3] {
        self.across[t]
    }

    /// The neighbours of triangle `t`, boundary edges left out.
    pub fn neighbours(&self, t: usize) -> impl Iterator<Item = u32> + '_ {
        self.across[t].into_iter().filter(|&u| u != NO_NEIGHBOUR)
    }

    /// Number of triangles.
    pub fn len(&self) -> usize {
        self.across.len()
    }

    /// Whether there is no triangle (never, for a [`SurfaceMesh`]'s).
    pub fn is_empty(&self) -> bool {
        self.across.is_empty()
    }
}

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

/// Splits the triangles of `mesh` into pieces joined across shared edges ([`SurfaceMesh::adjacency`]),
/// never joining triangles of different groups; `group(t)` labels triangle `t`. Pieces are numbered in
/// order of their first triangle.
///
/// A union–find that hangs the larger root under the smaller, so every set's root is its lowest triangle
/// whatever order the joins come in: the pieces are the same on any number of threads. Each thread joins
/// a block of consecutive triangles within itself, writing only its block's parents (no atomics: a
/// lock-free parallel union–find's compare-and-swaps cost more than the second core gained), and the
/// few joins across blocks follow serially.
pub fn connected_pieces(mesh: &SurfaceMesh, group: impl Fn(usize) -> u32 + Sync) -> Pieces {
    let adjacency = mesh.adjacency();
    let n = adjacency.len();
    let group: Vec<u32> = (0..n).into_par_iter().map(&group).collect();
    // Only the lower neighbour of each pair joins: a manifold edge is listed from both sides, and on an
    // edge of three or more triangles every one lists the lowest, which lists the next lowest.
    let joins = |t: usize| {
        let group = &group;
        adjacency.neighbours(t).filter(move |&u| (u as usize) < t && group[u as usize] == group[t])
    };
    let mut parent: Vec<u32> = (0..n as u32).collect();
    let block = n.div_ceil(rayon::current_num_threads()).max(1);
    let across: Vec<Vec<(u32, u32)>> = (parent.par_chunks_mut(block).enumerate())
        .map(|(b, parent)| {
            let base = b * block;
            let mut across = Vec::new();
            for t in base..base + parent.len() {
                for u in joins(t) {
                    if (u as usize) < base {
                        across.push((t as u32, u));
                    } else {
                        join(parent, base, t as u32, u);
                    }
                }
            }
            across
        })
        .collect();
    for (t, u) in across.into_iter().flatten() {
        join(&mut parent, 0, t, u);
    }
    let root: Vec<u32> = (0..n as u32).into_par_iter().map(|t| root_of(&parent, t)).collect();
    let mut piece = vec![0u32; n];
    let mut groups = Vec::new();
    for (t, &r) in root.iter().enumerate() {
        // A root is its set's lowest triangle, so a non-root's root was numbered before it.
        piece[t] = if r as usize == t {
            groups.push(group[t]);
            (groups.len() - 1) as u32
        } else {
            piece[r as usize]
        };
    }
    Pieces { piece, group: groups }
}

/// The pieces of triangles joined through shared vertices, numbered in order of their first triangle
/// (one group). Cheaper than [`connected_pieces`], and needs no [`Adjacency`]; on a surface whose every
/// vertex has one fan of triangles joined edge to edge around it, as marching cubes makes, the pieces are
/// the same.
pub(crate) fn vertex_pieces(triangles: &[[u32; 3]], vertex_count: usize) -> Pieces {
    let mut parent: Vec<u32> = (0..vertex_count as u32).collect();
    for &[a, b, c] in triangles {
        join(&mut parent, 0, a, b);
        join(&mut parent, 0, a, c);
    }
    let mut piece_of_root = vec![u32::MAX; vertex_count];
    let mut count = 0;
    let piece = (triangles.iter())
        .map(|t| {
            let slot = &mut piece_of_root[find(&mut parent, 0, t[0]) as usize];
            if *slot == u32::MAX {
                *slot = count;
                count += 1;
            }
            *slot
        })
        .collect();
    Pieces { piece, group: vec![0; count as usize] }
}

/// Joins the sets of `a` and `b` in `parent`, the parents of the elements from `base` on.
fn join(parent: &mut [u32], base: usize, a: u32, b: u32) {
    let (a, b) = (find(parent, base, a), find(parent, base, b));
    parent[a.max(b) as usize - base] = a.min(b);
}

/// The root of `x`'s set, halving the path walked (every parent is at most its child, and at least `base`
/// for the elements that `parent` holds).
fn find(parent: &mut [u32], base: usize, mut x: u32) -> u32 {
    loop {
        let p = parent[x as usize - base];
        if p == x {
            return x;
        }
        let grand = parent[p as usize - base];
        parent[x as usize - base] = grand;
        x = grand;
    }
}

/// The root of `x`'s set, without shortening the path (the paths are short once every join is done).
fn root_of(parent: &[u32], mut x: u32) -> u32 {
    while parent[x as usize] != x {
        x = parent[x as usize];
    }
    x
}

/// The triangles around each vertex, in compressed rows, each row in increasing triangle order.
struct VertexTriangles {
    start: Vec<u32>,
    triangles: Vec<u32>,
}

impl VertexTriangles {
    /// Builds the rows in parallel without atomics: each task owns a contiguous range of vertices, hence a
    /// contiguous range of the rows, and scans all triangles in order for the corners in its range, so
    /// every row comes out in increasing triangle order, on any number of threads. The scans are cheap
    /// sequential reads; the scattered writes, the costly part, are split between the tasks.
    fn new(triangles: &[[u32; 3]], vertex_count: usize) -> Self {
        let parts = rayon::current_num_threads().clamp(1, vertex_count.max(1));
        let part_len = vertex_count.div_ceil(parts).max(1);
        let corners = || triangles.iter().enumerate().flat_map(|(t, tri)| tri.map(|v| (t as u32, v)));
        let mut start = vec![0u32; vertex_count + 1];
        start[1..].par_chunks_mut(part_len).enumerate().for_each(|(p, counts)| {
            let lo = (p * part_len) as u32;
            for (_, v) in corners() {
                if let Some(c) = counts.get_mut(v.wrapping_sub(lo) as usize) {
                    *c += 1;
                }
            }
        });
        for v in 0..vertex_count {
            start[v + 1] += start[v];
        }
        let mut around = vec![0u32; 3 * triangles.len()];
        let row_starts: Vec<usize> = (0..vertex_count).step_by(part_len).map(|v| start[v] as usize).collect();
        split_at_starts(&mut around, &row_starts).into_par_iter().enumerate().for_each(|(p, rows)| {
            let lo = p * part_len;
            let hi = (lo + part_len).min(vertex_count);
            let base = start[lo];
            let mut fill: Vec<u32> = start[lo..hi].iter().map(|&s| s - base).collect();
            for (t, v) in corners() {
                if let Some(slot) = fill.get_mut((v as usize).wrapping_sub(lo)) {
                    rows[*slot as usize] = t;
                    *slot += 1;
                }
            }
        });
        Self { start, triangles: around }
    }

    fn of(&self, v: u32) -> &[u32] {
        &self.triangles[self.start[v as usize] as usize..self.start[v as usize + 1] as usize]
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
    fn neighbours_are_across_shared_edges_only() {
        let mesh = strip();
        let a = mesh.adjacency();
        let none = NO_NEIGHBOUR;
        assert_eq!(a.across(0), [none, 1, none]);
        assert_eq!(a.across(1), [none, 2, 0]);
        assert_eq!(a.across(2), [none, none, 1]);
        assert_eq!(a.across(3), [none; 3]);
        assert_eq!(a.neighbours(1).collect::<Vec<_>>(), vec![2, 0]);
    }

    #[test]
    fn three_triangles_on_one_edge_stay_joined() {
        // A fin: three triangles on the edge 0-1.
        let positions =
            vec![[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.5, 1.0, 0.0], [0.5, -1.0, 0.0], [0.5, 0.0, 1.0]];
        let normals = vec![[0.0, 0.0, 1.0]; 5];
        let mesh = SurfaceMesh::new(positions, normals, vec![[0, 1, 2], [1, 0, 3], [0, 1, 4]]).unwrap();
        assert_eq!(mesh.adjacency().across(2)[0], 0, "the lowest other one");
        assert_eq!(connected_pieces(&mesh, |_| 0).count(), 1);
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

    #[test]
    fn pieces_spread_over_every_block_come_out_whole_on_any_thread_count() {
        // Two strips of 1000 triangles each, their triangles shuffled and interleaved (strip one at even
        // indices), so each thread's block holds bits of both and most joins cross blocks.
        const LEN: u32 = 1000;
        let mut positions = Vec::new();
        for y in [0.0, 1.0, 5.0, 6.0] {
            positions.extend((0..=LEN / 2).map(|x| [x as f32, y, 0.0]));
        }
        let row = |r: u32, x: u32| r * (LEN / 2 + 1) + x;
        let strip = |r: u32, n: u32| {
            let (a, b) = (row(r, n / 2), row(r, n / 2 + 1));
            let (c, d) = (row(r + 1, n / 2), row(r + 1, n / 2 + 1));
            if n.is_multiple_of(2) { [a, b, c] } else { [b, d, c] }
        };
        let shuffled = |n: u32| n * 7919 % LEN;
        let triangles = (0..LEN).flat_map(|n| [strip(0, shuffled(n)), strip(2, shuffled(n))]).collect();
        let normals = vec![[0.0, 0.0, 1.0]; positions.len()];
        let mesh = SurfaceMesh::new(positions, normals, triangles).unwrap();
        let expected: Vec<u32> = (0..2 * LEN).map(|t| t % 2).collect();
        for threads in [1, 2, 3, 8] {
            let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
            let p = pool.install(|| connected_pieces(&mesh, |_| 0));
            assert_eq!(p.piece, expected, "{threads} threads");
            assert_eq!(p.group, vec![0, 0]);
        }
    }
}
