//! The turf generator: seeds, constrained random walks, C2 splines, arc-length cutting,
//! projection onto the inextensibility constraints, and overlap removal.
//!
//! Per tube i (in index order, from its own ChaCha stream 1 + i):
//! 1. control points P_0 = (seed_i, 0), P_1.. by [`crate::turf::walk`], ceil(L/w) + 2 steps;
//! 2. C2 spline through them ([`crate::turf::spline`]), base tangent per
//!    [`crate::turf::BaseTangent`];
//! 3. nodes at arc lengths s_k = k l (k = 0..n) exactly, tangents = unit spline tangents;
//! 4. projection onto c_k = 0 (`project_to_constraints`, lumped-mass metric, base clamped)
//!    to `params.constraint_tol`;
//! 5. overlap check of the projected tube against all accepted tubes and its own periodic
//!    images ([`crate::turf::overlap`]) in two geometries, both against the clearance
//!    D + r_eq (centre-line distance; wall distance at least the LJ equilibrium distance):
//!    the true centre lines (sub-chords of the cubic: no interpenetration, no crossing) and
//!    the contact's own node-to-chord distance ([`crate::contact::geom::node_chord`]: no
//!    pair starts inside the repulsive core of the force law as the force law measures it).
//!    After the last tube the whole turf is checked once more with
//!    [`crate::contact::node_chord_pairs`] (the force evaluation's neighbour search).
//!    - *Redraw* (first `strict_redraws_per_tube` attempts): on a violation at arc length s
//!      in spline span k, keep P_0..P_k and redraw the later steps (the span's shape depends
//!      on P_{k+1}); after every [`BACKTRACK_EVERY`] failures at the same span keep one
//!      control point fewer. If the walk keeps failing with only the seed kept
//!      ([`RELOCATE_AFTER`] times), the seed is boxed in by leaning neighbours and is
//!      moved to a new admissible place (counted).
//!    - *Repair* (after that): the attempt is pushed locally away from what it touches: for
//!      each cluster of violating chords, the candidate's nodes move along the separation
//!      direction by the deficit (clearance x 1.02 - distance) times a smooth bump
//!      cos^2(pi (s - s_v) / (2 a)), a = [`REPAIR_HALF_WIDTH_UM`], tapered to zero (with
//!      zero slope) at the clamped base; tangents follow the bump's slope; then project and
//!      re-check, up to [`REPAIR_SWEEPS`] times. Accepted tubes never move.
//!    - If neither works, the next redraw follows; after `max_redraws_per_tube` attempts
//!      the generator fails with [`TurfError::OverlapUnresolved`]: never an endless loop,
//!      never a silent overlap.
//!
//! Why repair at all: literal random walks at rho_S = 100 /um^2 cross each other about
//! 20 times per tube (measured, docs/turf.md); rejection alone cannot place the last tubes.
//!
//! Tube i depends on its own stream and on the accepted tubes 0..i-1, a fixed order, so the
//! turf is a pure function of (spec, params) on any machine.

use super::overlap::{ChordGrid, Violation};
use super::rng::{SEED_STREAM, Stream, tube_stream};
use super::seeds::{max_seed_attempts, periodic_distance, place_seeds};
use super::spec::{BaseTangent, TurfError, TurfSpec};
use super::spline::Spline;
use super::walk::{redraw_from, steps_for};
use crate::contact::{ContactConfig, min_turf_cell_side_um, node_chord_pairs};
use crate::integrate::TubeWork;
use crate::integrate::leapfrog::project_to_constraints;
use crate::model::{
    Diagnostics, ElementMatrices, EndBc, Generation, ModelParams, Scene, Tube, Vec3,
};

/// Failures at one spline span after which the walk backs up by one more control point.
pub const BACKTRACK_EVERY: u32 = 8;

/// Failures with only the seed kept after which the seed is relocated.
pub const RELOCATE_AFTER: u32 = 64;

/// Newton iterations allowed for the projection of a generated tube.
pub const PROJECTION_MAX_ITER: u32 = 50;

/// Half-width a of the repair bump, um.
pub const REPAIR_HALF_WIDTH_UM: f64 = 0.5;

/// Push-and-project sweeps of one repair.
pub const REPAIR_SWEEPS: u32 = 12;

/// What the generator did, for provenance and diagnostics.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct GenerationReport {
    /// Periodic cell (Lx, Ly), um.
    pub cell_um: [f64; 2],
    /// Seed candidates drawn by random sequential adsorption.
    pub seed_attempts: u64,
    /// Coverage rho_S pi s^2 / 4 of the minimum spacing.
    pub seed_coverage: f64,
    /// Smallest periodic distance between two seeds (after relocations), um (infinite for
    /// one tube).
    pub min_seed_distance_um: f64,
    /// Seeds moved because their tube could not leave the substrate without overlap.
    pub seeds_relocated: u32,
    /// Required centre-line clearance D + r_eq, um.
    pub clearance_um: f64,
    /// Random-walk steps per tube.
    pub walk_steps_per_tube: usize,
    /// Walk redraws over all tubes (overlap removal).
    pub redraws_total: u64,
    /// Largest number of redraws of one tube.
    pub redraws_max_per_tube: u32,
    /// Tubes that needed at least one redraw.
    pub tubes_redrawn: usize,
    /// Tubes accepted after a local repair push.
    pub tubes_repaired: usize,
    /// Largest node displacement made by a repair, um.
    pub max_repair_push_um: f64,
    /// Smallest centre-line distance between different tubes (or far parts of one tube,
    /// periodic images included) in the final turf, um, on the sub-chords of the cubic
    /// centre lines; >= clearance by construction.
    pub min_tube_distance_um: f64,
    /// Smallest node-to-chord wall distance of the final turf as the contact force sees it
    /// (`contact::node_chord_pairs`), um; >= r_eq by construction, infinite when no pair is
    /// within the cut-off r2.
    pub min_node_chord_wall_um: f64,
    /// Largest inextensibility residual max |c_k| / l after projection (dimensionless).
    pub max_constraint_residual: f64,
    /// Largest node displacement made by the final projection of a tube, um.
    pub max_projection_shift_um: f64,
    /// Largest number of Newton iterations of a projection.
    pub max_projection_iterations: u32,
}

/// Build the (unprojected) tube of `n` elements of length `l` from a spline by arc length.
pub fn tube_from_spline(spline: &Spline, n: usize, l: f64) -> Tube {
    tube_from_curve(|s| spline.at_arc(s), n, l)
}

/// The (unprojected) clamped-free tube of `n` elements of length `l` whose nodes and
/// tangents are `curve(s)` = (position, unit tangent) at arc lengths s = 0, l, ..., n l.
pub fn tube_from_curve(curve: impl Fn(f64) -> (Vec3, Vec3), n: usize, l: f64) -> Tube {
    let mut q = Vec::with_capacity(2 * (n + 1));
    for k in 0..=n {
        let (r, t) = curve(k as f64 * l);
        q.push(r);
        q.push(t);
    }
    Tube {
        elem_len: l,
        v: vec![Vec3::zeros(); q.len()],
        q,
        lambda: vec![0.0; 2 * n + 1],
        base: EndBc::Clamped,
        top: EndBc::Free,
    }
}

/// A new seed position at least `spacing` (periodic) from all of `others`, drawn uniformly
/// from `stream`; None if the attempt budget runs out.
fn relocate_seed(
    others: &[[f64; 2]],
    cell: [f64; 2],
    spacing: f64,
    stream: &mut Stream,
) -> Option<[f64; 2]> {
    for _ in 0..max_seed_attempts(others.len() + 1) {
        let p = [stream.uniform(0.0, cell[0]), stream.uniform(0.0, cell[1])];
        if others
            .iter()
            .all(|q| periodic_distance(p, *q, cell) >= spacing)
        {
            return Some(p);
        }
    }
    None
}

/// Base tangent of a walk.
fn base_tangent(kind: BaseTangent, points: &[Vec3]) -> Vec3 {
    match kind {
        BaseTangent::Vertical => Vec3::z(),
        BaseTangent::FirstStep => (points[1] - points[0]).normalize(),
    }
}

/// Shared, read-only context of the tube loop.
struct Ctx<'a> {
    spec: &'a TurfSpec,
    cell: [f64; 2],
    steps: usize,
    mats: ElementMatrices,
    rho: f64,
    tol: f64,
    clearance: f64,
    grid: &'a ChordGrid,
}

/// One tube's random walk between attempts: its stream and control points, the redraws so
/// far, and the failure counters that decide how much of the walk a redraw keeps.
struct Walk {
    /// Index of the tube.
    tube: usize,
    stream: Stream,
    points: Vec<Vec3>,
    redraws: u32,
    /// Spline span of the last failure (`usize::MAX`: none yet, or none since the seed moved).
    last_span: usize,
    /// Failures in a row at `last_span`.
    fails_at_span: u32,
    /// Failures with only the seed kept, since the seed last moved.
    fails_at_seed: u32,
}

impl Walk {
    /// The first walk of tube `i` (`steps` steps from `seed`), drawn from the tube's own
    /// stream.
    fn new(spec: &TurfSpec, steps: usize, seed: [f64; 2], i: usize) -> Self {
        let mut stream = Stream::new(spec.seed, tube_stream(i));
        let mut points = vec![Vec3::new(seed[0], seed[1], 0.0)];
        redraw_from(
            &mut points,
            1,
            steps + 1,
            &mut stream,
            spec.cone_angle_rad,
            spec.walk_step_um,
            spec.walk_angles,
        );
        Walk {
            tube: i,
            stream,
            points,
            redraws: 0,
            last_span: usize::MAX,
            fails_at_span: 0,
            fails_at_seed: 0,
        }
    }

    /// A failure at spline span `span` counted: the number of control points the redraw
    /// keeps (one fewer after every [`BACKTRACK_EVERY`] failures at the same span, at
    /// least the seed).
    fn count_failure(&mut self, span: usize) -> usize {
        if span == self.last_span {
            self.fails_at_span += 1;
        } else {
            self.last_span = span;
            self.fails_at_span = 1;
        }
        let back = (self.fails_at_span / BACKTRACK_EVERY) as usize;
        let keep = (span + 1).saturating_sub(back).max(1);
        if keep == 1 {
            self.fails_at_seed += 1;
        }
        keep
    }

    /// Redraw after a rejected attempt (spline `spline`, first violation at arc length
    /// `s_um`, closest distance `closest`): fail with [`TurfError::OverlapUnresolved`]
    /// once the redraw budget is spent; move the seed (in `seeds`) after [`RELOCATE_AFTER`]
    /// failures with only the seed kept; redraw the walk after the kept control points.
    fn redraw_after(
        &mut self,
        ctx: &Ctx,
        spline: &Spline,
        s_um: f64,
        closest: f64,
        seeds: &mut [[f64; 2]],
        report: &mut GenerationReport,
    ) -> Result<(), TurfError> {
        let spec = ctx.spec;
        let i = self.tube;
        self.redraws += 1;
        if self.redraws >= spec.max_redraws_per_tube {
            return Err(TurfError::OverlapUnresolved {
                tube: i,
                redraws: self.redraws,
                closest_um: closest,
                clearance_um: ctx.clearance,
            });
        }
        let (span, _) = spline.locate_arc(s_um);
        let keep = self.count_failure(span);
        if self.fails_at_seed >= RELOCATE_AFTER {
            // The seed is boxed in (typically accepted tubes lean over it): move it to
            // a fresh admissible place, drawn from this tube's stream.
            let new = move_seed(
                seeds,
                i,
                ctx.cell,
                spec.min_seed_spacing_um,
                &mut self.stream,
            )
            .ok_or(TurfError::OverlapUnresolved {
                tube: i,
                redraws: self.redraws,
                closest_um: closest,
                clearance_um: ctx.clearance,
            })?;
            seeds[i] = new;
            report.seeds_relocated += 1;
            self.fails_at_seed = 0;
            self.last_span = usize::MAX;
            self.points.clear();
            self.points.push(Vec3::new(new[0], new[1], 0.0));
        }
        redraw_from(
            &mut self.points,
            keep,
            ctx.steps + 1,
            &mut self.stream,
            spec.cone_angle_rad,
            spec.walk_step_um,
            spec.walk_angles,
        );
        Ok(())
    }
}

/// Project a tube; returns (residual, iterations).
fn project(
    tube: &mut Tube,
    ctx: &Ctx,
    work: &mut TubeWork,
    index: usize,
) -> Result<(f64, u32), TurfError> {
    let s = project_to_constraints(tube, &ctx.mats, ctx.rho, ctx.tol, PROJECTION_MAX_ITER, work)
        .map_err(|source| TurfError::Projection {
            tube: index,
            source,
        })?;
    Ok((s.residual, s.iterations))
}

/// The violations of one cluster (consecutive violating chords touching the same tube)
/// reduced to the worst one.
fn clusters(v: &[Violation], gap: f64) -> Vec<Violation> {
    let mut out: Vec<Violation> = Vec::new();
    let mut last_s = f64::NEG_INFINITY;
    for x in v {
        match out.last_mut() {
            Some(c) if c.other == x.other && x.s_um - last_s <= gap => {
                if x.distance_um < c.distance_um {
                    *c = *x;
                }
            }
            _ => out.push(*x),
        }
        last_s = x.s_um;
    }
    out
}

/// Local repair of a candidate: push, project, re-check. Returns the repaired tube, its
/// largest node displacement (um), and the projection's residual and iterations; None
/// when the repair leaves a violation.
fn repair(
    mut tube: Tube,
    violations: Vec<Violation>,
    ctx: &Ctx,
    work: &mut TubeWork,
    index: usize,
) -> Result<Option<(Tube, f64, f64, u32)>, TurfError> {
    let start: Vec<Vec3> = (0..tube.n_nodes()).map(|k| tube.pos(k)).collect();
    let a = REPAIR_HALF_WIDTH_UM;
    let le = tube.elem_len;
    let mut viol = violations;
    for _ in 0..REPAIR_SWEEPS {
        for c in clusters(&viol, 2.0 * le / super::overlap::SUB_CHORDS as f64 + 1e-9) {
            let delta = 1.02 * ctx.clearance - c.distance_um;
            for k in 1..tube.n_nodes() {
                let s = k as f64 * le;
                let x = (s - c.s_um) / a;
                if x.abs() >= 1.0 {
                    continue;
                }
                let half = 0.5 * std::f64::consts::PI;
                let g = crate::detmath::cos(half * x).powi(2);
                let dg = -half * crate::detmath::sin(2.0 * half * x) / a;
                // Base taper b(s) = smoothstep(s / a): zero value and slope at s = 0.
                let y = (s / a).min(1.0);
                let b = y * y * (3.0 - 2.0 * y);
                let db = if s < a { 6.0 * y * (1.0 - y) / a } else { 0.0 };
                tube.q[2 * k] += c.direction * (delta * g * b);
                let t = tube.q[2 * k + 1] + c.direction * (delta * (dg * b + g * db));
                tube.q[2 * k + 1] = t.normalize();
            }
        }
        let (res, it) = project(&mut tube, ctx, work, index)?;
        let (v, _) = ctx.grid.violations(&tube, index, ctx.clearance);
        if v.is_empty() {
            let push = (0..tube.n_nodes())
                .map(|k| (tube.pos(k) - start[k]).norm())
                .fold(0.0f64, f64::max);
            return Ok(Some((tube, push, res, it)));
        }
        viol = v;
    }
    Ok(None)
}

/// Generate a turf: the scene (time 0, no punch) and a report of what was done.
pub fn generate(
    spec: &TurfSpec,
    params: &ModelParams,
) -> Result<(Scene, GenerationReport), TurfError> {
    let (clearance, cell) = checked_cell(spec, params)?;
    let n = spec.n_tubes;
    let le = spec.element_length_um;
    let tube_len = spec.tube_length_um();
    let w = spec.walk_step_um;

    let mut seed_stream = Stream::new(spec.seed, SEED_STREAM);
    let placement = place_seeds(n, cell, spec.min_seed_spacing_um, &mut seed_stream)?;
    let mut seeds = placement.points;

    let steps = steps_for(tube_len, w);
    let mut grid = ChordGrid::new(cell, tube_len, le, clearance);
    let mut work = TubeWork::default();
    let mut tubes = Vec::with_capacity(n);
    let mut report = empty_report(spec, cell, placement.attempts, clearance, steps);

    for i in 0..n {
        let mut walk = Walk::new(spec, steps, seeds[i], i);
        let ctx = Ctx {
            spec,
            cell,
            steps,
            mats: ElementMatrices::new(le),
            rho: params.mass_per_length_fg_per_um,
            tol: params.constraint_tol,
            clearance,
            grid: &grid,
        };
        let (tube, shift, res, it) =
            grow_tube(&ctx, &mut walk, &mut seeds, &mut work, &mut report)?;
        record_accepted(&mut report, shift, res, it, walk.redraws);
        grid.insert(&tube, i);
        tubes.push(tube);
    }
    report.min_tube_distance_um = grid.min_distance();
    report.min_seed_distance_um = min_seed_distance(&seeds, cell);

    let scene = generated_scene(spec, params, cell, tubes);
    check_clearance(&scene, params, &mut report)?;
    Ok((scene, report))
}

/// Attempts at the tube of `walk` until one is accepted: the tube through the walk's
/// spline, projected and checked against the accepted tubes; on overlap, a repair (once
/// the strict redraws are spent) or a redraw. Returns the accepted tube, the largest node
/// displacement of its projection (um), the projection's residual and iterations.
fn grow_tube(
    ctx: &Ctx,
    walk: &mut Walk,
    seeds: &mut [[f64; 2]],
    work: &mut TubeWork,
    report: &mut GenerationReport,
) -> Result<(Tube, f64, f64, u32), TurfError> {
    let spec = ctx.spec;
    let ne = spec.elements_per_tube;
    let le = spec.element_length_um;
    let i = walk.tube;
    loop {
        let spline = Spline::new(
            walk.points.clone(),
            base_tangent(spec.base_tangent, &walk.points),
        );
        let mut tube = tube_from_spline(&spline, ne, le);
        let before: Vec<Vec3> = (0..=ne).map(|k| tube.pos(k)).collect();
        let (res, it) = project(&mut tube, ctx, work, i)?;
        let shift = (0..=ne)
            .map(|k| (tube.pos(k) - before[k]).norm())
            .fold(0.0f64, f64::max);
        let (viol, closest) = ctx.grid.violations(&tube, i, ctx.clearance);
        let Some(&first) = viol.first() else {
            return Ok((tube, shift, res, it));
        };
        if walk.redraws >= spec.strict_redraws_per_tube
            && let Some((t, push, res, it)) = repair(tube, viol, ctx, work, i)?
        {
            report.tubes_repaired += 1;
            report.max_repair_push_um = report.max_repair_push_um.max(push);
            return Ok((t, shift, res, it));
        }
        walk.redraw_after(ctx, &spline, first.s_um, closest, seeds, report)?;
    }
}

/// A new admissible place for seed `i`, boxed in (typically by accepted tubes leaning over
/// it), drawn from its tube's stream; None if there is none.
fn move_seed(
    seeds: &[[f64; 2]],
    i: usize,
    cell: [f64; 2],
    min_spacing_um: f64,
    stream: &mut Stream,
) -> Option<[f64; 2]> {
    let others: Vec<[f64; 2]> = seeds
        .iter()
        .enumerate()
        .filter(|&(j, _)| j != i)
        .map(|(_, p)| *p)
        .collect();
    relocate_seed(&others, cell, min_spacing_um, stream)
}

/// An accepted tube's projection and redraws, into the report.
fn record_accepted(report: &mut GenerationReport, shift: f64, res: f64, it: u32, redraws: u32) {
    report.max_projection_shift_um = report.max_projection_shift_um.max(shift);
    report.max_constraint_residual = report.max_constraint_residual.max(res);
    report.max_projection_iterations = report.max_projection_iterations.max(it);
    report.redraws_total += redraws as u64;
    report.redraws_max_per_tube = report.redraws_max_per_tube.max(redraws);
    if redraws > 0 {
        report.tubes_redrawn += 1;
    }
}

/// The generated turf as a scene: time 0, no punch, the generation parameters recorded.
fn generated_scene(
    spec: &TurfSpec,
    params: &ModelParams,
    cell: [f64; 2],
    tubes: Vec<crate::model::Tube>,
) -> Scene {
    Scene {
        params: params.clone(),
        cell,
        tubes,
        time: 0.0,
        step: 0,
        punch: None,
        generation: Generation {
            seed_density_per_um2: spec.seed_density_per_um2,
            cone_angle_rad: spec.cone_angle_rad,
            walk_step_um: spec.walk_step_um,
            seed: spec.seed,
        },
        diagnostics: Diagnostics::default(),
        friction: Vec::new(),
    }
}

/// The parameters and spec validated, the clearance between tubes (outer diameter plus the
/// LJ equilibrium gap, the least seed spacing) and the periodic cell, checked against the
/// contact's minimum cell side.
fn checked_cell(spec: &TurfSpec, params: &ModelParams) -> Result<(f64, [f64; 2]), TurfError> {
    params.validate()?;
    spec.validate()?;
    let clearance = params.outer_diameter_um + params.lj_r_eq();
    if spec.min_seed_spacing_um < clearance {
        return Err(TurfError::SpacingBelowClearance {
            spacing_um: spec.min_seed_spacing_um,
            clearance_um: clearance,
        });
    }
    let side = spec.cell_side_um();
    let cell = [side, side];
    let le = spec.element_length_um;
    // The contact (and this generator's check of its geometry) uses one periodic image per
    // segment: the one rule of contact::min_cell_side_um.
    let min_side = min_turf_cell_side_um(params, le);
    if side < min_side {
        return Err(TurfError::CellTooSmall {
            n_tubes: spec.n_tubes,
            side_um: side,
            min_side_um: min_side,
        });
    }
    Ok((clearance, cell))
}

/// The least periodic distance between two seeds (infinite for fewer than two).
fn min_seed_distance(seeds: &[[f64; 2]], cell: [f64; 2]) -> f64 {
    let n = seeds.len();
    let mut min = f64::INFINITY;
    for i in 0..n {
        for j in i + 1..n {
            min = min.min(periodic_distance(seeds[i], seeds[j], cell));
        }
    }
    min
}

/// The report before any tube is grown.
fn empty_report(
    spec: &TurfSpec,
    cell: [f64; 2],
    seed_attempts: u64,
    clearance: f64,
    steps: usize,
) -> GenerationReport {
    GenerationReport {
        cell_um: cell,
        seed_attempts,
        seed_coverage: spec.seed_coverage(),
        min_seed_distance_um: f64::INFINITY,
        seeds_relocated: 0,
        clearance_um: clearance,
        walk_steps_per_tube: steps,
        redraws_total: 0,
        redraws_max_per_tube: 0,
        tubes_redrawn: 0,
        tubes_repaired: 0,
        max_repair_push_um: 0.0,
        min_tube_distance_um: f64::INFINITY,
        min_node_chord_wall_um: f64::INFINITY,
        max_constraint_residual: 0.0,
        max_projection_shift_um: 0.0,
        max_projection_iterations: 0,
    }
}

/// Independent check with the force evaluation's own neighbour search: no node nearer a
/// chord of another tube than the LJ equilibrium distance (the closest recorded).
fn check_clearance(
    scene: &Scene,
    params: &ModelParams,
    report: &mut GenerationReport,
) -> Result<(), TurfError> {
    let r_eq = params.lj_r_eq();
    let pairs = node_chord_pairs(scene, &ContactConfig::default(), params.cutoff_um);
    if let Some(p) = pairs.iter().min_by(|a, b| a.wall_um.total_cmp(&b.wall_um)) {
        report.min_node_chord_wall_um = p.wall_um;
        // 1e-12 um: the same distance compared as a wall rather than a centre distance.
        if p.wall_um < r_eq - 1e-12 {
            return Err(TurfError::ClearanceCheckFailed {
                node_tube: p.node_tube,
                seg_tube: p.seg_tube,
                wall_um: p.wall_um,
                min_wall_um: r_eq,
            });
        }
    }
    Ok(())
}
