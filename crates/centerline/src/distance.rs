//! `DistanceField`: the exact Euclidean distance from each lumen voxel to the wall, mm, on a cropped grid.
//!
//! Convention (voxel centres): `D(v)` is the distance from the centre of lumen voxel `v` to the centre of the
//! nearest non-lumen voxel; non-lumen voxels hold 0, so `D > 0` exactly on the lumen. The wall lies
//! between the last lumen centre and the first non-lumen one, so at a single voxel `D` overshoots it by
//! up to a voxel; but on a tube's axis `D` is the least of many such distances, all round the tube, and
//! lands within a small fraction of a voxel of the true radius. Measured on the phantom, radii taken as
//! `D` on the centerline are 2.5–3.5 % from the truth on average, and about three times that with half a
//! voxel subtracted (the boundary-midpoint convention), so `D` is used as is (see
//! [`crate::CenterlineParams::wall_offset_voxels`]).
//!
//! The field covers the lumen's bounding box plus a one-voxel margin, and holds values on the lumen
//! voxels only, run by run along `i` (the lumen is a few per cent even of its own bounding box). The margin is non-lumen by construction (even where the bounding box touches the scan's border:
//! beyond the scan counts as wall), so every lumen voxel has all six face neighbours inside the grid, and
//! every grid line holds a non-lumen voxel, which keeps every distance finite.

use flyover_volume::{Geometry, LumenMask, Volume};
use glam::DVec3;

use crate::CenterlineError;
use crate::passes;
use crate::sparse::{LumenRows, RowLayout};

/// Distance to the wall of every lumen voxel of the lumen's bounding box (plus margin), mm.
#[derive(Clone, Debug, PartialEq)]
pub struct DistanceField {
    geometry: Geometry,
    source_offset: [i64; 3],
    /// `D` on the lumen voxels, run by run; the rest of the box is wall (0).
    lumen: LumenRows,
    max_voxel: [usize; 3],
}

impl DistanceField {
    /// Placement of the cropped grid: the mask's spacing and direction, origin at the crop's corner voxel.
    pub fn geometry(&self) -> &Geometry {
        &self.geometry
    }

    /// Dimensions `(i, j, k)` of the cropped grid, margin included.
    pub fn dims(&self) -> [usize; 3] {
        self.lumen.layout().dims()
    }

    /// Index in the lumen mask's grid of cropped voxel `(0, 0, 0)`; -1 where the margin lies beyond the scan.
    pub fn source_offset(&self) -> [i64; 3] {
        self.source_offset
    }

    /// Number of lumen voxels (those with `D > 0`).
    pub fn lumen_voxels(&self) -> u64 {
        self.lumen.values().len() as u64
    }

    /// The lumen voxel farthest from the wall (the first in memory order on ties), cropped-grid index.
    pub fn max_voxel(&self) -> [usize; 3] {
        self.max_voxel
    }

    /// The largest distance to the wall, mm.
    pub fn max_distance_mm(&self) -> f64 {
        f64::from(self.lumen.get(self.max_voxel))
    }

    /// `D` at cropped-grid voxel `(i, j, k)`, mm (0 on the wall); `None` outside the cropped grid.
    pub fn distance_at_voxel(&self, ijk: [usize; 3]) -> Option<f64> {
        ijk.iter().zip(self.dims()).all(|(&c, n)| c < n).then(|| f64::from(self.lumen.get(ijk)))
    }

    /// `D` at a physical point, mm, interpolated trilinearly between voxel centres; 0 outside the grid.
    pub fn distance_at_mm(&self, p: DVec3) -> f64 {
        let c = self.geometry.physical_to_index(p);
        let dims = self.dims();
        if (0..3).any(|a| !(c[a] >= 0.0 && c[a] <= (dims[a] - 1) as f64)) {
            return 0.0;
        }
        let base = c.floor();
        let frac = c - base;
        let lo = [base.x as usize, base.y as usize, base.z as usize];
        let mut sum = 0.0;
        for corner in 0..8 {
            let mut weight = 1.0;
            let mut ijk = [0; 3];
            for a in 0..3 {
                let up = corner >> a & 1 == 1;
                // At the last index the fraction is 0, so the clamped neighbour carries no weight.
                ijk[a] = if up { (lo[a] + 1).min(dims[a] - 1) } else { lo[a] };
                weight *= if up { frac[a] } else { 1.0 - frac[a] };
            }
            if weight > 0.0 {
                sum += weight * f64::from(self.lumen.get(ijk));
            }
        }
        sum
    }

    /// The distance from `p` to the nearest non-lumen voxel centre, mm, estimated without flattening the
    /// medial ridge: the least `D(v) + |p - v|` over the 27 voxels around `p` (0 outside the grid).
    ///
    /// Each term bounds the true value from above (the triangle inequality), the bound is exact at voxel
    /// centres, and the nearest term is tight wherever the nearest wall lies beyond that voxel. Trilinear
    /// interpolation instead averages the cone-shaped peak of `D` on the axis with its flanks and reads
    /// about half a voxel low there, which is exactly where a centerline samples it.
    pub fn wall_distance_at_mm(&self, p: DVec3) -> f64 {
        let Some(centre) = self.voxel_at_mm(p) else { return 0.0 };
        // The direction is orthonormal, so distances in index space scaled by the spacing are mm.
        let c = self.geometry.physical_to_index(p);
        let h = self.geometry.spacing();
        let dims = self.dims();
        // The 3×3×3 block around the nearest voxel, clipped to the grid.
        let range = |a: usize| centre[a].saturating_sub(1)..=(centre[a] + 1).min(dims[a] - 1);
        let mut best = f64::INFINITY;
        for k in range(2) {
            for j in range(1) {
                for i in range(0) {
                    let offset_mm = (c - DVec3::new(i as f64, j as f64, k as f64)) * h;
                    best = best.min(f64::from(self.lumen.get([i, j, k])) + offset_mm.length());
                }
            }
        }
        best
    }

    /// The cropped-grid voxel whose centre is nearest to `p`, if it lies inside the grid.
    fn voxel_at_mm(&self, p: DVec3) -> Option<[usize; 3]> {
        let c = self.geometry.physical_to_index(p).round();
        let dims = self.dims();
        (0..3).all(|a| c[a] >= 0.0 && c[a] < dims[a] as f64).then_some([
            c.x as usize,
            c.y as usize,
            c.z as usize,
        ])
    }

    /// The cropped-grid voxel whose centre is nearest to `p`, if that voxel is lumen.
    pub fn lumen_voxel_at_mm(&self, p: DVec3) -> Option<[usize; 3]> {
        self.voxel_at_mm(p).filter(|&v| self.is_lumen(v))
    }

    /// Whether cropped-grid voxel `v` is lumen.
    pub fn is_lumen(&self, v: [usize; 3]) -> bool {
        self.lumen.get(v) > 0.0
    }

    /// Physical position of a cropped-grid voxel centre, mm.
    pub fn voxel_to_mm(&self, [i, j, k]: [usize; 3]) -> DVec3 {
        self.geometry.index_to_physical(DVec3::new(i as f64, j as f64, k as f64))
    }

    /// The field as a dense volume on the cropped grid (0 on the wall), e.g. to write it out.
    pub fn to_volume(&self) -> Volume<f32> {
        Volume::from_vec(self.dims(), self.dense_values(), self.geometry)
            .expect("the dense buffer has the grid's shape")
    }

    /// The values of every voxel of the cropped grid in memory order (`i` fastest), 0 on the wall.
    pub(crate) fn dense_values(&self) -> Vec<f32> {
        let [ni, nj, nk] = self.dims();
        let mut dense = vec![0.0f32; ni * nj * nk];
        let layout = self.lumen.layout();
        for k in 0..nk {
            for j in 0..nj {
                for run in layout.row(j, k) {
                    let row = (k * nj + j) * ni;
                    dense[row + run.span().start..row + run.span().end]
                        .copy_from_slice(&self.lumen.values()[run.values()]);
                }
            }
        }
        dense
    }

    /// Where the lumen is: its runs along `i`, row by row.
    pub(crate) fn layout(&self) -> &RowLayout {
        self.lumen.layout()
    }

    /// `D` on the lumen voxels, run by run along `i`, rows in memory order (`j`, then `k`).
    pub fn lumen_values(&self) -> &[f32] {
        self.lumen.values()
    }
}

/// Computes the exact Euclidean distance field of `lumen`, cropped to its bounding box plus one voxel.
///
/// The lumen mask holds one connected component (the largest of the mask it was built from; the dropped
/// ones are listed in its stats), so the field is that component's. Runs in parallel over grid lines, on
/// the lumen voxels only; the result does not depend on the thread count.
pub fn distance_field(lumen: &LumenMask) -> Result<DistanceField, CenterlineError> {
    let crop = Crop::of(lumen)?;
    let mut rows = crop.squared_along_i(lumen);
    let h2 = crop.geometry.spacing().to_array().map(|h| h * h);
    passes::along_j(&mut rows, h2[1]);
    let stats = passes::along_k(&mut rows, h2[2], f32::sqrt);
    let [ni, nj, _] = crop.dims;
    let max_voxel = [stats.offset % ni, (stats.offset / ni) % nj, stats.offset / (ni * nj)];
    Ok(DistanceField { geometry: crop.geometry, source_offset: crop.source_offset, lumen: rows, max_voxel })
}

/// The cropped grid of a lumen: its bounding box plus a one-voxel margin.
struct Crop {
    geometry: Geometry,
    source_offset: [i64; 3],
    dims: [usize; 3],
}

impl Crop {
    fn of(lumen: &LumenMask) -> Result<Self, CenterlineError> {
        let bbox = lumen.stats().bbox;
        let dims: [usize; 3] = std::array::from_fn(|a| bbox.max[a] - bbox.min[a] + 3);
        if dims.iter().try_fold(1u64, |n, &d| n.checked_mul(d as u64)).is_none_or(|n| n > u64::from(u32::MAX))
        {
            return Err(CenterlineError::GridTooLarge { dims });
        }
        let source_offset: [i64; 3] = std::array::from_fn(|a| bbox.min[a] as i64 - 1);
        let mask = lumen.mask();
        let origin = mask.geometry().index_to_physical(DVec3::from_array(source_offset.map(|o| o as f64)));
        let geometry = Geometry::new(origin, mask.geometry().spacing(), mask.geometry().direction())
            .expect("a grid shifted inside a valid geometry stays valid");
        Ok(Self { geometry, source_offset, dims })
    }

    /// The lumen's runs on the cropped grid, with the first pass (squared distances along `i`) done.
    fn squared_along_i(&self, lumen: &LumenMask) -> LumenRows {
        let h = self.geometry.spacing().x;
        passes::along_i(lumen.mask(), lumen.stats().bbox.min, self.dims, h * h)
    }
}

/// Rebuilding a field from stored values (e.g. a pipeline's cache): the layout follows from the lumen
/// mask the field was computed from, so only the values need storing.
impl DistanceField {
    /// The field of `lumen` with the given value of `D` on each lumen voxel, in the order of
    /// [`Self::lumen_values`]; every value must be finite and positive, as [`distance_field`] makes them.
    pub fn from_lumen_values(lumen: &LumenMask, values: Vec<f32>) -> Result<Self, CenterlineError> {
        let bad = |why: String| Err(CenterlineError::InvalidDistanceField(why));
        let crop = Crop::of(lumen)?;
        let mut rows = crop.squared_along_i(lumen);
        if values.len() != rows.values().len() {
            return bad(format!("{} values for a lumen of {} voxels", values.len(), rows.values().len()));
        }
        if let Some(n) = values.iter().position(|v| !(v.is_finite() && *v > 0.0)) {
            return bad(format!("value {n} is {}, not finite and positive", values[n]));
        }
        let (_, slices) = rows.slices_mut();
        let mut rest = values.as_slice();
        for (_, chunk) in slices {
            let (head, tail) = rest.split_at(chunk.len());
            chunk.copy_from_slice(head);
            rest = tail;
        }
        let max_voxel = farthest_from_wall(&rows);
        Ok(DistanceField {
            geometry: crop.geometry,
            source_offset: crop.source_offset,
            lumen: rows,
            max_voxel,
        })
    }
}

/// The voxel with the largest value, the first in memory order on ties ([`passes::along_k`]'s choice).
fn farthest_from_wall(rows: &LumenRows) -> [usize; 3] {
    let layout = rows.layout();
    let [_, nj, nk] = layout.dims();
    let mut best: Option<(f32, [usize; 3])> = None;
    for k in 0..nk {
        for j in 0..nj {
            for run in layout.row(j, k) {
                for (i, &d) in run.span().zip(&rows.values()[run.values()]) {
                    if best.is_none_or(|(max, _)| d > max) {
                        best = Some((d, [i, j, k]));
                    }
                }
            }
        }
    }
    best.map_or([0; 3], |(_, at)| at)
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use flyover_volume::Connectivity;

    fn mask_from(dims: [usize; 3], spacing: DVec3, f: impl Fn([usize; 3]) -> bool) -> LumenMask {
        let g = Geometry::axis_aligned(DVec3::new(5.0, -3.0, 10.0), spacing).unwrap();
        let v = Volume::from_fn(dims, g, |ijk| u8::from(f(ijk))).unwrap();
        LumenMask::from_mask(&v, Connectivity::Six).unwrap()
    }

    /// Brute force: distance from each lumen centre to the nearest non-lumen centre, beyond-grid included.
    fn brute(mask: &LumenMask, v: [usize; 3]) -> f64 {
        let m = mask.mask();
        let dims = m.dims();
        let h = m.geometry().spacing();
        let mut best = f64::INFINITY;
        for k in -1..=dims[2] as i64 {
            for j in -1..=dims[1] as i64 {
                for i in -1..=dims[0] as i64 {
                    let inside = [i, j, k].iter().zip(dims).all(|(&c, d)| c >= 0 && (c as usize) < d);
                    let lumen = inside && m.get([i as usize, j as usize, k as usize]) == Some(&1);
                    if !lumen {
                        let d = (DVec3::new(i as f64, j as f64, k as f64)
                            - DVec3::new(v[0] as f64, v[1] as f64, v[2] as f64))
                            * h;
                        best = best.min(d.length());
                    }
                }
            }
        }
        best
    }

    #[test]
    fn a_field_rebuilt_from_its_values_is_the_same_and_bad_values_are_refused() {
        let lumen = mask_from([12, 9, 7], DVec3::new(0.8, 0.8, 1.5), |[i, j, k]| {
            (2..10).contains(&i) && (2..7).contains(&j) && (1..6).contains(&k) && (i + j) % 5 != 0
        });
        let field = distance_field(&lumen).unwrap();
        let values = field.lumen_values().to_vec();
        assert_eq!(DistanceField::from_lumen_values(&lumen, values.clone()).unwrap(), field);
        let refused = |v: Vec<f32>| {
            matches!(
                DistanceField::from_lumen_values(&lumen, v),
                Err(CenterlineError::InvalidDistanceField(_))
            )
        };
        assert!(refused(values[1..].to_vec()), "one value short");
        for bad in [0.0, -1.0, f32::NAN, f32::INFINITY] {
            let mut v = values.clone();
            v[3] = bad;
            assert!(refused(v), "{bad} accepted");
        }
        // A larger value elsewhere moves the farthest voxel with it.
        let mut v = values;
        let last = v.len() - 1;
        v[last] = 100.0;
        let moved = DistanceField::from_lumen_values(&lumen, v).unwrap();
        assert_eq!(moved.max_distance_mm(), 100.0);
        assert_ne!(moved.max_voxel(), field.max_voxel());
    }

    #[test]
    fn matches_brute_force_on_an_anisotropic_blob_touching_the_border() {
        let spacing = DVec3::new(0.7, 1.1, 2.0);
        let mask = mask_from([14, 11, 9], spacing, |[i, j, k]| {
            let p = DVec3::new(i as f64 * 0.7, j as f64 * 1.1, k as f64 * 2.0);
            let a = (p - DVec3::new(4.0, 5.0, 6.0)).length() < 4.5;
            let b = (p - DVec3::new(7.0, 7.0, 12.0)).length() < 5.0;
            a || b
        });
        let field = distance_field(&mask).unwrap();
        let off = field.source_offset();
        let mut lumen = 0;
        for (o, &m) in mask.mask().as_slice().iter().enumerate() {
            let v = mask.mask().index_of_linear(o);
            let local: [usize; 3] = std::array::from_fn(|a| (v[a] as i64 - off[a]) as usize);
            let d = field.distance_at_voxel(local).unwrap();
            if m == 1 {
                lumen += 1;
                assert!((d - brute(&mask, v)).abs() < 1e-4, "{v:?}: {d} vs {}", brute(&mask, v));
            } else if local.iter().zip(field.dims()).all(|(&c, n)| c < n) {
                assert_eq!(d, 0.0);
            }
        }
        assert_eq!(field.lumen_voxels(), lumen);
        // The bounding box reaches k = 8 of 9 and j = 10 of 11: the margin lies beyond the scan.
        assert_eq!(field.dims()[2], mask.stats().bbox.max[2] - mask.stats().bbox.min[2] + 3);
        let max = field.max_voxel();
        assert!(field.lumen_values().iter().all(|&d| f64::from(d) <= field.distance_at_voxel(max).unwrap()));
    }

    #[test]
    fn geometry_maps_cropped_voxels_to_the_masks_millimetres() {
        let mask = mask_from([10, 10, 10], DVec3::new(0.5, 0.5, 1.5), |[i, j, k]| {
            (3..7).contains(&i) && (2..8).contains(&j) && (4..6).contains(&k)
        });
        let field = distance_field(&mask).unwrap();
        assert_eq!(field.source_offset(), [2, 1, 3]);
        assert_eq!(field.dims(), [6, 8, 4]);
        let src = mask.mask().voxel_to_physical([3, 2, 4]);
        assert!((field.voxel_to_mm([1, 1, 1]) - src).length() < 1e-12);
        assert_eq!(field.lumen_voxel_at_mm(src), Some([1, 1, 1]));
        // Four columns at 0.5 mm, six rows at 0.5 mm, two slices at 1.5 mm: the columns are nearest.
        assert!((field.distance_at_voxel([1, 3, 1]).unwrap() - 0.5).abs() < 1e-6);
        assert!((field.distance_at_voxel([2, 3, 1]).unwrap() - 1.0).abs() < 1e-6);
        assert!((field.distance_at_voxel([2, 2, 1]).unwrap() - 1.0).abs() < 1e-6);
    }

    #[test]
    fn trilinear_interpolates_between_centres_and_is_zero_outside() {
        let mask =
            mask_from([12, 12, 12], DVec3::ONE, |[i, j, k]| [i, j, k].iter().all(|&c| (2..10).contains(&c)));
        let field = distance_field(&mask).unwrap();
        let a = field.voxel_to_mm([2, 4, 4]);
        let b = field.voxel_to_mm([3, 4, 4]);
        let (da, db) = (field.distance_at_mm(a), field.distance_at_mm(b));
        assert_eq!((da, db), (2.0, 3.0));
        assert!((field.distance_at_mm(a.lerp(b, 0.25)) - 2.25).abs() < 1e-6);
        assert_eq!(field.distance_at_mm(DVec3::splat(-1000.0)), 0.0);
        assert_eq!(field.lumen_voxel_at_mm(DVec3::splat(-1000.0)), None);
        assert_eq!(field.max_distance_mm(), 4.0);
    }

    #[test]
    fn a_single_voxel_is_one_spacing_from_its_wall() {
        let mask = mask_from([5, 5, 5], DVec3::new(0.8, 0.9, 2.5), |ijk| ijk == [2, 2, 2]);
        let field = distance_field(&mask).unwrap();
        assert_eq!(field.dims(), [3, 3, 3]);
        assert_eq!(field.lumen_voxels(), 1);
        assert_eq!(field.max_voxel(), [1, 1, 1]);
        assert!((field.max_distance_mm() - 0.8).abs() < 1e-6);
    }
}
