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

/// [`mean_rises`]' first sample on a loop, `x` one period (the sample before the first is the
/// last): where a knee's swing flexion starts in the phase reset's record of the free rhythm
/// (`PhaseReset::ToeOffKneeSwingStart`). None when `x` never rises through its mean.
pub fn mean_rise_round(x: &[f64]) -> Option<usize> {
    let n = x.len();
    let mean = x.iter().sum::<f64>() / n.max(1) as f64;
    (0..n).find(|&i| x[(i + n - 1) % n] < mean && x[i] >= mean)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// On a loop the rise across the period's ends counts; a flat series has none; inside the
    /// period the first rise is `mean_rises`' first.
    #[test]
    fn the_rise_round_a_loop_closes_it() {
        assert_eq!(mean_rise_round(&[3.0, 0.0, 0.0, 0.5]), Some(0), "from the last sample (0.5) to the first (3)");
        assert_eq!(mean_rises(&[3.0, 0.0, 0.0, 0.5]), Vec::<usize>::new());
        let x = [0.0, 0.5, 2.0, 3.0, 1.0, 0.0];
        assert_eq!((mean_rise_round(&x), mean_rises(&x).first().copied()), (Some(2), Some(2)));
        assert_eq!(mean_rise_round(&[1.0; 5]), None);
        assert_eq!(mean_rise_round(&[]), None);
    }
}
