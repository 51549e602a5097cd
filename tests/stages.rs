//! A stage's result does not depend on how its run is cut into `advance` calls (the
//! campaign engine calls it once per checkpoint chunk): the same series, the same sampled
//! constraint residuals, the same content hash. Until turfsim-model/2 the worst residual
//! since the last sample restarted at every call, so chunks that were not multiples of the
//! sampling interval changed the `constraint_residual` column; it now lives in the state.

use turfsim::contact::ContactEngine;
use turfsim::io::state_content_hash;
use turfsim::model::ModelParams;
use turfsim::sim::stages::{advance, start_compress, start_relax};
use turfsim::sim::{CompressSettings, Engine, RelaxSettings, StageState};
use turfsim::turf::{TurfSpec, generate};

fn settings() -> (RelaxSettings, CompressSettings) {
    let relax = RelaxSettings {
        time_us: 300.0 * ModelParams::default().time_step_us,
        sample_every: 25,
        ..Default::default()
    };
    let compress = CompressSettings {
        max_strain: 0.004,
        sample_every: 20,
        ..Default::default()
    };
    (relax, compress)
}

/// A generated turf of `tubes` x `elements` (rho_S = 50 /um^2, alpha = pi/3).
fn turf(tubes: usize, elements: usize, seed: u64) -> turfsim::model::Scene {
    let mut spec = TurfSpec::new(tubes, 50.0, std::f64::consts::PI / 3.0, seed);
    spec.elements_per_tube = elements;
    generate(&spec, &ModelParams::default()).unwrap().0
}

/// Run a stage to its end in chunks of `chunk` steps (u64::MAX: one call).
fn run(st: StageState, chunk: u64) -> StageState {
    run_on(
        st,
        chunk,
        &mut Engine::new(ContactEngine::new()),
        &mut |_, _| {},
    )
}

/// [`run`] on a given engine, with a progress callback.
fn run_on(
    mut st: StageState,
    chunk: u64,
    engine: &mut Engine<ContactEngine>,
    progress: &mut dyn FnMut(u64, u64),
) -> StageState {
    let (relax, compress) = settings();
    while !st.done {
        advance(&mut st, &relax, &compress, engine, chunk, progress).unwrap();
    }
    st
}

#[test]
fn chunked_stages_give_the_bits_of_an_uncut_run() {
    let scene = turf(16, 12, 7);
    let (relax, compress) = settings();

    let whole = run(start_relax(scene.clone(), &relax, Vec::new()), u64::MAX);
    // 7 and 13 divide neither sampling interval, 8 is the model's refactorisation interval.
    // (One engine serves all chunks here, so its factor of J survives between calls; a
    // campaign resumed from a checkpoint starts a new engine, which is why checkpoints must
    // fall on multiples of the refactorisation interval.)
    for chunk in [7, 8, 13] {
        let cut = run(start_relax(scene.clone(), &relax, Vec::new()), chunk);
        assert_eq!(cut.series.len(), whole.series.len());
        for (a, b) in cut.series.iter().zip(&whole.series) {
            assert_eq!(
                a.constraint_residual.to_bits(),
                b.constraint_residual.to_bits(),
                "chunk {chunk}: residual sampled at t = {} us",
                a.time
            );
        }
        assert_eq!(
            state_content_hash(&cut),
            state_content_hash(&whole),
            "relax in chunks of {chunk}"
        );
    }
    // The residual column is a real measurement: positive and within the tolerance.
    let tol = ModelParams::default().constraint_tol;
    assert!(
        whole
            .series
            .iter()
            .all(|s| s.constraint_residual > 0.0 && s.constraint_residual <= tol),
        "{:?}",
        whole
            .series
            .iter()
            .map(|s| s.constraint_residual)
            .collect::<Vec<_>>()
    );

    let c_whole = run(
        start_compress(whole.scene.clone(), &compress, Vec::new()),
        u64::MAX,
    );
    assert!(c_whole.series.len() >= 3, "compression reached the turf");
    let c_cut = run(
        start_compress(whole.scene.clone(), &compress, Vec::new()),
        13,
    );
    assert_eq!(state_content_hash(&c_cut), state_content_hash(&c_whole));
}

/// `advance` runs the steps between two samples inside the engine's own thread pool (one
/// hand-over per sample, not per step). Whether the engine has its own pool, with one or two
/// threads, and however the run is cut, the state has the same bits, and `progress` is
/// still called once per sample, outside the pool, at the sample's step.
#[test]
fn stages_inside_an_own_pool_give_the_bits_of_the_global_pool_and_report_every_sample() {
    let scene = turf(12, 10, 3);
    let (relax, _) = settings();
    let whole = run(start_relax(scene.clone(), &relax, Vec::new()), u64::MAX);
    for (threads, chunk) in [(1, u64::MAX), (2, u64::MAX), (2, 7)] {
        let mut engine = Engine::with_threads(ContactEngine::new(), threads);
        let mut calls = Vec::new();
        let st = run_on(
            start_relax(scene.clone(), &relax, Vec::new()),
            chunk,
            &mut engine,
            &mut |step, _| calls.push(step),
        );
        assert_eq!(
            state_content_hash(&st),
            state_content_hash(&whole),
            "{threads} threads, chunks of {chunk}"
        );
        let sampled: Vec<u64> = (1..=st.series.len() as u64)
            .map(|k| (k * relax.sample_every).min(st.stage_steps_total))
            .collect();
        assert_eq!(calls, sampled, "{threads} threads, chunks of {chunk}");
        // The whole relaxation (300 steps, 0.6 ns) is within the warm-up: each of its
        // steps is `relax_warmup_substeps` engine steps (docs/model.md).
        let p = &scene.params;
        assert!(relax.time_us < p.relax_warmup_us);
        let k = p.relax_warmup_substeps;
        assert_eq!(engine.counters.steps, st.stage_step * k);
        assert_eq!(engine.counters.tube_steps, st.stage_step * k * 12);
        assert!(engine.counters.iterations >= engine.counters.tube_steps);
    }
}

/// Issue 31 item 1, at a reduced size: what a wide cell does differently runs to the same
/// bits. A 2 x 2 paper-cell footprint (200 tubes at rho_S = 50 /um^2, short tubes so that
/// the test is small) with friction colours solved in parallel in tasks of 3 contacts
/// (by default only colours of 4,096 contacts, cells of thousands of tubes, are), on two
/// threads, and its compression cut by a checkpoint written to HDF5 and resumed by a new
/// engine, ends with the content hash of the default engine's uncut run on one thread.
#[test]
fn a_wide_cell_solved_in_parallel_colours_and_resumed_from_a_checkpoint_gives_the_same_bits() {
    use turfsim::contact::{ColourSplit, ContactConfig};
    let scene = turf(200, 8, 5);
    let (relax, compress) = settings();
    let split = || {
        ContactEngine::with_config(ContactConfig {
            colour_split: ColourSplit {
                parallel_from: 1,
                chunk: 3,
            },
            ..Default::default()
        })
    };
    // The reference: the default engine, one thread, each stage in one call.
    let mut reference = Engine::with_threads(ContactEngine::new(), 1);
    let relaxed = run_on(
        start_relax(scene.clone(), &relax, Vec::new()),
        u64::MAX,
        &mut reference,
        &mut |_, _| {},
    );
    let whole = run_on(
        start_compress(relaxed.scene.clone(), &compress, Vec::new()),
        u64::MAX,
        &mut reference,
        &mut |_, _| {},
    );
    assert!(
        reference.counters.friction_contacts > 0,
        "the wide cell has friction contacts"
    );
    assert!(whole.series.len() >= 3, "compression reached the turf");

    // Parallel colours on two threads, relaxation uncut.
    let mut engine = Engine::with_threads(split(), 2);
    let r2 = run_on(
        start_relax(scene, &relax, Vec::new()),
        u64::MAX,
        &mut engine,
        &mut |_, _| {},
    );
    assert_eq!(state_content_hash(&r2), state_content_hash(&relaxed));
    // Compression: 16 steps (a multiple of the refactorisation interval), a checkpoint,
    // then a new engine from the file to the end.
    let mut st = start_compress(r2.scene, &compress, Vec::new());
    advance(&mut st, &relax, &compress, &mut engine, 16, &mut |_, _| {}).unwrap();
    assert!(!st.done && st.stage_step == 16);
    let dir = tempfile::tempdir().unwrap();
    let ckpt = dir.path().join("c.ckpt");
    turfsim::io::write_state_atomic(&ckpt, &st).unwrap();
    let back = turfsim::io::read_state(&ckpt).unwrap();
    assert_eq!(state_content_hash(&back), state_content_hash(&st));
    let mut fresh = Engine::with_threads(split(), 2);
    let resumed = run_on(back, u64::MAX, &mut fresh, &mut |_, _| {});
    assert!(
        fresh.counters.friction_contacts > 0,
        "the resumed compression solves friction colours in parallel"
    );
    assert_eq!(
        state_content_hash(&resumed),
        state_content_hash(&whole),
        "parallel colours, two threads, resumed from a checkpoint"
    );
}
