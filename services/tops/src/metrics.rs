//! The table's path figures (paper Fig. 6 shows the ballistic part, 0..t_f).
//!
//! - Signed largest deviation from the start–end chord: the chord joins the hand at t = 0 and
//!   at t_f; the deviation of each sample is its offset along the chord's normal `n`, oriented
//!   to the side the target moves to (`n · v_target > 0`). Positive = the path bulges to the
//!   target's side (the paper's "convex" paths); negative = it hooks to the other side (as the
//!   minimum-jerk path does, dipping to y = −0.0923 m on the paper's task).
//! - Path length over chord length.
//! - Peak speed over 0..t_f and its time (parabolic interpolation between samples).

use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PathMetrics {
    pub signed_deviation_m: f64,
    pub max_deviation_target_side_m: f64,
    pub max_deviation_other_side_m: f64,
    pub path_over_chord: f64,
    pub chord_m: f64,
    pub peak_speed_mps: f64,
    pub peak_speed_time_s: f64,
}

/// Metrics of the ballistic part `path[0..=n_ballistic]` sampled every `dt_path`;
/// `direction` is the target's direction of motion.
pub fn ballistic_metrics(path: &[[f64; 2]], speed: &[f64], dt_path: f64, n_ballistic: usize, direction: [f64; 2]) -> PathMetrics {
    let n = n_ballistic.min(path.len().saturating_sub(1)).min(speed.len().saturating_sub(1));
    let p0 = path[0];
    let p1 = path[n];
    let d = [p1[0] - p0[0], p1[1] - p0[1]];
    let chord = (d[0] * d[0] + d[1] * d[1]).sqrt();
    // Normal oriented to the target's side; if the chord is degenerate use the direction.
    let mut nrm = if chord > 1e-12 { [-d[1] / chord, d[0] / chord] } else { direction };
    if nrm[0] * direction[0] + nrm[1] * direction[1] < 0.0 {
        nrm = [-nrm[0], -nrm[1]];
    }
    let (mut dmax, mut dmin) = (0.0f64, 0.0f64);
    let mut len = 0.0;
    for i in 0..=n {
        let p = path[i];
        let dev = (p[0] - p0[0]) * nrm[0] + (p[1] - p0[1]) * nrm[1];
        dmax = dmax.max(dev);
        dmin = dmin.min(dev);
        if i > 0 {
            let q = path[i - 1];
            len += ((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2)).sqrt();
        }
    }
    let signed = if dmax >= -dmin { dmax } else { dmin };
    let mut ipk = 0;
    for i in 0..=n {
        if speed[i] > speed[ipk] {
            ipk = i;
        }
    }
    let (mut vpk, mut tpk) = (speed[ipk], ipk as f64 * dt_path);
    if ipk > 0 && ipk < n {
        let (a, b, c) = (speed[ipk - 1], speed[ipk], speed[ipk + 1]);
        let den = a - 2.0 * b + c;
        if den < 0.0 {
            let off = 0.5 * (a - c) / den;
            tpk += off * dt_path;
            vpk = b - 0.25 * (a - c) * off;
        }
    }
    PathMetrics {
        signed_deviation_m: signed,
        max_deviation_target_side_m: dmax,
        max_deviation_other_side_m: dmin,
        path_over_chord: if chord > 1e-12 { len / chord } else { f64::INFINITY },
        chord_m: chord,
        peak_speed_mps: vpk,
        peak_speed_time_s: tpk,
    }
}

/// Number of local maxima of a speed profile higher than `frac` of its peak (a single-peaked,
/// bell-shaped profile has 1).
pub fn speed_peaks(speed: &[f64], frac: f64) -> usize {
    let peak = speed.iter().cloned().fold(0.0, f64::max);
    let mut n = 0;
    for i in 1..speed.len().saturating_sub(1) {
        if speed[i] > speed[i - 1] && speed[i] >= speed[i + 1] && speed[i] > frac * peak {
            n += 1;
        }
    }
    n
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bulge_sign_follows_the_target_side() {
        // A semicircle-like arc above the chord from (0,0) to (1,0), target moving up.
        let n = 100;
        let path: Vec<[f64; 2]> = (0..=n)
            .map(|i| {
                let s = i as f64 / n as f64;
                [s, 0.2 * (std::f64::consts::PI * s).sin()]
            })
            .collect();
        let speed: Vec<f64> = (0..=n).map(|i| (std::f64::consts::PI * i as f64 / n as f64).sin()).collect();
        let m = ballistic_metrics(&path, &speed, 0.01, n, [0.0, 1.0]);
        assert!((m.signed_deviation_m - 0.2).abs() < 1e-12);
        assert!(m.max_deviation_other_side_m.abs() < 1e-12);
        assert!(m.path_over_chord > 1.0);
        assert!((m.peak_speed_time_s - 0.5).abs() < 1e-9);
        // The same arc with the target moving down: negative.
        let m = ballistic_metrics(&path, &speed, 0.01, n, [0.0, -1.0]);
        assert!((m.signed_deviation_m + 0.2).abs() < 1e-12);
        assert_eq!(speed_peaks(&speed, 0.05), 1);
        let two: Vec<f64> = (0..=n).map(|i| (2.0 * std::f64::consts::PI * i as f64 / n as f64).sin().abs()).collect();
        assert_eq!(speed_peaks(&two, 0.05), 2);
    }
}
