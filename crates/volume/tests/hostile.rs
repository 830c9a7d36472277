//! Hostile headers for every reader: sizes needing terabytes, zero or negative sizes, spacing 0 /
//! negative / NaN / inf, truncated compressed data, data shorter than the header says, directions that
//! are not rotations. Each must be a typed error, found before anything the header's size would need is
//! allocated. NRRD and MetaImage run one table over both formats (attached and detached); DICOM series
//! are built in memory with `support/dicom.rs`. (NIfTI's hostile cases live in `tests/nifti.rs`.)
#![allow(clippy::unwrap_used)]

mod support;

use std::io::Write;
use std::path::{Path, PathBuf};

use flate2::Compression;
use flate2::write::{GzEncoder, ZlibEncoder};
use flyover_volume::{
    DicomError, DicomOptions, GeometryError, RawImageError, ReadLimits, Volume, read_dicom_series_from,
    read_metaimage_detached_from, read_metaimage_from, read_nrrd_detached_from, read_nrrd_from,
};
use glam::{DMat3, DVec3};
use support::dicom::{self, Element};

// ---------------------------------------------------------------------------------------------------
// NRRD and MetaImage: one table, both formats

/// What a header says about a 12-voxel int16 little-endian image (2 × 2 × 3 unless `sizes` lies).
#[derive(Clone, Copy, Debug)]
struct Spec {
    sizes: &'static str,
    spacing: [f64; 3],
    /// Axis directions, as columns.
    direction: DMat3,
    compressed: bool,
}

const VALID: Spec =
    Spec { sizes: "2 2 3", spacing: [0.5, 0.75, 2.0], direction: DMat3::IDENTITY, compressed: false };

/// What a reader gives.
type Outcome = Result<Volume<i16>, RawImageError>;

/// A format under test: its header for a spec (attached, or naming a data file), its deflate flavour,
/// and its two in-memory readers.
struct Format {
    name: &'static str,
    header: fn(&Spec, Option<&str>) -> String,
    deflate: fn(&[u8]) -> Vec<u8>,
    read: fn(&[u8]) -> Outcome,
    read_detached: fn(&[u8], &[u8]) -> Outcome,
}

const LIMITS: ReadLimits = ReadLimits { max_voxels: flyover_volume::MAX_VOXELS };

const FORMATS: [Format; 2] = [
    Format {
        name: "nrrd",
        header: nrrd_header,
        deflate: gzip,
        read: |b| read_nrrd_from(b, "t.nrrd", &LIMITS),
        read_detached: |h, d| read_nrrd_detached_from(h, d, "t.nhdr", &LIMITS),
    },
    Format {
        name: "metaimage",
        header: metaimage_header,
        deflate: zlib,
        read: |b| read_metaimage_from(b, "t.mha", &LIMITS),
        read_detached: |h, d| read_metaimage_detached_from(h, d, "t.mhd", &LIMITS),
    },
];

/// Rust's float formatting writes NaN and infinities as `NaN` and `inf`, which both readers must refuse.
fn nrrd_header(spec: &Spec, data_file: Option<&str>) -> String {
    let axis = |a: usize| {
        let v = spec.direction.col(a) * spec.spacing[a];
        format!("({},{},{})", v.x, v.y, v.z)
    };
    let encoding = if spec.compressed { "gzip" } else { "raw" };
    let data_file = data_file.map(|f| format!("data file: {f}\n")).unwrap_or_default();
    format!(
        "NRRD0004\ntype: short\ndimension: 3\nspace: left-posterior-superior\nsizes: {}\n\
         space directions: {} {} {}\nendian: little\nencoding: {encoding}\n{data_file}space origin: (1,2,3)\n\n",
        spec.sizes,
        axis(0),
        axis(1),
        axis(2)
    )
}

fn metaimage_header(spec: &Spec, data_file: Option<&str>) -> String {
    let numbers = |v: &[f64]| v.iter().map(f64::to_string).collect::<Vec<_>>().join(" ");
    format!(
        "ObjectType = Image\nNDims = 3\nBinaryData = True\nBinaryDataByteOrderMSB = False\n\
         CompressedData = {}\nTransformMatrix = {}\nOffset = 1 2 3\nElementSpacing = {}\nDimSize = {}\n\
         ElementType = MET_SHORT\nElementDataFile = {}\n",
        if spec.compressed { "True" } else { "False" },
        numbers(&spec.direction.to_cols_array()),
        numbers(&spec.spacing),
        spec.sizes,
        data_file.unwrap_or("LOCAL"),
    )
}

fn gzip(bytes: &[u8]) -> Vec<u8> {
    let mut e = GzEncoder::new(Vec::new(), Compression::default());
    e.write_all(bytes).unwrap();
    e.finish().unwrap()
}

fn zlib(bytes: &[u8]) -> Vec<u8> {
    let mut e = ZlibEncoder::new(Vec::new(), Compression::default());
    e.write_all(bytes).unwrap();
    e.finish().unwrap()
}

/// The 12 voxels, -5 … 6, little endian.
fn voxels() -> Vec<u8> {
    (0..12i16).flat_map(|v| (v - 5).to_le_bytes()).collect()
}

/// What the data that follow the header are, relative to what it describes.
#[derive(Clone, Copy, Debug)]
enum Data {
    Exact,
    /// The last `n` bytes of the (compressed, when the spec says so) stream are missing.
    CutBy(usize),
    /// One byte more than the header describes (before compression).
    OneMore,
    /// One voxel fewer than the header describes, compressed whole (so it decompresses cleanly).
    VoxelShort,
}

fn payload(format: &Format, spec: &Spec, data: Data) -> Vec<u8> {
    let mut raw = voxels();
    match data {
        Data::OneMore => raw.push(7),
        Data::VoxelShort => raw.truncate(raw.len() - 2),
        Data::Exact | Data::CutBy(_) => {}
    }
    let mut bytes = if spec.compressed { (format.deflate)(&raw) } else { raw };
    if let Data::CutBy(n) = data {
        bytes.truncate(bytes.len() - n);
    }
    bytes
}

/// What a case must give.
#[derive(Clone, Copy, Debug)]
enum Expect {
    TooManyVoxels,
    BadSize(usize),
    /// A field that is not three sizes at all.
    NotThreeSizes,
    /// A spacing that is zero or negative (by geometry) or does not parse as finite (by value).
    BadSpacing,
    BadDirection,
    Truncated {
        found_bytes: u64,
    },
    Trailing,
    CorruptCompressed,
    /// The volume reads (a negative NRRD axis vector is a reflection, not a bad spacing).
    Reads,
}

fn matches(expect: Expect, result: &Outcome) -> bool {
    use RawImageError as E;
    let Err(err) = result else { return matches!(expect, Expect::Reads) };
    match expect {
        Expect::TooManyVoxels => matches!(err, E::TooManyVoxels { .. }),
        Expect::BadSize(axis) => matches!(err, E::BadSize { axis: a, .. } if *a == axis),
        Expect::NotThreeSizes => matches!(err, E::BadValue { field: "sizes", .. }),
        Expect::BadSpacing => matches!(
            err,
            E::Geometry { source: GeometryError::BadSpacing(_), .. }
                | E::BadValue { field: "space directions" | "ElementSpacing", .. }
        ),
        Expect::BadDirection => matches!(err, E::Geometry { source: GeometryError::BadDirection(_), .. }),
        Expect::Truncated { found_bytes: f } => {
            matches!(err, E::TruncatedData { found_bytes, .. } if *found_bytes == f)
        }
        Expect::Trailing => matches!(err, E::TrailingData { expected_bytes: 24, .. }),
        Expect::CorruptCompressed => matches!(err, E::CorruptCompressed { .. }),
        Expect::Reads => false,
    }
}

/// One hostile case: how the header and the data lie, and what each format (NRRD, MetaImage) must say.
struct Case {
    what: &'static str,
    spec: Spec,
    data: Data,
    expect: [Expect; 2],
}

fn both(what: &'static str, spec: Spec, data: Data, expect: Expect) -> Case {
    Case { what, spec, data, expect: [expect; 2] }
}

fn cases() -> Vec<Case> {
    let sizes = |sizes| Spec { sizes, ..VALID };
    let spacing = |s: f64| Spec { spacing: [0.5, s, 2.0], ..VALID };
    let direction = |cols: [f64; 9]| Spec { direction: DMat3::from_cols_array(&cols), ..VALID };
    let compressed = Spec { compressed: true, ..VALID };
    use Data::*;
    use Expect::*;
    vec![
        both("valid", VALID, Exact, Reads),
        both("valid, compressed", compressed, Exact, Reads),
        // 10¹⁵ int16 voxels: two petabytes.
        both("terabytes", sizes("100000 100000 100000"), Exact, TooManyVoxels),
        both("u64 overflow", sizes("18446744073709551615 2 2"), Exact, TooManyVoxels),
        both("product overflows u64", sizes("4294967296 4294967296 2"), Exact, TooManyVoxels),
        // Within the voxel limit (4.3 GB as int16) but 24 bytes of data: the buffer grows with the data.
        both("lying but allowed", sizes("1290 1290 1290"), Exact, Truncated { found_bytes: 24 }),
        both("zero size", sizes("0 2 3"), Exact, BadSize(0)),
        both("negative size", sizes("2 -1 3"), Exact, BadSize(1)),
        both("fractional size", sizes("2 2 1e3"), Exact, BadSize(2)),
        both("two sizes", sizes("2 2"), Exact, NotThreeSizes),
        both("zero spacing", spacing(0.0), Exact, BadSpacing),
        both("NaN spacing", spacing(f64::NAN), Exact, BadSpacing),
        both("infinite spacing", spacing(f64::INFINITY), Exact, BadSpacing),
        Case { what: "negative spacing", spec: spacing(-0.75), data: Exact, expect: [Reads, BadSpacing] },
        both(
            "sheared direction",
            direction([1.0, 0.0, 0.0, 0.6, 0.8, 0.3, 0.0, 0.0, 1.0]),
            Exact,
            BadDirection,
        ),
        both(
            "singular direction",
            direction([1.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0]),
            Exact,
            BadDirection,
        ),
        both("data one byte short", VALID, CutBy(1), Truncated { found_bytes: 23 }),
        both("no data at all", VALID, CutBy(24), Truncated { found_bytes: 0 }),
        both("data one byte long", VALID, OneMore, Trailing),
        both("truncated compressed stream", compressed, CutBy(5), CorruptCompressed),
        both("compressed stream a voxel short", compressed, VoxelShort, Truncated { found_bytes: 22 }),
        both("compressed stream a byte long", compressed, OneMore, Trailing),
    ]
}

#[test]
fn hostile_raw_image_headers_are_typed_errors_for_every_format() {
    for case in cases() {
        for (format, expect) in FORMATS.iter().zip(case.expect) {
            let data = payload(format, &case.spec, case.data);
            let attached = [(format.header)(&case.spec, None).into_bytes(), data.clone()].concat();
            let result = (format.read)(&attached);
            assert!(
                matches(expect, &result),
                "{} attached, {}: expected {expect:?}, got {result:?}",
                format.name,
                case.what
            );
            let header = (format.header)(&case.spec, Some("t.raw"));
            let result = (format.read_detached)(header.as_bytes(), &data);
            assert!(
                matches(expect, &result),
                "{} detached, {}: expected {expect:?}, got {result:?}",
                format.name,
                case.what
            );
        }
    }
}

#[test]
fn raw_image_data_file_must_stay_beside_the_header() {
    for format in &FORMATS {
        for name in ["../t.raw", "/etc/t.raw", "sub/../../t.raw"] {
            let header = (format.header)(&VALID, Some(name));
            let result = (format.read_detached)(header.as_bytes(), &voxels());
            assert!(
                matches!(result, Err(RawImageError::Unsupported { .. })),
                "{} {name}: {result:?}",
                format.name
            );
        }
        let header = (format.header)(&VALID, Some("./sub/t.raw"));
        assert!((format.read_detached)(header.as_bytes(), &voxels()).is_ok(), "{}", format.name);
    }
}

#[test]
fn raw_image_valid_case_reads_the_voxels_and_geometry() {
    for format in &FORMATS {
        let bytes = [(format.header)(&VALID, None).into_bytes(), voxels()].concat();
        let v = (format.read)(&bytes).unwrap();
        assert_eq!(v.dims(), [2, 2, 3], "{}", format.name);
        assert_eq!(v.as_slice(), (0..12).map(|v| v - 5).collect::<Vec<i16>>(), "{}", format.name);
        assert_eq!(v.geometry().spacing(), DVec3::from(VALID.spacing), "{}", format.name);
        assert_eq!(v.geometry().origin(), DVec3::new(1.0, 2.0, 3.0), "{}", format.name);
    }
}

// ---------------------------------------------------------------------------------------------------
// DICOM series in memory

/// Three axial slices of 4 × 3 pixels, 2.5 mm apart; `edit` bends slice `at` (0, 1, 2) before writing.
fn series(edit: impl Fn(usize, &mut Vec<Element>)) -> Vec<(PathBuf, Vec<u8>)> {
    [10.0, 12.5, 15.0]
        .iter()
        .enumerate()
        .map(|(at, &z)| {
            let pixels: Vec<i16> = (0..12).map(|p| p * 10 + at as i16).collect();
            let mut elements = dicom::ct_slice("2.25.7", z, 4, 3, &pixels);
            edit(at, &mut elements);
            (PathBuf::from(format!("{at}.dcm")), dicom::file(&elements))
        })
        .collect()
}

/// Bends the middle slice only.
fn middle(edit: impl Fn(&mut Vec<Element>)) -> impl Fn(usize, &mut Vec<Element>) {
    move |at, elements| {
        if at == 1 {
            edit(elements);
        }
    }
}

fn read_series(files: &[(PathBuf, Vec<u8>)]) -> Result<Volume<i16>, DicomError> {
    let files: Vec<(&Path, &[u8])> = files.iter().map(|(p, b)| (p.as_path(), b.as_slice())).collect();
    read_dicom_series_from(Path::new("series"), &files, &DicomOptions::default())
}

/// Replaces the element with `element`'s tag, or inserts it in tag order.
fn set(elements: &mut Vec<Element>, element: Element) {
    match elements.binary_search_by_key(&element.tag, |e| e.tag) {
        Ok(at) => elements[at] = element,
        Err(at) => elements.insert(at, element),
    }
}

/// Sets one attribute of every slice (a grid attribute must agree across slices to get past the grid
/// check and reach the geometry).
fn series_with(element: Element) -> Vec<(PathBuf, Vec<u8>)> {
    series(|_, elements| set(elements, element.clone()))
}

const ROWS: (u16, u16) = (0x0028, 0x0010);
const COLUMNS: (u16, u16) = (0x0028, 0x0011);
const PIXEL_SPACING: (u16, u16) = (0x0028, 0x0030);
const ORIENTATION: (u16, u16) = (0x0020, 0x0037);
const PIXEL_DATA: (u16, u16) = (0x7fe0, 0x0010);

#[test]
fn dicom_series_in_memory_reads() {
    let v = read_series(&series(|_, _| {})).unwrap();
    assert_eq!(v.dims(), [4, 3, 3]);
    assert_eq!(v.geometry().spacing(), DVec3::new(0.5, 0.75, 2.5));
    assert_eq!(v.geometry().origin(), DVec3::new(-10.0, -20.0, 10.0));
    // Rescale intercept -1024; slice k holds p * 10 + k.
    assert_eq!(v.get([1, 2, 1]), Some(&(9 * 10 + 1 - 1024)));
    // Paths order nothing: slices are placed by position, whatever order they are handed in.
    let mut reversed = series(|_, _| {});
    reversed.reverse();
    assert_eq!(read_series(&reversed).unwrap(), v);
}

#[test]
fn dicom_terabytes_refused_before_allocating() {
    // 65535² pixels × 3 slices ≈ 1.3e10 voxels, 26 GB as int16, with 24 bytes of pixel data each.
    let files = series(|_, elements| {
        set(elements, dicom::ushort(ROWS, u16::MAX));
        set(elements, dicom::ushort(COLUMNS, u16::MAX));
    });
    let err = read_series(&files).unwrap_err();
    assert!(matches!(err, DicomError::TooManyVoxels { voxels, .. } if voxels == 3 * 65535 * 65535), "{err}");
}

#[test]
fn dicom_zero_or_negative_sizes() {
    let zero = read_series(&series_with(dicom::ushort(ROWS, 0))).unwrap_err();
    assert!(matches!(zero, DicomError::BadAttribute { attribute: "Rows", .. }), "{zero}");
    // -1 as a signed short where Rows belongs.
    let negative = Element { tag: COLUMNS, vr: *b"SS", value: (-1i16).to_le_bytes().to_vec() };
    let err = read_series(&series_with(negative)).unwrap_err();
    assert!(matches!(err, DicomError::BadAttribute { attribute: "Columns", .. }), "{err}");
}

#[test]
fn dicom_bad_spacing() {
    for bad in ["0\\0.5", "-0.75\\0.5"] {
        let err = read_series(&series_with(dicom::text(PIXEL_SPACING, b"DS", bad))).unwrap_err();
        assert!(
            matches!(err, DicomError::Geometry { source: GeometryError::BadSpacing(_), .. }),
            "{bad}: {err}"
        );
    }
    for bad in ["nan\\0.5", "0.75\\inf", "0.75", "x\\y"] {
        let err = read_series(&series_with(dicom::text(PIXEL_SPACING, b"DS", bad))).unwrap_err();
        assert!(matches!(err, DicomError::BadAttribute { attribute: "PixelSpacing", .. }), "{bad}: {err}");
    }
}

#[test]
fn dicom_orientation_that_is_not_a_rotation() {
    // Row and column not perpendicular; both scaled by 2; NaN.
    for bad in ["1\\0\\0\\0.6\\0.8\\0", "2\\0\\0\\0\\2\\0"] {
        let err = read_series(&series_with(dicom::text(ORIENTATION, b"DS", bad))).unwrap_err();
        assert!(
            matches!(err, DicomError::Geometry { source: GeometryError::BadDirection(_), .. }),
            "{bad}: {err}"
        );
    }
    let err = read_series(&series_with(dicom::text(ORIENTATION, b"DS", "1\\0\\0\\0\\nan\\0"))).unwrap_err();
    assert!(matches!(err, DicomError::BadAttribute { attribute: "ImageOrientationPatient", .. }), "{err}");
}

#[test]
fn dicom_pixel_data_shorter_than_rows_times_columns() {
    let short = Element { tag: PIXEL_DATA, vr: *b"OW", value: vec![0; 22] };
    let err = read_series(&series(middle(|e| set(e, short.clone())))).unwrap_err();
    assert!(matches!(err, DicomError::Unreadable { ref file, .. } if file.ends_with("1.dcm")), "{err}");
    let err = read_series(&series(middle(|e| e.retain(|el| el.tag != PIXEL_DATA)))).unwrap_err();
    assert!(matches!(err, DicomError::Unreadable { ref file, .. } if file.ends_with("1.dcm")), "{err}");
}

#[test]
fn dicom_truncated_files() {
    let whole = series(|_, _| {});
    for keep in [140, 400, whole[1].1.len() - 5] {
        let mut files = whole.clone();
        files[1].1.truncate(keep);
        let result = read_series(&files);
        assert!(
            matches!(result, Err(DicomError::Unreadable { ref file, .. }) if file.ends_with("1.dcm")),
            "{keep}: {result:?}"
        );
    }
    // Cut inside the preamble: not a DICOM file at all, so skipped like any stray file; the two slices
    // left make a volume with their own 5 mm step (two slices cannot show a gap).
    let mut files = whole;
    files[1].1.truncate(100);
    let v = read_series(&files).unwrap();
    assert_eq!((v.dims(), v.geometry().spacing().z), ([4, 3, 2], 5.0));
}

#[test]
fn dicom_element_claiming_gigabytes_is_refused_before_parsing() {
    // A private OB element of 4 bytes whose length field is rewritten to claim 4 GiB - 16.
    let private = Element { tag: (0x0011, 0x0010), vr: *b"OB", value: vec![1, 2, 3, 4] };
    let mut files = series(middle(|e| set(e, private.clone())));
    let bytes = &mut files[1].1;
    let header = [0x11, 0x00, 0x10, 0x00, b'O', b'B', 0, 0];
    let at = bytes.windows(8).position(|w| w == header).unwrap() + 8;
    bytes[at..at + 4].copy_from_slice(&0xffff_fff0u32.to_le_bytes());
    let err = read_series(&files).unwrap_err();
    assert!(
        matches!(&err, DicomError::Unreadable { file, message } if file.ends_with("1.dcm") && message.contains("claims 4294967280 bytes")),
        "{err}"
    );
}
