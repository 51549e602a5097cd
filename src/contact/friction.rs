//! Model 6's implicit friction (docs/contact.md, "Friction at the end of the step").
//!
//! The explicit law (models 1-5) applies `-mu P_m g(|v_s|) v_s` from the lagged half-step
//! velocity: at 2 ps one step's impulse is ~1,400x the regularisation speed, so contacts
//! chatter and loaded contacts creep. Here friction is an impulse per contact and step,
//! solved by backward Euler on the law at the end-of-step slip, after the inextensibility
//! projection:
//!
//! 1. The contact evaluation at q_n applies each contact's friction of the last step as a
//!    force (the warm start: `mu P_m psi`, psi the [`FrictionMemory`] ratio projected on
//!    the current tangent plane) together with the Lennard-Jones force. The tubes then take
//!    their step (kick, predictor, projection) with it: p_prev = dt mu P_m psi is in the
//!    end-of-step velocities, through the projection.
//! 2. [`FrictionPairs::sweep`]: Gauss-Seidel sweeps over the contacts, colour by colour
//!    (greedy colours in the contacts' fixed order; no two contacts of a colour share a
//!    node, so a colour is solved in parallel and any thread count gives the same bits).
//!    Per contact: the current slip s_0 (tangential relative velocity of node A and the
//!    point t of chord B), the free slip s_f = s_0 - w p_prev, the new impulse p from
//!    w p = -(|s_f| - x) s_f / |s_f| with x the root of x + w dt mu P_m phi(x) = |s_f|
//!    ([`FrictionLaw::implicit_slip`]), and the change dp = p - p_prev applied at once to
//!    the velocities of A and, split (1 - t, t), of B's nodes. w = 1/m_A + (1 - t)^2 / m_s +
//!    t^2 / m_{s+1}, the contact's exact mobility for the sweeps (lumped masses; nothing
//!    projects between sweeps). Each contact's solve is the exact minimiser of the step's
//!    convex functional (kinetic energy plus dt times the law's dissipation potential) over
//!    its own impulse, so the sweeps are block coordinate descent on it and converge to the
//!    backward-Euler solution of all contacts together. They stop at the tolerance
//!    `friction_tol_um_per_us` or after `friction_sweeps`.
//! 3. The tubes apply the sum of the sweeps' dp as velocity changes M^-1 dp and position
//!    changes dt M^-1 dp, **without a second projection**
//!    ([`crate::integrate::apply_impulses`]): a projection after the correction would take
//!    back the part of it the constraints resist, and the slip would return. The next
//!    step's projection restores the constraints (at the end of a step they hold to within
//!    dt |M^-1 dp|).

use rayon::prelude::*;

use super::anderson::AndersonHistory;
use super::law::{FrictionLaw, SLIP_LANES};
use crate::model::{FrictionMemory, Vec3};

/// One node-to-chord contact with friction, recorded by the contact evaluation at q_n.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FrictionPair {
    /// Global index of node A.
    pub node: u32,
    /// Global index of the first node of segment B.
    pub seg: u32,
    /// Position of the closest point along B's chord, 0..1.
    pub t: f64,
    /// Unit normal from B's closest point to A.
    pub dir: Vec3,
    /// Pseudo-normal force P_m, pN.
    pub pm: f64,
    /// The friction force on A applied in this step's kick (the warm start), pN.
    pub warm: Vec3,
}

/// What one contact's friction did in a step.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PairOutcome {
    /// Change of the impulse on A, fg um/us.
    pub dp: Vec3,
    /// The new friction force on A over mu P_m (dimensionless).
    pub ratio: Vec3,
    /// The slip speed the law solve expects at the end of the step, um/us.
    pub slip: f64,
    /// The mobility the sweep used, 1/fg.
    pub w: f64,
}

/// The friction contacts of one step and their outcomes.
#[derive(Debug, Clone, Default)]
pub struct FrictionPairs {
    /// The contacts, sorted by (node, seg).
    pub pairs: Vec<FrictionPair>,
    /// The outcome of each in the last sweep of [`FrictionPairs::sweep`].
    pub outcomes: Vec<PairOutcome>,
    /// The contacts by colour: contacts of one colour share no node.
    order: Vec<u32>,
    /// Start of each colour in `order` (one more entry than colours).
    colour_start: Vec<usize>,
    /// Per global node: the colours of the contacts touching it (bit c = colour c).
    used: Vec<u128>,
    /// The outcomes of one colour, in `order`.
    scratch: Vec<PairOutcome>,
    /// Per global node: the last sweep (from 1) in which a contact's correction on it
    /// exceeded a tenth of the tolerance.
    moved: Vec<u32>,
    /// The passes of this step as [`FrictionPairs::anderson_mix`] needs them.
    anderson: AndersonHistory,
    /// The mixing's change of each contact's impulse (reused from pass to pass).
    mix_change: Vec<Vec3>,
    /// When a colour is solved in parallel (set by the contact engine from its config).
    pub split: ColourSplit,
    /// The colouring in `order` is that of the step's contacts for this many nodes (the
    /// passes of a step sweep the same contacts; [`FrictionPairs::new_step`] clears it,
    /// and whoever replaces `pairs` calls that).
    coloured_for: Option<usize>,
    /// The global nodes of the contacts, ascending, each once (set with the colouring).
    nodes: Vec<u32>,
}

/// What the sweeps of one step's friction did.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SweepReport {
    /// Gauss-Seidel sweeps done.
    pub sweeps: u32,
    /// The largest change of a contact's slip speed by its own correction in the last
    /// sweep, w |dp|, um/us.
    pub change: f64,
    /// Contacts whose own correction in the last sweep changed their slip speed by more
    /// than the tolerance (`friction_tol_um_per_us`): how far from converged the sweeps
    /// (or, over a step's passes, the last pass) stopped.
    pub above: u32,
    /// Colours of the contacts (sets of contacts that share no node).
    pub colours: u32,
    /// Contacts with friction.
    pub contacts: u32,
    /// Contact solves over the sweeps (a contact whose nodes did not move is not solved
    /// again).
    pub solves: u64,
}

/// When a colour's contacts are solved in parallel, and in how large tasks
/// ([`crate::contact::ContactConfig::colour_split`]). The same bits for any split: a
/// colour's contacts share no node, so each is solved from the same inputs however the
/// colour is cut.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ColourSplit {
    /// Contacts of one colour from which the colour is solved in parallel (a paper turf's
    /// colours have tens; cells of thousands of tubes reach it).
    pub parallel_from: usize,
    /// Contacts per parallel task.
    pub chunk: usize,
}

impl Default for ColourSplit {
    fn default() -> Self {
        ColourSplit {
            parallel_from: 4096,
            chunk: 1024,
        }
    }
}

/// The warm start of contact (node, seg) from the last step's memory (sorted by (node,
/// seg)), for its current unit normal `dir` and friction scale mu P_m (pN): the last
/// step's friction force on the current tangent plane, scaled down where it exceeds its
/// last ratio to mu P_m at the current P_m (a contact that separates lets go).
pub fn warm_start(memory: &[FrictionMemory], node: u32, seg: u32, dir: Vec3, mu_pm: f64) -> Vec3 {
    let Ok(i) = memory.binary_search_by(|m| (m.node, m.seg).cmp(&(node, seg))) else {
        return Vec3::zeros();
    };
    let f = Vec3::from(memory[i].force);
    let ft = f - dir * f.dot(&dir);
    let bound = memory[i].ratio * mu_pm;
    let n = ft.norm();
    if n > bound { ft * (bound / n) } else { ft }
}

/// The velocity change of a node of inverse mass `w` under impulse `p`, restricted to
/// `axis` when that is nonzero (a top end stuck to the punch moves along z only).
#[inline]
fn node_dv(p: Vec3, w: f64, axis: Vec3) -> Vec3 {
    if axis == Vec3::zeros() {
        p * w
    } else {
        axis * (p.dot(&axis) * w)
    }
}

impl FrictionPairs {
    /// Colour the contacts greedily in their order (fixed): each contact takes the lowest
    /// colour that no contact sharing one of its three nodes has. `n` nodes in all.
    fn colour(&mut self, n: usize) {
        if self.coloured_for == Some(n) && self.order.len() == self.pairs.len() {
            return;
        }
        self.coloured_for = Some(n);
        self.used.clear();
        self.used.resize(n, 0);
        let mut colour = Vec::with_capacity(self.pairs.len());
        let mut counts = [0usize; 128];
        let mut ncol = 0;
        for p in &self.pairs {
            let (g, s) = (p.node as usize, p.seg as usize);
            let taken = self.used[g] | self.used[s] | self.used[s + 1];
            // More than 128 contacts on one node's neighbourhood would need a wider mask;
            // the last colour then takes the rest (a Jacobi step among them, still
            // deterministic), which no turf reaches.
            let c = (!taken).trailing_zeros().min(127) as usize;
            let bit = 1u128 << c;
            self.used[g] |= bit;
            self.used[s] |= bit;
            self.used[s + 1] |= bit;
            colour.push(c as u8);
            counts[c] += 1;
            ncol = ncol.max(c + 1);
        }
        self.colour_start.clear();
        self.colour_start.push(0);
        for c in 0..ncol {
            let last = *self.colour_start.last().expect("pushed");
            self.colour_start.push(last + counts[c]);
        }
        let mut next = self.colour_start.clone();
        self.order.clear();
        self.order.resize(self.pairs.len(), 0);
        for (i, &c) in colour.iter().enumerate() {
            self.order[next[c as usize]] = i as u32;
            next[c as usize] += 1;
        }
        self.nodes.clear();
        for p in &self.pairs {
            self.nodes.extend([p.node, p.seg, p.seg + 1]);
        }
        self.nodes.sort_unstable();
        self.nodes.dedup();
    }

    /// The global nodes of the step's contacts (`n` nodes in all), ascending, each once:
    /// the only nodes whose velocities the sweeps read and change.
    pub fn nodes(&mut self, n: usize) -> &[u32] {
        self.colour(n);
        &self.nodes
    }

    /// Forget the passes of the last step (its contacts are replaced).
    pub fn new_step(&mut self) {
        self.coloured_for = None;
        self.anderson.clear();
    }

    /// Gauss-Seidel sweeps of the backward-Euler friction law over the contacts (see the
    /// module text), colour by colour: the contacts of one colour are solved in parallel
    /// (they share no node), and their impulse changes go into `vel` (the velocity of each
    /// global node, um/us) before the next colour. `inv_mass` is each node's scalar inverse
    /// lumped mass (0 when fixed), `axis` a unit axis for a node that moves along it only
    /// (zero otherwise), `total` collects the impulse change on each node over the sweeps
    /// (not cleared). The sweeps stop after the first whose largest change of a contact's
    /// slip speed is at most `tol` (um/us), or after `max_sweeps`. Each contact's new force
    /// becomes its `warm` at once. Thread-independent: the colours, their order and every
    /// contact's inputs are fixed by the contacts alone. With `anderson` > 0 (the passes of
    /// `friction_projected_passes`) the sweeps' result is mixed with the earlier passes'
    /// of this step (`FrictionPairs::anderson_mix`).
    #[allow(clippy::too_many_arguments)]
    pub fn sweep(
        &mut self,
        law: &FrictionLaw,
        vel: &mut [Vec3],
        inv_mass: &[f64],
        axis: &[Vec3],
        total: &mut [Vec3],
        dt: f64,
        max_sweeps: u64,
        tol: f64,
        anderson: usize,
    ) -> SweepReport {
        self.colour(vel.len());
        let started: Vec<Vec3> = if anderson > 0 {
            let mut x = self.anderson.vector(self.pairs.len());
            for (x, p) in x.iter_mut().zip(&self.pairs) {
                *x = p.warm * dt;
            }
            x
        } else {
            Vec::new()
        };
        self.outcomes
            .resize(self.pairs.len(), PairOutcome::default());
        let mut rep = SweepReport {
            colours: (self.colour_start.len() - 1) as u32,
            contacts: self.pairs.len() as u32,
            ..Default::default()
        };
        // A contact is solved again only where one of its nodes moved in this sweep or
        // the last (its inputs are otherwise what it converged to).
        self.moved.clear();
        self.moved.resize(vel.len(), 0);
        let mix = Mix {
            law,
            inv_mass,
            axis,
            dt,
        };
        for k in 1..=max_sweeps.max(1) as u32 {
            let (mut change, mut above) = (0.0f64, 0u32);
            for c in 0..self.colour_start.len() - 1 {
                self.solve_colour(c, k, &mix, vel);
                let a = self.apply_colour(c, k, &mix, vel, total, tol);
                rep.solves += a.solves;
                change = change.max(a.change);
                above += a.above;
            }
            rep.sweeps += 1;
            rep.change = change;
            rep.above = above;
            if !(change > tol) {
                break;
            }
        }
        if anderson > 0 {
            self.anderson_mix(started, anderson, &mix, vel, total);
        }
        rep
    }

    /// Sweep `k`'s outcomes of the contacts of colour `c` at the velocities `vel`, into
    /// `scratch` (one per contact of the colour, in its order; `w` NaN where the contact is
    /// not solved again). A colour's contacts share no node, so they are solved
    /// independently: the same bits in parallel or not; small colours run on this thread
    /// (a parallel dispatch costs more than they do).
    fn solve_colour(&mut self, c: usize, k: u32, mix: &Mix<'_>, vel: &[Vec3]) {
        let ids = &self.order[self.colour_start[c]..self.colour_start[c + 1]];
        self.scratch.resize(ids.len(), PairOutcome::default());
        let inputs = ColourInputs {
            pairs: &self.pairs,
            vel,
            moved: &self.moved,
            last: &self.outcomes,
            mix,
            k,
        };
        let split = self.split;
        if ids.len() >= split.parallel_from {
            let chunk = split.chunk.max(1);
            ids.par_chunks(chunk)
                .zip(self.scratch.par_chunks_mut(chunk))
                .for_each(|(ids, outs)| inputs.solve(ids, outs));
        } else {
            inputs.solve(ids, &mut self.scratch[..]);
        }
    }

    /// The outcomes of colour `c` ([`FrictionPairs::solve_colour`]) applied: each solved
    /// contact's impulse change into the velocities of its three nodes and into `total`,
    /// its new force as its warm start, its nodes marked as moved in sweep `k` where its
    /// slip changed by more than a tenth of the sweeps' tolerance `tol`; the changes
    /// beyond `tol` counted.
    fn apply_colour(
        &mut self,
        c: usize,
        k: u32,
        mix: &Mix<'_>,
        vel: &mut [Vec3],
        total: &mut [Vec3],
        tol: f64,
    ) -> ColourApplied {
        let significant = 0.1 * tol;
        let (inv_mass, axis) = (mix.inv_mass, mix.axis);
        let (mut change, mut solves, mut above) = (0.0f64, 0u64, 0u32);
        let ids = &self.order[self.colour_start[c]..self.colour_start[c + 1]];
        for (&i, o) in ids.iter().zip(&self.scratch) {
            if o.w.is_nan() {
                // Not solved again: its last outcome stands, with no change.
                self.outcomes[i as usize].dp = Vec3::zeros();
                continue;
            }
            solves += 1;
            let p = &mut self.pairs[i as usize];
            let (g, s) = (p.node as usize, p.seg as usize);
            let d1 = o.dp * p.t;
            let d0 = o.dp - d1;
            vel[g] += node_dv(o.dp, inv_mass[g], axis[g]);
            vel[s] -= node_dv(d0, inv_mass[s], axis[s]);
            vel[s + 1] -= node_dv(d1, inv_mass[s + 1], axis[s + 1]);
            total[g] += o.dp;
            total[s] -= d0;
            total[s + 1] -= d1;
            p.warm = o.ratio * (mix.law.mu * p.pm);
            let ch = o.w * o.dp.norm();
            if ch > significant {
                self.moved[g] = k;
                self.moved[s] = k;
                self.moved[s + 1] = k;
            }
            change = change.max(ch);
            above += u32::from(ch > tol);
            self.outcomes[i as usize] = *o;
        }
        ColourApplied {
            change,
            solves,
            above,
        }
    }

    /// Anderson mixing of the passes of one step (`friction_anderson_depth`; docs/contact.md,
    /// "Friction in models 7 and 8"). A pass maps the impulses it starts from, x
    /// (per contact), to the sweeps' result x + r; a projection then follows. The passes are
    /// a fixed-point iteration whose fixed point (r = 0 on projected velocities) is friction
    /// and constraints solved together; it converges slowly (a pass holds a contact by its
    /// node alone, the projection spreads part of that along the tube). With the last
    /// `depth` + 1 passes' x_j and r_j, the next iterate is x_k + r_k - sum_j g_j (dX_j +
    /// dR_j), g minimising |r_k - sum_j g_j dR_j| (dX_j = x_{j+1} - x_j, dR_j likewise;
    /// least squares over all contacts' components, summed in the contacts' order). The
    /// difference from the sweeps' result goes into the velocities and `total` as the
    /// sweeps' impulses do, and into the contacts' forces.
    fn anderson_mix(
        &mut self,
        started: Vec<Vec3>,
        depth: usize,
        mix: &Mix<'_>,
        vel: &mut [Vec3],
        total: &mut [Vec3],
    ) {
        let dt = mix.dt;
        let n = self.pairs.len();
        let mut r = self.anderson.vector(n);
        for ((ri, p), x) in r.iter_mut().zip(&self.pairs).zip(&started) {
            *ri = p.warm * dt - x;
        }
        let mut change = std::mem::take(&mut self.mix_change);
        change.resize(n, Vec3::zeros());
        let mixed = self.anderson.push(started, r, depth, &mut change);
        let law = mix.law;
        if mixed {
            for ((p, o), &c) in self.pairs.iter_mut().zip(&mut self.outcomes).zip(&change) {
                if c == Vec3::zeros() || !(p.pm > 0.0) || !(law.mu > 0.0) {
                    continue;
                }
                let (gn, s) = (p.node as usize, p.seg as usize);
                let d1 = c * p.t;
                let d0 = c - d1;
                vel[gn] += node_dv(c, mix.inv_mass[gn], mix.axis[gn]);
                vel[s] -= node_dv(d0, mix.inv_mass[s], mix.axis[s]);
                vel[s + 1] -= node_dv(d1, mix.inv_mass[s + 1], mix.axis[s + 1]);
                total[gn] += c;
                total[s] -= d0;
                total[s + 1] -= d1;
                p.warm += c / dt;
                o.ratio = p.warm / (law.mu * p.pm);
            }
        }
        self.mix_change = change;
    }

    /// The friction memory of the step (every contact with a nonzero pseudo-normal force),
    /// sorted by (node, seg), after [`FrictionPairs::sweep`] (the applied force is then
    /// each contact's `warm`).
    pub fn memory(&self) -> Vec<FrictionMemory> {
        self.pairs
            .iter()
            .zip(&self.outcomes)
            .filter(|(p, _)| p.pm > 0.0)
            .map(|(p, o)| FrictionMemory {
                node: p.node,
                seg: p.seg,
                force: [p.warm.x, p.warm.y, p.warm.z],
                ratio: o.ratio.norm(),
            })
            .collect()
    }

    /// The tangential slip speed of every contact at the velocities `vel` (um/us): the
    /// relative velocity of A and the point t of chord B, normal part removed.
    pub fn slips(&self, vel: &[Vec3]) -> Vec<f64> {
        self.slip_vectors(vel).iter().map(|s| s.norm()).collect()
    }

    /// The tangential slip velocity of every contact at the velocities `vel`, um/us.
    pub fn slip_vectors(&self, vel: &[Vec3]) -> Vec<Vec3> {
        self.pairs.iter().map(|p| slip_of(p, vel)).collect()
    }
}

/// What [`FrictionPairs::apply_colour`] found of a colour's outcomes.
struct ColourApplied {
    /// The largest change of a contact's slip speed, um/us.
    change: f64,
    /// Contacts solved.
    solves: u64,
    /// Contacts whose slip changed by more than the sweeps' tolerance.
    above: u32,
}

/// What a sweep's contact solves and [`FrictionPairs::anderson_mix`] need of the sweeps'
/// inputs.
struct Mix<'a> {
    law: &'a FrictionLaw,
    inv_mass: &'a [f64],
    axis: &'a [Vec3],
    dt: f64,
}

/// The inputs of one colour's contact solves in sweep `k` ([`FrictionPairs::solve_colour`]).
struct ColourInputs<'a> {
    pairs: &'a [FrictionPair],
    vel: &'a [Vec3],
    /// The last sweep in which each node moved.
    moved: &'a [u32],
    /// Each contact's outcome of the last sweep.
    last: &'a [PairOutcome],
    mix: &'a Mix<'a>,
    k: u32,
}

impl ColourInputs<'_> {
    /// The outcomes of the contacts `ids` into `outs`, SLIP_LANES at a time with their law
    /// solves interleaved (`FrictionLaw::implicit_slips_from`: the bits of one by one).
    fn solve(&self, ids: &[u32], outs: &mut [PairOutcome]) {
        let (law, k) = (self.mix.law, self.k);
        for (ids, outs) in ids.chunks(SLIP_LANES).zip(outs.chunks_mut(SLIP_LANES)) {
            let mut preps = [None; SLIP_LANES];
            let (mut free, mut a, mut guess) =
                ([0.0; SLIP_LANES], [0.0; SLIP_LANES], [0.0; SLIP_LANES]);
            let mut slot = [0usize; SLIP_LANES];
            let mut m = 0;
            for (j, (&i, o)) in ids.iter().zip(outs.iter_mut()).enumerate() {
                let p = &self.pairs[i as usize];
                let (g, s) = (p.node as usize, p.seg as usize);
                let moved = self.moved[g].max(self.moved[s]).max(self.moved[s + 1]);
                if !(k == 1 || moved + 1 >= k) {
                    *o = PairOutcome {
                        w: f64::NAN,
                        ..Default::default()
                    };
                    continue;
                }
                match prepare_pair(p, law, self.vel, self.mix.inv_mass, self.mix.dt) {
                    Err(done) => *o = done,
                    Ok(q) => {
                        // The friction ratio of the last sweep, or in the first sweep of
                        // the warm start (the last step's), starts the law's Newton
                        // iteration.
                        guess[m] = if k == 1 {
                            p.warm.norm() / (law.mu * p.pm)
                        } else {
                            self.last[i as usize].ratio.norm()
                        };
                        (free[m], a[m], slot[m]) = (q.free, q.w * q.c, j);
                        preps[m] = Some(q);
                        m += 1;
                    }
                }
            }
            let mut x = [0.0; SLIP_LANES];
            law.implicit_slips_from(&free[..m], &a[..m], &guess[..m], &mut x[..m]);
            for l in 0..m {
                let q = preps[l].expect("prepared above");
                outs[slot[l]] = finish_pair(&q, x[l]);
            }
        }
    }
}

/// Tangential relative velocity of a contact's A against B's point t.
#[inline]
fn slip_of(p: &FrictionPair, vel: &[Vec3]) -> Vec3 {
    let s = p.seg as usize;
    let vb = vel[s] * (1.0 - p.t) + vel[s + 1] * p.t;
    let vr = vel[p.node as usize] - vb;
    vr - p.dir * vr.dot(&p.dir)
}

/// One contact's inputs to its law solve ([`prepare_pair`]).
#[derive(Debug, Clone, Copy)]
struct Prepared {
    /// Friction scale dt mu P_m, fg um/us.
    c: f64,
    /// Mobility, 1/fg.
    w: f64,
    /// The impulse of the friction already applied, fg um/us.
    p_prev: Vec3,
    /// The slip without friction, and its speed, um/us.
    s_free: Vec3,
    free: f64,
}

/// The first half of a contact's solve, up to its law solve; `Err` with the outcome where
/// there is nothing to solve (no friction scale or no mobility: the applied friction is
/// taken back).
#[inline]
fn prepare_pair(
    p: &FrictionPair,
    law: &FrictionLaw,
    vel: &[Vec3],
    inv_mass: &[f64],
    dt: f64,
) -> Result<Prepared, PairOutcome> {
    let (g, s, t) = (p.node as usize, p.seg as usize, p.t);
    let c = dt * law.mu * p.pm;
    // The contact's mobility from the lumped masses: node g, and B's point t between its
    // two nodes (which move independently within the sweeps: no projection runs between
    // them).
    let w = inv_mass[g] + (1.0 - t) * (1.0 - t) * inv_mass[s] + t * t * inv_mass[s + 1];
    let s0 = slip_of(p, vel);
    if !(c > 0.0) || !(w > 0.0) {
        return Err(PairOutcome {
            dp: -p.warm * dt,
            ..Default::default()
        });
    }
    let p_prev = p.warm * dt;
    let s_free = s0 - p_prev * w;
    Ok(Prepared {
        c,
        w,
        p_prev,
        s_free,
        free: s_free.norm(),
    })
}

/// The second half: the outcome for the law's end-of-step slip speed `x`.
#[inline]
fn finish_pair(q: &Prepared, x: f64) -> PairOutcome {
    let p_new = if q.free > 0.0 {
        q.s_free * (-(q.free - x) / (q.w * q.free))
    } else {
        Vec3::zeros()
    };
    PairOutcome {
        dp: p_new - q.p_prev,
        ratio: p_new / q.c,
        slip: x,
        w: q.w,
    }
}
