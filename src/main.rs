//! `biomim`: the experiment system's one binary.
//!
//! - `biomim run [EXPERIMENT]`: the main job, every service in one process.
//! - `biomim service NAME`: one service in its own process (same code).
//! - `biomim router`: a Zenoh router, for services on several hosts.
//! - `biomim status`: a table of every live service.
//! - `biomim bench …`: benchmarks (figures in the README).

mod bench;
mod experiment;
mod flags;
mod runs;
mod walk_cmd;

use anyhow::{anyhow, Context, Result};
use biomim_dashboards::rerun_bridge::run_ga_dashboard;
use biomim_dashboards::{GaDashboard, RerunTarget};
use biomim_ga::engine::StagedFit;
use biomim_ga::service::{run_coordinator, run_worker, CoordinatorOptions, FitOutcome, WorkerOptions};
use biomim_protocol::keys::service;
use biomim_runtime::{Mode, ServiceCtx, SessionOptions, Shutdown};
use clap::{Args, Parser, Subcommand};
use experiment::Experiment;
use std::path::PathBuf;
use std::time::Duration;

#[derive(Parser)]
#[command(name = "biomim", version, about = "Biomimetic motor-intelligence experiments over Zenoh")]
struct Cli {
    #[command(subcommand)]
    cmd: Cmd,
}

#[derive(Subcommand)]
enum Cmd {
    /// Run the experiments, every service in this process (default: the paper's, embedded).
    Run(RunArgs),
    /// Run one service in its own process.
    Service {
        #[command(subcommand)]
        which: ServiceCmd,
    },
    /// A Zenoh router for services on several hosts.
    Router {
        /// Endpoints to listen on.
        #[arg(long, default_value = "tcp/127.0.0.1:7447")]
        listen: Vec<String>,
        /// Routers or peers to connect to.
        #[arg(long)]
        connect: Vec<String>,
        #[arg(long)]
        multicast: bool,
    },
    /// Print a table of every live service, from their status queries.
    Status {
        #[command(flatten)]
        session: SessionArgs,
        /// How long to wait for answers, in seconds (at most 60).
        #[arg(long, default_value_t = 2.0, allow_negative_numbers = true)]
        timeout: f64,
        /// Print the statuses as JSON instead of a table.
        #[arg(long)]
        json: bool,
    },
    /// The SOM navigation experiment (paper section II): teaching data, the 40×40 SOR map,
    /// navigation on training maps, test maps and the pool, against the rule and a Braitenberg
    /// vehicle; writes report.md and figures.
    Navigate {
        /// Experiment file whose [navigation] section to use (default: the embedded paper.toml).
        experiment: Option<PathBuf>,
        /// Output folder (default: runs/<UTC time>-navigation).
        #[arg(long)]
        out: Option<PathBuf>,
        #[arg(long)]
        seed: Option<u64>,
        /// Steps per trial (default 10,000).
        #[arg(long)]
        steps: Option<u64>,
        /// Trials per map and controller (default 5).
        #[arg(long)]
        trials: Option<usize>,
        /// Steps of the replay per test map into navigation.rrd (default 2,000; 0: none).
        #[arg(long)]
        replay_steps: Option<u64>,
        #[arg(long, default_value = "runs")]
        runs_dir: PathBuf,
    },
    /// The TOPS experiment (paper section III): TOPS(0), TOPS(5), MCTC, MTC, MJ and MV on the
    /// moving-target task, with Monte Carlo execution; writes tops.md, tops.json and Fig. 6.
    Plan {
        /// Output folder (default: runs/<UTC time>-tops).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Monte Carlo rollouts per plan.
        #[arg(long, default_value_t = 10_000)]
        rollouts: u32,
        #[arg(long, default_value = "runs")]
        runs_dir: PathBuf,
    },
    /// The walking experiment on a GA run's result (default: the newest run in runs/).
    Walk {
        run_dir: Option<PathBuf>,
        /// Trial length in simulated seconds (default: the run's config, walk.trial_s).
        #[arg(long, allow_negative_numbers = true)]
        seconds: Option<f64>,
        #[arg(long, default_value = "runs")]
        runs_dir: PathBuf,
        /// Only run the trial with feedback and write it tick by tick to this CSV file.
        #[arg(long)]
        trace: Option<PathBuf>,
        /// The traced trial's slope, degrees (uphill positive; it starts 2 m ahead).
        #[arg(long, default_value_t = 0.0, requires = "trace", allow_negative_numbers = true)]
        slope: f64,
        /// The traced trial's start speed × this (1: the tuned speed; 0.98 and 1.02 are the
        /// experiment's ±2 % trials).
        #[arg(long, default_value_t = 1.0, requires = "trace", allow_negative_numbers = true)]
        speed_scale: f64,
        /// The ground's half width across the walk, m (default: the run's
        /// `walk.ground_half_width_m`, the world step (vi) scored its genomes in; 20 in every run
        /// so far). A walk that drifts this far sideways steps off its edge.
        #[arg(long, allow_negative_numbers = true)]
        ground_half_width: Option<f64>,
        /// Start speeds in the start-speed sweep, spread evenly over ±1.75 % of the tuned one
        /// (default 8: every 0.5 %). More give a steadier share of starts that walk.
        #[arg(long)]
        sweep: Option<usize>,
        /// The slope trials' angles, degrees, uphill positive, each within ±30 (e.g.
        /// `-6,-5,-4,-3,-2,-1,1,2,3,4,5,6`), instead of the run's `walk.slopes_deg` and its slope
        /// sweep (`walk.slope_sweep`; `--slope-sweep N` sweeps across these); walk.md says so.
        /// Each slope starts 2 m ahead.
        #[arg(long, value_delimiter = ',', value_name = "DEG,...", allow_hyphen_values = true)]
        slopes: Option<Vec<f64>>,
        /// Walk onto N slopes spread evenly across the slope trials' range (the midpoints of N
        /// equal steps from the least to the greatest of `walk.slopes_deg` or `--slopes`; 48 over
        /// the report's ±6°: every 0.25° from −5.875°), and report how many walk the whole
        /// trial, with a 95 % interval and the ones that do not, instead of the run's
        /// `walk.slope_sweep` (0: none).
        #[arg(long, value_name = "N")]
        slope_sweep: Option<usize>,
        /// Give the free biped hip rotation joints and the controller a heading servo with these
        /// gains: the share (0 to 1) of the way to the wanted heading the hips turn, rad of
        /// stance-hip rotation per rad/s of turning, and rad of wanted heading per m off the
        /// walk's line (e.g. `0.5,0.05,0.3`). For trying the
        /// servo on a run tuned without it; walk.md says so. A run with `walk.hip_rotation`
        /// has both already, its gains from step (vi).
        #[arg(long, value_delimiter = ',', value_name = "YAW,YAW_RATE,STEER")]
        heading_servo: Option<Vec<f64>>,
        /// The touch feed's gains into the hip, knee and ankle oscillators, each in [0, 10]
        /// (e.g. `0.38,0,0.85`), instead of step (vi)'s: for asking what the feed does to the
        /// gait; walk.md says so.
        #[arg(long, value_delimiter = ',', value_name = "HIP,KNEE,ANKLE")]
        feed_gains: Option<Vec<f64>>,
        /// The knees' amplitude and stiffness factors, each in [0.1, 5], on top of the shared
        /// amplitude and stiffness (e.g. `1.4,1.5`), instead of the run's (step (vi)'s knee genes
        /// with `walk.knee_genes`, else 1), and optionally degrees of flexion added to both
        /// knees' targets, in [-30, 30] (e.g. `1,1,10`; else 0): for asking what higher knees
        /// do; walk.md says so.
        #[arg(long, value_delimiter = ',', value_name = "AMPLITUDE,STIFFNESS[,OFFSET_DEG]", allow_negative_numbers = true)]
        knees: Option<Vec<f64>>,
        /// The touch feed's rule at the loaded knee and ankle, `extend` (Taga's), `phased` (by
        /// support, as the gait data's stance) or `phased_knee` (the knee alone phased), instead
        /// of the run's `walk.stance_feed`: for asking what the rule does to a walker tuned under
        /// another; walk.md says so.
        #[arg(long, value_name = "extend|phased|phased_knee")]
        stance_feed: Option<biomim_protocol::ga::StanceFeed>,
        /// When the controller sets each leg's knee and ankle oscillators (`touchdown`,
        /// `toe_off`) or its knee alone (`touchdown_knee`, `toe_off_knee`, and
        /// `toe_off_knee_right_hip`, both legs' phase read off the right hip) back in step with
        /// its hip, or the knee alone at toe-off to where its own swing flexion starts
        /// (`toe_off_knee_swing_start`), or `none`, instead of the run's `walk.phase_reset`: for
        /// asking what phase resetting does to a walker; walk.md says so.
        #[arg(long, value_name = "none|touchdown|touchdown_knee|toe_off|toe_off_knee|toe_off_knee_right_hip|toe_off_knee_swing_start")]
        phase_reset: Option<biomim_protocol::ga::PhaseReset>,
        /// The controller's slope lean, rad of the torso servo's lean per rad of the slope it
        /// senses (uphill positive; 0: none), within ±5, instead of the run's `walk.slope_lean`:
        /// for trying it on a walker tuned without it; walk.md says so.
        #[arg(long, value_name = "K", allow_negative_numbers = true)]
        slope_lean: Option<f64>,
        /// Walk on rapier's friction solved in every Gauss–Seidel sweep (true) or in the
        /// stabilization sweep only (false, rapier's default) instead of the run's
        /// `walk.friction_in_bias_pass`: for trying a walker on the contact solver it was not
        /// tuned on; walk.md says so.
        #[arg(long, value_name = "true|false", action = clap::ArgAction::Set)]
        friction_in_bias_pass: Option<bool>,
        /// rapier's stabilization sweeps per solver iteration (0 to 50) instead of the run's
        /// `walk.stabilization_iterations`; walk.md says so.
        #[arg(long, value_name = "N")]
        stabilization_iterations: Option<u32>,
        /// Walk nothing: print what the run's CPG commands without the body instead (under the
        /// walker's tuning, fed sensors at rest for 10 s after a 5 s warm-up): each leg joint's
        /// range of targets, the rhythm's period, and how far each knee and ankle runs behind
        /// its hip beyond the gait data's timing (docs/walker.md, "The walk against the gait data").
        #[arg(long, conflicts_with_all = ["trace", "over_bus"])]
        at_rest: bool,
        /// Walk step (vi)'s best genome so far from the run's checkpoint.json: a run still in
        /// step (vi), going or stopped (the last ended generation's best, which the GA carries
        /// into the next as its first elite). The report goes to `--out`, not into the run's
        /// own files.
        #[arg(long)]
        best_so_far: bool,
        /// Walk this step-(vi) genome (hex, e.g. one of results.json's or checkpoint.json's hall
        /// of fame) instead of the run's best, on the run's network and config; walk.md says so.
        #[arg(long)]
        genome: Option<String>,
        /// Where the report goes (default: the run folder; with `--best-so-far`,
        /// RUN/best-so-far-generation-N; with `--genome HEX`, RUN/genome-<its first 8 digits>).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Walk the trials through the physics simulator and CPG controller services over Zenoh
        /// (in this process, as `biomim run` does) instead of the in-process loop: the same
        /// report, bit for bit.
        #[arg(long)]
        over_bus: bool,
        /// With `--over-bus`: walkers in flight at once per controller (1 to 64).
        #[arg(long, default_value_t = biomim_physics::service::DEFAULT_IN_FLIGHT)]
        in_flight: usize,
        #[command(flatten)]
        session: SessionArgs,
    },
    /// Benchmarks (see the README for the figures).
    Bench {
        #[command(subcommand)]
        which: bench::BenchCmd,
    },
}

#[derive(Subcommand)]
enum ServiceCmd {
    /// A GA worker: answers evaluation batches.
    GaWorker {
        #[command(flatten)]
        session: SessionArgs,
        /// Instance name (unique on the network). Default: `w-<pid>`.
        #[arg(long)]
        instance: Option<String>,
        /// Fault injection for tests: abort on receiving batch N + 1.
        #[arg(long, hide = true)]
        crash_after_batches: Option<u64>,
        /// Fault injection for tests: take batch N + 1 and later ones and never answer them.
        #[arg(long, hide = true)]
        stall_after_batches: Option<u64>,
        /// Fault injection for tests: sleep this many ms per genome before each batch.
        #[arg(long, hide = true)]
        delay_per_genome_ms: Option<u64>,
        /// Fault injection for tests: answer batch N + 1 and later ones with errors of −1.
        #[arg(long, hide = true)]
        negative_errors_after_batches: Option<u64>,
    },
    /// The GA coordinator: runs the staged fit with the workers it finds.
    GaCoordinator {
        #[command(flatten)]
        session: SessionArgs,
        #[command(flatten)]
        fit: FitArgs,
        #[arg(long)]
        instance: Option<String>,
    },
    /// The physics simulator: walks the biped in lockstep with a CPG controller.
    Physics {
        #[command(flatten)]
        session: SessionArgs,
        /// The GA run folder whose result (and step (vi) tuning) the trial uses.
        #[arg(long)]
        from: PathBuf,
        /// The controller instance to tick.
        #[arg(long, default_value = "cpg")]
        controller: String,
        /// Also run that controller in this process (one process, still over the bus).
        #[arg(long)]
        local_controller: bool,
        /// Per-tick deadline for the controller's reply, ms.
        #[arg(long, default_value_t = 2000)]
        deadline_ms: u64,
        /// Poll for each reply this long before sleeping on it, µs (0: never poll). Polling saves
        /// a thread wake-up per tick at the price of a busy core while the controller answers.
        #[arg(long, default_value_t = biomim_physics::service::DEFAULT_SPIN_US)]
        spin_us: u64,
        /// How the ticks go to the controller: `binary` (lockstep frames, every f64 exact) or
        /// `json` (enveloped JSON, readable with `zenoh subscribe`; serde_json may change a last
        /// digit, so the walk can differ from `biomim walk`'s). Answers are read in either.
        #[arg(long, default_value = "binary")]
        lockstep_codec: biomim_protocol::lockstep::LockstepCodec,
        /// Trial length, simulated s (default: the run's walk.trial_s).
        #[arg(long, allow_negative_numbers = true)]
        seconds: Option<f64>,
        /// Write the outcome (metrics, misses, trajectory) as JSON here.
        #[arg(long)]
        out: Option<PathBuf>,
        /// Also compute the trial in-process (no bus) and write that trajectory here.
        #[arg(long)]
        reference_out: Option<PathBuf>,
        /// Walk N start speeds spread over ±1.75 % of the tuned one (as `biomim walk --sweep`)
        /// instead of the one trial; `--out` and `--reference-out` then hold a list, a walk per
        /// start, and each walk's run id is the run id with `-0`, `-1`, … appended.
        #[arg(long)]
        sweep: Option<usize>,
        /// Walkers of the sweep in flight at once against the controller (1 to 64): the
        /// simulator steps one while another's state is on its way, so the sweep's ticks/s rise
        /// (`biomim bench walk --in-flight`); each walk is the one it walks alone, bit for bit.
        #[arg(long, default_value_t = biomim_physics::service::DEFAULT_IN_FLIGHT)]
        in_flight: usize,
        #[arg(long)]
        run_id: Option<String>,
        #[arg(long)]
        instance: Option<String>,
    },
    /// The CPG controller: answers the simulator's ticks with joint targets.
    CpgController {
        #[command(flatten)]
        session: SessionArgs,
        #[arg(long)]
        from: PathBuf,
        #[arg(long, default_value = "cpg")]
        instance: String,
        /// Fault injection for tests: abort on receiving tick N + 1.
        #[arg(long, hide = true)]
        crash_after_ticks: Option<u64>,
    },
    /// The SOM navigator: answers sonar readings with headings from a trained SOR map.
    SomNavigator {
        #[command(flatten)]
        session: SessionArgs,
        /// A trained map (sor_map.json of a navigation run).
        #[arg(long)]
        map: PathBuf,
        #[arg(long, default_value = "nav")]
        instance: String,
    },
    /// The physics simulator's sonar world: drives the robot in lockstep with a SOM navigator.
    SonarWorld {
        #[command(flatten)]
        session: SessionArgs,
        /// Built-in world (e.g. test_office, test_zigzag, pool), or a map file: ROS map_server
        /// .yaml, or a .png/.pgm image (the paper's convention, free black, unless --free-is-white).
        #[arg(long, default_value = "test_office")]
        world: String,
        /// A .png/.pgm map has free white and walls dark (ROS/ordinary images).
        #[arg(long)]
        free_is_white: bool,
        /// Metres per pixel of a .png/.pgm map.
        #[arg(long, default_value_t = 0.05)]
        resolution_m: f64,
        #[arg(long, default_value = "nav")]
        navigator: String,
        /// Also run a navigator with this map in this process.
        #[arg(long)]
        local_map: Option<PathBuf>,
        #[arg(long, default_value_t = 1000)]
        steps: u64,
        #[arg(long, default_value_t = 1)]
        seed: u64,
        #[arg(long, default_value_t = 2000)]
        deadline_ms: u64,
        #[arg(long)]
        out: Option<PathBuf>,
        /// Also run the pure lockstep loop (no bus) with the map and write its trajectory here.
        #[arg(long)]
        reference_out: Option<PathBuf>,
        #[arg(long)]
        reference_map: Option<PathBuf>,
        #[arg(long)]
        instance: Option<String>,
    },
    /// The TOPS planner: answers planning tasks (JSON) with trajectories and their figures.
    TopsPlanner {
        #[command(flatten)]
        session: SessionArgs,
        #[arg(long, default_value = "tops")]
        instance: String,
    },
    /// The Zenoh → Rerun bridge.
    Dashboard {
        #[command(flatten)]
        session: SessionArgs,
        /// `spawn`, `connect [URL]` or `save FILE` (repeatable).
        #[arg(long, num_args = 1..=2, action = clap::ArgAction::Append)]
        rerun: Vec<String>,
        /// Only this run's traffic.
        #[arg(long)]
        run_id: Option<String>,
        /// Exit when the run's summary arrives.
        #[arg(long)]
        until_done: bool,
        #[arg(long)]
        instance: Option<String>,
    },
}

#[derive(Args, Clone)]
struct SessionArgs {
    /// Session mode: peer (default), client (through a router) or router.
    #[arg(long, default_value = "peer")]
    mode: Mode,
    /// Endpoints to listen on, e.g. tcp/127.0.0.1:7447.
    #[arg(long)]
    listen: Vec<String>,
    /// Endpoints to connect to, e.g. tcp/127.0.0.1:7447.
    #[arg(long)]
    connect: Vec<String>,
    /// Turn multicast scouting on (off by default: it fails in containers).
    #[arg(long)]
    multicast: bool,
}

impl SessionArgs {
    fn options(&self) -> SessionOptions {
        SessionOptions { mode: self.mode, listen: self.listen.clone(), connect: self.connect.clone(), multicast: self.multicast }
    }
}

#[derive(Args, Clone)]
struct FitArgs {
    /// Experiment config (TOML). Default: the embedded experiments/paper.toml.
    experiment: Option<PathBuf>,
    /// Resume the run in this folder from its checkpoint. The run continues as its folder's
    /// config.toml says, so the flags that would make another run are refused with it.
    #[arg(long, conflicts_with_all = ["experiment", "run_dir", "runs_dir", "seed", "walk_seed", "generations", "population", "no_compare", "no_walk_step"])]
    resume: Option<PathBuf>,
    /// Folder that receives the run folder.
    #[arg(long, default_value = "runs")]
    runs_dir: PathBuf,
    /// Use exactly this run folder (created; must not hold a run already).
    #[arg(long)]
    run_dir: Option<PathBuf>,
    /// Override the config's seed.
    #[arg(long)]
    seed: Option<u64>,
    /// Step (vi)'s own seed (`walk.ga_seed`): steps (i)-(v) as the run's seed draws them, step
    /// (vi) on draws of this one.
    #[arg(long, conflicts_with = "no_walk_step")]
    walk_seed: Option<u64>,
    /// Override generations per step.
    #[arg(long)]
    generations: Option<u32>,
    /// Override the population size.
    #[arg(long)]
    population: Option<usize>,
    /// Skip the paper's structure comparisons (steps i-self and ii-bi).
    #[arg(long)]
    no_compare: bool,
    /// Skip GA step (vi) (walk tuning with physics in the loop).
    #[arg(long)]
    no_walk_step: bool,
}

#[derive(Args)]
struct RunArgs {
    #[command(flatten)]
    fit: FitArgs,
    /// Session: listens on tcp/127.0.0.1:7447 unless --listen is given, so that
    /// `zenoh --connect tcp/127.0.0.1:7447 get -s 'biomim/**'` finds it.
    #[command(flatten)]
    session: SessionArgs,
    /// In-process GA workers (default: the config's distribution.workers).
    #[arg(long)]
    workers: Option<usize>,
    /// Skip the walking experiment after the fit.
    #[arg(long)]
    no_walk: bool,
    /// Skip the SOM navigation experiment.
    #[arg(long)]
    no_navigate: bool,
    /// Skip the TOPS planning experiment.
    #[arg(long)]
    no_plan: bool,
    /// Live view: `spawn`, `connect [URL]` or `save FILE`; run.rrd is always saved.
    #[arg(long, num_args = 1..=2, action = clap::ArgAction::Append)]
    rerun: Vec<String>,
}

fn main() -> std::process::ExitCode {
    let cli = Cli::parse();
    tracing_subscriber::fmt()
        .with_env_filter(tracing_subscriber::EnvFilter::try_from_default_env().unwrap_or_else(|_| "info,zenoh=warn,zenoh_transport=warn,re_sdk=warn".into()))
        .with_writer(std::io::stderr)
        .init();
    // Zenoh panics under a current-thread runtime (NOTES.md): always multi-threaded.
    let rt = match tokio::runtime::Builder::new_multi_thread().worker_threads(2).enable_all().build() {
        Ok(rt) => rt,
        Err(e) => {
            eprintln!("error: cannot start the async runtime: {e}");
            return std::process::ExitCode::from(1);
        }
    };
    let res = rt.block_on(dispatch(cli));
    rt.shutdown_timeout(Duration::from_secs(2));
    match res {
        Ok(code) => std::process::ExitCode::from(code),
        Err(e) => {
            eprintln!("error: {e:#}");
            std::process::ExitCode::from(1)
        }
    }
}

async fn dispatch(cli: Cli) -> Result<u8> {
    match cli.cmd {
        Cmd::Run(a) => run(a).await,
        Cmd::Service { which } => service_cmd(which).await,
        Cmd::Router { listen, connect, multicast } => {
            let o = SessionOptions { mode: Mode::Router, listen, connect, multicast };
            let session = biomim_runtime::open(&o).await?;
            let shutdown = Shutdown::new();
            shutdown.on_signals();
            let ctx = ServiceCtx::start(&session, service::ROUTER, &default_instance("r")).await?;
            ctx.counters.set_work(format!("routing on {:?}", o.listen));
            eprintln!("biomim router listening on {:?}", o.listen);
            shutdown.wait().await;
            drop(ctx);
            session.close().await.map_err(|e| anyhow!("close: {e}"))?;
            Ok(0)
        }
        Cmd::Status { session, timeout, json } => {
            let s = biomim_runtime::open(&session.options()).await?;
            let t = Duration::from_secs_f64(flags::seconds_up_to("--timeout", timeout, 60.0)?);
            let alive = biomim_runtime::live_instances(&s, t).await?;
            let st = biomim_runtime::statuses(&s, t).await?;
            // A peer-mode session opens whether or not its endpoints answer (a client-mode one
            // fails to open, naming them); an empty table would then read "nothing running".
            let reached = biomim_runtime::connected_count(&s).await;
            s.close().await.map_err(|e| anyhow!("close: {e}"))?;
            if !session.connect.is_empty() && reached == 0 {
                return Err(anyhow!("no zenoh peer or router answered at --connect {:?} (is a biomim process listening there?)", session.connect));
            }
            if json {
                println!("{}", serde_json::to_string_pretty(&st)?);
            } else {
                print_status_table(&alive, &st);
            }
            Ok(0)
        }
        Cmd::Bench { which } => bench::run(which).await,
        Cmd::Plan { out, rollouts, runs_dir } => {
            let dir = match out {
                Some(d) => d,
                None => runs_dir.join(format!("{}-tops", runs::utc_stamp())),
            };
            plan(&dir, rollouts)?;
            Ok(0)
        }
        Cmd::Navigate { experiment, out, seed, steps, trials, replay_steps, runs_dir } => {
            let (exp, _, _) = Experiment::load(experiment.as_deref())?;
            let mut nav = exp.navigation;
            nav.seed = seed.unwrap_or(nav.seed);
            nav.steps = steps.unwrap_or(nav.steps);
            nav.trials_per_map = trials.unwrap_or(nav.trials_per_map);
            nav.replay_steps = replay_steps.unwrap_or(nav.replay_steps);
            let dir = match out {
                Some(d) => d,
                None => runs_dir.join(format!("{}-navigation", runs::utc_stamp())),
            };
            let session = biomim_runtime::open(&biomim_runtime::SessionOptions::default()).await?;
            navigate(&dir, &nav, &[], &session).await?;
            session.close().await.map_err(|e| anyhow!("close: {e}"))?;
            Ok(0)
        }
        Cmd::Walk {
            run_dir,
            seconds,
            runs_dir,
            trace,
            slope,
            speed_scale,
            ground_half_width,
            sweep,
            slopes,
            slope_sweep,
            heading_servo,
            feed_gains,
            knees,
            stance_feed,
            phase_reset,
            slope_lean,
            friction_in_bias_pass,
            stabilization_iterations,
            at_rest,
            best_so_far,
            genome,
            out,
            over_bus,
            in_flight,
            session,
        } => {
            if let Some(s) = seconds {
                flags::seconds_up_to("--seconds", s, biomim_physics::walk::MAX_TRIAL_S)?;
            }
            let (mut setup, run, best_of) = if best_so_far {
                let run = run_dir.ok_or_else(|| anyhow!("--best-so-far: name the run folder (biomim walk RUN --best-so-far)"))?;
                let (setup, generation) = walk_cmd::setup_from_checkpoint(&run, genome.as_deref())?;
                (setup, run, Some(generation))
            } else {
                let run = match run_dir {
                    Some(d) => d,
                    None => runs::newest_with_results(&runs_dir)?,
                };
                (walk_cmd::setup_from_run_with(&run, genome.as_deref())?, run, None)
            };
            // Another genome's report, or an unfinished run's, goes beside the run's own files.
            let dir = out.unwrap_or_else(|| match (&genome, best_of) {
                (Some(hex), _) => run.join(format!("genome-{}", hex.get(..8).unwrap_or(hex))),
                (None, Some(generation)) => run.join(format!("best-so-far-generation-{generation}")),
                (None, None) => run.clone(),
            });
            if let Some(w) = ground_half_width {
                biomim_protocol::ga::check_ground_half_width("the ground's half width", w).map_err(|e| anyhow!("--ground-half-width {w}: {e}"))?;
                setup.ground_half_width_m = Some(w);
            }
            if let Some(n) = sweep {
                setup.sweep = walk_cmd::sweep_offsets(n)?;
            }
            if let Some(v) = &slopes {
                setup.set_slopes(v).map_err(|e| anyhow!("--slopes: {e}"))?;
            }
            match (slope_sweep, &slopes) {
                // Across the slopes just set, if `--slopes` set them.
                (Some(n), _) => setup.slope_sweep = walk_cmd::slope_sweep_angles(n, &setup.exp.walk.slopes_deg).map_err(|e| anyhow!("--slope-sweep {n}: {e}"))?,
                // `--slopes` alone: those slopes instead of the run's and its sweep (walk.slope_sweep).
                (None, Some(_)) => setup.slope_sweep.clear(),
                (None, None) => {}
            }
            if let Some(g) = heading_servo {
                setup.set_heading_servo(&g).map_err(|e| anyhow!("--heading-servo: {e}"))?;
            }
            if let Some(g) = feed_gains {
                setup.set_feed_gains(&g).map_err(|e| anyhow!("--feed-gains: {e}"))?;
            }
            if let Some(k) = knees {
                setup.set_knees(&k).map_err(|e| anyhow!("--knees: {e}"))?;
            }
            if let Some(rule) = stance_feed {
                setup.set_stance_feed(rule);
            }
            if let Some(rule) = phase_reset {
                setup.set_phase_reset(rule);
            }
            if let Some(k) = slope_lean {
                setup.set_slope_lean(k).map_err(|e| anyhow!("--slope-lean {k}: {e}"))?;
            }
            if let Some(n) = stabilization_iterations {
                biomim_protocol::ga::check_stabilization_iterations("the stabilization sweeps", n).map_err(|e| anyhow!("--stabilization-iterations {n}: {e}"))?;
            }
            setup.set_solver(friction_in_bias_pass, stabilization_iterations);
            if at_rest {
                print!("{}", walk_cmd::cpg_at_rest(&setup).map_err(|e| anyhow!("--at-rest: {e}"))?);
                return Ok(0);
            }
            if let Some(p) = trace {
                if over_bus {
                    return Err(anyhow!("--trace walks its one trial in-process: drop --over-bus"));
                }
                let m = walk_cmd::trace(&setup, seconds, slope, speed_scale, &p)?;
                println!("{} ticks written to {}: {:.2} m in {:.1} s, fell: {}, strides: {}", (m.time_s / 0.01).round(), p.display(), m.distance_m, m.time_s, m.fell, m.strides);
                return Ok(0);
            }
            std::fs::create_dir_all(&dir).map_err(|e| anyhow!("create {}: {e}", dir.display()))?;
            if !over_bus {
                walk(&dir, &setup, seconds, None).await?;
                return Ok(0);
            }
            biomim_physics::service::check_in_flight(in_flight)?;
            let s = biomim_runtime::open(&session.options()).await?;
            let r = walk(&dir, &setup, seconds, Some((&s, in_flight, &[]))).await;
            s.close().await.map_err(|e| anyhow!("close: {e}"))?;
            r?;
            Ok(0)
        }
    }
}

fn default_instance(prefix: &str) -> String {
    format!("{prefix}-{}", std::process::id())
}

fn print_status_table(alive: &[(String, String)], st: &[biomim_protocol::status::Status]) {
    println!("{:<16} {:<18} {:>9} {:>9} {:>9}  {:<26} work", "service", "instance", "uptime_s", "handled", "rejected", "run");
    for s in st {
        println!("{:<16} {:<18} {:>9.1} {:>9} {:>9}  {:<26} {}", s.service, s.instance, s.uptime_s, s.handled, s.rejected, s.run_id.as_deref().unwrap_or("-"), s.work);
    }
    for (svc, inst) in alive {
        if !st.iter().any(|s| &s.service == svc && &s.instance == inst) {
            println!("{svc:<16} {inst:<18} (alive, no status answer)");
        }
    }
    if st.is_empty() && alive.is_empty() {
        println!("(no live biomim service found)");
    }
}

/// A prepared staged fit: a new run or a resumed one, with its run folder.
struct Prepared {
    fit: StagedFit,
    exp: Experiment,
    config_text: String,
    run: runs::RunDir,
}

fn prepare(a: &FitArgs) -> Result<Prepared> {
    if let Some(dir) = &a.resume {
        let run = runs::RunDir::open(dir)?;
        let cp = run.read_checkpoint()?;
        let config_text = run.read_config_text()?;
        let exp: Experiment = toml::from_str(&config_text).map_err(|e| anyhow!("{}/config.toml: {e}", dir.display()))?;
        let fit = StagedFit::restore(cp).map_err(|e| anyhow!("{}: {e}", dir.display()))?;
        tracing::info!("resuming {} at step {} generation {}", run.id, fit.current().label, fit.generation());
        return Ok(Prepared { fit, exp, config_text, run });
    }
    let (mut exp, _, _) = Experiment::load(a.experiment.as_deref())?;
    if let Some(s) = a.seed {
        exp.seed = s;
    }
    if let Some(g) = a.generations {
        exp.ga.generations = g;
    }
    if let Some(p) = a.population {
        exp.ga.population = p;
    }
    if a.no_compare {
        exp.cpg.compare_structures = false;
    }
    if a.no_walk_step {
        exp.walk.drop_walk_step();
    }
    if let Some(s) = a.walk_seed {
        exp.walk.ga_seed = Some(s);
    }
    exp.check().map_err(|e| anyhow!("experiment: {e}"))?;
    let base = a.experiment.as_deref().and_then(|p| p.parent()).map(|p| p.to_path_buf());
    let fit_config = exp.fit_config(base.as_deref())?;
    let fit = StagedFit::new(fit_config)?;
    let config_text = toml::to_string(&exp).context("serialise config")?;
    let run = match &a.run_dir {
        Some(d) => runs::RunDir::create_at(d)?,
        None => runs::RunDir::create(&a.runs_dir, &exp.name)?,
    };
    run.write_config_text(&config_text)?;
    // Generation 0 is checkpointed before any evaluation, so even an early interrupt resumes.
    biomim_ga::service::write_json_atomic(&run.path.join("checkpoint.json"), &fit.checkpoint())?;
    Ok(Prepared { fit, exp, config_text, run })
}

fn coordinator_options(p: &Prepared) -> CoordinatorOptions {
    let d = &p.exp.distribution;
    CoordinatorOptions {
        run_id: p.run.id.clone(),
        run_dir: p.run.path.clone(),
        batch_size: d.batch_size,
        batch_timeout: Duration::from_secs_f64(d.batch_timeout_s),
        in_flight: d.in_flight,
        worker_wait: Duration::from_secs_f64(d.worker_wait_s),
    }
}

async fn run(a: RunArgs) -> Result<u8> {
    let p = prepare(&a.fit)?;
    // Which experiments follow the fit: a new run records its choice in the folder, a resumed
    // one keeps it (a `--no-…` given again only skips more).
    let given = runs::AfterFit { walk: !a.no_walk, navigate: !a.no_navigate, plan: !a.no_plan };
    let after = if a.fit.resume.is_some() {
        match p.run.read_after_fit()? {
            Some(kept) => {
                let after = kept.and(given);
                eprintln!("resumed run: after the fit {} (as the run was started{})", after.describe(), if after == kept { "" } else { ", less what this command skips" });
                after
            }
            None => {
                eprintln!("resumed run: its folder does not say which experiments follow the fit (a run from before session 11); after the fit {}", given.describe());
                given
            }
        }
    } else {
        p.run.write_after_fit(&given)?;
        given
    };
    let mut opts = a.session.options();
    if opts.listen.is_empty() {
        opts.listen = vec!["tcp/127.0.0.1:7447".into()];
    }
    let session = biomim_runtime::open(&opts).await.map_err(|e| anyhow!("{e:#}\n(is another biomim running on that port? pass --listen tcp/127.0.0.1:<port>)"))?;
    let shutdown = Shutdown::new();
    shutdown.on_signals();
    let targets = a.rerun_targets()?;
    eprintln!("biomim run {}: {} (listening on {:?})", p.run.id, p.run.path.display(), opts.listen);

    // Dashboard first, so that its subscription exists before the first generation is published.
    let dash = GaDashboard::new(&p.run.id, Some(p.run.rrd_path()), &targets)?;
    let dctx = ServiceCtx::start(&session, service::DASHBOARD, &default_instance("d")).await?;
    let (ready_tx, ready_rx) = tokio::sync::oneshot::channel();
    let dash_task = {
        let (run_id, sd) = (p.run.id.clone(), shutdown.clone());
        tokio::spawn(async move {
            let r = run_ga_dashboard(&dctx, dash, Some(run_id), true, sd, Some(ready_tx)).await;
            drop(dctx);
            r
        })
    };
    let _ = tokio::time::timeout(Duration::from_secs(10), ready_rx).await;

    let n_workers = a.workers.unwrap_or(p.exp.distribution.workers).max(1);
    let mut worker_tasks = Vec::new();
    let pid = std::process::id();
    for k in 0..n_workers {
        let ctx = ServiceCtx::start_serving(&session, service::GA_WORKER, &format!("local-{pid}-{k}")).await?;
        worker_tasks.push(tokio::spawn(run_worker(ctx, shutdown.clone(), WorkerOptions::default())));
    }
    let progress = progress_bar(&session, &p).await;
    let cctx = ServiceCtx::start(&session, service::GA_COORDINATOR, &default_instance("c")).await?;
    let copts = coordinator_options(&p);
    let outcome = run_coordinator(&cctx, p.fit, &copts, shutdown.clone()).await;
    if let Some(pb) = progress {
        pb.abort();
    }
    // Let the dashboard drain what is in flight, then close the recording.
    let dash = match tokio::time::timeout(Duration::from_secs(20), dash_task).await {
        Ok(Ok(Ok(d))) => Some(d),
        Ok(Ok(Err(e))) => {
            tracing::warn!("dashboard: {e:#}");
            None
        }
        _ => {
            tracing::warn!("dashboard did not finish in 20 s");
            None
        }
    };
    shutdown.trigger();
    for t in worker_tasks {
        let _ = t.await;
    }
    if let Some(d) = dash {
        d.finish()?;
    }
    drop(cctx);
    let code = finish_run(&p.run, &p.config_text, outcome, &format!("biomim {}", std::env::args().skip(1).collect::<Vec<_>>().join(" ")));
    if matches!(code, Ok(0)) && after.walk {
        // Over the bus: the physics simulator and CPG controller services of this process; the
        // live viewer gets the recorded walk too (a `save` file keeps only the GA's stream).
        let live: Vec<RerunTarget> = a.rerun_targets()?.into_iter().filter(|t| !matches!(t, RerunTarget::Save(_))).collect();
        walk(&p.run.path, &walk_cmd::setup_from_run(&p.run.path)?, None, Some((&session, biomim_physics::service::DEFAULT_IN_FLIGHT, &live))).await?;
    }
    if matches!(code, Ok(0)) && after.plan {
        plan(&p.run.path.join("tops"), 10_000)?;
    }
    if matches!(code, Ok(0)) && after.navigate {
        // The live viewer gets the navigation replay too; a `save` file keeps only the GA's stream.
        let live: Vec<RerunTarget> = a.rerun_targets()?.into_iter().filter(|t| !matches!(t, RerunTarget::Save(_))).collect();
        navigate(&p.run.path.join("navigation"), &p.exp.navigation, &live, &session).await?;
    }
    session.close().await.map_err(|e| anyhow!("close: {e}"))?;
    code
}

impl RunArgs {
    fn rerun_targets(&self) -> Result<Vec<RerunTarget>> {
        parse_rerun(&self.rerun)
    }
}

/// `--rerun` values arrive flattened; split them at each mode word.
fn parse_rerun(words: &[String]) -> Result<Vec<RerunTarget>> {
    let mut out = Vec::new();
    let mut cur: Vec<String> = Vec::new();
    for w in words {
        if ["spawn", "connect", "save"].contains(&w.as_str()) && !cur.is_empty() {
            out.push(RerunTarget::parse(&cur)?);
            cur.clear();
        }
        cur.push(w.clone());
    }
    if !cur.is_empty() {
        out.push(RerunTarget::parse(&cur)?);
    }
    Ok(out)
}

/// Runs the TOPS experiment into `dir` and prints its table.
fn plan(dir: &std::path::Path, rollouts: u32) -> Result<()> {
    use biomim_tops::experiment::{format_table, run_experiment, ExperimentSettings};
    std::fs::create_dir_all(dir).map_err(|e| anyhow!("create {}: {e}", dir.display()))?;
    let settings = ExperimentSettings { monte_carlo_rollouts: rollouts, ..ExperimentSettings::default() };
    let r = run_experiment(&biomim_protocol::tops::TaskSpec::paper(), &settings).map_err(|e| anyhow!("TOPS experiment: {e}"))?;
    let table = format_table(&r);
    let md = format!(
        "# TOPS and the classical models on the moving-target task (paper section III)\n\n```text\n{table}\n```\n\n**Does the paper's claim reproduce?** {}\n\n{}\n\nEnergy term: {}\n\n![hand paths](fig6_paths.png)\n\n![speeds](fig6_speeds.png)\n",
        if r.reproduces_paper_claim { "Yes." } else { "No." },
        r.verdict,
        r.energy_normalisation
    );
    std::fs::write(dir.join("tops.md"), &md).map_err(|e| anyhow!("write tops.md: {e}"))?;
    biomim_ga::service::write_json_atomic(&dir.join("tops.json"), &r)?;
    let curves: Vec<biomim_dashboards::tops_figure::ModelCurves> =
        r.models.iter().map(|m| biomim_dashboards::tops_figure::ModelCurves { label: &m.label, hand_m: &m.path.hand_m, dt_s: m.path.dt_s, speed_mps: &m.path.speed_mps }).collect();
    biomim_dashboards::tops_figure::write_fig6(dir, &curves, &r.target_path_m)?;
    let id = dir.file_name().and_then(|n| n.to_str()).unwrap_or("tops").to_string();
    let t = r.task.timing;
    let target_dt = (t.t_e_s - t.t_f_s) / (r.target_path_m.len().max(2) - 1) as f64;
    // The predicted hand spread of every plan under signal-dependent noise (the planners' own
    // propagated covariance at α = 5), for the noise ellipses over time.
    let task = biomim_tops::task::Task::new(&r.task).map_err(|e| anyhow!("TOPS task: {e}"))?;
    let noise: Vec<Vec<([f64; 2], [f64; 3])>> = r
        .models
        .iter()
        .map(|m| {
            let ev = biomim_tops::evaluate::evaluate_commands(&task, &m.commands_nm, 5.0);
            ev.hand_mean.iter().zip(&ev.hand_cov).map(|(c, p)| (*c, [p[(0, 0)], p[(0, 1)], p[(1, 1)]])).collect()
        })
        .collect();
    biomim_dashboards::experiments_rerun::log_tops(&id, &dir.join("tops.rrd"), &curves, &noise, &r.target_path_m, target_dt, t.t_f_s)?;
    println!("{md}");
    Ok(())
}

/// Runs the navigation experiment into `dir` and prints its report; `navigation.rrd` gets the
/// figures and a replay of one SOR trial per test map and the pool, run over the bus on
/// `session`: a SOM navigator service and a sonar world service in lockstep, recorded from their
/// telemetry by the navigation view (what a dashboard shows live). The metric trials (thousands
/// of steps per map and controller) run the same code in-process without the bus: the same
/// trajectories, as `tests/planner_and_navigator.rs` checks, and several times faster (README).
async fn navigate(dir: &std::path::Path, nav: &experiment::NavigationConfig, targets: &[RerunTarget], session: &biomim_runtime::zenoh::Session) -> Result<()> {
    let cfg = nav.experiment_config().map_err(|e| anyhow!("experiment: {e}"))?;
    std::fs::create_dir_all(dir).map_err(|e| anyhow!("create {}: {e}", dir.display()))?;
    eprintln!("navigation experiment → {} ({} steps × {} trials per map)", dir.display(), cfg.steps, cfg.trials_per_map);
    let r = {
        let (cfg, dir) = (cfg.clone(), dir.to_path_buf());
        tokio::task::spawn_blocking(move || biomim_som::experiment::run_experiment(&cfg, Some(&dir)))
            .await
            .map_err(|e| anyhow!("navigation experiment: {e}"))?
            .map_err(|e| anyhow!("navigation experiment: {e}"))?
    };
    println!("{}", biomim_som::experiment::report_md(&r));
    let id = dir.file_name().and_then(|n| n.to_str()).unwrap_or("navigation").to_string();
    let (rec, figures) = biomim_dashboards::experiments_rerun::log_navigation(&id, &dir.join("navigation.rrd"), dir, targets)?;
    let mut replays = Vec::new();
    if nav.replay_steps > 0 {
        let map = dir.join("sor_map.json");
        let mut worlds: Vec<(String, biomim_sim_sonar::WorldConfig)> = cfg.test_maps.iter().map(|m| (m.clone(), cfg.world.clone())).collect();
        if cfg.pool {
            worlds.push(("pool".into(), cfg.pool_world.clone()));
        }
        replays = worlds.iter().map(|(name, _)| format!("replay-{name}")).collect();
        let last_tick = replays.iter().map(|r| (r.clone(), nav.replay_steps - 1)).collect();
        let (ready_tx, ready_rx) = tokio::sync::oneshot::channel();
        let (finished_tx, mut finished) = tokio::sync::watch::channel(std::collections::BTreeSet::new());
        let recorder = tokio::spawn(biomim_dashboards::navigation::record_runs(session.clone(), rec.clone(), last_tick, ready_tx, finished_tx, Duration::from_secs(30)));
        let _ = tokio::time::timeout(Duration::from_secs(10), ready_rx).await;
        let trained = biomim_som::navigation::Navigator::from_map_file(&map).map_err(|e| anyhow!("{e}"))?;
        for (name, wcfg) in worlds {
            let run_id = format!("replay-{name}");
            let navigator = trained.clone();
            let stop = Shutdown::new();
            let nctx = ServiceCtx::start_serving(session, biomim_protocol::som::NAVIGATOR, &run_id).await?;
            let nav_task = tokio::spawn(biomim_som::service::run_navigator(nctx, navigator, stop.clone()));
            let mut world = biomim_som::navigation::builtin_world_with(&name, wcfg, cfg.seed).map_err(|e| anyhow!("{name}: {e}"))?;
            let wctx = ServiceCtx::start(session, biomim_protocol::som::SONAR_WORLD, &run_id).await?;
            let opts = biomim_som::service::WorldOptions {
                run_id: run_id.clone(),
                navigator: run_id.clone(),
                deadline: Duration::from_secs(5),
                steps: nav.replay_steps,
                navigator_wait: Duration::from_secs(30),
            };
            let o = biomim_som::service::run_sonar_world(&wctx, &mut world, &opts, stop.clone()).await;
            // The recorder runs behind the replay and asks for the map and the SOM when it first
            // sees the run: the world (its map) and the navigator (its SOM) stay up until it has
            // drawn the whole run.
            if o.is_ok() {
                let drawn = tokio::time::timeout(Duration::from_secs(30), finished.wait_for(|f| f.contains(&run_id))).await;
                if !matches!(drawn, Ok(Ok(_))) {
                    tracing::warn!("navigation recording: replay {run_id} not drawn within 30 s of its end");
                }
            }
            stop.trigger();
            let _ = nav_task.await;
            let o = o.map_err(|e| anyhow!("replay on {name}: {e}"))?;
            eprintln!(
                "replay over the bus, {name}: {} steps, {} collisions, deadline misses {}, rejected replies {}",
                o.steps, o.collisions, o.deadline_misses, o.rejected_replies
            );
        }
        match recorder.await {
            Ok(Ok(n)) => tracing::info!("navigation recording: {n} messages from the bus"),
            Ok(Err(e)) => return Err(anyhow!("navigation recording: {e}")),
            Err(e) => return Err(anyhow!("navigation recording: {e}")),
        }
    }
    biomim_dashboards::navigation::send_blueprint(&rec, &replays, &figures)?;
    rec.flush_blocking().map_err(|e| anyhow!("rerun flush: {e}"))?;
    Ok(())
}

/// Runs the walking experiment on a finished run folder and prints its table: in-process, or
/// with a session through the physics simulator and CPG controller services over it (with that
/// many walkers in flight).
async fn walk(dir: &std::path::Path, setup: &walk_cmd::WalkSetup, seconds: Option<f64>, bus: Option<(&biomim_runtime::zenoh::Session, usize, &[RerunTarget])>) -> Result<()> {
    let id = dir.file_name().and_then(|n| n.to_str()).unwrap_or("walk").to_string();
    let rrd = dir.join("walk.rrd");
    let (rows, traces) = match bus {
        None => walk_cmd::experiment(setup, &id, Some(&rrd), seconds)?,
        Some((session, in_flight, live)) => walk_cmd::experiment_over_bus(setup, session, &id, Some(&rrd), live, seconds, in_flight).await?,
    };
    let md = walk_cmd::write_walk_report(dir, setup, &rows, Some(&traces))?;
    println!("{md}");
    Ok(())
}

/// Writes results.json and the report, prints the summary; the exit code.
fn finish_run(run: &runs::RunDir, config_text: &str, outcome: Result<FitOutcome>, command: &str) -> Result<u8> {
    let outcome = match outcome {
        Ok(o) => o,
        Err(e) => {
            eprintln!("error: {e:#}");
            return Ok(130);
        }
    };
    run.write_results(&outcome, config_text, command)?;
    let workers: Vec<String> = outcome.workers.iter().map(|(w, n)| format!("{w} ({n} batches)")).collect();
    let files = biomim_dashboards::report::write_report(
        &run.path,
        &biomim_dashboards::report::ReportInput {
            title: &format!("biomim run {}", run.id),
            run_id: &run.id,
            command,
            config_toml: config_text,
            steps: &outcome.steps,
            summary: &outcome.summary,
            workers: &workers,
        },
    )?;
    println!("{}", runs::summary_text(&outcome));
    println!("run folder: {} ({} report files)", run.path.display(), files.len());
    Ok(0)
}

/// A progress bar over all generations of all steps, fed by the progress topic.
async fn progress_bar(session: &biomim_runtime::zenoh::Session, p: &Prepared) -> Option<tokio::task::JoinHandle<()>> {
    use indicatif::{ProgressBar, ProgressStyle};
    let gens: Vec<u64> = (0..p.fit.schedule().len()).map(|i| p.fit.generations_of(i) as u64).collect();
    let total: u64 = gens.iter().sum();
    let pb = ProgressBar::new(total);
    pb.set_style(ProgressStyle::with_template("{elapsed_precise} [{bar:40}] {pos}/{len} generations {msg}").ok()?.progress_chars("=> "));
    let key = biomim_protocol::keys::GA_TOPICS_ALL;
    let sub = session.declare_subscriber(key).await.ok()?;
    let run_id = p.run.id.clone();
    Some(tokio::spawn(async move {
        while let Ok(m) = sub.recv_async().await {
            if let Ok(r) = biomim_protocol::decode::<biomim_protocol::ga::GenerationReport>(&m.payload().to_bytes()) {
                if r.run_id == run_id {
                    let before: u64 = gens.iter().take(r.step_index as usize).sum();
                    pb.set_position(before + r.generation as u64 + 1);
                    pb.set_message(format!("step {} best {:.3}", r.label, r.stats.min));
                }
            }
        }
    }))
}

async fn service_cmd(which: ServiceCmd) -> Result<u8> {
    let shutdown = Shutdown::new();
    shutdown.on_signals();
    match which {
        ServiceCmd::GaWorker { session, instance, crash_after_batches, stall_after_batches, delay_per_genome_ms, negative_errors_after_batches } => {
            let s = biomim_runtime::open(&session.options()).await?;
            let inst = instance.unwrap_or_else(|| default_instance("w"));
            let ctx = ServiceCtx::start_serving(&s, service::GA_WORKER, &inst).await?;
            let delay_per_genome = delay_per_genome_ms.map(Duration::from_millis);
            run_worker(ctx, shutdown, WorkerOptions { crash_after_batches, stall_after_batches, delay_per_genome, negative_errors_after_batches }).await?;
            s.close().await.map_err(|e| anyhow!("close: {e}"))?;
            Ok(0)
        }
        ServiceCmd::GaCoordinator { session, fit, instance } => {
            let p = prepare(&fit)?;
            let s = biomim_runtime::open(&session.options()).await?;
            let inst = instance.unwrap_or_else(|| default_instance("c"));
            let ctx = ServiceCtx::start(&s, service::GA_COORDINATOR, &inst).await?;
            eprintln!("ga-coordinator {inst}: run {} in {}", p.run.id, p.run.path.display());
            let copts = coordinator_options(&p);
            let outcome = run_coordinator(&ctx, p.fit, &copts, shutdown).await;
            drop(ctx);
            let code = finish_run(&p.run, &p.config_text, outcome, &format!("biomim {}", std::env::args().skip(1).collect::<Vec<_>>().join(" ")));
            s.close().await.map_err(|e| anyhow!("close: {e}"))?;
            code
        }
        ServiceCmd::Physics {
            session,
            from,
            controller,
            local_controller,
            deadline_ms,
            spin_us,
            lockstep_codec,
            seconds,
            out,
            reference_out,
            sweep,
            in_flight,
            run_id,
            instance,
        } => {
            if let Some(s) = seconds {
                flags::seconds_up_to("--seconds", s, biomim_physics::walk::MAX_TRIAL_S)?;
            }
            let setup = walk_cmd::setup_from_run(&from)?;
            let trial = setup.trial(seconds)?;
            let run_id = run_id.unwrap_or_else(|| format!("walk-{}", std::process::id()));
            biomim_protocol::check_id("run id", &run_id).map_err(|e| anyhow!(e))?;
            biomim_physics::service::check_in_flight(in_flight)?;
            // The walks: the one trial, or the sweep's starts (as `biomim walk --sweep`).
            let offsets = sweep.map(walk_cmd::sweep_offsets).transpose()?;
            let walks: Vec<(Option<f64>, biomim_physics::service::LockstepTrial)> = match &offsets {
                None => vec![(None, biomim_physics::service::LockstepTrial { run_id: run_id.clone(), trial: trial.clone() })],
                Some(o) => o
                    .iter()
                    .enumerate()
                    .map(|(i, &f)| {
                        let mut t = trial.clone();
                        t.biped.initial_speed *= 1.0 + f;
                        (Some(f), biomim_physics::service::LockstepTrial { run_id: format!("{run_id}-{i}"), trial: t })
                    })
                    .collect(),
            };
            for (_, w) in &walks {
                biomim_protocol::check_id("run id", &w.run_id).map_err(|e| anyhow!(e))?;
            }
            if let Some(r) = &reference_out {
                // The binary frames carry every bit: the reference is `biomim walk`'s own loop
                // (structs). JSON does not: the reference then passes through JSON too.
                let through = (lockstep_codec == biomim_protocol::lockstep::LockstepCodec::Json).then_some(lockstep_codec);
                let mut refs = Vec::new();
                for (_, w) in &walks {
                    let (m, traj) = biomim_physics::service::in_process_trajectory(&setup.controller(), &w.trial, &w.run_id, through)?;
                    refs.push(serde_json::json!({"run_id": w.run_id, "metrics": m, "trajectory": traj}));
                }
                let v = if offsets.is_some() { serde_json::Value::Array(refs) } else { refs.remove(0) };
                std::fs::write(r, serde_json::to_vec(&v)?).map_err(|e| anyhow!("write {}: {e}", r.display()))?;
            }
            let s = biomim_runtime::open(&session.options()).await?;
            let local = if local_controller {
                let cctx = ServiceCtx::start_serving(&s, biomim_protocol::physics::CPG_CONTROLLER, &controller).await?;
                Some(tokio::spawn(biomim_physics::service::run_controller(cctx, setup.controller(), shutdown.clone(), None)))
            } else {
                None
            };
            let ctx = ServiceCtx::start(&s, biomim_protocol::physics::PHYSICS, &instance.unwrap_or_else(|| default_instance("p"))).await?;
            let opts = biomim_physics::service::PhysicsOptions {
                run_id,
                controller,
                deadline: Duration::from_millis(deadline_ms.max(1)),
                controller_wait: Duration::from_secs(30),
                spin: Duration::from_micros(spin_us),
                codec: lockstep_codec,
            };
            let trials: Vec<_> = walks.iter().map(|(_, w)| w.clone()).collect();
            let t0 = std::time::Instant::now();
            let res = biomim_physics::service::run_physics_many(&ctx, &trials, &opts, in_flight.min(trials.len()), None, shutdown.clone()).await;
            let wall_s = t0.elapsed().as_secs_f64();
            shutdown.trigger();
            if let Some(t) = local {
                let _ = t.await;
            }
            drop(ctx);
            s.close().await.map_err(|e| anyhow!("close: {e}"))?;
            let outcomes = res?;
            for ((offset, w), o) in walks.iter().zip(&outcomes) {
                let m = &o.metrics;
                let start = offset.map_or(String::new(), |f| format!("{} (start speed {:+.2} %): ", w.run_id, f * 100.0));
                println!(
                    "{start}walked {:.2} m in {:.1} s ({} ticks), fell: {}, deadline misses: {}, rejected replies: {}, late replies: {}, controller lost: {}, round trip median {:.0} µs (90 % {:.0} µs)",
                    m.distance_m,
                    m.time_s,
                    o.ticks,
                    m.fell,
                    o.deadline_misses,
                    o.rejected_replies,
                    o.late_replies,
                    o.controller_lost_at.map_or("no".to_string(), |t| format!("at tick {t}")),
                    o.round_trip_us[0],
                    o.round_trip_us[1]
                );
            }
            if offsets.is_some() {
                let ticks: u64 = outcomes.iter().map(|o| o.ticks).sum();
                let whole = outcomes.iter().filter(|o| !o.metrics.fell).count();
                println!(
                    "sweep: {whole} of {} starts do not fall; {ticks} ticks in {wall_s:.1} s ({:.0} ticks/s, {} walkers in flight)",
                    outcomes.len(),
                    ticks as f64 / wall_s,
                    in_flight.min(outcomes.len())
                );
            }
            if let Some(p) = out {
                let v = if offsets.is_some() { serde_json::to_value(&outcomes)? } else { serde_json::to_value(&outcomes[0])? };
                std::fs::write(&p, serde_json::to_vec(&v)?).map_err(|e| anyhow!("write {}: {e}", p.display()))?;
            }
            Ok(0)
        }
        ServiceCmd::CpgController { session, from, instance, crash_after_ticks } => {
            let setup = walk_cmd::setup_from_run(&from)?;
            let s = biomim_runtime::open(&session.options()).await?;
            let ctx = ServiceCtx::start_serving(&s, biomim_protocol::physics::CPG_CONTROLLER, &instance).await?;
            biomim_physics::service::run_controller(ctx, setup.controller(), shutdown, crash_after_ticks).await?;
            s.close().await.map_err(|e| anyhow!("close: {e}"))?;
            Ok(0)
        }
        ServiceCmd::TopsPlanner { session, instance } => {
            let s = biomim_runtime::open(&session.options()).await?;
            let ctx = ServiceCtx::start_serving(&s, biomim_protocol::tops::SERVICE, &instance).await?;
            run_tops_planner(&ctx, shutdown).await?;
            drop(ctx);
            s.close().await.map_err(|e| anyhow!("close: {e}"))?;
            Ok(0)
        }
        ServiceCmd::SomNavigator { session, map, instance } => {
            let nav = biomim_som::navigation::Navigator::from_map_file(&map).map_err(|e| anyhow!("{e}"))?;
            let s = biomim_runtime::open(&session.options()).await?;
            let ctx = ServiceCtx::start_serving(&s, biomim_protocol::som::NAVIGATOR, &instance).await?;
            biomim_som::service::run_navigator(ctx, nav, shutdown).await?;
            s.close().await.map_err(|e| anyhow!("close: {e}"))?;
            Ok(0)
        }
        ServiceCmd::SonarWorld { session, world, free_is_white, resolution_m, navigator, local_map, steps, seed, deadline_ms, out, reference_out, reference_map, instance } => {
            let conv = biomim_sim_sonar::map::PixelConvention { free_is_dark: !free_is_white, resolution_m };
            let make_world = || biomim_som::navigation::world_from(&world, conv, seed).map_err(|e| anyhow!("{e}"));
            let load_nav = |p: &std::path::Path| biomim_som::navigation::Navigator::from_map_file(p).map_err(|e| anyhow!("{e}"));
            let run_id = format!("sonar-{seed}");
            if let (Some(r), Some(m)) = (&reference_out, reference_map.as_ref().or(local_map.as_ref())) {
                let mut w = make_world()?;
                let mut nav = load_nav(m)?;
                let o = biomim_som::navigation::lockstep(&mut w, &mut nav, &run_id, steps).map_err(|e| anyhow!("{e}"))?;
                let traj: Vec<[f64; 3]> = o.iter().map(|s| [s.pose.x_m, s.pose.y_m, s.pose.theta]).collect();
                std::fs::write(r, serde_json::to_vec(&serde_json::json!({"trajectory": traj}))?).map_err(|e| anyhow!("write {}: {e}", r.display()))?;
            }
            let mut w = make_world()?;
            let s = biomim_runtime::open(&session.options()).await?;
            let local = match &local_map {
                Some(m) => {
                    let nav = load_nav(m)?;
                    let nctx = ServiceCtx::start_serving(&s, biomim_protocol::som::NAVIGATOR, &navigator).await?;
                    Some(tokio::spawn(biomim_som::service::run_navigator(nctx, nav, shutdown.clone())))
                }
                None => None,
            };
            let ctx = ServiceCtx::start(&s, biomim_protocol::som::SONAR_WORLD, &instance.unwrap_or_else(|| default_instance("s"))).await?;
            let opts = biomim_som::service::WorldOptions { run_id, navigator, deadline: Duration::from_millis(deadline_ms.max(1)), steps, navigator_wait: Duration::from_secs(30) };
            let res = biomim_som::service::run_sonar_world(&ctx, &mut w, &opts, shutdown.clone()).await;
            shutdown.trigger();
            if let Some(t) = local {
                let _ = t.await;
            }
            drop(ctx);
            s.close().await.map_err(|e| anyhow!("close: {e}"))?;
            let o = res?;
            println!("{} steps, {} collisions, deadline misses: {}, rejected replies: {}", o.steps, o.collisions, o.deadline_misses, o.rejected_replies);
            if let Some(p) = out {
                std::fs::write(&p, serde_json::to_vec(&o)?).map_err(|e| anyhow!("write {}: {e}", p.display()))?;
            }
            Ok(0)
        }
        ServiceCmd::Dashboard { session, rerun, run_id, until_done, instance } => {
            let targets = parse_rerun(&rerun)?;
            if targets.is_empty() {
                return Err(anyhow!("dashboard: give at least one --rerun spawn|connect [URL]|save FILE"));
            }
            let s = biomim_runtime::open(&session.options()).await?;
            let rid = run_id.clone().unwrap_or_else(|| "live".into());
            let dash = GaDashboard::new(&rid, None, &targets)?;
            let ctx = ServiceCtx::start_serving(&s, service::DASHBOARD, &instance.unwrap_or_else(|| default_instance("d"))).await?;
            let dash = run_ga_dashboard(&ctx, dash, run_id, until_done, shutdown, None).await?;
            dash.finish()?;
            drop(ctx);
            s.close().await.map_err(|e| anyhow!("close: {e}"))?;
            Ok(0)
        }
    }
}

/// The TOPS planner service: a queryable on `biomim/tops-planner/<instance>/plan`. A bad or
/// infeasible task gets an error reply saying what is wrong (a `tops.plan_failure`), counted in
/// the status; the service goes on. Plans run on a blocking thread, one at a time.
async fn run_tops_planner(ctx: &ServiceCtx, shutdown: Shutdown) -> Result<()> {
    use biomim_protocol::tops::PlanRequest;
    let key = biomim_protocol::tops::plan(&ctx.instance);
    let q = ctx.serve(&key).await?;
    let c = ctx.counters.clone();
    c.set_work("idle");
    loop {
        let query = tokio::select! {
            q = q.recv_async() => match q { Ok(q) => q, Err(_) => break },
            _ = shutdown.wait() => break,
        };
        let bytes = query.payload().map(|p| p.to_bytes().into_owned()).unwrap_or_default();
        let req = match biomim_protocol::decode::<PlanRequest>(&bytes) {
            Ok(r) => r,
            Err(e) => {
                c.reject(&key, &e.to_string());
                let f = biomim_protocol::tops::PlanFailure { request_id: String::new(), field: None, category: "invalid_task".into(), error: format!("{key}: {e}") };
                let _ = query.reply_err(biomim_protocol::encode(&f)).await;
                continue;
            }
        };
        c.set_work(format!("planning {} ({:?})", req.request_id, req.model));
        let id = req.request_id.clone();
        let res = tokio::task::spawn_blocking(move || biomim_tops::service::handle_request(&req)).await;
        match res {
            Ok(Ok(reply)) => {
                c.handled();
                let _ = query.reply(key.as_str(), biomim_protocol::encode(&reply)).encoding(biomim_protocol::ENCODING_JSON).await;
            }
            Ok(Err(e)) => {
                c.reject(&key, &e.to_string());
                let _ = query.reply_err(biomim_protocol::encode(&biomim_tops::service::failure(&id, &e))).await;
            }
            Err(j) => {
                c.reject(&key, &format!("planner panicked: {j}"));
                let _ = query.reply_err("planner failed").await;
            }
        }
        c.set_work("idle");
    }
    Ok(())
}
