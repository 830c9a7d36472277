//! The voxel types a NIfTI file can be read into and written from, and how values convert between them.
//!
//! Every conversion goes through `f64`, which holds every value of every supported NIfTI datatype
//! exactly (integers up to 32 bits, `f32`, `f64`), so the only lossy step is the final
//! [`Voxel::from_f64`], whose rounding and saturation are stated once, here.

mod sealed {
    /// Keeps [`super::Voxel`] closed: the writer trusts `DATATYPE`, `BITPIX` and `write_le` to agree.
    pub trait Sealed {}
}

/// A scalar type a [`crate::Volume`] can hold when it is read from or written to NIfTI.
///
/// Implemented for `u8`, `i16`, `u16`, `i32`, `f32` and `f64`; sealed, because the writer relies on
/// [`Voxel::DATATYPE`], [`Voxel::BITPIX`] and [`Voxel::write_le`] describing the same bytes.
pub trait Voxel: Copy + Clone + Send + Sync + 'static + sealed::Sealed {
    /// The NIfTI-1 `datatype` code written for this type (e.g. 4 for `int16`).
    const DATATYPE: i16;
    /// Bits per voxel, the NIfTI-1 `bitpix` field.
    const BITPIX: i16;

    /// The voxel nearest to `value`.
    ///
    /// Integer types round to the nearest integer (ties away from zero, like [`f64::round`]) and
    /// saturate at their range, so -1000 HU read as `u8` becomes 0; NaN becomes 0. `f32` rounds to
    /// nearest and overflows to ±infinity; `f64` is the identity.
    fn from_f64(value: f64) -> Self;

    /// The value as `f64`; exact for every implementing type.
    fn to_f64(self) -> f64;

    /// Writes the value little-endian into `out`, which is exactly `BITPIX / 8` bytes long.
    fn write_le(self, out: &mut [u8]);

    /// Reads a value from exactly `BITPIX / 8` little-endian bytes: the reader's fast path when the file
    /// already stores this type unscaled.
    ///
    /// # Panics
    /// If `bytes` has another length.
    fn read_le(bytes: &[u8]) -> Self;
}

/// The integer nearest to `value` within `[min, max]` (integral bounds), ties away from zero, NaN → 0.
///
/// Written with a truncating cast rather than [`f64::round`] because, without SSE4.1, `round` is a
/// library call per voxel, and reading a CT scan converts a hundred million of them. `#[inline]` here
/// and on the impls because the conversion loops are instantiated in the caller's crate.
#[inline]
fn round_saturating(value: f64, min: f64, max: f64) -> i64 {
    // Clamping first keeps the cast exact (bounds fit in i64) and the rounded result inside the bounds,
    // since the bounds are integers. `clamp` passes NaN through, and `NaN as i64` is 0.
    let v = value.clamp(min, max);
    let truncated = v as i64;
    // Exact: subtracting a float's own integer part loses nothing below 2^53.
    let fraction = v - truncated as f64;
    truncated + i64::from(fraction >= 0.5) - i64::from(fraction <= -0.5)
}

macro_rules! integer_voxel {
    ($t:ty, $datatype:expr, $bitpix:expr) => {
        impl sealed::Sealed for $t {}
        impl Voxel for $t {
            const DATATYPE: i16 = $datatype;
            const BITPIX: i16 = $bitpix;
            #[inline]
            fn from_f64(value: f64) -> Self {
                // In range by construction of `round_saturating`.
                round_saturating(value, f64::from(<$t>::MIN), f64::from(<$t>::MAX)) as $t
            }
            #[inline]
            fn to_f64(self) -> f64 {
                f64::from(self)
            }
            #[inline]
            fn write_le(self, out: &mut [u8]) {
                out.copy_from_slice(&self.to_le_bytes());
            }
            #[inline]
            fn read_le(bytes: &[u8]) -> Self {
                Self::from_le_bytes(bytes.try_into().expect("exactly BITPIX / 8 bytes"))
            }
        }
    };
}

integer_voxel!(u8, 2, 8);
integer_voxel!(i16, 4, 16);
integer_voxel!(i32, 8, 32);
integer_voxel!(u16, 512, 16);

impl sealed::Sealed for f32 {}
impl Voxel for f32 {
    const DATATYPE: i16 = 16;
    const BITPIX: i16 = 32;
    #[inline]
    fn from_f64(value: f64) -> Self {
        value as f32
    }
    #[inline]
    fn to_f64(self) -> f64 {
        f64::from(self)
    }
    #[inline]
    fn write_le(self, out: &mut [u8]) {
        out.copy_from_slice(&self.to_le_bytes());
    }
    #[inline]
    fn read_le(bytes: &[u8]) -> Self {
        Self::from_le_bytes(bytes.try_into().expect("exactly BITPIX / 8 bytes"))
    }
}

impl sealed::Sealed for f64 {}
impl Voxel for f64 {
    const DATATYPE: i16 = 64;
    const BITPIX: i16 = 64;
    #[inline]
    fn from_f64(value: f64) -> Self {
        value
    }
    #[inline]
    fn to_f64(self) -> f64 {
        self
    }
    #[inline]
    fn write_le(self, out: &mut [u8]) {
        out.copy_from_slice(&self.to_le_bytes());
    }
    #[inline]
    fn read_le(bytes: &[u8]) -> Self {
        Self::from_le_bytes(bytes.try_into().expect("exactly BITPIX / 8 bytes"))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn integers_round_half_away_from_zero() {
        assert_eq!(i16::from_f64(2.5), 3);
        assert_eq!(i16::from_f64(-2.5), -3);
        assert_eq!(i16::from_f64(2.4999), 2);
        assert_eq!(i16::from_f64(-0.4), 0);
        assert_eq!(i32::from_f64(-1_000_000.5), -1_000_001);
        assert_eq!(u16::from_f64(65_534.6), 65_535);
    }

    #[test]
    fn integers_saturate_and_map_nan_to_zero() {
        assert_eq!(u8::from_f64(-1000.0), 0);
        assert_eq!(u8::from_f64(300.0), 255);
        assert_eq!(u8::from_f64(254.7), 255);
        assert_eq!(i16::from_f64(1e9), i16::MAX);
        assert_eq!(i16::from_f64(f64::NEG_INFINITY), i16::MIN);
        assert_eq!(i32::from_f64(f64::NAN), 0);
        assert_eq!(i32::from_f64(3e9), i32::MAX);
    }

    #[test]
    fn floats_convert_and_round_trip() {
        assert_eq!(f32::from_f64(0.1), 0.1f32);
        assert_eq!(f32::from_f64(1e300), f32::INFINITY);
        assert!(f64::from_f64(f64::NAN).is_nan());
        for v in [-1024i16, 0, 3071] {
            assert_eq!(i16::from_f64(v.to_f64()), v);
        }
    }

    #[test]
    fn bitpix_matches_written_and_read_bytes() {
        fn check<T: Voxel + PartialEq + std::fmt::Debug>(v: T) {
            let mut out = vec![0u8; T::BITPIX as usize / 8];
            v.write_le(&mut out);
            assert_eq!(T::read_le(&out), v);
        }
        check(200u8);
        check(-2i16);
        check(60_000u16);
        check(-4_000_000i32);
        check(5.5f32);
        check(-6.25e-200f64);
        assert_eq!((-2i16).to_le_bytes(), [0xfe, 0xff]);
    }
}
