//! Blocked gzip: `.gz` output written as independent gzip members, each announcing its own length, so
//! that writing deflates and reading inflates on every core; and the parsing of such files.
//!
//! A member is an ordinary RFC 1952 gzip member whose header carries one extra subfield, `FY` (four
//! bytes: the member's whole length, header and trailer included, little endian). Any gzip reader reads
//! the file as the concatenation of the members' data (zlib's `gzread`, Python's `gzip`, so nibabel and
//! ITK); ours finds every member from the lengths without inflating, and inflates them in parallel. The
//! first member can be given a length of its own, so that a file's header arrives alone and the
//! members after it hold whole voxels. Deflating 4 MiB blocks apart from one another costs almost
//! nothing in size, as deflate only looks 32 KiB back.
//!
//! Nothing here trusts what it parses: [`members`] only reports a file whose members tile it exactly,
//! each with the subfield, and [`Member::inflate`] checks the data inflate to the announced length and
//! CRC. Anything else is left to the streaming decoder, which reads every gzip file and names its faults.

use std::io::{self, Write};

use flate2::write::DeflateEncoder;
use flate2::{Compression, Crc, Decompress, FlushDecompress, Status};
use rayon::prelude::*;

/// Uncompressed bytes per member after the first: a multiple of every voxel size, large enough that a
/// member's header and its fresh deflate dictionary cost nothing, small enough to spread 100 MB over
/// dozens of members.
pub(crate) const BLOCK_BYTES: usize = 4 << 20;

/// Members deflated at a time, per thread: enough to keep every core busy to the last block of a batch.
const BATCH_PER_THREAD: usize = 2;

/// ID1, ID2, CM (deflate), FLG (FEXTRA), MTIME (0: none), XFL, OS (unknown).
const HEADER_START: [u8; 10] = [0x1f, 0x8b, 8, 4, 0, 0, 0, 0, 0, 255];
/// XLEN (8), then the subfield: SI1 `F`, SI2 `Y`, LEN (4).
const EXTRA_START: [u8; 6] = [8, 0, b'F', b'Y', 4, 0];
/// Header bytes of a member: the fixed part, the extra field and the member length it holds.
pub(crate) const HEADER_BYTES: usize = HEADER_START.len() + EXTRA_START.len() + 4;
/// Trailer bytes of a member: CRC-32 and ISIZE.
const TRAILER_BYTES: usize = 8;
/// The most deflate can expand data by: a 258-byte match coded in 2 bits. A member whose trailer states
/// more is lying, and is refused before anything is allocated for it.
pub(crate) const MAX_DEFLATE_RATIO: usize = 1032;

/// A [`Write`] that gzips what it is given as blocked gzip members (see the module documentation):
/// the first `first_block` bytes in one member, then [`BLOCK_BYTES`] per member. Call
/// [`BlockedGzWriter::finish`] to write the rest; dropping it loses what is still buffered.
pub(crate) struct BlockedGzWriter<W: Write> {
    out: W,
    level: Compression,
    /// The block being filled, and the length it is filled to before it is deflated: `first_block` for
    /// the first, [`BLOCK_BYTES`] after it.
    block: Vec<u8>,
    block_bytes: usize,
    /// Full blocks waiting to be deflated together.
    full: Vec<Vec<u8>>,
    /// Whether a member has been written or is waiting: an empty input still gets one (empty) member.
    any: bool,
}

impl<W: Write> BlockedGzWriter<W> {
    /// Gzips into `out` at `level`; the first member holds `first_block` bytes (at most [`BLOCK_BYTES`]).
    pub(crate) fn new(out: W, level: Compression, first_block: usize) -> Self {
        let block_bytes = first_block.clamp(1, BLOCK_BYTES);
        Self { out, level, block: Vec::with_capacity(block_bytes), block_bytes, full: Vec::new(), any: false }
    }

    /// Writes every member still buffered and returns the output.
    pub(crate) fn finish(mut self) -> io::Result<W> {
        if !self.block.is_empty() || !self.any {
            self.full.push(std::mem::take(&mut self.block));
        }
        self.deflate_full()?;
        self.out.flush()?;
        Ok(self.out)
    }

    /// Deflates the full blocks in parallel and writes their members in order.
    fn deflate_full(&mut self) -> io::Result<()> {
        let level = self.level;
        let members: Vec<io::Result<Vec<u8>>> = self.full.par_iter().map(|b| member(b, level)).collect();
        self.full.clear();
        for m in members {
            self.out.write_all(&m?)?;
        }
        Ok(())
    }
}

impl<W: Write> Write for BlockedGzWriter<W> {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        let taken = buf.len().min(self.block_bytes - self.block.len());
        self.block.extend_from_slice(&buf[..taken]);
        if self.block.len() == self.block_bytes {
            self.any = true;
            self.full.push(std::mem::replace(&mut self.block, Vec::with_capacity(BLOCK_BYTES)));
            self.block_bytes = BLOCK_BYTES;
            if self.full.len() >= BATCH_PER_THREAD * rayon::current_num_threads() {
                self.deflate_full()?;
            }
        }
        Ok(taken)
    }

    /// Only what the caller's writes have filled into members reaches the output; a partly filled
    /// block waits for [`BlockedGzWriter::finish`].
    fn flush(&mut self) -> io::Result<()> {
        self.out.flush()
    }
}

/// `data` as one blocked gzip member.
fn member(data: &[u8], level: Compression) -> io::Result<Vec<u8>> {
    let mut deflater = DeflateEncoder::new(Vec::with_capacity(HEADER_BYTES + data.len() / 2), level);
    // The header goes in front of the deflate data once their length is known: reserve its room.
    deflater.get_mut().extend_from_slice(&[0; HEADER_BYTES]);
    deflater.write_all(data)?;
    let mut bytes = deflater.finish()?;
    let mut crc = Crc::new();
    crc.update(data);
    bytes.extend_from_slice(&crc.sum().to_le_bytes());
    // ISIZE is the length modulo 2³², as RFC 1952 defines it (a block is far shorter).
    bytes.extend_from_slice(&(data.len() as u32).to_le_bytes());
    let length = u32::try_from(bytes.len()).map_err(|_| io::Error::other("a gzip member over 4 GiB"))?;
    bytes[..HEADER_START.len()].copy_from_slice(&HEADER_START);
    bytes[HEADER_START.len()..HEADER_BYTES - 4].copy_from_slice(&EXTRA_START);
    bytes[HEADER_BYTES - 4..HEADER_BYTES].copy_from_slice(&length.to_le_bytes());
    Ok(bytes)
}

/// One member of a blocked gzip file: its deflate data, and the length and CRC-32 of what they inflate
/// to, as its trailer states them.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Member<'a> {
    deflated: &'a [u8],
    length: usize,
    crc: u32,
}

/// Whether `head`, the start of a file, is the header of a blocked gzip member.
pub(crate) fn starts_blocked(head: &[u8]) -> bool {
    head.starts_with(&HEADER_START) && head[HEADER_START.len()..].starts_with(&EXTRA_START)
}

/// The whole length of the blocked gzip member `bytes` start with, as its header states it, header and
/// trailer included; `None` when they do not start with a whole member header, or it states a length
/// too short to hold one.
pub(crate) fn stated_length(bytes: &[u8]) -> Option<usize> {
    if !starts_blocked(bytes) {
        return None;
    }
    let length = u32::from_le_bytes(bytes.get(HEADER_BYTES - 4..HEADER_BYTES)?.try_into().ok()?);
    usize::try_from(length).ok().filter(|&l| l >= HEADER_BYTES + TRAILER_BYTES)
}

/// The members of `bytes` when they are blocked gzip members from the first byte to the last, none
/// stating it inflates to more than [`BLOCK_BYTES`], or to more than deflate can expand its data to;
/// `None` for any other file, gzip or not. So what the members state adds up to at most about a
/// thousand times the file's length.
pub(crate) fn members(bytes: &[u8]) -> Option<Vec<Member<'_>>> {
    let mut members = Vec::new();
    let mut rest = bytes;
    while !rest.is_empty() {
        let length = stated_length(rest).filter(|&l| l <= rest.len())?;
        let (member, after) = rest.split_at(length);
        let (body, trailer) = member[HEADER_BYTES..].split_at(length - HEADER_BYTES - TRAILER_BYTES);
        let word =
            |at: usize| u32::from_le_bytes([trailer[at], trailer[at + 1], trailer[at + 2], trailer[at + 3]]);
        let inflated = usize::try_from(word(4)).ok()?;
        if inflated > BLOCK_BYTES || inflated > body.len().saturating_mul(MAX_DEFLATE_RATIO) {
            return None;
        }
        members.push(Member { deflated: body, length: inflated, crc: word(0) });
        rest = after;
    }
    (!members.is_empty()).then_some(members)
}

impl Member<'_> {
    /// Bytes the member inflates to, as its trailer states.
    pub(crate) fn len(&self) -> usize {
        self.length
    }

    /// Inflates the member into `scratch` (resized to fit) and returns the bytes, when its deflate data
    /// end exactly where the member does, inflate to exactly [`Member::len`] bytes and match its CRC;
    /// `None` otherwise.
    pub(crate) fn inflate<'s>(&self, scratch: &'s mut Vec<u8>) -> Option<&'s mut [u8]> {
        // One byte of room past the stated length: output that runs on is caught, not cut off.
        scratch.resize(self.length + 1, 0);
        let mut inflater = Decompress::new(false);
        let status = inflater.decompress(self.deflated, scratch, FlushDecompress::Finish).ok()?;
        let ended = status == Status::StreamEnd
            && inflater.total_in() == self.deflated.len() as u64
            && inflater.total_out() == self.length as u64;
        let bytes = &mut scratch[..self.length];
        let mut crc = Crc::new();
        crc.update(bytes);
        (ended && crc.sum() == self.crc).then_some(bytes)
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use std::io::Read;

    use flate2::read::MultiGzDecoder;

    use super::*;

    fn blocked(data: &[u8], first_block: usize) -> Vec<u8> {
        let mut writer = BlockedGzWriter::new(Vec::new(), Compression::fast(), first_block);
        // In uneven pieces, as a caller writes a header and then chunks of voxels.
        for piece in data.chunks(1_000_003) {
            writer.write_all(piece).unwrap();
        }
        writer.finish().unwrap()
    }

    fn inflate_all(file: &[u8]) -> Option<Vec<u8>> {
        let mut scratch = Vec::new();
        let members = members(file)?;
        let parts = members.iter().map(|m| m.inflate(&mut scratch).map(|b| b.to_vec()));
        parts.collect::<Option<Vec<_>>>().map(|p| p.concat())
    }

    fn data(length: usize) -> Vec<u8> {
        (0..length).map(|i| (i * 7 / 1000 % 251) as u8).collect()
    }

    /// Members of the stated sizes, read back bit for bit both by their index and by a plain
    /// multi-member gzip decoder (which is how every other reader sees the file).
    #[test]
    fn blocked_members_read_back_by_index_and_as_plain_gzip() {
        let data = data(2 * BLOCK_BYTES + 12_345);
        let file = blocked(&data, 352);
        let sizes: Vec<usize> = members(&file).unwrap().iter().map(Member::len).collect();
        assert_eq!(sizes, [352, BLOCK_BYTES, BLOCK_BYTES, 12_345 - 352]);
        assert_eq!(inflate_all(&file).unwrap(), data);
        let mut plain = Vec::new();
        MultiGzDecoder::new(&file[..]).read_to_end(&mut plain).unwrap();
        assert_eq!(plain, data);
    }

    #[test]
    fn empty_input_is_one_empty_member() {
        let file = blocked(&[], 352);
        assert_eq!(members(&file).unwrap().iter().map(Member::len).collect::<Vec<_>>(), [0]);
        assert_eq!(inflate_all(&file).unwrap(), Vec::<u8>::new());
    }

    /// A plain gzip file, a blocked one with anything after it or cut short, and a member whose length
    /// field points past the end are not blocked files; a member whose data, stated length or CRC are
    /// wrong does not inflate.
    #[test]
    fn anything_but_whole_sound_members_is_refused() {
        let data = data(100_000);
        let file = blocked(&data, 1000);
        let mut plain = flate2::write::GzEncoder::new(Vec::new(), Compression::fast());
        plain.write_all(&data).unwrap();
        assert!(members(&plain.finish().unwrap()).is_none(), "plain gzip");
        assert!(members(&[file.clone(), vec![0]].concat()).is_none(), "trailing byte");
        assert!(members(&file[..file.len() - 1]).is_none(), "cut short");
        let mut long = file.clone();
        long[HEADER_BYTES - 4..HEADER_BYTES].copy_from_slice(&u32::MAX.to_le_bytes());
        assert!(members(&long).is_none(), "length past the end");

        let first = members(&file).unwrap()[0].deflated.len() + HEADER_BYTES + TRAILER_BYTES;
        let mut scratch = Vec::new();
        for (what, at) in [("data", HEADER_BYTES + 5), ("crc", first - 8), ("length", first - 4)] {
            let mut bad = file.clone();
            bad[at] ^= 0x55;
            let refused = members(&bad).is_none_or(|m| m[0].inflate(&mut scratch).is_none());
            assert!(refused, "corrupt {what}");
        }
    }
}
