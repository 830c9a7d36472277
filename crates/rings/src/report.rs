//! Figures about the rings for `report.json` ([`stats`]) and the golden-file text ([`summary`]).

use std::fmt::Write as _;

use flyover_volume::fnv1a64;
use serde::Serialize;

use crate::{GuardCounts, Rings};

/// A ring that is not one band.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
pub struct BrokenRing {
    /// Its segment label.
    pub label: u32,
    /// Edge-connected pieces.
    pub pieces: u32,
}

/// `stages.rings` of `report.json`.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct RingStats {
    /// Number of rings (segment labels on the centerline).
    pub rings: usize,
    /// Segment labels of the first and last ring.
    pub labels: [u32; 2],
    /// Triangles labelled.
    pub triangles: usize,
    /// Their total area, mm².
    pub area_mm2: f64,
    /// What the wall guard did (`null` when it was off).
    pub guard: Option<GuardCounts>,
    /// Rings that fall into two or more edge-connected pieces.
    pub broken_rings: Vec<BrokenRing>,
    /// Labels of rings without a triangle.
    pub empty_rings: Vec<u32>,
    /// Ring areas: min, 5th percentile, median, 95th percentile, max (nearest rank), mm².
    pub ring_area_mm2_quantiles: [f64; 5],
}

/// The figures of `rings`.
pub fn stats(rings: &Rings) -> RingStats {
    let table = rings.rings();
    let mut areas: Vec<f64> = table.iter().map(|r| r.area_mm2).collect();
    areas.sort_by(f64::total_cmp);
    let quantile = |q: f64| areas[((areas.len() - 1) as f64 * q).round() as usize];
    RingStats {
        rings: table.len(),
        labels: [table[0].label, table[table.len() - 1].label],
        triangles: rings.triangle_count(),
        area_mm2: table.iter().map(|r| r.area_mm2).sum(),
        guard: rings.guard(),
        broken_rings: rings
            .broken()
            .into_iter()
            .map(|(label, pieces)| BrokenRing { label, pieces })
            .collect(),
        empty_rings: rings.empty(),
        ring_area_mm2_quantiles: [0.0, 0.05, 0.5, 0.95, 1.0].map(quantile),
    }
}

/// `key = value` lines: counts, areas, guard decisions, broken and empty rings, ring-area quantiles, and
/// FNV-1a hashes of the per-ring triangle counts, the per-triangle labels and the per-triangle points.
pub fn summary(rings: &Rings) -> String {
    let s = stats(rings);
    let mut out = String::new();
    let mut line = |key: &str, value: String| {
        let _ = writeln!(out, "{key} = {value}");
    };
    line("rings", s.rings.to_string());
    line("labels", format!("{} {}", s.labels[0], s.labels[1]));
    line("triangles", s.triangles.to_string());
    line("area_mm2", format!("{:.3}", s.area_mm2));
    match s.guard {
        Some(g) => {
            line("guard", "on".to_owned());
            line("checked_triangles", g.checked_triangles.to_string());
            line("rerouted_triangles", g.rerouted_triangles.to_string());
            line("rerouted_area_mm2", format!("{:.3}", g.rerouted_area_mm2));
            line("unresolved_triangles", g.unresolved_triangles.to_string());
            line("unresolved_area_mm2", format!("{:.3}", g.unresolved_area_mm2));
        }
        None => line("guard", "off".to_owned()),
    }
    let broken: Vec<String> = s.broken_rings.iter().map(|b| format!("{}:{}", b.label, b.pieces)).collect();
    line("broken_rings", list(&broken));
    let empty: Vec<String> = s.empty_rings.iter().map(u32::to_string).collect();
    line("empty_rings", list(&empty));
    let q = s.ring_area_mm2_quantiles.map(|a| format!("{a:.3}"));
    line("ring_area_mm2_quantiles", q.join(" "));
    let words = |v: &mut dyn Iterator<Item = u64>| fnv1a64(v.flat_map(u64::to_le_bytes));
    line(
        "ring_triangles_fnv1a64",
        format!("{:016x}", words(&mut rings.rings().iter().map(|r| r.triangles as u64))),
    );
    line("labels_fnv1a64", format!("{:016x}", words(&mut rings.labels().iter().map(|&l| u64::from(l)))));
    line("points_fnv1a64", format!("{:016x}", words(&mut rings.points().iter().map(|&p| u64::from(p)))));
    out
}

fn list(items: &[String]) -> String {
    if items.is_empty() { "none".to_owned() } else { items.join(" ") }
}
