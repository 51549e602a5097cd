//! Criterion benchmarks of the elastica kernels: element matrices, one projected leapfrog
//! step of a 100-element tube, and the static Newton solve of the 10-element elastica.
//! (Whole-scene rates: `turfsim bench forest`; contact kernels: `benches/contact.rs`.)
use criterion::{Criterion, criterion_group, criterion_main};
use std::hint::black_box;

use turfsim::integrate::EndLoads;
use turfsim::integrate::leapfrog::{StepConfig, TubeWork, advance_tube, project_to_constraints};
use turfsim::model::{ElementMatrices, ModelParams, Tube, Vec3};

fn kernels(c: &mut Criterion) {
    c.bench_function("element_matrices", |b| {
        b.iter(|| ElementMatrices::new(black_box(0.1)))
    });

    let p = ModelParams::default();
    let (n, le) = (100, 0.1);
    let mats = ElementMatrices::new(le);
    let mut tube = Tube::straight(Vec3::zeros(), Vec3::z(), n, le);
    for i in 0..=n {
        let s = i as f64 / n as f64;
        tube.q[2 * i].x = 0.5 * s * s;
        tube.q[2 * i + 1].x = 0.1 * s;
    }
    let mut work = TubeWork::default();
    project_to_constraints(
        &mut tube,
        &mats,
        p.mass_per_length_fg_per_um,
        1e-13,
        50,
        &mut work,
    )
    .unwrap();
    let cfg = StepConfig::from_params(&p);
    let ext = vec![Vec3::zeros(); tube.q.len()];
    let loads = EndLoads::default();
    c.bench_function("leapfrog_step_100_elements", |b| {
        b.iter(|| advance_tube(&mut tube, &mats, &cfg, &ext, &loads, &mut work).unwrap())
    });
    c.bench_function("elastica_newton_10_elements", |b| {
        b.iter(|| turfsim::validate::elastica(black_box(2.54), 10).unwrap())
    });
}

criterion_group!(benches, kernels);
criterion_main!(benches);
