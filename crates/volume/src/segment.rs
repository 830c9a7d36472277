//! Lumen segmentation by seeded region growing, and the `LumenMask` artifact it produces.
//!
//! Region growing from a seed with the criterion "HU below the threshold" and a fixed voxel connectivity
//! grows exactly the connected component of the thresholded volume that holds the seed. We therefore label
//! all air components once (run-length union–find, see `label`), which gives the seed's component, every
//! other component's size for the report, and the automatic seed in one pass.

use glam::DVec3;
use serde::Serialize;

use crate::label::{self, ComponentExtent, Components, RunGrid};
use crate::{Geometry, Volume};

/// Which neighbours of a voxel count as touching.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
#[non_exhaustive]
pub enum Connectivity {
    /// Faces only: the strictest, and what keeps two loops of colon apart through a one-voxel wall.
    #[default]
    Six,
    /// Faces and edges.
    Eighteen,
    /// Faces, edges and corners.
    TwentySix,
}

impl Connectivity {
    /// The connectivity to use for the background when this one is used for the foreground, so that a hole
    /// and its enclosing object cannot leak through each other (digital topology's 6/26 and 18/6 pairs).
    fn dual(self) -> Self {
        match self {
            Connectivity::Six => Connectivity::TwentySix,
            Connectivity::Eighteen | Connectivity::TwentySix => Connectivity::Six,
        }
    }
}

/// Where region growing starts.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub enum Seed {
    /// The largest air component inside the body ([`AirComponent::inside_body`]).
    #[default]
    Auto,
    /// A voxel index `(i, j, k)`.
    Voxel([usize; 3]),
    /// A physical point, mm, LPS.
    Physical(DVec3),
}

/// Parameters of [`segment`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SegmentParams {
    /// A voxel is air when its value is strictly below this, HU.
    pub threshold_hu: f64,
    /// Voxel connectivity of the grown region.
    pub connectivity: Connectivity,
    /// Where to grow from.
    pub seed: Seed,
    /// Enclosed non-air pockets of at most this many voxels become lumen (0: no filling).
    pub max_hole_voxels: u64,
}

impl Default for SegmentParams {
    fn default() -> Self {
        Self { threshold_hu: -800.0, connectivity: Connectivity::Six, seed: Seed::Auto, max_hole_voxels: 0 }
    }
}

/// Why a lumen could not be segmented.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum SegmentError {
    /// The seed is not inside the grid.
    #[error("seed {seed} lies outside the volume of {dims:?} voxels (i, j, k)")]
    SeedOutsideVolume {
        /// The seed as given, in words.
        seed: String,
        /// Grid dimensions.
        dims: [usize; 3],
    },
    /// The seed voxel is not air.
    #[error("seed voxel {voxel:?} is {value_hu} HU, not air (air is below {threshold_hu} HU)")]
    SeedNotAir {
        /// Seed voxel `(i, j, k)`.
        voxel: [usize; 3],
        /// Its value.
        value_hu: f64,
        /// The threshold in force.
        threshold_hu: f64,
    },
    /// Automatic seeding found no air enclosed by the body.
    #[error(
        "no air component inside the body below {threshold_hu} HU ({air_voxels} air voxels, all in \
         {border_components} component(s) reaching the sides or the superior end of the scan); give a \
         seed or check the threshold"
    )]
    NoAirComponent {
        /// The threshold in force.
        threshold_hu: f64,
        /// Air voxels found in all.
        air_voxels: u64,
        /// How many components there are (all outside the body).
        border_components: usize,
    },
    /// A mask handed in has no foreground voxel.
    #[error("mask is empty: no non-zero voxel")]
    EmptyMask,
    /// Parts handed to [`LumenMask::from_parts`] do not make a lumen mask.
    #[error("lumen mask parts: {0}")]
    InvalidParts(String),
}

/// Inclusive index bounds `(i, j, k)`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
pub struct IndexBox {
    /// Smallest index on each axis.
    pub min: [usize; 3],
    /// Largest index on each axis.
    pub max: [usize; 3],
}

impl IndexBox {
    /// Axis-aligned physical bounds (mm) of the voxel centres at the box's eight corners.
    pub fn physical_bounds(&self, geometry: &Geometry) -> ([f64; 3], [f64; 3]) {
        let mut lo = DVec3::splat(f64::INFINITY);
        let mut hi = DVec3::splat(f64::NEG_INFINITY);
        for corner in 0..8 {
            let pick = |a: usize| if corner >> a & 1 == 0 { self.min[a] } else { self.max[a] } as f64;
            let p = geometry.index_to_physical(DVec3::new(pick(0), pick(1), pick(2)));
            lo = lo.min(p);
            hi = hi.max(p);
        }
        (lo.to_array(), hi.to_array())
    }
}

/// One connected air component (or mask component).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct AirComponent {
    /// Voxel count.
    pub voxels: u64,
    /// Volume, millilitres.
    pub volume_ml: f64,
    /// Index bounds.
    pub bbox: IndexBox,
    /// Whether it reaches a face of the volume.
    pub touches_border: bool,
    /// Whether it counts as inside the body: it reaches neither side of the field of view (the air
    /// around the body does) nor the scan's superior end (where an abdominal scan cuts through the
    /// lungs). Reaching the inferior end still counts as inside, since a scan's range may cut through
    /// the rectum or, in a cropped scan, any loop of bowel.
    pub inside_body: bool,
}

/// Figures about a lumen mask.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct LumenStats {
    /// Lumen voxels.
    pub voxels: u64,
    /// Lumen volume, millilitres.
    pub volume_ml: f64,
    /// Index bounds of the lumen.
    pub bbox: IndexBox,
    /// Physical bounds of the lumen voxel centres, mm (min, max).
    pub bbox_mm: ([f64; 3], [f64; 3]),
    /// Every connected component found, largest first (air components for [`segment`], mask components for
    /// [`LumenMask::from_mask`]).
    pub components: Vec<AirComponent>,
    /// Which of `components` the lumen grew from (before hole filling).
    pub chosen: usize,
    /// Voxels added by hole filling.
    pub filled_voxels: u64,
}

/// The segmented lumen: a 0/1 mask on the scan's grid, one connected component, never empty.
#[derive(Clone, Debug, PartialEq)]
pub struct LumenMask {
    mask: Volume<u8>,
    stats: LumenStats,
}

impl LumenMask {
    /// Takes a mask from elsewhere (non-zero = lumen, e.g. a colon label map) and keeps its largest
    /// component; the others are listed in [`LumenStats::components`] so callers can say what was dropped.
    pub fn from_mask<T: Clone + PartialEq + Default + Sync>(
        mask: &Volume<T>,
        connectivity: Connectivity,
    ) -> Result<Self, SegmentError> {
        let zero = T::default();
        let grid = RunGrid::scan(mask.dims(), mask.as_slice(), |v| *v != zero);
        let comps = label::components(&grid, connectivity);
        if comps.extents.is_empty() {
            return Err(SegmentError::EmptyMask);
        }
        Ok(Self::build(mask.geometry(), &grid, &comps, 0, connectivity, 0))
    }

    /// The mask, 1 inside the lumen and 0 elsewhere, on the scan's grid.
    pub fn mask(&self) -> &Volume<u8> {
        &self.mask
    }

    /// Figures about it.
    pub fn stats(&self) -> &LumenStats {
        &self.stats
    }

    /// Paints component `chosen` into a fresh mask, optionally fills its small holes, and gathers stats.
    fn build(
        geometry: &Geometry,
        grid: &RunGrid,
        comps: &Components,
        chosen: usize,
        connectivity: Connectivity,
        max_hole_voxels: u64,
    ) -> Self {
        let mut mask = paint(geometry, grid, comps, chosen);
        let filled_voxels =
            if max_hole_voxels > 0 { fill_holes(&mut mask, connectivity, max_hole_voxels) } else { 0 };
        let ml_per_voxel = geometry.voxel_volume_mm3() / 1000.0;
        let extent = &comps.extents[chosen];
        let bbox = IndexBox { min: extent.min, max: extent.max };
        let voxels = extent.voxels + filled_voxels;
        let stats = LumenStats {
            voxels,
            volume_ml: voxels as f64 * ml_per_voxel,
            bbox,
            bbox_mm: bbox.physical_bounds(geometry),
            components: comps.extents.iter().map(|e| to_component(e, grid.dims, geometry)).collect(),
            chosen,
            filled_voxels,
        };
        Self { mask, stats }
    }
}

fn to_component(e: &ComponentExtent, dims: [usize; 3], geometry: &Geometry) -> AirComponent {
    AirComponent {
        voxels: e.voxels,
        volume_ml: e.voxels as f64 * geometry.voxel_volume_mm3() / 1000.0,
        bbox: IndexBox { min: e.min, max: e.max },
        touches_border: e.touches_border(dims),
        inside_body: !reaches_outside(e, dims, geometry),
    }
}

/// Whether a component reaches a side face of the volume or its superior end face.
///
/// The "ends" are the faces across the index axis that runs most nearly superior–inferior (LPS z), so
/// this holds for axial, coronal and sagittal acquisitions alike.
fn reaches_outside(e: &ComponentExtent, dims: [usize; 3], geometry: &Geometry) -> bool {
    let direction = geometry.direction();
    let along_z = |a: usize| direction.col(a).z;
    let axial = (0..3).max_by(|&a, &b| along_z(a).abs().total_cmp(&along_z(b).abs())).expect("three axes");
    (0..3).any(|a| {
        let low = e.min[a] == 0;
        let high = e.max[a] + 1 == dims[a];
        if a != axial {
            low || high
        } else if along_z(a) > 0.0 {
            high
        } else {
            low
        }
    })
}

/// Rebuilding a mask from stored parts (e.g. a pipeline's cache): everything the parts imply is checked,
/// and the figures that follow from the mask are recomputed the way [`segment`] computes them, so a
/// rebuilt mask equals the original bit for bit.
impl LumenMask {
    /// A mask from a 0/1 volume, the component table it was chosen from, which component it grew from,
    /// and how many voxels hole filling added: the mask must be non-empty, hold only 0 and 1, and its
    /// voxel count and bounds must be those of component `chosen` plus the filled voxels.
    pub fn from_parts(
        mask: Volume<u8>,
        components: Vec<AirComponent>,
        chosen: usize,
        filled_voxels: u64,
    ) -> Result<Self, SegmentError> {
        let bad = |why: String| Err(SegmentError::InvalidParts(why));
        let found = foreground(&mask);
        if let Some(offset) = found.not_binary {
            return bad(format!(
                "voxel {:?} is {}, not 0 or 1",
                mask.index_of_linear(offset),
                mask.as_slice()[offset]
            ));
        }
        let (Some(bbox), voxels) = (found.bbox, found.voxels) else { return Err(SegmentError::EmptyMask) };
        let Some(component) = components.get(chosen) else {
            return bad(format!("chosen component {chosen} of {}", components.len()));
        };
        if component.voxels.checked_add(filled_voxels) != Some(voxels) {
            let c = component.voxels;
            return bad(format!(
                "{voxels} voxels, but component {chosen} has {c} and {filled_voxels} were filled"
            ));
        }
        if component.bbox != bbox {
            return bad(format!(
                "mask bounds {bbox:?} differ from component {chosen}'s {:?}",
                component.bbox
            ));
        }
        let geometry = mask.geometry();
        let stats = LumenStats {
            voxels,
            volume_ml: voxels as f64 * (geometry.voxel_volume_mm3() / 1000.0),
            bbox,
            bbox_mm: bbox.physical_bounds(geometry),
            components,
            chosen,
            filled_voxels,
        };
        Ok(Self { mask, stats })
    }
}

/// What a mask holds: its non-zero voxels and their bounds, and the first voxel that is neither 0 nor 1.
#[derive(Clone, Copy, Default)]
struct Foreground {
    voxels: u64,
    bbox: Option<IndexBox>,
    not_binary: Option<usize>,
}

impl Foreground {
    /// Both together (integers only, so the order of merging cannot change the result's bits).
    fn merge(self, other: Self) -> Self {
        let bbox = match (self.bbox, other.bbox) {
            (Some(a), Some(b)) => Some(IndexBox {
                min: std::array::from_fn(|x| a.min[x].min(b.min[x])),
                max: std::array::from_fn(|x| a.max[x].max(b.max[x])),
            }),
            (a, b) => a.or(b),
        };
        let not_binary = match (self.not_binary, other.not_binary) {
            (Some(a), Some(b)) => Some(a.min(b)),
            (a, b) => a.or(b),
        };
        Self { voxels: self.voxels + other.voxels, bbox, not_binary }
    }
}

/// A mask's [`Foreground`], row by row in parallel (a clinical mask has 10⁸ voxels).
fn foreground(mask: &Volume<u8>) -> Foreground {
    use rayon::prelude::*;
    let [ni, nj, _] = mask.dims();
    if mask.is_empty() {
        return Foreground::default();
    }
    mask.as_slice()
        .par_chunks(ni)
        .enumerate()
        .map(|(row, voxels)| {
            let (j, k) = (row % nj, row / nj);
            let not_binary = voxels.iter().position(|&v| v > 1).map(|i| row * ni + i);
            let first = voxels.iter().position(|&v| v != 0);
            let last = voxels.iter().rposition(|&v| v != 0);
            let bbox = first.zip(last).map(|(lo, hi)| IndexBox { min: [lo, j, k], max: [hi, j, k] });
            let voxels = voxels.iter().filter(|&&v| v != 0).count() as u64;
            Foreground { voxels, bbox, not_binary }
        })
        .reduce(Foreground::default, Foreground::merge)
}

/// A 0/1 mask holding the runs of one component.
fn paint(geometry: &Geometry, grid: &RunGrid, comps: &Components, label: usize) -> Volume<u8> {
    use rayon::prelude::*;
    let [ni, nj, nk] = grid.dims;
    let mut voxels = vec![0u8; ni * nj * nk];
    voxels.par_chunks_mut(ni * nj).enumerate().for_each(|(k, slice)| {
        for j in 0..nj {
            for r in grid.row(j, k) {
                if comps.run_label[r] as usize == label {
                    let run = grid.runs[r];
                    slice[j * ni + run.start as usize..j * ni + run.end as usize].fill(1);
                }
            }
        }
    });
    Volume::from_vec(grid.dims, voxels, *geometry).expect("painted mask has the grid's shape")
}

/// Fills enclosed background pockets of at most `max_voxels`; returns how many voxels it filled.
fn fill_holes(mask: &mut Volume<u8>, connectivity: Connectivity, max_voxels: u64) -> u64 {
    let dims = mask.dims();
    let background = RunGrid::scan(dims, mask.as_slice(), |&v| v == 0);
    let comps = label::components(&background, connectivity.dual());
    let is_hole: Vec<bool> =
        comps.extents.iter().map(|e| !e.touches_border(dims) && e.voxels <= max_voxels).collect();
    let ni = dims[0];
    let voxels = mask.as_slice_mut();
    let mut filled = 0;
    for (r, run) in background.runs.iter().enumerate() {
        if is_hole[comps.run_label[r] as usize] {
            let row = background.row_start.partition_point(|&s| s <= r) - 1;
            let offset = row * ni;
            voxels[offset + run.start as usize..offset + run.end as usize].fill(1);
            filled += u64::from(run.end - run.start);
        }
    }
    filled
}

/// Segments the air lumen of a CT scan by seeded region growing.
pub fn segment<T: Copy + Into<f64> + Sync>(
    scan: &Volume<T>,
    params: &SegmentParams,
) -> Result<LumenMask, SegmentError> {
    let threshold = params.threshold_hu;
    let grid = RunGrid::scan(scan.dims(), scan.as_slice(), |&v| v.into() < threshold);
    let comps = label::components(&grid, params.connectivity);
    let chosen = match params.seed {
        Seed::Auto => largest_inside_body(&grid, &comps, scan.geometry(), threshold)?,
        Seed::Voxel(v) => seeded_component(scan, &grid, &comps, v, threshold, || format!("voxel {v:?}"))?,
        Seed::Physical(p) => {
            let describe = || format!("({:.1}, {:.1}, {:.1}) mm", p.x, p.y, p.z);
            let voxel = scan
                .physical_to_voxel(p)
                .ok_or_else(|| SegmentError::SeedOutsideVolume { seed: describe(), dims: scan.dims() })?;
            seeded_component(scan, &grid, &comps, voxel, threshold, describe)?
        }
    };
    Ok(LumenMask::build(scan.geometry(), &grid, &comps, chosen, params.connectivity, params.max_hole_voxels))
}

fn largest_inside_body(
    grid: &RunGrid,
    comps: &Components,
    geometry: &Geometry,
    threshold_hu: f64,
) -> Result<usize, SegmentError> {
    // Extents are sorted largest first, so the first one inside is the largest.
    let inside = |e: &ComponentExtent| !reaches_outside(e, grid.dims, geometry);
    comps.extents.iter().position(inside).ok_or(SegmentError::NoAirComponent {
        threshold_hu,
        air_voxels: grid.voxel_count(),
        border_components: comps.extents.len(),
    })
}

fn seeded_component<T: Copy + Into<f64>>(
    scan: &Volume<T>,
    grid: &RunGrid,
    comps: &Components,
    [i, j, k]: [usize; 3],
    threshold_hu: f64,
    describe: impl Fn() -> String,
) -> Result<usize, SegmentError> {
    let Some(&value) = scan.get([i, j, k]) else {
        return Err(SegmentError::SeedOutsideVolume { seed: describe(), dims: scan.dims() });
    };
    let row = grid.row(j, k);
    let runs = &grid.runs[row.clone()];
    let at = runs.partition_point(|r| r.end as usize <= i);
    match runs.get(at) {
        Some(r) if r.start as usize <= i => Ok(comps.run_label[row.start + at] as usize),
        _ => Err(SegmentError::SeedNotAir { voxel: [i, j, k], value_hu: value.into(), threshold_hu }),
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    /// A 20³ block of tissue (40 HU) in air, holding two sealed air boxes of different size, with a
    /// one-voxel tissue speck inside the larger one.
    fn body() -> Volume<i16> {
        let g = Geometry::axis_aligned(DVec3::new(-10.0, -10.0, -10.0), DVec3::new(1.0, 1.0, 2.0)).unwrap();
        Volume::from_fn([20, 20, 20], g, |[i, j, k]| {
            let inside = |lo: usize, hi: usize| {
                (lo..hi).contains(&i) && (lo..hi).contains(&j) && (lo..hi).contains(&k)
            };
            let in_body = (2..18).contains(&i) && (2..18).contains(&j) && (2..18).contains(&k);
            if [i, j, k] == [8, 8, 8] {
                40
            } else if inside(4, 12) || (i == 15 && j == 15 && k == 15) {
                -1000
            } else if in_body {
                40
            } else {
                -1000
            }
        })
        .unwrap()
    }

    #[test]
    fn a_mask_rebuilt_from_its_parts_is_the_same_and_bad_parts_are_refused() {
        let params = SegmentParams { max_hole_voxels: 1, ..SegmentParams::default() };
        let lumen = segment(&body(), &params).unwrap();
        assert_eq!(lumen.stats().filled_voxels, 1, "the speck is filled");
        let parts = |l: &LumenMask| (l.mask().clone(), l.stats().components.clone(), l.stats().chosen);
        let (mask, components, chosen) = parts(&lumen);
        let rebuilt = LumenMask::from_parts(mask.clone(), components.clone(), chosen, 1).unwrap();
        assert_eq!(rebuilt, lumen);

        let refused = |m: Volume<u8>, c: Vec<AirComponent>, chosen, filled| {
            matches!(LumenMask::from_parts(m, c, chosen, filled), Err(SegmentError::InvalidParts(_)))
        };
        assert!(refused(mask.clone(), components.clone(), chosen, 0), "filled count off by one");
        assert!(refused(mask.clone(), components.clone(), components.len(), 1), "no such component");
        assert!(refused(mask.clone(), components.clone(), 1 - chosen.min(1), 1), "another component");
        let mut two = mask.clone();
        two.as_slice_mut()[0] = 2;
        assert!(refused(two, components.clone(), chosen, 1), "a voxel of 2");
        let mut extra = mask.clone();
        extra.as_slice_mut()[0] = 1;
        assert!(refused(extra, components.clone(), chosen, 1), "a voxel outside the component");
        let empty = mask.map(|_| 0u8);
        assert_eq!(LumenMask::from_parts(empty, components, chosen, 1), Err(SegmentError::EmptyMask));
    }

    #[test]
    fn auto_seed_takes_largest_enclosed_air() {
        let lumen = segment(&body(), &SegmentParams::default()).unwrap();
        let s = lumen.stats();
        assert_eq!(s.voxels, 8 * 8 * 8 - 1);
        assert_eq!(s.bbox, IndexBox { min: [4; 3], max: [11; 3] });
        assert!((s.volume_ml - 511.0 * 2.0 / 1000.0).abs() < 1e-12);
        // Outside air, the lumen, the one-voxel pocket.
        assert_eq!(s.components.len(), 3);
        assert!(s.components[0].touches_border);
        assert_eq!(s.chosen, 1);
        assert_eq!(s.components[2].voxels, 1);
        assert_eq!(lumen.mask().get([8, 8, 8]), Some(&0));
        assert_eq!(lumen.mask().get([5, 5, 5]), Some(&1));
        assert_eq!(lumen.mask().geometry(), body().geometry());
    }

    /// A body of tissue running through every slice, holding gas cut by the first slice (216 voxels),
    /// more gas cut by the last slice (288) and a sealed pocket (8).
    fn cut_body(direction: glam::DMat3) -> Volume<i16> {
        let g = Geometry::new(DVec3::ZERO, DVec3::ONE, direction).unwrap();
        Volume::from_fn([20, 20, 20], g, |[i, j, k]| {
            let box_ = |lo: usize, hi: usize, k_lo: usize, k_hi: usize| {
                (lo..hi).contains(&i) && (lo..hi).contains(&j) && (k_lo..k_hi).contains(&k)
            };
            let body = (2..18).contains(&i) && (2..18).contains(&j);
            let gas = box_(4, 10, 0, 6) || box_(11, 17, 12, 20) || box_(4, 6, 10, 12);
            if body && !gas { 40 } else { -1000 }
        })
        .unwrap()
    }

    #[test]
    fn gas_cut_by_the_inferior_end_is_inside_the_superior_end_is_not() {
        // k runs superior: the first slice is the inferior end.
        let lumen = segment(&cut_body(glam::DMat3::IDENTITY), &SegmentParams::default()).unwrap();
        let s = lumen.stats();
        assert_eq!(s.voxels, 216);
        let inside: Vec<(u64, bool)> = s.components.iter().map(|c| (c.voxels, c.inside_body)).collect();
        assert_eq!(inside, [(2880, false), (288, false), (216, true), (8, true)]);
        // k runs inferior (feet-first slice order): now the last slice is the inferior end.
        let flipped = glam::DMat3::from_diagonal(DVec3::new(1.0, -1.0, -1.0));
        assert_eq!(segment(&cut_body(flipped), &SegmentParams::default()).unwrap().stats().voxels, 288);
    }

    #[test]
    fn hole_filling_closes_the_speck_only() {
        let params = SegmentParams { max_hole_voxels: 4, ..SegmentParams::default() };
        let lumen = segment(&body(), &params).unwrap();
        assert_eq!(lumen.stats().filled_voxels, 1);
        assert_eq!(lumen.stats().voxels, 512);
        assert_eq!(lumen.mask().get([8, 8, 8]), Some(&1));
    }

    #[test]
    fn seeds_in_voxels_and_millimetres() {
        let p = SegmentParams { seed: Seed::Voxel([15, 15, 15]), ..SegmentParams::default() };
        assert_eq!(segment(&body(), &p).unwrap().stats().voxels, 1);
        let mm = body().voxel_to_physical([6, 6, 6]);
        let p = SegmentParams { seed: Seed::Physical(mm), ..SegmentParams::default() };
        assert_eq!(segment(&body(), &p).unwrap().stats().voxels, 511);
    }

    #[test]
    fn bad_seeds_and_airless_scans_are_named() {
        let p = SegmentParams { seed: Seed::Voxel([20, 0, 0]), ..SegmentParams::default() };
        assert!(matches!(segment(&body(), &p), Err(SegmentError::SeedOutsideVolume { .. })));
        let p = SegmentParams { seed: Seed::Physical(DVec3::splat(500.0)), ..SegmentParams::default() };
        let e = segment(&body(), &p).unwrap_err();
        assert!(e.to_string().contains("500.0"), "{e}");
        let p = SegmentParams { seed: Seed::Voxel([3, 3, 3]), ..SegmentParams::default() };
        let e = segment(&body(), &p).unwrap_err();
        assert_eq!(e, SegmentError::SeedNotAir { voxel: [3, 3, 3], value_hu: 40.0, threshold_hu: -800.0 });
        let solid = body().map(|_| 40i16);
        assert!(matches!(
            segment(&solid, &SegmentParams::default()),
            Err(SegmentError::NoAirComponent { .. })
        ));
        let open = body().map(|&v| if v < 0 { -1000i16 } else { 40 }).map(|&v| v.min(-1000));
        assert!(matches!(
            segment(&open, &SegmentParams::default()),
            Err(SegmentError::NoAirComponent { .. })
        ));
    }

    #[test]
    fn from_mask_keeps_largest_and_lists_the_rest() {
        let air = body().map(|&v| u8::from(v < 0));
        let m = LumenMask::from_mask(&air, Connectivity::Six).unwrap();
        assert_eq!(m.stats().components.len(), 3);
        assert_eq!(m.stats().voxels, m.stats().components[0].voxels);
        assert!(matches!(
            LumenMask::from_mask(&air.map(|_| 0u8), Connectivity::Six),
            Err(SegmentError::EmptyMask)
        ));
    }
}
