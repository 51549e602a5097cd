//! The slip of the contacts model 6's friction holds, in a compression of a real turf
//! (docs/contact.md, "Friction at the end of the step"): the test of the same name
//! (tests/friction_implicit.rs) measures it on 8 short tubes; this runs it on any relaxed
//! state, a paper turf for instance.
//!
//! `cargo run --release --example held_slip -- STATE [STRAIN] [KEY=VALUE ...]` compresses
//! the relaxed state STATE (HDF5, e.g. a campaign's `1-relax-*.ckpt`) at 3 m/s to STRAIN
//! (default 0.03) on one thread, with model keys changed by KEY=VALUE (for example
//! `friction_sweeps=16` or `time_step_us=1e-6`). Every 0.005 of strain it steps 200 more
//! times, and after each step reads every friction contact's end-of-step slip and whether
//! its friction is below the sliding threshold |f| < mu P_m phi(v_reg) (where the law's own
//! creep is below v_reg = 1 mm/s); it prints the median slip of those held contacts and of
//! all contacts, and how many steps stopped at the sweep limit.

use std::path::PathBuf;

use turfsim::contact::{ContactEngine, FrictionLaw};
use turfsim::sim::stages::{advance, nominal_strain, start_compress};
use turfsim::sim::{CompressSettings, Engine, RelaxSettings};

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
    for kv in sets {
        let (k, v) = kv.split_once('=').expect("KEY=VALUE");
        scene.params = scene.params.with_override(k, v).expect("a model key");
    }
    let p = scene.params.clone();
    println!(
        "{}: {} tubes, dt {:e} us, friction_sweeps {}, compressed at 3 m/s to strain {strain}",
        state.display(),
        scene.tubes.len(),
        p.time_step_us,
        p.friction_sweeps
    );
    let relax = RelaxSettings::default();
    let compress = CompressSettings {
        speed_um_per_us: Some(3.0),
        max_strain: strain,
        ..Default::default()
    };
    let mut engine = Engine::with_threads(ContactEngine::new(), 1);
    let mut st = start_compress(scene, &compress, Vec::new());
    let threshold = FrictionLaw::new(&p).phi(p.friction_v_reg_um_per_us);
    let v_reg = p.friction_v_reg_um_per_us;
    println!(
        "strain   held contact-steps   median slip held (mm/s)   median slip all (m/s)   steps at the sweep limit"
    );
    let mut next = 0.005;
    while !st.done {
        advance(&mut st, &relax, &compress, &mut engine, 200, &mut |_, _| {}).expect("finite");
        if nominal_strain(&st.scene) < next || st.done {
            continue;
        }
        next += 0.005;
        let (mut held, mut all, mut limited) = (Vec::new(), Vec::new(), 0);
        for _ in 0..200 {
            let step = st.stage_step;
            let rep = engine.step(&mut st.scene, step).expect("finite");
            st.stage_step += 1;
            if rep.friction_change > p.friction_tol_um_per_us {
                limited += 1;
            }
            let slips = engine.field.slips(&st.scene);
            let outcomes = &engine.field.friction_pairs().outcomes;
            for (i, s) in slips.iter().enumerate() {
                all.push(*s);
                if outcomes[i].ratio.norm() < threshold {
                    held.push(*s);
                }
            }
        }
        let m = median(held.clone());
        println!(
            "{:.4}   {:>18}   {:>23.3}   {:>21.3}   {:>6} of 200{}",
            nominal_strain(&st.scene),
            held.len(),
            m * 1e3,
            median(all),
            limited,
            if m < v_reg { "" } else { "   (above v_reg)" }
        );
    }
}
