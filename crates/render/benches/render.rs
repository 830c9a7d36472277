//! Ray casting on the clinical phantom's surface: BVH build, and 512 × 512 fly-through views along the true
//! centerline. The phantom, its lumen and its mesh are made once, outside the timing.

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use flyover_render::{Scene, ShadeParams, cast_views, render};

mod support;

/// Views cast per iteration.
const VIEWS: usize = 8;

fn clinical(c: &mut Criterion) {
    let (truth, mesh) = support::clinical_mesh();
    let views = support::centerline_views(&truth, VIEWS, 512, 512);
    let scene = Scene::new(&mesh).expect("the clinical mesh has area");
    let (_, stats) = cast_views(&scene, &views);
    eprintln!("clinical mesh: {} triangles; one pass: {stats:?}", mesh.triangle_count());

    let mut group = c.benchmark_group("render");
    group.sample_size(10);
    group.bench_function("scene_build_clinical", |b| b.iter(|| Scene::new(&mesh).expect("as above")));
    let rays: u64 = views.iter().map(|v| v.pixel_count() as u64).sum();
    group.throughput(Throughput::Elements(rays));
    group.bench_function("cast_8_views_512_clinical", |b| b.iter(|| cast_views(&scene, &views)));
    group.throughput(Throughput::Elements(rays / VIEWS as u64));
    let params = ShadeParams::default();
    group.bench_function("render_1_view_512_clinical", |b| {
        b.iter(|| render(&scene, &views[0], &params, None).expect("valid parameters"))
    });
    group.finish();
}

criterion_group!(benches, clinical);
criterion_main!(benches);
