//! Accuracy and topology of the lumen surface on analytic shapes, and the stage's errors.
#![allow(clippy::unwrap_used)]

mod common;

use std::f64::consts::PI;

use common::{ball, centre, iso_offset, lumen_of, scan_of};
use flyover_mesh::{
    MeshError, MeshParams, MeshStats, SurfaceMesh, connected_pieces, extract, extract_surface, stats,
};
use flyover_volume::{Connectivity, Geometry, LumenMask, Seed, SegmentParams, Volume, segment};
use glam::{DMat3, DVec3};

const ISO: f64 = -500.0;

fn mesh_of(scan: &Volume<i16>) -> SurfaceMesh {
    extract_surface(scan, &lumen_of(scan), &MeshParams::default()).unwrap()
}

fn assert_closed_manifold(s: &MeshStats, euler: i64) {
    assert_eq!(s.boundary_edges, 0, "{s:?}");
    assert_eq!(s.nonmanifold_edges, 0, "{s:?}");
    assert_eq!(s.misoriented_edges, 0, "{s:?}");
    assert_eq!(s.components, 1, "{s:?}");
    assert_eq!(s.euler, euler, "{s:?}");
}

fn relative_error(actual: f64, expected: f64) -> f64 {
    (actual / expected - 1.0).abs()
}

fn assert_within(what: &str, actual: f64, expected: f64, tolerance: f64) {
    let e = relative_error(actual, expected);
    eprintln!("{what}: {actual:.2} vs {expected:.2} ({:+.3} %)", 100.0 * (actual / expected - 1.0));
    assert!(e < tolerance, "{what}: {actual} vs {expected}");
}

fn oblique_rotation() -> DMat3 {
    DMat3::from_rotation_z(0.4) * DMat3::from_rotation_y(-0.7) * DMat3::from_rotation_x(0.25)
}

/// A radius-20 mm air ball on a grid, with the ramp one voxel (the largest spacing) wide.
fn check_sphere(geometry: Geometry, dims: [usize; 3]) {
    let width = geometry.spacing().max_element();
    let c = centre(dims, &geometry);
    let scan = scan_of(dims, geometry, width, ball(c, 20.0));
    let s = stats(&mesh_of(&scan));
    assert_closed_manifold(&s, 2);
    let r = 20.0 + iso_offset(ISO, width);
    assert_within("sphere area", s.area_mm2, 4.0 * PI * r * r, 0.01);
    assert_within("sphere volume", s.enclosed_volume_mm3, 4.0 / 3.0 * PI * r.powi(3), 0.01);
}

#[test]
fn sphere_on_a_unit_grid() {
    check_sphere(Geometry::axis_aligned(DVec3::new(-30.0, 12.0, 800.0), DVec3::ONE).unwrap(), [48, 48, 48]);
}

#[test]
fn sphere_on_an_anisotropic_oblique_grid() {
    let g = Geometry::new(DVec3::new(100.0, -50.0, -300.0), DVec3::new(0.7, 0.9, 1.5), oblique_rotation())
        .unwrap();
    check_sphere(g, [66, 52, 32]);
}

#[test]
fn torus_on_an_oblique_grid() {
    let g = Geometry::new(DVec3::new(5.0, 5.0, 5.0), DVec3::new(0.8, 0.8, 1.0), oblique_rotation()).unwrap();
    let dims = [72, 72, 58];
    let c = centre(dims, &g);
    let axis = DVec3::new(0.3, -0.5, 0.8).normalize();
    let (major, minor) = (18.0, 7.0);
    let scan = scan_of(dims, g, 1.0, |p| {
        let q = p - c;
        let along = q.dot(axis);
        let radial = (q - along * axis).length();
        DVec3::new(radial - major, along, 0.0).length() - minor
    });
    let s = stats(&mesh_of(&scan));
    assert_closed_manifold(&s, 0);
    let r = minor + iso_offset(ISO, 1.0);
    assert_within("torus area", s.area_mm2, 4.0 * PI * PI * major * r, 0.01);
    assert_within("torus volume", s.enclosed_volume_mm3, 2.0 * PI * PI * major * r * r, 0.01);
}

#[test]
fn capped_cylinder_on_an_oblique_grid() {
    let g = Geometry::new(DVec3::ZERO, DVec3::splat(0.75), oblique_rotation()).unwrap();
    let dims = [68, 68, 68];
    let c = centre(dims, &g);
    let axis = DVec3::new(-0.6, 0.2, 0.77).normalize();
    let (radius, half) = (10.0, 18.0);
    let scan = scan_of(dims, g, 0.75, |p| {
        // Exact signed distance to a capped cylinder, so the iso-surface is a capped cylinder too.
        let q = p - c;
        let along = q.dot(axis);
        let d = [(q - along * axis).length() - radius, along.abs() - half];
        DVec3::new(d[0].max(0.0), d[1].max(0.0), 0.0).length() + d[0].max(d[1]).min(0.0)
    });
    let s = stats(&mesh_of(&scan));
    assert_closed_manifold(&s, 2);
    let off = iso_offset(ISO, 0.75);
    let (r, h) = (radius + off, 2.0 * (half + off));
    assert_within("cylinder area", s.area_mm2, 2.0 * PI * r * h + 2.0 * PI * r * r, 0.01);
    assert_within("cylinder volume", s.enclosed_volume_mm3, PI * r * r * h, 0.01);
}

#[test]
fn normals_and_winding_face_into_the_lumen() {
    let g = Geometry::new(DVec3::ZERO, DVec3::new(1.0, 0.8, 1.2), oblique_rotation()).unwrap();
    let dims = [32, 40, 28];
    let c = centre(dims, &g);
    let mesh = mesh_of(&scan_of(dims, g, 1.2, ball(c, 11.0)));
    for v in 0..mesh.vertex_count() {
        let p = mesh.position(v as u32);
        let n = DVec3::from(mesh.normals()[v].map(f64::from));
        let towards_centre = (c - p).normalize();
        assert!(n.dot(towards_centre) > 0.95, "vertex {v}: normal {n} at {p}");
    }
    for t in 0..mesh.triangle_count() {
        let [a, b, cc] = mesh.corners(t);
        let centroid = (a + b + cc) / 3.0;
        assert!(mesh.face_area_vector(t).dot(c - centroid) > 0.0, "triangle {t} faces away from the air");
    }
}

#[test]
fn iso_level_moves_the_surface_as_the_profile_says() {
    let g = Geometry::axis_aligned(DVec3::ZERO, DVec3::ONE).unwrap();
    let dims = [40, 40, 40];
    let c = centre(dims, &g);
    // A wide ramp so both iso levels have a sampled profile to interpolate. Both lie between the mask
    // (below -800 HU) and the edge of its one-voxel shell, beyond which the surface cannot move.
    let width = 6.0;
    let scan = scan_of(dims, g, width, ball(c, 14.0));
    let lumen = lumen_of(&scan);
    for iso in [-900.0, -700.0] {
        let params = MeshParams { iso_hu: iso, ..MeshParams::default() };
        let s = stats(&extract_surface(&scan, &lumen, &params).unwrap());
        let r = 14.0 + iso_offset(iso, width);
        assert_within("ball volume at iso", s.enclosed_volume_mm3, 4.0 / 3.0 * PI * r.powi(3), 0.01);
    }
}

#[test]
fn only_the_inner_wall_comes_out() {
    // A tissue block in air, holding a lumen ball whose wall is one voxel thick towards the skin, and a
    // separate air pocket within the lumen's bounding box: neither the skin nor the pocket may show up.
    let g = Geometry::axis_aligned(DVec3::ZERO, DVec3::ONE).unwrap();
    let dims = [36, 36, 36];
    let c = centre(dims, &g);
    let scan = scan_of(dims, g, 1.0, |p| {
        let lumen = (p - c).length() - 10.0;
        let pocket = (p - (c + DVec3::splat(8.0))).length() - 2.0;
        let outside_body = [6.5 - p.x, p.x - 32.0, 3.0 - p.y, p.y - 32.0, 3.0 - p.z, p.z - 32.0]
            .into_iter()
            .fold(f64::NEG_INFINITY, f64::max);
        lumen.min(pocket).min(-outside_body)
    });
    let mesh = mesh_of(&scan);
    assert_closed_manifold(&stats(&mesh), 2);
    for v in 0..mesh.vertex_count() as u32 {
        let r = (mesh.position(v) - c).length();
        assert!((r - 10.0).abs() < 0.6, "vertex {v} at {r} mm from the lumen centre");
    }
}

#[test]
fn lumen_through_the_border_gives_an_open_tube() {
    let g = Geometry::axis_aligned(DVec3::ZERO, DVec3::ONE).unwrap();
    let scan = scan_of([24, 24, 20], g, 1.0, |p| DVec3::new(p.x - 11.5, p.y - 11.5, 0.0).length() - 6.0);
    let seed = SegmentParams { seed: Seed::Voxel([12, 12, 10]), ..SegmentParams::default() };
    let lumen = segment(&scan, &seed).unwrap();
    let s = stats(&extract_surface(&scan, &lumen, &MeshParams::default()).unwrap());
    assert!(s.boundary_edges > 0, "{s:?}");
    assert_eq!((s.nonmanifold_edges, s.misoriented_edges, s.components), (0, 0, 1), "{s:?}");
    // An open tube is an annulus: V - E + F = 0.
    assert_eq!(s.euler, 0);
}

/// A tiny xorshift generator, so the random fields are the same on every run.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        self.0
    }
}

#[test]
fn random_fields_give_closed_consistent_manifolds() {
    // White noise is the worst case for marching cubes: every ambiguous face and cell configuration occurs.
    let g = Geometry::new(DVec3::ZERO, DVec3::new(1.0, 1.3, 0.9), oblique_rotation()).unwrap();
    let mut rng = Rng(0x9e37_79b9_7f4a_7c15);
    let mut meshed = 0;
    for round in 0..40 {
        let scan = Volume::from_fn([14, 13, 12], g, |[i, j, k]| {
            let core = (3..11).contains(&i) && (3..10).contains(&j) && (3..9).contains(&k);
            if core { (rng.next() % 1041) as i16 - 1000 } else { 40 }
        })
        .unwrap();
        let air = scan.map(|&v| u8::from(v < -800));
        let Ok(lumen) = LumenMask::from_mask(&air, Connectivity::Six) else { continue };
        // Noise makes many small pieces: keep them all, they are what is tested.
        let params = MeshParams { min_piece_area_mm2: 0.0, ..MeshParams::default() };
        let s = stats(&extract_surface(&scan, &lumen, &params).unwrap());
        assert_eq!(
            (s.boundary_edges, s.nonmanifold_edges, s.misoriented_edges),
            (0, 0, 0),
            "round {round}: {s:?}"
        );
        assert!(s.enclosed_volume_mm3 > 0.0, "round {round}: {s:?}");
        meshed += 1;
    }
    assert!(meshed >= 30, "only {meshed} random fields had a lumen");
}

#[test]
fn same_output_on_one_and_two_threads() {
    let g = Geometry::axis_aligned(DVec3::ZERO, DVec3::new(0.9, 1.0, 1.1)).unwrap();
    let dims = [40, 36, 60];
    let c = centre(dims, &g);
    let scan = scan_of(dims, g, 1.1, |p| {
        // A bent, capped tube of changing radius, long in k so it spans several slabs.
        let q = p - c;
        let tube =
            DVec3::new(q.x - 6.0 * (q.z / 12.0).sin(), q.y, 0.0).length() - (7.0 + 2.0 * (q.z / 7.0).cos());
        tube.max(q.z.abs() - 28.0)
    });
    let lumen = lumen_of(&scan);
    let run = |threads| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| {
                extract_surface(
                    &scan,
                    &lumen,
                    &MeshParams { smoothing_iterations: 3, ..MeshParams::default() },
                )
            })
            .unwrap()
    };
    let one = run(1);
    assert_eq!(one, run(2));
    assert_closed_manifold(&stats(&one), 2);
}

#[test]
fn smoothing_reduces_noise_and_keeps_the_shape() {
    let g = Geometry::axis_aligned(DVec3::ZERO, DVec3::ONE).unwrap();
    let dims = [40, 40, 40];
    let c = centre(dims, &g);
    let mut rng = Rng(7);
    let clean = scan_of(dims, g, 1.0, ball(c, 14.0));
    let noisy = clean.map(|&v| v + (rng.next() % 121) as i16 - 60);
    let lumen = lumen_of(&clean);
    let r = 14.0 + iso_offset(ISO, 1.0);
    let radial_rms = |m: &SurfaceMesh| {
        let sum: f64 = (0..m.vertex_count() as u32).map(|v| ((m.position(v) - c).length() - r).powi(2)).sum();
        (sum / m.vertex_count() as f64).sqrt()
    };
    let rough = extract_surface(&noisy, &lumen, &MeshParams::default()).unwrap();
    let params = MeshParams { smoothing_iterations: 10, ..MeshParams::default() };
    let smooth = extract_surface(&noisy, &lumen, &params).unwrap();
    assert!(
        radial_rms(&smooth) < 0.7 * radial_rms(&rough),
        "{} vs {}",
        radial_rms(&smooth),
        radial_rms(&rough)
    );
    let s = stats(&smooth);
    assert_closed_manifold(&s, 2);
    assert_within("smoothed ball volume", s.enclosed_volume_mm3, 4.0 / 3.0 * PI * r.powi(3), 0.02);
}

#[test]
fn a_lone_sub_iso_voxel_of_the_wall_is_dropped_and_counted() {
    let g = Geometry::axis_aligned(DVec3::ZERO, DVec3::ONE).unwrap();
    let dims = [24, 24, 24];
    // An air cube in tissue, and one wall voxel at -600 HU (below iso, above the -800 HU air threshold)
    // touching the cube only at a corner: in the lumen's shell, but meeting the inside region only at a
    // point, so marching cubes closes a separate speck around it.
    let air = |i: usize| (8..16).contains(&i);
    let mut scan =
        Volume::from_fn(dims, g, |[i, j, k]| if air(i) && air(j) && air(k) { -1000 } else { 40 }).unwrap();
    let lumen = lumen_of(&scan);
    let at = scan.linear_index([7, 7, 7]);
    scan.as_slice_mut()[at] = -600;
    let with =
        extract(&scan, &lumen, &MeshParams { min_piece_area_mm2: 0.0, ..MeshParams::default() }).unwrap();
    assert_eq!(stats(&with.mesh).components, 2, "the speck is there when nothing is dropped");
    assert_eq!(with.dropped.pieces, 0);
    let without = extract(&scan, &lumen, &MeshParams::default()).unwrap();
    let s = stats(&without.mesh);
    assert_closed_manifold(&s, 2);
    assert_eq!(without.dropped.pieces, 1);
    assert_eq!(without.dropped.triangles, with.mesh.triangle_count() - without.mesh.triangle_count());
    assert!(without.dropped.area_mm2 > 0.1 && without.dropped.area_mm2 < 4.0, "{:?}", without.dropped);
    assert_eq!(s.vertices, without.mesh.positions().iter().len(), "no unused vertex is kept");
}

#[test]
fn on_a_noisy_wall_the_pieces_joined_through_vertices_are_those_joined_through_edges() {
    // An air cube in tissue whose one-voxel shell reads scattered values across the iso level (bumps,
    // ambiguous cells), with lone tissue voxels scattered through the air, some touching at an edge or a
    // corner: each a speck of its own or joined to its neighbours, as marching cubes decides. The stage
    // finds pieces through shared vertices (as `stats` counts components), not the triangle adjacency.
    let g = Geometry::axis_aligned(DVec3::ZERO, DVec3::ONE).unwrap();
    let air = |i: usize| (6..34).contains(&i);
    let hash = |i: usize, j: usize, k: usize| {
        let mixed = (i as u64 * 73_856_093) ^ (j as u64 * 19_349_663) ^ (k as u64 * 83_492_791);
        mixed.wrapping_mul(0x9e37_79b9) >> 7
    };
    let scan = Volume::from_fn([40, 40, 40], g, |[i, j, k]| {
        let h = hash(i, j, k);
        match (air(i) && air(j) && air(k), h % 40) {
            (true, 0) => 40,
            (true, _) => -1000,
            (false, _) => -750 + (h % 800) as i16,
        }
    })
    .unwrap();
    let lumen = lumen_of(&scan);
    let keep_all = MeshParams { min_piece_area_mm2: 0.0, ..MeshParams::default() };
    let all = extract(&scan, &lumen, &keep_all).unwrap().mesh;
    // Edge-joined triangles share vertices, so the vertex-joined pieces can only be fewer: as many means
    // the same pieces.
    let by_edges = connected_pieces(&all, |_| 0);
    assert_eq!(stats(&all).components, by_edges.count());
    let mut area = vec![0.0; by_edges.count()];
    for (t, &p) in by_edges.piece.iter().enumerate() {
        area[p as usize] += all.face_area_vector(t).length() / 2.0;
    }
    let specks = area.iter().filter(|&&a| a < MeshParams::default().min_piece_area_mm2).count();
    assert!(specks >= 5, "the scattered voxels make specks: {specks} of {} pieces", area.len());
    let dropped = extract(&scan, &lumen, &MeshParams::default()).unwrap().dropped;
    assert_eq!(dropped.pieces, specks);
}

#[test]
fn bad_inputs_are_named() {
    let g = Geometry::axis_aligned(DVec3::ZERO, DVec3::ONE).unwrap();
    let dims = [20, 20, 20];
    let scan = scan_of(dims, g, 1.0, ball(centre(dims, &g), 6.0));
    let lumen = lumen_of(&scan);
    let bigger = scan_of([21, 20, 20], g, 1.0, ball(centre(dims, &g), 6.0));
    let e = extract_surface(&bigger, &lumen, &MeshParams::default()).unwrap_err();
    assert!(matches!(e, MeshError::GridMismatch { .. }), "{e}");
    let moved =
        Volume::from_vec(dims, scan.as_slice().to_vec(), g.with_spacing(DVec3::splat(1.1)).unwrap()).unwrap();
    let e = extract_surface(&moved, &lumen, &MeshParams::default()).unwrap_err();
    assert!(matches!(e, MeshError::GeometryMismatch { .. }), "{e}");
    let nan = MeshParams { iso_hu: f64::NAN, ..MeshParams::default() };
    assert!(matches!(extract_surface(&scan, &lumen, &nan), Err(MeshError::IsoNotFinite(_))));
    let below_air = MeshParams { iso_hu: -2000.0, ..MeshParams::default() };
    let e = extract_surface(&scan, &lumen, &below_air).unwrap_err();
    assert_eq!(e, MeshError::NoSurface { iso_hu: -2000.0, inside_voxels: 0 });
    // One voxel thick: no cells, so no surface, whatever the voxels say.
    let flat =
        Volume::from_fn(
            [12, 1, 12],
            g,
            |[i, _, k]| if (3..9).contains(&i) && (3..9).contains(&k) { -1000 } else { 40 },
        )
        .unwrap();
    let flat_lumen = LumenMask::from_mask(&flat.map(|&v| u8::from(v < 0)), Connectivity::Six).unwrap();
    let e = extract_surface(&flat, &flat_lumen, &MeshParams::default()).unwrap_err();
    assert!(matches!(e, MeshError::NoSurface { inside_voxels: 36, .. }), "{e}");
    let e = extract_surface(&scan, &lumen, &MeshParams { min_piece_area_mm2: -1.0, ..MeshParams::default() });
    assert!(matches!(e, Err(MeshError::BadMinPieceArea(_))));
    let e = extract_surface(&scan, &lumen, &MeshParams { min_piece_area_mm2: 1e6, ..MeshParams::default() });
    assert!(matches!(e, Err(MeshError::OnlySpecks { pieces: 1, .. })), "{e:?}");
    let tight = MeshParams { max_triangles: 10, ..MeshParams::default() };
    let e = extract_surface(&scan, &lumen, &tight).unwrap_err();
    assert_eq!(e, MeshError::TooManyTriangles { limit: 10 });
    assert!(e.to_string().contains("10 triangles"));
}
