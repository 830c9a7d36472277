//! `PointIndex`: a bounding-box hierarchy over the centerline's points in their order along the curve, for
//! the nearest point to a place and for all points within a radius of it (the cubes' candidate lists, and
//! the passages of the colon near a triangle).
//!
//! Consecutive points of a curve lie close together, so runs of them make tight boxes; a k-d tree's cells
//! instead stretch far beyond the thin curve and prune poorly for queries a colon radius away from it. A
//! query may start from a hint (the previous cube's answer, usually its neighbour's), which bounds the
//! search from the first step; the answer is exact either way.

use glam::DVec3;

use crate::Centerline;

/// Points per leaf box.
const LEAF: usize = 4;

/// The nearest points of a centerline, by Euclidean distance.
#[derive(Clone, Debug)]
pub struct PointIndex {
    points: Vec<DVec3>,
    /// Root first; children follow their parent's subtree in depth-first order.
    nodes: Vec<Node>,
}

#[derive(Clone, Debug)]
struct Node {
    lo: DVec3,
    hi: DVec3,
    kind: Kind,
}

#[derive(Clone, Debug)]
enum Kind {
    /// Points `start..end`.
    Leaf { start: u32, end: u32 },
    /// The right child's index (the left child is the next node).
    Inner { right: u32 },
}

/// A point found, with its squared distance, ordered by distance and then by index (so ties resolve the
/// same way whatever the search order).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Found {
    /// Squared distance from the query, mm².
    pub distance2: f64,
    /// The point's index.
    pub point: u32,
}

impl Found {
    fn before(&self, other: &Found) -> bool {
        (self.distance2, self.point) < (other.distance2, other.point)
    }
}

impl PointIndex {
    /// The hierarchy over `points`; `None` when there are none, or 2³² or more (indices are `u32`).
    pub fn new(points: Vec<DVec3>) -> Option<Self> {
        if points.is_empty() || u32::try_from(points.len()).is_err() {
            return None;
        }
        let mut nodes = Vec::with_capacity(2 * points.len().div_ceil(LEAF));
        build(&points, 0, points.len(), &mut nodes);
        Some(Self { points, nodes })
    }

    /// The hierarchy over a centerline's points (point `i` its `i`-th); `None` only for a centerline of
    /// 2³² points or more.
    pub fn of(centerline: &Centerline) -> Option<Self> {
        Self::new(centerline.points().iter().map(|p| p.position_mm).collect())
    }

    /// Position of point `point`.
    pub fn position(&self, point: u32) -> DVec3 {
        self.points[point as usize]
    }

    /// The nearest point to `q` (the lowest index among equally near ones). `hint`, any point index, only
    /// speeds the search up.
    pub fn nearest(&self, q: DVec3, hint: u32) -> Found {
        let mut best = Found { distance2: self.points[hint as usize].distance_squared(q), point: hint };
        let mut stack = [0u32; 64];
        let mut depth = 1;
        while depth > 0 {
            depth -= 1;
            let node = &self.nodes[stack[depth] as usize];
            // Pruning only what is strictly farther keeps every equally near point, so ties go to the lowest
            // index whatever the hint.
            if box_distance2(node, q) > best.distance2 {
                continue;
            }
            match node.kind {
                Kind::Leaf { start, end } => {
                    for point in start..end {
                        let here =
                            Found { distance2: self.points[point as usize].distance_squared(q), point };
                        if here.before(&best) {
                            best = here;
                        }
                    }
                }
                Kind::Inner { right } => {
                    let left = stack[depth] + 1;
                    let (dl, dr) = (
                        box_distance2(&self.nodes[left as usize], q),
                        box_distance2(&self.nodes[right as usize], q),
                    );
                    // The nearer child goes on top, to be searched first.
                    let (first, second) = if dl <= dr { (left, right) } else { (right, left) };
                    stack[depth] = second;
                    stack[depth + 1] = first;
                    depth += 2;
                }
            }
        }
        best
    }

    /// Every point within `radius` of `q`, in index order (the leaves are visited left to right).
    pub fn within(&self, q: DVec3, radius: f64, out: &mut Vec<Found>) {
        out.clear();
        let radius2 = radius * radius;
        let mut stack = vec![0u32];
        while let Some(n) = stack.pop() {
            let node = &self.nodes[n as usize];
            if box_distance2(node, q) > radius2 {
                continue;
            }
            match node.kind {
                Kind::Leaf { start, end } => {
                    for point in start..end {
                        let distance2 = self.points[point as usize].distance_squared(q);
                        if distance2 <= radius2 {
                            out.push(Found { distance2, point });
                        }
                    }
                }
                Kind::Inner { right } => stack.extend([right, n + 1]),
            }
        }
    }
}

/// Squared distance from `q` to the node's box (0 inside).
fn box_distance2(node: &Node, q: DVec3) -> f64 {
    let gap = (node.lo - q).max(q - node.hi).max(DVec3::ZERO);
    gap.length_squared()
}

/// Appends the subtree of points `start..end` (halved by index down to leaves of [`LEAF`]); returns its box.
fn build(points: &[DVec3], start: usize, end: usize, nodes: &mut Vec<Node>) -> (DVec3, DVec3) {
    let at = nodes.len();
    if end - start <= LEAF {
        let (lo, hi) = points[start..end]
            .iter()
            .fold((DVec3::INFINITY, DVec3::NEG_INFINITY), |(lo, hi), &p| (lo.min(p), hi.max(p)));
        nodes.push(Node { lo, hi, kind: Kind::Leaf { start: start as u32, end: end as u32 } });
        return (lo, hi);
    }
    nodes.push(Node { lo: DVec3::ZERO, hi: DVec3::ZERO, kind: Kind::Inner { right: 0 } });
    // Split on a leaf boundary so the leaves stay full.
    let mid = start + (end - start).div_ceil(2 * LEAF) * LEAF;
    let (llo, lhi) = build(points, start, mid, nodes);
    let right = nodes.len() as u32;
    let (rlo, rhi) = build(points, mid, end, nodes);
    let (lo, hi) = (llo.min(rlo), lhi.max(rhi));
    nodes[at] = Node { lo, hi, kind: Kind::Inner { right } };
    (lo, hi)
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    /// A deterministic scatter along a wiggly curve, with repeated points to exercise ties.
    fn cloud() -> Vec<DVec3> {
        let mut points: Vec<DVec3> = (0..300)
            .map(|i| {
                let s = i as f64 * 0.37;
                DVec3::new(30.0 * s.sin(), 20.0 * (1.7 * s).cos(), 3.0 * s)
            })
            .collect();
        points.push(points[10]);
        points.push(points[200]);
        points
    }

    fn brute(points: &[DVec3], q: DVec3) -> Found {
        let mut best = Found { distance2: f64::INFINITY, point: u32::MAX };
        for (i, p) in points.iter().enumerate() {
            let here = Found { distance2: p.distance_squared(q), point: i as u32 };
            if here.before(&best) {
                best = here;
            }
        }
        best
    }

    fn queries() -> impl Iterator<Item = DVec3> {
        (0..500).map(|i| {
            let s = i as f64;
            DVec3::new(40.0 * (0.13 * s).sin(), 30.0 * (0.29 * s).cos(), (s * 0.61) % 120.0 - 5.0)
        })
    }

    #[test]
    fn nearest_matches_brute_force_including_ties() {
        let points = cloud();
        let index = PointIndex::new(points.clone()).expect("points");
        for q in queries().chain([points[10], points[200]]) {
            for hint in [0, 10, 150, 301] {
                assert_eq!(index.nearest(q, hint), brute(&points, q), "{q:?} from {hint}");
            }
        }
    }

    #[test]
    fn within_lists_every_point_in_the_ball_in_index_order() {
        let points = cloud();
        let index = PointIndex::new(points.clone()).expect("points");
        let mut out = Vec::new();
        for q in queries() {
            index.within(q, 12.0, &mut out);
            let expected: Vec<u32> =
                (0..points.len() as u32).filter(|&i| points[i as usize].distance(q) <= 12.0).collect();
            assert_eq!(out.iter().map(|f| f.point).collect::<Vec<_>>(), expected);
        }
    }

    #[test]
    fn a_single_point_is_its_own_tree() {
        let index = PointIndex::new(vec![DVec3::ONE]).expect("points");
        assert_eq!(index.nearest(DVec3::ZERO, 0), Found { distance2: 3.0, point: 0 });
    }

    #[test]
    fn no_points_make_no_index() {
        assert!(PointIndex::new(Vec::new()).is_none());
    }
}
