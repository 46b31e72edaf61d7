//! The whole SOM navigation experiment of the paper's section II:
//!
//! 1. teaching data from the [`BasicRules`] at free poses of the **training** maps;
//! 2. a 40×40 SOR map trained on it (section II.C: "The obtained map consists of 40×40 nodes");
//! 3. the SOR navigator, the rule itself and a Braitenberg vehicle driven for `steps` steps from
//!    the same start poses and seeds on the training maps, on **test** maps never used for
//!    training, and in the 6 m pool with vehicle dynamics;
//! 4. metrics per trial and per (map, controller), the goals checked, figures written.

use crate::figures;
use crate::io;
use crate::navigation::{run_trial, BraitenbergVehicle, Controller, CoverageGrid, NavError, Navigator, TrialMetrics};
use crate::rules::{teaching_data, write_teaching_csv, BasicRules, TeachingConfig, TeachingSample};
use crate::som::{BatchConfig, Data, Init, Lattice, Neighbourhood, Schedule};
use crate::sor::{Recall, SorConfig, SorMap, SorTraining, TeachingPair};
use biomim_sim_sonar::{builtin, PixelMap, Pose, Rng, SonarWorld, WorldConfig, WorldError};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::time::Instant;

#[derive(Debug, thiserror::Error)]
pub enum ExperimentError {
    #[error(transparent)]
    World(#[from] WorldError),
    #[error(transparent)]
    Nav(#[from] NavError),
    #[error(transparent)]
    Som(#[from] crate::som::SomError),
    #[error("cannot write {path}: {detail}")]
    Write { path: PathBuf, detail: String },
    #[error("unknown built-in map `{0}`")]
    UnknownMap(String),
    #[error("invalid experiment configuration: {0}")]
    Config(String),
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ExperimentConfig {
    pub name: String,
    pub seed: u64,
    /// The pixel-map simulator (kinematic unicycle).
    pub world: WorldConfig,
    /// The pool (same robot and sonars, vehicle dynamics).
    pub pool_world: WorldConfig,
    pub rules: BasicRules,
    pub teaching: TeachingConfig,
    pub sor: SorConfig,
    pub braitenberg: BraitenbergVehicle,
    pub training_maps: Vec<String>,
    pub test_maps: Vec<String>,
    pub pool: bool,
    /// Steps per trial (the goal is stated over 10,000).
    pub steps: u64,
    /// Trials (seed and start pose) per map and controller.
    pub trials_per_map: usize,
    /// Clearance of the start poses, m.
    pub start_margin_m: f64,
    /// Also evaluate a SOR map trained with bad examples (negative evaluations).
    pub with_bad_examples: bool,
    /// Worker threads for the trials (results do not depend on it).
    pub threads: usize,
}

impl Default for ExperimentConfig {
    fn default() -> Self {
        let epochs = 30;
        // Sonar noise during the trials (teaching data is always exact): 0.03 m SD, ours. It
        // breaks the limit cycles a deterministic controller falls into in a deterministic world.
        let mut world = WorldConfig::default();
        world.sonar.noise_sd_m = 0.03;
        let mut pool_world = WorldConfig::pool();
        pool_world.sonar.noise_sd_m = 0.03;
        ExperimentConfig {
            name: "som-navigation".into(),
            seed: 2026,
            world,
            pool_world,
            rules: BasicRules::default(),
            teaching: TeachingConfig::default(),
            sor: SorConfig {
                cols: 40,
                rows: 40,
                lattice: Lattice::Rectangular,
                neighbourhood: Neighbourhood::Gaussian,
                init: Init::Pca,
                training: SorTraining::Batch(BatchConfig { epochs, radius: Schedule::exponential(10.0, 0.3), learning_rate: Schedule::constant(1.0) }),
                // Chosen among variants by SOR/rule coverage on the *training* maps (see
                // services/som/README.md): the rules read nothing beyond 0.8 m, so clipping there
                // spends no nodes on irrelevant far ranges; output weight 2 separates nodes that
                // teach different directions; a final radius of 0.3 leaves almost no smoothing.
                input_clip: 0.8,
                output_weight: 2.0,
                recall: Recall::Winner,
                seed: 7,
            },
            braitenberg: BraitenbergVehicle::default(),
            training_maps: builtin::training_maps().into_iter().map(|m| m.name).collect(),
            test_maps: builtin::test_maps().into_iter().map(|m| m.name).collect(),
            pool: true,
            steps: 10_000,
            trials_per_map: 5,
            start_margin_m: 0.3,
            with_bad_examples: false,
            threads: 2,
        }
    }
}

/// Quality of the trained map.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MapQuality {
    pub teaching_samples: usize,
    pub bad_samples: usize,
    pub train_time_s: f64,
    pub quantization_error: f64,
    pub topographic_error: f64,
    /// On fresh samples from the **test** maps: mean angle between the SOR's heading and the
    /// rule's, degrees, and the share within 30°.
    pub heldout_mean_angle_error_deg: f64,
    pub heldout_within_30deg: f64,
}

/// Mean metrics of one controller on one map.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    /// `train`, `test` or `pool`.
    pub set: String,
    pub map: String,
    pub controller: String,
    pub trials: usize,
    pub steps_per_trial: u64,
    pub total_collisions: u64,
    pub collisions_per_1000_steps: f64,
    /// Trials without any collision.
    pub collision_free_trials: usize,
    /// Earliest first collision over the trials, if any.
    pub min_steps_to_first_collision: Option<u64>,
    pub mean_coverage: f64,
    /// Sample standard deviation of the coverage over the trials (0 for one trial): how far
    /// apart two controllers' means must be to mean anything.
    #[serde(default)]
    pub sd_coverage: f64,
    pub mean_clearance_m: f64,
    pub mean_turn_per_m: f64,
    pub mean_distance_m: f64,
}

/// The goals, checked.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Goals {
    /// Zero SOR collisions over every trial on every test map and in the pool.
    pub sor_zero_collisions_test_and_pool: bool,
    /// SOR mean coverage ≥ the rule's on every test map and in the pool.
    pub sor_coverage_at_least_rule: bool,
    pub notes: Vec<String>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ExperimentResult {
    pub config: ExperimentConfig,
    pub quality: MapQuality,
    pub quality_bad_examples: Option<MapQuality>,
    pub summaries: Vec<Summary>,
    pub trials: Vec<TrialMetrics>,
    pub goals: Goals,
    pub elapsed_s: f64,
}

fn maps_by_name(names: &[String]) -> Result<Vec<PixelMap>, ExperimentError> {
    names.iter().map(|n| builtin::by_name(n).ok_or_else(|| ExperimentError::UnknownMap(n.clone()))).collect()
}

fn angle_between(a: [f64; 2], b: [f64; 2]) -> f64 {
    let d = (a[1].atan2(a[0]) - b[1].atan2(b[0])).abs().to_degrees() % 360.0;
    d.min(360.0 - d)
}

fn quality(map: &SorMap, pairs: &[TeachingPair], heldout: &[TeachingSample], t: f64, bad: usize) -> Result<MapQuality, ExperimentError> {
    let good: Vec<f64> = pairs.iter().filter(|p| p.evaluation > 0.0).map(|p| map.encode_pair(&p.input, &p.output)).collect::<Result<Vec<_>, _>>()?.concat();
    let data = Data::new(map.som.dim(), good)?;
    let mut err = 0.0;
    let mut within = 0usize;
    for s in heldout {
        let y = map.recall(&s.ranges_m)?;
        let a = angle_between([y[0], y[1]], s.target);
        err += a;
        if a <= 30.0 {
            within += 1;
        }
    }
    let n = heldout.len().max(1) as f64;
    Ok(MapQuality {
        teaching_samples: pairs.len(),
        bad_samples: bad,
        train_time_s: t,
        quantization_error: map.som.quantization_error(&data)?,
        topographic_error: map.som.topographic_error(&data)?,
        heldout_mean_angle_error_deg: err / n,
        heldout_within_30deg: within as f64 / n,
    })
}

struct Job {
    map: usize,
    controller: usize,
    trial: usize,
    start: Pose,
    seed: u64,
}

/// Paths kept for the figures: (set, map, controller) → paths of the first two trials.
pub type PathFigure = (String, String, String, Vec<Vec<(f64, f64)>>, Vec<(f64, f64)>);

/// Runs the experiment. With `out_dir`, writes `config.json`, `teaching.csv`, `sor_map.json`,
/// `results.json`, `report.md` and the figures there.
pub fn run_experiment(cfg: &ExperimentConfig, out_dir: Option<&Path>) -> Result<ExperimentResult, ExperimentError> {
    let t0 = Instant::now();
    if cfg.steps == 0 || cfg.trials_per_map == 0 {
        return Err(ExperimentError::Config("steps and trials_per_map must be > 0".into()));
    }
    let train_maps = maps_by_name(&cfg.training_maps)?;
    let test_maps = maps_by_name(&cfg.test_maps)?;
    if train_maps.is_empty() {
        return Err(ExperimentError::Config("no training map".into()));
    }
    let write_err = |p: &Path, e: String| ExperimentError::Write { path: p.to_path_buf(), detail: e };
    if let Some(d) = out_dir {
        std::fs::create_dir_all(d).map_err(|e| write_err(d, e.to_string()))?;
        let p = d.join("config.json");
        std::fs::write(&p, serde_json::to_string_pretty(cfg).unwrap_or_default()).map_err(|e| write_err(&p, e.to_string()))?;
    }

    // 1. Teaching data (good examples only for the main map).
    let mut tcfg = cfg.teaching.clone();
    tcfg.seed = cfg.seed ^ cfg.teaching.seed;
    tcfg.bad_examples = false;
    let samples = teaching_data(&train_maps, &cfg.world, &cfg.rules, &tcfg)?;
    let pairs: Vec<TeachingPair> = samples.iter().map(|s| s.pair()).collect();
    // Held-out samples from the test maps (never trained on) for the agreement figure.
    let mut hcfg = tcfg.clone();
    hcfg.samples_per_map = 1000;
    hcfg.seed = tcfg.seed.wrapping_add(991);
    let heldout = teaching_data(if test_maps.is_empty() { &train_maps } else { &test_maps }, &cfg.world, &cfg.rules, &hcfg)?;

    // 2. The SOR map.
    let mut sor_cfg = cfg.sor.clone();
    sor_cfg.seed ^= cfg.seed;
    let t = Instant::now();
    let sor = SorMap::train(&pairs, &sor_cfg)?;
    let train_s = t.elapsed().as_secs_f64();
    let q = quality(&sor, &pairs, &heldout, train_s, 0)?;

    let mut sor_bad = None;
    let mut q_bad = None;
    if cfg.with_bad_examples {
        let mut bcfg = tcfg.clone();
        bcfg.bad_examples = true;
        let bsamples = teaching_data(&train_maps, &cfg.world, &cfg.rules, &bcfg)?;
        let bpairs: Vec<TeachingPair> = bsamples.iter().map(|s| s.pair()).collect();
        let nbad = bpairs.iter().filter(|p| p.evaluation < 0.0).count();
        let t = Instant::now();
        let m = SorMap::train(&bpairs, &sor_cfg)?;
        let s = t.elapsed().as_secs_f64();
        q_bad = Some(quality(&m, &bpairs, &heldout, s, nbad)?);
        sor_bad = Some(m);
    }

    if let Some(d) = out_dir {
        let p = d.join("teaching.csv");
        write_teaching_csv(&p, &samples).map_err(|e| write_err(&p, e.to_string()))?;
        let p = d.join("sor_map.json");
        io::save_sor(&p, &sor, serde_json::json!({ "experiment": cfg.name, "seed": cfg.seed }))?;
        let fig = |name: &str, c: figures::Canvas| -> Result<(), ExperimentError> {
            let p = d.join(name);
            c.save(&p).map_err(|e| write_err(&p, e.to_string()))
        };
        fig("fig2_heading_map.png", figures::heading_map(&sor, 10))?;
        fig("u_matrix.png", figures::u_matrix_image(&sor.som, Some(sor.input_mask()), 10))?;
        // Fig. 3 for a reading in a corner-like situation: wall ahead and to the right.
        let reading = [2.0, 0.35, 0.45, 1.5, 1.2, 0.5];
        fig("fig3_winner.png", figures::winner_figure(&sor, &reading, 10)?)?;
    }

    // 3. Trials.
    let mut controllers = vec![
        Navigator::new(Controller::Sor(Box::new(sor.clone()))),
        Navigator::new(Controller::Rule(cfg.rules.clone())),
        Navigator::new(Controller::Braitenberg(cfg.braitenberg.clone())),
    ];
    if let Some(m) = &sor_bad {
        controllers.push(Navigator::new(Controller::Sor(Box::new(m.clone()))));
    }
    let ctrl_name = |c: usize| if c == 3 { "sor_bad_examples".to_string() } else { controllers[c].controller.name().to_string() };
    let mut all_maps: Vec<(&'static str, PixelMap, WorldConfig)> = Vec::new();
    for m in &train_maps {
        all_maps.push(("train", m.clone(), cfg.world.clone()));
    }
    for m in &test_maps {
        all_maps.push(("test", m.clone(), cfg.world.clone()));
    }
    if cfg.pool {
        all_maps.push(("pool", builtin::pool(), cfg.pool_world.clone()));
    }
    let grids: Vec<CoverageGrid> = all_maps.iter().map(|(_, m, w)| CoverageGrid::new(m, w.robot.radius_m)).collect();
    let mut jobs = Vec::new();
    for (mi, (_, map, wcfg)) in all_maps.iter().enumerate() {
        for trial in 0..cfg.trials_per_map {
            let seed = cfg.seed.wrapping_mul(1_000_003).wrapping_add((mi * 1000 + trial) as u64);
            let mut rng = Rng::stream(seed, 0x5747);
            let start = SonarWorld::random_free_pose(map, wcfg, cfg.start_margin_m, &mut rng)?;
            for c in 0..controllers.len() {
                jobs.push(Job { map: mi, controller: c, trial, start, seed });
            }
        }
    }
    let threads = cfg.threads.clamp(1, 64);
    let results: Vec<Result<(usize, crate::navigation::Trial), NavError>> = std::thread::scope(|s| {
        let chunks: Vec<Vec<usize>> = (0..threads).map(|t| (t..jobs.len()).step_by(threads).collect()).collect();
        let handles: Vec<_> = chunks
            .into_iter()
            .map(|idxs| {
                let (jobs, all_maps, grids, controllers) = (&jobs, &all_maps, &grids, &controllers);
                s.spawn(move || {
                    idxs.into_iter()
                        .map(|i| {
                            let j = &jobs[i];
                            let (_, map, wcfg) = &all_maps[j.map];
                            run_trial(map, wcfg, &controllers[j.controller], j.start, cfg.steps, j.seed, Some(&grids[j.map])).map(|t| (i, t))
                        })
                        .collect::<Vec<_>>()
                })
            })
            .collect();
        handles.into_iter().flat_map(|h| h.join().unwrap_or_default()).collect()
    });
    let mut trials: Vec<Option<crate::navigation::Trial>> = (0..jobs.len()).map(|_| None).collect();
    for r in results {
        let (i, t) = r?;
        trials[i] = Some(t);
    }
    if trials.iter().any(|t| t.is_none()) {
        return Err(ExperimentError::Config("a trial thread panicked".into()));
    }
    let trials: Vec<crate::navigation::Trial> = trials.into_iter().flatten().collect();
    let mut metrics = Vec::new();
    for (j, t) in jobs.iter().zip(&trials) {
        let mut m = t.metrics.clone();
        m.controller = ctrl_name(j.controller);
        metrics.push(m);
    }

    // 4. Summaries.
    let mut summaries = Vec::new();
    for (mi, (set, map, _)) in all_maps.iter().enumerate() {
        for c in 0..controllers.len() {
            let ts: Vec<&TrialMetrics> = jobs.iter().zip(&metrics).filter(|(j, _)| j.map == mi && j.controller == c).map(|(_, m)| m).collect();
            let n = ts.len().max(1) as f64;
            let mean = |f: &dyn Fn(&TrialMetrics) -> f64| ts.iter().map(|m| f(m)).sum::<f64>() / n;
            let total: u64 = ts.iter().map(|m| m.collisions).sum();
            summaries.push(Summary {
                set: set.to_string(),
                map: map.name.clone(),
                controller: ctrl_name(c),
                trials: ts.len(),
                steps_per_trial: cfg.steps,
                total_collisions: total,
                collisions_per_1000_steps: total as f64 * 1000.0 / (cfg.steps as f64 * n),
                collision_free_trials: ts.iter().filter(|m| m.collisions == 0).count(),
                min_steps_to_first_collision: ts.iter().filter_map(|m| m.steps_to_first_collision).min(),
                mean_coverage: mean(&|m| m.coverage),
                sd_coverage: {
                    let mu = mean(&|m| m.coverage);
                    if ts.len() > 1 {
                        (ts.iter().map(|m| (m.coverage - mu).powi(2)).sum::<f64>() / (n - 1.0)).sqrt()
                    } else {
                        0.0
                    }
                },
                mean_clearance_m: mean(&|m| m.mean_clearance_m),
                mean_turn_per_m: mean(&|m| m.turn_per_m),
                mean_distance_m: mean(&|m| m.distance_m),
            });
        }
    }

    // 5. Goals.
    let mut notes = Vec::new();
    let mut zero = true;
    let mut cover = true;
    for s in summaries.iter().filter(|s| s.controller == "sor" && s.set != "train") {
        if s.total_collisions > 0 {
            zero = false;
            notes.push(format!("SOR: {} collisions on {} ({} trials × {} steps)", s.total_collisions, s.map, s.trials, s.steps_per_trial));
        }
        if let Some(r) = summaries.iter().find(|r| r.controller == "rule" && r.map == s.map) {
            if s.mean_coverage + 1e-12 < r.mean_coverage {
                cover = false;
                notes.push(format!(
                    "SOR coverage {:.3} < rule {:.3} on {} (SD over the {} trials: {:.3} and {:.3})",
                    s.mean_coverage, r.mean_coverage, s.map, s.trials, s.sd_coverage, r.sd_coverage
                ));
            }
        }
    }
    let goals = Goals { sor_zero_collisions_test_and_pool: zero, sor_coverage_at_least_rule: cover, notes };
    let result = ExperimentResult { config: cfg.clone(), quality: q, quality_bad_examples: q_bad, summaries, trials: metrics, goals, elapsed_s: t0.elapsed().as_secs_f64() };

    if let Some(d) = out_dir {
        let p = d.join("results.json");
        std::fs::write(&p, serde_json::to_string_pretty(&result).unwrap_or_default()).map_err(|e| write_err(&p, e.to_string()))?;
        // Fig. 4: trajectories of the first two trials per map and controller.
        for (mi, (_, map, wcfg)) in all_maps.iter().enumerate() {
            for c in 0..controllers.len() {
                let sel: Vec<&crate::navigation::Trial> = jobs.iter().zip(&trials).filter(|(j, _)| j.map == mi && j.controller == c && j.trial < 2).map(|(_, t)| t).collect();
                let paths: Vec<Vec<(f64, f64)>> = sel.iter().map(|t| t.path.clone()).collect();
                let hits: Vec<(f64, f64)> = sel.iter().flat_map(|t| t.collision_points.clone()).collect();
                let img = figures::trajectories(map, &paths, &hits, wcfg.robot.radius_m, 2);
                let p = d.join(format!("fig4_{}_{}.png", map.name, ctrl_name(c)));
                img.save(&p).map_err(|e| write_err(&p, e.to_string()))?;
            }
        }
        let p = d.join("report.md");
        std::fs::write(&p, report_md(&result)).map_err(|e| write_err(&p, e.to_string()))?;
    }
    Ok(result)
}

/// A Markdown report of the result.
pub fn report_md(r: &ExperimentResult) -> String {
    let mut s = String::new();
    let q = &r.quality;
    s.push_str(&format!(
        "# {}\n\nSeed {}, {} steps per trial, {} trials per map and controller. Elapsed {:.1} s.\n\n",
        r.config.name, r.config.seed, r.config.steps, r.config.trials_per_map, r.elapsed_s
    ));
    s.push_str(&format!(
        "## SOR map ({}×{})\n\n{} teaching samples; trained in {:.2} s; QE {:.4}, TE {:.4}; on held-out samples from the test maps the SOR heading is within 30° of the rule's for {:.1} % (mean angle error {:.1}°).\n\n",
        r.config.sor.cols, r.config.sor.rows, q.teaching_samples, q.train_time_s, q.quantization_error, q.topographic_error, 100.0 * q.heldout_within_30deg, q.heldout_mean_angle_error_deg
    ));
    if let Some(b) = &r.quality_bad_examples {
        s.push_str(&format!("With bad examples: {} of {} samples have E < 0; within 30°: {:.1} %.\n\n", b.bad_samples, b.teaching_samples, 100.0 * b.heldout_within_30deg));
    }
    s.push_str("Figures: `fig2_heading_map.png` (Fig. 2), `u_matrix.png`, `fig3_winner.png` (Fig. 3), `fig4_<map>_<controller>.png` (Fig. 4).\n\n");
    s.push_str("## Navigation\n\n| set | map | controller | collisions | /1000 steps | collision-free trials | first collision (min step) | coverage (± SD) | clearance (m) | turn (rad/m) | distance (m) |\n|---|---|---|---|---|---|---|---|---|---|---|\n");
    for m in &r.summaries {
        s.push_str(&format!(
            "| {} | {} | {} | {} | {:.3} | {}/{} | {} | {:.3} ± {:.3} | {:.3} | {:.3} | {:.0} |\n",
            m.set,
            m.map,
            m.controller,
            m.total_collisions,
            m.collisions_per_1000_steps,
            m.collision_free_trials,
            m.trials,
            m.min_steps_to_first_collision.map_or("—".to_string(), |v| v.to_string()),
            m.mean_coverage,
            m.sd_coverage,
            m.mean_clearance_m,
            m.mean_turn_per_m,
            m.mean_distance_m
        ));
    }
    s.push_str(&format!(
        "\n## Goals\n\n- zero SOR collisions on every test map and in the pool: **{}**\n- SOR coverage ≥ rule's on every test map and in the pool: **{}**\n",
        if r.goals.sor_zero_collisions_test_and_pool { "met" } else { "not met" },
        if r.goals.sor_coverage_at_least_rule { "met" } else { "not met" }
    ));
    for n in &r.goals.notes {
        s.push_str(&format!("  - {n}\n"));
    }
    s
}
