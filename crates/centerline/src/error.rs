//! `CenterlineError`: everything that can stop the distance field, the centerline or their exports.

use std::path::PathBuf;

/// Why a distance field or a centerline could not be computed, checked or written.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum CenterlineError {
    /// The lumen's cropped grid does not fit the 32-bit voxel indices the solver uses.
    #[error("lumen mask: cropped grid of {dims:?} voxels (i, j, k) exceeds 2^32 voxels")]
    GridTooLarge {
        /// Cropped grid dimensions, margin included.
        dims: [usize; 3],
    },
    /// A parameter is out of its range.
    #[error("centerline parameter `{name}` = {value} is invalid: {reason}")]
    BadParameter {
        /// Field of [`crate::CenterlineParams`].
        name: &'static str,
        /// The value given.
        value: f64,
        /// What it must be.
        reason: &'static str,
    },
    /// A given endpoint's nearest voxel is not lumen.
    #[error("{which} endpoint ({:.1}, {:.1}, {:.1}) mm does not lie in a lumen voxel", .position_mm[0], .position_mm[1], .position_mm[2])]
    EndpointOutsideLumen {
        /// `"rectum"` or `"caecum"`.
        which: &'static str,
        /// The endpoint as given, mm, LPS.
        position_mm: [f64; 3],
    },
    /// The two endpoints fall in the same voxel: both given ones, or both end-cap centres of a lumen that is a
    /// blob (a single voxel, a sphere) rather than a tube.
    #[error(
        "distance field: both centerline endpoints fall in voxel {voxel:?} of a lumen of {lumen_voxels} \
         voxel(s); a blob rather than a tube, or both given endpoints in one voxel"
    )]
    EndpointsCoincide {
        /// The shared voxel, cropped-grid index `(i, j, k)`.
        voxel: [usize; 3],
        /// Lumen voxels in the field.
        lumen_voxels: u64,
    },
    /// The caecum endpoint cannot be reached from the rectum endpoint through face-connected lumen voxels.
    #[error(
        "the caecum endpoint is not reachable from the rectum endpoint through face-connected lumen voxels \
         ({reached} of {lumen_voxels} lumen voxels reached)"
    )]
    Unreachable {
        /// Voxels the front reached.
        reached: u64,
        /// Lumen voxels in the field.
        lumen_voxels: u64,
    },
    /// Floating-point ties left the back-trace without a downhill neighbour before the source.
    #[error("centerline back-trace stalled at voxel {voxel:?}: no neighbour with an earlier arrival time")]
    BacktraceStalled {
        /// Cropped-grid index `(i, j, k)` where it stopped.
        voxel: [usize; 3],
    },
    /// Points handed to [`crate::Centerline::new`] (or derived from them) break an invariant.
    #[error("invalid centerline: {0}")]
    InvalidCenterline(String),
    /// Values handed to [`crate::DistanceField::from_lumen_values`] do not fit the lumen or are not distances.
    #[error("invalid distance field: {0}")]
    InvalidDistanceField(String),
    /// A truth polyline handed to [`crate::error_vs_truth`] cannot be compared with.
    #[error("invalid truth centerline: {0}")]
    InvalidTruth(String),
    /// Writing an export failed.
    #[error("cannot write {}: {source}", .path.display())]
    Io {
        /// The file being written.
        path: PathBuf,
        /// What the system said.
        #[source]
        source: std::io::Error,
    },
}
