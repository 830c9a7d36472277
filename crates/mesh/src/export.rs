//! File export (explicit I/O): binary glTF (`.glb`), Wavefront OBJ and binary STL.
//!
//! Every format carries the mesh as it is: millimetres in the scan's LPS frame, triangles counter-clockwise
//! seen from inside the lumen. glTF's own convention is metres, +Y up, and the front of an asset facing +Z,
//! so the `.glb` keeps the vertex data in mm LPS and puts the conversion in its single node: scale 0.001
//! and a −90° turn about X, which maps LPS (x left, y posterior, z superior) to glTF (x = left, y =
//! superior, z = anterior). Viewers thus show the patient upright in metres, and the raw buffers still
//! hold the exact mesh coordinates. OBJ and STL have no units; they are mm, LPS.
//!
//! Writes to a path go to a temporary file in the same folder, renamed into place when complete, so a
//! reader never sees half a file.

use std::fs::File;
use std::io::{self, BufWriter, Write};
use std::path::{Path, PathBuf};

use serde_json::json;

use crate::SurfaceMesh;

/// Colours to paint the mesh with (RGBA, 8 bits per channel, sRGB like glTF's `COLOR_0`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Colors<'a> {
    /// One colour per vertex, blended across triangles.
    PerVertex(&'a [[u8; 4]]),
    /// One flat colour per triangle (the `.glb` then gives each triangle its own three vertices).
    PerTriangle(&'a [[u8; 4]]),
}

/// Why an export failed.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ExportError {
    /// Reading or writing the file failed.
    #[error("cannot write {path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: io::Error,
    },
    /// Writing to the stream handed in failed.
    #[error("cannot write mesh: {0}")]
    Stream(#[from] io::Error),
    /// The colours do not match the mesh.
    #[error("{given} colours given for a mesh of {expected} {per}")]
    ColorCount {
        /// What the colours are per: "vertices" or "triangles".
        per: &'static str,
        /// How many the mesh needs.
        expected: usize,
        /// How many were given.
        given: usize,
    },
}

/// glTF component types and targets used here.
const FLOAT: u32 = 5126;
const UNSIGNED_BYTE: u32 = 5121;
const UNSIGNED_INT: u32 = 5125;
const ARRAY_BUFFER: u32 = 34962;
const ELEMENT_ARRAY_BUFFER: u32 = 34963;
/// Rotation of −90° about X as a quaternion (x, y, z, w): LPS z (superior) becomes glTF +Y (up).
const LPS_TO_GLTF_ROTATION: [f64; 4] =
    [-std::f64::consts::FRAC_1_SQRT_2, 0.0, 0.0, std::f64::consts::FRAC_1_SQRT_2];

/// Vertex streams ready for glTF: either the mesh's own, or expanded to three vertices per triangle.
struct GltfStreams {
    positions: Vec<[f32; 3]>,
    normals: Vec<[f32; 3]>,
    colors: Option<Vec<[u8; 4]>>,
    indices: Vec<u32>,
}

fn gltf_streams(mesh: &SurfaceMesh, colors: Option<Colors<'_>>) -> Result<GltfStreams, ExportError> {
    let own = |colors| GltfStreams {
        positions: mesh.positions().to_vec(),
        normals: mesh.normals().to_vec(),
        colors,
        indices: mesh.triangles().iter().flatten().copied().collect(),
    };
    match colors {
        None => Ok(own(None)),
        Some(Colors::PerVertex(c)) => {
            check_count("vertices", mesh.vertex_count(), c.len())?;
            Ok(own(Some(c.to_vec())))
        }
        Some(Colors::PerTriangle(c)) => {
            check_count("triangles", mesh.triangle_count(), c.len())?;
            let corners = || mesh.triangles().iter().flatten().map(|&v| v as usize);
            Ok(GltfStreams {
                positions: corners().map(|v| mesh.positions()[v]).collect(),
                normals: corners().map(|v| mesh.normals()[v]).collect(),
                colors: Some(c.iter().flat_map(|&rgba| [rgba; 3]).collect()),
                indices: (0..3 * mesh.triangle_count() as u32).collect(),
            })
        }
    }
}

fn check_count(per: &'static str, expected: usize, given: usize) -> Result<(), ExportError> {
    if expected == given { Ok(()) } else { Err(ExportError::ColorCount { per, expected, given }) }
}

/// Writes the mesh as binary glTF 2.0 to a stream (see the module doc for units and axes).
pub fn write_glb_to(
    mesh: &SurfaceMesh,
    colors: Option<Colors<'_>>,
    out: impl Write,
) -> Result<(), ExportError> {
    let streams = gltf_streams(mesh, colors)?;
    let mut bin: Vec<u8> = Vec::new();
    let mut views = Vec::new();
    // Each stream's items are 4-byte multiples, so every view starts 4-byte aligned as glTF requires.
    let mut view = |bin: &mut Vec<u8>, bytes: &[u8], target: u32| {
        views.push(
            json!({ "buffer": 0, "byteOffset": bin.len(), "byteLength": bytes.len(), "target": target }),
        );
        bin.extend_from_slice(bytes);
        views.len() - 1
    };
    let floats = |v: &[[f32; 3]]| v.iter().flatten().flat_map(|x| x.to_le_bytes()).collect::<Vec<u8>>();
    let (lo, hi) = float_bounds(&streams.positions);
    let mut accessors = vec![
        json!({ "bufferView": view(&mut bin, &floats(&streams.positions), ARRAY_BUFFER), "componentType": FLOAT,
                "count": streams.positions.len(), "type": "VEC3", "min": lo, "max": hi }),
        json!({ "bufferView": view(&mut bin, &floats(&streams.normals), ARRAY_BUFFER), "componentType": FLOAT,
                "count": streams.normals.len(), "type": "VEC3" }),
    ];
    let mut attributes = json!({ "POSITION": 0, "NORMAL": 1 });
    if let Some(colors) = &streams.colors {
        let bytes: Vec<u8> = colors.iter().flatten().copied().collect();
        accessors.push(
            json!({ "bufferView": view(&mut bin, &bytes, ARRAY_BUFFER), "componentType": UNSIGNED_BYTE,
                               "normalized": true, "count": colors.len(), "type": "VEC4" }),
        );
        attributes["COLOR_0"] = json!(accessors.len() - 1);
    }
    let index_bytes: Vec<u8> = streams.indices.iter().flat_map(|i| i.to_le_bytes()).collect();
    let max_index = streams.indices.iter().copied().max().unwrap_or(0);
    accessors.push(json!({ "bufferView": view(&mut bin, &index_bytes, ELEMENT_ARRAY_BUFFER),
                           "componentType": UNSIGNED_INT, "count": streams.indices.len(), "type": "SCALAR",
                           "min": [0], "max": [max_index] }));
    let document = json!({
        "asset": { "version": "2.0", "generator": "flyover-mesh" },
        "scene": 0,
        "scenes": [{ "nodes": [0] }],
        "nodes": [{
            "name": "lumen",
            "mesh": 0,
            "scale": [0.001, 0.001, 0.001],
            "rotation": LPS_TO_GLTF_ROTATION,
            "extras": { "vertex_units": "mm", "vertex_frame": "LPS", "winding": "counter-clockwise from inside" }
        }],
        "meshes": [{ "name": "lumen surface", "primitives": [{
            "attributes": attributes, "indices": accessors.len() - 1, "material": 0, "mode": 4 }] }],
        "materials": [{
            "name": "mucosa",
            "doubleSided": true,
            "pbrMetallicRoughness": { "baseColorFactor": [0.9, 0.6, 0.55, 1.0], "metallicFactor": 0.0,
                                      "roughnessFactor": 0.7 }
        }],
        "accessors": accessors,
        "bufferViews": views,
        "buffers": [{ "byteLength": bin.len() }],
    });
    let json_bytes = serde_json::to_vec(&document).expect("a JSON value always serialises");
    write_glb_container(&json_bytes, &bin, out)?;
    Ok(())
}

/// Per-axis min and max of the positions (glTF requires them on the POSITION accessor).
fn float_bounds(points: &[[f32; 3]]) -> ([f32; 3], [f32; 3]) {
    points.iter().fold(([f32::INFINITY; 3], [f32::NEG_INFINITY; 3]), |(lo, hi), p| {
        (std::array::from_fn(|a| lo[a].min(p[a])), std::array::from_fn(|a| hi[a].max(p[a])))
    })
}

/// The GLB container: a 12-byte header, then a JSON chunk padded with spaces and a BIN chunk padded with
/// zeros, both to 4-byte multiples.
fn write_glb_container(json_bytes: &[u8], bin: &[u8], mut out: impl Write) -> io::Result<()> {
    let pad = |n: usize| (4 - n % 4) % 4;
    let (json_len, bin_len) = (json_bytes.len() + pad(json_bytes.len()), bin.len() + pad(bin.len()));
    let total = 12 + 8 + json_len + 8 + bin_len;
    let word =
        |n: usize| u32::try_from(n).map(u32::to_le_bytes).map_err(|_| io::Error::other("GLB over 4 GiB"));
    out.write_all(b"glTF")?;
    out.write_all(&2u32.to_le_bytes())?;
    out.write_all(&word(total)?)?;
    out.write_all(&word(json_len)?)?;
    out.write_all(b"JSON")?;
    out.write_all(json_bytes)?;
    out.write_all(&b"   "[..pad(json_bytes.len())])?;
    out.write_all(&word(bin_len)?)?;
    out.write_all(b"BIN\0")?;
    out.write_all(bin)?;
    out.write_all(&[0u8; 3][..pad(bin.len())])?;
    out.flush()
}

/// Writes the mesh as Wavefront OBJ (`v`, `vn`, `f a//a b//b c//c`; mm, LPS) to a stream.
pub fn write_obj_to(mesh: &SurfaceMesh, out: impl Write) -> Result<(), ExportError> {
    let mut out = BufWriter::new(out);
    writeln!(out, "# flyover-mesh lumen surface: mm, LPS, counter-clockwise seen from inside the lumen")?;
    // `{}` on f32 prints the shortest text that reads back to the same number.
    for p in mesh.positions() {
        writeln!(out, "v {} {} {}", p[0], p[1], p[2])?;
    }
    for n in mesh.normals() {
        writeln!(out, "vn {} {} {}", n[0], n[1], n[2])?;
    }
    for t in mesh.triangles() {
        let [a, b, c] = t.map(|v| v + 1);
        writeln!(out, "f {a}//{a} {b}//{b} {c}//{c}")?;
    }
    out.flush()?;
    Ok(())
}

/// Writes the mesh as binary STL (mm, LPS) to a stream. Facet normals point into the lumen, i.e. out of
/// the tissue solid, as STL expects for a solid's outer skin.
pub fn write_stl_to(mesh: &SurfaceMesh, out: impl Write) -> Result<(), ExportError> {
    let mut out = BufWriter::new(out);
    let mut header = [b' '; 80];
    let title = b"flyover-mesh lumen surface, mm, LPS, normals into the lumen";
    header[..title.len()].copy_from_slice(title);
    out.write_all(&header)?;
    let count = u32::try_from(mesh.triangle_count()).map_err(|_| io::Error::other("over 2^32 triangles"))?;
    out.write_all(&count.to_le_bytes())?;
    for (t, tri) in mesh.triangles().iter().enumerate() {
        let normal = mesh.face_area_vector(t).normalize_or_zero().as_vec3().to_array();
        for v in std::iter::once(normal).chain(tri.map(|v| mesh.positions()[v as usize])) {
            for c in v {
                out.write_all(&c.to_le_bytes())?;
            }
        }
        out.write_all(&0u16.to_le_bytes())?;
    }
    out.flush()?;
    Ok(())
}

/// Writes `.glb` to `path` atomically.
pub fn write_glb(mesh: &SurfaceMesh, colors: Option<Colors<'_>>, path: &Path) -> Result<(), ExportError> {
    write_atomically(path, |f| write_glb_to(mesh, colors, f))
}

/// Writes OBJ to `path` atomically.
pub fn write_obj(mesh: &SurfaceMesh, path: &Path) -> Result<(), ExportError> {
    write_atomically(path, |f| write_obj_to(mesh, f))
}

/// Writes binary STL to `path` atomically.
pub fn write_stl(mesh: &SurfaceMesh, path: &Path) -> Result<(), ExportError> {
    write_atomically(path, |f| write_stl_to(mesh, f))
}

/// Writes through `write` atomically (see `flyover_volume::write_atomically`), keeping our error kinds.
fn write_atomically(
    path: &Path,
    write: impl FnOnce(&mut BufWriter<File>) -> Result<(), ExportError>,
) -> Result<(), ExportError> {
    // A failure that is not an I/O error (e.g. a colour count) travels beside the io::Error channel.
    let mut refused = None;
    let written = flyover_volume::write_atomically(path, |out| {
        write(out).map_err(|e| match e {
            ExportError::Stream(source) => source,
            other => {
                let message = other.to_string();
                refused = Some(other);
                io::Error::other(message)
            }
        })
    });
    written.map_err(|source| refused.take().unwrap_or(ExportError::Io { path: path.to_path_buf(), source }))
}
