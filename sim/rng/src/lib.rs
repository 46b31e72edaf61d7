//! The random-number core of biomim: SplitMix64 (Steele, Lea & Flood 2014) and xoshiro256**
//! (Blackman & Vigna, "Scrambled linear pseudorandom number generators", 2018/2021, reference
//! code at prng.di.unimi.it), seeded through SplitMix64. Ours rather than a crate's so that a
//! stream can never change under a dependency upgrade and its whole state is four `u64`s (what
//! the GA's checkpoints hold).
//!
//! The GA (`services/ga`) and the arm's noise (`sim/arm`) use [`Xoshiro256StarStar`] through
//! their own wrappers (serde state; Box–Muller normals). The sonar world (`sim/sonar`) uses
//! [`Xoshiro256PlusPlus`], the `++` scrambler of the same paper on the same engine; changing it
//! to `**` would change every published navigation figure, so it stays.

/// One SplitMix64 step: advances `state` and returns the next output.
#[inline]
pub fn splitmix64(state: &mut u64) -> u64 {
    *state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
    let mut z = *state;
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// Four state words from a seed, by SplitMix64 (never all zero).
pub fn seed_state(seed: u64) -> [u64; 4] {
    let mut sm = seed;
    [splitmix64(&mut sm), splitmix64(&mut sm), splitmix64(&mut sm), splitmix64(&mut sm)]
}

/// Uniform in [0, 1) from the top 53 bits of `x`.
#[inline]
pub fn unit_f64(x: u64) -> f64 {
    (x >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
}

/// xoshiro256**.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Xoshiro256StarStar {
    s: [u64; 4],
}

impl Xoshiro256StarStar {
    pub fn seed(seed: u64) -> Self {
        Self { s: seed_state(seed) }
    }
    pub fn from_state(s: [u64; 4]) -> Self {
        Self { s }
    }
    pub fn state(&self) -> [u64; 4] {
        self.s
    }
    #[inline]
    pub fn next_u64(&mut self) -> u64 {
        let result = self.s[1].wrapping_mul(5).rotate_left(7).wrapping_mul(9);
        advance(&mut self.s);
        result
    }
    /// Uniform in [0, 1) with 53 random bits.
    #[inline]
    pub fn uniform(&mut self) -> f64 {
        unit_f64(self.next_u64())
    }
}

/// xoshiro256++: the same linear engine as [`Xoshiro256StarStar`], the `++` scrambler (the sonar
/// world's generator).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Xoshiro256PlusPlus {
    s: [u64; 4],
}

impl Xoshiro256PlusPlus {
    pub fn seed(seed: u64) -> Self {
        Self { s: seed_state(seed) }
    }
    #[inline]
    pub fn next_u64(&mut self) -> u64 {
        let s = &self.s;
        let result = s[0].wrapping_add(s[3]).rotate_left(23).wrapping_add(s[0]);
        advance(&mut self.s);
        result
    }
}

/// The linear engine of xoshiro256 (both scramblers): one state transition.
#[inline]
fn advance(s: &mut [u64; 4]) {
    let t = s[1] << 17;
    s[2] ^= s[0];
    s[3] ^= s[1];
    s[1] ^= s[2];
    s[0] ^= s[3];
    s[2] ^= t;
    s[3] = s[3].rotate_left(45);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn known_answers() {
        // From an independent Python transcription of the reference algorithms, seed 1.
        let mut r = Xoshiro256StarStar::seed(1);
        assert_eq!([r.next_u64(), r.next_u64(), r.next_u64()], [0xb3f2af6d0fc710c5, 0x853b559647364cea, 0x92f89756082a4514]);
        let s = r.state();
        let mut again = Xoshiro256StarStar::from_state(s);
        assert_eq!(again.next_u64(), r.next_u64());
        let mut p = Xoshiro256PlusPlus::seed(1);
        assert_eq!([p.next_u64(), p.next_u64(), p.next_u64()], [0xcfc5d07f6f03c29b, 0xbf424132963fe08d, 0x19a37d5757aaf520]);
    }
}
