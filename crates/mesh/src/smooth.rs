//! Taubin λ/μ smoothing: removes the marching-cubes stair noise without shrinking the surface much.
//!
//! Each iteration moves every vertex towards the mean of its neighbours by λ, then away by μ < −λ (Taubin
//! 1995), a low-pass filter on the mesh. Boundary vertices stay put so open ends do not creep inwards.

use glam::DVec3;
use rayon::prelude::*;

/// Shrinking step.
const LAMBDA: f64 = 0.5;
/// Inflating step; |μ| slightly above λ passes low frequencies (the shape) almost unchanged.
const MU: f64 = -0.53;

/// Smooths `positions` (mm) in place with `iterations` λ/μ pairs, computing in double precision.
pub(crate) fn taubin(positions: &mut [[f32; 3]], triangles: &[[u32; 3]], iterations: u32) {
    if iterations == 0 {
        return;
    }
    let mut wide: Vec<DVec3> = positions.iter().map(|p| DVec3::from(p.map(f64::from))).collect();
    taubin_f64(&mut wide, triangles, iterations);
    for (p, w) in positions.iter_mut().zip(&wide) {
        *p = w.as_vec3().to_array();
    }
}

fn taubin_f64(positions: &mut [DVec3], triangles: &[[u32; 3]], iterations: u32) {
    let uses = edge_uses(triangles);
    let mut fixed = vec![false; positions.len()];
    for u in uses.iter().filter(|u| u.triangles == 1) {
        fixed[u.ends.0 as usize] = true;
        fixed[u.ends.1 as usize] = true;
    }
    let (start, neighbours) = adjacency(positions.len(), uses.iter().map(|u| u.ends));
    let mut next = positions.to_vec();
    for _ in 0..iterations {
        for factor in [LAMBDA, MU] {
            next.par_iter_mut().enumerate().for_each(|(v, out)| {
                let ring = &neighbours[start[v]..start[v + 1]];
                *out = if fixed[v] || ring.is_empty() {
                    positions[v]
                } else {
                    // Summed in adjacency order, one vertex per task: thread-count independent.
                    let mean = ring.iter().map(|&n| positions[n as usize]).sum::<DVec3>() / ring.len() as f64;
                    positions[v] + factor * (mean - positions[v])
                };
            });
            positions.copy_from_slice(&next);
        }
    }
}

/// Compressed neighbour lists from undirected edges: vertex `v`'s are `neighbours[start[v]..start[v + 1]]`.
fn adjacency(vertices: usize, edges: impl Iterator<Item = (u32, u32)> + Clone) -> (Vec<usize>, Vec<u32>) {
    let mut start = vec![0usize; vertices + 1];
    for (a, b) in edges.clone() {
        start[a as usize + 1] += 1;
        start[b as usize + 1] += 1;
    }
    for v in 0..vertices {
        start[v + 1] += start[v];
    }
    let mut fill = start.clone();
    let mut neighbours = vec![0u32; start[vertices]];
    for (a, b) in edges {
        neighbours[fill[a as usize]] = b;
        fill[a as usize] += 1;
        neighbours[fill[b as usize]] = a;
        fill[b as usize] += 1;
    }
    (start, neighbours)
}

/// How an undirected edge is used by the triangles.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
struct EdgeUse {
    /// Smaller and larger vertex index.
    ends: (u32, u32),
    /// Triangles along the edge.
    triangles: u32,
    /// Of those, how many run from the smaller to the larger index.
    forward: u32,
}

/// Every undirected edge of the triangles, sorted by its ends: the smoothing's neighbours and boundary.
///
/// The triangles' sides are split by direction (from the smaller vertex to the larger, or back) into two
/// lists of edge keys (`smaller << 32 | larger`), each sorted as plain integers, and merged: a third of
/// the time of sorting the sides as tuples with their direction, and the same on any number of threads.
fn edge_uses(triangles: &[[u32; 3]]) -> Vec<EdgeUse> {
    let sides = || triangles.par_iter().flat_map_iter(|t| (0..3).map(move |n| (t[n], t[(n + 1) % 3])));
    let key = |(a, b): (u32, u32)| u64::from(a.min(b)) << 32 | u64::from(a.max(b));
    let sorted = |forward: bool| {
        let mut keys: Vec<u64> = sides().filter(|&(a, b)| (a < b) == forward).map(key).collect();
        keys.par_sort_unstable();
        keys
    };
    let (forward, backward) = rayon::join(|| sorted(true), || sorted(false));
    let mut uses: Vec<EdgeUse> = Vec::with_capacity(forward.len().max(backward.len()) + 1);
    let (mut f, mut b) = (forward.iter().peekable(), backward.iter().peekable());
    loop {
        // The next key in either list, taken from the forward one on a tie.
        let is_forward = match (f.peek(), b.peek()) {
            (Some(x), Some(y)) => x <= y,
            (Some(_), None) => true,
            (None, Some(_)) => false,
            (None, None) => break,
        };
        let k = *if is_forward { &mut f } else { &mut b }.next().expect("the list was just peeked at");
        let ends = ((k >> 32) as u32, k as u32);
        match uses.last_mut() {
            Some(u) if u.ends == ends => {
                u.triangles += 1;
                u.forward += u32::from(is_forward);
            }
            _ => uses.push(EdgeUse { ends, triangles: 1, forward: u32::from(is_forward) }),
        }
    }
    uses
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testing::{random_triangles, side_counts};

    /// The merged sorted key lists give what a plain count of every side gives, on a soup of random
    /// triangles over few vertices: edges of one, two and many triangles, either way round, and sides
    /// from a vertex to itself.
    #[test]
    fn edge_uses_count_every_side_by_its_direction() {
        let triangles: Vec<[u32; 3]> = random_triangles(7, 40).take(3000).collect();
        let expected = side_counts(&triangles);
        let uses = edge_uses(&triangles);
        let got: Vec<_> = uses.iter().map(|u| (u.ends, (u.triangles, u.forward))).collect();
        assert_eq!(got, expected.into_iter().collect::<Vec<_>>());
        assert!(uses.iter().any(|u| u.ends.0 == u.ends.1) && uses.iter().any(|u| u.triangles > 2));
    }

    #[test]
    fn flattens_a_bump_and_keeps_boundary() {
        // A 3×3 vertex patch with the middle vertex raised: only the middle is interior.
        let mut p: Vec<DVec3> = (0..9)
            .map(|n| DVec3::new((n % 3) as f64, (n / 3) as f64, if n == 4 { 1.0 } else { 0.0 }))
            .collect();
        let tris = [[0, 1, 4], [0, 4, 3], [1, 2, 5], [1, 5, 4], [3, 4, 7], [3, 7, 6], [4, 5, 8], [4, 8, 7]];
        let before = p.clone();
        taubin_f64(&mut p, &tris, 3);
        assert!(p[4].z.abs() < 0.5 && p[4].z > 0.0, "{:?}", p[4]);
        for v in (0..9).filter(|&v| v != 4) {
            assert_eq!(p[v], before[v]);
        }
        let mut q: Vec<[f32; 3]> = before.iter().map(|v| v.as_vec3().to_array()).collect();
        let unchanged = q.clone();
        taubin(&mut q, &tris, 0);
        assert_eq!(q, unchanged);
    }
}
