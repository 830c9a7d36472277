//! Fuzz target: the artifact cache's format, one stage's payload or a whole entry.
//!
//! The first byte picks what the rest is: below `CACHED_STAGES.len()`, the payload of `CACHED_STAGES[byte]`,
//! decoded under small limits; anything else (the seeds use 0xFF) a whole entry. One target for all stages rather than one each: the payloads share
//! their section, list and mesh decoding, so mutations found on one stage's seeds help the others, and
//! one run of the time issue 8 asks for covers every stage. A whole entry rarely gets past its SHA-256
//! checksum, so the entry half tests the header; the payload half is where the decoding is.
#![no_main]

use flyover_pipeline::cache::{CACHED_STAGES, DecodeLimits, decode_entry, decode_payload};
use libfuzzer_sys::fuzz_target;

/// Enough for the seeds (the entries of `cargo xtask fuzz`'s 36 × 36 × 16 scan, some 2 000 triangles), small
/// enough that a mask whose run lengths claim 2³¹ voxels is refused before it costs libFuzzer's memory
/// limit, and that no iteration is slow.
const LIMITS: DecodeLimits =
    DecodeLimits { max_voxels: 1 << 16, max_triangles: 1 << 16, max_points: 1 << 16 };

fuzz_target!(|data: &[u8]| {
    let Some((&selector, rest)) = data.split_first() else { return };
    // Any outcome but a panic, an abort or a runaway allocation is fine: errors are the expected answer.
    match CACHED_STAGES.get(usize::from(selector)) {
        Some(stage) => drop(decode_payload(stage, rest, &LIMITS)),
        None => drop(decode_entry(rest)),
    }
});
