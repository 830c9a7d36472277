//! Coverage on the clinical phantom: fly-through cameras every 1 mm along the true centerline, both
//! directions, by the ID-buffer method (and the surface preparation). The phantom, its surface and the
//! scene are made once, outside the timing.

use std::time::Instant;

use criterion::{Criterion, criterion_group, criterion_main};
use flyover_coverage::{CoverageParams, Method, Pass, Surface, measure_coverage};
use flyover_mesh::{MeshParams, extract_surface};
use flyover_phantom::{PhantomParams, Preset, generate};
use flyover_render::{Scene, View};
use flyover_volume::{SegmentParams, segment};

#[path = "../tests/common/flight.rs"]
mod flight;

/// Image side of the bench's views, pixels (90° square views).
const SIDE: u32 = 128;

fn clinical(c: &mut Criterion) {
    let phantom = generate(&PhantomParams::preset(Preset::Clinical)).expect("clinical preset is valid");
    let lumen = segment(&phantom.scan, &SegmentParams::default()).expect("the phantom has a lumen");
    let mesh =
        extract_surface(&phantom.scan, &lumen, &MeshParams::default()).expect("the lumen has a surface");
    let centerline = flight::truth_centerline(&phantom.truth);
    let params = CoverageParams::default();
    let surface = Surface::new(&mesh, &centerline, &params).expect("the surface samples");
    let scene = Scene::new(&mesh).expect("the mesh has triangles");
    let flythrough = |ante: &[View], retro: &[View]| {
        let a = measure_coverage(&surface, &[Pass::whole(&scene, ante)], Method::IdBuffer).expect("coverage");
        let r =
            measure_coverage(&surface, &[Pass::whole(&scene, retro)], Method::IdBuffer).expect("coverage");
        let both = a.union(&r).expect("same surface");
        [a.percent(), r.percent(), both.percent()]
    };
    eprintln!("clinical: {} triangles, {} samples", mesh.triangle_count(), surface.sample_count());
    // How much the view spacing matters, once, before the timed 1 mm flight.
    for step_mm in [5.0, 1.0] {
        let [ante, retro] = flight::flythrough(&centerline, step_mm, SIDE);
        let start = Instant::now();
        let percents = flythrough(&ante, &retro);
        eprintln!(
            "views every {step_mm} mm ({} each way, {SIDE}² at 90°): fly-through antegrade / retrograde / both \
             {percents:.2?} % in {:.2} s",
            ante.len(),
            start.elapsed().as_secs_f64()
        );
    }
    let [ante, retro] = flight::flythrough(&centerline, 1.0, SIDE);
    let mut group = c.benchmark_group("coverage");
    group.sample_size(10);
    group.bench_function("surface_clinical", |b| {
        b.iter(|| Surface::new(&mesh, &centerline, &params).expect("the surface samples"))
    });
    group.bench_function("flythrough_both_directions_clinical", |b| b.iter(|| flythrough(&ante, &retro)));
    group.finish();
}

criterion_group!(benches, clinical);
criterion_main!(benches);
