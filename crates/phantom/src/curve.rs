//! The colon's centerline: a cubic B-spline on the (jittered) control points, resampled
//! at an even arc step, with a twist-free frame and the curvature at every sample.

use glam::DVec3;

use crate::AnatomicSegment;
use crate::anatomy::ControlPoint;
use crate::random::{SplitMix64, Stream};

/// Dense evaluations per span, for measuring arc length before resampling.
const DENSE_PER_SPAN: usize = 96;

/// One centerline sample with the frame the folds and polyps are placed in.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Sample {
    pub(crate) position: DVec3,
    pub(crate) radius: f64,
    pub(crate) arc: f64,
    pub(crate) segment: AnatomicSegment,
    /// Unit tangent, towards the caecum.
    pub(crate) tangent: DVec3,
    /// Unit normal of the rotation-minimising frame; `tangent × normal` completes it.
    pub(crate) normal: DVec3,
    /// Curvature, 1/mm.
    pub(crate) curvature: f64,
}

impl Sample {
    /// The unit direction at `turns` around the tube (0: the frame normal).
    pub(crate) fn around(&self, turns: f64) -> DVec3 {
        let (sin, cos) = crate::detmath::sin_cos_turns(turns);
        self.normal * cos + self.tangent.cross(self.normal) * sin
    }
}

/// The control points displaced by the seed's jitter stream.
pub(crate) fn jittered(points: &[ControlPoint], jitter_mm: f64, seed: u64) -> Vec<ControlPoint> {
    let mut rng = SplitMix64::new(seed, Stream::Jitter);
    points
        .iter()
        .map(|p| {
            // Always draw three numbers, so a pinned point does not shift the stream for the others.
            let offset = [rng.clipped_gaussian(), rng.clipped_gaussian(), rng.clipped_gaussian()];
            let scale = jitter_mm * p.jitter;
            let position = [0, 1, 2].map(|a| p.position[a] + scale * offset[a]);
            ControlPoint { position, ..*p }
        })
        .collect()
}

/// The spline through `points`, sampled every `step` mm (adjusted so the steps are equal).
pub(crate) fn sample(points: &[ControlPoint], step: f64) -> Vec<Sample> {
    let spans = points.len() - 1;
    // Arc length of a dense evaluation, with (span, u) per dense point, to invert arc → parameter.
    let mut dense = Vec::with_capacity(spans * DENSE_PER_SPAN + 1);
    let mut arc = 0.0;
    let mut previous = DVec3::from(points[0].position);
    for span in 0..spans {
        for d in 0..DENSE_PER_SPAN {
            let u = d as f64 / DENSE_PER_SPAN as f64;
            let p = evaluate(points, span, u);
            arc += (p - previous).length();
            previous = p;
            dense.push((arc, span, u));
        }
    }
    let end = DVec3::from(points[spans].position);
    arc += (end - previous).length();
    dense.push((arc, spans - 1, 1.0));

    let count = (arc / step).round().max(2.0) as usize;
    let mut cursor = 0;
    let mut out: Vec<Sample> = (0..=count)
        .map(|n| {
            let target = arc * n as f64 / count as f64;
            while cursor + 2 < dense.len() && dense[cursor + 1].0 < target {
                cursor += 1;
            }
            let (span, u) = parameter_at(&dense, cursor, target);
            let (a, b) = (&points[span], &points[span + 1]);
            Sample {
                position: evaluate(points, span, u),
                radius: a.radius + (b.radius - a.radius) * u * u * (3.0 - 2.0 * u),
                arc: 0.0,
                segment: a.segment,
                tangent: DVec3::ZERO,
                normal: DVec3::ZERO,
                curvature: 0.0,
            }
        })
        .collect();
    measure(&mut out);
    out
}

/// Interpolates the spline parameter at `target` arc between dense points `cursor` and `cursor + 1`.
fn parameter_at(dense: &[(f64, usize, f64)], cursor: usize, target: f64) -> (usize, f64) {
    let (a0, s0, u0) = dense[cursor];
    let (a1, s1, u1) = dense[cursor + 1];
    // The step from the last dense point of a span to the first of the next ends at u = 1 of the first.
    let u1 = if s1 == s0 { u1 } else { 1.0 };
    let f = if a1 > a0 { ((target - a0) / (a1 - a0)).clamp(0.0, 1.0) } else { 0.0 };
    (s0, u0 + f * (u1 - u0))
}

/// The uniform cubic B-spline on span `span` at `u` in [0, 1], with a mirrored phantom point beyond each
/// end so the curve starts at the first control point and ends at the last. A B-spline rather than an
/// interpolating spline: it is curvature-continuous and never overshoots its control polygon, so the tube
/// gets no kinks where the polygon turns.
fn evaluate(points: &[ControlPoint], span: usize, u: f64) -> DVec3 {
    let at = |i: usize| DVec3::from(points[i].position);
    let last = points.len() - 1;
    let p1 = at(span);
    let p2 = at(span + 1);
    let p0 = if span == 0 { 2.0 * p1 - p2 } else { at(span - 1) };
    let p3 = if span + 1 == last { 2.0 * p2 - p1 } else { at(span + 2) };
    let v = 1.0 - u;
    let (u2, u3) = (u * u, u * u * u);
    (p0 * (v * v * v)
        + p1 * (3.0 * u3 - 6.0 * u2 + 4.0)
        + p2 * (-3.0 * u3 + 3.0 * u2 + 3.0 * u + 1.0)
        + p3 * u3)
        / 6.0
}

/// Fills arc, tangent, curvature and a rotation-minimising frame (double reflection, Wang et al. 2008):
/// the frame turns only as much as the tangent does, so angles around the tube mean the same all along.
fn measure(samples: &mut [Sample]) {
    let n = samples.len();
    let mut arc = 0.0;
    for i in 0..n {
        if i > 0 {
            arc += (samples[i].position - samples[i - 1].position).length();
        }
        samples[i].arc = arc;
        let ahead = samples[(i + 1).min(n - 1)].position;
        let behind = samples[i.saturating_sub(1)].position;
        samples[i].tangent = (ahead - behind).normalize();
    }
    for i in 1..n - 1 {
        // Turning of the tangent over the arc between the neighbours.
        let turn = (samples[i + 1].tangent - samples[i - 1].tangent).length();
        let ds = samples[i + 1].arc - samples[i - 1].arc;
        samples[i].curvature = turn / ds;
    }
    samples[0].normal = perpendicular(samples[0].tangent);
    for i in 0..n - 1 {
        let (x0, x1) = (samples[i].position, samples[i + 1].position);
        let (t0, t1, r0) = (samples[i].tangent, samples[i + 1].tangent, samples[i].normal);
        let v1 = x1 - x0;
        let c1 = v1.dot(v1);
        let r_left = r0 - (2.0 / c1) * v1.dot(r0) * v1;
        let t_left = t0 - (2.0 / c1) * v1.dot(t0) * v1;
        let v2 = t1 - t_left;
        let c2 = v2.dot(v2);
        let r1 = if c2 > 1e-18 { r_left - (2.0 / c2) * v2.dot(r_left) * v2 } else { r_left };
        // Re-orthonormalise against the tangent so rounding cannot accumulate over a thousand steps.
        samples[i + 1].normal = (r1 - r1.dot(t1) * t1).normalize();
    }
}

/// A unit vector perpendicular to `t`, from the world axis least aligned with it.
fn perpendicular(t: DVec3) -> DVec3 {
    let axis = if t.x.abs() <= t.y.abs() && t.x.abs() <= t.z.abs() {
        DVec3::X
    } else if t.y.abs() <= t.z.abs() {
        DVec3::Y
    } else {
        DVec3::Z
    };
    (axis - axis.dot(t) * t).normalize()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Preset;
    use crate::anatomy::control_points;

    #[test]
    fn samples_are_evenly_spaced_and_pass_through_the_ends() {
        let points = control_points(Preset::Small);
        let s = sample(points, 1.0);
        // The spline's ends are its end control points, thanks to the mirrored phantom points.
        let first = DVec3::from(points[0].position);
        let last = DVec3::from(points[points.len() - 1].position);
        assert!((s[0].position - first).length() < 1e-9);
        assert!((s[s.len() - 1].position - last).length() < 1e-9);
        for w in s.windows(2) {
            let d = (w[1].position - w[0].position).length();
            assert!((0.9..1.1).contains(&d), "step {d} at arc {}", w[0].arc);
        }
    }

    #[test]
    fn frame_is_orthonormal_and_does_not_flip() {
        let s = sample(control_points(Preset::Clinical), 1.0);
        for w in s.windows(2) {
            assert!(w[1].normal.dot(w[1].tangent).abs() < 1e-9);
            assert!((w[1].normal.length() - 1.0).abs() < 1e-9);
            // Over a 1 mm step the normal turns by about as much as the tangent does, never by a flip.
            assert!(w[0].normal.dot(w[1].normal) > 0.95, "frame jumped at arc {}", w[0].arc);
        }
    }
}
