//! Criterion benchmark of lumen segmentation (threshold, region growing, stats) on the clinical phantom.

use criterion::{Criterion, criterion_group, criterion_main};
use flyover_phantom::{PhantomParams, Preset, generate};
use flyover_volume::{SegmentParams, segment};

fn segmentation(c: &mut Criterion) {
    let mut group = c.benchmark_group("segment");
    group.sample_size(10);
    for preset in [Preset::Small, Preset::Clinical] {
        let phantom = generate(&PhantomParams::preset(preset)).expect("preset phantoms are valid");
        let params = SegmentParams::default();
        group.bench_function(format!("{preset:?}"), |b| {
            b.iter(|| segment(&phantom.scan, &params).expect("the phantom has a lumen"))
        });
    }
    group.finish();
}

criterion_group!(benches, segmentation);
criterion_main!(benches);
