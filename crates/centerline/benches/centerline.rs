//! Times the distance field and the centerline on the clinical phantom (512 × 512 × 580 voxels of
//! 0.74 × 0.74 × 0.75 mm); the phantom is generated and segmented once, outside the timing.

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use flyover_centerline::{CenterlineParams, distance_field, extract_centerline};
use flyover_phantom::{PhantomParams, Preset, generate};
use flyover_volume::{SegmentParams, segment};

fn clinical(c: &mut Criterion) {
    let phantom = generate(&PhantomParams::preset(Preset::Clinical)).expect("the clinical preset is valid");
    let lumen = segment(&phantom.scan, &SegmentParams::default()).expect("the phantom's lumen segments");
    let field = distance_field(&lumen).expect("the phantom's lumen has a distance field");
    let params = CenterlineParams::default();

    let mut group = c.benchmark_group("clinical");
    group.sample_size(10);
    group.bench_function("distance_field", |b| {
        b.iter(|| distance_field(black_box(&lumen)).expect("as above"))
    });
    group.bench_function("extract_centerline", |b| {
        b.iter(|| extract_centerline(black_box(&field), &params).expect("the phantom has a centerline"))
    });
    group.bench_function("distance_field_and_centerline", |b| {
        b.iter(|| {
            let field = distance_field(black_box(&lumen)).expect("as above");
            extract_centerline(&field, &params).expect("as above")
        })
    });
    group.finish();
}

criterion_group!(benches, clinical);
criterion_main!(benches);
