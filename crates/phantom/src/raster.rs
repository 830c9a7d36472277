//! Voxel rendering: the body per slice, the colon's signed distance from local tube pieces, partial volume
//! and noise.
//!
//! Why it is fast: the body outline does not change along z, so one slice of it is computed and copied. The
//! colon is the union of capsules between consecutive centerline points; each capsule is only tested
//! against the voxels of a thin cylinder around its own cross-section (solved row by row in closed form),
//! so a voxel meets a handful of capsules instead of the whole polyline. Slabs of constant `k` are rendered
//! in parallel, each from its own list of pieces, and every voxel's value is a function of its position and
//! index alone (noise included), so the result does not depend on threads or their order.

use flyover_volume::Geometry;
use glam::DVec3;
use rayon::prelude::*;

use crate::detmath::cos_deg;
use crate::params::smooth_step;
use crate::random::{NoiseTable, Stream, stream_key};
use crate::truth::crescent_profile;
use crate::{Fold, GroundTruth, PhantomParams, Polyp};

/// CT numbers are stored as scanners do: clamped to the 12-bit range above −1024.
const HU_RANGE: (f64, f64) = (-1024.0, 3071.0);

/// A value rounded (halves up) and clamped to [`HU_RANGE`]. Shifted to positive so that truncation is the
/// floor: branch-free, unlike `f64::round`, which matters at 152 million voxels.
fn quantise(v: f64) -> i16 {
    ((v.clamp(HU_RANGE.0, HU_RANGE.1) - HU_RANGE.0 + 0.5) as i32 + HU_RANGE.0 as i32) as i16
}

/// Renders the phantom's voxels in memory order (`i` fastest).
pub(crate) fn render(truth: &GroundTruth, params: &PhantomParams, geometry: &Geometry) -> Vec<i16> {
    let scene = Scene::new(truth, params, geometry);
    let [ni, nj, nk] = params.dims;
    let mut voxels = vec![0i16; ni * nj * nk];
    voxels.par_chunks_mut(ni * nj).enumerate().for_each_init(Scratch::default, |scratch, (k, slab)| {
        scene.render_slab(k, slab, scratch);
    });
    voxels
}

/// Per-thread buffers, reused from slab to slab.
#[derive(Default)]
struct Scratch {
    /// Noise-free value of every voxel of the slab, HU.
    clean: Vec<f32>,
    /// Signed distance to the tube over the slab's colon rectangle, mm (negative inside).
    distance: Vec<f32>,
    /// Arc position of the capsule that gave `distance`, mm.
    arc: Vec<f32>,
}

/// Everything a slab needs, prepared once.
struct Scene {
    dims: [usize; 3],
    origin: DVec3,
    spacing: DVec3,
    look: Look,
    /// The noise-free body slice (same for every k).
    background: Vec<f32>,
    pieces: Vec<Piece>,
    /// For each slab k, the pieces whose bounding box it crosses, in arc order.
    bins: Vec<Vec<u32>>,
    folds: Vec<FoldShape>,
    fold_window: f64,
    /// Deepest a fold reaches into the lumen plus one transition width, mm.
    fold_reach: f64,
    polyps: Vec<PolypShape>,
    polyp_window: f64,
    /// Noise key, sigma and table, or `None` without noise.
    noise: Option<(u64, f64, NoiseTable)>,
}

/// Material values and boundary widths.
#[derive(Clone, Copy)]
struct Look {
    air: f64,
    tissue: f64,
    wall: f64,
    /// Partial-volume width, mm.
    width: f64,
}

impl Scene {
    fn new(truth: &GroundTruth, params: &PhantomParams, geometry: &Geometry) -> Self {
        let look = Look {
            air: params.hu.air,
            tissue: params.hu.soft_tissue,
            wall: params.wall_mm,
            width: params.partial_volume_mm,
        };
        let mut scene = Self {
            dims: params.dims,
            origin: geometry.origin(),
            spacing: geometry.spacing(),
            look,
            background: Vec::new(),
            pieces: Vec::new(),
            bins: vec![Vec::new(); params.dims[2]],
            folds: truth.folds.iter().map(|f| FoldShape::new(f, look)).collect(),
            fold_window: 0.0,
            fold_reach: look.width + truth.folds.iter().map(|f| f.depth_mm).fold(0.0, f64::max),
            polyps: Vec::new(),
            polyp_window: 0.0,
            noise: (params.noise_hu > 0.0)
                .then(|| (stream_key(params.seed, Stream::Noise), params.noise_hu, NoiseTable::new())),
        };
        scene.background = scene.body_slice(params);
        scene.fold_window = scene.folds.iter().map(|f| f.window).fold(0.0, f64::max);
        scene.polyps = polyp_shapes(truth);
        scene.polyp_window = scene.polyps.iter().map(|p| p.window).fold(0.0, f64::max);
        scene.pieces = scene.tube_pieces(truth);
        for (n, piece) in scene.pieces.iter().enumerate() {
            for bin in &mut scene.bins[piece.lo[2]..=piece.hi[2]] {
                bin.push(n as u32);
            }
        }
        scene
    }

    fn position(&self, [i, j, k]: [usize; 3]) -> DVec3 {
        self.origin + self.spacing * DVec3::new(i as f64, j as f64, k as f64)
    }

    /// The noise-free body cross-section: air outside, a soft-tissue abdominal wall, fat inside.
    fn body_slice(&self, params: &PhantomParams) -> Vec<f32> {
        let [ni, nj, _] = self.dims;
        let b = params.body;
        let [a_x, a_y] = b.semi_axes_mm;
        let (air, tissue, fat, w) = (params.hu.air, params.hu.soft_tissue, params.hu.fat, self.look.width);
        let mut slice = Vec::with_capacity(ni * nj);
        for j in 0..nj {
            for i in 0..ni {
                let p = self.position([i, j, 0]);
                let (dx, dy) = (p.x - b.center_mm[0], p.y - b.center_mm[1]);
                // Distance inside the ellipse to first order: (1 − q)/|∇q| with q its normalised radius.
                let (u, v) = (dx / a_x, dy / a_y);
                let q = (u * u + v * v).sqrt();
                let g = ((u / a_x) * (u / a_x) + (v / a_y) * (v / a_y)).sqrt();
                let depth = if g > 0.0 { (1.0 - q) * q / g } else { a_x.min(a_y) };
                let inside = fat + (tissue - fat) * (1.0 - smooth_step((depth - b.wall_mm) / w));
                slice.push((air + (inside - air) * smooth_step(depth / w)) as f32);
            }
        }
        slice
    }

    /// One piece per centerline segment, with the cylinder of voxels it is tested against.
    fn tube_pieces(&self, truth: &GroundTruth) -> Vec<Piece> {
        let c = &truth.centerline;
        // How far outside the lumen the colon's own values reach: the wall and its transition, and any
        // wall polyp's outer half.
        let polyp_beyond = truth
            .polyps
            .iter()
            .map(|p| {
                let near = truth.nearest_point(p.center_mm);
                near.distance_mm + p.radius_mm - near.radius_mm
            })
            .fold(0.0, f64::max);
        let beyond = (self.look.wall + self.look.width).max(polyp_beyond) + self.look.width;
        let direction = |n: usize| (c[n + 1].position_mm - c[n].position_mm).normalize();
        (0..c.len() - 1)
            .map(|n| {
                let (a, b) = (c[n].position_mm, c[n + 1].position_mm);
                let reach = c[n].radius_mm.max(c[n + 1].radius_mm) + beyond;
                let axis = direction(n);
                // Thicken the cross-section by how far the neighbouring pieces turn, so the wedges on the
                // outside of a bend are covered by both neighbours: R·|Δt| ≥ R·sin(turn).
                let turn_before = if n > 0 { (axis - direction(n - 1)).length() } else { 0.0 };
                let turn_after = if n + 2 < c.len() { (direction(n + 1) - axis).length() } else { 0.0 };
                // The end pieces also carry the tube's rounded caps.
                let cap = |end: bool| if end { reach } else { 0.0 };
                let half_length = 0.5 * (b - a).length()
                    + reach * turn_before.max(turn_after)
                    + cap(n == 0).max(cap(n + 2 == c.len()))
                    + 0.1;
                Piece::new(self, [&c[n], &c[n + 1]], axis, half_length, reach)
            })
            .collect()
    }

    fn render_slab(&self, k: usize, slab: &mut [i16], scratch: &mut Scratch) {
        let [ni, _, _] = self.dims;
        scratch.clean.clear();
        scratch.clean.extend_from_slice(&self.background);
        let bin = &self.bins[k];
        if let (Some(i0), Some(i1), Some(j0), Some(j1)) = (
            bin.iter().map(|&p| self.pieces[p as usize].lo[0]).min(),
            bin.iter().map(|&p| self.pieces[p as usize].hi[0]).max(),
            bin.iter().map(|&p| self.pieces[p as usize].lo[1]).min(),
            bin.iter().map(|&p| self.pieces[p as usize].hi[1]).max(),
        ) {
            let rect = Rect { i0, j0, width: i1 - i0 + 1 };
            let cells = rect.width * (j1 - j0 + 1);
            scratch.distance.clear();
            scratch.distance.resize(cells, f32::INFINITY);
            scratch.arc.clear();
            scratch.arc.resize(cells, 0.0);
            for &p in bin {
                self.stamp(&self.pieces[p as usize], k, rect, &mut scratch.distance, &mut scratch.arc);
            }
            for j in j0..=j1 {
                for i in i0..=i1 {
                    let cell = (j - j0) * rect.width + (i - i0);
                    let distance = scratch.distance[cell];
                    if distance.is_finite() {
                        let voxel = j * ni + i;
                        let p = self.position([i, j, k]);
                        let bg = f64::from(scratch.clean[voxel]);
                        let value = self.colon_value(p, distance.into(), scratch.arc[cell].into(), bg);
                        scratch.clean[voxel] = value as f32;
                    }
                }
            }
        }
        self.add_noise(slab, &scratch.clean, k * slab.len());
    }

    /// Lowers `distance` (keeping the arc of the capsule that gave it) over the voxels of slab `k` inside
    /// the piece's cross-section cylinder.
    fn stamp(&self, piece: &Piece, k: usize, rect: Rect, distance: &mut [f32], arc: &mut [f32]) {
        let sx = self.spacing.x;
        let last_i = (self.dims[0] - 1) as f64;
        for j in piece.lo[1]..=piece.hi[1] {
            let row_start = self.position([0, j, k]);
            let Some((lo, hi)) = piece.row_interval(row_start - piece.centre, sx) else {
                continue;
            };
            let (lo, hi) = (lo.ceil().max(0.0), hi.floor().min(last_i));
            if lo > hi {
                continue;
            }
            for i in lo as usize..=hi as usize {
                let p = DVec3::new(row_start.x + i as f64 * sx, row_start.y, row_start.z);
                let (d, s) = piece.signed_distance(p);
                let cell = (j - rect.j0) * rect.width + (i - rect.i0);
                if (d as f32) < distance[cell] {
                    distance[cell] = d as f32;
                    arc[cell] = s as f32;
                }
            }
        }
    }

    /// The noise-free value of a voxel near the colon: the tube less its folds and polyps is air; the wall,
    /// folds and polyps are soft tissue; beyond the wall the body's own value.
    fn colon_value(&self, p: DVec3, tube: f64, arc: f64, background: f64) -> f64 {
        let look = self.look;
        let mut air_distance = tube;
        let mut soft_distance = tube - look.wall;
        if tube > -self.fold_reach && tube < look.wall + look.width {
            for fold in near(&self.folds, arc, self.fold_window, |f| (f.arc, f.window)) {
                air_distance = air_distance.max(-fold.signed_distance(p, look.width));
            }
        }
        for polyp in near(&self.polyps, arc, self.polyp_window, |q| (q.arc, q.window)) {
            let d = (p - polyp.centre).length() - polyp.radius;
            air_distance = air_distance.max(-d);
            soft_distance = soft_distance.min(d);
        }
        let soft = look.tissue + (background - look.tissue) * smooth_step(soft_distance / look.width);
        look.air + (soft - look.air) * smooth_step(air_distance / look.width)
    }

    /// Adds each voxel's noise (its share of its group's Gaussians) and quantises.
    fn add_noise(&self, out: &mut [i16], clean: &[f32], first: usize) {
        let Some((key, sigma, table)) = &self.noise else {
            for (o, &c) in out.iter_mut().zip(clean) {
                *o = quantise(c.into());
            }
            return;
        };
        let mut group = u64::MAX;
        let mut gaussians = [0.0; 4];
        for (n, (o, &c)) in out.iter_mut().zip(clean).enumerate() {
            let global = (first + n) as u64;
            if global / 4 != group {
                group = global / 4;
                gaussians = table.group(*key, group);
            }
            *o = quantise(f64::from(c) + sigma * gaussians[(global % 4) as usize]);
        }
    }
}

/// The features whose arc position lies within their own window of `arc` (features sorted by arc).
fn near<T>(
    features: &[T],
    arc: f64,
    max_window: f64,
    key: impl Fn(&T) -> (f64, f64) + Copy,
) -> impl Iterator<Item = &T> {
    let first = features.partition_point(|f| key(f).0 < arc - max_window);
    features[first..].iter().take_while(move |f| key(f).0 <= arc + max_window).filter(move |f| {
        let (at, window) = key(f);
        (at - arc).abs() <= window
    })
}

/// The slab's rectangle of colon voxels, for indexing the scratch buffers.
#[derive(Clone, Copy)]
struct Rect {
    i0: usize,
    j0: usize,
    width: usize,
}

/// The capsule between two centerline points, and the cylinder of space it is tested in.
struct Piece {
    a: DVec3,
    ab: DVec3,
    inv_length2: f64,
    radius_a: f64,
    radius_change: f64,
    arc_a: f64,
    arc_change: f64,
    centre: DVec3,
    axis: DVec3,
    half_length: f64,
    reach: f64,
    /// Inclusive voxel bounds of the cylinder, clamped to the grid.
    lo: [usize; 3],
    hi: [usize; 3],
}

impl Piece {
    fn new(scene: &Scene, ends: [&crate::TruthPoint; 2], axis: DVec3, half_length: f64, reach: f64) -> Self {
        let (a, b) = (ends[0].position_mm, ends[1].position_mm);
        let centre = 0.5 * (a + b);
        // Extent of a cylinder along each axis e: h·|t·e| + R·√(1 − (t·e)²).
        let extent = DVec3::from_array(
            [0, 1, 2]
                .map(|e| half_length * axis[e].abs() + reach * (1.0 - axis[e] * axis[e]).max(0.0).sqrt()),
        );
        let lo_mm = (centre - extent - scene.origin) / scene.spacing;
        let hi_mm = (centre + extent - scene.origin) / scene.spacing;
        let clamp = |v: f64, e: usize| v.clamp(0.0, (scene.dims[e] - 1) as f64) as usize;
        Self {
            a,
            ab: b - a,
            inv_length2: 1.0 / (b - a).length_squared(),
            radius_a: ends[0].radius_mm,
            radius_change: ends[1].radius_mm - ends[0].radius_mm,
            arc_a: ends[0].arc_mm,
            arc_change: ends[1].arc_mm - ends[0].arc_mm,
            centre,
            axis,
            half_length,
            reach,
            lo: [0, 1, 2].map(|e| clamp(lo_mm[e].ceil(), e)),
            hi: [0, 1, 2].map(|e| clamp(hi_mm[e].floor(), e)),
        }
    }

    /// Signed distance to the capsule's surface (negative inside) and the arc of its nearest point.
    fn signed_distance(&self, p: DVec3) -> (f64, f64) {
        let ap = p - self.a;
        let t = (ap.dot(self.ab) * self.inv_length2).clamp(0.0, 1.0);
        let d = (ap - self.ab * t).length();
        (d - (self.radius_a + self.radius_change * t), self.arc_a + self.arc_change * t)
    }

    /// The continuous range of `i` (as a multiple of the spacing `sx` from `offset`, a row's first voxel
    /// relative to the centre) where the row is inside the cylinder, or `None`.
    fn row_interval(&self, offset: DVec3, sx: f64) -> Option<(f64, f64)> {
        let t = self.axis;
        // Along the axis: |a0 + i·sx·tx| ≤ h.
        let a0 = offset.dot(t);
        let slope = sx * t.x;
        let (mut lo, mut hi) = if slope.abs() < 1e-12 {
            if a0.abs() > self.half_length {
                return None;
            }
            (f64::NEG_INFINITY, f64::INFINITY)
        } else {
            let (u, v) = ((-self.half_length - a0) / slope, (self.half_length - a0) / slope);
            (u.min(v), u.max(v))
        };
        // Across the axis: |d|² − (d·t)² ≤ R², a quadratic A i² + 2B i + C ≤ 0.
        let quad_a = sx * sx * (1.0 - t.x * t.x);
        let half_b = sx * (offset.x - a0 * t.x);
        let c = offset.length_squared() - a0 * a0 - self.reach * self.reach;
        if quad_a < 1e-12 * sx * sx {
            if c > 0.0 {
                return None;
            }
        } else {
            let discriminant = half_b * half_b - quad_a * c;
            if discriminant < 0.0 {
                return None;
            }
            let root = discriminant.sqrt();
            lo = lo.max((-half_b - root) / quad_a);
            hi = hi.min((-half_b + root) / quad_a);
        }
        (lo <= hi).then_some((lo, hi))
    }
}

/// A fold, prepared for testing voxels.
struct FoldShape {
    arc: f64,
    /// Voxels whose nearest tube point is within this arc distance may belong to it.
    window: f64,
    centre: DVec3,
    axis: DVec3,
    half_thickness: f64,
    radius: f64,
    /// The fold's slab stops at the outside of the wall.
    outer: f64,
    depth: f64,
    directions: Vec<DVec3>,
    cos_half: Vec<f64>,
}

impl FoldShape {
    fn new(fold: &Fold, look: Look) -> Self {
        Self {
            arc: fold.arc_mm,
            window: fold.tube_radius_mm + look.wall + fold.thickness_mm,
            centre: fold.center_mm,
            axis: fold.axis,
            half_thickness: 0.5 * fold.thickness_mm,
            radius: fold.tube_radius_mm,
            outer: fold.tube_radius_mm + look.wall,
            depth: fold.depth_mm,
            directions: fold.crescents.iter().map(|c| c.direction).collect(),
            cos_half: fold.crescents.iter().map(|c| cos_deg(c.half_angle_deg)).collect(),
        }
    }

    /// Signed distance to the fold (negative inside), exact enough within half a transition width of it;
    /// further away it only promises to be at least that.
    fn signed_distance(&self, p: DVec3, width: f64) -> f64 {
        let d = p - self.centre;
        let a = d.dot(self.axis);
        let along = a.abs() - self.half_thickness;
        if along >= 0.5 * width {
            return along;
        }
        let radial = d - a * self.axis;
        let rho = radial.length();
        let protrusion = if rho > 1e-9 {
            let unit = radial / rho;
            let profile = self
                .directions
                .iter()
                .zip(&self.cos_half)
                .map(|(dir, &cos_half)| crescent_profile(unit.dot(*dir), cos_half))
                .fold(0.0, f64::max);
            self.depth * profile
        } else {
            0.0
        };
        along.max(self.radius - protrusion - rho).max(rho - self.outer)
    }
}

/// A polyp, prepared for testing voxels.
struct PolypShape {
    arc: f64,
    window: f64,
    centre: DVec3,
    radius: f64,
}

/// The polyps sorted by arc, each with the arc window its voxels' nearest tube points fall in.
fn polyp_shapes(truth: &GroundTruth) -> Vec<PolypShape> {
    let mut shapes: Vec<PolypShape> = truth
        .polyps
        .iter()
        .map(|p: &Polyp| {
            let tube = truth.nearest_point(p.center_mm).radius_mm;
            PolypShape {
                arc: p.arc_mm,
                window: 2.0 * tube + p.radius_mm,
                centre: p.center_mm,
                radius: p.radius_mm,
            }
        })
        .collect();
    shapes.sort_by(|a, b| a.arc.total_cmp(&b.arc));
    shapes
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantise_rounds_halves_up_and_clamps() {
        let cases = [(0.0, 0), (0.5, 1), (0.49, 0), (-0.5, 0), (-0.51, -1), (39.6, 40), (-1000.4, -1000)];
        for (v, q) in cases {
            assert_eq!(quantise(v), q, "{v}");
        }
        assert_eq!(quantise(-5000.0), -1024);
        assert_eq!(quantise(1e9), 3071);
        assert_eq!(quantise(f64::NAN), -1024);
    }
}
