//! A walk's mean gait cycle, to set against the human gait data the CPG was fitted to
//! (Schwartz et al. 2008, `data/gait`): each stride, heel strike to the next strike of the same
//! foot, resampled at the data's 50 points (0, 2, …, 98 % of the cycle), then the mean and SD
//! over the strides; and how far a mean cycle lies from the data's (range, RMS difference,
//! correlation). Pure: fed from a recorded trial's ticks (`walk_gait.png`'s trace).

/// Samples a cycle, as the data's: 0, 2, …, 98 % (the 100 % sample is the next cycle's 0 %).
pub const SAMPLES: usize = 50;

/// A walk's mean cycle is taken from this far into the trial on, s: past the start's first
/// strides, which begin from the pattern's posture at the start speed rather than inside the
/// gait (walk.md's comparison, and step (vi)'s knee shape charge).
pub const COMPARE_FROM_S: f64 = 10.0;

/// The ticks at which a foot strikes: `down` (any contact of the foot) goes from false to true,
/// as [`crate::walk::TrialMonitor`] counts the right foot's strides. The first tick is no strike
/// (what came before it is unknown).
pub fn strikes(down: &[bool]) -> Vec<usize> {
    (1..down.len()).filter(|&i| down[i] && !down[i - 1]).collect()
}

/// [`strikes`] at times `t` of `from_s` or later: the strides a walk's mean cycle is taken over
/// ([`COMPARE_FROM_S`] for walk.md's comparison and step (vi)'s knee charge).
pub fn strikes_from(t: &[f64], down: &[bool], from_s: f64) -> Vec<usize> {
    strikes(down).into_iter().filter(|&i| t[i] >= from_s).collect()
}

/// Angles (rad) unwrapped sample to sample: each step taken the short way round
/// ([`biomim_protocol::physics::wrap_angle`]), so that a heading passing ±π goes on instead of
/// jumping by a turn.
pub fn unwrapped(a: &[f64]) -> Vec<f64> {
    let mut out = Vec::with_capacity(a.len());
    for (i, &x) in a.iter().enumerate() {
        out.push(if i == 0 { x } else { out[i - 1] + biomim_protocol::physics::wrap_angle(x - a[i - 1]) });
    }
    out
}

/// A signal's mean cycle over strides, and its SD across them at each sample.
#[derive(Debug, Clone, PartialEq)]
pub struct Profile {
    pub mean: Vec<f64>,
    pub sd: Vec<f64>,
    pub strides: usize,
}

/// The mean cycle of `x` (sampled at times `t`) over the strides between consecutive `strikes`
/// (tick indices, increasing), each resampled at [`SAMPLES`] points by linear interpolation in
/// time. With `centre`, each stride's samples less their own mean first: for a signal whose
/// level drifts from stride to stride (the pelvis' heading as the walk turns) only its swing
/// within the stride is compared. None with no complete stride or a non-finite sample.
pub fn profile(t: &[f64], x: &[f64], strikes: &[usize], centre: bool) -> Option<Profile> {
    let mut cycles: Vec<[f64; SAMPLES]> = Vec::new();
    for w in strikes.windows(2) {
        let (a, b) = (w[0], w[1]);
        if b >= t.len() || b >= x.len() || t[b] <= t[a] {
            continue;
        }
        let mut c = [0.0; SAMPLES];
        let mut i = a;
        for (n, slot) in c.iter_mut().enumerate() {
            let tau = t[a] + (t[b] - t[a]) * n as f64 / SAMPLES as f64;
            while i + 1 < b && t[i + 1] <= tau {
                i += 1;
            }
            let f = if t[i + 1] > t[i] { (tau - t[i]) / (t[i + 1] - t[i]) } else { 0.0 };
            *slot = x[i] + f * (x[i + 1] - x[i]);
        }
        if centre {
            let m = c.iter().sum::<f64>() / SAMPLES as f64;
            c.iter_mut().for_each(|v| *v -= m);
        }
        cycles.push(c);
    }
    if cycles.is_empty() || cycles.iter().flatten().any(|v| !v.is_finite()) {
        return None;
    }
    let n = cycles.len() as f64;
    let mean: Vec<f64> = (0..SAMPLES).map(|k| cycles.iter().map(|c| c[k]).sum::<f64>() / n).collect();
    let sd = (0..SAMPLES).map(|k| (cycles.iter().map(|c| (c[k] - mean[k]).powi(2)).sum::<f64>() / n).sqrt()).collect();
    Some(Profile { mean, sd, strides: cycles.len() })
}

/// Samples of the cycle's stance, the first 30 of [`SAMPLES`] (0–58 %): toe-off comes near
/// 60 % of the cycle at free speed (the gait data's ankle turns to its push-off peak at 64 % and
/// its knee's swing flexion runs from 56 % to its 59° peak at 72 %, `data/gait`). The stance's
/// shape apart from the swing's: a walker whose knee flexes and extends in stance as a human's
/// but does not flex in swing correlates poorly over the whole cycle, whose largest swing is
/// the swing's flexion.
pub const STANCE_SAMPLES: usize = 30;

/// [`compare`]'s correlation over the stance alone ([`STANCE_SAMPLES`]).
pub fn stance_correlation(walk: &[f64], data: &[f64]) -> f64 {
    let n = STANCE_SAMPLES.min(walk.len()).min(data.len());
    compare(&walk[..n], &data[..n]).correlation
}

/// A mean cycle's largest value in its swing, the samples after the stance's
/// ([`STANCE_SAMPLES`] on: 60–98 % of the cycle), and where, % of the cycle: for the knee the
/// swing flexion (the gait data's 59° at 72 %), which a walker can lack while its whole-cycle
/// correlation and range look fair (a knee that flexes in stance instead). The first sample of a
/// tie; None for a curve of another length than [`SAMPLES`] or with a non-finite swing sample.
pub fn swing_peak(curve: &[f64]) -> Option<(f64, f64)> {
    if curve.len() != SAMPLES || curve[STANCE_SAMPLES..].iter().any(|v| !v.is_finite()) {
        return None;
    }
    let (k, v) = curve.iter().enumerate().skip(STANCE_SAMPLES).fold((STANCE_SAMPLES, f64::MIN), |(bk, bv), (k, &v)| if v > bv { (k, v) } else { (bk, bv) });
    Some((v, 100.0 * k as f64 / SAMPLES as f64))
}

/// How late a mean cycle runs against the data's: the circular shift, in samples within
/// (−[`SAMPLES`]/2, [`SAMPLES`]/2], at which the walk's curve best correlates with the data's
/// (walk[k + lag] against data[k]: positive, the walk's pattern comes that much later in its
/// cycle, heel strike to heel strike), and that correlation. A joint whose shape is the data's
/// but out of step with the body's strides correlates poorly unshifted and well at its lag.
/// Ties go to the smaller |lag|. None for curves of other lengths than [`SAMPLES`].
pub fn lag(walk: &[f64], data: &[f64]) -> Option<(i32, f64)> {
    if walk.len() != SAMPLES || data.len() != SAMPLES {
        return None;
    }
    let half = (SAMPLES / 2) as i32;
    let mut best: Option<(i32, f64)> = None;
    for l in (1 - half)..=half {
        let shifted: Vec<f64> = (0..SAMPLES).map(|k| walk[(k as i32 + l).rem_euclid(SAMPLES as i32) as usize]).collect();
        let c = compare(&shifted, data).correlation;
        let better = match best {
            None => true,
            Some((bl, bc)) => c > bc || (c == bc && l.abs() < bl.abs()),
        };
        if c.is_finite() && better {
            best = Some((l, c));
        }
    }
    best
}

/// A mean cycle against the data's, both in the same unit (degrees in the report).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Comparison {
    /// max − min over the cycle.
    pub walk_range: f64,
    pub data_range: f64,
    /// Root mean square of the difference, sample by sample.
    pub rms: f64,
    /// Pearson's correlation of the two curves' shapes (1: the same shape whatever the offset
    /// and scale; NaN when either is flat).
    pub correlation: f64,
}

pub fn compare(walk: &[f64], data: &[f64]) -> Comparison {
    let n = walk.len().min(data.len());
    let (w, d) = (&walk[..n], &data[..n]);
    let range = |v: &[f64]| v.iter().cloned().fold(f64::MIN, f64::max) - v.iter().cloned().fold(f64::MAX, f64::min);
    let mean = |v: &[f64]| v.iter().sum::<f64>() / n as f64;
    let (mw, md) = (mean(w), mean(d));
    let cov: f64 = w.iter().zip(d).map(|(a, b)| (a - mw) * (b - md)).sum();
    let vw: f64 = w.iter().map(|a| (a - mw).powi(2)).sum();
    let vd: f64 = d.iter().map(|b| (b - md).powi(2)).sum();
    let correlation = if vw > 0.0 && vd > 0.0 { cov / (vw * vd).sqrt() } else { f64::NAN };
    let rms = (w.iter().zip(d).map(|(a, b)| (a - b).powi(2)).sum::<f64>() / n as f64).sqrt();
    Comparison { walk_range: range(w), data_range: range(d), rms, correlation }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::TAU;

    /// Strides of unequal length resample to the same cycle; a level that drifts from stride to
    /// stride is gone when centred; the SD is the strides' spread.
    #[test]
    fn strides_resample_to_the_data_cycle() {
        // 10 ms ticks; strides of 0.9 s and 1.1 s alternating, a cosine over each, the level
        // rising 5 a stride.
        let (mut t, mut x, mut down) = (Vec::new(), Vec::new(), Vec::new());
        let mut t0 = 0.0;
        for k in 0..6 {
            let period = if k % 2 == 0 { 0.9 } else { 1.1 };
            let ticks = (period / 0.01f64).round() as usize;
            for i in 0..ticks {
                let ph = i as f64 / ticks as f64;
                t.push(t0 + i as f64 * 0.01);
                x.push(10.0 * (TAU * ph).cos() + 5.0 * k as f64);
                down.push(ph < 0.6);
            }
            t0 += ticks as f64 * 0.01;
        }
        let s = strikes(&down);
        assert_eq!(s, [90, 200, 290, 400, 490], "the first tick is no strike");
        let p = profile(&t, &x, &s, true).unwrap();
        assert_eq!(p.strides, 4);
        // Centred: the cosine alone (linear interpolation between 10 ms ticks off by < 0.01).
        for n in 0..SAMPLES {
            let want = 10.0 * (TAU * n as f64 / SAMPLES as f64).cos();
            assert!((p.mean[n] - want).abs() < 0.01 && p.sd[n] < 0.01, "sample {n}: {} ± {} against {want}", p.mean[n], p.sd[n]);
        }
        // Uncentred, the strides' levels 5, 10, 15, 20: their mean 12.5 over the cosine's 10 at
        // 0 %, their SD √31.25.
        let raw = profile(&t, &x, &s, false).unwrap();
        assert!((raw.mean[0] - 22.5).abs() < 1e-9 && (raw.sd[0] - 31.25f64.sqrt()).abs() < 1e-9, "{:?}", (raw.mean[0], raw.sd[0]));
        assert!(profile(&t, &x, &s[..1], false).is_none(), "one strike is no stride");
    }

    #[test]
    fn a_heading_past_half_a_turn_unwraps() {
        use std::f64::consts::PI;
        let u = unwrapped(&[3.0, PI - 0.01, -PI + 0.02, -3.0, 0.5]);
        assert!((u[2] - (PI + 0.02)).abs() < 1e-12 && (u[3] - (2.0 * PI - 3.0)).abs() < 1e-12, "{u:?}");
        // −3 → 0.5 is 3.5 rad one way round and 2.78 the other: the rule takes the short way
        // (not a step a walk's tick makes).
        assert!((u[4] - (u[3] - (2.0 * PI - 3.5))).abs() < 1e-12, "{u:?}");
        assert!(unwrapped(&[]).is_empty());
    }

    #[test]
    fn a_comparison_names_range_rms_and_shape() {
        let data: Vec<f64> = (0..SAMPLES).map(|n| 4.0 * (TAU * n as f64 / SAMPLES as f64).sin()).collect();
        let same = compare(&data, &data);
        assert!(same.rms == 0.0 && (same.correlation - 1.0).abs() < 1e-12 && (same.walk_range - same.data_range).abs() < 1e-12);
        // Twice as large and 3 higher: the same shape, another range, an RMS difference.
        let big: Vec<f64> = data.iter().map(|d| 2.0 * d + 3.0).collect();
        let c = compare(&big, &data);
        assert!((c.correlation - 1.0).abs() < 1e-12 && (c.walk_range - 2.0 * c.data_range).abs() < 1e-9, "{c:?}");
        // RMS of (d + 3): sqrt(mean d² + 9) = sqrt(8 + 9).
        assert!((c.rms - 17f64.sqrt()).abs() < 1e-9, "{c:?}");
        let flipped: Vec<f64> = data.iter().map(|d| -d).collect();
        assert!((compare(&flipped, &data).correlation + 1.0).abs() < 1e-12);
        assert!(compare(&[1.0; SAMPLES], &data).correlation.is_nan());
    }

    /// The stance correlation reads the first 58 % alone: a curve equal to the data's in stance
    /// and flat in swing correlates 1 there and less over the whole cycle.
    #[test]
    fn the_stance_correlation_reads_the_stance_alone() {
        let data: Vec<f64> = (0..SAMPLES).map(|k| (TAU * k as f64 / SAMPLES as f64).sin() + if k >= 32 { 3.0 } else { 0.0 }).collect();
        let walk: Vec<f64> = data.iter().enumerate().map(|(k, &d)| if k < STANCE_SAMPLES { 2.0 * d + 5.0 } else { 0.0 }).collect();
        assert!((stance_correlation(&walk, &data) - 1.0).abs() < 1e-12);
        assert!(compare(&walk, &data).correlation < 0.5, "{}", compare(&walk, &data).correlation);
        let flipped: Vec<f64> = walk.iter().map(|w| -w).collect();
        assert!((stance_correlation(&flipped, &data) + 1.0).abs() < 1e-12);
    }

    /// The swing peak is read from 60 % on alone: a curve highest in stance reads its largest
    /// swing sample and where it lies; a tie goes to the first; another length, or a NaN in the
    /// swing, reads none.
    #[test]
    fn the_swing_peak_reads_the_swing_alone() {
        let mut c: Vec<f64> = (0..SAMPLES).map(|k| if k < STANCE_SAMPLES { 50.0 } else { k as f64 * 0.1 }).collect();
        c[36] = 20.0;
        c[40] = 20.0;
        assert_eq!(swing_peak(&c), Some((20.0, 72.0)));
        c[36] = 0.0;
        assert_eq!(swing_peak(&c), Some((20.0, 80.0)));
        assert_eq!(swing_peak(&c[..SAMPLES - 1]), None);
        c[STANCE_SAMPLES] = f64::NAN;
        assert_eq!(swing_peak(&c), None);
        c[STANCE_SAMPLES] = 0.0;
        c[0] = f64::NAN;
        assert!(swing_peak(&c).is_some(), "a stance sample is not the swing's");
    }

    /// A curve that is the data's shape a quarter of a cycle late reads lag +12 samples (24 %)
    /// at correlation 1; early, −12; unshifted, 0; a flat curve has none.
    #[test]
    fn the_lag_finds_a_late_pattern() {
        let data: Vec<f64> = (0..SAMPLES).map(|k| (TAU * k as f64 / SAMPLES as f64).sin() + 0.3 * (2.0 * TAU * k as f64 / SAMPLES as f64).cos()).collect();
        let late: Vec<f64> = (0..SAMPLES).map(|k| 3.0 * data[(k + SAMPLES - 12) % SAMPLES] - 4.0).collect();
        let (l, c) = lag(&late, &data).unwrap();
        assert_eq!(l, 12);
        assert!((c - 1.0).abs() < 1e-12, "{c}");
        let early: Vec<f64> = (0..SAMPLES).map(|k| data[(k + 12) % SAMPLES]).collect();
        assert_eq!(lag(&early, &data).unwrap().0, -12);
        assert_eq!(lag(&data, &data).unwrap().0, 0);
        assert!(compare(&late, &data).correlation < 0.5, "unshifted it correlates poorly");
        assert_eq!(lag(&[1.0; SAMPLES], &data), None);
        assert_eq!(lag(&data[..10], &data[..10]), None);
    }
}
