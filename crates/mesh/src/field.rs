//! The scalar field marching cubes reads: CT intensities restricted to the lumen and its one-voxel shell.
//!
//! Everything happens in a working box, the lumen's bounding box grown by [`MARGIN`] voxels (clipped to
//! the scan), since the lumen fills only a few per cent of a scan. Inside the box a voxel is *shell* when
//! it lies within one voxel (26-neighbourhood) of the lumen. The field is the CT value on the shell and at
//! least [`TISSUE_CONTRAST_HU`] above iso elsewhere, so air beyond the colon wall (other bowel loops, the
//! air around the body) reads as tissue and only the lumen's inner surface is extracted.

use flyover_volume::{IndexBox, Volume};
use glam::DVec3;
use rayon::prelude::*;

/// Box margin around the lumen, voxels: one for the shell, one more so the box faces are all tissue and the
/// surface closes inside the box.
const MARGIN: usize = 2;

/// How far above iso off-shell voxels read at least, HU: half the ~1000 HU air/soft-tissue contrast, so a
/// crossing forced against air beyond the shell lands mid-edge, as an ordinary air/tissue edge would.
const TISSUE_CONTRAST_HU: f64 = 500.0;

/// Bit set in [`Field::flags`] for shell voxels (the lumen dilated by one voxel).
const SHELL: u8 = 1;
/// Bit set in [`Field::flags`] for shell voxels below iso: the inside of the surface.
pub(crate) const INSIDE: u8 = 2;

/// The first and last `i` of a row's voxels of interest, or `None` when it has none.
pub(crate) type Span = Option<(u32, u32)>;

/// The smallest span covering both.
pub(crate) fn union(a: Span, b: Span) -> Span {
    match (a, b) {
        (Some(a), Some(b)) => Some((a.0.min(b.0), a.1.max(b.1))),
        (a, None) => a,
        (None, b) => b,
    }
}

/// The first and last element of `row` with a bit of `bits` set. Tests blocks at a time: most rows of the
/// box are empty, and a block's OR vectorises where an early-exit search would not.
fn nonzero_span(row: &[u8], bits: u8) -> Span {
    const BLOCK: usize = 32;
    let hit = |block: &[u8]| block.iter().fold(0, |m, &v| m | v) & bits != 0;
    let first = row.chunks(BLOCK).position(hit)?;
    let last = row.chunks(BLOCK).rposition(hit)?;
    let lo = first * BLOCK + row[first * BLOCK..].iter().position(|&v| v & bits != 0)?;
    let hi = last * BLOCK + row[last * BLOCK..].iter().take(BLOCK).rposition(|&v| v & bits != 0)?;
    Some((lo as u32, hi as u32))
}

/// `dst[n] = row[lo + n - 1] | row[lo + n] | row[lo + n + 1]`, neighbours beyond the row left out (the mask
/// is 0/1, so OR is the maximum): three shifted ORs of whole slices, which vectorise.
fn dilate_row(row: &[u8], dst: &mut [u8], lo: usize) {
    let hi = lo + dst.len();
    dst.copy_from_slice(&row[lo..hi]);
    let skip_first = usize::from(lo == 0);
    dst[skip_first..].iter_mut().zip(&row[lo + skip_first - 1..]).for_each(|(d, &r)| *d |= r);
    let right = &row[lo + 1..];
    dst.iter_mut().zip(right).for_each(|(d, &r)| *d |= r);
}

/// Scratch planes for classifying one slice, reused across slices; only spans are ever written, and they
/// are zeroed again after use.
struct Scratch {
    /// The mask OR-ed over the slices `k - 1..=k + 1`.
    across_k: Vec<u8>,
    /// That, dilated along `i`.
    along_i: Vec<u8>,
    spans_k: Vec<Span>,
    spans_i: Vec<Span>,
}

/// The working box, with per-voxel flags and per-row spans of inside voxels.
pub(crate) struct Field<'a> {
    hu: &'a [i16],
    volume_dims: [usize; 3],
    /// Scan index of the box's first voxel.
    pub(crate) origin: [usize; 3],
    /// Box dimensions `(i, j, k)`.
    pub(crate) dims: [usize; 3],
    /// [`SHELL`] and [`INSIDE`] bits per box voxel, `i` fastest.
    pub(crate) flags: Vec<u8>,
    /// Per box row `(j, k)` (index `k * nj + j`): the first and last `i` of an inside voxel, or `None`.
    pub(crate) rows: Vec<Span>,
    iso: f64,
    tissue_floor: f64,
}

impl<'a> Field<'a> {
    /// Builds the box around `lumen_box` and classifies its voxels.
    pub(crate) fn new(scan: &'a Volume<i16>, mask: &Volume<u8>, lumen_box: &IndexBox, iso: f64) -> Self {
        let volume_dims = scan.dims();
        let origin = [0, 1, 2].map(|a| lumen_box.min[a].saturating_sub(MARGIN));
        let end = [0, 1, 2].map(|a| (lumen_box.max[a] + MARGIN + 1).min(volume_dims[a]));
        let dims = [0, 1, 2].map(|a| end[a] - origin[a]);
        let mut field = Field {
            hu: scan.as_slice(),
            volume_dims,
            origin,
            dims,
            flags: Vec::new(),
            rows: Vec::new(),
            iso,
            tissue_floor: iso + TISSUE_CONTRAST_HU,
        };
        field.classify(mask.as_slice());
        field
    }

    /// Offset in the scan of box voxel `(i, j, k)`.
    fn scan_index(&self, [i, j, k]: [usize; 3]) -> usize {
        let [ni, nj, _] = self.volume_dims;
        ((k + self.origin[2]) * nj + (j + self.origin[1])) * ni + i + self.origin[0]
    }

    /// Offset in the box of box voxel `(i, j, k)`.
    pub(crate) fn box_index(&self, [i, j, k]: [usize; 3]) -> usize {
        (k * self.dims[1] + j) * self.dims[0] + i
    }

    /// Sets the flags and row spans, a slice per task, each thread reusing its scratch planes.
    fn classify(&mut self, mask: &[u8]) {
        let [bi, bj, bk] = self.dims;
        let plane = bi * bj;
        let mut mask_spans = vec![None; bj * bk];
        mask_spans.par_chunks_mut(bj).enumerate().for_each(|(k, spans)| {
            for (j, span) in spans.iter_mut().enumerate() {
                *span = nonzero_span(&mask[self.scan_index([0, j, k])..][..bi], 1);
            }
        });
        let mut flags = vec![0u8; plane * bk];
        let mut rows = vec![None; bj * bk];
        let new_scratch = || Scratch {
            across_k: vec![0; plane],
            along_i: vec![0; plane],
            spans_k: vec![None; bj],
            spans_i: vec![None; bj],
        };
        let field = &*self;
        flags
            .par_chunks_mut(plane)
            .zip(rows.par_chunks_mut(bj))
            .enumerate()
            .for_each_init(new_scratch, |scratch, (k, (flags, spans))| {
                field.classify_slice(mask, &mask_spans, k, scratch, flags, spans)
            });
        self.flags = flags;
        self.rows = rows;
    }

    /// Flags and inside spans of slice `k`. The 3×3×3 dilation is separable: OR over `k`, then along `i`,
    /// then along `j`, each pass visiting only the spans the previous one can have set.
    fn classify_slice(
        &self,
        mask: &[u8],
        mask_spans: &[Span],
        k: usize,
        scratch: &mut Scratch,
        flags: &mut [u8],
        spans: &mut [Span],
    ) {
        let [bi, bj, bk] = self.dims;
        let layers = k.saturating_sub(1)..(k + 2).min(bk);
        for j in 0..bj {
            let span = layers.clone().map(|kk| mask_spans[kk * bj + j]).fold(None, union);
            scratch.spans_k[j] = span;
            let Some((lo, hi)) = span else { continue };
            let dst = &mut scratch.across_k[j * bi..][lo as usize..=hi as usize];
            for kk in layers.clone() {
                let src = &mask[self.scan_index([lo as usize, j, kk])..][..dst.len()];
                dst.iter_mut().zip(src).for_each(|(d, &m)| *d |= m);
            }
        }
        for j in 0..bj {
            let Some((lo, hi)) = scratch.spans_k[j] else {
                scratch.spans_i[j] = None;
                continue;
            };
            let (lo, hi) = (lo.saturating_sub(1) as usize, (hi as usize + 1).min(bi - 1));
            scratch.spans_i[j] = Some((lo as u32, hi as u32));
            let row = &scratch.across_k[j * bi..][..bi];
            dilate_row(row, &mut scratch.along_i[j * bi..][lo..=hi], lo);
        }
        // For integer HU, `hu < iso` is `hu < ceil(iso)`; the clamp keeps every i16 on the right side.
        let below = self.iso.ceil().clamp(f64::from(i16::MIN) - 1.0, f64::from(i16::MAX) + 1.0) as i32;
        for (j, span) in spans.iter_mut().enumerate() {
            let sources = j.saturating_sub(1)..(j + 2).min(bj);
            let Some((lo, hi)) = sources.clone().map(|src| scratch.spans_i[src]).fold(None, union) else {
                continue;
            };
            let range = lo as usize..=hi as usize;
            let row = &mut flags[j * bi..][range.clone()];
            // The first source is copied, not OR-ed in: a fresh zeroed page that is read before it is
            // written is first mapped to the shared zero page, and the write then copies it and flushes
            // every core's TLB, which cost more than the whole classification.
            let mut sources = sources.map(|src| &scratch.along_i[src * bi..][range.clone()]);
            row.copy_from_slice(sources.next().expect("a row has itself as a source"));
            for src in sources {
                row.iter_mut().zip(src).for_each(|(f, &s)| *f |= s);
            }
            let hu = &self.hu[self.scan_index([lo as usize, j, k])..][..row.len()];
            for (f, &v) in row.iter_mut().zip(hu) {
                let inside = *f != 0 && i32::from(v) < below;
                *f = (*f * SHELL) | (u8::from(inside) * INSIDE);
            }
            *span = nonzero_span(row, INSIDE).map(|(a, b)| (a + lo, b + lo));
        }
        for j in 0..bj {
            for (buffer, span) in
                [(&mut scratch.across_k, scratch.spans_k[j]), (&mut scratch.along_i, scratch.spans_i[j])]
            {
                if let Some((lo, hi)) = span {
                    buffer[j * bi..][lo as usize..=hi as usize].fill(0);
                }
            }
        }
    }

    /// Number of inside voxels (for the "no surface" error).
    pub(crate) fn inside_count(&self) -> usize {
        self.flags.par_iter().filter(|&&f| f & INSIDE != 0).count()
    }

    /// The field from a voxel's HU and flags.
    fn read(&self, hu: i16, flags: u8) -> f64 {
        let hu = f64::from(hu);
        if flags & SHELL != 0 { hu } else { hu.max(self.tissue_floor) }
    }

    /// The field at a scan voxel given as a box index that may stray one voxel out of the box.
    fn value_at(&self, p: [isize; 3]) -> f64 {
        let q = [0, 1, 2].map(|a| {
            let s = self.origin[a] as isize + p[a];
            s.clamp(0, self.volume_dims[a] as isize - 1) as usize
        });
        let [ni, nj, _] = self.volume_dims;
        let hu = self.hu[(q[2] * nj + q[1]) * ni + q[0]];
        let in_box = (0..3).all(|a| q[a] >= self.origin[a] && q[a] < self.origin[a] + self.dims[a]);
        let flags =
            if in_box { self.flags[self.box_index([0, 1, 2].map(|a| q[a] - self.origin[a]))] } else { 0 };
        self.read(hu, flags)
    }

    /// The field at box voxel `p`.
    pub(crate) fn value(&self, p: [usize; 3]) -> f64 {
        self.read(self.hu[self.scan_index(p)], self.flags[self.box_index(p)])
    }

    /// Index-space gradient of the field at box voxel `p` by central differences (one-sided at the scan
    /// border, zero along an axis one voxel thick).
    pub(crate) fn gradient(&self, p: [usize; 3]) -> DVec3 {
        if (0..3).all(|a| p[a] >= 1 && p[a] + 1 < self.dims[a]) {
            return self.interior_gradient(p);
        }
        let mut g = [0.0; 3];
        for (a, ga) in g.iter_mut().enumerate() {
            let scan = (self.origin[a] + p[a]) as isize;
            let lo = (scan - 1).max(0);
            let hi = (scan + 1).min(self.volume_dims[a] as isize - 1);
            if hi == lo {
                continue;
            }
            let at = |s: isize| {
                let mut q = p.map(|x| x as isize);
                q[a] = s - self.origin[a] as isize;
                self.value_at(q)
            };
            *ga = (at(hi) - at(lo)) / (hi - lo) as f64;
        }
        DVec3::from(g)
    }

    /// The gradient where all six neighbours lie in the box (nearly every vertex): plain offsets.
    fn interior_gradient(&self, p: [usize; 3]) -> DVec3 {
        let (s, b) = (self.scan_index(p), self.box_index(p));
        let [ni, nj, _] = self.volume_dims;
        let [bi, bj, _] = self.dims;
        let steps = [(1, 1), (ni, bi), (ni * nj, bi * bj)];
        let diff = |(ss, bs): (usize, usize)| {
            let up = self.read(self.hu[s + ss], self.flags[b + bs]);
            let down = self.read(self.hu[s - ss], self.flags[b - bs]);
            (up - down) / 2.0
        };
        DVec3::new(diff(steps[0]), diff(steps[1]), diff(steps[2]))
    }

    /// The iso level, HU.
    pub(crate) fn iso(&self) -> f64 {
        self.iso
    }
}
