//! Test support: the small phantom's surface and its passes (fly-through and both fly-over halves), and a
//! walk over their views, for the unit tests that check a method's shortcuts view by view.

use flyover_camera::{Frame, View as Shot};
use flyover_phantom::{PhantomParams, Preset};
use flyover_pipeline::{Input, StageParams, run_stages};
use flyover_render::{Scene, View, views_of};

use crate::camera::Camera;
use crate::pass::PassIndex;
use crate::{CoverageParams, Pass, Surface};

/// Runs `check` on the small phantom's surface (sampled with `params`) and its three passes: the
/// fly-through in both directions against the whole surface, and each fly-over half against that half —
/// every `step`-th view of each, 128² pixels.
#[allow(clippy::unwrap_used)]
pub(crate) fn with_small_passes(
    step: usize,
    params: &CoverageParams,
    check: impl FnOnce(&Surface<'_>, &[Pass<'_>]),
) {
    let run =
        run_stages(&Input::Phantom(PhantomParams::preset(Preset::Small)), &StageParams::default()).unwrap();
    let surface = Surface::new(&run.mesh, &run.centerline, params).unwrap();
    let whole = Scene::new(&run.mesh).unwrap();
    let halves = run.halves.halves().each_ref().map(|h| Scene::new(h.mesh()).unwrap());
    let every = |frames: Vec<&Frame>| views_of(frames.into_iter().step_by(step), 128, 128).unwrap();
    let flythrough: Vec<View> =
        run.fly_through.iter().flat_map(|p| every(p.frames().iter().collect())).collect();
    let flyover = [1, 2].map(|half| {
        every(run.fly_over.frames().iter().filter(|f| f.view == Shot::FlyOver { half }).collect())
    });
    let mut passes = vec![Pass::whole(&whole, &flythrough)];
    for (h, scene) in halves.iter().enumerate() {
        passes.push(Pass::part(scene, run.halves.halves()[h].source_triangles(), &flyover[h]));
    }
    check(&surface, &passes);
}

/// Runs `check` on every view of `passes` (over `surface`) in order, with the pass's position, the pass,
/// its index and the view's camera (with the footprint of `params`).
#[allow(clippy::unwrap_used)]
pub(crate) fn each_view(
    surface: &Surface<'_>,
    passes: &[Pass<'_>],
    params: &CoverageParams,
    mut check: impl FnMut(usize, &Pass<'_>, &PassIndex, &Camera),
) {
    for (i, pass) in passes.iter().enumerate() {
        let index = PassIndex::of(surface, pass, i).unwrap();
        for view in pass.views() {
            check(i, pass, &index, &Camera::new(view, params.max_footprint_mm2));
        }
    }
}
