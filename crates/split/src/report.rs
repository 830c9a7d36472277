//! Figures about the split for `report.json` ([`stats`]) and the golden-file text ([`summary`]).

use std::fmt::Write as _;

use flyover_volume::fnv1a64;
use serde::Serialize;

use crate::{Halves, SplitMode};

/// The largest angle between successive centerline normals, degrees.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct NormalTurn {
    /// Eq. 4 normals, each point on its own (the paper's Fig. 3b).
    pub eq4: f64,
    /// After alignment into a rotation-minimising frame (Eq. 5, Fig. 3c).
    pub aligned: f64,
}

/// `stages.split` of `report.json`.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct SplitStats {
    /// Split orientation, degrees.
    pub angle_deg: f64,
    /// Clip or centroid assignment.
    pub mode: SplitMode,
    /// Area of half 1 and half 2, mm².
    pub half_areas_mm2: [f64; 2],
    /// Their shares of the whole, %.
    pub half_share_percent: [f64; 2],
    /// The smallest and largest share of half 1 in a ring, % (half 2 holds the rest).
    pub ring_half1_share_percent: [f64; 2],
    /// The largest turn between successive normals, before and after alignment.
    pub max_normal_turn_deg: NormalTurn,
    /// Triangles of half 1 and half 2.
    pub triangles: [usize; 2],
    /// Input triangles clipped along a plane.
    pub clipped_triangles: usize,
    /// Cut points made (shared by both halves).
    pub cut_vertices: usize,
    /// Edge-connected pieces of half 1 and half 2.
    pub pieces: [usize; 2],
}

/// The figures of `halves` (counting the pieces walks both meshes once).
pub fn stats(halves: &Halves) -> SplitStats {
    let areas = halves.areas_mm2();
    let total = areas[0] + areas[1];
    let shares =
        halves.ring_areas_mm2().iter().filter(|a| a[0] + a[1] > 0.0).map(|a| 100.0 * a[0] / (a[0] + a[1]));
    let (lo, hi) = shares.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), s| (lo.min(s), hi.max(s)));
    let (eq4, aligned) = halves.max_normal_turn_deg();
    let params = halves.params();
    SplitStats {
        angle_deg: params.angle_deg,
        mode: params.mode,
        half_areas_mm2: areas,
        half_share_percent: areas.map(|a| 100.0 * a / total),
        ring_half1_share_percent: [lo, hi],
        max_normal_turn_deg: NormalTurn { eq4, aligned },
        triangles: halves.halves().each_ref().map(|h| h.mesh().triangle_count()),
        clipped_triangles: halves.clipped_triangles(),
        cut_vertices: halves.cut_vertices(),
        pieces: halves.pieces(),
    }
}

/// `key = value` lines: parameters, areas and shares, normal turns, counts, pieces, and FNV-1a hashes of
/// the planes (at 0.001 mm and 1e-6) and of each half's source triangles.
pub fn summary(halves: &Halves) -> String {
    let s = stats(halves);
    let mut out = String::new();
    let mut line = |key: &str, value: String| {
        let _ = writeln!(out, "{key} = {value}");
    };
    let pair = |a: [f64; 2]| format!("{:.3} {:.3}", a[0], a[1]);
    line("angle_deg", format!("{:.3}", s.angle_deg));
    line("mode", format!("{:?}", s.mode).to_lowercase());
    line("triangles", format!("{} {}", s.triangles[0], s.triangles[1]));
    line("half_areas_mm2", pair(s.half_areas_mm2));
    line("half_share_percent", pair(s.half_share_percent));
    line("ring_half1_share_percent", pair(s.ring_half1_share_percent));
    line(
        "max_normal_turn_deg",
        format!("{:.3} {:.3}", s.max_normal_turn_deg.eq4, s.max_normal_turn_deg.aligned),
    );
    line("clipped_triangles", s.clipped_triangles.to_string());
    line("cut_vertices", s.cut_vertices.to_string());
    line("pieces", format!("{} {}", s.pieces[0], s.pieces[1]));
    let planes = halves.planes().iter().flat_map(|p| {
        let point = p.point_mm.to_array().map(|c| (c * 1e3).round() as i64);
        let normal = p.normal.to_array().map(|c| (c * 1e6).round() as i64);
        point.into_iter().chain(normal).chain([i64::from(p.label)])
    });
    line("planes_fnv1a64", format!("{:016x}", fnv1a64(planes.flat_map(i64::to_le_bytes))));
    for (h, half) in halves.halves().iter().enumerate() {
        let hash = fnv1a64(half.source_triangles().iter().flat_map(|t| t.to_le_bytes()));
        line(&format!("half{}_sources_fnv1a64", h + 1), format!("{hash:016x}"));
    }
    out
}
