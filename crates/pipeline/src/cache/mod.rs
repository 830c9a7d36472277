//! The artifact cache: every stage's artifact stored in `<out>/cache/<stage>.bin`, keyed by a content hash
//! of the input and the parameters of the stage and of every stage upstream of it.
//!
//! An entry is `magic (8) | format version (u32) | stage name (u8 length, ASCII) | key (32) | payload
//! length (u64) | SHA-256 of the payload (32) | payload`, all little-endian; the payload is a series of
//! length-prefixed sections (see `codec`). Decoding checks every length against the bytes left and every
//! count against the [`DecodeLimits`] before it allocates, and rebuilds every artifact through its
//! validating constructor, so a corrupt or hostile entry is an [`EntryError`], never a panic or a
//! trusted value. A stage never reads the cache: the
//! pipeline does, and recomputes whatever entry is missing, stale or corrupt.

mod bytes;
mod codec;
mod key;
mod manifest;
mod store;

use std::path::PathBuf;

use sha2::{Digest, Sha256};

pub(crate) use codec::Artifact;
pub use codec::{Payload, decode_payload};
pub(crate) use key::{Key, KeyChain};
pub(crate) use manifest::{MANIFEST_FILE, Manifest};
pub(crate) use store::{Lookup, Store};

use bytes::{Reader, Writer};

/// The first bytes of every entry.
pub const MAGIC: [u8; 8] = *b"FLYCACHE";

/// The entry format's version: part of every key too, so entries of another version are never read as
/// this one's. Raise it whenever the payload layout or a stage's meaning changes.
pub const FORMAT_VERSION: u32 = 2;

/// A stage name is at most this long.
const MAX_STAGE_NAME: usize = 32;

/// The stages that have an entry, in pipeline order: every stage.
pub const CACHED_STAGES: [&str; 8] =
    ["segment", "centerline", "mesh", "rings", "split", "camera", "render", "coverage"];

/// The most bytes an entry's header takes, up to and including its key.
const MAX_HEADER_TO_KEY: usize = MAGIC.len() + 4 + 1 + MAX_STAGE_NAME + 32;

/// One decoded entry.
#[derive(Debug)]
pub struct Entry {
    /// The stage that wrote it.
    pub stage: String,
    /// The content hash of its inputs and parameters.
    pub key: [u8; 32],
    /// The artifact, rebuilt through its constructors (the parts that need upstream artifacts to be
    /// rebuilt are checked as far as they go alone).
    pub payload: Payload,
}

/// The most a payload may hold: the decoder refuses a larger count before it allocates for it. The
/// bytes of an entry bound every list already, except the mask, whose run lengths expand a few bytes
/// into as many voxels as they say; the limits bound that, and keep a fuzz target's iterations small.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct DecodeLimits {
    /// Voxels of the mask's grid (and distance values, components: one at most per voxel).
    pub max_voxels: u64,
    /// Triangles of one mesh: the surface, or a half (and ring labels, source triangles: one per
    /// triangle).
    pub max_triangles: u64,
    /// Vertices of one mesh, centerline points and rings, camera frames and elevations.
    pub max_points: u64,
}

impl Default for DecodeLimits {
    /// What a run can make, so that the pipeline refuses no entry it wrote: the reader's
    /// [`MAX_VOXELS`](flyover_volume::MAX_VOXELS); twice the extractor's
    /// [`HARD_TRIANGLE_LIMIT`](flyover_mesh::HARD_TRIANGLE_LIMIT), since the cut splits a triangle into
    /// up to two on one side; and twice the voxels for points, since a centerline has at most one point
    /// a voxel and the fly-over two frames a point.
    fn default() -> Self {
        let voxels = flyover_volume::MAX_VOXELS;
        let triangles = 2 * flyover_mesh::HARD_TRIANGLE_LIMIT as u64;
        Self { max_voxels: voxels, max_triangles: triangles, max_points: 2 * voxels }
    }
}

/// Why bytes are not a usable entry.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum EntryError {
    /// The bytes do not start with [`MAGIC`].
    #[error("not a flyover cache entry (the magic bytes are missing)")]
    BadMagic,
    /// Another format version wrote it.
    #[error("format version {found}, this build reads {FORMAT_VERSION}")]
    Version {
        /// The version found.
        found: u32,
    },
    /// Fewer bytes than a field needs.
    #[error("truncated at {what}: {needed} bytes needed, {left} left")]
    Truncated {
        /// The field.
        what: &'static str,
        /// Bytes it needs.
        needed: u64,
        /// Bytes there were.
        left: u64,
    },
    /// Bytes left over after a section or the entry.
    #[error("{extra} unexpected byte(s) after {what}")]
    TrailingBytes {
        /// What ended there.
        what: &'static str,
        /// How many bytes followed.
        extra: u64,
    },
    /// The payload does not match its checksum.
    #[error("payload checksum mismatch: the entry is corrupt")]
    Checksum,
    /// A count beyond the [`DecodeLimits`], refused before anything is allocated for it.
    #[error("{what}: {count} exceed the limit of {limit}")]
    OverLimit {
        /// What was counted.
        what: &'static str,
        /// The count the entry states.
        count: u64,
        /// The limit.
        limit: u64,
    },
    /// The stage name is not one with an entry.
    #[error("unknown stage `{0}`")]
    UnknownStage(String),
    /// A value is out of range, or an artifact's constructor refused the parts.
    #[error("{what}: {problem}")]
    Invalid {
        /// What was being decoded.
        what: &'static str,
        /// Why it is refused.
        problem: String,
    },
}

/// Why the cache could not be used or written; always names the file.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum CacheError {
    /// The entry could not be read.
    #[error("cache entry {}: {source}", .path.display())]
    Read {
        /// The file.
        path: PathBuf,
        /// What the system said.
        source: std::io::Error,
    },
    /// The entry's bytes are corrupt, truncated or from another format.
    #[error("cache entry {}: {source}", .path.display())]
    Corrupt {
        /// The file.
        path: PathBuf,
        /// What is wrong with it.
        source: EntryError,
    },
    /// A well-formed entry that does not fit the artifacts upstream of it.
    #[error("cache entry {}: does not fit the stages before it: {message}", .path.display())]
    Mismatch {
        /// The file.
        path: PathBuf,
        /// What the constructor said.
        message: String,
    },
    /// The entry could not be written.
    #[error("cannot write cache entry {}: {source}", .path.display())]
    Write {
        /// The file.
        path: PathBuf,
        /// What the system said.
        source: std::io::Error,
    },
}

/// Decodes an entry: the header, the checksum, then every section of the payload; anything but a
/// complete, well-formed entry is an error. Safe on arbitrary bytes (a fuzz target's entry point). The
/// payload is decoded under the default [`DecodeLimits`], which any entry a run wrote fits.
pub fn decode_entry(bytes: &[u8]) -> Result<Entry, EntryError> {
    let mut r = Reader::new(bytes);
    if r.take(MAGIC.len(), "magic").map_err(|_| EntryError::BadMagic)? != MAGIC {
        return Err(EntryError::BadMagic);
    }
    let found = r.u32("format version")?;
    if found != FORMAT_VERSION {
        return Err(EntryError::Version { found });
    }
    let name_len = usize::from(r.u8("stage name length")?);
    if name_len > MAX_STAGE_NAME {
        let problem = format!("{name_len} bytes, at most {MAX_STAGE_NAME}");
        return Err(EntryError::Invalid { what: "stage name", problem });
    }
    let name = r.take(name_len, "stage name")?;
    let stage = String::from_utf8_lossy(name).into_owned();
    let key: [u8; 32] = r.take(32, "key")?.try_into().expect("take returns 32 bytes");
    let payload_len = r.u64("payload length")?;
    let checksum = r.take(32, "checksum")?;
    let payload = r.take(usize::try_from(payload_len).unwrap_or(usize::MAX), "payload")?;
    r.finish("payload")?;
    if Sha256::digest(payload).as_slice() != checksum {
        return Err(EntryError::Checksum);
    }
    let payload = codec::decode_payload(&stage, payload, &DecodeLimits::default())?;
    Ok(Entry { stage, key, payload })
}

/// Whether `prefix`, the first bytes of an entry (at least [`MAX_HEADER_TO_KEY`] of them, or all), says
/// it is an entry of this format for `stage` under `key`: a look at the header alone, for deciding ahead
/// what a run will need; the payload is checked when the entry is read.
fn header_is(prefix: &[u8], stage: &str, key: &Key) -> bool {
    let mut r = Reader::new(prefix);
    let mut field = |n| r.take(n, "header").ok();
    field(MAGIC.len()) == Some(&MAGIC[..])
        && field(4) == Some(&FORMAT_VERSION.to_le_bytes()[..])
        && field(1) == Some(&[stage.len() as u8][..])
        && field(stage.len()) == Some(stage.as_bytes())
        && field(32) == Some(&key.as_bytes()[..])
}

/// Encodes `artifact` as the entry of its stage under `key`.
pub(crate) fn encode_entry(key: &Key, artifact: &Artifact<'_>) -> Vec<u8> {
    let payload = codec::encode_payload(artifact);
    let stage = artifact.stage();
    let mut w = Writer::default();
    w.bytes(&MAGIC);
    w.u32(FORMAT_VERSION);
    w.u8(u8::try_from(stage.len()).expect("stage names are short"));
    w.bytes(stage.as_bytes());
    w.bytes(key.as_bytes());
    w.usize(payload.len());
    w.bytes(&Sha256::digest(&payload));
    w.bytes(&payload);
    w.into_bytes()
}
