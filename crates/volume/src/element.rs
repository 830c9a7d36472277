//! Stored voxel element types shared by the NIfTI, NRRD and MetaImage readers, and the one decoder that
//! turns their raw bytes (either byte order, optionally rescaled) into [`Voxel`]s.

use std::io::{self, Write};

use crate::Voxel;

/// Data are converted this many bytes at a time: large enough to amortise calls, small enough to stay in
/// cache, and a multiple of every element size so a chunk never splits a voxel.
pub(crate) const CHUNK_BYTES: usize = 1 << 20;

/// A scalar type a file can store its voxels as.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum ElementType {
    U8,
    I8,
    I16,
    U16,
    I32,
    U32,
    /// 64-bit integers convert to `f64` exactly only up to 2⁵³; CT values are far below.
    I64,
    U64,
    F32,
    F64,
}

impl ElementType {
    /// Every type, for look-ups by code or name.
    pub(crate) const ALL: [ElementType; 10] = {
        use ElementType::*;
        [U8, I8, I16, U16, I32, U32, I64, U64, F32, F64]
    };

    /// Bytes per element.
    pub(crate) fn bytes(self) -> usize {
        match self {
            ElementType::U8 | ElementType::I8 => 1,
            ElementType::I16 | ElementType::U16 => 2,
            ElementType::I32 | ElementType::U32 | ElementType::F32 => 4,
            ElementType::I64 | ElementType::U64 | ElementType::F64 => 8,
        }
    }

    /// The NIfTI-1 `datatype` code, which is also what [`Voxel::DATATYPE`] names a voxel type by.
    pub(crate) fn nifti_code(self) -> i16 {
        match self {
            ElementType::U8 => 2,
            ElementType::I8 => 256,
            ElementType::I16 => 4,
            ElementType::U16 => 512,
            ElementType::I32 => 8,
            ElementType::U32 => 768,
            ElementType::I64 => 1024,
            ElementType::U64 => 1280,
            ElementType::F32 => 16,
            ElementType::F64 => 64,
        }
    }

    /// The element type a [`Voxel`] type is written as.
    pub(crate) fn of<T: Voxel>() -> Self {
        Self::ALL
            .into_iter()
            .find(|e| e.nifti_code() == T::DATATYPE)
            .expect("every Voxel type's DATATYPE is one of the element types")
    }

    /// Converts raw elements (a whole number of them) and appends the voxels to `out`. `bytes` is
    /// byte-swapped in place when the file is big endian.
    pub(crate) fn decode_into<T: Voxel>(
        self,
        bytes: &mut [u8],
        big_endian: bool,
        scaling: Scaling,
        out: &mut Vec<T>,
    ) {
        let start = out.len();
        out.resize(start + bytes.len() / self.bytes(), T::from_f64(0.0));
        self.decode_to(bytes, big_endian, scaling, &mut out[start..]);
    }

    /// Converts raw elements, one per voxel of `out`, into `out`. `bytes` is byte-swapped in place when
    /// the file is big endian.
    pub(crate) fn decode_to<T: Voxel>(
        self,
        bytes: &mut [u8],
        big_endian: bool,
        scaling: Scaling,
        out: &mut [T],
    ) {
        let size = self.bytes();
        debug_assert_eq!(bytes.len(), out.len() * size, "one element per voxel");
        if big_endian && size > 1 {
            // Swapping in place lets one little-endian decoder serve both byte orders.
            bytes.chunks_exact_mut(size).for_each(<[u8]>::reverse);
        }
        let s = scaling;
        if matches!(s, Scaling::Identity) && T::DATATYPE == self.nifti_code() {
            // Stored as T, unscaled: no conversion, so no rounding to pay for.
            out.iter_mut().zip(bytes.chunks_exact(size)).for_each(|(v, b)| *v = T::read_le(b));
            return;
        }
        match self {
            ElementType::U8 => fill(bytes, s, out, |b: [u8; 1]| f64::from(b[0])),
            ElementType::I8 => fill(bytes, s, out, |b| f64::from(i8::from_le_bytes(b))),
            ElementType::I16 => fill(bytes, s, out, |b| f64::from(i16::from_le_bytes(b))),
            ElementType::U16 => fill(bytes, s, out, |b| f64::from(u16::from_le_bytes(b))),
            ElementType::I32 => fill(bytes, s, out, |b| f64::from(i32::from_le_bytes(b))),
            ElementType::U32 => fill(bytes, s, out, |b| f64::from(u32::from_le_bytes(b))),
            ElementType::I64 => fill(bytes, s, out, |b| i64::from_le_bytes(b) as f64),
            ElementType::U64 => fill(bytes, s, out, |b| u64::from_le_bytes(b) as f64),
            ElementType::F32 => fill(bytes, s, out, |b| f64::from(f32::from_le_bytes(b))),
            ElementType::F64 => fill(bytes, s, out, f64::from_le_bytes),
        }
    }
}

/// The stored-to-real value mapping `slope · v + inter`.
#[derive(Clone, Copy, Debug)]
pub(crate) enum Scaling {
    Identity,
    Linear { slope: f64, inter: f64 },
}

/// Writes the voxels of `bytes` (little-endian elements of `N` bytes) into `out`, one per voxel.
fn fill<T: Voxel, const N: usize>(
    bytes: &[u8],
    scaling: Scaling,
    out: &mut [T],
    raw: impl Fn([u8; N]) -> f64,
) {
    let values = bytes.as_chunks::<N>().0.iter().map(|&b| raw(b));
    let voxels = out.iter_mut().zip(values);
    match scaling {
        Scaling::Identity => voxels.for_each(|(v, x)| *v = T::from_f64(x)),
        Scaling::Linear { slope, inter } => voxels.for_each(|(v, x)| *v = T::from_f64(x * slope + inter)),
    }
}

/// Writes the voxels as little-endian bytes, a chunk at a time.
pub(crate) fn write_voxels<T: Voxel>(out: &mut impl Write, voxels: &[T]) -> io::Result<()> {
    let size = T::BITPIX as usize / 8;
    let mut buffer = vec![0u8; CHUNK_BYTES.min(voxels.len() * size)];
    for chunk in voxels.chunks(CHUNK_BYTES / size) {
        let bytes = &mut buffer[..chunk.len() * size];
        for (dst, &v) in bytes.chunks_exact_mut(size).zip(chunk) {
            v.write_le(dst);
        }
        out.write_all(bytes)?;
    }
    Ok(())
}

/// Makes room for `incoming` more elements by at least doubling, never past `total`, so growing costs
/// O(n) copies and the final capacity is exactly `total`: a buffer that grows with the data that really
/// arrive, never with what a header claims.
pub(crate) fn reserve_doubling<T>(voxels: &mut Vec<T>, incoming: usize, total: usize) {
    if voxels.capacity() - voxels.len() < incoming {
        let extra = voxels.len().max(incoming).min(total - voxels.len());
        voxels.reserve_exact(extra);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn decodes_both_byte_orders_and_scales() {
        let mut le = (-300i16).to_le_bytes().to_vec();
        let mut out = Vec::<i16>::new();
        ElementType::I16.decode_into(&mut le, false, Scaling::Identity, &mut out);
        let mut be = 1000u16.to_be_bytes().to_vec();
        let scaling = Scaling::Linear { slope: 1.0, inter: -1024.0 };
        ElementType::U16.decode_into(&mut be, true, scaling, &mut out);
        let mut wide = (-5i64).to_le_bytes().to_vec();
        ElementType::I64.decode_into(&mut wide, false, Scaling::Identity, &mut out);
        assert_eq!(out, [-300, -24, -5]);
    }

    #[test]
    fn voxel_types_map_to_their_element() {
        assert_eq!(ElementType::of::<i16>(), ElementType::I16);
        assert_eq!(ElementType::of::<f64>(), ElementType::F64);
        assert_eq!(ElementType::of::<u8>().bytes(), 1);
    }
}
