//! Overlap detection between tube centre lines, periodic in x and y.
//!
//! Each element's Hermite centre line is represented by [`SUB_CHORDS`] chords through
//! equally spaced points of the element (`Tube::eval`). A chord approximates its piece of
//! the cubic to within its sagitta kappa l^2 / 8 (l = 25 nm: 0.08 nm at kappa = 1/um, 0.4 nm
//! at kappa = 5/um), which is well below the clearance D + r_eq = 21.3 nm being checked.
//! Distances use the periodic minimum image of the chords' midpoints, so they also see a
//! tube's own periodic images. Chords of the same tube closer than [`SELF_EXCLUSION_UM`]
//! along the tube are not compared (they are neighbours, not contacts).
//!
//! The chords of accepted tubes live in a bucket grid (bins at least clearance + chord
//! length wide, periodic in x and y, clamped in z), so a query looks at 27 bins.

use super::seeds::min_image;
use crate::contact::geom::segment_segment;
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

/// Bucket grid of the chords of the accepted tubes.
#[derive(Debug, Clone)]
pub struct ChordGrid {
    cell: [f64; 2],
    n: [usize; 3],
    h: [f64; 3],
    z0: f64,
    bins: Vec<Vec<u32>>,
    chords: Vec<Chord>,
    clearance: f64,
}

impl ChordGrid {
    /// Grid for a cell, tubes of arc length `tube_len` with elements `elem_len`, checking
    /// centre-line distance against `clearance`.
    pub fn new(cell: [f64; 2], tube_len: f64, elem_len: f64, clearance: f64) -> Self {
        let hmin = clearance + elem_len / SUB_CHORDS as f64 * 1.01;
        let nx = ((cell[0] / hmin).floor() as usize).clamp(1, 512);
        let ny = ((cell[1] / hmin).floor() as usize).clamp(1, 512);
        let z0 = -tube_len - hmin;
        let zr = 2.0 * tube_len + 2.0 * hmin;
        let nz = ((zr / hmin).floor() as usize).clamp(1, 4096);
        ChordGrid {
            cell,
            n: [nx, ny, nz],
            h: [cell[0] / nx as f64, cell[1] / ny as f64, zr / nz as f64],
            z0,
            bins: vec![Vec::new(); nx * ny * nz],
            chords: Vec::new(),
            clearance,
        }
    }

    fn bin_of(&self, p: Vec3) -> [usize; 3] {
        let wx = p.x.rem_euclid(self.cell[0]);
        let wy = p.y.rem_euclid(self.cell[1]);
        let ix = ((wx / self.h[0]) as usize).min(self.n[0] - 1);
        let iy = ((wy / self.h[1]) as usize).min(self.n[1] - 1);
        let iz = (((p.z - self.z0) / self.h[2]).max(0.0) as usize).min(self.n[2] - 1);
        [ix, iy, iz]
    }

    /// Neighbour indices (deduplicated) of i along a periodic axis of n bins.
    fn periodic_neighbours(i: usize, n: usize) -> Vec<usize> {
        if n < 3 {
            (0..n).collect()
        } else {
            vec![(i + n - 1) % n, i, (i + 1) % n]
        }
    }

    fn clamped_neighbours(i: usize, n: usize) -> Vec<usize> {
        (i.saturating_sub(1)..=(i + 1).min(n - 1)).collect()
    }

    fn closest(&self, a: &Chord, b: &Chord) -> (f64, Vec3) {
        let ma = 0.5 * (a.p0 + a.p1);
        let mb = 0.5 * (b.p0 + b.p1);
        let d = mb - ma;
        let shift = Vec3::new(
            min_image(d.x, self.cell[0]) - d.x,
            min_image(d.y, self.cell[1]) - d.y,
            0.0,
        );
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
        let ma = 0.5 * (a.p0 + a.p1);
        let mb = 0.5 * (b.p0 + b.p1);
        let d = mb - ma;
        let shift = Vec3::new(
            min_image(d.x, self.cell[0]) - d.x,
            min_image(d.y, self.cell[1]) - d.y,
            0.0,
        );
        segment_distance(a.p0, a.p1, b.p0 + shift, b.p1 + shift)
    }

    /// Check a candidate tube (index `index`, not yet inserted) against the accepted tubes
    /// and against its own periodic images / far parts: every candidate chord closer than
    /// `limit` (um, at most the grid's clearance) to something, with its closest distance
    /// and direction (one entry per chord, the worst), in order along the candidate; and the
    /// closest distance over the whole candidate (um; distances beyond the grid's reach,
    /// about the clearance, are not seen, so "infinite" means "clear").
    pub fn violations(&self, tube: &Tube, index: usize, limit: f64) -> (Vec<Violation>, f64) {
        debug_assert!(limit <= self.clearance);
        let own = tube_chords(tube, index);
        let mut closest = f64::INFINITY;
        let mut worst: Vec<Option<Violation>> = vec![None; own.len()];
        let mut note = |k: usize, other: usize, (d, dir): (f64, Vec3)| {
            closest = closest.min(d);
            if d < limit && worst[k].is_none_or(|f: Violation| d < f.distance_um) {
                worst[k] = Some(Violation {
                    s_um: own[k].s_mid,
                    distance_um: d,
                    other,
                    direction: dir,
                });
            }
        };
        // Against accepted tubes.
        for (k, c) in own.iter().enumerate() {
            let mid = 0.5 * (c.p0 + c.p1);
            let [ix, iy, iz] = self.bin_of(mid);
            for &bx in &Self::periodic_neighbours(ix, self.n[0]) {
                for &by in &Self::periodic_neighbours(iy, self.n[1]) {
                    for &bz in &Self::clamped_neighbours(iz, self.n[2]) {
                        let bin = &self.bins[(bz * self.n[1] + by) * self.n[0] + bx];
                        for &id in bin {
                            let o = &self.chords[id as usize];
                            note(k, o.tube, self.closest(c, o));
                        }
                    }
                }
            }
        }
        // Self: far-apart chords of the candidate (periodic images included), pairs whose
        // midpoints' heights differ by less than the reach.
        let hz = self.clearance + 2.0 * tube.elem_len / SUB_CHORDS as f64;
        for (i, a) in own.iter().enumerate() {
            let za = 0.5 * (a.p0.z + a.p1.z);
            for b in own[i + 1..].iter() {
                if b.s_mid - a.s_mid < SELF_EXCLUSION_UM
                    || (0.5 * (b.p0.z + b.p1.z) - za).abs() > hz
                {
                    continue;
                }
                note(i, index, self.closest(a, b));
            }
        }
        (worst.into_iter().flatten().collect(), closest)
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
            let [ix, iy, iz] = self.bin_of(0.5 * (c.p0 + c.p1));
            let id = self.chords.len() as u32;
            self.chords.push(c);
            self.bins[(iz * self.n[1] + iy) * self.n[0] + ix].push(id);
        }
    }

    /// Smallest centre-line distance between chords of different tubes, or of far-apart
    /// parts of one tube, over everything inserted (brute force through the grid), um.
    pub fn min_distance(&self) -> f64 {
        let mut best = f64::INFINITY;
        for (i, a) in self.chords.iter().enumerate() {
            let [ix, iy, iz] = self.bin_of(0.5 * (a.p0 + a.p1));
            for &bx in &Self::periodic_neighbours(ix, self.n[0]) {
                for &by in &Self::periodic_neighbours(iy, self.n[1]) {
                    for &bz in &Self::clamped_neighbours(iz, self.n[2]) {
                        for &id in &self.bins[(bz * self.n[1] + by) * self.n[0] + bx] {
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
}
