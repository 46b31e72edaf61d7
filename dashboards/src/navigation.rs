//! The live view of the SOM navigation (issue 4, "Live view"): the map, the robot, its sonar rays
//! and readings, its path and collisions, and the SOR map (heading colours as in Fig. 2, the
//! U-matrix) with the current winner highlighted (Fig. 3), all from the bus.
//!
//! The bridge feeds this from three sources: the sonar world's telemetry (`reading/<run>`,
//! `applied/<run>`), its `map` queryable (asked once per run) and the navigator's `som`
//! queryable (asked once per run, named by the `applied` telemetry). The navigation experiment
//! feeds it the same messages from a pure replay, so `navigation.rrd` shows the same view.
//!
//! Entities, under `navigation/<run>/`:
//! - `map/image` (static): the pixel map, free black and walls light grey (the paper's
//!   convention); `map/{robot,sonar,path,collisions}` on it, in map pixels (x right, y down, so
//!   the map looks like its PNG). Without a map (the world did not answer) the same entities are
//!   in metres with y up.
//! - `ranges/<sonar>` and `command/{tx,ty}`: scalars on the `tick` timeline.
//! - `som/heading` and `som/u_matrix` (static): one point per node at its lattice position
//!   (hexagonal rows shifted), coloured by the node's target direction (hue = heading angle,
//!   `biomim_som::figures::heading_colour`) and by the U-matrix (white = far from the
//!   neighbours); `som/winner`: the winner on both panels, per tick.

use anyhow::Result;
use biomim_protocol::som::{AppliedHeading, SomView, SonarReading, WorldMapView};
use biomim_protocol::{decode, Message};
use biomim_runtime::zenoh::Session;
use biomim_sim_sonar::{SONAR_ANGLES_DEG, SONAR_NAMES};
use std::collections::BTreeMap;
use std::time::Duration;

/// How long to wait for a map or SOM view.
const ASK_TIMEOUT: Duration = Duration::from_secs(3);
/// The path is logged every this many ticks, with at most this many points.
const PATH_EVERY: u64 = 10;
const PATH_POINTS: usize = 1000;
/// Gap between the heading panel and the U-matrix panel, nodes.
const PANEL_GAP: f32 = 3.0;

/// Where positions go in the view.
#[derive(Debug, Clone, Copy)]
enum Frame {
    /// Map pixels, y down: u = x / res, v = height − y / res.
    Pixels { res: f64, height: f64 },
    /// Metres, y up (Rerun's 2D y points down, hence the sign).
    Metres,
}

impl Frame {
    fn at(&self, x: f64, y: f64) -> [f32; 2] {
        match *self {
            Frame::Pixels { res, height } => [(x / res) as f32, (height - y / res) as f32],
            Frame::Metres => [x as f32, -y as f32],
        }
    }
    fn length(&self, d: f64) -> f32 {
        match *self {
            Frame::Pixels { res, .. } => (d / res) as f32,
            Frame::Metres => d as f32,
        }
    }
}

#[derive(Default)]
struct RunView {
    frame: Option<Frame>,
    radius_m: f64,
    path: Vec<[f32; 2]>,
    collisions: Vec<[f32; 2]>,
    /// The SOM view, once asked (`None` inside: the navigator has none).
    som: Option<Option<SomView>>,
}

/// The per-run state of the navigation view.
#[derive(Default)]
pub struct NavigationView {
    runs: BTreeMap<String, RunView>,
}

/// Asks a queryable for one message; `Err` says why not (no answer, error reply, bad payload).
/// (The bridge asks the world for its map and the navigator for its SOM with this.)
pub async fn ask<T: Message>(session: &Session, key: &str) -> std::result::Result<T, String> {
    let replies = session.get(key).timeout(ASK_TIMEOUT).await.map_err(|e| format!("get {key}: {e}"))?;
    biomim_runtime::first_reply::<T>(replies).await.map_err(|e| match e {
        biomim_runtime::ReplyError::None => format!("{key}: no answer within {} s", ASK_TIMEOUT.as_secs()),
        e => format!("{key}: {e}"),
    })
}

impl NavigationView {
    /// Whether run `run_id` still needs its map (asked once: a failed ask is not repeated).
    pub fn needs_map(&self, run_id: &str) -> bool {
        self.runs.get(run_id).is_none_or(|r| r.frame.is_none())
    }

    /// Whether run `run_id` still needs its SOM view (asked once).
    pub fn needs_som(&self, run_id: &str) -> bool {
        self.runs.get(run_id).is_none_or(|r| r.som.is_none())
    }

    /// The run's map, or `None` if the world did not give one (then positions are in metres).
    pub fn set_map(&mut self, rec: &rerun::RecordingStream, run_id: &str, map: Option<&WorldMapView>) -> Result<()> {
        let run = self.runs.entry(run_id.to_string()).or_default();
        run.radius_m = 0.2;
        run.frame = Some(match map {
            Some(m) => {
                log_map(rec, run_id, m)?;
                run.radius_m = m.radius_m;
                Frame::Pixels { res: m.resolution_m, height: m.height as f64 }
            }
            None => Frame::Metres,
        });
        Ok(())
    }

    /// The run's SOR map, or `None` if the navigator has none (the baselines).
    pub fn set_som(&mut self, rec: &rerun::RecordingStream, run_id: &str, som: Option<&SomView>) -> Result<()> {
        if let Some(v) = som {
            log_som(rec, &format!("navigation/{run_id}"), v)?;
        }
        self.runs.entry(run_id.to_string()).or_default().som = Some(som.cloned());
        Ok(())
    }

    /// A reading from the bus, from sonar world `instance`: on a new run, first asks the world
    /// for its map (without one, the run is drawn in metres).
    pub async fn feed_reading(&mut self, rec: &rerun::RecordingStream, session: &Session, instance: &str, r: &SonarReading) -> Result<()> {
        if self.needs_map(&r.run_id) {
            let m = match ask::<WorldMapView>(session, &biomim_protocol::som::world_map(instance)).await {
                Ok(m) => Some(m),
                Err(why) => {
                    tracing::warn!("navigation view of {}: no map ({why}); drawing in metres", r.run_id);
                    None
                }
            };
            self.set_map(rec, &r.run_id, m.as_ref())?;
        }
        self.reading(rec, r)
    }

    /// An applied heading from the bus: on a new run, first asks the navigator for its SOM.
    pub async fn feed_applied(&mut self, rec: &rerun::RecordingStream, session: &Session, a: &AppliedHeading) -> Result<()> {
        if self.needs_som(&a.run_id) {
            let v = match ask::<SomView>(session, &biomim_protocol::som::som_view(&a.navigator)).await {
                Ok(v) => Some(v),
                // The baselines (rule, Braitenberg) have no map: not an error.
                Err(why) => {
                    tracing::info!("navigation view of {}: no SOM ({why})", a.run_id);
                    None
                }
            };
            self.set_som(rec, &a.run_id, v.as_ref())?;
        }
        self.applied(rec, a)
    }

    /// A reading: the robot, its rays, its path and the ranges.
    pub fn reading(&mut self, rec: &rerun::RecordingStream, r: &SonarReading) -> Result<()> {
        let run = self.runs.entry(r.run_id.clone()).or_default();
        log_reading(rec, run, r)
    }

    /// What the world applied: the command, the winner on the SOM panels, collisions.
    pub fn applied(&mut self, rec: &rerun::RecordingStream, a: &AppliedHeading) -> Result<()> {
        let run = self.runs.entry(a.run_id.clone()).or_default();
        let base = format!("navigation/{}", a.run_id);
        rec.set_time_sequence("tick", a.tick as i64);
        rec.log(format!("{base}/command/tx"), &rerun::Scalars::new([a.heading[0]]))?;
        rec.log(format!("{base}/command/ty"), &rerun::Scalars::new([a.heading[1]]))?;
        if let (Some(Some(v)), Some(w)) = (&run.som, a.winner) {
            if let Some(p) = v.positions.get(w as usize) {
                let at = som_point(v, *p);
                let shifted = [at[0] + v.cols as f32 + PANEL_GAP, at[1]];
                rec.log(
                    format!("{base}/som/winner"),
                    &rerun::Points2D::new([at, shifted])
                        .with_radii([0.75f32])
                        .with_colors([0xffffffffu32])
                        .with_labels([format!("winner {w}"), String::new()])
                        .with_draw_order(10.0),
                )?;
            }
        }
        if a.collided {
            // Where the robot was drawn last: the collision happened in that step.
            if let Some(&p) = run.path.last() {
                run.collisions.push(p);
                rec.log(format!("{base}/map/collisions"), &rerun::Points2D::new(run.collisions.clone()).with_colors([0xe61e1effu32]).with_radii([3.0f32]))?;
            }
        }
        Ok(())
    }
}

fn som_point(v: &SomView, p: [f64; 2]) -> [f32; 2] {
    [p[0] as f32, (v.rows as f64 - 1.0 - p[1]) as f32]
}

fn log_map(rec: &rerun::RecordingStream, run_id: &str, m: &WorldMapView) -> Result<()> {
    let (w, h) = (m.width as usize, m.height as usize);
    let walls = m.walls();
    let mut rgb = vec![0u8; w * h * 3];
    for j in 0..h {
        // Image row 0 is the top: map row j = h − 1.
        let row = h - 1 - j;
        for i in 0..w {
            if walls[j * w + i] {
                rgb[(row * w + i) * 3..(row * w + i) * 3 + 3].copy_from_slice(&[190, 190, 170]);
            }
        }
    }
    rec.log_static(format!("navigation/{run_id}/map/image"), &rerun::Image::from_rgb24(rgb, [m.width, m.height]).with_draw_order(-10.0))?;
    Ok(())
}

fn log_som(rec: &rerun::RecordingStream, base: &str, v: &SomView) -> Result<()> {
    let pts: Vec<[f32; 2]> = v.positions.iter().map(|&p| som_point(v, p)).collect();
    let colours: Vec<rerun::Color> = v
        .headings
        .iter()
        .map(|&t| {
            let [r, g, b] = biomim_som::figures::heading_colour(t);
            rerun::Color::from_rgb(r, g, b)
        })
        .collect();
    rec.log_static(format!("{base}/som/heading"), &rerun::Points2D::new(pts.clone()).with_colors(colours).with_radii([0.5f32]))?;
    let (lo, hi) = v.u_matrix.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &u| (a.min(u), b.max(u)));
    let span = (hi - lo).max(1e-12);
    let greys: Vec<rerun::Color> = v
        .u_matrix
        .iter()
        .map(|&u| {
            let g = (((u - lo) / span) * 255.0).round() as u8;
            rerun::Color::from_rgb(g, g, g)
        })
        .collect();
    let shifted: Vec<[f32; 2]> = pts.iter().map(|p| [p[0] + v.cols as f32 + PANEL_GAP, p[1]]).collect();
    rec.log_static(format!("{base}/som/u_matrix"), &rerun::Points2D::new(shifted).with_colors(greys).with_radii([0.5f32]))?;
    Ok(())
}

/// The robot (a disc), its six sonar rays (each as long as its reading, in the paper's order
/// r1..r6), its path, and the ranges as scalars, on the `tick` timeline.
fn log_reading(rec: &rerun::RecordingStream, run: &mut RunView, r: &SonarReading) -> Result<()> {
    let base = format!("navigation/{}", r.run_id);
    rec.set_time_sequence("tick", r.tick as i64);
    for (name, d) in SONAR_NAMES.iter().zip(&r.ranges_m) {
        rec.log(format!("{base}/ranges/{name}"), &rerun::Scalars::new([*d]))?;
    }
    let (Some(p), Some(frame)) = (r.pose, run.frame) else { return Ok(()) };
    let c = frame.at(p.x_m, p.y_m);
    run.path.push(c);
    rec.log(format!("{base}/map/robot"), &rerun::Points2D::new([c]).with_radii([frame.length(run.radius_m)]).with_colors([0xffffffffu32]))?;
    let rays: Vec<Vec<[f32; 2]>> = SONAR_ANGLES_DEG
        .iter()
        .zip(&r.ranges_m)
        .map(|(a, d)| {
            let t = p.theta + a.to_radians();
            vec![c, frame.at(p.x_m + d * t.cos(), p.y_m + d * t.sin())]
        })
        .collect();
    rec.log(format!("{base}/map/sonar"), &rerun::LineStrips2D::new(rays).with_labels(SONAR_NAMES))?;
    // The path so far, every PATH_EVERY ticks and thinned to at most PATH_POINTS points, so a
    // 10,000-step run logs megabytes, not the gigabytes of the whole path every tick.
    if r.tick % PATH_EVERY == 0 {
        let step = run.path.len().div_ceil(PATH_POINTS).max(1);
        let mut thin: Vec<[f32; 2]> = run.path.iter().step_by(step).copied().collect();
        thin.push(c);
        rec.log(format!("{base}/map/path"), &rerun::LineStrips2D::new([thin]).with_colors([0x3a7bd5ffu32]))?;
    }
    Ok(())
}

/// Sends the layout for navigation runs and `figures` (the experiment's `navigation.rrd`).
pub fn send_blueprint(rec: &rerun::RecordingStream, run_ids: &[String], figures: &[String]) -> Result<()> {
    crate::layout::send(rec, &crate::layout::Contents { navigation: run_ids.to_vec(), figures: figures.to_vec(), ..Default::default() })
}

/// Records navigation runs from the bus into `rec` until every run of `last_tick` has had the
/// applied heading of its last tick (or nothing arrives for `idle`): what the experiment's
/// replay over the bus uses. The subscriptions are deep FIFOs, so nothing is dropped. `ready`
/// fires once subscribed.
pub async fn record_runs(
    session: Session,
    rec: rerun::RecordingStream,
    last_tick: BTreeMap<String, u64>,
    ready: tokio::sync::oneshot::Sender<()>,
    finished: tokio::sync::watch::Sender<std::collections::BTreeSet<String>>,
    idle: Duration,
) -> Result<usize> {
    use biomim_protocol::som::{parse_sonar_reading, APPLIED_ALL, SONAR_READING_ALL};
    let fifo = || biomim_runtime::zenoh::handlers::FifoChannel::new(1 << 20);
    let readings = session.declare_subscriber(SONAR_READING_ALL).with(fifo()).await.map_err(|e| anyhow::anyhow!("subscribe {SONAR_READING_ALL}: {e}"))?;
    let applied = session.declare_subscriber(APPLIED_ALL).with(fifo()).await.map_err(|e| anyhow::anyhow!("subscribe {APPLIED_ALL}: {e}"))?;
    let _ = ready.send(());
    let mut view = NavigationView::default();
    // A run is drawn when both its last reading and its last applied heading are in: they come
    // on two subscribers, and either may be taken first (stopping at the applied one alone lost
    // the last reading now and then: 15,999 of 16,000 in a CI run). `ends` counts, per run,
    // those of its two last messages that are in.
    const LAST_MESSAGES: u8 = 2;
    let mut ends: BTreeMap<String, u8> = last_tick.keys().map(|k| (k.clone(), 0)).collect();
    let end_of = |run: &str, ends: &mut BTreeMap<String, u8>| {
        if let Some(n) = ends.get_mut(run) {
            *n += 1;
            if *n == LAST_MESSAGES {
                finished.send_modify(|f| {
                    f.insert(run.to_string());
                });
            }
        }
    };
    let mut logged = 0;
    while ends.values().any(|&n| n < LAST_MESSAGES) {
        tokio::select! {
            r = readings.recv_async() => {
                let Ok(r) = r else { break };
                let key = r.key_expr().as_str().to_string();
                let instance = parse_sonar_reading(&key).map(|(i, _)| i.to_string()).unwrap_or_default();
                match decode::<SonarReading>(&r.payload().to_bytes()) {
                    Ok(rd) if ends.contains_key(&rd.run_id) => {
                        view.feed_reading(&rec, &session, &instance, &rd).await?;
                        logged += 1;
                        if last_tick.get(&rd.run_id) == Some(&rd.tick) {
                            end_of(&rd.run_id, &mut ends);
                        }
                    }
                    Ok(_) => {}
                    Err(e) => tracing::warn!("{key}: {e}"),
                }
            }
            a = applied.recv_async() => {
                let Ok(a) = a else { break };
                let key = a.key_expr().as_str().to_string();
                match decode::<AppliedHeading>(&a.payload().to_bytes()) {
                    Ok(a) if ends.contains_key(&a.run_id) => {
                        view.feed_applied(&rec, &session, &a).await?;
                        logged += 1;
                        if last_tick.get(&a.run_id) == Some(&a.tick) {
                            end_of(&a.run_id, &mut ends);
                        }
                    }
                    Ok(_) => {}
                    Err(e) => tracing::warn!("{key}: {e}"),
                }
            }
            _ = tokio::time::sleep(idle) => {
                let missing: Vec<&String> = ends.iter().filter(|(_, &n)| n < LAST_MESSAGES).map(|(k, _)| k).collect();
                tracing::warn!("navigation recording: nothing for {:.0} s; runs not finished: {missing:?}", idle.as_secs_f64());
                break;
            }
        }
    }
    Ok(logged)
}

#[cfg(test)]
mod tests {
    use super::*;
    use biomim_protocol::som::PoseMsg;

    #[test]
    fn positions_in_map_pixels_have_y_down() {
        let f = Frame::Pixels { res: 0.05, height: 100.0 };
        // 1 m right and 1 m up from the lower-left corner: pixel column 20, row 80 from the top.
        assert_eq!(f.at(1.0, 1.0), [20.0, 80.0]);
        assert_eq!(f.length(0.2), 4.0);
        assert_eq!(Frame::Metres.at(1.0, 2.0), [1.0, -2.0]);
    }

    #[test]
    fn a_run_logs_into_a_recording_with_and_without_map_and_som() {
        let (rec, storage) = rerun::RecordingStreamBuilder::new("biomim-test").memory().unwrap();
        let mut view = NavigationView::default();
        let walls = vec![true, true, true, true, false, true, true, true, true];
        let map = WorldMapView { name: "m".into(), width: 3, height: 3, resolution_m: 0.5, radius_m: 0.2, walls_rle: WorldMapView::encode_walls(&walls) };
        let som =
            SomView { cols: 2, rows: 1, lattice: "rectangular".into(), positions: vec![[0.0, 0.0], [1.0, 0.0]], headings: vec![[1.0, 0.0], [0.0, 1.0]], u_matrix: vec![0.1, 0.3] };
        assert!(view.needs_map("r") && view.needs_som("r"));
        view.set_map(&rec, "r", Some(&map)).unwrap();
        view.set_som(&rec, "r", Some(&som)).unwrap();
        assert!(!view.needs_map("r") && !view.needs_som("r"));
        for tick in 0..12 {
            let r = SonarReading { run_id: "r".into(), tick, ranges_m: vec![0.3; 6], target: None, pose: Some(PoseMsg { x_m: 0.75, y_m: 0.75, theta: 0.0 }) };
            view.reading(&rec, &r).unwrap();
            let a = AppliedHeading {
                run_id: "r".into(),
                tick,
                navigator: "n".into(),
                heading: [1.0, 0.0],
                winner: Some(1),
                outcome: "ok".into(),
                collided: tick == 3,
                collisions: u64::from(tick >= 3),
            };
            view.applied(&rec, &a).unwrap();
        }
        assert_eq!(view.runs["r"].path.len(), 12);
        assert_eq!(view.runs["r"].collisions.len(), 1);
        // A run without map or SOM (a baseline navigator, an old world) is drawn in metres.
        view.set_map(&rec, "b", None).unwrap();
        view.set_som(&rec, "b", None).unwrap();
        let r = SonarReading { run_id: "b".into(), tick: 0, ranges_m: vec![1.0; 6], target: None, pose: Some(PoseMsg { x_m: 1.0, y_m: 2.0, theta: 0.0 }) };
        view.reading(&rec, &r).unwrap();
        assert_eq!(view.runs["b"].path, vec![[1.0, -2.0]]);
        rec.flush_blocking().unwrap();
        assert!(!storage.take().is_empty());
        // The layout is sent with the runs and the figures.
        send_blueprint(&rec, &["r".to_string()], &["navigation/figures/fig2".to_string()]).unwrap();
    }
}
