//! Export of the two halves (explicit I/O): one binary glTF with each half in its own colour, the paper's
//! Fig. 3d.

use std::io::Write;
use std::path::Path;

use flyover_mesh::{Colors, ExportError, SurfaceMesh, write_glb, write_glb_to};

use crate::Halves;

/// Display colours of half 1 and half 2 (opaque sRGB): warm and cool, told apart at a glance.
pub const HALF_COLORS: [[u8; 4]; 2] = [[235, 150, 110, 255], [110, 165, 235, 255]];

/// Both halves as one mesh, and each triangle's half colour.
fn combined(halves: &Halves) -> (SurfaceMesh, Vec<[u8; 4]>) {
    let mut positions = Vec::new();
    let mut normals = Vec::new();
    let mut triangles = Vec::new();
    let mut colors = Vec::new();
    for (half, color) in halves.halves().iter().zip(HALF_COLORS) {
        let mesh = half.mesh();
        let offset = positions.len() as u32;
        positions.extend_from_slice(mesh.positions());
        normals.extend_from_slice(mesh.normals());
        triangles.extend(mesh.triangles().iter().map(|t| t.map(|v| v + offset)));
        colors.extend(std::iter::repeat_n(color, mesh.triangle_count()));
    }
    let mesh =
        SurfaceMesh::new(positions, normals, triangles).expect("two valid meshes side by side are valid");
    (mesh, colors)
}

/// Writes both halves as `.glb` to a stream, coloured by [`HALF_COLORS`].
pub fn write_halves_glb_to(halves: &Halves, out: impl Write) -> Result<(), ExportError> {
    let (mesh, colors) = combined(halves);
    write_glb_to(&mesh, Some(Colors::PerTriangle(&colors)), out)
}

/// Writes both halves as `.glb` to `path` (atomically), coloured by [`HALF_COLORS`].
pub fn write_halves_glb(halves: &Halves, path: &Path) -> Result<(), ExportError> {
    let (mesh, colors) = combined(halves);
    write_glb(&mesh, Some(Colors::PerTriangle(&colors)), path)
}
