//! Surface samples: deterministic stratified points on every triangle, each standing for an equal share of
//! its triangle's area.

use flyover_mesh::SurfaceMesh;
use glam::DVec3;
use rayon::prelude::*;

use crate::CoverageError;

/// The most subdivisions of one triangle side: caps one (huge) triangle at about a million samples.
const MAX_SUBDIVISION: u64 = 1024;

/// The most samples of one surface (sample ids are `u32`).
pub(crate) const MAX_SAMPLES: u64 = u32::MAX as u64;

/// Sample points of every triangle of a mesh, stored triangle by triangle.
///
/// Triangle `t` with area `A` is cut into `n²` congruent sub-triangles (each side into `n` equal parts,
/// `n = ⌈√(A / a)⌉` for the target sample area `a`), and its samples are their centroids: stratified, the
/// same every run, and each worth `A / n²`. A zero-area triangle gets one sample worth nothing.
#[derive(Clone, Debug)]
pub(crate) struct Samples {
    positions: Vec<DVec3>,
    /// Samples of triangle `t` are `first[t] .. first[t + 1]`.
    first: Vec<u32>,
    /// The side subdivision `n` of each triangle.
    subdivision: Vec<u32>,
}

impl Samples {
    /// Samples `mesh`, whose triangles' areas are `areas`, at about one sample per `sample_area_mm2`
    /// (validated > 0 by the caller). In parallel, into the order a serial pass gives: triangle by
    /// triangle.
    pub(crate) fn new(
        mesh: &SurfaceMesh,
        areas: &[f64],
        sample_area_mm2: f64,
    ) -> Result<Self, CoverageError> {
        let subdivision: Vec<u32> = areas
            .par_iter()
            .map(|&a| ((a / sample_area_mm2).sqrt().ceil() as u64).clamp(1, MAX_SUBDIVISION) as u32)
            .collect();
        let total: u64 = subdivision.iter().map(|&n| u64::from(n) * u64::from(n)).sum();
        if total > MAX_SAMPLES {
            return Err(CoverageError::TooManySamples {
                triangles: mesh.triangle_count(),
                area_mm2: areas.iter().sum(),
                samples: total,
                limit: MAX_SAMPLES,
            });
        }
        let mut first = Vec::with_capacity(subdivision.len() + 1);
        let mut count = 0;
        for &n in &subdivision {
            first.push(count);
            count += n * n;
        }
        first.push(count);
        let positions = subdivision
            .par_iter()
            .enumerate()
            .flat_map_iter(|(t, &n)| {
                let [a, b, c] = mesh.corners(t);
                stratified(n).map(move |[u, v]| a + (b - a) * u + (c - a) * v)
            })
            .collect();
        Ok(Self { positions, first, subdivision })
    }

    /// Number of samples.
    pub(crate) fn len(&self) -> usize {
        self.positions.len()
    }

    /// Position of sample `s`, mm.
    pub(crate) fn position(&self, s: u32) -> DVec3 {
        self.positions[s as usize]
    }

    /// All positions, sample id order.
    pub(crate) fn positions(&self) -> &[DVec3] {
        &self.positions
    }

    /// The sample ids of triangle `t`.
    pub(crate) fn of_triangle(&self, t: usize) -> std::ops::Range<u32> {
        self.first[t]..self.first[t + 1]
    }

    /// The triangle sample `s` lies on.
    pub(crate) fn triangle_of(&self, s: u32) -> usize {
        // `first` is non-decreasing and starts at 0, so the last start at or below `s` is its triangle's.
        self.first.partition_point(|&f| f <= s) - 1
    }

    /// How many samples triangle `t` has (`n²`).
    pub(crate) fn count(&self, t: usize) -> u32 {
        self.subdivision[t] * self.subdivision[t]
    }
}

/// Area of triangle `t`, mm².
pub(crate) fn triangle_area(mesh: &SurfaceMesh, t: usize) -> f64 {
    0.5 * mesh.face_area_vector(t).length()
}

/// Barycentric coordinates `(u, v)` (weights of the second and third corner) of the centroids of the `n²`
/// sub-triangles: `n(n+1)/2` upright ones, then `n(n−1)/2` inverted ones.
fn stratified(n: u32) -> impl Iterator<Item = [f64; 2]> {
    let step = 1.0 / f64::from(n);
    let upright = (0..n).flat_map(move |i| (0..n - i).map(move |j| (i, j, 1.0 / 3.0)));
    let inverted = (0..n).flat_map(move |i| (0..(n - i).saturating_sub(1)).map(move |j| (i, j, 2.0 / 3.0)));
    upright
        .chain(inverted)
        .map(move |(i, j, offset)| [(f64::from(i) + offset) * step, (f64::from(j) + offset) * step])
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn stratified_points_fill_the_triangle_evenly() {
        for n in [1, 2, 3, 7] {
            let points: Vec<[f64; 2]> = stratified(n).collect();
            assert_eq!(points.len() as u32, n * n);
            assert!(points.iter().all(|&[u, v]| u > 0.0 && v > 0.0 && u + v < 1.0));
            // The centroids of a congruent subdivision average to the triangle's centroid.
            let mean = points.iter().fold([0.0, 0.0], |m, p| [m[0] + p[0], m[1] + p[1]]);
            let mean = mean.map(|c| c / f64::from(n * n));
            assert!((mean[0] - 1.0 / 3.0).abs() < 1e-12 && (mean[1] - 1.0 / 3.0).abs() < 1e-12, "{n}");
        }
    }

    #[test]
    fn density_follows_area() {
        // A right triangle of area 2 and one of area 0.02.
        let positions =
            vec![[0.0, 0.0, 0.0], [2.0, 0.0, 0.0], [0.0, 2.0, 0.0], [0.2, 0.0, 0.0], [0.0, 0.2, 0.0]];
        let normals = vec![[0.0, 0.0, 1.0]; 5];
        let mesh = SurfaceMesh::new(positions, normals, vec![[0, 1, 2], [0, 3, 4]]).unwrap();
        let areas: Vec<f64> = (0..2).map(|t| triangle_area(&mesh, t)).collect();
        let samples = Samples::new(&mesh, &areas, 0.1).unwrap();
        // ⌈√20⌉ = 5 → 25 samples; the small one gets 1.
        assert_eq!((samples.count(0), samples.count(1), samples.len()), (25, 1, 26));
        assert_eq!(samples.of_triangle(1), 25..26);
        assert_eq!((samples.triangle_of(0), samples.triangle_of(24), samples.triangle_of(25)), (0, 0, 1));
        let p = samples.position(25);
        assert!((p - DVec3::new(0.2 / 3.0, 0.2 / 3.0, 0.0)).length() < 1e-7, "{p}");
    }
}
