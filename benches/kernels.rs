//! Criterion benchmarks of the elastica kernels: element matrices, one projected leapfrog
//! step of a 100-element tube, and the static Newton solve of the 10-element elastica.
//! (Whole-scene rates: `turfsim bench forest`; contact kernels: `benches/contact.rs`.)
use criterion::{Criterion, criterion_group, criterion_main};
use std::hint::black_box;

use turfsim::integrate::EndLoads;
use turfsim::integrate::leapfrog::{StepConfig, advance_tube};
use turfsim::model::{ElementMatrices, ModelParams, Vec3};

fn kernels(c: &mut Criterion) {
    c.bench_function("element_matrices", |b| {
        b.iter(|| ElementMatrices::new(black_box(0.1)))
    });

    let p = ModelParams::default();
    let (mut tube, mats, mut work) = turfsim::validate::bench::bent_tube(100, &p).unwrap();
    let cfg = StepConfig::from_params(&p);
    let ext = vec![Vec3::zeros(); tube.q.len()];
    let loads = EndLoads::default();
    let mut step = 0u64;
    c.bench_function("leapfrog_step_100_elements", |b| {
        b.iter(|| {
            step += 1;
            advance_tube(&mut tube, &mats, &cfg, &ext, &loads, &mut work, step).unwrap()
        })
    });
    c.bench_function("elastica_newton_10_elements", |b| {
        b.iter(|| turfsim::validate::elastica(black_box(2.54), 10).unwrap())
    });
}

criterion_group!(benches, kernels);
criterion_main!(benches);
