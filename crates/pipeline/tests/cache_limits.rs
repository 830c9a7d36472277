//! The cache decoder's limits: a payload stating more voxels, triangles or points than its
//! [`DecodeLimits`] is refused with [`EntryError::OverLimit`] before anything is allocated for it, however
//! few bytes it takes to say so.
#![allow(clippy::unwrap_used)]

use flyover_pipeline::cache::{DecodeLimits, EntryError, decode_payload};

/// The fuzz target's limits (`fuzz/fuzz_targets/cache.rs`).
const SMALL: DecodeLimits = DecodeLimits { max_voxels: 1 << 16, max_triangles: 1 << 16, max_points: 1 << 16 };

/// Little-endian fields, the way the cache writes them.
#[derive(Default)]
struct Fields(Vec<u8>);

impl Fields {
    fn u64(mut self, v: u64) -> Self {
        self.0.extend(v.to_le_bytes());
        self
    }

    fn f64s(mut self, vs: &[f64]) -> Self {
        vs.iter().for_each(|v| self.0.extend(v.to_le_bytes()));
        self
    }

    fn u32s(mut self, vs: &[u32]) -> Self {
        vs.iter().for_each(|v| self.0.extend(v.to_le_bytes()));
        self
    }

    /// Appends `inner` as a section: its length, then its bytes.
    fn section(self, inner: Fields) -> Self {
        let mut out = self.u64(inner.0.len() as u64);
        out.0.extend(inner.0);
        out
    }
}

/// The start of a segment payload: the grid (1 mm voxels, axis-aligned) and the mask's run lengths.
fn mask_payload(dims: [u64; 3], runs: &[u32]) -> Vec<u8> {
    let grid = dims.iter().fold(Fields::default(), |f, &d| f.u64(d));
    let identity = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0];
    let grid = grid.f64s(&[0.0; 3]).f64s(&[1.0; 3]).f64s(&identity);
    let runs = Fields::default().u64(runs.len() as u64).u32s(runs);
    Fields::default().section(grid).section(runs).0
}

#[test]
fn a_mask_over_the_voxel_limit_is_refused_before_its_runs_are_expanded() {
    // 196 bytes whose one run of 0s covers 2³¹ voxels: 2 GiB once expanded, past libFuzzer's memory.
    let payload = mask_payload([2048, 1024, 1024], &[1 << 31]);
    assert!(payload.len() < 200, "{}", payload.len());
    let err = decode_payload("segment", &payload, &SMALL).unwrap_err();
    assert_eq!(err, EntryError::OverLimit { what: "mask voxels", count: 1 << 31, limit: 1 << 16 });
    // One slice more is past the real limit (`MAX_VOXELS`, 2³¹) too; dims whose product overflows are
    // refused the same way.
    let err = decode_payload("segment", &mask_payload([2048, 1024, 1025], &[0]), &DecodeLimits::default());
    assert!(matches!(err, Err(EntryError::OverLimit { what: "mask voxels", .. })), "{err:?}");
    let err = decode_payload("segment", &mask_payload([u64::MAX, 2, 1], &[0]), &DecodeLimits::default());
    assert!(matches!(err, Err(EntryError::OverLimit { count: u64::MAX, .. })), "{err:?}");
}

#[test]
fn a_mask_within_the_limit_is_decoded_up_to_its_next_section() {
    // 2¹⁶ voxels, all 0: the limit admits it, and decoding goes on to the components, which are missing.
    let payload = mask_payload([64, 32, 32], &[1 << 16]);
    let err = decode_payload("segment", &payload, &SMALL).unwrap_err();
    assert!(matches!(err, EntryError::Truncated { what: "components", .. }), "{err}");
}

/// A mesh payload's first section with `positions` and `triangles` as its counts and no items.
fn mesh_counts(positions: u64, triangles: u64) -> Vec<u8> {
    let mesh = Fields::default().u64(positions).u64(0).u64(triangles);
    Fields::default().section(mesh).0
}

#[test]
fn triangle_and_point_counts_over_the_limits_are_refused_before_their_bytes_are_looked_for() {
    let err = decode_payload("mesh", &mesh_counts(0, 1 << 17), &SMALL).unwrap_err();
    assert_eq!(err, EntryError::OverLimit { what: "triangles", count: 1 << 17, limit: 1 << 16 });
    let err = decode_payload("mesh", &mesh_counts(1 << 17, 0), &SMALL).unwrap_err();
    assert_eq!(err, EntryError::OverLimit { what: "positions", count: 1 << 17, limit: 1 << 16 });
    // Within the limits, the same counts are only short of bytes.
    let err = decode_payload("mesh", &mesh_counts(0, 1 << 16), &SMALL).unwrap_err();
    assert!(matches!(err, EntryError::Truncated { what: "triangles", .. }), "{err}");
}
