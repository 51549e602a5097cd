//! Criterion benchmarks of the force kernels and a whole step (filled in as modules land).
use criterion::{Criterion, criterion_group, criterion_main};

fn noop(c: &mut Criterion) {
    c.bench_function("element_matrices", |b| {
        b.iter(|| turfsim::model::ElementMatrices::new(std::hint::black_box(0.1)))
    });
}

criterion_group!(benches, noop);
criterion_main!(benches);
