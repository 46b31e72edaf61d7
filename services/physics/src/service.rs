//! The physics simulator and CPG controller services, in lockstep over Zenoh (issue 3).
//!
//! Each control tick the simulator puts the walker's state to the controller
//! ([`controller_tick`]) and applies the targets the controller puts back for that tick
//! ([`controller_targets`]). Two express puts, not a query and its reply: on this VM a query
//! round trip took about twice a pub/sub one (`services/runtime/examples/pingpong.rs`), and the
//! round trip is most of a lockstep tick. Targets that do not come within the deadline (or are
//! malformed, or for another tick, or a [`TickRejected`]) leave the last targets held; the miss
//! or rejection is counted in the simulator's status, never skipped silently. Targets for an
//! earlier tick, arriving after that tick's deadline, are dropped and counted as late. When the
//! controller's liveliness token goes, the simulator says so (status, log), holds the last
//! targets and walks the trial out without further ticks, so the run ends with a clear outcome
//! instead of hanging.
//!
//! Both sides run the same code as the in-process loop ([`crate::walk::run_trial`]): the same
//! [`PhysicsSession`] and [`WalkController`]. The state and targets pass as binary lockstep
//! frames ([`biomim_protocol::lockstep`]), which carry every f64's bits, so the trajectory is
//! the in-process one bit for bit. With [`LockstepCodec::Json`] they pass as JSON, which
//! serde_json does not always read back to the same bits (a last-digit difference now and
//! then): that trajectory equals the in-process loop's only when that loop passes through JSON
//! too ([`in_process_trajectory`] with the same codec).

use crate::walk::{PhysicsSession, TrialConfig, TrialMetrics, WalkController, WalkError};
use anyhow::{anyhow, Result};
use biomim_cpg::controller::Feedback;
use biomim_protocol::ga::{EvalSettings, Structure};
use biomim_protocol::physics::{controller_targets, controller_tick, controller_ticks, walker_state, JointTargets, TickRejected, CPG_CONTROLLER};
use biomim_protocol::lockstep::{self, LockstepCodec};
use biomim_protocol::{decode, encode, keys, ENCODING_JSON};
use biomim_runtime::zenoh::sample::SampleKind;
use biomim_runtime::{ServiceCtx, Shutdown, ZResultExt};
use serde::Serialize;
use biomim_runtime::zenoh::Wait;
use std::time::Duration;

/// What the controller needs: the network and its tuning.
#[derive(Debug, Clone)]
pub struct ControllerSetup {
    pub params: Vec<f64>,
    pub structure: Structure,
    pub settings: EvalSettings,
    pub feedback: Feedback,
    pub warm_up_s: f64,
    pub ramp_s: f64,
}

/// Runs the CPG controller service until shutdown. A new run id (or tick 0) starts a fresh
/// network; ticks of a run must arrive in order.
/// `crash_after_ticks` is fault injection for tests: abort (like `kill -9`) on tick N + 1.
///
/// Ticks are answered in zenoh's receive callback ([`ServiceCtx::listen_with`]): a CPG tick
/// takes microseconds, and handing each state to a task cost a thread wake-up per round trip.
pub async fn run_controller(ctx: ServiceCtx, setup: ControllerSetup, shutdown: Shutdown, crash_after_ticks: Option<u64>) -> Result<()> {
    let key = controller_ticks(&ctx.instance);
    ctx.counters.set_work("waiting for the simulator");
    let state = std::sync::Mutex::new(ControllerState { setup, current: None, crash_after_ticks, instance: ctx.instance.clone(), answers: None });
    let c = ctx.counters.clone();
    let session = ctx.session.clone();
    let instance = ctx.instance.clone();
    let _sub = ctx
        .listen_with(&key, move |sample| {
            let key = sample.key_expr().as_str().to_string();
            // The run is the key's last chunk (the subscription's `*`).
            let run_id = key.rsplit('/').next().unwrap_or_default().to_string();
            let Ok(mut st) = state.lock() else {
                c.reject(&key, "controller state poisoned");
                return;
            };
            let bytes = sample.payload().to_bytes();
            let (answer, codec) = match st.answer(&c, &run_id, &bytes) {
                Ok(payload) => payload,
                Err((tick, why)) => {
                    c.reject(&key, &why);
                    (encode(&TickRejected { run_id: run_id.clone(), tick, why: format!("{key}: {why}") }), LockstepCodec::Json)
                }
            };
            let put = |p: &biomim_runtime::zenoh::pubsub::Publisher<'static>| {
                let mut put = p.put(answer);
                if codec == LockstepCodec::Json {
                    put = put.encoding(ENCODING_JSON);
                }
                put.wait().map_err(|e| e.to_string())
            };
            if let Err(e) = st.publisher(&session, &instance, &run_id).and_then(put) {
                tracing::warn!("answer to {key}: {e}");
            }
        })
        .await?;
    shutdown.wait().await;
    Ok(())
}

/// The controller service's state between ticks: the network of the run in progress.
struct ControllerState {
    setup: ControllerSetup,
    current: Option<(String, u64, WalkController)>,
    crash_after_ticks: Option<u64>,
    instance: String,
    /// The publisher of the run answered last (declared once per run, not per tick).
    answers: Option<(String, biomim_runtime::zenoh::pubsub::Publisher<'static>)>,
}

impl ControllerState {
    /// The publisher of run `run_id`'s answers.
    fn publisher(&mut self, session: &biomim_runtime::zenoh::Session, instance: &str, run_id: &str) -> Result<&biomim_runtime::zenoh::pubsub::Publisher<'static>, String> {
        if self.answers.as_ref().is_none_or(|(r, _)| r != run_id) {
            let key = controller_targets(instance, run_id);
            let p = biomim_runtime::lockstep_publisher(session, &key, lockstep::ENCODING_LOCKSTEP).wait().map_err(|e| format!("declare publisher {key}: {e}"))?;
            self.answers = Some((run_id.to_string(), p));
        }
        Ok(&self.answers.as_ref().expect("just set").1)
    }

    /// The targets for one state of run `run_id` (encoded), or why there are none (with the
    /// tick, when the state could be read).
    /// The answer is in the tick's codec: a simulator that ticks in JSON gets JSON back.
    fn answer(&mut self, c: &biomim_runtime::Counters, run_id: &str, bytes: &[u8]) -> Result<(Vec<u8>, LockstepCodec), (Option<u64>, String)> {
        let (state, codec) = lockstep::decode_state_any(bytes).map_err(|e| (None, e.to_string()))?;
        let tick = Some(state.tick);
        if state.run_id != run_id {
            return Err((tick, format!("a state of run {} on the tick key of run {run_id}", state.run_id)));
        }
        if self.crash_after_ticks.is_some_and(|n| state.tick > n) {
            eprintln!("cpg-controller {}: crashing at tick {} as asked (--crash-after-ticks)", self.instance, state.tick);
            std::process::abort();
        }
        let fresh = match &self.current {
            Some((run, last, _)) => *run != state.run_id || state.tick == 0 || state.tick != last + 1,
            None => true,
        };
        if fresh && state.tick != 0 {
            return Err((tick, format!("tick {} of run {} arrived without its predecessors", state.tick, state.run_id)));
        }
        if fresh {
            let s = &self.setup;
            let ctl = WalkController::new(&s.params, &s.structure, &s.settings, s.feedback, s.warm_up_s, s.ramp_s).map_err(|e| (tick, e.to_string()))?;
            self.current = Some((state.run_id.clone(), 0, ctl));
            c.set_run_id(Some(state.run_id.clone()));
        }
        let Some((_, last, ctl)) = self.current.as_mut() else { return Err((tick, "no network".into())) };
        let t = ctl.on_state(&state).map_err(|e| (tick, e.to_string()))?;
        *last = state.tick;
        c.handled();
        if state.tick % 100 == 0 {
            c.set_work(format!("run {} tick {}", state.run_id, state.tick));
        }
        Ok((lockstep::encode_targets_as(codec, &t), codec))
    }
}

#[derive(Debug, Clone)]
pub struct PhysicsOptions {
    pub run_id: String,
    /// Instance of the CPG controller to tick.
    pub controller: String,
    /// Per-tick deadline for the controller's reply.
    pub deadline: Duration,
    /// How long to wait for the controller to come up.
    pub controller_wait: Duration,
    /// How long to poll for each reply before sleeping on it ([`DEFAULT_SPIN_US`]).
    pub spin: Duration,
    /// How the ticks are encoded (the answers are read in either codec).
    pub codec: LockstepCodec,
}

/// Reply polling of the simulator, µs: a reply that comes within this is picked up without a
/// thread wake-up (the round trip is a few hundred µs; `biomim bench walk --spin-us`).
pub const DEFAULT_SPIN_US: u64 = 300;

/// How a lockstep walk ended.
#[derive(Debug, Clone, Serialize)]
pub struct LockstepOutcome {
    pub metrics: TrialMetrics,
    pub ticks: u64,
    pub deadline_misses: u64,
    pub rejected_replies: u64,
    /// Targets for an earlier tick that came after its deadline (dropped: that tick was already
    /// counted as a miss).
    pub late_replies: u64,
    /// Tick at which the controller's liveliness token went, if it did.
    pub controller_lost_at: Option<u64>,
    /// Pelvis position and joint angles after every tick (for comparing runs bit for bit).
    pub trajectory: Vec<[f64; 14]>,
    /// Round trips to the controller (state put to its targets decoded), µs: median and 90th
    /// percentile over the ticks that got a reply.
    pub round_trip_us: [f64; 2],
    /// The simulator's own work per tick (everything but waiting for the reply), µs, median.
    pub local_us: f64,
}

/// Runs one trial as the physics simulator service.
pub async fn run_physics(ctx: &ServiceCtx, trial: &TrialConfig, opts: &PhysicsOptions, shutdown: Shutdown) -> Result<LockstepOutcome> {
    let s = &ctx.session;
    let c = &ctx.counters;
    c.set_run_id(Some(opts.run_id.clone()));
    let alive_key = keys::alive(CPG_CONTROLLER, &opts.controller);
    let alive = s.liveliness().declare_subscriber(&alive_key).history(true).await.zctx("liveliness subscriber")?;
    // Wait for the controller (its token's history sample), so no tick is sent into the void.
    c.set_work(format!("waiting for controller {}", opts.controller));
    match tokio::time::timeout(opts.controller_wait, alive.recv_async()).await {
        Ok(Ok(sm)) if sm.kind() == SampleKind::Put => {}
        _ => return Err(anyhow!("no CPG controller `{}` alive within {:.0} s ({alive_key})", opts.controller, opts.controller_wait.as_secs_f64())),
    }
    let mut sess = PhysicsSession::new(trial, &opts.run_id).map_err(|e: WalkError| anyhow!(e))?;
    let tick_key = controller_tick(&opts.controller, &opts.run_id);
    let targets_key = controller_targets(&opts.controller, &opts.run_id);
    // Subscribed before the first tick goes out: the controller's answer cannot miss us.
    let answers = s.declare_subscriber(&targets_key).await.zctx("targets subscriber")?;
    let encoding = if opts.codec == LockstepCodec::Json { ENCODING_JSON } else { lockstep::ENCODING_LOCKSTEP };
    let ticker = biomim_runtime::lockstep_publisher(s, &tick_key, encoding).await.zctx("tick publisher")?;
    let state_key = walker_state(&ctx.instance, &opts.run_id);
    let publisher = s.declare_publisher(&state_key).encoding(ENCODING_JSON).await.zctx("state publisher")?;
    // The full state (2.4 KB of JSON with the bodies' poses) is encoded only while someone
    // subscribes to it (a dashboard, `zenoh subscribe`): kept current by a matching listener,
    // so a subscriber that comes mid-walk gets the state from then on.
    let watched = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    let w = watched.clone();
    publisher
        .matching_listener()
        .callback(move |m| w.store(m.matching(), std::sync::atomic::Ordering::Relaxed))
        .background()
        .await
        .zctx("state matching listener")?;
    if publisher.matching_status().await.zctx("state matching status")?.matching() {
        watched.store(true, std::sync::atomic::Ordering::Relaxed);
    }
    let (mut misses, mut rejected, mut late) = (0u64, 0u64, 0u64);
    let mut lost_at = None;
    let mut trajectory = Vec::new();
    let (mut round_trips, mut local) = (Vec::new(), Vec::new());
    let ticks = sess.ticks();
    for _ in 0..ticks {
        if shutdown.is_triggered() {
            return Err(anyhow!("interrupted at tick {}", sess.tick));
        }
        // Has the controller gone?
        while let Ok(Some(sm)) = alive.try_recv() {
            if sm.kind() == SampleKind::Delete && lost_at.is_none() {
                lost_at = Some(sess.tick);
                c.reject(&alive_key, &format!("controller lost at tick {}; holding the last targets", sess.tick));
                c.set_work(format!("controller lost at tick {}: walking on with held targets", sess.tick));
                tracing::warn!("CPG controller {} lost at tick {}: holding the last targets", opts.controller, sess.tick);
            }
        }
        let t_tick = std::time::Instant::now();
        let mut msg = sess.message();
        let mut targets: Option<(Vec<f64>, Vec<f64>)> = None;
        let mut t_wait = Duration::ZERO;
        // The controller gets the state without the bodies' poses (drawing only; 1.5 of its
        // 2.4 KB): it is sent first, and the full state goes out as telemetry while the reply is
        // on its way.
        let bodies = std::mem::take(&mut msg.bodies);
        let encoded = lockstep::encode_state_as(opts.codec, &msg);
        let t_sent = std::time::Instant::now();
        let sent = if lost_at.is_none() { Some(ticker.put(encoded).await.map_err(|e| TickError::Bad(format!("put {tick_key}: {e}")))) } else { None };
        msg.bodies = bodies;
        // Telemetry for dashboards: may drop.
        if watched.load(std::sync::atomic::Ordering::Relaxed) {
            let _ = publisher.put(encode(&msg)).await;
        }
        if let Some(sent) = sent {
            let t_wait0 = std::time::Instant::now();
            let answer = match sent {
                Ok(()) => wait_answer(&answers, &msg.run_id, msg.tick, t_sent + opts.deadline, opts.spin, &mut late).await,
                Err(e) => Err(e),
            };
            t_wait = t_wait0.elapsed();
            if answer.is_ok() {
                round_trips.push(t_sent.elapsed().as_secs_f64() * 1e6);
            }
            match answer {
                Ok(t) if t.tick == msg.tick && t.run_id == opts.run_id => targets = Some((t.targets, t.abduction)),
                Ok(t) => {
                    rejected += 1;
                    c.reject(&targets_key, &format!("targets for tick {} (run {}) at tick {}", t.tick, t.run_id, msg.tick));
                }
                Err(TickError::Deadline) => {
                    misses += 1;
                    c.reject(&targets_key, &format!("deadline missed at tick {}: last targets held", msg.tick));
                }
                Err(TickError::Bad(why)) => {
                    rejected += 1;
                    c.reject(&targets_key, &format!("tick {}: {why}; last targets held", msg.tick));
                }
            }
        }
        if targets.is_some() {
            c.handled();
        }
        let fell = sess.step(targets.as_ref().map(|(t, a)| (t.as_slice(), a.as_slice()))).map_err(|e| anyhow!(e))?;
        let st = sess.state();
        trajectory.push(trajectory_row(st));
        local.push((t_tick.elapsed() - t_wait).as_secs_f64() * 1e6);
        if sess.tick % 100 == 0 && lost_at.is_none() {
            c.set_work(format!("tick {}/{ticks}, {:.2} m", sess.tick, st.pelvis_pos[0]));
        }
        if fell {
            break;
        }
    }
    let metrics = sess.metrics();
    c.set_work(format!("done: {:.2} m in {:.1} s, fell {}", metrics.distance_m, metrics.time_s, metrics.fell));
    let round_trip_us = [quantile(&mut round_trips, 0.5), quantile(&mut round_trips, 0.9)];
    let local_us = quantile(&mut local, 0.5);
    Ok(LockstepOutcome { metrics, ticks: sess.tick, deadline_misses: misses, rejected_replies: rejected, late_replies: late, controller_lost_at: lost_at, trajectory, round_trip_us, local_us })
}

/// The q-quantile of `v` (sorted in place), NaN when empty.
fn quantile(v: &mut [f64], q: f64) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    v[((v.len() - 1) as f64 * q).round() as usize]
}

enum TickError {
    Deadline,
    Bad(String),
}

/// The controller's answer to tick `tick` of run `run_id`: the first message on the targets
/// key that is not for an earlier tick of the run (those come late, after their own deadline:
/// dropped and counted in `late`). Anything else ends the wait: targets (the caller checks their
/// tick and run), a [`TickRejected`], or a payload that is neither.
async fn wait_answer(
    answers: &biomim_runtime::zenoh::handlers::FifoChannelHandler<biomim_runtime::zenoh::sample::Sample>,
    run_id: &str,
    tick: u64,
    deadline: std::time::Instant,
    spin: Duration,
    late: &mut u64,
) -> Result<JointTargets, TickError> {
    loop {
        let Some(sample) = biomim_runtime::next_sample_spinning(answers, spin, deadline).await else { return Err(TickError::Deadline) };
        let bytes = sample.payload().to_bytes();
        // A frame, or JSON (a third-party controller may answer so; rejections always are).
        match lockstep::decode_targets_any(&bytes) {
            Ok(t) if t.run_id == run_id && t.tick < tick => *late += 1,
            Ok(t) => return Ok(t),
            Err(biomim_protocol::ProtocolError::Kind { .. }) => match decode::<TickRejected>(&bytes) {
                Ok(r) if r.run_id == run_id && r.tick.is_some_and(|k| k < tick) => *late += 1,
                Ok(r) => return Err(TickError::Bad(format!("controller rejected it: {}", r.why))),
                Err(e) => return Err(TickError::Bad(e.to_string())),
            },
            Err(e) => return Err(TickError::Bad(e.to_string())),
        }
    }
}

/// One tick of a trajectory: pelvis position, the nine joint angles, the two hip ab/adduction
/// angles (0 in sagittal mode).
fn trajectory_row(st: &biomim_sim_biped::BipedState) -> [f64; 14] {
    let mut row = [0.0; 14];
    row[..3].copy_from_slice(&st.pelvis_pos);
    row[3..12].copy_from_slice(&st.angles);
    row[12..].copy_from_slice(&st.abduction);
    row
}

/// Runs one trial in-process, with the trajectory in the same form as [`run_physics`]'s. With
/// a codec, the state and targets pass through it each tick, as over the bus (`None`: handed
/// over as structs, as `biomim walk` does).
pub fn in_process_trajectory(setup: &ControllerSetup, trial: &TrialConfig, run_id: &str, codec: Option<LockstepCodec>) -> Result<(TrialMetrics, Vec<[f64; 14]>), WalkError> {
    let mut phys = PhysicsSession::new(trial, run_id)?;
    let mut ctl = WalkController::new(&setup.params, &setup.structure, &setup.settings, setup.feedback, setup.warm_up_s, setup.ramp_s)?;
    let mut traj = Vec::new();
    let bad = |e: biomim_protocol::ProtocolError| WalkError::Config(e.to_string());
    for _ in 0..phys.ticks() {
        let mut msg = phys.message();
        let t = match codec {
            None => ctl.on_state(&msg)?,
            Some(codec) => {
                msg.bodies.clear();
                let (msg, _) = lockstep::decode_state_any(&lockstep::encode_state_as(codec, &msg)).map_err(bad)?;
                let t = ctl.on_state(&msg)?;
                lockstep::decode_targets_any(&lockstep::encode_targets_as(codec, &t)).map_err(bad)?
            }
        };
        let fell = phys.step(Some((&t.targets, &t.abduction)))?;
        traj.push(trajectory_row(phys.state()));
        if fell {
            break;
        }
    }
    Ok((phys.metrics(), traj))
}
