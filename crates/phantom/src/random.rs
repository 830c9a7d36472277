//! Seeded randomness that every machine and thread count reproduces bit for bit.
//!
//! Geometry draws from sequential SplitMix64 streams, one per purpose (curve jitter, folds, polyps), so that
//! changing the number of polyps does not move the colon. Voxel noise does not use a stream at all: each
//! group of four voxels takes its Gaussians from a hash of (seed, group index), so a voxel's value cannot
//! depend on which thread rendered it or in what order.
//!
//! Both use the Box–Muller transform. The geometry evaluates it exactly; the voxel noise, which needs 152
//! million Gaussians for the clinical preset, looks its radius and angle up in tables (16-bit radius, 12-bit
//! angle), which is indistinguishable once the noise is rounded to whole HU and ten times faster.

use crate::detmath::{ln, sin_cos_turns};

/// The golden-ratio increment of SplitMix64.
const GOLDEN: u64 = 0x9e37_79b9_7f4a_7c15;

/// Which purpose a stream serves; mixed into the seed so the streams are independent.
#[derive(Clone, Copy, Debug)]
pub(crate) enum Stream {
    Jitter = 1,
    Folds = 2,
    Polyps = 3,
    Noise = 4,
}

/// SplitMix64's output function: a bijective 64-bit mixer.
pub(crate) fn mix64(mut z: u64) -> u64 {
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// The key of one purpose's randomness under a seed.
pub(crate) fn stream_key(seed: u64, stream: Stream) -> u64 {
    mix64(seed ^ mix64(stream as u64))
}

/// Two independent standard Gaussians from 64 random bits (Box–Muller).
pub(crate) fn gaussian_pair(bits: u64) -> (f64, f64) {
    const TWO_POW_MINUS_32: f64 = 1.0 / 4_294_967_296.0;
    // u in (0, 1] keeps the logarithm finite; v in [0, 1) is the angle in turns.
    let u = ((bits >> 32) as f64 + 1.0) * TWO_POW_MINUS_32;
    let v = (bits & 0xffff_ffff) as f64 * TWO_POW_MINUS_32;
    let radius = (-2.0 * ln(u)).sqrt();
    let (sin, cos) = sin_cos_turns(v);
    (radius * cos, radius * sin)
}

/// Bits of the tabulated Box–Muller radius and angle.
const RADIUS_BITS: u32 = 16;
const ANGLE_BITS: u32 = 12;

/// Box–Muller with its radius `√(−2 ln u)` and angle `(cos, sin)(2π v)` tabulated at the centres of
/// `2^16` bins of `u` and `2^12` bins of `v`.
pub(crate) struct NoiseTable {
    radius: Vec<f64>,
    angle: Vec<(f64, f64)>,
}

impl NoiseTable {
    pub(crate) fn new() -> Self {
        let centre = |k: usize, bits: u32| (k as f64 + 0.5) / (1u64 << bits) as f64;
        let radius = (0..1 << RADIUS_BITS).map(|k| (-2.0 * ln(centre(k, RADIUS_BITS))).sqrt()).collect();
        let angle = (0..1 << ANGLE_BITS)
            .map(|k| {
                let (sin, cos) = sin_cos_turns(centre(k, ANGLE_BITS));
                (cos, sin)
            })
            .collect();
        Self { radius, angle }
    }

    /// The four standard Gaussians of voxel group `group` (voxels `4·group … 4·group + 3` in memory order).
    pub(crate) fn group(&self, key: u64, group: u64) -> [f64; 4] {
        let bits = mix64(key.wrapping_add(group.wrapping_add(1).wrapping_mul(GOLDEN)));
        // Two (radius, angle) draws of 28 bits each from the 64.
        let pair = |b: u64| {
            let r = self.radius[(b >> ANGLE_BITS) as usize & ((1 << RADIUS_BITS) - 1)];
            let (cos, sin) = self.angle[b as usize & ((1 << ANGLE_BITS) - 1)];
            (r * cos, r * sin)
        };
        let (a, b) = pair(bits);
        let (c, d) = pair(bits >> 32);
        [a, b, c, d]
    }
}

/// A sequential SplitMix64 generator.
#[derive(Clone, Debug)]
pub(crate) struct SplitMix64 {
    state: u64,
}

impl SplitMix64 {
    /// The stream for one purpose under a seed.
    pub(crate) fn new(seed: u64, stream: Stream) -> Self {
        Self { state: stream_key(seed, stream) }
    }

    pub(crate) fn next_u64(&mut self) -> u64 {
        self.state = self.state.wrapping_add(GOLDEN);
        mix64(self.state)
    }

    /// Uniform in [0, 1), 53 bits.
    pub(crate) fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / 9_007_199_254_740_992.0)
    }

    /// Uniform in [lo, hi).
    pub(crate) fn range(&mut self, [lo, hi]: [f64; 2]) -> f64 {
        lo + (hi - lo) * self.uniform()
    }

    /// Uniform index in `0..n` (n > 0).
    pub(crate) fn index(&mut self, n: usize) -> usize {
        // Multiply-shift: unbiased enough for picking folds, and free of platform-dependent floats.
        ((u128::from(self.next_u64()) * n as u128) >> 64) as usize
    }

    /// A standard Gaussian clipped to ±2 so a jittered control point can never wander arbitrarily far.
    pub(crate) fn clipped_gaussian(&mut self) -> f64 {
        gaussian_pair(self.next_u64()).0.clamp(-2.0, 2.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn streams_differ_and_repeat() {
        let mut a = SplitMix64::new(7, Stream::Folds);
        let mut b = SplitMix64::new(7, Stream::Folds);
        let mut c = SplitMix64::new(7, Stream::Polyps);
        let (xa, xb, xc) = (a.next_u64(), b.next_u64(), c.next_u64());
        assert_eq!(xa, xb);
        assert_ne!(xa, xc);
    }

    /// Mean, variance and kurtosis of a sample.
    fn moments(values: &[f64]) -> (f64, f64, f64) {
        let n = values.len() as f64;
        let mean = values.iter().sum::<f64>() / n;
        let var = values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n;
        let kurtosis = values.iter().map(|v| (v - mean).powi(4)).sum::<f64>() / n / (var * var);
        (mean, var, kurtosis)
    }

    #[test]
    fn tabulated_noise_is_standard_gaussian() {
        let table = NoiseTable::new();
        let key = stream_key(42, Stream::Noise);
        let values: Vec<f64> = (0..100_000u64).flat_map(|g| table.group(key, g)).collect();
        let (mean, var, kurtosis) = moments(&values);
        assert!(mean.abs() < 0.01, "mean {mean}");
        assert!((var - 1.0).abs() < 0.01, "variance {var}");
        assert!((kurtosis - 3.0).abs() < 0.05, "kurtosis {kurtosis}");
        // Neighbouring voxels are uncorrelated.
        let lag: f64 = values.windows(2).map(|w| w[0] * w[1]).sum::<f64>() / values.len() as f64;
        assert!(lag.abs() < 0.01, "lag-1 correlation {lag}");
    }

    #[test]
    fn exact_box_muller_is_standard_gaussian() {
        let mut rng = SplitMix64::new(3, Stream::Jitter);
        let values: Vec<f64> = (0..200_000).map(|_| gaussian_pair(rng.next_u64()).1).collect();
        let (mean, var, kurtosis) = moments(&values);
        assert!(
            mean.abs() < 0.01 && (var - 1.0).abs() < 0.015 && (kurtosis - 3.0).abs() < 0.06,
            "{mean} {var} {kurtosis}"
        );
    }

    #[test]
    fn index_and_range_stay_in_bounds() {
        let mut r = SplitMix64::new(1, Stream::Jitter);
        for _ in 0..10_000 {
            assert!(r.index(3) < 3);
            let x = r.range([2.0, 3.0]);
            assert!((2.0..3.0).contains(&x));
            assert!(r.clipped_gaussian().abs() <= 2.0);
        }
    }
}
