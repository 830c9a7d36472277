//! `Coverage`: what one navigation saw of a [`Surface`] — per sample and per triangle — measured by either
//! method ([`measure_coverage`]), combined by [`Coverage::union`], and broken down along the centerline.

use std::sync::OnceLock;

use rayon::prelude::*;
use serde::Serialize;

use crate::camera::Camera;
use crate::idbuffer::{self, Scratch};
use crate::pass::PassIndex;
use crate::patches::{Patch, find_patches};
use crate::rays;
use crate::scan::Seen;
use crate::{CoverageError, Pass, Surface};
use flyover_render::View;

/// How "seen" is decided; both apply the same criterion (see the crate documentation).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Method {
    /// (a) Each view cast into an ID buffer at its own resolution; a sample is seen when the pixel it
    /// projects into shows its surface. The fast one.
    IdBuffer,
    /// (b) One occlusion ray from the camera to every sample the view resolves. The reference.
    Rays,
}

impl Method {
    /// A snake_case name, for summaries.
    pub fn name(self) -> &'static str {
        match self {
            Self::IdBuffer => "id_buffer",
            Self::Rays => "rays",
        }
    }
}

/// What a navigation saw of a surface: for every surface sample whether at least one of its views saw it,
/// per triangle the share of its samples seen, the totals, and the unseen surface as connected patches.
#[derive(Clone, Debug)]
pub struct Coverage<'s> {
    surface: &'s Surface<'s>,
    method: Method,
    views: usize,
    /// One bit per sample, sample `s` in bit `s % 64` of word `s / 64`.
    seen: Vec<u64>,
    /// Seen samples per triangle.
    seen_per_triangle: Vec<u32>,
    seen_area_mm2: f64,
    /// Found the first time they are asked for: most coverages a pipeline run measures (its
    /// cross-check's, each fly-through direction's) never are, and finding them takes a serial 20 ms on
    /// the clinical phantom's fly-through.
    patches: OnceLock<Vec<Patch>>,
}

/// Measures what the views of `passes` (one navigation: a fly-through's single pass, or a fly-over's two
/// halves) see of `surface`, by `method`.
///
/// Views run in parallel; a sample's bit is set by whichever view sees it, so the result does not depend
/// on the order or the thread count.
pub fn measure_coverage<'s>(
    surface: &'s Surface<'s>,
    passes: &[Pass<'_>],
    method: Method,
) -> Result<Coverage<'s>, CoverageError> {
    let views: usize = passes.iter().map(|p| p.views().len()).sum();
    if views == 0 {
        return Err(CoverageError::NoViews { passes: passes.len() });
    }
    let nothing = vec![0u64; surface.sample_count().div_ceil(64)];
    let seen = measure(surface, passes, method, &nothing)?;
    Ok(Coverage::from_bits(surface, method, views, seen))
}

/// The seen bits of what `passes` see by `method`, counting the samples set in `before` as seen from the
/// start (their views skip them): `before` with what the views see of the rest.
fn measure(
    surface: &Surface<'_>,
    passes: &[Pass<'_>],
    method: Method,
    before: &[u64],
) -> Result<Vec<u64>, CoverageError> {
    let indexes = passes
        .iter()
        .enumerate()
        .map(|(i, pass)| PassIndex::of(surface, pass, i))
        .collect::<Result<Vec<_>, _>>()?;
    let params = surface.params();
    let (footprint, tolerance) = (params.max_footprint_mm2, params.occlusion_tolerance_mm);
    let mut seen = before.to_vec();
    for (pass, index) in passes.iter().zip(&indexes) {
        let scene = pass.scene();
        // The threads share what the pass's views have seen (see `Seen`): rayon hands each a run of
        // consecutive views of a round (for the ID buffers, in blocks measured together), so by either
        // method each view skips the samples the views measured before it saw, on any thread, and the
        // grid's clusters they have seen all of. See `rounds` for the order, which decides how much there
        // is to skip.
        let pass_seen = Seen::after(surface, before);
        for mut round in rounds(pass.views()) {
            round.reverse();
            match method {
                Method::IdBuffer => {
                    round.par_chunks(idbuffer::BLOCK_VIEWS).for_each_init(Scratch::new, |scratch, block| {
                        let cameras: Vec<Camera> = block.iter().map(|v| Camera::new(v, footprint)).collect();
                        idbuffer::seen_by_views(
                            scene, index, surface, &cameras, tolerance, scratch, &pass_seen,
                        );
                    })
                }
                Method::Rays => round.par_iter().for_each(|view| {
                    let camera = Camera::new(view, footprint);
                    rays::seen_by_view(scene, index, surface, &camera, tolerance, &pass_seen);
                }),
            }
        }
        seen = or_bits(seen, pass_seen.into_samples());
    }
    Ok(seen)
}

/// Of a pass's views, every this many go in its first round ([`rounds`]). On the clinical phantom (views
/// about 1 mm apart), CPU seconds against every 8th: the fly-over 0.52–0.56 instead of 0.61–0.62, each
/// fly-through direction 0.80–0.86 instead of 0.85–0.87, the cross-check 0.55–0.58 instead of
/// 0.60–0.61. Every 12th to 24th does about as well, every 4th or 64th worse than every 8th, and three
/// rounds (every 32nd, every 8th, the rest) no better.
const FIRST_ROUND_STRIDE: usize = 16;

/// A pass's views in the two rounds they are measured in, each round taken last first: every
/// [`FIRST_ROUND_STRIDE`]-th view, then the others. Both orders serve one end, that a sample be met first
/// by a view likely to see it, so that the views after it skip it instead of finding it hidden, or too
/// oblique, again and again (the bits come out the same in any order). A fly-over camera sees the
/// surface best from overhead: the first round's views, sparse but still overlapping, see most of it so
/// before the views between them look at it from the side. A fly-through camera flying forward looks
/// ahead at surface the views after it come nearer to: last first, a sample is met first from near.
/// On the clinical phantom, against one round in flight order: the fly-over takes about half the time and
/// the antegrade fly-through about 45 % less.
fn rounds(views: &[View]) -> [Vec<&View>; 2] {
    let (first, second): (Vec<_>, Vec<_>) =
        views.iter().enumerate().partition(|&(i, _)| i % FIRST_ROUND_STRIDE == 0);
    [first, second].map(|round| round.into_iter().map(|(_, view)| view).collect())
}

impl<'s> Coverage<'s> {
    fn from_bits(surface: &'s Surface<'s>, method: Method, views: usize, seen: Vec<u64>) -> Self {
        let samples = surface.samples();
        let seen_per_triangle: Vec<u32> = (0..surface.mesh().triangle_count())
            .into_par_iter()
            .map(|t| samples.of_triangle(t).filter(|&s| bit(&seen, s)).count() as u32)
            .collect();
        let fraction = |t: usize| f64::from(seen_per_triangle[t]) / f64::from(samples.count(t));
        // Summed in triangle order: the same bits give the same total on any thread count.
        let seen_area_mm2 =
            (0..seen_per_triangle.len()).map(|t| surface.triangle_area_mm2(t) * fraction(t)).sum();
        Self { surface, method, views, seen, seen_per_triangle, seen_area_mm2, patches: OnceLock::new() }
    }

    /// The surface this is the coverage of.
    pub fn surface(&self) -> &'s Surface<'s> {
        self.surface
    }

    /// The method that measured it.
    pub fn method(&self) -> Method {
        self.method
    }

    /// Views that went into it (of every pass, summed over the coverages of a union).
    pub fn view_count(&self) -> usize {
        self.views
    }

    /// Total surface area, mm².
    pub fn area_mm2(&self) -> f64 {
        self.surface.area_mm2()
    }

    /// Area seen in at least one view, mm².
    pub fn seen_area_mm2(&self) -> f64 {
        self.seen_area_mm2
    }

    /// Coverage: seen area over total area, percent (0 to 100).
    pub fn percent(&self) -> f64 {
        // The seen area is summed in another order than the total, so when everything is seen rounding
        // can put it an ulp above (the property tests of the pipeline found 100.00000000000001).
        (100.0 * self.seen_area_mm2 / self.surface.area_mm2()).min(100.0)
    }

    /// Number of surface samples seen.
    pub fn seen_sample_count(&self) -> usize {
        self.seen.iter().map(|w| w.count_ones() as usize).sum()
    }

    /// Whether surface sample `s` was seen.
    pub(crate) fn sample_seen(&self, s: u32) -> bool {
        bit(&self.seen, s)
    }

    /// The seen samples as bits, sample `s` in bit `s % 64` of word `s / 64`.
    pub(crate) fn seen_bits(&self) -> &[u64] {
        &self.seen
    }

    /// Share of triangle `t`'s area seen, 0 to 1 (the share of its equal-area samples).
    pub fn triangle_seen_fraction(&self, t: usize) -> f64 {
        f64::from(self.seen_per_triangle[t]) / f64::from(self.surface.samples().count(t))
    }

    /// The unseen surface in connected patches, largest first.
    pub fn patches(&self) -> &[Patch] {
        self.patches.get_or_init(|| find_patches(self.surface, |t| self.triangle_seen_fraction(t)))
    }

    /// The patches flagged for review (area ≥ [`crate::CoverageParams::flag_area_mm2`]), largest first.
    pub fn flagged_patches(&self) -> impl Iterator<Item = &Patch> {
        self.patches().iter().filter(|p| p.flagged())
    }

    /// What either navigation saw: a sample is seen when either saw it (e.g. antegrade ∪ retrograde, or a
    /// fly-over's two split orientations). Both must be of the same surface and by the same method.
    pub fn union(&self, other: &Coverage<'s>) -> Result<Coverage<'s>, CoverageError> {
        self.check_compatible(other)?;
        if self.method != other.method {
            return Err(CoverageError::Incompatible("measured by different methods"));
        }
        let seen = self.seen.iter().zip(&other.seen).map(|(a, b)| a | b).collect();
        Ok(Self::from_bits(self.surface, self.method, self.views + other.views, seen))
    }

    /// What this navigation and the views of `passes` (more views of it, or of another navigation of
    /// the same surface) saw, measured by the same method: exactly `self.union(&measure_coverage(..))` of
    /// those passes, but their views skip from the start what this coverage saw, so they cost only
    /// what is left. For coverage built up view by view, or a navigation measured in parts (the
    /// pipeline measures the methods' cross-check on some of the antegrade fly-through's views, then
    /// the others after them). No new views give this coverage again.
    pub fn extended(&self, passes: &[Pass<'_>]) -> Result<Coverage<'s>, CoverageError> {
        let views: usize = passes.iter().map(|p| p.views().len()).sum();
        if views == 0 {
            return Ok(self.clone());
        }
        let seen = measure(self.surface, passes, self.method, &self.seen)?;
        Ok(Self::from_bits(self.surface, self.method, self.views + views, seen))
    }

    /// Fails unless `other` is a coverage of the same surface.
    pub(crate) fn check_compatible(&self, other: &Coverage<'s>) -> Result<(), CoverageError> {
        if std::ptr::eq(self.surface, other.surface) {
            Ok(())
        } else {
            Err(CoverageError::Incompatible("they are coverages of different surfaces"))
        }
    }

    /// Coverage along the centerline: the surface binned by its triangles' arc positions into bins of
    /// `bin_mm` from the centerline's first point (the last bin takes the rest), each with its area and
    /// seen area.
    pub fn along_centerline(&self, bin_mm: f64) -> Result<Vec<ArcBin>, CoverageError> {
        if !(bin_mm.is_finite() && bin_mm > 0.0) {
            return Err(CoverageError::BadParameter {
                name: "bin_mm",
                value: bin_mm,
                reason: "must be finite and > 0",
            });
        }
        let (first, last) = self.surface.arc_range_mm();
        let count = (((last - first) / bin_mm).ceil() as usize).max(1);
        let mut bins: Vec<ArcBin> = (0..count)
            .map(|b| ArcBin {
                start_mm: first + b as f64 * bin_mm,
                end_mm: if b + 1 == count { last } else { first + (b + 1) as f64 * bin_mm },
                area_mm2: 0.0,
                seen_area_mm2: 0.0,
            })
            .collect();
        for t in 0..self.surface.mesh().triangle_count() {
            let b = (((self.surface.triangle_arc_mm(t) - first) / bin_mm) as usize).min(count - 1);
            let area = self.surface.triangle_area_mm2(t);
            bins[b].area_mm2 += area;
            bins[b].seen_area_mm2 += area * self.triangle_seen_fraction(t);
        }
        Ok(bins)
    }
}

/// `a | b`, word by word, in `a`.
fn or_bits(mut a: Vec<u64>, b: Vec<u64>) -> Vec<u64> {
    for (a, b) in a.iter_mut().zip(b) {
        *a |= b;
    }
    a
}

/// Bit `s` of a bitset (of samples, or clusters: `s` in bit `s % 64` of word `s / 64`).
pub(crate) fn bit(bits: &[u64], s: u32) -> bool {
    bits[s as usize / 64] >> (s % 64) & 1 == 1
}

/// A stretch of the centerline and the coverage of the surface whose nearest centerline point lies in it.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct ArcBin {
    start_mm: f64,
    end_mm: f64,
    area_mm2: f64,
    seen_area_mm2: f64,
}

impl ArcBin {
    /// Arc position where the bin starts, mm.
    pub fn start_mm(&self) -> f64 {
        self.start_mm
    }

    /// Arc position where it ends, mm.
    pub fn end_mm(&self) -> f64 {
        self.end_mm
    }

    /// Surface area in the bin, mm².
    pub fn area_mm2(&self) -> f64 {
        self.area_mm2
    }

    /// Of which seen, mm².
    pub fn seen_area_mm2(&self) -> f64 {
        self.seen_area_mm2
    }

    /// Seen share, percent; `None` for a bin without surface.
    pub fn percent(&self) -> Option<f64> {
        // Capped at 100 for the rounding [`Coverage::percent`] explains.
        (self.area_mm2 > 0.0).then(|| (100.0 * self.seen_area_mm2 / self.area_mm2).min(100.0))
    }
}

// --- Rebuilding a bin from its parts (for the pipeline's cache) ---

impl ArcBin {
    /// A bin from its figures, as its getters give them: an arc interval `start_mm <= end_mm`, a
    /// surface area `>= 0` and a seen area between 0 and it, all finite.
    pub fn new(start_mm: f64, end_mm: f64, area_mm2: f64, seen_area_mm2: f64) -> Result<Self, CoverageError> {
        let bad = |name, value, reason| Err(CoverageError::BadParameter { name, value, reason });
        for (name, value) in [
            ("ArcBin start_mm", start_mm),
            ("ArcBin end_mm", end_mm),
            ("ArcBin area_mm2", area_mm2),
            ("ArcBin seen_area_mm2", seen_area_mm2),
        ] {
            if !value.is_finite() {
                return bad(name, value, "must be finite");
            }
        }
        if end_mm < start_mm {
            return bad("ArcBin end_mm", end_mm, "must not lie before start_mm");
        }
        if area_mm2 < 0.0 {
            return bad("ArcBin area_mm2", area_mm2, "must be >= 0");
        }
        if !(0.0..=area_mm2).contains(&seen_area_mm2) {
            return bad("ArcBin seen_area_mm2", seen_area_mm2, "must lie within 0..=area_mm2");
        }
        Ok(Self { start_mm, end_mm, area_mm2, seen_area_mm2 })
    }
}

/// How far two coverages of the same surface (typically the two methods on one navigation) disagree,
/// percentage points.
pub fn agreement_pp<'s>(a: &Coverage<'s>, b: &Coverage<'s>) -> Result<f64, CoverageError> {
    a.check_compatible(b)?;
    Ok((a.percent() - b.percent()).abs())
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use crate::CoverageParams;
    use crate::testing::{each_view, with_small_passes};

    /// What the views measured before another carry over to it (the samples they saw, the clusters they
    /// have seen all of), on whichever thread, changes nothing: by either method, on every 6th view of the
    /// small phantom's passes, the coverage equals the union of each view measured on its own.
    #[test]
    fn a_worker_s_history_decides_nothing() {
        let params = CoverageParams::default();
        with_small_passes(6, &params, |surface, passes| {
            let words = surface.sample_count().div_ceil(64);
            for method in [Method::IdBuffer, Method::Rays] {
                let measured = measure_coverage(surface, passes, method).unwrap();
                let mut alone = vec![0u64; words];
                each_view(surface, passes, &params, |_, pass, index, camera| {
                    let seen = Seen::new(surface);
                    let (scene, tolerance) = (pass.scene(), params.occlusion_tolerance_mm);
                    if method == Method::IdBuffer {
                        let scratch = &mut idbuffer::Scratch::new();
                        idbuffer::seen_by_view(scene, index, surface, camera, tolerance, scratch, &seen);
                    } else {
                        rays::seen_by_view(scene, index, surface, camera, tolerance, &seen);
                    }
                    alone = or_bits(std::mem::take(&mut alone), seen.into_samples());
                });
                assert_eq!(measured.seen_bits(), &alone[..], "{method:?}");
                assert!(measured.seen_sample_count() > 50_000, "{}", measured.seen_sample_count());
            }
        });
    }

    /// A coverage extended by more views is the union of both parts measured apart, and the coverage
    /// of all the views at once: by either method, on every 4th view of the small phantom's passes, the
    /// first quarter of each pass's views measured first and the rest after them.
    #[test]
    fn a_coverage_extended_by_more_views_is_that_of_all_of_them() {
        let params = CoverageParams::default();
        with_small_passes(4, &params, |surface, passes| {
            let parts = |keep: fn(usize, usize) -> bool| -> Vec<Vec<View>> {
                let of_pass = |p: &Pass<'_>| {
                    let n = p.views().len();
                    p.views().iter().enumerate().filter(|&(i, _)| keep(i, n)).map(|(_, v)| *v).collect()
                };
                passes.iter().map(of_pass).collect()
            };
            let (first, rest) = (parts(|i, n| i < n / 4), parts(|i, n| i >= n / 4));
            fn as_passes<'a>(passes: &[Pass<'a>], views: &'a [Vec<View>]) -> Vec<Pass<'a>> {
                passes.iter().zip(views).map(|(p, v)| p.with_views(v)).collect()
            }
            for method in [Method::IdBuffer, Method::Rays] {
                let before = measure_coverage(surface, &as_passes(passes, &first), method).unwrap();
                let extended = before.extended(&as_passes(passes, &rest)).unwrap();
                let all = measure_coverage(surface, passes, method).unwrap();
                let apart = before
                    .union(&measure_coverage(surface, &as_passes(passes, &rest), method).unwrap())
                    .unwrap();
                assert_eq!(extended.seen_bits(), all.seen_bits(), "{method:?}");
                assert_eq!(extended.seen_bits(), apart.seen_bits(), "{method:?}");
                assert_eq!(extended.view_count(), all.view_count());
                eprintln!(
                    "{method:?}: {} samples seen by a quarter of the views, {} by all",
                    before.seen_sample_count(),
                    extended.seen_sample_count()
                );
                assert!(extended.seen_sample_count() > before.seen_sample_count() + 1000, "{method:?}");
                assert_eq!(before.extended(&[]).unwrap().seen_bits(), before.seen_bits());
            }
        });
    }

    #[test]
    fn a_bin_is_rebuilt_from_its_figures_and_bad_figures_are_refused() {
        let bin = ArcBin::new(10.0, 20.0, 5.0, 5.0).unwrap();
        assert_eq!(
            (bin.start_mm(), bin.end_mm(), bin.area_mm2(), bin.seen_area_mm2()),
            (10.0, 20.0, 5.0, 5.0)
        );
        assert_eq!(ArcBin::new(3.0, 3.0, 0.0, 0.0).unwrap().percent(), None);
        for (start, end, area, seen) in [
            (20.0, 10.0, 1.0, 0.5),
            (0.0, 1.0, -1.0, 0.0),
            (0.0, 1.0, 1.0, 1.5),
            (0.0, 1.0, 1.0, -0.1),
            (f64::NAN, 1.0, 1.0, 0.0),
            (0.0, f64::INFINITY, 1.0, 0.0),
        ] {
            let err = ArcBin::new(start, end, area, seen).unwrap_err();
            assert!(matches!(err, CoverageError::BadParameter { .. }), "{err}");
        }
    }
}
