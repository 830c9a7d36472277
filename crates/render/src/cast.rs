//! Primary-ray casting: one ray per pixel centre of a [`View`] against a [`Scene`], in parallel over image
//! rows, into an [`IdBuffer`] (triangle id, depth and facing per pixel).

use std::time::Instant;

use rayon::prelude::*;

use crate::packet::{Packet, TILE};
use crate::scene::{NO_SLOT, Pending, with_stack};
use crate::{RenderError, RenderStats, Scene, View};

/// Tile rows per band, the unit of parallel work.
const BAND_TILES: u32 = 4;

/// The triangle id of a pixel whose ray hits nothing.
pub const NO_HIT: u32 = u32::MAX;

/// What one pixel's ray hit.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Hit {
    /// The mesh's triangle id.
    pub triangle: u32,
    /// Distance from the camera centre to the hit along the ray, mm (not the distance along `look`).
    pub depth_mm: f32,
    /// Whether the lumen side of the triangle (its counter-clockwise side) faces the camera.
    pub front_facing: bool,
}

/// Per pixel of one view: the mesh triangle its ray hits first, how far away, and from which side.
///
/// Row-major, `y` downwards (pixel `(x, y)` at index `y · width + x`). A miss holds [`NO_HIT`], depth
/// `f32::INFINITY` and `front_facing = false`; a hit holds a finite depth `> 0`.
///
/// Back faces are recorded, not skipped: a ray that reaches the outside of the wall (through an opening of
/// a split half, or a hole in the mesh) hits it with `front_facing = false`, so whoever counts what is seen
/// decides whether that counts — the usual rule is that only front-facing hits see the lumen surface.
#[derive(Clone, Debug)]
pub struct IdBuffer {
    width: u32,
    height: u32,
    triangles: Vec<u32>,
    depth_mm: Vec<f32>,
    front_facing: Vec<bool>,
    /// The pixels set since the buffer was last all misses, while they are at most a
    /// [`SPARSE_WRITES`]th of it; `None` when they are more, or not known. A [`cast_wanted`] for a
    /// coverage view sets a small share of its 16 k pixels, and undoing those costs less than writing
    /// every pixel again: on the small phantom, 141 M instructions fewer, 1.8 % of the whole run.
    written: Option<Vec<u32>>,
}

/// The share of a buffer's pixels (one in this many) up to which it remembers which it set.
const SPARSE_WRITES: usize = 4;

/// Two buffers are equal when their pixels are: what each remembers of how it was written is not
/// part of the image.
impl PartialEq for IdBuffer {
    fn eq(&self, other: &Self) -> bool {
        (self.width, self.height) == (other.width, other.height)
            && self.triangles == other.triangles
            && self.depth_mm == other.depth_mm
            && self.front_facing == other.front_facing
    }
}

impl IdBuffer {
    /// Checks and wraps per-pixel data (see the type's invariants).
    pub fn new(
        width: u32,
        height: u32,
        triangles: Vec<u32>,
        depth_mm: Vec<f32>,
        front_facing: Vec<bool>,
    ) -> Result<Self, RenderError> {
        let pixels = width as usize * height as usize;
        for (field, given) in [
            ("triangles", triangles.len()),
            ("depth_mm", depth_mm.len()),
            ("front_facing", front_facing.len()),
        ] {
            if given != pixels {
                return Err(RenderError::BufferLength { field, width, height, given });
            }
        }
        let consistent = |(i, &t): (usize, &u32)| {
            let (d, front) = (depth_mm[i], front_facing[i]);
            if t == NO_HIT { d == f32::INFINITY && !front } else { d.is_finite() && d > 0.0 }
        };
        if let Some(pixel) = triangles.iter().enumerate().position(|p| !consistent(p)) {
            return Err(RenderError::InconsistentPixel { pixel });
        }
        Ok(Self { width, height, triangles, depth_mm, front_facing, written: None })
    }

    /// Image width, pixels.
    pub fn width(&self) -> u32 {
        self.width
    }

    /// Image height, pixels.
    pub fn height(&self) -> u32 {
        self.height
    }

    /// Triangle id per pixel, [`NO_HIT`] for a miss.
    pub fn triangles(&self) -> &[u32] {
        &self.triangles
    }

    /// Distance along the ray per pixel, mm; infinite for a miss.
    pub fn depth_mm(&self) -> &[f32] {
        &self.depth_mm
    }

    /// Whether each pixel's hit is front-facing; false for a miss.
    pub fn front_facing(&self) -> &[bool] {
        &self.front_facing
    }

    /// What pixel `(x, y)` hit; `None` for a miss or a pixel outside the image.
    pub fn hit(&self, x: u32, y: u32) -> Option<Hit> {
        if x >= self.width || y >= self.height {
            return None;
        }
        let i = y as usize * self.width as usize + x as usize;
        (self.triangles[i] != NO_HIT).then(|| Hit {
            triangle: self.triangles[i],
            depth_mm: self.depth_mm[i],
            front_facing: self.front_facing[i],
        })
    }

    /// A `width × height` buffer of misses.
    pub fn misses(width: u32, height: u32) -> Self {
        let (triangles, depth_mm, front_facing) = (Vec::new(), Vec::new(), Vec::new());
        let mut ids = Self { width, height, triangles, depth_mm, front_facing, written: None };
        ids.reset(width, height);
        ids
    }

    /// Makes this a `width × height` buffer of misses, keeping the allocations: by undoing the pixels it
    /// remembers setting when it has those dimensions already, by writing every pixel otherwise.
    pub(crate) fn reset(&mut self, width: u32, height: u32) {
        let mut written = match self.written.take() {
            Some(written) if (width, height) == (self.width, self.height) => {
                for &i in &written {
                    self.clear(i as usize);
                }
                written
            }
            written => {
                let pixels = width as usize * height as usize;
                (self.width, self.height) = (width, height);
                self.triangles.clear();
                self.triangles.resize(pixels, NO_HIT);
                self.depth_mm.clear();
                self.depth_mm.resize(pixels, f32::INFINITY);
                self.front_facing.clear();
                self.front_facing.resize(pixels, false);
                written.unwrap_or_default()
            }
        };
        written.clear();
        self.written = Some(written);
    }

    /// Makes pixel `i` a miss.
    fn clear(&mut self, i: usize) {
        (self.triangles[i], self.depth_mm[i], self.front_facing[i]) = (NO_HIT, f32::INFINITY, false);
    }

    /// Records `hit` at pixel index `i` (row-major), remembering the pixel while the buffer keeps count.
    pub(crate) fn set(&mut self, i: usize, hit: Hit) {
        (self.triangles[i], self.depth_mm[i], self.front_facing[i]) =
            (hit.triangle, hit.depth_mm, hit.front_facing);
        if let Some(written) = &mut self.written {
            if written.len() < self.triangles.len() / SPARSE_WRITES {
                written.push(i as u32);
            } else {
                self.written = None;
            }
        }
    }

    /// Every pixel's hit in row-major order, `None` for misses.
    pub fn hits(&self) -> impl Iterator<Item = Option<Hit>> + '_ {
        (0..self.height).flat_map(move |y| (0..self.width).map(move |x| self.hit(x, y)))
    }
}

/// Casts one primary ray through each pixel centre of `view` (the convention of [`View::ray_direction`])
/// and records the closest hit. Rays go in packets of 8 × 8-pixel tiles, bands of tiles in parallel; every
/// ray's answer is the one [`Scene::first_hit`] gives for it, whatever the thread count.
pub fn cast(scene: &Scene<'_>, view: &View) -> IdBuffer {
    cast_to(scene, view, f64::INFINITY)
}

/// [`cast`] with a far plane: a pixel records its closest hit only when that lies at most `far_mm` in
/// front of the camera along its `look` (the camera-space depth, not the distance along the ray), and
/// a miss otherwise; a far plane at or behind the camera, or NaN, leaves every pixel a miss. Each pixel's
/// ray stops at the plane, and BVH boxes beyond every ray's stop are never opened, which is what makes
/// it cheaper than [`cast`] for views down a long tube when only the near surface matters.
///
/// Every pixel holds what [`cast`] gives it when that is a hit nearer than the plane, and a miss when
/// that is a miss or a hit beyond the plane by more than `f32` rounding (the stops are taken a relative
/// 1e-5 long, so a hit on the plane itself is never lost).
pub fn cast_within(scene: &Scene<'_>, view: &View, far_mm: f64) -> IdBuffer {
    // NaN becomes 0: every ray stops at the camera.
    cast_to(scene, view, far_mm.max(0.0))
}

/// What [`cast`] records for pixel `(x, y)` of `view`, bit for bit, by a single ray; `None` for a miss
/// or a pixel outside the image. For asking about a few pixels without casting the whole view, e.g. the
/// pixels a [`cast_within`] left empty.
pub fn cast_pixel(scene: &Scene<'_>, view: &View, x: u32, y: u32) -> Option<Hit> {
    if x >= view.width() || y >= view.height() {
        return None;
    }
    with_stack(|stack| scene.first_hit_unit(view.position(), view.ray_direction(x, y), f32::INFINITY, stack))
}

/// Pixels asked about in a tile from which casting the whole tile as one packet costs less than casting
/// them one by one (measured on the `clinical` phantom's coverage views).
const PACKET_FROM: u32 = 16;

/// The answers of [`cast`] at the pixels of `view` it is asked about, each ray looking only as far as
/// that pixel's limit: `limits[y · width + x]` mm along the ray (0, negative or NaN: the pixel is not
/// asked about). Written into `ids`, which becomes a `width × height` buffer (keeping its allocations):
/// an asked pixel holds what [`cast`] gives it when that hit lies within its limit, bit for bit, and a
/// miss otherwise; every other pixel a miss. For ID buffers needed at a scattered few pixels, only as
/// deep as a question about them reaches: an 8 × 8 tile with many asked pixels is cast as a packet, the
/// others one ray each. On the calling thread.
///
/// # Panics
/// If `limits` has fewer entries than the view has pixels.
pub fn cast_wanted(scene: &Scene<'_>, view: &View, limits: &[f32], ids: &mut IdBuffer) {
    with_stack(|stack| cast_wanted_with(scene, view, limits, ids, stack));
}

/// [`cast_wanted`] with the traversal stack given.
fn cast_wanted_with(
    scene: &Scene<'_>,
    view: &View,
    limits: &[f32],
    ids: &mut IdBuffer,
    stack: &mut Vec<Pending>,
) {
    let (width, height) = (view.width(), view.height());
    assert!(limits.len() >= view.pixel_count(), "{} limits for {} pixels", limits.len(), view.pixel_count());
    ids.reset(width, height);
    let at = |x: u32, y: u32| y as usize * width as usize + x as usize;
    // NaN becomes 0: not asked.
    let limit = |x: u32, y: u32| limits[at(x, y)].max(0.0);
    let rays = view.rays();
    for y0 in (0..height).step_by(TILE as usize) {
        for x0 in (0..width).step_by(TILE as usize) {
            let (tw, th) = (TILE.min(width - x0), TILE.min(height - y0));
            let Some(asked) = asked_in(limits, width, (x0, y0), (tw, th)) else { continue };
            let (lo, hi) = (asked.lo, asked.hi);
            if asked.count >= PACKET_FROM {
                // The packet spans only the asked pixels' box within the tile: its frustum is the tighter.
                let mut packet = Packet::new(&rays, lo.0, lo.1, hi.0 - lo.0 + 1, hi.1 - lo.1 + 1);
                packet.limit_rays(limit);
                scene.trace_packet(&mut packet, stack);
                for (x, y, slot, t, direction) in packet.results().filter(|r| r.2 != NO_SLOT) {
                    ids.set(at(x, y), scene.hit(slot, t, direction));
                }
            } else {
                for (x, y) in (lo.1..=hi.1).flat_map(|y| (lo.0..=hi.0).map(move |x| (x, y))) {
                    let reach = limit(x, y);
                    if reach == 0.0 {
                        continue;
                    }
                    let direction = view.ray_direction(x, y);
                    if let Some(hit) = scene.first_hit_unit(view.position(), direction, reach, stack) {
                        ids.set(at(x, y), hit);
                    }
                }
            }
        }
    }
}

/// The pixels of a tile that are asked about (their limit above 0): how many, and their box.
struct Asked {
    count: u32,
    lo: (u32, u32),
    hi: (u32, u32),
}

/// The asked pixels of the tile at `origin` of size `size` in a `width`-wide image's `limits`, `None` when
/// there are none. One pass over the tile's rows, which are contiguous in `limits`.
fn asked_in(limits: &[f32], width: u32, origin: (u32, u32), size: (u32, u32)) -> Option<Asked> {
    let (x0, y0) = origin;
    let mut asked = Asked { count: 0, lo: (u32::MAX, u32::MAX), hi: (0, 0) };
    for y in y0..y0 + size.1 {
        let start = y as usize * width as usize + x0 as usize;
        // `> 0` is false for NaN: not asked, as in `cast_wanted`.
        for (x, _) in (x0..).zip(&limits[start..start + size.0 as usize]).filter(|&(_, &l)| l > 0.0) {
            asked.count += 1;
            asked.lo = (asked.lo.0.min(x), asked.lo.1.min(y));
            asked.hi = (asked.hi.0.max(x), asked.hi.1.max(y));
        }
    }
    (asked.count > 0).then_some(asked)
}

/// [`cast`] with every ray stopped at the far plane `far_mm` (≥ 0, possibly infinite) along `look`.
fn cast_to(scene: &Scene<'_>, view: &View, far_mm: f64) -> IdBuffer {
    let (width, height) = (view.width(), view.height());
    let band_rows = BAND_TILES * TILE;
    let band = width as usize * band_rows as usize;
    let pixels = view.pixel_count();
    let (mut triangles, mut depth_mm, mut front_facing) =
        (vec![NO_HIT; pixels], vec![f32::INFINITY; pixels], vec![false; pixels]);
    let rays = view.rays();
    triangles
        .par_chunks_mut(band)
        .zip(depth_mm.par_chunks_mut(band))
        .zip(front_facing.par_chunks_mut(band))
        .enumerate()
        .for_each(|(b, ((ids, depth), front))| {
            let band_y0 = b as u32 * band_rows;
            let mut stack = Vec::new();
            // Column by column through the band: neighbouring tiles meet the same BVH nodes and triangles,
            // which are then still in cache.
            for x0 in (0..width).step_by(TILE as usize) {
                for y0 in (band_y0..height.min(band_y0 + band_rows)).step_by(TILE as usize) {
                    let mut packet = Packet::new(&rays, x0, y0, TILE.min(width - x0), TILE.min(height - y0));
                    if far_mm < f64::INFINITY {
                        packet.stop_at_plane(view.look(), far_mm);
                    }
                    scene.trace_packet(&mut packet, &mut stack);
                    for (x, y, slot, t, direction) in packet.results().filter(|r| r.2 != NO_SLOT) {
                        let i = (y - band_y0) as usize * width as usize + x as usize;
                        let hit = scene.hit(slot, t, direction);
                        (ids[i], depth[i], front[i]) = (hit.triangle, hit.depth_mm, hit.front_facing);
                    }
                }
            }
        });
    IdBuffer { width, height, triangles, depth_mm, front_facing, written: None }
}

/// Casts every view in order (each one parallel over its rows) and measures the casting throughput.
pub fn cast_views(scene: &Scene<'_>, views: &[View]) -> (Vec<IdBuffer>, RenderStats) {
    let start = Instant::now();
    let buffers: Vec<IdBuffer> = views.iter().map(|view| cast(scene, view)).collect();
    let rays = views.iter().map(|v| v.pixel_count() as u64).sum();
    (buffers, RenderStats::new(rays, start.elapsed().as_secs_f64()))
}
