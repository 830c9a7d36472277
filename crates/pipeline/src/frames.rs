//! The render stage as the pipeline runs it: shaded frames of chosen steps — the fly-over's two halves
//! side by side (the paper's Fig. 5) and the fly-through in both directions — and the fly-over animation.

use std::time::Instant;

use flyover_camera::{CameraPath, Frame};
use flyover_render::{Image, RenderStats, Scene, ShadeParams, render, side_by_side, summary, view_of};
use serde::Serialize;

use crate::{PipelineError, Scenes};

/// Parameters of the render stage.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RenderStageParams {
    /// Size of each view of a still frame, pixels (a fly-over frame is two views wide).
    pub frame_side: u32,
    /// Still frames per navigation, evenly spaced along the path (0: none).
    pub still_frames: usize,
    /// Frames of the fly-over animation, evenly spaced along the path (0: no animation).
    pub animation_frames: usize,
    /// Size of each view of an animation frame, pixels.
    pub animation_side: u32,
    /// How long each animation frame shows, ms.
    pub animation_delay_ms: u32,
    /// Shading.
    pub shade: ShadeParams,
    /// Which navigations get frames. Coverage measures every one whatever this says: its table compares
    /// them.
    pub navigations: FramedNavigations,
}

/// Which navigations the render stage makes frames of.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct FramedNavigations {
    /// The fly-over's stills and its animation.
    pub flyover: bool,
    /// The antegrade fly-through's stills.
    pub flythrough_antegrade: bool,
    /// The retrograde fly-through's stills.
    pub flythrough_retrograde: bool,
}

impl Default for FramedNavigations {
    /// Every navigation.
    fn default() -> Self {
        Self { flyover: true, flythrough_antegrade: true, flythrough_retrograde: true }
    }
}

impl Default for RenderStageParams {
    fn default() -> Self {
        Self {
            frame_side: 320,
            still_frames: 6,
            animation_frames: 60,
            animation_side: 160,
            animation_delay_ms: 80,
            shade: ShadeParams::default(),
            navigations: FramedNavigations::default(),
        }
    }
}

/// The navigations a still frame can show, as [`Still::navigation`] names them.
pub(crate) const STILL_NAVIGATIONS: [&str; 3] = ["flyover", "flythrough_antegrade", "flythrough_retrograde"];

/// One still frame: which navigation, at which step of its path, and the image.
#[derive(Clone, Debug)]
pub struct Still {
    /// `flyover`, `flythrough_antegrade` or `flythrough_retrograde`.
    pub navigation: &'static str,
    /// The centerline point the frame belongs to.
    pub centerline_index: usize,
    /// The image.
    pub image: Image,
    /// [`flyover_render::summary`] of its ID buffer(s), for golden files (a fly-over frame's two views one
    /// after the other).
    pub ids_summary: String,
}

/// The rendered frames and how long the casting took.
#[derive(Clone, Debug)]
pub struct Rendered {
    /// Still frames, fly-over first.
    pub stills: Vec<Still>,
    /// The fly-over animation.
    pub animation: Vec<Image>,
    /// How long each animation frame shows, ms.
    pub animation_delay_ms: u32,
    /// `stages.render`.
    pub report: RenderReport,
}

/// `stages.render` in `report.json`.
#[derive(Clone, Copy, Debug, Serialize)]
pub struct RenderReport {
    /// Still frames rendered.
    pub stills: usize,
    /// Animation frames rendered.
    pub animation_frames: usize,
    /// Primary rays cast, all frames.
    pub rays: u64,
    /// Rays per second of the casting (shading excluded).
    pub rays_per_second: f64,
    /// The stage's wall time, shading included, s.
    pub seconds: f64,
    /// Building the BVHs of the whole surface and of the halves in this run, s: shared with the coverage
    /// stage (0 when both came from the cache and no BVH was needed).
    pub bvh_seconds: f64,
    /// Whether the frames came from the cache (`seconds` is then the time to load them, and `rays` and
    /// `rays_per_second` are those of the run that rendered them).
    pub cached: bool,
}

/// Renders the chosen frames of the fly-over (against its halves) and of both fly-throughs (against the
/// whole surface).
pub(crate) fn render_frames(
    scenes: &Scenes<'_>,
    fly_over: &CameraPath,
    fly_through: &[CameraPath; 2],
    params: &RenderStageParams,
) -> Result<Rendered, PipelineError> {
    let started = Instant::now();
    let mut stats = Vec::new();
    let (whole, half_scenes) = (&scenes.whole, &scenes.halves);
    let mut shot = |scene: &Scene<'_>, frame: &Frame, side: u32| -> Result<(Image, String), PipelineError> {
        let view = view_of(&frame.camera, side, side)?;
        let r = render(scene, &view, &params.shade, None)?;
        stats.push(r.stats);
        Ok((r.image, summary(&r.ids)))
    };
    // A fly-over path holds half 1 then half 2 at each step.
    let pairs: Vec<&[Frame]> = fly_over.frames().chunks_exact(2).collect();
    let mut fly_over_frame = |pair: &[Frame], side: u32| -> Result<(Image, String), PipelineError> {
        let (left, ids_left) = shot(&half_scenes[0], &pair[0], side)?;
        let (right, ids_right) = shot(&half_scenes[1], &pair[1], side)?;
        Ok((side_by_side(&left, &right), format!("{ids_left}{ids_right}")))
    };
    let chosen = params.navigations;
    // A navigation left out gets no frames: as if its path were empty.
    let frames_of = |shown: bool, len: usize| if shown { len } else { 0 };
    let mut stills = Vec::new();
    for at in evenly_spaced(frames_of(chosen.flyover, pairs.len()), params.still_frames) {
        let (image, ids_summary) = fly_over_frame(pairs[at], params.frame_side)?;
        let centerline_index = pairs[at][0].centerline_index;
        stills.push(Still { navigation: STILL_NAVIGATIONS[0], centerline_index, image, ids_summary });
    }
    let animation = evenly_spaced(frames_of(chosen.flyover, pairs.len()), params.animation_frames)
        .map(|at| fly_over_frame(pairs[at], params.animation_side).map(|(image, _)| image))
        .collect::<Result<Vec<_>, _>>()?;
    let shown = [chosen.flythrough_antegrade, chosen.flythrough_retrograde];
    for ((&navigation, path), shown) in STILL_NAVIGATIONS[1..].iter().zip(fly_through).zip(shown) {
        let frames = path.frames();
        for at in evenly_spaced(frames_of(shown, frames.len()), params.still_frames) {
            let (image, ids_summary) = shot(whole, &frames[at], params.frame_side)?;
            let centerline_index = frames[at].centerline_index;
            stills.push(Still { navigation, centerline_index, image, ids_summary });
        }
    }
    let total = RenderStats::total(&stats);
    let report = RenderReport {
        stills: stills.len(),
        animation_frames: animation.len(),
        rays: total.rays,
        rays_per_second: total.rays_per_second,
        seconds: started.elapsed().as_secs_f64(),
        bvh_seconds: scenes.seconds,
        cached: false,
    };
    Ok(Rendered { stills, animation, animation_delay_ms: params.animation_delay_ms, report })
}

/// `count` indices spread evenly over `0..len`, first and last included (fewer when `len` is smaller).
fn evenly_spaced(len: usize, count: usize) -> impl Iterator<Item = usize> {
    let count = count.min(len);
    (0..count).map(move |k| if count == 1 { len / 2 } else { k * (len - 1) / (count - 1) })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spacing_includes_both_ends_and_never_repeats() {
        assert_eq!(evenly_spaced(10, 4).collect::<Vec<_>>(), vec![0, 3, 6, 9]);
        assert_eq!(evenly_spaced(3, 5).collect::<Vec<_>>(), vec![0, 1, 2]);
        assert_eq!(evenly_spaced(7, 1).collect::<Vec<_>>(), vec![3]);
        assert_eq!(evenly_spaced(0, 3).count(), 0);
        assert_eq!(evenly_spaced(5, 0).count(), 0);
    }
}
