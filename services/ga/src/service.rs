//! The GA services: workers answer `EvalBatch` queries; the coordinator drives a [`StagedFit`],
//! finds workers by liveliness, sends them batches and collects the answers.
//!
//! Fault handling: a batch is in flight on one worker at a time. When that worker's liveliness
//! token goes (process killed, link closed) or the query fails or times out, the batch goes back
//! to the queue and another worker gets it. Answers are recorded per genome index through
//! [`StagedFit::record`], which ignores indices that already have an error: late and duplicate
//! answers change nothing, and since an evaluation is a pure function of the genome, the result
//! is the same whoever computed it.

use crate::engine::{Advance, StagedFit};
use crate::evaluation::{evaluate_batch_while, Scored};
use anyhow::{anyhow, Result};
use biomim_protocol::ga::{EvalBatch, EvalProblem, EvalRefusal, EvalResult, GenerationReport, Refusal, RunSummary, StepSummary};
use biomim_protocol::{decode, encode, keys, ENCODING_JSON};
use biomim_runtime::zenoh::sample::SampleKind;
use biomim_runtime::{put_reliable, ReplyError, ServiceCtx, Shutdown, ZResultExt};
use std::collections::{BTreeMap, BTreeSet, VecDeque};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::{Duration, Instant};
use tokio::sync::mpsc;

/// Fault injection for tests (dora-rs style misbehaving processes).
#[derive(Debug, Clone, Copy, Default)]
pub struct WorkerOptions {
    /// Abort the process (no reply, no cleanup, like `kill -9`) on receiving batch N + 1.
    pub crash_after_batches: Option<u64>,
    /// Stall from batch N + 1 on: take batches and never answer them, alive all the while (a
    /// hung evaluation; only the coordinator's watchdog can tell).
    pub stall_after_batches: Option<u64>,
    /// Sleep this long per genome before evaluating a batch (a slow or loaded host).
    pub delay_per_genome: Option<Duration>,
    /// Answer batch N + 1 and later ones with errors of −1 (a step whose score is broken: the
    /// coordinator rejects such answers, and gives up after [`GENOME_FAILURES_MAX`]).
    pub negative_errors_after_batches: Option<u64>,
}

/// Runs a GA worker until shutdown. Batches are decoded as they arrive (on the runtime) and
/// evaluated one at a time, in arrival order, on one dedicated thread fed by a channel: the next
/// batch is decoded and queued while this one computes, and the thread starts it the moment it
/// is free (a task per batch behind a semaphore and `spawn_blocking` cost ~0.25 ms of idle per
/// batch, measured: 786 gaps, median 0.24 ms, in a 10-generation fit).
pub async fn run_worker(ctx: ServiceCtx, shutdown: Shutdown, opts: WorkerOptions) -> Result<()> {
    let key = keys::ga_worker_eval(&ctx.instance);
    let q = ctx.serve(&key).await?;
    ctx.counters.set_work("idle");
    let mut received: u64 = 0;
    // Time spent evaluating, µs, against the time since the first batch: how busy the bus keeps
    // this worker (logged when it stops).
    let busy_us = Arc::new(std::sync::atomic::AtomicU64::new(0));
    let mut first_batch: Option<Instant> = None;
    let mut stalled = Vec::new();
    let (jobs, job_rx) = std::sync::mpsc::channel::<(Arc<EvalProblem>, EvalBatch, biomim_runtime::zenoh::query::Query, bool)>();
    // The problems this worker was sent, by id (the last few: a step's problem is sent once).
    let mut problems: VecDeque<(String, Arc<EvalProblem>)> = VecDeque::new();
    // Set when the worker stops: the evaluation thread then stops within one genome and answers
    // what it did not finish with an error, which its coordinator re-queues.
    let stopping = Arc::new(std::sync::atomic::AtomicBool::new(false));
    let (counters, instance, reply_key, busy, stop) = (ctx.counters.clone(), ctx.instance.clone(), key.clone(), busy_us.clone(), stopping.clone());
    let evaluator = std::thread::Builder::new()
        .name(format!("ga-eval-{}", ctx.instance))
        .spawn(move || {
            use biomim_runtime::zenoh::Wait;
            while let Ok((problem, batch, query, negative)) = job_rx.recv() {
                counters.set_run_id(Some(batch.run_id.clone()));
                counters.set_work(format!("batch {} ({} genomes, step {} gen {})", batch.batch_id, batch.genomes.len(), problem.step.roman(), batch.generation));
                let t = Instant::now();
                if let Some(d) = opts.delay_per_genome {
                    std::thread::sleep(d * batch.genomes.len() as u32);
                }
                let go = || !stop.load(std::sync::atomic::Ordering::Relaxed);
                let res = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| evaluate_batch_while(&problem, &batch.genomes, go)));
                busy.fetch_add(t.elapsed().as_micros() as u64, std::sync::atomic::Ordering::Relaxed);
                match res {
                    Ok(Ok(None)) => {
                        tracing::info!("ga-worker {instance}: stopping; batch {} not finished, left to its coordinator", batch.batch_id);
                        let _ = query
                            .reply_err(refusal(batch.batch_id, Refusal::Stopping, format!("{reply_key}: the worker is stopping: batch {} not finished", batch.batch_id)))
                            .wait();
                    }
                    Ok(Ok(Some(Scored { mut errors, simulated_s }))) => {
                        if negative {
                            errors.iter_mut().for_each(|e| *e = -1.0);
                        }
                        counters.handled();
                        let reply = EvalResult { run_id: batch.run_id, batch_id: batch.batch_id, worker: instance.clone(), errors, simulated_s };
                        if let Err(e) = query.reply(reply_key.as_str(), encode(&reply)).encoding(ENCODING_JSON).express(true).wait() {
                            tracing::warn!("reply to batch {}: {e}", batch.batch_id);
                        }
                    }
                    Ok(Err(why)) => {
                        counters.reject(&reply_key, &why);
                        let _ = query.reply_err(refusal(batch.batch_id, Refusal::Failed, format!("{reply_key}: {why}"))).wait();
                    }
                    Err(_) => {
                        counters.reject(&reply_key, &format!("evaluation of batch {} panicked", batch.batch_id));
                        let _ = query.reply_err(refusal(batch.batch_id, Refusal::Failed, format!("{reply_key}: evaluation of batch {} panicked", batch.batch_id))).wait();
                    }
                }
                counters.set_work("idle");
            }
        })
        .map_err(|e| anyhow!("start the evaluation thread: {e}"))?;
    loop {
        let query = tokio::select! {
            q = q.recv_async() => match q { Ok(q) => q, Err(_) => break },
            _ = shutdown.wait() => break,
        };
        let bytes = query.payload().map(|p| p.to_bytes().into_owned()).unwrap_or_default();
        let mut batch = match decode::<EvalBatch>(&bytes) {
            Ok(b) => b,
            Err(e) => {
                let why = format!("{key}: {e}");
                ctx.counters.reject(&key, &e.to_string());
                let _ = query.reply_err(refusal(0, Refusal::BadBatch, why)).await;
                continue;
            }
        };
        let problem = match (batch.problem.take(), &batch.problem_id) {
            (Some(p), id) => {
                let p = Arc::new(p);
                if let Some(id) = id {
                    problems.retain(|(k, _)| k != id);
                    problems.push_back((id.clone(), p.clone()));
                    if problems.len() > PROBLEMS_KEPT {
                        problems.pop_front();
                    }
                }
                p
            }
            (None, Some(id)) => match problems.iter().find(|(k, _)| k == id) {
                Some((_, p)) => p.clone(),
                None => {
                    let why = format!("unknown problem `{id}`: send it with the batch");
                    ctx.counters.reject(&key, &why);
                    let _ = query.reply_err(refusal(batch.batch_id, Refusal::UnknownProblem, format!("{key}: {why}"))).await;
                    continue;
                }
            },
            (None, None) => unreachable!("validated: a batch has a problem or a problem_id"),
        };
        received += 1;
        first_batch.get_or_insert_with(Instant::now);
        if opts.crash_after_batches.is_some_and(|n| received > n) {
            eprintln!("ga-worker {}: crashing on batch {} as asked (--crash-after-batches)", ctx.instance, batch.batch_id);
            std::process::abort();
        }
        if opts.stall_after_batches.is_some_and(|n| received > n) {
            // Held, never answered: the querier sees neither a reply nor the end of replies.
            if stalled.is_empty() {
                eprintln!("ga-worker {}: stalling from batch {} on as asked (--stall-after-batches)", ctx.instance, batch.batch_id);
            }
            stalled.push(query);
            continue;
        }
        let negative = opts.negative_errors_after_batches.is_some_and(|n| received > n);
        if negative && received == opts.negative_errors_after_batches.unwrap_or(0) + 1 {
            eprintln!("ga-worker {}: answering errors of -1 from batch {} on as asked (--negative-errors-after-batches)", ctx.instance, batch.batch_id);
        }
        if jobs.send((problem, batch, query, negative)).is_err() {
            return Err(anyhow!("ga-worker {}: the evaluation thread stopped", ctx.instance));
        }
    }
    // The thread stops within one genome and answers what is queued (the coordinator keeps at
    // most `in_flight` batches here) with an error, then stops. Before, it finished them: a
    // `biomim run` late in step (vi) took 52 s to exit on SIGTERM.
    stopping.store(true, std::sync::atomic::Ordering::Relaxed);
    drop(jobs);
    let _ = evaluator.join();
    if let Some(t0) = first_batch {
        let wall = t0.elapsed().as_secs_f64();
        let busy = busy_us.load(std::sync::atomic::Ordering::Relaxed) as f64 * 1e-6;
        tracing::info!("ga-worker {}: {received} batches, evaluating {busy:.2} s of {wall:.2} s since the first ({:.0} %)", ctx.instance, 100.0 * busy / wall.max(1e-9));
    }
    Ok(())
}

/// How the coordinator distributes work.
#[derive(Debug, Clone)]
pub struct CoordinatorOptions {
    pub run_id: String,
    pub run_dir: PathBuf,
    /// Genomes per batch.
    pub batch_size: usize,
    /// A batch not answered this long after its worker could start it (the answer to the batch
    /// ahead of it on that worker, or its sending) goes to another worker; longer for batches
    /// that take longer ([`Watchdog`]).
    pub batch_timeout: Duration,
    /// Batches in flight per worker (2: the next is queued while one computes).
    pub in_flight: usize,
    /// How long to wait for the first worker before giving up.
    pub worker_wait: Duration,
}

/// Messages the coordinator publishes, returned for the caller's report.
#[derive(Debug, Clone)]
pub struct FitOutcome {
    pub steps: Vec<StepSummary>,
    pub summary: RunSummary,
    /// Workers whose answers were recorded, with the count of batches each answered.
    pub workers: BTreeMap<String, u64>,
}

struct InFlight {
    indices: Vec<usize>,
    worker: String,
    sent: Instant,
    /// The step and generation the genome indices belong to.
    step: usize,
    generation: u32,
    /// Trials each genome of the batch walks (1 for a fitting step).
    trials: usize,
    /// Step (vi): the simulated seconds of one trial (`walk.trial_s`), which a trial walks at
    /// most; `None` for a fitting step.
    trial_s: Option<f64>,
}

impl InFlight {
    /// The most work the batch can be, in the watchdog's unit: evaluations for a fitting step
    /// (each costs the same), simulated seconds for a walk (every trial walked to its end).
    fn work_bound(&self) -> f64 {
        let genome_trials = (self.indices.len().max(1) * self.trials.max(1)) as f64;
        genome_trials * self.trial_s.unwrap_or(1.0)
    }

    /// The work its answer says it was: a walk's simulated seconds walked, when the worker says
    /// them (`EvalResult::simulated_s`); else the bound, which a fitting batch always is.
    fn work_done(&self, simulated_s: Option<f64>) -> f64 {
        match (self.trial_s, simulated_s) {
            (Some(_), Some(s)) => s,
            _ => self.work_bound(),
        }
    }

    /// How many times the cost so measured the batch may take: a fitting batch's work is what
    /// it is and its cost is a mean ([`SLACK`]); a walk's bound is already its worst case
    /// ([`WALK_SLACK`]).
    fn slack(&self) -> f64 {
        if self.trial_s.is_some() {
            WALK_SLACK
        } else {
            SLACK
        }
    }
}

/// When a batch out with a worker counts as lost (distribution.batch_timeout_s).
///
/// A worker evaluates its batches one at a time in arrival order, and up to `in_flight` wait
/// there, so a batch's clock starts when its worker could start it: at the answer to the batch
/// ahead of it, or at its sending if none is ahead, or when the batch ahead timed out (else the
/// one queued behind a slow batch timed out with it, half a second later, as in session 30's
/// default run, though it had only been waiting behind it). Timing from the sending instead re-sent
/// batches that were merely queued: in free-mode step (vi) on two workers, where a batch of 25
/// genomes walks up to 3 × 60 s of simulated time, batches timed out at 60 s and were computed
/// twice (4 in session 7's long free generations; in session 8 a resume near the step's end made
/// no progress for 12 minutes, every batch re-sent). And a batch of walkers that all walk the whole trial
/// takes longer than one whose genomes fall at once, so the limit also grows with the cost per
/// unit of work measured on recent answers. A fitting step's unit is an evaluation, and the
/// limit `max(batch_timeout, SLACK × cost × genomes)`. Step (vi)'s unit is a simulated second:
/// its workers say how many their batch walked, and the limit is `max(batch_timeout, WALK_SLACK
/// × cost × genomes × trials × trial_s)`, the worst case, every trial walked to its end. A cost
/// per trial instead (sessions 16–30) was learnt in generation 0, whose genomes mostly fall in
/// a second or two, and the next generation's batches of walkers outlasted it: in session 30's
/// default run two batches of 25 genomes of 7 trials took 85 and 91 s against a limit of 60 s
/// and were re-queued. Per trial (and per second), not per genome, so that step (vi)'s final
/// pick, whose genomes walk 21 trials against the generations' 3, is timed from what the
/// generations measured.
#[derive(Debug, Default)]
struct Watchdog {
    /// Each worker's last answer (any outcome).
    last_answer: BTreeMap<String, Instant>,
    /// Seconds per genome-trial of the last answered batches, from their clock's start.
    costs: VecDeque<f64>,
    /// Workers whose batch timed out and that have not answered since: sent nothing more.
    suspect: BTreeSet<String>,
    /// Each worker's last batch timed out, when it was: the clock of the batch behind it starts
    /// no earlier.
    last_timeout: BTreeMap<String, Instant>,
}

/// The watchdog's costs as `watchdog.json` keeps them ([`Watchdog::memo`]).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
struct WatchdogMemo {
    step_index: usize,
    /// Seconds per unit of work of the last answered batches ([`Watchdog::costs`]).
    costs: Vec<f64>,
    /// Whether the unit is a simulated second (step (vi)); a memo without it is of sessions
    /// 16–30, whose walk costs were per genome-trial, and teaches a walk step nothing.
    #[serde(default)]
    per_simulated_s: bool,
}

/// The watchdog's file in the run folder.
const WATCHDOG_FILE: &str = "watchdog.json";

/// How many times the measured cost a fitting batch may take before it counts as lost.
const SLACK: f64 = 4.0;
/// The same for a walk batch, whose limit is from its worst case already: twice, for the
/// machine's speed (a second job on its cores halves it).
const WALK_SLACK: f64 = 2.0;
/// Answers the cost estimate remembers (its maximum is taken).
const COSTS_KEPT: usize = 16;

impl Watchdog {
    /// When batch `b`'s clock started: its sending, its worker's last answer or the time out of
    /// the batch ahead of it, whichever came last.
    fn clock_start(&self, b: &InFlight) -> Instant {
        [self.last_answer.get(&b.worker), self.last_timeout.get(&b.worker)].into_iter().flatten().fold(b.sent, |s, &t| s.max(t))
    }

    /// The limit of batch `b`: `b.slack()` times the largest recent cost times its work bound.
    fn limit(&self, floor: Duration, b: &InFlight) -> Duration {
        let cost = self.costs.iter().copied().fold(0.0, f64::max);
        floor.max(Duration::from_secs_f64(b.slack() * cost * b.work_bound()))
    }

    /// Worker `w` answered batch `b` (or an earlier one, late) now: `done` is `Some` with the
    /// simulated seconds its trials walked if it answered with errors (`None` inside for a
    /// fitting batch), `None` if it failed.
    fn answered(&mut self, w: &str, b: Option<&InFlight>, done: Option<Option<f64>>) {
        let now = Instant::now();
        if let (Some(b), Some(simulated_s)) = (b, done) {
            let work = b.work_done(simulated_s);
            // A batch that walked no simulated time at all (every trial down at its start) says
            // nothing about the worker's speed per second.
            if work > 0.0 && work.is_finite() {
                self.costs.push_back((now - self.clock_start(b)).as_secs_f64() / work);
                if self.costs.len() > COSTS_KEPT {
                    self.costs.pop_front();
                }
            }
        }
        self.last_answer.insert(w.to_string(), now);
        self.suspect.remove(w);
    }

    /// Batch `b` of worker `b.worker` timed out now: the worker gets no more batches until it
    /// answers, and the batch behind it starts its clock now.
    fn timed_out(&mut self, b: &InFlight) {
        self.suspect.insert(b.worker.clone());
        self.last_timeout.insert(b.worker.clone(), Instant::now());
    }

    /// What the watchdog has learned, for `watchdog.json` beside the checkpoint: the cost of a
    /// trial of the step in progress.
    fn memo(&self, fit: &StagedFit) -> WatchdogMemo {
        WatchdogMemo { step_index: fit.step_index(), costs: self.costs.iter().copied().collect(), per_simulated_s: fit.problem().walk.is_some() }
    }

    /// A watchdog that knows `memo`'s costs if they are of the step `fit` is in:
    /// a resumed coordinator then does not time out the first batches of a step whose batches
    /// take longer than `batch_timeout_s` (measured: resumed into step (vi)'s final pick without
    /// it, its first four batches were re-queued after 60 s, session 16).
    fn resumed(memo: WatchdogMemo, fit: &StagedFit) -> Watchdog {
        let mut w = Watchdog::default();
        if memo.step_index == fit.step_index() && memo.per_simulated_s == fit.problem().walk.is_some() {
            let kept: Vec<f64> = memo.costs.into_iter().filter(|c| c.is_finite() && *c >= 0.0).collect();
            w.costs = kept[kept.len().saturating_sub(COSTS_KEPT)..].iter().copied().collect();
        }
        w
    }

    /// Worker `w` left or joined: nothing it did before counts.
    fn forget(&mut self, w: &str) {
        self.last_answer.remove(w);
        self.last_timeout.remove(w);
        self.suspect.remove(w);
    }

    /// The batches whose time is up: each worker's oldest (the one it is computing).
    fn expired(&self, in_flight: &BTreeMap<u64, InFlight>, busy: &BTreeMap<String, BTreeSet<u64>>, floor: Duration) -> Vec<(u64, Duration)> {
        let now = Instant::now();
        busy.values()
            .filter_map(|ids| ids.first())
            .filter_map(|id| in_flight.get(id).map(|b| (*id, b)))
            .filter_map(|(id, b)| {
                let waited = now - self.clock_start(b);
                (waited > self.limit(floor, b)).then_some((id, waited))
            })
            .collect()
    }
}

/// The zenoh timeout of a batch query: a backstop only, the [`Watchdog`] decides.
const QUERY_BACKSTOP: Duration = Duration::from_secs(24 * 3600);

enum Event {
    Reply { batch_id: u64, worker: String, result: Result<EvalResult, BatchFailure> },
}

/// Why a batch came back without errors, and whether its genomes are to blame.
#[derive(Debug)]
struct BatchFailure {
    why: String,
    /// The worker evaluated the batch and answered an error, or an answer the coordinator
    /// rejects (a negative error, say): the same genomes would fail the same way on any worker.
    /// Not for a worker that is stopping, lost the problem, or did not answer: those are the
    /// bus's or the worker's, and their batches are re-queued without limit.
    genome_fault: bool,
}

/// Evaluations a genome may fail (answered with an error by a worker that was not stopping,
/// or rejected) before the coordinator gives up the run: a fault in a step's score fails on
/// every worker, and re-queuing it would go on for ever (measured: 1,897 re-queues in 17 min
/// of one generation when a score went negative, session 14). 3: a worker that lost its
/// problem fails a batch once, and the next batch carries the problem.
pub const GENOME_FAILURES_MAX: u32 = 3;

/// The batches out with workers, and how the next ones are cut and sent.
struct Dispatcher<'a> {
    session: &'a biomim_runtime::zenoh::Session,
    opts: &'a CoordinatorOptions,
    tx: mpsc::UnboundedSender<Event>,
    /// Batches in flight per worker: up to `opts.in_flight`, so that a worker finds its next
    /// batch queued when it finishes one and the round trip overlaps with computing.
    busy: BTreeMap<String, BTreeSet<u64>>,
    in_flight: BTreeMap<u64, InFlight>,
    /// Batches the watchdog re-queued, kept so that a late answer still counts: its errors are
    /// the same whoever computes them (if its generation is still the one in progress), and its
    /// time is the cost the watchdog must learn. Dropping both once let a resumed run, whose
    /// coordinator had measured no cost yet and whose every batch took longer than
    /// `batch_timeout_s`, re-queue batch after batch for 22 minutes with no generation done
    /// (session 9, seed 2 resumed at generation 15 on a loaded machine).
    timed_out: BTreeMap<u64, InFlight>,
    next_batch: u64,
    /// The problem id each worker was last sent the problem of: later batches of the step leave
    /// the problem out. Forgotten on any error from the worker and when it goes.
    has_problem: BTreeMap<String, String>,
    watchdog: Watchdog,
}

impl Dispatcher<'_> {
    /// Hands queued genomes to workers with room, round robin in name order (any order gives the
    /// same result).
    fn dispatch(&mut self, fit: &StagedFit, workers: &BTreeSet<String>, queue: &mut VecDeque<usize>) {
        let opts = self.opts;
        'dispatch: for round in 0..opts.in_flight.max(1) {
            for w in workers.iter() {
                if self.busy.get(w).map_or(0, |b| b.len()) > round || self.watchdog.suspect.contains(w) {
                    continue;
                }
                if queue.is_empty() {
                    break 'dispatch;
                }
                // Guided self-scheduling: batches shrink as the generation's queue drains, so the
                // workers finish a generation together (the GA waits for its slowest batch).
                let share = queue.len().div_ceil(2 * workers.len().max(1) * opts.in_flight.max(1));
                let size = share.clamp(MIN_BATCH.min(opts.batch_size), opts.batch_size.max(1));
                let indices: Vec<usize> = queue.drain(..size.min(queue.len())).collect();
                let batch_id = self.next_batch;
                self.next_batch += 1;
                let problem_id = format!("{}-{}", opts.run_id, fit.problem_key());
                let send_problem = self.has_problem.get(w) != Some(&problem_id);
                if send_problem {
                    self.has_problem.insert(w.clone(), problem_id.clone());
                }
                let batch = EvalBatch {
                    run_id: opts.run_id.clone(),
                    batch_id,
                    step_index: fit.step_index() as u32,
                    generation: fit.generation(),
                    problem: send_problem.then(|| fit.problem().clone()),
                    problem_id: Some(problem_id),
                    genomes: indices.iter().map(|&i| fit.genome(i).to_hex()).collect(),
                };
                self.busy.entry(w.clone()).or_default().insert(batch_id);
                let trials = trials_per_genome(fit.problem());
                let trial_s = fit.problem().walk.map(|w| w.trial_s);
                self.in_flight
                    .insert(batch_id, InFlight { indices, worker: w.clone(), sent: Instant::now(), step: fit.step_index(), generation: fit.generation(), trials, trial_s });
                let (tx, key, timeout, w) = (self.tx.clone(), keys::ga_worker_eval(w), QUERY_BACKSTOP, w.clone());
                let sent = send_to_worker(self.session, &key, encode(&batch), timeout);
                tokio::spawn(async move {
                    let result = match sent {
                        Ok(replies) => await_worker(replies, &key, timeout).await,
                        Err(why) => Err(BatchFailure { why, genome_fault: false }),
                    };
                    let _ = tx.send(Event::Reply { batch_id, worker: w, result });
                });
            }
        }
    }
}

/// Writes `value` as JSON to `path` atomically (temp file + rename), so a crash never leaves a
/// half-written checkpoint.
pub fn write_json_atomic<T: serde::Serialize>(path: &Path, value: &T) -> Result<()> {
    let tmp = path.with_extension("json.tmp");
    let bytes = serde_json::to_vec(value)?;
    std::fs::write(&tmp, bytes).map_err(|e| anyhow!("write {}: {e}", tmp.display()))?;
    std::fs::rename(&tmp, path).map_err(|e| anyhow!("rename {} → {}: {e}", tmp.display(), path.display()))
}

/// Drives `fit` to the end over the bus. Checkpoints into `run_dir/checkpoint.json` after every
/// generation; on shutdown returns an error after the last complete checkpoint.
pub async fn run_coordinator(ctx: &ServiceCtx, mut fit: StagedFit, opts: &CoordinatorOptions, shutdown: Shutdown) -> Result<FitOutcome> {
    let session = &ctx.session;
    let c = &ctx.counters;
    c.set_run_id(Some(opts.run_id.clone()));
    let progress_key = keys::ga_progress(&ctx.instance, &opts.run_id);
    let step_key = keys::ga_step_done(&ctx.instance, &opts.run_id);
    let done_key = keys::ga_run_done(&ctx.instance, &opts.run_id);
    let alive_sub = session.liveliness().declare_subscriber(keys::alive_all(keys::service::GA_WORKER)).history(true).await.zctx("liveliness subscriber")?;
    let (tx, mut rx) = mpsc::unbounded_channel::<Event>();
    let mut workers: BTreeSet<String> = BTreeSet::new();
    let mut d = Dispatcher {
        session,
        opts,
        tx,
        busy: BTreeMap::new(),
        in_flight: BTreeMap::new(),
        timed_out: BTreeMap::new(),
        next_batch: 0,
        has_problem: BTreeMap::new(),
        watchdog: Watchdog::default(),
    };
    let watchdog_path = opts.run_dir.join(WATCHDOG_FILE);
    if let Ok(bytes) = std::fs::read(&watchdog_path) {
        match serde_json::from_slice::<WatchdogMemo>(&bytes) {
            Ok(memo) => d.watchdog = Watchdog::resumed(memo, &fit),
            // Only a guide to the batch timeouts: the run goes on without it.
            Err(e) => tracing::warn!("{}: not a watchdog memo ({e}); the batch timeouts start from distribution.batch_timeout_s", watchdog_path.display()),
        }
    }
    // Genome indices waiting for a batch; re-queued ones go to the front.
    let mut queue: VecDeque<usize> = VecDeque::new();
    let mut answered: BTreeMap<String, u64> = BTreeMap::new();
    // Failed evaluations per genome index of the current generation ([`GENOME_FAILURES_MAX`]).
    let mut failures: BTreeMap<usize, u32> = BTreeMap::new();
    // Time the coordinator spends between generations (report, breeding, checkpoint): the serial
    // part of a distributed run.
    let mut between_generations = Duration::ZERO;
    // Simulated seconds the workers' answers walked in the step in progress, since this
    // coordinator started it (or resumed into it): how fast the physics runs in the loop.
    let (mut walked_s, mut t_step) = (0.0, Instant::now());
    let mut steps: Vec<StepSummary> = fit.results().iter().map(|r| step_summary(&fit, r, &opts.run_id)).collect();
    let t_run = Instant::now();
    let mut t_gen = Instant::now();
    let mut waiting_since = Instant::now();
    let checkpoint_path = opts.run_dir.join("checkpoint.json");
    // The watchdog looks this often: a quarter of the timeout, so that a batch is re-sent within
    // 1.25 × its limit (at most every 0.5 s, at least every 10 ms).
    let mut tick = tokio::time::interval((opts.batch_timeout / 4).clamp(Duration::from_millis(10), Duration::from_millis(500)));

    'run: while !fit.is_finished() {
        // Genomes a late answer has scored meanwhile go to nobody again.
        queue.retain(|&i| !fit.has_error(i));
        // The generation ends only with nothing in flight: every answer then belongs to the
        // generation it was sent in.
        if queue.is_empty() && d.in_flight.is_empty() {
            let pending = fit.pending();
            if pending.is_empty() {
                let t_between = Instant::now();
                // Every genome has its error: end the generation.
                let (bi, _) = fit.best().ok_or_else(|| anyhow!("empty generation"))?;
                let best_genome = fit.genome(bi).clone();
                let best_fit = fit.fit_of(&best_genome).map(|f| f.1).unwrap_or_default();
                fit.step_elapsed_s += t_gen.elapsed().as_secs_f64();
                t_gen = Instant::now();
                let step_index = fit.step_index();
                let (label, step) = (fit.current().label.clone(), fit.current().step);
                let generation = fit.generation();
                let picked = fit.is_picking();
                let adv = fit.advance();
                failures.clear();
                let step_done = matches!(adv, Advance::StepDone { .. });
                let stats = match &adv {
                    Advance::Generation { stats, .. } | Advance::StepDone { stats, .. } => *stats,
                    Advance::Waiting => continue,
                };
                // The next generation goes out first: the workers compute while the report and
                // the checkpoint (of the generation's start) are written.
                if !fit.is_finished() && !shutdown.is_triggered() {
                    queue.extend(fit.pending());
                    d.dispatch(&fit, &workers, &mut queue);
                }
                // The final pick's round is not a generation: its outcome is in the step summary.
                if !picked {
                    let report = GenerationReport {
                        run_id: opts.run_id.clone(),
                        step_index: step_index as u32,
                        step,
                        label: label.clone(),
                        generation,
                        generations: fit.generations_of(step_index),
                        stats,
                        evaluations: fit.evaluations(),
                        elapsed_s: t_run.elapsed().as_secs_f64(),
                        best_fit,
                    };
                    put_reliable(session, &progress_key, &report).await?;
                    c.set_work(format!("step {label} generation {generation}: best error {:.4}", stats.min));
                    // Whether the seed genome walks on this network shows at once, not only in
                    // the report at the step's end (a seed tuned on another network may not).
                    let seed_error = match &adv {
                        Advance::StepDone { result, .. } => result.seed_error,
                        _ => fit.seed_error(),
                    };
                    if let (0, Some(e)) = (generation, seed_error) {
                        tracing::info!(
                            "step {label}: the seed genome (walk.seed_genome) scored error {e:.4} in generation 0 on this run's network (the generation's best {:.4})",
                            stats.min
                        );
                    }
                }
                if fit.is_picking() {
                    let (n, w) = (fit.pending().len(), fit.problem().walk);
                    let trials = w.map_or(String::new(), |w| biomim_protocol::ga::pick_trials_text(w.replicas, w.slope_replicas_deg, w.drawn_slopes));
                    tracing::info!("step {label}: final pick, {n} candidates re-scored on {trials} each");
                    c.set_work(format!("step {label}: final pick, {n} candidates on {trials} each"));
                }
                if let Advance::StepDone { result, .. } = adv {
                    let s = step_summary(&fit, &result, &opts.run_id);
                    tracing::info!("step {} done: best error {:.4} after {} evaluations", s.label, s.best_error, result.evaluations);
                    if let Some(line) = result.pick.as_ref().and_then(|p| p.summary()) {
                        tracing::info!("step {} final pick: {line}", s.label);
                    }
                    if walked_s > 0.0 {
                        let t = t_step.elapsed().as_secs_f64();
                        tracing::info!(
                            "step {}: the workers walked {walked_s:.0} simulated s in the {t:.0} s this coordinator ran the step ({:.1} simulated s a second)",
                            s.label,
                            walked_s / t.max(1e-9)
                        );
                    }
                    put_reliable(session, &step_key, &s).await?;
                    steps.push(s);
                    (walked_s, t_step) = (0.0, Instant::now());
                }
                write_json_atomic(&checkpoint_path, &fit.checkpoint())?;
                if step_done {
                    // The next step's genomes cost what they cost: nothing learned carries over.
                    d.watchdog.costs.clear();
                }
                if let Err(e) = write_json_atomic(&watchdog_path, &d.watchdog.memo(&fit)) {
                    tracing::warn!("{e} (the watchdog's memo; a resume starts its batch timeouts afresh)");
                }
                between_generations += t_between.elapsed();
                if shutdown.is_triggered() {
                    break 'run;
                }
                continue;
            }
            queue.extend(pending);
        }
        d.dispatch(&fit, &workers, &mut queue);
        if workers.is_empty() && waiting_since.elapsed() > opts.worker_wait {
            return Err(anyhow!("no GA worker alive for {:.0} s: start one with `biomim service ga-worker --connect <endpoint>`", opts.worker_wait.as_secs_f64()));
        }
        tokio::select! {
            ev = rx.recv() => {
                let Some(Event::Reply { batch_id, worker, result }) = ev else { break 'run };
                if let Some(b) = d.busy.get_mut(&worker) {
                    b.remove(&batch_id);
                }
                let flight = d.in_flight.remove(&batch_id);
                // A late answer, for a batch already re-queued: its time teaches the watchdog
                // the cost all the same, and its errors count if its generation is current.
                let late = if flight.is_none() { d.timed_out.remove(&batch_id) } else { None };
                d.watchdog.answered(&worker, flight.as_ref().or(late.as_ref()), result.as_ref().ok().map(|r| r.simulated_s));
                // A late answer of a generation already done, or of a batch never sent, has
                // nothing to record (the worker lives: it gets work again). A late one's
                // genomes are back in the queue already: they are not re-queued again.
                let is_late = flight.is_none();
                let current = |f: &InFlight| f.step == fit.step_index() && f.generation == fit.generation();
                let Some(flight) = flight.or(late.filter(current)) else { continue };
                match result {
                    Ok(r) if r.errors.len() == flight.indices.len() && r.run_id == opts.run_id => {
                        c.handled();
                        walked_s += r.simulated_s.unwrap_or(0.0);
                        *answered.entry(worker.clone()).or_default() += 1;
                        let fresh = flight.indices.iter().zip(&r.errors).filter(|&(&i, &e)| fit.record(i, e)).count();
                        if is_late {
                            tracing::info!(%worker, batch_id, "late answer to a re-queued batch: {fresh} of its {} genomes recorded", flight.indices.len());
                        }
                    }
                    Ok(r) => {
                        c.reject(&keys::ga_worker_eval(&worker), &format!(
                            "{} errors for {} genomes (run {})", r.errors.len(), flight.indices.len(), r.run_id));
                        if !is_late {
                            requeue(&mut queue, flight.indices);
                        }
                    }
                    Err(BatchFailure { why, genome_fault }) => {
                        if genome_fault && current(&flight) {
                            for &i in &flight.indices {
                                let n = failures.entry(i).or_insert(0);
                                *n += 1;
                                if *n >= GENOME_FAILURES_MAX {
                                    return Err(anyhow!(
                                        "step {} generation {}: genome {i} failed {n} evaluations, the last on {worker}: {why}; the run stops (the checkpoint holds the last complete generation: fix the cause, then --resume {})",
                                        fit.current().label,
                                        fit.generation(),
                                        opts.run_dir.display()
                                    ));
                                }
                            }
                        }
                        tracing::warn!(%worker, batch_id, "batch failed, {}: {why}", if is_late { "re-queued already" } else { "re-queued" });
                        // It may have lost (or never had) the problem: the next batch carries it.
                        d.has_problem.remove(&worker);
                        if !is_late {
                            requeue(&mut queue, flight.indices);
                        }
                    }
                }
            }
            s = alive_sub.recv_async() => {
                let Ok(s) = s else { break 'run };
                let Some((_, inst)) = keys::parse_alive(s.key_expr().as_str()) else { continue };
                let inst = inst.to_string();
                match s.kind() {
                    SampleKind::Put => {
                        // A worker (re)starting under a name that timed out starts clean.
                        d.watchdog.forget(&inst);
                        if workers.insert(inst.clone()) {
                            tracing::info!(worker = %inst, "GA worker joined");
                        }
                    }
                    SampleKind::Delete => {
                        workers.remove(&inst);
                        d.watchdog.forget(&inst);
                        d.timed_out.retain(|_, f| f.worker != inst);
                        d.has_problem.remove(&inst);
                        waiting_since = Instant::now();
                        let lost: Vec<u64> = d.busy.remove(&inst).unwrap_or_default().into_iter().collect();
                        if lost.is_empty() {
                            tracing::warn!(worker = %inst, "GA worker left");
                        }
                        for b in lost {
                            if let Some(flight) = d.in_flight.remove(&b) {
                                tracing::warn!(worker = %inst, batch = b, "GA worker lost; batch re-queued");
                                requeue(&mut queue, flight.indices);
                            }
                        }
                    }
                }
            }
            _ = tick.tick() => {
                for (id, waited) in d.watchdog.expired(&d.in_flight, &d.busy, opts.batch_timeout) {
                    let Some(flight) = d.in_flight.remove(&id) else { continue };
                    let w = flight.worker.clone();
                    tracing::warn!(
                        batch_id = id,
                        "batch re-queued: no answer from {w} {:.2} s after it could start the batch (limit {:.2} s for {} genomes of {} trials{}); no more batches to {w} until it answers",
                        waited.as_secs_f64(),
                        d.watchdog.limit(opts.batch_timeout, &flight).as_secs_f64(),
                        flight.indices.len(),
                        flight.trials,
                        flight.trial_s.map_or(String::new(), |_| format!(", at most {:.0} simulated s", flight.work_bound()))
                    );
                    c.reject(&keys::ga_worker_eval(&w), &format!("batch {id} unanswered after {:.2} s: re-queued", waited.as_secs_f64()));
                    if let Some(b) = d.busy.get_mut(&w) {
                        b.remove(&id);
                    }
                    d.has_problem.remove(&w);
                    d.watchdog.timed_out(&flight);
                    requeue(&mut queue, flight.indices.clone());
                    d.timed_out.insert(id, flight);
                }
            }
            _ = shutdown.wait() => break 'run,
        }
    }
    if !fit.is_finished() {
        return Err(anyhow!("interrupted at step {} generation {}; resume with --resume {}", fit.current().label, fit.generation(), opts.run_dir.display()));
    }
    // The fit's result is the last step that fitted joint angles; step (vi) tunes the walk on
    // top of it and its best parameters are the same network.
    let last = fit.results().iter().rev().find(|r| r.step != biomim_protocol::ga::StepId::Walk).ok_or_else(|| anyhow!("no fitting step ran"))?;
    let summary = RunSummary {
        run_id: opts.run_id.clone(),
        seed: fit.config().seed,
        steps: fit.results().iter().map(|r| r.label.clone()).collect(),
        final_error: last.best_error,
        final_params: last.best_params.clone(),
        evaluations: fit.evaluations(),
        elapsed_s: t_run.elapsed().as_secs_f64(),
    };
    put_reliable(session, &done_key, &summary).await?;
    tracing::info!("coordinator: {:.2} s of {:.2} s between generations (report, breeding, checkpoint)", between_generations.as_secs_f64(), summary.elapsed_s);
    c.set_work(format!("done: final error {:.4}", summary.final_error));
    Ok(FitOutcome { steps, summary, workers: answered })
}

/// Problems a worker keeps (a step's problem is sent once; a worker may serve several runs).
const PROBLEMS_KEPT: usize = 4;

/// Smallest batch the guided schedule makes (below this the round trip costs more than it saves).
const MIN_BATCH: usize = 5;

/// A worker's error reply: an [`EvalRefusal`], JSON in the protocol's envelope, so that its
/// coordinator acts on the kind of refusal and people on the bus read the text.
fn refusal(batch_id: u64, refusal: Refusal, error: String) -> Vec<u8> {
    encode(&EvalRefusal { batch_id, refusal, error })
}

/// Trials a genome of `p` walks (1 for a fitting step's simulation of the network).
fn trials_per_genome(p: &EvalProblem) -> usize {
    p.walk.map_or(1, |w| crate::walking::replica_trials(1.0, &w).len())
}

fn requeue(queue: &mut VecDeque<usize>, indices: Vec<usize>) {
    for i in indices.into_iter().rev() {
        queue.push_front(i);
    }
}

/// Sends a batch query now, in the caller's order: a step's first batch to a worker carries the
/// problem and the next ones rely on it arriving first (one session, one link: zenoh keeps the
/// order of what is sent). The reply is awaited by [`await_worker`].
fn send_to_worker(
    session: &biomim_runtime::zenoh::Session,
    key: &str,
    payload: Vec<u8>,
    timeout: Duration,
) -> Result<biomim_runtime::zenoh::handlers::FifoChannelHandler<biomim_runtime::zenoh::query::Reply>, String> {
    use biomim_runtime::zenoh::Wait;
    session.get(key).payload(payload).encoding(ENCODING_JSON).timeout(timeout).express(true).wait().map_err(|e| format!("get {key}: {e}"))
}

async fn await_worker(
    replies: biomim_runtime::zenoh::handlers::FifoChannelHandler<biomim_runtime::zenoh::query::Reply>,
    key: &str,
    timeout: Duration,
) -> Result<EvalResult, BatchFailure> {
    biomim_runtime::first_reply::<EvalResult>(replies).await.map_err(|e| match e {
        ReplyError::None => BatchFailure { why: format!("no reply from {key} within {:.1} s", timeout.as_secs_f64()), genome_fault: false },
        ReplyError::Error(e) => match decode::<EvalRefusal>(e.as_bytes()) {
            Ok(r) => BatchFailure { why: format!("worker error: {}", r.error), genome_fault: !r.refusal.is_transient() },
            // Not a refusal of ours (a foreign queryable on the key, or a worker of another
            // schema): held against the genomes, so that it cannot re-queue them for ever.
            Err(d) => BatchFailure { why: format!("worker error: {e} (not an EvalRefusal: {d})"), genome_fault: true },
        },
        ReplyError::Invalid(e) => BatchFailure { why: e, genome_fault: true },
    })
}

fn step_summary(fit: &StagedFit, r: &crate::engine::StepResult, run_id: &str) -> StepSummary {
    let step_index = fit.schedule().iter().position(|s| s.label == r.label).unwrap_or(0) as u32;
    // The per-joint fit of the best network, computed on the step's own problem.
    let problem = biomim_protocol::ga::EvalProblem {
        step: r.step,
        walk: if r.step == biomim_protocol::ga::StepId::Walk { fit.config().walk.as_ref().map(|w| w.trial) } else { None },
        bits: fit.config().ga.bits,
        range: fit.config().ga.range,
        structure: r.structure,
        base_params: r.best_params.clone(),
        targets: fit.config().targets.clone(),
        settings: fit.config().settings,
    };
    let is_walk = r.step == biomim_protocol::ga::StepId::Walk;
    let best_fit = crate::evaluation::Evaluator::new(&problem)
        .and_then(|mut ev| {
            if is_walk {
                return Ok((0.0, Vec::new()));
            }
            // With base = best params, the genes must take their own values again.
            let values: Vec<f64> = ev.plan.genes.iter().map(|g| r.best_params[g[0]]).collect();
            ev.fit(&values)
        })
        .map(|f| f.1)
        .unwrap_or_default();
    StepSummary {
        run_id: run_id.into(),
        step_index,
        step: r.step,
        label: r.label.clone(),
        structure: r.structure,
        generations: r.logbook.len() as u32,
        best_error: r.best_error,
        best_genome: r.best_genome.clone(),
        best_params: r.best_params.clone(),
        best_fit,
        logbook: r.logbook.clone(),
        hall_of_fame: r.hall_of_fame.iter().map(|h| h.0).collect(),
        elapsed_s: r.elapsed_s,
        pick: r.pick.clone(),
        seed_error: r.seed_error,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A batch of `genomes` genomes of `trials` trials (of `trial_s` simulated seconds each, for
    /// a walk) sent to `w` `ago` before now.
    fn batch(w: &str, genomes: usize, trials: usize, trial_s: Option<f64>, ago: Duration) -> InFlight {
        InFlight { indices: vec![0; genomes], worker: w.into(), sent: Instant::now() - ago, step: 5, generation: 1, trials, trial_s }
    }

    /// Within `tol` of `want` seconds (the watchdog reads the clock itself).
    fn near(d: Duration, want: f64, tol: f64) -> bool {
        (d.as_secs_f64() - want).abs() <= tol
    }

    /// A resumed coordinator's watchdog knows the costs its run had measured, if they are of the
    /// step the fit is in and in its unit, so its batch limits are the run's; a memo of another
    /// step teaches it nothing, nor one of a walk step's simulated seconds in a fitting step (or
    /// one without the unit, of sessions 16-30, in a walk step); bad costs are dropped, and at
    /// most the last [`COSTS_KEPT`] are kept. A fitting step's costs are per evaluation.
    #[test]
    fn a_resumed_watchdog_knows_the_costs_of_its_step() {
        let fit = crate::engine::StagedFit::new(test_config()).unwrap();
        let floor = Duration::from_secs(60);
        let b = batch("w", 25, 1, None, Duration::ZERO);
        let mut w = Watchdog::default();
        assert_eq!(w.limit(floor, &b), floor, "nothing measured: the floor");
        w.costs.extend([2.0, 3.0]);
        let memo = w.memo(&fit);
        assert_eq!((memo.step_index, memo.per_simulated_s), (0, false));
        let back: WatchdogMemo = serde_json::from_slice(&serde_json::to_vec(&memo).unwrap()).unwrap();
        let r = Watchdog::resumed(back.clone(), &fit);
        assert_eq!(r.limit(floor, &b), Duration::from_secs_f64(SLACK * 3.0 * 25.0), "the run's limit: 4 × 3 s × 25 genomes");
        assert_eq!(Watchdog::resumed(WatchdogMemo { step_index: 1, ..back.clone() }, &fit).limit(floor, &b), floor, "another step's costs");
        assert_eq!(Watchdog::resumed(WatchdogMemo { per_simulated_s: true, ..back.clone() }, &fit).limit(floor, &b), floor, "a walk's costs");
        let old: WatchdogMemo = serde_json::from_str(r#"{"step_index": 0, "costs": [2.0, 3.0]}"#).unwrap();
        assert_eq!(old, back, "a memo of sessions 16-30: costs per evaluation (per genome-trial in a walk step)");
        let many = WatchdogMemo { costs: (0..40).map(|i| i as f64).chain([f64::NAN, -1.0]).collect(), ..back };
        let r = Watchdog::resumed(many, &fit);
        assert_eq!(r.costs.len(), COSTS_KEPT);
        assert_eq!((r.costs.front(), r.costs.back()), (Some(&24.0), Some(&39.0)), "the last 16 finite, non-negative costs");
    }

    /// Step (vi)'s limit is its worst case measured in simulated seconds: a batch of 25 genomes
    /// of 7 trials of 60 s walks at most 10,500 s. Answered in 10 s having walked 1,050 of them
    /// (generation 0's genomes fall early), it teaches 10/1,050 s per simulated second, and a
    /// batch like it, which may walk all 10,500, gets 2 × 100 s. A cost per genome-trial (the
    /// watchdog of sessions 16-30) gave 4 × 10 s and the floor of 60 s, and generation 1's
    /// batches of walkers, 85 and 91 s long, were re-queued (session 30's default run). The
    /// final pick's 35 trials a genome get 5 times the limit; a worker that does not say the
    /// seconds walked counts as having walked them all; a batch that walked none teaches nothing.
    #[test]
    fn a_walk_batch_is_given_its_worst_case_from_the_seconds_walked() {
        let floor = Duration::from_secs(60);
        let answered = |b: &InFlight, simulated_s: Option<f64>| {
            let mut w = Watchdog::default();
            w.answered("w", Some(b), Some(simulated_s));
            w
        };
        let first = batch("w", 25, 7, Some(60.0), Duration::from_secs(10));
        assert_eq!(first.work_bound(), 10_500.0);
        let next = batch("w", 25, 7, Some(60.0), Duration::ZERO);
        let w = answered(&first, Some(1_050.0));
        assert!(near(w.limit(floor, &next), WALK_SLACK * 100.0, 0.5), "{:?}", w.limit(floor, &next));
        let pick = batch("w", 25, 35, Some(60.0), Duration::ZERO);
        assert!(near(w.limit(floor, &pick), 5.0 * WALK_SLACK * 100.0, 2.5), "{:?}", w.limit(floor, &pick));
        let walked_all = answered(&first, Some(10_500.0));
        assert_eq!(walked_all.limit(floor, &next), floor, "2 × 10 s: the floor");
        let unsaid = answered(&first, None);
        assert_eq!(unsaid.limit(floor, &next), floor, "counted as all 10,500 s walked");
        let none = answered(&first, Some(0.0));
        assert!(none.costs.is_empty(), "no seconds walked: no cost");
        assert!(none.last_answer.contains_key("w"), "but an answer all the same");
        // A fitting batch: per evaluation, 4 times.
        let fitting = answered(&batch("w", 25, 1, None, Duration::from_secs(20)), None);
        assert!(near(fitting.limit(Duration::ZERO, &batch("w", 50, 1, None, Duration::ZERO)), SLACK * 40.0, 0.5));
        // A failed answer teaches nothing.
        let mut failed = Watchdog::default();
        failed.answered("w", Some(&first), None);
        assert!(failed.costs.is_empty());
    }

    /// The batch queued behind one that timed out starts its clock at that time out: it was
    /// waiting behind the slow batch, not being computed. Before, both timed out together (in
    /// session 30's default run, 0.5 s apart). A worker that answers, or joins again, starts clean.
    #[test]
    fn the_batch_behind_a_timed_out_one_starts_its_clock_then() {
        let floor = Duration::from_secs(60);
        let mut in_flight: BTreeMap<u64, InFlight> = BTreeMap::new();
        in_flight.insert(1, batch("w", 25, 7, Some(60.0), Duration::from_secs(61)));
        in_flight.insert(2, batch("w", 25, 7, Some(60.0), Duration::from_secs(61)));
        let busy: BTreeMap<String, BTreeSet<u64>> = [("w".to_string(), BTreeSet::from([1, 2]))].into();
        let mut w = Watchdog::default();
        let out = w.expired(&in_flight, &busy, floor);
        assert_eq!(out.iter().map(|e| e.0).collect::<Vec<_>>(), vec![1], "the worker's oldest only");
        let b1 = in_flight.remove(&1).unwrap();
        w.timed_out(&b1);
        let busy: BTreeMap<String, BTreeSet<u64>> = [("w".to_string(), BTreeSet::from([2]))].into();
        assert!(w.expired(&in_flight, &busy, floor).is_empty(), "batch 2's clock started at batch 1's time out");
        assert!(w.suspect.contains("w"));
        w.forget("w");
        assert_eq!(w.expired(&in_flight, &busy, floor).len(), 1, "a worker that joins again: from the sending");
    }

    /// A small fit of the embedded gait data (steps (i)–(v), no step (vi)).
    fn test_config() -> crate::engine::FitConfig {
        use biomim_protocol::ga::{EvalSettings, Structure};
        crate::engine::FitConfig {
            seed: 1,
            ga: crate::engine::GaConfig { generations: 1, population: 10, ..crate::engine::GaConfig::default() },
            settings: EvalSettings { dt_s: 0.01, transient_s: 3.0, cycles: 2, u0: 1.0, tau_min_s: 0.02, tau_scale_s: 0.2 },
            targets: crate::gait::load_targets(crate::gait::EMBEDDED_CSV, "embedded", "Free", 1.0).unwrap(),
            structure: Structure::PAPER,
            compare_structures: false,
            walk: None,
        }
    }
}
