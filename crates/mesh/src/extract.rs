//! The stage function: scan + lumen mask + parameters → `SurfaceMesh`, and its parameters and errors.

use flyover_volume::{LumenMask, Volume};

use crate::SurfaceMesh;
use crate::field::Field;
use crate::march::{Overflow, RawMesh, march};
use crate::smooth::taubin;

/// The most triangles a mesh may have whatever `max_triangles` says: keeps vertex ids within `u32`.
pub const HARD_TRIANGLE_LIMIT: usize = 1 << 29;

/// Parameters of [`extract_surface`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MeshParams {
    /// The iso level, HU: the surface separates the lumen's air below it from the wall above it.
    pub iso_hu: f64,
    /// Taubin λ/μ smoothing iterations (0: none).
    pub smoothing_iterations: u32,
    /// Give up with [`MeshError::TooManyTriangles`] beyond this many triangles (capped at
    /// [`HARD_TRIANGLE_LIMIT`]).
    pub max_triangles: usize,
}

impl Default for MeshParams {
    fn default() -> Self {
        // -500 HU: halfway between air (-1000) and soft tissue (~0), where partial-volume voxels put the wall.
        Self { iso_hu: -500.0, smoothing_iterations: 0, max_triangles: 20_000_000 }
    }
}

/// Why a surface could not be made, or mesh data is invalid.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum MeshError {
    /// Scan and lumen mask have different dimensions.
    #[error("lumen mask has {mask:?} voxels but the scan has {scan:?} (i, j, k): not the same grid")]
    GridMismatch {
        /// Scan dimensions.
        scan: [usize; 3],
        /// Mask dimensions.
        mask: [usize; 3],
    },
    /// Scan and lumen mask are placed differently in space.
    #[error("lumen mask geometry {mask} differs from the scan geometry {scan}: not the same grid")]
    GeometryMismatch {
        /// The scan's geometry, in words.
        scan: String,
        /// The mask's geometry, in words.
        mask: String,
    },
    /// The iso level is NaN or infinite.
    #[error("iso level must be a finite HU value, got {0}")]
    IsoNotFinite(f64),
    /// Nothing in the lumen and its shell is below the iso level, or everything is.
    #[error(
        "no surface at {iso_hu} HU: {inside_voxels} of the lumen's voxels and its shell are below it, \
         so no grid edge crosses it; check the iso level against the scan's air and tissue values"
    )]
    NoSurface {
        /// The iso level in force.
        iso_hu: f64,
        /// Voxels of the lumen and its shell below iso.
        inside_voxels: usize,
    },
    /// The surface has more triangles than allowed.
    #[error("surface exceeds the limit of {limit} triangles; raise max_triangles or check the mask")]
    TooManyTriangles {
        /// The limit in force.
        limit: usize,
    },
    /// Mesh data with no triangle.
    #[error("mesh has no triangle")]
    EmptyMesh,
    /// Mesh data with a normal count unlike the position count.
    #[error("mesh has {positions} positions but {normals} normals")]
    AttributeMismatch {
        /// Positions given.
        positions: usize,
        /// Normals given.
        normals: usize,
    },
    /// A vertex position is NaN or infinite.
    #[error("mesh vertex {vertex} has a non-finite position")]
    NonFinitePosition {
        /// The vertex.
        vertex: usize,
    },
    /// A vertex normal is not a finite unit vector.
    #[error("mesh vertex {vertex} has a normal that is not a finite unit vector")]
    BadNormal {
        /// The vertex.
        vertex: usize,
    },
    /// A triangle names a vertex that does not exist.
    #[error("mesh triangle {triangle} uses vertex {index}, but there are only {vertices} vertices")]
    IndexOutOfRange {
        /// The triangle.
        triangle: usize,
        /// The index it holds.
        index: u32,
        /// Vertex count.
        vertices: usize,
    },
    /// A triangle uses one vertex twice.
    #[error("mesh triangle {triangle} uses the same vertex twice")]
    RepeatedVertex {
        /// The triangle.
        triangle: usize,
    },
}

/// The lumen's inner surface: marching cubes of the scan at `params.iso_hu`, restricted to the lumen and
/// its one-voxel shell, with vertices in mm (LPS) and normals and winding facing into the lumen.
///
/// The mesh is closed and manifold wherever the lumen stays off the scan's border. Output is identical on
/// any number of threads.
pub fn extract_surface(
    scan: &Volume<i16>,
    lumen: &LumenMask,
    params: &MeshParams,
) -> Result<SurfaceMesh, MeshError> {
    check_grids(scan, lumen)?;
    if !params.iso_hu.is_finite() {
        return Err(MeshError::IsoNotFinite(params.iso_hu));
    }
    let limit = params.max_triangles.min(HARD_TRIANGLE_LIMIT);
    let field = Field::new(scan, lumen.mask(), &lumen.stats().bbox, params.iso_hu);
    let RawMesh { mut positions, normals, triangles } =
        march(&field, scan.geometry(), limit).map_err(|Overflow| MeshError::TooManyTriangles { limit })?;
    if triangles.is_empty() {
        return Err(MeshError::NoSurface { iso_hu: params.iso_hu, inside_voxels: field.inside_count() });
    }
    taubin(&mut positions, &triangles, params.smoothing_iterations);
    SurfaceMesh::new(positions, normals, triangles)
}

fn check_grids(scan: &Volume<i16>, lumen: &LumenMask) -> Result<(), MeshError> {
    let mask = lumen.mask();
    if mask.dims() != scan.dims() {
        return Err(MeshError::GridMismatch { scan: scan.dims(), mask: mask.dims() });
    }
    if mask.geometry() != scan.geometry() {
        return Err(MeshError::GeometryMismatch {
            scan: format!("{:?}", scan.geometry()),
            mask: format!("{:?}", mask.geometry()),
        });
    }
    Ok(())
}
