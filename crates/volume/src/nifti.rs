//! NIfTI-1 single-file (`.nii`, `.nii.gz`) reading and writing of [`Volume`]s, with their geometry.
//!
//! # What is read
//! Single-file NIfTI-1 (magic `n+1`), either byte order (told apart by `sizeof_hdr` = 348), gzip or not
//! (told apart by the gzip magic bytes, whatever the file is called). Datatypes uint8, int8, int16,
//! uint16, int32, uint32, float32 and float64, converted to the requested [`Voxel`] type by
//! [`Voxel::from_f64`] after `scl_slope`/`scl_inter` (applied when the slope is finite and non-zero, the
//! HU rescale of CT converted from DICOM). 3D only: `dim[0]` = 3, or 4 with `dim[4]` = 1.
//!
//! # Geometry
//! NIfTI world coordinates are RAS; [`Geometry`] is LPS, so x and y are negated. The transform is chosen
//! as ITK 5 (and so 3D Slicer) chooses it, so that a mask we write over a scan opens aligned there:
//! - the sform, when `sform_code` > 0 and its 3×3 part is a rotation or reflection times a scale; spacing
//!   is the column norms and direction the normalised columns (ITK takes spacing from `pixdim` even
//!   here; in a consistent file the two agree, and the norms are what the sform really maps). When a
//!   valid qform exists too and the two disagree, the sform wins only when `sform_code` is 1 (scanner
//!   anatomical); otherwise the qform does, as in ITK;
//! - else the qform (`qform_code` > 0): quaternion `b, c, d` with `a` implied, `qfac` from `pixdim[0]`,
//!   spacing `pixdim[1..=3]`, offset `qoffset_*`;
//! - with neither code set: spacing `pixdim[1..=3]`, origin 0, and the index axes taken as the LPS axes
//!   (identity direction), which is what ITK 5 does for a `.nii` without transforms. (The NIfTI-1
//!   "method 1" text would call them RAS; nibabel uses yet another default. Such files carry no real
//!   position, so prefer ones with an sform or qform.)
//!
//! A sheared sform is never orthogonalised: the qform is used if valid, else reading fails with
//! [`NiftiError::Geometry`]. Lengths in metres or micrometres (`xyzt_units`) are converted to mm.
//!
//! # Hostile input
//! Every problem is a [`NiftiError`] naming the input. Nothing is allocated from the header's word alone:
//! the voxel count is capped by [`ReadLimits`]; an uncompressed file's length is checked before the
//! voxel buffer is allocated; gzip data are decompressed in chunks into a buffer that grows with what
//! actually arrives, so a lying header costs at most twice the real data, and a stream that is longer
//! than the header says is rejected rather than decompressed to the end. A blocked gzip file (as we
//! write them, below) is read member by member, no member longer than the bytes the file still holds,
//! and its voxels are allocated only when what its header describes is within what deflate can expand
//! the rest of the file to; any fault there leaves the whole file to the streaming decoder, which names
//! it.
//!
//! # Writing
//! Little endian, `vox_offset` 352, sform and qform both set (codes 1, scanner anatomical) from the same
//! geometry, a reflection carried by `qfac` = -1, `xyzt_units` mm. Files are written to a temporary file
//! in the destination folder and renamed into place, so a crash never leaves half a file under the name.
//! `.gz` paths are gzipped at level [`GZIP_LEVEL`], as blocked gzip ([`crate::gzip`]): the header in
//! one member and 4 MiB of voxels in each after it, deflated on every core. Every gzip reader reads
//! them (GNU gzip, zlib, so ITK and VTK, Python's `gzip`, so nibabel); ours inflates the members in
//! parallel.

use std::fs::File;
use std::io::{self, BufRead, BufReader, Read, Write};
use std::path::Path;
use std::sync::Mutex;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

use flate2::Compression;
use flate2::bufread::MultiGzDecoder;
use glam::{DMat3, DQuat, DVec3};

use crate::atomic::write_atomically;
use crate::element::{CHUNK_BYTES, ElementType, Scaling, reserve_doubling, write_voxels};
use crate::gzip::{self, BlockedGzWriter};
use crate::{Geometry, GeometryError, Volume, Voxel};

/// The default cap on the voxel count of a file to read: 2³¹, 4 GiB as `i16`, several times a clinical
/// CT colonography scan. Raise [`ReadLimits::max_voxels`] to read bigger files.
pub const MAX_VOXELS: u64 = 1 << 31;

/// Deflate level for `.nii.gz` output. Measured with flate2's zlib-rs backend on the 152 M-voxel int16
/// clinical phantom: level 2 writes 52% of the raw size in 3.4 s, while level 1 (zlib's quick mode) leaves
/// 75%, and levels 3 and 6 take 1.4× and 1.6× as long for 1% less. (miniz_oxide, flate2's default, took
/// 3.7 s at level 2 for 54%, and read the file back 1.4× slower.) Those were one deflate stream; as
/// blocked gzip on 2 cores (an AMD EPYC VM) the same file takes 3.0 s to write instead of 5.2–6.4 s, and
/// 0.6 s to read instead of 0.9–1.0 s, for 0.04% more bytes.
pub const GZIP_LEVEL: u32 = 2;

/// Size of a NIfTI-1 header, and the value of its first field.
const HEADER_BYTES: usize = 348;
/// Where written voxel data start: the header plus the 4-byte extension flag (all zero: no extensions).
const WRITTEN_VOX_OFFSET: usize = 352;
const GZIP_MAGIC: [u8; 2] = [0x1f, 0x8b];
/// `sform_code`/`qform_code` value "scanner anatomical": what we write, and the one sform code ITK
/// prefers over a disagreeing qform.
const XFORM_SCANNER_ANAT: i16 = 1;
/// How far a valid sform and qform may differ (mm, and direction cosines) and still count as the same.
const SAME_TRANSFORM_TOLERANCE: f64 = 1e-4;
/// The datatypes read. (NIfTI-1 also defines 64-bit integers, which no CT writer uses; we refuse them
/// rather than round them through `f64`.)
const NIFTI_DATATYPES: [ElementType; 8] = {
    use ElementType::*;
    [U8, I8, I16, U16, I32, U32, F32, F64]
};
/// NIfTI-1 `xyzt_units` spatial codes.
const UNITS_METER: u8 = 1;
const UNITS_MICRON: u8 = 3;
const UNITS_MM: u8 = 2;

/// Header field offsets (bytes) from the NIfTI-1 specification, `nifti1.h`.
mod offset {
    pub(super) const SIZEOF_HDR: usize = 0;
    pub(super) const DIM: usize = 40;
    pub(super) const DATATYPE: usize = 70;
    pub(super) const BITPIX: usize = 72;
    pub(super) const PIXDIM: usize = 76;
    pub(super) const VOX_OFFSET: usize = 108;
    pub(super) const SCL_SLOPE: usize = 112;
    pub(super) const SCL_INTER: usize = 116;
    pub(super) const XYZT_UNITS: usize = 123;
    pub(super) const DESCRIP: usize = 148;
    pub(super) const QFORM_CODE: usize = 252;
    pub(super) const SFORM_CODE: usize = 254;
    pub(super) const QUATERN_B: usize = 256;
    pub(super) const QOFFSET_X: usize = 268;
    pub(super) const SROW_X: usize = 280;
    pub(super) const MAGIC: usize = 344;
}

/// Caps on what a file may ask the reader to allocate.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ReadLimits {
    /// Largest voxel count accepted; [`MAX_VOXELS`] by default.
    pub max_voxels: u64,
}

impl Default for ReadLimits {
    fn default() -> Self {
        Self { max_voxels: MAX_VOXELS }
    }
}

/// Which header transform a geometry came from, for error messages.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum NiftiTransform {
    /// `srow_*`, with no valid qform to fall back on.
    Sform,
    /// Quaternion, `qoffset_*` and `pixdim`.
    Qform,
    /// `pixdim` alone (no sform or qform code set).
    Pixdim,
}

impl std::fmt::Display for NiftiTransform {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            NiftiTransform::Sform => "sform (and there is no valid qform to fall back on)",
            NiftiTransform::Qform => "qform",
            NiftiTransform::Pixdim => "pixdim (the file sets neither sform nor qform)",
        })
    }
}

/// Why a NIfTI file could not be read or written. Every message starts with the file (or stream) name.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum NiftiError {
    /// Opening, reading, writing or renaming failed.
    #[error("{name}: {source}")]
    Io {
        /// The file or stream.
        name: String,
        /// What the operating system said.
        source: io::Error,
    },
    /// The file starts like gzip but does not decompress.
    #[error("{name}: corrupt gzip data: {source}")]
    CorruptGzip {
        /// The file or stream.
        name: String,
        /// What the decompressor said.
        source: io::Error,
    },
    /// Fewer bytes than a NIfTI-1 header.
    #[error("{name}: truncated header: {found} bytes, a NIfTI-1 header has 348")]
    TruncatedHeader {
        /// The file or stream.
        name: String,
        /// Bytes present.
        found: usize,
    },
    /// `sizeof_hdr` is not 348 in either byte order: not NIfTI-1.
    #[error(
        "{name}: sizeof_hdr is {found}, not 348 in either byte order (NIfTI-2, with 540, is not supported)"
    )]
    BadHeaderSize {
        /// The file or stream.
        name: String,
        /// `sizeof_hdr` read little endian.
        found: i32,
    },
    /// The magic is not `n+1`.
    #[error(
        "{name}: magic is \"{found}\", not \"n+1\": only single-file NIfTI-1 is read (no .hdr/.img pairs)"
    )]
    BadMagic {
        /// The file or stream.
        name: String,
        /// The four magic bytes, escaped.
        found: String,
    },
    /// Not a 3D volume.
    #[error("{name}: dim is {dim:?}: only 3D volumes are read (dim[0] = 3, or 4 with dim[4] = 1)")]
    NotThreeDimensional {
        /// The file or stream.
        name: String,
        /// The header's `dim` array.
        dim: [i16; 8],
    },
    /// A spatial dimension is zero or negative. (NIfTI-1 stores dimensions as `i16`, so none exceeds
    /// 32767 and no upper bound per axis is needed.)
    #[error("{name}: dim[{axis}] is {value}, but every axis needs at least one voxel")]
    BadDimension {
        /// The file or stream.
        name: String,
        /// Index into `dim` (1, 2 or 3).
        axis: usize,
        /// The value found.
        value: i16,
    },
    /// More voxels than [`ReadLimits::max_voxels`].
    #[error("{name}: {voxels} voxels exceed the limit of {limit} (raise ReadLimits::max_voxels to read it)")]
    TooManyVoxels {
        /// The file or stream.
        name: String,
        /// Voxels the header describes.
        voxels: u64,
        /// The limit in force.
        limit: u64,
    },
    /// A datatype we do not read.
    #[error(
        "{name}: datatype {code} is not supported (uint8, int8, int16, uint16, int32, uint32, float32 and \
         float64 are)"
    )]
    UnsupportedDatatype {
        /// The file or stream.
        name: String,
        /// The header's `datatype` code.
        code: i16,
    },
    /// `vox_offset` is not a whole byte offset at or after the header.
    #[error("{name}: vox_offset {found} is not a whole number of bytes at or after the 348-byte header")]
    BadVoxOffset {
        /// The file or stream.
        name: String,
        /// The header's `vox_offset`.
        found: f32,
    },
    /// `vox_offset` points past the end of the (decompressed) file.
    #[error("{name}: vox_offset {vox_offset} lies beyond the end of the data ({length} bytes)")]
    VoxOffsetBeyondEnd {
        /// The file or stream.
        name: String,
        /// Where the header says the voxels start.
        vox_offset: u64,
        /// Bytes present (decompressed).
        length: u64,
    },
    /// The voxel data end early.
    #[error(
        "{name}: voxel data truncated: the header describes {expected_bytes} bytes, only {found_bytes} follow"
    )]
    TruncatedData {
        /// The file or stream.
        name: String,
        /// Bytes the header describes.
        expected_bytes: u64,
        /// Bytes present after `vox_offset` (decompressed).
        found_bytes: u64,
    },
    /// Data continue past what the header describes, so the header's dimensions or datatype are wrong.
    #[error("{name}: data continue past the {expected_bytes} voxel bytes the header describes (wrong dim?)")]
    TrailingData {
        /// The file or stream.
        name: String,
        /// Bytes the header describes.
        expected_bytes: u64,
    },
    /// The chosen transform does not give a valid [`Geometry`] (bad spacing, shear, NaN).
    #[error("{name}: the {transform} does not give a valid geometry: {source}")]
    Geometry {
        /// The file or stream.
        name: String,
        /// Which transform was used.
        transform: NiftiTransform,
        /// What is wrong with it.
        source: GeometryError,
    },
    /// The volume cannot be written: NIfTI-1 dimensions are `i16`.
    #[error("{name}: dimensions {dims:?} exceed NIfTI-1's limit of 32767 voxels per axis")]
    TooLargeForNifti {
        /// The file or stream.
        name: String,
        /// The volume's dimensions `(i, j, k)`.
        dims: [usize; 3],
    },
}

/// Reads a `.nii` or `.nii.gz` file into voxels of type `T`, with the default [`ReadLimits`].
pub fn read_nifti<T: Voxel>(path: &Path) -> Result<Volume<T>, NiftiError> {
    read_nifti_with(path, &ReadLimits::default())
}

/// Reads a `.nii` or `.nii.gz` file into voxels of type `T`, under the given limits.
///
/// The file is streamed (not read whole first), through the same code as [`read_nifti_from`]. A blocked
/// `.nii.gz` that turns out not to be as we write it is read again from its start by the streaming reader:
/// only a regular file, which can be opened twice, takes the parallel path.
pub fn read_nifti_with<T: Voxel>(path: &Path, limits: &ReadLimits) -> Result<Volume<T>, NiftiError> {
    let name = path.display().to_string();
    let io_error = |source| NiftiError::Io { name: name.clone(), source };
    let open = || File::open(path).map(|file| BufReader::with_capacity(CHUNK_BYTES, file));
    let reader = open().map_err(io_error)?;
    let metadata = reader.get_ref().metadata().map_err(io_error)?;
    let reopen: Option<&dyn Fn() -> io::Result<_>> = metadata.is_file().then_some(&open);
    read_source(reader, reopen, metadata.len(), &name, limits)
}

/// Reads NIfTI bytes held in memory (gzipped or not); `name` labels errors. Fuzz-friendly: any input
/// gives a volume or a [`NiftiError`], never a panic, and allocations stay within `limits`.
pub fn read_nifti_from<T: Voxel>(
    bytes: &[u8],
    name: &str,
    limits: &ReadLimits,
) -> Result<Volume<T>, NiftiError> {
    read_source(bytes, Some(&|| Ok(bytes)), bytes.len() as u64, name, limits)
}

/// Writes `vol` to `path` atomically, gzipped when the path ends in `.gz`.
pub fn write_nifti<T: Voxel>(vol: &Volume<T>, path: &Path) -> Result<(), NiftiError> {
    let name = path.display().to_string();
    let header = encode_header(vol, &name)?;
    let gzip = path.extension().is_some_and(|e| e.eq_ignore_ascii_case("gz"));
    write_atomically(path, |out| {
        if gzip {
            // The header alone in the first member: the members after it then hold whole voxels, which
            // is what lets a reader convert each member as it inflates (see `read_overlapped`).
            let mut encoder = BlockedGzWriter::new(out, Compression::new(GZIP_LEVEL), WRITTEN_VOX_OFFSET);
            write_body(&mut encoder, &header, vol.as_slice())?;
            encoder.finish()?;
            Ok(())
        } else {
            write_body(out, &header, vol.as_slice())
        }
    })
    .map_err(|source| NiftiError::Io { name, source })
}

/// Writes `vol` as uncompressed `.nii` bytes to `out` (wrap it in a gzip encoder for `.nii.gz`).
pub fn write_nifti_to<T: Voxel>(vol: &Volume<T>, mut out: impl Write) -> Result<(), NiftiError> {
    let name = "output stream";
    let header = encode_header(vol, name)?;
    write_body(&mut out, &header, vol.as_slice())
        .and_then(|()| out.flush())
        .map_err(|source| NiftiError::Io { name: name.to_owned(), source })
}

// ---------------------------------------------------------------------------------------------------
// Reading

/// Sniffs gzip by its magic bytes, then reads either the decompressed or the plain stream. A file that
/// starts as blocked gzip (as we write it, see [`crate::gzip`]) is read member by member, each inflated
/// in parallel as it arrives ([`read_overlapped`]), when the source can be read again from its start
/// (`reopen`) should it turn out otherwise: reading on would need every byte read so far kept.
fn read_source<T: Voxel, R: BufRead + Send>(
    mut reader: R,
    reopen: Option<&dyn Fn() -> io::Result<R>>,
    plain_length: u64,
    name: &str,
    limits: &ReadLimits,
) -> Result<Volume<T>, NiftiError> {
    let io_error = |source| NiftiError::Io { name: name.to_owned(), source };
    let head = reader.fill_buf().map_err(io_error)?;
    if let Some(reopen) = reopen.filter(|_| gzip::starts_blocked(head)) {
        if let Some(volume) = read_overlapped(&mut reader, plain_length, name, limits).map_err(io_error)? {
            return Ok(volume);
        }
        // Not as we write it, or faulty: read again as any gzip file, which names the fault.
        let reader = MultiGzDecoder::new(reopen().map_err(io_error)?);
        return read_stream(Input { reader, name, compressed: true }, None, limits);
    }
    if head.starts_with(&GZIP_MAGIC) {
        read_stream(Input { reader: MultiGzDecoder::new(reader), name, compressed: true }, None, limits)
    } else {
        read_stream(Input { reader, name, compressed: false }, Some(plain_length), limits)
    }
}

/// The header and geometry a blocked file's first member holds, when it inflates to exactly the header
/// up to `vox_offset` (as we write it: the voxels then start with the next member) and both are sound.
fn blocked_header(first: &gzip::Member<'_>, name: &str, limits: &ReadLimits) -> Option<(Header, Geometry)> {
    let mut scratch = Vec::new();
    let head = first.inflate(&mut scratch)?;
    let raw: &[u8; HEADER_BYTES] = head.get(..HEADER_BYTES)?.try_into().ok()?;
    let header = Header::parse(raw, name, limits).ok()?;
    let geometry = header.geometry(name).ok()?;
    (head.len() as u64 == header.vox_offset).then_some((header, geometry))
}

/// Reads a blocked gzip file (`length` bytes, as its source states) member by member, each data member
/// inflated and converted on another core as soon as it has arrived, while the reading goes on, so
/// that no core waits for the last byte (reading 160 MB takes about 0.08 s); with a member waiting for
/// each core, the reading thread inflates the next one itself, so a few members' buffers serve the whole
/// file. It takes a file laid out as we write it: the first member holding the header up to `vox_offset`,
/// each after it whole voxels, together exactly the voxels the header describes, every member inflating
/// to its stated length and CRC. Any other file, as it finds out along the way, is left (`None`) for the
/// caller to read again as any gzip file: the streaming reader reads it or names the fault.
fn read_overlapped<T: Voxel>(
    reader: &mut (impl Read + Send),
    length: u64,
    name: &str,
    limits: &ReadLimits,
) -> io::Result<Option<Volume<T>>> {
    let mut arrivals = Arrivals { reader, left: length };
    let Arrival::Member(first) = arrivals.next(Vec::new())? else { return Ok(None) };
    let Some((header, geometry)) = gzip::members(&first).and_then(|m| blocked_header(&m[0], name, limits))
    else {
        return Ok(None);
    };
    // Members can state at most this much (see `gzip::members`), so a header that claims more than the
    // bytes still to come can hold costs no allocation.
    let can_hold = arrivals.left.saturating_mul(gzip::MAX_DEFLATE_RATIO as u64);
    if header.data_bytes() > can_hold {
        return Ok(None);
    }
    let size = header.datatype.bytes();
    let mut voxels = vec![T::from_f64(0.0); header.voxel_count];
    let faulty = AtomicBool::new(false);
    let pending = AtomicUsize::new(0);
    // Members' buffers, back from their inflating: the next members are read into them, so their pages
    // are touched once (a fresh page costs about 1.5 µs here, and 159 MB of fresh buffers 0.06 CPU-s).
    let spare = Mutex::new(Vec::new());
    let read_whole = rayon::scope(|scope| -> io::Result<bool> {
        let mut unfilled = &mut voxels[..];
        loop {
            let buffer = spare.lock().map_or_else(|_| Vec::new(), |mut s| s.pop().unwrap_or_default());
            let bytes = match arrivals.next(buffer)? {
                Arrival::Member(bytes) => bytes,
                Arrival::End => return Ok(unfilled.is_empty()),
                Arrival::Other => return Ok(false),
            };
            let Some(n) = gzip::members(&bytes).map(|m| m[0].len()).filter(|n| n % size == 0) else {
                return Ok(false);
            };
            if n / size > unfilled.len() {
                return Ok(false);
            }
            let (part, after) = std::mem::take(&mut unfilled).split_at_mut(n / size);
            unfilled = after;
            let (header, faulty, spare) = (&header, &faulty, &spare);
            let inflate = move || {
                if inflate_into(&bytes, header, part).is_none() {
                    faulty.store(true, Ordering::Relaxed);
                }
                if let Ok(mut spare) = spare.lock() {
                    spare.push(bytes);
                }
            };
            // Reading runs far ahead of inflating: with enough members waiting for the other cores,
            // this one inflates the next itself instead of reading on into fresh buffers.
            if pending.load(Ordering::Acquire) < rayon::current_num_threads() {
                pending.fetch_add(1, Ordering::AcqRel);
                let pending = &pending;
                scope.spawn(move |_| {
                    inflate();
                    pending.fetch_sub(1, Ordering::AcqRel);
                });
            } else {
                inflate();
            }
        }
    })?;
    if !read_whole || faulty.into_inner() {
        return Ok(None);
    }
    Ok(Some(Volume::from_vec(header.dims, voxels, geometry).expect("the members hold exactly dims voxels")))
}

/// Inflates the one blocked member `bytes` holds and converts its voxels into `part`, in this thread's
/// scratch buffer (a member's 4 MiB, reused by the next member the thread inflates); `None` for a member
/// that does not inflate ([`gzip::Member::inflate`]).
fn inflate_into<T: Voxel>(bytes: &[u8], header: &Header, part: &mut [T]) -> Option<()> {
    thread_local! {
        static SCRATCH: std::cell::RefCell<Vec<u8>> = const { std::cell::RefCell::new(Vec::new()) };
    }
    let members = gzip::members(bytes)?;
    SCRATCH.with_borrow_mut(|scratch| {
        let inflated = members[0].inflate(scratch)?;
        header.decode_to(inflated, part);
        Some(())
    })
}

/// A blocked gzip file as it arrives from its reader: what has been read, member by member.
struct Arrivals<'r, R> {
    reader: &'r mut R,
    /// Bytes its source says are still to come: no member may state it is longer.
    left: u64,
}

/// What comes next in a file read by [`Arrivals`].
enum Arrival {
    /// A whole member, as far as its header's length says (its contents unchecked).
    Member(Vec<u8>),
    /// The end of the file, right after the last member.
    End,
    /// Bytes that are not the start of a blocked member, or a member cut short.
    Other,
}

impl<R: Read> Arrivals<'_, R> {
    /// The next arrival; a member is read into `buffer` (cleared first).
    fn next(&mut self, buffer: Vec<u8>) -> io::Result<Arrival> {
        let mut head = [0u8; gzip::HEADER_BYTES];
        let found = read_up_to(self.reader, &mut head)?;
        if found == 0 {
            return Ok(Arrival::End);
        }
        let length = gzip::stated_length(&head[..found]).filter(|&l| l as u64 <= self.left);
        let Some(length) = length else { return Ok(Arrival::Other) };
        let mut bytes = buffer;
        bytes.clear();
        bytes.reserve_exact(length);
        bytes.extend_from_slice(&head[..found]);
        self.reader.take((length - found) as u64).read_to_end(&mut bytes)?;
        self.left -= bytes.len() as u64;
        Ok(if bytes.len() == length { Arrival::Member(bytes) } else { Arrival::Other })
    }
}

/// Reads into `buf` until it is full or the reader ends; the bytes read.
fn read_up_to(reader: &mut impl Read, buf: &mut [u8]) -> io::Result<usize> {
    let mut found = 0;
    while found < buf.len() {
        match reader.read(&mut buf[found..]) {
            Ok(0) => break,
            Ok(n) => found += n,
            Err(e) if e.kind() == io::ErrorKind::Interrupted => {}
            Err(e) => return Err(e),
        }
    }
    Ok(found)
}

/// Header, geometry, then voxels; `plain_length` is the stream's length when it is known up front.
fn read_stream<T: Voxel>(
    mut input: Input<'_, impl Read>,
    plain_length: Option<u64>,
    limits: &ReadLimits,
) -> Result<Volume<T>, NiftiError> {
    let name = input.name;
    let mut raw = [0u8; HEADER_BYTES];
    let found = input.read_up_to(&mut raw)?;
    if found < HEADER_BYTES {
        return Err(NiftiError::TruncatedHeader { name: name.to_owned(), found });
    }
    let header = Header::parse(&raw, name, limits)?;
    // Geometry before data: a bad header should not cost reading a few hundred megabytes first.
    let geometry = header.geometry(name)?;
    if let Some(length) = plain_length {
        check_plain_length(length, header.vox_offset, header.data_bytes(), name)?;
    }
    let gap = header.vox_offset - HEADER_BYTES as u64;
    let skipped = input.skip(gap)?;
    if skipped < gap {
        let length = HEADER_BYTES as u64 + skipped;
        return Err(NiftiError::VoxOffsetBeyondEnd {
            name: name.to_owned(),
            vox_offset: header.vox_offset,
            length,
        });
    }
    let voxels = read_voxels(&mut input, &header, plain_length.is_some())?;
    // Also makes the gzip decoder check its CRC and length trailer.
    if input.read_up_to(&mut [0u8; 1])? > 0 {
        return Err(NiftiError::TrailingData { name: name.to_owned(), expected_bytes: header.data_bytes() });
    }
    Ok(Volume::from_vec(header.dims, voxels, geometry).expect("the reader decodes exactly dims voxels"))
}

/// An uncompressed file must hold exactly the header, the gap up to `vox_offset` and the voxels.
fn check_plain_length(length: u64, vox_offset: u64, data_bytes: u64, name: &str) -> Result<(), NiftiError> {
    let name = name.to_owned();
    let Some(found_bytes) = length.checked_sub(vox_offset) else {
        return Err(NiftiError::VoxOffsetBeyondEnd { name, vox_offset, length });
    };
    if found_bytes < data_bytes {
        return Err(NiftiError::TruncatedData { name, expected_bytes: data_bytes, found_bytes });
    }
    if found_bytes > data_bytes {
        return Err(NiftiError::TrailingData { name, expected_bytes: data_bytes });
    }
    Ok(())
}

/// Reads and converts the voxels chunk by chunk. When the length is not known (gzip), the output grows
/// with the data that actually arrive instead of trusting the header's count.
fn read_voxels<T: Voxel>(
    input: &mut Input<'_, impl Read>,
    header: &Header,
    length_known: bool,
) -> Result<Vec<T>, NiftiError> {
    let total = header.voxel_count;
    let size = header.datatype.bytes();
    let mut voxels = Vec::with_capacity(if length_known { total } else { 0 });
    let mut chunk = vec![0u8; CHUNK_BYTES.min(total * size)];
    while voxels.len() < total {
        let wanted = ((total - voxels.len()) * size).min(CHUNK_BYTES);
        let bytes = &mut chunk[..wanted];
        let got = input.read_up_to(bytes)?;
        if got < wanted {
            let found_bytes = (voxels.len() * size + got) as u64;
            let name = input.name.to_owned();
            return Err(NiftiError::TruncatedData { name, expected_bytes: header.data_bytes(), found_bytes });
        }
        reserve_doubling(&mut voxels, wanted / size, total);
        header.decode_into(bytes, &mut voxels);
    }
    Ok(voxels)
}

/// A byte source plus what is needed to turn its failures into [`NiftiError`]s.
struct Input<'a, R> {
    reader: R,
    name: &'a str,
    /// Errors from a gzip decoder mean corrupt data, not a failing disk.
    compressed: bool,
}

impl<R: Read> Input<'_, R> {
    fn error(&self, source: io::Error) -> NiftiError {
        let name = self.name.to_owned();
        let corrupt = matches!(
            source.kind(),
            io::ErrorKind::InvalidData | io::ErrorKind::InvalidInput | io::ErrorKind::UnexpectedEof
        );
        if self.compressed && corrupt {
            NiftiError::CorruptGzip { name, source }
        } else {
            NiftiError::Io { name, source }
        }
    }

    /// Fills `buf` as far as the stream goes; the count is short only at the end of the stream.
    fn read_up_to(&mut self, buf: &mut [u8]) -> Result<usize, NiftiError> {
        let found = read_up_to(&mut self.reader, buf);
        found.map_err(|e| self.error(e))
    }

    /// Discards up to `n` bytes without buffering them; returns how many there were.
    fn skip(&mut self, n: u64) -> Result<u64, NiftiError> {
        let result = io::copy(&mut (&mut self.reader).take(n), &mut io::sink());
        result.map_err(|e| self.error(e))
    }
}

/// The header fields we use, parsed and checked.
struct Header {
    dims: [usize; 3],
    voxel_count: usize,
    datatype: ElementType,
    big_endian: bool,
    vox_offset: u64,
    scaling: Scaling,
    qform_code: i16,
    sform_code: i16,
    /// `pixdim[0..=3]`: qfac, then the spacings.
    pixdim: [f64; 4],
    /// Quaternion `b, c, d`.
    quatern: DVec3,
    qoffset: DVec3,
    srow: [[f64; 4]; 3],
    /// Millimetres per header length unit.
    mm_per_unit: f64,
}

impl Header {
    fn parse(raw: &[u8; HEADER_BYTES], name: &str, limits: &ReadLimits) -> Result<Self, NiftiError> {
        let fields = Fields { raw, big_endian: is_big_endian(raw, name)? };
        let magic = &raw[offset::MAGIC..offset::MAGIC + 4];
        if magic != b"n+1\0" {
            return Err(NiftiError::BadMagic {
                name: name.to_owned(),
                found: magic.escape_ascii().to_string(),
            });
        }
        let dim: [i16; 8] = std::array::from_fn(|a| fields.i16(offset::DIM + 2 * a));
        let dims = spatial_dims(&dim, name)?;
        let voxel_count = checked_voxel_count(dims, name, limits)?;
        let code = fields.i16(offset::DATATYPE);
        let datatype = NIFTI_DATATYPES
            .into_iter()
            .find(|e| e.nifti_code() == code)
            .ok_or_else(|| NiftiError::UnsupportedDatatype { name: name.to_owned(), code })?;
        let f64_at = |at| f64::from(fields.f32(at));
        let vec3_at = |at| DVec3::new(f64_at(at), f64_at(at + 4), f64_at(at + 8));
        Ok(Self {
            dims,
            voxel_count,
            datatype,
            big_endian: fields.big_endian,
            vox_offset: parse_vox_offset(fields.f32(offset::VOX_OFFSET), name)?,
            scaling: nifti_scaling(fields.f32(offset::SCL_SLOPE), fields.f32(offset::SCL_INTER)),
            qform_code: fields.i16(offset::QFORM_CODE),
            sform_code: fields.i16(offset::SFORM_CODE),
            pixdim: std::array::from_fn(|a| f64_at(offset::PIXDIM + 4 * a)),
            quatern: vec3_at(offset::QUATERN_B),
            qoffset: vec3_at(offset::QOFFSET_X),
            srow: std::array::from_fn(|r| std::array::from_fn(|c| f64_at(offset::SROW_X + 16 * r + 4 * c))),
            mm_per_unit: mm_per_unit(raw[offset::XYZT_UNITS]),
        })
    }

    fn data_bytes(&self) -> u64 {
        (self.voxel_count * self.datatype.bytes()) as u64
    }

    /// Converts one chunk of raw voxel bytes (a whole number of voxels) and appends the voxels to `out`.
    fn decode_into<T: Voxel>(&self, bytes: &mut [u8], out: &mut Vec<T>) {
        self.datatype.decode_into(bytes, self.big_endian, self.scaling, out);
    }

    /// Converts raw voxel bytes into `out`, one voxel each.
    fn decode_to<T: Voxel>(&self, bytes: &mut [u8], out: &mut [T]) {
        self.datatype.decode_to(bytes, self.big_endian, self.scaling, out);
    }

    /// The geometry, from the transform ITK would pick (see the module documentation).
    fn geometry(&self, name: &str) -> Result<Geometry, NiftiError> {
        let failed =
            |transform| move |source| NiftiError::Geometry { name: name.to_owned(), transform, source };
        let sform = (self.sform_code > 0).then(|| self.sform_geometry());
        let qform = (self.qform_code > 0).then(|| self.qform_geometry());
        match (sform, qform) {
            (Some(Ok(s)), Some(Ok(q)))
                if self.sform_code != XFORM_SCANNER_ANAT && !same_placement(&s, &q) =>
            {
                Ok(q)
            }
            (Some(Ok(s)), _) => Ok(s),
            (Some(Err(_)), Some(Ok(q))) => Ok(q),
            (Some(Err(e)), _) => Err(failed(NiftiTransform::Sform)(e)),
            (None, Some(q)) => q.map_err(failed(NiftiTransform::Qform)),
            (None, None) => self.pixdim_geometry().map_err(failed(NiftiTransform::Pixdim)),
        }
    }

    /// Spacing = column norms of the sform's 3×3 part, direction = its normalised columns.
    fn sform_geometry(&self) -> Result<Geometry, GeometryError> {
        let column = |c: usize| DVec3::new(self.srow[0][c], self.srow[1][c], self.srow[2][c]);
        let axes = [column(0), column(1), column(2)];
        let spacing = DVec3::from(axes.map(DVec3::length));
        // A zero column divides to NaN here, but `Geometry::new` rejects its zero spacing first.
        let direction = DMat3::from_cols(axes[0] / spacing.x, axes[1] / spacing.y, axes[2] / spacing.z);
        self.lps_geometry(column(3), spacing, direction)
    }

    /// NIfTI-1 "method 2": rotation from the quaternion, `qfac` flips the k axis.
    fn qform_geometry(&self) -> Result<Geometry, GeometryError> {
        let rotation = quaternion_rotation(self.quatern);
        // pixdim[0] should be ±1; like nifti1_io, anything not negative (including 0) means +1.
        let qfac = if self.pixdim[0] < 0.0 { -1.0 } else { 1.0 };
        let direction = DMat3::from_cols(rotation.x_axis, rotation.y_axis, rotation.z_axis * qfac);
        let spacing = DVec3::new(self.pixdim[1], self.pixdim[2], self.pixdim[3]);
        self.lps_geometry(self.qoffset, spacing, direction)
    }

    /// No transform in the file: ITK 5's choice, index axes along LPS from the origin.
    fn pixdim_geometry(&self) -> Result<Geometry, GeometryError> {
        let spacing = DVec3::new(self.pixdim[1], self.pixdim[2], self.pixdim[3]);
        Geometry::new(DVec3::ZERO, spacing * self.mm_per_unit, DMat3::IDENTITY)
    }

    /// A geometry from RAS origin and direction and a spacing in header units.
    fn lps_geometry(
        &self,
        origin: DVec3,
        spacing: DVec3,
        direction: DMat3,
    ) -> Result<Geometry, GeometryError> {
        Geometry::new(ras_lps(origin) * self.mm_per_unit, spacing * self.mm_per_unit, RAS_LPS * direction)
    }
}

/// Negating x and y maps RAS to LPS and back.
const RAS_LPS: DMat3 = DMat3::from_diagonal(DVec3::new(-1.0, -1.0, 1.0));

fn ras_lps(p: DVec3) -> DVec3 {
    RAS_LPS * p
}

/// Whether a valid sform and qform place the grid the same way, as ITK judges before preferring one.
fn same_placement(a: &Geometry, b: &Geometry) -> bool {
    let close = |x: DVec3, y: DVec3| (x - y).abs().max_element() <= SAME_TRANSFORM_TOLERANCE;
    close(a.origin(), b.origin())
        && close(a.spacing(), b.spacing())
        && a.direction().abs_diff_eq(b.direction(), SAME_TRANSFORM_TOLERANCE)
}

/// Rotation matrix of the unit quaternion `(a, b, c, d)` whose `a ≥ 0` is implied by `b, c, d`.
///
/// Written out (not via glam) because hostile `b, c, d` must give a matrix `Geometry::new` rejects, never
/// an assertion.
fn quaternion_rotation(bcd: DVec3) -> DMat3 {
    let sum = bcd.length_squared();
    // As nifti1_io: when b, c, d (nearly) fill the unit sphere, a is 0 and they are renormalised.
    let (a, DVec3 { x: b, y: c, z: d }) =
        if 1.0 - sum < 1e-7 { (0.0, bcd / sum.sqrt()) } else { ((1.0 - sum).sqrt(), bcd) };
    DMat3::from_cols(
        DVec3::new(a * a + b * b - c * c - d * d, 2.0 * (b * c + a * d), 2.0 * (b * d - a * c)),
        DVec3::new(2.0 * (b * c - a * d), a * a + c * c - b * b - d * d, 2.0 * (c * d + a * b)),
        DVec3::new(2.0 * (b * d + a * c), 2.0 * (c * d - a * b), a * a + d * d - c * c - b * b),
    )
}

/// Millimetres per length unit of `xyzt_units`; unknown (0) is taken as mm, as ITK and nibabel do.
fn mm_per_unit(xyzt_units: u8) -> f64 {
    match xyzt_units & 0x07 {
        UNITS_METER => 1000.0,
        UNITS_MICRON => 0.001,
        _ => 1.0,
    }
}

/// Reads header fields in the file's byte order.
struct Fields<'a> {
    raw: &'a [u8; HEADER_BYTES],
    big_endian: bool,
}

impl Fields<'_> {
    fn bytes<const N: usize>(&self, at: usize) -> [u8; N] {
        let mut b: [u8; N] = self.raw[at..at + N].try_into().expect("field offsets lie inside the header");
        if self.big_endian {
            b.reverse();
        }
        b
    }
    fn i16(&self, at: usize) -> i16 {
        i16::from_le_bytes(self.bytes(at))
    }
    fn f32(&self, at: usize) -> f32 {
        f32::from_le_bytes(self.bytes(at))
    }
}

/// The byte order is whichever makes `sizeof_hdr` read 348.
fn is_big_endian(raw: &[u8; HEADER_BYTES], name: &str) -> Result<bool, NiftiError> {
    let field: [u8; 4] = raw[..4].try_into().expect("the header is longer than 4 bytes");
    let expected = HEADER_BYTES as i32;
    match (i32::from_le_bytes(field), i32::from_be_bytes(field)) {
        (le, _) if le == expected => Ok(false),
        (_, be) if be == expected => Ok(true),
        (found, _) => Err(NiftiError::BadHeaderSize { name: name.to_owned(), found }),
    }
}

fn spatial_dims(dim: &[i16; 8], name: &str) -> Result<[usize; 3], NiftiError> {
    if !(dim[0] == 3 || (dim[0] == 4 && dim[4] == 1)) {
        return Err(NiftiError::NotThreeDimensional { name: name.to_owned(), dim: *dim });
    }
    let mut dims = [0; 3];
    for (axis, n) in dims.iter_mut().enumerate() {
        let value = dim[axis + 1];
        *n = usize::try_from(value).ok().filter(|&n| n > 0).ok_or_else(|| NiftiError::BadDimension {
            name: name.to_owned(),
            axis: axis + 1,
            value,
        })?;
    }
    Ok(dims)
}

/// The voxel count, refused above the limit or where the byte count would not fit in memory.
fn checked_voxel_count(dims: [usize; 3], name: &str, limits: &ReadLimits) -> Result<usize, NiftiError> {
    let voxels = dims.iter().map(|&n| n as u64).product::<u64>();
    let too_many = || NiftiError::TooManyVoxels { name: name.to_owned(), voxels, limit: limits.max_voxels };
    if voxels > limits.max_voxels {
        return Err(too_many());
    }
    // Eight bytes per voxel at most; beyond `usize` (32-bit targets) the buffer could not exist.
    voxels.checked_mul(8).and_then(|b| usize::try_from(b).ok()).ok_or_else(too_many)?;
    usize::try_from(voxels).map_err(|_| too_many())
}

fn parse_vox_offset(found: f32, name: &str) -> Result<u64, NiftiError> {
    if found.is_finite() && found >= HEADER_BYTES as f32 && found.fract() == 0.0 {
        Ok(found as u64)
    } else {
        Err(NiftiError::BadVoxOffset { name: name.to_owned(), found })
    }
}

/// NIfTI-1: a zero slope means "no scaling"; like nifti1_io we treat a non-finite slope the same way,
/// and a non-finite intercept as 0.
fn nifti_scaling(slope: f32, inter: f32) -> Scaling {
    let inter = if inter.is_finite() { f64::from(inter) } else { 0.0 };
    match f64::from(slope) {
        s if s == 0.0 || !s.is_finite() => Scaling::Identity,
        s if s == 1.0 && inter == 0.0 => Scaling::Identity,
        slope => Scaling::Linear { slope, inter },
    }
}

// ---------------------------------------------------------------------------------------------------
// Writing

/// The 352 bytes before the voxels: header plus an all-zero extension flag.
fn encode_header<T: Voxel>(vol: &Volume<T>, name: &str) -> Result<[u8; WRITTEN_VOX_OFFSET], NiftiError> {
    let dims = vol.dims();
    let too_large = || NiftiError::TooLargeForNifti { name: name.to_owned(), dims };
    let to_i16 = |n: usize| i16::try_from(n).map_err(|_| too_large());
    let [ni, nj, nk] = [to_i16(dims[0])?, to_i16(dims[1])?, to_i16(dims[2])?];

    let g = vol.geometry();
    let direction = RAS_LPS * g.direction();
    let origin = ras_lps(g.origin());
    // The quaternion can only hold a rotation; a reflection is carried by qfac flipping the k axis.
    let (qfac, rotation) = if direction.determinant() < 0.0 {
        (-1.0, DMat3::from_cols(direction.x_axis, direction.y_axis, -direction.z_axis))
    } else {
        (1.0, direction)
    };
    let q = DQuat::from_mat3(&rotation);
    // NIfTI implies a = sqrt(1 - b² - c² - d²) ≥ 0; q and -q are the same rotation.
    let q = if q.w < 0.0 { -q } else { q };
    let affine = direction * DMat3::from_diagonal(g.spacing());
    let spacing = g.spacing();

    let mut h = HeaderWriter([0u8; WRITTEN_VOX_OFFSET]);
    h.i32(offset::SIZEOF_HDR, HEADER_BYTES as i32);
    for (a, v) in [3, ni, nj, nk, 1, 1, 1, 1].into_iter().enumerate() {
        h.i16(offset::DIM + 2 * a, v);
    }
    h.i16(offset::DATATYPE, T::DATATYPE);
    h.i16(offset::BITPIX, T::BITPIX);
    for (a, v) in [qfac, spacing.x, spacing.y, spacing.z, 1.0, 1.0, 1.0, 1.0].into_iter().enumerate() {
        h.f32(offset::PIXDIM + 4 * a, v);
    }
    h.f32(offset::VOX_OFFSET, WRITTEN_VOX_OFFSET as f64);
    h.f32(offset::SCL_SLOPE, 1.0);
    h.f32(offset::SCL_INTER, 0.0);
    h.0[offset::XYZT_UNITS] = UNITS_MM;
    let descrip = b"flyover-volume";
    h.0[offset::DESCRIP..offset::DESCRIP + descrip.len()].copy_from_slice(descrip);
    h.i16(offset::QFORM_CODE, XFORM_SCANNER_ANAT);
    h.i16(offset::SFORM_CODE, XFORM_SCANNER_ANAT);
    for (a, v) in [q.x, q.y, q.z, origin.x, origin.y, origin.z].into_iter().enumerate() {
        h.f32(offset::QUATERN_B + 4 * a, v);
    }
    for r in 0..3 {
        let row = affine.row(r).extend(origin[r]);
        for c in 0..4 {
            h.f32(offset::SROW_X + 16 * r + 4 * c, row[c]);
        }
    }
    h.0[offset::MAGIC..offset::MAGIC + 4].copy_from_slice(b"n+1\0");
    Ok(h.0)
}

/// Little-endian field writes into the header being built.
struct HeaderWriter([u8; WRITTEN_VOX_OFFSET]);

impl HeaderWriter {
    fn i16(&mut self, at: usize, v: i16) {
        self.0[at..at + 2].copy_from_slice(&v.to_le_bytes());
    }
    fn i32(&mut self, at: usize, v: i32) {
        self.0[at..at + 4].copy_from_slice(&v.to_le_bytes());
    }
    /// Header reals are `f32`; geometry is computed in `f64` and rounded once, here.
    fn f32(&mut self, at: usize, v: f64) {
        self.0[at..at + 4].copy_from_slice(&(v as f32).to_le_bytes());
    }
}

/// Header, then the voxels converted to little-endian bytes a chunk at a time.
fn write_body<T: Voxel>(out: &mut impl Write, header: &[u8], voxels: &[T]) -> io::Result<()> {
    out.write_all(header)?;
    write_voxels(out, voxels)
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    /// Spans two data members, the second one short.
    fn volume() -> Volume<i16> {
        let geometry = Geometry::axis_aligned(DVec3::new(-3.0, 4.0, 5.0), DVec3::new(0.7, 0.7, 1.5)).unwrap();
        Volume::from_fn([64, 64, 700], geometry, |[i, j, k]| (i * 31 + j * 7 + k) as i16 - 1000).unwrap()
    }

    /// `vol` as blocked gzip with the first member holding `first_block` bytes.
    fn blocked(vol: &Volume<i16>, first_block: usize) -> Vec<u8> {
        let mut writer = BlockedGzWriter::new(Vec::new(), Compression::fast(), first_block);
        write_nifti_to(vol, &mut writer).unwrap();
        writer.finish().unwrap()
    }

    fn streamed<T: Voxel>(bytes: &[u8]) -> Result<Volume<T>, NiftiError> {
        let input = Input { reader: MultiGzDecoder::new(bytes), name: "t", compressed: true };
        read_stream(input, None, &ReadLimits::default())
    }

    /// What `write_nifti` writes is read by the parallel path, and read as the streaming reader reads it,
    /// unconverted and converted.
    #[test]
    fn files_we_write_are_read_in_parallel_as_the_stream_reads_them() {
        let vol = volume();
        let path = std::env::temp_dir().join(format!("flyover-blocked-{}.nii.gz", std::process::id()));
        write_nifti(&vol, &path).unwrap();
        let bytes = std::fs::read(&path).unwrap();
        std::fs::remove_file(&path).unwrap();
        assert_eq!(gzip::members(&bytes).unwrap().len(), 3, "the header and two data members");
        let parallel = overlapped::<i16>(&bytes[..], bytes.len()).expect("taken");
        assert_eq!(parallel.as_slice(), vol.as_slice());
        assert_eq!(parallel, streamed::<i16>(&bytes).unwrap());
        let as_f32 = overlapped::<f32>(&bytes[..], bytes.len()).expect("taken");
        assert_eq!(as_f32, streamed::<f32>(&bytes).unwrap());
        // From a reader that hands out a few bytes at a time.
        assert_eq!(overlapped::<i16>(Dribble(&bytes), bytes.len()).expect("taken"), parallel);
    }

    /// On one thread the first data member waits for a core that is busy reading, so the reading thread
    /// inflates every member after it itself, reading each into the buffer the one before came back in.
    #[test]
    fn a_reader_ahead_of_every_core_inflates_the_next_member_itself() {
        let geometry = Geometry::axis_aligned(DVec3::ZERO, DVec3::ONE).unwrap();
        let vol = Volume::from_fn([128, 64, 700], geometry, |[i, j, k]| (i * 13 + j * 5 + k) as i16).unwrap();
        let bytes = blocked(&vol, WRITTEN_VOX_OFFSET);
        assert_eq!(gzip::members(&bytes).unwrap().len(), 4, "the header and three data members");
        let one_thread = rayon::ThreadPoolBuilder::new().num_threads(1).build().unwrap();
        let read = one_thread.install(|| overlapped::<i16>(&bytes[..], bytes.len())).expect("taken");
        assert_eq!(read.as_slice(), vol.as_slice());
    }

    /// [`read_overlapped`] on `bytes` from `reader`, `length` the length its source states: the volume,
    /// or `None` when it leaves the file to the streaming reader.
    fn overlapped<T: Voxel>(mut reader: impl Read + Send, length: usize) -> Option<Volume<T>> {
        read_overlapped::<T>(&mut reader, length as u64, "t", &ReadLimits::default()).unwrap()
    }

    /// Hands out at most 7 bytes a read, as a slow pipe might.
    struct Dribble<'a>(&'a [u8]);

    impl Read for Dribble<'_> {
        fn read(&mut self, buf: &mut [u8]) -> io::Result<usize> {
            let n = buf.len().min(7).min(self.0.len());
            buf[..n].copy_from_slice(&self.0[..n]);
            self.0 = &self.0[n..];
            Ok(n)
        }
    }

    /// A blocked file laid out otherwise, or whose header does not match its members, or with a corrupt
    /// member, is left to the streaming reader, which reads it or names the fault as for any gzip file.
    #[test]
    fn other_blocked_files_are_left_to_the_stream() {
        let (vol, limits) = (volume(), ReadLimits::default());
        let misaligned = blocked(&vol, 1001);
        assert!(overlapped::<i16>(&misaligned[..], misaligned.len()).is_none());
        assert_eq!(read_nifti_from::<i16>(&misaligned, "t", &limits).unwrap().as_slice(), vol.as_slice());

        // The header of a volume one slice taller, over this one's voxels.
        let taller = Volume::from_fn([64, 64, 701], *vol.geometry(), |_| 0i16).unwrap();
        let (mut tall, mut plain) = (Vec::new(), Vec::new());
        write_nifti_to(&taller, &mut tall).unwrap();
        write_nifti_to(&vol, &mut plain).unwrap();
        let mut writer = BlockedGzWriter::new(Vec::new(), Compression::fast(), WRITTEN_VOX_OFFSET);
        writer.write_all(&[&tall[..WRITTEN_VOX_OFFSET], &plain[WRITTEN_VOX_OFFSET..]].concat()).unwrap();
        let claims_more = writer.finish().unwrap();
        assert!(overlapped::<i16>(&claims_more[..], claims_more.len()).is_none());
        let read = read_nifti_from::<i16>(&claims_more, "t", &limits);
        assert!(matches!(read, Err(NiftiError::TruncatedData { .. })), "{read:?}");

        // A header claiming 32767³ voxels (64 TiB), over a few kilobytes: refused before any voxel
        // buffer is allocated (which would abort the process), under limits that let it through.
        let mut huge = plain[..WRITTEN_VOX_OFFSET].to_vec();
        for axis in 1..=3 {
            huge[40 + 2 * axis..42 + 2 * axis].copy_from_slice(&i16::MAX.to_le_bytes());
        }
        let mut writer = BlockedGzWriter::new(Vec::new(), Compression::fast(), WRITTEN_VOX_OFFSET);
        writer
            .write_all(&[&huge[..], &plain[WRITTEN_VOX_OFFSET..WRITTEN_VOX_OFFSET + 4096]].concat())
            .unwrap();
        let huge = writer.finish().unwrap();
        let no_limit = ReadLimits { max_voxels: u64::MAX };
        let read = read_overlapped::<i16>(&mut &huge[..], huge.len() as u64, "t", &no_limit).unwrap();
        assert!(read.is_none());
        let read = read_nifti_from::<i16>(&huge, "t", &no_limit);
        assert!(matches!(read, Err(NiftiError::TruncatedData { .. })), "{read:?}");

        let mut corrupt = blocked(&vol, WRITTEN_VOX_OFFSET);
        let at = corrupt.len() - 100;
        corrupt[at] ^= 0x5a;
        assert!(overlapped::<i16>(&corrupt[..], corrupt.len()).is_none());
        assert!(matches!(
            read_nifti_from::<i16>(&corrupt, "t", &limits),
            Err(NiftiError::CorruptGzip { .. })
        ));
    }

    /// A blocked file on disk that the parallel path leaves is read again from its start: the streaming
    /// reader reads it, or names the fault and the file.
    #[test]
    fn files_left_by_the_parallel_path_are_read_again_from_disk() {
        let vol = volume();
        let path =
            |what: &str| std::env::temp_dir().join(format!("flyover-{what}-{}.nii.gz", std::process::id()));
        let (misaligned, mut corrupt) = (blocked(&vol, 1001), blocked(&vol, WRITTEN_VOX_OFFSET));
        let at = corrupt.len() - 100;
        corrupt[at] ^= 0x5a;
        let (misaligned_path, corrupt_path) = (path("misaligned"), path("corrupt"));
        std::fs::write(&misaligned_path, &misaligned).unwrap();
        std::fs::write(&corrupt_path, &corrupt).unwrap();
        let (read, failed) = (read_nifti::<i16>(&misaligned_path), read_nifti::<i16>(&corrupt_path));
        std::fs::remove_file(&misaligned_path).unwrap();
        std::fs::remove_file(&corrupt_path).unwrap();
        assert_eq!(read.unwrap().as_slice(), vol.as_slice());
        let Err(NiftiError::CorruptGzip { name, .. }) = failed else { panic!("{failed:?}") };
        assert_eq!(name, corrupt_path.display().to_string());
    }

    /// A blocked file with any one byte changed, or cut at any length, reads or fails with an error; the
    /// parallel path takes no altered file the streaming reader refuses.
    #[test]
    fn altered_blocked_files_never_panic_nor_pass_the_parallel_path_alone() {
        let geometry = Geometry::axis_aligned(DVec3::ZERO, DVec3::ONE).unwrap();
        let vol = Volume::from_fn([9, 8, 7], geometry, |[i, j, k]| (i * j * k) as i16).unwrap();
        let file = blocked(&vol, WRITTEN_VOX_OFFSET);
        let limits = ReadLimits::default();
        let altered = (0..file.len()).map(|at| {
            let mut bad = file.clone();
            bad[at] ^= 0xa5;
            bad
        });
        let file_taken = overlapped::<i16>(&file[..], file.len()).is_some();
        assert!(file_taken, "the file itself is taken as it arrives");
        // A source that says it holds fewer bytes than it does: a member longer than what is said to be
        // left is refused, whatever it holds.
        assert!(overlapped::<i16>(&file[..], file.len() / 2).is_none());
        for bad in altered.chain((0..file.len()).map(|cut| file[..cut].to_vec())) {
            let read = read_nifti_from::<i16>(&bad, "t", &limits);
            if let Some(parallel) = overlapped::<i16>(&bad[..], bad.len()) {
                assert_eq!(parallel, streamed::<i16>(&bad).unwrap());
                assert_eq!(parallel, read.unwrap());
            }
        }
    }
}
