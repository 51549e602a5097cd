//! A compression under the paper's stick rule, watched for the overlaps that made a first
//! model-4 build blow up (docs/contact.md, "Model 4: ends stuck under the paper's rule
//! interact again"): 40 tubes of 30 elements, rho_S = 100 /um^2, alpha = pi/3, seed 2,
//! relaxed 0.05 us, compressed at 3 m/s to strain 0.15 at 2 ps.
//!
//! `cargo run --release --example stuck_pairs [-- SEED]` prints, every 0.01 of strain, the
//! tube ends on the punch, the attachments and detachments so far, and the deepest
//! node-to-chord wall distance of any pair that involves a stuck end; at the end, whether
//! the stage finished.

use turfsim::contact::{ContactConfig, ContactEngine, LjLaw, node_chord_pairs};
use turfsim::model::ModelParams;
use turfsim::sim::stages::{advance, finish, nominal_strain, start_compress, start_relax};
use turfsim::sim::{CompressSettings, Engine, RelaxSettings};
use turfsim::turf::{TurfSpec, generate};

fn main() {
    let seed: u64 = std::env::args()
        .nth(1)
        .map_or(2, |s| s.parse().expect("SEED must be an integer"));
    let params = ModelParams::default();
    let mut spec = TurfSpec::new(40, 100.0, std::f64::consts::PI / 3.0, seed);
    spec.elements_per_tube = 30;
    let (scene, _) = generate(&spec, &params).expect("generate");
    let rs = RelaxSettings {
        time_us: 0.05,
        ..Default::default()
    };
    let cs = CompressSettings {
        max_strain: 0.15,
        ..Default::default()
    };
    let mut engine = Engine::with_threads(ContactEngine::new(), 1);
    let mut st = start_relax(scene, &rs, Vec::new());
    finish(&mut st, &rs, &cs, &mut engine, &mut |_, _| {}).expect("relax");
    let mut st = start_compress(st.scene, &cs, st.snapshots);
    let law = LjLaw::new(&st.scene.params);
    let mut next = 0.01;
    while !st.done {
        if let Err(e) = advance(&mut st, &rs, &cs, &mut engine, 100, &mut |_, _| {}) {
            println!("seed {seed}: the stage failed: {e}");
            return;
        }
        let sc = &st.scene;
        let strain = nominal_strain(sc);
        if strain >= next || st.done {
            next += 0.01;
            let on: Vec<bool> = sc.tubes.iter().map(|t| t.top.on_punch()).collect();
            let deepest = node_chord_pairs(sc, &ContactConfig::default(), law.r2)
                .iter()
                .filter(|p| {
                    let top_node = p.node == sc.tubes[p.node_tube].n_elem();
                    let top_seg = p.seg + 1 == sc.tubes[p.seg_tube].n_elem();
                    (top_node && on[p.node_tube]) || (top_seg && on[p.seg_tube])
                })
                .map(|p| p.wall_um)
                .fold(f64::INFINITY, f64::min);
            println!(
                "strain {strain:.3}: {} ends on the punch, {} attachments, {} detachments, deepest pair with a stuck end {:.3} nm",
                on.iter().filter(|x| **x).count(),
                sc.diagnostics.punch_attachments,
                sc.diagnostics.punch_detachments,
                deepest * 1e3
            );
        }
    }
    println!("seed {seed}: the stage finished at step {}", st.stage_step);
}
