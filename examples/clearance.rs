//! Clearance of generated turfs in the contact's own geometry, and what the first steps of
//! relaxation do with it (docs/turf.md, "Overlaps").
//!
//! `cargo run --release --example clearance -- CAMPAIGN.toml [ID_PREFIX ...] [--steps N]
//! [--every K]`: for each job of the campaign (or those whose id starts with a prefix):
//! generation time and report, the distribution of node-to-chord wall distances
//! (`contact::node_chord_pairs`, the force evaluation's geometry) with the closest pairs,
//! then N relaxation steps (default 0) on one thread, printing every K steps (default 100)
//! the capped evaluations, the closest pair, the kinetic energy and the fastest node, and
//! the error if a step fails. `--detail STEP`: from that step on, every step, with the pairs
//! closer than 1.1 nm; `--r-min-nm R`: another start of the law's linear branch (same turf).

use std::path::Path;
use std::time::Instant;

use turfsim::campaign::physics::{relax_settings, turf_spec};
use turfsim::campaign::spec::CampaignSpec;
use turfsim::contact::geom::closest_on_cubic;
use turfsim::contact::synth::zero_forces;
use turfsim::contact::{ContactConfig, ContactEngine, LjLaw, NodeChordPair, node_chord_pairs};
use turfsim::model::{Scene, Vec3};
use turfsim::sim::Engine;
use turfsim::sim::stages::{advance, start_relax};
use turfsim::turf::generate;

/// Largest |cubic(xi) - chord(xi)| over an element (sampled), um.
fn sagitta(scene: &Scene, tube: usize, e: usize) -> f64 {
    let t = &scene.tubes[tube];
    let (p0, p1) = (t.pos(e), t.pos(e + 1));
    (1..16)
        .map(|k| {
            let xi = k as f64 / 16.0;
            (t.eval(e, xi).0 - (p0 + (p1 - p0) * xi)).norm()
        })
        .fold(0.0, f64::max)
}

/// Wall distance of the pair's node to the segment's cubic centre line, um.
fn cubic_wall(scene: &Scene, p: &NodeChordPair) -> f64 {
    let a = scene.tubes[p.node_tube].pos(p.node);
    let b = &scene.tubes[p.seg_tube];
    let mut blocks = b.element(p.seg);
    let mid = 0.5 * (blocks[0] + blocks[2]);
    let kx = ((mid.x - a.x) / scene.cell[0]).round() * scene.cell[0];
    let ky = ((mid.y - a.y) / scene.cell[1]).round() * scene.cell[1];
    for k in [0, 2] {
        blocks[k] -= Vec3::new(kx, ky, 0.0);
    }
    let (_, c) = closest_on_cubic(a, &blocks, b.elem_len, p.t);
    (a - c).norm() - scene.params.outer_diameter_um
}

/// "node tube:node - segment tube:segment, t" of a pair.
fn label(p: &NodeChordPair) -> String {
    format!(
        "{}:{} - {}:{} t {:.3}",
        p.node_tube, p.node, p.seg_tube, p.seg, p.t
    )
}

fn distribution(scene: &Scene, law: &LjLaw, label: &str) -> Vec<NodeChordPair> {
    let mut pairs = node_chord_pairs(scene, &ContactConfig::default(), law.r2);
    pairs.sort_by(|a, b| a.wall_um.total_cmp(&b.wall_um));
    let below = |r: f64| pairs.iter().filter(|p| p.wall_um < r).count();
    let r_eq = law.r_eq();
    println!(
        "{label}: {} node-chord pairs inside r2; min wall {:.4} nm; below r_min {}; below 1.2 nm {}; below r_eq {}; below r0 {}",
        pairs.len(),
        pairs.first().map_or(f64::NAN, |p| p.wall_um * 1e3),
        below(law.r_min),
        below(1.2e-3),
        below(r_eq),
        below(law.r0),
    );
    pairs
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let mut steps = 0u64;
    let mut every = 100u64;
    let mut detail = u64::MAX;
    let mut r_min_nm: Option<f64> = None;
    let mut rest = Vec::new();
    let mut it = args.iter();
    while let Some(a) = it.next() {
        match a.as_str() {
            "--steps" => steps = it.next().expect("--steps N").parse().expect("N"),
            "--every" => every = it.next().expect("--every K").parse().expect("K"),
            "--detail" => detail = it.next().expect("--detail STEP").parse().expect("STEP"),
            "--r-min-nm" => {
                r_min_nm = Some(it.next().expect("--r-min-nm R").parse().expect("R"));
            }
            _ => rest.push(a.clone()),
        }
    }
    let spec = CampaignSpec::from_file(Path::new(&rest[0])).expect("campaign file");
    let prefixes = &rest[1..];
    for job in &spec.jobs {
        let id = &job.identity.id;
        if !prefixes.is_empty() && !prefixes.iter().any(|p| id.starts_with(p.as_str())) {
            continue;
        }
        let mut jp = job.params.clone();
        if let Some(r) = r_min_nm {
            // Not part of the turf seed: same turf, another capping distance.
            jp.model.lj_r_min_um = r * 1e-3;
        }
        let jp = &jp;
        println!(
            "\n== job {} rho_S {} alpha {} deg realization {}",
            &id[..12],
            jp.seed_density_per_um2,
            jp.cone_angle_deg,
            jp.realization
        );
        let spec = turf_spec(jp);
        println!("turf seed {}", spec.seed);
        let t0 = Instant::now();
        let (scene, rep) = match generate(&spec, &jp.model) {
            Ok(x) => x,
            Err(e) => {
                println!("generation failed: {e}");
                continue;
            }
        };
        println!(
            "generated in {:.2} s: redraws {} (max/tube {}), repaired {}, max push {:.1} nm, seeds relocated {}, min tube distance {:.4} nm (sub-chords)",
            t0.elapsed().as_secs_f64(),
            rep.redraws_total,
            rep.redraws_max_per_tube,
            rep.tubes_repaired,
            rep.max_repair_push_um * 1e3,
            rep.seeds_relocated,
            rep.min_tube_distance_um * 1e3
        );
        let law = LjLaw::new(&jp.model);
        let pairs = distribution(&scene, &law, "step 0");
        let mut f = zero_forces(&scene);
        let r0 = ContactEngine::new().compute(&scene, &mut f);
        let fmax = f
            .iter()
            .flat_map(|t| t.iter().step_by(2))
            .map(|v| v.norm())
            .fold(0.0, f64::max);
        println!(
            "step 0 contact: LJ energy {:.4e} aJ, capped evaluations {}, largest node force {:.4e} pN",
            r0.lj_energy, r0.capped, fmax
        );
        for p in pairs.iter().take(12) {
            println!(
                "  {:<22} wall: chord {:.4} nm, cubic {:.4} nm; sagitta {:.3} nm; z {:.3} um",
                label(p),
                p.wall_um * 1e3,
                cubic_wall(&scene, p) * 1e3,
                sagitta(&scene, p.seg_tube, p.seg) * 1e3,
                scene.tubes[p.node_tube].pos(p.node).z,
            );
        }
        if steps == 0 {
            continue;
        }
        let mut st = start_relax(scene, &relax_settings(jp), Vec::new());
        let mut engine = Engine::with_threads(ContactEngine::new(), 1);
        let rs = relax_settings(jp);
        let cs = Default::default();
        let t1 = Instant::now();
        let mut capped_before = 0;
        while st.stage_step < steps {
            let chunk = if st.stage_step >= detail {
                1
            } else {
                every.min(detail - st.stage_step)
            };
            let r = advance(&mut st, &rs, &cs, &mut engine, chunk, &mut |_, _| {});
            let sc = &st.scene;
            let (mut vmax, mut at) = (0.0f64, (0, 0));
            for (ti, t) in sc.tubes.iter().enumerate() {
                for k in 0..t.n_nodes() {
                    let v = t.v[2 * k].norm();
                    if v > vmax {
                        vmax = v;
                        at = (ti, k);
                    }
                }
            }
            let close = node_chord_pairs(sc, &ContactConfig::default(), law.r2);
            let min = close
                .iter()
                .min_by(|a, b| a.wall_um.total_cmp(&b.wall_um))
                .copied();
            let below = close.iter().filter(|p| p.wall_um < law.r_min).count();
            // Kinetic energy of the last step (the series' instantaneous value).
            let ke = st.series.last().map_or(f64::NAN, |s| s.kinetic_energy);
            println!(
                "step {:>6}: capped +{:<5} pairs<r_min {:<3} min wall {:>8.4} nm {}  KE {:.3e} aJ  vmax {:.3e} um/us at {}:{}",
                st.stage_step,
                sc.diagnostics.lj_capped - capped_before,
                below,
                min.map_or(f64::NAN, |p| p.wall_um * 1e3),
                min.map_or(String::new(), |p| format!("({})", label(&p))),
                ke,
                vmax,
                at.0,
                at.1
            );
            capped_before = sc.diagnostics.lj_capped;
            if st.stage_step >= detail {
                for p in close.iter().filter(|p| p.wall_um < 1.1e-3) {
                    let va = sc.tubes[p.node_tube].v[2 * p.node];
                    let vb = sc.tubes[p.seg_tube].v[2 * p.seg] * (1.0 - p.t)
                        + sc.tubes[p.seg_tube].v[2 * p.seg + 2] * p.t;
                    println!(
                        "    close {} wall {:.4} nm  |v_rel| {:.1} um/us",
                        label(p),
                        p.wall_um * 1e3,
                        (va - vb).norm()
                    );
                }
            }
            if let Err(e) = r {
                println!("FAILED: {e}");
                break;
            }
            if st.done {
                break;
            }
        }
        println!(
            "{} steps in {:.1} s; capped total {}",
            st.stage_step,
            t1.elapsed().as_secs_f64(),
            st.scene.diagnostics.lj_capped
        );
    }
}
