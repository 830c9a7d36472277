//! The minimal path through the lumen (discrete steepest descent on the arrival times), and the centres of
//! the end caps it runs between.

use std::collections::HashSet;

use crate::CenterlineError;
use crate::grid::MarchGrid;
use crate::march::Arrival;

/// A move to one of the 26 neighbours, with the voxels it sweeps through.
struct Move {
    offset: isize,
    length_mm: f64,
    /// Every voxel of the 2×2×2 (or smaller) box the move spans, target included. A diagonal move counts as
    /// safe only when all of them are lumen, so the path never slips between two wall voxels that meet at
    /// an edge or a corner.
    swept: Vec<isize>,
}

fn moves(grid: &MarchGrid<'_>) -> Vec<Move> {
    let s = grid.strides.map(|x| x as isize);
    let h = grid.spacing;
    let mut out = Vec::with_capacity(26);
    for dk in -1isize..=1 {
        for dj in -1isize..=1 {
            for di in -1isize..=1 {
                if (di, dj, dk) == (0, 0, 0) {
                    continue;
                }
                let d = [di, dj, dk];
                let length_mm = (0..3).map(|a| (d[a] as f64 * h[a]).powi(2)).sum::<f64>().sqrt();
                let swept = (1..8usize)
                    .map(|m| (0..3).map(|a| if m >> a & 1 == 1 { d[a] * s[a] } else { 0 }).sum::<isize>())
                    .filter(|&o| o != 0)
                    .collect::<Vec<_>>();
                let offset = (0..3).map(|a| d[a] * s[a]).sum();
                out.push(Move { offset, length_mm, swept });
            }
        }
    }
    out
}

/// The path from `from` back to the front's source (time 0), voxel offsets in that order.
///
/// Each step takes the safe neighbour with the steepest drop in arrival time per millimetre. Arrival times
/// strictly decrease along it, so it visits no voxel twice and ends; and a face neighbour that arrived
/// earlier always exists (fast marching computed every time from one), so it reaches the source.
pub(crate) fn backtrace(
    grid: &MarchGrid<'_>,
    arrival: &Arrival,
    from: usize,
) -> Result<Vec<usize>, CenterlineError> {
    let moves = moves(grid);
    let mut path = vec![from];
    let mut cur = from;
    while arrival.time(cur) > 0.0 {
        let here = f64::from(arrival.time(cur));
        let mut best: Option<(f64, usize)> = None;
        for m in &moves {
            // Lumen voxels are off the cropped grid's border, so all 26 neighbours exist.
            let next = cur.wrapping_add_signed(m.offset);
            let drop = here - f64::from(arrival.time(next));
            if drop <= 0.0 || !m.swept.iter().all(|&o| grid.is_lumen(cur.wrapping_add_signed(o))) {
                continue;
            }
            let slope = drop / m.length_mm;
            if best.is_none_or(|(b, _)| slope > b) {
                best = Some((slope, next));
            }
        }
        let Some((_, next)) = best else {
            return Err(CenterlineError::BacktraceStalled { voxel: grid.voxel(cur) });
        };
        path.push(next);
        cur = next;
    }
    Ok(path)
}

/// The centre of the end cap around `end`, a lumen voxel on the wall of a blind end: the voxel with the
/// largest distance to the wall whose inscribed ball still reaches `end` (`|v - end| ≤ D(v)`; ties go to
/// the nearer voxel, then the lower offset).
///
/// For a rounded end that is its centre of curvature, wherever on the cap `end` lies (the farthest voxel
/// in hops often sits off the pole, where a path from it would reach the axis well past the cap). `D` is
/// measured to the nearest non-lumen voxel centre, beyond the wall, so the centre itself qualifies. Such a
/// ball lies in the lumen, so only voxels joined to `end` within reach of the widest ball are searched.
/// A flat end has no such ball beyond `end`'s neighbourhood, and the endpoint stays near the wall.
pub(crate) fn cap_centre(grid: &MarchGrid<'_>, end: usize) -> usize {
    let end_mm = grid.voxel_to_mm(end);
    // The voxel grid blurs both sides of `|v - end| ≤ D(v)` by up to a voxel.
    let slack_mm = grid.spacing.iter().copied().fold(0.0, f64::max);
    let reach = grid.max_distance_mm() + slack_mm;
    let mut seen = HashSet::from([end]);
    let mut stack = vec![end];
    let mut best = (f64::from(grid.distance[end]), 0.0, end);
    while let Some(v) = stack.pop() {
        let from_end = grid.voxel_to_mm(v).distance(end_mm);
        let d = f64::from(grid.distance[v]);
        let better = d > best.0 || (d == best.0 && (from_end, v) < (best.1, best.2));
        if from_end <= d + slack_mm && better {
            best = (d, from_end, v);
        }
        for (n, _) in grid.face_neighbours(v) {
            if grid.is_lumen(n) && !seen.contains(&n) && grid.voxel_to_mm(n).distance(end_mm) <= reach {
                seen.insert(n);
                stack.push(n);
            }
        }
    }
    best.2
}
