//! The stage function: scan + lumen mask + parameters → `SurfaceMesh`, and its parameters and errors.

use flyover_volume::{LumenMask, Volume};

use rayon::prelude::*;
use serde::Serialize;

use crate::field::Field;
use crate::march::{Overflow, RawMesh, march};
use crate::smooth::taubin;
use crate::topology::vertex_pieces;
use crate::{Pieces, SurfaceMesh};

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
    /// Pieces of surface smaller than this are dropped, mm² (0: keep all). The lumen is one connected
    /// region, so its wall is one closed surface; a separate small piece is the surface around a lone
    /// partial-volume voxel of the wall that reads below iso, not colon wall a camera could look at.
    pub min_piece_area_mm2: f64,
}

impl Default for MeshParams {
    fn default() -> Self {
        // -500 HU: halfway between air (-1000) and soft tissue (~0), where partial-volume voxels put the wall.
        // 25 mm²: a ball of 2.8 mm diameter, far above a lone voxel's speck (1–4 mm² on 0.7–1.5 mm grids)
        // and below any polyp worth reporting (≥ 6 mm), which is in any case joined to the wall.
        Self { iso_hu: -500.0, smoothing_iterations: 0, max_triangles: 20_000_000, min_piece_area_mm2: 25.0 }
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
    /// The smallest piece kept is NaN, infinite or negative.
    #[error("min_piece_area_mm2 must be finite and ≥ 0, got {0}")]
    BadMinPieceArea(f64),
    /// Every piece of surface is below the smallest area kept.
    #[error(
        "the whole surface ({area_mm2:.1} mm² in {pieces} piece(s)) is below min_piece_area_mm2 = {min_mm2}: \
         the lumen is a speck; check the seed and the threshold"
    )]
    OnlySpecks {
        /// Area of the whole surface, mm².
        area_mm2: f64,
        /// Its pieces.
        pieces: usize,
        /// The smallest piece kept, mm².
        min_mm2: f64,
    },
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

/// A surface as [`extract`] made it, and what it left out.
#[derive(Clone, Debug, PartialEq)]
pub struct Extraction {
    /// The lumen's surface.
    pub mesh: SurfaceMesh,
    /// The pieces dropped for being smaller than [`MeshParams::min_piece_area_mm2`].
    pub dropped: DroppedPieces,
}

/// Small pieces of surface left out of a mesh, in total.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct DroppedPieces {
    /// How many.
    pub pieces: usize,
    /// Their triangles.
    pub triangles: usize,
    /// Their area, mm².
    pub area_mm2: f64,
}

/// The lumen's inner surface: marching cubes of the scan at `params.iso_hu`, restricted to the lumen and
/// its one-voxel shell, with vertices in mm (LPS) and normals and winding facing into the lumen; pieces
/// smaller than [`MeshParams::min_piece_area_mm2`] are dropped ([`extract`] says which).
///
/// The mesh is closed and manifold wherever the lumen stays off the scan's border. Its
/// [`SurfaceMesh::adjacency`] is left for its first user to find (in the pipeline, the rings stage).
/// Output is identical on any number of threads.
pub fn extract_surface(
    scan: &Volume<i16>,
    lumen: &LumenMask,
    params: &MeshParams,
) -> Result<SurfaceMesh, MeshError> {
    extract(scan, lumen, params).map(|e| e.mesh)
}

/// [`extract_surface`], also saying what small pieces were dropped.
pub fn extract(scan: &Volume<i16>, lumen: &LumenMask, params: &MeshParams) -> Result<Extraction, MeshError> {
    check_grids(scan, lumen)?;
    if !params.iso_hu.is_finite() {
        return Err(MeshError::IsoNotFinite(params.iso_hu));
    }
    if !(params.min_piece_area_mm2.is_finite() && params.min_piece_area_mm2 >= 0.0) {
        return Err(MeshError::BadMinPieceArea(params.min_piece_area_mm2));
    }
    let limit = params.max_triangles.min(HARD_TRIANGLE_LIMIT);
    let field = Field::new(scan, lumen.mask(), &lumen.stats().bbox, params.iso_hu);
    let RawMesh { mut positions, normals, triangles } =
        march(&field, scan.geometry(), limit).map_err(|Overflow| MeshError::TooManyTriangles { limit })?;
    if triangles.is_empty() {
        return Err(MeshError::NoSurface { iso_hu: params.iso_hu, inside_voxels: field.inside_count() });
    }
    taubin(&mut positions, &triangles, params.smoothing_iterations);
    let mesh = SurfaceMesh::new(positions, normals, triangles)?;
    drop_small_pieces(mesh, params.min_piece_area_mm2)
}

/// Removes the pieces of `mesh` smaller than `min_mm2` (and the vertices only they used).
///
/// Pieces are joined through shared vertices: around each vertex of a marching-cubes surface the
/// triangles form one fan joined edge to edge (a cut grid edge has one vertex, and every cell's polygon
/// through it meets the next cell's on their common face), so these are the edge-joined pieces, found
/// without the triangle adjacency, which is left to the stages that use it.
fn drop_small_pieces(mesh: SurfaceMesh, min_mm2: f64) -> Result<Extraction, MeshError> {
    let pieces = vertex_pieces(mesh.triangles(), mesh.vertex_count());
    let area = piece_areas(&mesh, &pieces);
    let small: Vec<bool> = area.iter().map(|&a| a < min_mm2).collect();
    if !small.contains(&true) {
        return Ok(Extraction { mesh, dropped: DroppedPieces::default() });
    }
    if !small.contains(&false) {
        let area_mm2 = area.iter().sum();
        return Err(MeshError::OnlySpecks { area_mm2, pieces: pieces.count(), min_mm2 });
    }
    let kept: Vec<u32> =
        (0..mesh.triangle_count() as u32).filter(|&t| !small[pieces.piece[t as usize] as usize]).collect();
    let dropped = DroppedPieces {
        pieces: small.iter().filter(|&&s| s).count(),
        triangles: mesh.triangle_count() - kept.len(),
        area_mm2: area.iter().zip(&small).filter(|(_, s)| **s).map(|(a, _)| a).sum(),
    };
    let (positions, normals, triangles) = mesh.into_parts();
    let mut renumber = vec![u32::MAX; positions.len()];
    let (mut kept_positions, mut kept_normals) = (Vec::new(), Vec::new());
    let kept_triangles: Vec<[u32; 3]> = kept
        .iter()
        .map(|&t| {
            triangles[t as usize].map(|v| {
                let slot = &mut renumber[v as usize];
                if *slot == u32::MAX {
                    *slot = kept_positions.len() as u32;
                    kept_positions.push(positions[v as usize]);
                    kept_normals.push(normals[v as usize]);
                }
                *slot
            })
        })
        .collect();
    let mesh = SurfaceMesh::new(kept_positions, kept_normals, kept_triangles)?;
    Ok(Extraction { mesh, dropped })
}

/// The area of each piece, mm². Triangles are summed in fixed blocks in parallel, each block as runs of
/// one piece (a piece's triangles mostly follow each other), and the runs added up in block order: the
/// same bits on any number of threads, without a per-triangle buffer.
fn piece_areas(mesh: &SurfaceMesh, pieces: &Pieces) -> Vec<f64> {
    const BLOCK: usize = 1 << 12;
    let runs: Vec<Vec<(u32, f64)>> = (pieces.piece.par_chunks(BLOCK).enumerate())
        .map(|(b, block)| {
            let mut runs: Vec<(u32, f64)> = Vec::new();
            for (n, &p) in block.iter().enumerate() {
                let a = mesh.face_area_vector(b * BLOCK + n).length() / 2.0;
                match runs.last_mut() {
                    Some((q, sum)) if *q == p => *sum += a,
                    _ => runs.push((p, a)),
                }
            }
            runs
        })
        .collect();
    let mut area = vec![0.0; pieces.count()];
    for (p, a) in runs.into_iter().flatten() {
        area[p as usize] += a;
    }
    area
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::connected_pieces;

    #[test]
    fn piece_areas_sum_each_piece_across_blocks() {
        // Strips of 3000 triangles sharing edges (one piece each) and lone triangles between them, so
        // pieces run across block boundaries and runs alternate; the areas grow with the triangle index.
        let (mut positions, mut triangles) = (Vec::new(), Vec::new());
        let mut expected = Vec::new();
        for piece in 0..6 {
            let strip = piece % 2 == 0;
            let count = if strip { 3000 } else { 1 };
            let base = positions.len() as u32;
            let height = 1.0 + piece as f32;
            for n in 0..=count / 2 + 1 {
                positions.push([n as f32, 0.0, 0.0]);
                positions.push([n as f32, height, 0.0]);
            }
            let mut area = 0.0;
            for n in 0..count as u32 {
                let (a, b) = (base + 2 * (n / 2), base + 2 * (n / 2 + 1));
                triangles.push(if n % 2 == 0 { [a, b, a + 1] } else { [b, b + 1, a + 1] });
                area += f64::from(height) / 2.0;
            }
            expected.push(area);
        }
        let normals = vec![[0.0, 0.0, 1.0]; positions.len()];
        let mesh = SurfaceMesh::new(positions, normals, triangles).expect("valid strips");
        let pieces = connected_pieces(&mesh, |_| 0);
        assert_eq!(pieces.count(), 6);
        let area = piece_areas(&mesh, &pieces);
        for (got, want) in area.iter().zip(&expected) {
            assert!((got - want).abs() < 1e-9 * want, "{area:?} vs {expected:?}");
        }
    }
}
