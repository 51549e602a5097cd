//! Criterion benchmarks of the contact module: one force evaluation (list reused) on a
//! forest of 50 tubes x 100 elements of 0.1 um at 50 seeds/um^2, on 1 and 2 threads; a
//! neighbour-list rebuild; the chord against the cubic closest-point kernel; and the friction
//! law's power x^0.1 three ways (the host C library's `powf`, the `libm` crate's `pow`,
//! `detmath::PowFixed`), 4096 sliding speeds per iteration.
use std::hint::black_box;
use std::time::Instant;

use criterion::{Criterion, criterion_group, criterion_main};
use turfsim::contact::geom::{closest_on_cubic, image_shift, point_segment_dist2, shifted};
use turfsim::contact::list::Layout;
use turfsim::contact::synth::{Shape, forest, randomize_velocities, zero_forces};
use turfsim::contact::{ContactEngine, LjLaw};
use turfsim::model::{Scene, Vec3};

fn scenes() -> Vec<(&'static str, Scene)> {
    let mut out = Vec::new();
    for (name, shape) in [
        ("tilted", Shape::Tilted { max_tilt_rad: 0.3 }),
        (
            "walk",
            Shape::Walk {
                half_angle_rad: 0.3,
            },
        ),
    ] {
        let mut s = forest(50, 100, 0.1, 50.0, shape, 2024);
        randomize_velocities(&mut s, 1.0, 7);
        out.push((name, s));
    }
    out
}

fn evaluation(c: &mut Criterion) {
    for (name, scene) in scenes() {
        let mut forces = zero_forces(&scene);
        let rep = ContactEngine::new().compute(&scene, &mut forces);
        eprintln!(
            "{name}: {} nodes, {} interactions within r2, {} capped",
            scene.tubes.iter().map(|t| t.n_nodes()).sum::<usize>(),
            rep.interactions,
            rep.capped
        );
        for threads in [1, 2] {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            let mut engine = ContactEngine::new();
            engine.compute(&scene, &mut forces);
            // The loop runs inside the pool (criterion itself is not Send), as the stepper
            // will: no per-evaluation pool entry cost is measured.
            c.bench_function(&format!("contact_eval/{name}/{threads}t"), |b| {
                b.iter_custom(|iters| {
                    pool.install(|| {
                        let t0 = Instant::now();
                        for _ in 0..iters {
                            let r = engine.compute(black_box(&scene), &mut forces);
                            assert!(!r.list_rebuilt);
                        }
                        t0.elapsed()
                    })
                })
            });
            c.bench_function(&format!("contact_rebuild+eval/{name}/{threads}t"), |b| {
                b.iter_custom(|iters| {
                    pool.install(|| {
                        let t0 = Instant::now();
                        for _ in 0..iters {
                            engine.invalidate();
                            black_box(engine.compute(black_box(&scene), &mut forces));
                        }
                        t0.elapsed()
                    })
                })
            });
        }
    }
}

fn chord_vs_cubic(c: &mut Criterion) {
    let scene = forest(
        50,
        100,
        0.1,
        50.0,
        Shape::Arc {
            curvature_per_um: 0.3,
            max_tilt_rad: 0.3,
        },
        99,
    );
    let mut engine = ContactEngine::new();
    engine.compute(&scene, &mut zero_forces(&scene));
    let layout = Layout::new(&scene);
    let law = LjLaw::new(&scene.params);
    let d = scene.params.outer_diameter_um;
    // (node position, element blocks at the node's image, element length)
    let mut pairs: Vec<(Vec3, [Vec3; 4], f64)> = Vec::new();
    for (g, s) in engine.candidate_pairs() {
        let (ta, tb) = (layout.node_tube[g] as usize, layout.node_tube[s] as usize);
        let a = scene.tubes[ta].pos(g - layout.start[ta]);
        let tube = &scene.tubes[tb];
        let e = s - layout.start[tb];
        let sh = image_shift((tube.pos(e) + tube.pos(e + 1)) * 0.5, a, scene.cell);
        let mut b = tube.element(e);
        b[0] = shifted(b[0], sh);
        b[2] = shifted(b[2], sh);
        pairs.push((a, b, tube.elem_len));
    }
    // What the cubic would change, on the pairs inside the cut-off with both r >= r_min.
    let (mut n, mut max_dr, mut max_dp) = (0, 0.0f64, 0.0f64);
    for (a, b, le) in &pairs {
        let rc = point_segment_dist2(*a, b[0], b[2]).sqrt() - d;
        let t0 = ((a - b[0]).dot(&(b[2] - b[0])) / (b[2] - b[0]).norm_squared()).clamp(0.0, 1.0);
        let ru = (a - closest_on_cubic(*a, b, *le, t0).1).norm() - d;
        if rc < law.r2 && ru < law.r2 && rc >= law.r_min && ru >= law.r_min {
            n += 1;
            max_dr = max_dr.max((rc - ru).abs());
            max_dp = max_dp.max((law.eval(rc).force - law.eval(ru).force).abs());
        }
    }
    eprintln!(
        "arc forest: {} candidate pairs; {n} in [r_min, r2): max |dr| {:.4} nm, max |dP| {:.0} pN",
        pairs.len(),
        max_dr * 1e3,
        max_dp
    );
    c.bench_function("closest_point/chord", |bch| {
        bch.iter(|| {
            let mut acc = 0.0;
            for (a, b, _) in &pairs {
                acc += point_segment_dist2(black_box(*a), b[0], b[2]);
            }
            acc
        })
    });
    c.bench_function("closest_point/cubic", |bch| {
        bch.iter(|| {
            let mut acc = 0.0;
            for (a, b, le) in &pairs {
                let e = b[2] - b[0];
                let t0 = ((a - b[0]).dot(&e) / e.norm_squared()).clamp(0.0, 1.0);
                acc += (closest_on_cubic(black_box(*a), b, *le, t0).1 - a).norm_squared();
            }
            acc
        })
    });
    eprintln!("(divide the closest_point times by {} pairs)", pairs.len());
}

/// The friction power over speeds spread like a turf's sliding speeds (1e-3 to 1e2 um/us).
#[allow(clippy::disallowed_methods)]
fn friction_power(c: &mut Criterion) {
    let mut s: u64 = 0x9E37_79B9_7F4A_7C15;
    let xs: Vec<f64> = (0..4096)
        .map(|_| {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            let u = (s >> 11) as f64 / (1u64 << 53) as f64;
            turfsim::detmath::pow(10.0, -3.0 + 5.0 * u)
        })
        .collect();
    let table = turfsim::detmath::PowFixed::new(0.1);
    let mut g = c.benchmark_group("friction_power_4096");
    g.bench_function("host_powf", |b| {
        b.iter(|| black_box(&xs).iter().map(|x| x.powf(0.1)).sum::<f64>())
    });
    g.bench_function("libm_pow", |b| {
        b.iter(|| {
            black_box(&xs)
                .iter()
                .map(|&x| libm::pow(x, 0.1))
                .sum::<f64>()
        })
    });
    g.bench_function("pow_fixed", |b| {
        b.iter(|| black_box(&xs).iter().map(|&x| table.eval(x)).sum::<f64>())
    });
    g.finish();
}

criterion_group!(benches, evaluation, chord_vs_cubic, friction_power);
criterion_main!(benches);
