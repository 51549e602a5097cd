//! Integration tests of the contact module: force law, momentum, periodicity, neighbour
//! list against brute force, determinism (threads and list history), degenerate input,
//! pseudo-normal force, friction, walls and contact counting.

use turfsim::contact::geom::{image_shift, point_segment_dist2, shifted};
use turfsim::contact::list::static_rule;
use turfsim::contact::synth::{Shape, forest, randomize_velocities, zero_forces};
use turfsim::contact::{
    ContactConfig, ContactEngine, ContactReport, LjLaw, SearchMode, count_contacts,
};
use turfsim::model::{EndBc, FrictionScheme, ModelParams, Punch, Scene, Tube, Vec3};

/// A small kinked forest that has many contacts (and overlaps) at 100 tubes/um^2.
fn walk_scene(seed: u64) -> Scene {
    let mut s = forest(
        12,
        30,
        0.1,
        100.0,
        Shape::Walk {
            half_angle_rad: 0.5,
        },
        seed,
    );
    randomize_velocities(&mut s, 2.0, seed + 1);
    s
}

fn tilted_scene(seed: u64) -> Scene {
    let mut s = forest(10, 30, 0.1, 60.0, Shape::Tilted { max_tilt_rad: 0.4 }, seed);
    randomize_velocities(&mut s, 2.0, seed + 7);
    s
}

/// A scene with the given tubes in a square cell, default parameters, no punch.
fn scene_with(tubes: Vec<Tube>, side: f64) -> Scene {
    let mut s = forest(1, 1, 0.1, 1.0, Shape::Tilted { max_tilt_rad: 0.0 }, 0);
    s.tubes = tubes;
    s.cell = [side, side];
    s
}

fn eval(engine: &mut ContactEngine, scene: &Scene) -> (Vec<Vec<Vec3>>, ContactReport) {
    let mut f = zero_forces(scene);
    let r = engine.compute(scene, &mut f);
    (f, r)
}

fn bits(f: &[Vec<Vec3>], r: &ContactReport) -> Vec<u64> {
    let mut b: Vec<u64> = f
        .iter()
        .flat_map(|v| v.iter().flat_map(|x| x.iter().map(|c| c.to_bits())))
        .collect();
    b.extend([
        r.lj_energy.to_bits(),
        r.wall_energy.to_bits(),
        r.punch_force.to_bits(),
        r.substrate_force.to_bits(),
        r.interactions as u64,
        r.capped,
        r.degenerate,
    ]);
    b
}

fn max_norm(f: &[Vec<Vec3>]) -> f64 {
    f.iter()
        .flat_map(|v| v.iter().map(|x| x.norm()))
        .fold(0.0, f64::max)
}

#[test]
fn lj_force_is_derivative_of_energy() {
    let law = LjLaw::new(&ModelParams::default());
    let h = 1e-9;
    for r in [
        -2e-3, 0.3e-3, 0.9e-3, 0.999e-3, 1.1e-3, 1.3054e-3, 1.4473e-3, 1.6e-3, 2.0e-3, 2.5e-3,
    ] {
        let fd = (law.eval(r + h).energy - law.eval(r - h).energy) / (2.0 * h);
        let p = law.eval(r).force;
        // Central difference: truncation P'' h^2 / 6 < 1e-4 pN here, round-off
        // 1e-16 V / h ~ 1e-6 pN; 1e-6 relative to the peak (10.8 nN) is 0.01 pN.
        assert!(
            (fd - p).abs() < 1e-6 * law.peak_force(),
            "r = {r}: P = {p}, dV/dr = {fd}"
        );
        assert!(p.is_finite());
    }
    // The linear branch is flagged, the regular one is not.
    assert!(law.eval(0.9e-3).capped && !law.eval(1.1e-3).capped);
}

#[test]
fn pseudo_normal_force_values_and_continuity() {
    let law = LjLaw::new(&ModelParams::default());
    let p0 = law.raw_force(law.r0);
    let p1 = law.raw_force(law.r1);
    assert!((law.pseudo_normal(law.r0) - p0).abs() < 1e-9 * p0);
    assert!((law.pseudo_normal(law.r1) - p1).abs() < 1e-9 * p1);
    assert_eq!(law.pseudo_normal(law.r2), 0.0);
    assert_eq!(law.pseudo_normal(1.0), 0.0);
    let below_r2 = law.pseudo_normal(law.r2 * (1.0 - 1e-12));
    assert!((below_r2 - law.raw_force(law.r2)).abs() < 1e-6 * below_r2);
    // Continuous at r1 from both sides.
    let (l, r) = (
        law.pseudo_normal(law.r1 * (1.0 - 1e-12)),
        law.pseudo_normal(law.r1 * (1.0 + 1e-12)),
    );
    assert!((l - r).abs() < 1e-6 * p1, "{l} {r}");
    // Linear below r1, growing as the tubes approach, finite in overlap.
    let slope = (p0 - p1) / (law.r0 - law.r1);
    for x in [1.0e-3, 0.5e-3, 0.0, -5e-3] {
        let want = p1 + slope * (x - law.r1);
        assert!((law.pseudo_normal(x) - want).abs() < 1e-9 * want.abs());
    }
    assert!(law.pseudo_normal(1.0e-3) > law.pseudo_normal(1.3e-3));
    assert!(law.pseudo_normal(1.3e-3) > p0);
    // |P| on [r1, r2).
    for x in [1.7e-3, 2.0e-3, 2.4e-3] {
        assert_eq!(law.pseudo_normal(x), law.raw_force(x).abs());
    }
}

#[test]
fn momentum_is_conserved_on_random_forests() {
    for (k, scene) in [walk_scene(3), walk_scene(4), tilted_scene(5)]
        .into_iter()
        .enumerate()
    {
        let (f, rep) = eval(&mut ContactEngine::new(), &scene);
        assert!(rep.interactions > 20, "case {k}: too few contacts to test");
        let mut sum = Vec3::zeros();
        let mut abs = 0.0;
        for v in &f {
            for b in v.iter().step_by(2) {
                sum += b;
                abs += b.norm();
            }
        }
        // Walls are external: remove the substrate's share (no punch here).
        sum.z -= rep.substrate_force;
        // Round-off only: each pair's three contributions cancel to ~1e-16 of the force.
        assert!(sum.norm() < 1e-12 * abs, "case {k}: {sum:?} of {abs}");
        assert!(abs.is_finite() && abs > 0.0);
    }
}

#[test]
fn normal_forces_conserve_angular_momentum() {
    // Without friction the forces are the gradient of a rotation-invariant energy, so the
    // total torque vanishes. Put the forest in a cell so large that no pair uses a periodic
    // image (the lever arms are then the plain coordinates).
    let mut scene = forest(
        30,
        30,
        0.1,
        150.0,
        Shape::Walk {
            half_angle_rad: 0.6,
        },
        11,
    );
    scene.params.friction_mu = 0.0;
    scene.cell = [10.0, 10.0];
    for t in &mut scene.tubes {
        for i in 0..t.n_nodes() {
            t.q[2 * i] += Vec3::new(5.0, 5.0, 0.0);
        }
    }
    let (f, rep) = eval(&mut ContactEngine::new(), &scene);
    assert!(rep.interactions > 20, "{rep:?}");
    assert_eq!(
        rep.substrate_force, 0.0,
        "no wall forces in this configuration"
    );
    let mut torque = Vec3::zeros();
    let mut scale = 0.0;
    for (t, tube) in scene.tubes.iter().enumerate() {
        for i in 0..tube.n_nodes() {
            torque += tube.pos(i).cross(&f[t][2 * i]);
            scale += tube.pos(i).norm() * f[t][2 * i].norm();
        }
    }
    // Round-off: each pair's torque (a - c) x f cancels to ~1e-16 of |r| |f|.
    assert!(torque.norm() < 1e-12 * scale, "{torque:?} of {scale}");
    assert!(scale > 0.0);
}

#[test]
fn periodic_shift_leaves_forces_unchanged() {
    let scene = walk_scene(21);
    let (f0, r0) = eval(&mut ContactEngine::new(), &scene);
    let [lx, ly] = scene.cell;
    // (a) every tube by a lattice vector; (b) one tube across the boundary.
    let mut all = scene.clone();
    for t in &mut all.tubes {
        for i in 0..t.n_nodes() {
            t.q[2 * i] += Vec3::new(lx, -2.0 * ly, 0.0);
        }
    }
    let mut one = scene.clone();
    for i in 0..one.tubes[3].n_nodes() {
        one.tubes[3].q[2 * i] += Vec3::new(-lx, ly, 0.0);
    }
    for (name, s) in [("all", all), ("one", one)] {
        let (f, r) = eval(&mut ContactEngine::new(), &s);
        assert_eq!(r.interactions, r0.interactions, "{name}");
        let scale = max_norm(&f0);
        // Shifting by ~1 um changes the coordinates' round-off (ulp 2e-16 um); the steepest
        // part of the law (P' ~ 1e8 pN/um below r_min) turns that into < 1e-7 pN.
        for (a, b) in f.iter().flatten().zip(f0.iter().flatten()) {
            assert!((a - b).norm() < 1e-10 * scale, "{name}: {a:?} vs {b:?}");
        }
        assert!((r.lj_energy - r0.lj_energy).abs() < 1e-10 * r0.lj_energy.abs().max(1.0));
    }
}

#[test]
fn neighbour_list_equals_brute_force() {
    for scene in [walk_scene(31), tilted_scene(32)] {
        let mut engine = ContactEngine::new();
        let (f_cell, r_cell) = eval(&mut engine, &scene);
        let listed = engine.candidate_pairs();

        // Brute force over all (node, segment) pairs with the same criterion.
        let cfg = ContactConfig::default();
        let r_list = scene.params.outer_diameter_um + scene.params.cutoff_um + cfg.skin_um;
        let layout = turfsim::contact::list::Layout::new(&scene);
        let pos: Vec<Vec3> = scene
            .tubes
            .iter()
            .flat_map(|t| t.q.iter().step_by(2).copied())
            .collect();
        let mut brute = Vec::new();
        for g in 0..pos.len() {
            for s in 0..pos.len() {
                if !layout.is_segment(s) {
                    continue;
                }
                if static_rule(&layout, g, s, cfg.self_exclusion_um).is_none() {
                    continue;
                }
                let mid = (pos[s] + pos[s + 1]) * 0.5;
                let sh = image_shift(mid, pos[g], scene.cell);
                let d2 = point_segment_dist2(pos[g], shifted(pos[s], sh), shifted(pos[s + 1], sh));
                if d2 < r_list * r_list {
                    brute.push((g, s));
                }
            }
        }
        assert!(!brute.is_empty());
        assert_eq!(listed, brute);

        // The all-pairs engine gives the same bits.
        let mut all = ContactEngine::with_config(ContactConfig {
            mode: SearchMode::AllPairs,
            ..cfg
        });
        let (f_all, r_all) = eval(&mut all, &scene);
        assert_eq!(bits(&f_cell, &r_cell), bits(&f_all, &r_all));
    }
}

#[test]
fn bits_do_not_depend_on_thread_count() {
    let mut scene = forest(
        40,
        40,
        0.1,
        80.0,
        Shape::Walk {
            half_angle_rad: 0.5,
        },
        41,
    );
    randomize_velocities(&mut scene, 1.0, 42);
    let mut reference = None;
    for threads in [1, 2, 4] {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        let b = pool.install(|| {
            let (f, r) = eval(&mut ContactEngine::new(), &scene);
            assert!(r.interactions > 50);
            bits(&f, &r)
        });
        match &reference {
            None => reference = Some(b),
            Some(r) => assert!(*r == b, "{threads} threads differ"),
        }
    }
}

#[test]
fn bits_do_not_depend_on_when_the_list_was_built() {
    let scene0 = walk_scene(51);
    let mut old = ContactEngine::new();
    let (_, r0) = eval(&mut old, &scene0);
    assert!(r0.list_rebuilt);
    // Move every node by less than skin / 2 (random, so pairs cross the cut-off).
    let mut scene1 = scene0.clone();
    let half = 0.5 * ContactConfig::default().skin_um / 3f64.sqrt();
    let mut rng = turfsim::contact::synth::SplitMix(52);
    for t in &mut scene1.tubes {
        for i in 1..t.n_nodes() {
            t.q[2 * i] += Vec3::new(
                rng.range(-half, half),
                rng.range(-half, half),
                rng.range(-half, half),
            ) * 0.999;
        }
    }
    let (f_old, r_old) = eval(&mut old, &scene1);
    assert!(!r_old.list_rebuilt, "the old list must have been reused");
    let mut fresh = ContactEngine::new();
    let (f_new, r_new) = eval(&mut fresh, &scene1);
    assert!(r_new.list_rebuilt);
    assert_ne!(r_old.interactions, 0);
    assert!(old.candidate_pairs() != fresh.candidate_pairs());
    assert_eq!(bits(&f_old, &r_old), bits(&f_new, &r_new));
    // Moving further than skin / 2 triggers a rebuild.
    let mut scene2 = scene1.clone();
    scene2.tubes[0].q[10] += Vec3::new(0.012, 0.0, 0.0);
    let (_, r2) = eval(&mut old, &scene2);
    assert!(r2.list_rebuilt);
}

#[test]
fn coincident_and_overlapping_tubes_are_finite_and_counted() {
    let a = Tube::straight(Vec3::new(0.5, 0.5, 1.0), Vec3::x(), 4, 0.1);
    // Coincident: identical centre lines.
    let scene = scene_with(vec![a.clone(), a.clone()], 2.0);
    let (f, r) = eval(&mut ContactEngine::new(), &scene);
    assert!(r.degenerate > 0);
    assert!(f.iter().flatten().all(|x| x.iter().all(|c| c.is_finite())));
    // Overlapping crossing: centre distance 5 nm < D.
    let b = Tube::straight(Vec3::new(0.7, 0.3, 1.005), Vec3::y(), 4, 0.1);
    let scene = scene_with(vec![a.clone(), b], 2.0);
    let (f, r) = eval(&mut ContactEngine::new(), &scene);
    assert!(r.capped > 0, "{r:?}");
    assert_eq!(r.degenerate, 0);
    assert!(f.iter().flatten().all(|x| x.iter().all(|c| c.is_finite())));
    // Repulsive: the crossing node of b (node 2 at (0.7, 0.5, 1.005)) is pushed up.
    assert!(f[1][4].z > 0.0, "{:?}", f[1][4]);
    assert!(r.lj_energy > 0.0);
}

#[test]
fn shared_node_is_counted_once() {
    // Tube a straight along x; tube b's bottom node sits above a's node 2 at wall distance
    // r = 1.5 nm. Each tube's node sees the other's shared vertex: two interactions, and
    // each node feels exactly one P(r).
    let p = ModelParams::default();
    let law = LjLaw::new(&p);
    let r = 1.5e-3;
    let a = Tube::straight(Vec3::new(0.5, 0.5, 1.0), Vec3::x(), 4, 0.1);
    let b = Tube::straight(
        Vec3::new(0.7, 0.5, 1.0 + p.outer_diameter_um + r),
        Vec3::new(0.0, 1.0, 1.0),
        4,
        0.1,
    );
    let mut scene = scene_with(vec![a, b], 2.0);
    scene.params.friction_mu = 0.0;
    let (f, rep) = eval(&mut ContactEngine::new(), &scene);
    assert_eq!(rep.interactions, 2);
    let want = law.eval(r).force;
    // Node 0 of b: attraction -P along +z from a's node 2; plus the reaction of node a2's
    // pull on b's segment 0 at t = 0 (also on node 0): total -2P.
    assert!(
        (f[1][0].z + 2.0 * want).abs() < 1e-9 * want,
        "{:?}",
        f[1][0]
    );
    assert!(
        (f[0][4].z - 2.0 * want).abs() < 1e-9 * want,
        "{:?}",
        f[0][4]
    );
    // Convex kink: node above the outer side of a V-shaped tube sees the vertex once.
    let mut v = Tube::straight(Vec3::new(0.5, 0.5, 1.0), Vec3::x(), 2, 0.1);
    v.q[0] = Vec3::new(0.5, 0.5, 0.95);
    v.q[4] = Vec3::new(0.7, 0.5, 0.95);
    let c = Tube::straight(
        Vec3::new(0.6, 0.5, 1.0 + p.outer_diameter_um + r),
        Vec3::z(),
        2,
        0.1,
    );
    let mut scene = scene_with(vec![v, c], 2.0);
    scene.params.friction_mu = 0.0;
    let (f, rep) = eval(&mut ContactEngine::new(), &scene);
    assert_eq!(rep.interactions, 2);
    assert!(
        (f[1][0].z + 2.0 * want).abs() < 1e-9 * want,
        "{:?}",
        f[1][0]
    );
}

#[test]
fn friction_opposes_sliding() {
    // Two parallel tubes along x at wall distance r_eq (normal force zero, P_m = P_m(r_eq)),
    // tube b sliding along +x: friction on b points -x, on a +x, and nothing along d. The
    // explicit law (model 5's): the force from the velocities, in the evaluation (the
    // implicit scheme's friction is an impulse after the step, tests/friction_implicit.rs).
    let p = ModelParams {
        friction_scheme: FrictionScheme::Explicit,
        ..ModelParams::default()
    };
    let law = LjLaw::new(&p);
    let r = law.r_eq();
    let a = Tube::straight(Vec3::new(0.5, 0.5, 1.0), Vec3::x(), 4, 0.1);
    let mut b = Tube::straight(
        Vec3::new(0.5, 0.5, 1.0 + p.outer_diameter_um + r),
        Vec3::x(),
        4,
        0.1,
    );
    let speed = 2.0;
    for i in 0..b.n_nodes() {
        b.v[2 * i] = Vec3::new(speed, 0.0, 0.3);
    }
    for beta in [0.1, 0.0] {
        let mut scene = scene_with(vec![a.clone(), b.clone()], 2.0);
        scene.params.friction_scheme = FrictionScheme::Explicit;
        scene.params.friction_beta = beta;
        let (f, rep) = eval(&mut ContactEngine::new(), &scene);
        assert_eq!(rep.interactions, 10, "5 nodes each way");
        let per = p.friction_mu
            * law.pseudo_normal(r)
            * turfsim::detmath::pow(speed / p.friction_v0_um_per_us, beta);
        let fb: Vec3 = f[1].iter().step_by(2).sum();
        let fa: Vec3 = f[0].iter().step_by(2).sum();
        // 10 interactions, each -per on b along x (as node or as reaction).
        assert!(
            (fb.x + 10.0 * per).abs() < 1e-9 * per,
            "beta {beta}: {fb:?}"
        );
        assert!((fa + fb).norm() < 1e-9 * per);
        // P(r_eq) is ~1e-12 of the peak: the normal (z) part is round-off only.
        assert!(fb.z.abs() < 1e-6 * per && fb.y.abs() < 1e-9 * per);
    }
    // Below the regularisation speed the friction is linear in speed.
    let mut slow = b.clone();
    let vr = 0.25 * p.friction_v_reg_um_per_us;
    for i in 0..slow.n_nodes() {
        slow.v[2 * i] = Vec3::new(vr, 0.0, 0.0);
    }
    let mut scene = scene_with(vec![a, slow], 2.0);
    scene.params.friction_scheme = FrictionScheme::Explicit;
    let (f, _) = eval(&mut ContactEngine::new(), &scene);
    let fb: Vec3 = f[1].iter().step_by(2).sum();
    let per = p.friction_mu
        * law.pseudo_normal(r)
        * turfsim::detmath::pow(
            p.friction_v_reg_um_per_us / p.friction_v0_um_per_us,
            p.friction_beta,
        )
        * 0.25;
    assert!((fb.x + 10.0 * per).abs() < 1e-9 * per, "{fb:?}");
}

#[test]
fn walls_push_back_and_report_their_forces() {
    let p = ModelParams::default();
    let law = LjLaw::new(&p);
    let mut t = Tube::straight(Vec3::new(0.5, 0.5, 0.0), Vec3::z(), 10, 0.1);
    // Bend the tube's node 1 down to 1 nm above the substrate (wall distance 1.2 nm < r_eq).
    t.q[2] = Vec3::new(0.55, 0.5, 0.5 * p.outer_diameter_um + 1.2e-3);
    let mut scene = scene_with(vec![t], 2.0);
    let top = scene.tubes[0].pos(10).z;
    let rp = 1.0e-3 * 0.9; // below r_min: linear branch, counted
    scene.punch = Some(Punch {
        z: top + 0.5 * p.outer_diameter_um + rp,
        speed: 3.0,
        z_first_contact: None,
    });
    let (f, rep) = eval(&mut ContactEngine::new(), &scene);
    let ps = law.eval(1.2e-3).force;
    let pp = law.eval(rp).force;
    assert!(ps < 0.0 && pp < 0.0, "both repulsive");
    assert!((rep.substrate_force + ps).abs() < 1e-12 * ps.abs());
    assert!((rep.punch_force + pp).abs() < 1e-12 * pp.abs());
    assert!(rep.punch_force > 0.0 && rep.substrate_force > 0.0);
    assert!(f[0][2].z > 0.0 && f[0][20].z < 0.0);
    assert_eq!(
        f[0][0],
        Vec3::zeros(),
        "clamped base node feels no substrate"
    );
    assert_eq!(rep.capped, 1);
    let want = law.eval(1.2e-3).energy + law.eval(rp).energy;
    assert!((rep.wall_energy - want).abs() < 1e-12 * want.abs());
}

#[test]
fn contact_count_on_hand_made_configurations() {
    let d = ModelParams::default().outer_diameter_um;
    let a = Tube::straight(Vec3::new(0.52, 0.5, 1.0), Vec3::x(), 10, 0.1);
    // Crossing (perpendicular, 1 nm wall gap), crossing at a's shared node: one contact.
    let cross = Tube::straight(Vec3::new(0.82, 0.2, 1.0 + d + 1e-3), Vec3::y(), 10, 0.1);
    // Parallel and touching over the whole length: one contact.
    let par = Tube::straight(Vec3::new(0.52, 0.5 + d + 1e-3, 1.0), Vec3::x(), 10, 0.1);
    // Far away: none.
    let far = Tube::straight(Vec3::new(0.52, 1.5, 1.0), Vec3::x(), 10, 0.1);
    for (name, other, want) in [("cross", cross, 1), ("parallel", par, 1), ("far", far, 0)] {
        let c = count_contacts(&scene_with(vec![a.clone(), other], 3.0));
        assert_eq!(c.contacts, want, "{name}: {c:?}");
        if want == 1 {
            assert!(c.close_pairs >= 1);
        }
    }
    // Two separate touching zones of the same two tubes: a second tube that dips to a at
    // two places 0.6 um apart.
    let mut wave = Tube::straight(Vec3::new(0.52, 0.5, 1.0 + d + 1e-3), Vec3::x(), 10, 0.1);
    for i in 0..=10 {
        if !(i == 2 || i == 8) {
            wave.q[2 * i].z += 0.05;
        }
    }
    let c = count_contacts(&scene_with(vec![a.clone(), wave], 3.0));
    assert_eq!(c.contacts, 2, "{c:?}");
    assert!((c.tube_length_um - 2.0).abs() < 1e-12);
    assert!((c.per_tube_length() - 2.0).abs() < 1e-12);
    // Across the periodic boundary: the same crossing, shifted by a lattice vector.
    let cross = Tube::straight(
        Vec3::new(0.82 + 3.0, 0.2 - 6.0, 1.0 + d + 1e-3),
        Vec3::y(),
        10,
        0.1,
    );
    let c = count_contacts(&scene_with(vec![a, cross], 3.0));
    assert_eq!(c.contacts, 1);
}

#[test]
fn self_contact_beyond_the_exclusion_is_kept() {
    // A hairpin: up 5 elements, across, down 5 elements, 1.5 nm wall gap between the legs.
    // Legs are 2 elements of arc apart at the closest nodes? No: the fold spans at least
    // the turn, so legs at the same height are >= 2 elements apart and interact.
    let p = ModelParams::default();
    let gap = p.outer_diameter_um + 1.5e-3;
    let mut t = Tube::straight(Vec3::new(0.5, 0.5, 0.0), Vec3::z(), 10, 0.1);
    for i in 0..=10 {
        let (x, z) = if i <= 5 {
            (0.5, 0.1 * i as f64 + 0.5)
        } else {
            (0.5 + gap, 0.1 * (10 - i) as f64 + 0.5)
        };
        t.q[2 * i] = Vec3::new(x, 0.5, z);
    }
    let mut scene = scene_with(vec![t.clone()], 2.0);
    scene.params.friction_mu = 0.0;
    let (f, rep) = eval(&mut ContactEngine::new(), &scene);
    assert!(rep.interactions > 0);
    // Leg nodes attract each other (wall distance 1.5 nm > r_eq).
    assert!(f[0][2 * 2].x > 0.0 && f[0][2 * 8].x < 0.0);
    // With an exclusion longer than the tube, nothing.
    let mut e = ContactEngine::with_config(ContactConfig {
        self_exclusion_um: 2.0,
        ..Default::default()
    });
    let (_, rep) = eval(&mut e, &scene);
    assert_eq!(rep.interactions, 0);
}

#[test]
fn chord_and_cubic_distances_differ_by_at_most_the_sagitta() {
    // Arcs of curvature 0.3/um, 100 nm elements: sagitta kappa L^2 / 8 = 0.375 nm.
    let kappa = 0.3;
    let le = 0.1;
    let scene = forest(
        30,
        30,
        le,
        100.0,
        Shape::Arc {
            curvature_per_um: kappa,
            max_tilt_rad: 0.6,
        },
        61,
    );
    let p = &scene.params;
    let law = LjLaw::new(p);
    let mut engine = ContactEngine::new();
    let _ = eval(&mut engine, &scene);
    let layout = turfsim::contact::list::Layout::new(&scene);
    let (mut n, mut max_dr, mut sum_dr, mut max_dp) = (0usize, 0.0f64, 0.0, 0.0f64);
    for (g, s) in engine.candidate_pairs() {
        let (ta, tb) = (layout.node_tube[g] as usize, layout.node_tube[s] as usize);
        let a = scene.tubes[ta].pos(g - layout.start[ta]);
        let e = s - layout.start[tb];
        let tube = &scene.tubes[tb];
        let sh = image_shift((tube.pos(e) + tube.pos(e + 1)) * 0.5, a, scene.cell);
        let (p0, p1) = (shifted(tube.pos(e), sh), shifted(tube.pos(e + 1), sh));
        let r_chord = point_segment_dist2(a, p0, p1).sqrt() - p.outer_diameter_um;
        if r_chord >= law.r2 {
            continue;
        }
        let mut blocks = tube.element(e);
        blocks[0] = p0;
        blocks[2] = p1;
        let t0 = ((a - p0).dot(&(p1 - p0)) / (p1 - p0).norm_squared()).clamp(0.0, 1.0);
        let (_, c) = turfsim::contact::geom::closest_on_cubic(a, &blocks, le, t0);
        let r_cubic = (a - c).norm() - p.outer_diameter_um;
        let dr = r_chord - r_cubic;
        n += 1;
        max_dr = max_dr.max(dr.abs());
        sum_dr += dr.abs();
        max_dp = max_dp.max((law.eval(r_chord).force - law.eval(r_cubic).force).abs());
    }
    let sagitta = kappa * le * le / 8.0;
    eprintln!(
        "chord vs cubic: {n} pairs within r2, max |dr| = {:.4} nm, mean |dr| = {:.4} nm, \
         sagitta = {:.4} nm, max |dP| = {:.0} pN",
        max_dr * 1e3,
        sum_dr / n.max(1) as f64 * 1e3,
        sagitta * 1e3,
        max_dp
    );
    assert!(n > 10, "too few pairs: {n}");
    // The Hermite cubic with exact end tangents deviates from the arc by O(L^4 kappa^3),
    // far below the sagitta; 2 % margin covers that and the chord's own round-off.
    assert!(max_dr <= 1.02 * sagitta, "{max_dr} vs {sagitta}");
    assert!(max_dr > 0.0);
}

#[test]
fn tube_ends_stuck_to_the_punch_do_not_push_each_other() {
    // Two parallel vertical tubes whose walls are 0.95 nm apart (below r_min): their top
    // nodes repel strongly unless both tops are stuck to the punch.
    let p = ModelParams::default();
    let gap = 0.95e-3;
    let make = |held: [bool; 2]| {
        let tubes = [0.0, p.outer_diameter_um + gap]
            .iter()
            .zip(held)
            .map(|(&x, h)| {
                let mut t = Tube::straight(Vec3::new(0.5 + x, 0.5, 0.0), Vec3::z(), 10, 0.1);
                if h {
                    t.top = EndBc::Held;
                }
                t
            })
            .collect();
        let mut s = scene_with(tubes, 2.0);
        s.punch = Some(Punch {
            z: 1.0 + 0.5 * p.outer_diameter_um + p.lj_r_eq(),
            speed: 3.0,
            z_first_contact: Some(2.0),
        });
        s
    };
    let top = 20; // position block of node 10
    let law = LjLaw::new(&p);
    let (f, rep) = eval(&mut ContactEngine::new(), &make([true, false]));
    // One stuck end: the pair acts (repulsion along x, of the law's size).
    assert_eq!(rep.stuck_pairs, 0);
    let push = law.eval(gap).force;
    assert!(push < -1e5, "{push}");
    assert!(
        f[0][top].x < 0.5 * push && f[1][top].x > -0.5 * push,
        "{:?} {:?}",
        f[0][top],
        f[1][top]
    );
    // Both stuck: the two top-node/top-element pairs are skipped, and what is left on the
    // top nodes (from the next nodes down, 100 nm away along the tube) is tiny.
    let (f, rep) = eval(&mut ContactEngine::new(), &make([true, true]));
    assert_eq!(rep.stuck_pairs, 2);
    for (t, ft) in f.iter().enumerate() {
        assert!(
            ft[top].norm() < 1e-6 * push.abs(),
            "tube {t}: {:?}",
            ft[top]
        );
    }
}

/// The hand-made configuration of the finite-difference test: three tubes and both walls,
/// every branch of the assembled evaluation inside its smooth region.
/// - Tube B (5 elements, clamped base on the substrate) stands beside the horizontal tube A
///   and touches A's segment 0 at t = 0.35 with its node 2, 0.9 nm wall to wall (below
///   r_min: the linear continuation); B's top node is 1.2 nm below the punch (repulsive).
/// - Tube C (3 elements, free base) touches A's segment 2 at t = 0.6 from the other side,
///   1.5 nm wall to wall, across the periodic boundary (A runs from x = 0.75 to 1.14 in a
///   1 um cell, C stands at x ~ 0); C's free base node is 1.8 nm above the substrate.
/// - B's clamped base node lies on the substrate inside the wall law's range and must feel
///   nothing.
///
/// B and C cross A at right angles (their lines are normal to both A and the contact
/// normal), so no other node comes within 40 nm of a chord of another tube: exactly the
/// two designed node-to-chord pairs, each with its closest point well inside the chord.
fn fd_scene() -> Scene {
    let p = ModelParams::default();
    let (l, d) = (0.1, p.outer_diameter_um);
    let perp = |v: Vec3, e: Vec3| (v - e * v.dot(&e)).normalize();
    let ea = Vec3::new(1.0, 0.15, 0.05).normalize();
    let a = Tube::straight(Vec3::new(0.75, 0.40, 0.20), ea, 4, 0.1);
    let a_at = |s: f64| a.pos(0) + ea * (s * l);

    let n1 = perp(Vec3::new(0.1, 1.0, 0.2), ea);
    let b2 = a_at(0.35) + n1 * (d + 0.9e-3);
    let mut b = Tube::straight(b2 - ea.cross(&n1) * (2.0 * l), ea.cross(&n1), 5, l);
    b.base = EndBc::Clamped;

    let n2 = -perp(Vec3::new(-0.1, 1.0, -0.15), ea);
    let m2 = -ea.cross(&n2);
    let c1 = a_at(2.6) + n2 * (d + 1.5e-3) - Vec3::x();
    let mut c = Tube::straight(c1 - m2 * l, m2, 3, l);
    c.q[0] = Vec3::new(c1.x, c1.y, 0.5 * d + 1.8e-3);
    c.base = EndBc::Free;

    let punch_z = b.pos(5).z + 0.5 * d + 1.2e-3;
    let mut scene = scene_with(vec![a, b, c], 1.0);
    scene.params.friction_mu = 0.0;
    scene.punch = Some(Punch {
        z: punch_z,
        speed: 3.0,
        z_first_contact: None,
    });
    scene
}

/// Total contact energy (tube-tube + walls), aJ.
fn contact_energy(scene: &Scene) -> f64 {
    let (_, r) = eval(&mut ContactEngine::new(), scene);
    r.lj_energy + r.wall_energy
}

#[test]
fn assembled_contact_and_wall_forces_are_the_energy_gradient() {
    let scene = fd_scene();
    let p = &scene.params;
    let (f, rep) = eval(&mut ContactEngine::new(), &scene);
    // The configuration is what fd_scene says: two pairs (one capped), one node near each
    // wall (the punch one regular), B's clamped base excluded.
    assert_eq!(rep.interactions, 2, "{rep:?}");
    assert_eq!(rep.capped, 1, "{rep:?}");
    assert_eq!((rep.degenerate, rep.stuck_pairs), (0, 0));
    assert!(
        rep.punch_force > 0.0 && rep.substrate_force < 0.0,
        "{rep:?}"
    );
    assert!(scene.tubes[1].pos(0).z < 0.5 * p.outer_diameter_um + p.cutoff_um);
    assert_eq!(f[1][0], Vec3::zeros(), "clamped base feels no substrate");

    // Central differences of the energy along every position DOF. The step actually taken
    // is (x + h) - (x - h) as rounded, so the coordinates' round-off does not enter.
    let h = 1e-8; // um
    let mut worst: f64 = 0.0;
    let mut largest: f64 = 0.0;
    for (t, tube) in scene.tubes.iter().enumerate() {
        for i in 0..tube.n_nodes() {
            for (k, &got) in f[t][2 * i].iter().enumerate() {
                let x = tube.q[2 * i][k];
                let mut plus = scene.clone();
                plus.tubes[t].q[2 * i][k] = x + h;
                let mut minus = scene.clone();
                minus.tubes[t].q[2 * i][k] = x - h;
                let step = (x + h) - (x - h);
                let fd = -(contact_energy(&plus) - contact_energy(&minus)) / step;
                let err = (fd - got).abs();
                // Tolerance: the truncation error |V'''| h^2 / 6 is 2.5e-4 pN for the punch
                // node at 1.2 nm (P'' = 1.5e13 pN/um^2 there) and zero on the capped pair's
                // quadratic branch; the round-off is that of the distance (1e-16 um from
                // coordinates of order 1 um) times |P| / 2h: 1.5e-2 pN on the capped pair's
                // 3e6 pN, 5e-9 of it (measured: at most 6e-3 pN, 3.5e-8 of any force).
                // 1e-7 of the force plus 1e-3 pN is 20 times both; a misplaced reaction or a
                // wrong sign is off by the force itself.
                assert!(
                    err <= 1e-7 * got.abs() + 1e-3,
                    "tube {t} node {i} axis {k}: force {got} pN, -dE/dx {fd} pN"
                );
                worst = worst.max(err / got.abs().max(1.0));
                largest = largest.max(got.abs());
            }
            // Tangent blocks: no force, and the energy does not depend on them.
            assert_eq!(f[t][2 * i + 1], Vec3::zeros());
            let mut turned = scene.clone();
            turned.tubes[t].q[2 * i + 1] = Vec3::new(0.3, -0.4, 0.8);
            assert_eq!(contact_energy(&turned), rep.lj_energy + rep.wall_energy);
        }
    }
    eprintln!("largest force {largest:.3e} pN, worst relative error {worst:.2e}");
    // The test tests something: the capped pair's force is of order 1e6 pN.
    assert!(largest > 1e5, "{largest}");

    // Momentum: the forces of each pair sum to zero; with both pairs and the walls, the
    // total is the walls' external force, substrate_force - punch_force along z.
    let sum = |f: &[Vec<Vec3>]| -> (Vec3, f64) {
        let mut s = Vec3::zeros();
        let mut abs = 0.0;
        for b in f.iter().flat_map(|v| v.iter().step_by(2)) {
            s += b;
            abs += b.norm();
        }
        (s, abs)
    };
    for (name, tubes) in [("A-B", [0, 1]), ("A-C", [0, 2])] {
        let mut pair = scene.clone();
        pair.tubes = tubes.iter().map(|&t| scene.tubes[t].clone()).collect();
        pair.punch = None;
        pair.tubes[1].base = EndBc::Clamped;
        let (fp, rp) = eval(&mut ContactEngine::new(), &pair);
        assert_eq!(
            (rp.interactions, rp.wall_energy),
            (1, 0.0),
            "{name}: {rp:?}"
        );
        let (s, abs) = sum(&fp);
        // Round-off only: the three contributions of a pair cancel to ~1e-16 of its force.
        assert!(s.norm() < 1e-13 * abs, "{name}: {s:?} of {abs}");
        assert!(abs > 0.0);
    }
    let (mut s, abs) = sum(&f);
    s.z -= rep.substrate_force - rep.punch_force;
    assert!(s.norm() < 1e-13 * abs, "all: {s:?} of {abs}");
}
