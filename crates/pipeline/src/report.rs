//! `report.json`: what ran on what, and each stage's figures. Its keys are a public interface.

use flyover_volume::{AirComponent, LumenMask, Volume};
use serde::Serialize;

use crate::Source;

/// Components listed in full; the rest are only counted (a noisy scan can have thousands of specks).
const LISTED_COMPONENTS: usize = 50;

/// The whole report.
#[derive(Clone, Debug, Serialize)]
pub struct Report {
    /// What the pipeline ran on.
    pub input: InputReport,
    /// One entry per stage that ran.
    pub stages: StageReports,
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
            Source::File { path, .. } => {
                Self { kind: "nifti", path: Some(path.display().to_string()), ..grid }
            }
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
}

impl SegmentReport {
    pub(crate) fn new(lumen: &LumenMask, seconds: f64) -> Self {
        let s = lumen.stats();
        Self {
            voxels: s.voxels,
            volume_ml: s.volume_ml,
            components: s.components.iter().take(LISTED_COMPONENTS).cloned().collect(),
            components_total: s.components.len(),
            chosen: s.chosen,
            seconds,
        }
    }
}
