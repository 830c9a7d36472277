//! What the fuzz targets share: how one fuzz input holds several files.
//!
//! An input is a run of parts, each a little-endian `u32` byte count then that many bytes; a count that
//! runs past the end takes what is left, and a short tail that cannot hold a count is dropped. The
//! seeds `cargo xtask fuzz` writes are framed the same way (`xtask/src/fuzz.rs`, `frame`).

/// The most parts one input is split into: enough for a header and its data file, or a small series.
pub const MAX_PARTS: usize = 8;

/// Splits a fuzz input into at most [`MAX_PARTS`] parts (see the crate documentation).
pub fn parts(mut data: &[u8]) -> Vec<&[u8]> {
    let mut parts = Vec::new();
    while parts.len() < MAX_PARTS && data.len() >= 4 {
        let (count, rest) = data.split_at(4);
        let count = u32::from_le_bytes([count[0], count[1], count[2], count[3]]) as usize;
        let (part, rest) = rest.split_at(count.min(rest.len()));
        parts.push(part);
        data = rest;
    }
    parts
}
