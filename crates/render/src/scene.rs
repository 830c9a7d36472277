//! `Scene`: a mesh made ready for ray casting — obvhs's compressed wide BVH (CWBVH: 8 children a node,
//! child boxes quantised to bytes) over its triangles, the triangles re-laid in BVH order, the map from BVH
//! slots back to mesh triangle ids, and two traversals of it: one ray at a time by slab tests
//! ([`Scene::first_hit`]), and a packet of camera rays at a time by frustum tests (used by `cast`); and a
//! walk across the mesh's edges to a triangle on a pixel's ray ([`Scene::walk_pixel`]).
//!
//! The three loops every ray runs (`traverse`, `trace_packet`, `walk`) are free functions compiled
//! twice by `multiversion`: for any x86-64 CPU (SSE2) and for one with AVX2, picked at the first call.
//! The eight children of a node fill one AVX2 register instead of two SSE2 ones. Both clones do the
//! same IEEE operations in the same order (Rust never fuses a multiply and an add unasked, and FMA is
//! not enabled), so every hit is the same bit for bit on any CPU.

use std::sync::OnceLock;

use flyover_mesh::{NO_NEIGHBOUR, SurfaceMesh};
use glam::DVec3;
use multiversion::multiversion;
use obvhs::BvhBuildParams;
use obvhs::bvh2::Bvh2;
use obvhs::bvh2::reinsertion::ReinsertionOptimizer;
use obvhs::cwbvh::CwBvh;
use obvhs::cwbvh::node::CwBvhNode;
use obvhs::ploc::PlocBuilder;
use obvhs::triangle::Triangle;
use rayon::prelude::*;

use crate::collapse::{collapse, join, keep_slots};
use crate::kernel::{CULL_SLACK, KernelTriangle, closer};
use crate::packet::Packet;
use crate::{Hit, PixelRays, RenderError};

/// Slot of "no triangle yet" during a traversal.
pub(crate) const NO_SLOT: u32 = u32::MAX;

/// Children of a CWBVH node.
pub(crate) const WIDTH: usize = 8;

/// The nearness of a child a traversal does not open. Infinitely far: a box that only a ray going on
/// forever would reach holds no hit, so no child that could hold one is ever taken for closed.
pub(crate) const CLOSED: f32 = f32::INFINITY;

/// Work waiting on a traversal's stack: a node (`count == 0`) or a leaf's triangles (slots
/// `first .. first + count`), and how near its box is — for packets the squared distance from the
/// camera, for single rays the entry distance along the ray — to skip it once a nearer hit is known.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Pending {
    first: u32,
    count: u32,
    near: f32,
}

impl Pending {
    /// Child `child` of `node`, at nearness `near`: a node, or a leaf's triangles.
    #[inline(always)]
    fn child(node: &CwBvhNode, child: usize, near: f32) -> Self {
        let (first, count) = if node.is_leaf(child) {
            node.child_primitives(child)
        } else {
            (node.child_node_index(child), 0)
        };
        Self { first, count, near }
    }
}

/// A [`SurfaceMesh`] with its bounding volume hierarchy, built once per mesh and shared by every view.
///
/// obvhs reorders primitives while building and addresses them by BVH slot; the scene keeps the triangles
/// in slot order (a leaf's triangles sit together in memory) and maps each slot back to the mesh's triangle
/// id, which is what every hit it reports carries. A hit is the nearest triangle along the ray; at an exact
/// tie (a ray through a shared edge) the one in the lower slot, so both traversals give the same answer.
pub struct Scene<'m> {
    mesh: &'m SurfaceMesh,
    bvh: CwBvh,
    /// Triangles in BVH slot order.
    kernel: Vec<KernelTriangle>,
    /// Mesh triangle id of each BVH slot.
    mesh_ids: Vec<u32>,
    /// What [`Scene::walk_pixel`] walks on, made on its first use: most scenes are never walked on.
    walk: OnceLock<Walk>,
}

/// The mesh's edge adjacency in BVH slots, so that a walk reads the triangles it steps on from the
/// kernel's slot-ordered array (where neighbours mostly sit near each other) instead of gathering corners.
#[derive(Debug)]
struct Walk {
    /// Per slot, the slots across its triangle's edges `(v0, v1)`, `(v1, v2)`, `(v2, v0)` ([`NO_SLOT`] on
    /// the boundary), then its mesh triangle id: what a step reads besides the triangle, in one load.
    steps: Vec<[u32; 4]>,
    /// Per mesh triangle, its slot.
    slot_of: Vec<u32>,
}

impl std::fmt::Debug for Scene<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Scene")
            .field("triangles", &self.mesh.triangle_count())
            .field("bvh_nodes", &self.bvh.nodes.len())
            .finish()
    }
}

/// What building a scene writes besides the scene: obvhs's PLOC builder, the binary tree it builds, the
/// reinsertion pass's buffers and the triangles handed to them. A builder keeps them for its next build,
/// which then writes into memory already touched instead of fresh pages: on the machines we measure, a
/// first touch costs about 1.5 µs a 4 KiB page, and one half of the clinical surface fills about 110 MB
/// of these buffers (0.04 CPU-s of first touches). Whatever it built before, it builds the tree
/// [`Scene::new`] builds, bit for bit.
#[derive(Default)]
pub struct SceneBuilder {
    ploc: PlocBuilder,
    bvh2: Bvh2,
    reinsertion: ReinsertionOptimizer,
    triangles: Vec<Triangle>,
}

impl std::fmt::Debug for SceneBuilder {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SceneBuilder").field("triangles", &self.triangles.capacity()).finish()
    }
}

impl SceneBuilder {
    /// A builder with nothing kept yet.
    pub fn new() -> Self {
        Self::default()
    }

    /// The scene of `mesh`, as [`Scene::new`] builds it.
    pub fn build<'m>(&mut self, mesh: &'m SurfaceMesh) -> Result<Scene<'m>, RenderError> {
        check_area(mesh)?;
        let (bvh, kernel) = self.tree_of(mesh, 0..mesh.triangle_count() as u32);
        let mesh_ids = bvh.primitive_indices.clone();
        Ok(Scene { mesh, bvh, kernel, mesh_ids, walk: OnceLock::new() })
    }

    /// The scene of `part`, a part of the mesh of `whole` — `to_whole[t]` is the triangle of `whole`'s
    /// mesh that `part`'s triangle `t` is, or is a piece of (a fly-over half and its source triangles) —
    /// made on `whole`'s tree instead of a tree of its own. The part's whole triangles (each the only one
    /// from its source, with the same corners in the same order) keep their sources' places in the tree,
    /// every other triangle of `whole` is dropped from the leaves, and the pieces get a small tree of
    /// their own, joined to `whole`'s under a new root.
    ///
    /// Every ray then meets the same triangles at the same distances as on [`Scene::new`]`(part)`, so it
    /// gives the same first hit, bar which of two triangles wins an exact tie (a ray through an edge they
    /// share). For a part cast at only a few pixels, such as the coverage stage's 90° repeat of the
    /// fly-over, this costs a pass over `whole`'s nodes and a copy of the part's triangles instead of a
    /// build; a ray opens a few more boxes, which still hold what was dropped.
    ///
    /// Such a scene does not walk: [`Scene::walk_pixel`] and the other walks give `None`, which proves
    /// nothing and so is always a true answer. A walk needs the part's adjacency, which the repeat's two
    /// halves took 0.043–0.048 s each to find, on one core while the other waited for it, to spare the
    /// casting of some 700 pixels.
    pub fn build_part<'p>(
        &mut self,
        whole: &Scene<'_>,
        part: &'p SurfaceMesh,
        to_whole: &[u32],
    ) -> Result<Scene<'p>, RenderError> {
        check_part_map(whole.mesh, part, to_whole)?;
        check_area(part)?;
        let same = same_triangles(whole.mesh, part, to_whole);
        // The whole tree's primitives are the whole mesh's triangles; the part's keep theirs, renamed.
        let (tree, slots) = keep_slots(&whole.bvh, |w| Some(same[w as usize]).filter(|&t| t != NO_SLOT));
        let mut kernel: Vec<KernelTriangle> = slots.iter().map(|&slot| whole.kernel[slot as usize]).collect();
        // Every whole triangle sits in one leaf, so the tree kept exactly the part's triangles that are
        // their source's `same`: the others are the pieces.
        let pieces = (0..part.triangle_count() as u32).filter(|&t| same[to_whole[t as usize] as usize] != t);
        let (of_pieces, pieces_kernel) = self.tree_of(part, pieces);
        kernel.extend(pieces_kernel);
        let bvh = if of_pieces.primitive_indices.is_empty() { tree } else { join(&tree, &of_pieces) };
        let mesh_ids = bvh.primitive_indices.clone();
        Ok(Scene { mesh: part, bvh, kernel, mesh_ids, walk: OnceLock::from(Walk::none()) })
    }

    /// The wide tree of `mesh`'s triangles `ids` (see [`Scene::new`]), its primitive indices those mesh
    /// triangles, and their kernel triangles in its slot order; an empty tree for no triangles.
    fn tree_of(
        &mut self,
        mesh: &SurfaceMesh,
        ids: impl Iterator<Item = u32>,
    ) -> (CwBvh, Vec<KernelTriangle>) {
        let mut picked = Vec::new();
        self.triangles.clear();
        self.triangles.extend(ids.map(|t| {
            picked.push(t);
            let [a, b, c] = corners(mesh, t as usize);
            Triangle { v0: a.into(), v1: b.into(), v2: c.into() }
        }));
        if picked.is_empty() {
            return (CwBvh::default(), Vec::new());
        }
        self.build_bvh2();
        let mut bvh = collapse(&self.bvh2, BvhBuildParams::very_fast_build().max_prims_per_leaf.clamp(1, 3));
        // From the builder's copy of the corners, one 36-byte read a triangle in the tree's order, rather
        // than a corner index and three positions gathered from the mesh: the same `f32`s.
        let kernel = bvh
            .primitive_indices
            .iter()
            .map(|&k| {
                let Triangle { v0, v1, v2 } = self.triangles[k as usize];
                KernelTriangle::new(v0.to_array(), v1.to_array(), v2.to_array())
            })
            .collect();
        bvh.primitive_indices.iter_mut().for_each(|k| *k = picked[*k as usize]);
        (bvh, kernel)
    }

    /// The binary BVH of the builder's triangles, one triangle a leaf: PLOC and reinsertion, into
    /// `self.bvh2`. The wide tree is collapsed from it (see [`Scene::new`]).
    ///
    /// `very_fast_build` (the shortest PLOC search, a 1 % reinsertion batch) rather than `medium_build`:
    /// on the clinical surface it builds in 0.56 s instead of 0.76 s, and the coverage stage's packets and
    /// the bench's primary rays cost no more on its tree (marching-cubes triangles are small and even).
    fn build_bvh2(&mut self) {
        let params = BvhBuildParams::very_fast_build();
        self.ploc.build_with_bvh(
            &mut self.bvh2,
            params.ploc_search_distance,
            &self.triangles,
            (0..self.triangles.len() as u32).collect(),
            params.sort_precision,
            params.search_depth_threshold,
        );
        self.reinsertion.run(&mut self.bvh2, params.reinsertion_batch_ratio, None);
    }
}

/// The corners of triangle `t` of `mesh`, as stored.
fn corners(mesh: &SurfaceMesh, t: usize) -> [[f32; 3]; 3] {
    mesh.triangles()[t].map(|v| mesh.positions()[v as usize])
}

/// An error unless some triangle of `mesh` has an area a ray can hit.
fn check_area(mesh: &SurfaceMesh) -> Result<(), RenderError> {
    let degenerate = |t: usize| {
        let [a, b, c] = corners(mesh, t);
        KernelTriangle::new(a, b, c).is_degenerate()
    };
    if (0..mesh.triangle_count()).all(degenerate) {
        return Err(RenderError::DegenerateMesh { triangles: mesh.triangle_count() });
    }
    Ok(())
}

/// An error unless `to_whole` names a triangle of `whole` for each triangle of `part`.
fn check_part_map(whole: &SurfaceMesh, part: &SurfaceMesh, to_whole: &[u32]) -> Result<(), RenderError> {
    if to_whole.len() != part.triangle_count() {
        return Err(RenderError::PartMapLength { map: to_whole.len(), triangles: part.triangle_count() });
    }
    match to_whole.iter().position(|&w| w as usize >= whole.triangle_count()) {
        Some(t) => Err(RenderError::PartSource {
            triangle: t,
            whole_triangle: to_whole[t],
            whole_triangles: whole.triangle_count(),
        }),
        None => Ok(()),
    }
}

/// Per triangle of `whole`, the triangle of `part` that is it — the only one from it (by `to_whole`),
/// with the same corners, bit for bit, in the same order — or [`NO_SLOT`]: none comes from it, or it was
/// cut into pieces.
fn same_triangles(whole: &SurfaceMesh, part: &SurfaceMesh, to_whole: &[u32]) -> Vec<u32> {
    let (mut same, mut uses) = (vec![NO_SLOT; whole.triangle_count()], vec![0u8; whole.triangle_count()]);
    for (t, &w) in to_whole.iter().enumerate() {
        uses[w as usize] = uses[w as usize].saturating_add(1);
        same[w as usize] = t as u32;
    }
    let bits = |corners: [[f32; 3]; 3]| corners.map(|c| c.map(f32::to_bits));
    for (w, t) in same.iter_mut().enumerate() {
        if *t != NO_SLOT && (uses[w] > 1 || bits(corners(part, *t as usize)) != bits(corners(whole, w))) {
            *t = NO_SLOT;
        }
    }
    same
}

/// The binary BVH [`Scene::new`] collapses for `triangles`, by a fresh builder.
#[cfg(test)]
pub(crate) fn build_bvh2(triangles: &[Triangle]) -> Bvh2 {
    let mut builder = SceneBuilder { triangles: triangles.to_vec(), ..SceneBuilder::default() };
    builder.build_bvh2();
    builder.bvh2
}

impl<'m> Scene<'m> {
    /// Builds the BVH of `mesh`: obvhs's PLOC builder with reinsertion (`very_fast_build`, step by step,
    /// without its debug-build validation: that asserts the tree is shallower than obvhs's own 32-entry
    /// traversal stack, which the regular staircase surface of a straight, axis-aligned tube exceeds
    /// (`tests/degenerate.rs` in the pipeline), while our traversal keeps its stack in a `Vec` and takes
    /// any depth), collapsed to an 8-wide compressed BVH with up to three triangles a leaf by our own
    /// `collapse`, which gives obvhs's tree (its boxes grown by the kernel's reach past a triangle) in
    /// less time and memory (0.12–0.15 s instead of 0.21–0.23 s for the clinical surface's 1.2 million
    /// triangles, and 17 MB of decisions instead of 135 MB). No spatial splits: every triangle sits in
    /// exactly one leaf, so slot → id is a plain lookup. Children are not put in obvhs's per-octant
    /// order: our traversal sorts each node's children by their distance along the ray (or the packet's)
    /// itself, when it looks for the nearest hit. Deterministic: the same mesh gives the same hierarchy.
    /// A [`SceneBuilder`] builds the same, reusing its buffers from one build to the next.
    pub fn new(mesh: &'m SurfaceMesh) -> Result<Self, RenderError> {
        SceneBuilder::new().build(mesh)
    }

    /// The mesh this scene casts against.
    pub fn mesh(&self) -> &'m SurfaceMesh {
        self.mesh
    }

    /// Number of nodes of the 8-wide BVH.
    pub fn bvh_node_count(&self) -> usize {
        self.bvh.nodes.len()
    }

    /// The first triangle hit by the ray from `origin` along `direction` (any non-zero length; the depth
    /// is in mm along it), or `None` when it hits nothing or the direction is zero or not finite.
    ///
    /// One ray at a time, for queries that are not camera images — e.g. whether a surface point is in
    /// sight of a camera: cast from the camera towards the point and compare the depth with the distance
    /// (from the camera, so the ray does not start on the surface it is asking about).
    pub fn first_hit(&self, origin: DVec3, direction: DVec3) -> Option<Hit> {
        self.first_hit_within(origin, direction, f64::INFINITY)
    }

    /// The first triangle hit by the ray from `origin` along `direction` no farther than `max_mm` along
    /// it: the hit [`Scene::first_hit`] gives when that lies within `max_mm` (compared in `f32`), else
    /// `None`. The traversal never opens a box that starts beyond `max_mm`, so a short query in a big
    /// scene costs what the scene near its segment costs.
    pub fn first_hit_within(&self, origin: DVec3, direction: DVec3, max_mm: f64) -> Option<Hit> {
        let max_t = reach(max_mm)?;
        let (o, d) = ray_of(origin, direction.try_normalize()?)?;
        let (t, slot) = with_stack(|stack| self.trace_ray(o, d, max_t, Stop::AtNearest, stack));
        (slot != NO_SLOT).then(|| self.hit(slot, t, d))
    }

    /// Whether some triangle lies on the ray from `origin` along `direction` (any non-zero length) no
    /// farther than `max_mm` along it: an occlusion query, which stops at the first such triangle it
    /// meets instead of looking for the nearest. True exactly when [`Scene::first_hit_within`] gives a hit;
    /// false for a zero or non-finite direction.
    pub fn occluded(&self, origin: DVec3, direction: DVec3, max_mm: f64) -> bool {
        self.occluder(origin, direction, max_mm).is_some()
    }

    /// The query [`Scene::occluded`] asks, answered with the mesh triangle it stopped at (a triangle on
    /// the ray no farther than `max_mm`, not necessarily the nearest), or `None` when it is false.
    pub fn occluder(&self, origin: DVec3, direction: DVec3, max_mm: f64) -> Option<u32> {
        let (max_t, (o, d)) = (reach(max_mm)?, occlusion_ray(origin, direction)?);
        let (_, slot) = with_stack(|stack| self.trace_ray(o, d, max_t, Stop::AtFirst, stack));
        (slot != NO_SLOT).then(|| self.mesh_ids[slot as usize])
    }

    /// A triangle on the ray from `origin` along `direction` (any non-zero length) no farther than
    /// `max_mm`, looked for by walking across the mesh from triangle `start` as [`Scene::walk_pixel`]
    /// walks, at most `steps` triangles; `None` when the walk finds none so near. Whenever it gives one,
    /// [`Scene::occluded`] is true for the same question, by the very test its traversal applies: a
    /// proof of occlusion at the cost of a few triangles.
    pub fn walk_to_occluder(
        &self,
        origin: DVec3,
        direction: DVec3,
        max_mm: f64,
        start: u32,
        steps: u32,
    ) -> Option<u32> {
        let (max_t, (o, d)) = (reach(max_mm)?, occlusion_ray(origin, direction)?);
        self.walk(o, d, start, steps).filter(|&(_, t)| t <= max_t).map(|(id, _)| id)
    }

    /// The first hit no farther than `max_t` of the ray from `origin` along the unit `direction`, taken
    /// to `f32` as the packets take their rays (without normalising again), so that it is bit for bit a
    /// pixel's answer.
    pub(crate) fn first_hit_unit(
        &self,
        origin: DVec3,
        direction: DVec3,
        max_t: f32,
        stack: &mut Vec<Pending>,
    ) -> Option<Hit> {
        let (o, d) = ray_of(origin, direction)?;
        let (t, slot) = self.trace_ray(o, d, max_t, Stop::AtNearest, stack);
        (slot != NO_SLOT).then(|| self.hit(slot, t, d))
    }

    /// A triangle that pixel `(x, y)`'s ray of a view (`rays`, the view's [`crate::View::rays`]: the ray
    /// [`crate::cast`] casts there, bit for bit)
    /// meets, looked for by walking across the mesh from triangle `start`: where the ray misses a
    /// triangle, on to the neighbour across the edge beyond which it meets the triangle's plane, at most
    /// `steps` triangles in all. Gives the triangle met and the distance along the ray, by the very test
    /// the traversal applies; `None` when the walk runs out of steps, off the mesh's boundary, or the
    /// pixel is outside the image or `start` not a triangle of the mesh.
    ///
    /// Whenever it gives a distance, the first hit [`crate::cast`] records at that pixel lies no farther:
    /// a proof, at the cost of a few triangles, that nothing beyond it shows there. A ray that met a
    /// triangle in one view mostly meets it, or one a few steps away, in the next view from nearby.
    pub fn walk_pixel(&self, rays: &PixelRays, x: u32, y: u32, start: u32, steps: u32) -> Option<(u32, f32)> {
        self.walk_along(rays.origin(), rays.direction_of(x, y)?, start, steps)
    }

    /// [`Scene::walk_pixel`] along the ray from `origin` along the unit `direction`, taken to `f32` as a
    /// pixel's ray is (without normalising again): `walk_pixel(rays, x, y, ..)` is
    /// `walk_along(rays.origin(), rays.direction(x, y), ..)`, for a caller that has the pixel's direction
    /// at hand already.
    pub fn walk_along(&self, origin: DVec3, direction: DVec3, start: u32, steps: u32) -> Option<(u32, f32)> {
        let (o, d) = ray_of(origin, direction)?;
        self.walk(o, d, start, steps)
    }

    /// The walk of [`Scene::walk_pixel`] along the `f32` ray from `o` along unit `d`.
    fn walk(&self, o: [f32; 3], d: [f32; 3], start: u32, steps: u32) -> Option<(u32, f32)> {
        walk(&self.kernel, self.walks(), o, d, start, steps)
    }

    /// Makes what the walks step on (the mesh's adjacency, in BVH slots) now rather than on the first
    /// walk: for a caller with a core to spare before it walks, such as the pipeline's while the whole
    /// surface's BVH is still being built. Nothing a walk answers changes.
    pub fn prepare_walks(&self) {
        self.walks();
    }

    /// What the walks step on, made on the first call.
    fn walks(&self) -> &Walk {
        self.walk.get_or_init(|| Walk::new(self.mesh, &self.mesh_ids))
    }

    /// The hit in `slot` at distance `t` along unit `direction`, as reported to callers.
    pub(crate) fn hit(&self, slot: u32, t: f32, direction: [f32; 3]) -> Hit {
        let s = slot as usize;
        Hit { triangle: self.mesh_ids[s], depth_mm: t, front_facing: self.kernel[s].faces(direction) }
    }

    /// Nearest `(t, slot)` with `t ≤ max_t` along one ray from `o` along unit `d`, nearest boxes first by
    /// slab tests; or, with [`Stop::AtFirst`], the first such hit met. `(max_t, NO_SLOT)` for none.
    /// `stack` is scratch.
    fn trace_ray(
        &self,
        o: [f32; 3],
        d: [f32; 3],
        max_t: f32,
        stop: Stop,
        stack: &mut Vec<Pending>,
    ) -> (f32, u32) {
        let inv = d.map(|c| 1.0 / c);
        // Almost every ray: no component zero (or subnormal), so no slab distance can be NaN. The others
        // keep the careful test, although a ray along a face of a padded box (the only case where the two
        // differ) can reach no triangle in it.
        match (inv.iter().all(|c| c.is_finite()), stop) {
            (true, Stop::AtNearest) => traverse::<true, false>(self, o, d, inv, max_t, stack),
            (true, Stop::AtFirst) => traverse::<true, true>(self, o, d, inv, max_t, stack),
            (false, Stop::AtNearest) => traverse::<false, false>(self, o, d, inv, max_t, stack),
            (false, Stop::AtFirst) => traverse::<false, true>(self, o, d, inv, max_t, stack),
        }
    }

    /// Traces every ray of `packet` to its nearest hit, nearest boxes first, culling with the packet's
    /// frustum and with the farthest hit found so far.
    pub(crate) fn trace_packet(&self, packet: &mut Packet, stack: &mut Vec<Pending>) {
        trace_packet(self, packet, stack);
    }
}

/// [`Scene::trace_ray`] with `inv = 1 / d`, all finite if `FINITE` (see [`slabs`]), stopping at the
/// first hit if `AT_FIRST`. An occlusion query opens a node's children in slot order rather than
/// nearest first: a ray that meets nothing opens every box on its way whatever the order, and one that
/// meets something stops at its first hit anyway; sorted, its queries took 15 % more instructions.
#[multiversion(targets("x86_64+avx2"))]
fn traverse<const FINITE: bool, const AT_FIRST: bool>(
    scene: &Scene<'_>,
    o: [f32; 3],
    d: [f32; 3],
    inv: [f32; 3],
    max_t: f32,
    stack: &mut Vec<Pending>,
) -> (f32, u32) {
    let (mut best_t, mut best_slot) = (max_t, NO_SLOT);
    stack.clear();
    stack.push(Pending { first: 0, count: 0, near: 0.0 });
    while let Some(next) = stack.pop() {
        // The slack covers the rounding of the kernel's distances, as the packets' does.
        let limit = best_t * (1.0 + CULL_SLACK);
        if next.near > limit {
            continue;
        }
        if next.count > 0 {
            for slot in next.first..next.first + next.count {
                let t = scene.kernel[slot as usize].seen_from(o).distance(d);
                if closer(t, slot, best_t, best_slot) {
                    (best_t, best_slot) = (t, slot);
                }
            }
            if AT_FIRST && best_slot != NO_SLOT {
                break;
            }
            continue;
        }
        let node = &scene.bvh.nodes[next.first as usize];
        let (lo, hi, present) = child_boxes(node, o);
        let entries = slabs::<FINITE>(&lo, &hi, present, inv, best_t * (1.0 + CULL_SLACK));
        if AT_FIRST {
            push_open(stack, node, entries);
        } else {
            push_children(stack, node, entries);
        }
    }
    (best_t, best_slot)
}

/// [`Scene::trace_packet`]; a free function, as `multiversion` takes no `self`.
#[multiversion(targets("x86_64+avx2"))]
fn trace_packet(scene: &Scene<'_>, packet: &mut Packet, stack: &mut Vec<Pending>) {
    stack.clear();
    stack.push(Pending { first: 0, count: 0, near: 0.0 });
    let mut far2 = packet.far2();
    while let Some(next) = stack.pop() {
        if next.near > far2 {
            continue;
        }
        if next.count > 0 {
            let mut improved = false;
            for slot in next.first..next.first + next.count {
                improved |= packet.intersect(&scene.kernel[slot as usize], slot);
            }
            if improved {
                far2 = packet.far2();
            }
            continue;
        }
        let node = &scene.bvh.nodes[next.first as usize];
        push_children(stack, node, packet.reach2(node, far2));
    }
}

/// [`Scene::walk`] on the scene's kernel triangles and the steps between them.
#[multiversion(targets("x86_64+avx2"))]
fn walk(
    kernel: &[KernelTriangle],
    table: &Walk,
    o: [f32; 3],
    d: [f32; 3],
    start: u32,
    steps: u32,
) -> Option<(u32, f32)> {
    let mut slot = *table.slot_of.get(start as usize)?;
    for _ in 0..steps {
        let crossing = kernel[slot as usize].seen_from(o).crossing(d);
        let [across @ .., id] = table.steps[slot as usize];
        let t = crossing.distance();
        if t < f32::INFINITY {
            return Some((id, t));
        }
        slot = across[crossing.edge_beyond()];
        if slot == NO_SLOT {
            return None;
        }
    }
    None
}

impl Walk {
    /// A walk that starts nowhere: no triangle has a slot to start from.
    fn none() -> Self {
        Self { steps: Vec::new(), slot_of: Vec::new() }
    }

    /// The slots' neighbours, from the mesh's adjacency and the BVH's slot order.
    fn new(mesh: &SurfaceMesh, mesh_ids: &[u32]) -> Self {
        let mut slot_of = vec![NO_SLOT; mesh_ids.len()];
        for (slot, &id) in mesh_ids.iter().enumerate() {
            slot_of[id as usize] = slot as u32;
        }
        let adjacency = mesh.adjacency();
        let steps = mesh_ids
            .par_iter()
            .map(|&id| {
                let slot = |t: u32| if t == NO_NEIGHBOUR { NO_SLOT } else { slot_of[t as usize] };
                let [a, b, c] = adjacency.across(id as usize);
                [slot(a), slot(b), slot(c), id]
            })
            .collect();
        Self { steps, slot_of }
    }
}

/// Runs `trace` with this thread's traversal stack: a single-ray query then allocates nothing (coverage's
/// occlusion rays are millions of short queries, where an allocation each showed in profiles).
pub(crate) fn with_stack<R>(trace: impl FnOnce(&mut Vec<Pending>) -> R) -> R {
    thread_local! {
        static STACK: std::cell::RefCell<Vec<Pending>> = const { std::cell::RefCell::new(Vec::new()) };
    }
    STACK.with(|stack| trace(&mut stack.borrow_mut()))
}

/// When a single-ray traversal may stop.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Stop {
    /// Once the nearest hit is certain.
    AtNearest,
    /// At the first hit met (an occlusion query).
    AtFirst,
}

/// How far a single ray looks, in the kernel's `f32`: `None` for a reach of zero or less, or NaN (which
/// would disable every cull), where no hit can count.
fn reach(max_mm: f64) -> Option<f32> {
    (max_mm > 0.0).then_some(max_mm as f32)
}

/// The `f32` ray of an occlusion query along `direction` (any non-zero length), `None` for a zero or
/// non-finite one.
fn occlusion_ray(origin: DVec3, direction: DVec3) -> Option<([f32; 3], [f32; 3])> {
    direction.try_normalize().and_then(|d| ray_of(origin, d))
}

/// A ray in the kernel's `f32`: origin and the given (unit) direction, `None` if either is not finite.
fn ray_of(origin: DVec3, direction: DVec3) -> Option<([f32; 3], [f32; 3])> {
    let (o, d) = (origin.as_vec3().to_array(), direction.as_vec3().to_array());
    o.iter().chain(&d).all(|c| c.is_finite()).then_some((o, d))
}

/// Pushes the children of `node` that were not culled (those not [`CLOSED`]), farthest first so that
/// the nearest is popped first.
#[inline(always)]
fn push_children(stack: &mut Vec<Pending>, node: &CwBvhNode, nearness: [f32; WIDTH]) {
    let mut children = [Pending { first: 0, count: 0, near: 0.0 }; WIDTH];
    let mut found = 0;
    for (child, near) in nearness.into_iter().enumerate() {
        if near == CLOSED {
            continue;
        }
        // Insertion by distance, farthest first.
        let mut at = found;
        while at > 0 && children[at - 1].near < near {
            children[at] = children[at - 1];
            at -= 1;
        }
        children[at] = Pending::child(node, child, near);
        found += 1;
    }
    stack.extend_from_slice(&children[..found]);
}

/// Pushes the children of `node` that were not culled, in slot order.
#[inline(always)]
fn push_open(stack: &mut Vec<Pending>, node: &CwBvhNode, nearness: [f32; WIDTH]) {
    for (child, near) in nearness.into_iter().enumerate() {
        if near != CLOSED {
            stack.push(Pending::child(node, child, near));
        }
    }
}

/// Per child box `[lo, hi]` (given relative to the ray's origin, as [`child_boxes`] gives them): the
/// entry distance of the ray `t·d` (`inv = 1/d`, infinite where `d` is 0) if the child is present and
/// the ray enters it before `limit`, else [`CLOSED`]. The exit distance is widened by a few ulps so that
/// rounding never loses a grazed box. All eight children at once, branch-free, so that it compiles to
/// SIMD. `FINITE` says that every `inv` is finite, so that no distance can be NaN and the test for it
/// can go: about 9 % of a single ray's instructions.
#[inline(always)]
fn slabs<const FINITE: bool>(
    lo: &[[f32; WIDTH]; 3],
    hi: &[[f32; WIDTH]; 3],
    present: [bool; WIDTH],
    inv: [f32; 3],
    limit: f32,
) -> [f32; WIDTH] {
    let (mut near, mut far) = ([0.0f32; WIDTH], [f32::INFINITY; WIDTH]);
    for axis in 0..3 {
        for c in 0..WIDTH {
            let (t0, t1) = (lo[axis][c] * inv[axis], hi[axis][c] * inv[axis]);
            // 0 · ∞ (NaN): the ray runs in the plane of one of the box's faces, which bounds nothing
            // along it.
            let bounds = FINITE || !(t0.is_nan() | t1.is_nan());
            let (enter, exit) = if t0 < t1 { (t0, t1) } else { (t1, t0) };
            near[c] = if bounds & (enter > near[c]) { enter } else { near[c] };
            far[c] = if bounds & (exit < far[c]) { exit } else { far[c] };
        }
    }
    std::array::from_fn(|c| {
        let open = present[c] & (near[c] <= far[c] * (1.0 + 4.0 * f32::EPSILON)) & (near[c] <= limit);
        if open { near[c] } else { CLOSED }
    })
}

/// The box of each child of `node` relative to `origin`, as `(lo, hi)` arrays per axis, and which
/// children exist. Decoded as obvhs stores them (`p + 2^e · q` per axis with byte-quantised `q`); the
/// collapse stored them grown by what the kernel's hits reach past a triangle (`collapse::padded`).
#[inline(always)]
pub(crate) fn child_boxes(
    node: &CwBvhNode,
    origin: [f32; 3],
) -> ([[f32; WIDTH]; 3], [[f32; WIDTH]; 3], [bool; WIDTH]) {
    let p = node.p.to_array();
    let q_lo = [node.child_min_x, node.child_min_y, node.child_min_z];
    let q_hi = [node.child_max_x, node.child_max_y, node.child_max_z];
    let mut lo = [[0.0; WIDTH]; 3];
    let mut hi = [[0.0; WIDTH]; 3];
    for axis in 0..3 {
        let scale = f32::from_bits(u32::from(node.e[axis]) << 23);
        let base = p[axis] - origin[axis];
        for c in 0..WIDTH {
            lo[axis][c] = base + scale * f32::from(q_lo[axis][c]);
            hi[axis][c] = base + scale * f32::from(q_hi[axis][c]);
        }
    }
    (lo, hi, node.child_meta.map(|m| m != 0))
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use crate::kernel::EDGE_MARGIN;

    /// [`slabs`] for one box, in child 3 of a node whose other children are absent; the same by the
    /// shortcut for finite inverses wherever they are.
    fn slab(lo: [f32; 3], hi: [f32; 3], inv: [f32; 3], limit: f32) -> Option<f32> {
        let spread = |corner: [f32; 3]| corner.map(|x| [x; WIDTH]);
        let present = std::array::from_fn(|c| c == 3);
        let entries = slabs::<false>(&spread(lo), &spread(hi), present, inv, limit);
        if inv.iter().all(|c| c.is_finite()) {
            assert_eq!(slabs::<true>(&spread(lo), &spread(hi), present, inv, limit), entries);
        }
        assert!(entries.iter().enumerate().all(|(c, &e)| c == 3 || e == CLOSED));
        (entries[3] != CLOSED).then_some(entries[3])
    }

    #[test]
    fn slab_enters_boxes_in_front_and_skips_others() {
        let (lo, hi) = ([1.0, -1.0, -1.0], [2.0, 1.0, 1.0]);
        let inv = |d: [f32; 3]| d.map(|c| 1.0 / c);
        assert_eq!(slab(lo, hi, inv([1.0, 0.0, 0.0]), f32::INFINITY), Some(1.0));
        assert_eq!(slab(lo, hi, inv([1.0, 0.0, 0.0]), 0.5), None, "beyond the limit");
        assert_eq!(slab(lo, hi, inv([-1.0, 0.0, 0.0]), f32::INFINITY), None, "behind");
        let inside = ([-0.5, -1.0, -1.0], [0.5, 1.0, 1.0]);
        assert_eq!(slab(inside.0, inside.1, inv([0.0, 1.0, 0.0]), f32::INFINITY), Some(0.0));
        // The ray runs in the plane x = 0 of the box's face, from 3 mm below it.
        let face = ([0.0, 3.0, -1.0], [1.0, 4.0, 1.0]);
        assert_eq!(slab(face.0, face.1, inv([0.0, 1.0, 0.0]), f32::INFINITY), Some(3.0));
        assert_eq!(slab(face.0, face.1, inv([-0.0, 1.0, 0.0]), f32::INFINITY), Some(3.0), "from −0");
        let (lo, hi) = ([3.0, 0.0, -1.0], [6.0, 8.0, 1.0]);
        assert_eq!(slab(lo, hi, inv([0.6, 0.8, 0.0]), f32::INFINITY), Some(5.0), "along z = 0");
        assert_eq!(slab(lo, hi, inv([0.6, 0.8, 0.01]), f32::INFINITY), Some(5.0), "every inverse finite");
        assert_eq!(slab(lo, hi, inv([0.6, 0.8, 0.01]), 4.0), None, "beyond the limit, every inverse finite");
        // Parallel to the slab 1 ≤ x ≤ 2, outside it.
        let aside = ([1.0, 3.0, -1.0], [2.0, 4.0, 1.0]);
        assert_eq!(slab(aside.0, aside.1, inv([0.0, 1.0, 0.0]), f32::INFINITY), None, "beside");
    }

    /// A welded, wavy height field `z = f(x, y)` over `n × n` vertices 1 mm apart, its lumen side up.
    fn height_field(n: u32) -> SurfaceMesh {
        let at = |i: u32, j: u32| j * n + i;
        let positions = (0..n * n)
            .map(|k| {
                let (x, y) = ((k % n) as f32, (k / n) as f32);
                [x, y, 0.8 * (x / 3.0).sin() * (y / 4.0).cos()]
            })
            .collect();
        let triangles = (0..n - 1)
            .flat_map(|j| (0..n - 1).map(move |i| (i, j)))
            .flat_map(|(i, j)| {
                [[at(i, j), at(i + 1, j), at(i + 1, j + 1)], [at(i, j), at(i + 1, j + 1), at(i, j + 1)]]
            })
            .collect();
        SurfaceMesh::new(positions, vec![[0.0, 0.0, 1.0]; (n * n) as usize], triangles).unwrap()
    }

    /// A walk that finds a triangle on a pixel's ray gives what the kernel gives for it, never beyond
    /// the pixel's first hit: looking down at a height field, long walks from a triangle under the camera
    /// find each pixel's own triangle nearly everywhere, one step only the start itself (at the few pixels
    /// on it), and a walk asks nothing outside the image or the mesh.
    #[test]
    fn a_walk_finds_a_triangle_on_the_pixel_s_ray_never_beyond_its_first_hit() {
        let mesh = height_field(40);
        let scene = Scene::new(&mesh).unwrap();
        let view =
            crate::View::new(DVec3::new(19.5, 19.5, 30.0), DVec3::NEG_Z, DVec3::Y, 60.0, 48, 48).unwrap();
        let (ids, rays) = (crate::cast(&scene, &view), view.rays());
        // A triangle under the camera, 1 mm² of the 34 × 34 mm² in view.
        let start = 2 * (19 * 39 + 19);
        let (mut found, mut by_one_step) = (0, 0);
        for (y, x) in (0..48).flat_map(|y| (0..48).map(move |x| (y, x))) {
            let first = ids.hit(x, y).unwrap();
            if let Some((t, depth)) = scene.walk_pixel(&rays, x, y, start, 200) {
                assert!(first.depth_mm <= depth, "pixel ({x}, {y}): {t} at {depth}, first hit {first:?}");
                found += usize::from(t == first.triangle);
            }
            if let Some((t, _)) = scene.walk_pixel(&rays, x, y, start, 1) {
                assert_eq!(t, start);
                by_one_step += 1;
            }
            let along = scene.walk_along(rays.origin(), rays.direction(x, y), start, 200);
            assert_eq!(along, scene.walk_pixel(&rays, x, y, start, 200), "pixel ({x}, {y})");
        }
        assert!(found > 48 * 48 * 9 / 10, "{found} of {} pixels", 48 * 48);
        eprintln!("{found} pixels found by long walks, {by_one_step} by one step");
        assert!((1..10).contains(&by_one_step), "{by_one_step}");
        assert_eq!(scene.walk_pixel(&rays, 48, 0, start, 200), None, "outside the image");
        assert_eq!(
            scene.walk_pixel(&rays, 0, 0, mesh.triangle_count() as u32, 200),
            None,
            "no such triangle"
        );
    }

    /// A walk to an occluder answers the occlusion query when it finds one, and the triangle the query
    /// names lies on its segment: segments from a point above a height field down to points on it, each
    /// ending short of its surface by a tenth of a millimetre or reaching past it.
    #[test]
    fn a_walk_to_an_occluder_proves_what_the_occlusion_query_finds() {
        let mesh = height_field(40);
        let scene = Scene::new(&mesh).unwrap();
        let origin = DVec3::new(19.5, 19.5, 30.0);
        let start = 2 * (19 * 39 + 19);
        let (mut proven, mut occluded, mut clear) = (0, 0, 0);
        for (i, j) in (2..38).flat_map(|j| (2..38).map(move |i| (i, j))) {
            let target = DVec3::new(i as f64 + 0.3, j as f64 + 0.6, 0.0);
            let direction = target - origin;
            let surface = scene.first_hit(origin, direction).unwrap().depth_mm as f64;
            for reach in [surface - 0.1, surface + 0.1] {
                let by_query = scene.occluder(origin, direction, reach);
                assert_eq!(by_query.is_some(), scene.occluded(origin, direction, reach));
                if let Some(t) = by_query {
                    let unit = direction.normalize();
                    let along = plane_distance(&mesh, t as usize, origin, unit);
                    assert!(along <= reach + 1e-3, "({i}, {j}): triangle {t} at {along} mm, beyond {reach}");
                    let (at, corners) = (origin + unit * along, mesh.corners(t as usize));
                    let (lo, hi) =
                        corners.iter().fold((corners[0], corners[0]), |(lo, hi), &c| (lo.min(c), hi.max(c)));
                    let margin = DVec3::splat(0.01);
                    assert!(
                        at.cmpge(lo - margin).all() && at.cmple(hi + margin).all(),
                        "({i}, {j}): {t} off the ray"
                    );
                    occluded += 1;
                } else {
                    clear += 1;
                }
                if let Some(t) = scene.walk_to_occluder(origin, direction, reach, start, 200) {
                    assert!(by_query.is_some(), "({i}, {j}): the walk found {t} where the query finds none");
                    proven += 1;
                }
            }
        }
        eprintln!("{occluded} segments occluded, {proven} proven by walks, {clear} clear");
        assert!(proven * 10 > occluded * 9 && clear > 1000, "{proven} of {occluded}, {clear} clear");
        assert_eq!(scene.walk_to_occluder(origin, DVec3::ZERO, 10.0, start, 200), None, "no direction");
        assert_eq!(scene.occluder(origin, DVec3::NEG_Z, 0.0), None, "no reach");
    }

    /// Distance from `origin` along the unit `direction` to the plane of `mesh`'s triangle `t`.
    fn plane_distance(mesh: &SurfaceMesh, t: usize, origin: DVec3, direction: DVec3) -> f64 {
        let normal = mesh.face_area_vector(t);
        normal.dot(mesh.corners(t)[0] - origin) / normal.dot(direction)
    }

    /// The part of `mesh` where `x + 0.6 y < 17.3` (no vertex lies on that line), as a split makes a
    /// half: the triangles wholly inside kept as they are, the others clipped to pieces at new `f32`
    /// corners; and each part triangle's source.
    fn cut_part(mesh: &SurfaceMesh) -> (SurfaceMesh, Vec<u32>) {
        let side = |p: [f32; 3]| f64::from(p[0]) + 0.6 * f64::from(p[1]) - 17.3;
        let mut positions = mesh.positions().to_vec();
        let (mut triangles, mut to_whole) = (Vec::new(), Vec::new());
        for (w, corners) in mesh.triangles().iter().enumerate() {
            let s = corners.map(|v| side(mesh.positions()[v as usize]));
            if s.iter().all(|&x| x < 0.0) {
                triangles.push(*corners);
                to_whole.push(w as u32);
                continue;
            }
            // The triangle clipped to the inside: its corners inside, in order, and where its edges cross.
            let mut polygon = Vec::new();
            for k in 0..3 {
                let (a, b) = (corners[k], corners[(k + 1) % 3]);
                if s[k] < 0.0 {
                    polygon.push(a);
                }
                if (s[k] < 0.0) != (s[(k + 1) % 3] < 0.0) {
                    let f = s[k] / (s[k] - s[(k + 1) % 3]);
                    let [pa, pb] = [a, b].map(|v| DVec3::from(mesh.positions()[v as usize].map(f64::from)));
                    positions.push(pa.lerp(pb, f).as_vec3().to_array());
                    polygon.push(positions.len() as u32 - 1);
                }
            }
            for k in 1..polygon.len().saturating_sub(1) {
                triangles.push([polygon[0], polygon[k], polygon[k + 1]]);
                to_whole.push(w as u32);
            }
        }
        let normals = vec![[0.0, 0.0, 1.0]; positions.len()];
        (SurfaceMesh::new(positions, normals, triangles).unwrap(), to_whole)
    }

    /// A part cast on the whole mesh's tree meets what it meets on a tree of its own: every ray (from
    /// above and below the surface, steep and grazing) the same hit at the same distance, the same
    /// facing, the same triangle but at exact ties, and nothing where the part has no triangle though
    /// the whole mesh has; the same occlusion answers and the same ID buffers; no walks.
    #[test]
    fn a_part_on_the_whole_tree_hits_what_its_own_tree_hits() {
        let mesh = height_field(40);
        let (part, to_whole) = cut_part(&mesh);
        let whole = Scene::new(&mesh).unwrap();
        let own = Scene::new(&part).unwrap();
        let on_whole = SceneBuilder::new().build_part(&whole, &part, &to_whole).unwrap();
        // Preparing the walks of a scene that does not walk leaves it not walking; `own` walks as it
        // would have on its first walk.
        on_whole.prepare_walks();
        own.prepare_walks();
        let pieces = (0..part.triangle_count())
            .filter(|&t| part.corners(t) != mesh.corners(to_whole[t] as usize))
            .count();
        assert!(pieces > 40 && part.triangle_count() > 500, "{pieces} pieces of {}", part.triangle_count());
        let (mut hits, mut ties, mut only_whole) = (0, 0, 0);
        for i in 0..4000 {
            let k = f64::from(i);
            let origin = DVec3::new(20.0 + 18.0 * (k * 0.37).sin(), 20.0 + 18.0 * (k * 0.71).cos(), 6.0);
            let origin = if i % 3 == 0 { origin.with_z(-5.0) } else { origin };
            let target = DVec3::new(20.0 + 19.0 * (k * 0.13).cos(), 20.0 + 19.0 * (k * 0.29).sin(), 0.0);
            let direction = target - origin;
            let (a, b) = (own.first_hit(origin, direction), on_whole.first_hit(origin, direction));
            assert_eq!(a.is_some(), b.is_some(), "ray {i}");
            assert_eq!(own.occluded(origin, direction, 30.0), on_whole.occluded(origin, direction, 30.0));
            if let (Some(a), Some(b)) = (a, b) {
                assert_eq!((a.depth_mm.to_bits(), a.front_facing), (b.depth_mm.to_bits(), b.front_facing));
                hits += 1;
                ties += usize::from(a.triangle != b.triangle);
                let unit = direction.normalize();
                assert_eq!(own.walk_along(origin, unit, a.triangle, 1), Some((a.triangle, a.depth_mm)));
                assert_eq!(
                    on_whole.walk_along(origin, unit, a.triangle, 1),
                    None,
                    "a part's scene does not walk"
                );
            } else if whole.first_hit(origin, direction).is_some() {
                only_whole += 1;
            }
        }
        assert!(hits > 500 && only_whole > 500 && ties < hits / 50, "{hits} hits, {ties} ties, {only_whole}");
        let view = crate::View::looking(
            DVec3::new(6.0, 6.0, 7.0),
            DVec3::new(0.2, 0.1, -1.0),
            DVec3::Y,
            80.0,
            64,
            64,
        )
        .unwrap();
        let (a, b) = (crate::cast(&own, &view), crate::cast(&on_whole, &view));
        assert_eq!(
            a.depth_mm().iter().map(|d| d.to_bits()).collect::<Vec<_>>(),
            b.depth_mm().iter().map(|d| d.to_bits()).collect::<Vec<_>>()
        );
        let differ = a.triangles().iter().zip(b.triangles()).filter(|(x, y)| x != y).count();
        assert!(
            differ < 40 && a.triangles().iter().filter(|&&t| t != crate::NO_HIT).count() > 1000,
            "{differ}"
        );
    }

    /// A part's map must name a whole triangle for each of the part's.
    #[test]
    fn a_part_map_of_another_mesh_is_refused() {
        let mesh = height_field(10);
        let (part, mut to_whole) = cut_part(&mesh);
        let whole = Scene::new(&mesh).unwrap();
        let mut builder = SceneBuilder::new();
        let short = builder.build_part(&whole, &part, &to_whole[1..]).unwrap_err();
        assert_eq!(
            short,
            RenderError::PartMapLength { map: to_whole.len() - 1, triangles: part.triangle_count() }
        );
        to_whole[3] = mesh.triangle_count() as u32;
        let beyond = builder.build_part(&whole, &part, &to_whole).unwrap_err();
        assert!(matches!(beyond, RenderError::PartSource { triangle: 3, .. }), "{beyond}");
    }

    /// A builder that built other scenes before builds the tree a fresh one builds: larger, smaller and
    /// equal meshes in turn, node for node and slot for slot.
    #[test]
    fn a_reused_builder_builds_what_a_fresh_one_builds() {
        let meshes = [height_field(60), height_field(30), height_field(45), height_field(45)];
        let mut builder = SceneBuilder::new();
        for mesh in &meshes {
            let (reused, fresh) = (builder.build(mesh).unwrap(), Scene::new(mesh).unwrap());
            assert!(reused.bvh.nodes == fresh.bvh.nodes, "{} triangles", mesh.triangle_count());
            assert_eq!(reused.mesh_ids, fresh.mesh_ids);
            assert_eq!(format!("{:?}", reused.kernel), format!("{:?}", fresh.kernel));
            assert!(fresh.bvh.nodes.len() > 100);
        }
    }

    #[test]
    fn bvh_slots_are_a_permutation_that_reorders_a_scrambled_mesh() {
        // Ten triangles along x listed in a scrambled order: the BVH sorts them spatially.
        let mut positions = Vec::new();
        for k in 0..10u32 {
            let x = ((7 * k) % 10) as f32;
            positions.extend([[x, 0.0, 0.0], [x + 0.5, 0.0, 0.0], [x, 1.0, 0.0]]);
        }
        let triangles = (0..10u32).map(|k| [3 * k, 3 * k + 1, 3 * k + 2]).collect();
        let normals = vec![[0.0, 0.0, 1.0]; positions.len()];
        let mesh = SurfaceMesh::new(positions, normals, triangles).unwrap();
        let scene = Scene::new(&mesh).unwrap();
        let mut sorted = scene.mesh_ids.clone();
        sorted.sort_unstable();
        assert_eq!(sorted, (0..10).collect::<Vec<u32>>());
        assert_ne!(scene.mesh_ids, sorted, "the remapping is exercised");
    }

    /// Every leaf's box holds its triangles with the kernel's reach past their edges around them.
    #[test]
    fn decoded_child_boxes_hold_their_triangles() {
        let mut positions = Vec::new();
        for k in 0..40u32 {
            let (x, y) = ((k % 8) as f32 * 3.0 - 7.0, (k / 8) as f32 * 2.5 + 1.0);
            positions.extend([[x, y, 4.0], [x + 1.0, y, 4.5], [x, y + 1.0, 5.0]]);
        }
        let triangles = (0..40u32).map(|k| [3 * k, 3 * k + 1, 3 * k + 2]).collect();
        let normals = vec![[0.0, 0.0, 1.0]; positions.len()];
        let mesh = SurfaceMesh::new(positions.clone(), normals, triangles).unwrap();
        let scene = Scene::new(&mesh).unwrap();
        let origin = [0.5, -0.25, 1.0];
        let mut seen = 0;
        for node in &scene.bvh.nodes {
            let (lo, hi, present) = child_boxes(node, origin);
            for c in (0..WIDTH).filter(|&c| present[c] && node.is_leaf(c)) {
                let (first, count) = node.child_primitives(c);
                for slot in first..first + count {
                    let id = scene.mesh_ids[slot as usize] as usize;
                    let corners = &positions[3 * id..3 * id + 3];
                    // The reach of the kernel's hits past the triangle, which the boxes must hold too.
                    let extent = |axis: usize| {
                        let along = corners.iter().map(|v| v[axis]);
                        along.clone().fold(f32::MIN, f32::max) - along.fold(f32::MAX, f32::min)
                    };
                    let reach = 2.0 * EDGE_MARGIN * (0..3).map(extent).sum::<f32>();
                    for v in corners {
                        for axis in 0..3 {
                            let rel = v[axis] - origin[axis];
                            assert!(
                                lo[axis][c] <= rel - reach && rel + reach <= hi[axis][c],
                                "triangle {id} axis {axis}"
                            );
                        }
                    }
                    seen += 1;
                }
            }
        }
        assert_eq!(seen, 40);
    }
}
