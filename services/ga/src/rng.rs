//! The GA's random number generator: xoshiro256** seeded through SplitMix64, from `biomim_rng`;
//! this wrapper adds what the GA needs (a serde state for checkpoints, unbiased integers).

use serde::{Deserialize, Serialize};

/// Checkpoints hold the state as `{"s": [4 words]}`.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(from = "RngState", into = "RngState")]
pub struct Rng {
    core: biomim_rng::Xoshiro256StarStar,
}

#[derive(Serialize, Deserialize)]
struct RngState {
    s: [u64; 4],
}

impl From<RngState> for Rng {
    fn from(st: RngState) -> Self {
        Rng::from_state(st.s)
    }
}

impl From<Rng> for RngState {
    fn from(r: Rng) -> Self {
        RngState { s: r.state() }
    }
}

impl Rng {
    pub fn seed(seed: u64) -> Self {
        Self { core: biomim_rng::Xoshiro256StarStar::seed(seed) }
    }

    pub fn from_state(s: [u64; 4]) -> Self {
        Self { core: biomim_rng::Xoshiro256StarStar::from_state(s) }
    }

    pub fn state(&self) -> [u64; 4] {
        self.core.state()
    }

    #[inline]
    pub fn next_u64(&mut self) -> u64 {
        self.core.next_u64()
    }

    /// Uniform in [0, 1) with 53 random bits.
    #[inline]
    pub fn uniform(&mut self) -> f64 {
        biomim_rng::unit_f64(self.next_u64())
    }

    /// Uniform in [lo, hi).
    pub fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.uniform()
    }

    /// Uniform integer in [0, n), without modulo bias (Lemire 2019).
    pub fn below(&mut self, n: u64) -> u64 {
        assert!(n > 0, "Rng::below(0)");
        loop {
            let m = (self.next_u64() as u128) * (n as u128);
            let lo = m as u64;
            if lo >= n.wrapping_neg() % n {
                return (m >> 64) as u64;
            }
        }
    }

    /// True with probability p.
    #[inline]
    pub fn chance(&mut self, p: f64) -> bool {
        self.uniform() < p
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reference_stream() {
        // First outputs of xoshiro256** from state [1, 2, 3, 4] (reference C implementation).
        let mut r = Rng::from_state([1, 2, 3, 4]);
        assert_eq!(r.next_u64(), 11520);
        assert_eq!(r.next_u64(), 0);
        assert_eq!(r.next_u64(), 1509978240);
        assert_eq!(r.next_u64(), 1215971899390074240);
    }

    #[test]
    fn below_and_uniform_in_range() {
        let mut r = Rng::seed(7);
        let mut counts = [0u32; 5];
        for _ in 0..50_000 {
            counts[r.below(5) as usize] += 1;
            let u = r.uniform();
            assert!((0.0..1.0).contains(&u));
        }
        for c in counts {
            assert!((9_500..10_500).contains(&c), "{counts:?}");
        }
    }
}
