//! Normals along the centerline: Eq. 4 point by point, then aligned (Eq. 5) into a rotation-minimising
//! frame by the double reflection method.

use flyover_centerline::Centerline;
use glam::{DQuat, DVec3};

/// Eq. 4: a unit normal at each point, `n = normalize(t × a)`, where `a` is the coordinate axis least
/// aligned with the tangent `t` (so never parallel to it). Each point chooses on its own, so where the
/// tangent's least aligned axis changes the normal jumps (the paper's Fig. 3b).
pub(crate) fn eq4_normals(centerline: &Centerline) -> Vec<DVec3> {
    centerline
        .points()
        .iter()
        .map(|p| {
            let t = p.tangent;
            let a = t.abs();
            let axis = if a.x <= a.y && a.x <= a.z {
                DVec3::X
            } else if a.y <= a.z {
                DVec3::Y
            } else {
                DVec3::Z
            };
            t.cross(axis).normalize()
        })
        .collect()
}

/// Eq. 5: normals that turn as little as possible from point to point, starting from the Eq. 4 normal
/// of the first point turned by `angle_rad` about its tangent (the split orientation).
///
/// Each step carries the frame `(t_i, n_i)` to `t_{i+1}` by two reflections (Wang, Jüttler, Zheng and Liu,
/// "Computation of rotation minimizing frames", ACM TOG 27(1), 2008): first in the plane bisecting the
/// chord `x_{i+1} − x_i`, then in the plane that takes the reflected tangent onto `t_{i+1}`. This is fourth-
/// order accurate in the step and needs no angles; rotating the first normal rotates every later one by
/// the same angle about its tangent, so the orientation parameter carries down the whole colon.
pub(crate) fn rotation_minimizing(centerline: &Centerline, first: DVec3, angle_rad: f64) -> Vec<DVec3> {
    let points = centerline.points();
    let t0 = points[0].tangent;
    let mut normals = Vec::with_capacity(points.len());
    normals.push(orthonormal(DQuat::from_axis_angle(t0, angle_rad) * first, t0));
    for w in points.windows(2) {
        let (a, b) = (&w[0], &w[1]);
        let r = *normals.last().expect("the first normal is in");
        let (mut r_l, mut t_l) = (r, a.tangent);
        let v1 = b.position_mm - a.position_mm;
        let c1 = v1.length_squared();
        if c1 > 0.0 {
            r_l = r - (2.0 / c1) * v1.dot(r) * v1;
            t_l = a.tangent - (2.0 / c1) * v1.dot(a.tangent) * v1;
        }
        let v2 = b.tangent - t_l;
        let c2 = v2.length_squared();
        let next = if c2 > 0.0 { r_l - (2.0 / c2) * v2.dot(r_l) * v2 } else { r_l };
        // Exact in exact arithmetic; re-projecting keeps rounding from drifting off the tangent's plane.
        normals.push(orthonormal(next, b.tangent));
    }
    normals
}

/// `n` made perpendicular to the unit `t` and of unit length.
fn orthonormal(n: DVec3, t: DVec3) -> DVec3 {
    (n - n.dot(t) * t).normalize()
}

/// The largest angle between successive normals, degrees.
pub(crate) fn max_turn_deg(normals: &[DVec3]) -> f64 {
    normals.windows(2).map(|w| w[0].angle_between(w[1]).to_degrees()).fold(0.0, f64::max)
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use flyover_centerline::CenterlinePoint;

    /// A helix of radius 30 mm and pitch 2π · 20 mm, sampled every `step` radians.
    fn helix(n: usize, step: f64) -> Centerline {
        let (r, c) = (30.0, 20.0);
        let speed: f64 = r * r + c * c;
        let points = (0..n)
            .map(|i| {
                let s = i as f64 * step;
                CenterlinePoint {
                    position_mm: DVec3::new(r * s.cos(), r * s.sin(), c * s),
                    tangent: DVec3::new(-r * s.sin(), r * s.cos(), c).normalize(),
                    arc_mm: s * speed.sqrt(),
                    radius_mm: 5.0,
                    segment: (s * speed.sqrt() / 10.0).floor() as u32,
                }
            })
            .collect();
        Centerline::new(points, 10.0).unwrap()
    }

    #[test]
    fn normals_are_unit_and_perpendicular() {
        let line = helix(300, 0.03);
        for normals in [eq4_normals(&line), rotation_minimizing(&line, eq4_normals(&line)[0], 0.7)] {
            for (n, p) in normals.iter().zip(line.points()) {
                assert!((n.length() - 1.0).abs() < 1e-12 && n.dot(p.tangent).abs() < 1e-12);
            }
        }
    }

    #[test]
    fn the_rotation_minimizing_frame_twists_like_the_analytic_one() {
        // Against the Frenet frame (normal towards the axis), a rotation-minimising normal turns at minus
        // the torsion τ = c / (r² + c²) per unit length: θ' = −τ, measured from the normal to the binormal.
        let (n, step) = (1000, 0.005);
        let line = helix(n, step);
        let rmf = rotation_minimizing(&line, eq4_normals(&line)[0], 0.0);
        let theta = |i: usize| {
            let s = i as f64 * step;
            let frenet = DVec3::new(-s.cos(), -s.sin(), 0.0);
            frenet.cross(rmf[i]).dot(line.points()[i].tangent).atan2(frenet.dot(rmf[i]))
        };
        let tau = 20.0 / (30.0f64 * 30.0 + 20.0 * 20.0);
        let expected = -tau * line.points()[n - 1].arc_mm;
        let turned = (theta(n - 1) - theta(0) + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU)
            - std::f64::consts::PI;
        assert!((turned - expected).abs() < 1e-3, "{turned} vs {expected}");
        assert!(max_turn_deg(&rmf) < 1.0);
    }

    #[test]
    fn turning_the_first_normal_turns_them_all() {
        let line = helix(500, 0.02);
        let first = eq4_normals(&line)[0];
        let (a, b) = (rotation_minimizing(&line, first, 0.0), rotation_minimizing(&line, first, 1.0));
        for ((na, nb), p) in a.iter().zip(&b).zip(line.points()) {
            let angle = na.cross(*nb).dot(p.tangent).atan2(na.dot(*nb));
            assert!((angle - 1.0).abs() < 1e-9, "{angle}");
        }
    }

    #[test]
    fn eq4_jumps_where_the_tangent_s_least_aligned_axis_changes() {
        let line = helix(600, 0.02);
        assert!(max_turn_deg(&eq4_normals(&line)) > 30.0);
        assert!(max_turn_deg(&rotation_minimizing(&line, eq4_normals(&line)[0], 0.0)) < 2.0);
    }
}
