//! NRRD (`.nrrd` with attached data, `.nhdr` with a detached data file) reading, and `.nrrd` writing.
//!
//! # What is read
//! Magic `NRRD0001`…`NRRD0005`; `dimension: 3`; `sizes`; `type` int8 … float64 under any of the
//! spellings the format allows (`short`, `int16`, `int16_t`, …); `endian` (required for multi-byte
//! types); `encoding` raw or gzip; `data file` (or `datafile`) naming one file beside the header. The
//! geometry comes from `space` (left-posterior-superior, right-anterior-superior, left-anterior-superior or
//! their abbreviations LPS/RAS/LAS), `space directions` (one vector per axis: its length is the spacing,
//! its direction the axis) and `space origin`; a file without `space` may give `spacings` instead (index
//! axes along LPS, origin 0, as ITK reads it). `space units`, when given, must be mm. Other fields
//! (`kinds`, `content`, `key:=value` pairs, comments) are ignored.
//!
//! Refused with a [`RawImageError`] naming the file: other dimensions, encodings (ascii, hex, bzip2),
//! spaces (scanner-xyz, …), `byte skip`/`line skip`, lists of data files, data files outside the header's folder (absolute or with `..`); zero, negative or non-integer
//! sizes; spacings that are zero, NaN or infinite; directions that are not a rotation or reflection;
//! data shorter or longer than the header says; gzip data that do not decompress.
//!
//! # Writing
//! `.nrrd` with attached gzip data (level [`crate::GZIP_LEVEL`]), little endian, `space:
//! left-posterior-superior`, `space directions` and `space origin` printed in shortest round-trip form,
//! written to a temporary file and renamed into place.

use std::fs::File;
use std::io::{self, BufRead, BufReader, Write};
use std::path::Path;

use flate2::Compression;
use flate2::write::GzEncoder;
use glam::{DMat3, DVec3};

use crate::atomic::write_atomically;
use crate::element::{ElementType, write_voxels};
use crate::rawimage::{
    DataFile, Fields, Payload, RawImageError, parse_finite, read_header, read_payload, stays_beside_header,
};
use crate::{GZIP_LEVEL, Geometry, ReadLimits, Volume, Voxel};

/// The NRRD type names of each element type, the first being the one written.
const TYPE_NAMES: [(ElementType, &[&str]); 10] = [
    (ElementType::I8, &["int8", "signed char", "int8_t"]),
    (ElementType::U8, &["uint8", "uchar", "unsigned char", "uint8_t"]),
    (ElementType::I16, &["int16", "short", "short int", "signed short", "signed short int", "int16_t"]),
    (ElementType::U16, &["uint16", "ushort", "unsigned short", "unsigned short int", "uint16_t"]),
    (ElementType::I32, &["int32", "int", "signed int", "int32_t"]),
    (ElementType::U32, &["uint32", "uint", "unsigned int", "uint32_t"]),
    (
        ElementType::I64,
        &[
            "int64",
            "longlong",
            "long long",
            "long long int",
            "signed long long",
            "signed long long int",
            "int64_t",
        ],
    ),
    (ElementType::U64, &["uint64", "ulonglong", "unsigned long long", "unsigned long long int", "uint64_t"]),
    (ElementType::F32, &["float"]),
    (ElementType::F64, &["double"]),
];

/// Reads a `.nrrd` or `.nhdr` file (and its data file) into voxels of type `T`, with the default limits.
pub fn read_nrrd<T: Voxel>(path: &Path) -> Result<Volume<T>, RawImageError> {
    read_nrrd_with(path, &ReadLimits::default())
}

/// Reads a `.nrrd` or `.nhdr` file (and its data file) into voxels of type `T`, under the given limits.
pub fn read_nrrd_with<T: Voxel>(path: &Path, limits: &ReadLimits) -> Result<Volume<T>, RawImageError> {
    let name = path.display().to_string();
    let file = File::open(path).map_err(|source| RawImageError::Io { name: name.clone(), source })?;
    read_stream(BufReader::new(file), &name, limits, DataFile::Beside(path.parent().unwrap_or(Path::new(""))))
}

/// Reads an NRRD file with attached data held in memory; `name` labels errors. Fuzz-friendly: any input
/// gives a volume or a [`RawImageError`], never a panic, and allocations stay within `limits`.
pub fn read_nrrd_from<T: Voxel>(
    bytes: &[u8],
    name: &str,
    limits: &ReadLimits,
) -> Result<Volume<T>, RawImageError> {
    read_stream(bytes, name, limits, DataFile::Missing)
}

/// Reads a detached NRRD held in memory: `header` is the `.nhdr` text and `data` the bytes of the data file
/// it names (whatever it calls it); `name` labels errors. A header with attached data reads as
/// [`read_nrrd_from`] reads it, and `data` are not looked at. Fuzz-friendly, as [`read_nrrd_from`].
pub fn read_nrrd_detached_from<T: Voxel>(
    header: &[u8],
    data: &[u8],
    name: &str,
    limits: &ReadLimits,
) -> Result<Volume<T>, RawImageError> {
    read_stream(header, name, limits, DataFile::Bytes(data))
}

/// Writes `vol` to `path` atomically as `.nrrd` with attached gzip data.
pub fn write_nrrd<T: Voxel>(vol: &Volume<T>, path: &Path) -> Result<(), RawImageError> {
    write_atomically(path, |out| write_body(vol, out))
        .map_err(|source| RawImageError::Io { name: path.display().to_string(), source })
}

/// Writes `vol` as `.nrrd` bytes (attached gzip data) to `out`.
pub fn write_nrrd_to<T: Voxel>(vol: &Volume<T>, mut out: impl Write) -> Result<(), RawImageError> {
    write_body(vol, &mut out)
        .and_then(|()| out.flush())
        .map_err(|source| RawImageError::Io { name: "output stream".to_owned(), source })
}

/// Header, then data from the same stream or from the data file the header names.
fn read_stream<T: Voxel>(
    mut reader: impl BufRead,
    name: &str,
    limits: &ReadLimits,
    data_file: DataFile<'_>,
) -> Result<Volume<T>, RawImageError> {
    let text = read_header(&mut reader, name, str::is_empty)?;
    let header = parse_header(&text, name, limits)?;
    let voxels = match header.data_file {
        None => read_payload(reader, &header.payload, name)?,
        Some(file) => {
            let data = data_file.open(file, name)?;
            read_payload(data.reader, &header.payload, &data.name)?
        }
    };
    Ok(Volume::from_vec(header.payload.dims, voxels, header.geometry)
        .expect("the payload holds exactly dims voxels"))
}

/// An NRRD header, parsed and checked.
#[derive(Debug)]
pub(crate) struct Header<'a> {
    pub(crate) payload: Payload,
    pub(crate) geometry: Geometry,
    /// The detached data file, relative to the header's folder; `None` for attached data.
    pub(crate) data_file: Option<&'a str>,
}

/// Parses the header text (magic line to blank line). Pure, so fuzzable on its own.
pub(crate) fn parse_header<'a>(
    text: &'a str,
    name: &'a str,
    limits: &ReadLimits,
) -> Result<Header<'a>, RawImageError> {
    let (magic, rest) = text.split_once('\n').unwrap_or((text, ""));
    let magic = magic.trim_end_matches('\r');
    let version_ok = magic.strip_prefix("NRRD000").is_some_and(|v| matches!(v, "1" | "2" | "3" | "4" | "5"));
    if !version_ok {
        let found = magic.chars().take(16).collect::<String>().escape_default().to_string();
        return Err(RawImageError::BadMagic {
            name: name.to_owned(),
            expected: "NRRD0001 … NRRD0005",
            found,
        });
    }
    let fields =
        Fields::parse(rest, 2, name, ": ", |l| l.is_empty() || l.starts_with('#') || l.contains(":="))?;
    let dimension = fields.require(&["dimension"])?;
    if dimension != "3" {
        return Err(fields.unsupported("dimension", dimension, "3"));
    }
    let (dims, voxel_count) = fields.dims(fields.require(&["sizes"])?, limits)?;
    let type_name = fields.require(&["type"])?;
    let element =
        TYPE_NAMES.iter().find(|(_, names)| names.contains(&type_name)).map(|(e, _)| *e).ok_or_else(
            || fields.unsupported("type", type_name, "int8 … int64, uint8 … uint64, float, double"),
        )?;
    let encoding = fields.require(&["encoding"])?;
    let compressed = match encoding {
        "raw" => false,
        "gzip" | "gz" => true,
        other => return Err(fields.unsupported("encoding", other, "raw, gzip")),
    };
    let big_endian = match (fields.get(&["endian"])?, element.bytes()) {
        (Some("little"), _) => false,
        (Some("big"), _) => true,
        (Some(other), _) => return Err(fields.bad_value("endian", other, "little or big")),
        (None, 1) => false,
        (None, _) => return Err(RawImageError::MissingField { name: name.to_owned(), field: "endian" }),
    };
    for skip in ["byte skip", "line skip"] {
        if let Some(v) = fields.get(&[skip])?.filter(|v| *v != "0") {
            return Err(fields.unsupported(skip, v, "0"));
        }
    }
    let data_file = fields.get(&["data file", "datafile"])?;
    let one_file = |f: &str| !f.starts_with("LIST") && !f.contains('%') && !f.contains(' ');
    if let Some(file) = data_file.filter(|f| !one_file(f) || !stays_beside_header(f)) {
        return Err(fields.unsupported(
            "data file",
            file,
            "one file name, relative to the header, without ..",
        ));
    }
    let geometry = geometry(&fields)?;
    let payload = Payload { dims, voxel_count, element, big_endian, compressed };
    Ok(Header { payload, geometry, data_file })
}

/// From `space`, `space directions` and `space origin`, or else `spacings`; see the module documentation.
fn geometry(fields: &Fields<'_>) -> Result<Geometry, RawImageError> {
    let units = fields.get(&["space units"])?;
    if let Some(units) = units.filter(|u| u.split_whitespace().any(|w| w.trim_matches('"') != "mm")) {
        return Err(fields.unsupported("space units", units, "\"mm\" \"mm\" \"mm\""));
    }
    let Some(space) = fields.get(&["space"])? else {
        let spacings = fields.require(&["spacings"])?;
        let spacing = fields.numbers::<3>("spacings", spacings, "three finite numbers")?;
        return fields.geometry(DVec3::ZERO, DVec3::from(spacing), DMat3::IDENTITY);
    };
    // Multiplying by these signs turns the file's space into LPS.
    let to_lps = match space {
        "left-posterior-superior" | "LPS" => DVec3::new(1.0, 1.0, 1.0),
        "right-anterior-superior" | "RAS" => DVec3::new(-1.0, -1.0, 1.0),
        "left-anterior-superior" | "LAS" => DVec3::new(1.0, -1.0, 1.0),
        other => {
            return Err(fields.unsupported(
                "space",
                other,
                "left-posterior-superior, right-anterior-superior, left-anterior-superior",
            ));
        }
    };
    let directions = fields.require(&["space directions"])?;
    let vectors = parse_vectors(directions).filter(|v| v.len() == 3).ok_or_else(|| {
        fields.bad_value("space directions", directions, "three vectors (x,y,z) of finite numbers")
    })?;
    let axes: [DVec3; 3] = std::array::from_fn(|a| vectors[a] * to_lps);
    let origin = match fields.get(&["space origin"])? {
        None => DVec3::ZERO,
        Some(text) => match parse_vectors(text).as_deref() {
            Some([o]) => *o * to_lps,
            _ => return Err(fields.bad_value("space origin", text, "one vector (x,y,z) of finite numbers")),
        },
    };
    let spacing = DVec3::from(axes.map(DVec3::length));
    // A zero axis divides to NaN here, but `Geometry::new` rejects its zero spacing first.
    let direction = DMat3::from_cols(axes[0] / spacing.x, axes[1] / spacing.y, axes[2] / spacing.z);
    fields.geometry(origin, spacing, direction)
}

/// `(x,y,z) (x,y,z) …`: whitespace between vectors, none needed inside; `None` if anything else is there.
fn parse_vectors(text: &str) -> Option<Vec<DVec3>> {
    let mut vectors = Vec::new();
    let mut rest = text.trim();
    while !rest.is_empty() {
        let inner = rest.strip_prefix('(')?;
        let (inside, after) = inner.split_once(')')?;
        let numbers: Option<Vec<f64>> = inside.split(',').map(parse_finite).collect();
        let [x, y, z] = <[f64; 3]>::try_from(numbers?).ok()?;
        vectors.push(DVec3::new(x, y, z));
        let trimmed = after.trim_start();
        if trimmed.len() == after.len() && !after.is_empty() {
            return None;
        }
        rest = trimmed;
    }
    Some(vectors)
}

fn write_body<T: Voxel>(vol: &Volume<T>, out: &mut impl Write) -> io::Result<()> {
    out.write_all(header_text(vol).as_bytes())?;
    let mut encoder = GzEncoder::new(out, Compression::new(GZIP_LEVEL));
    write_voxels(&mut encoder, vol.as_slice())?;
    encoder.finish()?;
    Ok(())
}

/// The header we write, up to and including the blank line.
fn header_text<T: Voxel>(vol: &Volume<T>) -> String {
    let element = ElementType::of::<T>();
    let type_name = TYPE_NAMES.iter().find(|(e, _)| *e == element).map_or("", |(_, names)| names[0]);
    let g = vol.geometry();
    let vector = |v: DVec3| format!("({},{},{})", v.x, v.y, v.z);
    let axes = [0, 1, 2].map(|a| vector(g.direction().col(a) * g.spacing()[a]));
    let [ni, nj, nk] = vol.dims();
    format!(
        "NRRD0004\n# flyover-volume\ntype: {type_name}\ndimension: 3\nspace: left-posterior-superior\n\
         sizes: {ni} {nj} {nk}\nspace directions: {}\nkinds: domain domain domain\nendian: little\n\
         encoding: gzip\nspace origin: {}\n\n",
        axes.join(" "),
        vector(g.origin()),
    )
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    const LIMITS: ReadLimits = ReadLimits { max_voxels: crate::MAX_VOXELS };

    /// A 2×2×3 int16 file with big-endian raw data, RAS space, voxel values 0..12 minus 5.
    fn header(replace: &[(&str, &str)]) -> String {
        let mut text = String::from(
            "NRRD0004\n# a comment\ntype: short\ndimension: 3\nspace: right-anterior-superior\nsizes: 2 2 3\n\
             space directions: (0.5,0,0) (0,0.5,0) (0,0,2)\nkinds: domain domain domain\nendian: big\n\
             encoding: raw\nspace origin: (10,20,30)\nmy key:=my: value\n\n",
        );
        for (from, to) in replace {
            assert!(text.contains(from), "{from}");
            text = text.replacen(from, to, 1);
        }
        text
    }

    fn file(text: &str) -> Vec<u8> {
        let mut bytes = text.as_bytes().to_vec();
        bytes.extend((0..12i16).flat_map(|v| (v - 5).to_be_bytes()));
        bytes
    }

    fn read(bytes: &[u8]) -> Result<Volume<i16>, RawImageError> {
        read_nrrd_from(bytes, "t.nrrd", &LIMITS)
    }

    #[test]
    fn reads_raw_big_endian_ras() {
        let v = read(&file(&header(&[]))).unwrap();
        assert_eq!(v.dims(), [2, 2, 3]);
        assert_eq!(v.as_slice()[..3], [-5, -4, -3]);
        let g = v.geometry();
        assert_eq!(g.origin(), DVec3::new(-10.0, -20.0, 30.0));
        assert_eq!(g.spacing(), DVec3::new(0.5, 0.5, 2.0));
        assert_eq!(g.direction(), DMat3::from_diagonal(DVec3::new(-1.0, -1.0, 1.0)));
    }

    #[test]
    fn space_aliases_and_spacings() {
        let lps = read(&file(&header(&[("right-anterior-superior", "LPS")]))).unwrap();
        assert_eq!(lps.geometry().origin(), DVec3::new(10.0, 20.0, 30.0));
        let text = header(&[
            ("space: right-anterior-superior\n", ""),
            ("space directions: (0.5,0,0) (0,0.5,0) (0,0,2)", "spacings: 0.5 0.5 2"),
            ("space origin: (10,20,30)\n", ""),
        ]);
        let plain = read(&file(&text)).unwrap();
        assert_eq!(
            plain.geometry(),
            &Geometry::axis_aligned(DVec3::ZERO, DVec3::new(0.5, 0.5, 2.0)).unwrap()
        );
    }

    #[test]
    fn write_read_round_trip_oblique_f32() {
        let rot = DMat3::from_rotation_z(0.4) * DMat3::from_rotation_x(0.1);
        let g = Geometry::new(DVec3::new(-1.5, 2.25, 300.0), DVec3::new(0.7, 0.8, 2.5), rot).unwrap();
        let v = Volume::from_fn([3, 4, 5], g, |[i, j, k]| (i * 100 + j * 10 + k) as f32 - 0.5).unwrap();
        let mut bytes = Vec::new();
        write_nrrd_to(&v, &mut bytes).unwrap();
        let back: Volume<f32> = read_nrrd_from(&bytes, "w.nrrd", &LIMITS).unwrap();
        assert_eq!(back.as_slice(), v.as_slice());
        let b = back.geometry();
        assert!((b.origin() - g.origin()).length() < 1e-12);
        assert!((b.spacing() - g.spacing()).length() < 1e-12);
        assert!(b.direction().abs_diff_eq(g.direction(), 1e-12));
    }

    #[test]
    fn detached_nhdr_with_gzip_data_file() {
        let dir = std::env::temp_dir().join(format!("flyover-nhdr-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let text = header(&[("encoding: raw", "encoding: gzip\ndata file: t.raw.gz")]);
        std::fs::write(dir.join("t.nhdr"), text.trim_end()).unwrap();
        let mut gz = GzEncoder::new(Vec::new(), Compression::fast());
        gz.write_all(&file("")).unwrap();
        std::fs::write(dir.join("t.raw.gz"), gz.finish().unwrap()).unwrap();
        let v: Volume<i16> = read_nrrd(&dir.join("t.nhdr")).unwrap();
        assert_eq!(v, read(&file(&header(&[]))).unwrap());
        std::fs::remove_file(dir.join("t.raw.gz")).unwrap();
        let err = read_nrrd::<i16>(&dir.join("t.nhdr")).unwrap_err();
        assert!(matches!(err, RawImageError::Io { ref name, .. } if name.ends_with("t.raw.gz")), "{err}");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn hostile_bad_magic() {
        for text in ["NRRD0009\n", "NRRD\n", "P6\n", ""] {
            assert!(matches!(read(text.as_bytes()), Err(RawImageError::BadMagic { .. })), "{text}");
        }
    }

    // The shared hostile cases (sizes, spacing, directions, short or long data, truncated gzip) run over
    // NRRD and MetaImage in `tests/hostile.rs`; what is left here is NRRD's own syntax.
    #[test]
    fn hostile_malformed_vectors_spacings_and_limit() {
        for bad in ["(0,0)", "(0,0,2", "(0,0,2)(0,1,0)"] {
            let err = read(&file(&header(&[("(0,0,2)", bad)]))).unwrap_err();
            assert!(matches!(err, RawImageError::BadValue { field: "space directions", .. }), "{bad}: {err}");
        }
        let text = header(&[
            ("space: right-anterior-superior\n", ""),
            ("space directions: (0.5,0,0) (0,0.5,0) (0,0,2)", "spacings: 0.5 NaN 2"),
            ("space origin: (10,20,30)\n", ""),
        ]);
        assert!(matches!(read(&file(&text)), Err(RawImageError::BadValue { field: "spacings", .. })));
        let err =
            read_nrrd_from::<i16>(&file(&header(&[])), "t", &ReadLimits { max_voxels: 11 }).unwrap_err();
        assert!(matches!(err, RawImageError::TooManyVoxels { voxels: 12, limit: 11, .. }), "{err}");
    }

    #[test]
    fn hostile_fields_missing_duplicated_unsupported() {
        let err = read(&file(&header(&[("type: short\n", "")]))).unwrap_err();
        assert!(matches!(err, RawImageError::MissingField { field: "type", .. }), "{err}");
        let err = read(&file(&header(&[("endian: big\n", "")]))).unwrap_err();
        assert!(matches!(err, RawImageError::MissingField { field: "endian", .. }), "{err}");
        let err = read(&file(&header(&[("type: short\n", "type: short\ntype: short\n")]))).unwrap_err();
        assert!(matches!(err, RawImageError::DuplicateField { .. }), "{err}");
        for (from, to) in [
            ("type: short", "type: block"),
            ("encoding: raw", "encoding: bzip2"),
            ("dimension: 3", "dimension: 4"),
            ("right-anterior-superior", "scanner-xyz"),
            ("encoding: raw", "encoding: raw\nbyte skip: -1"),
        ] {
            let err = read(&file(&header(&[(from, to)]))).unwrap_err();
            assert!(matches!(err, RawImageError::Unsupported { .. }), "{to}: {err}");
        }
        let err = read(&file(&header(&[("kinds: domain domain domain", "kinds domain")]))).unwrap_err();
        assert!(matches!(err, RawImageError::MalformedLine { line: 8, .. }), "{err}");
        let err = read(&file(&header(&[("encoding: raw", "encoding: raw\ndata file: t.raw")]))).unwrap_err();
        assert!(matches!(err, RawImageError::DetachedInMemory { .. }), "{err}");
    }

    #[test]
    fn hostile_header_without_end_or_not_text() {
        let endless = format!("NRRD0004\n{}", "# x\n".repeat(20_000));
        assert!(matches!(read(endless.as_bytes()), Err(RawImageError::BadHeader { .. })));
        let mut bytes = b"NRRD0004\ntype: \xff\n\n".to_vec();
        bytes.extend([0u8; 4]);
        assert!(matches!(read(&bytes), Err(RawImageError::BadHeader { .. })));
    }
}
