//! The marching-cubes case table, generated from one rule at first use instead of typed in.
//!
//! The rule: on every face of a cell, the iso-line separates the inside (below iso) corners from the
//! outside ones, and on an ambiguous face (two inside corners on a diagonal) it keeps the two inside corners
//! apart. The rule looks at a face's four corners only, so the two cells sharing a face always draw the
//! same segments on it, which is what makes the surface crack-free. The segments on a cell's six faces
//! close into loops; each loop is cut into triangles using only chords between cut edges that share no
//! face of the cell, so no chord can be drawn a second time by a neighbouring cell, and every mesh edge
//! has exactly two triangles (a closed, manifold surface wherever the inside region stays off the border).
//!
//! Numbering: corner `n` sits at offset `(n & 1, n >> 1 & 1, n >> 2 & 1)` along `(i, j, k)`. Edge `e`
//! runs along axis `e / 4` from corner [`EDGE_BASE`]`[e]` to that corner plus one step on the axis.

use std::sync::LazyLock;

/// The corner each edge starts from; edge `e` runs along axis `e / 4`.
pub(crate) const EDGE_BASE: [usize; 12] = [0, 2, 4, 6, 0, 1, 4, 5, 0, 1, 2, 3];

/// Triangles of every case, as cell-edge triples, oriented so that their right-hand normals point towards
/// the inside (the lumen).
pub(crate) struct CaseTable {
    /// `triangles[start[c]..start[c + 1]]` belong to case `c` (bit `n` set = corner `n` inside).
    start: [u16; 257],
    triangles: Vec<[u8; 3]>,
}

impl CaseTable {
    /// The triangles of case `case`.
    pub(crate) fn triangles(&self, case: u8) -> &[[u8; 3]] {
        let c = usize::from(case);
        &self.triangles[usize::from(self.start[c])..usize::from(self.start[c + 1])]
    }
}

/// The table, built on first use (a few microseconds).
pub(crate) static CASES: LazyLock<CaseTable> = LazyLock::new(build_table);

/// Offset `(i, j, k)` of corner `n` within its cell.
pub(crate) const fn corner_offset(n: usize) -> [usize; 3] {
    [n & 1, n >> 1 & 1, n >> 2 & 1]
}

fn build_table() -> CaseTable {
    let mut start = [0u16; 257];
    let mut triangles = Vec::new();
    for case in 0..=255u8 {
        for lp in loops(case) {
            triangles.extend(triangulate(&lp));
        }
        start[usize::from(case) + 1] =
            u16::try_from(triangles.len()).expect("the table has < 65536 triangles");
    }
    CaseTable { start, triangles }
}

/// The edge joining corners `a` and `b`, which differ in exactly one bit.
fn edge_between(a: usize, b: usize) -> usize {
    let axis = (a ^ b).trailing_zeros() as usize;
    let base = a.min(b);
    (0..4).map(|n| 4 * axis + n).find(|&e| EDGE_BASE[e] == base).expect("corners of one edge")
}

/// The four corners of face `(axis, side)` in counter-clockwise order seen from outside the cell.
fn face_cycle(axis: usize, side: usize) -> [usize; 4] {
    let (u, v) = ((axis + 1) % 3, (axis + 2) % 3);
    let corner = |bu: usize, bv: usize| side << axis | bu << u | bv << v;
    // (u, v) = (0,0), (1,0), (1,1), (0,1) turns counter-clockwise about +axis, since e_u × e_v = e_axis.
    let ccw = [corner(0, 0), corner(1, 0), corner(1, 1), corner(0, 1)];
    if side == 1 { ccw } else { [ccw[0], ccw[3], ccw[2], ccw[1]] }
}

/// Bit `2 * axis + side` is set for each face the edge lies on.
fn faces_of_edge(e: usize) -> u8 {
    let (axis, base) = (e / 4, EDGE_BASE[e]);
    (0..3).filter(|&a| a != axis).map(|a| 1u8 << (2 * a + (base >> a & 1))).fold(0, |m, f| m | f)
}

/// The closed loops of cut edges for one case, each in the order whose triangles' right-hand normals point
/// towards the inside corners.
fn loops(case: u8) -> Vec<Vec<usize>> {
    let inside = |n: usize| case >> n & 1 == 1;
    // next[e]: the cut edge that follows e, walking each face counter-clockwise: a segment runs from the
    // edge where the walk enters an inside run of corners to the edge where it leaves it.
    let mut next = [usize::MAX; 12];
    for axis in 0..3 {
        for side in 0..2 {
            let cyc = face_cycle(axis, side);
            // Start at an outside corner so every entry is met before its exit.
            let Some(first_out) = (0..4).find(|&m| !inside(cyc[m])) else { continue };
            let mut entry = None;
            for step in 0..4 {
                let (a, b) = (cyc[(first_out + step) % 4], cyc[(first_out + step + 1) % 4]);
                match (inside(a), inside(b)) {
                    (false, true) => entry = Some(edge_between(a, b)),
                    (true, false) => {
                        next[entry.expect("an exit follows an entry")] = edge_between(a, b);
                    }
                    _ => {}
                }
            }
        }
    }
    let mut seen = [false; 12];
    let mut loops = Vec::new();
    for e in 0..12 {
        if next[e] == usize::MAX || seen[e] {
            continue;
        }
        let mut lp = Vec::new();
        let mut at = e;
        while !seen[at] {
            seen[at] = true;
            lp.push(at);
            at = next[at];
        }
        // Entry→exit order winds the loop with its normal towards the outside corners (for a single inside
        // corner, the triangle (x, y, z edge) faces +(1, 1, 1)); reversed, it faces the inside.
        lp.reverse();
        loops.push(lp);
    }
    loops
}

/// Midpoint of a cell edge in cell coordinates, to rank triangulations by chord length.
fn edge_midpoint(e: usize) -> [f64; 3] {
    let base = corner_offset(EDGE_BASE[e]);
    let mut p = base.map(|x| x as f64);
    p[e / 4] += 0.5;
    p
}

/// Triangulates a loop with the shortest total chord length among triangulations whose chords join cut
/// edges sharing no face (see the module comment); the polygon's order, and so its orientation, is kept.
fn triangulate(lp: &[usize]) -> Vec<[u8; 3]> {
    let n = lp.len();
    let chord = |a: usize, b: usize| -> f64 {
        if b == a + 1 {
            return 0.0; // a side of the polygon, not a chord
        }
        if faces_of_edge(lp[a]) & faces_of_edge(lp[b]) != 0 {
            return f64::INFINITY;
        }
        let (p, q) = (edge_midpoint(lp[a]), edge_midpoint(lp[b]));
        (0..3).map(|d| (p[d] - q[d]).powi(2)).sum::<f64>().sqrt()
    };
    // cost[a][b]: cheapest triangulation of the sub-polygon a..=b closed by the segment b→a.
    let mut cost = vec![vec![0.0f64; n]; n];
    let mut split = vec![vec![0usize; n]; n];
    for len in 2..n {
        for a in 0..n - len {
            let b = a + len;
            let (best, at) = (a + 1..b)
                .map(|m| (cost[a][m] + cost[m][b] + chord(a, m) + chord(m, b), m))
                .fold((f64::INFINITY, 0), |best, c| if c.0 < best.0 { c } else { best });
            cost[a][b] = best;
            split[a][b] = at;
        }
    }
    assert!(cost[0][n - 1].is_finite(), "loop {lp:?} has no triangulation with face-free chords");
    let mut out = Vec::with_capacity(n - 2);
    let mut stack = vec![(0, n - 1)];
    while let Some((a, b)) = stack.pop() {
        if b - a < 2 {
            continue;
        }
        let m = split[a][b];
        out.push([a, m, b].map(|x| u8::try_from(lp[x]).expect("edge index < 12")));
        stack.push((a, m));
        stack.push((m, b));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn edges_join_corners_one_step_apart() {
        for (e, &base) in EDGE_BASE.iter().enumerate() {
            assert_eq!(base >> (e / 4) & 1, 0, "edge {e}");
            assert_eq!(edge_between(base, base | 1 << (e / 4)), e);
            assert_eq!(faces_of_edge(e).count_ones(), 2);
        }
    }

    #[test]
    fn every_case_uses_each_cut_edge_and_no_other() {
        for case in 0..=255u8 {
            let cut: Vec<usize> = (0..12)
                .filter(|&e| {
                    let (a, b) = (EDGE_BASE[e], EDGE_BASE[e] | 1 << (e / 4));
                    (case >> a & 1) != (case >> b & 1)
                })
                .collect();
            let mut used: Vec<usize> =
                CASES.triangles(case).iter().flatten().map(|&e| usize::from(e)).collect();
            used.sort_unstable();
            used.dedup();
            assert_eq!(used, cut, "case {case:#010b}");
            let loops = loops(case);
            let tris: usize = loops.iter().map(|l| l.len() - 2).sum();
            assert_eq!(CASES.triangles(case).len(), tris);
        }
    }

    #[test]
    fn complement_cases_have_the_same_cut_edges() {
        // Sanity of the face rule: flipping inside and outside cuts the same edges.
        for case in 0..=255u8 {
            let edges = |c: u8| {
                let mut v: Vec<u8> = CASES.triangles(c).iter().flatten().copied().collect();
                v.sort_unstable();
                v.dedup();
                v
            };
            assert_eq!(edges(case), edges(!case));
        }
    }

    #[test]
    fn single_inside_corner_faces_that_corner() {
        // Corner 0 inside: one triangle whose right-hand normal points towards corner 0, i.e. along -(1,1,1).
        let tris = CASES.triangles(1);
        assert_eq!(tris.len(), 1);
        let p = tris[0].map(|e| edge_midpoint(usize::from(e)));
        let (u, v) = ([0, 1, 2].map(|d| p[1][d] - p[0][d]), [0, 1, 2].map(|d| p[2][d] - p[0][d]));
        let n = [u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0]];
        assert!(n.iter().all(|&c| c < 0.0), "{n:?}");
    }
}
