//! Human gait targets from Schwartz, Rozumalski & Trost 2008 (`data/gait/`, CC-BY-SA; see the
//! README beside the CSV). One row per (speed, % of cycle, signal) with mean and SD in degrees.
//!
//! Network joints take these signals: `hip_*` ← hip_flexion, `knee_*` ← knee_flexion, `ankle_*`
//! ← ankle_dorsiflexion, `waist_tilt` ← pelvis_tilt, `waist_obliquity` ← pelvis_obliquity,
//! `waist_rotation` ← pelvis_rotation. The data describe one (the right) leg; the left leg is the
//! same curve shifted by half a cycle. The 100 % sample repeats 0 % of the next cycle and is
//! dropped, so a cycle has 50 samples, 2 % apart.

use biomim_cpg::biped::{is_left, JOINTS};
use biomim_protocol::ga::{JointTarget, TargetSet};
use std::collections::BTreeMap;

/// The CSV shipped in `data/gait/`, embedded so that `biomim run` works from any directory.
pub const EMBEDDED_CSV: &str = include_str!("../../../data/gait/schwartz2008_joint_angles.csv");

pub const SPEEDS: [&str; 5] = ["VerySlow", "Slow", "Free", "Fast", "VeryFast"];

/// The data signal behind each network joint (same order as `JOINTS`).
pub const SIGNALS: [&str; 9] =
    ["hip_flexion", "knee_flexion", "ankle_dorsiflexion", "hip_flexion", "knee_flexion", "ankle_dorsiflexion", "pelvis_tilt", "pelvis_obliquity", "pelvis_rotation"];

#[derive(Debug, thiserror::Error, PartialEq)]
pub enum GaitError {
    #[error("{source_name}:{line}: {what}")]
    Parse { source_name: String, line: usize, what: String },
    #[error("{source_name}: speed `{speed}` has no rows (speeds: VerySlow, Slow, Free, Fast, VeryFast)")]
    NoSpeed { source_name: String, speed: String },
    #[error("{source_name}: signal `{signal}` at speed `{speed}` has {found} samples at 0, 2, …, 98 % (need all 50)")]
    Incomplete { source_name: String, speed: String, signal: String, found: usize },
    #[error("stride period {0} s must be finite and in (0.05, 100)")]
    Period(f64),
}

/// Reads the targets of every network joint at one speed. `source_name` names the file in errors.
pub fn load_targets(csv: &str, source_name: &str, speed: &str, period_s: f64) -> Result<TargetSet, GaitError> {
    if !(period_s.is_finite() && period_s > 0.05 && period_s < 100.0) {
        return Err(GaitError::Period(period_s));
    }
    let perr = |line: usize, what: String| GaitError::Parse { source_name: source_name.to_string(), line, what };
    let mut lines = csv.lines().enumerate();
    let header = lines.next().map(|(_, h)| h.trim()).unwrap_or("");
    if header != "speed,percent_cycle,signal,mean_deg,sd_deg" {
        return Err(perr(1, format!("header `{header}`, expected `speed,percent_cycle,signal,mean_deg,sd_deg`")));
    }
    // signal → percent/2 → (mean, sd)
    let mut by_signal: BTreeMap<String, BTreeMap<usize, (f64, f64)>> = BTreeMap::new();
    let mut any = false;
    for (i, line) in lines {
        let ln = i + 1;
        if line.trim().is_empty() {
            continue;
        }
        let f: Vec<&str> = line.split(',').map(str::trim).collect();
        if f.len() != 5 {
            return Err(perr(ln, format!("{} fields, expected 5", f.len())));
        }
        if f[0] != speed {
            continue;
        }
        any = true;
        let pct: f64 = f[1].parse().map_err(|_| perr(ln, format!("percent_cycle `{}` is not a number", f[1])))?;
        let mean: f64 = f[3].parse().map_err(|_| perr(ln, format!("mean_deg `{}` is not a number", f[3])))?;
        let sd: f64 = f[4].parse().map_err(|_| perr(ln, format!("sd_deg `{}` is not a number", f[4])))?;
        if !mean.is_finite() || !sd.is_finite() || sd <= 0.0 {
            return Err(perr(ln, format!("mean {mean} / sd {sd}: need finite values and sd > 0")));
        }
        if !(0.0..=100.0).contains(&pct) || pct.fract() != 0.0 || (pct as usize) % 2 != 0 {
            return Err(perr(ln, format!("percent_cycle {pct} is not one of 0, 2, …, 100")));
        }
        if pct < 100.0 {
            by_signal.entry(f[2].to_string()).or_default().insert(pct as usize / 2, (mean, sd));
        }
    }
    if !any {
        return Err(GaitError::NoSpeed { source_name: source_name.into(), speed: speed.into() });
    }
    let mut joints = Vec::with_capacity(JOINTS.len());
    for (k, (&joint, &signal)) in JOINTS.iter().zip(SIGNALS.iter()).enumerate() {
        let s = by_signal.get(signal);
        let found = s.map_or(0, |m| m.len());
        if found != 50 {
            return Err(GaitError::Incomplete { source_name: source_name.into(), speed: speed.into(), signal: signal.into(), found });
        }
        let s = s.expect("checked above");
        // Left leg: the right leg's curve half a cycle (25 samples) later.
        let shift = if is_left(k) { 25 } else { 0 };
        let at = |n: usize| s[&((n + shift) % 50)];
        joints.push(JointTarget {
            joint: joint.to_string(),
            signal: if shift > 0 { format!("{signal} (+50 %)") } else { signal.to_string() },
            mean_deg: (0..50).map(|n| at(n).0).collect(),
            sd_deg: (0..50).map(|n| at(n).1).collect(),
        });
    }
    Ok(TargetSet { period_s, joints })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn embedded_free_speed() {
        let t = load_targets(EMBEDDED_CSV, "embedded", "Free", 1.0).unwrap();
        assert_eq!(t.joints.len(), 9);
        let hip_r = &t.joints[0];
        let hip_l = &t.joints[3];
        assert_eq!(hip_r.mean_deg.len(), 50);
        assert_eq!(hip_l.mean_deg[0], hip_r.mean_deg[25]);
        // Hip flexion at heel strike is flexed (positive), knee flexion peaks in swing (> 50°).
        assert!(hip_r.mean_deg[0] > 15.0);
        let knee_max = t.joints[1].mean_deg.iter().cloned().fold(f64::MIN, f64::max);
        assert!(knee_max > 50.0, "{knee_max}");
    }

    #[test]
    fn bad_input_names_line() {
        let e = load_targets("speed,percent_cycle,signal,mean_deg,sd_deg\nFree,0,hip_flexion,x,1\n", "f.csv", "Free", 1.0);
        assert!(matches!(e, Err(GaitError::Parse { line: 2, .. })), "{e:?}");
        let e = load_targets(EMBEDDED_CSV, "embedded", "Sprint", 1.0);
        assert!(matches!(e, Err(GaitError::NoSpeed { .. })));
        let e = load_targets("a,b\n", "f.csv", "Free", 1.0);
        assert!(matches!(e, Err(GaitError::Parse { line: 1, .. })));
        let e = load_targets(EMBEDDED_CSV, "embedded", "Free", f64::NAN);
        assert!(matches!(e, Err(GaitError::Period(_))));
        let partial = "speed,percent_cycle,signal,mean_deg,sd_deg\nFree,0,hip_flexion,1,1\n";
        assert!(matches!(load_targets(partial, "p", "Free", 1.0), Err(GaitError::Incomplete { .. })));
    }
}
