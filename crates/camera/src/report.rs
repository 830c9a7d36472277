//! Figures about a camera path for `report.json` ([`stats`]) and the golden-file text ([`summary`]).

use std::fmt::Write as _;

use flyover_volume::fnv1a64;
use glam::DVec3;
use serde::Serialize;

use crate::path::turn_deg;
use crate::{CameraPath, Navigation, navigation_name};

/// One navigation's entry in `stages.camera` of `report.json`.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct CameraStats {
    /// "flyover", "flythrough_antegrade" or "flythrough_retrograde".
    pub navigation: &'static str,
    /// Frames.
    pub frames: usize,
    /// Centerline points between successive camera positions.
    pub step: usize,
    /// Vertical field of view, degrees.
    pub fov_deg: f64,
    /// Distance from each camera to its centerline point: min, median, max, mm (0 for a fly-through).
    pub elevation_mm: [f64; 3],
    /// Fly-over: the largest change of elevation between successive steps, from the raw and from the
    /// smoothed `D(p)`, mm (camera bob; 0 for a fly-through).
    pub max_elevation_step_mm: [f64; 2],
    /// The largest turn of the view direction between successive frames of one view, degrees.
    pub max_look_turn_deg: f64,
}

/// The figures of `path`.
pub fn stats(path: &CameraPath) -> CameraStats {
    let frames = path.frames();
    let mut elevation = path.elevation_mm().to_vec();
    elevation.sort_by(f64::total_cmp);
    let last = elevation.len().saturating_sub(1);
    let quantiles =
        [0.0, 0.5, 1.0].map(|q| elevation.get((last as f64 * q).round() as usize).copied().unwrap_or(0.0));
    // Fly-over frames come in pairs (half 1, half 2) per step; successive frames of one view are that
    // many apart.
    let per_step = if path.navigation() == Navigation::FlyOver { 2 } else { 1 };
    let max_step = |h: &[f64]| h.windows(2).map(|w| (w[1] - w[0]).abs()).fold(0.0, f64::max);
    let smoothed: Vec<f64> = path.elevation_mm().iter().step_by(per_step).copied().collect();
    let max_look_turn_deg = frames
        .windows(per_step + 1)
        .map(|w| turn_deg(w[0].camera.look(), w[per_step].camera.look()))
        .fold(0.0, f64::max);
    CameraStats {
        navigation: navigation_name(path.navigation()),
        frames: frames.len(),
        step: path.step(),
        fov_deg: frames.first().map_or(0.0, |f| f.camera.fov_deg()),
        elevation_mm: quantiles,
        max_elevation_step_mm: [max_step(path.raw_elevation_mm()), max_step(&smoothed)],
        max_look_turn_deg,
    }
}

/// `key = value` lines: navigation, counts, field of view, elevation quantiles and bob, the largest look
/// turn, the bounds of the camera positions, and an FNV-1a hash of positions, looks and ups at 0.001 mm
/// (and 1e-6) with the centerline indices.
pub fn summary(path: &CameraPath) -> String {
    let s = stats(path);
    let mut out = String::new();
    let mut line = |key: &str, value: String| {
        let _ = writeln!(out, "{key} = {value}");
    };
    let three = |v: [f64; 3]| format!("{:.3} {:.3} {:.3}", v[0], v[1], v[2]);
    line("navigation", s.navigation.to_owned());
    line("frames", s.frames.to_string());
    line("step", s.step.to_string());
    line("fov_deg", format!("{:.3}", s.fov_deg));
    line("elevation_mm", three(s.elevation_mm));
    line(
        "max_elevation_step_mm",
        format!("{:.3} {:.3}", s.max_elevation_step_mm[0], s.max_elevation_step_mm[1]),
    );
    line("max_look_turn_deg", format!("{:.3}", s.max_look_turn_deg));
    let positions = path.frames().iter().map(|f| f.camera.position());
    let (lo, hi) =
        positions.fold((DVec3::INFINITY, DVec3::NEG_INFINITY), |(lo, hi), p| (lo.min(p), hi.max(p)));
    if !path.frames().is_empty() {
        line("positions_bbox_mm", format!("{} {}", three(lo.to_array()), three(hi.to_array())));
    }
    let words = path.frames().iter().flat_map(|f| {
        let c = &f.camera;
        let mm = c.position().to_array().map(|x| (x * 1e3).round() as i64);
        let unit = [c.look(), c.up()].map(|v| v.to_array().map(|x| (x * 1e6).round() as i64));
        mm.into_iter().chain(unit.into_iter().flatten()).chain([f.centerline_index as i64])
    });
    line("cameras_fnv1a64", format!("{:016x}", fnv1a64(words.flat_map(i64::to_le_bytes))));
    out
}
