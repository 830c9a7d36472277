//! Method (a), by ID buffers: a sample that meets the criterion's analytic parts is seen when the pixel it
//! projects into, in its view's ID buffer at the view's own resolution, shows its surface; the buffer is
//! cast only where, and only as deep as, that can decide something.

use flyover_render::{IdBuffer, NO_HIT, Scene, View, cast_pixel, cast_wanted};
use glam::DVec3;
use multiversion::multiversion;

use crate::Surface;
use crate::camera::{Camera, Pixel};
use crate::pass::PassIndex;
use crate::scan::{self, Resolved, Seen, Unseen};

/// Per-worker scratch, reused from block to block of views: each view's candidates and pixel limits, and
/// one ID buffer the views are cast into in turn.
pub(crate) struct Scratch {
    views: Vec<ViewScratch>,
    ids: IdBuffer,
}

/// One view's part of [`Scratch`]: its candidate samples, and how far along its ray each pixel must be
/// cast.
struct ViewScratch {
    candidates: Vec<Candidate>,
    /// Per pixel (row-major), mm along its ray; 0 for a pixel no candidate projects into. All zeros
    /// between blocks: a view sets the candidates' pixels and clears them after its cast, instead of
    /// clearing all 16 k of them before.
    limits: Vec<f32>,
}

/// A sample a view resolves that no known occluder proves hidden: its pixel must be cast.
struct Candidate {
    resolved: Resolved,
    sight: Sight,
    /// The views after this one in its block that may resolve the sample (bit `j` for the `j`-th view
    /// after it): they take the sample up only if this view does not see it.
    later: u32,
}

impl Scratch {
    pub(crate) fn new() -> Self {
        Self { views: Vec::new(), ids: IdBuffer::misses(0, 0) }
    }

    /// Room for the views of `cameras`, with no candidates and every limit 0.
    fn prepare(&mut self, cameras: &[Camera]) {
        if self.views.len() < cameras.len() {
            self.views
                .resize_with(cameras.len(), || ViewScratch { candidates: Vec::new(), limits: Vec::new() });
        }
        for (view, camera) in self.views.iter_mut().zip(cameras) {
            view.candidates.clear();
            view.limits.resize(camera.view().pixel_count(), 0.0);
        }
    }
}

/// The views of a block ([`seen_by_views`]), at most [`scan::MAX_CAMERAS`]. Counted by callgrind on the
/// clinical phantom (whole run, one thread, its cache model's first-level data misses): one view at a
/// time 58.76 G instructions and 319 M misses, blocks of 4 57.93 G and 279 M, of 8 57.45 G and 274 M, of
/// 16 57.36 G and 274 M.
pub(crate) const BLOCK_VIEWS: usize = 8;

/// Marks in `seen` (what the pass's views have seen) the samples `camera`'s view sees by its ID buffer:
/// [`seen_by_views`] for one view.
#[cfg(test)]
pub(crate) fn seen_by_view(
    scene: &Scene<'_>,
    index: &PassIndex,
    surface: &Surface<'_>,
    camera: &Camera,
    tolerance_mm: f64,
    scratch: &mut Scratch,
    seen: &Seen,
) -> usize {
    seen_by_views(scene, index, surface, std::slice::from_ref(camera), tolerance_mm, scratch, seen)
}

/// Marks in `seen` (what the pass's views have seen) the samples the views of `cameras` see by their ID
/// buffers, as if each view were measured in turn: those that pass [`Camera::resolve`] and whose pixel
/// [`shows`] them. Returns how many candidates were proven hidden by known occluders.
///
/// Each buffer is cast only at the pixels such samples project into, and only as far along each ray as
/// [`decisive_mm`] says can matter for them ([`cast_wanted`]: bit for bit what [`flyover_render::cast`]
/// gives there, when it is that near); a pixel that meets nothing so near is cast in full
/// ([`cast_pixel`]). So every decision is the one the full buffer gives: no other pixel, and no farther
/// hit, can change one. A view down the colon has most of its pixels on surface the views measured
/// before it already saw, so this casts a few of its rays. Samples already set are not looked at again:
/// a thread runs its blocks one after the other, and each sees mostly what the one before saw.
///
/// One scan finds the block's candidates ([`scan::for_each_unseen`]), sample after sample: a sample is
/// followed through the block's views in order, past those it is proven hidden in, to the first that
/// must cast its pixel; only if that view does not see it do the views after take it up, when their
/// turn comes. So a sample meets the views as it would one view at a time, while its data, and the
/// occluders that prove it hidden view after view, are read once for the block instead of once a view.
///
/// Compiled for AVX2 too, picked at the first call when the CPU has it (as render's traversals are):
/// the scan's `f64` projections and box tests, inlined into it, then run in the wider registers, with
/// the same IEEE operations in the same order (what the clones gain: `docs/performance.md`).
#[multiversion(targets("x86_64+avx2"))]
pub(crate) fn seen_by_views(
    scene: &Scene<'_>,
    index: &PassIndex,
    surface: &Surface<'_>,
    cameras: &[Camera],
    tolerance_mm: f64,
    scratch: &mut Scratch,
    seen: &Seen,
) -> usize {
    scratch.prepare(cameras);
    let Scratch { views, ids } = scratch;
    let views = &mut views[..cameras.len()];
    let block = Block { scene, index, tolerance_mm, seen };
    let mut proven_hidden = 0;
    scan::for_each_unseen(index, surface, cameras, seen, |u, may| {
        proven_hidden += block.follow(cameras, views, u, may);
    });
    for j in 0..cameras.len() {
        let (camera, (done, after)) = (&cameras[j], views.split_at_mut(j + 1));
        let ViewScratch { candidates, limits } = &mut done[j];
        if candidates.is_empty() {
            // Nothing to decide (a view of surface seen all over): no ray to cast.
            continue;
        }
        let view = camera.view();
        cast_wanted(scene, view, limits, ids);
        for &Candidate { resolved: r, sight, later } in candidates.iter() {
            let (px, i) = (r.pixel, pixel_index(view, r.pixel));
            // Back to all zeros for the next block, at the few pixels that were asked: the cast is done.
            limits[i] = 0.0;
            let shown = match ids.triangles()[i] {
                NO_HIT => cast_pixel(scene, view, px.0, px.1).map(|h| (h.triangle, h.depth_mm)),
                hit => Some((hit, ids.depth_mm()[i])),
            };
            let (p, normal) = (r.position(surface), r.normal(index));
            if shows(shown, camera, r.triangle, p, normal, &sight, tolerance_mm) {
                seen.mark(r.sample);
                continue;
            }
            if let Some((triangle, depth)) = shown
                && in_front_mm(camera, &sight, depth, p, normal) > tolerance_mm
            {
                seen.set_occluder(&r, triangle);
            }
            if later != 0 && !seen.has(r.sample) {
                proven_hidden += block.follow(&cameras[j + 1..], after, r.unseen(surface), later);
            }
        }
    }
    proven_hidden
}

/// What the views of a block share while their candidates are found.
struct Block<'a> {
    scene: &'a Scene<'a>,
    index: &'a PassIndex,
    tolerance_mm: f64,
    seen: &'a Seen,
}

impl Block<'_> {
    /// Follows the sample `u` through the views of `cameras` named in `may` (bit `j` for `cameras[j]`,
    /// whose scratch is `views[j]`), in order: past each view that does not resolve it, or that proves
    /// it hidden by its known occluder ([`proven_hidden`]), to the first that must cast its pixel, which
    /// takes it as a candidate and sets its pixel's limit. Returns how many views proved it hidden.
    ///
    /// Inlined, so that it is compiled for the CPU [`seen_by_views`] picked.
    #[inline(always)]
    fn follow(&self, cameras: &[Camera], views: &mut [ViewScratch], u: Unseen, may: u32) -> usize {
        let (p, normal) = (u.position, self.index.normal_of(u.slot));
        let mut hidden = 0;
        for j in scan::each_bit(may) {
            let camera = &cameras[j];
            let Some(r) = u.resolve(self.index, camera) else { continue };
            let sight = Sight::of(camera, r.pixel, p, normal);
            if proven_hidden(self.scene, camera, self.seen, &r, (p, normal), &sight, self.tolerance_mm) {
                hidden += 1;
                continue;
            }
            let ViewScratch { candidates, limits } = &mut views[j];
            let reach = decisive_mm(camera, p, &sight, self.tolerance_mm) as f32;
            let limit = &mut limits[pixel_index(camera.view(), r.pixel)];
            *limit = limit.max(reach);
            // The views after `j` that may resolve it, renumbered from the one after `j`.
            let later = may >> j >> 1;
            candidates.push(Candidate { resolved: r, sight, later });
            break;
        }
        hidden
    }
}

/// Most triangles a walk from a sample's last known occluder steps on ([`Scene::walk_pixel`]). On the
/// clinical phantom's fly-through, where four in five of a view's candidates are hidden (mostly behind
/// haustral folds), 8 steps prove about 93 % of those that have an occluder hidden; 1 step (the occluder
/// itself) 28 %, 4 steps 84 %, 16 steps 95 %.
pub(crate) const WALK_STEPS: u32 = 8;

/// How far beyond the tolerance in front of a sample's plane a hit must stand to prove the sample hidden:
/// far above the rounding of the hit point (depths in `f32`, about 1e-5 mm at 100 mm).
const PROOF_MARGIN_MM: f64 = 1e-3;

/// Whether the occluder known for the sample `r` (its triangle's unit normal `normal`, its `sight`), or a
/// triangle a short walk from it, proves that the pixel `r` projects into does not show it; keeps the
/// occluder found for the next view.
///
/// The proof: the pixel's ray meets the plane of `r`'s triangle from the front, so along the ray the
/// height above that plane falls. A triangle the ray meets at a height above the tolerance (and the
/// margin) therefore has the ray's first hit, which lies no farther ([`Scene::walk_pixel`]), at least as
/// high: not within the tolerance of the plane, and not on `r`'s own triangle, which lies in it. So
/// [`shows`] is false on the full buffer too, and the sample needs no ray.
fn proven_hidden(
    scene: &Scene<'_>,
    camera: &Camera,
    seen: &Seen,
    r: &Resolved,
    (p, normal): (DVec3, DVec3),
    sight: &Sight,
    tolerance_mm: f64,
) -> bool {
    let (Some(known), Some(_)) = (seen.occluder(r), sight.on_plane) else {
        return false;
    };
    // The pixel's ray, as `Sight` already has its direction: what `walk_pixel` would walk along.
    let Some((found, depth)) = scene.walk_along(camera.rays().origin(), sight.ray, known, WALK_STEPS) else {
        return false;
    };
    let hidden = in_front_mm(camera, sight, depth, p, normal) > tolerance_mm + PROOF_MARGIN_MM;
    if hidden && found != known {
        seen.set_occluder(r, found);
    }
    hidden
}

/// How far in front of the plane through `p` with unit normal `normal` the point `depth` mm along
/// `sight`'s ray stands, mm.
fn in_front_mm(camera: &Camera, sight: &Sight, depth: f32, p: DVec3, normal: DVec3) -> f64 {
    normal.dot(camera.position() + sight.ray * f64::from(depth) - p)
}

/// Row-major index of pixel `(x, y)` of `view`.
fn pixel_index(view: &View, (x, y): Pixel) -> usize {
    y as usize * view.width() as usize + x as usize
}

/// How far along its pixel's ray (`sight`) a hit can decide whether the pixel [`shows`] the point `p`: a
/// hit farther than the point's distance plus twice the distance from it to where the ray meets its
/// plane, plus the tolerance, is too far from `p` to show it, and cannot be on `p`'s own triangle, which
/// the ray meets on that plane. A relative 1e-4 and 1 µm cover rounding.
fn decisive_mm(camera: &Camera, p: DVec3, sight: &Sight, tolerance_mm: f64) -> f64 {
    let off_plane = sight.on_plane.map_or(0.0, |on_plane| on_plane.distance(p));
    (camera.position().distance(p) + 2.0 * off_plane + tolerance_mm) * (1.0 + 1e-4) + 1e-3
}

/// A point's line of sight through the pixel it projects into: the pixel's unit ray, and where that
/// meets the point's plane when it meets it from the front (`None` when it runs along the plane or meets
/// it from behind). Worked out once per candidate, for [`decisive_mm`] and [`shows`].
#[derive(Clone, Copy, Debug)]
struct Sight {
    ray: DVec3,
    on_plane: Option<DVec3>,
}

impl Sight {
    /// The line of sight to the point `p` (unit normal `normal`) through pixel `px`.
    fn of(camera: &Camera, px: Pixel, p: DVec3, normal: DVec3) -> Self {
        let (origin, ray) = (camera.position(), camera.pixel_ray(px));
        let towards = normal.dot(ray);
        Self { ray, on_plane: (towards < 0.0).then(|| origin + ray * (normal.dot(p - origin) / towards)) }
    }
}

/// Whether a pixel showing `shown` (the triangle and depth its ray hits first, `None` for nothing) shows
/// the point `p` of triangle `t` (unit normal `normal`) it is the `sight` of: it shows `t` itself; or
/// nothing at all (`p` is on the mesh's outline); or the surface around `p` with nothing standing in
/// front — a hit no more than `tolerance_mm` in front of `t`'s plane, and about as far from `p` as the
/// pixel's ray meets that plane (twice as far, plus the tolerance, for the surface's curvature). The
/// distance test rejects a pixel whose ray slips past an occluder's edge and lands on some far surface —
/// even one in `t`'s plane — while `p`'s own line of sight is blocked.
fn shows(
    shown: Option<(u32, f32)>,
    camera: &Camera,
    t: u32,
    p: DVec3,
    normal: DVec3,
    sight: &Sight,
    tolerance_mm: f64,
) -> bool {
    let Some((triangle, depth)) = shown else {
        return true;
    };
    if triangle == t {
        return true;
    }
    // A ray meeting the plane from behind (at grazing incidence) cannot vouch for the point.
    let Some(on_plane) = sight.on_plane else {
        return false;
    };
    let hit = camera.position() + sight.ray * f64::from(depth);
    normal.dot(hit - p) <= tolerance_mm && hit.distance(p) <= 2.0 * on_plane.distance(p) + tolerance_mm
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use flyover_render::cast;

    use super::*;
    use crate::testing::{each_view, with_small_passes};
    use crate::{CoverageParams, Pass};

    /// Casting only the candidates' pixels, each only as deep as [`decisive_mm`], decides nothing: on
    /// every 6th view of the small phantom's fly-through (whole surface) and fly-over (each half), every
    /// view sees exactly the samples that its full ID buffer ([`cast`]) shows — while the limits do cut
    /// rays short that the full cast takes to a hit, and most pixels are not cast at all.
    #[test]
    fn casting_candidates_pixels_to_their_limits_decides_as_the_full_buffer() {
        let params = CoverageParams::default();
        with_small_passes(6, &params, |surface, passes| check_casting(surface, passes, &params));
    }

    fn check_casting(surface: &Surface<'_>, passes: &[Pass<'_>], params: &CoverageParams) {
        let tolerance = params.occlusion_tolerance_mm;
        let (mut seen_total, mut cut_short, mut cast_pixels, mut pixels) = (0, 0, 0, 0);
        let mut scratch = Scratch::new();
        each_view(surface, passes, params, |i, pass, index, camera| {
            let (scene, view) = (pass.scene(), camera.view());
            let limited = Seen::new(surface);
            seen_by_view(scene, index, surface, camera, tolerance, &mut scratch, &limited);
            let limited = limited.into_samples();
            let full = cast(scene, view);
            assert_eq!(
                limited,
                by_full_buffer(surface, index, camera, &full, tolerance),
                "pass {i}, view {view:?}"
            );
            seen_total += limited.iter().map(|w| w.count_ones()).sum::<u32>();
            assert!(
                scratch.views[0].limits.iter().all(|&l| l == 0.0),
                "the limits are cleared after each view"
            );
            // What the limits left out: asked pixels (the candidates') whose hit lies beyond their limit.
            let mut asked: Vec<usize> =
                scratch.views[0].candidates.iter().map(|c| pixel_index(view, c.resolved.pixel)).collect();
            asked.sort_unstable();
            asked.dedup();
            for p in asked {
                cast_pixels += 1;
                cut_short +=
                    usize::from(scratch.ids.triangles()[p] == NO_HIT && full.triangles()[p] != NO_HIT);
            }
            pixels += view.pixel_count();
        });
        eprintln!("{seen_total} samples seen; {cast_pixels} of {pixels} pixels cast, {cut_short} cut short");
        assert!(seen_total > 10_000 && cut_short > 100, "{seen_total} seen, {cut_short} cut short");
        assert!(cast_pixels * 2 < pixels, "{cast_pixels} of {pixels} pixels cast");
    }

    /// The samples `camera` resolves that its full ID buffer `full` shows, as bits.
    fn by_full_buffer(
        surface: &Surface<'_>,
        index: &PassIndex,
        camera: &Camera,
        full: &IdBuffer,
        tolerance: f64,
    ) -> Vec<u64> {
        let by_full = Seen::new(surface);
        scan::for_each_resolved(index, surface, camera, &by_full, |r| {
            let shown = full.hit(r.pixel.0, r.pixel.1).map(|h| (h.triangle, h.depth_mm));
            let (p, normal) = (r.position(surface), r.normal(index));
            let sight = Sight::of(camera, r.pixel, p, normal);
            if shows(shown, camera, r.triangle, p, normal, &sight, tolerance) {
                by_full.mark(r.sample);
            }
        });
        by_full.into_samples()
    }

    /// Occluders known from the views before decide nothing: on every 2nd view of the small phantom's
    /// passes, each pass's views measured in order on one `Seen` (as a worker measures its run of
    /// views), every view newly sees exactly the samples, of those not seen before it, that its full ID
    /// buffer shows — while the known occluders spare many candidates their rays.
    #[test]
    fn occluders_known_from_earlier_views_decide_nothing() {
        let params = CoverageParams::default();
        let tolerance = params.occlusion_tolerance_mm;
        with_small_passes(2, &params, |surface, passes| {
            let mut scratch = Scratch::new();
            let (mut proven, mut pass_seen) = (0, None::<(usize, Seen)>);
            each_view(surface, passes, &params, |i, pass, index, camera| {
                if pass_seen.as_ref().is_none_or(|(p, _)| *p != i) {
                    pass_seen = Some((i, Seen::new(surface)));
                }
                let seen = pass_seen.as_ref().map(|(_, seen)| seen).unwrap();
                let before = seen.samples_now();
                proven += seen_by_view(pass.scene(), index, surface, camera, tolerance, &mut scratch, seen);
                let newly: Vec<u64> = seen.samples_now().iter().zip(&before).map(|(a, b)| a & !b).collect();
                let full =
                    by_full_buffer(surface, index, camera, &cast(pass.scene(), camera.view()), tolerance);
                let expected: Vec<u64> = full.iter().zip(&before).map(|(a, b)| a & !b).collect();
                assert_eq!(newly, expected, "pass {i}, view {:?}", camera.view());
            });
            eprintln!("{proven} candidates proven hidden by known occluders");
            assert!(proven > 100_000, "{proven}");
        });
    }

    /// A block of views decides as its views do one at a time: on the small phantom's passes (every 2nd
    /// view, in blocks of [`BLOCK_VIEWS`] consecutive ones, each on a fresh `Seen`), a block sees exactly
    /// the union of what each of its views sees alone. Many of those samples are seen only by a view after
    /// the first that resolves them, which the block reaches only by following a sample on.
    #[test]
    fn a_block_of_views_decides_as_its_views_one_at_a_time() {
        let params = CoverageParams::default();
        let tolerance = params.occlusion_tolerance_mm;
        with_small_passes(2, &params, |surface, passes| {
            let (mut scratch, mut blocks, mut seen_later) = (Scratch::new(), 0, 0);
            for (i, pass) in passes.iter().enumerate() {
                let index = PassIndex::of(surface, pass, i).unwrap();
                let cameras: Vec<Camera> =
                    pass.views().iter().map(|v| Camera::new(v, params.max_footprint_mm2)).collect();
                for block in cameras.chunks(BLOCK_VIEWS) {
                    let together = Seen::new(surface);
                    seen_by_views(pass.scene(), &index, surface, block, tolerance, &mut scratch, &together);
                    let alone: Vec<Vec<u64>> = block
                        .iter()
                        .map(|camera| {
                            let seen = Seen::new(surface);
                            seen_by_view(
                                pass.scene(),
                                &index,
                                surface,
                                camera,
                                tolerance,
                                &mut scratch,
                                &seen,
                            );
                            seen.into_samples()
                        })
                        .collect();
                    let union = alone.iter().fold(vec![0; alone[0].len()], |u, a| or(&u, a));
                    assert_eq!(together.into_samples(), union, "pass {i}, block {blocks}");
                    seen_later += seen_after_first_resolved(surface, &index, block, &alone);
                    blocks += 1;
                }
            }
            eprintln!("{blocks} blocks; {seen_later} samples seen only after the first view resolving them");
            assert!(seen_later > 1_000, "{seen_later}");
        });
    }

    fn or(a: &[u64], b: &[u64]) -> Vec<u64> {
        a.iter().zip(b).map(|(a, b)| a | b).collect()
    }

    /// How many samples some view of `block` sees (`alone[j]`: what `block[j]` sees by itself) that the
    /// first of its views to resolve them does not.
    fn seen_after_first_resolved(
        surface: &Surface<'_>,
        index: &PassIndex,
        block: &[Camera],
        alone: &[Vec<u64>],
    ) -> usize {
        let first = Seen::new(surface);
        let mut count = 0;
        for (j, camera) in block.iter().enumerate() {
            scan::for_each_resolved(index, surface, camera, &first, |r| {
                let later = alone[j + 1..].iter().any(|a| crate::coverage::bit(a, r.sample));
                count += usize::from(!crate::coverage::bit(&alone[j], r.sample) && later);
                first.mark(r.sample);
            });
        }
        count
    }
}
