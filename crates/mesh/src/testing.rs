//! Test helpers: soups of random triangles and the plain count of their sides that edge counts are
//! checked against.

use std::collections::BTreeMap;

/// Endless random triangles over vertices `0..vertices` (any corners, repeated ones included), the
/// same for the same `seed`.
pub(crate) fn random_triangles(seed: u64, vertices: u32) -> impl Iterator<Item = [u32; 3]> {
    let mut state = seed;
    let mut vertex = move || {
        state = state.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1_442_695_040_888_963_407);
        (state >> 33) as u32 % vertices
    };
    std::iter::repeat_with(move || [vertex(), vertex(), vertex()])
}

/// Every undirected edge by its ends (smaller first): how many sides run along it, and how many of
/// those from the smaller end to the larger.
pub(crate) fn side_counts(triangles: &[[u32; 3]]) -> BTreeMap<(u32, u32), (u32, u32)> {
    let mut counts = BTreeMap::<(u32, u32), (u32, u32)>::new();
    for t in triangles {
        for n in 0..3 {
            let (a, b) = (t[n], t[(n + 1) % 3]);
            let count = counts.entry((a.min(b), a.max(b))).or_default();
            *count = (count.0 + 1, count.1 + u32::from(a < b));
        }
    }
    counts
}
