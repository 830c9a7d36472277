//! `Pass`: one rendered sequence of a navigation — a scene (the whole surface, or a part such as one half
//! of a fly-over with its map to whole-surface triangles) and the views cast against it — and the
//! per-pass index that ties the part's triangles to the whole surface's samples.

use std::borrow::Cow;
use std::sync::atomic::{AtomicU32, Ordering};

use flyover_mesh::SurfaceMesh;
use flyover_render::{Scene, View};
use glam::DVec3;
use rayon::prelude::*;

use crate::grid::PointGrid;
use crate::samples::Samples;
use crate::{CoverageError, Surface};

/// A sample no triangle of the pass holds.
pub(crate) const NOT_IN_PASS: u32 = u32::MAX;

/// How far outside a part's triangle a sample of its whole-surface triangle may fall and still belong to
/// it, in barycentric units; absorbs the `f32` rounding of the vertices a split adds where it cuts.
const BARYCENTRIC_SLACK: f64 = 1e-4;
/// How far off a part triangle's plane such a sample may lie, mm (a part triangle is coplanar with the
/// triangle it comes from, up to that rounding).
const PLANE_SLACK_MM: f64 = 0.01;

/// One pass of a navigation: the views of one camera sequence and the scene they are cast against.
///
/// A fly-through is one pass over the whole surface; a fly-over is two, one per half, each half's
/// triangles mapped to the whole surface's triangles they come from.
#[derive(Clone, Copy, Debug)]
pub struct Pass<'a> {
    scene: &'a Scene<'a>,
    to_whole: Option<&'a [u32]>,
    views: &'a [View],
}

impl<'a> Pass<'a> {
    /// Views cast against the whole surface itself (the scene's mesh must be the surface's mesh).
    pub fn whole(scene: &'a Scene<'a>, views: &'a [View]) -> Self {
        Self { scene, to_whole: None, views }
    }

    /// Views cast against a part of the surface: `to_whole[t]` is the whole-surface triangle that the
    /// part's triangle `t` is (or is a piece of, where a split cut it) — a fly-over half's source
    /// triangles. A whole-surface sample belongs to the part's first triangle that contains it.
    pub fn part(scene: &'a Scene<'a>, to_whole: &'a [u32], views: &'a [View]) -> Self {
        Self { scene, to_whole: Some(to_whole), views }
    }

    /// The same scene (and map to the whole surface) with other views.
    pub fn with_views(&self, views: &'a [View]) -> Self {
        Self { views, ..*self }
    }

    /// The scene the views are cast against.
    pub fn scene(&self) -> &'a Scene<'a> {
        self.scene
    }

    /// The views, in order.
    pub fn views(&self) -> &'a [View] {
        self.views
    }
}

/// A pass tied to the whole surface: which of the pass's triangles holds each whole-surface sample, the
/// pass triangles' unit normals, and per cluster of the sample grid the cone of its samples' normals.
///
/// The triangles that hold samples are numbered by slots, in the order the sample grid first meets
/// them, and their normals kept in slot order. A scan reads the samples in the grid's order, a
/// cluster of neighbours at a time, so it reads their normals nearly in sequence too; in the mesh's own
/// order (marching cubes' slabs) the neighbours' normals lay megabytes apart, and on the clinical
/// phantom the scans spent a fifth of their time waiting for them.
#[derive(Clone, Debug)]
pub(crate) struct PassIndex {
    /// Per whole-surface sample, in the order of the sample grid (a scan reads them in sequence): the
    /// slot of the pass triangle holding it, or [`NOT_IN_PASS`].
    slot: Vec<u32>,
    /// Per slot, the pass triangle.
    triangle: Vec<u32>,
    /// Per slot, the triangle's unit normal (zero for a degenerate one): kept per triangle rather than
    /// per sample, which for a half is a third of the memory (its triangles, against every sample of
    /// the whole surface).
    unit: Vec<DVec3>,
    /// Per cluster of the surface's sample grid, the normals of its samples in the pass (those of
    /// degenerate triangles, zero, left out); `None` when it has none.
    cones: Vec<Option<NormalCone>>,
}

/// Unit vectors within the half-angle `β` of the unit `axis`, kept as `cos β` and `sin β`.
#[derive(Clone, Copy, Debug)]
pub(crate) struct NormalCone {
    pub(crate) axis: DVec3,
    pub(crate) cos_half: f64,
    pub(crate) sin_half: f64,
}

/// Widening of a cone's `cos β`: far above the rounding of the dot products it comes from.
const CONE_SLACK: f64 = 1e-9;

impl PassIndex {
    /// Checks the pass against the surface and indexes it. `pass` is its position, for error messages.
    /// A pass over the whole surface gets the surface's own index, made once for all of them.
    pub(crate) fn of<'s>(
        surface: &'s Surface<'_>,
        pass: &Pass<'_>,
        index: usize,
    ) -> Result<Cow<'s, Self>, CoverageError> {
        let mesh = pass.scene.mesh();
        let whole = surface.mesh().triangle_count();
        let owner = match pass.to_whole {
            None => {
                // The same mesh, as it nearly always is, needs no comparison of its megabytes of data.
                if !std::ptr::eq(mesh, surface.mesh()) && mesh != surface.mesh() {
                    return Err(CoverageError::NotTheWholeSurface {
                        pass: index,
                        scene_triangles: mesh.triangle_count(),
                        surface_triangles: whole,
                    });
                }
                return Ok(Cow::Borrowed(surface.whole_index()));
            }
            Some(map) => {
                if map.len() != mesh.triangle_count() {
                    return Err(CoverageError::MapLength {
                        pass: index,
                        expected: mesh.triangle_count(),
                        given: map.len(),
                    });
                }
                if let Some((triangle, &id)) = map.iter().enumerate().find(|&(_, &id)| id as usize >= whole) {
                    return Err(CoverageError::MapOutOfRange { pass: index, triangle, id, whole });
                }
                part_owners(surface, mesh, map)
            }
        };
        Ok(Cow::Owned(Self::of_owners(surface.grid(), mesh, &owner)))
    }

    /// The index of the whole surface `mesh`, sampled by `samples` in `grid`, as a pass of its own (see
    /// [`Surface::whole_index`]).
    pub(crate) fn whole(mesh: &SurfaceMesh, samples: &Samples, grid: &PointGrid) -> Self {
        Self::of_owners(grid, mesh, &whole_owners(mesh, samples))
    }

    /// The index of a pass over `mesh` whose triangle `owner[s]` holds sample `s` of `grid`.
    fn of_owners(grid: &PointGrid, mesh: &SurfaceMesh, owner: &[u32]) -> Self {
        // In the grid's order from here on.
        let owner: Vec<u32> = grid.ids().par_iter().map(|&s| owner[s as usize]).collect();
        let (slot, triangle) = slots_in_order(&owner, mesh.triangle_count());
        let unit: Vec<DVec3> =
            triangle.par_iter().map(|&t| mesh.face_area_vector(t as usize).normalize_or_zero()).collect();
        let cones = (0..grid.cluster_count())
            .into_par_iter()
            .map(|k| {
                let cluster = grid.cluster(k);
                let at = cluster.first..cluster.first + cluster.ids.len();
                let of_pass = at.filter(|&g| slot[g] != NOT_IN_PASS).map(|g| unit[slot[g] as usize]);
                NormalCone::around(of_pass.filter(|n| *n != DVec3::ZERO))
            })
            .collect();
        Self { slot, triangle, unit, cones }
    }

    /// The cone of the normals of cluster `k`'s samples in the pass (degenerate triangles' left out), or
    /// `None` when no sample of the cluster is in the pass.
    pub(crate) fn cone(&self, k: usize) -> Option<NormalCone> {
        self.cones[k]
    }

    /// The slot of the pass triangle holding the sample at position `g` of the sample grid's order, or
    /// [`NOT_IN_PASS`].
    pub(crate) fn slot_at(&self, g: usize) -> u32 {
        self.slot[g]
    }

    /// The pass triangle in `slot` (one that [`PassIndex::slot_at`] gives).
    pub(crate) fn triangle_of(&self, slot: u32) -> u32 {
        self.triangle[slot as usize]
    }

    /// Unit normal (into the lumen) of the pass triangle in `slot` (one that [`PassIndex::slot_at`]
    /// gives); zero for a degenerate triangle.
    pub(crate) fn normal_of(&self, slot: u32) -> DVec3 {
        self.unit[slot as usize]
    }
}

/// Slots for the triangles of `owner` (per sample, the triangle holding it, or [`NOT_IN_PASS`]; there are
/// `triangles` of them) in the order `owner` first names them: `owner` in slots (the same [`NOT_IN_PASS`]
/// marks), and the triangle in each slot.
fn slots_in_order(owner: &[u32], triangles: usize) -> (Vec<u32>, Vec<u32>) {
    let mut slot_of = vec![NOT_IN_PASS; triangles];
    let mut triangle = Vec::new();
    let slot = owner
        .iter()
        .map(|&t| {
            if t == NOT_IN_PASS {
                return NOT_IN_PASS;
            }
            let slot = &mut slot_of[t as usize];
            if *slot == NOT_IN_PASS {
                *slot = triangle.len() as u32;
                triangle.push(t);
            }
            *slot
        })
        .collect();
    (slot, triangle)
}

/// Per sample of the whole surface `mesh`, the triangle holding it.
fn whole_owners(mesh: &SurfaceMesh, samples: &Samples) -> Vec<u32> {
    (0..mesh.triangle_count())
        .into_par_iter()
        .flat_map_iter(|t| samples.of_triangle(t).map(move |_| t as u32))
        .collect()
}

/// Per whole-surface sample, the part's first triangle (by index) that contains it, or [`NOT_IN_PASS`];
/// `to_whole[t]` is the whole-surface triangle part triangle `t` comes from.
fn part_owners(surface: &Surface<'_>, part: &SurfaceMesh, to_whole: &[u32]) -> Vec<u32> {
    let (samples, whole) = (surface.samples(), surface.mesh());
    let owner: Vec<AtomicU32> =
        (0..samples.len()).into_par_iter().map(|_| AtomicU32::new(NOT_IN_PASS)).collect();
    // Pieces of one triangle are checked on any thread, in any order: the lowest containing one wins,
    // as NOT_IN_PASS is above every triangle index.
    to_whole.par_iter().enumerate().for_each(|(t, &id)| {
        let corners = part.corners(t);
        let Some(piece) = Piece::of(corners) else { return };
        // Most of a part's triangles are whole-surface triangles the split did not cut: such a piece
        // contains every sample of its triangle, as the test below would find one by one.
        let uncut = corners == whole.corners(id as usize);
        for s in samples.of_triangle(id as usize) {
            if uncut || piece.contains(samples.position(s)) {
                owner[s as usize].fetch_min(t as u32, Ordering::Relaxed);
            }
        }
    });
    owner.into_par_iter().map(AtomicU32::into_inner).collect()
}

impl NormalCone {
    /// A cone holding every one of the unit `normals`: around their mean direction (or any axis, with
    /// the whole sphere, when they cancel); `None` for no normals.
    pub(crate) fn around(normals: impl Iterator<Item = DVec3> + Clone) -> Option<Self> {
        let sum: DVec3 = normals.clone().sum();
        let axis = sum.try_normalize().unwrap_or(DVec3::Z);
        let closest = normals.map(|n| n.dot(axis)).reduce(f64::min)?;
        let cos_half = (closest - CONE_SLACK).max(-1.0);
        Some(Self { axis, cos_half, sin_half: (1.0 - cos_half * cos_half).max(0.0).sqrt() })
    }
}

/// A part triangle `[a, b, c]` made ready for [`Piece::contains`]: its edges from `a` and the terms of
/// the barycentric coordinates in its plane.
struct Piece {
    a: DVec3,
    e1: DVec3,
    e2: DVec3,
    d11: f64,
    d12: f64,
    d22: f64,
    det: f64,
}

impl Piece {
    /// `None` for a degenerate triangle, which contains no point.
    fn of([a, b, c]: [DVec3; 3]) -> Option<Self> {
        let (e1, e2) = (b - a, c - a);
        let (d11, d12, d22) = (e1.dot(e1), e1.dot(e2), e2.dot(e2));
        let det = d11 * d22 - d12 * d12;
        (det > 0.0).then_some(Self { a, e1, e2, d11, d12, d22, det })
    }

    /// Whether `p` (on the plane of the whole-surface triangle the piece comes from) lies in it, by its
    /// barycentric coordinates in the piece's plane.
    fn contains(&self, p: DVec3) -> bool {
        let q = p - self.a;
        let (q1, q2) = (q.dot(self.e1), q.dot(self.e2));
        let u = (self.d22 * q1 - self.d12 * q2) / self.det;
        let v = (self.d11 * q2 - self.d12 * q1) / self.det;
        let off_plane = (q - self.e1 * u - self.e2 * v).length();
        u >= -BARYCENTRIC_SLACK
            && v >= -BARYCENTRIC_SLACK
            && u + v <= 1.0 + BARYCENTRIC_SLACK
            && off_plane <= PLANE_SLACK_MM
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::CoverageParams;
    use crate::testing::with_small_passes;

    /// Owners found with the shortcut for uncut triangles are those the containment test finds for every
    /// sample: for both halves of the small phantom's fly-over, where the split cuts some triangles.
    #[test]
    fn uncut_triangles_own_what_the_containment_test_gives_them() {
        with_small_passes(1000, &CoverageParams::default(), |surface, passes| {
            let samples = surface.samples();
            for pass in &passes[1..] {
                let (part, to_whole) = (pass.scene.mesh(), pass.to_whole.expect("a half is a part"));
                let mut by_test = vec![NOT_IN_PASS; samples.len()];
                for (t, &id) in to_whole.iter().enumerate() {
                    let Some(piece) = Piece::of(part.corners(t)) else { continue };
                    for s in samples.of_triangle(id as usize) {
                        if piece.contains(samples.position(s)) {
                            by_test[s as usize] = by_test[s as usize].min(t as u32);
                        }
                    }
                }
                assert_eq!(part_owners(surface, part, to_whole), by_test);
                let cut = (0..to_whole.len())
                    .filter(|&t| part.corners(t) != surface.mesh().corners(to_whole[t] as usize))
                    .count();
                let owned = by_test.iter().filter(|&&t| t != NOT_IN_PASS).count();
                assert!(cut > 100 && owned * 3 > samples.len(), "{cut} cut triangles, {owned} owned samples");
            }
        });
    }

    #[test]
    fn slots_number_triangles_in_the_order_the_samples_first_name_them() {
        let owner = [7, NOT_IN_PASS, 3, 7, 5, 3, NOT_IN_PASS, 0];
        let (slot, triangle) = slots_in_order(&owner, 8);
        assert_eq!(slot, [0, NOT_IN_PASS, 1, 0, 2, 1, NOT_IN_PASS, 3]);
        assert_eq!(triangle, [7, 3, 5, 0]);
    }

    /// Through its slots, every pass's index names for each sample the triangle that holds it, with that
    /// triangle's normal: on the small phantom's fly-through and both fly-over halves.
    #[test]
    fn an_index_names_each_samples_triangle_and_normal() {
        with_small_passes(1000, &CoverageParams::default(), |surface, passes| {
            let grid = surface.grid();
            for (i, pass) in passes.iter().enumerate() {
                let index = PassIndex::of(surface, pass, i).expect("a valid pass");
                let owner = match pass.to_whole {
                    None => whole_owners(surface.mesh(), surface.samples()),
                    Some(to_whole) => part_owners(surface, pass.scene.mesh(), to_whole),
                };
                let mesh = pass.scene.mesh();
                for (g, &s) in grid.ids().iter().enumerate() {
                    let slot = index.slot_at(g);
                    if owner[s as usize] == NOT_IN_PASS {
                        assert_eq!(slot, NOT_IN_PASS, "pass {i}, sample {s}");
                        continue;
                    }
                    let t = index.triangle_of(slot);
                    assert_eq!(t, owner[s as usize], "pass {i}, sample {s}");
                    assert_eq!(index.normal_of(slot), mesh.face_area_vector(t as usize).normalize_or_zero());
                }
            }
        });
    }

    #[test]
    fn containment_of_points_in_a_piece() {
        let piece = Piece::of([DVec3::ZERO, DVec3::X, DVec3::Y]).expect("not degenerate");
        assert!(piece.contains(DVec3::new(0.2, 0.3, 0.0)));
        assert!(piece.contains(DVec3::new(0.5, 0.5, 0.0)), "on the edge");
        assert!(!piece.contains(DVec3::new(0.6, 0.5, 0.0)));
        assert!(!piece.contains(DVec3::new(0.2, 0.3, 0.05)), "off the plane");
        assert!(Piece::of([DVec3::ZERO, DVec3::X, DVec3::X * 2.0]).is_none(), "degenerate");
    }
}
