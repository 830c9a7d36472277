//! Marching cubes over the working box, in parallel slabs of cell layers, with welded vertices.
//!
//! Each grid edge that the surface cuts gets exactly one vertex. Within a slab, vertices are found through
//! edge-index tables for the two voxel planes of the current cell layer (no hashing). A slab owns the
//! vertices on its bottom plane and between its planes; those on its top plane belong to the next slab, so
//! the slab records them as *foreign* references that the merge resolves through the next slab's
//! bottom-plane table. Slabs have a fixed thickness, so vertex and triangle order depend only on the input,
//! never on the number of threads.

use flyover_volume::Geometry;
use glam::DVec3;
use rayon::prelude::*;

use crate::cases::{CASES, EDGE_BASE, corner_offset};
use crate::field::{Field, INSIDE, union};

/// Cell layers per slab: thick enough that the shared planes are a small overhead, thin enough to keep
/// both cores busy on small boxes.
const SLAB_LAYERS: usize = 8;

/// Marks a slab-local vertex reference as an index into the slab's foreign list.
const FOREIGN: u32 = 1 << 31;
/// An edge-table entry with no vertex yet.
const NO_VERTEX: u32 = u32::MAX;

/// Vertices and triangles before they become a [`crate::SurfaceMesh`].
pub(crate) struct RawMesh {
    pub(crate) positions: Vec<[f32; 3]>,
    pub(crate) normals: Vec<[f32; 3]>,
    pub(crate) triangles: Vec<[u32; 3]>,
}

/// More triangles than allowed came out; the stage turns it into its error.
pub(crate) struct Overflow;

/// What one slab produced.
struct Slab {
    positions: Vec<[f32; 3]>,
    normals: Vec<[f32; 3]>,
    /// Slab-local vertex ids, or [`FOREIGN`]-marked indices into `foreign`.
    triangles: Vec<[u32; 3]>,
    /// `(axis, plane index)` of the top-plane edges referenced by `triangles`.
    foreign: Vec<(usize, u32)>,
    /// `(plane index j * ni + i, vertex id)` of the bottom plane's `i`- and `j`-edges, sorted.
    bottom: [Vec<(u32, u32)>; 2],
}

/// Extracts the iso-surface of `field`, with positions in mm through `geometry`.
pub(crate) fn march(
    field: &Field<'_>,
    geometry: &Geometry,
    max_triangles: usize,
) -> Result<RawMesh, Overflow> {
    // A grid one voxel thick along some axis has no cells at all.
    let has_cells = field.dims.iter().all(|&d| d >= 2);
    let layers = if has_cells { field.dims[2] - 1 } else { 0 };
    let slab_count = layers.div_ceil(SLAB_LAYERS);
    let plane = field.dims[0] * field.dims[1];
    // The edge tables are big and mostly empty: reuse them across the slabs of a task, and keep tasks few
    // (a handful per thread) since each makes its own.
    let per_task = slab_count.div_ceil(4 * rayon::current_num_threads()).max(1);
    let slabs = (0..slab_count)
        .into_par_iter()
        .with_min_len(per_task)
        .map_init(
            || EdgeTables::new(plane),
            |tables, s| {
                let k0 = s * SLAB_LAYERS;
                let k1 = (k0 + SLAB_LAYERS).min(layers);
                let slab =
                    SlabMarcher { field, geometry, k0, k1, owns_top: s + 1 == slab_count, max_triangles };
                slab.run(tables)
            },
        )
        .collect::<Result<Vec<Slab>, Overflow>>()?;
    merge(&slabs, max_triangles)
}

/// Concatenates slabs in order, resolving foreign references.
fn merge(slabs: &[Slab], max_triangles: usize) -> Result<RawMesh, Overflow> {
    let triangle_count: usize = slabs.iter().map(|s| s.triangles.len()).sum();
    if triangle_count > max_triangles {
        return Err(Overflow);
    }
    let mut offsets = Vec::with_capacity(slabs.len());
    let mut vertex_count = 0u32;
    for s in slabs {
        offsets.push(vertex_count);
        // Every slab vertex is used by one of its triangles, so vertices <= 3 × triangles < 2^32.
        vertex_count += u32::try_from(s.positions.len()).expect("vertex count bounded by the triangle cap");
    }
    let resolve = |n: usize, id: u32| {
        if id & FOREIGN == 0 {
            return id + offsets[n];
        }
        let (axis, at) = slabs[n].foreign[(id & !FOREIGN) as usize];
        let next = slabs.get(n + 1).expect("only a slab with a successor has foreign vertices");
        let bottom = &next.bottom[axis];
        let found = bottom.binary_search_by_key(&at, |&(a, _)| a);
        bottom[found.expect("the next slab's first layer cuts every edge of its bottom plane")].1
            + offsets[n + 1]
    };
    let vertex_ranges: Vec<usize> = offsets.iter().map(|&o| o as usize).collect();
    let mut triangle_ranges = Vec::with_capacity(slabs.len());
    slabs.iter().fold(0, |at, s| {
        triangle_ranges.push(at);
        at + s.triangles.len()
    });
    let mut mesh = RawMesh {
        positions: vec![[0.0; 3]; vertex_count as usize],
        normals: vec![[0.0; 3]; vertex_count as usize],
        triangles: vec![[0; 3]; triangle_count],
    };
    // Each slab fills its own range of the output, so the result is the same on any number of threads.
    let positions = split_at_starts(&mut mesh.positions, &vertex_ranges);
    let normals = split_at_starts(&mut mesh.normals, &vertex_ranges);
    let triangles = split_at_starts(&mut mesh.triangles, &triangle_ranges);
    slabs.par_iter().zip(positions).zip(normals).zip(triangles).enumerate().for_each(
        |(n, (((slab, positions), normals), triangles))| {
            positions.copy_from_slice(&slab.positions);
            normals.copy_from_slice(&slab.normals);
            for (dst, t) in triangles.iter_mut().zip(&slab.triangles) {
                *dst = t.map(|id| resolve(n, id));
            }
        },
    );
    Ok(mesh)
}

/// Splits `data` into the consecutive pieces that begin at `starts` (ascending, the first 0).
pub(crate) fn split_at_starts<'d, T>(mut data: &'d mut [T], starts: &[usize]) -> Vec<&'d mut [T]> {
    let mut pieces = Vec::with_capacity(starts.len());
    for (n, &start) in starts.iter().enumerate() {
        let end = starts.get(n + 1).map_or(data.len() + start, |&next| next);
        let (piece, rest) = data.split_at_mut(end - start);
        pieces.push(piece);
        data = rest;
    }
    pieces
}

/// Vertex ids by edge position in one plane, for one edge direction. Only touched entries are reset, since
/// a plane is large and the surface crosses few of its edges.
struct EdgeTable {
    ids: Vec<u32>,
    touched: Vec<u32>,
}

impl EdgeTable {
    fn new(plane: usize) -> Self {
        Self { ids: vec![NO_VERTEX; plane], touched: Vec::new() }
    }

    fn get(&self, at: u32) -> u32 {
        self.ids[at as usize]
    }

    /// Records `id` for an edge that has none yet.
    fn set(&mut self, at: u32, id: u32) {
        self.ids[at as usize] = id;
        self.touched.push(at);
    }

    fn clear(&mut self) {
        for &at in &self.touched {
            self.ids[at as usize] = NO_VERTEX;
        }
        self.touched.clear();
    }

    /// The recorded `(position, id)` pairs, sorted by position.
    fn entries(&self) -> Vec<(u32, u32)> {
        let mut e: Vec<(u32, u32)> = self.touched.iter().map(|&at| (at, self.get(at))).collect();
        e.sort_unstable();
        e
    }
}

/// The edge tables of the current cell layer: `planes[lower, upper][i-edges, j-edges]` and the `k`-edges
/// between the two planes.
struct EdgeTables {
    planes: [[EdgeTable; 2]; 2],
    k_edges: EdgeTable,
}

impl EdgeTables {
    fn new(plane: usize) -> Self {
        let t = || EdgeTable::new(plane);
        Self { planes: [[t(), t()], [t(), t()]], k_edges: t() }
    }

    fn clear(&mut self) {
        self.planes.iter_mut().flatten().chain([&mut self.k_edges]).for_each(EdgeTable::clear);
    }

    /// The table holding edge `e` of a cell.
    fn table(&mut self, e: usize) -> &mut EdgeTable {
        let [_, _, dk] = corner_offset(EDGE_BASE[e]);
        match e / 4 {
            2 => &mut self.k_edges,
            axis => &mut self.planes[dk][axis],
        }
    }
}

/// Inside bits of a cell's four corner rows at one `i`, spread to the cell-corner bits they take when
/// they are the cell's low-`i` corners: row bit `b = dj + 2 dk` becomes corner bit `2 b`.
const SPREAD: [u8; 16] = {
    let mut t = [0u8; 16];
    let mut m = 0;
    while m < 16 {
        let mut b = 0;
        while b < 4 {
            t[m] |= ((m >> b & 1) << (2 * b)) as u8;
            b += 1;
        }
        m += 1;
    }
    t
};

/// Cells skipped at once across a gap between two crossings of a row, or across the air inside the lumen.
const SKIP: usize = 16;

/// Whether any voxel of the block is inside; an OR over the block vectorises.
fn any_inside(block: &[u8]) -> bool {
    block.iter().fold(0, |m, &f| m | f) & INSIDE != 0
}

/// Whether every voxel of the block is inside; an AND over the block vectorises.
fn all_inside(block: &[u8]) -> bool {
    block.iter().fold(INSIDE, |m, &f| m & f) & INSIDE != 0
}

/// A cell-corner column (one bit per corner row) with all four rows inside.
const ALL_ROWS: usize = 0b1111;

/// One slab's sweep through its cell layers `k0..k1`.
struct SlabMarcher<'f, 'a> {
    field: &'f Field<'a>,
    geometry: &'f Geometry,
    k0: usize,
    k1: usize,
    owns_top: bool,
    max_triangles: usize,
}

impl SlabMarcher<'_, '_> {
    fn run(&self, tables: &mut EdgeTables) -> Result<Slab, Overflow> {
        tables.clear();
        let mut out = Slab {
            positions: Vec::new(),
            normals: Vec::new(),
            triangles: Vec::new(),
            foreign: Vec::new(),
            bottom: [Vec::new(), Vec::new()],
        };
        for k in self.k0..self.k1 {
            self.layer(k, tables, &mut out)?;
            if k == self.k0 {
                out.bottom = [tables.planes[0][0].entries(), tables.planes[0][1].entries()];
            }
            // The upper plane becomes the next layer's lower plane.
            tables.planes.swap(0, 1);
            tables.planes[1].iter_mut().chain([&mut tables.k_edges]).for_each(EdgeTable::clear);
        }
        Ok(out)
    }

    /// All cells of layer `k` that can hold surface: those within the spans of inside voxels of the four
    /// rows at their corners, widened by one cell.
    fn layer(&self, k: usize, tables: &mut EdgeTables, out: &mut Slab) -> Result<(), Overflow> {
        let [bi, bj, _] = self.field.dims;
        for j in 0..bj.saturating_sub(1) {
            let corner_rows = [(j, k), (j + 1, k), (j, k + 1), (j + 1, k + 1)];
            let Some((lo, hi)) =
                corner_rows.iter().map(|&(jj, kk)| self.field.rows[kk * bj + jj]).fold(None, union)
            else {
                continue;
            };
            let rows =
                corner_rows.map(|(jj, kk)| &self.field.flags[self.field.box_index([0, jj, kk])..][..bi]);
            let column = |i: usize| {
                rows.iter().enumerate().fold(0, |c, (b, r)| c | usize::from(r[i] & INSIDE != 0) << b)
            };
            let first = (lo as usize).saturating_sub(1);
            let last = (hi as usize).min(bi - 2);
            let mut low = column(first);
            let mut i = first;
            while i <= last {
                // Columns i..=i + SKIP all outside, or all inside (the lumen's air): no surface in these SKIP
                // cells, and column i + SKIP is as column i was.
                let uniform =
                    |block_is: fn(&[u8]) -> bool| rows.iter().all(|r| block_is(&r[i + 1..][..SKIP]));
                let fits = i + 1 + SKIP <= bi;
                if fits
                    && ((low == 0 && uniform(|b| !any_inside(b))) || (low == ALL_ROWS && uniform(all_inside)))
                {
                    i += SKIP;
                    continue;
                }
                let high = column(i + 1);
                let case = SPREAD[low] | SPREAD[high] << 1;
                if case != 0 && case != 255 {
                    self.cell([i, j, k], case, tables, out)?;
                }
                low = high;
                i += 1;
            }
        }
        Ok(())
    }

    fn cell(
        &self,
        at: [usize; 3],
        case: u8,
        tables: &mut EdgeTables,
        out: &mut Slab,
    ) -> Result<(), Overflow> {
        // A cut edge serves up to four of the case's triangles: look it up (or make it) once per cell.
        let mut ids = [NO_VERTEX; 12];
        for tri in CASES.triangles(case) {
            let tri = tri.map(|e| {
                let e = usize::from(e);
                if ids[e] == NO_VERTEX {
                    ids[e] = self.vertex(at, e, tables, out);
                }
                ids[e]
            });
            out.triangles.push(tri);
        }
        if out.triangles.len() > self.max_triangles { Err(Overflow) } else { Ok(()) }
    }

    /// The id of the vertex on edge `e` of cell `at`, creating it on first use.
    fn vertex(&self, [i, j, k]: [usize; 3], e: usize, tables: &mut EdgeTables, out: &mut Slab) -> u32 {
        let axis = e / 4;
        let [di, dj, dk] = corner_offset(EDGE_BASE[e]);
        // A plane position fits u32 for any plane under 2^32 voxels (8 GiB of HU per slice).
        let at = ((j + dj) * self.field.dims[0] + i + di) as u32;
        let table = tables.table(e);
        let known = table.get(at);
        if known != NO_VERTEX {
            return known;
        }
        let id = if dk == 1 && axis != 2 && k + 1 == self.k1 && !self.owns_top {
            out.foreign.push((axis, at));
            FOREIGN | (out.foreign.len() - 1) as u32
        } else {
            let (position, normal) = self.crossing([i + di, j + dj, k + dk], axis);
            out.positions.push(position);
            out.normals.push(normal);
            (out.positions.len() - 1) as u32
        };
        table.set(at, id);
        id
    }

    /// Where the surface cuts the edge from box voxel `base` along `axis`, mm, and the unit normal there,
    /// pointing into the lumen.
    fn crossing(&self, base: [usize; 3], axis: usize) -> ([f32; 3], [f32; 3]) {
        let mut tip = base;
        tip[axis] += 1;
        let (inner, outer) = if self.field.flags[self.field.box_index(base)] & INSIDE != 0 {
            (base, tip)
        } else {
            (tip, base)
        };
        let (f_in, f_out) = (self.field.value(inner), self.field.value(outer));
        // f_in < iso <= f_out by the inside rule, so t lies in (0, 1].
        let t = (self.field.iso() - f_in) / (f_out - f_in);
        let index = |p: [usize; 3]| {
            DVec3::from(p.map(|x| x as f64)) + DVec3::from(self.field.origin.map(|x| x as f64))
        };
        let (p_in, p_out) = (index(inner), index(outer));
        let position = self.geometry.index_to_physical(p_in.lerp(p_out, t));
        let g = self.field.gradient(inner).lerp(self.field.gradient(outer), t);
        // ∇ₚf = D · (∇ᵢf ⊘ spacing) for p = origin + D · (spacing ⊙ i).
        let downhill = -(self.geometry.direction() * (g / self.geometry.spacing()));
        let normal = downhill.try_normalize().unwrap_or_else(|| {
            // A flat field gives no gradient; the edge itself points from tissue to air.
            let towards_air = self.geometry.index_to_physical(p_in) - self.geometry.index_to_physical(p_out);
            towards_air.normalize()
        });
        (position.as_vec3().to_array(), normal.as_vec3().to_array())
    }
}
