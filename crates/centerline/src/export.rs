//! Centerline exports (explicit I/O): CSV of every point, and a 3D Slicer markups curve (`.mrk.json`).
//!
//! The `write_*` functions write to any [`Write`]; the `save_*` functions write a file atomically (a
//! temporary file beside it, then a rename), so a reader never sees half a file.

use std::fs::File;
use std::io::{self, BufWriter, Write};
use std::path::Path;

use serde_json::json;

use crate::{Centerline, CenterlineError};

/// Slicer's markups schema identifier (the path says `master`; Slicer keeps that ID for compatibility).
pub const MARKUPS_SCHEMA: &str = "https://raw.githubusercontent.com/slicer/slicer/master/Modules/Loadable/Markups/Resources/Schema/markups-schema-v1.0.3.json#";

/// Arc length between the control points of the markups curve, mm: Slicer interpolates between them, and a
/// point every millimetre would make the curve sluggish to edit.
pub const MARKUPS_CONTROL_POINT_SPACING_MM: f64 = 5.0;

/// Header of [`write_csv`].
pub const CSV_HEADER: &str = "x_mm,y_mm,z_mm,tx,ty,tz,arc_mm,radius_mm,segment";

/// Writes every point as a CSV row under [`CSV_HEADER`] (positions, arc and radius to 0.1 µm).
pub fn write_csv(centerline: &Centerline, out: impl Write) -> io::Result<()> {
    let mut out = BufWriter::new(out);
    writeln!(out, "{CSV_HEADER}")?;
    for p in centerline.points() {
        let (x, t) = (p.position_mm, p.tangent);
        writeln!(
            out,
            "{:.4},{:.4},{:.4},{:.6},{:.6},{:.6},{:.4},{:.4},{}",
            x.x, x.y, x.z, t.x, t.y, t.z, p.arc_mm, p.radius_mm, p.segment
        )?;
    }
    out.flush()
}

/// Writes the centerline as a Slicer markups curve in LPS millimetres, with a control point every
/// [`MARKUPS_CONTROL_POINT_SPACING_MM`] of arc and at both ends.
pub fn write_markups(centerline: &Centerline, out: impl Write) -> io::Result<()> {
    let control_points: Vec<_> = decimated(centerline)
        .enumerate()
        .map(|(n, p)| {
            json!({
                "id": (n + 1).to_string(),
                "label": format!("CL-{}", n + 1),
                "position": p.position_mm.to_array(),
                "positionStatus": "defined",
            })
        })
        .collect();
    let doc = json!({
        "@schema": MARKUPS_SCHEMA,
        "markups": [{
            "type": "Curve",
            "coordinateSystem": "LPS",
            "coordinateUnits": "mm",
            "locked": true,
            "labelFormat": "CL-%d",
            "controlPoints": control_points,
            "measurements": [],
            "display": {
                "visibility": true,
                "opacity": 1.0,
                "color": [0.2, 0.8, 1.0],
                "selectedColor": [1.0, 0.5, 0.2],
                "pointLabelsVisibility": false,
                "glyphScale": 1.0,
                "lineThickness": 0.3,
            },
        }],
    });
    let mut out = BufWriter::new(out);
    serde_json::to_writer_pretty(&mut out, &doc)?;
    writeln!(out)?;
    out.flush()
}

/// The points every [`MARKUPS_CONTROL_POINT_SPACING_MM`] of arc, both ends included.
fn decimated(centerline: &Centerline) -> impl Iterator<Item = &crate::CenterlinePoint> {
    let points = centerline.points();
    let start = points[0].arc_mm;
    let last = points.len() - 1;
    let mut next_mark = 0u64;
    points
        .iter()
        .enumerate()
        .filter(move |&(n, p)| {
            let mark = ((p.arc_mm - start) / MARKUPS_CONTROL_POINT_SPACING_MM).floor() as u64;
            let keep = n == last || n == 0 || mark >= next_mark;
            if keep {
                next_mark = mark + 1;
            }
            keep
        })
        .map(|(_, p)| p)
}

/// [`write_csv`] to a file, atomically.
pub fn save_csv(centerline: &Centerline, path: &Path) -> Result<(), CenterlineError> {
    save_atomically(path, |file| write_csv(centerline, file))
}

/// [`write_markups`] to a file (by convention `*.mrk.json`), atomically.
pub fn save_markups(centerline: &Centerline, path: &Path) -> Result<(), CenterlineError> {
    save_atomically(path, |file| write_markups(centerline, file))
}

/// Writes through `write` atomically (see `flyover_volume::write_atomically`).
fn save_atomically(
    path: &Path,
    write: impl FnOnce(&mut BufWriter<File>) -> io::Result<()>,
) -> Result<(), CenterlineError> {
    flyover_volume::write_atomically(path, write)
        .map_err(|source| CenterlineError::Io { path: path.to_path_buf(), source })
}
