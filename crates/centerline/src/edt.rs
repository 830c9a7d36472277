//! One-dimensional squared distance transforms, the building blocks of the separable exact EDT.
//!
//! The squared Euclidean distance to the nearest zero is separable: `d²(p) = min_q h_k²(p_k - q_k)² +
//! d²_{i,j}(…, q_k)`, so three passes of 1-D transforms, one per axis, give the exact 3-D result. The first
//! pass (along `i`) works on a 0/∞ indicator and needs only two sweeps; the later ones take the lower
//! envelope of the parabolas `h²(p - q)² + f(q)` (Felzenszwalb & Huttenlocher, "Distance transforms of
//! sampled functions", 2012), with `h²` the squared spacing of the axis so anisotropic voxels are exact.
//! Along any line, a foreground run is closed by background on both sides, and nothing beyond that
//! background can be nearer, so each run is transformed on its own: the work follows the lumen, not the
//! bounding box.

use std::ops::Range;

/// The maximal runs `start..end` where `inside` holds, in order.
pub(crate) fn runs(inside: impl Iterator<Item = bool>) -> impl Iterator<Item = Range<usize>> {
    let mut start = None;
    // A trailing `false` closes a run that reaches the end.
    inside.chain(std::iter::once(false)).enumerate().filter_map(move |(i, inside)| match (inside, start) {
        (true, None) => {
            start = Some(i);
            None
        }
        (false, Some(s)) => {
            start = None;
            Some(s..i)
        }
        _ => None,
    })
}

/// Squared distance, along a run of foreground bounded by background on both sides, to the nearer side.
pub(crate) fn run_squared_distance(run: &mut [f32], h2: f64) {
    let n = run.len();
    for (p, d) in run.iter_mut().enumerate() {
        let steps = (p + 1).min(n - p) as f64;
        *d = (steps * steps * h2) as f32;
    }
}

/// The lower envelope of the parabolas `h²(p - q)² + f(q)` of one lane, with scratch reused across lanes.
pub(crate) struct Envelope {
    f: Vec<f64>,
    /// Sample index of each parabola in the envelope.
    vertex: Vec<usize>,
    /// `boundary[n]..boundary[n + 1]` is where parabola `n` is lowest.
    boundary: Vec<f64>,
    h2: f64,
    /// Cursor for [`Self::value_at`], which is called with increasing `p`.
    cursor: usize,
}

impl Envelope {
    /// Scratch for lanes of up to `n` samples (longer ones grow it).
    pub(crate) fn with_capacity(n: usize) -> Self {
        Self {
            f: Vec::with_capacity(n),
            vertex: Vec::with_capacity(n),
            boundary: Vec::with_capacity(n + 1),
            h2: 1.0,
            cursor: 0,
        }
    }

    /// Builds the envelope of `values` (finite, ≥ 0; at least one) on a lane of spacing² `h2`.
    pub(crate) fn transform(&mut self, values: impl Iterator<Item = f32>, h2: f64) {
        self.f.clear();
        self.f.extend(values.map(f64::from));
        self.vertex.clear();
        self.boundary.clear();
        self.h2 = h2;
        self.cursor = 0;
        self.vertex.push(0);
        self.boundary.push(f64::NEG_INFINITY);
        for q in 1..self.f.len() {
            let mut s = self.intersection(q);
            // Parabolas that `q` hides from their whole interval leave the envelope.
            while s <= self.boundary[self.boundary.len() - 1] {
                self.vertex.pop();
                self.boundary.pop();
                s = self.intersection(q);
            }
            self.vertex.push(q);
            self.boundary.push(s);
        }
    }

    /// Where the parabola of `q` crosses the last one in the envelope.
    fn intersection(&self, q: usize) -> f64 {
        let v = self.vertex[self.vertex.len() - 1];
        let (qf, vf) = (q as f64, v as f64);
        // ((f_q + h²q²) - (f_v + h²v²)) / (2h²(q - v)), rearranged to avoid subtracting large squares.
        (self.f[q] - self.f[v]) / (2.0 * self.h2 * (qf - vf)) + (qf + vf) / 2.0
    }

    /// The envelope's value at sample `p`; calls must come with non-decreasing `p`.
    pub(crate) fn value_at(&mut self, p: usize) -> f32 {
        let pf = p as f64;
        while self.cursor + 1 < self.vertex.len() && self.boundary[self.cursor + 1] < pf {
            self.cursor += 1;
        }
        let v = self.vertex[self.cursor];
        let dp = pf - v as f64;
        (self.h2 * dp * dp + self.f[v]) as f32
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn runs_and_their_distances() {
        let inside = [false, true, true, true, false, true, false, true];
        let r: Vec<_> = runs(inside.iter().copied()).collect();
        assert_eq!(r, vec![1..4, 5..6, 7..8]);
        let mut run = [9.0; 3];
        run_squared_distance(&mut run, 0.25);
        assert_eq!(run, [0.25, 1.0, 0.25]);
        let mut run = [9.0; 4];
        run_squared_distance(&mut run, 1.0);
        assert_eq!(run, [1.0, 4.0, 4.0, 1.0]);
    }

    #[test]
    fn envelope_is_the_brute_force_minimum() {
        let f = [0.0f32, 7.0, 3.0, 30.0, 0.5, 12.0, 12.0, 2.0, 40.0];
        let h2 = 2.25;
        let mut env = Envelope::with_capacity(4);
        env.transform(f.iter().copied(), h2);
        for p in 0..f.len() {
            let brute = (0..f.len())
                .map(|q| h2 * (p as f64 - q as f64).powi(2) + f64::from(f[q]))
                .fold(f64::INFINITY, f64::min);
            assert!((f64::from(env.value_at(p)) - brute).abs() < 1e-5, "p = {p}");
        }
    }
}
