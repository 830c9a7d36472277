//! The coverage stage as the pipeline runs it: every navigation of the paper's Table 1 cast into ID
//! buffers and measured on one prepared surface, the fly-over repeated with the split turned by 90°, the
//! two methods checked against each other, and what the outputs need kept (colours, arc profiles). The
//! scenes (BVHs) of the whole surface and the halves are built once for both stages and timed in
//! `stages.render.bvh_seconds`; those of the 90° halves are made from the whole surface's, and timed, here.

use std::sync::OnceLock;
use std::time::Instant;

use flyover_camera::{CameraPath, FlyOverParams, View as Shows};
use flyover_centerline::Centerline;
use flyover_coverage::{
    ArcBin, Coverage, CoverageParams, CoverageReport, Directions, Method, Pass, PolypSpec, ReportInputs,
    Surface, agreement_pp, coverage_colors, coverage_report, measure_coverage,
};
use flyover_mesh::SurfaceMesh;
use flyover_phantom::GroundTruth;
use flyover_render::{Scene, SceneBuilder, View, views_of};
use flyover_rings::Rings;
use flyover_split::{Halves, SplitParams};
use rayon::prelude::*;
use serde::Serialize;

use crate::{PipelineError, Scenes};

/// Parameters of the coverage stage.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CoverageStageParams {
    /// What counts as seen, and the sampling.
    pub coverage: CoverageParams,
    /// Side of the square ID buffers coverage is measured on, pixels (the field of view is the cameras').
    /// With 90° views, 128 pixels resolve 1 mm² per pixel up to 64 mm ahead.
    pub view_side: u32,
    /// The methods are compared on the antegrade fly-through, every this many of its views (the occlusion
    /// ray method is the slow reference).
    pub agreement_stride: usize,
    /// Width of the bins of coverage along the centerline, mm.
    pub arc_bin_mm: f64,
}

impl Default for CoverageStageParams {
    fn default() -> Self {
        Self { coverage: CoverageParams::default(), view_side: 128, agreement_stride: 10, arc_bin_mm: 10.0 }
    }
}

/// The navigations an [`ArcProfile`] can be of, in the order the stage gives them.
pub(crate) const PROFILE_NAVIGATIONS: [&str; 5] =
    ["flyover", "flyover_0_90", "flythrough_antegrade", "flythrough_retrograde", "flythrough_both"];

/// Coverage along the centerline for one navigation, for plots.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ArcProfile {
    /// `flyover`, `flyover_0_90` (both split orientations together), `flythrough_antegrade`,
    /// `flythrough_retrograde` or `flythrough_both`.
    pub navigation: &'static str,
    /// The bins, rectum first.
    pub bins: Vec<ArcBin>,
}

/// What the coverage stage leaves for the report and the outputs (the coverages themselves borrow the
/// surface, so only what is needed afterwards is kept).
#[derive(Clone, Debug)]
pub struct CoverageOutcome {
    /// `stages.coverage`.
    pub report: CoverageReport,
    /// Per-triangle colours of the whole surface: the fly-over's unseen patches (`coverage.glb`).
    pub flyover_colors: Vec<[u8; 4]>,
    /// The same for the fly-through in both directions (`coverage_flythrough.glb`).
    pub flythrough_colors: Vec<[u8; 4]>,
    /// Coverage along the centerline per navigation.
    pub profiles: Vec<ArcProfile>,
    /// The golden-file summaries of the fly-over and of the two-way fly-through.
    pub summaries: [String; 2],
    /// Of `report.seconds`, what the two methods' cross-check took: its occlusion rays, which measure no
    /// Table 1 row (its ID-buffer side is the antegrade fly-through's first views); 0 when the outcome
    /// came from the cache.
    pub cross_check_seconds: f64,
}

impl CoverageOutcome {
    /// Of the stage's time, what measuring the Table 1 rows took: all of it but the methods' cross-check.
    pub fn table1_rows_seconds(&self) -> f64 {
        self.report.seconds - self.cross_check_seconds
    }
}

/// What the stage reads from the earlier ones.
pub(crate) struct CoverageInputs<'a> {
    pub(crate) scenes: &'a Scenes<'a>,
    pub(crate) mesh: &'a SurfaceMesh,
    pub(crate) centerline: &'a Centerline,
    pub(crate) rings: &'a Rings,
    pub(crate) halves: &'a Halves,
    pub(crate) fly_over: &'a CameraPath,
    pub(crate) fly_through: &'a [CameraPath; 2],
    pub(crate) split: &'a SplitParams,
    pub(crate) fly_over_params: &'a FlyOverParams,
    pub(crate) truth: Option<&'a GroundTruth>,
}

/// Measures every navigation. The fly-over's retrograde flight has the same cameras as its antegrade one,
/// visited in reverse, so its coverage is the same measurement; the 90° repeat splits and places cameras
/// anew, and is measured only as what both split orientations see together (the report's
/// `flyover_union_0_90` and the `flyover_0_90` profile).
pub(crate) fn measure(
    inputs: &CoverageInputs<'_>,
    params: &CoverageStageParams,
) -> Result<CoverageOutcome, PipelineError> {
    let started = Instant::now();
    let side = params.view_side;
    let whole = &inputs.scenes.whole;
    let through_views =
        [&inputs.fly_through[0], &inputs.fly_through[1]].map(|path| views_of(path.frames(), side, side));
    let [ante_views, retro_views] = through_views;
    let (ante_views, retro_views) = (ante_views?, retro_views?);
    // The methods' cross-check compares them on some of the antegrade views. The ID-buffer side of it
    // is measured first, as the antegrade fly-through's first views; the others extend it.
    let (checked_views, other_views) = every_nth(&ante_views, params.agreement_stride);
    // The 90° repeat's split, cameras and scenes are made beside the surface and every navigation that
    // needs neither of them, on one core while the surface and the navigations take the other, and both
    // once the scenes are made. All navigations at once: each one's views run in parallel, but its last
    // views would leave a core idle if they ran in turn.
    let (turned_halves, surface) = (OnceLock::new(), OnceLock::new());
    let (turned, measured) = rayon::join(
        || turned(inputs, &turned_halves),
        || {
            // The rings have each triangle's centerline point already: the surface takes its arc from it.
            let points = inputs.rings.points();
            let prepared =
                Surface::with_triangle_points(inputs.mesh, inputs.centerline, points, &params.coverage)?;
            let surface = surface.get_or_init(|| prepared);
            let through =
                |views: &[View]| measure_coverage(surface, &[Pass::whole(whole, views)], Method::IdBuffer);
            let antegrade = || {
                let checked = through(&checked_views)?;
                let all = checked.extended(&[Pass::whole(whole, &other_views)])?;
                Ok::<_, flyover_coverage::CoverageError>((checked, all))
            };
            let ((antegrade, retrograde), flyover) = rayon::join(
                || rayon::join(antegrade, || through(&retro_views)),
                || fly_over(inputs, surface, side),
            );
            Ok::<_, PipelineError>((surface, antegrade?, retrograde?, flyover?))
        },
    );
    let (turned, (surface, (checked, antegrade), retrograde, flyover)) = (turned?, measured?);
    // The repeat on top of the fly-over, once both are there: its views run in parallel.
    let flyover_union = turned_on_top(&flyover, &turned, side)?;
    let cross_check = Instant::now();
    let by_rays = measure_coverage(surface, &[Pass::whole(whole, &checked_views)], Method::Rays)?;
    let methods_agree_pp = agreement_pp(&checked, &by_rays)?;
    let cross_check_seconds = cross_check.elapsed().as_secs_f64();
    let polyps: Vec<PolypSpec> = inputs.truth.map_or_else(Vec::new, |t| {
        t.polyps
            .iter()
            .map(|p| PolypSpec { id: p.id, center_mm: p.center_mm, radius_mm: p.radius_mm })
            .collect()
    });
    let both_through = antegrade.union(&retrograde)?;
    // What is left is serial within each coverage (its patches, profile, colours): the coverages side by
    // side, 0.03 s on one core for the clinical phantom.
    let profile = |(navigation, c): (&'static str, &Coverage<'_>)| {
        Ok(ArcProfile { navigation, bins: c.along_centerline(params.arc_bin_mm)? })
    };
    let coloured = |c: &Coverage<'_>| (coverage_colors(c), flyover_coverage::summary(c));
    let ((profiles, report), ((flyover_colors, flyover_summary), (flythrough_colors, flythrough_summary))) =
        rayon::join(
            || {
                rayon::join(
                    || {
                        PROFILE_NAVIGATIONS
                            .into_par_iter()
                            .zip([&flyover, &flyover_union, &antegrade, &retrograde, &both_through])
                            .map(profile)
                            .collect::<Result<Vec<_>, PipelineError>>()
                    },
                    || {
                        coverage_report(&ReportInputs {
                            // The fly-over's retrograde flight is its antegrade one (see above): both
                            // directions are it too.
                            flyover: Directions { antegrade: &flyover, retrograde: &flyover, both: &flyover },
                            flyover_union_0_90: &flyover_union,
                            flythrough: Directions {
                                antegrade: &antegrade,
                                retrograde: &retrograde,
                                both: &both_through,
                            },
                            // What is left for the reader after both split orientations.
                            patches_of: &flyover_union,
                            polyps: &polyps,
                            methods_agree_pp,
                            seconds: started.elapsed().as_secs_f64(),
                        })
                    },
                )
            },
            || rayon::join(|| coloured(&flyover), || coloured(&both_through)),
        );
    Ok(CoverageOutcome {
        report: report?,
        flyover_colors,
        flythrough_colors,
        profiles: profiles?,
        summaries: [flyover_summary, flythrough_summary],
        cross_check_seconds,
    })
}

/// The fly-over at the pipeline's split.
fn fly_over<'s>(
    inputs: &CoverageInputs<'_>,
    surface: &'s Surface<'s>,
    side: u32,
) -> Result<Coverage<'s>, PipelineError> {
    let passes = FlyOverPasses::new(inputs.halves, &inputs.scenes.halves, inputs.fly_over, side)?;
    Ok(measure_coverage(surface, &passes.passes(), Method::IdBuffer)?)
}

/// What the fly-over and its repeat with the split `turned` by 90° saw together. The repeat is measured
/// on top of the first fly-over, so its views skip what that one saw (some 99 % of the surface) and cost
/// only the rest; the union is exactly that of the two measured apart.
fn turned_on_top<'s>(
    flyover: &Coverage<'s>,
    turned: &Turned<'_>,
    side: u32,
) -> Result<Coverage<'s>, PipelineError> {
    let turned_passes = FlyOverPasses::new(turned.halves, &turned.scenes, &turned.cameras, side)?;
    Ok(flyover.extended(&turned_passes.passes())?)
}

/// The fly-over again with the split turned by 90°: its halves, its cameras and the halves' scenes.
struct Turned<'h> {
    halves: &'h Halves,
    cameras: CameraPath,
    scenes: [Scene<'h>; 2],
}

/// Splits the surface with the split turned by 90° (into `halves`, which keeps the halves for the scenes
/// to cast against), places the fly-over's cameras on them and makes their scenes on the whole surface's
/// tree ([`SceneBuilder::build_part`]): the repeat casts only the few pixels where the first fly-over left
/// something unseen (some 12 k of them on the clinical phantom), too few to pay for trees of their own.
/// On the clinical phantom both scenes took 0.136–0.150 s instead of 0.278–0.300 s for two builds.
fn turned<'h>(
    inputs: &CoverageInputs<'_>,
    halves: &'h OnceLock<Halves>,
) -> Result<Turned<'h>, PipelineError> {
    let split = SplitParams { angle_deg: inputs.split.angle_deg + 90.0, ..*inputs.split };
    let split = flyover_split::split(inputs.mesh, inputs.centerline, inputs.rings, &split)?;
    let halves = halves.get_or_init(|| split);
    let cameras = flyover_camera::fly_over(inputs.centerline, halves, inputs.rings, inputs.fly_over_params)?;
    let (mut builder, [h1, h2]) = (SceneBuilder::new(), halves.halves());
    let whole = &inputs.scenes.whole;
    let scenes = [
        builder.build_part(whole, h1.mesh(), h1.source_triangles())?,
        builder.build_part(whole, h2.mesh(), h2.source_triangles())?,
    ];
    Ok(Turned { halves, cameras, scenes })
}

/// A fly-over's views, each half's to be cast against that half only.
struct FlyOverPasses<'a> {
    halves: &'a Halves,
    scenes: &'a [Scene<'a>; 2],
    views: [Vec<View>; 2],
}

impl<'a> FlyOverPasses<'a> {
    fn new(
        halves: &'a Halves,
        scenes: &'a [Scene<'a>; 2],
        path: &CameraPath,
        side: u32,
    ) -> Result<Self, PipelineError> {
        let views_of_half = |half: u8| {
            views_of(path.frames().iter().filter(|f| f.view == Shows::FlyOver { half }), side, side)
        };
        Ok(Self { halves, scenes, views: [views_of_half(1)?, views_of_half(2)?] })
    }

    fn passes(&self) -> [Pass<'_>; 2] {
        let [h1, h2] = self.halves.halves();
        [
            Pass::part(&self.scenes[0], h1.source_triangles(), &self.views[0]),
            Pass::part(&self.scenes[1], h2.source_triangles(), &self.views[1]),
        ]
    }
}

/// Every `stride`-th of `views` (the first among them), and the others.
fn every_nth(views: &[View], stride: usize) -> (Vec<View>, Vec<View>) {
    let (nth, others): (Vec<_>, Vec<_>) = views.iter().enumerate().partition(|(i, _)| i % stride.max(1) == 0);
    let only = |part: Vec<(usize, &View)>| part.into_iter().map(|(_, view)| *view).collect();
    (only(nth), only(others))
}
