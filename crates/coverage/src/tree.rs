//! `PointTree`: a k-d tree over a small point set (a centerline's points) for nearest-point queries from
//! far away, where a uniform grid would scan every cell of a wide ball.

use glam::DVec3;

/// Points of a leaf, at most.
const LEAF_POINTS: usize = 8;

/// A node: the points `first .. end` of the tree's order, the box around them, and for an inner node its
/// two children (the left one holds the lower half along the box's widest axis).
#[derive(Clone, Debug)]
struct Node {
    first: u32,
    end: u32,
    lo: DVec3,
    hi: DVec3,
    children: Option<[u32; 2]>,
}

/// A k-d tree over a point set: the points reordered so that every node's are contiguous.
#[derive(Clone, Debug)]
pub(crate) struct PointTree {
    /// The points' ids in tree order.
    ids: Vec<u32>,
    /// Their positions, in the same order.
    positions: Vec<DVec3>,
    /// Node 0 is the root.
    nodes: Vec<Node>,
}

impl PointTree {
    /// The tree of `points` (finite, not empty, at most `u32::MAX`).
    pub(crate) fn new(points: &[DVec3]) -> Self {
        let mut tree =
            Self { ids: (0..points.len() as u32).collect(), positions: points.to_vec(), nodes: Vec::new() };
        tree.split(0, points.len());
        tree
    }

    /// Adds the node of the points `first .. end` (and, below it, its children); returns its index.
    fn split(&mut self, first: usize, end: usize) -> u32 {
        let (lo, hi) = self.positions[first..end]
            .iter()
            .fold((DVec3::INFINITY, DVec3::NEG_INFINITY), |(lo, hi), &p| (lo.min(p), hi.max(p)));
        let index = self.nodes.len() as u32;
        self.nodes.push(Node { first: first as u32, end: end as u32, lo, hi, children: None });
        if end - first > LEAF_POINTS {
            let extent = hi - lo;
            let axis = if extent.x >= extent.y.max(extent.z) {
                0
            } else if extent.y >= extent.z {
                1
            } else {
                2
            };
            let mid = first + (end - first) / 2;
            // Order the node's points (with their ids) along the axis; ties by id, so the tree is a
            // function of the points alone.
            let mut order: Vec<(DVec3, u32)> = self.positions[first..end]
                .iter()
                .copied()
                .zip(self.ids[first..end].iter().copied())
                .collect();
            order.sort_unstable_by(|a, b| a.0[axis].total_cmp(&b.0[axis]).then(a.1.cmp(&b.1)));
            for (k, (p, id)) in order.into_iter().enumerate() {
                (self.positions[first + k], self.ids[first + k]) = (p, id);
            }
            let left = self.split(first, mid);
            let right = self.split(mid, end);
            self.nodes[index as usize].children = Some([left, right]);
        }
        index
    }

    /// The id of the point nearest to `query`; the lowest id among equally near ones (by squared
    /// distance, as `DVec3::distance_squared` gives it).
    pub(crate) fn nearest(&self, query: DVec3) -> u32 {
        let mut best = (f64::INFINITY, u32::MAX);
        // Each level leaves at most one sibling waiting: the depth of a balanced tree over `u32` points
        // is below 32.
        let (mut stack, mut waiting) = ([0u32; 64], 1);
        while waiting > 0 {
            waiting -= 1;
            let node = &self.nodes[stack[waiting] as usize];
            // A box strictly farther than the best holds no better point; an equally far one may hold a
            // lower id.
            if box_distance_squared(node.lo, node.hi, query) > best.0 {
                continue;
            }
            match node.children {
                Some([left, right]) => {
                    let near_first = |c: u32| {
                        let child = &self.nodes[c as usize];
                        box_distance_squared(child.lo, child.hi, query)
                    };
                    // The nearer child last, so that it is searched first.
                    let order =
                        if near_first(left) <= near_first(right) { [right, left] } else { [left, right] };
                    stack[waiting..waiting + 2].copy_from_slice(&order);
                    waiting += 2;
                }
                None => {
                    let range = node.first as usize..node.end as usize;
                    for (&id, p) in self.ids[range.clone()].iter().zip(&self.positions[range]) {
                        let d = p.distance_squared(query);
                        if d < best.0 || (d == best.0 && id < best.1) {
                            best = (d, id);
                        }
                    }
                }
            }
        }
        best.1
    }
}

/// Squared distance from `p` to the box `[lo, hi]` (0 inside).
fn box_distance_squared(lo: DVec3, hi: DVec3, p: DVec3) -> f64 {
    let gap = (lo - p).max(p - hi).max(DVec3::ZERO);
    gap.length_squared()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nearest_matches_brute_force_with_ties_to_the_lowest_id() {
        // A centerline-like curve, then a copy of some of its points (exact ties, higher ids).
        let mut points: Vec<DVec3> = (0..700)
            .map(|i| {
                let t = f64::from(i) * 0.05;
                DVec3::new(60.0 * t.sin(), 40.0 * (0.7 * t).cos(), 8.0 * t)
            })
            .collect();
        points.extend(points.clone().into_iter().step_by(7));
        let tree = PointTree::new(&points);
        let brute = |q: DVec3| {
            (0..points.len() as u32)
                .min_by(|&a, &b| {
                    let (da, db) =
                        (points[a as usize].distance_squared(q), points[b as usize].distance_squared(q));
                    da.total_cmp(&db).then(a.cmp(&b))
                })
                .unwrap_or(u32::MAX)
        };
        for q in 0..2000 {
            let t = f64::from(q) * 0.173;
            let query = DVec3::new(90.0 * (1.3 * t).cos(), 70.0 * t.sin(), 3.0 * t - 40.0);
            assert_eq!(tree.nearest(query), brute(query), "query {query}");
        }
        // On a point that has a copy: the original wins.
        assert_eq!(tree.nearest(points[14]), 14);
        assert_eq!(PointTree::new(&[DVec3::ONE]).nearest(DVec3::splat(-5.0)), 0);
    }
}
