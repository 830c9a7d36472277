//! `PhantomError`: everything that can be wrong with phantom parameters or a ground-truth file.

use flyover_volume::GeometryError;

/// Why a phantom could not be generated, or a ground truth not read.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum PhantomError {
    /// A grid dimension is zero.
    #[error("phantom grid {dims:?} (i, j, k) has an empty dimension")]
    EmptyGrid {
        /// The dimensions asked for.
        dims: [usize; 3],
    },
    /// The grid has more voxels than one volume may hold.
    #[error("phantom grid {dims:?} (i, j, k) has {voxels} voxels, more than the {max} allowed")]
    GridTooLarge {
        /// The dimensions asked for.
        dims: [usize; 3],
        /// Their product.
        voxels: u128,
        /// The limit, 2^31.
        max: u64,
    },
    /// The voxel spacing (or the origin derived from it) is not a valid geometry.
    #[error("phantom grid geometry: {0}")]
    Geometry(#[from] GeometryError),
    /// A scalar parameter is out of its domain (NaN, negative, zero where it must be positive, ...).
    #[error("phantom parameter `{name}` is {value}, but it must be {expected}")]
    BadParameter {
        /// The field, as written in `PhantomParams`.
        name: &'static str,
        /// The value given.
        value: f64,
        /// What it must be, in words.
        expected: &'static str,
    },
    /// A `[min, max]` range parameter is empty, reversed or out of its domain.
    #[error("phantom range `{name}` is [{min}, {max}], but it must be {expected}")]
    BadRange {
        /// The field, as written in `PhantomParams`.
        name: &'static str,
        /// Lower end given.
        min: f64,
        /// Upper end given.
        max: f64,
        /// What it must be, in words.
        expected: &'static str,
    },
    /// The colon, with its wall, would reach outside the body or the grid.
    #[error(
        "phantom colon does not fit: at arc {arc_mm:.1} mm its {what}; enlarge the grid or body, or shrink \
         the jitter"
    )]
    ColonDoesNotFit {
        /// Where along the colon, mm from the rectal end.
        arc_mm: f64,
        /// What it reaches, in words.
        what: String,
    },
    /// The body outline does not leave air between it and the grid's faces.
    #[error(
        "phantom body outline (semi-axes {semi_axes_mm:?} mm) does not fit inside the grid with air around it"
    )]
    BodyDoesNotFit {
        /// Semi-axes of the elliptic body cross-section, mm.
        semi_axes_mm: [f64; 2],
    },
    /// A ground-truth JSON text could not be parsed.
    #[error("ground-truth JSON is not readable: {0}")]
    TruthJson(String),
    /// A ground truth parsed but does not describe a valid colon.
    #[error("ground truth is invalid: {0}")]
    InvalidTruth(String),
}
