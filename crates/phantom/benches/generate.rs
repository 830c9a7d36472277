//! Times `generate` on the small and the clinical presets.

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use flyover_phantom::{PhantomParams, Preset, generate};

fn small(c: &mut Criterion) {
    let params = PhantomParams::preset(Preset::Small);
    c.bench_function("generate_small", |b| b.iter(|| generate(black_box(&params)).expect("valid preset")));
}

fn clinical(c: &mut Criterion) {
    let params = PhantomParams::preset(Preset::Clinical);
    let mut group = c.benchmark_group("clinical");
    group.sample_size(10);
    group.bench_function("generate_clinical", |b| {
        b.iter(|| generate(black_box(&params)).expect("valid preset"))
    });
    group.finish();
}

criterion_group!(benches, small, clinical);
criterion_main!(benches);
