//! Rerun recordings of the navigation and planning experiments (issues 4 and 5): what the run
//! folder's figures show, in the viewer, under one recording id per run.

use anyhow::{anyhow, Result};
use std::path::Path;

fn open(run_id: &str, rrd: &Path) -> Result<rerun::RecordingStream> {
    rerun::RecordingStreamBuilder::new(crate::rerun_bridge::APP_ID).recording_id(run_id).save(rrd).map_err(|e| anyhow!("rerun file {}: {e}", rrd.display()))
}

/// The TOPS experiment: every model's hand path, the target's path, and on the `time` timeline
/// each hand position, its speed and the target disc (Ø 0.05 m) as it moves.
/// `noise[m][k]` is model m's predicted hand mean and covariance (xx, xy, yy) at step k: drawn
/// as the 2-SD ellipse of the signal-dependent noise.
pub fn log_tops(
    run_id: &str,
    rrd: &Path,
    models: &[crate::tops_figure::ModelCurves],
    noise: &[Vec<([f64; 2], [f64; 3])>],
    target: &[[f64; 2]],
    target_dt_s: f64,
    t_f_s: f64,
) -> Result<()> {
    let rec = open(run_id, rrd)?;
    let f = |p: &[f64; 2]| [p[0] as f32, p[1] as f32];
    rec.log_static("tops/target_path", &rerun::LineStrips2D::new([target.iter().map(f).collect::<Vec<_>>()]).with_colors([0x000000ffu32]))?;
    for m in models {
        rec.log_static(format!("tops/paths/{}", m.label), &rerun::LineStrips2D::new([m.hand_m.iter().map(f).collect::<Vec<_>>()]).with_labels([m.label]))?;
    }
    let n = models.iter().map(|m| m.hand_m.len()).max().unwrap_or(0);
    for k in 0..n {
        let t = k as f64 * models.first().map_or(0.01, |m| m.dt_s);
        rec.set_duration_secs("time", t);
        for m in models {
            if let Some(p) = m.hand_m.get(k) {
                rec.log(format!("tops/hand/{}", m.label), &rerun::Points2D::new([f(p)]).with_radii([0.004f32]))?;
            }
            if let Some(v) = m.speed_mps.get(k) {
                rec.log(format!("tops/speed/{}", m.label), &rerun::Scalars::new([*v]))?;
            }
        }
        for (m, cov) in models.iter().zip(noise) {
            if let Some((c, s)) = cov.get(k) {
                rec.log(format!("tops/noise/{}", m.label), &rerun::LineStrips2D::new([ellipse(*c, *s, 2.0)]))?;
            }
        }
        // The target exists from t_f on.
        if t >= t_f_s {
            let i = ((t - t_f_s) / target_dt_s.max(1e-9)).round() as usize;
            if let Some(p) = target.get(i) {
                rec.log("tops/target", &rerun::Points2D::new([f(p)]).with_radii([0.025f32]).with_colors([0x00000040u32]))?;
            }
        }
    }
    rec.flush_blocking().map_err(|e| anyhow!("rerun flush: {e}"))?;
    Ok(())
}

/// The navigation experiment: every figure of its folder (the heading map of Fig. 2, the
/// U-matrix, the winner of Fig. 3, the trajectories of Fig. 4) as images, under
/// `navigation/figures/`. Returns the stream for more (the replay; flush it when done) and the
/// figures' entity paths.
/// Besides `rrd`, the stream goes to `targets` (a live viewer), like the GA's.
pub fn log_navigation(run_id: &str, rrd: &Path, dir: &Path, targets: &[crate::RerunTarget]) -> Result<(rerun::RecordingStream, Vec<String>)> {
    let rec = crate::GaDashboard::new(run_id, Some(rrd.to_path_buf()), targets)?.stream();
    let mut paths = Vec::new();
    let mut files: Vec<_> = std::fs::read_dir(dir)
        .map_err(|e| anyhow!("read {}: {e}", dir.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "png"))
        .collect();
    files.sort();
    for p in files {
        let name = p.file_stem().and_then(|s| s.to_str()).unwrap_or("figure").to_string();
        let img = rerun::EncodedImage::from_file(&p).map_err(|e| anyhow!("{}: {e}", p.display()))?;
        let path = format!("navigation/figures/{name}");
        rec.log_static(path.as_str(), &img)?;
        paths.push(path);
    }
    Ok((rec, paths))
}

/// The `k`-SD ellipse of a 2-D Gaussian (mean c, covariance [xx, xy, yy]) as a closed polyline.
fn ellipse(c: [f64; 2], s: [f64; 3], k: f64) -> Vec<[f32; 2]> {
    let (a, b, d) = (s[0], s[1], s[2]);
    // Eigen-decomposition of the symmetric 2×2 covariance.
    let tr = 0.5 * (a + d);
    let disc = (0.25 * (a - d) * (a - d) + b * b).sqrt();
    let (l1, l2) = ((tr + disc).max(0.0), (tr - disc).max(0.0));
    let theta = 0.5 * (2.0 * b).atan2(a - d);
    let (ct, st) = (theta.cos(), theta.sin());
    (0..=32)
        .map(|i| {
            let t = i as f64 / 32.0 * std::f64::consts::TAU;
            let (u, v) = (k * l1.sqrt() * t.cos(), k * l2.sqrt() * t.sin());
            [(c[0] + ct * u - st * v) as f32, (c[1] + st * u + ct * v) as f32]
        })
        .collect()
}
