//! `Surface`: the whole lumen surface prepared once for every navigation — its samples, their grid, its
//! index as a pass of its own (every fly-through's), each triangle's area and arc position along the
//! centerline.

use flyover_centerline::{Centerline, PointIndex};
use flyover_mesh::SurfaceMesh;
use glam::DVec3;
use rayon::prelude::*;

use crate::grid::PointGrid;
use crate::pass::PassIndex;
use crate::samples::{Samples, triangle_area};
use crate::{CoverageError, CoverageParams};

/// Cell side of the sample grid, mm: about a fold's spacing, so a view's reach spans tens of cells.
const SAMPLE_CELL_MM: f64 = 8.0;

/// The whole surface of one colon, sampled and indexed for measuring coverage. Built once from the mesh,
/// the centerline and the parameters, then shared by every navigation measured on it.
#[derive(Debug)]
pub struct Surface<'m> {
    mesh: &'m SurfaceMesh,
    params: CoverageParams,
    samples: Samples,
    grid: PointGrid,
    /// The whole surface as a pass: every fly-through's, made once for all of them.
    whole_index: PassIndex,
    areas: Vec<f64>,
    total_area_mm2: f64,
    arcs: ArcLocator,
    triangle_arc_mm: Vec<f64>,
}

impl<'m> Surface<'m> {
    /// Samples `mesh` (the whole surface, as every view's triangles are mapped to it) and finds each
    /// triangle's arc position along `centerline` (that of the centerline point
    /// nearest to its centroid).
    pub fn new(
        mesh: &'m SurfaceMesh,
        centerline: &Centerline,
        params: &CoverageParams,
    ) -> Result<Self, CoverageError> {
        Self::prepare(mesh, centerline, None, params)
    }

    /// [`Surface::new`] with each triangle's centerline point given: triangle `t`'s arc position is
    /// that of point `points[t]` of `centerline`, such as the rings' (`flyover_rings::Rings::points`:
    /// the point nearest to its centroid or, where their guard rerouted it, the nearest point of the
    /// passage it sees), which spares finding the nearest points again (0.09 CPU-s on the clinical
    /// phantom). Fails unless there is one point per triangle, each a point of `centerline`.
    pub fn with_triangle_points(
        mesh: &'m SurfaceMesh,
        centerline: &Centerline,
        points: &[u32],
        params: &CoverageParams,
    ) -> Result<Self, CoverageError> {
        Self::prepare(mesh, centerline, Some(points), params)
    }

    fn prepare(
        mesh: &'m SurfaceMesh,
        centerline: &Centerline,
        points: Option<&[u32]>,
        params: &CoverageParams,
    ) -> Result<Self, CoverageError> {
        params.validate()?;
        // Phase after phase, each on every core: the sampling and its grid, once serial beside the
        // nearest points, left a core idle when those are given.
        let arcs = ArcLocator::new(centerline)?;
        let triangle_arc_mm = match points {
            Some(points) => arcs.of_points(mesh, points)?,
            None => arcs.of_triangles(mesh),
        };
        let areas: Vec<f64> =
            (0..mesh.triangle_count()).into_par_iter().map(|t| triangle_area(mesh, t)).collect();
        let samples = Samples::new(mesh, &areas, params.sample_area_mm2)?;
        let grid = PointGrid::new(samples.positions(), SAMPLE_CELL_MM);
        let whole_index = PassIndex::whole(mesh, &samples, &grid);
        let total_area_mm2 = areas.iter().sum();
        Ok(Self {
            mesh,
            params: *params,
            samples,
            grid,
            whole_index,
            areas,
            total_area_mm2,
            arcs,
            triangle_arc_mm,
        })
    }

    /// The whole surface's mesh.
    pub fn mesh(&self) -> &'m SurfaceMesh {
        self.mesh
    }

    /// The parameters it was prepared with.
    pub fn params(&self) -> &CoverageParams {
        &self.params
    }

    /// Number of surface samples.
    pub fn sample_count(&self) -> usize {
        self.samples.len()
    }

    /// Total area of the surface, mm².
    pub fn area_mm2(&self) -> f64 {
        self.total_area_mm2
    }

    /// Area of triangle `t`, mm².
    pub fn triangle_area_mm2(&self, t: usize) -> f64 {
        self.areas[t]
    }

    /// Arc position of triangle `t` along the centerline, mm.
    pub fn triangle_arc_mm(&self, t: usize) -> f64 {
        self.triangle_arc_mm[t]
    }

    /// First and last arc position of the centerline, mm.
    pub fn arc_range_mm(&self) -> (f64, f64) {
        self.arcs.range
    }

    /// Arc position of the centerline point nearest to `p`, mm.
    pub fn arc_of(&self, p: DVec3) -> f64 {
        self.arcs.arc_mm(p)
    }

    pub(crate) fn samples(&self) -> &Samples {
        &self.samples
    }

    pub(crate) fn grid(&self) -> &PointGrid {
        &self.grid
    }

    /// The whole surface as a pass of its own.
    pub(crate) fn whole_index(&self) -> &PassIndex {
        &self.whole_index
    }

    /// Triangles sharing an edge with triangle `t` (the mesh's own adjacency).
    pub(crate) fn neighbours(&self, t: usize) -> impl Iterator<Item = u32> + '_ {
        self.mesh.adjacency().neighbours(t)
    }
}

/// Centroid of triangle `t`, mm.
pub(crate) fn centroid(mesh: &SurfaceMesh, t: usize) -> DVec3 {
    let [a, b, c] = mesh.corners(t);
    (a + b + c) / 3.0
}

/// Arc positions, those of the nearest centerline points.
#[derive(Debug)]
struct ArcLocator {
    arcs: Vec<f64>,
    index: PointIndex,
    range: (f64, f64),
}

impl ArcLocator {
    fn new(centerline: &Centerline) -> Result<Self, CoverageError> {
        let index = PointIndex::of(centerline)
            .ok_or(CoverageError::CenterlineTooLong { points: centerline.len() })?;
        let arcs: Vec<f64> = centerline.points().iter().map(|p| p.arc_mm).collect();
        // A centerline has at least two points with increasing arcs.
        let range = (arcs[0], arcs[arcs.len() - 1]);
        Ok(Self { arcs, index, range })
    }

    fn arc_mm(&self, p: DVec3) -> f64 {
        self.arcs[self.index.nearest(p, 0).point as usize]
    }

    /// The arc position of every triangle's centroid.
    fn of_triangles(&self, mesh: &SurfaceMesh) -> Vec<f64> {
        let nearest = self.index.nearest_to_each(mesh.triangle_count(), |t| centroid(mesh, t));
        nearest.iter().map(|found| self.arcs[found.point as usize]).collect()
    }

    /// The arc positions of the centerline points `points`, one per triangle of `mesh`.
    fn of_points(&self, mesh: &SurfaceMesh, points: &[u32]) -> Result<Vec<f64>, CoverageError> {
        if points.len() != mesh.triangle_count() {
            return Err(CoverageError::TrianglePointsLength {
                given: points.len(),
                triangles: mesh.triangle_count(),
            });
        }
        points
            .iter()
            .enumerate()
            .map(|(triangle, &point)| {
                self.arcs.get(point as usize).copied().ok_or(CoverageError::TrianglePointOutOfRange {
                    triangle,
                    point,
                    points: self.arcs.len(),
                })
            })
            .collect()
    }
}
