//! Contact counting for the connectivity gamma (SPEC 7, paper section 4).
//!
//! A *close pair* is a pair of segments (element chords) of different tubes, taken at their
//! minimum periodic image, whose wall distance (chord-to-chord distance - D) is below r2.
//! Close pairs are merged into contacts: two close pairs of the same two tubes (and the same
//! relative image) are joined when both their segment indices differ by at most one
//! (|i - i'| <= 1 and |j - j'| <= 1); a contact is a connected group under that relation.
//! So two crossing tubes (1 to 4 close pairs around the crossing) give one contact, two
//! parallel tubes touching along a run of segments give one contact, and two separate
//! touching zones of the same two tubes give two.

use std::collections::HashMap;

use super::geom::segment_segment;
use super::list::Layout;
use crate::model::{Scene, Vec3};

/// Result of [`count_contacts`].
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ContactCount {
    /// Contacts (merged runs of close segment pairs), each counted once.
    pub contacts: usize,
    /// Close segment pairs before merging.
    pub close_pairs: usize,
    /// Total tube length in the cell, um.
    pub tube_length_um: f64,
}

impl ContactCount {
    /// Contacts per unit tube length seen from a tube, 1/um: every contact lies on two
    /// tubes, so this is 2 contacts / total length (the paper's "average number of contacts
    /// per unit length of a CNT").
    pub fn per_tube_length(&self) -> f64 {
        if self.tube_length_um > 0.0 {
            2.0 * self.contacts as f64 / self.tube_length_um
        } else {
            0.0
        }
    }
}

type PairKey = (u32, u32, i64, i64, u32, u32);

/// Count contacts between different tubes (O(N) with a cell list over segment midpoints).
pub fn count_contacts(scene: &Scene) -> ContactCount {
    let p = &scene.params;
    let cut = p.outer_diameter_um + p.cutoff_um;
    let cut2 = cut * cut;
    let layout = Layout::new(scene);
    let cell = scene.cell;
    let pos: Vec<Vec3> = scene
        .tubes
        .iter()
        .flat_map(|t| t.q.iter().step_by(2).copied())
        .collect();
    let segs: Vec<usize> = (0..pos.len()).filter(|&g| layout.is_segment(g)).collect();
    let mid = |s: usize| (pos[s] + pos[s + 1]) * 0.5;
    let le_max = layout.elem_len.iter().fold(0.0f64, |m, &l| m.max(l));
    let h = cut + le_max;
    let min = super::min_cell_side_um(cut, 0.0, le_max);
    assert!(
        cell[0] >= min && cell[1] >= min,
        "periodic cell {cell:?} um too small for contact counting (needs {min} um)"
    );
    let nx = ((cell[0] / h).floor() as usize).max(1);
    let ny = ((cell[1] / h).floor() as usize).max(1);
    let zmin = segs.iter().map(|&s| mid(s).z).fold(f64::INFINITY, f64::min);
    let zmax = segs
        .iter()
        .map(|&s| mid(s).z)
        .fold(f64::NEG_INFINITY, f64::max);
    let nz = if segs.is_empty() {
        1
    } else {
        (((zmax - zmin) / h).floor() as usize + 1).min(1 << 20)
    };
    let cell_of = |q: Vec3| {
        let wx = q.x - (q.x / cell[0]).floor() * cell[0];
        let wy = q.y - (q.y / cell[1]).floor() * cell[1];
        let ix = ((wx / (cell[0] / nx as f64)) as usize).min(nx - 1);
        let iy = ((wy / (cell[1] / ny as f64)) as usize).min(ny - 1);
        let iz = (((q.z - zmin) / h).floor().max(0.0) as usize).min(nz - 1);
        (ix, iy, iz)
    };
    let mut bins: Vec<Vec<usize>> = vec![Vec::new(); nx * ny * nz];
    for &s in &segs {
        let (ix, iy, iz) = cell_of(mid(s));
        bins[(iz * ny + iy) * nx + ix].push(s);
    }
    let near = |i: usize, n: usize| -> Vec<usize> {
        if n >= 3 {
            vec![(i + n - 1) % n, i, (i + 1) % n]
        } else {
            (0..n).collect()
        }
    };

    let mut pairs: Vec<PairKey> = Vec::new();
    for &s1 in &segs {
        let t1 = layout.node_tube[s1];
        let m1 = mid(s1);
        let (ix, iy, iz) = cell_of(m1);
        for z in iz.saturating_sub(1)..=(iz + 1).min(nz - 1) {
            for y in near(iy, ny) {
                for x in near(ix, nx) {
                    for &s2 in &bins[(z * ny + y) * nx + x] {
                        let t2 = layout.node_tube[s2];
                        if s2 <= s1 || t2 == t1 {
                            continue;
                        }
                        let m2 = mid(s2);
                        let kx = ((m2.x - m1.x) / cell[0]).round();
                        let ky = ((m2.y - m1.y) / cell[1]).round();
                        let sh = Vec3::new(-kx * cell[0], -ky * cell[1], 0.0);
                        let (_, _, d2) =
                            segment_segment(pos[s1], pos[s1 + 1], pos[s2] + sh, pos[s2 + 1] + sh);
                        if d2 < cut2 {
                            let i = (s1 - layout.start[t1 as usize]) as u32;
                            let j = (s2 - layout.start[t2 as usize]) as u32;
                            pairs.push((t1, t2, kx as i64, ky as i64, i, j));
                        }
                    }
                }
            }
        }
    }
    pairs.sort_unstable();

    // Union-find over the adjacency |di| <= 1, |dj| <= 1 within the same tube pair and image.
    let index: HashMap<PairKey, usize> = pairs.iter().enumerate().map(|(k, &p)| (p, k)).collect();
    let mut parent: Vec<usize> = (0..pairs.len()).collect();
    fn root(parent: &mut [usize], mut k: usize) -> usize {
        while parent[k] != k {
            parent[k] = parent[parent[k]];
            k = parent[k];
        }
        k
    }
    for (k, &(a, b, kx, ky, i, j)) in pairs.iter().enumerate() {
        for di in [-1i64, 0, 1] {
            for dj in [-1i64, 0, 1] {
                let (ii, jj) = (i as i64 + di, j as i64 + dj);
                if ii < 0 || jj < 0 {
                    continue;
                }
                if let Some(&other) = index.get(&(a, b, kx, ky, ii as u32, jj as u32)) {
                    let (ra, rb) = (root(&mut parent, k), root(&mut parent, other));
                    if ra != rb {
                        parent[ra.max(rb)] = ra.min(rb);
                    }
                }
            }
        }
    }
    let contacts = (0..pairs.len())
        .filter(|&k| root(&mut parent, k) == k)
        .count();
    ContactCount {
        contacts,
        close_pairs: pairs.len(),
        tube_length_um: scene.tubes.iter().map(|t| t.length()).sum(),
    }
}
