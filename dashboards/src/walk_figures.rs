//! The walking experiment's figures (issue 3, "a table in the run's report, and figures"):
//! `walk_gait.png`, four seconds of the flat walk with feedback (each leg joint's angle against
//! its CPG target, the pelvis' and feet's headings, and the gait diagram of the heel and toe
//! contacts), `walk_progress.png`, every trial's distance along the walk over time, each fall
//! marked where it happened, and `walk_slopes.png`, every slope trial's distance and time upright
//! against its slope (the report's slopes and the slope sweep's, `walk.slope_sweep`), and
//! `walk_human.png`, the flat walk's mean gait cycle against the human gait data's.
//! Fed tick by tick from the in-process loop or from the simulator service's observer.

use anyhow::{anyhow, Result};
use biomim_protocol::physics::{heading, JointTargets, WalkerState};
use plotters::prelude::*;
use std::path::{Path, PathBuf};

/// Every tick of one trial (the recorded one): the leg joints' angles and targets, the contacts,
/// the headings.
#[derive(Debug, Clone, Default)]
pub struct GaitTrace {
    pub t: Vec<f64>,
    /// hip, knee, ankle of the right leg, then of the left (rad).
    pub angles: Vec<[f64; 6]>,
    /// The CPG's targets for the same joints (rad); NaN on a tick that held the last targets.
    pub targets: Vec<[f64; 6]>,
    /// right heel, right toe, left heel, left toe on the ground.
    pub contacts: Vec<[bool; 4]>,
    /// The headings (yaw, rad) of the pelvis, the right foot and the left foot: the biped has no
    /// hip rotation joint, so a stance foot turns with the pelvis, pivoting on the ground.
    pub headings: Vec<[f64; 3]>,
}

impl GaitTrace {
    /// Adds the state of one tick and the targets computed from it.
    pub fn push(&mut self, s: &WalkerState, t: Option<&JointTargets>) {
        let six = |v: &[f64]| {
            let mut a = [f64::NAN; 6];
            for (x, y) in a.iter_mut().zip(v) {
                *x = *y;
            }
            a
        };
        self.t.push(s.time_s);
        self.angles.push(six(&s.angles));
        self.targets.push(t.map_or([f64::NAN; 6], |t| six(&t.targets)));
        self.contacts.push([s.feet[0].heel, s.feet[0].toe, s.feet[1].heel, s.feet[1].toe]);
        self.headings.push([heading(s.pelvis_rot), s.body_heading("foot_r"), s.body_heading("foot_l")]);
    }
}

/// One trial's distance along the walk (+X from its start) over time, every [`PROGRESS_EVERY`]
/// ticks and at its last.
#[derive(Debug, Clone, Default)]
pub struct Progress {
    pub t: Vec<f64>,
    pub x: Vec<f64>,
    x0: Option<f64>,
    ticks: u64,
}

/// Ticks between two points of a [`Progress`] (0.1 s at the 10 ms tick).
pub const PROGRESS_EVERY: u64 = 10;

impl Progress {
    pub fn push(&mut self, s: &WalkerState) {
        let x0 = *self.x0.get_or_insert(s.pelvis_pos[0]);
        if self.ticks % PROGRESS_EVERY == 0 {
            self.t.push(s.time_s);
            self.x.push(s.pelvis_pos[0] - x0);
        }
        self.ticks += 1;
    }
}

/// How a trial ended, for its colour and marker in `walk_progress.png`.
pub struct TrialEnd<'a> {
    pub label: &'a str,
    pub fell: bool,
    pub off_edge: bool,
    pub time_s: f64,
    pub distance_m: f64,
}

/// One slope trial for `walk_slopes.png`: its slope, how far and how long it walked, how it
/// ended, and whether it is one of the slope sweep's (else one of the report's own slopes).
pub struct SlopePoint {
    pub slope_deg: f64,
    pub distance_m: f64,
    pub time_s: f64,
    pub fell: bool,
    pub off_edge: bool,
    pub swept: bool,
}

const JOINT_NAMES: [&str; 3] = ["hip flexion", "knee flexion", "ankle dorsiflexion"];
const RIGHT: RGBColor = RGBColor(31, 119, 180);
const LEFT: RGBColor = RGBColor(255, 127, 14);

/// Writes `walk_gait.png` (the window `window_s` long from `from_s`, or the trace's last
/// `window_s` when it is shorter), `walk_progress.png` and, with two slope trials or more,
/// `walk_slopes.png` into `dir`.
pub fn write_walk_figures(
    dir: &Path,
    gait: &GaitTrace,
    gait_label: &str,
    from_s: f64,
    window_s: f64,
    progress: &[(Progress, TrialEnd)],
    slopes: &[SlopePoint],
) -> Result<Vec<PathBuf>> {
    crate::report::ensure_font()?;
    let mut written = Vec::new();
    if !gait.t.is_empty() {
        let p = dir.join("walk_gait.png");
        gait_figure(&p, gait, gait_label, from_s, window_s).map_err(|e| anyhow!("{}: {e}", p.display()))?;
        written.push(p);
    }
    if !progress.is_empty() {
        let p = dir.join("walk_progress.png");
        progress_figure(&p, progress).map_err(|e| anyhow!("{}: {e}", p.display()))?;
        written.push(p);
    }
    if slopes.len() >= 2 {
        let p = dir.join("walk_slopes.png");
        slopes_figure(&p, slopes).map_err(|e| anyhow!("{}: {e}", p.display()))?;
        written.push(p);
    }
    Ok(written)
}

type DrawResult = std::result::Result<(), Box<dyn std::error::Error>>;

fn gait_figure(path: &Path, g: &GaitTrace, label: &str, from_s: f64, window_s: f64) -> DrawResult {
    let end = *g.t.last().unwrap_or(&0.0);
    let start = g.t.first().copied().unwrap_or(0.0);
    let t0 = if end - from_s >= window_s { from_s } else { (end - window_s).max(start) };
    let t1 = t0 + window_s;
    let idx: Vec<usize> = (0..g.t.len()).filter(|&i| g.t[i] >= t0 && g.t[i] <= t1).collect();
    let root = BitMapBackend::new(path, (1000, 1150)).into_drawing_area();
    root.fill(&WHITE)?;
    let root = root.titled(&format!("{label}: {t0:.1}–{t1:.1} s (right leg blue, left orange; thin: the CPG's target)"), ("sans-serif", 20))?;
    let (joints, rest) = root.split_vertically(720);
    let (yaw_area, contacts) = rest.split_vertically(230);
    let panels = joints.split_evenly((3, 1));
    for (j, area) in panels.iter().enumerate() {
        let series = |leg: usize, what: &Vec<[f64; 6]>| -> Vec<(f64, f64)> {
            idx.iter().filter(|&&i| what[i][3 * leg + j].is_finite()).map(|&i| (g.t[i], what[i][3 * leg + j].to_degrees())).collect()
        };
        let all: Vec<f64> = (0..2).flat_map(|leg| series(leg, &g.angles).into_iter().chain(series(leg, &g.targets)).map(|p| p.1)).collect();
        let (lo, hi) = all.iter().fold((f64::MAX, f64::MIN), |(a, b), &y| (a.min(y), b.max(y)));
        let (lo, hi) = if lo < hi { (lo - 3.0, hi + 3.0) } else { (-10.0, 10.0) };
        let mut chart =
            ChartBuilder::on(area).margin(8).x_label_area_size(25).y_label_area_size(55).caption(JOINT_NAMES[j], ("sans-serif", 16)).build_cartesian_2d(t0..t1, lo..hi)?;
        chart.configure_mesh().light_line_style(RGBColor(238, 238, 238)).y_desc("deg").draw()?;
        for (leg, c) in [(0usize, RIGHT), (1, LEFT)] {
            chart.draw_series(LineSeries::new(series(leg, &g.targets), c.mix(0.55).stroke_width(1)))?;
            chart.draw_series(LineSeries::new(series(leg, &g.angles), c.stroke_width(2)))?;
        }
    }
    // Headings: the pelvis' (black) and each foot's; a stance foot that turns pivots.
    {
        let series = |k: usize| -> Vec<(f64, f64)> { idx.iter().filter(|&&i| g.headings[i][k].is_finite()).map(|&i| (g.t[i], g.headings[i][k].to_degrees())).collect() };
        let all: Vec<f64> = (0..3).flat_map(|k| series(k).into_iter().map(|p| p.1)).collect();
        let (lo, hi) = all.iter().fold((f64::MAX, f64::MIN), |(a, b), &y| (a.min(y), b.max(y)));
        let (lo, hi) = if lo < hi { (lo - 3.0, hi + 3.0) } else { (-10.0, 10.0) };
        let mut chart = ChartBuilder::on(&yaw_area)
            .margin(8)
            .x_label_area_size(25)
            .y_label_area_size(55)
            .caption("heading (yaw) of the pelvis (black) and the feet", ("sans-serif", 16))
            .build_cartesian_2d(t0..t1, lo..hi)?;
        chart.configure_mesh().light_line_style(RGBColor(238, 238, 238)).y_desc("deg").draw()?;
        for (k, c, w) in [(1usize, RIGHT, 1), (2, LEFT, 1), (0, BLACK, 2)] {
            chart.draw_series(LineSeries::new(series(k), c.stroke_width(w)))?;
        }
    }
    // The gait diagram: a bar for each tick a heel or toe is on the ground.
    let lanes = ["right heel", "right toe", "left heel", "left toe"];
    let mut chart = ChartBuilder::on(&contacts)
        .margin(8)
        .x_label_area_size(30)
        .y_label_area_size(80)
        .caption("contacts (touch sensors)", ("sans-serif", 16))
        .build_cartesian_2d(t0..t1, -0.5f64..3.5f64)?;
    chart
        .configure_mesh()
        .x_desc("time (s)")
        .y_labels(5)
        .y_label_formatter(&|y: &f64| if (y - y.round()).abs() < 1e-6 && (0.0..=3.0).contains(y) { lanes[(3.0 - y.round()) as usize].to_string() } else { String::new() })
        .disable_y_mesh()
        .light_line_style(RGBColor(238, 238, 238))
        .draw()?;
    let dt = if g.t.len() > 1 { g.t[1] - g.t[0] } else { 0.01 };
    for (lane, c) in [(0usize, RIGHT), (1, RIGHT), (2, LEFT), (3, LEFT)] {
        // Lane k centred on y = 3 − k (the axis labels sit on whole numbers).
        let y = 3.0 - lane as f64;
        chart.draw_series(idx.iter().filter(|&&i| g.contacts[i][lane]).map(|&i| Rectangle::new([(g.t[i], y - 0.35), (g.t[i] + dt, y + 0.35)], c.filled())))?;
    }
    root.present()?;
    Ok(())
}

fn progress_figure(path: &Path, trials: &[(Progress, TrialEnd)]) -> DrawResult {
    let t1 = trials.iter().filter_map(|(p, _)| p.t.last().copied()).fold(1.0, f64::max);
    let x1 = trials.iter().flat_map(|(p, _)| p.x.iter().copied()).fold(1.0, f64::max);
    let x0 = trials.iter().flat_map(|(p, _)| p.x.iter().copied()).fold(0.0, f64::min);
    let root = BitMapBackend::new(path, (1000, 650)).into_drawing_area();
    root.fill(&WHITE)?;
    let mut chart = ChartBuilder::on(&root)
        .caption("Distance along the walk, every trial (× a fall; orange ×: off the ground's edge)", ("sans-serif", 20))
        .margin(15)
        .x_label_area_size(40)
        .y_label_area_size(55)
        .build_cartesian_2d(0.0..t1 * 1.02, (x0 - 1.0)..(x1 * 1.05))?;
    chart.configure_mesh().light_line_style(RGBColor(238, 238, 238)).x_desc("time (s)").y_desc("distance (m)").draw()?;
    // Colour by kind of trial: the flat walk black, without feedback red, the other flat starts
    // grey, slopes blue, pushes green.
    let kind = |l: &str| -> (RGBColor, u32, &'static str) {
        if l == "flat, feedback" {
            (BLACK, 3, "flat, feedback")
        } else if l.contains("no feedback") {
            (RGBColor(214, 39, 40), 3, "flat, no touch feedback")
        } else if l.starts_with("slope") {
            (RGBColor(31, 119, 180), 2, "slopes")
        } else if l.starts_with("push") {
            (RGBColor(44, 160, 44), 2, "pushes")
        } else {
            (RGBColor(150, 150, 150), 1, "other start speeds")
        }
    };
    let mut labelled = Vec::new();
    // The flat walks last, on top of the others.
    let mut order: Vec<&(Progress, TrialEnd)> = trials.iter().collect();
    order.sort_by_key(|(_, e)| kind(e.label).1);
    for (p, end) in order {
        let (c, w, group) = kind(end.label);
        let s = chart.draw_series(LineSeries::new(p.t.iter().copied().zip(p.x.iter().copied()), c.stroke_width(w)))?;
        if !labelled.contains(&group) {
            labelled.push(group);
            s.label(group).legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(w)));
        }
        if end.fell {
            let mark = if end.off_edge { RGBColor(255, 127, 14) } else { c };
            chart.draw_series(std::iter::once(Cross::new((end.time_s, end.distance_m), 6, mark.stroke_width(2))))?;
        }
    }
    chart.configure_series_labels().position(SeriesLabelPosition::UpperLeft).border_style(BLACK).background_style(WHITE.mix(0.9)).draw()?;
    root.present()?;
    Ok(())
}

/// Two panels over the slope (degrees, uphill positive): the distance walked and the time
/// upright. The sweep's trials are dots, the report's own slopes squares; a fall is red (orange
/// off the ground's edge) and a cross.
fn slopes_figure(path: &Path, pts: &[SlopePoint]) -> DrawResult {
    let (lo, hi) = pts.iter().fold((f64::MAX, f64::MIN), |(a, b), p| (a.min(p.slope_deg), b.max(p.slope_deg)));
    let pad = ((hi - lo) * 0.03).max(0.1);
    let d1 = pts.iter().map(|p| p.distance_m).fold(1.0, f64::max);
    let t1 = pts.iter().map(|p| p.time_s).fold(1.0, f64::max);
    let root = BitMapBackend::new(path, (1000, 800)).into_drawing_area();
    root.fill(&WHITE)?;
    let n_swept = pts.iter().filter(|p| p.swept).count();
    let falls = pts.iter().filter(|p| p.fell).count();
    let root = root.titled(
        &format!("Slope trials: {} of {} stay up (dots: the sweep's {n_swept}; squares: the report's slopes; red ×: a fall, orange: off the edge)", pts.len() - falls, pts.len()),
        ("sans-serif", 18),
    )?;
    let (top, bottom) = root.split_vertically(390);
    let fell_colour = |p: &SlopePoint| if p.off_edge { RGBColor(255, 127, 14) } else { RGBColor(214, 39, 40) };
    for (area, y1, desc, value) in [(&top, d1 * 1.08, "distance walked (m)", 0usize), (&bottom, t1 * 1.08, "time upright (s)", 1)] {
        let mut chart = ChartBuilder::on(area).margin(12).x_label_area_size(35).y_label_area_size(55).build_cartesian_2d((lo - pad)..(hi + pad), 0.0..y1)?;
        chart.configure_mesh().light_line_style(RGBColor(238, 238, 238)).x_desc("slope (°, uphill positive)").y_desc(desc).draw()?;
        let y = |p: &SlopePoint| if value == 0 { p.distance_m } else { p.time_s };
        chart.draw_series(pts.iter().filter(|p| p.swept && !p.fell).map(|p| Circle::new((p.slope_deg, y(p)), 3, RIGHT.filled())))?;
        chart.draw_series(pts.iter().filter(|p| !p.swept).map(|p| {
            Rectangle::new(
                [(p.slope_deg - pad * 0.4, y(p) - y1 * 0.012), (p.slope_deg + pad * 0.4, y(p) + y1 * 0.012)],
                if p.fell { fell_colour(p).stroke_width(2) } else { BLACK.stroke_width(2) },
            )
        }))?;
        chart.draw_series(pts.iter().filter(|p| p.fell).map(|p| Cross::new((p.slope_deg, y(p)), 6, fell_colour(p).stroke_width(2))))?;
    }
    root.present()?;
    Ok(())
}

/// Which curve of a [`HumanPanel`] a walk's mean cycle is: a leg's (each normalised to its own
/// heel strikes) or the pelvis'.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Curve {
    Right,
    Left,
    Pelvis,
}

/// One panel of `walk_human.png`: a signal's mean gait cycle in the walk against the gait
/// data's mean ± 1 SD, in degrees at 0, 2, …, 98 % of the cycle.
#[derive(Debug, Clone)]
pub struct HumanPanel {
    pub title: String,
    pub data_mean: Vec<f64>,
    pub data_sd: Vec<f64>,
    pub walk: Vec<(Curve, Vec<f64>)>,
    /// What the CPG commanded over the same strides, drawn thin (none for the pelvis).
    pub targets: Vec<(Curve, Vec<f64>)>,
}

/// Writes `walk_human.png` into `dir`: the panels in a 2 × 2 grid over the gait cycle (heel
/// strike to heel strike), the data's band grey, its mean black, the walk's curves coloured (the CPG's targets thin).
pub fn write_human_figure(dir: &Path, caption: &str, panels: &[HumanPanel]) -> Result<PathBuf> {
    crate::report::ensure_font()?;
    let p = dir.join("walk_human.png");
    human_figure(&p, caption, panels).map_err(|e| anyhow!("{}: {e}", p.display()))?;
    Ok(p)
}

fn human_figure(path: &Path, caption: &str, panels: &[HumanPanel]) -> DrawResult {
    let root = BitMapBackend::new(path, (1000, 800)).into_drawing_area();
    root.fill(&WHITE)?;
    let root = root.titled(caption, ("sans-serif", 16))?;
    // Each cycle closed at 100 % with its 0 % sample (the cycle repeats).
    let closed = |v: &[f64]| -> Vec<(f64, f64)> {
        let step = 100.0 / v.len().max(1) as f64;
        v.iter().enumerate().map(|(n, y)| (n as f64 * step, *y)).chain(v.first().map(|y| (100.0, *y))).collect()
    };
    for (panel, area) in panels.iter().zip(root.split_evenly((2, 2)).iter()) {
        let hi_band: Vec<f64> = panel.data_mean.iter().zip(&panel.data_sd).map(|(m, s)| m + s).collect();
        let lo_band: Vec<f64> = panel.data_mean.iter().zip(&panel.data_sd).map(|(m, s)| m - s).collect();
        let all: Vec<f64> = hi_band.iter().chain(&lo_band).chain(panel.walk.iter().chain(&panel.targets).flat_map(|(_, v)| v.iter())).copied().filter(|y| y.is_finite()).collect();
        let (lo, hi) = all.iter().fold((f64::MAX, f64::MIN), |(a, b), &y| (a.min(y), b.max(y)));
        let (lo, hi) = if lo < hi { (lo - 3.0, hi + 3.0) } else { (-10.0, 10.0) };
        let mut chart =
            ChartBuilder::on(area).margin(10).x_label_area_size(30).y_label_area_size(50).caption(&panel.title, ("sans-serif", 16)).build_cartesian_2d(0.0..100.0, lo..hi)?;
        chart.configure_mesh().light_line_style(RGBColor(238, 238, 238)).x_desc("% of the gait cycle").y_desc("deg").draw()?;
        let mut band = closed(&hi_band);
        band.extend(closed(&lo_band).into_iter().rev());
        chart.draw_series(std::iter::once(Polygon::new(band, RGBColor(160, 160, 160).mix(0.35).filled())))?;
        chart.draw_series(LineSeries::new(closed(&panel.data_mean), BLACK.stroke_width(2)))?;
        let colour = |curve: &Curve| match curve {
            Curve::Right => RIGHT,
            Curve::Left => LEFT,
            Curve::Pelvis => RGBColor(44, 160, 44),
        };
        for (curve, v) in &panel.targets {
            chart.draw_series(LineSeries::new(closed(v), colour(curve).mix(0.6).stroke_width(1)))?;
        }
        for (curve, v) in &panel.walk {
            chart.draw_series(LineSeries::new(closed(v), colour(curve).stroke_width(3)))?;
        }
    }
    root.present()?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use biomim_protocol::physics::FootSense;

    fn state(tick: u64, x: f64, heel: bool) -> WalkerState {
        let foot = FootSense { heel, toe: !heel, heel_force: 0.0, toe_force: 0.0 };
        WalkerState {
            run_id: "t".into(),
            tick,
            time_s: tick as f64 * 0.01,
            angles: (0..9).map(|k| 0.1 * k as f64 + (tick as f64 * 0.1).sin()).collect(),
            velocities: vec![0.0; 9],
            torques: vec![0.0; 9],
            feet: [foot, FootSense { heel: !heel, ..foot }],
            pelvis_pos: [x, 0.9, 0.0],
            pelvis_rot: [0.0, 0.0, 0.0, 1.0],
            pelvis_vel: [1.0, 0.0, 0.0],
            trunk_tilt: 0.0,
            ankles: [[0.0; 3]; 2],
            pelvis_height_m: 0.9,
            weight_n: 686.0,
            bodies: ["foot_r", "foot_l"]
                .iter()
                .map(|n| biomim_protocol::physics::Body {
                    name: n.to_string(),
                    pos: [0.0; 3],
                    rot: [0.0, (0.1 * x as f32).sin(), 0.0, (0.1 * x as f32).cos()],
                    half_size: [0.1; 3],
                })
                .collect(),
            applied_targets: Vec::new(),
            abduction: Vec::new(),
            rotation: Vec::new(),
        }
    }

    #[test]
    fn traces_keep_every_tick_and_every_tenth_distance_and_the_figures_are_drawn() {
        let (mut g, mut p) = (GaitTrace::default(), Progress::default());
        for k in 0..600u64 {
            let s = state(k, 5.0 + 0.013 * k as f64, (k / 50) % 2 == 0);
            let t = JointTargets { run_id: "t".into(), tick: k, targets: s.angles.iter().map(|a| a + 0.05).collect(), neurons: vec![], abduction: vec![], rotation: vec![] };
            g.push(&s, (k % 7 != 0).then_some(&t));
            p.push(&s);
        }
        assert_eq!(g.t.len(), 600);
        // A foot turned by 2·0.1·x about +Y (the test's rotation) has that heading; the pelvis none.
        let x = 5.0 + 0.013 * 599.0;
        assert!((g.headings[599][1] - 2.0 * (0.1 * x as f32) as f64).abs() < 1e-5 && g.headings[599][0] == 0.0, "{:?}", g.headings[599]);
        assert!(g.targets[0][0].is_nan() && (g.targets[1][0] - g.angles[1][0] - 0.05).abs() < 1e-12, "a held tick has no target");
        assert_eq!(p.t.len(), 60);
        assert_eq!(p.x[0], 0.0, "distance from the start");
        assert!((p.x[59] - 0.013 * 590.0).abs() < 1e-9);
        let dir = std::env::temp_dir().join(format!("biomim-walk-figures-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let ends = [
            (p.clone(), TrialEnd { label: "flat, feedback", fell: false, off_edge: false, time_s: 6.0, distance_m: 7.7 }),
            (p, TrialEnd { label: "slope +3° from 2 m on, feedback", fell: true, off_edge: true, time_s: 5.99, distance_m: 7.7 }),
        ];
        let files = write_walk_figures(&dir, &g, "flat, feedback", 1.0, 4.0, &ends, &[]).unwrap();
        assert_eq!(files.len(), 2, "no slope figure without slope trials");
        let slopes: Vec<SlopePoint> = (0..10)
            .map(|k| SlopePoint {
                slope_deg: -4.5 + k as f64,
                distance_m: 60.0 - k as f64,
                time_s: if k == 3 { 8.0 } else { 60.0 },
                fell: k == 3,
                off_edge: false,
                swept: k % 2 == 0,
            })
            .collect();
        let files = write_walk_figures(&dir, &g, "flat, feedback", 1.0, 4.0, &ends, &slopes).unwrap();
        assert_eq!(files.iter().map(|f| f.file_name().unwrap().to_str().unwrap()).collect::<Vec<_>>(), ["walk_gait.png", "walk_progress.png", "walk_slopes.png"]);
        for f in files {
            let bytes = std::fs::read(&f).unwrap();
            assert!(bytes.len() > 10_000 && bytes.starts_with(b"\x89PNG"), "{}: {} bytes", f.display(), bytes.len());
        }
        let cycle = |a: f64, ph: f64| -> Vec<f64> { (0..50).map(|n| a * (std::f64::consts::TAU * (n as f64 / 50.0 + ph)).sin()).collect() };
        let panels = [
            HumanPanel {
                title: "hip flexion".into(),
                data_mean: cycle(20.0, 0.0),
                data_sd: vec![4.0; 50],
                walk: vec![(Curve::Right, cycle(15.0, 0.05)), (Curve::Left, cycle(14.0, 0.04))],
                targets: vec![(Curve::Right, cycle(17.0, 0.03))],
            },
            HumanPanel { title: "pelvis rotation".into(), data_mean: cycle(4.4, 0.25), data_sd: vec![3.8; 50], walk: vec![(Curve::Pelvis, cycle(6.0, 0.2))], targets: vec![] },
        ];
        let f = write_human_figure(&dir, "flat, feedback against the gait data", &panels).unwrap();
        let bytes = std::fs::read(&f).unwrap();
        assert!(f.ends_with("walk_human.png") && bytes.len() > 10_000 && bytes.starts_with(b"\x89PNG"), "{}: {} bytes", f.display(), bytes.len());
        std::fs::remove_dir_all(&dir).ok();
    }
}
