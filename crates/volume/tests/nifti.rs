//! NIfTI-1 reading and writing: round trips, geometry conventions, files built by hand from the
//! specification, and one test per kind of hostile input.
#![allow(clippy::unwrap_used)]

use std::io::Write;
use std::path::PathBuf;

use flate2::Compression;
use flate2::write::GzEncoder;
use flyover_volume::{
    Geometry, GeometryError, NiftiError, NiftiTransform, ReadLimits, Volume, Voxel, read_nifti,
    read_nifti_from, read_nifti_with, write_nifti, write_nifti_to,
};
use glam::{DMat3, DVec3};

// ---------------------------------------------------------------------------------------------------
// Helpers

/// A fresh, empty folder for one test's files.
fn scratch(test: &str) -> PathBuf {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("nifti").join(test);
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn limits() -> ReadLimits {
    ReadLimits::default()
}

fn read_bytes<T: Voxel>(bytes: &[u8]) -> Result<Volume<T>, NiftiError> {
    read_nifti_from(bytes, "test.nii", &limits())
}

fn gzip(bytes: &[u8]) -> Vec<u8> {
    let mut e = GzEncoder::new(Vec::new(), Compression::default());
    e.write_all(bytes).unwrap();
    e.finish().unwrap()
}

/// An oblique rotation: about 17° and -11° tilts, nowhere near a 180° turn, so the quaternion is
/// well conditioned.
fn oblique_rotation() -> DMat3 {
    DMat3::from_rotation_z(0.3) * DMat3::from_rotation_x(-0.2) * DMat3::from_rotation_y(0.1)
}

/// Oblique, non-unit anisotropic spacing, and the k axis reflected (determinant -1).
fn reflected_geometry() -> Geometry {
    let r = oblique_rotation();
    let direction = DMat3::from_cols(r.x_axis, r.y_axis, -r.z_axis);
    assert!(direction.determinant() < 0.0);
    Geometry::new(DVec3::new(-120.25, 35.5, 905.0), DVec3::new(0.74, 0.81, 2.5), direction).unwrap()
}

fn rotated_geometry() -> Geometry {
    Geometry::new(DVec3::new(88.0, -140.5, -612.75), DVec3::new(0.6, 0.6, 1.25), oblique_rotation()).unwrap()
}

fn ct_like(geometry: Geometry) -> Volume<i16> {
    Volume::from_fn([7, 5, 4], geometry, |[i, j, k]| {
        (i as i16 * 613 - j as i16 * 97 + k as i16 * 1999) - 1024
    })
    .unwrap()
}

fn mask_like(geometry: Geometry) -> Volume<u8> {
    Volume::from_fn([6, 9, 3], geometry, |[i, j, k]| u8::from((i + 2 * j + k) % 3 == 0) * (1 + k as u8))
        .unwrap()
}

/// Geometries equal to the precision a NIfTI header (`f32`) keeps.
fn assert_geometry_close(a: &Geometry, b: &Geometry, tolerance: f64) {
    let close = |x: DVec3, y: DVec3| (x - y).abs().max_element() <= tolerance;
    assert!(close(a.origin(), b.origin()), "origin {:?} vs {:?}", a.origin(), b.origin());
    assert!(close(a.spacing(), b.spacing()), "spacing {:?} vs {:?}", a.spacing(), b.spacing());
    assert!(
        a.direction().abs_diff_eq(b.direction(), tolerance),
        "direction {:?} vs {:?}",
        a.direction(),
        b.direction()
    );
}

fn to_bytes<T: Voxel>(vol: &Volume<T>) -> Vec<u8> {
    let mut out = Vec::new();
    write_nifti_to(vol, &mut out).unwrap();
    out
}

/// A NIfTI-1 header built field by field from the specification (`nifti1.h`), independently of the
/// crate's writer. Byte offsets used:
///
/// | field       | offset | type    |   | field        | offset | type    |
/// |-------------|--------|---------|---|--------------|--------|---------|
/// | sizeof_hdr  | 0      | i32     |   | xyzt_units   | 123    | u8      |
/// | dim[8]      | 40     | i16 × 8 |   | qform_code   | 252    | i16     |
/// | datatype    | 70     | i16     |   | sform_code   | 254    | i16     |
/// | bitpix      | 72     | i16     |   | quatern_b..d | 256    | f32 × 3 |
/// | pixdim[8]   | 76     | f32 × 8 |   | qoffset_x..z | 268    | f32 × 3 |
/// | vox_offset  | 108    | f32     |   | srow_x/y/z   | 280    | f32 × 4 each, rows 16 bytes apart |
/// | scl_slope   | 112    | f32     |   | magic        | 344    | "n+1\0" |
/// | scl_inter   | 116    | f32     |   | extension    | 348    | 4 zero bytes, data at 352 |
struct Hand {
    bytes: Vec<u8>,
    big_endian: bool,
}

impl Hand {
    /// 3D, given datatype, pixdim 1, no transforms, vox_offset 352.
    fn new(dims: [i16; 3], datatype: i16, bitpix: i16, big_endian: bool) -> Self {
        let mut h = Hand { bytes: vec![0; 352], big_endian };
        h.i32(0, 348);
        for (a, v) in [3, dims[0], dims[1], dims[2], 1, 1, 1, 1].into_iter().enumerate() {
            h.i16(40 + 2 * a, v);
        }
        h.i16(70, datatype);
        h.i16(72, bitpix);
        h.pixdim([1.0, 1.0, 1.0, 1.0]);
        h.f32(108, 352.0);
        h.bytes[123] = 2; // mm
        h.bytes[344..348].copy_from_slice(b"n+1\0");
        h
    }

    fn put(&mut self, at: usize, mut le: Vec<u8>) {
        if self.big_endian {
            le.reverse();
        }
        self.bytes[at..at + le.len()].copy_from_slice(&le);
    }
    fn i16(&mut self, at: usize, v: i16) {
        self.put(at, v.to_le_bytes().to_vec());
    }
    fn i32(&mut self, at: usize, v: i32) {
        self.put(at, v.to_le_bytes().to_vec());
    }
    fn f32(&mut self, at: usize, v: f32) {
        self.put(at, v.to_le_bytes().to_vec());
    }
    /// pixdim[0] (qfac) and pixdim[1..=3] (spacing).
    fn pixdim(&mut self, p: [f32; 4]) {
        for (a, v) in p.into_iter().enumerate() {
            self.f32(76 + 4 * a, v);
        }
    }
    fn sform(&mut self, code: i16, rows: [[f32; 4]; 3]) {
        self.i16(254, code);
        for (r, row) in rows.iter().enumerate() {
            for (c, &v) in row.iter().enumerate() {
                self.f32(280 + 16 * r + 4 * c, v);
            }
        }
    }
    fn qform(&mut self, code: i16, bcd: [f32; 3], offset: [f32; 3]) {
        self.i16(252, code);
        for (a, v) in bcd.into_iter().chain(offset).enumerate() {
            self.f32(256 + 4 * a, v);
        }
    }
    /// The whole file: header, then `data` (already in the file's byte order).
    fn file(&self, data: &[u8]) -> Vec<u8> {
        [self.bytes.as_slice(), data].concat()
    }
}

/// Values encoded in the given byte order.
fn i16_bytes(values: &[i16], big_endian: bool) -> Vec<u8> {
    values.iter().flat_map(|v| if big_endian { v.to_be_bytes() } else { v.to_le_bytes() }).collect()
}

/// A typical header from a DICOM converter for an axial CT: sform and qform both scanner anatomical,
/// voxel axes along -R, -A, +S (i.e. along +L, +P, +S: LPS storage order), 0.7 × 0.7 × 2.5 mm.
fn scanner_header(big_endian: bool) -> Hand {
    let mut h = Hand::new([3, 2, 2], 4, 16, big_endian);
    h.pixdim([1.0, 0.7, 0.7, 2.5]);
    h.sform(1, [[-0.7, 0.0, 0.0, 180.5], [0.0, -0.7, 0.0, 170.25], [0.0, 0.0, 2.5, -400.0]]);
    // Rotation diag(-1, -1, 1) is a half turn about z: quaternion (a, b, c, d) = (0, 0, 0, 1).
    h.qform(1, [0.0, 0.0, 1.0], [180.5, 170.25, -400.0]);
    h
}

// ---------------------------------------------------------------------------------------------------
// Round trips

fn round_trip<T: Voxel + PartialEq + std::fmt::Debug>(vol: &Volume<T>, file: &str) {
    let dir = scratch(&format!("round_trip_{}", file.replace('.', "_")));
    let path = dir.join(file);
    write_nifti(vol, &path).unwrap();
    let back: Volume<T> = read_nifti(&path).unwrap();
    assert_eq!(back.dims(), vol.dims());
    assert_eq!(back.as_slice(), vol.as_slice());
    // f32 header fields: ~1e-7 relative, so 1e-4 mm at ~900 mm from the isocentre.
    assert_geometry_close(back.geometry(), vol.geometry(), 1e-4);
    assert_eq!(
        back.geometry().direction().determinant().signum(),
        vol.geometry().direction().determinant().signum()
    );
    let names: Vec<_> = std::fs::read_dir(&dir).unwrap().map(|e| e.unwrap().file_name()).collect();
    assert_eq!(names, [file], "no temporary file is left behind");
}

#[test]
fn round_trip_i16_nii_reflected() {
    round_trip(&ct_like(reflected_geometry()), "ct.nii");
}

#[test]
fn round_trip_i16_nii_gz_rotated() {
    round_trip(&ct_like(rotated_geometry()), "ct.nii.gz");
}

#[test]
fn round_trip_u8_nii_rotated() {
    round_trip(&mask_like(rotated_geometry()), "mask.nii");
}

#[test]
fn round_trip_u8_nii_gz_reflected() {
    round_trip(&mask_like(reflected_geometry()), "mask.nii.gz");
}

#[test]
fn round_trip_other_voxel_types() {
    let g = rotated_geometry();
    round_trip(&Volume::from_fn([3, 2, 2], g, |[i, j, k]| (i * 20_000 + j + k) as u16).unwrap(), "u16.nii");
    round_trip(
        &Volume::from_fn([3, 2, 2], g, |[i, j, k]| i as i32 * -70_000 + (j + k) as i32).unwrap(),
        "i32.nii",
    );
    round_trip(
        &Volume::from_fn([3, 2, 2], g, |[i, j, k]| i as f32 * 0.1 - (j + k) as f32).unwrap(),
        "f32.nii",
    );
    round_trip(
        &Volume::from_fn([3, 2, 2], g, |[i, j, k]| i as f64 / 3.0 - (j * k) as f64).unwrap(),
        "f64.nii.gz",
    );
}

#[test]
fn gz_path_is_gzipped_and_output_is_deterministic() {
    let dir = scratch("gz_path_is_gzipped");
    let vol = ct_like(reflected_geometry());
    let (plain, packed) = (dir.join("a.nii"), dir.join("a.nii.gz"));
    write_nifti(&vol, &plain).unwrap();
    write_nifti(&vol, &packed).unwrap();
    let plain_bytes = std::fs::read(&plain).unwrap();
    let packed_bytes = std::fs::read(&packed).unwrap();
    assert_eq!(plain_bytes, to_bytes(&vol));
    assert_eq!(plain_bytes.len(), 352 + vol.len() * 2);
    assert_eq!(&packed_bytes[..2], &[0x1f, 0x8b]);
    write_nifti(&vol, &packed).unwrap();
    assert_eq!(std::fs::read(&packed).unwrap(), packed_bytes, "same volume, same bytes");
}

#[test]
fn gzip_is_detected_by_content_not_name() {
    let dir = scratch("gzip_by_content");
    let vol = mask_like(rotated_geometry());
    let misnamed_gz = dir.join("really_gzip.nii");
    std::fs::write(&misnamed_gz, gzip(&to_bytes(&vol))).unwrap();
    let misnamed_plain = dir.join("really_plain.nii.gz");
    std::fs::write(&misnamed_plain, to_bytes(&vol)).unwrap();
    for path in [misnamed_gz, misnamed_plain] {
        assert_eq!(read_nifti::<u8>(&path).unwrap().as_slice(), vol.as_slice());
    }
}

#[test]
fn writing_replaces_an_existing_file() {
    let dir = scratch("replaces_existing");
    let path = dir.join("out.nii.gz");
    std::fs::write(&path, b"old contents").unwrap();
    let vol = mask_like(rotated_geometry());
    write_nifti(&vol, &path).unwrap();
    assert_eq!(read_nifti::<u8>(&path).unwrap().as_slice(), vol.as_slice());
}

#[test]
fn failed_write_leaves_no_file_behind() {
    let dir = scratch("failed_write");
    // A non-empty folder under the target name: the final rename must fail.
    let target = dir.join("taken.nii");
    std::fs::create_dir(&target).unwrap();
    std::fs::write(target.join("keep"), b"x").unwrap();
    let err = write_nifti(&mask_like(rotated_geometry()), &target).unwrap_err();
    assert!(matches!(err, NiftiError::Io { ref name, .. } if name.contains("taken.nii")), "{err}");
    let names: Vec<_> = std::fs::read_dir(&dir).unwrap().map(|e| e.unwrap().file_name()).collect();
    assert_eq!(names, ["taken.nii"], "the temporary file was removed");
}

// ---------------------------------------------------------------------------------------------------
// Geometry conventions

/// Zeroes `sform_code` (or `qform_code`) of a written file so the reader must use the other transform.
fn with_code_zeroed(mut bytes: Vec<u8>, at: usize) -> Vec<u8> {
    bytes[at..at + 2].copy_from_slice(&[0, 0]);
    bytes
}

#[test]
fn sform_and_qform_written_agree() {
    for geometry in [reflected_geometry(), rotated_geometry()] {
        let bytes = to_bytes(&ct_like(geometry));
        let both = read_bytes::<i16>(&bytes).unwrap();
        let qform_only = read_bytes::<i16>(&with_code_zeroed(bytes.clone(), 254)).unwrap();
        let sform_only = read_bytes::<i16>(&with_code_zeroed(bytes, 252)).unwrap();
        assert_geometry_close(qform_only.geometry(), both.geometry(), 1e-5);
        assert_geometry_close(sform_only.geometry(), both.geometry(), 1e-5);
    }
}

/// Reads little-endian fields of a written header at the specification's offsets.
fn field_f32(bytes: &[u8], at: usize) -> f32 {
    f32::from_le_bytes(bytes[at..at + 4].try_into().unwrap())
}
fn field_i16(bytes: &[u8], at: usize) -> i16 {
    i16::from_le_bytes(bytes[at..at + 2].try_into().unwrap())
}

#[test]
fn written_header_fields_follow_the_specification() {
    let g = Geometry::axis_aligned(DVec3::new(10.0, 20.0, 30.0), DVec3::new(0.5, 0.75, 2.0)).unwrap();
    let bytes = to_bytes(&Volume::from_fn([4, 3, 2], g, |_| 7i16).unwrap());
    assert_eq!(i32::from_le_bytes(bytes[0..4].try_into().unwrap()), 348);
    let dim: Vec<i16> = (0..8).map(|a| field_i16(&bytes, 40 + 2 * a)).collect();
    assert_eq!(dim, [3, 4, 3, 2, 1, 1, 1, 1]);
    assert_eq!((field_i16(&bytes, 70), field_i16(&bytes, 72)), (4, 16));
    let pixdim: Vec<f32> = (0..4).map(|a| field_f32(&bytes, 76 + 4 * a)).collect();
    assert_eq!(pixdim, [1.0, 0.5, 0.75, 2.0]);
    assert_eq!(field_f32(&bytes, 108), 352.0);
    assert_eq!(bytes[123], 2, "xyzt_units = mm");
    assert_eq!((field_i16(&bytes, 252), field_i16(&bytes, 254)), (1, 1));
    // LPS identity is RAS diag(-1, -1, 1): a half turn about z, quaternion (b, c, d) = (0, 0, 1).
    let quatern: Vec<f32> = (0..6).map(|a| field_f32(&bytes, 256 + 4 * a)).collect();
    assert_eq!(quatern, [0.0, 0.0, 1.0, -10.0, -20.0, 30.0]);
    let srow: Vec<f32> = (0..12).map(|a| field_f32(&bytes, 280 + 4 * a)).collect();
    assert_eq!(srow, [-0.5, 0.0, 0.0, -10.0, 0.0, -0.75, 0.0, -20.0, 0.0, 0.0, 2.0, 30.0]);
    assert_eq!(&bytes[344..352], b"n+1\0\0\0\0\0");
    assert_eq!(bytes.len(), 352 + 24 * 2);
    assert_eq!(&bytes[352..354], &7i16.to_le_bytes());
}

#[test]
fn reflection_is_written_as_negative_qfac() {
    let bytes = to_bytes(&ct_like(reflected_geometry()));
    assert_eq!(f32::from_le_bytes(bytes[76..80].try_into().unwrap()), -1.0);
    let bytes = to_bytes(&ct_like(rotated_geometry()));
    assert_eq!(f32::from_le_bytes(bytes[76..80].try_into().unwrap()), 1.0);
}

#[test]
fn scanner_sform_gives_lps_geometry() {
    let h = scanner_header(false);
    let values: Vec<i16> = (0..12).map(|v| v * 10 - 50).collect();
    let vol = read_bytes::<i16>(&h.file(&i16_bytes(&values, false))).unwrap();
    let g = vol.geometry();
    // RAS (180.5, 170.25, -400) is LPS (-180.5, -170.25, -400); axes -R, -A, +S are +L, +P, +S.
    assert_eq!(g.origin(), DVec3::new(-180.5, -170.25, -400.0));
    assert!(g.direction().abs_diff_eq(DMat3::IDENTITY, 1e-12), "{:?}", g.direction());
    assert!((g.spacing() - DVec3::new(0.7, 0.7, 2.5)).abs().max_element() < 1e-6);
    assert_eq!(vol.dims(), [3, 2, 2]);
    assert_eq!(vol.get([2, 1, 1]), Some(&values[11]));
    assert_eq!(vol.get([1, 0, 1]), Some(&values[7]));
    let p = vol.voxel_to_physical([2, 1, 1]);
    assert!((p - DVec3::new(-180.5 + 1.4, -170.25 + 0.7, -397.5)).length() < 1e-5, "{p:?}");
}

#[test]
fn hand_built_qform_with_qfac() {
    // A quarter turn about z: (a, b, c, d) = (cos 45°, 0, 0, sin 45°); RAS columns (0,1,0), (-1,0,0),
    // (0,0,1), the last flipped by qfac = -1.
    let mut h = Hand::new([2, 2, 2], 2, 8, false);
    let s = std::f32::consts::FRAC_1_SQRT_2;
    h.qform(1, [0.0, 0.0, s], [10.0, -20.0, 30.0]);
    h.pixdim([-1.0, 0.5, 0.75, 3.0]);
    let vol = read_bytes::<u8>(&h.file(&[0; 8])).unwrap();
    let g = vol.geometry();
    let expected =
        DMat3::from_cols(DVec3::new(0.0, -1.0, 0.0), DVec3::new(1.0, 0.0, 0.0), DVec3::new(0.0, 0.0, -1.0));
    assert!(g.direction().abs_diff_eq(expected, 1e-6), "{:?}", g.direction());
    assert_eq!(g.origin(), DVec3::new(-10.0, 20.0, 30.0));
    assert_eq!(g.spacing(), DVec3::new(0.5, 0.75, 3.0));
}

#[test]
fn no_transform_means_lps_index_axes_at_zero() {
    let mut h = Hand::new([2, 2, 2], 2, 8, false);
    h.pixdim([0.0, 0.9, 0.8, 2.0]);
    let g = *read_bytes::<u8>(&h.file(&[0; 8])).unwrap().geometry();
    let expected = Geometry::axis_aligned(DVec3::ZERO, DVec3::new(0.9, 0.8, 2.0)).unwrap();
    assert_geometry_close(&g, &expected, 1e-6);
}

#[test]
fn lengths_in_metres_are_converted_to_mm() {
    let mut h = scanner_header(false);
    h.bytes[123] = 1; // metres
    h.sform(1, [[-0.0007, 0.0, 0.0, 0.18], [0.0, -0.0007, 0.0, 0.17], [0.0, 0.0, 0.0025, -0.4]]);
    h.i16(252, 0);
    let g = *read_bytes::<i16>(&h.file(&[0; 24])).unwrap().geometry();
    assert_geometry_close(
        &g,
        &Geometry::axis_aligned(DVec3::new(-180.0, -170.0, -400.0), DVec3::new(0.7, 0.7, 2.5)).unwrap(),
        1e-4,
    );
}

#[test]
fn sheared_sform_falls_back_to_qform() {
    let mut h = scanner_header(false);
    h.sform(1, [[-0.7, 0.3, 0.0, 180.5], [0.0, -0.7, 0.0, 170.25], [0.0, 0.0, 2.5, -400.0]]);
    let g = *read_bytes::<i16>(&h.file(&[0; 24])).unwrap().geometry();
    let expected =
        Geometry::axis_aligned(DVec3::new(-180.5, -170.25, -400.0), DVec3::new(0.7, 0.7, 2.5)).unwrap();
    assert_geometry_close(&g, &expected, 1e-6);
}

#[test]
fn sheared_sform_without_qform_is_an_error() {
    let mut h = scanner_header(false);
    h.sform(1, [[-0.7, 0.3, 0.0, 180.5], [0.0, -0.7, 0.0, 170.25], [0.0, 0.0, 2.5, -400.0]]);
    h.i16(252, 0);
    let err = read_bytes::<i16>(&h.file(&[0; 24])).unwrap_err();
    assert!(
        matches!(
            err,
            NiftiError::Geometry {
                transform: NiftiTransform::Sform,
                source: GeometryError::BadDirection(_),
                ..
            }
        ),
        "{err}"
    );
    assert!(err.to_string().starts_with("test.nii: "), "{err}");
}

#[test]
fn disagreeing_sform_wins_only_as_scanner_anat() {
    // The qform says the scanner header's geometry; the sform is shifted 5 mm along x.
    let mut h = scanner_header(false);
    h.sform(1, [[-0.7, 0.0, 0.0, 185.5], [0.0, -0.7, 0.0, 170.25], [0.0, 0.0, 2.5, -400.0]]);
    let sform_origin = DVec3::new(-185.5, -170.25, -400.0);
    let qform_origin = DVec3::new(-180.5, -170.25, -400.0);
    assert_eq!(read_bytes::<i16>(&h.file(&[0; 24])).unwrap().geometry().origin(), sform_origin);
    // As ITK: an "aligned" (code 2) sform that disagrees with the scanner qform loses.
    h.i16(254, 2);
    assert_eq!(read_bytes::<i16>(&h.file(&[0; 24])).unwrap().geometry().origin(), qform_origin);
}

// ---------------------------------------------------------------------------------------------------
// Independent files: datatypes, byte order, scaling

#[test]
fn big_endian_file_reads() {
    let h = scanner_header(true);
    let values: Vec<i16> = (0..12).map(|v| v * 300 - 1500).collect();
    let vol = read_bytes::<i16>(&h.file(&i16_bytes(&values, true))).unwrap();
    assert_eq!(vol.as_slice(), values.as_slice());
    let little = read_bytes::<i16>(&scanner_header(false).file(&i16_bytes(&values, false))).unwrap();
    assert_eq!(vol.geometry(), little.geometry());
}

#[test]
fn big_endian_float64_reads() {
    let h = Hand::new([2, 1, 1], 64, 64, true);
    let data: Vec<u8> = [1.5f64, -2.25].iter().flat_map(|v| v.to_be_bytes()).collect();
    assert_eq!(read_bytes::<f64>(&h.file(&data)).unwrap().as_slice(), &[1.5, -2.25]);
}

#[test]
fn every_datatype_reads_as_f64() {
    let cases: [(i16, i16, Vec<u8>, [f64; 2]); 8] = [
        (2, 8, vec![7, 250], [7.0, 250.0]),
        (256, 8, vec![0x85, 0x7f], [-123.0, 127.0]),
        (4, 16, [-1024i16, 3071].iter().flat_map(|v| v.to_le_bytes()).collect(), [-1024.0, 3071.0]),
        (512, 16, [0u16, 65535].iter().flat_map(|v| v.to_le_bytes()).collect(), [0.0, 65535.0]),
        (8, 32, [-70_000i32, 5].iter().flat_map(|v| v.to_le_bytes()).collect(), [-70_000.0, 5.0]),
        (768, 32, [4_000_000_000u32, 1].iter().flat_map(|v| v.to_le_bytes()).collect(), [4e9, 1.0]),
        (16, 32, [0.5f32, -3.25].iter().flat_map(|v| v.to_le_bytes()).collect(), [0.5, -3.25]),
        (64, 64, [1e-300f64, 2.5].iter().flat_map(|v| v.to_le_bytes()).collect(), [1e-300, 2.5]),
    ];
    for (datatype, bitpix, data, expected) in cases {
        let h = Hand::new([2, 1, 1], datatype, bitpix, false);
        let vol = read_bytes::<f64>(&h.file(&data)).unwrap();
        assert_eq!(vol.as_slice(), &expected, "datatype {datatype}");
    }
}

#[test]
fn conversion_to_narrower_types_rounds_and_saturates() {
    let h = Hand::new([4, 1, 1], 16, 32, false);
    let data: Vec<u8> = [-1000.0f32, 2.5, 254.6, 1e6].iter().flat_map(|v| v.to_le_bytes()).collect();
    assert_eq!(read_bytes::<u8>(&h.file(&data)).unwrap().as_slice(), &[0, 3, 255, 255]);
    assert_eq!(read_bytes::<i16>(&h.file(&data)).unwrap().as_slice(), &[-1000, 3, 255, i16::MAX]);
}

#[test]
fn scl_slope_and_inter_are_applied() {
    // CT stored unsigned with the DICOM rescale: HU = 1 · v - 1024.
    let mut h = Hand::new([3, 1, 1], 512, 16, false);
    h.f32(112, 1.0);
    h.f32(116, -1024.0);
    let data: Vec<u8> = [0u16, 1024, 4095].iter().flat_map(|v| v.to_le_bytes()).collect();
    assert_eq!(read_bytes::<i16>(&h.file(&data)).unwrap().as_slice(), &[-1024, 0, 3071]);
    h.f32(112, 0.5);
    h.f32(116, 0.25);
    assert_eq!(read_bytes::<f32>(&h.file(&data)).unwrap().as_slice(), &[0.25, 512.25, 2047.75]);
}

#[test]
fn zero_or_non_finite_slope_means_no_scaling() {
    let mut h = Hand::new([2, 1, 1], 4, 16, false);
    let data = i16_bytes(&[-5, 9], false);
    for slope in [0.0, f32::NAN, f32::INFINITY] {
        h.f32(112, slope);
        h.f32(116, 100.0);
        assert_eq!(read_bytes::<i16>(&h.file(&data)).unwrap().as_slice(), &[-5, 9], "slope {slope}");
    }
}

#[test]
fn four_dimensional_header_with_one_volume_reads() {
    let mut h = Hand::new([2, 2, 1], 2, 8, false);
    h.i16(40, 4);
    h.i16(48, 1);
    assert_eq!(read_bytes::<u8>(&h.file(&[1, 2, 3, 4])).unwrap().dims(), [2, 2, 1]);
}

#[test]
fn extension_bytes_before_vox_offset_are_skipped() {
    let mut h = Hand::new([2, 1, 1], 2, 8, false);
    h.f32(108, 368.0);
    let mut data = vec![0u8; 16]; // an (unparsed) extension region
    data.extend([42, 43]);
    assert_eq!(read_bytes::<u8>(&h.file(&data)).unwrap().as_slice(), &[42, 43]);
    assert_eq!(read_bytes::<u8>(&gzip(&h.file(&data))).unwrap().as_slice(), &[42, 43]);
}

// ---------------------------------------------------------------------------------------------------
// Hostile input: one test per problem

fn valid_file() -> Vec<u8> {
    scanner_header(false).file(&[0; 24])
}

#[test]
fn hostile_bad_magic() {
    let mut bytes = valid_file();
    bytes[344..348].copy_from_slice(b"ni1\0");
    let err = read_bytes::<i16>(&bytes).unwrap_err();
    assert!(matches!(err, NiftiError::BadMagic { ref found, .. } if found == "ni1\\x00"), "{err}");
}

#[test]
fn hostile_wrong_sizeof_hdr() {
    for size in [0i32, 540, 347, -348] {
        let mut bytes = valid_file();
        bytes[..4].copy_from_slice(&size.to_le_bytes());
        let err = read_bytes::<i16>(&bytes).unwrap_err();
        assert!(matches!(err, NiftiError::BadHeaderSize { found, .. } if found == size), "{err}");
    }
}

#[test]
fn hostile_truncated_header() {
    for len in [0, 1, 4, 347] {
        let err = read_bytes::<i16>(&valid_file()[..len]).unwrap_err();
        assert!(matches!(err, NiftiError::TruncatedHeader { found, .. } if found == len), "{len}: {err}");
    }
    let err = read_bytes::<i16>(&gzip(&valid_file()[..200])).unwrap_err();
    assert!(matches!(err, NiftiError::TruncatedHeader { found: 200, .. }), "{err}");
}

#[test]
fn hostile_truncated_data() {
    let bytes = valid_file();
    let err = read_bytes::<i16>(&bytes[..bytes.len() - 3]).unwrap_err();
    assert!(matches!(err, NiftiError::TruncatedData { expected_bytes: 24, found_bytes: 21, .. }), "{err}");
}

#[test]
fn hostile_truncated_data_gzip() {
    let bytes = valid_file();
    let err = read_bytes::<i16>(&gzip(&bytes[..bytes.len() - 3])).unwrap_err();
    assert!(matches!(err, NiftiError::TruncatedData { expected_bytes: 24, found_bytes: 21, .. }), "{err}");
}

#[test]
fn hostile_truncated_gzip_stream() {
    let packed = gzip(&to_bytes(&ct_like(rotated_geometry())));
    for cut in [packed.len() - 4, packed.len() / 2, 12] {
        let err = read_bytes::<i16>(&packed[..cut]).unwrap_err();
        assert!(matches!(err, NiftiError::CorruptGzip { .. }), "cut at {cut}: {err}");
    }
}

#[test]
fn hostile_huge_header_with_little_data_allocates_nothing_big() {
    // 1290 × 1290 × 1290 voxels ≈ 2.1e9 ≤ the default limit, as int16 about 4.3 GB, with 24 bytes of data.
    let mut h = scanner_header(false);
    for (a, n) in [1290i16, 1290, 1290].into_iter().enumerate() {
        h.i16(42 + 2 * a, n);
    }
    let bytes = h.file(&[0; 24]);
    let err = read_bytes::<i16>(&bytes).unwrap_err();
    assert!(matches!(err, NiftiError::TruncatedData { found_bytes: 24, .. }), "{err}");
    let err = read_bytes::<i16>(&gzip(&bytes)).unwrap_err();
    assert!(matches!(err, NiftiError::TruncatedData { found_bytes: 24, .. }), "{err}");
}

#[test]
fn hostile_corrupt_gzip() {
    let packed = gzip(&to_bytes(&ct_like(rotated_geometry())));
    // Byte 10 opens the first deflate block (after the 10-byte gzip header); block type 3 is invalid.
    let mut bad_block = packed.clone();
    bad_block[10] |= 0b110;
    // The gzip magic followed by a header that is not one (compression method 0, not 8 = deflate).
    let mut bad_header = packed;
    bad_header[2] = 0;
    for bytes in [bad_block, bad_header, vec![0x1f, 0x8b]] {
        let err = read_bytes::<i16>(&bytes).unwrap_err();
        assert!(matches!(err, NiftiError::CorruptGzip { .. }), "{err}");
    }
}

#[test]
fn hostile_gzip_crc_mismatch() {
    let mut packed = gzip(&valid_file());
    let crc_at = packed.len() - 8;
    packed[crc_at] ^= 1;
    let err = read_bytes::<i16>(&packed).unwrap_err();
    assert!(matches!(err, NiftiError::CorruptGzip { .. }), "{err}");
}

#[test]
fn hostile_zero_or_negative_dimension() {
    for (axis, value) in [(1, 0), (2, -3), (3, i16::MIN)] {
        let mut h = scanner_header(false);
        h.i16(40 + 2 * axis, value);
        let err = read_bytes::<i16>(&h.file(&[0; 24])).unwrap_err();
        assert!(
            matches!(err, NiftiError::BadDimension { axis: a, value: v, .. } if a == axis && v == value),
            "{err}"
        );
    }
}

#[test]
fn hostile_not_three_dimensional() {
    for (dim0, dim4) in [(2, 1), (4, 2), (5, 1), (0, 1), (-3, 1)] {
        let mut h = scanner_header(false);
        h.i16(40, dim0);
        h.i16(48, dim4);
        let err = read_bytes::<i16>(&h.file(&[0; 24])).unwrap_err();
        assert!(matches!(err, NiftiError::NotThreeDimensional { .. }), "{dim0}/{dim4}: {err}");
    }
}

#[test]
fn hostile_too_many_voxels() {
    let mut h = scanner_header(false);
    for (a, n) in [32767i16, 32767, 32767].into_iter().enumerate() {
        h.i16(42 + 2 * a, n);
    }
    let err = read_bytes::<i16>(&h.file(&[0; 24])).unwrap_err();
    assert!(matches!(err, NiftiError::TooManyVoxels { voxels, .. } if voxels == 32767u64.pow(3)), "{err}");
    // And a lowered limit applies to small files too.
    let small = ReadLimits { max_voxels: 11 };
    let err = read_nifti_from::<i16>(&valid_file(), "x", &small).unwrap_err();
    assert!(matches!(err, NiftiError::TooManyVoxels { voxels: 12, limit: 11, .. }), "{err}");
}

#[test]
fn hostile_unsupported_datatype() {
    for code in [0, 1, 32, 128, 1024, 1280, 1536, 2304, -4] {
        let mut bytes = valid_file();
        bytes[70..72].copy_from_slice(&i16::to_le_bytes(code));
        let err = read_bytes::<i16>(&bytes).unwrap_err();
        assert!(matches!(err, NiftiError::UnsupportedDatatype { code: c, .. } if c == code), "{err}");
    }
}

#[test]
fn hostile_bad_spacing_in_qform() {
    for bad in [0.0, -0.7, f32::NAN, f32::INFINITY] {
        let mut h = scanner_header(false);
        h.i16(254, 0);
        h.pixdim([1.0, 0.7, bad, 2.5]);
        let err = read_bytes::<i16>(&h.file(&[0; 24])).unwrap_err();
        assert!(
            matches!(
                err,
                NiftiError::Geometry {
                    transform: NiftiTransform::Qform,
                    source: GeometryError::BadSpacing(_),
                    ..
                }
            ),
            "{bad}: {err}"
        );
    }
}

#[test]
fn hostile_bad_spacing_without_transforms() {
    for bad in [0.0, -1.0, f32::NAN, f32::NEG_INFINITY] {
        let mut h = Hand::new([2, 1, 1], 2, 8, false);
        h.pixdim([1.0, bad, 1.0, 1.0]);
        let err = read_bytes::<u8>(&h.file(&[0; 2])).unwrap_err();
        assert!(
            matches!(
                err,
                NiftiError::Geometry {
                    transform: NiftiTransform::Pixdim,
                    source: GeometryError::BadSpacing(_),
                    ..
                }
            ),
            "{bad}: {err}"
        );
    }
}

#[test]
fn hostile_degenerate_sform() {
    let mut h = scanner_header(false);
    h.i16(252, 0);
    h.sform(1, [[0.0, 0.0, 0.0, 1.0], [0.0, -0.7, 0.0, 1.0], [0.0, 0.0, f32::NAN, 1.0]]);
    let err = read_bytes::<i16>(&h.file(&[0; 24])).unwrap_err();
    assert!(
        matches!(
            err,
            NiftiError::Geometry {
                transform: NiftiTransform::Sform,
                source: GeometryError::BadSpacing(_),
                ..
            }
        ),
        "{err}"
    );
}

#[test]
fn hostile_non_finite_quaternion() {
    let mut h = scanner_header(false);
    h.i16(254, 0);
    h.qform(1, [f32::NAN, 0.0, 1e30], [0.0, 0.0, f32::INFINITY]);
    let err = read_bytes::<i16>(&h.file(&[0; 24])).unwrap_err();
    assert!(matches!(err, NiftiError::Geometry { transform: NiftiTransform::Qform, .. }), "{err}");
}

#[test]
fn hostile_bad_vox_offset() {
    for offset in [0.0, 100.0, 347.0, 352.5, -352.0, f32::NAN, f32::INFINITY] {
        let mut h = scanner_header(false);
        h.f32(108, offset);
        let err = read_bytes::<i16>(&h.file(&[0; 24])).unwrap_err();
        assert!(matches!(err, NiftiError::BadVoxOffset { .. }), "{offset}: {err}");
    }
}

#[test]
fn hostile_vox_offset_beyond_file() {
    let mut h = scanner_header(false);
    h.f32(108, 1e9);
    let bytes = h.file(&[0; 24]);
    let err = read_bytes::<i16>(&bytes).unwrap_err();
    assert!(
        matches!(err, NiftiError::VoxOffsetBeyondEnd { vox_offset: 1_000_000_000, length: 376, .. }),
        "{err}"
    );
    let err = read_bytes::<i16>(&gzip(&bytes)).unwrap_err();
    assert!(
        matches!(err, NiftiError::VoxOffsetBeyondEnd { vox_offset: 1_000_000_000, length: 376, .. }),
        "{err}"
    );
}

#[test]
fn hostile_trailing_data() {
    let mut bytes = valid_file();
    bytes.extend([0; 5]);
    let err = read_bytes::<i16>(&bytes).unwrap_err();
    assert!(matches!(err, NiftiError::TrailingData { expected_bytes: 24, .. }), "{err}");
    let err = read_bytes::<i16>(&gzip(&bytes)).unwrap_err();
    assert!(matches!(err, NiftiError::TrailingData { expected_bytes: 24, .. }), "{err}");
}

#[test]
fn hostile_missing_file_names_the_path() {
    let path = scratch("missing_file").join("nowhere.nii.gz");
    let err = read_nifti::<i16>(&path).unwrap_err();
    assert!(matches!(err, NiftiError::Io { ref name, .. } if name.ends_with("nowhere.nii.gz")), "{err}");
    assert!(err.to_string().contains("nowhere.nii.gz"), "{err}");
}

#[test]
fn hostile_file_errors_name_the_path() {
    let path = scratch("file_errors").join("short.nii");
    std::fs::write(&path, &valid_file()[..100]).unwrap();
    let err = read_nifti_with::<i16>(&path, &limits()).unwrap_err();
    assert!(matches!(err, NiftiError::TruncatedHeader { found: 100, .. }), "{err}");
    assert!(err.to_string().starts_with(&path.display().to_string()), "{err}");
}

#[test]
fn write_into_missing_folder_is_an_io_error() {
    let path = scratch("missing_folder").join("no").join("such").join("out.nii");
    let err = write_nifti(&mask_like(rotated_geometry()), &path).unwrap_err();
    assert!(matches!(err, NiftiError::Io { ref name, .. } if name.ends_with("out.nii")), "{err}");
}

#[test]
fn write_refuses_dimensions_nifti1_cannot_hold() {
    let dir = scratch("too_large");
    let g = Geometry::axis_aligned(DVec3::ZERO, DVec3::ONE).unwrap();
    let vol = Volume::from_fn([40_000, 1, 1], g, |_| 0u8).unwrap();
    let path = dir.join("wide.nii");
    let err = write_nifti(&vol, &path).unwrap_err();
    assert!(matches!(err, NiftiError::TooLargeForNifti { dims: [40_000, 1, 1], .. }), "{err}");
    assert!(!path.exists());
    assert!(matches!(write_nifti_to(&vol, Vec::new()), Err(NiftiError::TooLargeForNifti { .. })));
}
