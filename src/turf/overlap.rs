//! Overlap detection between tube centre lines, periodic in x and y, in two geometries.
//!
//! 1. **True centre lines.** Each element's Hermite centre line is represented by
//!    [`SUB_CHORDS`] chords through equally spaced points of the element (`Tube::eval`). A
//!    chord approximates its piece of the cubic to within its sagitta kappa l^2 / 8 (l = 25
//!    nm: 0.08 nm at kappa = 1/um, 0.4 nm at kappa = 5/um). This is what keeps tubes from
//!    interpenetrating, including crossings in the middle of two elements, which no
//!    node sees.
//! 2. **The contact's geometry.** The force law sees the distance from a node to the
//!    straight chord of an element of another tube (or of a far part of its own tube), with
//!    the contact's ownership and self-exclusion rules: [`crate::contact::geom::node_chord`]
//!    and [`crate::contact::list::pair_flags`], called here, not copied. A chord deviates
//!    from its cubic by up to the element's sagitta kappa L^2 / 8 (L = 100 nm: 1.25 nm at
//!    kappa = 1/um), so geometry 1 alone lets node-to-chord wall distances start far inside
//!    the repulsive core (docs/turf.md, "Overlaps").
//!
//! Both are checked against the same centre-line clearance (the generator's D + r_eq).
//! Periodic images: sub-chords by the minimum image of their midpoints; node-to-chord pairs
//! by the image of the element nearest the node (`contact::geom::image_shift`, as the force
//! evaluation does), so a tube's own periodic images are seen too. Same-tube sub-chords
//! closer than [`SELF_EXCLUSION_UM`] along the tube are not compared; same-tube node-chord
//! pairs follow the contact's self-exclusion ([`ContactConfig::default`]).
//!
//! The accepted tubes live in two bucket grids (periodic in x and y, clamped in z): their
//! sub-chords (bins at least clearance + sub-chord length wide) and their elements (bins at
//! least clearance + element length wide), so a query looks at 27 bins of each.

use super::seeds::min_image;
use crate::contact::ContactConfig;
use crate::contact::geom::{image_shift, node_chord, segment_segment, shifted};
use crate::contact::list::pair_flags;
use crate::model::{Tube, Vec3};

/// Chords per element used for distance checks.
pub const SUB_CHORDS: usize = 4;

/// Same-tube chords closer than this along the tube (um, between chord midpoints) are not
/// compared.
pub const SELF_EXCLUSION_UM: f64 = 0.1;

/// Closest distance between segments [p0, p1] and [q0, q1], um.
pub fn segment_distance(p0: Vec3, p1: Vec3, q0: Vec3, q1: Vec3) -> f64 {
    segment_segment(p0, p1, q0, q1).2.sqrt()
}

/// Closest points (on [p0, p1], on [q0, q1]) of two segments (the contact module's
/// segment-segment kernel).
pub fn segment_closest(p0: Vec3, p1: Vec3, q0: Vec3, q1: Vec3) -> (Vec3, Vec3) {
    let (s, t, _) = segment_segment(p0, p1, q0, q1);
    (p0 + (p1 - p0) * s, q0 + (q1 - q0) * t)
}

/// A chord of a tube: end points (unwrapped), tube index and position along the tube.
#[derive(Debug, Clone, Copy)]
struct Chord {
    p0: Vec3,
    p1: Vec3,
    tube: usize,
    /// Arc length of the chord midpoint along its tube, um.
    s_mid: f64,
}

/// The chords of one tube, in order along the tube.
fn tube_chords(tube: &Tube, index: usize) -> Vec<Chord> {
    let mut out = Vec::with_capacity(tube.n_elem() * SUB_CHORDS);
    let le = tube.elem_len;
    for e in 0..tube.n_elem() {
        let mut prev = tube.eval(e, 0.0).0;
        for k in 1..=SUB_CHORDS {
            let xi = k as f64 / SUB_CHORDS as f64;
            let p = tube.eval(e, xi).0;
            out.push(Chord {
                p0: prev,
                p1: p,
                tube: index,
                s_mid: (e as f64 + (k as f64 - 0.5) / SUB_CHORDS as f64) * le,
            });
            prev = p;
        }
    }
    out
}

/// A place where a candidate tube comes too close to something.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Violation {
    /// Arc length along the candidate (chord midpoint), um.
    pub s_um: f64,
    /// The distance found there, um.
    pub distance_um: f64,
    /// The other tube (may be the candidate itself through a periodic image).
    pub other: usize,
    /// Unit vector from the other chord's closest point to the candidate's (a fixed
    /// horizontal fallback when the centre lines touch).
    pub direction: Vec3,
}

/// Bucket geometry: bins at least `hmin` wide, periodic in x and y over the cell, clamped
/// in z over [-tube_len - hmin, tube_len + hmin] (where every node of a tube clamped at z = 0
/// lies).
#[derive(Debug, Clone)]
struct Bins {
    cell: [f64; 2],
    n: [usize; 3],
    h: [f64; 3],
    z0: f64,
}

impl Bins {
    fn new(cell: [f64; 2], tube_len: f64, hmin: f64) -> Self {
        let nx = ((cell[0] / hmin).floor() as usize).clamp(1, 512);
        let ny = ((cell[1] / hmin).floor() as usize).clamp(1, 512);
        let z0 = -tube_len - hmin;
        let zr = 2.0 * tube_len + 2.0 * hmin;
        let nz = ((zr / hmin).floor() as usize).clamp(1, 4096);
        Bins {
            cell,
            n: [nx, ny, nz],
            h: [cell[0] / nx as f64, cell[1] / ny as f64, zr / nz as f64],
            z0,
        }
    }

    fn len(&self) -> usize {
        self.n[0] * self.n[1] * self.n[2]
    }

    fn of(&self, p: Vec3) -> [usize; 3] {
        let wx = p.x.rem_euclid(self.cell[0]);
        let wy = p.y.rem_euclid(self.cell[1]);
        let ix = ((wx / self.h[0]) as usize).min(self.n[0] - 1);
        let iy = ((wy / self.h[1]) as usize).min(self.n[1] - 1);
        let iz = (((p.z - self.z0) / self.h[2]).max(0.0) as usize).min(self.n[2] - 1);
        [ix, iy, iz]
    }

    /// p folded into the cell in x and y.
    fn wrap(&self, p: Vec3) -> [f64; 3] {
        [
            p.x.rem_euclid(self.cell[0]),
            p.y.rem_euclid(self.cell[1]),
            p.z,
        ]
    }

    /// Squared minimum-image distance between two folded points (a prefilter: no division,
    /// no rounding).
    fn dist2(&self, a: &[f64; 3], b: &[f64; 3]) -> f64 {
        let fold = |d: f64, l: f64| {
            if d > 0.5 * l {
                d - l
            } else if d < -0.5 * l {
                d + l
            } else {
                d
            }
        };
        let dx = fold(b[0] - a[0], self.cell[0]);
        let dy = fold(b[1] - a[1], self.cell[1]);
        let dz = b[2] - a[2];
        dx * dx + dy * dy + dz * dz
    }

    fn flat(&self, [ix, iy, iz]: [usize; 3]) -> usize {
        (iz * self.n[1] + iy) * self.n[0] + ix
    }

    /// The bin of p and its neighbours (at most 27, each once).
    fn around(&self, p: Vec3) -> impl Iterator<Item = usize> {
        let [ix, iy, iz] = self.of(p);
        let (xs, nx) = Self::periodic_neighbours(ix, self.n[0]);
        let (ys, ny) = Self::periodic_neighbours(iy, self.n[1]);
        let mut out = [0usize; 27];
        let mut k = 0;
        for z in iz.saturating_sub(1)..=(iz + 1).min(self.n[2] - 1) {
            for &y in &ys[..ny] {
                for &x in &xs[..nx] {
                    out[k] = self.flat([x, y, z]);
                    k += 1;
                }
            }
        }
        out.into_iter().take(k)
    }

    /// Neighbour indices (deduplicated) of i along a periodic axis of n bins, and how many.
    fn periodic_neighbours(i: usize, n: usize) -> ([usize; 3], usize) {
        if n >= 3 {
            ([(i + n - 1) % n, i, (i + 1) % n], 3)
        } else {
            ([0, 1, 2], n)
        }
    }
}

/// Unit vector along `sep`, or (when the centre lines touch) a fixed direction normal to
/// `axis`.
fn unit_or_normal(sep: Vec3, axis: Vec3) -> Vec3 {
    let d = sep.norm();
    if d > 1e-12 {
        return sep / d;
    }
    let c = axis.cross(&Vec3::z());
    if c.norm() > 1e-12 {
        c.normalize()
    } else {
        Vec3::x()
    }
}

/// The contact's closest point (chord parameter, point) of node `a` on element `j` of a tube
/// with nodes `b`, taken at the image of the element nearest to `a` (as the force evaluation
/// does); None when a neighbouring element owns the pair.
fn node_to_element(
    a: Vec3,
    b: &[Vec3],
    j: usize,
    flags: u8,
    cell: [f64; 2],
) -> Option<(f64, Vec3)> {
    let sh = image_shift((b[j] + b[j + 1]) * 0.5, a, cell);
    node_chord(a, shifted(b[j], sh), shifted(b[j + 1], sh), flags, || {
        shifted(b[j - 1], sh)
    })
}

/// Calls `f(i, j)` for every i of `za` and j of `zb` with |za\[i\] - zb\[j\]| <= hz (heights,
/// um), i ascending (through `zb` sorted by height: O(n log n + pairs) instead of O(n^2)).
fn z_window(za: &[f64], zb: &[f64], hz: f64, mut f: impl FnMut(usize, usize)) {
    let mut order: Vec<usize> = (0..zb.len()).collect();
    order.sort_by(|&a, &b| zb[a].total_cmp(&zb[b]));
    let sorted: Vec<f64> = order.iter().map(|&j| zb[j]).collect();
    for (i, &z) in za.iter().enumerate() {
        let start = sorted.partition_point(|&x| x < z - hz);
        for (&j, &x) in order[start..].iter().zip(&sorted[start..]) {
            if x > z + hz {
                break;
            }
            f(i, j);
        }
    }
}

/// Node positions of a tube.
fn nodes_of(tube: &Tube) -> Vec<Vec3> {
    (0..tube.n_nodes()).map(|k| tube.pos(k)).collect()
}

/// An element of an accepted tube in the element grid.
#[derive(Debug, Clone, Copy)]
struct Elem {
    /// Slot of the accepted tube (insertion order).
    slot: u32,
    /// Element index along the tube.
    e: u32,
    /// Midpoint folded into the cell (x, y) and z, um.
    mid: [f64; 3],
}

/// What the checks of [`ChordGrid::violations`] found on a candidate: the closest distance
/// and, per sub-chord of the candidate, its worst violation.
#[derive(Debug, Clone)]
struct Findings {
    /// Distances below this are violations, um.
    limit: f64,
    /// Element length of the candidate, um.
    le: f64,
    /// Closest distance seen, um.
    closest: f64,
    /// Per sub-chord of the candidate: the violation with the smallest distance.
    worst: Vec<Option<Violation>>,
}

impl Findings {
    /// Nothing found yet on a candidate of `n_chords` sub-chords, elements `le` long,
    /// violations below `limit`.
    fn new(n_chords: usize, le: f64, limit: f64) -> Self {
        Findings {
            limit,
            le,
            closest: f64::INFINITY,
            worst: vec![None; n_chords],
        }
    }

    /// The sub-chord of the candidate at arc length `s`.
    fn slot_of(&self, s: f64) -> usize {
        ((s / self.le * SUB_CHORDS as f64) as usize).min(self.worst.len() - 1)
    }

    /// Note the distance `d` (and push direction `dir`) found at arc length `s` of the
    /// candidate to tube `other`: kept as the closest distance if it is, and as the
    /// violation of its sub-chord if below the limit and worse than the one held.
    fn note(&mut self, s: f64, other: usize, (d, dir): (f64, Vec3)) {
        self.closest = self.closest.min(d);
        let k = self.slot_of(s);
        if d < self.limit && self.worst[k].is_none_or(|f: Violation| d < f.distance_um) {
            self.worst[k] = Some(Violation {
                s_um: s,
                distance_um: d,
                other,
                direction: dir,
            });
        }
    }

    /// The violations in order along the candidate, and the closest distance.
    fn into_sorted(self) -> (Vec<Violation>, f64) {
        let mut out: Vec<Violation> = self.worst.into_iter().flatten().collect();
        out.sort_by(|a, b| a.s_um.total_cmp(&b.s_um));
        (out, self.closest)
    }
}

/// Bucket grids of the accepted tubes: their sub-chords (true centre lines) and their
/// elements (the contact's node-to-chord geometry).
#[derive(Debug, Clone)]
pub struct ChordGrid {
    cell: [f64; 2],
    clearance: f64,
    self_exclusion: f64,
    sub: Bins,
    sub_bins: Vec<Vec<u32>>,
    chords: Vec<Chord>,
    /// Per chord: midpoint folded into the cell, half length (um).
    chord_mids: Vec<([f64; 3], f64)>,
    el: Bins,
    /// Per element bin: the accepted elements whose midpoint lies in it.
    el_bins: Vec<Vec<Elem>>,
    /// Per slot (insertion order): tube index, element length, node positions.
    accepted: Vec<(usize, f64, Vec<Vec3>)>,
}

impl ChordGrid {
    /// Grid for a cell, tubes of arc length `tube_len` with elements `elem_len`, checking
    /// centre-line distance against `clearance`.
    pub fn new(cell: [f64; 2], tube_len: f64, elem_len: f64, clearance: f64) -> Self {
        let sub = Bins::new(
            cell,
            tube_len,
            clearance + elem_len / SUB_CHORDS as f64 * 1.01,
        );
        let el = Bins::new(cell, tube_len, clearance + elem_len * 1.01);
        ChordGrid {
            cell,
            clearance,
            self_exclusion: ContactConfig::default().self_exclusion_um,
            sub_bins: vec![Vec::new(); sub.len()],
            sub,
            chords: Vec::new(),
            chord_mids: Vec::new(),
            el_bins: vec![Vec::new(); el.len()],
            el,
            accepted: Vec::new(),
        }
    }

    /// The periodic shift that brings chord `b` to the image nearest chord `a` (by their
    /// midpoints).
    fn image_shift(&self, a: &Chord, b: &Chord) -> Vec3 {
        let ma = 0.5 * (a.p0 + a.p1);
        let mb = 0.5 * (b.p0 + b.p1);
        let d = mb - ma;
        Vec3::new(
            min_image(d.x, self.cell[0]) - d.x,
            min_image(d.y, self.cell[1]) - d.y,
            0.0,
        )
    }

    fn closest(&self, a: &Chord, b: &Chord) -> (f64, Vec3) {
        let shift = self.image_shift(a, b);
        let (ca, cb) = segment_closest(a.p0, a.p1, b.p0 + shift, b.p1 + shift);
        let sep = ca - cb;
        let dist = sep.norm();
        let dir = if dist > 1e-12 {
            sep / dist
        } else {
            let c = (a.p1 - a.p0).cross(&(b.p1 - b.p0));
            if c.norm() > 1e-12 {
                c.normalize()
            } else {
                Vec3::x()
            }
        };
        (dist, dir)
    }

    fn distance(&self, a: &Chord, b: &Chord) -> f64 {
        let shift = self.image_shift(a, b);
        segment_distance(a.p0, a.p1, b.p0 + shift, b.p1 + shift)
    }

    /// Check a candidate tube (index `index`, not yet inserted) against the accepted tubes
    /// and against its own periodic images / far parts, in both geometries: every place
    /// closer than `limit` (um, centre-line distance, at most the grid's clearance) to
    /// something, with its closest distance and the direction to push the candidate (one
    /// entry per sub-chord of the candidate, the worst), in order along the candidate; and
    /// the closest distance over the whole candidate (um; distances beyond the grids' reach,
    /// about the clearance, are not seen, so "infinite" means "clear").
    pub fn violations(&self, tube: &Tube, index: usize, limit: f64) -> (Vec<Violation>, f64) {
        debug_assert!(limit <= self.clearance);
        let own = tube_chords(tube, index);
        let le = tube.elem_len;
        let ne = tube.n_elem();
        let mut found = Findings::new(own.len(), le, limit);
        // 1. True centre lines.
        self.sub_chords_against_accepted(&own, &mut found);
        self.sub_chords_against_self(&own, index, le, &mut found);
        // 2. The contact's geometry: node to element chord.
        let nodes = nodes_of(tube);
        self.nodes_against_accepted_elements(&nodes, le, &mut found);
        self.accepted_nodes_against_elements(&nodes, le, ne, &mut found);
        self.nodes_against_own_elements(&nodes, index, le, ne, &mut found);
        found.into_sorted()
    }

    /// True centre lines: the candidate's sub-chords `own` against the sub-chords of the
    /// accepted tubes, into `found`.
    fn sub_chords_against_accepted(&self, own: &[Chord], found: &mut Findings) {
        // Sub-chords against accepted tubes (prefilter: two chords closer than the
        // clearance have midpoints closer than clearance + half their lengths).
        for c in own {
            let mid = 0.5 * (c.p0 + c.p1);
            let (mw, half) = (self.sub.wrap(mid), 0.5 * (c.p1 - c.p0).norm());
            for bin in self.sub.around(mid) {
                for &id in &self.sub_bins[bin] {
                    let (omid, ohalf) = &self.chord_mids[id as usize];
                    let reach = self.clearance + half + ohalf + 1e-9;
                    if self.sub.dist2(&mw, omid) >= reach * reach {
                        continue;
                    }
                    let o = &self.chords[id as usize];
                    found.note(c.s_mid, o.tube, self.closest(c, o));
                }
            }
        }
    }

    /// True centre lines: the candidate's sub-chords `own` (tube `index`, elements `le`
    /// long) against its own far sub-chords, into `found`.
    fn sub_chords_against_self(&self, own: &[Chord], index: usize, le: f64, found: &mut Findings) {
        // Self: far-apart sub-chords of the candidate (periodic images included), pairs
        // whose midpoints' heights differ by at most the reach.
        let hz = self.clearance + 2.0 * le / SUB_CHORDS as f64;
        let zc: Vec<f64> = own.iter().map(|c| 0.5 * (c.p0.z + c.p1.z)).collect();
        z_window(&zc, &zc, hz, |i, j| {
            let (a, b) = (&own[i], &own[j]);
            if j > i && b.s_mid - a.s_mid >= SELF_EXCLUSION_UM {
                found.note(a.s_mid, index, self.closest(a, b));
            }
        });
    }

    /// The contact's geometry: the candidate's nodes `nodes` (elements `le` long) against
    /// the element chords of the accepted tubes, into `found`.
    fn nodes_against_accepted_elements(&self, nodes: &[Vec3], le: f64, found: &mut Findings) {
        // Candidate nodes against accepted elements (prefilter: a chord within the
        // clearance of a node has its midpoint within clearance + L / 2 of it).
        for (i, &a) in nodes.iter().enumerate() {
            let aw = self.el.wrap(a);
            for bin in self.el.around(a) {
                for x in &self.el_bins[bin] {
                    let (other, ble, b) = &self.accepted[x.slot as usize];
                    let reach = self.clearance + 0.5 * ble + 1e-9;
                    if self.el.dist2(&aw, &x.mid) >= reach * reach {
                        continue;
                    }
                    let e = x.e as usize;
                    let Some(flags) = pair_flags(None, e, b.len() - 1, *ble, self.self_exclusion)
                    else {
                        continue;
                    };
                    if let Some((_, c)) = node_to_element(a, b, e, flags, self.cell) {
                        found.note(
                            i as f64 * le,
                            *other,
                            ((a - c).norm(), unit_or_normal(a - c, b[e + 1] - b[e])),
                        );
                    }
                }
            }
        }
    }

    /// The contact's geometry: the nodes of the accepted tubes against the element chords
    /// of the candidate (nodes `nodes`, `ne` elements `le` long), into `found`.
    fn accepted_nodes_against_elements(
        &self,
        nodes: &[Vec3],
        le: f64,
        ne: usize,
        found: &mut Findings,
    ) {
        // Accepted nodes against candidate elements (element e of an accepted tube stands
        // for its first node, its last element for both; prefilter: such a node is within
        // clearance + L_candidate / 2 of the candidate's chord midpoint and within
        // L_accepted / 2 of its own element's midpoint).
        for j in 0..ne {
            let Some(flags) = pair_flags(None, j, ne, le, self.self_exclusion) else {
                continue;
            };
            let mj = (nodes[j] + nodes[j + 1]) * 0.5;
            let mw = self.el.wrap(mj);
            for bin in self.el.around(mj) {
                for x in &self.el_bins[bin] {
                    let (other, ble, b) = &self.accepted[x.slot as usize];
                    let reach = self.clearance + 0.5 * (le + ble) + 1e-9;
                    if self.el.dist2(&mw, &x.mid) >= reach * reach {
                        continue;
                    }
                    let e = x.e as usize;
                    let ends = if e + 2 == b.len() { e..=e + 1 } else { e..=e };
                    for bk in ends {
                        let p = b[bk];
                        if let Some((t, c)) = node_to_element(p, nodes, j, flags, self.cell) {
                            let axis = nodes[j + 1] - nodes[j];
                            found.note(
                                (j as f64 + t) * le,
                                *other,
                                ((p - c).norm(), unit_or_normal(c - p, axis)),
                            );
                        }
                    }
                }
            }
        }
    }

    /// The contact's geometry: the candidate's nodes `nodes` (tube `index`, `ne` elements
    /// `le` long) against its own far element chords, into `found`.
    fn nodes_against_own_elements(
        &self,
        nodes: &[Vec3],
        index: usize,
        le: f64,
        ne: usize,
        found: &mut Findings,
    ) {
        // Self: candidate nodes against its own far elements (the contact's self-exclusion),
        // pairs whose heights (node, element midpoint) differ by at most the reach.
        let hz = self.clearance + le;
        let zn: Vec<f64> = nodes.iter().map(|p| p.z).collect();
        let ze: Vec<f64> = nodes.windows(2).map(|w| 0.5 * (w[0].z + w[1].z)).collect();
        z_window(&zn, &ze, hz, |i, j| {
            let Some(flags) = pair_flags(Some(i), j, ne, le, self.self_exclusion) else {
                return;
            };
            let a = nodes[i];
            if let Some((_, c)) = node_to_element(a, nodes, j, flags, self.cell) {
                found.note(
                    i as f64 * le,
                    index,
                    (
                        (a - c).norm(),
                        unit_or_normal(a - c, nodes[j + 1] - nodes[j]),
                    ),
                );
            }
        });
    }

    /// The violation of `limit` lowest along the candidate, if any, and the closest
    /// distance (see [`ChordGrid::violations`]).
    pub fn check(&self, tube: &Tube, index: usize, limit: f64) -> (Option<Violation>, f64) {
        let (v, closest) = self.violations(tube, index, limit);
        (v.first().copied(), closest)
    }

    /// Insert an accepted tube.
    pub fn insert(&mut self, tube: &Tube, index: usize) {
        for c in tube_chords(tube, index) {
            let mid = 0.5 * (c.p0 + c.p1);
            let bin = self.sub.flat(self.sub.of(mid));
            let id = self.chords.len() as u32;
            self.chord_mids
                .push((self.sub.wrap(mid), 0.5 * (c.p1 - c.p0).norm()));
            self.chords.push(c);
            self.sub_bins[bin].push(id);
        }
        let nodes = nodes_of(tube);
        let slot = self.accepted.len() as u32;
        for e in 0..tube.n_elem() {
            let mid = (nodes[e] + nodes[e + 1]) * 0.5;
            let bin = self.el.flat(self.el.of(mid));
            self.el_bins[bin].push(Elem {
                slot,
                e: e as u32,
                mid: self.el.wrap(mid),
            });
        }
        self.accepted.push((index, tube.elem_len, nodes));
    }

    /// Smallest centre-line distance between sub-chords of different tubes, or of far-apart
    /// parts of one tube, over everything inserted (brute force through the grid), um.
    pub fn min_distance(&self) -> f64 {
        let mut best = f64::INFINITY;
        for (i, a) in self.chords.iter().enumerate() {
            for bin in self.sub.around(0.5 * (a.p0 + a.p1)) {
                for &id in &self.sub_bins[bin] {
                    let j = id as usize;
                    if j <= i {
                        continue;
                    }
                    let b = &self.chords[j];
                    if a.tube == b.tube && (b.s_mid - a.s_mid).abs() < SELF_EXCLUSION_UM {
                        continue;
                    }
                    best = best.min(self.distance(a, b));
                }
            }
        }
        best
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn segment_distance_cases() {
        let o = Vec3::zeros();
        // Crossing perpendicular lines offset by 0.3 in z.
        let d = segment_distance(
            Vec3::new(-1.0, 0.0, 0.0),
            Vec3::new(1.0, 0.0, 0.0),
            Vec3::new(0.0, -1.0, 0.3),
            Vec3::new(0.0, 1.0, 0.3),
        );
        assert!((d - 0.3).abs() < 1e-15);
        // Parallel, overlapping in projection.
        let d = segment_distance(
            o,
            Vec3::x(),
            Vec3::new(0.5, 0.2, 0.0),
            Vec3::new(1.5, 0.2, 0.0),
        );
        assert!((d - 0.2).abs() < 1e-15);
        // Collinear, disjoint: end-to-end gap.
        let d = segment_distance(
            o,
            Vec3::x(),
            Vec3::new(1.5, 0.0, 0.0),
            Vec3::new(2.0, 0.0, 0.0),
        );
        assert!((d - 0.5).abs() < 1e-15);
    }

    #[test]
    fn periodic_images_are_seen() {
        let cell = [0.5, 0.5];
        let mut g = ChordGrid::new(cell, 1.0, 0.1, 0.0213);
        let a = Tube::straight(Vec3::new(0.005, 0.25, 0.0), Vec3::z(), 10, 0.1);
        g.insert(&a, 0);
        // 0.015 um away through the x boundary.
        let b = Tube::straight(Vec3::new(0.49, 0.25, 0.0), Vec3::z(), 10, 0.1);
        let (v, closest) = g.check(&b, 1, 0.0213);
        assert!((closest - 0.015).abs() < 1e-12);
        let v = v.expect("violation");
        assert_eq!(v.other, 0);
        assert!(v.s_um < 0.02);
        // 0.1 um away: clear.
        let c = Tube::straight(Vec3::new(0.105, 0.25, 0.0), Vec3::z(), 10, 0.1);
        assert!(g.check(&c, 1, 0.0213).0.is_none());
        // A tilted tube that wraps onto its own image: seen as a self violation.
        let d = Tube::straight(Vec3::new(0.1, 0.1, 0.0), Vec3::new(1.0, 0.0, 0.02), 10, 0.1);
        let (v, _) = ChordGrid::new(cell, 1.0, 0.1, 0.0213).check(&d, 0, 0.0213);
        assert_eq!(v.expect("self image").other, 0);
    }
    /// A tube on a circular arc of radius `r` in the x-z plane, leaving the origin along +z
    /// and bending towards +x (the centre of curvature is (r, 0, 0)), exact nodes and unit
    /// tangents.
    fn arc(r: f64, n: usize, le: f64) -> Tube {
        let mut t = Tube::straight(Vec3::zeros(), Vec3::z(), n, le);
        for k in 0..=n {
            let th = k as f64 * le / r;
            t.q[2 * k] = Vec3::new(
                r * (1.0 - crate::detmath::cos(th)),
                0.0,
                r * crate::detmath::sin(th),
            );
            t.q[2 * k + 1] = Vec3::new(crate::detmath::sin(th), 0.0, crate::detmath::cos(th));
        }
        t
    }

    /// The old failure mode (Table 1 jobs failing in relaxation): a node on the concave side
    /// of a curved element, clear of its cubic centre line by more than the clearance, lies
    /// inside the repulsive core as the contact measures it (node to the element's chord,
    /// which cuts the curve by the sagitta). Checking sub-chords alone accepted it; the
    /// node-to-chord check rejects it, with the candidate as the node and as the chord.
    #[test]
    fn node_inside_the_sagitta_of_a_curved_element_is_seen() {
        let p = crate::model::ModelParams::default();
        let law = crate::contact::LjLaw::new(&p);
        let clearance = p.outer_diameter_um + p.lj_r_eq();
        let (r, le): (f64, f64) = (1.0 / 3.0, 0.1); // kappa = 3/um: sagitta r (1 - cos(le / 2r)) = 3.7 nm
        let sagitta = r * (1.0 - crate::detmath::cos(0.5 * le / r));
        let curved = arc(r, 6, le);
        // Point of the arc in the middle of element 2, and 0.3 nm beyond the clearance
        // towards the centre of curvature.
        let th = 2.5 * le / r;
        let on_arc = Vec3::new(
            r * (1.0 - crate::detmath::cos(th)),
            0.0,
            r * crate::detmath::sin(th),
        );
        let inward = (Vec3::new(r, 0.0, 0.0) - on_arc).normalize();
        let q = on_arc + inward * (clearance + 3e-4);
        // A straight tube across the arc's plane (along y) with its node 3 at q.
        let straight = Tube::straight(q - Vec3::y() * (3.0 * le), Vec3::y(), 6, le);
        // True centre lines: clear (fine samples of both cubics).
        let samples = |t: &Tube| -> Vec<Vec3> {
            (0..t.n_elem())
                .flat_map(|e| (0..64).map(move |j| (e, j as f64 / 64.0)))
                .map(|(e, xi)| t.eval(e, xi).0)
                .collect()
        };
        let (sa, sb) = (samples(&curved), samples(&straight));
        let cubic = sa
            .iter()
            .flat_map(|a| sb.iter().map(move |b| (a - b).norm()))
            .fold(f64::INFINITY, f64::min);
        assert!(cubic >= clearance && cubic < clearance + 4e-4, "{cubic}");
        let cell = [3.0, 3.0];
        for (first, second, candidate_is_node) in
            [(&curved, &straight, true), (&straight, &curved, false)]
        {
            let mut g = ChordGrid::new(cell, 1.0, le, clearance);
            g.insert(first, 0);
            let (v, closest) = g.violations(second, 1, clearance);
            let worst = v
                .iter()
                .min_by(|a, b| a.distance_um.total_cmp(&b.distance_um))
                .expect("the node-to-chord overlap is seen");
            // Node to chord: the clearance + 0.3 nm minus the sagitta (to 0.1 nm: the cubic
            // is not exactly the arc).
            let expect = clearance + 3e-4 - sagitta;
            assert!(
                (worst.distance_um - expect).abs() < 1e-4,
                "{worst:?} vs {expect}"
            );
            assert_eq!(closest, worst.distance_um);
            // Where the contact law is on its capped, linear branch.
            let wall = worst.distance_um - p.outer_diameter_um;
            assert!(wall < law.r_min, "{wall}");
            // The push moves the candidate away from the other tube.
            let away = if candidate_is_node { inward } else { -inward };
            assert!(worst.direction.dot(&away) > 0.99, "{:?}", worst.direction);
            assert!(
                (worst.s_um
                    - if candidate_is_node {
                        3.0 * le
                    } else {
                        2.5 * le
                    })
                .abs()
                    < 0.01,
                "{worst:?}"
            );
        }
    }
}
