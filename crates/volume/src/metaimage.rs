//! MetaImage (`.mha` with `ElementDataFile = LOCAL`, `.mhd` with a detached `.raw`/`.zraw`) reading.
//!
//! # What is read
//! `Key = Value` lines up to `ElementDataFile`, which must come last; the voxels follow it in the same
//! file (`LOCAL`) or sit in the named file beside the header. `NDims = 3`; `DimSize`; `ElementType`
//! `MET_CHAR` … `MET_DOUBLE` (scalar only: `ElementNumberOfChannels`, if given, is 1);
//! `BinaryDataByteOrderMSB` (or `ElementByteOrderMSB`); `CompressedData` (zlib, or gzip told apart by its
//! magic bytes) with `CompressedDataSize`, when given, checked against the bytes there are;
//! `ElementSpacing` (or `ElementSize`); `Offset` (or `Position`, `Origin`); `TransformMatrix` (or
//! `Rotation`, `Orientation`), nine numbers listing the direction of the `i`, `j` and `k` axes in turn,
//! as ITK writes it.
//!
//! MetaImage coordinates are LPS whatever `AnatomicalOrientation` says: that field names the anatomical
//! direction of each *index* axis (e.g. `RAI`), is derived from the matrix by writers, and is ignored
//! here as it is by ITK's reader.
//!
//! Refused with a [`RawImageError`] naming the file: other dimensions, ASCII data, vector or array
//! element types, `HeaderSize`, lists of data files, data files outside the header's folder (absolute or with `..`); zero, negative or non-integer sizes; spacings that
//! are zero, NaN or infinite; matrices that are not a rotation or reflection; data shorter or longer
//! than the header says; compressed data that do not decompress.

use std::fs::File;
use std::io::{BufRead, BufReader, Read};
use std::path::Path;

use glam::{DMat3, DVec3};

use crate::element::ElementType;
use crate::rawimage::{
    DataFile, Fields, Payload, RawImageError, read_header, read_payload, stays_beside_header,
};
use crate::{Geometry, ReadLimits, Volume, Voxel};

/// MetaIO's element type names (`MET_LONG` is 4 bytes there, as in MetaIO's own size table).
const TYPE_NAMES: [(&str, ElementType); 14] = [
    ("MET_CHAR", ElementType::I8),
    ("MET_UCHAR", ElementType::U8),
    ("MET_SHORT", ElementType::I16),
    ("MET_USHORT", ElementType::U16),
    ("MET_INT", ElementType::I32),
    ("MET_UINT", ElementType::U32),
    ("MET_LONG", ElementType::I32),
    ("MET_ULONG", ElementType::U32),
    ("MET_LONG_LONG", ElementType::I64),
    ("MET_ULONG_LONG", ElementType::U64),
    ("MET_FLOAT", ElementType::F32),
    ("MET_DOUBLE", ElementType::F64),
    ("MET_INT8", ElementType::I8),
    ("MET_UINT8", ElementType::U8),
];

/// Reads a `.mha` or `.mhd` file (and its data file) into voxels of type `T`, with the default limits.
pub fn read_metaimage<T: Voxel>(path: &Path) -> Result<Volume<T>, RawImageError> {
    read_metaimage_with(path, &ReadLimits::default())
}

/// Reads a `.mha` or `.mhd` file (and its data file) into voxels of type `T`, under the given limits.
pub fn read_metaimage_with<T: Voxel>(path: &Path, limits: &ReadLimits) -> Result<Volume<T>, RawImageError> {
    let name = path.display().to_string();
    let file = File::open(path).map_err(|source| RawImageError::Io { name: name.clone(), source })?;
    read_stream(BufReader::new(file), &name, limits, DataFile::Beside(path.parent().unwrap_or(Path::new(""))))
}

/// Reads a MetaImage with `ElementDataFile = LOCAL` held in memory; `name` labels errors. Fuzz-friendly:
/// any input gives a volume or a [`RawImageError`], never a panic, and allocations stay within `limits`.
pub fn read_metaimage_from<T: Voxel>(
    bytes: &[u8],
    name: &str,
    limits: &ReadLimits,
) -> Result<Volume<T>, RawImageError> {
    read_stream(bytes, name, limits, DataFile::Missing)
}

/// Reads a detached MetaImage held in memory: `header` is the `.mhd` text and `data` the bytes of the data
/// file its `ElementDataFile` names (whatever it calls it); `name` labels errors. A `LOCAL` header reads as
/// [`read_metaimage_from`] reads it, and `data` are not looked at. Fuzz-friendly, as
/// [`read_metaimage_from`].
pub fn read_metaimage_detached_from<T: Voxel>(
    header: &[u8],
    data: &[u8],
    name: &str,
    limits: &ReadLimits,
) -> Result<Volume<T>, RawImageError> {
    read_stream(header, name, limits, DataFile::Bytes(data))
}

fn read_stream<T: Voxel>(
    mut reader: impl BufRead,
    name: &str,
    limits: &ReadLimits,
    data_file: DataFile<'_>,
) -> Result<Volume<T>, RawImageError> {
    let text = read_header(&mut reader, name, |line| line.trim_start().starts_with("ElementDataFile"))?;
    let header = parse_header(&text, name, limits)?;
    let voxels = match header.data_file {
        None => read_local(reader, &header, name)?,
        Some(file) => {
            let data = data_file.open(file, name)?;
            check_compressed_size(&header, data.length, &data.name)?;
            read_payload(data.reader, &header.payload, &data.name)?
        }
    };
    Ok(Volume::from_vec(header.payload.dims, voxels, header.geometry)
        .expect("the payload holds exactly dims voxels"))
}

/// Attached data: when the header gives `CompressedDataSize`, exactly that many bytes must follow.
fn read_local<T: Voxel>(
    mut reader: impl BufRead,
    header: &Header<'_>,
    name: &str,
) -> Result<Vec<T>, RawImageError> {
    let Some(size) = header.compressed_size else {
        return read_payload(reader, &header.payload, name);
    };
    let mut compressed = Vec::new();
    let got = (&mut reader)
        .take(size.saturating_add(1))
        .read_to_end(&mut compressed)
        .map_err(|source| RawImageError::Io { name: name.to_owned(), source })?;
    check_compressed_size(header, got as u64, name)?;
    read_payload(compressed.as_slice(), &header.payload, name)
}

fn check_compressed_size(header: &Header<'_>, found: u64, name: &str) -> Result<(), RawImageError> {
    match header.compressed_size {
        Some(size) if size != found => Err(RawImageError::BadValue {
            name: name.to_owned(),
            field: "CompressedDataSize",
            value: size.to_string(),
            expected: "the number of compressed bytes there are",
        }),
        _ => Ok(()),
    }
}

/// A MetaImage header, parsed and checked.
#[derive(Debug)]
pub(crate) struct Header<'a> {
    pub(crate) payload: Payload,
    pub(crate) geometry: Geometry,
    /// The detached data file, relative to the header's folder; `None` for `LOCAL`.
    pub(crate) data_file: Option<&'a str>,
    /// `CompressedDataSize`, when the data are compressed and the header gives it.
    pub(crate) compressed_size: Option<u64>,
}

/// Parses the header text (first line to `ElementDataFile`). Pure, so fuzzable on its own.
pub(crate) fn parse_header<'a>(
    text: &'a str,
    name: &'a str,
    limits: &ReadLimits,
) -> Result<Header<'a>, RawImageError> {
    let last = text.lines().rev().find(|l| !l.trim().is_empty()).unwrap_or("");
    if !last.trim_start().starts_with("ElementDataFile") {
        return Err(RawImageError::MissingField { name: name.to_owned(), field: "ElementDataFile" });
    }
    let fields = Fields::parse(text, 1, name, "=", |l| l.trim().is_empty())?;
    if let Some(kind) = fields.get(&["ObjectType"])?.filter(|k| *k != "Image") {
        return Err(fields.unsupported("ObjectType", kind, "Image"));
    }
    let ndims = fields.require(&["NDims"])?;
    if ndims != "3" {
        return Err(fields.unsupported("NDims", ndims, "3"));
    }
    let (dims, voxel_count) = fields.dims(fields.require(&["DimSize"])?, limits)?;
    let type_name = fields.require(&["ElementType"])?;
    let element = TYPE_NAMES
        .iter()
        .find(|(n, _)| *n == type_name)
        .map(|(_, e)| *e)
        .ok_or_else(|| fields.unsupported("ElementType", type_name, "MET_CHAR … MET_DOUBLE (scalars)"))?;
    if let Some(channels) = fields.get(&["ElementNumberOfChannels"])?.filter(|c| *c != "1") {
        return Err(fields.unsupported("ElementNumberOfChannels", channels, "1"));
    }
    if let Some(binary) = fields.get(&["BinaryData"])?.filter(|b| !is_true(b)) {
        return Err(fields.unsupported("BinaryData", binary, "True"));
    }
    if let Some(size) = fields.get(&["HeaderSize"])?.filter(|s| *s != "0") {
        return Err(fields.unsupported("HeaderSize", size, "0"));
    }
    let big_endian =
        boolean(&fields, "BinaryDataByteOrderMSB", &["BinaryDataByteOrderMSB", "ElementByteOrderMSB"])?;
    let compressed = boolean(&fields, "CompressedData", &["CompressedData"])?;
    let compressed_size = match fields.get(&["CompressedDataSize"])? {
        Some(v) if compressed => {
            Some(v.parse::<u64>().map_err(|_| fields.bad_value("CompressedDataSize", v, "a byte count"))?)
        }
        _ => None,
    };
    let data_file = match fields.require(&["ElementDataFile"])? {
        "LOCAL" | "Local" | "local" => None,
        f if f.starts_with("LIST") || f.contains('%') || f.contains(' ') || !stays_beside_header(f) => {
            return Err(fields.unsupported(
                "ElementDataFile",
                f,
                "LOCAL or one file name, relative to the header, without ..",
            ));
        }
        f => Some(f),
    };
    let geometry = geometry(&fields)?;
    let payload = Payload { dims, voxel_count, element, big_endian, compressed };
    Ok(Header { payload, geometry, data_file, compressed_size })
}

fn geometry(fields: &Fields<'_>) -> Result<Geometry, RawImageError> {
    let spacing_text = fields.require(&["ElementSpacing", "ElementSize"])?;
    let spacing = fields.numbers::<3>("ElementSpacing", spacing_text, "three finite numbers")?;
    let origin = match fields.get(&["Offset", "Position", "Origin"])? {
        Some(text) => DVec3::from(fields.numbers::<3>("Offset", text, "three finite numbers")?),
        None => DVec3::ZERO,
    };
    let direction = match fields.get(&["TransformMatrix", "Rotation", "Orientation"])? {
        Some(text) => {
            DMat3::from_cols_array(&fields.numbers::<9>("TransformMatrix", text, "nine finite numbers")?)
        }
        None => DMat3::IDENTITY,
    };
    fields.geometry(origin, DVec3::from(spacing), direction)
}

fn is_true(value: &str) -> bool {
    value.eq_ignore_ascii_case("true")
}

/// A `True`/`False` field, false when absent.
fn boolean(
    fields: &Fields<'_>,
    field: &'static str,
    aliases: &[&'static str],
) -> Result<bool, RawImageError> {
    match fields.get(aliases)? {
        None => Ok(false),
        Some(v) if is_true(v) => Ok(true),
        Some(v) if v.eq_ignore_ascii_case("false") => Ok(false),
        Some(v) => Err(fields.bad_value(field, v, "True or False")),
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use std::io::Write;

    use flate2::Compression;
    use flate2::write::ZlibEncoder;

    const LIMITS: ReadLimits = ReadLimits { max_voxels: crate::MAX_VOXELS };

    /// A 2×2×3 MET_SHORT image, little endian, a 90° turn about z, voxel values 0..12 minus 5.
    fn header(replace: &[(&str, &str)]) -> String {
        let mut text = String::from(
            "ObjectType = Image\nNDims = 3\nBinaryData = True\nBinaryDataByteOrderMSB = False\n\
             CompressedData = False\nTransformMatrix = 0 1 0 -1 0 0 0 0 1\nOffset = -10 20.5 30\n\
             AnatomicalOrientation = RAI\nElementSpacing = 0.5 0.75 2\nDimSize = 2 2 3\n\
             ElementType = MET_SHORT\nElementDataFile = LOCAL\n",
        );
        for (from, to) in replace {
            assert!(text.contains(from), "{from}");
            text = text.replacen(from, to, 1);
        }
        text
    }

    fn voxels() -> Vec<u8> {
        (0..12i16).flat_map(|v| (v - 5).to_le_bytes()).collect()
    }

    fn file(text: &str) -> Vec<u8> {
        let mut bytes = text.as_bytes().to_vec();
        bytes.extend(voxels());
        bytes
    }

    fn zlib_voxels() -> Vec<u8> {
        let mut z = ZlibEncoder::new(Vec::new(), Compression::default());
        z.write_all(&voxels()).unwrap();
        z.finish().unwrap()
    }

    fn compressed_file() -> Vec<u8> {
        let data = zlib_voxels();
        let size = format!("CompressedData = True\nCompressedDataSize = {}", data.len());
        let mut bytes = header(&[("CompressedData = False", &size)]).into_bytes();
        bytes.extend(data);
        bytes
    }

    fn read(bytes: &[u8]) -> Result<Volume<i16>, RawImageError> {
        read_metaimage_from(bytes, "t.mha", &LIMITS)
    }

    #[test]
    fn reads_local_raw_with_matrix_columns_per_axis() {
        let v = read(&file(&header(&[]))).unwrap();
        assert_eq!(v.dims(), [2, 2, 3]);
        assert_eq!(v.as_slice()[..3], [-5, -4, -3]);
        let g = v.geometry();
        assert_eq!(g.origin(), DVec3::new(-10.0, 20.5, 30.0));
        assert_eq!(g.spacing(), DVec3::new(0.5, 0.75, 2.0));
        // The first three numbers are the direction of the i axis.
        assert_eq!(g.direction().x_axis, DVec3::Y);
        assert_eq!(g.direction().y_axis, -DVec3::X);
    }

    #[test]
    fn reads_zlib_compressed_and_big_endian() {
        let v = read(&compressed_file()).unwrap();
        assert_eq!(v.as_slice()[11], 6);
        let mut be = header(&[("MSB = False", "MSB = True")]).into_bytes();
        be.extend((0..12i16).flat_map(|v| (v - 5).to_be_bytes()));
        assert_eq!(read(&be).unwrap().as_slice()[..2], [-5, -4]);
    }

    #[test]
    fn detached_mhd_with_zraw_data_file() {
        let dir = std::env::temp_dir().join(format!("flyover-mhd-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let text = header(&[("CompressedData = False", "CompressedData = True"), ("= LOCAL", "= t.zraw")]);
        std::fs::write(dir.join("t.mhd"), text).unwrap();
        std::fs::write(dir.join("t.zraw"), zlib_voxels()).unwrap();
        let v: Volume<i16> = read_metaimage(&dir.join("t.mhd")).unwrap();
        assert_eq!(v, read(&file(&header(&[]))).unwrap());
        std::fs::remove_dir_all(&dir).unwrap();
    }

    // The shared hostile cases (sizes, spacing, directions, short or long data, truncated compressed data)
    // run over NRRD and MetaImage in `tests/hostile.rs`; what is left here is MetaImage's own fields.
    #[test]
    fn hostile_mis_sized_compressed_data() {
        let bytes = compressed_file();
        let err = read(&bytes[..bytes.len() - 5]).unwrap_err();
        assert!(matches!(err, RawImageError::BadValue { field: "CompressedDataSize", .. }), "{err}");
    }

    #[test]
    fn hostile_fields_missing_duplicated_unsupported() {
        let err = read(&file(&header(&[("ElementType = MET_SHORT\n", "")]))).unwrap_err();
        assert!(matches!(err, RawImageError::MissingField { field: "ElementType", .. }), "{err}");
        let err = read(b"NDims = 3\nDimSize = 1 1 1\n").unwrap_err();
        assert!(matches!(err, RawImageError::MissingField { field: "ElementDataFile", .. }), "{err}");
        let err = read(&file(&header(&[("Offset = -10 20.5 30", "Offset = 0 0 0\nPosition = 0 0 0")])))
            .unwrap_err();
        assert!(matches!(err, RawImageError::DuplicateField { .. }), "{err}");
        for (from, to) in [
            ("MET_SHORT", "MET_SHORT_ARRAY"),
            ("NDims = 3", "NDims = 2"),
            ("BinaryData = True", "BinaryData = False"),
            ("ElementDataFile = LOCAL", "ElementDataFile = LIST"),
            ("ObjectType = Image", "ObjectType = Scene"),
        ] {
            let err = read(&file(&header(&[(from, to)]))).unwrap_err();
            assert!(matches!(err, RawImageError::Unsupported { .. }), "{to}: {err}");
        }
        let err = read(&file(&header(&[("NDims = 3", "NDims 3")]))).unwrap_err();
        assert!(matches!(err, RawImageError::MalformedLine { line: 2, .. }), "{err}");
        let err = read(&file(&header(&[("= LOCAL", "= t.raw")]))).unwrap_err();
        assert!(matches!(err, RawImageError::DetachedInMemory { .. }), "{err}");
    }
}
