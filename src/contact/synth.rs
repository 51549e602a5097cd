//! Synthetic configurations for the contact tests and benchmarks: forests of straight tilted
//! tubes or of kinked random walks in a periodic cell. Not the turf generator (SPEC 6):
//! these ignore inextensibility of the tangents and overlaps, which the contact code must
//! survive anyway. Deterministic for a given seed (SplitMix64, no external RNG).

use crate::model::{Diagnostics, Generation, ModelParams, Scene, Tube, Vec3};

/// Small deterministic generator (SplitMix64).
#[derive(Debug, Clone)]
pub struct SplitMix(pub u64);

impl SplitMix {
    /// Next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in [0, 1).
    pub fn unit(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// Uniform in [a, b).
    pub fn range(&mut self, a: f64, b: f64) -> f64 {
        a + (b - a) * self.unit()
    }
}

/// How the tubes of a synthetic forest are shaped.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Shape {
    /// Straight, tilted from vertical by an angle uniform in [0, max_tilt_rad].
    Tilted {
        /// Largest tilt, rad.
        max_tilt_rad: f64,
    },
    /// Every element's direction drawn independently within a cone about +z.
    Walk {
        /// Cone half-angle, rad.
        half_angle_rad: f64,
    },
    /// Circular arcs of the given curvature in a random vertical plane, starting at a
    /// random angle in [-max_tilt_rad, max_tilt_rad] from vertical; exact node tangents.
    Arc {
        /// Curvature, 1/um.
        curvature_per_um: f64,
        /// Largest initial tilt, rad.
        max_tilt_rad: f64,
    },
}

/// A forest of `n_tubes` tubes of `n_elem` elements of `elem_len` um, seeded uniformly (at
/// least 25 nm apart when possible) in a square cell of area n_tubes / density.
pub fn forest(
    n_tubes: usize,
    n_elem: usize,
    elem_len: f64,
    density_per_um2: f64,
    shape: Shape,
    seed: u64,
) -> Scene {
    let side = (n_tubes as f64 / density_per_um2).sqrt();
    let mut rng = SplitMix(seed);
    let mut seeds: Vec<Vec3> = Vec::new();
    while seeds.len() < n_tubes {
        let mut cand = Vec3::zeros();
        for _attempt in 0..1000 {
            cand = Vec3::new(rng.range(0.0, side), rng.range(0.0, side), 0.0);
            let ok = seeds.iter().all(|s| {
                let dx = (s.x - cand.x) - ((s.x - cand.x) / side).round() * side;
                let dy = (s.y - cand.y) - ((s.y - cand.y) / side).round() * side;
                dx * dx + dy * dy >= 0.025 * 0.025
            });
            if ok {
                break;
            }
        }
        seeds.push(cand);
    }
    let tubes = seeds
        .into_iter()
        .map(|base| match shape {
            Shape::Tilted { max_tilt_rad } => {
                let tilt = rng.range(0.0, max_tilt_rad);
                let az = rng.range(0.0, std::f64::consts::TAU);
                let dir = Vec3::new(
                    crate::detmath::sin(tilt) * crate::detmath::cos(az),
                    crate::detmath::sin(tilt) * crate::detmath::sin(az),
                    crate::detmath::cos(tilt),
                );
                Tube::straight(base, dir, n_elem, elem_len)
            }
            Shape::Walk { half_angle_rad } => {
                let mut t = Tube::straight(base, Vec3::z(), n_elem, elem_len);
                let mut p = base;
                let mut dirs = Vec::with_capacity(n_elem);
                for e in 0..n_elem {
                    let tilt = rng.range(0.0, half_angle_rad);
                    let az = rng.range(0.0, std::f64::consts::TAU);
                    let dir = Vec3::new(
                        crate::detmath::sin(tilt) * crate::detmath::cos(az),
                        crate::detmath::sin(tilt) * crate::detmath::sin(az),
                        crate::detmath::cos(tilt),
                    );
                    p += dir * elem_len;
                    t.q[2 * (e + 1)] = p;
                    dirs.push(dir);
                }
                for i in 0..=n_elem {
                    let a = dirs[i.saturating_sub(1)];
                    let b = dirs[i.min(n_elem - 1)];
                    t.q[2 * i + 1] = (a + b).normalize();
                }
                t
            }
            Shape::Arc {
                curvature_per_um: k,
                max_tilt_rad,
            } => {
                let th0 = rng.range(-max_tilt_rad, max_tilt_rad);
                let az = rng.range(0.0, std::f64::consts::TAU);
                let h = Vec3::new(crate::detmath::cos(az), crate::detmath::sin(az), 0.0);
                let mut t = Tube::straight(base, Vec3::z(), n_elem, elem_len);
                for i in 0..=n_elem {
                    let th = th0 + k * elem_len * i as f64;
                    t.q[2 * i] = base
                        + h * ((crate::detmath::cos(th0) - crate::detmath::cos(th)) / k)
                        + Vec3::z() * ((crate::detmath::sin(th) - crate::detmath::sin(th0)) / k);
                    t.q[2 * i + 1] =
                        h * crate::detmath::sin(th) + Vec3::z() * crate::detmath::cos(th);
                }
                t
            }
        })
        .collect();
    Scene {
        params: ModelParams::default(),
        cell: [side, side],
        tubes,
        time: 0.0,
        step: 0,
        punch: None,
        generation: Generation::default(),
        diagnostics: Diagnostics::default(),
        friction: Vec::new(),
    }
}

/// Give every node position block a random velocity with components uniform in
/// [-amp, amp] um/us (tangent rates untouched).
pub fn randomize_velocities(scene: &mut Scene, amp: f64, seed: u64) {
    let mut rng = SplitMix(seed);
    for t in &mut scene.tubes {
        for i in 0..t.n_nodes() {
            t.v[2 * i] = Vec3::new(
                rng.range(-amp, amp),
                rng.range(-amp, amp),
                rng.range(-amp, amp),
            );
        }
    }
}

/// Zeroed force vectors shaped like the scene's tubes.
pub fn zero_forces(scene: &Scene) -> Vec<Vec<Vec3>> {
    scene
        .tubes
        .iter()
        .map(|t| vec![Vec3::zeros(); t.q.len()])
        .collect()
}
