//! The exports read back with independent readers: `gltf` for `.glb`, `tobj` for OBJ, by hand for STL.
#![allow(clippy::unwrap_used)]

// Each test binary uses its own subset of the shared shape helpers.
#[allow(dead_code)]
mod common;

use std::path::PathBuf;

use common::{ball, centre, lumen_of, scan_of};
use flyover_mesh::{
    Colors, ExportError, MeshParams, SurfaceMesh, extract_surface, write_glb, write_glb_to, write_obj,
    write_stl,
};
use flyover_volume::Geometry;
use glam::{DMat3, DVec3};

fn small_mesh() -> SurfaceMesh {
    let g = Geometry::new(
        DVec3::new(-40.0, 10.0, 1200.0),
        DVec3::new(0.8, 0.8, 1.0),
        DMat3::from_rotation_z(0.3),
    )
    .unwrap();
    let dims = [20, 20, 16];
    let scan = scan_of(dims, g, 1.0, ball(centre(dims, &g), 5.0));
    extract_surface(&scan, &lumen_of(&scan), &MeshParams::default()).unwrap()
}

fn out_path(name: &str) -> PathBuf {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("flyover-mesh-export");
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

/// No temporary file is left beside the written one.
fn assert_no_leftovers(path: &std::path::Path) {
    let name = path.file_name().unwrap().to_string_lossy().into_owned();
    for entry in std::fs::read_dir(path.parent().unwrap()).unwrap() {
        let other = entry.unwrap().file_name().to_string_lossy().into_owned();
        assert!(!(other.starts_with(&name) && other != name), "leftover {other}");
    }
}

#[test]
fn glb_reads_back_with_gltf() {
    let mesh = small_mesh();
    let colors: Vec<[u8; 4]> = (0..mesh.vertex_count()).map(|v| [v as u8, 0, 255, 255]).collect();
    let path = out_path("lumen.glb");
    write_glb(&mesh, Some(Colors::PerVertex(&colors)), &path).unwrap();
    assert_no_leftovers(&path);
    let (doc, buffers, _) = gltf::import(&path).unwrap();
    let node = doc.nodes().next().unwrap();
    let (translation, rotation, scale) = node.transform().decomposed();
    assert_eq!((translation, scale), ([0.0; 3], [0.001; 3]));
    // The node turns LPS superior (+z) into glTF up (+Y).
    let q = glam::Quat::from_array(rotation);
    assert!((q * glam::Vec3::Z - glam::Vec3::Y).length() < 1e-6);
    let prim = doc.meshes().next().unwrap().primitives().next().unwrap();
    let reader = prim.reader(|b| Some(&buffers[b.index()]));
    let positions: Vec<[f32; 3]> = reader.read_positions().unwrap().collect();
    assert_eq!(positions, mesh.positions());
    let normals: Vec<[f32; 3]> = reader.read_normals().unwrap().collect();
    assert_eq!(normals, mesh.normals());
    let back: Vec<[u8; 4]> = reader.read_colors(0).unwrap().into_rgba_u8().collect();
    assert_eq!(back, colors);
    let indices: Vec<u32> = reader.read_indices().unwrap().into_u32().collect();
    assert_eq!(indices, mesh.triangles().iter().flatten().copied().collect::<Vec<_>>());
    let bounds = prim.bounding_box();
    let min_x = mesh.positions().iter().map(|p| p[0]).fold(f32::INFINITY, f32::min);
    assert_eq!(bounds.min[0], min_x);
}

#[test]
fn per_triangle_colours_split_vertices() {
    let mesh = small_mesh();
    let colors: Vec<[u8; 4]> = (0..mesh.triangle_count()).map(|t| [0, (t % 2) as u8 * 255, 0, 255]).collect();
    let mut bytes = Vec::new();
    write_glb_to(&mesh, Some(Colors::PerTriangle(&colors)), &mut bytes).unwrap();
    assert_eq!(&bytes[..4], b"glTF");
    assert_eq!(u32::from_le_bytes(bytes[8..12].try_into().unwrap()) as usize, bytes.len());
    let (doc, buffers, _) = gltf::import_slice(&bytes).unwrap();
    let prim = doc.meshes().next().unwrap().primitives().next().unwrap();
    let reader = prim.reader(|b| Some(&buffers[b.index()]));
    let positions: Vec<[f32; 3]> = reader.read_positions().unwrap().collect();
    assert_eq!(positions.len(), 3 * mesh.triangle_count());
    let back: Vec<[u8; 4]> = reader.read_colors(0).unwrap().into_rgba_u8().collect();
    let t = mesh.triangle_count() - 1;
    assert_eq!(&back[3 * t..], &[colors[t]; 3]);
    assert_eq!(positions[3 * t + 2], mesh.positions()[mesh.triangles()[t][2] as usize]);
}

#[test]
fn wrong_colour_counts_are_refused_and_write_nothing() {
    let mesh = small_mesh();
    let path = out_path("refused.glb");
    let e = write_glb(&mesh, Some(Colors::PerTriangle(&[[0; 4]; 3])), &path).unwrap_err();
    assert!(matches!(e, ExportError::ColorCount { per: "triangles", given: 3, .. }), "{e}");
    assert!(!path.exists());
    assert_no_leftovers(&path);
}

#[test]
fn obj_reads_back_with_tobj() {
    let mesh = small_mesh();
    let path = out_path("lumen.obj");
    write_obj(&mesh, &path).unwrap();
    assert_no_leftovers(&path);
    let options = tobj::LoadOptions { single_index: true, triangulate: false, ..Default::default() };
    let (models, _) = tobj::load_obj(&path, &options).unwrap();
    assert_eq!(models.len(), 1);
    let m = &models[0].mesh;
    // tobj renumbers vertices in order of first use, so compare corner by corner.
    assert_eq!(m.indices.len(), 3 * mesh.triangle_count());
    let read = |data: &[f32], c: usize| -> [f32; 3] {
        let v = m.indices[c] as usize;
        [data[3 * v], data[3 * v + 1], data[3 * v + 2]]
    };
    for (c, &v) in mesh.triangles().iter().flatten().enumerate() {
        assert_eq!(read(&m.positions, c), mesh.positions()[v as usize], "corner {c}");
        assert_eq!(read(&m.normals, c), mesh.normals()[v as usize], "corner {c}");
    }
    let distinct: std::collections::BTreeSet<u32> = m.indices.iter().copied().collect();
    assert_eq!(distinct.len(), mesh.vertex_count(), "welded vertices stay welded");
}

#[test]
fn stl_has_one_record_per_triangle() {
    let mesh = small_mesh();
    let path = out_path("lumen.stl");
    write_stl(&mesh, &path).unwrap();
    let bytes = std::fs::read(&path).unwrap();
    let f32_at = |o: usize| f32::from_le_bytes(bytes[o..o + 4].try_into().unwrap());
    assert_eq!(u32::from_le_bytes(bytes[80..84].try_into().unwrap()) as usize, mesh.triangle_count());
    assert_eq!(bytes.len(), 84 + 50 * mesh.triangle_count());
    // The last record: its facet normal is the triangle's, and its corners are the mesh's.
    let t = mesh.triangle_count() - 1;
    let record = 84 + 50 * t;
    let normal =
        DVec3::new(f64::from(f32_at(record)), f64::from(f32_at(record + 4)), f64::from(f32_at(record + 8)));
    assert!((normal - mesh.face_area_vector(t).normalize()).length() < 1e-6);
    let last_corner = mesh.positions()[mesh.triangles()[t][2] as usize];
    assert_eq!([f32_at(record + 36), f32_at(record + 40), f32_at(record + 44)], last_corner);
}
