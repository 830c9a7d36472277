//! `RenderError`: why a scene could not be built or a view could not be shaded.

/// Why a scene could not be built, or an ID buffer could not be made or shaded.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum RenderError {
    /// Every triangle of the mesh has zero area: there is nothing a ray could hit.
    #[error("mesh of {triangles} triangles has no triangle of non-zero area: nothing to render")]
    DegenerateMesh {
        /// Triangles in the mesh.
        triangles: usize,
    },
    /// A part's map to the whole mesh that does not have one entry per triangle of the part.
    #[error("the map of a part of {triangles} triangles to the whole mesh has {map} entries")]
    PartMapLength {
        /// Entries in the map.
        map: usize,
        /// Triangles in the part.
        triangles: usize,
    },
    /// A part's triangle mapped to a triangle the whole mesh does not have.
    #[error(
        "triangle {triangle} of the part maps to triangle {whole_triangle}, but the whole mesh has {whole_triangles}"
    )]
    PartSource {
        /// The part's triangle.
        triangle: usize,
        /// The whole-mesh triangle it names.
        whole_triangle: u32,
        /// Triangles in the whole mesh.
        whole_triangles: usize,
    },
    /// Per-pixel data whose length is not the pixel count.
    #[error("ID buffer {field} holds {given} values for a {width} x {height} image")]
    BufferLength {
        /// Which array.
        field: &'static str,
        /// Image width.
        width: u32,
        /// Image height.
        height: u32,
        /// Values given.
        given: usize,
    },
    /// A pixel whose id, depth and facing disagree (a miss with a depth, or a hit without one).
    #[error("ID buffer pixel {pixel}: a miss needs infinite depth and no facing, a hit a finite depth > 0")]
    InconsistentPixel {
        /// Row-major pixel index.
        pixel: usize,
    },
    /// An ID buffer shaded with a view of another size.
    #[error("ID buffer is {buffer:?} pixels but the view is {view:?}: not this view's buffer")]
    ViewMismatch {
        /// View size (width, height).
        view: (u32, u32),
        /// Buffer size (width, height).
        buffer: (u32, u32),
    },
    /// An ID buffer naming a triangle the mesh does not have.
    #[error(
        "ID buffer pixel {pixel} names triangle {triangle}, but the mesh has {triangles}: another mesh's"
    )]
    TriangleOutOfRange {
        /// Row-major pixel index.
        pixel: usize,
        /// The id found.
        triangle: u32,
        /// Triangles in the mesh.
        triangles: usize,
    },
    /// Per-triangle colours that do not match the mesh.
    #[error("{given} per-triangle colours given for a mesh of {expected} triangles")]
    ColorCount {
        /// Triangles in the mesh.
        expected: usize,
        /// Colours given.
        given: usize,
    },
    /// A shading parameter out of range.
    #[error("shade parameter {name} = {value} is out of range (see ShadeParams)")]
    ShadeParam {
        /// The field.
        name: &'static str,
        /// Its value.
        value: f64,
    },
    /// RGB bytes that are not three per pixel of the image's size.
    #[error("an RGB image of {width} x {height} pixels needs 3 bytes a pixel, {given} bytes given")]
    ImageLength {
        /// Image width.
        width: u32,
        /// Image height.
        height: u32,
        /// Bytes given.
        given: usize,
    },
}
