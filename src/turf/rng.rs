//! Deterministic random streams of the generator.
//!
//! All randomness comes from ChaCha8 (rand_chacha) keyed by the spec's 64-bit seed through
//! `SeedableRng::seed_from_u64` (a fixed, documented PCG32 expansion, identical on every
//! platform), with the ChaCha *stream* number selecting the consumer: stream 0 places the
//! seeds, stream 1 + i grows tube i. Streams are independent, so tube i's draws never depend
//! on how many numbers another consumer used. Uniform doubles are built here from `next_u64`
//! (top 53 bits), so the bits do not depend on rand's distribution code either.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// ChaCha stream of the seed placement.
pub const SEED_STREAM: u64 = 0;

/// The ChaCha stream of tube `index`.
pub fn tube_stream(index: usize) -> u64 {
    1 + index as u64
}

/// A reproducible uniform source for one consumer.
#[derive(Debug, Clone)]
pub struct Stream {
    rng: ChaCha8Rng,
}

impl Stream {
    /// Stream `stream` of the generator keyed by `seed`.
    pub fn new(seed: u64, stream: u64) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        rng.set_stream(stream);
        Stream { rng }
    }

    /// Uniform in [0, 1) with 53 random bits.
    pub fn unit(&mut self) -> f64 {
        (self.rng.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// Uniform in [a, b).
    pub fn uniform(&mut self, a: f64, b: f64) -> f64 {
        a + (b - a) * self.unit()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn streams_are_reproducible_and_distinct() {
        let mut a = Stream::new(7, tube_stream(3));
        let mut b = Stream::new(7, tube_stream(3));
        let mut c = Stream::new(7, tube_stream(4));
        let xa: Vec<f64> = (0..8).map(|_| a.unit()).collect();
        let xb: Vec<f64> = (0..8).map(|_| b.unit()).collect();
        let xc: Vec<f64> = (0..8).map(|_| c.unit()).collect();
        assert_eq!(xa, xb);
        assert_ne!(xa, xc);
        assert!(xa.iter().all(|&x| (0.0..1.0).contains(&x)));
    }
}
