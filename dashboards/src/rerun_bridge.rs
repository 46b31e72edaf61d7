//! The Zenoh → Rerun bridge for the GA.
//!
//! Entities: `ga/error/<label>/{best,mean}` (scalars on the `generation` timeline, counted across
//! steps), `ga/fit/<joint>` (the best network's output against the target ± SD over one gait
//! cycle, x in % of the cycle, y in degrees), `ga/log` (a text line per finished step).
//! The recording id is the run id, so several processes logging one run merge in one viewer.

use anyhow::{anyhow, Result};
use biomim_protocol::ga::{GenerationReport, RunSummary, StepSummary};
use biomim_protocol::keys;
use biomim_runtime::{decode_counted, ServiceCtx, Shutdown, ZResultExt};
use rerun::sink::LogSink;
use std::path::PathBuf;

/// Where the live stream goes, besides the run folder's `run.rrd`.
#[derive(Debug, Clone, PartialEq)]
pub enum RerunTarget {
    /// Start a viewer (`rerun` on PATH) and stream to it.
    Spawn,
    /// Stream to a running viewer, e.g. `rerun+http://127.0.0.1:9876/proxy`.
    Connect(String),
    /// Also save to this file.
    Save(PathBuf),
}

impl RerunTarget {
    /// Parses the `--rerun` flag's values: `spawn`, `connect [URL]`, `save FILE`.
    pub fn parse(words: &[String]) -> Result<Self> {
        match words {
            [m] if m == "spawn" => Ok(RerunTarget::Spawn),
            [m] if m == "connect" => Ok(RerunTarget::Connect(DEFAULT_URL.into())),
            [m, url] if m == "connect" => Ok(RerunTarget::Connect(url.clone())),
            [m, f] if m == "save" => Ok(RerunTarget::Save(PathBuf::from(f))),
            _ => Err(anyhow!("--rerun {}: expected `spawn`, `connect [URL]` or `save FILE`", words.join(" "))),
        }
    }
}

pub const DEFAULT_URL: &str = "rerun+http://127.0.0.1:9876/proxy";
pub const APP_ID: &str = "biomim";

/// Colours (RGBA) of the curves.
const TARGET: u32 = 0x3a7bd5ff;
const BAND: u32 = 0x9bbbe8ff;
const OUTPUT: u32 = 0xe4572eff;

pub struct GaDashboard {
    rec: rerun::RecordingStream,
    generations_seen: i64,
}

impl GaDashboard {
    /// A recording for `run_id` into `rrd` (if given) and every target.
    pub fn new(run_id: &str, rrd: Option<PathBuf>, targets: &[RerunTarget]) -> Result<Self> {
        let mut sinks: Vec<Box<dyn LogSink>> = Vec::new();
        let mut files: Vec<PathBuf> = rrd.into_iter().collect();
        for t in targets {
            match t {
                RerunTarget::Spawn => {
                    rerun::spawn(&rerun::SpawnOptions::default()).map_err(|e| anyhow!("cannot spawn the rerun viewer (pip install rerun-sdk==0.36.3): {e}"))?;
                    sinks.push(Box::new(grpc_sink(DEFAULT_URL)?));
                }
                RerunTarget::Connect(url) => sinks.push(Box::new(grpc_sink(url)?)),
                RerunTarget::Save(p) => files.push(p.clone()),
            }
        }
        for f in files {
            if let Some(dir) = f.parent().filter(|d| !d.as_os_str().is_empty()) {
                std::fs::create_dir_all(dir).map_err(|e| anyhow!("create {}: {e}", dir.display()))?;
            }
            let sink = rerun::sink::FileSink::new(&f).map_err(|e| anyhow!("rerun file {}: {e}", f.display()))?;
            sinks.push(Box::new(sink));
        }
        let rec = rerun::RecordingStreamBuilder::new(APP_ID).recording_id(run_id).set_sinks(sinks).map_err(|e| anyhow!("rerun recording: {e}"))?;
        Ok(Self { rec, generations_seen: 0 })
    }

    pub fn on_generation(&mut self, r: &GenerationReport) -> Result<()> {
        let rec = &self.rec;
        let t = r.step_index as i64 * r.generations as i64 + r.generation as i64;
        self.generations_seen += 1;
        rec.set_time_sequence("generation", t);
        rec.set_duration_secs("wall", r.elapsed_s);
        let l = &r.label;
        rec.log(format!("ga/error/{l}/best"), &rerun::Scalars::new([r.stats.min]))?;
        rec.log(format!("ga/error/{l}/mean"), &rerun::Scalars::new([r.stats.mean.min(1e3)]))?;
        for f in &r.best_fit {
            let n = f.target_deg.len().max(1) as f32;
            let x = |i: usize| 100.0 * i as f32 / n;
            let curve = |v: &[f64]| -> Vec<[f32; 2]> { v.iter().enumerate().map(|(i, &y)| [x(i), y as f32]).collect() };
            let hi: Vec<f64> = f.target_deg.iter().zip(&f.sd_deg).map(|(m, s)| m + s).collect();
            let lo: Vec<f64> = f.target_deg.iter().zip(&f.sd_deg).map(|(m, s)| m - s).collect();
            rec.log(
                format!("ga/fit/{}", f.joint),
                &rerun::LineStrips2D::new([curve(&f.target_deg), curve(&hi), curve(&lo), curve(&f.output_deg)]).with_colors([TARGET, BAND, BAND, OUTPUT]).with_labels([
                    "target",
                    "+1 SD",
                    "−1 SD",
                    &format!("CPG ({l}) rms {:.1}°", f.rms_deg),
                ]),
            )?;
        }
        Ok(())
    }

    pub fn on_step(&mut self, s: &StepSummary) -> Result<()> {
        let worst = s.best_fit.iter().map(|f| f.rms_deg / f.mean_sd_deg).fold(0.0, f64::max);
        self.rec.log(
            "ga/log",
            &rerun::TextLog::new(format!("step {} ({}) done: error {:.4}, worst joint at {:.2} SD, {:.1} s", s.label, s.step.roman(), s.best_error, worst, s.elapsed_s)),
        )?;
        if let Some(line) = s.pick.as_ref().and_then(|p| p.summary()) {
            self.rec.log("ga/log", &rerun::TextLog::new(format!("step {} final pick: {line}", s.label)))?;
        }
        Ok(())
    }

    pub fn on_run(&mut self, r: &RunSummary) -> Result<()> {
        self.rec.log("ga/log", &rerun::TextLog::new(format!("run {} done: final error {:.4}, {} evaluations in {:.1} s", r.run_id, r.final_error, r.evaluations, r.elapsed_s)))?;
        Ok(())
    }

    /// The recording stream (shared with the walker recorder).
    pub fn stream(&self) -> rerun::RecordingStream {
        self.rec.clone()
    }

    pub fn generations_seen(&self) -> i64 {
        self.generations_seen
    }

    /// Flushes and closes the stream, so the file gets the footer `rerun rrd verify` wants.
    pub fn finish(self) -> Result<()> {
        self.rec.flush_blocking().map_err(|e| anyhow!("rerun flush: {e}"))?;
        drop(self.rec);
        Ok(())
    }
}

fn grpc_sink(url: &str) -> Result<rerun::sink::GrpcSink> {
    let uri: rerun::external::re_uri::RedapUri = url.parse().map_err(|e| anyhow!("rerun URL `{url}`: {e}"))?;
    match uri {
        rerun::external::re_uri::RedapUri::Proxy(p) => Ok(rerun::sink::GrpcSink::new(p)),
        _ => Err(anyhow!("rerun URL `{url}` is not a proxy endpoint (…/proxy)")),
    }
}

/// Runs the dashboard service: subscribes to every coordinator's GA topics (of `run_id` only, if
/// given) and logs them. Returns when shutdown is triggered, or when the run summary of `run_id`
/// arrives and `stop_when_done` is set.
pub async fn run_ga_dashboard(
    ctx: &ServiceCtx,
    mut dash: GaDashboard,
    run_id: Option<String>,
    stop_when_done: bool,
    shutdown: Shutdown,
    ready: Option<tokio::sync::oneshot::Sender<()>>,
) -> Result<GaDashboard> {
    // One subscriber for every GA topic keeps the coordinator's order (a run's summary is
    // never handled before its last generation).
    let sub = ctx.session.declare_subscriber(keys::GA_TOPICS_ALL).await.zctx("subscribe GA topics")?;
    // Walker telemetry may drop: a ring channel keeps the latest and never slows the simulator.
    let walker = ctx
        .session
        .declare_subscriber(biomim_protocol::physics::WALKER_STATE_ALL)
        .with(biomim_runtime::zenoh::handlers::RingChannel::new(256))
        .await
        .zctx("subscribe walker states")?;
    let mut walkers: std::collections::BTreeMap<String, crate::walker::WalkRecorder> = Default::default();
    // Sonar-world telemetry (issue 4): the robot, its six sonar rays and its path.
    let sonar = ctx
        .session
        .declare_subscriber(biomim_protocol::som::SONAR_READING_ALL)
        .with(biomim_runtime::zenoh::handlers::RingChannel::new(256))
        .await
        .zctx("subscribe sonar readings")?;
    let applied =
        ctx.session.declare_subscriber(biomim_protocol::som::APPLIED_ALL).with(biomim_runtime::zenoh::handlers::RingChannel::new(256)).await.zctx("subscribe applied headings")?;
    let mut nav = crate::navigation::NavigationView::default();
    // What the layout shows; sent again when it grows.
    let mut layout = crate::layout::Contents::default();
    let relayout = |rec: &rerun::RecordingStream, l: &crate::layout::Contents| {
        if let Err(e) = crate::layout::send(rec, l) {
            tracing::warn!("rerun: {e}");
        }
    };
    // Subscribed: only now is the dashboard "up" (its liveliness token and log line), so a
    // publisher that waits for it loses nothing.
    ctx.announce().await?;
    if let Some(r) = ready {
        let _ = r.send(());
    }
    let c = &ctx.counters;
    c.set_run_id(run_id.clone());
    c.set_work("waiting for GA progress");
    let ours = |r: &str| run_id.as_deref().is_none_or(|x| x == r);
    let coord = keys::service::GA_COORDINATOR;
    let mut walker_states = 0u64;
    loop {
        let m = tokio::select! {
            m = sub.recv_async() => match m { Ok(m) => m, Err(_) => break },
            w = walker.recv_async() => {
                let Ok(w) = w else { break };
                let key = w.key_expr().as_str().to_string();
                if let Some(st) = decode_counted::<biomim_protocol::physics::WalkerState>(c, &key, &w.payload().to_bytes()) {
                    if ours(&st.run_id) {
                        c.handled();
                        walker_states += 1;
                        if !walkers.contains_key(&st.run_id) {
                            match crate::walker::WalkRecorder::with_stream(dash.stream(), &st.run_id, 1) {
                                Ok(r) => {
                                    layout.walkers.push(r.prefix().to_string());
                                    relayout(&dash.stream(), &layout);
                                    walkers.insert(st.run_id.clone(), r);
                                }
                                Err(e) => tracing::warn!("rerun: {e}"),
                            }
                        }
                        if let Some(r) = walkers.get(&st.run_id) {
                            if let Err(e) = r.log(&st, None) { tracing::warn!("rerun: {e}"); }
                        }
                    }
                }
                continue;
            }
            r = sonar.recv_async() => {
                let Ok(r) = r else { break };
                let key = r.key_expr().as_str().to_string();
                let instance = biomim_protocol::som::parse_sonar_reading(&key).map(|(i, _)| i.to_string()).unwrap_or_default();
                if let Some(rd) = decode_counted::<biomim_protocol::som::SonarReading>(c, &key, &r.payload().to_bytes()) {
                    if ours(&rd.run_id) {
                        c.handled();
                        let new_run = nav.needs_map(&rd.run_id);
                        if let Err(e) = nav.feed_reading(&dash.stream(), &ctx.session, &instance, &rd).await { tracing::warn!("rerun: {e}"); }
                        if new_run {
                            layout.navigation.push(rd.run_id.clone());
                            relayout(&dash.stream(), &layout);
                        }
                    }
                }
                continue;
            }
            a = applied.recv_async() => {
                let Ok(a) = a else { break };
                let key = a.key_expr().as_str().to_string();
                if let Some(a) = decode_counted::<biomim_protocol::som::AppliedHeading>(c, &key, &a.payload().to_bytes()) {
                    if ours(&a.run_id) {
                        c.handled();
                        if let Err(e) = nav.feed_applied(&dash.stream(), &ctx.session, &a).await { tracing::warn!("rerun: {e}"); }
                    }
                }
                continue;
            }
            _ = shutdown.wait() => break,
        };
        let key = m.key_expr().as_str().to_string();
        let bytes = m.payload().to_bytes();
        let logged = if keys::parse_run_key(&key, coord, "progress").is_some() {
            decode_counted::<GenerationReport>(c, &key, &bytes).filter(|r| ours(&r.run_id)).map(|r| {
                c.set_work(format!("step {} generation {}", r.label, r.generation));
                let before = layout.fit_joints.len();
                for f in &r.best_fit {
                    if !layout.fit_joints.contains(&f.joint) {
                        layout.fit_joints.push(f.joint.clone());
                    }
                }
                if layout.fit_joints.len() != before {
                    relayout(&dash.stream(), &layout);
                }
                (dash.on_generation(&r), false)
            })
        } else if keys::parse_run_key(&key, coord, "step").is_some() {
            decode_counted::<StepSummary>(c, &key, &bytes).filter(|r| ours(&r.run_id)).map(|r| (dash.on_step(&r), false))
        } else if keys::parse_run_key(&key, coord, "done").is_some() {
            decode_counted::<RunSummary>(c, &key, &bytes).filter(|r| ours(&r.run_id)).map(|r| (dash.on_run(&r), true))
        } else {
            None
        };
        if let Some((res, is_done)) = logged {
            c.handled();
            if let Err(e) = res {
                tracing::warn!("rerun: {e}");
            }
            if is_done && stop_when_done {
                break;
            }
        }
    }
    if walker_states > 0 {
        tracing::info!("dashboard: {walker_states} walker states from the bus, {} walker(s)", walkers.len());
    }
    Ok(dash)
}
