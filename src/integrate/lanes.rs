//! The projection's two sweeps over a tube's elements in structure-of-arrays form, four
//! elements per AVX2 register, chosen at run time (the default build stays portable).
//!
//! The Newton iteration of [`super::leapfrog`] alternates three sweeps per iteration: the
//! constraint values c(q), the band solve J dmu = c, and the move q -= M^-1 G(q_dir)^T dmu.
//! The first and the last work element by element on 3-vectors stored node by node
//! (positions and tangents interleaved), which leaves the compiler two-wide shuffles at
//! best (`-C target-cpu=native` gained nothing, docs/performance.md). Here the positions,
//! tangents and directions are copied once per projection into one array per component,
//! and each sweep runs on four consecutive elements at once.
//!
//! Every lane does exactly the scalar code's operations in the scalar code's order (the
//! same products, the same left-to-right sums, no fused multiply-add, no lane reduced into
//! another), so the results are the same bits as the scalar path's: a test compares the
//! two bit for bit, and the scalar path stays for CPUs without AVX2 and for
//! `TURFSIM_SIMD=off`.

use super::mass::InvMass;
use crate::model::Vec3;

/// Is the AVX2 path in use? True on a CPU with AVX2 unless the environment variable
/// `TURFSIM_SIMD` is `off` (read once; the two paths give the same bits, so this is a
/// benchmark knob, not a model setting).
pub fn enabled() -> bool {
    static ON: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
    *ON.get_or_init(|| {
        let off = std::env::var("TURFSIM_SIMD").is_ok_and(|v| v.eq_ignore_ascii_case("off"));
        !off && cpu_has_avx2()
    })
}

/// Does this CPU run the AVX2 sweeps?
pub fn cpu_has_avx2() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::is_x86_feature_detected!("avx2")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

thread_local! {
    /// Lane scratch of this thread's projections: a projection's copy lives from its start
    /// to its end only, so a thread needs one per tube it projects at once (four in a
    /// group), not one per tube of the scene (which would double the tubes' working set
    /// in the cache).
    static SCRATCH: std::cell::RefCell<Vec<LaneWork>> = const { std::cell::RefCell::new(Vec::new()) };
}

/// A lane scratch from this thread's pool (hand it back with [`give_back`]).
pub fn take_scratch() -> LaneWork {
    SCRATCH.with(|p| p.borrow_mut().pop()).unwrap_or_default()
}

/// Return a scratch taken with [`take_scratch`].
pub fn give_back(lw: LaneWork) {
    SCRATCH.with(|p| p.borrow_mut().push(lw));
}

/// One tube's configuration and projection direction by component, for the sweeps.
#[derive(Debug, Clone, Default)]
pub struct LaneWork {
    /// Node positions [x, y, z] and tangents [x, y, z], one entry per node.
    pos: [Vec<f64>; 3],
    tan: [Vec<f64>; 3],
    /// The direction configuration q_dir: element chords r_{e+1} - r_e (one per element)
    /// and node tangents.
    chord: [Vec<f64>; 3],
    tan_dir: [Vec<f64>; 3],
    /// Inverse masses of the position and tangent blocks with the axis-restricted ones
    /// zeroed (`InvMass::w_free`), one per node.
    w_pos: Vec<f64>,
    w_tan: Vec<f64>,
}

impl LaneWork {
    /// Copy in the configuration `q` (blocks: position, tangent per node), the direction
    /// configuration `q_dir` and the inverse masses `w_free` (per block).
    pub fn load(&mut self, q: &[Vec3], q_dir: &[Vec3], w_free: &[f64]) {
        assert!(q.len() >= 4 && q_dir.len() == q.len() && w_free.len() == q.len());
        // One array at a time from an exact-size iterator: no bounds checks, few live
        // pointers.
        fn put(v: &mut Vec<f64>, it: impl Iterator<Item = f64>) {
            v.clear();
            v.extend(it);
        }
        for c in 0..3 {
            put(&mut self.pos[c], q.chunks_exact(2).map(|b| b[0][c]));
            put(&mut self.tan[c], q.chunks_exact(2).map(|b| b[1][c]));
            put(&mut self.tan_dir[c], q_dir.chunks_exact(2).map(|b| b[1][c]));
            let chords = q_dir.windows(3).step_by(2).map(|w| (w[2] - w[0])[c]);
            put(&mut self.chord[c], chords);
        }
        put(&mut self.w_pos, w_free.chunks_exact(2).map(|w| w[0]));
        put(&mut self.w_tan, w_free.chunks_exact(2).map(|w| w[1]));
    }

    /// Copy one node's position into the configuration (what [`LaneWork::load`] would copy
    /// from a `q` whose position block of `node` is `r`).
    pub fn set_position(&mut self, node: usize, r: Vec3) {
        for c in 0..3 {
            self.pos[c][node] = r[c];
        }
    }

    /// Copy the configuration back into `q`.
    pub fn store(&self, q: &mut [Vec3]) {
        let ([px, py, pz], [tx, ty, tz]) = (&self.pos, &self.tan);
        let pos = px.iter().zip(py).zip(pz);
        let tan = tx.iter().zip(ty).zip(tz);
        for (blk, (((x, y), z), ((u, v), w))) in q.chunks_exact_mut(2).zip(pos.zip(tan)) {
            blk[0] = Vec3::new(*x, *y, *z);
            blk[1] = Vec3::new(*u, *v, *w);
        }
    }

    fn n_elem(&self) -> usize {
        self.pos[0].len() - 1
    }

    /// The constraint values c (2n + 1) at the stored configuration; returns max |c|
    /// (NaN if any value is not finite). `k[m]` are the six distinct entries [00, 11, 22,
    /// 2 01, 2 02, 2 12] of k1r\[m\] and `qi` the integrals of the multiplier's shape
    /// functions, as in the scalar `constraint_values`.
    pub fn values(&self, k: &[[f64; 6]; 3], qi: &[f64; 3], c: &mut Vec<f64>) -> f64 {
        let ne = self.n_elem();
        c.resize(2 * ne + 1, 0.0);
        assert!(enabled(), "the AVX2 sweeps need an AVX2 CPU");
        // SAFETY: `enabled()` checked that the CPU has AVX2.
        #[cfg(target_arch = "x86_64")]
        unsafe {
            avx2::values(self, k, qi, c)
        }
        #[cfg(not(target_arch = "x86_64"))]
        unreachable!()
    }

    /// q -= M^-1 G(q_dir)^T d for multipliers `d` padded by two zeros on each side; `k[m]`
    /// the six distinct entries [00, 11, 22, 01, 02, 12] of 2 k1r\[m\]. Then the
    /// axis-restricted blocks of `inv_mass` move along their axes, as in the scalar
    /// `move_along_normals`.
    pub fn move_along_normals(&mut self, k: &[[f64; 6]; 3], inv_mass: &InvMass, d: &[f64]) {
        let ne = self.n_elem();
        assert!(d.len() >= 2 * ne + 5, "multipliers must be padded");
        assert!(enabled(), "the AVX2 sweeps need an AVX2 CPU");
        // SAFETY: `enabled()` checked that the CPU has AVX2; the lengths are checked above.
        #[cfg(target_arch = "x86_64")]
        let ends = unsafe { avx2::move_along(self, k, d) };
        #[cfg(not(target_arch = "x86_64"))]
        let ends: [Vec3; 3] = unreachable!();
        let [first_tangent, tail0, tail1] = ends;
        let nb = 2 * (ne + 1);
        for &(b, _) in &inv_mass.axes {
            let g = if b == 1 {
                first_tangent
            } else if b == nb - 2 {
                tail0
            } else {
                tail1
            };
            let dq = inv_mass.apply(b, [g])[0];
            let (arr, i) = if b % 2 == 0 {
                (&mut self.pos, b / 2)
            } else {
                (&mut self.tan, b / 2)
            };
            for c in 0..3 {
                arr[c][i] -= dq[c];
            }
        }
    }
}

/// One element's constraint values from its reduced DOFs by component, in the scalar
/// code's order (dot products (x x + y y) + z z, forms summed left to right).
#[inline(always)]
fn element_values(
    k: &[[f64; 6]; 3],
    qi: &[f64; 3],
    d: [f64; 3],
    t0: [f64; 3],
    t1: [f64; 3],
) -> [f64; 3] {
    let dot = |a: [f64; 3], b: [f64; 3]| a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
    let dots = [
        dot(d, d),
        dot(t0, t0),
        dot(t1, t1),
        dot(d, t0),
        dot(d, t1),
        dot(t0, t1),
    ];
    let form = |k: &[f64; 6]| {
        k[0] * dots[0]
            + k[1] * dots[1]
            + k[2] * dots[2]
            + k[3] * dots[3]
            + k[4] * dots[4]
            + k[5] * dots[5]
    };
    [
        form(&k[0]) - qi[0],
        form(&k[1]) - qi[1],
        form(&k[2]) - qi[2],
    ]
}

/// One element's reduced share [on chord, on t0, on t1] of G^T d, in the scalar code's
/// order.
#[inline(always)]
fn element_move(k: &[[f64; 6]; 3], dd: [f64; 3], b: [[f64; 3]; 3]) -> [[f64; 3]; 3] {
    let s = |j: usize| k[0][j] * dd[0] + k[1][j] * dd[1] + k[2][j] * dd[2];
    let (s00, s11, s22, s01, s02, s12) = (s(0), s(1), s(2), s(3), s(4), s(5));
    let comb = |x: f64, y: f64, z: f64| [0, 1, 2].map(|c| b[0][c] * x + b[1][c] * y + b[2][c] * z);
    [
        comb(s00, s01, s02),
        comb(s01, s11, s12),
        comb(s02, s12, s22),
    ]
}

#[cfg(target_arch = "x86_64")]
mod avx2 {
    use super::{LaneWork, element_move, element_values};
    use crate::model::Vec3;
    use std::arch::x86_64::*;

    type V = __m256d;

    #[inline]
    #[target_feature(enable = "avx2")]
    fn dot3(a: &[V; 3], b: &[V; 3]) -> V {
        _mm256_add_pd(
            _mm256_add_pd(_mm256_mul_pd(a[0], b[0]), _mm256_mul_pd(a[1], b[1])),
            _mm256_mul_pd(a[2], b[2]),
        )
    }

    /// x0 a + x1 b + x2 c, summed left to right.
    #[inline]
    #[target_feature(enable = "avx2")]
    fn comb3(a: V, x0: V, b: V, x1: V, c: V, x2: V) -> V {
        _mm256_add_pd(
            _mm256_add_pd(_mm256_mul_pd(a, x0), _mm256_mul_pd(b, x1)),
            _mm256_mul_pd(c, x2),
        )
    }

    /// Lanes [p3, v0, v1, v2] where p = the previous register (its lane 3 moved to lane
    /// 0 is `prev`'s lane 0): the value of the element before each lane's. Returns the
    /// shifted register and the next carry.
    #[inline]
    #[target_feature(enable = "avx2")]
    fn shift_in(v: V, carry: V) -> (V, V) {
        let p = _mm256_permute4x64_pd::<0x93>(v);
        (_mm256_blend_pd::<0b0001>(p, carry), p)
    }

    #[inline]
    #[target_feature(enable = "avx2")]
    fn lane0(v: V) -> f64 {
        _mm_cvtsd_f64(_mm256_castpd256_pd128(v))
    }

    #[inline]
    #[target_feature(enable = "avx2")]
    fn lanes(v: V) -> [f64; 4] {
        let mut out = [0.0; 4];
        // SAFETY: `out` holds four doubles.
        unsafe { _mm256_storeu_pd(out.as_mut_ptr(), v) };
        out
    }

    /// Unaligned load of four doubles starting at `s[i]`.
    #[inline]
    #[target_feature(enable = "avx2")]
    fn ld(s: &[f64], i: usize) -> V {
        let s = &s[i..i + 4];
        // SAFETY: the slice above holds the four doubles read.
        unsafe { _mm256_loadu_pd(s.as_ptr()) }
    }

    #[inline]
    #[target_feature(enable = "avx2")]
    fn st(s: &mut [f64], i: usize, v: V) {
        let s = &mut s[i..i + 4];
        // SAFETY: the slice above holds the four doubles written.
        unsafe { _mm256_storeu_pd(s.as_mut_ptr(), v) }
    }

    /// See [`LaneWork::values`].
    #[target_feature(enable = "avx2")]
    pub(super) fn values(lw: &LaneWork, k: &[[f64; 6]; 3], qi: &[f64; 3], c: &mut [f64]) -> f64 {
        let ne = lw.n_elem();
        let n4 = ne / 4 * 4;
        let kv = k.map(|km| km.map(|x| _mm256_set1_pd(x)));
        let qv = qi.map(|x| _mm256_set1_pd(x));
        let abs_mask = _mm256_castsi256_pd(_mm256_set1_epi64x(0x7fff_ffff_ffff_ffff));
        let form = |k: &[V; 6], d: &[V; 6]| {
            let mut s = _mm256_add_pd(_mm256_mul_pd(k[0], d[0]), _mm256_mul_pd(k[1], d[1]));
            for j in 2..6 {
                s = _mm256_add_pd(s, _mm256_mul_pd(k[j], d[j]));
            }
            s
        };
        let (mut vmax, mut vnan, mut carry) = (
            _mm256_setzero_pd(),
            _mm256_setzero_pd(),
            _mm256_setzero_pd(),
        );
        for e in (0..n4).step_by(4) {
            let r0 = [0, 1, 2].map(|i| ld(&lw.pos[i], e));
            let r1 = [0, 1, 2].map(|i| ld(&lw.pos[i], e + 1));
            let d = [0, 1, 2].map(|i| _mm256_sub_pd(r1[i], r0[i]));
            let t0 = [0, 1, 2].map(|i| ld(&lw.tan[i], e));
            let t1 = [0, 1, 2].map(|i| ld(&lw.tan[i], e + 1));
            let dots = [
                dot3(&d, &d),
                dot3(&t0, &t0),
                dot3(&t1, &t1),
                dot3(&d, &t0),
                dot3(&d, &t1),
                dot3(&t0, &t1),
            ];
            let a0 = _mm256_sub_pd(form(&kv[0], &dots), qv[0]);
            let a1 = _mm256_sub_pd(form(&kv[1], &dots), qv[1]);
            let a2 = _mm256_sub_pd(form(&kv[2], &dots), qv[2]);
            // c_{2e} = (element e-1's third value) + a0, c_{2e+1} = a1.
            let (tail, next) = shift_in(a2, carry);
            carry = next;
            let even = _mm256_add_pd(tail, a0);
            let lo = _mm256_unpacklo_pd(even, a1);
            let hi = _mm256_unpackhi_pd(even, a1);
            st(c, 2 * e, _mm256_permute2f128_pd::<0x20>(lo, hi));
            st(c, 2 * e + 4, _mm256_permute2f128_pd::<0x31>(lo, hi));
            for v in [even, a1] {
                vnan = _mm256_or_pd(vnan, _mm256_cmp_pd::<_CMP_UNORD_Q>(v, v));
                vmax = _mm256_max_pd(vmax, _mm256_and_pd(v, abs_mask));
            }
        }
        let mut tail = lane0(carry);
        let mut max = 0u64;
        let (p, t) = (&lw.pos, &lw.tan);
        for e in n4..ne {
            let d = [0, 1, 2].map(|i| p[i][e + 1] - p[i][e]);
            let t0 = [0, 1, 2].map(|i| t[i][e]);
            let t1 = [0, 1, 2].map(|i| t[i][e + 1]);
            let a = element_values(k, qi, d, t0, t1);
            c[2 * e] = tail + a[0];
            c[2 * e + 1] = a[1];
            tail = a[2];
            max = max
                .max(c[2 * e].abs().to_bits())
                .max(c[2 * e + 1].abs().to_bits());
        }
        c[2 * ne] = tail;
        max = max.max(tail.abs().to_bits());
        let nan = lanes(vnan).iter().any(|x| x.to_bits() != 0);
        let vm = lanes(vmax).iter().fold(0u64, |m, x| m.max(x.to_bits()));
        let max = f64::from_bits(max.max(vm));
        if nan || !max.is_finite() {
            return f64::NAN;
        }
        max
    }

    /// See [`LaneWork::move_along_normals`]; returns G^T d on the first tangent block and
    /// the last element's shares on the last position and tangent blocks (for the
    /// axis-restricted blocks).
    #[target_feature(enable = "avx2")]
    pub(super) fn move_along(lw: &mut LaneWork, k: &[[f64; 6]; 3], d: &[f64]) -> [Vec3; 3] {
        let ne = lw.n_elem();
        let n4 = ne / 4 * 4;
        let kv = k.map(|km| km.map(|x| _mm256_set1_pd(x)));
        let mut carry0 = [_mm256_setzero_pd(); 3];
        let mut carry1 = [_mm256_setzero_pd(); 3];
        let mut first = None;
        for e in (0..n4).step_by(4) {
            // d[2 + 2e ..]: constraints 2e, 2e + 1, ... ; lanes of even and odd ones.
            let x = ld(d, 2 + 2 * e);
            let y = ld(d, 6 + 2 * e);
            let x2 = ld(d, 4 + 2 * e);
            let y2 = ld(d, 8 + 2 * e);
            let dd0 = _mm256_permute4x64_pd::<0xD8>(_mm256_unpacklo_pd(x, y));
            let dd1 = _mm256_permute4x64_pd::<0xD8>(_mm256_unpackhi_pd(x, y));
            let dd2 = _mm256_permute4x64_pd::<0xD8>(_mm256_unpacklo_pd(x2, y2));
            let s = |j: usize| comb3(kv[0][j], dd0, kv[1][j], dd1, kv[2][j], dd2);
            let (s00, s11, s22, s01, s02, s12) = (s(0), s(1), s(2), s(3), s(4), s(5));
            for c in 0..3 {
                let b0 = ld(&lw.chord[c], e);
                let b1 = ld(&lw.tan_dir[c], e);
                let b2 = ld(&lw.tan_dir[c], e + 1);
                let r0 = comb3(b0, s00, b1, s01, b2, s02);
                let r1 = comb3(b0, s01, b1, s11, b2, s12);
                let r2 = comb3(b0, s02, b1, s12, b2, s22);
                let (t0, n0) = shift_in(r0, carry0[c]);
                let (t1, n1) = shift_in(r2, carry1[c]);
                carry0[c] = n0;
                carry1[c] = n1;
                let g0 = _mm256_sub_pd(t0, r0);
                let g1 = _mm256_add_pd(t1, r1);
                if e == 0 {
                    first.get_or_insert([0.0; 3])[c] = lane0(g1);
                }
                let qp = _mm256_sub_pd(ld(&lw.pos[c], e), _mm256_mul_pd(g0, ld(&lw.w_pos, e)));
                st(&mut lw.pos[c], e, qp);
                let qt = _mm256_sub_pd(ld(&lw.tan[c], e), _mm256_mul_pd(g1, ld(&lw.w_tan, e)));
                st(&mut lw.tan[c], e, qt);
            }
        }
        let mut tail0 = carry0.map(|v| lane0(v));
        let mut tail1 = carry1.map(|v| lane0(v));
        for e in n4..ne {
            let dd = [d[2 + 2 * e], d[3 + 2 * e], d[4 + 2 * e]];
            let b = [
                [0, 1, 2].map(|c| lw.chord[c][e]),
                [0, 1, 2].map(|c| lw.tan_dir[c][e]),
                [0, 1, 2].map(|c| lw.tan_dir[c][e + 1]),
            ];
            let [r0, r1, r2] = element_move(k, dd, b);
            let g0 = [0, 1, 2].map(|c| tail0[c] - r0[c]);
            let g1 = [0, 1, 2].map(|c| tail1[c] + r1[c]);
            first.get_or_insert(g1);
            for c in 0..3 {
                lw.pos[c][e] -= g0[c] * lw.w_pos[e];
                lw.tan[c][e] -= g1[c] * lw.w_tan[e];
            }
            tail0 = r0;
            tail1 = r2;
        }
        for c in 0..3 {
            lw.pos[c][ne] -= tail0[c] * lw.w_pos[ne];
            lw.tan[c][ne] -= tail1[c] * lw.w_tan[ne];
        }
        let v = |a: [f64; 3]| Vec3::new(a[0], a[1], a[2]);
        [v(first.unwrap_or_default()), v(tail0), v(tail1)]
    }
}

#[cfg(test)]
mod tests {
    use crate::integrate::leapfrog::{
        EndLoads, ImpulseEnd, ImpulseStep, LinearStep, StepConfig, TubeStep, TubeWork,
        advance_tube, advance_tubes, apply_impulses, apply_impulses_together,
        linear_impulse_response_together,
    };
    use crate::model::Vec3;
    use crate::model::element::ElementMatrices;
    use crate::model::tube::{EndBc, Tube};

    /// Do the AVX2 sweeps run here? If not (no AVX2, or `TURFSIM_SIMD=off`) a test that
    /// compares them with the scalar path has nothing to compare: under `CI=true` that
    /// fails, so CI cannot go green without running it; elsewhere the test says so and
    /// returns.
    fn lanes_or_skip(test: &str) -> bool {
        if super::enabled() {
            return true;
        }
        let msg = format!("{test}: no AVX2 on this CPU, or TURFSIM_SIMD=off");
        if std::env::var("CI").is_ok_and(|v| v == "true") {
            panic!("{msg} (CI=true: this test may not be skipped)");
        }
        eprintln!("NOTICE: {msg}; the test did not run (under CI=true it fails)");
        false
    }

    fn config() -> StepConfig {
        let mut cfg = StepConfig::from_params(&crate::model::ModelParams::default());
        cfg.jacobian_refresh = 3;
        cfg
    }

    /// The external force on each block at a step: a field that changes every step.
    fn ext_force(nb: usize, step: u64) -> Vec<Vec3> {
        (0..nb)
            .map(|b| {
                let s = crate::detmath::sin(b as f64 * 0.37 + step as f64 * 0.11);
                Vec3::new(
                    300.0 * s,
                    -170.0 * s * s,
                    40.0 * crate::detmath::cos(b as f64 * 0.9),
                )
            })
            .collect()
    }

    fn end_loads(tube: &Tube, held: Vec3) -> EndLoads {
        EndLoads {
            force: Vec3::new(25.0, -10.0, -5.0),
            moment: Vec3::new(0.0, 2.0, 1.0),
            held_position: (tube.top == EndBc::Held).then_some(held),
        }
    }

    fn bits_of(tube: &Tube, out: &mut Vec<u64>) {
        for v in tube.q.iter().chain(&tube.v) {
            out.extend(v.iter().map(|x| x.to_bits()));
        }
        out.extend(tube.lambda.iter().map(|x| x.to_bits()));
    }

    fn stats_bits(st: &crate::integrate::StepStats, out: &mut Vec<u64>) {
        out.push(st.iterations as u64);
        for x in [st.residual, st.bending_energy, st.kinetic_energy] {
            out.push(x.to_bits());
        }
        for v in [st.base_force, st.top_force] {
            out.extend(v.iter().map(|x| x.to_bits()));
        }
    }

    /// A bent tube of `n_elem` elements of length `le` (a circular arc of curvature 2 /um,
    /// so that a tube with both end positions prescribed can still bend, made admissible
    /// by the static projection).
    fn arc(n_elem: usize, le: f64, base: EndBc, top: EndBc) -> Tube {
        let kappa = 2.0;
        let mats = ElementMatrices::new(le);
        let mut tube = Tube::straight(Vec3::zeros(), Vec3::z(), n_elem, le);
        for i in 0..=n_elem {
            let a = kappa * i as f64 * le;
            tube.q[2 * i] =
                Vec3::new(1.0 - crate::detmath::cos(a), 0.0, crate::detmath::sin(a)) / kappa;
            tube.q[2 * i + 1] = Vec3::new(crate::detmath::sin(a), 0.0, crate::detmath::cos(a));
        }
        let mut work = TubeWork::default();
        crate::integrate::leapfrog::project_to_constraints(
            &mut tube,
            &mats,
            config().rho,
            1e-12,
            50,
            &mut work,
        )
        .expect("arc projection");
        tube.base = base;
        tube.top = top;
        tube
    }

    /// A bent tube under end loads and a node force field that changes every step,
    /// stepped `steps` times; returns every bit of the state and of the statistics.
    fn run(n_elem: usize, base: EndBc, top: EndBc, scalar: bool, steps: u64) -> Vec<u64> {
        let cfg = config();
        let le = 0.1;
        let mats = ElementMatrices::new(le);
        let mut tube = arc(n_elem, le, base, top);
        let mut work = TubeWork::default();
        work.set_scalar_only(scalar);
        let held = tube.q[tube.q.len() - 2];
        let mut out = Vec::new();
        for step in 0..steps {
            let ext = ext_force(tube.q.len(), step);
            let loads = end_loads(&tube, held);
            let st = advance_tube(&mut tube, &mats, &cfg, &ext, &loads, &mut work, step)
                .unwrap_or_else(|e| panic!("n = {n_elem}, {base:?}/{top:?}, step {step}: {e}"));
            stats_bits(&st, &mut out);
        }
        bits_of(&tube, &mut out);
        out
    }

    #[test]
    fn the_avx2_sweeps_give_the_scalar_bits() {
        if !lanes_or_skip("the_avx2_sweeps_give_the_scalar_bits") {
            return;
        }
        // Element counts around and on multiples of the four lanes, every end condition
        // the projection treats apart (clamped tangents, a stuck top moving along z, a
        // held top).
        for n in [1, 3, 4, 5, 8, 11, 100] {
            for (base, top) in [
                (EndBc::Clamped, EndBc::Free),
                (EndBc::Clamped, EndBc::Stuck),
                (EndBc::Clamped, EndBc::Held),
                (EndBc::Clamped, EndBc::Clamped),
                (EndBc::Free, EndBc::Free),
            ] {
                if matches!(top, EndBc::Held | EndBc::Clamped) && n < 3 {
                    // Both end positions prescribed on one or two elements: fewer free
                    // DOFs than constraints, J is singular (a scene no turf has).
                    continue;
                }
                let a = run(n, base, top, true, 40);
                let b = run(n, base, top, false, 40);
                assert_eq!(a.len(), b.len());
                let first = a.iter().zip(&b).position(|(x, y)| x != y);
                assert_eq!(
                    first, None,
                    "n = {n}, {base:?}/{top:?}: bits differ at {first:?}"
                );
                // The run did something: the tube moved and iterated.
                assert!(a[0] > 0, "no projection iteration at the first step");
            }
        }
    }

    /// Tubes of (elements, element length, base, top).
    type Specs = [(usize, f64, EndBc, EndBc)];

    /// The tubes stepped together in the tests: sizes that match and one that does not
    /// (solved apart), every end condition, element lengths that differ.
    const SPECS: [(usize, f64, EndBc, EndBc); 7] = [
        (20, 0.1, EndBc::Clamped, EndBc::Free),
        (20, 0.12, EndBc::Clamped, EndBc::Stuck),
        (20, 0.09, EndBc::Clamped, EndBc::Held),
        (13, 0.1, EndBc::Clamped, EndBc::Clamped),
        (20, 0.1, EndBc::Free, EndBc::Free),
        (20, 0.11, EndBc::Clamped, EndBc::Free),
        (20, 0.1, EndBc::Clamped, EndBc::Stuck),
    ];

    /// The tubes of `specs` stepped `steps` times, each step followed by `passes` passes of
    /// impulses ([`pass_impulses`]; none with 0), one tube at a time with the scalar
    /// sweeps: every bit of each tube's statistics and final state.
    fn alone(specs: &Specs, steps: u64, passes: u32) -> Vec<Vec<u64>> {
        let mut cfg = config();
        cfg.keep_for_impulses = passes > 0;
        specs
            .iter()
            .enumerate()
            .map(|(i, &(n, le, b, t))| {
                let mats = ElementMatrices::new(le);
                let mut tube = arc(n, le, b, t);
                let held = tube.q[tube.q.len() - 2];
                let mut work = TubeWork::default();
                work.set_scalar_only(true);
                let mut out = Vec::new();
                for step in 0..steps {
                    let ext = ext_force(tube.q.len(), step);
                    let loads = end_loads(&tube, held);
                    let mut st =
                        advance_tube(&mut tube, &mats, &cfg, &ext, &loads, &mut work, step)
                            .expect("step");
                    for pass in 1..=passes {
                        let imp = pass_impulses(tube.q.len(), i, step, pass);
                        let end = ImpulseEnd {
                            project: true,
                            keep: pass < passes,
                        };
                        apply_impulses(&mut tube, &mats, &cfg, &mut work, &imp, &mut st, end)
                            .expect("pass");
                    }
                    stats_bits(&st, &mut out);
                }
                bits_of(&tube, &mut out);
                out
            })
            .collect()
    }

    /// [`alone`] with the lane sweeps, the tubes in groups of four stepped together
    /// ([`advance_tubes`]) and their passes applied together ([`apply_impulses_together`]).
    /// Also returns the steps in which a group iterated several tubes' first projections
    /// beyond one Newton iteration, the tube-steps whose passes' projections iterated, and
    /// the refactorisations of J.
    fn together(specs: &Specs, steps: u64, passes: u32) -> (Vec<Vec<u64>>, u32, u32, u64) {
        let mut cfg = config();
        cfg.keep_for_impulses = passes > 0;
        let mats: Vec<ElementMatrices> = specs.iter().map(|s| ElementMatrices::new(s.1)).collect();
        let mut tubes: Vec<Tube> = specs
            .iter()
            .map(|&(n, le, b, t)| arc(n, le, b, t))
            .collect();
        let held: Vec<Vec3> = tubes.iter().map(|t| t.q[t.q.len() - 2]).collect();
        let mut works: Vec<TubeWork> = (0..tubes.len()).map(|_| TubeWork::default()).collect();
        let mut out: Vec<Vec<u64>> = vec![Vec::new(); tubes.len()];
        let (mut several, mut iterated) = (0, 0);
        for step in 0..steps {
            let exts: Vec<Vec<Vec3>> = tubes.iter().map(|t| ext_force(t.q.len(), step)).collect();
            let mut i0 = 0;
            for (ts, ws) in tubes.chunks_mut(4).zip(works.chunks_mut(4)) {
                let mut group: Vec<TubeStep<'_>> = ts
                    .iter_mut()
                    .zip(ws.iter_mut())
                    .enumerate()
                    .map(|(k, (tube, work))| TubeStep {
                        loads: end_loads(tube, held[i0 + k]),
                        tube,
                        mats: &mats[i0 + k],
                        ext: &exts[i0 + k],
                        work,
                    })
                    .collect();
                let mut stats: Vec<_> = advance_tubes(&mut group, &cfg, step)
                    .into_iter()
                    .map(|r| r.expect("step"))
                    .collect();
                drop(group);
                several += (stats.iter().filter(|s| s.iterations > 1).count() > 1) as u32;
                let before: Vec<u32> = stats.iter().map(|s| s.iterations).collect();
                for pass in 1..=passes {
                    let imps: Vec<Vec<(usize, Vec3)>> = ts
                        .iter()
                        .enumerate()
                        .map(|(k, t)| pass_impulses(t.q.len(), i0 + k, step, pass))
                        .collect();
                    let mut group: Vec<ImpulseStep<'_>> = ts
                        .iter_mut()
                        .zip(ws.iter_mut())
                        .zip(stats.iter_mut())
                        .enumerate()
                        .map(|(k, ((tube, work), stats))| ImpulseStep {
                            tube,
                            mats: &mats[i0 + k],
                            work,
                            imp: &imps[k],
                            stats,
                        })
                        .collect();
                    let end = ImpulseEnd {
                        project: true,
                        keep: pass < passes,
                    };
                    for r in apply_impulses_together(&mut group, &cfg, end) {
                        r.expect("pass");
                    }
                }
                for (k, st) in stats.iter().enumerate() {
                    iterated += (st.iterations > before[k]) as u32;
                    stats_bits(st, &mut out[i0 + k]);
                }
                i0 += ts.len();
            }
        }
        for (t, o) in tubes.iter().zip(out.iter_mut()) {
            bits_of(t, o);
        }
        let refactored = works.iter().map(|w| w.refactorisations).sum();
        (out, several, iterated, refactored)
    }

    /// Every tube's bits alike in [`alone`] and [`together`].
    fn assert_same_bits(specs: &Specs, alone: &[Vec<u64>], together: &[Vec<u64>]) {
        for (i, (a, b)) in alone.iter().zip(together).enumerate() {
            let first = a.iter().zip(b).position(|(x, y)| x != y);
            assert_eq!(a.len(), b.len());
            assert_eq!(
                first, None,
                "tube {i} {:?}: bits differ at {first:?}",
                specs[i]
            );
        }
    }

    #[test]
    fn tubes_stepped_together_give_each_tube_s_bits() {
        if !lanes_or_skip("tubes_stepped_together_give_each_tube_s_bits") {
            return;
        }
        // Seven tubes, stepped in groups of four and three.
        let specs = &SPECS[..];
        let (together, several, _, _) = together(specs, 40, 0);
        assert_same_bits(specs, &alone(specs, 40, 0), &together);
        assert!(several > 0, "no group ever iterated several tubes at once");
    }

    /// The factor of [`pass_impulses`]'s occasional kick.
    const KICK: f64 = 1e5;

    /// The impulses of pass `pass` of a step on a tube of `nb` blocks: a few position
    /// blocks (fg um/us, friction-sized; now and then [`KICK`] times that), none on every
    /// third tube-pass (a tube the pass leaves alone).
    /// How far a pass answered to first order ([`linear_impulse_response_together`]) is
    /// from the projected pass on the same impulses, over the tubes of [`SPECS`] stepped 6
    /// times with time step `dt` and J refactored every `refresh` steps: the largest
    /// difference of an impulse block's velocity change over the largest change (each
    /// tube's, the largest over the tubes), and the smallest over the tubes of the
    /// projected change's difference from the unconstrained M^-1 p, over the largest change.
    fn linear_against_projected(dt: f64, refresh: u64) -> (f64, f64) {
        let mut cfg = config();
        cfg.keep_for_impulses = true;
        cfg.jacobian_refresh = refresh;
        cfg.dt = dt;
        let (mut rel, mut constrained) = (0.0f64, f64::INFINITY);
        for (i, &(n, le, base, top)) in SPECS.iter().enumerate() {
            let mats = ElementMatrices::new(le);
            let mut tube = arc(n, le, base, top);
            let held = tube.q[tube.q.len() - 2];
            let mut work = TubeWork::default();
            let (mut worst, mut largest, mut unconstrained) = (0.0f64, 0.0f64, 0.0f64);
            for step in 0..6 {
                let ext = ext_force(tube.q.len(), step);
                let loads = end_loads(&tube, held);
                let mut st = advance_tube(&mut tube, &mats, &cfg, &ext, &loads, &mut work, step)
                    .expect("step");
                // Every second node, impulses of about 1e-3 fg um/us: velocity changes of
                // order 0.1 m/s, far above what the projection's tolerance leaves in the
                // velocities (1e-10 of an element over a step of 2 ps, about 5e-6 m/s).
                let imp: Vec<(usize, Vec3)> = (0..=n)
                    .step_by(2)
                    .map(|j| {
                        let s = crate::detmath::sin(j as f64 * 0.7 + step as f64 * 0.3 + i as f64);
                        (2 * j, Vec3::new(2e-3 * s, -1e-3 * s, 5e-4 + 1e-3 * s))
                    })
                    .collect();
                let v0 = tube.v.clone();
                let (mut lin_tube, mut lin_work) = (tube.clone(), work.clone());
                linear_impulse_response_together(&mut [LinearStep {
                    tube: &mut lin_tube,
                    mats: &mats,
                    work: &mut lin_work,
                    imp: &imp,
                }]);
                let end = ImpulseEnd {
                    project: true,
                    keep: true,
                };
                apply_impulses(&mut tube, &mats, &cfg, &mut work, &imp, &mut st, end)
                    .expect("pass");
                for &(b, p) in &imp {
                    let projected = tube.v[b] - v0[b];
                    let linear = lin_tube.v[b] - v0[b];
                    worst = worst.max((projected - linear).norm());
                    largest = largest.max(projected.norm());
                    let lumped = work.inv_mass().apply(b, [p])[0];
                    unconstrained = unconstrained.max((projected - lumped).norm());
                }
                let end = ImpulseEnd {
                    project: true,
                    keep: false,
                };
                apply_impulses(&mut tube, &mats, &cfg, &mut work, &[], &mut st, end)
                    .expect("the step's end");
            }
            assert!(
                largest > 1e-2,
                "tube {i}: the impulses moved the blocks ({largest:e})"
            );
            rel = rel.max(worst / largest);
            constrained = constrained.min(unconstrained / largest);
        }
        (rel, constrained)
    }

    /// `friction_linear_passes` (model 8): a pass answered to first order changes the
    /// velocities of its impulses' blocks as the projected pass does, up to a difference
    /// that falls with the step (the linear answer uses the step's factor of J at q_n, the
    /// projection the constraints at q_{n+1}, which differ by the step's motion), for every
    /// end condition; and the constraints matter (the projected answer is not M^-1 p, which
    /// a dropped constraint term would give).
    #[test]
    fn a_linear_pass_answers_impulses_as_the_projection_does_to_first_order() {
        let (at_2ps, c2) = linear_against_projected(2e-6, 1);
        let (at_1ps, c1) = linear_against_projected(1e-6, 1);
        let (older, c3) = linear_against_projected(2e-6, 3);
        eprintln!(
            "linear against projected, of the response: {at_2ps:.2e} at 2 ps, {at_1ps:.2e} at \
             1 ps (J refactored every step), {older:.2e} at 2 ps with J every 3 steps"
        );
        // The test's forces move the tubes at up to about 20 m/s: 2 ps of that is 4e-4 of
        // an element, and measured the difference is 2.8e-3 at most at 2 ps (the held top)
        // and 1.0e-3 at 1 ps; 5e-3 leaves a margin for the machine's last bits.
        assert!(at_2ps < 5e-3, "2 ps: {at_2ps:e}");
        // It falls with the step (measured 0.36x from 2 to 1 ps; at smaller steps the
        // projection's tolerance, which leaves velocities of tol L_e / h, takes over).
        assert!(
            at_1ps < 0.6 * at_2ps,
            "1 ps: {at_1ps:e} against {at_2ps:e} at 2 ps"
        );
        // An older factor adds the configuration's change since it was factored (up to 3
        // steps): measured 9.7e-3.
        assert!(older < 2e-2, "J every 3 steps: {older:e}");
        for c in [c2, c1, c3] {
            assert!(
                c > 0.1,
                "the constraints changed the answer by only {c:e} of it"
            );
        }
    }

    fn pass_impulses(nb: usize, tube: usize, step: u64, pass: u32) -> Vec<(usize, Vec3)> {
        if (tube as u64 + step + pass as u64).is_multiple_of(3) {
            return Vec::new();
        }
        let nodes = nb / 2;
        [0, 1, nodes / 2, nodes - 1]
            .into_iter()
            .map(|j| {
                let s = crate::detmath::sin(j as f64 * 0.7 + step as f64 * 0.3 + pass as f64);
                // A listed node without an impulse (node 0, the clamped base, at times).
                let s = if j == 0 && step.is_multiple_of(2) {
                    0.0
                } else {
                    s
                };
                let p = Vec3::new(2e-4 * s, -1e-4 * s, 5e-5 * s.abs());
                // Now and then a kick large enough that the step's older factor of J does
                // not converge in its few iterations: the pass refactors and projects again.
                let kick = if step % 7 == 5 && pass == 1 {
                    KICK
                } else {
                    1.0
                };
                (2 * j, p * ((1.0 + tube as f64 * 0.1) * kick))
            })
            .collect()
    }

    #[test]
    fn impulse_passes_together_give_each_tube_s_bits() {
        if !lanes_or_skip("impulse_passes_together_give_each_tube_s_bits") {
            return;
        }
        // Six tubes in groups of four and two; three passes a step, the lanes kept across
        // them, some tube-passes without impulses.
        let specs = &SPECS[..6];
        let steps = 30;
        let (together, _, iterated, refactored) = together(specs, steps, 3);
        assert_same_bits(specs, &alone(specs, steps, 3), &together);
        // The kicks made passes refactor J and project again (a pass's fallback, which
        // drops the tube's kept lane copy): more refactorisations than the schedule's
        // (every `jacobian_refresh` = 3 steps).
        let scheduled = (specs.len() as u64) * steps.div_ceil(3);
        assert!(
            refactored > scheduled,
            "{refactored} refactorisations, none beyond the schedule's {scheduled}"
        );
        // The passes projected: the impulses moved the tubes off their constraints.
        assert!(
            iterated > steps as u32,
            "the passes' projections iterated in only {iterated} tube-steps"
        );
    }
}
