//! Ring-coloured surface export (explicit I/O): the paper's Fig. 3a as binary glTF.

use std::io::Write;
use std::path::Path;

use flyover_mesh::{Colors, SurfaceMesh, write_glb, write_glb_to};

use crate::{Rings, RingsError};

/// The display colour of segment `label` (opaque sRGB): hues stepped by the golden angle, so neighbouring
/// rings always differ clearly and no two rings within a dozen share a colour.
pub fn ring_color(label: u32) -> [u8; 4] {
    const GOLDEN: f64 = 0.618_033_988_749_895;
    let hue = (f64::from(label) * GOLDEN).fract() * 6.0;
    // HSV with saturation 0.65 and value 0.95.
    let (v, s) = (0.95, 0.65);
    let f = hue.fract();
    let (p, q, t) = (v * (1.0 - s), v * (1.0 - s * f), v * (1.0 - s * (1.0 - f)));
    let (r, g, b) = match hue as u32 {
        0 => (v, t, p),
        1 => (q, v, p),
        2 => (p, v, t),
        3 => (p, q, v),
        4 => (t, p, v),
        _ => (v, p, q),
    };
    let byte = |c: f64| (c * 255.0).round() as u8;
    [byte(r), byte(g), byte(b), 255]
}

fn triangle_colors(mesh: &SurfaceMesh, rings: &Rings) -> Result<Vec<[u8; 4]>, RingsError> {
    if rings.triangle_count() != mesh.triangle_count() {
        return Err(RingsError::MeshMismatch { rings: rings.triangle_count(), mesh: mesh.triangle_count() });
    }
    Ok(rings.labels().iter().map(|&l| ring_color(l)).collect())
}

/// Writes `mesh` as `.glb` to a stream, each triangle in its ring's [`ring_color`].
pub fn write_rings_glb_to(mesh: &SurfaceMesh, rings: &Rings, out: impl Write) -> Result<(), RingsError> {
    let colors = triangle_colors(mesh, rings)?;
    Ok(write_glb_to(mesh, Some(Colors::PerTriangle(&colors)), out)?)
}

/// Writes `mesh` as `.glb` to `path` (atomically), each triangle in its ring's [`ring_color`].
pub fn write_rings_glb(mesh: &SurfaceMesh, rings: &Rings, path: &Path) -> Result<(), RingsError> {
    let colors = triangle_colors(mesh, rings)?;
    Ok(write_glb(mesh, Some(Colors::PerTriangle(&colors)), path)?)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn neighbouring_rings_differ_and_colours_are_opaque() {
        for label in 0..200 {
            let (a, b) = (ring_color(label), ring_color(label + 1));
            let gap: i32 = (0..3).map(|c| (i32::from(a[c]) - i32::from(b[c])).abs()).sum();
            assert!(gap > 60, "{label}: {a:?} vs {b:?}");
            assert_eq!(a[3], 255);
        }
    }
}
