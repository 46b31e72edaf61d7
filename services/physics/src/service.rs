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
//! The simulator can keep several walkers in flight against one controller
//! ([`run_physics_many`]: a sweep's starts, the walking experiment's trials), each on its own
//! run's keys and with its own network in the controller, stepping one while the others' ticks
//! are on the bus; each walks as it would alone.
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
use biomim_protocol::lockstep::{self, LockstepCodec};
use biomim_protocol::physics::{controller_targets, controller_tick, controller_ticks, walker_state, JointTargets, TickRejected, WalkerState, CPG_CONTROLLER};
use biomim_protocol::{decode, encode, keys, ENCODING_JSON};
use biomim_runtime::zenoh::sample::SampleKind;
use biomim_runtime::zenoh::Wait;
use biomim_runtime::{ServiceCtx, Shutdown, ZResultExt};
use serde::Serialize;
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
    let state = std::sync::Mutex::new(ControllerState { setup, runs: Default::default(), answered: 0, crash_after_ticks, instance: ctx.instance.clone() });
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
            let result = match st.answer(&c, &session, &run_id, &bytes) {
                Ok((answer, codec, p)) => {
                    let mut put = p.put(answer);
                    if codec == LockstepCodec::Json {
                        put = put.encoding(ENCODING_JSON);
                    }
                    put.wait().map_err(|e| e.to_string())
                }
                Err((tick, why)) => {
                    c.reject(&key, &why);
                    // A rejection goes out as JSON on the run's targets key, from a publisher of
                    // its own (a run that never got a network has none).
                    let msg = encode(&TickRejected { run_id: run_id.clone(), tick, why: format!("{key}: {why}") });
                    session.put(controller_targets(&instance, &run_id), msg).encoding(ENCODING_JSON).wait().map_err(|e| e.to_string())
                }
            };
            if let Err(e) = result {
                tracing::warn!("answer to {key}: {e}");
            }
        })
        .await?;
    shutdown.wait().await;
    Ok(())
}

/// Most runs whose networks the controller keeps at once: walkers in flight, from one simulator
/// ([`MAX_IN_FLIGHT`]) or several. Beyond it the run ticked longest ago is dropped (a tick of it
/// would then be rejected as arriving without its predecessors).
pub const MAX_CONTROLLER_RUNS: usize = 4 * MAX_IN_FLIGHT;

/// One run's network in the controller, with its answers' publisher.
struct ControllerRun {
    last_tick: u64,
    ctl: WalkController,
    /// Declared once per run, not per tick.
    answers: biomim_runtime::zenoh::pubsub::Publisher<'static>,
    /// When it was last ticked (a count of the ticks answered), for dropping the oldest.
    used: u64,
}

/// The controller service's state between ticks: the networks of the runs in progress, one per
/// run, so that walkers in flight together ([`run_physics_many`]) each walk as they would alone.
struct ControllerState {
    setup: ControllerSetup,
    runs: std::collections::HashMap<String, ControllerRun>,
    answered: u64,
    crash_after_ticks: Option<u64>,
    instance: String,
}

impl ControllerState {
    /// The targets for one state of run `run_id` (encoded), with the publisher to put them on,
    /// or why there are none (with the tick, when the state could be read).
    /// The answer is in the tick's codec: a simulator that ticks in JSON gets JSON back.
    fn answer(
        &mut self,
        c: &biomim_runtime::Counters,
        session: &biomim_runtime::zenoh::Session,
        run_id: &str,
        bytes: &[u8],
    ) -> Result<(Vec<u8>, LockstepCodec, &biomim_runtime::zenoh::pubsub::Publisher<'static>), (Option<u64>, String)> {
        let (state, codec) = lockstep::decode_state_any(bytes).map_err(|e| (None, e.to_string()))?;
        let tick = Some(state.tick);
        if state.run_id != run_id {
            return Err((tick, format!("a state of run {} on the tick key of run {run_id}", state.run_id)));
        }
        if self.crash_after_ticks.is_some_and(|n| state.tick > n) {
            eprintln!("cpg-controller {}: crashing at tick {} as asked (--crash-after-ticks)", self.instance, state.tick);
            std::process::abort();
        }
        let follows = self.runs.get(run_id).is_some_and(|r| state.tick == r.last_tick + 1);
        if !follows && state.tick != 0 {
            return Err((tick, format!("tick {} of run {} arrived without its predecessors", state.tick, state.run_id)));
        }
        if !follows {
            // Tick 0: a fresh network (a run id used again starts over).
            let s = &self.setup;
            let ctl = WalkController::new(&s.params, &s.structure, &s.settings, s.feedback, s.warm_up_s, s.ramp_s).map_err(|e| (tick, e.to_string()))?;
            let answers = match self.runs.remove(run_id) {
                Some(r) => r.answers,
                None => {
                    let key = controller_targets(&self.instance, run_id);
                    biomim_runtime::lockstep_publisher(session, &key, lockstep::ENCODING_LOCKSTEP).wait().map_err(|e| (tick, format!("declare publisher {key}: {e}")))?
                }
            };
            if self.runs.len() >= MAX_CONTROLLER_RUNS {
                if let Some(oldest) = self.runs.iter().min_by_key(|(_, r)| r.used).map(|(k, _)| k.clone()) {
                    self.runs.remove(&oldest);
                }
            }
            self.runs.insert(run_id.to_string(), ControllerRun { last_tick: 0, ctl, answers, used: self.answered });
            c.set_run_id(Some(state.run_id.clone()));
        }
        self.answered += 1;
        let answered = self.answered;
        let r = self.runs.get_mut(run_id).ok_or((tick, "no network".to_string()))?;
        let t = r.ctl.on_state(&state).map_err(|e| (tick, e.to_string()))?;
        r.last_tick = state.tick;
        r.used = answered;
        c.handled();
        if state.tick % 100 == 0 {
            c.set_work(format!("run {} tick {}", state.run_id, state.tick));
        }
        Ok((lockstep::encode_targets_as(codec, &t), codec, &r.answers))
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
    pub trajectory: Vec<Vec<f64>>,
    /// Round trips to the controller (state put to its targets decoded), µs: median and 90th
    /// percentile over the ticks that got a reply.
    pub round_trip_us: [f64; 2],
    /// The simulator's own work per tick (everything but waiting for the reply), µs, median.
    pub local_us: f64,
}

/// One trial for [`run_physics_many`]: its run id (the lockstep keys' last chunk) and its
/// configuration.
#[derive(Debug, Clone)]
pub struct LockstepTrial {
    pub run_id: String,
    pub trial: TrialConfig,
}

/// Walkers in flight by default (`biomim service physics --in-flight`, `biomim run`'s walking
/// experiment): `biomim bench walk --in-flight` measured 2, 4 and 8 at 0.63, 0.65–0.77 and 0.76
/// of the in-process rate (README).
pub const DEFAULT_IN_FLIGHT: usize = 4;

/// Most walkers one simulator keeps in flight ([`run_physics_many`]); the controller keeps the
/// networks of [`MAX_CONTROLLER_RUNS`] runs.
pub const MAX_IN_FLIGHT: usize = 64;

/// Checks a count of walkers in flight (`--in-flight` of `biomim walk --over-bus`, `biomim
/// service physics`, `biomim bench walk`, and [`run_physics_many`] itself): 1 to
/// [`MAX_IN_FLIGHT`]; the error names the flag.
pub fn check_in_flight(in_flight: usize) -> Result<()> {
    if in_flight == 0 || in_flight > MAX_IN_FLIGHT {
        return Err(anyhow!("--in-flight {in_flight}: must be 1 to {MAX_IN_FLIGHT}"));
    }
    Ok(())
}

/// Runs one trial as the physics simulator service.
pub async fn run_physics(ctx: &ServiceCtx, trial: &TrialConfig, opts: &PhysicsOptions, shutdown: Shutdown) -> Result<LockstepOutcome> {
    let one = [LockstepTrial { run_id: opts.run_id.clone(), trial: trial.clone() }];
    let mut out = run_physics_many(ctx, &one, opts, 1, None, shutdown).await?;
    out.pop().ok_or_else(|| anyhow!("no outcome"))
}

/// Runs several trials as the physics simulator service, up to `in_flight` walkers at once
/// against the same controller, each in lockstep with it on its own run's keys.
///
/// Why: one walker's loop is latency-bound. Its tick waits out a round trip to the controller
/// (about as long as the physics, `biomim bench walk`), and the simulator idles meanwhile.
/// With walkers in flight it steps one walker while another's state is on its way, in one
/// thread, round robin: each walker still gets the targets for its own tick before it steps,
/// so every trajectory is the one it walks alone, bit for bit (each run has its own network in
/// the controller). The outcomes come in the order of `trials`; a trial starts when one ends.
/// `observe` sees every tick of every walker (its index in `trials`, the state sent, the
/// targets it got, none when it held the last ones), as [`crate::walk::run_trial`]'s `on_tick`
/// does in-process: for recordings.
pub async fn run_physics_many(
    ctx: &ServiceCtx,
    trials: &[LockstepTrial],
    opts: &PhysicsOptions,
    in_flight: usize,
    mut observe: Option<&mut Observer<'_>>,
    shutdown: Shutdown,
) -> Result<Vec<LockstepOutcome>> {
    check_in_flight(in_flight)?;
    let s = &ctx.session;
    let c = &ctx.counters;
    let alive_key = keys::alive(CPG_CONTROLLER, &opts.controller);
    let alive = s.liveliness().declare_subscriber(&alive_key).history(true).await.zctx("liveliness subscriber")?;
    // Wait for the controller (its token's history sample), so no tick is sent into the void.
    c.set_work(format!("waiting for controller {}", opts.controller));
    match tokio::time::timeout(opts.controller_wait, alive.recv_async()).await {
        Ok(Ok(sm)) if sm.kind() == SampleKind::Put => {}
        _ => return Err(anyhow!("no CPG controller `{}` alive within {:.0} s ({alive_key})", opts.controller, opts.controller_wait.as_secs_f64())),
    }
    let mut lost_at: Option<u64> = None;
    // Has the controller gone? Every walker holds its targets from then on (the walker about to
    // send a tick is named).
    let mut check_lost = |w: &mut Walker| {
        while let Ok(Some(sm)) = alive.try_recv() {
            if sm.kind() == SampleKind::Delete && lost_at.is_none() {
                lost_at = Some(w.sess.tick);
                c.reject(&alive_key, &format!("controller lost at tick {} of run {}; holding the last targets", w.sess.tick, w.run_id));
                c.set_work(format!("controller lost at tick {}: walking on with held targets", w.sess.tick));
                tracing::warn!("CPG controller {} lost at tick {} of run {}: holding the last targets", opts.controller, w.sess.tick, w.run_id);
            }
        }
        if lost_at.is_some() && w.lost_at.is_none() {
            w.lost_at = Some(w.sess.tick);
        }
    };
    let mut outcomes: Vec<Option<LockstepOutcome>> = trials.iter().map(|_| None).collect();
    let mut next = 0usize;
    let mut active: std::collections::VecDeque<Walker> = std::collections::VecDeque::new();
    loop {
        // Start trials while there is room, each with its first tick on its way.
        while active.len() < in_flight && next < trials.len() {
            let mut w = Walker::start(ctx, next, &trials[next], opts).await?;
            next += 1;
            if w.done {
                let i = w.index;
                outcomes[i] = Some(w.outcome(ctx));
                continue;
            }
            check_lost(&mut w);
            w.begin(opts).await;
            active.push_back(w);
        }
        let Some(mut w) = active.pop_front() else { break };
        if shutdown.is_triggered() {
            return Err(anyhow!("run {} interrupted at tick {}", w.run_id, w.sess.tick));
        }
        // The status names the walkers in flight besides this one's progress.
        let flying = active.len() + 1;
        w.end(ctx, opts, &mut observe, flying, trials.len()).await?;
        if w.done {
            let i = w.index;
            outcomes[i] = Some(w.outcome(ctx));
        } else {
            check_lost(&mut w);
            w.begin(opts).await;
            active.push_back(w);
        }
    }
    outcomes.into_iter().enumerate().map(|(i, o)| o.ok_or_else(|| anyhow!("trial {i} ({}) did not run", trials[i].run_id))).collect()
}

/// What sees every tick of [`run_physics_many`]'s walkers: the walker's index, the state sent,
/// the targets it got (none: it held the last ones).
pub type Observer<'a> = dyn FnMut(usize, &WalkerState, Option<&JointTargets>) + Send + 'a;

/// A tick on its way to the controller.
struct Pending {
    /// The full state sent (with the bodies' poses), for the observer.
    state: WalkerState,
    t_sent: std::time::Instant,
    /// None: not sent (the controller is gone).
    sent: Option<Result<(), TickError>>,
    /// The simulator's own work on the tick so far, µs.
    local_us: f64,
}

/// One walker of [`run_physics_many`]: its physics, its keys, its counts.
struct Walker {
    index: usize,
    run_id: String,
    sess: PhysicsSession,
    ticks: u64,
    tick_key: String,
    targets_key: String,
    answers: biomim_runtime::zenoh::pubsub::Subscriber<biomim_runtime::zenoh::handlers::FifoChannelHandler<biomim_runtime::zenoh::sample::Sample>>,
    ticker: biomim_runtime::zenoh::pubsub::Publisher<'static>,
    publisher: biomim_runtime::zenoh::pubsub::Publisher<'static>,
    watched: std::sync::Arc<std::sync::atomic::AtomicBool>,
    pending: Option<Pending>,
    done: bool,
    lost_at: Option<u64>,
    misses: u64,
    rejected: u64,
    late: u64,
    trajectory: Vec<Vec<f64>>,
    round_trips: Vec<f64>,
    local: Vec<f64>,
}

impl Walker {
    async fn start(ctx: &ServiceCtx, index: usize, t: &LockstepTrial, opts: &PhysicsOptions) -> Result<Walker> {
        let s = &ctx.session;
        ctx.counters.set_run_id(Some(t.run_id.clone()));
        let sess = PhysicsSession::new(&t.trial, &t.run_id).map_err(|e: WalkError| anyhow!(e))?;
        let tick_key = controller_tick(&opts.controller, &t.run_id);
        let targets_key = controller_targets(&opts.controller, &t.run_id);
        // Subscribed before the first tick goes out: the controller's answer cannot miss us.
        let answers = s.declare_subscriber(&targets_key).await.zctx("targets subscriber")?;
        let encoding = if opts.codec == LockstepCodec::Json { ENCODING_JSON } else { lockstep::ENCODING_LOCKSTEP };
        let ticker = biomim_runtime::lockstep_publisher(s, &tick_key, encoding).await.zctx("tick publisher")?;
        let state_key = walker_state(&ctx.instance, &t.run_id);
        let publisher = s.declare_publisher(state_key).encoding(ENCODING_JSON).await.zctx("state publisher")?;
        // The full state (2.4 KB of JSON with the bodies' poses) is encoded only while someone
        // subscribes to it (a dashboard, `zenoh subscribe`): kept current by a matching listener,
        // so a subscriber that comes mid-walk gets the state from then on.
        let watched = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
        let w = watched.clone();
        publisher.matching_listener().callback(move |m| w.store(m.matching(), std::sync::atomic::Ordering::Relaxed)).background().await.zctx("state matching listener")?;
        if publisher.matching_status().await.zctx("state matching status")?.matching() {
            watched.store(true, std::sync::atomic::Ordering::Relaxed);
        }
        let ticks = sess.ticks();
        Ok(Walker {
            index,
            run_id: t.run_id.clone(),
            sess,
            ticks,
            tick_key,
            targets_key,
            answers,
            ticker,
            publisher,
            watched,
            pending: None,
            done: ticks == 0,
            lost_at: None,
            misses: 0,
            rejected: 0,
            late: 0,
            trajectory: Vec::new(),
            round_trips: Vec::new(),
            local: Vec::new(),
        })
    }

    /// Sends the state of the walker's next tick to the controller (unless it is gone), then
    /// its full state as telemetry while the reply is on its way.
    async fn begin(&mut self, opts: &PhysicsOptions) {
        let t0 = std::time::Instant::now();
        let mut msg = self.sess.message();
        // The controller gets the state without the bodies' poses (drawing only; 1.5 of its
        // 2.4 KB): it is sent first, and the full state goes out as telemetry while the reply is
        // on its way.
        let bodies = std::mem::take(&mut msg.bodies);
        let encoded = lockstep::encode_state_as(opts.codec, &msg);
        let t_sent = std::time::Instant::now();
        let sent = if self.lost_at.is_none() { Some(self.ticker.put(encoded).await.map_err(|e| TickError::Bad(format!("put {}: {e}", self.tick_key)))) } else { None };
        msg.bodies = bodies;
        // Telemetry for dashboards: may drop.
        if self.watched.load(std::sync::atomic::Ordering::Relaxed) {
            let _ = self.publisher.put(encode(&msg)).await;
        }
        let local_us = t0.elapsed().as_secs_f64() * 1e6;
        self.pending = Some(Pending { state: msg, t_sent, sent, local_us });
    }

    /// Waits for the controller's answer to the pending tick (or its deadline), steps the
    /// walker with it (or with its last targets), and records the tick.
    async fn end(&mut self, ctx: &ServiceCtx, opts: &PhysicsOptions, observe: &mut Option<&mut Observer<'_>>, flying: usize, trials: usize) -> Result<()> {
        let c = &ctx.counters;
        let Some(p) = self.pending.take() else { return Ok(()) };
        let t0 = std::time::Instant::now();
        let mut targets: Option<JointTargets> = None;
        let mut t_wait = Duration::ZERO;
        if let Some(sent) = p.sent {
            let t_wait0 = std::time::Instant::now();
            let answer = match sent {
                Ok(()) => wait_answer(&self.answers, &self.run_id, p.state.tick, p.t_sent + opts.deadline, opts.spin, &mut self.late).await,
                Err(e) => Err(e),
            };
            t_wait = t_wait0.elapsed();
            if answer.is_ok() {
                self.round_trips.push(p.t_sent.elapsed().as_secs_f64() * 1e6);
            }
            match answer {
                Ok(t) if t.tick == p.state.tick && t.run_id == self.run_id => targets = Some(t),
                Ok(t) => {
                    self.rejected += 1;
                    c.reject(&self.targets_key, &format!("targets for tick {} (run {}) at tick {}", t.tick, t.run_id, p.state.tick));
                }
                Err(TickError::Deadline) => {
                    self.misses += 1;
                    c.reject(&self.targets_key, &format!("deadline missed at tick {} of run {}: last targets held", p.state.tick, self.run_id));
                }
                Err(TickError::Bad(why)) => {
                    self.rejected += 1;
                    c.reject(&self.targets_key, &format!("tick {} of run {}: {why}; last targets held", p.state.tick, self.run_id));
                }
            }
        }
        if targets.is_some() {
            c.handled();
        }
        let t_obs = std::time::Instant::now();
        if let Some(f) = observe.as_mut() {
            f(self.index, &p.state, targets.as_ref());
        }
        let t_obs = t_obs.elapsed();
        let fell = self.sess.step(targets.as_ref()).map_err(|e| anyhow!(e))?;
        let st = self.sess.state();
        self.trajectory.push(trajectory_row(st));
        // The observer's time is not the simulator's own work.
        self.local.push(p.local_us + (t0.elapsed() - t_wait - t_obs).as_secs_f64() * 1e6);
        if self.sess.tick % 100 == 0 && self.lost_at.is_none() {
            let batch = if trials > 1 { format!(" (trial {} of {trials}, {flying} in flight)", self.index + 1) } else { String::new() };
            c.set_work(format!("run {} tick {}/{}, {:.2} m{batch}", self.run_id, self.sess.tick, self.ticks, st.pelvis_pos[0]));
        }
        self.done = fell || self.sess.tick >= self.ticks;
        Ok(())
    }

    fn outcome(self, ctx: &ServiceCtx) -> LockstepOutcome {
        let metrics = self.sess.metrics();
        ctx.counters.set_work(format!("run {} done: {:.2} m in {:.1} s, fell {}", self.run_id, metrics.distance_m, metrics.time_s, metrics.fell));
        let (mut rt, mut local) = (self.round_trips, self.local);
        let round_trip_us = [quantile(&mut rt, 0.5), quantile(&mut rt, 0.9)];
        let local_us = quantile(&mut local, 0.5);
        LockstepOutcome {
            metrics,
            ticks: self.sess.tick,
            deadline_misses: self.misses,
            rejected_replies: self.rejected,
            late_replies: self.late,
            controller_lost_at: self.lost_at,
            trajectory: self.trajectory,
            round_trip_us,
            local_us,
        }
    }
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
/// angles (0 in sagittal mode), and for a biped with hip rotation its two angles.
fn trajectory_row(st: &biomim_sim_biped::BipedState) -> Vec<f64> {
    let mut row = Vec::with_capacity(16);
    row.extend_from_slice(&st.pelvis_pos);
    row.extend_from_slice(&st.angles);
    row.extend_from_slice(&st.abduction);
    if let Some(r) = &st.rotation {
        row.extend_from_slice(r);
    }
    row
}

/// Runs one trial in-process, with the trajectory in the same form as [`run_physics`]'s. With
/// a codec, the state and targets pass through it each tick, as over the bus (`None`: handed
/// over as structs, as `biomim walk` does).
pub fn in_process_trajectory(setup: &ControllerSetup, trial: &TrialConfig, run_id: &str, codec: Option<LockstepCodec>) -> Result<(TrialMetrics, Vec<Vec<f64>>), WalkError> {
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
        let fell = phys.step(Some(&t))?;
        traj.push(trajectory_row(phys.state()));
        if fell {
            break;
        }
    }
    Ok((phys.metrics(), traj))
}
