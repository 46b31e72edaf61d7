//! The CPG core: Matsuoka neural oscillators (paper eq. (1)) and the biped network of Fig. 1.
//! Pure: no zenoh, no tokio. The CPG controller service of issue 3 will wrap it.

pub mod biped;
pub mod controller;
pub mod matsuoka;

pub use biped::BipedCpg;
pub use matsuoka::{MatsuokaNetwork, Neuron};

/// The samples at which `x` rises through its mean (x[i − 1] below it, x[i] at or above): where
/// a rhythm's cycles start, for the phase reset's record of the free rhythm
/// (`controller::CpgController`) and `biomim walk --at-rest`'s cycles.
pub fn mean_rises(x: &[f64]) -> Vec<usize> {
    let mean = x.iter().sum::<f64>() / x.len().max(1) as f64;
    (1..x.len()).filter(|&i| x[i - 1] < mean && x[i] >= mean).collect()
}
