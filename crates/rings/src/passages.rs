//! Passages of the colon near a point: the centerline points within some radius of it, split into runs of
//! consecutive indices and, within a run, into valleys of their distance from it. Two passages mean that
//! the colon comes by twice (two loops side by side, or the two legs of a hairpin), so a wall may lie
//! between a surface point and its nearest centerline point.

use std::ops::Range;

use glam::DVec3;
use rayon::prelude::*;

use flyover_centerline::{Found, PointIndex};

/// Two valleys of a distance profile are told apart only if it rises at least this much between them,
/// mm: the wiggle of an extracted centerline stays well below it, the bend of a hairpin far above.
pub(crate) const VALLEY_PROMINENCE_MM: f64 = 2.0;

/// One passage: its points within the radius asked for, and the nearest of them.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct Passage {
    pub(crate) nearest: Found,
    pub(crate) points: Range<u32>,
}

/// Splits points found around a query (in index order, as [`PointIndex::within`] lists them) into
/// passages: a new one starts at a gap in the indices, or once the distance has risen
/// [`VALLEY_PROMINENCE_MM`] above the current passage's nearest and then fallen as much below the peak.
pub(crate) fn passages(found: &[Found], out: &mut Vec<Passage>) {
    out.clear();
    // The highest distance since the current passage's floor was left by the prominence, if it was.
    let mut climb: Option<f64> = None;
    for &f in found {
        let distance = f.distance2.sqrt();
        let starts_new = match out.last() {
            Some(p) if p.points.end == f.point => match climb {
                None => {
                    if distance >= p.nearest.distance2.sqrt() + VALLEY_PROMINENCE_MM {
                        climb = Some(distance);
                    }
                    false
                }
                Some(peak) => {
                    climb = Some(peak.max(distance));
                    distance <= peak - VALLEY_PROMINENCE_MM
                }
            },
            _ => true,
        };
        if starts_new {
            climb = None;
            out.push(Passage { nearest: f, points: f.point..f.point + 1 });
            continue;
        }
        let p = out.last_mut().expect("a passage is open");
        p.points.end = f.point + 1;
        if climb.is_none() && (f.distance2, f.point) < (p.nearest.distance2, p.nearest.point) {
            p.nearest = f;
        }
    }
}

/// For each centerline point `p`, the points of the other passages of the colon (as seen from `p`) within
/// `2 · farthest + reach` of it, `farthest` being the largest distance of a triangle assigned to `p`.
///
/// Another passage within `reach` of a triangle's nearest distance `d` lies within `2 d + reach` of `p` (the
/// triangle inequality), so a triangle needs the guard only if one of these points is within `d + reach`.
pub(crate) fn other_passages(index: &PointIndex, farthest_mm: &[f64], reach_mm: f64) -> Vec<Vec<u32>> {
    (0..farthest_mm.len())
        .into_par_iter()
        .map_init(
            || (Vec::new(), Vec::new()),
            |(found, out), i| {
                if !farthest_mm[i].is_finite() {
                    return Vec::new();
                }
                let p: DVec3 = index.position(i as u32);
                index.within(p, 2.0 * farthest_mm[i] + reach_mm, found);
                passages(found, out);
                let own = |q: &&Passage| q.points.contains(&(i as u32));
                out.iter().filter(|q| !own(q)).flat_map(|q| q.points.clone()).collect()
            },
        )
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn around(points: &[DVec3], q: DVec3, radius: f64) -> Vec<Passage> {
        let index = PointIndex::new(points.to_vec()).expect("points");
        let mut found = Vec::new();
        index.within(q, radius, &mut found);
        let mut out = Vec::new();
        passages(&found, &mut out);
        out
    }

    #[test]
    fn index_gaps_split_passages() {
        // Up one leg and down another 8 mm away.
        let points: Vec<DVec3> = (0..200)
            .map(|i| {
                if i < 100 { DVec3::new(0.0, 0.0, i as f64) } else { DVec3::new(8.0, 0.0, (199 - i) as f64) }
            })
            .collect();
        let out = around(&points, DVec3::new(2.0, 0.0, 20.0), 7.0);
        assert_eq!(out.len(), 2);
        assert_eq!((out[0].nearest.point, out[1].nearest.point), (20, 179));
        assert_eq!(out[0].points, 14..27);
    }

    #[test]
    fn a_hairpin_in_one_run_is_two_valleys_a_straight_tube_one() {
        // Up 40 mm, round a half circle of radius 6 mm, down again 12 mm away.
        let mut points: Vec<DVec3> = (0..40).map(|i| DVec3::new(0.0, 0.0, i as f64)).collect();
        points.extend((0..19).map(|i| {
            let a = std::f64::consts::PI * i as f64 / 18.0;
            DVec3::new(6.0 - 6.0 * a.cos(), 0.0, 40.0 + 6.0 * a.sin())
        }));
        points.extend((1..41).map(|i| DVec3::new(12.0, 0.0, 40.0 - i as f64)));
        let out = around(&points, DVec3::new(3.0, 0.0, 30.0), 23.0);
        assert_eq!(out.len(), 2, "{out:?}");
        assert_eq!(out[0].nearest.point, 30);
        assert_eq!(points[out[1].nearest.point as usize], DVec3::new(12.0, 0.0, 30.0));
        assert_eq!(out[0].points.end, out[1].points.start, "one run, split at the bend");
        let straight: Vec<DVec3> =
            (0..100).map(|i| DVec3::new(0.0, 0.3 * (i as f64).sin(), i as f64)).collect();
        assert_eq!(around(&straight, DVec3::new(10.0, 0.0, 50.0), 40.0).len(), 1);
    }

    #[test]
    fn the_other_leg_is_listed_once_in_reach() {
        let points: Vec<DVec3> = (0..200)
            .map(|i| {
                if i < 100 { DVec3::new(0.0, 0.0, i as f64) } else { DVec3::new(30.0, 0.0, (199 - i) as f64) }
            })
            .collect();
        let index = PointIndex::new(points).expect("points");
        let mut farthest = vec![5.0; 200];
        farthest[7] = f64::NEG_INFINITY;
        // 2 · 5 + 10 = 20 mm: the legs 30 mm apart stay out of each other's reach...
        assert!(other_passages(&index, &farthest, 10.0).iter().all(Vec::is_empty));
        // ...until the reach grows past 20 mm: 35 mm reach 30 mm across, ± 18 mm along; a point nothing was
        // assigned to never looks.
        let other = other_passages(&index, &farthest, 25.0);
        assert_eq!(other[50], (131..168).collect::<Vec<u32>>());
        assert!(other[150].contains(&49) && other[7].is_empty());
    }
}
