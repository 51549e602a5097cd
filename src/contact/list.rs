//! Verlet neighbour list of (node, segment) candidate pairs, built with a periodic cell list.
//!
//! Nodes and segments are numbered globally: tube t's node i is `start[t] + i`, and segment
//! (element) j of tube t is named by its first node, `start[t] + j`. A candidate is kept
//! when the node's distance to the minimum image of the segment's chord is below the list
//! radius `D + r2 + skin` (centre-line distance). Each node's candidates are sorted by
//! segment number, so iterating them is a canonical order that does not depend on when the
//! list was built. Scratch only: it may be rebuilt at any time without changing forces.
//!
//! Correctness of reuse: a chord point is a convex combination of its two nodes, so if no
//! node moved more than skin/2 since the build, no node-to-chord distance changed by more
//! than skin, and every pair within `D + r2` now was within the list radius at the build.

use rayon::prelude::*;

use super::geom::{image_shift, node_chord, point_segment_dist2, shifted};
use crate::model::{EndBc, Scene, Vec3};

pub use super::geom::{HAS_NEXT, HAS_PREV};

/// Nodes per parallel work unit. Fixed (never derived from the thread count) so that the
/// partition, and with it every summation order, is the same on any number of threads.
pub const CHUNK: usize = 256;

/// One candidate segment of a node.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Cand {
    /// Global number of the segment (= global number of its first node).
    pub seg: u32,
    /// [`HAS_PREV`] | [`HAS_NEXT`].
    pub flags: u8,
    /// Horizontal shift (um) of the segment's tube to its image nearest the node.
    pub shift: [f64; 2],
}

impl Cand {
    /// Closest point (chord parameter t, point) of node position `a` on this candidate's
    /// segment image, `pos` the global node positions; None when a neighbouring segment owns
    /// the pair ([`super::geom::node_chord`]).
    #[inline(always)]
    pub fn closest(&self, pos: &[Vec3], a: Vec3) -> Option<(f64, Vec3)> {
        let s = self.seg as usize;
        node_chord(
            a,
            shifted(pos[s], self.shift),
            shifted(pos[s + 1], self.shift),
            self.flags,
            || shifted(pos[s - 1], self.shift),
        )
    }
}

/// Global numbering of the scene's nodes.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Layout {
    /// First global node of each tube, plus the total at the end.
    pub start: Vec<usize>,
    /// Tube of each global node.
    pub node_tube: Vec<u32>,
    /// Element length of each tube, um.
    pub elem_len: Vec<f64>,
    /// Whether each tube's base is clamped.
    pub base_clamped: Vec<bool>,
}

impl Layout {
    /// Numbering for a scene.
    pub fn new(scene: &Scene) -> Self {
        let mut start = Vec::with_capacity(scene.tubes.len() + 1);
        let mut node_tube = Vec::new();
        let mut n = 0;
        for (t, tube) in scene.tubes.iter().enumerate() {
            start.push(n);
            n += tube.n_nodes();
            node_tube.extend(std::iter::repeat_n(t as u32, tube.n_nodes()));
        }
        start.push(n);
        Layout {
            start,
            node_tube,
            elem_len: scene.tubes.iter().map(|t| t.elem_len).collect(),
            base_clamped: scene
                .tubes
                .iter()
                .map(|t| t.base == EndBc::Clamped)
                .collect(),
        }
    }

    /// Total number of nodes.
    pub fn n_nodes(&self) -> usize {
        *self.start.last().unwrap_or(&0)
    }

    /// Does the scene still have this numbering?
    pub fn matches(&self, scene: &Scene) -> bool {
        scene.tubes.len() + 1 == self.start.len()
            && scene.tubes.iter().enumerate().all(|(t, tube)| {
                self.start[t + 1] - self.start[t] == tube.n_nodes()
                    && self.elem_len[t] == tube.elem_len
                    && self.base_clamped[t] == (tube.base == EndBc::Clamped)
            })
    }

    /// Is global node g the first node of a segment (not the top node of its tube)?
    #[inline]
    pub fn is_segment(&self, g: usize) -> bool {
        let t = self.node_tube[g] as usize;
        g + 1 < self.start[t + 1]
    }
}

/// Static (position-independent) part of the pair rule: is segment `seg` a candidate for
/// `node` at all, and with which neighbour flags? None when self-excluded (see
/// [`pair_flags`]).
#[inline]
pub fn static_rule(layout: &Layout, node: usize, seg: usize, self_exclusion: f64) -> Option<u8> {
    let tb = layout.node_tube[seg] as usize;
    let (s0, s1) = (layout.start[tb], layout.start[tb + 1]);
    let own = (layout.node_tube[node] as usize == tb).then(|| node - s0);
    pair_flags(
        own,
        seg - s0,
        s1 - s0 - 1,
        layout.elem_len[tb],
        self_exclusion,
    )
}

/// The pair rule without a global numbering: segment `j` of a tube of `n_elem` elements of
/// length `elem_len` against a node that is node `own` of the same tube (Some) or of another
/// tube (None). Segments of the node's own tube are excluded when the arc length from the
/// node to the nearer end of the segment is below `self_exclusion` (um); then None.
/// Otherwise the flags [`HAS_PREV`] / [`HAS_NEXT`]: the neighbouring segment exists and is
/// not excluded.
#[inline]
pub fn pair_flags(
    own: Option<usize>,
    j: usize,
    n_elem: usize,
    elem_len: f64,
    self_exclusion: f64,
) -> Option<u8> {
    let excluded = |jj: usize| -> bool {
        let Some(i) = own else {
            return false;
        };
        let gap = if jj >= i { jj - i } else { i - jj - 1 };
        (gap as f64) * elem_len < self_exclusion
    };
    if excluded(j) {
        return None;
    }
    let mut flags = 0;
    if j >= 1 && !excluded(j - 1) {
        flags |= HAS_PREV;
    }
    if j + 1 < n_elem && !excluded(j + 1) {
        flags |= HAS_NEXT;
    }
    Some(flags)
}

/// How candidates are found.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum SearchMode {
    /// Periodic cell list, O(N) (the production path).
    #[default]
    CellList,
    /// Every segment is a candidate of every node (O(N^2); reference for tests).
    AllPairs,
}

/// The Verlet list: per node, a sorted run of candidates (CSR layout).
#[derive(Debug, Clone, Default)]
pub struct NeighbourList {
    /// Candidates of node g are `cands[offsets[g]..offsets[g + 1]]`.
    pub offsets: Vec<usize>,
    /// All candidates, node-major, sorted by segment within a node.
    pub cands: Vec<Cand>,
    /// Node positions at the build, um.
    pub ref_pos: Vec<Vec3>,
    /// Parameters the list was built with: cell, list radius, self-exclusion, mode.
    pub key: Option<([f64; 2], f64, f64, SearchMode)>,
    /// Number of builds so far.
    pub builds: u64,
    chunk_out: Vec<(Vec<usize>, Vec<Cand>)>,
    cell_start: Vec<usize>,
    cell_items: Vec<u32>,
    /// Per item of `cell_items`: wrapped midpoint x, y, z and the squared prefilter radius
    /// (list radius + half chord length, plus a round-off margin).
    cell_mid: Vec<[f64; 4]>,
}

/// Midpoint of segment s (nodes s and s + 1).
#[inline]
fn seg_mid(pos: &[Vec3], s: usize) -> Vec3 {
    (pos[s] + pos[s + 1]) * 0.5
}

/// The cells of one build: at least `h` = r_list + half the longest element on a side,
/// `nx` x `ny` across the periodic cell (positions wrapped into it) and `nz` from the
/// lowest segment midpoint up.
#[derive(Debug, Clone, Copy)]
struct Grid {
    cell: [f64; 2],
    h: f64,
    nx: usize,
    ny: usize,
    nz: usize,
    hx: f64,
    hy: f64,
    zmin: f64,
}

impl Grid {
    fn new(layout: &Layout, pos: &[Vec3], segs: &[u32], cell: [f64; 2], r_list: f64) -> Grid {
        let le_max = layout.elem_len.iter().fold(0.0f64, |m, &l| m.max(l));
        // The caller checked the cell against super::min_cell_side_um (2 h at most).
        let h = r_list + 0.5 * le_max;
        let nx = ((cell[0] / h).floor() as usize).max(1);
        let ny = ((cell[1] / h).floor() as usize).max(1);
        let (zmin, zmax) = segs
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &s| {
                let z = seg_mid(pos, s as usize).z;
                (a.min(z), b.max(z))
            });
        let nz = if segs.is_empty() {
            1
        } else {
            (((zmax - zmin) / h).floor() as usize)
                .saturating_add(1)
                .min(1 << 20)
        };
        Grid {
            cell,
            h,
            nx,
            ny,
            nz,
            hx: cell[0] / nx as f64,
            hy: cell[1] / ny as f64,
            zmin,
        }
    }

    /// The cell (ix, iy, iz) of a point (wrapped in x and y, clamped in z).
    fn cell_of(&self, p: Vec3) -> (usize, usize, usize) {
        let (wx, wy) = (wrap(p.x, self.cell[0]), wrap(p.y, self.cell[1]));
        let ix = ((wx / self.hx) as isize).clamp(0, self.nx as isize - 1) as usize;
        let iy = ((wy / self.hy) as isize).clamp(0, self.ny as isize - 1) as usize;
        let fz = ((p.z - self.zmin) / self.h).floor();
        let iz = if fz.is_nan() || fz < 0.0 {
            0
        } else {
            (fz as usize).min(self.nz - 1)
        };
        (ix, iy, iz)
    }

    /// Flat index of a cell.
    fn flat(&self, c: (usize, usize, usize)) -> usize {
        (c.2 * self.ny + c.1) * self.nx + c.0
    }
}

impl NeighbourList {
    /// Does the list need rebuilding for these positions and parameters?
    pub fn stale(&self, pos: &[Vec3], key: ([f64; 2], f64, f64, SearchMode), skin: f64) -> bool {
        if self.key != Some(key) || self.ref_pos.len() != pos.len() {
            return true;
        }
        let lim = 0.25 * skin * skin;
        pos.iter()
            .zip(&self.ref_pos)
            .any(|(p, r)| !((p - r).norm_squared() <= lim))
    }

    /// Rebuild from the current node positions.
    pub fn build(&mut self, layout: &Layout, pos: &[Vec3], key: ([f64; 2], f64, f64, SearchMode)) {
        let (cell, r_list, _, mode) = key;
        let segs: Vec<u32> = (0..pos.len())
            .filter(|&g| layout.is_segment(g))
            .map(|g| g as u32)
            .collect();
        let grid = Grid::new(layout, pos, &segs, cell, r_list);
        if mode == SearchMode::CellList {
            self.bin_segments(&grid, pos, &segs, r_list);
        }
        self.search(layout, pos, &segs, &grid, key);
        self.gather(pos, key);
    }

    /// Sort the segments into the cells of `grid` by midpoint (counting sort: cell order,
    /// then segment order), with each midpoint wrapped into the cell and the squared
    /// radius within which a node may be a candidate of the segment.
    fn bin_segments(&mut self, grid: &Grid, pos: &[Vec3], segs: &[u32], r_list: f64) {
        let n_cells = grid.nx * grid.ny * grid.nz;
        self.cell_start.clear();
        self.cell_start.resize(n_cells + 1, 0);
        for &s in segs {
            self.cell_start[grid.flat(grid.cell_of(seg_mid(pos, s as usize))) + 1] += 1;
        }
        for c in 0..n_cells {
            self.cell_start[c + 1] += self.cell_start[c];
        }
        self.cell_items.clear();
        self.cell_items.resize(segs.len(), 0);
        self.cell_mid.clear();
        self.cell_mid.resize(segs.len(), [0.0; 4]);
        let mut fill = self.cell_start.clone();
        let cell = grid.cell;
        for &s in segs {
            let m = seg_mid(pos, s as usize);
            let c = grid.flat(grid.cell_of(m));
            let half = 0.5 * (pos[s as usize + 1] - pos[s as usize]).norm();
            let rad = r_list + half + 1e-9;
            self.cell_items[fill[c]] = s;
            self.cell_mid[fill[c]] = [wrap(m.x, cell[0]), wrap(m.y, cell[1]), m.z, rad * rad];
            fill[c] += 1;
        }
    }

    /// The candidates of every node, per chunk of `CHUNK` nodes in parallel into
    /// `chunk_out` (each node's sorted by segment).
    fn search(
        &mut self,
        layout: &Layout,
        pos: &[Vec3],
        segs: &[u32],
        grid: &Grid,
        key: ([f64; 2], f64, f64, SearchMode),
    ) {
        let (cell, r_list, self_excl, mode) = key;
        let n = pos.len();
        let r_list2 = r_list * r_list;
        let n_chunks = n.div_ceil(CHUNK);
        self.chunk_out.resize_with(n_chunks, Default::default);
        let (cell_start, cell_items, cell_mid) =
            (&self.cell_start, &self.cell_items, &self.cell_mid);
        let (nx, ny, nz) = (grid.nx, grid.ny, grid.nz);
        self.chunk_out
            .par_iter_mut()
            .enumerate()
            .for_each(|(ci, (counts, out))| {
                counts.clear();
                out.clear();
                let mut cells: Vec<usize> = Vec::with_capacity(27);
                for g in ci * CHUNK..((ci + 1) * CHUNK).min(n) {
                    let a = pos[g];
                    let first = out.len();
                    let consider = |s: usize, out: &mut Vec<Cand>| {
                        let Some(flags) = static_rule(layout, g, s, self_excl) else {
                            return;
                        };
                        let shift = image_shift(seg_mid(pos, s), a, cell);
                        let d2 = point_segment_dist2(
                            a,
                            shifted(pos[s], shift),
                            shifted(pos[s + 1], shift),
                        );
                        if d2 < r_list2 || mode == SearchMode::AllPairs {
                            out.push(Cand {
                                seg: s as u32,
                                flags,
                                shift,
                            });
                        }
                    };
                    match mode {
                        SearchMode::AllPairs => {
                            for &s in segs {
                                consider(s as usize, out);
                            }
                        }
                        SearchMode::CellList => {
                            let (ix, iy, iz) = grid.cell_of(a);
                            cells.clear();
                            let xs = neighbours(ix, nx);
                            let ys = neighbours(iy, ny);
                            for z in iz.saturating_sub(1)..=(iz + 1).min(nz - 1) {
                                for &y in ys.iter().flatten() {
                                    for &x in xs.iter().flatten() {
                                        cells.push(grid.flat((x, y, z)));
                                    }
                                }
                            }
                            // Cheap prefilter on wrapped midpoints (no division, no
                            // rounding) before the exact minimum-image distance.
                            let (wx, wy) = (wrap(a.x, cell[0]), wrap(a.y, cell[1]));
                            let (hlx, hly) = (0.5 * cell[0], 0.5 * cell[1]);
                            for &c in &cells {
                                for k in cell_start[c]..cell_start[c + 1] {
                                    let m = &cell_mid[k];
                                    let mut dx = m[0] - wx;
                                    if dx > hlx {
                                        dx -= cell[0];
                                    } else if dx < -hlx {
                                        dx += cell[0];
                                    }
                                    let mut dy = m[1] - wy;
                                    if dy > hly {
                                        dy -= cell[1];
                                    } else if dy < -hly {
                                        dy += cell[1];
                                    }
                                    let dz = m[2] - a.z;
                                    if dx * dx + dy * dy + dz * dz < m[3] {
                                        consider(cell_items[k] as usize, out);
                                    }
                                }
                            }
                        }
                    }
                    out[first..].sort_unstable_by_key(|c| c.seg);
                    counts.push(out.len() - first);
                }
            });
    }

    /// Concatenate the chunks' candidates in node order and record what the list was built
    /// for.
    fn gather(&mut self, pos: &[Vec3], key: ([f64; 2], f64, f64, SearchMode)) {
        self.offsets.clear();
        self.offsets.reserve(pos.len() + 1);
        self.offsets.push(0);
        self.cands.clear();
        for (counts, out) in &self.chunk_out {
            for &c in counts {
                let last = *self.offsets.last().unwrap();
                self.offsets.push(last + c);
            }
            self.cands.extend_from_slice(out);
        }
        self.ref_pos.clear();
        self.ref_pos.extend_from_slice(pos);
        self.key = Some(key);
        self.builds += 1;
    }

    /// Candidates of global node g.
    #[inline]
    pub fn of(&self, g: usize) -> &[Cand] {
        &self.cands[self.offsets[g]..self.offsets[g + 1]]
    }
}

/// x folded into [0, l).
#[inline]
fn wrap(x: f64, l: f64) -> f64 {
    x - (x / l).floor() * l
}

/// The distinct periodic neighbour indices of cell i among n (up to 3).
fn neighbours(i: usize, n: usize) -> [Option<usize>; 3] {
    if n >= 3 {
        [Some((i + n - 1) % n), Some(i), Some((i + 1) % n)]
    } else if n == 2 {
        [Some(0), Some(1), None]
    } else {
        [Some(0), None, None]
    }
}
