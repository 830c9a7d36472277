//! `RenderStats`: how many rays a render call cast and how long it took, for throughput reports.

use serde::Serialize;

/// Rays cast by one call, its wall-clock seconds, and their ratio.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct RenderStats {
    /// Primary rays cast (one per pixel).
    pub rays: u64,
    /// Wall-clock seconds of the casting.
    pub seconds: f64,
    /// `rays / seconds` (0 when no time could be measured).
    pub rays_per_second: f64,
}

impl RenderStats {
    /// Stats of `rays` rays cast in `seconds`.
    pub fn new(rays: u64, seconds: f64) -> Self {
        // A clock too coarse to see the call gives 0 s; a throughput of 0 says "not measured" where an
        // infinity would not survive JSON.
        let rays_per_second = if seconds > 0.0 { rays as f64 / seconds } else { 0.0 };
        Self { rays, seconds, rays_per_second }
    }

    /// The stats of several calls taken together.
    pub fn total(parts: &[RenderStats]) -> Self {
        Self::new(parts.iter().map(|s| s.rays).sum(), parts.iter().map(|s| s.seconds).sum())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn throughput_is_rays_over_seconds_and_adds_up() {
        let a = RenderStats::new(1000, 0.5);
        assert_eq!(a.rays_per_second, 2000.0);
        assert_eq!(RenderStats::new(10, 0.0).rays_per_second, 0.0);
        let both = RenderStats::total(&[a, RenderStats::new(3000, 1.5)]);
        assert_eq!((both.rays, both.seconds, both.rays_per_second), (4000, 2.0, 2000.0));
    }
}
