//! Benchmarks. Every figure is printed beside a baseline measured in the same run (these
//! machines are shared and noisy); the README quotes them with the command that made them.

use crate::experiment::Experiment;
use anyhow::{anyhow, Result};
use biomim_ga::engine::{Advance, FitConfig, StagedFit};
use biomim_ga::evaluation::Evaluator;
use biomim_ga::genome::Genome;
use biomim_ga::service::{run_coordinator, CoordinatorOptions};
use biomim_protocol::ga::StepId;
use biomim_protocol::keys::service;
use biomim_runtime::{Mode, ServiceCtx, SessionOptions, Shutdown};
use clap::Subcommand;
use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

#[derive(Subcommand)]
pub enum BenchCmd {
    /// CPG evaluations per second on one core, for every staged step's network.
    Eval {
        /// Seconds to measure each step.
        #[arg(long, default_value_t = 2.0, allow_negative_numbers = true)]
        seconds: f64,
    },
    /// One staged step of the GA, in-process and single-threaded (the DEAP comparison's peer).
    Ga {
        #[arg(long, default_value = "hips")]
        step: String,
        #[arg(long, default_value_t = 100)]
        population: usize,
        #[arg(long, default_value_t = 20)]
        generations: u32,
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Print one JSON line instead of text.
        #[arg(long)]
        json: bool,
    },
    /// Writes a step's evaluation problem, its gene → parameter-slot map and reference
    /// evaluations as JSON, so another implementation (tests/python, bench/deap) can check
    /// itself against ours.
    ExportProblem {
        #[arg(long, default_value = "hips")]
        step: String,
        #[arg(long, default_value_t = 8)]
        samples: usize,
        #[arg(long)]
        out: PathBuf,
    },
    /// The biped: physics steps per second in-process (and real-time factor), closed-loop control
    /// ticks per second in-process, and in lockstep with a controller process over Zenoh.
    Walk {
        /// A GA run folder to walk from (its results.json).
        #[arg(long)]
        from: PathBuf,
        /// Simulated seconds per measurement.
        #[arg(long, default_value_t = 20.0, allow_negative_numbers = true)]
        seconds: f64,
        /// In-process and bus measurements alternate this many times; the figure is the median
        /// of the per-pair ratios.
        #[arg(long, default_value_t = 1)]
        repeats: usize,
        /// How long the simulator polls for each reply before it sleeps on it, µs.
        #[arg(long, default_value_t = biomim_physics::service::DEFAULT_SPIN_US)]
        spin_us: u64,
        /// Also measure this many walkers in flight at once against the one controller
        /// (`biomim service physics --in-flight`): aggregate ticks/s (1: not measured).
        #[arg(long, default_value_t = 4)]
        in_flight: usize,
        /// Only the biped's physics (and one in-process closed-loop figure), nothing over the
        /// bus: what `bench/mujoco/bench_mujoco.py` reads, so that its MuJoCo peer runs right
        /// after our physics rather than after the bus measurements.
        #[arg(long)]
        physics_only: bool,
    },
    /// Navigation ticks per second: the pure lockstep loop in-process, and the sonar world
    /// against a SOM navigator in another process over Zenoh.
    Navigate {
        /// A trained map (sor_map.json of a navigation run).
        #[arg(long)]
        map: PathBuf,
        #[arg(long, default_value = "test_office")]
        world: String,
        #[arg(long, default_value_t = 3000)]
        steps: u64,
    },
    /// Writes the biped model (segments, masses, joints, gains, time step) as JSON, for an
    /// equivalent model in another simulator (bench/mujoco).
    ExportBiped {
        #[arg(long)]
        out: PathBuf,
        /// The biped of this GA run folder as `bench walk --from` stands it (mode, joints, solver
        /// settings, time step); without it the sim crate's default biped.
        #[arg(long)]
        from: Option<PathBuf>,
    },
    /// The staged fit with worker processes over Zenoh against the same work in-process.
    Distributed {
        /// Worker processes (and in-process threads for the baseline).
        #[arg(long, default_value_t = 2)]
        workers: usize,
        /// Generations per step (100 = the paper-scale fit).
        #[arg(long, default_value_t = 100)]
        generations: u32,
        #[arg(long, default_value_t = 500)]
        population: usize,
        /// Also run the paper's structure comparisons.
        #[arg(long)]
        compare: bool,
        /// Skip the in-process baseline.
        #[arg(long)]
        no_baseline: bool,
        /// Genomes per batch.
        #[arg(long, default_value_t = 25)]
        batch_size: usize,
        /// Batches in flight per worker.
        #[arg(long, default_value_t = 2)]
        in_flight: usize,
        /// Baseline and distributed runs, alternating; the median ratio is reported.
        #[arg(long, default_value_t = 1)]
        repeats: usize,
    },
}

/// A loopback endpoint on a free port.
fn free_endpoint() -> Result<String> {
    let l = std::net::TcpListener::bind("127.0.0.1:0")?;
    Ok(format!("tcp/127.0.0.1:{}", l.local_addr()?.port()))
}

/// A service process of this binary for a benchmark, killed when dropped (also on error paths).
struct ServiceChild(Child);

impl ServiceChild {
    fn spawn(args: &[&std::ffi::OsStr]) -> Result<Self> {
        let exe = std::env::current_exe()?;
        let child =
            Command::new(&exe).args(args).env("RUST_LOG", "warn").stdin(Stdio::null()).stdout(Stdio::null()).spawn().map_err(|e| anyhow!("spawn `biomim {:?}`: {e}", args))?;
        Ok(Self(child))
    }
}

impl Drop for ServiceChild {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// `&str`s and paths as process arguments.
macro_rules! args {
    ($($a:expr),* $(,)?) => { &[$(std::ffi::OsStr::new($a)),*] };
}

fn step_named(s: &str) -> Result<StepId> {
    Ok(match s {
        "hips" | "i" => StepId::Hips,
        "one_leg" | "ii" => StepId::OneLeg,
        "lower_body" | "iii" => StepId::LowerBody,
        "upper_body" | "iv" => StepId::UpperBody,
        "whole" | "v" => StepId::Whole,
        _ => return Err(anyhow!("step `{s}`: expected i, ii, iii, iv, v (or hips, one_leg, lower_body, upper_body, whole)")),
    })
}

fn paper_fit_config(generations: u32, population: usize, compare: bool) -> Result<FitConfig> {
    let (mut exp, _, _) = Experiment::load(None)?;
    exp.ga.generations = generations;
    exp.ga.population = population;
    exp.cpg.compare_structures = compare;
    // The benches time the paper's staged fit: no step (vi).
    exp.walk.ga_step = false;
    exp.fit_config(None)
}

/// A fit whose current step is `step` (earlier steps of the chain skipped: their parameters stay
/// at zero, which is what a worker sees for a step started from scratch).
fn fit_at(step: StepId, population: usize, generations: u32, seed: u64) -> Result<StagedFit> {
    let mut c = paper_fit_config(generations, population, false)?;
    c.seed = seed;
    let mut fit = StagedFit::new(c)?;
    while fit.current().step != step {
        // Finish earlier steps instantly with the worst score: only the schedule moves on.
        for i in fit.pending() {
            fit.record(i, biomim_ga::WORST_ERROR);
        }
        fit.advance();
    }
    Ok(fit)
}

pub async fn run(which: BenchCmd) -> Result<u8> {
    match which {
        BenchCmd::Eval { seconds } => bench_eval(seconds),
        BenchCmd::Ga { step, population, generations, seed, json } => {
            let fit = fit_at(step_named(&step)?, population, generations, seed)?;
            let label = fit.current().label.clone();
            let (best, evals, secs) = run_one_step(fit)?;
            if json {
                println!(
                    "{}",
                    serde_json::json!({"impl": "biomim", "step": label, "population": population,
                        "generations": generations, "seed": seed, "best_error": best,
                        "evaluations": evals, "seconds": secs, "evals_per_s": evals as f64 / secs})
                );
            } else {
                println!("step {label}: best error {best:.4}, {evals} evaluations in {secs:.2} s ({:.0}/s, one thread)", evals as f64 / secs);
            }
            Ok(0)
        }
        BenchCmd::ExportProblem { step, samples, out } => {
            let fit = fit_at(step_named(&step)?, samples.max(1), 1, 7)?;
            let mut ev = Evaluator::new(fit.problem())?;
            let refs: Vec<serde_json::Value> = (0..samples.min(fit.pending().len()))
                .map(|i| {
                    let g = fit.genome(i);
                    let e = ev.error(&fit.values(g)).unwrap_or(f64::NAN);
                    serde_json::json!({"genome": g.to_hex(), "error": e})
                })
                .collect();
            let v = serde_json::json!({
                "problem": fit.problem(),
                "genes": ev.plan.genes,
                "joints": ev.plan.joints,
                "slot_names": biomim_cpg::biped::slot_names(),
                "worst_error": biomim_ga::WORST_ERROR,
                "flat_deg": biomim_ga::evaluation::FLAT_DEG,
                "diverged": biomim_ga::evaluation::DIVERGED,
                "reference": refs,
            });
            std::fs::write(&out, serde_json::to_vec_pretty(&v)?).map_err(|e| anyhow!("write {}: {e}", out.display()))?;
            eprintln!("wrote {}", out.display());
            Ok(0)
        }
        BenchCmd::Walk { from, seconds, repeats, spin_us, in_flight, physics_only } => bench_walk(&from, seconds, repeats, spin_us, in_flight, physics_only).await,
        BenchCmd::Navigate { map, world, steps } => bench_navigate(&map, &world, steps).await,
        BenchCmd::ExportBiped { out, from } => {
            let cfg = match from {
                Some(from) => standing_config(&crate::walk_cmd::setup_from_run(&from)?.trial(None)?.biped),
                None => biomim_sim_biped::BipedConfig::default(),
            };
            let b = biomim_sim_biped::Biped::new(cfg)?;
            let masses: serde_json::Map<String, serde_json::Value> = b.body_masses().into_iter().map(|(n, m)| (n, m.into())).collect();
            let v = serde_json::json!({
                "config": b.config,
                "body_masses_kg": masses,
                "joints": biomim_sim_biped::JOINTS,
                "bodies": b.state().bodies,
                "total_mass_kg": b.total_mass(),
                "note": "Y up, X forward, Z left; bodies are boxes/capsules as in sim/biped/src/lib.rs; joints are revolute with PD motors tau = clamp(k (q* - q) - c qdot, +-tau_max)",
            });
            std::fs::write(&out, serde_json::to_vec_pretty(&v)?).map_err(|e| anyhow!("write {}: {e}", out.display()))?;
            eprintln!("wrote {}", out.display());
            Ok(0)
        }
        BenchCmd::Distributed { workers, generations, population, compare, no_baseline, batch_size, in_flight, repeats } => {
            bench_distributed(workers, generations, population, compare, no_baseline, batch_size, in_flight, repeats).await
        }
    }
}

/// Runs the fit's current step to its end on this thread; (best error, evaluations, seconds).
fn run_one_step(mut fit: StagedFit) -> Result<(f64, u64, f64)> {
    let start_pos = fit.step_index();
    let mut ev = Evaluator::new(fit.problem())?;
    let e0 = fit.evaluations();
    let t0 = Instant::now();
    loop {
        for i in fit.pending() {
            let e = ev.error(&fit.values(fit.genome(i)))?;
            fit.record(i, e);
        }
        if let Advance::StepDone { step_index, result, .. } = fit.advance() {
            if step_index == start_pos {
                return Ok((result.best_error, fit.evaluations() - e0, t0.elapsed().as_secs_f64()));
            }
        }
    }
}

fn bench_eval(seconds: f64) -> Result<u8> {
    // Wall-clock seconds per step; an hour is more than any measurement needs.
    crate::flags::seconds_up_to("--seconds", seconds, 3600.0)?;
    let c = paper_fit_config(1, 1, false)?;
    let s = c.settings;
    let sim = s.transient_s + c.targets.period_s * s.cycles as f64;
    println!(
        "CPG evaluations per second, one thread; each evaluation integrates {sim} s of simulated time with RK4 at dt = {} s ({} steps) and scores it",
        s.dt_s,
        (sim / s.dt_s).round()
    );
    println!("{:<6} {:>8} {:>8} {:>12} {:>14}", "step", "neurons", "weights", "evals/s", "us/eval");
    for step in StepId::ALL {
        let fit = fit_at(step, 64, 1, 3)?;
        let mut ev = Evaluator::new(fit.problem())?;
        // Genomes near a working network: the evaluations the GA spends most of its time on are
        // of oscillating networks, which run the whole window.
        let genomes: Vec<Genome> = (0..64).map(|i| fit.genome(i).clone()).collect();
        let values: Vec<Vec<f64>> = genomes.iter().map(|g| fit.values(g)).collect();
        let (neurons, weights) = {
            let p = ev.params_for(&values[0]);
            let cpg = biomim_cpg::BipedCpg::new(&p, &ev.plan.joints, &fit.problem().structure, &fit.problem().settings)?;
            (cpg.net.len(), cpg.net.weight_count())
        };
        let mut n = 0u64;
        let mut sink = 0.0;
        let t0 = Instant::now();
        while t0.elapsed().as_secs_f64() < seconds {
            for v in &values {
                sink += ev.error(v)?;
                n += 1;
            }
        }
        let dt = t0.elapsed().as_secs_f64();
        std::hint::black_box(sink);
        println!("{:<6} {:>8} {:>8} {:>12.0} {:>14.1}", step.roman(), neurons, weights, n as f64 / dt, 1e6 * dt / n as f64);
    }
    Ok(0)
}

/// The same staged fit three ways: worker processes over Zenoh, and the in-process baseline
/// (the same engine, `workers` threads evaluating directly, no bus).
async fn bench_distributed(
    workers: usize,
    generations: u32,
    population: usize,
    compare: bool,
    no_baseline: bool,
    batch_size: usize,
    in_flight: usize,
    repeats: usize,
) -> Result<u8> {
    for (flag, n) in [("--workers", workers), ("--batch-size", batch_size), ("--in-flight", in_flight), ("--repeats", repeats)] {
        crate::flags::at_least_one(flag, n)?;
    }
    let config = paper_fit_config(generations, population, compare)?;
    let steps = StagedFit::new(config.clone())?.schedule().len();
    println!("staged fit: {steps} steps x {generations} generations x {population} genomes, {workers} workers, {repeats} repeat(s)");
    let ep = free_endpoint()?;
    let session = biomim_runtime::open(&SessionOptions { mode: Mode::Peer, listen: vec![ep.clone()], connect: vec![], multicast: false }).await?;
    let children: Vec<ServiceChild> =
        (0..workers).map(|k| ServiceChild::spawn(args!["service", "ga-worker", "--instance", &format!("bench-{k}"), "--connect", &ep])).collect::<Result<_>>()?;
    // Wait until every worker process is alive.
    let t_wait = Instant::now();
    loop {
        let n = biomim_runtime::live_instances(&session, Duration::from_millis(500)).await?.iter().filter(|(s, i)| s == service::GA_WORKER && i.starts_with("bench-")).count();
        if n == workers {
            break;
        }
        if t_wait.elapsed() > Duration::from_secs(30) {
            return Err(anyhow!("only {n} of {workers} worker processes came up"));
        }
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
    let dir = std::env::temp_dir().join(format!("biomim-bench-{}", std::process::id()));
    let ctx = ServiceCtx::start(&session, service::GA_COORDINATOR, "bench").await?;
    // Baseline and bus run alternate, so that the machine's noise falls on both alike; the
    // figure is the median of the per-pair ratios.
    let mut ratios = Vec::new();
    for r in 0..repeats {
        let baseline = if no_baseline {
            None
        } else {
            let t0 = Instant::now();
            let (err, evals) = in_process_fit(config.clone(), workers)?;
            let secs = t0.elapsed().as_secs_f64();
            println!("in-process ({workers} threads, no bus): {secs:.2} s, {evals} evaluations, {:.0}/s, final error {err:.4}", evals as f64 / secs);
            Some((secs, err))
        };
        let run_dir = dir.join(format!("run-{r}"));
        std::fs::create_dir_all(&run_dir)?;
        let opts = CoordinatorOptions {
            run_id: format!("bench-{r}"),
            run_dir,
            batch_size,
            batch_timeout: Duration::from_secs(60),
            in_flight: in_flight.max(1),
            worker_wait: Duration::from_secs(30),
        };
        let t0 = Instant::now();
        let outcome = run_coordinator(&ctx, StagedFit::new(config.clone())?, &opts, Shutdown::new()).await;
        let secs = t0.elapsed().as_secs_f64();
        let o = outcome?;
        let evals = o.summary.evaluations;
        println!("{workers} worker processes over Zenoh: {secs:.2} s, {evals} evaluations, {:.0}/s, final error {:.4}", evals as f64 / secs, o.summary.final_error);
        if let Some((bsecs, berr)) = baseline {
            if berr != o.summary.final_error {
                return Err(anyhow!("final errors differ: in-process {berr}, distributed {}", o.summary.final_error));
            }
            println!("throughput ratio (over Zenoh / in-process): {:.3}; final errors identical: {berr:.6}", bsecs / secs);
            ratios.push(bsecs / secs);
        }
    }
    drop(children);
    drop(ctx);
    session.close().await.map_err(|e| anyhow!("close: {e}"))?;
    let _ = std::fs::remove_dir_all(&dir);
    if ratios.len() > 1 {
        ratios.sort_by(f64::total_cmp);
        let list: Vec<String> = ratios.iter().map(|r| format!("{r:.2}")).collect();
        println!("ratio over {} pairs: median {:.3} (sorted: {})", ratios.len(), ratios[ratios.len() / 2], list.join(", "));
    }
    Ok(0)
}

/// The staged fit with `threads` threads evaluating each generation's genomes directly.
pub fn in_process_fit(config: FitConfig, threads: usize) -> Result<(f64, u64)> {
    let mut fit = StagedFit::new(config)?;
    let threads = threads.max(1);
    let mut pos = usize::MAX;
    let mut evs: Vec<Evaluator> = Vec::new();
    while !fit.is_finished() {
        if fit.step_index() != pos {
            pos = fit.step_index();
            evs = (0..threads).map(|_| Evaluator::new(fit.problem())).collect::<Result<_, _>>()?;
        }
        let pending = fit.pending();
        let values: Vec<Vec<f64>> = pending.iter().map(|&i| fit.values(fit.genome(i))).collect();
        let chunk = values.len().div_ceil(threads).max(1);
        let results: Vec<Vec<f64>> = std::thread::scope(|s| {
            let hs: Vec<_> = evs
                .iter_mut()
                .zip(values.chunks(chunk))
                .map(|(ev, part)| s.spawn(move || part.iter().map(|v| ev.error(v).unwrap_or(biomim_ga::WORST_ERROR)).collect::<Vec<_>>()))
                .collect();
            hs.into_iter().map(|h| h.join().map_err(|_| anyhow!("an evaluation thread panicked"))).collect::<Result<_>>()
        })?;
        for (&i, e) in pending.iter().zip(results.into_iter().flatten()) {
            fit.record(i, e);
        }
        fit.advance();
    }
    let last = fit.results().last().ok_or_else(|| anyhow!("no step ran"))?;
    Ok((last.best_error, fit.evaluations()))
}

async fn bench_walk(from: &std::path::Path, seconds: f64, repeats: usize, spin_us: u64, in_flight: usize, physics_only: bool) -> Result<u8> {
    biomim_physics::service::check_in_flight(in_flight)?;
    crate::flags::at_least_one("--repeats", repeats)?;
    crate::flags::seconds_up_to("--seconds", seconds, biomim_physics::walk::MAX_TRIAL_S)?;
    let setup = crate::walk_cmd::setup_from_run(from)?;
    // Closed loop: walk trials, restarted after falls, until `seconds` of simulated time.
    let mut trial = setup.trial(Some(seconds))?;
    trial.biped.initial_speed = setup.tuning.initial_speed;
    // Physics alone: the experiment's biped (mode, joints, solver iterations) standing on zero
    // targets; every step is counted whether it stands or not.
    let cfg = standing_config(&trial.biped);
    let mut b = biomim_sim_biped::Biped::new(cfg.clone())?;
    let ticks = (seconds / cfg.tick_s()).round() as u64;
    // Whether it stays up: the pelvis height after each tick (one body's position, against the
    // tick's physics steps); the figure counts every step either way, but a fallen biped has
    // other contacts to solve.
    let start = b.pelvis_height_m();
    let mut fell_at = None;
    let t0 = Instant::now();
    for k in 0..ticks {
        b.step();
        if fell_at.is_none() && b.pelvis_height_m() < 0.5 * start {
            fell_at = Some((k + 1) as f64 * cfg.tick_s());
        }
    }
    let phys_s = t0.elapsed().as_secs_f64();
    let steps = ticks * cfg.substeps as u64;
    println!(
        "biped physics, in-process: {:.0} steps/s (dt {} s, {} bodies, {:?} mode, {:?} joints, {} solver iterations × {} PGS sweeps, {} stabilization sweep(s), friction solved {}), real-time factor {:.1}",
        steps as f64 / phys_s,
        cfg.dt_s,
        b.state().bodies.len(),
        cfg.mode,
        cfg.joint_kind,
        cfg.solver_iterations,
        cfg.pgs_iterations,
        cfg.stabilization_iterations,
        biomim_sim_biped::friction_solved(cfg.friction_in_bias_pass, cfg.stabilization_iterations),
        seconds / phys_s
    );
    // Its own line, after the rate's (the MuJoCo script reads our CPU time when that one appears).
    let standing = fell_at.map_or("stays up".to_string(), |t| format!("falls at {t:.1} s"));
    println!("biped standing on zero targets for {seconds} s: it {standing}");
    let ctl = setup.controller();
    if physics_only {
        let rate = in_process_rate(&ctl, &trial, seconds)?;
        println!("closed loop in-process: {rate:.0} control ticks/s ({:.0} µs/tick)", 1e6 / rate);
        return Ok(0);
    }
    // Lockstep over Zenoh with the controller in another process.
    let ep = free_endpoint()?;
    let child = ServiceChild::spawn(args!["service", "cpg-controller", "--from", from, "--listen", &ep, "--instance", "bench-cpg"])?;
    let session = biomim_runtime::open(&SessionOptions { mode: Mode::Peer, listen: vec![], connect: vec![ep], multicast: false }).await?;
    let ctx = ServiceCtx::start(&session, biomim_protocol::physics::PHYSICS, "bench").await?;
    use biomim_protocol::lockstep::LockstepCodec;
    let opts_in = |codec: LockstepCodec| {
        move |run_id: String| biomim_physics::service::PhysicsOptions {
            run_id,
            controller: "bench-cpg".into(),
            deadline: Duration::from_secs(5),
            controller_wait: Duration::from_secs(30),
            spin: Duration::from_micros(spin_us),
            codec,
        }
    };
    let opts = opts_in(LockstepCodec::Binary);
    let opts_json = opts_in(LockstepCodec::Json);
    let mut k = 0;
    let mut ratios = Vec::new();
    // Warm-up, not measured: the controller process's first trial (connection set-up, page
    // faults, caches) ran 0.12–0.15 of in-process against 0.27–0.61 for the later ones.
    let mut warm_trial = trial.clone();
    warm_trial.duration_s = warm_trial.duration_s.min(1.0);
    biomim_physics::service::run_physics(&ctx, &warm_trial, &opts("bench-warm-up".into()), Shutdown::new()).await?;
    // In-process and bus runs alternate, so that the machine's noise falls on both alike.
    // Two in-process baselines: the experiment's own loop (`biomim walk`: state and targets
    // handed over as structs), the ratio's; and the same with both passed through JSON, shown
    // for what encoding costs. Over the bus: the default binary lockstep frames, the same with
    // JSON ticks (`--lockstep-codec json`), and the binary with the full state watched.
    let (mut json_ratios, mut json_us, mut watched_ratios, mut bus_json_ratios) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    let mut many_ratios = Vec::new();
    for _ in 0..repeats {
        let in_rate = in_process_rate(&ctl, &trial, seconds)?;
        let t0 = Instant::now();
        let mut n_json = 0usize;
        while (n_json as f64) * cfg.tick_s() < seconds {
            let (_, traj) = biomim_physics::service::in_process_trajectory(&ctl, &trial, "bench", Some(LockstepCodec::Json))?;
            n_json += traj.len();
        }
        let json_rate = n_json as f64 / t0.elapsed().as_secs_f64();
        let t0 = Instant::now();
        let (n_bus, mut misses, mut rtt, mut local) = bus_ticks(&ctx, &trial, &opts, seconds, &mut k).await?;
        let bus_rate = n_bus as f64 / t0.elapsed().as_secs_f64();
        let t0 = Instant::now();
        let (n_bus_json, json_misses, mut rtt_json, mut local_json) = bus_ticks(&ctx, &trial, &opts_json, seconds, &mut k).await?;
        misses += json_misses;
        let bus_json_rate = n_bus_json as f64 / t0.elapsed().as_secs_f64();
        // The same with someone watching (a subscriber to the full state, as a dashboard is):
        // the simulator then encodes and puts the 2.4 KB state every tick too.
        let seen = std::sync::Arc::new(std::sync::atomic::AtomicU64::new(0));
        let s2 = seen.clone();
        let watcher = session
            .declare_subscriber(biomim_protocol::physics::walker_state("bench", "*"))
            .callback(move |_| {
                s2.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
            })
            .await
            .map_err(|e| anyhow!("state subscriber: {e}"))?;
        let t0 = Instant::now();
        let (n_watched, watched_misses, _, _) = bus_ticks(&ctx, &trial, &opts, seconds, &mut k).await?;
        misses += watched_misses;
        let watched_rate = n_watched as f64 / t0.elapsed().as_secs_f64();
        drop(watcher);
        let seen = seen.load(std::sync::atomic::Ordering::Relaxed);
        if seen < n_watched {
            return Err(anyhow!("the watcher saw {seen} states of {n_watched} ticks"));
        }
        watched_ratios.push(watched_rate / in_rate);
        // Walkers in flight: the aggregate rate of `in_flight` copies of the trial at once.
        let many = if in_flight > 1 {
            let t0 = Instant::now();
            let (n, m) = bus_ticks_many(&ctx, &trial, &opts, seconds, in_flight, &mut k).await?;
            misses += m;
            let rate = n as f64 / t0.elapsed().as_secs_f64();
            many_ratios.push(rate / in_rate);
            format!("; {in_flight} walkers in flight: {rate:.0} ticks/s, ratio {:.3}", rate / in_rate)
        } else {
            String::new()
        };
        let med = |v: &mut Vec<f64>| {
            v.sort_by(f64::total_cmp);
            v.get(v.len() / 2).copied().unwrap_or(f64::NAN)
        };
        println!(
            "closed loop in-process: {in_rate:.0} control ticks/s ({:.0} µs/tick; through JSON {:.0} µs/tick); controller in another process over Zenoh: {bus_rate:.0} ticks/s ({misses} misses; median round trip {:.0} µs, simulator's own work {:.0} µs/tick); ratio {:.3} (to the JSON loop {:.3}); JSON ticks: {bus_json_rate:.0} ticks/s (round trip {:.0} µs, own work {:.0} µs), ratio {:.3}; watched: {watched_rate:.0} ticks/s, ratio {:.3}{many}",
            1e6 / in_rate,
            1e6 / json_rate,
            med(&mut rtt),
            med(&mut local),
            bus_rate / in_rate,
            bus_rate / json_rate,
            med(&mut rtt_json),
            med(&mut local_json),
            bus_json_rate / in_rate,
            watched_rate / in_rate
        );
        ratios.push(bus_rate / in_rate);
        bus_json_ratios.push(bus_json_rate / in_rate);
        json_ratios.push(bus_rate / json_rate);
        json_us.push(1e6 / json_rate - 1e6 / in_rate);
    }
    drop(child);
    drop(ctx);
    session.close().await.map_err(|e| anyhow!("close: {e}"))?;
    ratios.sort_by(f64::total_cmp);
    json_ratios.sort_by(f64::total_cmp);
    json_us.sort_by(f64::total_cmp);
    watched_ratios.sort_by(f64::total_cmp);
    bus_json_ratios.sort_by(f64::total_cmp);
    many_ratios.sort_by(f64::total_cmp);
    let many = match many_ratios.len() {
        0 => String::new(),
        n => format!("; {in_flight} walkers in flight (aggregate ticks/s): {:.3} (range {:.3}–{:.3})", many_ratios[n / 2], many_ratios[0], many_ratios[n - 1]),
    };
    println!(
        "ratio (over Zenoh / in-process), median of {}: {:.3} (range {:.3}–{:.3}; reply polling {spin_us} µs; binary lockstep frames); with JSON ticks: {:.3}; to the in-process loop through JSON: {:.3} (JSON both ways costs {:.0} µs/tick in-process); with the state watched: {:.3}{many}",
        ratios.len(),
        ratios[ratios.len() / 2],
        ratios[0],
        ratios[ratios.len() - 1],
        bus_json_ratios[bus_json_ratios.len() / 2],
        json_ratios[json_ratios.len() / 2],
        json_us[json_us.len() / 2],
        watched_ratios[watched_ratios.len() / 2]
    );
    Ok(0)
}

/// The biped that `bench walk` stands on zero targets (and `bench export-biped --from` exports):
/// the experiment's mode, joints, solver settings and time step on the sim crate's defaults
/// otherwise (straight legs, standing still, flat ground).
fn standing_config(t: &biomim_sim_biped::BipedConfig) -> biomim_sim_biped::BipedConfig {
    // The run's joints (hip rotation among them) and solver, at the default posture and gains.
    biomim_sim_biped::BipedConfig {
        mode: t.mode,
        joint_kind: t.joint_kind,
        solver_iterations: t.solver_iterations,
        pgs_iterations: t.pgs_iterations,
        friction_in_bias_pass: t.friction_in_bias_pass,
        stabilization_iterations: t.stabilization_iterations,
        dt_s: t.dt_s,
        substeps: t.substeps,
        hip_rotation: t.hip_rotation.map(|_| biomim_sim_biped::JointSpec::rotation_default()),
        ..Default::default()
    }
}

/// Control ticks per second of the experiment's in-process loop ([`biomim_physics::walk::run_trial`],
/// what `biomim walk` runs: the controller reads the simulator's state message as a struct),
/// trials walked (restarted after falls) until `seconds` of simulated time.
fn in_process_rate(setup: &biomim_physics::service::ControllerSetup, trial: &biomim_physics::walk::TrialConfig, seconds: f64) -> Result<f64> {
    let t0 = Instant::now();
    let mut n = 0usize;
    while (n as f64) * trial.biped.tick_s() < seconds {
        biomim_physics::walk::run_trial(&setup.params, &setup.structure, &setup.settings, trial, "bench", |_, _| n += 1).map_err(|e| anyhow!(e))?;
    }
    Ok(n as f64 / t0.elapsed().as_secs_f64())
}

/// Lockstep trials over the bus until `seconds` of simulated time: (ticks, deadline misses,
/// the trials' median round trips and own-work medians, µs). `k` numbers the runs.
async fn bus_ticks(
    ctx: &ServiceCtx,
    trial: &biomim_physics::walk::TrialConfig,
    opts: &impl Fn(String) -> biomim_physics::service::PhysicsOptions,
    seconds: f64,
    k: &mut u64,
) -> Result<(u64, u64, Vec<f64>, Vec<f64>)> {
    let (mut ticks, mut misses, mut rtt, mut local) = (0u64, 0u64, Vec::new(), Vec::new());
    while (ticks as f64) * trial.biped.tick_s() < seconds {
        *k += 1;
        let o = biomim_physics::service::run_physics(ctx, trial, &opts(format!("bench-{k}")), Shutdown::new()).await?;
        ticks += o.ticks;
        misses += o.deadline_misses;
        rtt.push(o.round_trip_us[0]);
        local.push(o.local_us);
    }
    Ok((ticks, misses, rtt, local))
}

/// Batches of `in_flight` copies of the trial walked at once over the bus until each copy has
/// `seconds` of simulated time: (ticks of all, deadline misses). The copies' trajectories must
/// all be the same (walkers in flight walk as they do alone; `tests/walking.rs` checks them
/// against the in-process walk).
async fn bus_ticks_many(
    ctx: &ServiceCtx,
    trial: &biomim_physics::walk::TrialConfig,
    opts: &impl Fn(String) -> biomim_physics::service::PhysicsOptions,
    seconds: f64,
    in_flight: usize,
    k: &mut u64,
) -> Result<(u64, u64)> {
    let (mut ticks, mut misses, mut per_copy) = (0u64, 0u64, 0u64);
    while (per_copy as f64) * trial.biped.tick_s() < seconds {
        let batch: Vec<biomim_physics::service::LockstepTrial> = (0..in_flight)
            .map(|_| {
                *k += 1;
                biomim_physics::service::LockstepTrial { run_id: format!("bench-{k}"), trial: trial.clone() }
            })
            .collect();
        let out = biomim_physics::service::run_physics_many(ctx, &batch, &opts("bench".into()), in_flight, None, Shutdown::new()).await?;
        for o in &out {
            if o.trajectory != out[0].trajectory {
                return Err(anyhow!("walkers in flight walked apart: copies of one trial gave different trajectories"));
            }
            ticks += o.ticks;
            misses += o.deadline_misses;
        }
        per_copy += out[0].ticks;
    }
    Ok((ticks, misses))
}

async fn bench_navigate(map: &std::path::Path, world: &str, steps: u64) -> Result<u8> {
    use biomim_som::navigation::{builtin_world, Navigator};
    let make_world = || builtin_world(world, 1).map_err(|e| anyhow!("{e}"));
    let mut nav = Navigator::from_map_file(map).map_err(|e| anyhow!("{e}"))?;
    let mut w = make_world()?;
    let t0 = Instant::now();
    biomim_som::navigation::lockstep(&mut w, &mut nav, "bench", steps).map_err(|e| anyhow!("{e}"))?;
    let in_rate = steps as f64 / t0.elapsed().as_secs_f64();
    println!("navigation, pure lockstep loop in-process (messages through JSON): {in_rate:.0} ticks/s");
    let ep = free_endpoint()?;
    let child = ServiceChild::spawn(args!["service", "som-navigator", "--map", map, "--listen", &ep, "--instance", "bench-nav"])?;
    let session = biomim_runtime::open(&SessionOptions { mode: Mode::Peer, listen: vec![], connect: vec![ep], multicast: false }).await?;
    let ctx = ServiceCtx::start(&session, biomim_protocol::som::SONAR_WORLD, "bench").await?;
    let mut w = make_world()?;
    let opts = biomim_som::service::WorldOptions {
        run_id: "bench".into(),
        navigator: "bench-nav".into(),
        deadline: Duration::from_secs(5),
        steps,
        navigator_wait: Duration::from_secs(30),
    };
    let t0 = Instant::now();
    let o = biomim_som::service::run_sonar_world(&ctx, &mut w, &opts, Shutdown::new()).await;
    let bus_rate = steps as f64 / t0.elapsed().as_secs_f64();
    drop(child);
    drop(ctx);
    session.close().await.map_err(|e| anyhow!("close: {e}"))?;
    let o = o?;
    println!("navigation, navigator in another process over Zenoh: {bus_rate:.0} ticks/s ({} misses)", o.deadline_misses);
    println!("ratio (over Zenoh / in-process): {:.3}", bus_rate / in_rate);
    Ok(0)
}
