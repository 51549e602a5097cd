//! The slip of the contacts the implicit friction holds, in a compression of a real turf
//! (docs/contact.md, "Friction in models 7 and 8"): the test of the same name
//! (tests/friction_implicit.rs) measures it on 8 short tubes; this runs it on any relaxed
//! state, a paper turf for instance. The friction is the state's own (a state written
//! before model 7 has model 6's: no projected passes) unless KEY=VALUE changes it; model
//! 7's on such a state is `friction_projected_passes=16 friction_sweeps=1
//! friction_anderson_depth=4`, and model 8's adds `friction_linear_passes=true` (a state
//! written before model 8 runs model 7's passes).
//!
//! `cargo run --release --example held_slip -- STATE [STRAIN] [KEY=VALUE ...]` compresses
//! the relaxed state STATE (HDF5, e.g. a campaign's `1-relax-*.ckpt`) at 3 m/s to STRAIN
//! (default 0.03) on one thread, with model keys changed by KEY=VALUE (for example
//! `friction_sweeps=16` or `time_step_us=1e-6`; `rest_us=T` relaxes on for T us under
//! those keys before the punch moves). Every 0.005 of strain it steps 200 more
//! times, and after each step reads every friction contact's end-of-step slip and whether
//! its friction is below the sliding threshold |f| < mu P_m phi(v_reg) (where the law's own
//! creep is below v_reg = 1 mm/s); it prints the median slip of those held contacts and of
//! all contacts, and how many steps stopped at the sweep limit. Contact by contact (node,
//! segment) over the window it also counts the reversals of the friction force (turning by
//! more than 90 degrees from one step to the next) and the contacts below the threshold in
//! all 200 steps, with their median slip: a contact in a numerical cycle passes through
//! the threshold on its way from one bound to the other, and only these columns show it
//! (docs/contact.md, "Ending the step on the constraints"). The first window is taken
//! before the punch moves.

use std::collections::HashMap;
use std::path::PathBuf;

use turfsim::contact::{ContactEngine, FrictionLaw};
use turfsim::model::Vec3;
use turfsim::sim::stages::{advance, finish, nominal_strain, start_compress, start_relax};
use turfsim::sim::{CompressSettings, Engine, RelaxSettings};

/// One contact (node, seg) followed through a window.
#[derive(Default)]
struct Track {
    /// Steps present.
    steps: u32,
    /// Steps on which its friction force turned by more than 90 degrees.
    reversals: u32,
    /// Steps below the sliding threshold.
    held: u32,
    /// The last step's friction force, pN.
    force: Vec3,
    /// End-of-step slips, um/us.
    slips: Vec<f64>,
}

fn median(mut v: Vec<f64>) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn main() {
    let mut args = std::env::args().skip(1);
    let state = PathBuf::from(
        args.next()
            .expect("usage: held_slip STATE [STRAIN] [KEY=VALUE ...]"),
    );
    let rest: Vec<String> = args.collect();
    let (strain, sets): (f64, &[String]) = match rest.first().map(|s| s.parse::<f64>()) {
        Some(Ok(s)) => (s, &rest[1..]),
        _ => (0.03, &rest[..]),
    };
    let st = turfsim::io::read_state(&state).expect("a stage state");
    let mut scene = st.scene;
    let mut rest_us = 0.0;
    for kv in sets {
        let (k, v) = kv.split_once('=').expect("KEY=VALUE");
        if k == "rest_us" {
            rest_us = v.parse().expect("rest_us=T: a time in us");
            continue;
        }
        scene.params = scene.params.with_override(k, v).expect("a model key");
    }
    let p = scene.params.clone();
    println!(
        "{}: {} tubes, dt {:e} us, friction_sweeps {}, friction_projected_passes {}, friction_anderson_depth {}, compressed at 3 m/s to strain {strain}",
        state.display(),
        scene.tubes.len(),
        p.time_step_us,
        p.friction_sweeps,
        p.friction_projected_passes,
        p.friction_anderson_depth
    );
    let relax = RelaxSettings::default();
    let compress = CompressSettings {
        speed_um_per_us: Some(3.0),
        max_strain: strain,
        ..Default::default()
    };
    let mut engine = Engine::with_threads(ContactEngine::new(), 1);
    if rest_us > 0.0 {
        // Relax on under the changed keys before the punch moves.
        let rest = RelaxSettings {
            time_us: rest_us,
            ..Default::default()
        };
        let mut st = start_relax(scene, &rest, Vec::new());
        finish(&mut st, &rest, &compress, &mut engine, &mut |_, _| {}).expect("relaxes");
        scene = st.scene;
        println!("relaxed on for {rest_us} us");
    }
    let mut st = start_compress(scene, &compress, Vec::new());
    let threshold = FrictionLaw::new(&p).phi(p.friction_v_reg_um_per_us);
    let v_reg = p.friction_v_reg_um_per_us;
    println!(
        "strain   held contact-steps   median slip held (mm/s)   median slip all (m/s)   steps at the sweep limit   \
         contacts of all 200 steps   reversing (%)   reversals each   steadily held (%)   their median slip (mm/s)   \
         sweeps per step (all passes)"
    );
    // The first window is taken before the punch has moved (the relaxed turf at rest).
    let mut next = 0.0;
    loop {
        if next > 0.0 {
            if st.done {
                break;
            }
            advance(&mut st, &relax, &compress, &mut engine, 200, &mut |_, _| {}).expect("finite");
            if nominal_strain(&st.scene) < next || st.done {
                continue;
            }
        }
        next += 0.005;
        let (mut held, mut all, mut limited, mut sweeps) = (Vec::new(), Vec::new(), 0, 0u64);
        // Per contact (node, seg): steps present, friction reversals (the force turning by
        // more than 90 degrees from one step to the next), steps held, and its slips.
        let mut track: HashMap<(u32, u32), Track> = HashMap::new();
        for _ in 0..200 {
            let step = st.stage_step;
            let rep = engine.step(&mut st.scene, step).expect("finite");
            st.stage_step += 1;
            if rep.friction_change > p.friction_tol_um_per_us {
                limited += 1;
            }
            sweeps += rep.friction_sweeps as u64;
            let slips = engine.field.slips(&st.scene);
            let fp = engine.field.friction_pairs();
            for (i, s) in slips.iter().enumerate() {
                all.push(*s);
                let is_held = fp.outcomes[i].ratio.norm() < threshold;
                if is_held {
                    held.push(*s);
                }
                let pr = &fp.pairs[i];
                let e = track.entry((pr.node, pr.seg)).or_default();
                if e.steps > 0 && e.force.dot(&pr.warm) < 0.0 {
                    e.reversals += 1;
                }
                e.steps += 1;
                e.held += is_held as u32;
                e.force = pr.warm;
                e.slips.push(*s);
            }
        }
        let whole: Vec<_> = track.values().filter(|e| e.steps == 200).collect();
        let reversing = whole.iter().filter(|e| e.reversals > 0).count();
        let steady: Vec<_> = whole.iter().filter(|e| e.held == 200).collect();
        let steady_slip = median(
            steady
                .iter()
                .flat_map(|e| e.slips.iter().copied())
                .collect(),
        );
        let m = median(held.clone());
        println!(
            "{:.4}   {:>18}   {:>23.3}   {:>21.3}   {:>6} of 200   {:>25}   {:>13.1}   {:>14.1}   {:>17.1}   {:>24.3}   {:>28.2}{}",
            nominal_strain(&st.scene),
            held.len(),
            m * 1e3,
            median(all),
            limited,
            whole.len(),
            100.0 * reversing as f64 / whole.len().max(1) as f64,
            median(whole.iter().map(|e| e.reversals as f64).collect()),
            100.0 * steady.len() as f64 / whole.len().max(1) as f64,
            steady_slip * 1e3,
            sweeps as f64 / 200.0,
            if m < v_reg { "" } else { "   (above v_reg)" }
        );
    }
}
