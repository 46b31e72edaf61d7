//! The walking experiment (`biomim walk`, and the last part of `biomim run`): the fitted CPG with
//! step (vi)'s tuning walks the rapier3d biped with and without touch feedback on flat ground,
//! over a slope sweep, and under pushes at several gait phases.

use crate::experiment::Experiment;
use anyhow::{anyhow, Result};
use biomim_cpg::controller::Feedback;
use biomim_dashboards::walk_figures::{GaitTrace, Progress};
use biomim_ga::genome::Coding;
use biomim_ga::walking::WalkTuning;
use biomim_physics::walk::{run_trial, Push, TrialMetrics};
use biomim_protocol::ga::{EvalSettings, Structure, WalkProblem};
use serde::Serialize;
use std::fmt::Write as _;
use std::path::Path;

/// What a walk needs from a GA run.
pub struct WalkSetup {
    pub params: Vec<f64>,
    pub structure: Structure,
    pub settings: EvalSettings,
    pub tuning: WalkTuning,
    /// Where the tuning came from (step (vi) or the defaults).
    pub tuning_source: String,
    pub exp: Experiment,
    /// The ground's half width for every trial (`biomim walk --ground-half-width`); None: the
    /// run's `walk.ground_half_width_m`, the world step (vi) scored its genomes in.
    pub ground_half_width_m: Option<f64>,
    /// The start-speed sweep's offsets ([`sweep_offsets`], `biomim walk --sweep`; [`SWEEP`] by
    /// default).
    pub sweep: Vec<f64>,
    /// Hip rotation and the heading servo's gains were set by `biomim walk --heading-servo`
    /// ([`WalkSetup::set_heading_servo`]), not by the run.
    pub heading_servo_set: bool,
    /// The run's own contact solver (`walk.friction_in_bias_pass`, `walk.stabilization_iterations`)
    /// when `biomim walk --friction-in-bias-pass` or `--stabilization-iterations` set another
    /// ([`WalkSetup::set_solver`]); None: the run's.
    pub solver_set_from: Option<(bool, u32)>,
    /// The run's `walk.slope_lean` when `biomim walk --slope-lean` set another.
    pub slope_lean_set_from: Option<f64>,
    /// The run's `walk.stance_feed` when `biomim walk --stance-feed` set another.
    pub stance_feed_set_from: Option<biomim_protocol::ga::StanceFeed>,
    /// The run's `walk.phase_reset` when `biomim walk --phase-reset` set another.
    pub phase_reset_set_from: Option<biomim_protocol::ga::PhaseReset>,
    /// The run's touch-feed gains (hip, knee, ankle) when `biomim walk --feed-gains` set others
    /// ([`WalkSetup::set_feed_gains`]); None: the run's.
    pub feed_gains_set_from: Option<[f64; 3]>,
    /// The run's knee amplitude and stiffness factors and knee offset (degrees) when `biomim
    /// walk --knees` set others ([`WalkSetup::set_knees`]); None: the run's.
    pub knees_set_from: Option<[f64; 3]>,
    /// The run's own `walk.slopes_deg` when `biomim walk --slopes` set others
    /// ([`WalkSetup::set_slopes`]); None: the run's.
    pub slopes_set_from: Option<Vec<f64>>,
    /// The gait data the run's network was fitted to ([`fitted_targets`]), for walk.md's
    /// "Against the gait data"; why not, when they cannot be had.
    pub gait_targets: Result<biomim_protocol::ga::TargetSet, String>,
    /// The slope sweep's angles, degrees ([`slope_sweep_angles`], `biomim walk --slope-sweep`;
    /// none by default).
    pub slope_sweep: Vec<f64>,
}

/// Shortest mean stride that counts as walking, m. Stepping in place is not walking: an early
/// step-(vi) elite of a free run (seed 2, generation 8) stayed up the 60 s taking 75 strides of
/// 0.06 m (4.5 m, 0.07 m/s). Every walker found so far strode 0.37–1.60 m (README); adults
/// about 1.4 m.
pub const MIN_STRIDE_M: f64 = 0.2;

/// Whether a trial walked all of it: no fall, and strides long enough to go somewhere.
pub fn walks(m: &TrialMetrics) -> bool {
    !m.fell && m.stride_length_m >= MIN_STRIDE_M
}

/// The walking goal's verdict on the flat trial with feedback (issue 3: ≥ 60 s and ≥ 20
/// strides without falling), with what failed.
pub fn goal_verdict(m: &TrialMetrics) -> String {
    if m.fell && m.off_ground {
        return format!("**not met**: it walks off the ground's edge at {:.1} s ({:.1} m sideways)", m.time_s, m.sideways_max_m);
    }
    if m.fell {
        return format!("**not met**: it falls at {:.1} s", m.time_s);
    }
    if m.time_s < 60.0 - 1e-6 {
        return format!("**not met**: the trial is {:.1} s, under the goal's 60 s", m.time_s);
    }
    if m.strides < 20 {
        return format!("**not met**: {} strides", m.strides);
    }
    if !walks(m) {
        return format!(
            "**not met**: it stays up, but its {} strides of {:.2} m on average ({:.2} m in all) are shorter than the {MIN_STRIDE_M} m that counts as walking",
            m.strides, m.stride_length_m, m.distance_m
        );
    }
    "**met**".to_string()
}

/// The ground's half width the experiment's trials stand on, m.
fn ground_half_width(s: &WalkSetup) -> f64 {
    s.ground_half_width_m.unwrap_or(s.exp.walk.ground_half_width_m)
}

/// Reads `results.json` (and its config) of a GA run folder.
pub fn setup_from_run(run_dir: &Path) -> Result<WalkSetup> {
    setup_from_run_with(run_dir, None)
}

/// [`setup_from_run`], walking `genome` (a step-(vi) genome in hex, `biomim walk --genome`: one
/// of the run's hall of fame, say) instead of the run's best, on the run's network and config.
pub fn setup_from_run_with(run_dir: &Path, genome: Option<&str>) -> Result<WalkSetup> {
    let p = run_dir.join("results.json");
    let text = std::fs::read_to_string(&p).map_err(|e| anyhow!("read {}: {e} (run the GA first: biomim run)", p.display()))?;
    let v: serde_json::Value = serde_json::from_str(&text).map_err(|e| anyhow!("{}: {e}", p.display()))?;
    let cfg = v["config_toml"].as_str().ok_or_else(|| anyhow!("{}: no config_toml", p.display()))?;
    let exp: Experiment = toml::from_str(cfg).map_err(|e| anyhow!("{}: config_toml: {e}", p.display()))?;
    let params: Vec<f64> = serde_json::from_value(v["summary"]["final_params"].clone()).map_err(|e| anyhow!("{}: summary.final_params: {e}", p.display()))?;
    let vi = v["steps"].as_array().and_then(|s| s.iter().find(|s| s["label"] == "vi"));
    let genome = match genome {
        Some(hex) => Some(StepViGenome::given(hex, "not the run's best".to_string())),
        None => {
            let note = pick_note(vi).map_err(|e| anyhow!("{}: step vi's pick: {e}", p.display()))?;
            vi.and_then(|s| s["best_genome"].as_str()).map(|hex| StepViGenome { hex: hex.to_string(), note, origin: format!("{}: step vi genome", p.display()) })
        }
    };
    let targets = fitted_targets(run_dir, &exp);
    setup_from_parts(exp, params, genome, targets, &p)
}

/// The gait data a run's network was fitted to: its `checkpoint.json`'s (`config.targets`, what
/// the fit scored against, whatever the config's `gait.csv` names and wherever `biomim walk`
/// runs), else, for a folder without a checkpoint, the config's `[gait]` read anew (a relative
/// `gait.csv` then from the working directory). An error says which file failed.
fn fitted_targets(run_dir: &Path, exp: &Experiment) -> Result<biomim_protocol::ga::TargetSet, String> {
    if run_dir.join("checkpoint.json").is_file() {
        let run = crate::runs::RunDir::open(run_dir).map_err(|e| e.to_string())?;
        return run.read_checkpoint().map(|cp| cp.config.targets).map_err(|e| e.to_string());
    }
    exp.gait_targets(None).map_err(|e| e.to_string())
}

/// What walk.md says of a genome step (vi)'s final pick chose (`walk.ga_pick_candidates`); ""
/// without a pick (the GA's best of the last generation). A pick that does not read is an error.
fn pick_note(vi: Option<&serde_json::Value>) -> Result<String> {
    let Some(v) = vi.and_then(|s| s.get("pick")) else { return Ok(String::new()) };
    let p: biomim_protocol::ga::Pick = serde_json::from_value(v.clone()).map_err(|e| anyhow!("{e}"))?;
    let line = p.summary().ok_or_else(|| anyhow!("winner {} of {} candidates", p.winner, p.candidates.len()))?;
    Ok(format!(" (its final pick: {line})"))
}

/// What `biomim walk RUN --best-so-far` walks: step (vi)'s best genome so far, from the run's
/// `checkpoint.json` and `config.toml`, for a run still going or stopped in step (vi). The
/// genome is the first of the checkpoint's population: the best of the last generation that
/// ended, the elite the GA carried into the one in progress (the genome the run's results would
/// name, had it ended there), or `genome` (`biomim walk --best-so-far --genome`: one of the
/// checkpoint's hall of fame, say) on the same network. Returns the setup and that generation.
pub fn setup_from_checkpoint(run_dir: &Path, genome: Option<&str>) -> Result<(WalkSetup, u32)> {
    let p = run_dir.join("checkpoint.json");
    if !p.is_file() {
        return Err(anyhow!("{}: no such file: --best-so-far walks a GA run folder's checkpoint (biomim run writes one after every generation)", p.display()));
    }
    let run = crate::runs::RunDir::open(run_dir)?;
    let cfg = run.read_config_text()?;
    let exp: Experiment = toml::from_str(&cfg).map_err(|e| anyhow!("{}: {e}", run_dir.join("config.toml").display()))?;
    let fit = biomim_ga::engine::StagedFit::restore(run.read_checkpoint()?).map_err(|e| anyhow!("{}: {e}", p.display()))?;
    let step = fit.current();
    if fit.is_finished() || step.step != biomim_protocol::ga::StepId::Walk {
        let at = if fit.is_finished() { "finished".to_string() } else { format!("in step {}", step.label) };
        return Err(anyhow!("{}: the run is {at}, not in step (vi): --best-so-far walks step (vi)'s best before the run ends (a finished run: drop --best-so-far)", p.display()));
    }
    let at = fit.generation();
    let genome = match genome {
        // A given genome needs only the network, which step (vi) holds from its start.
        Some(hex) => StepViGenome::given(hex, format!("on the network of an unfinished run, from checkpoint.json at generation {at}")),
        None => {
            if at == 0 {
                return Err(anyhow!("{}: step (vi) is in its generation 0: no generation has ended yet", p.display()));
            }
            if fit.elites_of(fit.step_index()) == 0 {
                return Err(anyhow!("{}: the run keeps no elite (ga.elite_fraction), so no genome of the generation in progress is the last one's best", p.display()));
            }
            StepViGenome {
                hex: fit.genome(0).to_hex(),
                note: format!(" (its best so far: generation {}'s best of an unfinished run, from checkpoint.json at generation {at})", at - 1),
                origin: format!("{}: genome 0", p.display()),
            }
        }
    };
    let params = fit.problem().base_params.clone();
    let targets = Ok(fit.config().targets.clone());
    Ok((setup_from_parts(exp, params, Some(genome), targets, &p)?, at.saturating_sub(1)))
}

/// The step-(vi) genome a walk tunes with: its hex, what walk.md adds to where the tuning came
/// from, and what an error in it is to be blamed on.
struct StepViGenome {
    hex: String,
    note: String,
    origin: String,
}

impl StepViGenome {
    /// A genome given by `biomim walk --genome`; `how` says on what it walks.
    fn given(hex: &str, how: String) -> StepViGenome {
        StepViGenome { hex: hex.to_string(), note: format!(" (a genome given by `biomim walk --genome`, {how})"), origin: format!("--genome {hex}") }
    }
}

/// A walk setup from a run's config, its fitted network's parameters and step (vi)'s genome;
/// `p` names the file they came from.
fn setup_from_parts(exp: Experiment, params: Vec<f64>, genome: Option<StepViGenome>, gait_targets: Result<biomim_protocol::ga::TargetSet, String>, p: &Path) -> Result<WalkSetup> {
    if params.len() != biomim_cpg::biped::SLOT_COUNT || params.iter().any(|x| !x.is_finite()) {
        return Err(anyhow!("{}: final_params must be {} finite numbers", p.display(), biomim_cpg::biped::SLOT_COUNT));
    }
    let coding = Coding { bits: exp.ga.bits, range: exp.ga.range };
    let (tuning, tuning_source) = match genome {
        Some(StepViGenome { hex, note, origin }) => {
            let g = biomim_ga::walking::genome_from_hex(&hex, exp.walk.sagittal, exp.walk.hip_rotation, exp.walk.knee_genes, &coding).map_err(|e| anyhow!("{origin}: {e}"))?;
            let w = &exp.walk;
            let slopes = match (w.ga_slope_deg > 0.0, w.ga_drawn_slopes) {
                (false, _) => String::new(),
                (true, 0) => format!(", and 2 onto slopes of ∓{}° from 2 m on", w.ga_slope_deg),
                (true, n) => format!(", 2 onto slopes of ∓{0}° from 2 m on, and {n} onto slopes drawn anew each generation within ∓{0}°", w.ga_slope_deg),
            };
            let flat = match w.ga_replicas {
                1 => format!("1 flat trial of {} s", w.ga_trial_s),
                n => format!("{n} flat trials of {} s from start speeds spread ±2 %", w.ga_trial_s),
            };
            let drawn = if w.ga_fresh_trials { ", drawn anew each generation" } else { "" };
            let heading = if w.ga_heading_m_per_rad > 0.0 {
                format!(", a trial that ends upright losing {} m of credit per radian its heading swung (at most its completion credit)", w.ga_heading_m_per_rad)
            } else {
                String::new()
            };
            let path = if w.ga_path_m_per_m > 0.0 { format!(", every trial losing {} m of credit per metre it strayed from its line", w.ga_path_m_per_m) } else { String::new() };
            // The knees' charges, each where it is weighed: the shape's, then the range's.
            let knees: String = [
                (w.ga_knee_shape_m, "(1 − r)/2 of credit, r its knees' correlation with the gait data's", "with the heading's"),
                (w.ga_knee_range_m, "g of credit, g its knees' gap |range − the data's| / the data's (at most 1)", "with the heading's and the shape's"),
            ]
            .into_iter()
            .filter(|&(weight, ..)| weight > 0.0)
            .map(|(weight, what, with)| {
                format!(", a trial that ends upright losing {weight} m × {what} from {} s on ({with}, at most its completion credit)", biomim_physics::stride::COMPARE_FROM_S)
            })
            .collect();
            let seed = w.ga_seed.map(|s| format!(" on its own seed {s} (`walk.ga_seed`)")).unwrap_or_default();
            let source = format!("GA step (vi){seed}{note}, genome `{hex}`, each genome scored on {flat}{drawn}{slopes}{heading}{path}{knees}");
            (WalkTuning::decode(&g.values(&coding)).map_err(|e| anyhow!(e))?, source)
        }
        None => (
            WalkTuning { feedback: Feedback::default(), initial_speed: 0.0, ramp_s: 1.0, stiffness_scale: 1.0, tempo: 1.0, knee_stiffness: 1.0 },
            "defaults (the run has no step vi)".to_string(),
        ),
    };
    // The controller side walks under the trials' feedback (the problem's frame and slope lean).
    let mut tuning = tuning;
    tuning.feedback = tuning.feedback_under(&exp.walk.problem(exp.walk.trial_s));
    let c = &exp.cpg;
    let settings =
        EvalSettings { dt_s: c.dt_s, transient_s: c.transient_s, cycles: c.cycles, u0: c.u0, tau_min_s: c.tau_min_s * tuning.tempo, tau_scale_s: c.tau_scale_s * tuning.tempo };
    let structure = Structure { self_recurrent: c.self_recurrent, leg_links: c.leg_links, symmetric_legs: c.symmetric_legs };
    Ok(WalkSetup {
        params,
        structure,
        settings,
        tuning,
        tuning_source,
        ground_half_width_m: None,
        sweep: SWEEP.to_vec(),
        heading_servo_set: false,
        solver_set_from: None,
        slope_lean_set_from: None,
        feed_gains_set_from: None,
        knees_set_from: None,
        stance_feed_set_from: None,
        phase_reset_set_from: None,
        slopes_set_from: None,
        gait_targets,
        slope_sweep: slope_sweep_angles(exp.walk.slope_sweep, &exp.walk.slopes_deg).map_err(|e| anyhow!("walk.slope_sweep = {}: {e}", exp.walk.slope_sweep))?,
        exp,
    })
}

#[derive(Debug, Clone, Serialize)]
pub struct WalkRow {
    pub trial: String,
    pub metrics: TrialMetrics,
}

/// One trial of the walking experiment, planned: its label, its configuration (simulator and
/// controller side), and whether it is the one recorded to `walk.rrd`.
#[derive(Debug, Clone)]
pub struct PlannedTrial {
    pub label: String,
    pub cfg: biomim_physics::walk::TrialConfig,
    pub record: bool,
}

/// Every trial of the experiment, in the report's order: flat with and without the touch
/// feedback, the ±2 % starts, the start-speed sweep, the slopes, the pushes.
pub fn plan(s: &WalkSetup, seconds: Option<f64>) -> Result<Vec<PlannedTrial>> {
    let w = &s.exp.walk;
    let base = w.problem(seconds.unwrap_or(w.trial_s));
    let posture = s.posture()?;
    let mut trials = Vec::new();
    let mut add = |label: String, problem: WalkProblem, feedback: bool, push: Option<Push>, record: bool, speed_scale: f64| {
        let mut cfg = s.tuning.trial(&problem, s.exp.cpg.dt_s, posture);
        if let Some(w) = s.ground_half_width_m {
            cfg.biped.ground_half_width_m = w;
        }
        cfg.biped.initial_speed *= speed_scale;
        cfg.feedback.enabled = feedback;
        cfg.push = push;
        trials.push(PlannedTrial { label, cfg, record });
    };
    add("flat, feedback".into(), base, true, None, true, 1.0);
    add("flat, no feedback".into(), base, false, None, false, 1.0);
    // Robustness of the flat walk: the same trial from a start 2 % slower and faster (the spread
    // of step (vi)'s replicas).
    let spread = biomim_ga::walking::REPLICA_SPREAD;
    for f in [-spread, spread] {
        add(format!("flat, feedback, start speed {:+.0} %", f * 100.0), base, true, None, false, 1.0 + f);
    }
    // And from start speeds between them that fixed replicas never score: a walk that survives
    // only the trajectories step (vi) was scored on falls here (module docs of
    // biomim_ga::walking; session 6's free walker walked 60 s from −2 % and +2 % and fell from
    // every speed between).
    for &f in &s.sweep {
        add(format!("{SWEEP_LABEL} {:+.2} %", f * 100.0), base, true, None, false, 1.0 + f);
    }
    for &slope in &w.slopes_deg {
        add(format!("{SLOPE_LABEL} {slope:+}° from 2 m on, feedback"), WalkProblem { slope_deg: slope, ..base }, true, None, false, 1.0);
    }
    for &slope in &s.slope_sweep {
        add(format!("{SLOPE_SWEEP_LABEL} {slope:+.3}° from 2 m on"), WalkProblem { slope_deg: slope, ..base }, true, None, false, 1.0);
    }
    for &phase in &w.push_phases {
        let push = Push { phase, after_strides: 2, impulse: [w.push_impulse_n_s, 0.0, 0.0] };
        add(format!("push {:.0} N·s at {:.0} % of stride 3", w.push_impulse_n_s, phase * 100.0), base, true, Some(push), false, 1.0);
    }
    Ok(trials)
}

/// Runs every trial of the experiment in-process (`biomim walk`'s loop: state and targets handed
/// over as structs); the flat trial with feedback is recorded to `rrd`.
pub fn experiment(s: &WalkSetup, run_id: &str, rrd: Option<&Path>, seconds: Option<f64>) -> Result<(Vec<WalkRow>, WalkTraces)> {
    let mut rows = Vec::new();
    let mut traces = WalkTraces::default();
    for p in plan(s, seconds)? {
        let mut progress = Progress::default();
        let rec = match (p.record, rrd) {
            (true, Some(path)) => Some(biomim_dashboards::walker::WalkRecorder::new(run_id, path, &p.label, 2)?),
            _ => None,
        };
        let mut log_err = None;
        let m = run_trial(&s.params, &s.structure, &s.settings, &p.cfg, run_id, |st, t| {
            progress.push(st);
            if p.record {
                traces.gait.push(st, Some(t));
            }
            if let Some(r) = &rec {
                if let Err(e) = r.log(st, Some(t)) {
                    log_err.get_or_insert(e);
                }
            }
        })?;
        if p.record {
            traces.gait_label = p.label.clone();
        }
        traces.progress.push(progress);
        if let Some(r) = rec {
            r.finish()?;
        }
        if let Some(e) = log_err {
            tracing::warn!("rerun logging of {}: {e}", p.label);
        }
        tracing::info!("walk {}: {:.1} m in {:.1} s, fell: {}", p.label, m.distance_m, m.time_s, m.fell);
        rows.push(WalkRow { trial: p.label, metrics: m });
    }
    Ok((rows, traces))
}

/// What the figures need of the trials (`walk_gait.png`, `walk_progress.png`): every tick of the
/// recorded trial, every trial's distance over time (in the plan's order).
#[derive(Debug, Clone, Default)]
pub struct WalkTraces {
    pub gait: GaitTrace,
    pub gait_label: String,
    pub progress: Vec<Progress>,
}

/// The same trials as [`experiment`], walked by the physics simulator and CPG controller
/// services over Zenoh on `session` (`biomim run`, `biomim walk --over-bus`): a controller
/// service per distinct controller setup among the trials (the touch feed on, and off for the
/// trial without it), the simulator keeping `in_flight` walkers going against each; the recorded
/// trial also goes to the `live` viewers. The binary
/// lockstep frames carry every bit, so the rows equal [`experiment`]'s (`tests/walking.rs`).
pub async fn experiment_over_bus(
    s: &WalkSetup,
    session: &biomim_runtime::zenoh::Session,
    run_id: &str,
    rrd: Option<&Path>,
    live: &[biomim_dashboards::RerunTarget],
    seconds: Option<f64>,
    in_flight: usize,
) -> Result<(Vec<WalkRow>, WalkTraces)> {
    use biomim_physics::service::{run_controller, run_physics_many, ControllerSetup, LockstepTrial, PhysicsOptions};
    use biomim_runtime::{ServiceCtx, Shutdown};
    let planned = plan(s, seconds)?;
    // The controller side of each trial, exactly what `run_trial` builds in-process; the trials
    // that share it (all but the one without the touch feed) share a controller.
    let mut groups: Vec<(ControllerSetup, Vec<usize>)> = Vec::new();
    for (i, p) in planned.iter().enumerate() {
        let (feedback, warm_up_s, ramp_s) = (p.cfg.feedback, p.cfg.warm_up_s, p.cfg.ramp_s);
        match groups.iter_mut().find(|(g, _)| g.feedback == feedback && g.warm_up_s == warm_up_s && g.ramp_s == ramp_s) {
            Some((_, members)) => members.push(i),
            None => groups.push((ControllerSetup { params: s.params.clone(), structure: s.structure.clone(), settings: s.settings, feedback, warm_up_s, ramp_s }, vec![i])),
        }
    }
    let physics = ServiceCtx::start(session, biomim_protocol::physics::PHYSICS, &format!("{run_id}-walk")).await?;
    let mut metrics: Vec<Option<TrialMetrics>> = planned.iter().map(|_| None).collect();
    let mut progress: Vec<Progress> = planned.iter().map(|_| Progress::default()).collect();
    let mut gait = GaitTrace::default();
    for (g, (setup, members)) in groups.into_iter().enumerate() {
        let instance = format!("{run_id}-cpg-{g}");
        let stop = Shutdown::new();
        let cctx = ServiceCtx::start_serving(session, biomim_protocol::physics::CPG_CONTROLLER, &instance).await?;
        let controller = tokio::spawn(run_controller(cctx, setup, stop.clone(), None));
        let trials: Vec<LockstepTrial> = members.iter().map(|&i| LockstepTrial { run_id: format!("{run_id}-t{i}"), trial: planned[i].cfg.clone() }).collect();
        let opts = PhysicsOptions {
            run_id: run_id.to_string(),
            controller: instance.clone(),
            deadline: std::time::Duration::from_secs(5),
            controller_wait: std::time::Duration::from_secs(30),
            spin: std::time::Duration::from_micros(biomim_physics::service::DEFAULT_SPIN_US),
            codec: biomim_protocol::lockstep::LockstepCodec::Binary,
        };
        // The recorded trial (if in this group) is logged from the simulator's side: the state it
        // sent and the targets it got, tick by tick, as the in-process loop logs them.
        let recorded = members.iter().position(|&i| planned[i].record);
        let rec = match (recorded, rrd) {
            (Some(k), Some(path)) => Some((k, biomim_dashboards::walker::WalkRecorder::with_targets(run_id, path, live, &planned[members[k]].label, 2)?)),
            _ => None,
        };
        let mut log_err = None;
        let mut observe = |k: usize, st: &biomim_protocol::physics::WalkerState, t: Option<&biomim_protocol::physics::JointTargets>| {
            progress[members[k]].push(st);
            if recorded == Some(k) {
                gait.push(st, t);
            }
            if let Some((rk, r)) = &rec {
                if *rk == k {
                    if let Err(e) = r.log(st, t) {
                        log_err.get_or_insert(e);
                    }
                }
            }
        };
        let out = run_physics_many(&physics, &trials, &opts, in_flight.min(trials.len()).max(1), Some(&mut observe), Shutdown::new()).await;
        stop.trigger();
        let _ = controller.await;
        if let Some((_, r)) = rec {
            r.finish()?;
        }
        if let Some(e) = log_err {
            tracing::warn!("rerun logging: {e}");
        }
        for (o, &i) in out?.into_iter().zip(&members) {
            // Over the bus nothing may be held or lost: a walk with a missed or rejected tick is
            // not the experiment's walk.
            if o.deadline_misses + o.rejected_replies + o.late_replies > 0 || o.controller_lost_at.is_some() {
                return Err(anyhow!(
                    "walk {} over the bus: {} deadline misses, {} rejected and {} late replies, controller lost: {:?}",
                    planned[i].label,
                    o.deadline_misses,
                    o.rejected_replies,
                    o.late_replies,
                    o.controller_lost_at
                ));
            }
            metrics[i] = Some(o.metrics);
        }
    }
    let gait_label = planned.iter().find(|p| p.record).map(|p| p.label.clone()).unwrap_or_default();
    let mut rows = Vec::new();
    for (p, m) in planned.into_iter().zip(metrics) {
        let m = m.ok_or_else(|| anyhow!("walk {} did not run", p.label))?;
        tracing::info!("walk {} (over the bus): {:.1} m in {:.1} s, fell: {}", p.label, m.distance_m, m.time_s, m.fell);
        rows.push(WalkRow { trial: p.label, metrics: m });
    }
    Ok((rows, WalkTraces { gait, gait_label, progress }))
}

/// One row of walk.md's "Against the gait data" (and walk.json's `against_gait_data`).
#[derive(Debug, Clone, Serialize)]
pub struct GaitComparisonRow {
    pub signal: String,
    /// "right", "left" or "pelvis".
    pub side: &'static str,
    pub strides: usize,
    pub walk_range_deg: f64,
    pub data_range_deg: f64,
    pub rms_deg: f64,
    pub correlation: f64,
    /// The correlation over the cycle's stance alone, its first 58 %
    /// ([`biomim_physics::stride::STANCE_SAMPLES`]).
    pub stance_correlation: f64,
    /// How late the walk's cycle runs against the data's, % of the cycle (positive: later), and
    /// its correlation at that lag ([`biomim_physics::stride::lag`]); NaN when either is flat.
    pub lag_pct: f64,
    pub lagged_correlation: f64,
    /// The same of the CPG targets' cycle (walk.json only; NaN for the pelvis).
    pub target_lag_pct: f64,
    pub target_lagged_correlation: f64,
    /// The walk's mean cycle's largest value in its swing (60–98 % of the cycle), degrees, and
    /// where, % of the cycle; the same of the data's ([`biomim_physics::stride::swing_peak`]:
    /// the knee's swing flexion, the gait data's 59° at 72 %). NaN when not read.
    pub swing_peak_deg: f64,
    pub swing_peak_pct: f64,
    pub data_swing_peak_deg: f64,
    pub data_swing_peak_pct: f64,
    /// The curves compared, degrees at 0, 2, …, 98 % of the cycle: the walk's mean cycle, the
    /// data's mean, and the CPG targets' mean cycle (empty for the pelvis, or when a stride held
    /// its last targets): `walk_human.png`'s lines as numbers.
    pub walk_mean_deg: Vec<f64>,
    pub data_mean_deg: Vec<f64>,
    pub target_mean_deg: Vec<f64>,
    /// The same of the CPG's targets for the joint over the same strides (what the network
    /// commanded, before the motors and the body); NaN for the pelvis, which no joint targets.
    pub target_range_deg: f64,
    pub target_rms_deg: f64,
}

impl GaitComparisonRow {
    /// The row of `walk`'s mean cycle against `data`'s, and of `target`'s (the CPG's) if any.
    fn new(signal: &str, side: &'static str, strides: usize, walk: &[f64], data: &[f64], target: Option<&[f64]>) -> Self {
        use biomim_physics::stride::{compare, lag, stance_correlation, swing_peak, SAMPLES};
        let c = compare(walk, data);
        let at_lag = |w: &[f64]| lag(w, data).map_or((f64::NAN, f64::NAN), |(l, c)| (100.0 * l as f64 / SAMPLES as f64, c));
        let (lag_pct, lagged_correlation) = at_lag(walk);
        let (target_lag_pct, target_lagged_correlation) = target.map_or((f64::NAN, f64::NAN), at_lag);
        let t = target.map(|t| compare(t, data));
        let (swing_peak_deg, swing_peak_pct) = swing_peak(walk).unwrap_or((f64::NAN, f64::NAN));
        let (data_swing_peak_deg, data_swing_peak_pct) = swing_peak(data).unwrap_or((f64::NAN, f64::NAN));
        Self {
            signal: signal.into(),
            side,
            strides,
            walk_range_deg: c.walk_range,
            data_range_deg: c.data_range,
            rms_deg: c.rms,
            correlation: c.correlation,
            stance_correlation: stance_correlation(walk, data),
            lag_pct,
            lagged_correlation,
            target_lag_pct,
            target_lagged_correlation,
            swing_peak_deg,
            swing_peak_pct,
            data_swing_peak_deg,
            data_swing_peak_pct,
            walk_mean_deg: walk.to_vec(),
            data_mean_deg: data.to_vec(),
            target_mean_deg: target.map_or(Vec::new(), <[f64]>::to_vec),
            target_range_deg: t.map_or(f64::NAN, |t| t.walk_range),
            target_rms_deg: t.map_or(f64::NAN, |t| t.rms),
        }
    }
}

/// The recorded trial's mean gait cycle from `from_s` on against the gait data's (the CPG's
/// fit targets): hip flexion, knee flexion and ankle dorsiflexion of each leg, normalised to
/// its own heel strikes (a foot's first contact; the data's cycle starts at heel strike and
/// describes one leg, so both legs meet the same curve), and the pelvis' rotation, its heading
/// normalised to the right foot's strikes, less each stride's mean (its level is the walk's
/// course), sign turned to the data's (internal rotation of the right side positive: at right
/// heel strike the right hip is ahead, the pelvis facing left of its course, a negative
/// [`biomim_protocol::physics::heading`]). The joints' angles are the CPG's convention, the fit
/// targets' (flexion and dorsiflexion positive). An error names what is missing.
pub fn against_gait_data(
    g: &GaitTrace,
    targets: &biomim_protocol::ga::TargetSet,
    from_s: f64,
) -> Result<(Vec<GaitComparisonRow>, Vec<biomim_dashboards::walk_figures::HumanPanel>), String> {
    use biomim_dashboards::walk_figures::{Curve, HumanPanel};
    use biomim_physics::stride::{profile, strikes_from, unwrapped};
    let right = strikes_from(&g.t, &g.contacts.iter().map(|c| c[0] || c[1]).collect::<Vec<_>>(), from_s);
    let left = strikes_from(&g.t, &g.contacts.iter().map(|c| c[2] || c[3]).collect::<Vec<_>>(), from_s);
    if right.len() < 3 || left.len() < 3 {
        return Err(format!("fewer than two strides of each foot from {from_s:.0} s on ({} and {} heel strikes)", right.len(), left.len()));
    }
    let data = |signal: &str| targets.signal(signal);
    let mut rows = Vec::new();
    let mut panels = Vec::new();
    for (j, (name, signal)) in [("hip flexion", "hip_flexion"), ("knee flexion", "knee_flexion"), ("ankle dorsiflexion", "ankle_dorsiflexion")].into_iter().enumerate() {
        let d = data(signal)?;
        let (mut walk, mut commanded) = (Vec::new(), Vec::new());
        for (side, curve, strikes, k) in [("right", Curve::Right, &right, j), ("left", Curve::Left, &left, 3 + j)] {
            let x: Vec<f64> = g.angles.iter().map(|a| a[k].to_degrees()).collect();
            let p = profile(&g.t, &x, strikes, false).ok_or_else(|| format!("{side} {name}: a stride with a non-finite angle"))?;
            // A tick that held the last targets has none (NaN): no target cycle then.
            let tx: Vec<f64> = g.targets.iter().map(|a| a[k].to_degrees()).collect();
            let tp = profile(&g.t, &tx, strikes, false);
            rows.push(GaitComparisonRow::new(name, side, p.strides, &p.mean, &d.mean_deg, tp.as_ref().map(|tp| tp.mean.as_slice())));
            walk.push((curve, p.mean));
            commanded.extend(tp.map(|tp| (curve, tp.mean)));
        }
        let title = name.to_string();
        panels.push(HumanPanel { title, data_mean: d.mean_deg.clone(), data_sd: d.sd_deg.clone(), walk, targets: commanded });
    }
    // The pelvis' heading unwrapped tick to tick (a walk that turns past ±180° stays
    // continuous), in the data's sign.
    let rotation: Vec<f64> = unwrapped(&g.headings.iter().map(|h| h[0]).collect::<Vec<_>>()).iter().map(|u| -u.to_degrees()).collect();
    let d = data("pelvis_rotation")?;
    let p = profile(&g.t, &rotation, &right, true).ok_or_else(|| "pelvis rotation: a stride with a non-finite heading".to_string())?;
    rows.push(GaitComparisonRow::new("pelvis rotation", "pelvis", p.strides, &p.mean, &d.mean_deg, None));
    let title = "pelvis rotation (internal rotation of the right side positive)".to_string();
    panels.push(HumanPanel { title, data_mean: d.mean_deg.clone(), data_sd: d.sd_deg.clone(), walk: vec![(Curve::Pelvis, p.mean)], targets: Vec::new() });
    Ok((rows, panels))
}

/// The window of `walk_gait.png`: from 10 s on (past the ramp-in), 4 s (about four strides);
/// the comparison with the gait data starts there too.
const GAIT_FROM_S: f64 = biomim_physics::stride::COMPARE_FROM_S;
const GAIT_WINDOW_S: f64 = 4.0;

/// The start-speed sweep's offsets: every 0.5 % from −1.75 % to +1.75 %, none of them a
/// start speed of step (vi)'s fixed replicas (−2 %, 0, +2 %).
pub const SWEEP: [f64; 8] = [-0.0175, -0.0125, -0.0075, -0.0025, 0.0025, 0.0075, 0.0125, 0.0175];
const SWEEP_LABEL: &str = "flat, feedback, start-speed sweep";

const SLOPE_SWEEP_LABEL: &str = "slope sweep, feedback,";
/// The report's own slope trials' (`walk.slopes_deg`): "slope +3° from 2 m on, feedback"; the
/// sweep's [`SLOPE_SWEEP_LABEL`] starts with it.
const SLOPE_LABEL: &str = "slope";

/// The slope sweep's `n` angles, degrees (`walk.slope_sweep`, `biomim walk --slope-sweep N`): the midpoints of `n`
/// equal steps across the slope trials' range (the least to the greatest of `slopes_deg`, the
/// report's −6° to +6° by default), so none is an end of the range, nor, for even `n` over a
/// range symmetric about 0, flat ground.
/// The report's five slopes sample too little: on a 0.25° grid over ±6° session 20's default
/// walker fell on −0.75°, −0.5° and +4.75°, between slopes it walked (README, "Slopes drawn
/// between"). 0: no sweep.
/// The error says what is wrong; the caller names the flag or key.
pub fn slope_sweep_angles(n: usize, slopes_deg: &[f64]) -> Result<Vec<f64>, String> {
    if n == 0 {
        return Ok(Vec::new());
    }
    if n > 400 {
        return Err("must be 0 to 400 slopes".into());
    }
    let lo = slopes_deg.iter().cloned().fold(f64::INFINITY, f64::min);
    let hi = slopes_deg.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
    if !(lo < hi) {
        return Err(format!("the slope trials ({slopes_deg:?}) span no range to sweep: give two slopes or more"));
    }
    Ok((0..n).map(|k| lo + (hi - lo) * (k as f64 + 0.5) / n as f64).collect())
}

/// walk.md's line on the slope sweep (`biomim walk --slope-sweep`), from its rows: how many of
/// the slopes walk the whole trial, a 95 % interval, and each that does not with why; None
/// without a sweep.
fn slope_sweep_line(rows: &[WalkRow]) -> Option<String> {
    let sweep: Vec<&TrialMetrics> = rows.iter().filter(|r| r.trial.starts_with(SLOPE_SWEEP_LABEL)).map(|r| &r.metrics).collect();
    let (first, last) = (sweep.first()?, sweep.last()?);
    let walked = sweep.iter().filter(|m| walks(m)).count();
    // As the rows' labels print it.
    let angle = |m: &TrialMetrics| format!("{:+.3}°", m.slope_deg);
    let not: Vec<String> = sweep
        .iter()
        .filter(|m| !walks(m))
        .map(|m| {
            if m.fell {
                format!("{} (falls at {:.1} s{})", angle(m), m.time_s, if m.off_ground { ", off the edge" } else { "" })
            } else {
                format!("{} (strides under {MIN_STRIDE_M} m)", angle(m))
            }
        })
        .collect();
    Some(format!(
        "Slope sweep (feedback, onto {n} slopes from 2 m on, evenly from {} to {}, the midpoints of equal steps across the slope trials' range): **{walked} of {n}** walk the whole trial ({}){}.",
        angle(first),
        angle(last),
        share_text(walked, sweep.len()),
        if not.is_empty() { String::new() } else { format!("; not: {}", not.join(", ")) },
        n = sweep.len(),
    ))
}

/// `k` of `n` as walk.md gives a sweep's share: "62 %; 95 % interval 41–79 %" ([`wilson_interval`]).
fn share_text(k: usize, n: usize) -> String {
    let (lo, hi) = wilson_interval(k, n);
    format!("{:.0} %; 95 % interval {:.0}–{:.0} %", 100.0 * k as f64 / n as f64, 100.0 * lo, 100.0 * hi)
}

/// The Wilson score interval (95 %, z = 1.96) of a share of `k` in `n`: how well `k` of `n`
/// starts that walk pins down the share of all nearby starts that would (Wilson 1927; it stays
/// inside [0, 1] and is fair at small n and at 0 or n, unlike the normal approximation).
pub fn wilson_interval(k: usize, n: usize) -> (f64, f64) {
    if n == 0 {
        return (0.0, 1.0);
    }
    let (z, n, p) = (1.96f64, n as f64, k as f64 / n as f64);
    let centre = p + z * z / (2.0 * n);
    let half = z * (p * (1.0 - p) / n + z * z / (4.0 * n * n)).sqrt();
    let d = 1.0 + z * z / n;
    (((centre - half) / d).max(0.0), ((centre + half) / d).min(1.0))
}

/// `n` start-speed offsets evenly spread over −1.75 % to +1.75 % (`biomim walk --sweep N`):
/// 8 gives [`SWEEP`] itself (those literals: computed offsets can differ from them in the last
/// bit, and the walks are chaotic). More starts estimate the share of starts that walk better
/// than the default's 8 (README: it moved between 2 and 10 of 11 flat starts with the ground's
/// width alone); an odd `n` includes the tuned speed itself.
pub fn sweep_offsets(n: usize) -> Result<Vec<f64>> {
    match n {
        8 => Ok(SWEEP.to_vec()),
        2..=400 => Ok((0..n).map(|k| -0.0175 + 0.035 * k as f64 / (n - 1) as f64).collect()),
        _ => Err(anyhow!("--sweep {n}: must be 2 to 400 start speeds")),
    }
}

/// Writes the trial with feedback (flat, or on a slope) tick by tick as CSV (for plotting a gait outside the
/// viewer): time, pelvis position and height, trunk tilt, pelvis roll and heading, foot loads in body weights, then every
/// joint's angle and target.
/// `speed_scale` multiplies the tuned start speed (as the ±2 % trials do): how far a walk's
/// survival carries from the start speeds step (vi) scored.
pub fn trace(s: &WalkSetup, seconds: Option<f64>, slope_deg: f64, speed_scale: f64, path: &Path) -> Result<TrialMetrics> {
    if !(speed_scale.is_finite() && (0.5..=1.5).contains(&speed_scale)) {
        return Err(anyhow!("--speed-scale {speed_scale}: must be in [0.5, 1.5]"));
    }
    let mut cfg = s.trial(seconds)?;
    cfg.biped.slope_deg = slope_deg;
    cfg.biped.initial_speed *= speed_scale;
    let mut csv = String::from("time_s,x_m,y_m,z_m,trunk_tilt_rad,pelvis_roll_rad,pelvis_yaw_rad,load_r,load_l");
    for j in biomim_protocol::physics::JOINTS.iter().chain(&["hip_abduction_r", "hip_abduction_l"]) {
        write!(csv, ",{j},{j}_target")?;
    }
    // What the balance layer measures: in the pelvis' heading frame with `walk.heading_frame`,
    // else the world's (the roll column above is always the world's).
    csv.push_str(",balance_pitch_rad,balance_roll_rad");
    // The feet's headings (yaw, as the pelvis'): with no hip rotation joint a flat stance foot's
    // heading follows the pelvis', so a walk turns where a foot pivots on the ground.
    csv.push_str(",foot_r_yaw_rad,foot_l_yaw_rad");
    // Hip rotation and its targets, for a biped with the joint (`walk.hip_rotation`,
    // `--heading-servo`) only: a trace of any other walker keeps the columns it had.
    let rotation = cfg.biped.hip_rotation.is_some();
    if rotation {
        csv.push_str(",hip_rotation_r,hip_rotation_r_target,hip_rotation_l,hip_rotation_l_target");
    }
    csv.push('\n');
    let heading_frame = cfg.feedback.heading_frame;
    let m = run_trial(&s.params, &s.structure, &s.settings, &cfg, "trace", |st, t| {
        let load = |k: usize| (st.feet[k].heel_force + st.feet[k].toe_force) / st.weight_n;
        let roll = biomim_physics::walk::sensors(st, false).roll;
        let yaw = biomim_physics::walk::heading(st.pelvis_rot);
        let _ = write!(
            csv,
            "{:.3},{:.4},{:.4},{:.4},{:.4},{roll:.4},{yaw:.4},{:.3},{:.3}",
            st.time_s,
            st.pelvis_pos[0],
            st.pelvis_pos[1],
            st.pelvis_pos[2],
            st.trunk_tilt,
            load(0),
            load(1)
        );
        for (a, b) in st.angles.iter().zip(&t.targets) {
            let _ = write!(csv, ",{a:.4},{b:.4}");
        }
        // The free biped's ab/adduction (0 and no target in sagittal mode).
        for k in 0..2 {
            let _ = write!(csv, ",{:.4},{:.4}", st.abduction.get(k).copied().unwrap_or(0.0), t.abduction.get(k).copied().unwrap_or(0.0));
        }
        let sensed = biomim_physics::walk::sensors(st, heading_frame);
        let _ = write!(csv, ",{:.4},{:.4}", sensed.trunk_pitch, sensed.roll);
        let _ = write!(csv, ",{:.4},{:.4}", st.body_heading("foot_r"), st.body_heading("foot_l"));
        if rotation {
            for k in 0..2 {
                let _ = write!(csv, ",{:.4},{:.4}", st.rotation.get(k).copied().unwrap_or(0.0), t.rotation.get(k).copied().unwrap_or(0.0));
            }
        }
        csv.push('\n');
    })?;
    std::fs::write(path, csv).map_err(|e| anyhow!("write {}: {e}", path.display()))?;
    Ok(m)
}

/// `walk.md` and `walk.json` in the run folder; returns the Markdown.
pub fn write_walk_report(run_dir: &Path, s: &WalkSetup, rows: &[WalkRow], traces: Option<&WalkTraces>) -> Result<String> {
    let mode = if s.exp.walk.sagittal {
        "**sagittal-plane mode**: the pelvis is held to the sagittal plane (lateral motion, roll and yaw locked, like a boom)"
    } else {
        "the **free 3-D biped**"
    };
    let mut md = String::new();
    let t = &s.tuning;
    let f = &t.feedback;
    writeln!(md, "# Walking experiment\n")?;
    writeln!(md, "The fitted CPG drives {mode} in rapier3d, touch sensors feeding the oscillators.\n")?;
    let joints = match s.exp.walk.joints {
        biomim_protocol::physics::Joints::Multibody => "multibody joints (reduced coordinates, like MuJoCo's)",
        biomim_protocol::physics::Joints::Impulse => "impulse joints (constraints of the iterative solver)",
    };
    let w = &s.exp.walk;
    let rotation = if w.hip_rotation { ", with hip rotation joints (a yaw hinge at each hip)" } else { "" };
    let friction = biomim_sim_biped::friction_solved(w.friction_in_bias_pass, w.stabilization_iterations);
    writeln!(
        md,
        "The biped: {joints}{rotation}, {} solver iteration(s) × {} Gauss–Seidel sweep(s) and {} stabilization sweep(s) per physics step, friction solved {friction}{}.\n",
        w.solver_iterations,
        w.pgs_iterations,
        w.stabilization_iterations,
        match s.solver_set_from {
            Some((fib, stab)) => format!(
                " (**set by `biomim walk`: step (vi) tuned this walker on {stab} stabilization sweep(s), friction solved {}**)",
                biomim_sim_biped::friction_solved(fib, stab)
            ),
            None => String::new(),
        }
    )?;
    writeln!(
        md,
        "Tuning ({}): feedback hip {:.2}, knee {:.2}, ankle {:.2}{}, trunk {:.2}, posture {:.2}, amplitude {:.2}; start speed {:.2} m/s, ramp {:.2} s, stiffness ×{:.2}, tempo ×{:.2}{}.\n",
        s.tuning_source,
        f.hip,
        f.knee,
        f.ankle,
        match s.feed_gains_set_from {
            Some([h, k, a]) => format!(" (**set by `--feed-gains`: step (vi) tuned hip {h:.2}, knee {k:.2}, ankle {a:.2}**)"),
            None => String::new(),
        },
        f.trunk,
        f.posture,
        f.amplitude,
        t.initial_speed,
        t.ramp_s,
        t.stiffness_scale,
        t.tempo,
        // The knees' own genes (`walk.knee_genes`), on top of the amplitude and the stiffness.
        {
            let knees = format!("; the knees' amplitude ×{:.2} and stiffness ×{:.2} on top", f.knee_amplitude, t.knee_stiffness);
            match (s.knees_set_from, s.exp.walk.knee_genes) {
                (Some([a, k, o]), _) => format!("{knees}, their targets {:+.1}° (**set by `--knees`: the run's ×{a:.2}, ×{k:.2} and {o:+.1}°**)", f.knee_offset.to_degrees()),
                (None, true) => knees,
                (None, false) => String::new(),
            }
        }
    )?;
    writeln!(
        md,
        "Balance (beyond the paper, SIMBICON-style): torso servo {:.2} rad/rad, damping {:.3} rad·s/rad, lean {:.3} rad; foot placement {:.2} rad/m ahead, {:.3} rad·s/m of speed. The walk starts in the posture of the CPG's pattern.\n",
        f.torso, f.posture_rate, f.lean, f.place_d, f.place_v
    )?;
    if !s.exp.walk.sagittal {
        writeln!(
            md,
            "Coronal balance (free mode, beyond the paper): roll servo {:.2} rad/rad of the stance hip's ab/adduction, lateral foot placement {:.2} rad/m and {:.3} rad·s/m; waist obliquity and rotation at {:.2} × the pattern's amplitude.\n",
            f.roll, f.place_lat_d, f.place_lat_v, f.waist
        )?;
    }
    if s.exp.walk.hip_rotation {
        writeln!(
            md,
            "Hip rotation and heading servo (free mode, beyond the paper): the hips turn {:.2} of the way from the planted foot's heading (stance) and the pelvis' (swing) to the wanted one, damping {:.3} rad·s/rad, the wanted heading steering back to the line at {:.2} rad/m (at most {:.2} rad){}.\n",
            f.yaw,
            f.yaw_rate,
            f.steer,
            biomim_cpg::controller::MAX_STEER_RAD,
            if s.heading_servo_set { "; **set by `--heading-servo`: step (vi) tuned this walker without hip rotation**" } else { "" }
        )?;
    }
    if !f.stance_feed.is_extend() || s.stance_feed_set_from.is_some() {
        writeln!(
            md,
            "Stance feed: {}{}.\n",
            match f.stance_feed {
                biomim_protocol::ga::StanceFeed::Extend => "Taga's, every loaded joint fed toward extension through the stance",
                biomim_protocol::ga::StanceFeed::Phased =>
                    "phased (beyond the paper): the loaded knee fed toward extension and the loaded ankle toward dorsiflexion in single support, both the other way (knee flexion, plantarflexion) in double support, as the gait data's stance; the hip's toward extension",
                biomim_protocol::ga::StanceFeed::PhasedKnee =>
                    "the knee phased (beyond the paper): the loaded knee fed toward extension in single support and toward flexion in double support, as the gait data's stance; the hip's and ankle's toward extension (Taga's)",
            },
            match s.stance_feed_set_from {
                Some(run) => format!("; **set by `--stance-feed`: step (vi) tuned this walker with {run}**"),
                None => String::new(),
            }
        )?;
    }
    if !f.phase_reset.is_none() || s.phase_reset_set_from.is_some() {
        use biomim_cpg::controller::{SLOPE_PLANT_LOAD, SLOPE_SWING_LOAD};
        use biomim_protocol::ga::{PhaseReset, ResetKey};
        let (joints, their) = if f.phase_reset.ankle() { ("knee and ankle oscillators", "their") } else { ("knee oscillator", "its") };
        writeln!(
            md,
            "Phase reset: {}{}.\n",
            match f.phase_reset {
                PhaseReset::None => "none".to_string(),
                rule => {
                    let event = if rule.at_toe_off() {
                        format!("toe-off (the foot's load falling below {SLOPE_SWING_LOAD} body weights after it carried {SLOPE_PLANT_LOAD})")
                    } else {
                        format!("touchdown (the foot's load rising to {SLOPE_SWING_LOAD} body weights after a swing)")
                    };
                    let hip_keyed = |whose: &str, too: &str| {
                        format!("`{rule}` (beyond the paper): at each {event} each leg's {joints} set to {their} state in the network's own rhythm at {whose} phase (its angle and rate against one recorded period){too}, so as to run in step with the hip as fitted; hips and waist untouched")
                    };
                    match rule.key(1) {
                        ResetKey::SwingStart => format!("`{rule}` (beyond the paper): at each {event} each leg's {joints} set to {their} state where {their} own swing flexion starts in the network's rhythm (where the knee rises through its mean in one recorded period), whatever the hips' phase, the same rule for both legs; hips and waist untouched"),
                        ResetKey::Hip(0) => hip_keyed("the right hip's", ", for the left leg too"),
                        ResetKey::Hip(_) => hip_keyed("the hip's", ""),
                    }
                }
            },
            match s.phase_reset_set_from {
                Some(run) => format!("; **set by `--phase-reset`: step (vi) tuned this walker with {run}**"),
                None => String::new(),
            }
        )?;
    }
    if f.slope_lean != 0.0 || s.slope_lean_set_from.is_some() {
        writeln!(
            md,
            "Slope lean (beyond the paper): the torso servo's lean moves by {} rad per rad of the slope the walker senses (a foot's rise over its last stride, uphill positive){}.\n",
            f.slope_lean,
            match s.slope_lean_set_from {
                Some(run) => format!("; **set by `--slope-lean`: step (vi) tuned this walker with {run}**"),
                None => String::new(),
            }
        )?;
    }
    writeln!(md, "Fall rule: pelvis below half its starting height, or upper body tilted beyond 45°.\n")?;
    let half_width = ground_half_width(s);
    writeln!(
        md,
        "The ground is {:.0} m wide, the walk's line down its middle{}: a walk that drifts {half_width:.0} m sideways steps off its edge and falls, marked *off the edge* below (a fall of the walk's course, not of its gait on the ground). Distance is along the line (+X). Heading is the pelvis' at the end (0°: along the line); its range is how far it swung over the trial (max − min, turns past ±180° counted whole), slow turns and all; the pelvis rotation is that range within a stride (right heel strike to the next), the mean over the strides after the first: the figure of the gait data's pelvis, which rotates over 8.9° a stride at free speed (12.8° fast; Schwartz et al. 2008); sideways is its largest offset from the line.\n",
        2.0 * half_width,
        match s.ground_half_width_m {
            Some(_) => format!(" (set by --ground-half-width; step (vi) scored its genomes on a {:.0} m wide one)", 2.0 * s.exp.walk.ground_half_width_m),
            None => " (as in step (vi)'s trials)".to_string(),
        }
    )?;
    if let Some(run) = &s.slopes_set_from {
        let list = |v: &[f64]| if v.is_empty() { "none".to_string() } else { v.iter().map(|d| format!("{d:+}°")).collect::<Vec<_>>().join(", ") };
        // `--slopes` alone walks no sweep: say so where the run has one.
        let sweep = match (s.exp.walk.slope_sweep, s.slope_sweep.len()) {
            (n, 0) if n > 0 => format!("; the run's slope sweep of {n} (`walk.slope_sweep`) not walked"),
            _ => String::new(),
        };
        writeln!(md, "The slope trials' angles were **set by `biomim walk --slopes`**: {} (the run's own: {}){sweep}.\n", list(&s.exp.walk.slopes_deg), list(run))?;
    }
    writeln!(md, "| trial | pushed | fell | time (s) | distance (m) | speed (m/s) | strides | stride period (s) | stride length (m) | cost of transport | heading (°) | heading range (°) | pelvis rotation (°) | sideways (m) |")?;
    writeln!(md, "|---|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|")?;
    let num = |x: f64, d: usize| if x.is_finite() { format!("{x:.d$}") } else { "–".into() };
    for r in rows {
        let m = &r.metrics;
        writeln!(
            md,
            "| {} | {} | {} | {:.1} | {} | {} | {} | {} | {} | {} | {:.0} | {:.0} | {} | {:.2} |",
            r.trial,
            if r.trial.starts_with("push") {
                if m.pushed {
                    "yes"
                } else {
                    "no (too few strides)"
                }
            } else {
                "–"
            },
            match (m.fell, m.off_ground) {
                (true, true) => "yes, off the edge",
                (true, false) => "yes",
                (false, _) => "no",
            },
            m.time_s,
            num(m.distance_m, 2),
            num(m.mean_speed_m_s, 2),
            m.strides,
            num(m.stride_period_s, 2),
            num(m.stride_length_m, 2),
            num(m.cost_of_transport, 2),
            m.heading_end_rad.to_degrees(),
            m.heading_range_rad.to_degrees(),
            num(m.pelvis_rotation_rad.to_degrees(), 1),
            m.sideways_max_m
        )?;
    }
    if let Some(flat) = rows.first() {
        writeln!(
            md,
            "\nGoal (with feedback, flat, ≥ 60 s and ≥ 20 strides without a fall, strides of at least {MIN_STRIDE_M} m on average; {}): {}.",
            if s.exp.walk.sagittal { "sagittal-plane mode" } else { "free 3-D" },
            goal_verdict(&flat.metrics)
        )?;
    }
    let sweep: Vec<&TrialMetrics> = rows.iter().filter(|r| r.trial.starts_with(SWEEP_LABEL)).map(|r| &r.metrics).collect();
    if !sweep.is_empty() {
        let walked = sweep.iter().filter(|m| walks(m)).count();
        let in_place = sweep.iter().filter(|m| !m.fell && !walks(m)).count();
        let falls: Vec<f64> = sweep.iter().filter(|m| m.fell).map(|m| m.time_s).collect();
        let off = sweep.iter().filter(|m| m.fell && m.off_ground).count();
        let off = if off > 0 { format!(" ({off} of them off the ground's edge)") } else { String::new() };
        let range = match falls.iter().cloned().fold(None, |r: Option<(f64, f64)>, t| Some(r.map_or((t, t), |(a, b)| (a.min(t), b.max(t))))) {
            Some((a, b)) if walked == 0 => format!("; all fall, at {a:.1}–{b:.1} s{off}"),
            Some((a, b)) => format!("; the other {} fall at {a:.1}–{b:.1} s{off}", falls.len()),
            None => String::new(),
        };
        writeln!(
            md,
            "\nStart-speed sweep (flat, feedback, from {} start speeds every {} % between −1.75 % and +1.75 % of the tuned one{}): **{walked} of {}** walk the whole trial ({}){}{range}.",
            sweep.len(),
            format!("{:.4}", 3.5 / (sweep.len().max(2) - 1) as f64).trim_end_matches('0').trim_end_matches('.'),
            if sweep.len() % 2 == 0 { ", none a speed fixed replicas score" } else { ", the tuned one among them" },
            sweep.len(),
            share_text(walked, sweep.len()),
            if in_place > 0 { format!("; {in_place} stay up on strides under {MIN_STRIDE_M} m") } else { String::new() }
        )?;
    }
    if let Some(line) = slope_sweep_line(rows) {
        writeln!(md, "\n{line}")?;
    }
    // walk.json's `against_gait_data` (with the traces only).
    let mut against: Option<Result<Vec<GaitComparisonRow>, String>> = None;
    if let Some(tr) = traces {
        // The slope sweep's trials go to walk_slopes.png alone: 48 more lines over the others
        // hid the pushes in walk_progress.png.
        let ends: Vec<(Progress, biomim_dashboards::walk_figures::TrialEnd)> = tr
            .progress
            .iter()
            .zip(rows)
            .filter(|(_, r)| !r.trial.starts_with(SLOPE_SWEEP_LABEL))
            .map(|(p, r)| {
                let m = &r.metrics;
                (p.clone(), biomim_dashboards::walk_figures::TrialEnd { label: &r.trial, fell: m.fell, off_edge: m.off_ground, time_s: m.time_s, distance_m: m.distance_m })
            })
            .collect();
        // Four seconds from 10 s on: past the ramp-in and the first strides.
        let slopes: Vec<biomim_dashboards::walk_figures::SlopePoint> = rows
            .iter()
            // The report's slopes and the sweep's ("slope sweep, …" starts with "slope" too).
            .filter(|r| r.trial.starts_with(SLOPE_LABEL))
            .map(|r| {
                let m = &r.metrics;
                biomim_dashboards::walk_figures::SlopePoint {
                    slope_deg: m.slope_deg,
                    distance_m: m.distance_m,
                    time_s: m.time_s,
                    fell: m.fell,
                    off_edge: m.off_ground,
                    swept: r.trial.starts_with(SLOPE_SWEEP_LABEL),
                }
            })
            .collect();
        let mut files = biomim_dashboards::walk_figures::write_walk_figures(run_dir, &tr.gait, &tr.gait_label, GAIT_FROM_S, GAIT_WINDOW_S, &ends, &slopes)?;
        // The recorded walk against the gait data the CPG was fitted to (beyond the paper, which
        // compares the CPG's output alone): its mean cycle from 10 s on, past the ramp-in.
        let g = &s.exp.gait;
        let compared = s.gait_targets.clone().and_then(|targets| against_gait_data(&tr.gait, &targets, GAIT_FROM_S));
        match &compared {
            Ok((rows, panels)) => {
                let (nr, nl) = (rows[0].strides, rows[1].strides);
                writeln!(
                    md,
                    "\nAgainst the gait data (the CPG's fit targets: Schwartz et al. 2008, speed {}): {}, its mean gait cycle over its strides from {GAIT_FROM_S:.0} s on ({nr} of the right foot, {nl} of the left), each leg from its own heel strikes (a foot's first contact), against the data's mean (its one leg's curve for both); the pelvis' rotation is its heading over the right foot's strides less each stride's mean, sign turned to the data's (internal rotation of the right side positive). Range: max − min of the mean cycle; RMS: of the difference from the data's mean, sample by sample (2 % apart); correlation: of the two curves' shapes (Pearson), over the whole cycle and over its stance alone (0–58 %, toe-off near 60 %); lag: how much later in its cycle the walk's curve best matches the data's shape (negative: earlier), and the correlation there; swing peak: the mean cycle's largest value from 60 % of the cycle on (the swing; for the knee its swing flexion) and where, the walk's and the data's; the CPG target's: the same of what the network commanded the joint over the same strides. walk.json's rows hold the curves.\n",
                    g.speed, tr.gait_label
                )?;
                writeln!(
                    md,
                    "| signal | side | walk range (°) | data range (°) | RMS difference (°) | correlation | stance correlation | lag (% of cycle) | correlation at lag | swing peak (° at % of cycle) | data's swing peak | CPG target's range (°) | its RMS difference (°) |"
                )?;
                writeln!(md, "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|")?;
                let peak = |v: f64, at: f64| if v.is_finite() { format!("{v:.1} at {at:.0} %") } else { "–".into() };
                let num = |x: f64| if x.is_finite() { format!("{x:.1}") } else { "–".into() };
                for r in rows {
                    let (range, rms) = (num(r.target_range_deg), num(r.target_rms_deg));
                    writeln!(
                        md,
                        "| {} | {} | {:.1} | {:.1} | {:.1} | {:.2} | {:.2} | {} | {} | {} | {} | {range} | {rms} |",
                        r.signal,
                        r.side,
                        r.walk_range_deg,
                        r.data_range_deg,
                        r.rms_deg,
                        r.correlation,
                        r.stance_correlation,
                        if r.lag_pct.is_finite() { format!("{:+.0}", r.lag_pct) } else { "–".into() },
                        if r.lagged_correlation.is_finite() { format!("{:.2}", r.lagged_correlation) } else { "–".into() },
                        peak(r.swing_peak_deg, r.swing_peak_pct),
                        peak(r.data_swing_peak_deg, r.data_swing_peak_pct),
                    )?;
                }
                let caption =
                    format!("{} from {GAIT_FROM_S:.0} s on: right blue, left orange, pelvis green, CPG target thin; gait data ({}) black ± 1 SD grey", tr.gait_label, g.speed);
                files.push(biomim_dashboards::walk_figures::write_human_figure(run_dir, &caption, panels)?);
            }
            Err(why) => writeln!(md, "\nAgainst the gait data: not compared ({}: {why}).", tr.gait_label)?,
        }
        against = Some(compared.map(|(rows, _)| rows));
        if !files.is_empty() {
            writeln!(md, "\nFigures:")?;
            for f in &files {
                let name = f.file_name().and_then(|n| n.to_str()).unwrap_or_default();
                let what = match name {
                    "walk_gait.png" => format!("{}, {GAIT_WINDOW_S:.0} s from {GAIT_FROM_S:.0} s on (or its last {GAIT_WINDOW_S:.0} s): each leg joint's angle against the CPG's target, the pelvis' and feet's headings, and the heel and toe contacts", tr.gait_label),
                    "walk_progress.png" => format!("every trial's distance along the walk over time, each fall marked{}", if s.slope_sweep.is_empty() { "" } else { " (but the slope sweep's)" }),
                    "walk_slopes.png" => "every slope trial's distance walked and time upright against its slope (the report's slopes and the slope sweep's)".to_string(),
                    "walk_human.png" => format!("{}'s mean gait cycle against the gait data's mean ± 1 SD: hip, knee and ankle of each leg, and the pelvis' rotation", tr.gait_label),
                    _ => String::new(),
                };
                writeln!(md, "- `{name}`: {what}")?;
            }
        }
    }
    std::fs::write(run_dir.join("walk.md"), &md).map_err(|e| anyhow!("write walk.md: {e}"))?;
    let mut json = serde_json::json!({"tuning": s.tuning, "tuning_source": s.tuning_source, "rows": rows});
    if let Some(c) = against {
        json["against_gait_data"] = match c {
            Ok(rows) => serde_json::json!({"from_s": GAIT_FROM_S, "speed": s.exp.gait.speed, "rows": rows}),
            Err(why) => serde_json::json!({"not_compared": why}),
        };
    }
    biomim_ga::service::write_json_atomic(&run_dir.join("walk.json"), &json)?;
    Ok(md)
}

impl WalkSetup {
    /// Gives the run's free biped hip rotation joints and its controller the heading servo
    /// `[yaw, yaw_rate, steer]` (`biomim walk --heading-servo`): for trying the servo on a
    /// walker step (vi) tuned without it. YAW, a share of the way, in [0, 1]; the others in
    /// [0, 10].
    pub fn set_heading_servo(&mut self, gains: &[f64]) -> Result<(), String> {
        let [yaw, yaw_rate, steer] = gains else {
            return Err(format!("{} values: need three, YAW,YAW_RATE,STEER", gains.len()));
        };
        for (name, g, most) in [("YAW", yaw, 1.0), ("YAW_RATE", yaw_rate, 10.0), ("STEER", steer, 10.0)] {
            if !(g.is_finite() && (0.0..=most).contains(g)) {
                return Err(format!("{name} = {g} must be in [0, {most}]"));
            }
        }
        if self.exp.walk.sagittal {
            return Err("the run's biped is sagittal (walk.sagittal = true): its pelvis cannot yaw".into());
        }
        self.exp.walk.hip_rotation = true;
        let f = &mut self.tuning.feedback;
        (f.yaw, f.yaw_rate, f.steer) = (*yaw, *yaw_rate, *steer);
        self.heading_servo_set = true;
        Ok(())
    }

    /// Walks the run's walker on another contact solver than step (vi) tuned it on (`biomim walk
    /// --friction-in-bias-pass`, `--stabilization-iterations`): rapier's friction in every
    /// Gauss–Seidel sweep or in the stabilization sweep only, and that pass's sweeps (checked
    /// by the caller, `biomim_protocol::ga::check_stabilization_iterations`). None keeps the
    /// run's. walk.md says what the run had.
    pub fn set_solver(&mut self, friction_in_bias_pass: Option<bool>, stabilization_iterations: Option<u32>) {
        let w = &mut self.exp.walk;
        let run = (w.friction_in_bias_pass, w.stabilization_iterations);
        w.friction_in_bias_pass = friction_in_bias_pass.unwrap_or(w.friction_in_bias_pass);
        w.stabilization_iterations = stabilization_iterations.unwrap_or(w.stabilization_iterations);
        if (w.friction_in_bias_pass, w.stabilization_iterations) != run {
            self.solver_set_from = Some(self.solver_set_from.unwrap_or(run));
        }
    }

    /// The controller's slope lean (`biomim walk --slope-lean`), instead of the run's
    /// `walk.slope_lean`; checked as the config key is. walk.md says what the run had.
    pub fn set_slope_lean(&mut self, k: f64) -> Result<(), String> {
        biomim_protocol::ga::check_slope_lean("the slope lean", k)?;
        let run = std::mem::replace(&mut self.exp.walk.slope_lean, k);
        self.refeed(run, k, |s| &mut s.slope_lean_set_from);
        Ok(())
    }

    /// After a `biomim walk` flag set a `walk` config key that is no gene (from `run`, the
    /// run's, to `value`): the controller's feedback taken from the problem again, and the
    /// run's own value kept in `set_from` for walk.md the first time it changes.
    fn refeed<T: PartialEq + Copy>(&mut self, run: T, value: T, set_from: fn(&mut WalkSetup) -> &mut Option<T>) {
        self.tuning.feedback = self.tuning.feedback_under(&self.exp.walk.problem(self.exp.walk.trial_s));
        let from = set_from(self);
        if from.is_none() && run != value {
            *from = Some(run);
        }
    }

    /// The touch feed's rule at the loaded knee and ankle (`biomim walk --stance-feed`),
    /// instead of the run's `walk.stance_feed`. walk.md says what the run had.
    pub fn set_stance_feed(&mut self, rule: biomim_protocol::ga::StanceFeed) {
        let run = std::mem::replace(&mut self.exp.walk.stance_feed, rule);
        self.refeed(run, rule, |s| &mut s.stance_feed_set_from);
    }

    /// When the controller re-phases each leg's knee and ankle to its hip (`biomim walk
    /// --phase-reset`), instead of the run's `walk.phase_reset`. walk.md says what the run had.
    pub fn set_phase_reset(&mut self, rule: biomim_protocol::ga::PhaseReset) {
        let run = std::mem::replace(&mut self.exp.walk.phase_reset, rule);
        self.refeed(run, rule, |s| &mut s.phase_reset_set_from);
    }

    /// The touch feed's gains into the hip, knee and ankle oscillators (`biomim walk
    /// --feed-gains`), each in [0, 10], instead of step (vi)'s: for asking what the feed does to
    /// the gait (the knees' and ankles' commands, walk.md's "Against the gait data"). walk.md
    /// says what the run had.
    pub fn set_feed_gains(&mut self, gains: &[f64]) -> Result<(), String> {
        let &[hip, knee, ankle] = gains else {
            return Err(format!("{} values: need three, HIP,KNEE,ANKLE", gains.len()));
        };
        for (name, g) in [("HIP", hip), ("KNEE", knee), ("ANKLE", ankle)] {
            if !(g.is_finite() && (0.0..=10.0).contains(&g)) {
                return Err(format!("{name} = {g} must be in [0, 10]"));
            }
        }
        let f = &mut self.tuning.feedback;
        let run = [f.hip, f.knee, f.ankle];
        (f.hip, f.knee, f.ankle) = (hip, knee, ankle);
        if self.feed_gains_set_from.is_none() && run != [hip, knee, ankle] {
            self.feed_gains_set_from = Some(run);
        }
        Ok(())
    }

    /// The knees' amplitude and stiffness factors (`biomim walk --knees`), each in [0.1, 5], on
    /// top of the shared amplitude and stiffness, instead of the run's (step (vi)'s knee genes
    /// with `walk.knee_genes`, else 1), and optionally degrees added to both knees' targets, in
    /// [−30, 30] (else the run's, 0): for asking what higher knees do to a walker before a GA
    /// tunes for them. walk.md says what the run had.
    pub fn set_knees(&mut self, values: &[f64]) -> Result<(), String> {
        let (amplitude, stiffness, offset_deg) = match *values {
            [a, s] => (a, s, self.tuning.feedback.knee_offset.to_degrees()),
            [a, s, o] => (a, s, o),
            _ => return Err(format!("{} values: need two or three, AMPLITUDE,STIFFNESS[,OFFSET_DEG]", values.len())),
        };
        for (name, x) in [("AMPLITUDE", amplitude), ("STIFFNESS", stiffness)] {
            if !(x.is_finite() && (0.1..=5.0).contains(&x)) {
                return Err(format!("{name} = {x} must be in [0.1, 5]"));
            }
        }
        if !(offset_deg.is_finite() && (-30.0..=30.0).contains(&offset_deg)) {
            return Err(format!("OFFSET_DEG = {offset_deg} must be in [-30, 30]"));
        }
        let f = &mut self.tuning.feedback;
        let run = [f.knee_amplitude, self.tuning.knee_stiffness, f.knee_offset.to_degrees()];
        (f.knee_amplitude, self.tuning.knee_stiffness, f.knee_offset) = (amplitude, stiffness, offset_deg.to_radians());
        if self.knees_set_from.is_none() && run != [amplitude, stiffness, offset_deg] {
            self.knees_set_from = Some(run);
        }
        Ok(())
    }

    /// The slope trials' angles, degrees (`biomim walk --slopes`), instead of the run's
    /// `walk.slopes_deg`; each checked as the config key is. walk.md says what the run had.
    pub fn set_slopes(&mut self, slopes_deg: &[f64]) -> Result<(), String> {
        for &deg in slopes_deg {
            biomim_protocol::ga::check_slope_deg("a slope", deg)?;
        }
        let run = std::mem::replace(&mut self.exp.walk.slopes_deg, slopes_deg.to_vec());
        if self.slopes_set_from.is_none() && run != slopes_deg {
            self.slopes_set_from = Some(run);
        }
        Ok(())
    }

    /// The controller side of the flat, feedback trial.
    pub fn controller(&self) -> biomim_physics::service::ControllerSetup {
        biomim_physics::service::ControllerSetup {
            params: self.params.clone(),
            structure: self.structure,
            settings: self.settings,
            feedback: self.tuning.feedback,
            warm_up_s: self.exp.walk.warm_up_s,
            ramp_s: self.tuning.ramp_s,
        }
    }

    /// The simulator side of the flat, feedback trial of `seconds`.
    pub fn trial(&self, seconds: Option<f64>) -> Result<biomim_physics::walk::TrialConfig> {
        let w = &self.exp.walk;
        let p = w.problem(seconds.unwrap_or(w.trial_s));
        let mut t = self.tuning.trial(&p, self.exp.cpg.dt_s, self.posture()?);
        if let Some(w) = self.ground_half_width_m {
            t.biped.ground_half_width_m = w;
        }
        Ok(t)
    }

    /// The posture the walk starts in: the CPG pattern's first targets.
    pub fn posture(&self) -> Result<[f64; 9]> {
        biomim_physics::walk::pattern_posture(&self.params, &self.structure, &self.settings, self.tuning.feedback, self.exp.walk.warm_up_s).map_err(|e| anyhow!(e))
    }
}

/// What the CPG of a walk setup commands without the body (`biomim walk RUN --at-rest`): its
/// network under the walker's tuning, fed sensors at rest (no touch, upright) for 10 s after a
/// 5 s warm-up (docs/walker.md, "The walk against the gait data").
#[derive(Debug, Clone, PartialEq)]
pub struct AtRest {
    /// Each leg joint's range of targets, degrees (hip, knee, ankle right, then left).
    pub range_deg: [(f64, f64); 6],
    /// Per leg: the rhythm's period, s (the hip target rising through its mean), over `cycles`
    /// whole cycles, and how far its knee's and ankle's commands run behind its hip's beyond
    /// the data's own timing, % of the cycle, with the correlation at the lag (`stride::lag`;
    /// None: flat).
    pub period_s: [f64; 2],
    pub cycles: [usize; 2],
    pub behind_hip: [[Option<(f64, f64)>; 2]; 2],
}

/// [`AtRest`] of a walk setup; an error when the run has no gait data or its hips do not
/// oscillate through two whole cycles in the 10 s.
pub fn cpg_at_rest(s: &WalkSetup) -> Result<AtRest> {
    use biomim_cpg::controller::{CpgController, Sensors};
    use biomim_physics::stride::{lag, profile, SAMPLES};
    let targets = s.gait_targets.as_ref().map_err(|e| anyhow!("the CPG at rest is set against the run's gait data: {e}"))?;
    let data = |signal: &str| targets.signal(signal).map(|j| &j.mean_deg).map_err(|e| anyhow!(e));
    let mut c = CpgController::new(&s.params, &s.structure, &s.settings, s.tuning.feedback).map_err(|e| anyhow!(e))?;
    c.warm_up(5.0);
    let (mut time, mut series) = (Vec::new(), vec![Vec::new(); 6]);
    for i in 0..(10.0 / s.settings.dt_s).round() as usize {
        let t = c.tick(&Sensors::default()).map_err(|e| anyhow!(e))?;
        time.push(i as f64 * s.settings.dt_s);
        for (k, x) in series.iter_mut().enumerate() {
            x.push(t[k].to_degrees());
        }
    }
    let range = |x: &[f64]| (x.iter().cloned().fold(f64::MAX, f64::min), x.iter().cloned().fold(f64::MIN, f64::max));
    let mut out = AtRest { range_deg: [(0.0, 0.0); 6], period_s: [0.0; 2], cycles: [0; 2], behind_hip: [[None; 2]; 2] };
    for (k, x) in series.iter().enumerate() {
        out.range_deg[k] = range(x);
    }
    for (leg, base) in [0usize, 3].into_iter().enumerate() {
        let marks = biomim_cpg::mean_rises(&series[base]);
        if marks.len() < 3 {
            return Err(anyhow!("the {} hip does not oscillate at rest ({} rises through its mean in 10 s)", ["right", "left"][leg], marks.len()));
        }
        let lag_of = |k: usize, signal: &str| -> Result<Option<(f64, f64)>> {
            let p = profile(&time, &series[base + k], &marks, false).ok_or_else(|| anyhow!("a non-finite target at rest"))?;
            Ok(lag(&p.mean, data(signal)?).map(|(l, c)| (100.0 * l as f64 / SAMPLES as f64, c)))
        };
        let h = lag_of(0, "hip_flexion")?.ok_or_else(|| anyhow!("the {} hip's mean cycle is flat", ["right", "left"][leg]))?.0;
        out.period_s[leg] = (time[marks[marks.len() - 1]] - time[marks[0]]) / (marks.len() - 1) as f64;
        out.cycles[leg] = marks.len() - 1;
        for (n, (k, signal)) in [(1, "knee_flexion"), (2, "ankle_dorsiflexion")].into_iter().enumerate() {
            out.behind_hip[leg][n] = lag_of(k, signal)?.map(|(l, c)| (l - h, c));
        }
    }
    Ok(out)
}

impl std::fmt::Display for AtRest {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        for (k, joint) in ["hip_r", "knee_r", "ankle_r", "hip_l", "knee_l", "ankle_l"].iter().enumerate() {
            writeln!(f, "{joint}: {:.0}..{:.0} deg", self.range_deg[k].0, self.range_deg[k].1)?;
        }
        for (leg, side) in ["right", "left"].iter().enumerate() {
            writeln!(f, "{side} hip: {} cycles of {:.3} s", self.cycles[leg], self.period_s[leg])?;
            for (n, signal) in ["knee_flexion", "ankle_dorsiflexion"].iter().enumerate() {
                match self.behind_hip[leg][n] {
                    Some((l, c)) => writeln!(f, "{side} {signal}: {l:+.0} % of the cycle behind the hip beyond the data's (correlation {c:.2} at its lag)")?,
                    None => writeln!(f, "{side} {signal}: flat")?,
                }
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// walk.md names step (vi)'s final pick when the run made one; a pick in results.json that
    /// does not read is an error, not a silent omission.
    #[test]
    fn walk_md_names_the_pick_and_a_bad_pick_is_an_error() {
        assert_eq!(pick_note(None).unwrap(), "");
        let vi = |pick: serde_json::Value| serde_json::json!({ "label": "vi", "best_genome": "ab", "pick": pick });
        let c = serde_json::json!({ "genome": "ab", "from": "generation 7 rank 4", "ga_error": 0.0105, "pick_error": 0.0106 });
        let good = vi(serde_json::json!({ "trials": 21, "draw": 3, "candidates": [c.clone(), c], "winner": 1 }));
        let note = pick_note(Some(&good)).unwrap();
        assert!(note.starts_with(" (its final pick: candidate 2 of 2, generation 7 rank 4,") && note.ends_with(')'), "{note}");
        assert_eq!(pick_note(Some(&serde_json::json!({ "label": "vi" }))).unwrap(), "", "no pick: the GA's best");
        let e = pick_note(Some(&vi(serde_json::json!({ "trials": 21, "draw": 3, "candidates": [], "winner": 0 })))).unwrap_err().to_string();
        assert!(e.contains("winner 0 of 0 candidates"), "{e}");
        let e = pick_note(Some(&vi(serde_json::json!({ "trials": "many" })))).unwrap_err().to_string();
        assert!(e.contains("invalid type"), "{e}");
    }

    /// walk.md's tuning line names step (vi)'s own seed where the run had one (`--walk-seed`),
    /// and the config's slope sweep becomes the setup's.
    #[test]
    fn the_report_names_step_vi_s_own_seed_and_takes_the_configs_slope_sweep() {
        let (mut e, _, _) = Experiment::load(None).unwrap();
        let hex = e.walk.seed_genome.clone().unwrap();
        let params = vec![0.1; biomim_cpg::biped::SLOT_COUNT];
        let setup = |e: &Experiment| {
            setup_from_parts(e.clone(), params.clone(), Some(StepViGenome::given(&hex, "a test".into())), e.gait_targets(None).map_err(|e| e.to_string()), Path::new("t")).unwrap()
        };
        let plain = setup(&e);
        assert!(plain.tuning_source.starts_with("GA step (vi) (a genome given"), "{}", plain.tuning_source);
        assert_eq!((plain.slope_sweep.len(), plain.slope_sweep[0]), (48, -5.875), "the default config's sweep");
        (e.walk.ga_seed, e.walk.slope_sweep) = (Some(5), 0);
        let seeded = setup(&e);
        assert!(seeded.tuning_source.starts_with("GA step (vi) on its own seed 5 (`walk.ga_seed`) (a genome given"), "{}", seeded.tuning_source);
        assert!(seeded.slope_sweep.is_empty());
        e.walk.slopes_deg = vec![2.0];
        e.walk.slope_sweep = 4;
        let err = setup_from_parts(e, params.clone(), None, Err("a test".into()), Path::new("t")).err().unwrap().to_string();
        assert!(err.starts_with("walk.slope_sweep = 4: the slope trials ([2.0]) span no range"), "{err}");
    }

    /// `biomim walk RUN --best-so-far`: a run stopped in step (vi) walks the last ended
    /// generation's best (the GA's first elite of the next), with step (v)'s network; a run in
    /// another step, or in step (vi)'s generation 0, is a named error.
    #[test]
    fn the_best_so_far_is_the_last_generations_best_from_the_checkpoint() {
        use biomim_ga::engine::{Advance, StagedFit};
        let dir = std::env::temp_dir().join(format!("biomim-best-so-far-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        let text = crate::experiment::PAPER_TOML.replace("generations = 2 ", "generations = 3 ").replace("population = 600 ", "population = 10 ");
        let mut e: Experiment = toml::from_str(&text).unwrap();
        (e.ga.population, e.ga.generations, e.cpg.compare_structures) = (10, 1, false);
        assert_eq!((e.walk.population, e.walk.generations), (10, 3));
        std::fs::write(dir.join("config.toml"), &text).unwrap();
        let mut fit = StagedFit::new(e.fit_config(None).unwrap()).unwrap();
        let save = |fit: &StagedFit| std::fs::write(dir.join("checkpoint.json"), serde_json::to_vec(&fit.checkpoint()).unwrap()).unwrap();
        let err = setup_from_checkpoint(&dir, None).err().unwrap().to_string();
        assert!(err.contains("checkpoint.json: no such file"), "{err}");
        save(&fit);
        let err = setup_from_checkpoint(&dir, None).err().unwrap().to_string();
        assert!(err.contains("checkpoint.json") && err.contains("in step i,") && err.contains("not in step (vi)"), "{err}");
        // Steps (i)–(v), one generation each, on made-up errors (the engine never scores).
        while fit.current().label != "vi" {
            for i in fit.pending() {
                fit.record(i, 0.5 + i as f64 * 0.01);
            }
            assert!(matches!(fit.advance(), Advance::StepDone { .. }));
        }
        save(&fit);
        let err = setup_from_checkpoint(&dir, None).err().unwrap().to_string();
        assert!(err.contains("generation 0"), "{err}");
        // A given genome needs no ended generation, only step (vi)'s network.
        let (early, _) = setup_from_checkpoint(&dir, Some(&fit.genome(2).to_hex())).unwrap();
        assert_eq!(early.params, fit.problem().base_params);
        // Generation 0 of step (vi): genome 7 scores best.
        let best = fit.genome(7).to_hex();
        for i in fit.pending() {
            fit.record(i, if i == 7 { 0.2 } else { 0.6 + i as f64 * 0.01 });
        }
        assert!(matches!(fit.advance(), Advance::Generation { .. }));
        save(&fit);
        let (setup, generation) = setup_from_checkpoint(&dir, None).unwrap();
        assert_eq!(generation, 0);
        let coding = Coding { bits: e.ga.bits, range: e.ga.range };
        let g = biomim_ga::walking::genome_from_hex(&best, e.walk.sagittal, e.walk.hip_rotation, e.walk.knee_genes, &coding).unwrap();
        let mut want = WalkTuning::decode(&g.values(&coding)).unwrap();
        want.feedback.heading_frame = e.walk.heading_frame;
        assert_eq!(setup.tuning, want, "generation 0's best genome");
        assert_eq!(setup.params, fit.problem().base_params, "step (v)'s network");
        assert!(setup.tuning_source.contains("generation 0's best of an unfinished run"), "{}", setup.tuning_source);
        assert!(setup.tuning_source.contains(&format!("genome `{best}`")), "the report names the genome: {}", setup.tuning_source);
        // `--genome`: another genome on the same network, said so; a bad one named as the flag's.
        let other = fit.genome(3).to_hex();
        let (given, _) = setup_from_checkpoint(&dir, Some(&other)).unwrap();
        let g = biomim_ga::walking::genome_from_hex(&other, e.walk.sagittal, e.walk.hip_rotation, e.walk.knee_genes, &coding).unwrap();
        let mut want = WalkTuning::decode(&g.values(&coding)).unwrap();
        want.feedback.heading_frame = e.walk.heading_frame;
        assert_eq!((given.tuning, &given.params), (want, &setup.params));
        assert!(given.tuning_source.contains("--genome") && given.tuning_source.contains(&other), "{}", given.tuning_source);
        let err = setup_from_checkpoint(&dir, Some("12ab")).err().unwrap().to_string();
        assert!(err.starts_with("--genome 12ab: "), "{err}");
        // A folder without its config is named.
        std::fs::remove_file(dir.join("config.toml")).unwrap();
        let err = setup_from_checkpoint(&dir, None).err().unwrap().to_string();
        assert!(err.contains("config.toml"), "{err}");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    fn trial(fell: bool, time_s: f64, strides: u32, stride_length_m: f64) -> TrialMetrics {
        TrialMetrics {
            mode: biomim_sim_biped::Mode::Free,
            feedback: true,
            slope_deg: 0.0,
            duration_s: 60.0,
            fell,
            time_s,
            distance_m: strides as f64 * stride_length_m,
            mean_speed_m_s: strides as f64 * stride_length_m / time_s,
            strides,
            stride_period_s: time_s / strides.max(1) as f64,
            stride_length_m,
            cost_of_transport: 1.0,
            pushed: false,
            heading_end_rad: 0.0,
            sideways_max_m: 0.0,
            heading_range_rad: 0.0,
            pelvis_rotation_rad: f64::NAN,
            off_ground: false,
        }
    }

    /// Against Wilson's formula evaluated separately (Python's `math`, session 9: 20 of 41 gives
    /// 0.3425–0.6352; 0 of 8 an upper bound of 0.3244, as the tables give).
    #[test]
    fn wilson_intervals() {
        let (lo, hi) = wilson_interval(20, 41);
        assert!((lo - 0.3425).abs() < 5e-4 && (hi - 0.6352).abs() < 5e-4, "{lo} {hi}");
        let (lo, hi) = wilson_interval(0, 8);
        assert!(lo == 0.0 && (hi - 0.3244).abs() < 5e-4, "{lo} {hi}");
        let (lo, hi) = wilson_interval(8, 8);
        assert!((lo - 0.6756).abs() < 5e-4 && hi == 1.0, "{lo} {hi}");
    }

    #[test]
    fn sweep_offsets_are_the_literals_for_8_and_spread_evenly_otherwise() {
        assert_eq!(sweep_offsets(8).unwrap(), SWEEP.to_vec());
        let o = sweep_offsets(41).unwrap();
        assert_eq!((o.len(), o[0], o[40]), (41, -0.0175, 0.0175));
        assert!(o[20].abs() < 1e-15, "the middle start is the tuned one: {}", o[20]);
        assert!(o.windows(2).all(|w| (w[1] - w[0] - 0.000875).abs() < 1e-12));
        for bad in [0, 1, 401] {
            assert!(sweep_offsets(bad).unwrap_err().to_string().contains(&format!("--sweep {bad}")));
        }
    }

    /// The slope sweep's angles are the midpoints of equal steps across the slope trials'
    /// range: 48 over the report's ±6° every 0.25° from −5.875°, never 0 or an end; bad counts
    /// and a range of one slope are named.
    #[test]
    fn slope_sweep_angles_are_midpoints_across_the_range() {
        let report = [-6.0, -3.0, 0.0, 3.0, 6.0];
        assert_eq!(slope_sweep_angles(0, &report).unwrap(), Vec::<f64>::new());
        let a = slope_sweep_angles(48, &report).unwrap();
        assert_eq!((a.len(), a[0], a[47]), (48, -5.875, 5.875));
        assert!(a.windows(2).all(|w| (w[1] - w[0] - 0.25).abs() < 1e-12) && !a.contains(&0.0));
        assert_eq!(slope_sweep_angles(2, &[4.0, -2.0]).unwrap(), vec![-0.5, 2.5], "the range whatever the order");
        assert_eq!(slope_sweep_angles(401, &report).unwrap_err(), "must be 0 to 400 slopes");
        assert_eq!(slope_sweep_angles(8, &[3.0]).unwrap_err(), "the slope trials ([3.0]) span no range to sweep: give two slopes or more");
        assert!(slope_sweep_angles(8, &[]).is_err());
        // The config's key, named by the config check.
        let (mut e, _, _) = crate::experiment::Experiment::load(None).unwrap();
        e.walk.slope_sweep = 401;
        assert_eq!(e.check().unwrap_err(), "walk.slope_sweep = 401: must be 0 to 400 slopes");
        (e.walk.slope_sweep, e.walk.slopes_deg) = (8, vec![3.0, 3.0]);
        assert_eq!(e.check().unwrap_err(), "walk.slope_sweep = 8: the slope trials ([3.0, 3.0]) span no range to sweep: give two slopes or more");
        e.walk.slopes_deg = vec![];
        e.walk.slope_sweep = 0;
        e.check().unwrap();
    }

    /// walk.md's slope-sweep line counts the slopes walked and names each that is not, with why.
    #[test]
    fn the_slope_sweep_line_names_what_does_not_walk() {
        // walk_slopes.png takes every row whose label starts with SLOPE_LABEL, the sweep's too.
        assert!(SLOPE_SWEEP_LABEL.starts_with(SLOPE_LABEL));
        let row = |deg: f64, m: TrialMetrics| WalkRow { trial: format!("{SLOPE_SWEEP_LABEL} {deg:+.3}° from 2 m on"), metrics: TrialMetrics { slope_deg: deg, ..m } };
        let flat = WalkRow { trial: "flat, feedback".into(), metrics: trial(false, 60.0, 55, 1.44) };
        assert_eq!(slope_sweep_line(&[flat.clone()]), None, "no sweep, no line");
        let off = TrialMetrics { off_ground: true, ..trial(true, 31.0, 20, 1.0) };
        let rows = [flat, row(-1.5, trial(false, 60.0, 55, 1.44)), row(-0.5, trial(true, 6.7, 4, 1.2)), row(0.5, trial(false, 60.0, 70, 0.1)), row(1.5, off)];
        let line = slope_sweep_line(&rows).unwrap();
        assert!(line.starts_with("Slope sweep (feedback, onto 4 slopes from 2 m on, evenly from -1.500° to +1.500°,"), "{line}");
        assert!(line.contains("**1 of 4** walk the whole trial (25 %; 95 % interval"), "{line}");
        assert!(line.ends_with("; not: -0.500° (falls at 6.7 s), +0.500° (strides under 0.2 m), +1.500° (falls at 31.0 s, off the edge)."), "{line}");
        let all = [row(-1.5, trial(false, 60.0, 55, 1.44)), row(1.5, trial(false, 60.0, 55, 1.44))];
        assert!(slope_sweep_line(&all).unwrap().ends_with("(100 %; 95 % interval 34–100 %)."), "{:?}", slope_sweep_line(&all));
    }

    /// The goal is a walk: 60 s, 20 strides, no fall, and strides that go somewhere. Stepping in
    /// place for the 60 s (seed 2's generation-8 elite: 75 strides of 0.06 m) is not met, and
    /// says why; the default walker (55 strides of 1.44 m) and the sagittal one (75 of 0.44 m) are.
    #[test]
    fn the_goal_wants_a_walk_not_stepping_in_place() {
        assert_eq!(goal_verdict(&trial(false, 60.0, 55, 1.44)), "**met**");
        assert_eq!(goal_verdict(&trial(false, 60.0, 75, 0.44)), "**met**");
        let v = goal_verdict(&trial(false, 60.0, 75, 0.06));
        assert!(v.starts_with("**not met**") && v.contains("shorter than the 0.2 m that counts as walking"), "{v}");
        assert!(goal_verdict(&trial(true, 26.2, 23, 1.17)).contains("falls at 26.2 s"));
        // Off the ground's edge, said so (session 8 reported that trace as a plain fall).
        let off = TrialMetrics { off_ground: true, sideways_max_m: 20.37, ..trial(true, 26.2, 23, 1.17) };
        assert_eq!(goal_verdict(&off), "**not met**: it walks off the ground's edge at 26.2 s (20.4 m sideways)");
        // A short trial (`biomim walk RUN --seconds 2`) that stays up did not fall.
        let v = goal_verdict(&trial(false, 2.0, 2, 1.0));
        assert!(v.starts_with("**not met**") && v.contains("the trial is 2.0 s") && !v.contains("falls"), "{v}");
        assert!(goal_verdict(&trial(false, 60.0, 12, 1.0)).contains("12 strides"));
        // A walk with no stride measured (NaN) is not a walk either.
        assert!(!walks(&trial(false, 60.0, 0, f64::NAN)));
    }

    /// A walk that moves as the gait data (its legs and pelvis on the data's mean curves, each
    /// leg half a cycle from the other, targets 1° above the angles) meets them: RMS near 0,
    /// shapes correlated, the targets 1° off, the pelvis' rotation read from its heading with the
    /// data's sign; a walk of too few strides is named, not compared.
    #[test]
    fn a_walk_on_the_data_curves_matches_the_gait_data() {
        let targets = biomim_ga::gait::load_targets(biomim_ga::gait::EMBEDDED_CSV, "embedded", "Free", 1.0).unwrap();
        let curve = |signal: &str| targets.signal(signal).unwrap().mean_deg.clone();
        let at = |c: &[f64], phase: f64| {
            let x = phase.rem_euclid(1.0) * 50.0;
            let (i, f) = (x.floor() as usize % 50, x.fract());
            c[i] + f * (c[(i + 1) % 50] - c[i])
        };
        let (hip, knee, ankle, pelvis) = (curve("hip_flexion"), curve("knee_flexion"), curve("ankle_dorsiflexion"), curve("pelvis_rotation"));
        let mut g = GaitTrace::default();
        // 20 s of 1 s strides at 5 ms ticks (finer than the walk's 10 ms: the interpolation
        // error of the data's 2 % samples stays small), the walk's course turning slowly (0.5°/s:
        // 10° over the walk, half a degree a stride).
        for k in 0..4000 {
            let t = k as f64 * 0.005;
            let (r, l) = (t, t + 0.5);
            let leg = |ph: f64| [at(&hip, ph), at(&knee, ph), at(&ankle, ph)].map(f64::to_radians);
            let (a, b) = (leg(r), leg(l));
            let angles = [a[0], a[1], a[2], b[0], b[1], b[2]];
            g.t.push(t);
            g.angles.push(angles);
            g.targets.push(angles.map(|x| x + 1f64.to_radians()));
            let (rd, ld) = (r.rem_euclid(1.0) < 0.6, l.rem_euclid(1.0) < 0.6);
            g.contacts.push([rd, false, false, ld]);
            g.headings.push([-(at(&pelvis, r) + 0.5 * t).to_radians(), 0.0, 0.0]);
        }
        let (rows, panels) = against_gait_data(&g, &targets, 10.0).unwrap();
        assert_eq!(rows.len(), 7);
        assert_eq!(panels.len(), 4);
        let mean_pelvis = pelvis.iter().sum::<f64>() / 50.0;
        for r in &rows {
            assert!(r.strides >= 9, "{r:?}");
            assert!(r.correlation > 0.99 && r.stance_correlation > 0.99, "{r:?}");
            assert!(r.lag_pct == 0.0 && r.lagged_correlation > 0.99, "in step with the data: {r:?}");
            assert_eq!(r.target_lag_pct.is_nan(), r.side == "pelvis", "{r:?}");
            // The curves are the ones compared: the RMS difference recomputed from them.
            assert_eq!((r.walk_mean_deg.len(), r.data_mean_deg.len()), (50, 50), "{r:?}");
            let rms = (r.walk_mean_deg.iter().zip(&r.data_mean_deg).map(|(w, d)| (w - d).powi(2)).sum::<f64>() / 50.0).sqrt();
            assert!((rms - r.rms_deg).abs() < 1e-12, "{r:?}");
            assert_eq!(r.target_mean_deg.len(), if r.side == "pelvis" { 0 } else { 50 }, "{r:?}");
            if r.side == "pelvis" {
                // Centred on each stride's mean: off by the data's own mean, and by the slow
                // turn's 0.5°/s within a stride (at most 0.25° either way).
                assert!(r.rms_deg < mean_pelvis.abs() + 0.3 && r.target_rms_deg.is_nan(), "{r:?}");
            } else {
                assert!(r.rms_deg < 0.3 && (r.walk_range_deg - r.data_range_deg).abs() < 0.3, "{r:?}");
                assert!((r.target_rms_deg - 1.0).abs() < 0.3, "{r:?}");
            }
            // A walk on the data's curves has the data's swing peak, where the data has it.
            assert!((r.swing_peak_deg - r.data_swing_peak_deg).abs() < 0.3 && r.swing_peak_pct == r.data_swing_peak_pct, "{r:?}");
            if r.signal == "knee flexion" {
                // The gait data's knee (data/gait, Free): its swing flexion peaks at 59° at 72 %.
                assert!((r.data_swing_peak_deg - 59.0).abs() < 1.0 && r.data_swing_peak_pct == 72.0, "{r:?}");
            }
        }
        // The pelvis' heading with its sign kept would swing against the data.
        g.headings.iter_mut().for_each(|h| h[0] = -h[0]);
        let (rows, _) = against_gait_data(&g, &targets, 10.0).unwrap();
        assert!(rows[6].correlation < -0.99, "{:?}", rows[6]);
        let e = against_gait_data(&g, &targets, 18.7).unwrap_err();
        assert!(e.contains("fewer than two strides") && e.contains("from 19 s on"), "{e}");
    }

    /// Step (vi)'s knee charges read the knees as walk.md does: on 25 s of the committed default
    /// walker's flat walk with feedback, `KneeTrace::fit` gives the mean of walk.md's two knee
    /// correlations and of its two knees' |walk range − data range| / data range, to the last
    /// bits; both stiff-kneed (walk.md's 60 s: 0.10 / 0.02) and swinging about half the data's
    /// range.
    #[test]
    fn the_knee_charge_reads_the_knees_as_walk_md_does() {
        let s = setup_from_run(Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/tests/fixtures/default-walker"))).unwrap();
        let targets = s.gait_targets.clone().unwrap();
        let p = plan(&s, Some(25.0)).unwrap().into_iter().find(|p| p.record).expect("the recorded flat walk");
        let (mut g, mut knees) = (GaitTrace::default(), biomim_ga::walking::KneeTrace::default());
        let m = run_trial(&s.params, &s.structure, &s.settings, &p.cfg, "t", |st, t| {
            g.push(st, Some(t));
            knees.push(st);
        })
        .unwrap();
        assert!(!m.fell, "{m:?}");
        let (rows, _) = against_gait_data(&g, &targets, GAIT_FROM_S).unwrap();
        let r: Vec<f64> = rows.iter().filter(|r| r.signal == "knee flexion").map(|r| r.correlation).collect();
        assert_eq!(r.len(), 2);
        let fit = knees.fit(&targets.signal("knee_flexion").unwrap().mean_deg);
        assert_eq!(fit.correlation, (r[0] + r[1]) / 2.0, "walk.md's knees {r:?}");
        assert!(r.iter().all(|r| r.abs() < 0.3), "{r:?}");
        let gaps: Vec<f64> = rows.iter().filter(|r| r.signal == "knee flexion").map(|r| ((r.walk_range_deg - r.data_range_deg).abs() / r.data_range_deg).min(1.0)).collect();
        assert_eq!(fit.range_gap, (gaps[0] + gaps[1]) / 2.0, "walk.md's knee ranges: gaps {gaps:?}");
        assert!(gaps.iter().all(|g| (0.3..0.7).contains(g)), "{gaps:?}");
    }

    /// The committed default walker's CPG at rest (`tests/fixtures/default-walker`) commands
    /// what docs/walker.md says of it ("The walk against the gait data" and "lag"): knees of 17–51°
    /// and 17–49°, ankles of −10° to −1° and −23° to +3°, a rhythm of 0.686 s, and knees within
    /// 2–4 % of the data's timing against its hips (correlation above 0.85), where in the walk
    /// they run 24–30 % behind: the walk's input, not the tuning, moves them.
    #[test]
    fn the_default_walkers_cpg_at_rest_keeps_its_knees_in_step_with_its_hips() {
        let s = setup_from_run(Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/tests/fixtures/default-walker"))).unwrap();
        let a = cpg_at_rest(&s).unwrap();
        print!("{a}");
        let rounded: Vec<(i64, i64)> = a.range_deg.iter().map(|&(lo, hi)| (lo.round() as i64, hi.round() as i64)).collect();
        assert_eq!(rounded, [(-1, 36), (17, 51), (-10, -1), (-2, 36), (17, 49), (-23, 3)]);
        assert!(a.period_s.iter().all(|p| (p - 0.686).abs() < 0.0005), "{:?}", a.period_s);
        for leg in 0..2 {
            let (l, c) = a.behind_hip[leg][0].expect("the knee oscillates");
            assert!(l.abs() <= 4.0 && c > 0.85, "leg {leg}: knee {l:+} %, correlation {c}");
        }
    }
}
