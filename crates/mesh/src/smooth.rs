//! Taubin λ/μ smoothing: removes the marching-cubes stair noise without shrinking the surface much.
//!
//! Each iteration moves every vertex towards the mean of its neighbours by λ, then away by μ < −λ (Taubin
//! 1995), a low-pass filter on the mesh. Boundary vertices stay put so open ends do not creep inwards.

use glam::DVec3;
use rayon::prelude::*;

use crate::stats::edge_uses;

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

#[cfg(test)]
mod tests {
    use super::*;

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
