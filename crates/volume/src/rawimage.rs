//! What NRRD and MetaImage share: a short text header of fields over raw, optionally deflated voxels.
//! Owns the error type of both formats, the bounded header-line reader, the field table, number
//! parsing, the voxel-count cap and the payload decoder.
//!
//! A header is untrusted input. Nothing is allocated from its word alone: header lines are capped at
//! [`MAX_HEADER_BYTES`] in all, the voxel count at [`ReadLimits::max_voxels`], and the voxel buffer grows
//! with the bytes that actually arrive (decompressed ones included), so a lying header costs at most
//! twice the real data. Data that end early, run on past what the header describes, or do not
//! decompress are errors.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::{self, BufRead, BufReader, Read};
use std::path::{Component, Path};

use flate2::bufread::{MultiGzDecoder, ZlibDecoder};
use glam::{DMat3, DVec3};

use crate::element::{CHUNK_BYTES, ElementType, Scaling, reserve_doubling};
use crate::{Geometry, GeometryError, ReadLimits, Voxel};

/// The most header bytes read before giving up on finding the header's end: real headers take a few
/// hundred bytes, so this only bounds what a file without one costs.
pub const MAX_HEADER_BYTES: usize = 1 << 16;

const GZIP_MAGIC: [u8; 2] = [0x1f, 0x8b];

/// Why an NRRD or MetaImage file could not be read or written. Every message starts with the file (or
/// stream) name.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum RawImageError {
    /// Opening, reading, writing or renaming failed.
    #[error("{name}: {source}")]
    Io {
        /// The file or stream.
        name: String,
        /// What the operating system said.
        source: io::Error,
    },
    /// The file does not start the way the format requires.
    #[error("{name}: does not start with {expected} (found \"{found}\")")]
    BadMagic {
        /// The file or stream.
        name: String,
        /// What the format starts with.
        expected: &'static str,
        /// The first bytes found, escaped.
        found: String,
    },
    /// The header is not text, or has no end within [`MAX_HEADER_BYTES`].
    #[error("{name}: {problem}")]
    BadHeader {
        /// The file or stream.
        name: String,
        /// What is wrong with it.
        problem: &'static str,
    },
    /// A header line is not a field.
    #[error("{name}: line {line} is not a `{separator}` field: \"{text}\"")]
    MalformedLine {
        /// The file or stream.
        name: String,
        /// 1-based line number.
        line: usize,
        /// What separates a field's name from its value in this format.
        separator: &'static str,
        /// The line, escaped.
        text: String,
    },
    /// A field appears twice (or under two of its aliases).
    #[error("{name}: field `{field}` is given twice")]
    DuplicateField {
        /// The file or stream.
        name: String,
        /// The field.
        field: String,
    },
    /// A field the image needs is missing.
    #[error("{name}: the required field `{field}` is missing")]
    MissingField {
        /// The file or stream.
        name: String,
        /// The field.
        field: &'static str,
    },
    /// A field's value does not parse.
    #[error("{name}: field `{field}` is \"{value}\", expected {expected}")]
    BadValue {
        /// The file or stream.
        name: String,
        /// The field.
        field: &'static str,
        /// Its value.
        value: String,
        /// What it should be.
        expected: &'static str,
    },
    /// A well-formed value this reader does not support.
    #[error("{name}: field `{field}` is \"{value}\": not supported (supported: {supported})")]
    Unsupported {
        /// The file or stream.
        name: String,
        /// The field.
        field: &'static str,
        /// Its value.
        value: String,
        /// What is.
        supported: &'static str,
    },
    /// A dimension is zero, negative or not an integer.
    #[error("{name}: size of axis {axis} is \"{value}\", but every axis needs a whole number of voxels ≥ 1")]
    BadSize {
        /// The file or stream.
        name: String,
        /// 0-based axis (i, j, k).
        axis: usize,
        /// The value found.
        value: String,
    },
    /// More voxels than [`ReadLimits::max_voxels`].
    #[error("{name}: {voxels} voxels exceed the limit of {limit} (raise ReadLimits::max_voxels to read it)")]
    TooManyVoxels {
        /// The file or stream.
        name: String,
        /// Voxels the header describes (saturated at `u64::MAX`).
        voxels: u64,
        /// The limit in force.
        limit: u64,
    },
    /// The header's placement is not a valid [`Geometry`] (zero, NaN or infinite spacing; shear).
    #[error("{name}: the header does not give a valid geometry: {source}")]
    Geometry {
        /// The file or stream.
        name: String,
        /// What is wrong with it.
        source: GeometryError,
    },
    /// The header names a separate data file, but the image was handed in as bytes.
    #[error("{name}: the voxels are in the separate file \"{data_file}\", which bytes in memory cannot name")]
    DetachedInMemory {
        /// The stream.
        name: String,
        /// The data file the header names.
        data_file: String,
    },
    /// The (decompressed) voxel data end early.
    #[error(
        "{name}: voxel data truncated: the header describes {expected_bytes} bytes, only {found_bytes} follow"
    )]
    TruncatedData {
        /// The data file or stream.
        name: String,
        /// Bytes the header describes.
        expected_bytes: u64,
        /// Bytes present.
        found_bytes: u64,
    },
    /// Data continue past what the header describes, so its sizes or type are wrong.
    #[error(
        "{name}: data continue past the {expected_bytes} voxel bytes the header describes (wrong sizes?)"
    )]
    TrailingData {
        /// The data file or stream.
        name: String,
        /// Bytes the header describes.
        expected_bytes: u64,
    },
    /// Compressed data do not decompress.
    #[error("{name}: corrupt compressed data: {source}")]
    CorruptCompressed {
        /// The data file or stream.
        name: String,
        /// What the decompressor said.
        source: io::Error,
    },
}

/// What a header says about the voxel bytes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) struct Payload {
    pub(crate) dims: [usize; 3],
    pub(crate) voxel_count: usize,
    pub(crate) element: ElementType,
    pub(crate) big_endian: bool,
    /// Deflated: gzip or zlib, told apart by the gzip magic bytes.
    pub(crate) compressed: bool,
}

impl Payload {
    pub(crate) fn data_bytes(&self) -> u64 {
        (self.voxel_count * self.element.bytes()) as u64
    }
}

/// A header's fields by name, each with the line it came from.
pub(crate) struct Fields<'a> {
    pub(crate) name: &'a str,
    map: BTreeMap<&'a str, &'a str>,
}

impl<'a> Fields<'a> {
    /// Splits `text` into `name <separator> value` lines; `is_comment` lines are skipped. Fails on a line
    /// without the separator or a field given twice.
    /// `first_line` is the 1-based number of the first line of `text` in the file, for messages.
    pub(crate) fn parse(
        text: &'a str,
        first_line: usize,
        name: &'a str,
        separator: &'static str,
        is_comment: impl Fn(&str) -> bool,
    ) -> Result<Self, RawImageError> {
        let mut map = BTreeMap::new();
        for (at, line) in text.lines().enumerate() {
            if is_comment(line) {
                continue;
            }
            let Some((key, value)) = line.split_once(separator) else {
                return Err(RawImageError::MalformedLine {
                    name: name.to_owned(),
                    line: at + first_line,
                    separator,
                    text: line.escape_default().to_string(),
                });
            };
            if map.insert(key.trim(), value.trim()).is_some() {
                return Err(RawImageError::DuplicateField {
                    name: name.to_owned(),
                    field: key.trim().to_owned(),
                });
            }
        }
        Ok(Self { name, map })
    }

    /// The value of the first of `aliases` present; two present is a duplicate.
    pub(crate) fn get(&self, aliases: &[&'static str]) -> Result<Option<&'a str>, RawImageError> {
        let mut found = aliases.iter().filter_map(|a| self.map.get(a).map(|v| (a, *v)));
        let first = found.next();
        if let Some((alias, _)) = found.next() {
            return Err(RawImageError::DuplicateField {
                name: self.name.to_owned(),
                field: (*alias).to_owned(),
            });
        }
        Ok(first.map(|(_, v)| v))
    }

    /// The value of a field that must be there.
    pub(crate) fn require(&self, aliases: &[&'static str]) -> Result<&'a str, RawImageError> {
        self.get(aliases)?
            .ok_or_else(|| RawImageError::MissingField { name: self.name.to_owned(), field: aliases[0] })
    }

    pub(crate) fn bad_value(
        &self,
        field: &'static str,
        value: &str,
        expected: &'static str,
    ) -> RawImageError {
        RawImageError::BadValue { name: self.name.to_owned(), field, value: value.to_owned(), expected }
    }

    pub(crate) fn unsupported(
        &self,
        field: &'static str,
        value: &str,
        supported: &'static str,
    ) -> RawImageError {
        RawImageError::Unsupported { name: self.name.to_owned(), field, value: value.to_owned(), supported }
    }

    /// Exactly three whitespace-separated positive integers, capped by `limits` before anything is
    /// allocated for them.
    pub(crate) fn dims(
        &self,
        value: &str,
        limits: &ReadLimits,
    ) -> Result<([usize; 3], usize), RawImageError> {
        let words: Vec<&str> = value.split_whitespace().collect();
        if words.len() != 3 {
            return Err(self.bad_value("sizes", value, "three sizes"));
        }
        let mut dims = [0usize; 3];
        for (axis, (n, word)) in dims.iter_mut().zip(&words).enumerate() {
            *n = word.parse::<usize>().ok().filter(|&n| n > 0).ok_or_else(|| RawImageError::BadSize {
                name: self.name.to_owned(),
                axis,
                value: (*word).to_owned(),
            })?;
        }
        let voxels = dims.iter().try_fold(1u64, |acc, &n| acc.checked_mul(n as u64)).unwrap_or(u64::MAX);
        let too_many =
            || RawImageError::TooManyVoxels { name: self.name.to_owned(), voxels, limit: limits.max_voxels };
        if voxels > limits.max_voxels {
            return Err(too_many());
        }
        // Eight bytes per voxel at most; beyond `usize` (32-bit targets) the buffer could not exist.
        voxels.checked_mul(8).and_then(|b| usize::try_from(b).ok()).ok_or_else(too_many)?;
        Ok((dims, usize::try_from(voxels).map_err(|_| too_many())?))
    }

    /// Exactly `N` whitespace-separated finite numbers.
    pub(crate) fn numbers<const N: usize>(
        &self,
        field: &'static str,
        value: &str,
        expected: &'static str,
    ) -> Result<[f64; N], RawImageError> {
        let parsed: Option<Vec<f64>> = value.split_whitespace().map(parse_finite).collect();
        parsed
            .and_then(|v| <[f64; N]>::try_from(v).ok())
            .ok_or_else(|| self.bad_value(field, value, expected))
    }

    pub(crate) fn geometry(
        &self,
        origin: DVec3,
        spacing: DVec3,
        direction: DMat3,
    ) -> Result<Geometry, RawImageError> {
        Geometry::new(origin, spacing, direction)
            .map_err(|source| RawImageError::Geometry { name: self.name.to_owned(), source })
    }
}

/// A finite number; NaN and infinities are refused here so that no geometry or size is built from them.
pub(crate) fn parse_finite(word: &str) -> Option<f64> {
    word.trim().parse::<f64>().ok().filter(|v| v.is_finite())
}

/// Reads header lines until `is_last` says a line ends the header (the line is kept) or the input ends,
/// at most [`MAX_HEADER_BYTES`]; `reader` is left at the first byte after the header.
pub(crate) fn read_header(
    reader: &mut impl BufRead,
    name: &str,
    is_last: impl Fn(&str) -> bool,
) -> Result<String, RawImageError> {
    let mut header = Vec::new();
    let mut limited = reader.take(MAX_HEADER_BYTES as u64);
    loop {
        let start = header.len();
        let n = limited
            .read_until(b'\n', &mut header)
            .map_err(|source| RawImageError::Io { name: name.to_owned(), source })?;
        let line = &header[start..];
        if n == 0 || !line.ends_with(b"\n") {
            // The input ended, or the cap did: only the first is an end of header.
            if limited.limit() == 0 {
                return Err(RawImageError::BadHeader {
                    name: name.to_owned(),
                    problem: "the header does not end within 64 KiB",
                });
            }
            break;
        }
        if is_last(String::from_utf8_lossy(line).trim_end_matches(['\r', '\n'])) {
            break;
        }
    }
    String::from_utf8(header).map_err(|_| RawImageError::BadHeader {
        name: name.to_owned(),
        problem: "the header is not UTF-8 text",
    })
}

/// Whether a header's data file name stays in the header's folder or below it: relative, with no `..`.
/// A header is untrusted, and an absolute or climbing name would let it read any file the user can
/// (a device, a FIFO that never ends, someone else's data) into the voxels.
pub(crate) fn stays_beside_header(file: &str) -> bool {
    Path::new(file).components().all(|c| matches!(c, Component::Normal(_) | Component::CurDir))
}

/// Where the voxels of a header that names a separate data file come from.
#[derive(Clone, Copy, Debug)]
pub(crate) enum DataFile<'a> {
    /// The file the header names, in this folder (the header's own).
    Beside(&'a Path),
    /// These bytes, whatever the header calls the file.
    Bytes(&'a [u8]),
    /// Nowhere: the header was handed in as bytes alone.
    Missing,
}

/// An opened data file: its bytes, the name its errors carry, and its length in bytes.
pub(crate) struct OpenedData<'a> {
    pub(crate) reader: Box<dyn BufRead + 'a>,
    pub(crate) name: String,
    pub(crate) length: u64,
}

impl<'a> DataFile<'a> {
    /// Opens `file`, the data file the header `header_name` names.
    pub(crate) fn open(self, file: &str, header_name: &str) -> Result<OpenedData<'a>, RawImageError> {
        match self {
            DataFile::Beside(dir) => {
                let path = dir.join(file);
                let name = path.display().to_string();
                let io = |source| RawImageError::Io { name: name.clone(), source };
                let data = File::open(&path).map_err(io)?;
                let length = data.metadata().map_err(io)?.len();
                Ok(OpenedData { reader: Box::new(BufReader::new(data)), name, length })
            }
            DataFile::Bytes(bytes) => Ok(OpenedData {
                reader: Box::new(bytes),
                name: format!("{header_name} (data file {file})"),
                length: bytes.len() as u64,
            }),
            DataFile::Missing => Err(RawImageError::DetachedInMemory {
                name: header_name.to_owned(),
                data_file: file.to_owned(),
            }),
        }
    }
}

/// Decodes exactly the voxels `payload` describes from `reader` (`name` labels its errors), then checks
/// that nothing follows them.
pub(crate) fn read_payload<T: Voxel>(
    mut reader: impl BufRead,
    payload: &Payload,
    name: &str,
) -> Result<Vec<T>, RawImageError> {
    if !payload.compressed {
        return decode(&mut Source { reader, name, compressed: false }, payload);
    }
    let head = reader.fill_buf().map_err(|source| RawImageError::Io { name: name.to_owned(), source })?;
    if head.starts_with(&GZIP_MAGIC) {
        decode(&mut Source { reader: MultiGzDecoder::new(reader), name, compressed: true }, payload)
    } else {
        decode(&mut Source { reader: ZlibDecoder::new(reader), name, compressed: true }, payload)
    }
}

fn decode<T: Voxel>(input: &mut Source<'_, impl Read>, payload: &Payload) -> Result<Vec<T>, RawImageError> {
    let total = payload.voxel_count;
    let size = payload.element.bytes();
    let mut voxels = Vec::new();
    let mut chunk = vec![0u8; CHUNK_BYTES.min(total * size)];
    while voxels.len() < total {
        let wanted = ((total - voxels.len()) * size).min(CHUNK_BYTES);
        let bytes = &mut chunk[..wanted];
        let got = input.read_up_to(bytes)?;
        if got < wanted {
            return Err(RawImageError::TruncatedData {
                name: input.name.to_owned(),
                expected_bytes: payload.data_bytes(),
                found_bytes: (voxels.len() * size + got) as u64,
            });
        }
        reserve_doubling(&mut voxels, wanted / size, total);
        payload.element.decode_into(bytes, payload.big_endian, Scaling::Identity, &mut voxels);
    }
    // Also makes a gzip decoder check its CRC and length trailer.
    if input.read_up_to(&mut [0u8; 1])? > 0 {
        return Err(RawImageError::TrailingData {
            name: input.name.to_owned(),
            expected_bytes: payload.data_bytes(),
        });
    }
    Ok(voxels)
}

/// A byte source plus what is needed to turn its failures into [`RawImageError`]s.
struct Source<'a, R> {
    reader: R,
    name: &'a str,
    /// Errors from a decompressor mean corrupt data, not a failing disk.
    compressed: bool,
}

impl<R: Read> Source<'_, R> {
    /// Fills `buf` as far as the stream goes; the count is short only at the end of the stream.
    fn read_up_to(&mut self, buf: &mut [u8]) -> Result<usize, RawImageError> {
        let mut filled = 0;
        while filled < buf.len() {
            match self.reader.read(&mut buf[filled..]) {
                Ok(0) => break,
                Ok(n) => filled += n,
                Err(e) if e.kind() == io::ErrorKind::Interrupted => {}
                Err(source) => {
                    let name = self.name.to_owned();
                    let corrupt = matches!(
                        source.kind(),
                        io::ErrorKind::InvalidData
                            | io::ErrorKind::InvalidInput
                            | io::ErrorKind::UnexpectedEof
                    );
                    return Err(if self.compressed && corrupt {
                        RawImageError::CorruptCompressed { name, source }
                    } else {
                        RawImageError::Io { name, source }
                    });
                }
            }
        }
        Ok(filled)
    }
}
