//! Export (explicit I/O): the surface as `.glb`, unseen patches in a contrasting colour (the paper's Fig. 4).

use std::io::Write;
use std::path::Path;

use flyover_mesh::{Colors, ExportError, write_glb, write_glb_to};

use crate::Coverage;

/// Colour of seen surface: pale mucosa.
pub const SEEN_COLOR: [u8; 4] = [232, 178, 166, 255];
/// Colour of unseen patches below the flag area: blue.
pub const UNSEEN_COLOR: [u8; 4] = [40, 100, 235, 255];
/// Colour of flagged unseen patches: yellow.
pub const FLAGGED_COLOR: [u8; 4] = [255, 214, 0, 255];

/// One colour per whole-surface triangle: seen, in an unseen patch, or in a flagged one.
pub fn coverage_colors(coverage: &Coverage<'_>) -> Vec<[u8; 4]> {
    let mut colors = vec![SEEN_COLOR; coverage.surface().mesh().triangle_count()];
    for patch in coverage.patches() {
        let color = if patch.flagged() { FLAGGED_COLOR } else { UNSEEN_COLOR };
        for &t in patch.triangles() {
            colors[t as usize] = color;
        }
    }
    colors
}

/// Writes the coverage `.glb` to `path` (atomically, as [`flyover_mesh::write_glb`] does).
pub fn write_coverage_glb(coverage: &Coverage<'_>, path: &Path) -> Result<(), ExportError> {
    let colors = coverage_colors(coverage);
    write_glb(coverage.surface().mesh(), Some(Colors::PerTriangle(&colors)), path)
}

/// Writes the coverage `.glb` to a stream.
pub fn write_coverage_glb_to(coverage: &Coverage<'_>, out: impl Write) -> Result<(), ExportError> {
    let colors = coverage_colors(coverage);
    write_glb_to(coverage.surface().mesh(), Some(Colors::PerTriangle(&colors)), out)
}
