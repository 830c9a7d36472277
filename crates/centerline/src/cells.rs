//! `CellCache`: exact nearest centerline points for many nearby queries, through candidate lists per cube
//! of space, and [`PointIndex::nearest_to_each`], which runs the caches over many places in parallel. A
//! million centroids on the colon wall fall into some ten thousand cubes; each cube asks [`PointIndex`]
//! once, and each centroid then scans a couple of dozen candidates.
//!
//! Why a list is complete: with `x` the cube's centre, `h` its half-diagonal and `d` the distance from `x`
//! to its nearest point, every query `y` in the cube has a point within `d + h`, so its nearest point lies
//! within `d + 2h` of `x`: the list holds every point that close.
//!
//! The scan runs in `f32` on coordinates relative to the cube's centre (four lanes at a time), then checks
//! in `f64` every candidate within the `f32` rounding bound of the best, so the answer is exactly the one
//! [`PointIndex::nearest`] gives.

use std::collections::HashMap;
use std::hash::{BuildHasherDefault, Hasher};

use glam::DVec3;
use rayon::prelude::*;

use crate::nearest::{Found, PointIndex};

/// Edge of the cubes, mm: a clinical mesh puts a few dozen triangles in each.
pub(crate) const CELL_MM: f64 = 4.0;

/// How far the `f32` squared distances may stray from the exact ones, mm² (coordinates within a few
/// hundred millimetres of the cube's centre carry errors of about 1e-5 mm).
const F32_SLACK_MM2: f32 = 0.01;

/// Candidates scanned together (the compiler turns a block into a few vector instructions).
const LANES: usize = 8;

/// Where padding candidates sit, mm from the cube's centre: their squared distance stays finite in `f32`.
const FAR_MM: f32 = 1e15;

/// A cube's candidates: a range of [`CellCache`]'s columns, and the cube's centre.
#[derive(Clone, Copy, Debug)]
struct Cell {
    start: u32,
    end: u32,
    centre: DVec3,
}

/// Places per cache in [`PointIndex::nearest_to_each`]: consecutive places (a mesh's triangles in marching
/// order) lie near each other and share its cubes.
const CHUNK_PLACES: usize = 16_384;

impl PointIndex {
    /// The nearest point to each of `count` places, `place(i)` the `i`-th, exactly as
    /// [`PointIndex::nearest`] finds it: in parallel over runs of consecutive places, each run through its
    /// own cache of cubes, so that places near their neighbours in order (a mesh's triangle centroids)
    /// share candidate lists.
    pub fn nearest_to_each(&self, count: usize, place: impl Fn(usize) -> DVec3 + Sync) -> Vec<Found> {
        let mut nearest = vec![Found { distance2: 0.0, point: 0 }; count];
        nearest.par_chunks_mut(CHUNK_PLACES).enumerate().for_each(|(chunk, out)| {
            let mut cells = CellCache::new(self);
            for (n, found) in out.iter_mut().enumerate() {
                *found = cells.nearest(place(chunk * CHUNK_PLACES + n));
            }
        });
        nearest
    }
}

/// A cache of candidate lists, for one run of spatially coherent queries (one chunk of triangles).
#[derive(Debug)]
pub(crate) struct CellCache<'a> {
    index: &'a PointIndex,
    cells: HashMap<u64, Cell, BuildHasherDefault<CellHasher>>,
    /// Candidate coordinates relative to their cube's centre, one column per axis, cube after cube.
    x: Vec<f32>,
    y: Vec<f32>,
    z: Vec<f32>,
    point: Vec<u32>,
    last: Option<(u64, Cell)>,
    hint: u32,
    found: Vec<Found>,
}

impl<'a> CellCache<'a> {
    /// An empty cache over `index`.
    pub(crate) fn new(index: &'a PointIndex) -> Self {
        Self {
            index,
            cells: HashMap::default(),
            x: Vec::new(),
            y: Vec::new(),
            z: Vec::new(),
            point: Vec::new(),
            last: None,
            hint: 0,
            found: Vec::new(),
        }
    }

    /// The nearest point to `q`, exactly as [`PointIndex::nearest`] finds it (lowest index on ties).
    pub(crate) fn nearest(&mut self, q: DVec3) -> Found {
        let cell = self.cell(q);
        let range = cell.start as usize..cell.end as usize;
        let r = (q - cell.centre).as_vec3();
        // Whole blocks of lanes: every list is padded with far-away sentinels to a multiple of `LANES`.
        let (x, _) = self.x[range.clone()].as_chunks::<LANES>();
        let (y, _) = self.y[range.clone()].as_chunks::<LANES>();
        let (z, _) = self.z[range.clone()].as_chunks::<LANES>();
        let block = |b: usize| -> [f32; LANES] {
            std::array::from_fn(|l| {
                let (dx, dy, dz) = (x[b][l] - r.x, y[b][l] - r.y, z[b][l] - r.z);
                dx * dx + dy * dy + dz * dz
            })
        };
        // `a < b` selects rather than `f32::min`: no NaN can arise here, and the select is one vector
        // instruction where `min`'s NaN rules cost several.
        let lower = |a: f32, b: f32| if a < b { a } else { b };
        let mut floor = [f32::INFINITY; LANES];
        for b in 0..x.len() {
            let d = block(b);
            floor = std::array::from_fn(|l| lower(d[l], floor[l]));
        }
        let within = floor.into_iter().fold(f32::INFINITY, lower) + F32_SLACK_MM2;
        let mut best = Found { distance2: f64::INFINITY, point: u32::MAX };
        for b in 0..x.len() {
            let d = block(b);
            if d.iter().all(|&d| d > within) {
                continue;
            }
            for (l, d) in d.into_iter().enumerate() {
                if d <= within {
                    let point = self.point[range.start + b * LANES + l];
                    let here = Found { distance2: self.index.position(point).distance_squared(q), point };
                    if (here.distance2, here.point) < (best.distance2, best.point) {
                        best = here;
                    }
                }
            }
        }
        best
    }

    /// The cube holding `q`, filled on first use.
    fn cell(&mut self, q: DVec3) -> Cell {
        let ijk = (q / CELL_MM).floor().as_ivec3();
        // 21 bits per axis: ±4 km of cubes, far beyond any scan.
        let pack = |c: i32| u64::from(c as u32) & 0x1f_ffff;
        let key = pack(ijk.x) << 42 | pack(ijk.y) << 21 | pack(ijk.z);
        if let Some((k, cell)) = self.last
            && k == key
        {
            return cell;
        }
        let cell = match self.cells.get(&key) {
            Some(&cell) => cell,
            None => self.fill(key, ijk.to_array()),
        };
        self.last = Some((key, cell));
        cell
    }

    fn fill(&mut self, key: u64, ijk: [i32; 3]) -> Cell {
        let centre = (DVec3::from(ijk.map(f64::from)) + 0.5) * CELL_MM;
        let nearest = self.index.nearest(centre, self.hint);
        self.hint = nearest.point;
        let half_diagonal = CELL_MM * 3f64.sqrt() / 2.0;
        // A hair over the bound, so rounding cannot drop a point that sits exactly on it.
        let reach = (nearest.distance2.sqrt() + 2.0 * half_diagonal) * (1.0 + 1e-12) + 1e-9;
        self.index.within(centre, reach, &mut self.found);
        let start = self.point.len() as u32;
        for f in &self.found {
            let r = (self.index.position(f.point) - centre).as_vec3();
            self.x.push(r.x);
            self.y.push(r.y);
            self.z.push(r.z);
            self.point.push(f.point);
        }
        // Pad to whole blocks with points too far to ever be within the slack of the nearest.
        while !self.point.len().is_multiple_of(LANES) {
            self.x.push(FAR_MM);
            self.y.push(FAR_MM);
            self.z.push(FAR_MM);
            self.point.push(u32::MAX);
        }
        let cell = Cell { start, end: self.point.len() as u32, centre };
        self.cells.insert(key, cell);
        cell
    }
}

/// A multiplicative hash for packed cube coordinates (the standard SipHash is several times slower here,
/// and the keys are not chosen by an adversary).
#[derive(Default)]
pub(crate) struct CellHasher(u64);

impl Hasher for CellHasher {
    fn finish(&self) -> u64 {
        self.0
    }

    fn write(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.write_u64(u64::from(b));
        }
    }

    fn write_u64(&mut self, n: u64) {
        // The high bits of the product mix every input bit; they go to the low end, where the table looks.
        self.0 = (self.0 ^ n).wrapping_mul(0x9e37_79b9_7f4a_7c15).rotate_left(29);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A helix of points 1 mm apart, with exact repeats (ties).
    fn helix() -> Vec<DVec3> {
        let mut points: Vec<DVec3> = (0..400)
            .map(|i| {
                let s = i as f64 * 0.05;
                DVec3::new(20.0 * s.cos(), 20.0 * s.sin(), 2.0 * s)
            })
            .collect();
        points.extend([points[40], points[41], points[300]]);
        points
    }

    /// The `i`-th query around `points`, 2 to 30 mm away from one of them.
    fn query(points: &[DVec3], i: usize) -> DVec3 {
        let p = points[(i * 7) % points.len()];
        let s = i as f64 * 0.37;
        let r = 2.0 + 28.0 * ((i % 11) as f64 / 10.0);
        p + r * DVec3::new(s.cos() * (0.7 * s).sin(), s.sin() * (0.7 * s).sin(), (0.7 * s).cos())
    }

    #[test]
    fn cached_answers_equal_the_hierarchy_s_with_ties() {
        let points = helix();
        let index = PointIndex::new(points.clone()).expect("points");
        let mut cache = CellCache::new(&index);
        for i in 0..6000 {
            let q = query(&points, i);
            assert_eq!(cache.nearest(q), index.nearest(q, 0), "{q:?}");
        }
        // Queries on the points themselves: distance 0, and the repeated points tie with their originals.
        for &p in &points {
            assert_eq!(cache.nearest(p), index.nearest(p, 0));
        }
        assert!(cache.cells.len() > 100);
    }

    #[test]
    fn nearest_to_each_answers_every_place_as_the_hierarchy_does() {
        // More places than one chunk holds, so that several caches share them out.
        let points = helix();
        let index = PointIndex::new(points.clone()).expect("points");
        let count = 2 * CHUNK_PLACES + 123;
        let found = index.nearest_to_each(count, |i| query(&points, i));
        assert_eq!(found.len(), count);
        for (i, f) in found.iter().enumerate() {
            assert_eq!(*f, index.nearest(query(&points, i), 0), "place {i}");
        }
    }
}
