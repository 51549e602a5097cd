//! Integration tests of the turf generator and the turf statistics (small turfs: a few
//! tubes of 20-30 elements, so the whole file runs in seconds).

use std::f64::consts::{FRAC_PI_2, FRAC_PI_3, PI};

use turfsim::analysis::stats::{tube_length_and_curvature, turf_stats};
use turfsim::contact::synth::zero_forces;
use turfsim::contact::{ContactConfig, ContactEngine, LjLaw, SearchMode, node_chord_pairs};
use turfsim::model::{ElementMatrices, EndBc, ModelParams, Scene, Tube, Vec3};
use turfsim::turf::overlap::segment_distance;
use turfsim::turf::rng::{Stream, tube_stream};
use turfsim::turf::seeds::{min_image, periodic_distance, place_seeds};
use turfsim::turf::spline::Spline;
use turfsim::turf::walk::{draw_step, redraw_from};
use turfsim::turf::{TurfError, TurfSpec, WalkAngles, generate, tube_from_curve};

fn small_spec(seed: u64) -> TurfSpec {
    let mut s = TurfSpec::new(12, 50.0, FRAC_PI_3, seed);
    s.elements_per_tube = 30;
    s
}

fn bits(scene: &Scene) -> Vec<u64> {
    scene
        .tubes
        .iter()
        .flat_map(|t| t.q.iter().flat_map(|v| [v.x, v.y, v.z]))
        .map(f64::to_bits)
        .collect()
}

#[test]
fn same_seed_same_bits_different_seed_different_turf() {
    let p = ModelParams::default();
    let (a, ra) = generate(&small_spec(11), &p).unwrap();
    let (b, rb) = generate(&small_spec(11), &p).unwrap();
    let (c, _) = generate(&small_spec(12), &p).unwrap();
    assert_eq!(bits(&a), bits(&b));
    assert_eq!(ra, rb);
    assert_ne!(bits(&a), bits(&c));
    assert_eq!(a.generation.seed, 11);
    assert_eq!(a.tubes.len(), 12);
}

#[test]
fn generation_does_not_depend_on_the_thread_count() {
    // The tubes are grown sequentially; the final clearance check uses the contact's
    // parallel neighbour search, whose result must not depend on the pool either.
    let p = ModelParams::default();
    let mut spec = TurfSpec::new(16, 100.0, FRAC_PI_2, 2);
    spec.elements_per_tube = 30;
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| generate(&spec, &p).unwrap())
    };
    let (a, ra) = run(1);
    let (b, rb) = run(3);
    assert_eq!(bits(&a), bits(&b));
    assert_eq!(ra, rb);
}

#[test]
fn random_streams_are_pinned() {
    // Golden values: the generator's first uniforms for seed 1 (seed stream) and tube 0.
    // A change here means turfs of existing campaigns would change.
    let a = Stream::new(1, 0).unit();
    let b = Stream::new(1, tube_stream(0)).unit();
    assert_eq!(a.to_bits(), 0x3fd9_c253_3aa3_2902);
    assert_eq!(b.to_bits(), 0x3feb_42dd_4abc_7eb5);
    assert_ne!(a, b);
    assert!((0.0..1.0).contains(&a) && (0.0..1.0).contains(&b));
}

#[test]
fn seeds_respect_the_periodic_minimum_spacing() {
    let cell = [0.7, 0.7];
    let spacing = 0.05;
    let mut s = Stream::new(4, 0);
    let placed = place_seeds(80, cell, spacing, &mut s).unwrap();
    assert_eq!(placed.points.len(), 80);
    let mut min_d = f64::INFINITY;
    for (i, p) in placed.points.iter().enumerate() {
        assert!((0.0..cell[0]).contains(&p[0]) && (0.0..cell[1]).contains(&p[1]));
        for q in &placed.points[i + 1..] {
            min_d = min_d.min(periodic_distance(*p, *q, cell));
        }
    }
    assert!(min_d >= spacing, "{min_d}");
    // The periodic distance really is the minimum image.
    assert!((min_image(0.69, 0.7) + 0.01).abs() < 1e-12);
}

#[test]
fn infeasible_spacing_is_a_quick_named_error() {
    let t0 = std::time::Instant::now();
    let mut s = TurfSpec::new(50, 100.0, FRAC_PI_2, 1);
    s.min_seed_spacing_um = 0.2; // the paper's value: coverage 3.14 >> 0.547
    let e = generate(&s, &ModelParams::default()).unwrap_err();
    assert!(matches!(e, TurfError::InfeasibleSpacing { .. }), "{e}");
    assert!(e.to_string().contains("min_seed_spacing_um"), "{e}");
    assert!(t0.elapsed().as_secs_f64() < 1.0);
}

#[test]
fn invalid_fields_are_named() {
    let p = ModelParams::default();
    type Edit = Box<dyn Fn(&mut TurfSpec)>;
    let cases: Vec<(Edit, &str)> = vec![
        (
            Box::new(|s| s.seed_density_per_um2 = -5.0),
            "seed_density_per_um2",
        ),
        (Box::new(|s| s.cone_angle_rad = 0.0), "cone_angle_rad"),
        (Box::new(|s| s.cone_angle_rad = 3.5), "cone_angle_rad"),
        (Box::new(|s| s.n_tubes = 0), "n_tubes"),
        (Box::new(|s| s.walk_step_um = f64::NAN), "walk_step_um"),
        (Box::new(|s| s.elements_per_tube = 0), "elements_per_tube"),
        (
            Box::new(|s| s.element_length_um = -0.1),
            "element_length_um",
        ),
        (
            Box::new(|s| s.min_seed_spacing_um = 0.01),
            "min_seed_spacing_um",
        ),
    ];
    for (edit, field) in cases {
        let mut s = small_spec(1);
        edit(&mut s);
        let e = generate(&s, &p).unwrap_err().to_string();
        assert!(e.contains(field), "{field}: {e}");
    }
    // Unknown keys are refused by serde.
    let e = serde_json::from_str::<TurfSpec>(
        r#"{"n_tubes": 5, "seed_density_per_um2": 50, "cone_angle_rad": 1.0, "seed": 1, "cone_angel": 2}"#,
    )
    .unwrap_err();
    assert!(e.to_string().contains("cone_angel"), "{e}");
}

#[test]
fn walk_steps_respect_the_cone() {
    for alpha in [FRAC_PI_2, FRAC_PI_3, PI] {
        let mut s = Stream::new(9, tube_stream(2));
        let mut pts = vec![Vec3::zeros()];
        redraw_from(&mut pts, 1, 400, &mut s, alpha, 1.0, WalkAngles::UniformPhi);
        for w in pts.windows(2) {
            let d = w[1] - w[0];
            assert!((d.norm() - 1.0).abs() < 1e-12);
            assert!(turfsim::detmath::acos(d.z / d.norm()) <= 0.5 * alpha + 1e-12);
        }
        let _ = draw_step(&mut s, alpha, 1.0, WalkAngles::UniformPhi);
    }
}

#[test]
fn spline_is_c2_at_the_control_points() {
    let mut s = Stream::new(3, 1);
    let mut pts = vec![Vec3::new(0.2, 0.3, 0.0)];
    redraw_from(
        &mut pts,
        1,
        13,
        &mut s,
        FRAC_PI_2,
        1.0,
        WalkAngles::UniformPhi,
    );
    let sp = Spline::new(pts, Vec3::z());
    // One-sided difference quotients of r' (d/dt) on each side of every interior knot.
    let delta = 1e-5;
    for k in 1..sp.n_spans() {
        let hl = sp.knots[k] - sp.knots[k - 1];
        let h = sp.knots[k + 1] - sp.knots[k];
        let d1 = |span: usize, u: f64| sp.eval_span(span, u).1;
        let left = (d1(k - 1, 1.0) - d1(k - 1, 1.0 - delta / hl)) / delta;
        let right = (d1(k, delta / h) - d1(k, 0.0)) / delta;
        let scale = 1.0 + left.norm();
        assert!(
            (left - right).norm() < 1e-3 * scale,
            "knot {k}: {left} vs {right}"
        );
        // The analytic second derivatives agree to round-off.
        assert!((sp.eval_span(k - 1, 1.0).2 - sp.eval_span(k, 0.0).2).norm() < 1e-10);
    }
    // The curvature is not trivially continuous: it does change between spans.
    assert!((sp.eval_span(0, 0.5).2 - sp.eval_span(5, 0.5).2).norm() > 1e-3);
}

#[test]
fn generated_tubes_are_admissible_have_the_length_and_keep_clear() {
    let p = ModelParams::default();
    let mut spec = TurfSpec::new(16, 100.0, FRAC_PI_2, 5);
    spec.elements_per_tube = 30;
    let (scene, rep) = generate(&spec, &p).unwrap();
    let mats = ElementMatrices::new(spec.element_length_um);
    for t in &scene.tubes {
        assert_eq!(t.n_elem(), 30);
        assert_eq!(t.base, EndBc::Clamped);
        assert_eq!(t.pos(0).z, 0.0);
        assert!(t.max_constraint_residual(&mats) <= p.constraint_tol);
        // int |r'| ds differs from the constrained int (r'.r' - 1) = 0 by -int eps^2 / 8
        // (eps = r'.r' - 1 within an element, ~1e-3): a relative 1e-7.
        let (len, _) = tube_length_and_curvature(t);
        assert!((len - 3.0).abs() < 3e-6, "{len}");
        // Node spacing along the curve is one element length (chord slightly shorter). The
        // constraints are integrals with quadratic weights whose end nodes are shared, so an
        // element may be stretched a little while its neighbour is shortened (the length of
        // the whole tube is held above): over seeds 1-40 of this spec the longest chord was
        // 3.2e-5 L beyond L with the generator before the node-to-chord check and 6.8e-5 L
        // after it (nearly straight elements next to shortened ones; this seed gives 2.0e-6
        // L, where the old output happened to stay below 1e-8 L). Hence 1e-4 L, not 1e-9.
        for k in 0..t.n_elem() {
            let chord = (t.pos(k + 1) - t.pos(k)).norm();
            assert!(chord <= 0.1 * (1.0 + 1e-4) && chord > 0.099, "{chord}");
        }
    }
    assert!(rep.max_constraint_residual <= p.constraint_tol);
    let clearance = p.outer_diameter_um + p.lj_r_eq();
    assert!(rep.min_tube_distance_um >= clearance);
    // Independent brute-force check on the element chords subdivided 8 times.
    let pts: Vec<Vec<Vec3>> = scene
        .tubes
        .iter()
        .map(|t| {
            (0..t.n_elem())
                .flat_map(|e| (0..8).map(move |j| (e, j as f64 / 8.0)))
                .map(|(e, xi)| t.eval(e, xi).0)
                .chain(std::iter::once(t.pos(t.n_elem())))
                .collect()
        })
        .collect();
    let mut min_d = f64::INFINITY;
    for i in 0..pts.len() {
        for j in i + 1..pts.len() {
            for a in pts[i].windows(2) {
                for b in pts[j].windows(2) {
                    let d = a[0] - b[0];
                    let sh = Vec3::new(
                        min_image(d.x, scene.cell[0]) - d.x,
                        min_image(d.y, scene.cell[1]) - d.y,
                        0.0,
                    );
                    min_d = min_d.min(segment_distance(a[0], a[1], b[0] - sh, b[1] - sh));
                }
            }
        }
    }
    // Finer chords sit closer to the cubic: allow the sagitta of the 4-chord check.
    assert!(min_d >= clearance - 1e-3, "{min_d} vs {clearance}");
    assert!(min_d > p.outer_diameter_um, "interpenetration: {min_d}");
}

/// Regression for the Table 1 jobs that failed early in relaxation: the generator kept the
/// clearance on the cubic centre lines only, while the contact measures node to element
/// chord, which cuts a curved element by its sagitta. With the pre-fix generator these
/// very specs started with node-to-chord wall distances of 0.244 nm (seed 1), -0.180 nm
/// (seed 2) and 0.507 nm (seed 5), below r_min = 1 nm, i.e. on the capped branch of the
/// law (measured with `contact::node_chord_pairs`). Now every pair, as the contact module
/// itself finds it (cell list and all-pairs search), starts at r_eq or more, and the first
/// force evaluation is not capped.
#[test]
fn generated_turf_keeps_r_eq_node_to_chord_as_the_contact_measures_it() {
    let p = ModelParams::default();
    let law = LjLaw::new(&p);
    for seed in [1, 2, 5] {
        let mut spec = TurfSpec::new(16, 100.0, FRAC_PI_2, seed);
        spec.elements_per_tube = 30;
        let (scene, rep) = generate(&spec, &p).unwrap();
        let mut mins = Vec::new();
        for mode in [SearchMode::CellList, SearchMode::AllPairs] {
            let cfg = ContactConfig {
                mode,
                ..ContactConfig::default()
            };
            let pairs = node_chord_pairs(&scene, &cfg, law.r2);
            assert!(
                !pairs.is_empty(),
                "seed {seed}: a dense turf has close pairs"
            );
            mins.push(
                pairs
                    .iter()
                    .map(|q| q.wall_um)
                    .fold(f64::INFINITY, f64::min),
            );
        }
        assert_eq!(mins[0], mins[1], "seed {seed}");
        assert!(mins[0] >= law.r_eq(), "seed {seed}: {} um", mins[0]);
        assert_eq!(rep.min_node_chord_wall_um, mins[0]);
        let mut f = zero_forces(&scene);
        let r = ContactEngine::new().compute(&scene, &mut f);
        assert_eq!(r.capped, 0, "seed {seed}");
        assert!(r.lj_energy <= 0.0, "seed {seed}: {} aJ", r.lj_energy);
    }
}

#[test]
fn a_cell_too_narrow_for_the_contact_search_is_refused() {
    // One tube at 100 /um^2: a 0.1 um cell, below 2 (D + r2 + L / 2) = 0.145 um.
    let e = generate(
        &TurfSpec::new(1, 100.0, FRAC_PI_2, 1),
        &ModelParams::default(),
    )
    .unwrap_err();
    assert!(matches!(e, TurfError::CellTooSmall { .. }), "{e}");
}

fn scene_of(tubes: Vec<Tube>, cell: [f64; 2]) -> Scene {
    Scene {
        params: ModelParams::default(),
        cell,
        tubes,
        time: 0.0,
        step: 0,
        punch: None,
        generation: Default::default(),
        diagnostics: Default::default(),
        friction: Vec::new(),
    }
}

#[test]
fn curvature_of_a_circular_arc_and_a_helix() {
    // Circle of radius R in the x-z plane, sampled by arc length with unit tangents.
    let r = 0.8;
    let circle = tube_from_curve(
        |s| {
            let th = s / r;
            (
                Vec3::new(
                    r * (1.0 - turfsim::detmath::cos(th)),
                    0.0,
                    r * turfsim::detmath::sin(th),
                ),
                Vec3::new(turfsim::detmath::sin(th), 0.0, turfsim::detmath::cos(th)),
            )
        },
        40,
        0.05,
    );
    let k = turf_stats(&scene_of(vec![circle], [1.0, 1.0])).tortuosity_per_um;
    assert!((k - 1.0 / r).abs() < 1e-3 / r, "circle: {k} vs {}", 1.0 / r);
    // Helix x = a cos t, y = a sin t, z = c t: kappa = a / (a^2 + c^2).
    let (a, c) = (0.3f64, 0.4f64);
    let m = (a * a + c * c).sqrt();
    let helix = tube_from_curve(
        |s| {
            let t = s / m;
            (
                Vec3::new(
                    a * turfsim::detmath::cos(t),
                    a * turfsim::detmath::sin(t),
                    c * t,
                ),
                Vec3::new(
                    -a * turfsim::detmath::sin(t),
                    a * turfsim::detmath::cos(t),
                    c,
                ) / m,
            )
        },
        60,
        0.05,
    );
    let kh = turf_stats(&scene_of(vec![helix], [1.0, 1.0])).tortuosity_per_um;
    let exact = a / (a * a + c * c);
    assert!((kh - exact).abs() < 2e-3 * exact, "helix: {kh} vs {exact}");
}

#[test]
fn straight_vertical_turf_has_zero_curvature_and_line_density_rho_s() {
    let n = 9;
    let rho_s = 36.0;
    let side = (n as f64 / rho_s).sqrt();
    let tubes: Vec<Tube> = (0..n)
        .map(|i| {
            let x = (i % 3) as f64 * side / 3.0;
            let y = (i / 3) as f64 * side / 3.0;
            Tube::straight(Vec3::new(x, y, 0.0), Vec3::z(), 20, 0.1)
        })
        .collect();
    let st = turf_stats(&scene_of(tubes, [side, side]));
    assert!(st.tortuosity_per_um.abs() < 1e-12);
    assert!((st.mean_height_um - 2.0).abs() < 1e-12);
    assert!((st.total_length_um - 18.0).abs() < 1e-10);
    assert!((st.line_density_per_um2 - rho_s).abs() < 1e-9 * rho_s);
    assert!((st.mass_density_fg_per_um3 - 0.186 * rho_s).abs() < 1e-9);
    assert!((st.mass_density_g_per_cm3 - 0.186 * rho_s * 1e-3).abs() < 1e-12);
}

#[test]
fn generated_turf_statistics_are_plausible() {
    let p = ModelParams::default();
    let mut spec = TurfSpec::new(10, 50.0, FRAC_PI_3, 3);
    spec.elements_per_tube = 40;
    let (scene, _) = generate(&spec, &p).unwrap();
    let st = turf_stats(&scene);
    assert!(
        st.tortuosity_per_um > 0.1 && st.tortuosity_per_um < 1.5,
        "{st:?}"
    );
    // Tilted tubes are shorter than their length and pack more length per volume.
    assert!(
        st.mean_height_um < 4.0
            && st.mean_height_um > 4.0 * turfsim::detmath::cos(FRAC_PI_3 / 2.0) - 0.1
    );
    assert!(
        st.line_density_per_um2 > 50.0
            && st.line_density_per_um2 < 50.0 / turfsim::detmath::cos(FRAC_PI_3 / 2.0) + 1.0
    );
}

#[test]
fn the_generator_refuses_exactly_the_cells_the_contact_code_cannot_work_in() {
    // One rule (contact::min_cell_side_um) for the generator, the contact search, the
    // contact count and a campaign's plan: a cell just above it generates and every
    // contact routine runs on it; just below it, the generator refuses.
    let p = ModelParams::default();
    let le = 0.1;
    let min = turfsim::contact::min_turf_cell_side_um(&p, le);
    let n = 4usize;
    let at = |side: f64| {
        let mut s = TurfSpec::new(n, n as f64 / (side * side), FRAC_PI_3, 3);
        s.elements_per_tube = 8;
        s.element_length_um = le;
        s.min_seed_spacing_um = 0.025;
        generate(&s, &p)
    };
    let (scene, _) = at(min * 1.001).expect("a cell just above the minimum generates");
    let _ = turfsim::contact::count_contacts(&scene);
    let mut f = zero_forces(&scene);
    let _ = ContactEngine::with_config(ContactConfig::default()).compute(&scene, &mut f);
    match at(min * 0.999) {
        Err(TurfError::CellTooSmall { min_side_um, .. }) => assert_eq!(min_side_um, min),
        other => panic!(
            "a cell just below the minimum was not refused: {:?}",
            other.err()
        ),
    }
}
