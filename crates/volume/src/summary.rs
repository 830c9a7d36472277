//! Deterministic text summaries of volumes and lumen masks for golden files, and the hash they use.

use std::fmt::Write;

use crate::{LumenMask, Volume};

/// FNV-1a, 64 bit: a stable, dependency-free fingerprint of integer data for golden files (not for security).
pub fn fnv1a64(bytes: impl IntoIterator<Item = u8>) -> u64 {
    bytes
        .into_iter()
        .fold(0xcbf2_9ce4_8422_2325, |h, b| (h ^ u64::from(b)).wrapping_mul(0x0000_0100_0000_01b3))
}

/// Dimensions, geometry and bounds of a grid, one `key = value` per line.
pub fn geometry_summary<T: Clone>(volume: &Volume<T>) -> String {
    let g = volume.geometry();
    let v3 = |v: glam::DVec3| format!("{:.4} {:.4} {:.4}", v.x, v.y, v.z);
    let d = g.direction();
    let mut s = String::new();
    let [ni, nj, nk] = volume.dims();
    let _ = writeln!(s, "dims = {ni} {nj} {nk}");
    let _ = writeln!(s, "spacing_mm = {}", v3(g.spacing()));
    let _ = writeln!(s, "origin_mm = {}", v3(g.origin()));
    let _ = writeln!(s, "direction = {} | {} | {}", v3(d.x_axis), v3(d.y_axis), v3(d.z_axis));
    s
}

/// The lumen's figures and a hash of its voxels, one `key = value` per line.
pub fn summary(lumen: &LumenMask) -> String {
    let st = lumen.stats();
    let mut s = geometry_summary(lumen.mask());
    let (lo, hi) = st.bbox_mm;
    let _ = writeln!(s, "voxels = {}", st.voxels);
    let _ = writeln!(s, "volume_ml = {:.3}", st.volume_ml);
    let _ = writeln!(s, "bbox_index = {:?} {:?}", st.bbox.min, st.bbox.max);
    let _ = writeln!(
        s,
        "bbox_mm = {:.2} {:.2} {:.2} {:.2} {:.2} {:.2}",
        lo[0], lo[1], lo[2], hi[0], hi[1], hi[2]
    );
    let _ = writeln!(s, "components = {}", st.components.len());
    let _ = writeln!(s, "chosen = {}", st.chosen);
    for (n, c) in st.components.iter().take(5).enumerate() {
        let _ = writeln!(s, "component_{n} = {} voxels, border {}", c.voxels, c.touches_border);
    }
    let _ = writeln!(s, "filled_voxels = {}", st.filled_voxels);
    let _ = writeln!(s, "mask_fnv1a64 = {:016x}", fnv1a64(lumen.mask().as_slice().iter().copied()));
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fnv_matches_reference_vectors() {
        // Published FNV-1a 64 test vectors.
        assert_eq!(fnv1a64(*b""), 0xcbf2_9ce4_8422_2325);
        assert_eq!(fnv1a64(*b"a"), 0xaf63_dc4c_8601_ec8c);
        assert_eq!(fnv1a64(*b"foobar"), 0x8594_4171_f739_67e8);
    }
}
