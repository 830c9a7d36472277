//! Marching cubes on the clinical phantom (512 × 512 × 580 voxels); the phantom and its lumen are made
//! once, outside the timing.

use criterion::{Criterion, criterion_group, criterion_main};
use flyover_mesh::{MeshParams, extract_surface, stats};
use flyover_phantom::{PhantomParams, Preset, generate};
use flyover_volume::{SegmentParams, segment};

fn clinical(c: &mut Criterion) {
    let phantom = generate(&PhantomParams::preset(Preset::Clinical)).expect("clinical preset is valid");
    let lumen = segment(&phantom.scan, &SegmentParams::default()).expect("the phantom has a lumen");
    let params = MeshParams::default();
    let mesh = extract_surface(&phantom.scan, &lumen, &params).expect("the lumen has a surface");
    eprintln!("clinical phantom surface: {:?}", stats(&mesh));
    let mut group = c.benchmark_group("mesh");
    group.sample_size(10);
    group.bench_function("extract_surface_clinical", |b| {
        b.iter(|| extract_surface(&phantom.scan, &lumen, &params).expect("the lumen has a surface"))
    });
    group.bench_function("stats_clinical", |b| b.iter(|| stats(&mesh)));
    group.finish();
}

criterion_group!(benches, clinical);
criterion_main!(benches);
