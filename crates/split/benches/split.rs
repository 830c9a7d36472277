//! Times [`split`] on the clinical phantom (about 1.1 million triangles); the phantom, its surface,
//! centerline and rings are built once, outside the timing.

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use flyover_centerline::{CenterlineParams, distance_field, extract_centerline};
use flyover_mesh::{MeshParams, extract_surface};
use flyover_phantom::{PhantomParams, Preset, generate};
use flyover_rings::{RingParams, assign_rings};
use flyover_split::{SplitParams, split};
use flyover_volume::{SegmentParams, segment};

fn clinical(c: &mut Criterion) {
    let phantom = generate(&PhantomParams::preset(Preset::Clinical)).expect("the clinical preset is valid");
    let lumen = segment(&phantom.scan, &SegmentParams::default()).expect("the phantom's lumen segments");
    let field = distance_field(&lumen).expect("the phantom's lumen has a distance field");
    let centerline =
        extract_centerline(&field, &CenterlineParams::default()).expect("the phantom has a centerline");
    let mesh =
        extract_surface(&phantom.scan, &lumen, &MeshParams::default()).expect("the phantom has a surface");
    let rings = assign_rings(&mesh, &centerline, &field, &RingParams::default()).expect("valid inputs");

    let mut group = c.benchmark_group("clinical");
    group.sample_size(10);
    group.bench_function("split", |b| {
        b.iter(|| {
            split(black_box(&mesh), &centerline, &rings, &SplitParams::default()).expect("valid inputs")
        })
    });
    group.finish();
}

criterion_group!(benches, clinical);
criterion_main!(benches);
