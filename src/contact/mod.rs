//! Van der Waals contact with friction (SPEC 5, paper section 2.2): node-to-segment
//! Lennard-Jones forces between tubes, regularised Coulomb friction driven by the
//! pseudo-normal force, flat walls (substrate and punch), periodic in x and y, and the
//! contact count used for the connectivity gamma (SPEC 7).
//!
//! Model, as implemented (numbers and reasons in docs/contact.md):
//! - Node A of any tube feels every segment B of another tube (and of its own tube beyond
//!   the self-exclusion arc length) through the shortest distance from A to B's *chord*
//!   (the straight line between B's end nodes). Wall distance r = centre distance - D.
//!   Force on A: `-P(r) d` (d the unit vector from the closest point to A); on B's nodes
//!   `+P(r) d` split with the chord's linear shape functions (1 - t, t) at the closest
//!   point. This is exactly the gradient of the pair energy V(r(A, B0, B1)), so linear and
//!   angular momentum are conserved and the energy is consistent with the force.
//! - One interaction per local minimum of the distance along tube B: a closest point
//!   inside a segment always counts; a closest point at a shared node counts once, for the
//!   segment that starts at that node, and only if the node is a local minimum on both
//!   sides.
//! - Friction on A (models 6 and 7, `friction_scheme = "implicit"`, the default): an
//!   impulse per contact and step from backward Euler on the law `mu P_m(r) phi(|v_s|)` at
//!   the end-of-step slip v_s (the part of v_A - v_B(t) normal to d), after the
//!   inextensibility projection, warm-started by the last step's friction ([`friction`]);
//!   the reaction split like the normal force; in model 7 in 16 passes, each followed by
//!   the projection (`friction_projected_passes`). `explicit` (models 1-5): the force
//!   `-mu P_m(r) g(|v_s|) v_s` of the lagged half-step velocity.
//! - Walls act on nodes (position blocks) with wall distance (side) (z - z_w) - D/2.
//!
//! Determinism: the result depends only on the scene, never on the thread count or on when
//! the neighbour list was built: pairs beyond the cut-off are skipped without touching any
//! sum, each node's pairs are visited in segment order, nodes are processed in fixed chunks
//! of [`list::CHUNK`], and the reactions are scattered sequentially in chunk order.

/// Largest fraction of a pair's relative sliding velocity its friction may remove in one
/// step under `friction_stick_limit`: 1/2, so that even a node in two such contacts does not
/// reverse its sliding.
pub const STICK_FRACTION: f64 = 0.5;

mod anderson;
pub mod count;
pub mod friction;
pub mod geom;
pub mod law;
pub mod list;
pub mod pairs;
pub mod synth;

use rayon::prelude::*;

use crate::model::{EndBc, FrictionMemory, FrictionScheme, Scene, Vec3};
pub use count::{ContactCount, count_contacts};
pub use friction::{ColourSplit, SweepReport};
use friction::{FrictionPair, FrictionPairs};
pub use law::{FrictionLaw, LjEval, LjLaw};
pub use list::SearchMode;
use list::{CHUNK, Layout, NeighbourList};
pub use pairs::{NodeChordPair, node_chord_pairs};

/// The smallest periodic cell side (um) the contact code works in, for contacts within
/// `range_um` (centre-line distance D + r2), a neighbour-list skin `skin_um` and elements
/// up to `elem_len_um` long: each search sees at most one periodic image of a segment. The
/// node-to-chord list bins segment midpoints by `range + skin + L / 2`; the contact count
/// bins segment pairs by `range + L`; the cell must be twice the larger. The one rule used
/// by the generator, the contact engine, the count and a campaign's plan.
pub fn min_cell_side_um(range_um: f64, skin_um: f64, elem_len_um: f64) -> f64 {
    2.0 * (range_um + (skin_um + 0.5 * elem_len_um).max(elem_len_um))
}

/// [`min_cell_side_um`] for a turf of `params` with elements of `elem_len_um` and the
/// default contact configuration (what a scene run by turfsim needs).
pub fn min_turf_cell_side_um(params: &crate::model::ModelParams, elem_len_um: f64) -> f64 {
    min_cell_side_um(
        params.outer_diameter_um + params.cutoff_um,
        ContactConfig::default().skin_um,
        elem_len_um,
    )
}

/// Centre-line distances below this fraction of D are "coincident": no direction exists,
/// the pair contributes no force and is counted as degenerate.
pub const DEGENERATE_FRACTION: f64 = 1e-6;

/// Numerical settings of the contact search (not physics; the physics is in ModelParams).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ContactConfig {
    /// Verlet skin, um: the list keeps pairs within D + r2 + skin and is rebuilt when a
    /// node has moved more than skin / 2 since the last build.
    pub skin_um: f64,
    /// Self-contact exclusion, um: node i ignores segments of its own tube whose nearer end
    /// is less than this arc length away (always including the node's own two segments).
    pub self_exclusion_um: f64,
    /// Candidate search: cell list (production) or all pairs (test reference).
    pub mode: SearchMode,
    /// From how many contacts a friction colour is solved in parallel, and in how large
    /// tasks. Results do not depend on it (a test lowers it to exercise at a small size the
    /// parallel solves that only cells of thousands of tubes reach by default).
    pub colour_split: ColourSplit,
}

impl Default for ContactConfig {
    fn default() -> Self {
        ContactConfig {
            skin_um: 0.01,
            self_exclusion_um: 0.15,
            mode: SearchMode::CellList,
            colour_split: ColourSplit::default(),
        }
    }
}

/// What one evaluation found. Energies aJ, forces pN.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ContactReport {
    /// Tube-tube Lennard-Jones energy, aJ (sum of V over node-segment interactions).
    pub lj_energy: f64,
    /// Wall (substrate + punch) energy, aJ.
    pub wall_energy: f64,
    /// Vertical force of the turf on the punch, pN, positive when the turf pushes it up.
    pub punch_force: f64,
    /// Vertical force of the substrate on the turf, pN, positive when it pushes the turf up.
    pub substrate_force: f64,
    /// Node-segment interactions inside the cut-off.
    pub interactions: usize,
    /// Evaluations (pairs and walls) below r_min, force continued linearly. Add to
    /// `scene.diagnostics.lj_capped`.
    pub capped: u64,
    /// Pairs with coincident centre lines (no force). Add to
    /// `scene.diagnostics.degenerate_contacts`.
    pub degenerate: u64,
    /// Pairs skipped because both sides are tube ends rigidly held by the punch (a held top
    /// node against the top element of another held tube; see [`ContactEngine::compute`]).
    pub stuck_pairs: u64,
    /// Whether the neighbour list was rebuilt for this evaluation.
    pub list_rebuilt: bool,
}

/// Reaction of one pair on segment B: `-f` split (1 - t, t) over its two nodes.
#[derive(Debug, Clone, Copy)]
struct Reaction {
    seg: u32,
    t: f64,
    f: Vec3,
}

/// Per-chunk output of the parallel phase.
#[derive(Debug, Clone, Default)]
struct ChunkOut {
    reactions: Vec<Reaction>,
    lj_energy: f64,
    wall_energy: f64,
    punch_force: f64,
    substrate_force: f64,
    interactions: usize,
    capped: u64,
    degenerate: u64,
    stuck_pairs: u64,
    /// The friction contacts of this chunk's nodes, in node and candidate order.
    fpairs: Vec<FrictionPair>,
}

/// Contact force engine. Holds scratch only (numbering, neighbour list, buffers): a fresh
/// engine and a long-lived one give identical bits for the same scene.
#[derive(Debug, Clone, Default)]
pub struct ContactEngine {
    /// Search settings.
    pub config: ContactConfig,
    layout: Layout,
    list: NeighbourList,
    pos: Vec<Vec3>,
    vel: Vec<Vec3>,
    acc: Vec<Vec3>,
    /// The impulse changes of a friction pass summed over its sweeps, per global node.
    total: Vec<Vec3>,
    /// Per global node: the axis its motion is restricted to, or zero (friction pass).
    axis: Vec<Vec3>,
    /// The nodes where `axis` is not zero (set by the last friction pass).
    axis_set: Vec<usize>,
    chunks: Vec<ChunkOut>,
    /// Per global node: the top node of a tube stuck to the punch.
    stuck_top: Vec<bool>,
    /// The friction law of the last evaluation's parameters (its power table is built once).
    friction: Option<FrictionLaw>,
    /// Wall time of the phases of [`ContactEngine::compute`] so far.
    phases: ContactPhases,
    /// The friction contacts of the last evaluation (and their outcomes after
    /// [`ContactEngine::friction_pass`]).
    fric: FrictionPairs,
}

/// Wall time spent in the phases of the contact evaluation, summed over evaluations, s:
/// what `turfsim bench job` prints to show which part of the contact scales with threads.
/// Measurement only: no result depends on it.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct ContactPhases {
    /// Serial, before the pair loop: gathers of positions and velocities, the list's skin
    /// check and its rebuilds (whose search is parallel), the buffers' set-up.
    pub before_s: f64,
    /// The parallel loop over node chunks: pair forces, friction, walls.
    pub pairs_s: f64,
    /// Serial, after it: the fixed-order scatter of the reactions, the chunks' sums, the
    /// node forces added to the tubes' force vectors.
    pub after_s: f64,
}

/// What the pair loop of [`ContactEngine::compute`] reads, the same for every node.
struct PairInputs<'a> {
    law: &'a LjLaw,
    fric: &'a FrictionLaw,
    layout: &'a Layout,
    list: &'a NeighbourList,
    pos: &'a [Vec3],
    vel: &'a [Vec3],
    /// Whether each global node is the top of a tube rigidly held by the punch.
    stuck_top: &'a [bool],
    /// The scene's friction memory (the implicit friction's warm start).
    memory: &'a [FrictionMemory],
    /// Outer diameter D, um.
    d: f64,
    /// Squared centre-line cut-off (D + r2)^2, um^2.
    cut2: f64,
    /// Squared centre-line distance below which a pair is degenerate, um^2.
    degen2: f64,
    punch_z: Option<f64>,
    with_friction: bool,
    implicit: bool,
    stick_cap: Option<f64>,
    /// Mass per unit length, fg/um.
    rho: f64,
}

impl PairInputs<'_> {
    /// The contact and wall force on global node `g` (its reactions on the segments and
    /// its friction contacts into `out`, with the chunk's counts and energies).
    #[inline]
    fn node_force(&self, g: usize, out: &mut ChunkOut) -> Vec3 {
        let (law, d, pos) = (self.law, self.d, self.pos);
        let a = pos[g];
        let mut f_a = Vec3::zeros();
        for c in self.list.of(g) {
            let s = c.seg as usize;
            if self.stuck_top[g] && self.stuck_top[s + 1] {
                out.stuck_pairs += 1;
                continue;
            }
            let Some((t, closest)) = c.closest(pos, a) else {
                continue;
            };
            let diff = a - closest;
            let dist2 = diff.norm_squared();
            if !(dist2 < self.cut2) {
                continue;
            }
            if dist2 < self.degen2 {
                out.degenerate += 1;
                continue;
            }
            let dist = dist2.sqrt();
            let dir = diff / dist;
            let lj = law.eval(dist - d);
            out.capped += lj.capped as u64;
            out.lj_energy += lj.energy;
            out.interactions += 1;
            let mut f = dir * (-lj.force);
            if self.with_friction
                && let Some(friction) = self.friction(g, c.seg, t, dir, dist, out)
            {
                f += friction;
            }
            f_a += f;
            out.reactions.push(Reaction { seg: c.seg, t, f });
        }
        self.walls(g, a, &mut f_a, out);
        f_a
    }

    /// The friction force on node `g` of its contact with segment `seg` at chord
    /// parameter `t` (unit normal `dir`, centre-line distance `dist`), recorded as a
    /// friction pair in `out`: the implicit scheme's warm start (the last step's friction
    /// on the current tangent plane at the current P_m; only contacts with a
    /// pseudo-normal force have friction: None for the others), or the explicit law of
    /// the lagged velocity.
    #[inline]
    fn friction(
        &self,
        g: usize,
        seg: u32,
        t: f64,
        dir: Vec3,
        dist: f64,
        out: &mut ChunkOut,
    ) -> Option<Vec3> {
        let (law, fric, vel, layout) = (self.law, self.fric, self.vel, self.layout);
        let pm = law.pseudo_normal(dist - self.d);
        if self.implicit {
            if !(pm > 0.0) {
                return None;
            }
            let warm = friction::warm_start(self.memory, g as u32, seg, dir, fric.mu * pm);
            out.fpairs.push(FrictionPair {
                node: g as u32,
                seg,
                t,
                dir,
                pm,
                warm,
            });
            return Some(warm);
        }
        let s = seg as usize;
        let vb = vel[s] * (1.0 - t) + vel[s + 1] * t;
        let vr = vel[g] - vb;
        let vs = vr - dir * vr.dot(&dir);
        let mut k = fric.mu * pm * fric.g(vs.norm());
        if let Some(cap) = self.stick_cap {
            // Reduced mass of A against the point t of B's chord, from interior-node
            // masses rho * element length.
            let ma = self.rho * layout.elem_len[layout.node_tube[g] as usize];
            let mb = self.rho * layout.elem_len[layout.node_tube[s] as usize];
            let inv = 1.0 / ma + ((1.0 - t).powi(2) + t * t) / mb;
            k = k.min(cap / inv);
        }
        // Recorded for the slip diagnostics only (no warm start).
        out.fpairs.push(FrictionPair {
            node: g as u32,
            seg,
            t,
            dir,
            pm,
            warm: Vec3::zeros(),
        });
        Some(-vs * k)
    }

    /// The walls' force on node `g` at `a` added to `f`: the substrate below (normal +z;
    /// not on a clamped base node), the punch above (normal -z).
    #[inline]
    fn walls(&self, g: usize, a: Vec3, f: &mut Vec3, out: &mut ChunkOut) {
        let (law, layout, d) = (self.law, self.layout, self.d);
        let tube = layout.node_tube[g] as usize;
        let is_base = g == layout.start[tube];
        if !(is_base && layout.base_clamped[tube]) {
            let r = a.z - 0.5 * d;
            if r < law.r2 {
                let lj = law.eval(r);
                out.capped += lj.capped as u64;
                out.wall_energy += lj.energy;
                out.substrate_force -= lj.force;
                f.z -= lj.force;
            }
        }
        if let Some(zp) = self.punch_z {
            let r = zp - a.z - 0.5 * d;
            if r < law.r2 {
                let lj = law.eval(r);
                out.capped += lj.capped as u64;
                out.wall_energy += lj.energy;
                out.punch_force -= lj.force;
                f.z += lj.force;
            }
        }
    }
}

impl ContactEngine {
    /// An engine with the default [`ContactConfig`].
    pub fn new() -> Self {
        Self::with_config(ContactConfig::default())
    }

    /// An engine with explicit search settings.
    pub fn with_config(config: ContactConfig) -> Self {
        ContactEngine {
            config,
            ..Default::default()
        }
    }

    /// Wall time of the evaluation's phases so far.
    pub fn phases(&self) -> ContactPhases {
        self.phases
    }

    /// Number of neighbour-list builds so far.
    pub fn list_builds(&self) -> u64 {
        self.list.builds
    }

    /// Forget the neighbour list (the next evaluation rebuilds it). Results do not change.
    pub fn invalidate(&mut self) {
        self.list.key = None;
    }

    /// The current candidate pairs (global node, global segment first node), for tests.
    pub fn candidate_pairs(&self) -> Vec<(usize, usize)> {
        let n = self.list.offsets.len().saturating_sub(1);
        (0..n)
            .flat_map(|g| self.list.of(g).iter().map(move |c| (g, c.seg as usize)))
            .collect()
    }

    /// Add tube-tube contact + friction and wall forces into `forces[t][block]` (pN on
    /// position blocks; tangent blocks untouched) and return energies and counts.
    /// `forces` must have one vector per tube with at least the tube's block count.
    ///
    /// Tube ends rigidly held by the punch (top `EndBc::Held`, `punch_stick = "rigid"`) do
    /// not interact with each other: a held top node and the top element of another held
    /// tube are skipped (counted in `stuck_pairs`). The punch holds both ends rigidly, so
    /// their distance is frozen at whatever it was when the second one stuck; ends squeezed
    /// together against the punch face stuck as close as 0.92 nm, below r_min, and then
    /// exerted 1-2e6 pN on each other at every step for the rest of the compression, into
    /// the held ends' reactions and so into the measured punch force (docs/contact.md).
    ///
    /// Ends stuck under the paper's rule (`EndBc::Stuck`: x, y fixed, z free, and they can
    /// detach) do interact: skipping them let a stuck end sink through the top element of
    /// another (their heights are free), and when one detached the pair came back into
    /// force 5-7 nm deep in overlap and the step blew up (docs/compression.md). Between two
    /// stuck ends frozen closer than r_min laterally, the force's x, y parts act on blocks
    /// that cannot move in x, y, and the punch force measures z only.
    pub fn compute(&mut self, scene: &Scene, forces: &mut [Vec<Vec3>]) -> ContactReport {
        let p = &scene.params;
        let law = LjLaw::new(p);
        if !self.friction.as_ref().is_some_and(|f| f.is_for(p)) {
            self.friction = Some(FrictionLaw::new(p));
        }
        let d = p.outer_diameter_um;
        assert_eq!(forces.len(), scene.tubes.len(), "one force vector per tube");

        let t_start = std::time::Instant::now();
        let rebuilt = self.gather_and_list(scene, d, &law);
        let n = self.layout.n_nodes();

        let cut = d + law.r2;
        let with_friction = p.friction_mu > 0.0;
        // The global top node of each tube whose top is stuck to the punch.
        self.stuck_top.clear();
        self.stuck_top.resize(n, false);
        for (t, tube) in scene.tubes.iter().enumerate() {
            if tube.top == EndBc::Held {
                self.stuck_top[self.layout.start[t + 1] - 1] = true;
            }
        }
        let inputs = PairInputs {
            law: &law,
            fric: self.friction.as_ref().expect("set above"),
            layout: &self.layout,
            list: &self.list,
            pos: &self.pos,
            vel: &self.vel,
            stuck_top: &self.stuck_top,
            memory: &scene.friction[..],
            d,
            cut2: cut * cut,
            degen2: (DEGENERATE_FRACTION * d).powi(2),
            punch_z: scene.punch.map(|pu| pu.z),
            with_friction,
            implicit: with_friction && p.friction_scheme == FrictionScheme::Implicit,
            // Friction stick limit (ModelParams::friction_stick_limit): the friction
            // coefficient k of a pair (force -k v_s) is kept below STICK_FRACTION m_eff / dt.
            stick_cap: p
                .friction_stick_limit
                .then(|| STICK_FRACTION / p.time_step_us),
            rho: p.mass_per_length_fg_per_um,
        };

        // Every entry is written by the pair loop below: no need to clear it first.
        self.acc.resize(n, Vec3::zeros());
        self.chunks.resize_with(n.div_ceil(CHUNK), Default::default);
        let t_pairs = std::time::Instant::now();
        self.chunks
            .par_iter_mut()
            .zip(self.acc.par_chunks_mut(CHUNK))
            .enumerate()
            .for_each(|(ci, (out, acc))| {
                *out = ChunkOut {
                    reactions: std::mem::take(&mut out.reactions),
                    fpairs: std::mem::take(&mut out.fpairs),
                    ..Default::default()
                };
                out.reactions.clear();
                out.fpairs.clear();
                for (k, acc_g) in acc.iter_mut().enumerate() {
                    *acc_g = inputs.node_force(ci * CHUNK + k, out);
                }
            });
        let t_after = std::time::Instant::now();
        let rep = self.scatter(forces, rebuilt);
        let ph = &mut self.phases;
        ph.before_s += (t_pairs - t_start).as_secs_f64();
        ph.pairs_s += (t_after - t_pairs).as_secs_f64();
        ph.after_s += t_after.elapsed().as_secs_f64();
        rep
    }

    /// Model 6's friction after the tubes' step ([`friction`]): Gauss-Seidel sweeps of the
    /// backward-Euler law over the contacts of the last [`ContactEngine::compute`], from
    /// the end-of-step velocities of `scene`, until no contact's correction changes its
    /// slip by more than `friction_tol_um_per_us` or `friction_sweeps` sweeps are done
    /// ([`friction::FrictionPairs::sweep`]). The impulses change the nodes' velocities here (by
    /// `inv_mass`, the scalar inverse lumped mass of each global node, 0 when fixed;
    /// `axes` lists the nodes whose motion is restricted to an axis, with the axis). Writes
    /// the sum of the sweeps' impulse changes (fg um/us) into `imp[tube]` as (position
    /// block, impulse) for every node of a contact, blocks ascending (a tube without a
    /// contact gets an empty list), for the tubes to apply.
    pub fn friction_pass(
        &mut self,
        scene: &Scene,
        inv_mass: &[f64],
        axes: &[(usize, Vec3)],
        imp: &mut [Vec<(usize, Vec3)>],
    ) -> SweepReport {
        let p = &scene.params;
        if !self.friction.as_ref().is_some_and(|f| f.is_for(p)) {
            self.friction = Some(FrictionLaw::new(p));
        }
        assert!(
            self.layout.matches(scene),
            "the scene of the last evaluation"
        );
        let n = self.layout.n_nodes();
        assert_eq!(inv_mass.len(), n, "one inverse mass per node");
        assert_eq!(self.vel.len(), n, "the last evaluation gathered every node");
        // The velocities of the contacts' nodes: the sweeps read no other.
        for &g in self.fric.nodes(n) {
            let g = g as usize;
            let t = self.layout.node_tube[g] as usize;
            self.vel[g] = scene.tubes[t].v[2 * (g - self.layout.start[t])];
        }
        let law = self.friction.as_ref().expect("set above");
        // Zero everywhere (the scatter below zeroes what the sweeps wrote).
        self.total.resize(n, Vec3::zeros());
        // Zero where the last pass put an axis (the rest of `axis` is zero already).
        for g in self.axis_set.drain(..) {
            if let Some(a) = self.axis.get_mut(g) {
                *a = Vec3::zeros();
            }
        }
        self.axis.resize(n, Vec3::zeros());
        for &(g, a) in axes {
            self.axis[g] = a;
            self.axis_set.push(g);
        }
        self.fric.split = self.config.colour_split;
        let rep = self.fric.sweep(
            law,
            &mut self.vel,
            inv_mass,
            &self.axis,
            &mut self.total,
            p.time_step_us,
            p.friction_sweeps,
            p.friction_tol_um_per_us,
            if p.friction_projected_passes > 0 {
                p.friction_anderson_depth as usize
            } else {
                0
            },
        );
        assert_eq!(imp.len(), scene.tubes.len(), "one impulse list per tube");
        for iv in imp.iter_mut() {
            iv.clear();
        }
        for &g in self.fric.nodes(n) {
            let g = g as usize;
            let t = self.layout.node_tube[g] as usize;
            imp[t].push((2 * (g - self.layout.start[t]), self.total[g]));
            self.total[g] = Vec3::zeros();
        }
        rep
    }

    /// The friction memory of the last [`ContactEngine::friction_pass`] (the forces its
    /// sweeps converged to).
    pub fn friction_response(&mut self, _scene: &Scene) -> Vec<FrictionMemory> {
        self.fric.memory()
    }

    /// The friction contacts of the last evaluation and, after a
    /// [`ContactEngine::friction_pass`], their outcomes.
    pub fn friction_pairs(&self) -> &FrictionPairs {
        &self.fric
    }

    /// The slip speed (um/us) of every friction contact of the last evaluation at the
    /// scene's current velocities (after a step: its end-of-step slips), in the order of
    /// [`ContactEngine::friction_pairs`].
    pub fn slips(&mut self, scene: &Scene) -> Vec<f64> {
        self.gather_velocities(scene);
        self.fric.slips(&self.vel)
    }

    /// [`ContactEngine::slips`] as vectors (tangential relative velocity of A against B's
    /// point), um/us.
    pub fn slip_vectors(&mut self, scene: &Scene) -> Vec<Vec3> {
        self.gather_velocities(scene);
        self.fric.slip_vectors(&self.vel)
    }

    fn gather_velocities(&mut self, scene: &Scene) {
        assert!(
            self.layout.matches(scene),
            "the scene of the last evaluation"
        );
        self.vel.clear();
        for t in &scene.tubes {
            self.vel.extend(t.v.chunks_exact(2).map(|b| b[0]));
        }
    }

    /// Gather the nodes' positions and velocities (a new layout when the scene's tubes
    /// changed), and rebuild the neighbour list when it is stale; true if it was rebuilt.
    fn gather_and_list(&mut self, scene: &Scene, d: f64, law: &LjLaw) -> bool {
        if !self.layout.matches(scene) {
            self.layout = Layout::new(scene);
            self.list.key = None;
        }
        self.pos.clear();
        self.vel.clear();
        for t in &scene.tubes {
            self.pos.extend(t.q.chunks_exact(2).map(|b| b[0]));
            self.vel.extend(t.v.chunks_exact(2).map(|b| b[0]));
        }
        let cfg = self.config;
        let key = (
            scene.cell,
            d + law.r2 + cfg.skin_um,
            cfg.self_exclusion_um,
            cfg.mode,
        );
        let rebuilt = self.list.stale(&self.pos, key, cfg.skin_um);
        if rebuilt {
            let le_max = self.layout.elem_len.iter().fold(0.0f64, |m, &l| m.max(l));
            let min = min_cell_side_um(d + law.r2, cfg.skin_um, le_max);
            assert!(
                scene.cell[0] >= min && scene.cell[1] >= min,
                "periodic cell {:?} um is too small for the contact search: each side must be \
                 at least {min} um (min_cell_side_um)",
                scene.cell
            );
            self.list.build(&self.layout, &self.pos, key);
        }
        rebuilt
    }

    /// Sequential scatter of the node-to-chord reactions onto the chord ends and reduction
    /// of the chunks' sums, in chunk order (fixed, thread-independent); the accumulated
    /// node forces added to `forces`.
    fn scatter(&mut self, forces: &mut [Vec<Vec3>], rebuilt: bool) -> ContactReport {
        let mut rep = ContactReport {
            list_rebuilt: rebuilt,
            ..Default::default()
        };
        self.fric.pairs.clear();
        self.fric.new_step();
        for out in &self.chunks {
            self.fric.pairs.extend_from_slice(&out.fpairs);
            for r in &out.reactions {
                let s = r.seg as usize;
                let f1 = r.f * r.t;
                let f0 = r.f - f1;
                self.acc[s] -= f0;
                self.acc[s + 1] -= f1;
            }
            rep.lj_energy += out.lj_energy;
            rep.wall_energy += out.wall_energy;
            rep.punch_force += out.punch_force;
            rep.substrate_force += out.substrate_force;
            rep.interactions += out.interactions;
            rep.capped += out.capped;
            rep.degenerate += out.degenerate;
            rep.stuck_pairs += out.stuck_pairs;
        }
        for (t, fv) in forces.iter_mut().enumerate() {
            let s0 = self.layout.start[t];
            let nn = self.layout.start[t + 1] - s0;
            assert!(fv.len() >= 2 * nn, "force vector of tube {t} is too short");
            for i in 0..nn {
                fv[2 * i] += self.acc[s0 + i];
            }
        }
        rep
    }
}
