//! A packet of primary rays: one tile of up to `TILE × TILE` pixels of a view, in four `BLOCK × BLOCK`
//! blocks. The rays share the camera centre, so a BVH node is culled for all of them at once when it lies
//! outside the pyramid (frustum) spanned by the tile's corner rays or beyond the farthest hit found so far;
//! a triangle is tested only against the blocks whose own frusta it reaches; and each triangle's
//! origin-dependent setup is paid once per packet instead of once per ray.

use glam::DVec3;
use obvhs::cwbvh::node::CwBvhNode;

use crate::kernel::{CULL_SLACK, KernelTriangle, Planes, closer};
use crate::scene::{CLOSED, NO_SLOT, WIDTH, child_boxes};
use crate::view::PixelRays;

/// Side of a tile, pixels.
pub(crate) const TILE: u32 = 8;
/// Side of a block, pixels: a tile holds 2 × 2 blocks.
const BLOCK: u32 = TILE / 2;
/// Rays in a block.
const BLOCK_LANES: usize = (BLOCK * BLOCK) as usize;

/// Inward unit normals of the four side planes of a frustum through the origin.
type Frustum = [[f32; 3]; 4];

/// Per lane of each block.
type Lanes<T> = [[T; BLOCK_LANES]; 4];

// The four blocks' frusta, four planes each, are tested as one set.
const _: () = assert!(crate::kernel::PLANES == 4 * 4);

/// The rays of one tile, structure-of-arrays in fixed-size blocks so that the per-ray loops compile to
/// SIMD across rays, with their closest hits so far. Lane `4 j + i` of block `b` is pixel `(i, j)` of
/// that block (blocks row-major in the tile).
pub(crate) struct Packet {
    origin: [f32; 3],
    dx: Lanes<f32>,
    dy: Lanes<f32>,
    dz: Lanes<f32>,
    tmax: Lanes<f32>,
    slot: Lanes<u32>,
    /// The pixel of each lane, `None` for lanes of a partial tile that repeat another ray.
    pixels: Lanes<Option<(u32, u32)>>,
    /// The frustum of the tile, for nodes.
    tile: Frustum,
    /// The four planes of each block's frustum, block after block (zero for a block outside a partial
    /// tile).
    block_planes: Planes,
    /// Whether each block has rays to trace: it lies inside the tile, and some of its rays are asked for.
    live: [bool; 4],
}

impl Packet {
    /// The rays of the tile `[x0, x0 + width) × [y0, y0 + height)` (each side 1..=TILE). Lanes of pixels
    /// outside a partial tile repeat a ray of their block (or of the tile), so every lane is a valid ray.
    pub(crate) fn new(rays: &PixelRays, x0: u32, y0: u32, width: u32, height: u32) -> Self {
        let mut pixels = [[None; BLOCK_LANES]; 4];
        let (mut block_planes, mut live) = (Planes::default(), [false; 4]);
        let (mut a, mut b) = ([[0.0; BLOCK_LANES]; 4], [[0.0; BLOCK_LANES]; 4]);
        for block in 0..4 {
            let (bx, by) = (x0 + BLOCK * (block as u32 % 2), y0 + BLOCK * (block as u32 / 2));
            let (bw, bh) =
                ((x0 + width).saturating_sub(bx).min(BLOCK), (y0 + height).saturating_sub(by).min(BLOCK));
            // An empty block's lanes repeat the tile's first ray; it is not live, so it is skipped.
            let (fx, fy) = if bw > 0 && bh > 0 { (bx, by) } else { (x0, y0) };
            for lane in 0..BLOCK_LANES {
                let (i, j) = (lane as u32 % BLOCK, lane as u32 / BLOCK);
                let inside = i < bw && j < bh;
                let (x, y) = if inside { (bx + i, by + j) } else { (fx, fy) };
                (a[block][lane], b[block][lane]) = (rays.column(x), rays.row(y));
                pixels[block][lane] = inside.then_some((x, y));
            }
            if bw > 0 && bh > 0 {
                for (i, n) in frustum(rays, bx, by, bw, bh).into_iter().enumerate() {
                    let l = 4 * block + i;
                    [block_planes.x[l], block_planes.y[l], block_planes.z[l]] = n;
                }
                live[block] = true;
            }
        }
        let mut p = Self {
            origin: rays.origin().as_vec3().to_array(),
            dx: [[0.0; BLOCK_LANES]; 4],
            dy: [[0.0; BLOCK_LANES]; 4],
            dz: [[0.0; BLOCK_LANES]; 4],
            tmax: [[f32::INFINITY; BLOCK_LANES]; 4],
            slot: [[NO_SLOT; BLOCK_LANES]; 4],
            pixels,
            tile: frustum(rays, x0, y0, width, height),
            block_planes,
            live,
        };
        for (block, lane) in all_lanes() {
            let [x, y, z] = rays.direction_at(a[block][lane], b[block][lane]);
            (p.dx[block][lane], p.dy[block][lane], p.dz[block][lane]) = (x as f32, y as f32, z as f32);
        }
        p
    }

    /// Stops every ray where it crosses the plane `far_mm` (≥ 0) in front of the origin along the unit
    /// `look`: a ray then only records hits up to there. The stops are taken a relative [`CULL_SLACK`]
    /// long, so rounding never loses a hit on the plane. Pixel rays all point forwards (`d · look > 0`).
    pub(crate) fn stop_at_plane(&mut self, look: DVec3, far_mm: f64) {
        let look = look.as_vec3().to_array();
        for (b, l) in all_lanes() {
            let along = self.dx[b][l] * look[0] + self.dy[b][l] * look[1] + self.dz[b][l] * look[2];
            self.tmax[b][l] = far_mm as f32 / along * (1.0 + CULL_SLACK);
        }
    }

    /// Limits the ray of each pixel `(x, y)` to `limit(x, y)` mm along it: it then records only hits up
    /// to there, and none at all for a limit of 0 (a pixel not asked about). A block whose rays are all
    /// limited to 0 is skipped.
    pub(crate) fn limit_rays(&mut self, limit: impl Fn(u32, u32) -> f32) {
        for (b, l) in all_lanes() {
            self.tmax[b][l] = self.pixels[b][l].map_or(0.0, |(x, y)| limit(x, y));
        }
        for (live, tmax) in self.live.iter_mut().zip(&self.tmax) {
            *live &= tmax.iter().any(|&t| t > 0.0);
        }
    }

    /// Squared distance beyond which nothing can improve any ray: the farthest hit so far, widened by
    /// the slack; infinite while some ray has no hit.
    pub(crate) fn far2(&self) -> f32 {
        // Lane-wise over the blocks first, so that it compiles to SIMD (no lane is NaN).
        let mut lanes = [0.0f32; BLOCK_LANES];
        for block in &self.tmax {
            for (m, &t) in lanes.iter_mut().zip(block) {
                *m = if t > *m { t } else { *m };
            }
        }
        let far = lanes.iter().fold(0.0f32, |m, &t| if t > m { t } else { m }) * (1.0 + CULL_SLACK);
        far * far
    }

    /// For each child of `node`: the squared distance from the origin to its box if some ray of the packet
    /// may hit inside it nearer than `sqrt(far2)`; [`CLOSED`] when the box is beyond that, outside the tile's
    /// frustum, or the child does not exist. All eight children at once, in SIMD lanes.
    #[inline(always)]
    pub(crate) fn reach2(&self, node: &CwBvhNode, far2: f32) -> [f32; WIDTH] {
        let (lo, hi, present) = child_boxes(node, self.origin);
        let mut d2 = [0.0f32; WIDTH];
        for axis in 0..3 {
            for c in 0..WIDTH {
                let gap = lo[axis][c].max(-hi[axis][c]).max(0.0);
                d2[c] += gap * gap;
            }
        }
        let mut inside = present;
        for c in 0..WIDTH {
            inside[c] &= d2[c] <= far2;
        }
        for n in &self.tile {
            // Per child, the box corner farthest along the normal: if even it is outside, the whole box is.
            let corner = [0, 1, 2].map(|axis| if n[axis] >= 0.0 { hi[axis] } else { lo[axis] });
            for c in 0..WIDTH {
                let along = n[0] * corner[0][c] + n[1] * corner[1][c] + n[2] * corner[2][c];
                let extent = corner[0][c].abs() + corner[1][c].abs() + corner[2][c].abs();
                inside[c] &= along >= -CULL_SLACK * extent;
            }
        }
        std::array::from_fn(|c| if inside[c] { d2[c] } else { CLOSED })
    }

    /// Tests the rays against `triangle` (in BVH slot `slot`); true if some ray's hit got closer.
    #[inline(always)]
    pub(crate) fn intersect(&mut self, triangle: &KernelTriangle, slot: u32) -> bool {
        // A leaf's box may overlap the frustum while some of its triangles miss a block's frustum.
        let outside = triangle.outside_each(self.origin, &self.block_planes);
        let seen = triangle.seen_from(self.origin);
        let mut improved = false;
        for block in 0..4 {
            if !self.live[block] || outside[4 * block..4 * block + 4].iter().any(|&o| o) {
                continue;
            }
            let (dx, dy, dz) = (&self.dx[block], &self.dy[block], &self.dz[block]);
            let (tmax, slots) = (&mut self.tmax[block], &mut self.slot[block]);
            // Branch-free over a fixed number of lanes: one SIMD pass per few rays.
            for lane in 0..BLOCK_LANES {
                let t = seen.distance([dx[lane], dy[lane], dz[lane]]);
                let better = closer(t, slot, tmax[lane], slots[lane]);
                tmax[lane] = if better { t } else { tmax[lane] };
                slots[lane] = if better { slot } else { slots[lane] };
                improved |= better;
            }
        }
        improved
    }

    /// The tile's pixels with what their rays hit: `(x, y, slot, t, direction)`, `slot` [`NO_SLOT`] for a
    /// miss.
    pub(crate) fn results(&self) -> impl Iterator<Item = (u32, u32, u32, f32, [f32; 3])> + '_ {
        all_lanes().filter_map(move |(b, l)| {
            let (x, y) = self.pixels[b][l]?;
            Some((x, y, self.slot[b][l], self.tmax[b][l], [self.dx[b][l], self.dy[b][l], self.dz[b][l]]))
        })
    }
}

/// Every `(block, lane)` of a packet.
fn all_lanes() -> impl Iterator<Item = (usize, usize)> {
    (0..4).flat_map(|block| (0..BLOCK_LANES).map(move |lane| (block, lane)))
}

/// Inward unit normals of the planes through the camera centre and each pair of adjacent corner rays of
/// the pixels `[x0, x0 + width) × [y0, y0 + height)`. Pixel rays are linear in the image plane, so every
/// ray of the rectangle lies inside. In a rectangle one pixel wide (or high) two corner rays coincide: that
/// plane's normal is zero and culls nothing, and the two others both contain the rays, which the culling
/// slack keeps inside despite rounding.
fn frustum(rays: &PixelRays, x0: u32, y0: u32, width: u32, height: u32) -> Frustum {
    let (x1, y1) = (x0 + width - 1, y0 + height - 1);
    let corners = [(x0, y0), (x1, y0), (x1, y1), (x0, y1)].map(|(x, y)| rays.direction(x, y));
    let centre = corners.iter().sum::<DVec3>();
    std::array::from_fn(|i| {
        let n = corners[i].cross(corners[(i + 1) % 4]).normalize_or_zero();
        (if n.dot(centre) < 0.0 { -n } else { n }).as_vec3().to_array()
    })
}
