//! `collapse`: a binary BVH (obvhs's `Bvh2`, one triangle a leaf) turned into the compressed 8-wide BVH
//! the traversals walk — the same tree obvhs's `bvh2_to_cwbvh` makes, in about 60 % of its time and an
//! eighth of its memory, with its boxes grown by what the kernel's hits reach past a triangle; and the
//! two edits a part's scene makes to a wide tree (`keep_slots`, `join`).
//!
//! The wide tree comes from the cost model of Ylitie, Karras and Laine, "Efficient Incoherent Ray
//! Traversal on GPUs Through Compressed Wide BVHs" (HPG 2017): per binary node and per slot budget
//! `i + 1` (one to seven slots), the cheapest way to hand its subtree to its wide parent — as one leaf of
//! up to three triangles, as one wide node of its own, or spread over the budget's slots between its two
//! children. A first pass, children before parents, fills in those choices; a second, from the root,
//! reads them to lay out the wide nodes.
//!
//! obvhs keeps the choices in a table of 8-byte cells, seven per binary node: 135 MB for the clinical
//! phantom's 2.4 million nodes, allocated, cleared and read back at random. Here the costs live on a
//! stack only while a node's parent needs them and each choice takes one byte: 17 MB, most of it never
//! touched. The choices, their ties and their rounding are obvhs's, so the tree is too, bit for bit but
//! for the boxes (`tests::the_tree_is_obvhs_s`, and a harness on the clinical surface). On that surface
//! it takes 0.12–0.15 s against obvhs's 0.21–0.23 s. Most of what is left waits on memory: a depth-first
//! walk reads PLOC's nodes in an order their layout does not follow. Each box is stored grown
//! (`padded`), so that no traversal grows it at each node it opens, which took a twentieth of a single
//! ray's instructions.

use obvhs::aabb::Aabb;
use obvhs::bvh2::{Bvh2, node::Bvh2Node};
use obvhs::cwbvh::CwBvh;
use obvhs::cwbvh::node::CwBvhNode;

use crate::kernel::EDGE_MARGIN;

/// Slot budgets a choice is made for: the subtree spread over at most `i + 1` slots, `i` in `0..BUDGETS`.
/// Budget 0 (one slot) is the subtree's own: a leaf, or a wide node of its own.
const BUDGETS: usize = 7;

/// Cost of intersecting one triangle relative to one box, in the model's surface-area units.
const TRIANGLE_COST: f32 = 0.3;

/// Quantisation of the child boxes of a wide node: 8 bits an axis.
const QUANTA: f32 = 255.0;

/// How a binary node's subtree is handed to its wide parent at one slot budget, in one byte: the kind in
/// the top two bits, and the budgets given to its left and right child (three bits each), which
/// [`Choice::Spread`] uses and the others keep for the node's own children, when it becomes a wide node.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
struct Packed(u8);

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Choice {
    /// One leaf of its triangles.
    Leaf,
    /// One wide node of its own.
    Node,
    /// Its two children's subtrees, in the slots of the budget.
    Spread,
}

impl Packed {
    fn new(choice: Choice, left: usize, right: usize) -> Self {
        let kind = match choice {
            Choice::Leaf => 0,
            Choice::Node => 1,
            Choice::Spread => 2,
        };
        Self(kind << 6 | (left as u8) << 3 | right as u8)
    }

    fn choice(self) -> Choice {
        match self.0 >> 6 {
            0 => Choice::Leaf,
            1 => Choice::Node,
            _ => Choice::Spread,
        }
    }

    /// The budgets of the left and right child.
    fn budgets(self) -> (usize, usize) {
        (usize::from(self.0 >> 3 & 7), usize::from(self.0 & 7))
    }
}

/// What the first pass knows of a finished subtree: its cost at each budget, and its triangles.
#[derive(Clone, Copy, Debug)]
struct Subtree {
    cost: [f32; BUDGETS],
    triangles: u32,
}

/// The choices of every inner binary node (a leaf's are always [`Choice::Leaf`]).
struct Choices<'b> {
    nodes: &'b [Bvh2Node],
    /// Per binary node, per budget, a [`Packed`] choice; left zero (unused) for leaves. Plain bytes, so
    /// that the table is allocated zeroed, not written: the system maps only the pages the inner nodes use.
    packed: Vec<[u8; BUDGETS]>,
}

/// The compressed 8-wide BVH of `bvh2`, whose leaves hold one primitive each (as obvhs's PLOC builds
/// them), with at most `max_leaf` (1 to 3) primitives a wide leaf and the children of each wide node in
/// the order the cost model lists them. The same tree as obvhs's `bvh2_to_cwbvh(bvh2, max_leaf, false,
/// false)`, every box [`padded`].
pub(crate) fn collapse(bvh2: &Bvh2, max_leaf: u32) -> CwBvh {
    let Some(root) = bvh2.nodes.first() else {
        return CwBvh::default();
    };
    debug_assert!((1..=3).contains(&max_leaf));
    let choices = Choices::of(&bvh2.nodes, max_leaf);
    let mut wide =
        Wide { choices: &choices, bvh2, nodes: vec![CwBvhNode::default()], primitives: Vec::new() };
    wide.primitives.reserve(bvh2.primitive_indices.len());
    wide.lay_out();
    CwBvh {
        nodes: wide.nodes,
        primitive_indices: wide.primitives,
        total_aabb: *root.aabb(),
        exact_node_aabbs: None,
        uses_spatial_splits: bvh2.uses_spatial_splits,
    }
}

impl<'b> Choices<'b> {
    /// The first pass: every inner node's choices from its children's costs, children first, without
    /// recursion (a degenerate surface can make the binary tree deep).
    fn of(nodes: &'b [Bvh2Node], max_leaf: u32) -> Self {
        let mut choices = Self { nodes, packed: vec![[0; BUDGETS]; nodes.len()] };
        // An inner node goes on `todo` twice: first to put its children on, then, once both are done, to
        // be chosen for; `done` holds the finished subtrees not yet taken by their parent, the latest on
        // top.
        let mut todo = vec![(0usize, false)];
        let mut done: Vec<Subtree> = Vec::new();
        while let Some((n, children_done)) = todo.pop() {
            let node = &nodes[n];
            if node.is_leaf() {
                done.push(leaf_subtree(node));
            } else if children_done {
                let [right, left] = [done[done.len() - 2], done[done.len() - 1]];
                done.truncate(done.len() - 2);
                done.push(choices.choose(n, &left, &right, max_leaf));
            } else {
                let first = node.first_index as usize;
                // The right child is popped first, so the left one finishes last, on top of `done`.
                todo.extend([(n, true), (first, false), (first + 1, false)]);
            }
        }
        choices
    }

    /// Chooses for inner node `n`, whose children's subtrees are `left` and `right`, and returns its own.
    fn choose(&mut self, n: usize, left: &Subtree, right: &Subtree, max_leaf: u32) -> Subtree {
        let half_area = self.nodes[n].aabb().half_area();
        let triangles = left.triangles + right.triangles;
        let mut cost = [0.0; BUDGETS];
        let packed = &mut self.packed[n];
        // Budget 0: one leaf, or a wide node whose eight slots its children share as best they can.
        let as_leaf =
            if triangles <= max_leaf { triangles as f32 * half_area * TRIANGLE_COST } else { f32::INFINITY };
        let (spread, k) =
            cheapest_split(left, right, BUDGETS - 1, f32::INFINITY).unwrap_or((f32::INFINITY, 0));
        let as_node = spread + half_area;
        let own = if as_leaf < as_node { Choice::Leaf } else { Choice::Node };
        cost[0] = if own == Choice::Leaf { as_leaf } else { as_node };
        packed[0] = Packed::new(own, k, BUDGETS - 1 - k).0;
        // Budget i: as at budget i - 1, unless spreading the subtree over i + 1 slots is cheaper.
        for i in 1..BUDGETS {
            match cheapest_split(left, right, i - 1, cost[i - 1]) {
                Some((c, k)) => {
                    cost[i] = c;
                    packed[i] = Packed::new(Choice::Spread, k, i - 1 - k).0;
                }
                None => {
                    cost[i] = cost[i - 1];
                    packed[i] = packed[i - 1];
                }
            }
        }
        Subtree { cost, triangles }
    }

    /// The choice for binary node `n` at budget `i`.
    fn at(&self, n: usize, i: usize) -> Packed {
        if self.nodes[n].is_leaf() { Packed::new(Choice::Leaf, 0, 0) } else { Packed(self.packed[n][i]) }
    }

    /// The binary nodes that fill the slots of `n` taken at budget `i`, in order: its children, each
    /// replaced by its own where its choice is to be spread.
    fn slots(&self, n: usize, i: usize, out: &mut Vec<u32>) {
        let node = &self.nodes[n];
        if node.is_leaf() {
            out.push(n as u32);
            return;
        }
        let (budget_left, budget_right) = self.at(n, i).budgets();
        let first = node.first_index as usize;
        for (child, budget) in [(first, budget_left), (first + 1, budget_right)] {
            if self.at(child, budget).choice() == Choice::Spread {
                self.slots(child, budget, out);
            } else {
                out.push(child as u32);
            }
        }
    }
}

/// A binary leaf as a subtree: a leaf at every budget.
fn leaf_subtree(node: &Bvh2Node) -> Subtree {
    debug_assert_eq!(node.prim_count, 1, "PLOC leaves hold one primitive");
    let cost = node.aabb().half_area() * node.prim_count as f32 * TRIANGLE_COST;
    Subtree { cost: [cost; BUDGETS], triangles: node.prim_count }
}

/// The cheapest way to give `left` and `right` together `slots + 2` slots (the left `k + 1`, the right
/// `slots - k + 1`), if cheaper than `bound`: its cost and `k`, the first `k` on a tie.
fn cheapest_split(left: &Subtree, right: &Subtree, slots: usize, bound: f32) -> Option<(f32, usize)> {
    let (mut below, mut best) = (bound, usize::MAX);
    for k in 0..=slots {
        let c = left.cost[k] + right.cost[slots - k];
        // Selected rather than branched on: which split wins is what the branch predictor cannot know.
        let cheaper = c < below;
        below = if cheaper { c } else { below };
        best = if cheaper { k } else { best };
    }
    (best != usize::MAX).then_some((below, best))
}

/// `v` rounded down (`up`: up) to a whole number, clamped to `0..=255`: exactly `v.floor()` (`v.ceil()`)
/// clamped, for every `f32` (NaN gives 0 either way), without the call into libm that `floor` and `ceil`
/// are on baseline x86-64 (a tenth of the collapse's time went to them). `as i32` truncates towards
/// zero, exactly below 2³¹ and saturating beyond, where the clamp gives the same either way.
fn steps(v: f32, up: bool) -> u8 {
    let truncated = v as i32 as f32;
    let rounded = match up {
        false if truncated > v => truncated - 1.0,
        true if truncated < v => truncated + 1.0,
        _ => truncated,
    };
    rounded.clamp(0.0, QUANTA) as u8
}

/// The second pass's state: the wide nodes and their primitives, as laid out so far.
struct Wide<'c, 'b> {
    choices: &'c Choices<'b>,
    bvh2: &'b Bvh2,
    nodes: Vec<CwBvhNode>,
    primitives: Vec<u32>,
}

impl Wide<'_, '_> {
    /// Lays out the wide nodes depth first from the root, each node's inner children side by side, as
    /// obvhs orders them.
    fn lay_out(&mut self) {
        let mut todo = vec![(0usize, 0usize)];
        let mut slots = Vec::with_capacity(8);
        let mut inner = Vec::with_capacity(8);
        while let Some((wide, binary)) = todo.pop() {
            slots.clear();
            self.choices.slots(binary, 0, &mut slots);
            inner.clear();
            self.nodes[wide] = self.node(binary, &slots, &mut inner);
            let base = self.nodes.len();
            self.nodes.resize(base + inner.len(), CwBvhNode::default());
            // The first inner child is laid out next, so it goes on top.
            todo.extend(inner.iter().enumerate().rev().map(|(j, &b)| (base + j, b as usize)));
        }
    }

    /// The wide node of binary node `binary`, whose slots hold `slots`: their boxes quantised in its own,
    /// the leaves' primitives appended; the inner ones are put in `inner`, in slot order.
    fn node(&mut self, binary: usize, slots: &[u32], inner: &mut Vec<u32>) -> CwBvhNode {
        let nodes = &self.bvh2.nodes;
        let boxes = slots.iter().map(|&child| corners(nodes[child as usize].aabb()));
        let mut node = quantised(corners(nodes[binary].aabb()), boxes);
        node.child_base_idx = self.nodes.len() as u32;
        node.primitive_base_idx = self.primitives.len() as u32;
        let mut leaf_primitives = 0u8;
        for (i, &child) in slots.iter().enumerate() {
            if self.choices.at(child as usize, 0).choice() == Choice::Leaf {
                let count = self.push_primitives(child as usize);
                // The count in unary in the top three bits, the first primitive's offset below.
                node.child_meta[i] = leaf_primitives | ((1 << count) - 1) << 5;
                leaf_primitives += count;
            } else {
                node.imask |= 1 << i;
                node.child_meta[i] = inner_meta(i);
                inner.push(child);
            }
        }
        node
    }

    /// Appends the primitives of binary subtree `n` (left first), returning how many.
    fn push_primitives(&mut self, n: usize) -> u8 {
        let node = &self.bvh2.nodes[n];
        if node.is_leaf() {
            self.primitives.push(self.bvh2.primitive_indices[node.first_index as usize]);
            return node.prim_count as u8;
        }
        let first = node.first_index as usize;
        self.push_primitives(first) + self.push_primitives(first + 1)
    }
}

/// The corners of `aabb`, as arrays.
fn corners(aabb: &Aabb) -> ([f32; 3], [f32; 3]) {
    (aabb.min.to_array(), aabb.max.to_array())
}

/// The `child_meta` of an inner child in slot `i`, as obvhs writes it.
fn inner_meta(i: usize) -> u8 {
    (24 + i as u8) | 0b0010_0000
}

/// A wide node over the box `(lo, hi)` with the boxes of its children, in slot order, quantised in it;
/// its masks, metadata and offsets left for the caller. Every box is [`padded`] first, the node's as its
/// children's, so that the node's holds theirs.
fn quantised(node: ([f32; 3], [f32; 3]), children: impl Iterator<Item = ([f32; 3], [f32; 3])>) -> CwBvhNode {
    let (lo, hi) = padded(node);
    // Per axis the smallest power of two, as obvhs rounds it, that spans the box in 255 steps.
    let scale = std::array::from_fn::<f32, 3, _>(|a| {
        ((hi[a] - lo[a]).max(1e-20) * (1.0 / QUANTA)).log2().ceil().exp2()
    });
    let mut node =
        CwBvhNode { p: lo.into(), e: scale.map(|s| (s.to_bits() >> 23) as u8), ..CwBvhNode::default() };
    let inverse = scale.map(|s| 1.0 / s);
    for (i, (clo, chi)) in children.map(padded).enumerate() {
        let quantise = |v: f32, a: usize, up: bool| steps((v - lo[a]) * inverse[a], up);
        node.child_min_x[i] = quantise(clo[0], 0, false);
        node.child_min_y[i] = quantise(clo[1], 1, false);
        node.child_min_z[i] = quantise(clo[2], 2, false);
        node.child_max_x[i] = quantise(chi[0], 0, true);
        node.child_max_y[i] = quantise(chi[1], 1, true);
        node.child_max_z[i] = quantise(chi[2], 2, true);
    }
    node
}

/// `(lo, hi)` grown on every side by at least twice [`EDGE_MARGIN`] of its size (the sum of its
/// sides): a triangle's hits reach up to [`EDGE_MARGIN`] of its edges past it, so a ray that misses the
/// grown box of a leaf misses its triangles, rounding included. Grown here, once, rather than by every
/// traversal at every node it opens; a part's kept tree keeps the whole tree's boxes, which still hold
/// its triangles.
fn padded((lo, hi): ([f32; 3], [f32; 3])) -> ([f32; 3], [f32; 3]) {
    let size: f32 = (0..3).map(|a| hi[a] - lo[a]).sum();
    let pad = 2.0 * EDGE_MARGIN * size;
    // Each coordinate also moves by a unit of its last place, more than the subtraction's rounding can
    // take back (cheaper than rounding each one outwards, in the build's busiest loop).
    let grown = |v: f32| pad + v.abs() * f32::EPSILON;
    (lo.map(|v| v - grown(v)), hi.map(|v| v + grown(v)))
}

/// `first` and `second` as the two inner children of a new root: one tree holding the primitives of
/// both, `second`'s slots numbered after `first`'s (its primitive indices are `first`'s, then
/// `second`'s, as they are). The root comes first, then the two old roots, then
/// the rest of `first`'s nodes and of `second`'s, each in its own order. So a part's scene adds its
/// pieces to the whole surface's tree without building that again (`SceneBuilder::build_part`).
pub(crate) fn join(first: &CwBvh, second: &CwBvh) -> CwBvh {
    let mut total = first.total_aabb;
    total.extend(second.total_aabb.min);
    total.extend(second.total_aabb.max);
    let mut root =
        quantised(corners(&total), [&first.total_aabb, &second.total_aabb].into_iter().map(corners));
    root.imask = 0b11;
    root.child_meta[..2].copy_from_slice(&[inner_meta(0), inner_meta(1)]);
    root.child_base_idx = 1;
    let (first_len, slots) = (first.nodes.len() as u32, first.primitive_indices.len() as u32);
    // A tree's root goes right after the new one, its other nodes (from 1) to `others_from` on: the
    // children of a node move with them. (A node with no inner child keeps its unused base.)
    let placed = |node: &CwBvhNode, others_from: u32, slot_offset: u32| CwBvhNode {
        child_base_idx: if node.imask == 0 {
            node.child_base_idx
        } else {
            node.child_base_idx - 1 + others_from
        },
        primitive_base_idx: node.primitive_base_idx + slot_offset,
        ..*node
    };
    let mut nodes = Vec::with_capacity(first.nodes.len() + second.nodes.len() + 1);
    nodes.push(root);
    nodes.push(placed(&first.nodes[0], 3, 0));
    nodes.push(placed(&second.nodes[0], 2 + first_len, slots));
    nodes.extend(first.nodes[1..].iter().map(|n| placed(n, 3, 0)));
    nodes.extend(second.nodes[1..].iter().map(|n| placed(n, 2 + first_len, slots)));
    let primitive_indices = [&first.primitive_indices[..], &second.primitive_indices[..]].concat();
    CwBvh {
        nodes,
        primitive_indices,
        total_aabb: total,
        exact_node_aabbs: None,
        uses_spatial_splits: first.uses_spatial_splits || second.uses_spatial_splits,
    }
}

/// `bvh` with only the primitives `renamed` gives a new index, their slots renumbered in order: each leaf
/// keeps those of its own, and one left with none becomes an empty child; the nodes, and their boxes,
/// stay as they are (still holding what was dropped, which costs a traversal a few boxes but never a
/// hit). Returns the tree and, per new slot, its old one.
pub(crate) fn keep_slots(bvh: &CwBvh, renamed: impl Fn(u32) -> Option<u32>) -> (CwBvh, Vec<u32>) {
    // `before[s]`: how many of the slots before `s` are kept, which is `s`'s new number if it is.
    let mut before = Vec::with_capacity(bvh.primitive_indices.len() + 1);
    let (mut kept, mut primitive_indices) = (Vec::new(), Vec::new());
    for (slot, &primitive) in bvh.primitive_indices.iter().enumerate() {
        before.push(kept.len() as u32);
        if let Some(new) = renamed(primitive) {
            kept.push(slot as u32);
            primitive_indices.push(new);
        }
    }
    before.push(kept.len() as u32);
    let nodes = bvh
        .nodes
        .iter()
        .map(|node| {
            let base = before[node.primitive_base_idx as usize];
            let mut kept_node = CwBvhNode { primitive_base_idx: base, ..*node };
            for child in (0..8).filter(|&c| node.child_meta[c] != 0 && node.is_leaf(c)) {
                let (first, count) = node.child_primitives(child);
                let (from, to) = (before[first as usize], before[(first + count) as usize]);
                kept_node.child_meta[child] =
                    if from == to { 0 } else { (from - base) as u8 | ((1u8 << (to - from)) - 1) << 5 };
            }
            kept_node
        })
        .collect();
    let tree = CwBvh {
        nodes,
        primitive_indices,
        total_aabb: bvh.total_aabb,
        exact_node_aabbs: None,
        uses_spatial_splits: bvh.uses_spatial_splits,
    };
    (tree, kept)
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use flyover_mesh::{MeshParams, extract_surface};
    use flyover_volume::{Geometry, SegmentParams, Volume, segment};
    use glam::DVec3;
    use obvhs::cwbvh::bvh2_to_cwbvh::bvh2_to_cwbvh;
    use obvhs::triangle::Triangle;

    use super::*;
    use crate::scene::build_bvh2;

    fn triangle(corners: [[f32; 3]; 3]) -> Triangle {
        Triangle { v0: corners[0].into(), v1: corners[1].into(), v2: corners[2].into() }
    }

    /// The inner surface of an air ball of radius 14 mm on a 1 mm grid: marching-cubes triangles, as the
    /// pipeline's, in their regular patterns (many equal costs to break ties between).
    fn ball() -> Vec<Triangle> {
        let centre = DVec3::splat(20.0);
        let geometry = Geometry::axis_aligned(DVec3::ZERO, DVec3::ONE).unwrap();
        let scan = Volume::from_fn([41, 41, 41], geometry, |[i, j, k]| {
            let r = (DVec3::new(i as f64, j as f64, k as f64) - centre).length();
            (-1000.0 + 1000.0 * (r - 13.5).clamp(0.0, 1.0)) as i16
        })
        .unwrap();
        let mesh = extract_surface(
            &scan,
            &segment(&scan, &SegmentParams::default()).unwrap(),
            &MeshParams::default(),
        )
        .unwrap();
        (0..mesh.triangle_count())
            .map(|t| triangle(mesh.triangles()[t].map(|v| mesh.positions()[v as usize])))
            .collect()
    }

    /// Triangles of every size from 0.01 mm to 5 mm scattered in a 40 mm box, from a fixed sequence.
    fn soup(count: usize) -> Vec<Triangle> {
        let mut state = 0x2545_f491_4f6c_dd1d_u64;
        let mut next = move || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state >> 40) as f32 / (1u64 << 24) as f32
        };
        (0..count)
            .map(|_| {
                let size = 0.01 + 5.0 * next() * next();
                let a = [next() * 40.0, next() * 40.0, next() * 40.0];
                let b = std::array::from_fn(|k| a[k] + size * (next() - 0.5));
                let c = std::array::from_fn(|k| a[k] + size * (next() - 0.5));
                triangle([a, b, c])
            })
            .collect()
    }

    /// A flat square grid of `n × n` unit squares in the plane z = 3: boxes with no depth.
    fn flat_grid(n: u32) -> Vec<Triangle> {
        (0..n * n)
            .flat_map(|k| {
                let (x, y) = ((k % n) as f32, (k / n) as f32);
                [
                    triangle([[x, y, 3.0], [x + 1.0, y, 3.0], [x + 1.0, y + 1.0, 3.0]]),
                    triangle([[x, y, 3.0], [x + 1.0, y + 1.0, 3.0], [x, y + 1.0, 3.0]]),
                ]
            })
            .collect()
    }

    /// Rounding to steps by truncation is `floor` and `ceil`, clamped, on every kind of value.
    #[test]
    fn steps_round_as_floor_and_ceil() {
        let mut values = vec![0.0, -0.0, 0.5, -0.5, 1.0, -1.0, 254.5, 255.0, 255.5, 300.0, 1e10, -1e10];
        values.extend([
            f32::NAN,
            f32::INFINITY,
            f32::NEG_INFINITY,
            f32::MIN_POSITIVE,
            2.0f32.powi(31),
            8_388_609.0,
        ]);
        values.extend((0..2000).map(|k| k as f32 * 0.1379 - 20.0));
        for v in values {
            assert_eq!(steps(v, false), v.floor().clamp(0.0, QUANTA) as u8, "floor {v}");
            assert_eq!(steps(v, true), v.ceil().clamp(0.0, QUANTA) as u8, "ceil {v}");
        }
    }

    /// Every child's box in `bvh` holds each triangle under it grown by the reach of the kernel's hits
    /// past it (twice [`EDGE_MARGIN`] of the sum of its sides).
    fn holds_its_triangles(bvh: &CwBvh, triangles: &[Triangle], name: &str) {
        let mut todo = vec![0usize];
        let mut slots = Vec::new();
        while let Some(n) = todo.pop() {
            let node = &bvh.nodes[n];
            for c in (0..8).filter(|&c| node.child_meta[c] != 0) {
                slots.clear();
                slots_under(bvh, n, c, &mut slots);
                let (lo, hi) = decoded(node, c);
                for &slot in &slots {
                    let t = &triangles[bvh.primitive_indices[slot as usize] as usize];
                    let corners = [t.v0, t.v1, t.v2].map(|v| v.to_array().map(f64::from));
                    let (t_lo, t_hi): ([f64; 3], [f64; 3]) = (
                        std::array::from_fn(|a| corners.iter().map(|v| v[a]).fold(f64::MAX, f64::min)),
                        std::array::from_fn(|a| corners.iter().map(|v| v[a]).fold(f64::MIN, f64::max)),
                    );
                    let reach = 2.0 * f64::from(EDGE_MARGIN) * (0..3).map(|a| t_hi[a] - t_lo[a]).sum::<f64>();
                    let held = (0..3).all(|a| lo[a] <= t_lo[a] - reach && t_hi[a] + reach <= hi[a]);
                    assert!(held, "{name}: node {n} child {c}, slot {slot}");
                }
                if !node.is_leaf(c) {
                    todo.push(node.child_node_index(c) as usize);
                }
            }
        }
    }

    /// The slots of every triangle under child `c` of node `n`.
    fn slots_under(bvh: &CwBvh, n: usize, c: usize, slots: &mut Vec<u32>) {
        let node = &bvh.nodes[n];
        if node.is_leaf(c) {
            let (first, count) = node.child_primitives(c);
            slots.extend(first..first + count);
            return;
        }
        let inner = node.child_node_index(c) as usize;
        for cc in (0..8).filter(|&cc| bvh.nodes[inner].child_meta[cc] != 0) {
            slots_under(bvh, inner, cc, slots);
        }
    }

    /// A child's box as a node stores it, in `f64`: `p + 2^e · q` per axis.
    fn decoded(node: &CwBvhNode, c: usize) -> ([f64; 3], [f64; 3]) {
        let at = |a: usize, q: [[u8; 8]; 3]| {
            let scale = f64::from(f32::from_bits(u32::from(node.e[a]) << 23));
            f64::from(node.p[a]) + scale * f64::from(q[a][c])
        };
        let (q_lo, q_hi) = (
            [node.child_min_x, node.child_min_y, node.child_min_z],
            [node.child_max_x, node.child_max_y, node.child_max_z],
        );
        (std::array::from_fn(|a| at(a, q_lo)), std::array::from_fn(|a| at(a, q_hi)))
    }

    /// The collapse gives obvhs's tree, its boxes grown: the same nodes (masks, metadata, child and
    /// primitive offsets) and the same primitive order, every child's box holding its triangles with the
    /// kernel's reach around them (obvhs's boxes hold the bare triangles, on a grid from the bare node
    /// box). For a ball's marching-cubes surface, a soup of triangles of many sizes, a flat grid, and
    /// trees of one to four triangles (a root that is a leaf, a root whose three triangles fit one wide
    /// leaf), at every leaf size.
    #[test]
    fn the_tree_is_obvhs_s() {
        let ball = ball();
        assert!(ball.len() > 5_000, "{}", ball.len());
        let small = soup(4);
        let sets: Vec<(&str, Vec<Triangle>)> = vec![
            ("ball", ball),
            ("soup", soup(20_000)),
            ("flat grid", flat_grid(60)),
            ("one", small[..1].to_vec()),
            ("two", small[..2].to_vec()),
            ("three", small[..3].to_vec()),
            ("four", small),
        ];
        for (name, triangles) in &sets {
            let bvh2 = build_bvh2(triangles);
            for max_leaf in 1..=3 {
                let ours = collapse(&bvh2, max_leaf);
                let theirs = bvh2_to_cwbvh(&bvh2, max_leaf, false, false);
                assert_eq!(ours.nodes.len(), theirs.nodes.len(), "{name}, {max_leaf} a leaf");
                let structure =
                    |n: &CwBvhNode| (n.imask, n.child_meta, n.child_base_idx, n.primitive_base_idx);
                let differ =
                    ours.nodes.iter().zip(&theirs.nodes).position(|(a, b)| structure(a) != structure(b));
                assert_eq!(differ, None, "{name}, {max_leaf} a leaf: first differing node");
                assert_eq!(ours.primitive_indices, theirs.primitive_indices, "{name}, {max_leaf} a leaf");
                holds_its_triangles(&ours, triangles, name);
                assert_eq!(ours.total_aabb, theirs.total_aabb, "{name}");
                assert!(ours.exact_node_aabbs.is_none() && !ours.uses_spatial_splits);
            }
        }
    }
}
