//! `report.json`: what ran on what, and each stage's figures. Its keys are a public interface.

use flyover_centerline::Centerline;
use flyover_mesh::{DroppedPieces, Extraction};
use flyover_phantom::GroundTruth;
use flyover_volume::{AirComponent, LumenMask, Volume, VolumeFormat};
use serde::Serialize;

use flyover_coverage::CoverageReport;

use crate::{RenderReport, Source};

/// Ends of the centerline left out of the comparison with the truth, mm of true arc: the automatic
/// endpoints sit at the end caps' centres and the smoothing is one-sided there.
pub(crate) const TRUTH_EXCLUDED_END_MM: f64 = 20.0;

/// Margin around folds and polyps where the radius is not compared with the tube's, mm.
pub(crate) const TRUTH_FEATURE_MARGIN_MM: f64 = 10.0;

/// Components listed in full; the rest are only counted (a noisy scan can have thousands of specks).
const LISTED_COMPONENTS: usize = 50;

/// The whole report.
#[derive(Clone, Debug, Serialize)]
pub struct Report {
    /// What the pipeline ran on.
    pub input: InputReport,
    /// One entry per stage that ran.
    pub stages: StageReports,
    /// What the cache said, for a run in a folder (absent for a run in memory).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub cache: Option<CacheReport>,
}

/// `cache`: what a run in a folder found in its cache besides usable entries.
#[derive(Clone, Debug, Serialize)]
pub struct CacheReport {
    /// Entries recomputed because they were stale or corrupt, and left-over files removed.
    pub notes: Vec<CacheNote>,
}

/// One entry of the cache that was not used, or a left-over file removed.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct CacheNote {
    /// The stage whose entry it is (none for a left-over temporary file).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub stage: Option<&'static str>,
    /// The file.
    pub file: String,
    /// What was wrong, and what was done.
    pub problem: String,
}

/// The input and its grid.
#[derive(Clone, Debug, Serialize)]
pub struct InputReport {
    /// `"phantom"` or `"nifti"`.
    pub kind: &'static str,
    /// The file, for scans.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub path: Option<String>,
    /// The preset, for phantoms.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub preset: Option<String>,
    /// The seed, for phantoms.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub seed: Option<u64>,
    /// Grid dimensions `(i, j, k)`.
    pub dims: [usize; 3],
    /// Voxel spacing, mm.
    pub spacing_mm: [f64; 3],
    /// Position of voxel (0, 0, 0), mm, LPS.
    pub origin_mm: [f64; 3],
    /// Directions of the i, j, k axes (columns), LPS.
    pub direction: [[f64; 3]; 3],
}

impl InputReport {
    pub(crate) fn new(source: &Source) -> Self {
        let grid = Self::grid(source.scan());
        match source {
            Source::Phantom(p) => Self {
                kind: "phantom",
                preset: Some(format!("{:?}", p.params.preset).to_lowercase()),
                seed: Some(p.params.seed),
                ..grid
            },
            Source::File { path, .. } => Self {
                kind: VolumeFormat::of(path).map_or("file", VolumeFormat::name),
                path: Some(path.display().to_string()),
                ..grid
            },
        }
    }

    fn grid(scan: &Volume<i16>) -> Self {
        let g = scan.geometry();
        Self {
            kind: "",
            path: None,
            preset: None,
            seed: None,
            dims: scan.dims(),
            spacing_mm: g.spacing().to_array(),
            origin_mm: g.origin().to_array(),
            direction: g.direction().to_cols_array_2d(),
        }
    }
}

/// Per-stage figures, in pipeline order.
#[derive(Clone, Debug, Serialize)]
pub struct StageReports {
    /// Lumen segmentation.
    pub segment: SegmentReport,
    /// Distance field and centerline.
    pub centerline: CenterlineReport,
    /// Surface extraction.
    pub mesh: MeshReport,
    /// Ring labels.
    pub rings: RingsReport,
    /// The two halves.
    pub split: SplitReport,
    /// Camera paths.
    pub camera: CameraReport,
    /// Still frames and the animation (absent when not rendered).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub render: Option<RenderReport>,
    /// Coverage of every navigation, the paper's Table 1 rows and more (absent when not measured).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub coverage: Option<CoverageStageReport>,
}

/// `stages.coverage`: the coverage crate's figures plus whether they came from the cache.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct CoverageStageReport {
    /// Figures (`seconds` is the time to load them when they came from the cache).
    #[serde(flatten)]
    pub figures: CoverageReport,
    /// Whether the coverage came from the cache.
    pub cached: bool,
}

/// The figures are read as the coverage crate's report wherever one is expected; the wrapper only adds
/// where they came from.
impl std::ops::Deref for CoverageStageReport {
    type Target = CoverageReport;

    fn deref(&self) -> &CoverageReport {
        &self.figures
    }
}

/// `stages.rings`: the rings crate's figures plus the time.
#[derive(Clone, Debug, Serialize)]
pub struct RingsReport {
    /// Figures.
    #[serde(flatten)]
    pub stats: flyover_rings::RingStats,
    /// Wall time, s.
    pub seconds: f64,
    /// Whether the rings came from the cache (`seconds` is then the time to load them).
    pub cached: bool,
}

/// `stages.split` (`half_areas_mm2`, `max_normal_turn_deg`, ...).
#[derive(Clone, Debug, Serialize)]
pub struct SplitReport {
    /// Figures.
    #[serde(flatten)]
    pub stats: flyover_split::SplitStats,
    /// Wall time, s.
    pub seconds: f64,
    /// Whether the halves came from the cache (`seconds` is then the time to load them).
    pub cached: bool,
}

/// `stages.camera`: one entry per navigation (fly-over, fly-through antegrade, retrograde).
#[derive(Clone, Debug, Serialize)]
pub struct CameraReport {
    /// Per navigation.
    pub navigations: Vec<flyover_camera::CameraStats>,
    /// Wall time of all three paths, s.
    pub seconds: f64,
    /// Whether the paths came from the cache (`seconds` is then the time to load them).
    pub cached: bool,
}

/// `stages.segment`.
#[derive(Clone, Debug, Serialize)]
pub struct SegmentReport {
    /// Lumen voxels.
    pub voxels: u64,
    /// Lumen volume, mL.
    pub volume_ml: f64,
    /// The largest air components found (all of them up to 50), largest first.
    pub components: Vec<AirComponent>,
    /// How many air components were found in all.
    pub components_total: usize,
    /// Which of `components` became the lumen.
    pub chosen: usize,
    /// Wall-clock time, s.
    pub seconds: f64,
    /// Whether the mask came from the cache (`seconds` is then the time to load it).
    pub cached: bool,
}

impl SegmentReport {
    pub(crate) fn new(lumen: &LumenMask, seconds: f64, cached: bool) -> Self {
        let s = lumen.stats();
        Self {
            voxels: s.voxels,
            volume_ml: s.volume_ml,
            components: s.components.iter().take(LISTED_COMPONENTS).cloned().collect(),
            components_total: s.components.len(),
            chosen: s.chosen,
            seconds,
            cached,
        }
    }
}

/// `stages.centerline`.
#[derive(Clone, Debug, Serialize)]
pub struct CenterlineReport {
    /// Resampled points.
    pub points: usize,
    /// Length, mm.
    pub length_mm: f64,
    /// Segments of the segment length (1 cm by default).
    pub segments: u32,
    /// Distance from the true centerline (phantoms only; ends excluded, see `excluded_end_mm`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub error_vs_truth_mm: Option<TruthError>,
    /// Distance field time, s (0 when the field came from the cache).
    pub distance_field_seconds: f64,
    /// Distance field and path together, s.
    pub seconds: f64,
    /// Whether the field and the centerline came from the cache (`seconds` is then the time to load them).
    pub cached: bool,
}

/// How far a centerline lies from the true one.
#[derive(Clone, Debug, Serialize)]
pub struct TruthError {
    /// Mean distance, mm.
    pub mean: f64,
    /// Largest distance, mm.
    pub max: f64,
    /// Our length over the true length.
    pub length_ratio: f64,
    /// Mean relative error of D(p) against the true radius, away from folds and polyps.
    pub radius_rel_err_mean: f64,
    /// True arc left out at each end, mm.
    pub excluded_end_mm: f64,
}

impl CenterlineReport {
    pub(crate) fn new(
        centerline: &Centerline,
        truth: Option<&GroundTruth>,
        distance_field_seconds: f64,
        seconds: f64,
        cached: bool,
    ) -> Result<Self, flyover_centerline::CenterlineError> {
        let error_vs_truth_mm = truth.map(|t| compare_with_truth(centerline, t)).transpose()?;
        Ok(Self {
            points: centerline.len(),
            length_mm: centerline.length_mm(),
            segments: centerline.segment_count(),
            error_vs_truth_mm,
            distance_field_seconds,
            seconds,
            cached,
        })
    }
}

fn compare_with_truth(
    centerline: &Centerline,
    truth: &GroundTruth,
) -> Result<TruthError, flyover_centerline::CenterlineError> {
    let points: Vec<_> = truth.centerline.iter().map(|p| p.position_mm).collect();
    let radius: Vec<_> = truth.centerline.iter().map(|p| p.radius_mm).collect();
    let skip = truth.arcs_near_features(TRUTH_FEATURE_MARGIN_MM);
    let e = flyover_centerline::error_vs_truth(centerline, &points, &radius, TRUTH_EXCLUDED_END_MM, &skip)?;
    Ok(TruthError {
        mean: e.mean_mm,
        max: e.max_mm,
        length_ratio: e.length_ratio,
        radius_rel_err_mean: e.radius_rel_err_mean,
        excluded_end_mm: TRUTH_EXCLUDED_END_MM,
    })
}

/// `stages.mesh`.
#[derive(Clone, Debug, Serialize)]
pub struct MeshReport {
    /// Vertices.
    pub vertices: usize,
    /// Triangles.
    pub triangles: usize,
    /// Surface area, mm².
    pub area_mm2: f64,
    /// Volume enclosed, mm³.
    pub enclosed_volume_mm3: f64,
    /// Euler characteristic.
    pub euler: i64,
    /// Edges with one triangle (zero for a closed surface).
    pub boundary_edges: usize,
    /// Connected pieces.
    pub components: usize,
    /// Pieces too small to be colon wall (specks around lone sub-iso wall voxels), left out.
    pub dropped_pieces: DroppedPieces,
    /// Extraction time, s (the figures above are computed afterwards, outside it).
    pub seconds: f64,
    /// Time to work out the figures above and the triangle adjacency they count the edges from (which the
    /// rings, the halves and the unseen patches then share), s: outside `seconds` (marching cubes itself
    /// needs neither).
    pub figures_seconds: f64,
    /// Whether the surface came from the cache (`seconds` is then the time to load it).
    pub cached: bool,
}

impl MeshReport {
    /// The figures, which find the mesh's adjacency on the way (their serial sums beside it): the first
    /// stage to need the adjacency then has it.
    pub(crate) fn new(extraction: &Extraction, seconds: f64, cached: bool) -> Self {
        let (s, figures_seconds) = crate::timed(|| flyover_mesh::stats(&extraction.mesh));
        Self {
            vertices: s.vertices,
            triangles: s.triangles,
            area_mm2: s.area_mm2,
            enclosed_volume_mm3: s.enclosed_volume_mm3,
            euler: s.euler,
            boundary_edges: s.boundary_edges,
            components: s.components,
            dropped_pieces: extraction.dropped,
            seconds,
            figures_seconds,
            cached,
        }
    }
}

/// `report.json`'s text as a value without what differs between runs of the same inputs and parameters:
/// timings (keys ending in `seconds`, and `rays_per_second`), the `cached` flags and the `cache` notes.
/// Two runs computed the same things exactly when their comparable reports are equal, whichever stages
/// came from a cache.
pub fn comparable_report(report_json: &str) -> Result<serde_json::Value, serde_json::Error> {
    fn strip(v: &mut serde_json::Value) {
        if let Some(map) = v.as_object_mut() {
            map.retain(|k, _| !(k.ends_with("seconds") || k == "cached" || k == "rays_per_second"));
            map.values_mut().for_each(strip);
        } else if let Some(list) = v.as_array_mut() {
            list.iter_mut().for_each(strip);
        }
    }
    let mut report: serde_json::Value = serde_json::from_str(report_json)?;
    if let Some(map) = report.as_object_mut() {
        map.remove("cache");
    }
    strip(&mut report);
    Ok(report)
}
