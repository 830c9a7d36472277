//! `CoverageError`: why coverage could not be measured, combined or reported.

/// Why a surface could not be prepared, a navigation's coverage measured, or coverages combined.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum CoverageError {
    /// A parameter is out of its range.
    #[error("coverage parameter `{name}` = {value} is invalid: {reason}")]
    BadParameter {
        /// Field of [`crate::CoverageParams`] (or the argument) at fault.
        name: &'static str,
        /// The value given.
        value: f64,
        /// What it must be.
        reason: &'static str,
    },
    /// Sampling the surface would need more samples than the index type holds.
    #[error(
        "surface of {triangles} triangles and {area_mm2:.0} mm² needs {samples} samples at this sample area, \
         more than the limit of {limit}"
    )]
    TooManySamples {
        /// Triangles of the mesh.
        triangles: usize,
        /// Its area, mm².
        area_mm2: f64,
        /// Samples it would need.
        samples: u64,
        /// The most allowed.
        limit: u64,
    },
    /// A centerline of more points than a `u32` can number.
    #[error("centerline of {points} points: arc positions number them in 32 bits")]
    CenterlineTooLong {
        /// Its points.
        points: usize,
    },
    /// A navigation without a single view.
    #[error("navigation has {passes} pass(es) and no view: nothing can be seen")]
    NoViews {
        /// Passes given.
        passes: usize,
    },
    /// A pass that renders the whole surface casts against a different mesh.
    #[error(
        "pass {pass} is said to render the whole surface, but its scene's mesh ({scene_triangles} triangles) \
         is not the surface's mesh ({surface_triangles} triangles)"
    )]
    NotTheWholeSurface {
        /// Index of the pass.
        pass: usize,
        /// Triangles of the scene's mesh.
        scene_triangles: usize,
        /// Triangles of the surface's mesh.
        surface_triangles: usize,
    },
    /// A part's triangle map does not have one entry per triangle of the part.
    #[error(
        "pass {pass}: the map to whole-surface triangles has {given} entries for a part of {expected} triangles"
    )]
    MapLength {
        /// Index of the pass.
        pass: usize,
        /// Triangles of the part.
        expected: usize,
        /// Entries given.
        given: usize,
    },
    /// A part's triangle maps to a triangle the whole surface does not have.
    #[error(
        "pass {pass}: part triangle {triangle} maps to whole-surface triangle {id}, but the surface has {whole}"
    )]
    MapOutOfRange {
        /// Index of the pass.
        pass: usize,
        /// The part's triangle.
        triangle: usize,
        /// The id it maps to.
        id: u32,
        /// Triangles of the whole surface.
        whole: usize,
    },
    /// Centerline points given for a surface's triangles ([`crate::Surface::with_triangle_points`]) that
    /// are not one per triangle.
    #[error("{given} centerline points given for the {triangles} triangles of the surface, not one each")]
    TrianglePointsLength {
        /// Points given.
        given: usize,
        /// Triangles of the surface.
        triangles: usize,
    },
    /// A triangle's given centerline point is not a point of the centerline.
    #[error("triangle {triangle} is given centerline point {point}, but the centerline has {points} points")]
    TrianglePointOutOfRange {
        /// The triangle.
        triangle: usize,
        /// The point given for it.
        point: u32,
        /// Points of the centerline.
        points: usize,
    },
    /// Two coverages of different surfaces, or measured by different methods, cannot be combined.
    #[error("cannot combine coverages: {0}")]
    Incompatible(&'static str),
    /// A polyp given with a non-finite centre or a radius that is not finite and positive.
    #[error("polyp {id}: centre {center_mm:?} mm and radius {radius_mm} mm must be finite, the radius > 0")]
    BadPolyp {
        /// The polyp's id.
        id: u32,
        /// Its centre as given, mm.
        center_mm: [f64; 3],
        /// Its radius as given, mm.
        radius_mm: f64,
    },
}
