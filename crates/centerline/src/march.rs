//! Fronts over the lumen voxels of a distance field: breadth-first hops (to find the lumen's extremes) and
//! fast marching (arrival times under a speed that grows away from the wall).
//!
//! Both move only between face neighbours (6-connectivity) that are lumen, so no front crosses a wall, not
//! even a one-voxel wall between two touching loops of colon.

use rayon::prelude::*;

use crate::CenterlineError;
use crate::grid::{BitSet, MarchGrid};
use crate::radix::RadixHeap;

/// A breadth-first search over lumen voxels from `source`; the last voxel it reaches is one of those
/// farthest in face-neighbour hops. Hops ignore the spacing: this only looks for an extreme of the lumen,
/// and moving the endpoints to their end caps' centres makes the result insensitive to where on the
/// extreme wall it lies.
pub(crate) fn farthest_by_hops(grid: &MarchGrid<'_>, source: usize) -> Hops {
    let mut seen = BitSet::new(grid.len());
    let mut queue = Vec::with_capacity(1 << 16);
    seen.set(source);
    queue.push(source as u32);
    let mut head = 0;
    while head < queue.len() {
        let v = queue[head] as usize;
        head += 1;
        for (n, _) in grid.face_neighbours(v) {
            if grid.is_lumen(n) && !seen.get(n) {
                seen.set(n);
                queue.push(n as u32);
            }
        }
    }
    Hops { farthest: queue[queue.len() - 1] as usize, reached: queue.len() as u64 }
}

/// What a breadth-first search found.
pub(crate) struct Hops {
    /// The last voxel reached.
    pub(crate) farthest: usize,
    /// How many voxels it reached: all of the source's connected component.
    pub(crate) reached: u64,
}

/// Speed of the front, `F(D) = (D / D_max)^power + floor`: fast on the medial axis, slow at the wall, so the
/// fastest route hugs the middle of the lumen. The ratio between two distances is what steers the path, and
/// a power law keeps that ratio the same in a narrow sigmoid as in a wide caecum.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Speed {
    pub(crate) max_distance: f64,
    pub(crate) power: i32,
    pub(crate) floor: f64,
}

impl Speed {
    fn at(&self, d: f32) -> f64 {
        (f64::from(d) / self.max_distance).powi(self.power) + self.floor
    }
}

/// Arrival times of a front, per voxel of the cropped grid.
///
/// Stored in one `f32` a voxel, its sign bit marking "settled": settled voxels hold `-T` (the source
/// `-0.0`), wall voxels `-inf` (settled from the start, never entered), voxels still waiting `+T` or `+inf`.
/// One array keeps the marcher's working set to a single cache line per neighbour.
pub(crate) struct Arrival(Vec<f32>);

impl Arrival {
    /// The settled time of `v`, or +inf when it is wall or was never settled.
    pub(crate) fn time(&self, v: usize) -> f32 {
        let t = self.0[v];
        if t.is_sign_negative() && t.is_finite() { -t } else { f32::INFINITY }
    }

    fn settled(&self, v: usize) -> Option<f64> {
        let t = self.0[v];
        (t.is_sign_negative() && t.is_finite()).then(|| -f64::from(t))
    }
}

/// Arrival times of a front started at `source` and stopped once `target` is settled, mm / speed.
///
/// First-order upwind fast marching (Sethian) on the anisotropic grid: each voxel solves
/// `Σ ((T - T_a) / h_a)² = 1 / F²` over the axes whose settled neighbour arrived earlier.
pub(crate) fn fast_march(
    grid: &MarchGrid<'_>,
    source: usize,
    target: usize,
    speed: Speed,
) -> Result<Arrival, CenterlineError> {
    let mut time: Vec<f32> =
        grid.distance.par_iter().map(|&d| if d > 0.0 { f32::INFINITY } else { f32::NEG_INFINITY }).collect();
    let mut heap = RadixHeap::new();
    time[source] = 0.0;
    heap.push(0, source as u32);
    let mut arrival = Arrival(time);
    let mut reached = 0u64;
    while let Some((key, v)) = heap.pop() {
        let v = v as usize;
        let t = arrival.0[v];
        // Skip stale entries: the voxel settled already, or a later push lowered its time.
        if t.is_sign_negative() || t.to_bits() != key {
            continue;
        }
        arrival.0[v] = -t;
        reached += 1;
        if v == target {
            return Ok(arrival);
        }
        for (nb, _) in grid.face_neighbours(v) {
            let current = arrival.0[nb];
            if current.is_sign_negative() {
                continue;
            }
            // The upwind time is never earlier than the voxel just settled, but rounding could say so; the
            // queue needs the front's times never to go back.
            let t = upwind_time(grid, &arrival, nb, speed.at(grid.distance[nb])).max(t);
            if t < current {
                arrival.0[nb] = t;
                heap.push(t.to_bits(), nb as u32);
            }
        }
    }
    Err(CenterlineError::Unreachable { reached, lumen_voxels: grid.lumen_voxels() })
}

/// The first-order upwind solution at voxel `v` from its settled face neighbours.
fn upwind_time(grid: &MarchGrid<'_>, arrival: &Arrival, v: usize, speed: f64) -> f32 {
    // Per axis, the earlier settled neighbour, as (time, spacing); absent axes stay +inf.
    let mut axes = [(f64::INFINITY, 1.0); 3];
    for (nb, axis) in grid.face_neighbours(v) {
        if let Some(t) = arrival.settled(nb)
            && t < axes[axis].0
        {
            axes[axis] = (t, grid.spacing[axis]);
        }
    }
    axes.sort_by(|a, b| a.0.total_cmp(&b.0));
    solve_upwind(&axes, 1.0 / speed) as f32
}

/// Solves `Σ_a ((T - t_a) / h_a)² = r²` over the leading axes (sorted by `t_a`) whose `t_a < T`.
fn solve_upwind(axes: &[(f64, f64); 3], r: f64) -> f64 {
    let t0 = axes[0].0;
    // Work in u = T - t0 so that large arrival times do not swamp the small differences.
    let mut u = axes[0].1 * r;
    let (mut a, mut b, mut c) = (0.0, 0.0, -r * r);
    for (m, &(t, h)) in axes.iter().enumerate() {
        if m > 0 && t - t0 >= u {
            break;
        }
        let w = 1.0 / (h * h);
        let du = t - t0;
        a += w;
        b -= 2.0 * w * du;
        c += w * du * du;
        if m > 0 {
            let disc = b * b - 4.0 * a * c;
            u = (-b + disc.max(0.0).sqrt()) / (2.0 * a);
        }
    }
    t0 + u
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn upwind_solutions_match_the_eikonal_cases() {
        let inf = f64::INFINITY;
        // One known neighbour: a plain step.
        assert!((solve_upwind(&[(2.0, 0.5), (inf, 1.0), (inf, 1.0)], 3.0) - 3.5).abs() < 1e-12);
        // Two equal neighbours at unit spacing: t + h r / √2.
        let two = solve_upwind(&[(1.0, 1.0), (1.0, 1.0), (inf, 1.0)], 1.0);
        assert!((two - (1.0 + 1.0 / 2f64.sqrt())).abs() < 1e-12);
        // A far second neighbour is not used.
        assert!((solve_upwind(&[(0.0, 1.0), (5.0, 1.0), (inf, 1.0)], 1.0) - 1.0).abs() < 1e-12);
        // Three equal neighbours: t + h r / √3, and the solution satisfies the equation with h anisotropic.
        let three = solve_upwind(&[(0.0, 1.0), (0.0, 1.0), (0.0, 1.0)], 1.0);
        assert!((three - 1.0 / 3f64.sqrt()).abs() < 1e-12);
        let axes = [(0.0, 0.7), (0.2, 1.0), (0.3, 2.0)];
        let t = solve_upwind(&axes, 1.5);
        let residual: f64 = axes.iter().map(|&(ta, h)| ((t - ta) / h).powi(2)).sum::<f64>() - 1.5 * 1.5;
        assert!(residual.abs() < 1e-9, "{t} {residual}");
    }
}
