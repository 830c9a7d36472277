//! Phantom parameters: the two presets, every knob, and their validation.

use flyover_volume::Geometry;
use glam::DVec3;
use serde::{Deserialize, Serialize};

use crate::PhantomError;

/// The most voxels one phantom may have (2^31).
pub const MAX_VOXELS: u64 = 1 << 31;

/// Which anatomy and grid to start from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Preset {
    /// A 0.5–0.6 m colon on a coarse 1.5 mm grid (128 × 120 × 136, about 2.1 M voxels), for tests.
    Small,
    /// A 1.3–1.5 m colon on the paper's 512 × 512 × 580 grid of 0.74 × 0.74 × 0.75 mm voxels.
    Clinical,
}

/// CT numbers of the phantom's materials, HU.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct TissueHu {
    /// The lumen's (insufflated) air and the air around the body.
    pub air: f64,
    /// The colon wall, folds, polyps and the body wall.
    pub soft_tissue: f64,
    /// The fat filling the abdomen around the colon.
    pub fat: f64,
}

/// The abdomen: an elliptic cylinder along the z axis, spanning the whole grid height.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct BodyParams {
    /// Centre of the ellipse in the x-y plane, mm (LPS).
    pub center_mm: [f64; 2],
    /// Semi-axes along x (left-right) and y (anterior-posterior), mm.
    pub semi_axes_mm: [f64; 2],
    /// Soft-tissue thickness of the abdominal wall (skin and muscle), mm.
    pub wall_mm: f64,
}

/// Haustral folds. Ranges are `[min, max]`, drawn uniformly per fold.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct FoldParams {
    /// Arc distance from one fold to the next, mm.
    pub spacing_mm: [f64; 2],
    /// Thickness of a fold along the colon, mm.
    pub thickness_mm: [f64; 2],
    /// How far a fold protrudes into the lumen at its crescent's middle, mm.
    pub depth_mm: [f64; 2],
    /// A fold protrudes at most this fraction of the local radius, so the lumen stays open.
    pub max_depth_fraction: f64,
    /// Angular extent of each of the three crescents between the taeniae, degrees (at most 120).
    pub crescent_deg: f64,
}

/// Polyps: sessile spherical bumps on the wall and on fold faces.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct PolypParams {
    /// How many to place (fewer when the colon has no room left).
    pub count: usize,
    /// Diameter range, `[min, max]`, mm.
    pub diameter_mm: [f64; 2],
}

/// Everything that decides a phantom. Start from [`PhantomParams::preset`] and override fields.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct PhantomParams {
    /// Which anatomy (control points of the colon path) to use.
    pub preset: Preset,
    /// Seeds the path jitter, fold and polyp placement, and the noise.
    pub seed: u64,
    /// Standard deviation of the Gaussian noise added to every voxel, HU (0: none).
    pub noise_hu: f64,
    /// Grid dimensions `(i, j, k)`; the grid is centred on the LPS origin.
    pub dims: [usize; 3],
    /// Voxel spacing along `i`, `j`, `k`, mm.
    pub spacing_mm: [f64; 3],
    /// Width of the partial-volume smooth step across every boundary, mm (about one voxel).
    pub partial_volume_mm: f64,
    /// Arc step of the ground-truth centerline, mm.
    pub centerline_step_mm: f64,
    /// Standard deviation of the seeded displacement of the path's control points, mm (clipped at 2σ). A
    /// draw that would kink the tube or bring two parts closer than [`crate::MIN_TISSUE_GAP_MM`] is scaled
    /// down (½, ¼, then none).
    pub jitter_mm: f64,
    /// Thickness of the colon wall around the lumen, mm.
    pub wall_mm: f64,
    /// Material CT numbers.
    pub hu: TissueHu,
    /// The abdomen's outline.
    pub body: BodyParams,
    /// Haustral folds.
    pub folds: FoldParams,
    /// Polyps.
    pub polyps: PolypParams,
}

impl PhantomParams {
    /// The preset's parameters, seed 0.
    pub fn preset(preset: Preset) -> Self {
        let hu = TissueHu { air: -1000.0, soft_tissue: 40.0, fat: -100.0 };
        // Fold heights towards those CT colonography measures (see the crate docs): deep enough, and close
        // enough, that a fly-through in either direction misses what lies behind them as it does in
        // patients.
        let folds = FoldParams {
            spacing_mm: [15.0, 30.0],
            thickness_mm: [2.0, 3.0],
            depth_mm: [4.0, 16.0],
            max_depth_fraction: 0.6,
            crescent_deg: 100.0,
        };
        match preset {
            Preset::Clinical => Self {
                preset,
                seed: 0,
                noise_hu: 15.0,
                dims: [512, 512, 580],
                spacing_mm: [0.74, 0.74, 0.75],
                partial_volume_mm: 0.75,
                centerline_step_mm: 1.0,
                jitter_mm: 3.0,
                wall_mm: 3.0,
                hu,
                body: BodyParams { center_mm: [0.0, 0.0], semi_axes_mm: [170.0, 132.0], wall_mm: 12.0 },
                folds,
                polyps: PolypParams { count: 12, diameter_mm: [3.0, 10.0] },
            },
            Preset::Small => Self {
                preset,
                seed: 0,
                noise_hu: 15.0,
                dims: [128, 120, 136],
                spacing_mm: [1.5, 1.5, 1.5],
                partial_volume_mm: 1.5,
                centerline_step_mm: 1.0,
                jitter_mm: 1.0,
                wall_mm: 3.0,
                hu,
                body: BodyParams { center_mm: [0.0, 0.0], semi_axes_mm: [92.0, 76.0], wall_mm: 5.0 },
                // Haustra scaled with the narrower tube; on this coarse grid a fold over half the radius
                // deep seals air pockets off the lumen.
                folds: FoldParams { spacing_mm: [12.0, 24.0], max_depth_fraction: 0.5, ..folds },
                // Polyps under 5 mm would be two voxels wide on this grid, and over 8 mm too big for its
                // narrow folds.
                polyps: PolypParams { count: 6, diameter_mm: [5.0, 8.0] },
            },
        }
    }

    /// The same parameters under another seed.
    pub fn with_seed(self, seed: u64) -> Self {
        Self { seed, ..self }
    }

    /// The same anatomy on a grid `scale` times as fine along each axis: dimensions times `scale`
    /// (rounded), spacing adjusted so the grid spans the same millimetres, and the partial-volume ramp
    /// divided by `scale` so it stays about a voxel wide. Varies a scan's size without changing what it
    /// shows (the scaling study: ½, ¾ and 1 of the clinical grid).
    pub fn with_grid_scale(self, scale: f64) -> Result<Self, PhantomError> {
        positive("grid scale", scale, false)?;
        // Saturates for absurd scales, which validation then rejects as too large.
        let dims = self.dims.map(|d| (d as f64 * scale).round() as usize);
        let spacing_mm = [0, 1, 2].map(|a| self.spacing_mm[a] * (self.dims[a] as f64 / dims[a] as f64));
        let scaled = Self { dims, spacing_mm, partial_volume_mm: self.partial_volume_mm / scale, ..self };
        scaled.validate()?;
        Ok(scaled)
    }

    /// The grid's placement: axis-aligned, centred on the LPS origin.
    pub fn geometry(&self) -> Result<Geometry, PhantomError> {
        let spacing = DVec3::from(self.spacing_mm);
        let dims = DVec3::new(self.dims[0] as f64, self.dims[1] as f64, self.dims[2] as f64);
        let origin = -(dims - DVec3::ONE) * 0.5 * spacing;
        Ok(Geometry::axis_aligned(origin, spacing)?)
    }

    /// How far inside the true lumen surface the noise-free `threshold_hu` iso-surface lies, mm: the
    /// surface a threshold segmentation finds is the true one shrunk by this much (negative: grown). `None`
    /// when the threshold is not strictly between air and soft tissue.
    pub fn threshold_inset_mm(&self, threshold_hu: f64) -> Option<f64> {
        let fraction = (threshold_hu - self.hu.air) / (self.hu.soft_tissue - self.hu.air);
        if !(fraction > 0.0 && fraction < 1.0) {
            return None;
        }
        // The step is monotone: bisect for where it crosses the fraction.
        let (mut lo, mut hi) = (-0.5, 0.5);
        for _ in 0..60 {
            let mid = 0.5 * (lo + hi);
            if smooth_step(mid) < fraction { lo = mid } else { hi = mid }
        }
        Some(-0.5 * (lo + hi) * self.partial_volume_mm)
    }

    /// Checks every parameter except whether the colon fits (that needs the path, see `ground_truth`).
    pub(crate) fn validate(&self) -> Result<(), PhantomError> {
        let dims = self.dims;
        if dims.contains(&0) {
            return Err(PhantomError::EmptyGrid { dims });
        }
        let voxels = dims.iter().map(|&d| d as u128).product::<u128>();
        if voxels > u128::from(MAX_VOXELS) {
            return Err(PhantomError::GridTooLarge { dims, voxels, max: MAX_VOXELS });
        }
        self.geometry()?;
        positive("noise_hu", self.noise_hu, true)?;
        positive("partial_volume_mm", self.partial_volume_mm, false)?;
        positive("centerline_step_mm", self.centerline_step_mm, false)?;
        if self.centerline_step_mm > 5.0 {
            return Err(bad("centerline_step_mm", self.centerline_step_mm, "at most 5 mm"));
        }
        positive("jitter_mm", self.jitter_mm, true)?;
        positive("wall_mm", self.wall_mm, false)?;
        self.validate_hu()?;
        positive("body.wall_mm", self.body.wall_mm, true)?;
        positive("body.semi_axes_mm[0]", self.body.semi_axes_mm[0], false)?;
        positive("body.semi_axes_mm[1]", self.body.semi_axes_mm[1], false)?;
        for (a, &c) in self.body.center_mm.iter().enumerate() {
            if !c.is_finite() {
                return Err(bad(["body.center_mm[0]", "body.center_mm[1]"][a], c, "finite"));
            }
        }
        self.validate_features()
    }

    fn validate_hu(&self) -> Result<(), PhantomError> {
        let hu = self.hu;
        for (name, v) in [("hu.air", hu.air), ("hu.soft_tissue", hu.soft_tissue), ("hu.fat", hu.fat)] {
            if !(-1024.0..=3071.0).contains(&v) {
                return Err(bad(name, v, "a CT number in [-1024, 3071] HU"));
            }
        }
        if hu.air >= hu.fat.min(hu.soft_tissue) {
            return Err(bad("hu.air", hu.air, "below both fat and soft tissue"));
        }
        Ok(())
    }

    fn validate_features(&self) -> Result<(), PhantomError> {
        let f = &self.folds;
        range("folds.spacing_mm", f.spacing_mm)?;
        range("folds.thickness_mm", f.thickness_mm)?;
        range("folds.depth_mm", f.depth_mm)?;
        if !(f.max_depth_fraction > 0.0 && f.max_depth_fraction <= 0.6) {
            return Err(bad("folds.max_depth_fraction", f.max_depth_fraction, "in (0, 0.6]"));
        }
        if !(f.crescent_deg > 0.0 && f.crescent_deg <= 120.0) {
            return Err(bad("folds.crescent_deg", f.crescent_deg, "in (0, 120] degrees"));
        }
        range("polyps.diameter_mm", self.polyps.diameter_mm)
    }
}

/// The cubic smooth step from 0 at `x = -½` to 1 at `x = ½`: how the partial volume of a voxel whose centre
/// is `x` partial-volume widths outside a boundary is shared between the two sides.
pub(crate) fn smooth_step(x: f64) -> f64 {
    let t = (x + 0.5).clamp(0.0, 1.0);
    t * t * (3.0 - 2.0 * t)
}

fn bad(name: &'static str, value: f64, expected: &'static str) -> PhantomError {
    PhantomError::BadParameter { name, value, expected }
}

fn positive(name: &'static str, value: f64, zero_ok: bool) -> Result<(), PhantomError> {
    let ok = value.is_finite() && (value > 0.0 || (zero_ok && value == 0.0));
    if ok {
        Ok(())
    } else {
        Err(bad(name, value, if zero_ok { "finite and ≥ 0" } else { "finite and > 0" }))
    }
}

fn range(name: &'static str, [min, max]: [f64; 2]) -> Result<(), PhantomError> {
    if min.is_finite() && max.is_finite() && min > 0.0 && min <= max {
        Ok(())
    } else {
        Err(PhantomError::BadRange { name, min, max, expected: "finite with 0 < min ≤ max" })
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn presets_are_valid_and_centred() {
        for preset in [Preset::Small, Preset::Clinical] {
            let p = PhantomParams::preset(preset);
            p.validate().unwrap();
            let g = p.geometry().unwrap();
            let far = g.index_to_physical(DVec3::new(
                (p.dims[0] - 1) as f64,
                (p.dims[1] - 1) as f64,
                (p.dims[2] - 1) as f64,
            ));
            assert!((far + g.origin()).length() < 1e-9, "{far} vs {}", g.origin());
        }
        let c = PhantomParams::preset(Preset::Clinical);
        let extent: Vec<f64> = (0..3).map(|a| c.dims[a] as f64 * c.spacing_mm[a]).collect();
        assert!((extent[0] - 378.88).abs() < 0.01 && (extent[2] - 435.0).abs() < 0.01, "{extent:?}");
    }

    #[test]
    fn bad_parameters_are_named() {
        let small = PhantomParams::preset(Preset::Small);
        let e = PhantomParams { dims: [70_000, 70_000, 1], ..small }.validate().unwrap_err();
        assert!(matches!(e, PhantomError::GridTooLarge { .. }), "{e}");
        let e = PhantomParams { dims: [0, 10, 10], ..small }.validate().unwrap_err();
        assert!(matches!(e, PhantomError::EmptyGrid { .. }), "{e}");
        let e = PhantomParams { spacing_mm: [1.0, -1.0, 1.0], ..small }.validate().unwrap_err();
        assert!(matches!(e, PhantomError::Geometry(_)), "{e}");
        let e = PhantomParams { noise_hu: f64::NAN, ..small }.validate().unwrap_err();
        assert!(e.to_string().contains("noise_hu"), "{e}");
        let folds = FoldParams { depth_mm: [8.0, 4.0], ..small.folds };
        let e = PhantomParams { folds, ..small }.validate().unwrap_err();
        assert!(e.to_string().contains("folds.depth_mm"), "{e}");
        let hu = TissueHu { air: 50.0, ..small.hu };
        assert!(PhantomParams { hu, ..small }.validate().is_err());
    }

    #[test]
    fn grid_scale_keeps_the_extent_and_is_validated() {
        let c = PhantomParams::preset(Preset::Clinical);
        let half = c.with_grid_scale(0.5).unwrap();
        assert_eq!(half.dims, [256, 256, 290]);
        for a in 0..3 {
            let (before, after) =
                (c.dims[a] as f64 * c.spacing_mm[a], half.dims[a] as f64 * half.spacing_mm[a]);
            assert!((before - after).abs() < 1e-9, "axis {a}: {before} vs {after}");
        }
        assert!((half.partial_volume_mm - 2.0 * c.partial_volume_mm).abs() < 1e-12);
        assert_eq!(c.with_grid_scale(1.0).unwrap(), c);
        for bad in [0.0, -1.0, f64::NAN, f64::INFINITY] {
            let e = c.with_grid_scale(bad).unwrap_err();
            assert!(e.to_string().contains("grid scale"), "{e}");
        }
        let e = c.with_grid_scale(1e-4).unwrap_err();
        assert!(matches!(e, PhantomError::EmptyGrid { .. }), "{e}");
        let e = c.with_grid_scale(4.0).unwrap_err();
        assert!(matches!(e, PhantomError::GridTooLarge { .. }), "{e}");
    }

    #[test]
    fn threshold_inset_is_inside_for_a_low_threshold() {
        let p = PhantomParams::preset(Preset::Small);
        let inset = p.threshold_inset_mm(-800.0).unwrap();
        assert!(inset > 0.0 && inset < 0.5 * p.partial_volume_mm, "{inset}");
        let mid = p.threshold_inset_mm(-480.0).unwrap();
        assert!(mid.abs() < 1e-9, "{mid}");
        assert_eq!(p.threshold_inset_mm(100.0), None);
    }
}
