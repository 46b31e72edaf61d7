//! Experiment configs (TOML): `experiments/paper.toml` is embedded as the default.

use anyhow::{anyhow, Result};
use biomim_ga::engine::{FitConfig, GaConfig};
use biomim_ga::gait::{load_targets, EMBEDDED_CSV};
use biomim_protocol::ga::{EvalSettings, LegLinks, Structure};
use serde::{Deserialize, Serialize};
use std::path::Path;

pub const PAPER_TOML: &str = include_str!("../experiments/paper.toml");

#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Experiment {
    pub name: String,
    pub seed: u64,
    pub ga: GaConfig,
    pub cpg: CpgConfig,
    pub gait: GaitConfig,
    pub distribution: Distribution,
    /// Step (vi) and the walking experiment (issue 3).
    pub walk: WalkConfig,
    /// The SOM navigation experiment (issue 4). Optional in a file: the defaults are the paper's.
    #[serde(default)]
    pub navigation: NavigationConfig,
}

/// The SOM navigation experiment's settings people change (the rest is
/// `biomim_som::experiment::ExperimentConfig::default()`, documented there).
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct NavigationConfig {
    pub seed: u64,
    /// Steps per trial; the goal (zero collisions) is stated over 10,000.
    pub steps: u64,
    pub trials_per_map: usize,
    /// Sonar noise during the trials, m (teaching data is always exact).
    pub sonar_noise_sd_m: f64,
    pub training_maps: Vec<String>,
    pub test_maps: Vec<String>,
    /// Also navigate the 6 m pool (the Twin-Burger experiment).
    pub pool: bool,
    /// The SOR map: nodes (the paper's 40 × 40) and batch epochs.
    pub cols: usize,
    pub rows: usize,
    pub epochs: usize,
    /// Also evaluate a map trained with bad examples (SOR's negative evaluations).
    pub with_bad_examples: bool,
    /// Recall: 0 for the winner's output (the paper, Fig. 3); γ > 0 (encoded input units) for
    /// the similarity-weighted average of the nodes' outputs, weights exp(−d²/2γ²).
    pub recall_gamma: f64,
    /// Steps of the replay of one SOR trial per test map and the pool into navigation.rrd (the
    /// live view: map, robot, sonar rays, SOM with the winner); 0 for none.
    pub replay_steps: u64,
}

impl Default for NavigationConfig {
    fn default() -> Self {
        let d = biomim_som::experiment::ExperimentConfig::default();
        NavigationConfig {
            seed: d.seed,
            steps: d.steps,
            trials_per_map: d.trials_per_map,
            sonar_noise_sd_m: d.world.sonar.noise_sd_m,
            training_maps: d.training_maps,
            test_maps: d.test_maps,
            pool: d.pool,
            cols: d.sor.cols,
            rows: d.sor.rows,
            epochs: match d.sor.training {
                biomim_som::SorTraining::Batch(b) => b.epochs,
                biomim_som::SorTraining::Online(_) => 30,
            },
            with_bad_examples: d.with_bad_examples,
            recall_gamma: match d.sor.recall {
                biomim_som::Recall::Winner => 0.0,
                biomim_som::Recall::WeightedAverage { gamma } => gamma,
            },
            replay_steps: 2000,
        }
    }
}

impl NavigationConfig {
    /// The full experiment configuration; errors name the field.
    pub fn experiment_config(&self) -> Result<biomim_som::experiment::ExperimentConfig, String> {
        let mut c = biomim_som::experiment::ExperimentConfig::default();
        for (field, maps) in [("navigation.training_maps", &self.training_maps), ("navigation.test_maps", &self.test_maps)] {
            if maps.is_empty() {
                return Err(format!("{field} is empty"));
            }
            if let Some(m) = maps.iter().find(|m| biomim_sim_sonar::builtin::by_name(m).is_none()) {
                return Err(format!("{field}: no built-in map `{m}` (known: {})", biomim_sim_sonar::builtin::NAMES.join(", ")));
            }
        }
        if self.steps == 0 || self.trials_per_map == 0 {
            return Err("navigation.steps and navigation.trials_per_map must be at least 1".into());
        }
        if !(2..=200).contains(&self.cols) || !(2..=200).contains(&self.rows) {
            return Err(format!("navigation.cols × rows = {} × {} must be 2..=200 each", self.cols, self.rows));
        }
        if self.epochs == 0 {
            return Err("navigation.epochs must be at least 1".into());
        }
        if !(self.sonar_noise_sd_m.is_finite() && self.sonar_noise_sd_m >= 0.0) {
            return Err(format!("navigation.sonar_noise_sd_m = {} must be >= 0", self.sonar_noise_sd_m));
        }
        c.seed = self.seed;
        c.steps = self.steps;
        c.trials_per_map = self.trials_per_map;
        c.world.sonar.noise_sd_m = self.sonar_noise_sd_m;
        c.pool_world.sonar.noise_sd_m = self.sonar_noise_sd_m;
        c.training_maps = self.training_maps.clone();
        c.test_maps = self.test_maps.clone();
        c.pool = self.pool;
        c.sor.cols = self.cols;
        c.sor.rows = self.rows;
        if let biomim_som::SorTraining::Batch(b) = &mut c.sor.training {
            b.epochs = self.epochs;
        }
        c.with_bad_examples = self.with_bad_examples;
        if !(self.recall_gamma.is_finite() && self.recall_gamma >= 0.0) {
            return Err(format!("navigation.recall_gamma = {} must be >= 0 (0: the winner's output)", self.recall_gamma));
        }
        c.sor.recall = if self.recall_gamma == 0.0 { biomim_som::Recall::Winner } else { biomim_som::Recall::WeightedAverage { gamma: self.recall_gamma } };
        Ok(c)
    }
}

fn is_zero_usize(n: &usize) -> bool {
    *n == 0
}

fn default_ga_replicas() -> u32 {
    1
}

#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct WalkConfig {
    /// Run GA step (vi): walk tuning with physics in the loop.
    pub ga_step: bool,
    pub population: usize,
    pub generations: u32,
    /// Simulated seconds per step-(vi) trial.
    pub ga_trial_s: f64,
    /// Step-(vi) trials per genome, at start speeds spread ±2 % (the score is their mean).
    #[serde(default = "default_ga_replicas")]
    pub ga_replicas: u32,
    /// Step (vi) also walks each genome onto a slope of −this and +this degrees (absent or 0:
    /// flat trials only).
    #[serde(default)]
    pub ga_slope_deg: f64,
    /// Step (vi)'s replicas start at speeds drawn anew each generation (±2 %) rather than the
    /// fixed −2 %, …, +2 %, so a genome cannot pass by memorising its trials (absent: fixed).
    #[serde(default)]
    pub ga_fresh_trials: bool,
    /// Step (vi) also walks each genome onto this many slopes drawn anew each generation,
    /// alternately down and up, each steepness uniform over (0, `ga_slope_deg`]
    /// (`WalkProblem::drawn_slopes`; needs `ga_fresh_trials`; absent or 0: none).
    #[serde(default, skip_serializing_if = "biomim_protocol::ga::is_zero_u32")]
    pub ga_drawn_slopes: u32,
    /// The final pick walks each candidate onto this many slopes drawn for it the same way
    /// (`biomim_ga::engine::PickConfig::drawn_slopes`; absent or 0: none).
    #[serde(default, skip_serializing_if = "biomim_protocol::ga::is_zero_u32")]
    pub ga_pick_drawn_slopes: u32,
    /// A step-(vi) trial that ends upright loses this much credit per radian the pelvis' heading
    /// swung over it, at most its completion credit, m/rad (`WalkProblem::heading_m_per_rad`,
    /// `biomim_ga::walking::trial_credit`; absent or 0: none, every run before the option).
    #[serde(default, skip_serializing_if = "biomim_protocol::ga::is_zero")]
    pub ga_heading_m_per_rad: f64,
    /// Every step-(vi) trial loses this much credit per metre its pelvis strayed sideways from
    /// its line at most, its credit floored at 0, m/m (`WalkProblem::path_m_per_m`,
    /// `biomim_ga::walking::trial_credit`; absent or 0: none, every run before the option).
    #[serde(default, skip_serializing_if = "biomim_protocol::ga::is_zero")]
    pub ga_path_m_per_m: f64,
    /// A step-(vi) trial that ends upright loses up to this much credit as its knees walk unlike
    /// the gait data's: K · (1 − r̄)/2, r̄ its two knees' correlation with the data's over the
    /// mean gait cycle from 10 s on, with the heading's charge at most its completion credit, m
    /// (`WalkProblem::knee_shape_m`, `biomim_ga::walking::trial_credit_with_knees`; absent or 0:
    /// none, every run before the option).
    #[serde(default, skip_serializing_if = "biomim_protocol::ga::is_zero")]
    pub ga_knee_shape_m: f64,
    /// A step-(vi) trial that ends upright loses up to this much credit as its knees swing
    /// through another range than the gait data's: G · ḡ, ḡ the mean over its two knees of
    /// |range − the data's| / the data's (at most 1), with the heading's and the shape's charges
    /// at most its completion credit, m (`WalkProblem::knee_range_m`,
    /// `biomim_ga::walking::trial_credit_with_knees`; absent or 0: none, every run before the
    /// option).
    #[serde(default, skip_serializing_if = "biomim_protocol::ga::is_zero")]
    pub ga_knee_range_m: f64,
    /// The balance layer measures in the pelvis' heading frame rather than the world's (free
    /// mode; absent: the world's).
    #[serde(default)]
    pub heading_frame: bool,
    /// The controller's slope lean, rad of the torso servo's lean per rad of the slope it
    /// senses, uphill positive (`biomim_cpg::controller::Feedback::slope_lean`), for step (vi)'s
    /// trials and the walking experiment alike; not a gene (absent or 0: none, every run before
    /// the option).
    #[serde(default, skip_serializing_if = "biomim_protocol::ga::is_zero")]
    pub slope_lean: f64,
    /// The touch feed's rule at the loaded knee and ankle, "extend" (Taga's, through the stance),
    /// "phased" (by support, from the gait data) or "phased_knee" (the knee alone phased;
    /// `biomim_protocol::ga::StanceFeed`), for
    /// step (vi)'s trials and the walking experiment alike; not a gene (absent: "extend", every
    /// run before the option).
    #[serde(default, skip_serializing_if = "biomim_protocol::ga::StanceFeed::is_extend")]
    pub stance_feed: biomim_protocol::ga::StanceFeed,
    /// When the controller sets each leg's knee and ankle back in step with its hip: "none",
    /// "touchdown", "touchdown_knee", "toe_off" or "toe_off_knee"
    /// (`biomim_protocol::ga::PhaseReset`), for step (vi)'s trials and the walking experiment
    /// alike; not a gene (absent: "none", every run before the option).
    #[serde(default, skip_serializing_if = "biomim_protocol::ga::PhaseReset::is_none")]
    pub phase_reset: biomim_protocol::ga::PhaseReset,
    /// Half the ground's width across the walk, m, for step (vi)'s trials and the walking
    /// experiment alike (absent: 20, the 40 m wide world of every run so far). Session 9: on
    /// it the default walker walked 60 s from 20 of 41 starts, 13 of the 21 falls off the edge;
    /// on 400 m and 2,000 m wide ground from 34 and 37 (README).
    #[serde(default = "biomim_protocol::ga::forty_metre_ground")]
    pub ground_half_width_m: f64,
    /// Free mode: the hips have rotation joints, and the controller a heading servo that keeps
    /// the walker on its line; its three gains are step-(vi) genes (absent: false, the biped and
    /// genome of every run before the option; docs/walker.md, "Hip rotation").
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub hip_rotation: bool,
    /// Step (vi) has the knees' own two genes, after every other: their targets' amplitude and
    /// their joints' stiffness, each × exp(x/6) on top of the shared genes
    /// (`WalkProblem::knee_genes`, `biomim_ga::walking::WalkTuning`; absent: false, the genome of
    /// every run before the option). A seed genome without them walks with both at 1, exactly.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub knee_genes: bool,
    /// Step (vi) starts with this genome (hex, a run's `results.json` `steps[…].best_genome` of
    /// step vi) among its first population, so that it tunes on from a walker found before; a
    /// genome of fewer genes (a run without hip rotation) gets 0 for the missing ones (absent:
    /// every genome drawn; `biomim_ga::engine::WalkStep::seed_genome`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub seed_genome: Option<String>,
    /// Step (vi)'s own random seed, in place of the run's `seed` for that step alone (its
    /// population, breeding and drawn trials; `biomim_ga::engine::WalkStep::seed`): runs with the
    /// same steps (i)-(v) repeat step (vi) on other draws (absent: the run's `seed`, every run
    /// before the option).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ga_seed: Option<u64>,
    /// Step (vi)'s final pick: after its last generation the step re-scores the generation's best
    /// this many distinct genomes and its hall of fame on `ga_pick_trials` start speeds of their
    /// own (drawn within ±2 %, the same for every candidate) and names the best its walker
    /// (`biomim_ga::engine::PickConfig`; absent or 0: the GA's best of the last generation, every
    /// run before the option).
    #[serde(default, skip_serializing_if = "is_zero_usize")]
    pub ga_pick_candidates: usize,
    /// Flat trials per candidate of the final pick (needed with `ga_pick_candidates` > 0).
    #[serde(default, skip_serializing_if = "biomim_protocol::ga::is_zero_u32")]
    pub ga_pick_trials: u32,
    /// The pelvis held to the sagittal plane (a boom), labelled as such in every report.
    pub sagittal: bool,
    /// The biped's joints, "impulse" or "multibody", and rapier's solver iterations per physics
    /// step. Absent from a file: impulse and 4, the model of the runs made before these options.
    #[serde(default)]
    pub joints: biomim_protocol::physics::Joints,
    #[serde(default = "biomim_protocol::ga::four_iterations")]
    pub solver_iterations: u32,
    /// rapier's Gauss–Seidel sweeps per solver iteration (absent: 1, rapier's default).
    #[serde(default = "biomim_protocol::ga::one_iteration")]
    pub pgs_iterations: u32,
    /// rapier solves friction in every Gauss–Seidel sweep, not in the stabilization sweep alone
    /// (`BipedConfig::friction_in_bias_pass`; absent: false, the runs before the option).
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub friction_in_bias_pass: bool,
    /// rapier's stabilization sweeps per solver iteration (absent: 1, its default).
    #[serde(default = "biomim_protocol::ga::one_iteration", skip_serializing_if = "biomim_protocol::ga::is_one")]
    pub stabilization_iterations: u32,
    pub friction: f64,
    pub warm_up_s: f64,
    /// The walking experiment: trial length, the slope sweep and the pushes.
    pub trial_s: f64,
    pub slopes_deg: Vec<f64>,
    /// The report's slope sweep: this many more slope trials, at the midpoints of equal steps
    /// across `slopes_deg`'s range (48 over ±6°: every 0.25° from −5.875°;
    /// `walk_cmd::slope_sweep_angles`, as `biomim walk --slope-sweep N`); walk.md counts those
    /// walked and `walk_slopes.png` draws them (absent or 0: none, every run before the option).
    #[serde(default, skip_serializing_if = "is_zero_usize")]
    pub slope_sweep: usize,
    pub push_phases: Vec<f64>,
    pub push_impulse_n_s: f64,
}

impl WalkConfig {
    /// Drops step (vi) and what only it uses: its seed and its final pick with the pick's drawn
    /// slopes (`biomim run --no-walk-step`). Here, beside the keys, so that a new key of the step
    /// is dropped with it: the list kept in `main.rs` missed the pick's drawn slopes once, and
    /// every run with the flag stopped at the config check.
    pub fn drop_walk_step(&mut self) {
        (self.ga_step, self.seed_genome, self.ga_seed) = (false, None, None);
        (self.ga_pick_candidates, self.ga_pick_trials, self.ga_pick_drawn_slopes) = (0, 0, 0);
    }

    /// One flat-ground trial of `trial_s` on this config's biped (the walking experiment's).
    pub fn problem(&self, trial_s: f64) -> biomim_protocol::ga::WalkProblem {
        biomim_protocol::ga::WalkProblem {
            trial_s,
            sagittal: self.sagittal,
            slope_deg: 0.0,
            friction: self.friction,
            warm_up_s: self.warm_up_s,
            replicas: 1,
            joints: self.joints,
            solver_iterations: self.solver_iterations,
            pgs_iterations: self.pgs_iterations,
            friction_in_bias_pass: self.friction_in_bias_pass,
            stabilization_iterations: self.stabilization_iterations,
            slope_replicas_deg: 0.0,
            fresh_trials: false,
            draw: 0,
            heading_frame: self.heading_frame,
            hip_rotation: self.hip_rotation,
            knee_genes: self.knee_genes,
            ground_half_width_m: self.ground_half_width_m,
            heading_m_per_rad: 0.0,
            path_m_per_m: 0.0,
            knee_shape_m: 0.0,
            knee_range_m: 0.0,
            slope_lean: self.slope_lean,
            stance_feed: self.stance_feed,
            phase_reset: self.phase_reset,
            drawn_slopes: 0,
        }
    }

    /// What step (vi) scores a genome on: `ga_replicas` flat trials of `ga_trial_s`, the two
    /// slope trials of `ga_slope_deg`, and `ga_drawn_slopes` slopes drawn within them.
    pub fn ga_problem(&self) -> biomim_protocol::ga::WalkProblem {
        biomim_protocol::ga::WalkProblem {
            replicas: self.ga_replicas,
            slope_replicas_deg: self.ga_slope_deg,
            drawn_slopes: self.ga_drawn_slopes,
            fresh_trials: self.ga_fresh_trials,
            heading_m_per_rad: self.ga_heading_m_per_rad,
            path_m_per_m: self.ga_path_m_per_m,
            knee_shape_m: self.ga_knee_shape_m,
            knee_range_m: self.ga_knee_range_m,
            ..self.problem(self.ga_trial_s)
        }
    }
}

#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct CpgConfig {
    pub dt_s: f64,
    pub transient_s: f64,
    pub cycles: u32,
    pub u0: f64,
    pub tau_min_s: f64,
    pub tau_scale_s: f64,
    pub self_recurrent: bool,
    pub leg_links: LegLinks,
    /// Step (v) with the legs held mirrored ([`Structure::symmetric_legs`]); absent: false,
    /// the paper's step (v).
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub symmetric_legs: bool,
    pub compare_structures: bool,
}

#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct GaitConfig {
    /// CSV path (relative to the config file); empty for the embedded data.
    pub csv: String,
    pub speed: String,
    pub stride_period_s: f64,
}

#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Distribution {
    pub workers: usize,
    pub batch_size: usize,
    pub batch_timeout_s: f64,
    pub worker_wait_s: f64,
    /// Batches in flight per worker.
    pub in_flight: usize,
}

impl Experiment {
    /// The embedded paper config, or the file at `path`. Errors name the file and line.
    pub fn load(path: Option<&Path>) -> Result<(Self, String, String)> {
        let (text, source) = match path {
            None => (PAPER_TOML.to_string(), "experiments/paper.toml (embedded)".to_string()),
            Some(p) => (std::fs::read_to_string(p).map_err(|e| anyhow!("cannot read experiment {}: {e}", p.display()))?, p.display().to_string()),
        };
        let exp: Experiment = toml::from_str(&text).map_err(|e| anyhow!("{source}: {e}"))?;
        exp.check().map_err(|e| anyhow!("{source}: {e}"))?;
        Ok((exp, text, source))
    }

    pub fn check(&self) -> Result<(), String> {
        biomim_protocol::check_id("name", &self.name)?;
        self.ga.check()?;
        self.navigation.experiment_config()?;
        let d = &self.distribution;
        if d.in_flight == 0 || d.in_flight > 64 {
            return Err(format!("distribution.in_flight = {} must be in 1..=64", d.in_flight));
        }
        if d.batch_size == 0 {
            return Err("distribution.batch_size must be at least 1".into());
        }
        biomim_protocol::ga::check_heading_weight("walk.ga_heading_m_per_rad", self.walk.ga_heading_m_per_rad)?;
        biomim_protocol::ga::check_path_weight("walk.ga_path_m_per_m", self.walk.ga_path_m_per_m)?;
        biomim_protocol::ga::check_knee_weight("walk.ga_knee_shape_m", self.walk.ga_knee_shape_m)?;
        biomim_protocol::ga::check_knee_weight("walk.ga_knee_range_m", self.walk.ga_knee_range_m)?;
        biomim_protocol::ga::check_slope_lean("walk.slope_lean", self.walk.slope_lean)?;
        for (i, &deg) in self.walk.slopes_deg.iter().enumerate() {
            biomim_protocol::ga::check_slope_deg(&format!("walk.slopes_deg[{i}]"), deg)?;
        }
        crate::walk_cmd::slope_sweep_angles(self.walk.slope_sweep, &self.walk.slopes_deg).map_err(|e| format!("walk.slope_sweep = {}: {e}", self.walk.slope_sweep))?;
        if self.walk.seed_genome.is_some() && !self.walk.ga_step {
            return Err("walk.seed_genome without step (vi) (walk.ga_step = false): it seeds nothing".into());
        }
        if let (Some(s), false) = (self.walk.ga_seed, self.walk.ga_step) {
            return Err(format!("walk.ga_seed = {s} without step (vi) (walk.ga_step = false): it seeds nothing"));
        }
        biomim_protocol::ga::check_drawn_slopes("walk.ga_drawn_slopes", self.walk.ga_drawn_slopes, self.walk.ga_slope_deg)?;
        if self.walk.ga_drawn_slopes > 0 && !self.walk.ga_fresh_trials {
            return Err(format!("walk.ga_drawn_slopes = {} needs walk.ga_fresh_trials = true: its slopes are drawn anew each generation", self.walk.ga_drawn_slopes));
        }
        biomim_protocol::ga::check_drawn_slopes("walk.ga_pick_drawn_slopes", self.walk.ga_pick_drawn_slopes, self.walk.ga_slope_deg)?;
        match (self.walk.ga_pick_candidates, self.walk.ga_pick_trials) {
            (0, 0) if self.walk.ga_pick_drawn_slopes > 0 => {
                return Err(format!("walk.ga_pick_drawn_slopes = {} without walk.ga_pick_candidates: it picks nothing", self.walk.ga_pick_drawn_slopes))
            }
            (0, 0) => {}
            (0, t) => return Err(format!("walk.ga_pick_trials = {t} without walk.ga_pick_candidates: it picks nothing")),
            (_, _) if !self.walk.ga_step => return Err("walk.ga_pick_candidates without step (vi) (walk.ga_step = false): it picks nothing".into()),
            (n, t) => biomim_ga::engine::PickConfig { candidates: n, trials: t, drawn_slopes: self.walk.ga_pick_drawn_slopes }.check()?,
        }
        for (n, v) in [("distribution.batch_timeout_s", d.batch_timeout_s), ("distribution.worker_wait_s", d.worker_wait_s)] {
            if !(v.is_finite() && v > 0.0) {
                return Err(format!("{n} = {v} must be > 0"));
            }
        }
        Ok(())
    }

    /// The gait data's targets for the network's joints (`[gait]`: the CSV, embedded when
    /// empty, its speed and stride period). `base` resolves a relative CSV path.
    pub fn gait_targets(&self, base: Option<&Path>) -> Result<biomim_protocol::ga::TargetSet> {
        let (csv, name) = if self.gait.csv.is_empty() {
            (EMBEDDED_CSV.to_string(), "data/gait/schwartz2008_joint_angles.csv (embedded)".to_string())
        } else {
            let p = match base {
                Some(b) if Path::new(&self.gait.csv).is_relative() => b.join(&self.gait.csv),
                _ => Path::new(&self.gait.csv).to_path_buf(),
            };
            (std::fs::read_to_string(&p).map_err(|e| anyhow!("gait.csv {}: {e}", p.display()))?, p.display().to_string())
        };
        Ok(load_targets(&csv, &name, &self.gait.speed, self.gait.stride_period_s)?)
    }

    /// The staged-fit configuration, reading the gait data. `base` resolves a relative CSV path.
    pub fn fit_config(&self, base: Option<&Path>) -> Result<FitConfig> {
        let targets = self.gait_targets(base)?;
        let c = &self.cpg;
        let fit = FitConfig {
            seed: self.seed,
            ga: self.ga.clone(),
            settings: EvalSettings { dt_s: c.dt_s, transient_s: c.transient_s, cycles: c.cycles, u0: c.u0, tau_min_s: c.tau_min_s, tau_scale_s: c.tau_scale_s },
            targets,
            structure: Structure { self_recurrent: c.self_recurrent, leg_links: c.leg_links, symmetric_legs: c.symmetric_legs },
            compare_structures: c.compare_structures,
            walk: self.walk.ga_step.then_some(biomim_ga::engine::WalkStep {
                trial: self.walk.ga_problem(),
                population: self.walk.population,
                generations: self.walk.generations,
                seed_genome: self.walk.seed_genome.clone(),
                seed: self.walk.ga_seed,
                pick: (self.walk.ga_pick_candidates > 0).then_some(biomim_ga::engine::PickConfig {
                    candidates: self.walk.ga_pick_candidates,
                    trials: self.walk.ga_pick_trials,
                    drawn_slopes: self.walk.ga_pick_drawn_slopes,
                }),
            }),
        };
        Ok(fit)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn embedded_paper_config_loads() {
        let (e, _, _) = Experiment::load(None).unwrap();
        assert_eq!(e.ga.population, 500);
        assert_eq!(e.ga.bits, 12);
        let f = e.fit_config(None).unwrap();
        assert_eq!(f.targets.joints.len(), 9);
    }

    /// A slope of the walking experiment out of range, or not a number, is refused when the
    /// config is read (before, the walk failed on it after the whole fit), naming the entry.
    #[test]
    fn a_bad_slope_is_named_when_the_config_is_read() {
        let (e, _, _) = Experiment::load(None).unwrap();
        assert!(e.check().is_ok());
        for (slopes, says) in [(vec![-6.0, 31.0], "walk.slopes_deg[1] = 31 must be in [-30, 30]"), (vec![f64::NAN], "walk.slopes_deg[0] = NaN must be in [-30, 30]")] {
            let mut bad = e.clone();
            bad.walk.slopes_deg = slopes;
            assert_eq!(bad.check().unwrap_err(), says);
        }
        let text = PAPER_TOML.replace("slopes_deg = [-6.0, -3.0, 0.0, 3.0, 6.0]", "slopes_deg = [-6.0, -30.5]");
        assert_ne!(text, PAPER_TOML);
        let path = std::env::temp_dir().join(format!("biomim-bad-slope-{}.toml", std::process::id()));
        std::fs::write(&path, text).unwrap();
        let err = Experiment::load(Some(&path)).unwrap_err().to_string();
        let _ = std::fs::remove_file(&path);
        assert!(err.contains("walk.slopes_deg[1] = -30.5 must be in [-30, 30]") && err.contains("biomim-bad-slope"), "{err}");
    }

    /// `walk.slope_lean` reaches step (vi)'s trials and the walking experiment's alike (not a
    /// gene: every genome walks with it), and a bad one is named when the file is read.
    #[test]
    fn the_slope_lean_reaches_every_trial_and_a_bad_one_is_named() {
        let text = PAPER_TOML.replace("friction = 0.9\n", "friction = 0.9\nslope_lean = 0.5\n");
        let e = config_file(&text);
        assert_eq!((e.walk.ga_problem().slope_lean, e.walk.problem(60.0).slope_lean), (0.5, 0.5));
        assert_eq!(config_file(PAPER_TOML).walk.ga_problem().slope_lean, 0.0, "the default has none");
        let mut bad = e.clone();
        bad.walk.slope_lean = 5.5;
        assert_eq!(bad.check().unwrap_err(), "walk.slope_lean = 5.5 must be in [-5, 5]");
        bad.walk.slope_lean = f64::NAN;
        assert!(bad.check().unwrap_err().contains("walk.slope_lean = NaN"));
    }

    /// `walk.ga_heading_m_per_rad` reaches step (vi)'s problem only, and a bad one is named.
    #[test]
    fn the_heading_weight_scores_step_vi_only() {
        let with = |v: f64| {
            let mut e: Experiment = toml::from_str(PAPER_TOML).unwrap();
            e.walk.ga_heading_m_per_rad = v;
            e
        };
        let err = with(-2.0).check().unwrap_err();
        assert_eq!(err, "walk.ga_heading_m_per_rad = -2 must be in [0, 100] m/rad");
        let good = with(10.0);
        assert_eq!(good.walk.ga_problem().heading_m_per_rad, 10.0, "step (vi)'s problem carries the weight");
        assert_eq!(good.walk.problem(60.0).heading_m_per_rad, 0.0, "the walking experiment's trial does not score");
    }

    /// `walk.ga_path_m_per_m` reaches step (vi)'s problem only, and a bad one is named.
    #[test]
    fn the_path_weight_scores_step_vi_only() {
        let with = |v: f64| {
            let mut e: Experiment = toml::from_str(PAPER_TOML).unwrap();
            (e.walk.ga_path_m_per_m, e.walk.ga_heading_m_per_rad) = (v, 0.0);
            e
        };
        let err = with(-0.5).check().unwrap_err();
        assert_eq!(err, "walk.ga_path_m_per_m = -0.5 must be in [0, 100] m/m");
        let good = with(1.5);
        assert_eq!(good.walk.ga_problem().path_m_per_m, 1.5, "step (vi)'s problem carries the weight");
        assert_eq!(good.walk.problem(60.0).path_m_per_m, 0.0, "the walking experiment's trial does not score");
        assert_eq!(good.walk.ga_problem().heading_m_per_rad, 0.0, "nor does it set the heading weight");
    }

    #[test]
    fn navigation_section_is_the_experiments_defaults_and_bad_maps_are_named() {
        let (e, _, _) = Experiment::load(None).unwrap();
        // paper.toml writes the defaults out, so what it says is what runs.
        assert_eq!(e.navigation, NavigationConfig::default());
        assert_eq!(e.navigation.experiment_config().unwrap(), biomim_som::experiment::ExperimentConfig::default());
        // A file without the section gets the same.
        let i = PAPER_TOML.find("[navigation]").unwrap();
        let without: Experiment = toml::from_str(&PAPER_TOML[..i]).unwrap();
        assert_eq!(without.navigation, e.navigation);
        let bad = PAPER_TOML.replace("\"test_pillars\"]", "\"test_pilars\"]");
        let exp: Experiment = toml::from_str(&bad).unwrap();
        let err = exp.check().unwrap_err();
        assert!(err.contains("navigation.test_maps") && err.contains("test_pilars"), "{err}");
        let bad = PAPER_TOML.replace("replay_steps = 2000", "replay_step = 2000");
        let err = toml::from_str::<Experiment>(&bad).unwrap_err().to_string();
        assert!(err.contains("replay_step"), "{err}");
    }

    /// `walk.ga_fresh_trials`: step (vi) draws its replicas' start speeds anew each generation,
    /// from (seed, generation) alone, re-scores its elites, and a resumed fit draws the same.
    #[test]
    fn fresh_trials_are_drawn_per_generation_and_elites_rescored() {
        use biomim_ga::engine::{Advance, StagedFit};
        let fit_at_step_vi = |fresh: bool| {
            let (mut e, _, _) = Experiment::load(None).unwrap();
            (e.ga.population, e.ga.generations, e.cpg.compare_structures) = (10, 1, false);
            (e.walk.population, e.walk.generations, e.walk.ga_fresh_trials) = (10, 3, fresh);
            // Drawn slopes come from a generation's draw: without one, none.
            e.walk.ga_drawn_slopes = if fresh { e.walk.ga_drawn_slopes } else { 0 };
            at_step_vi(e.fit_config(None).unwrap())
        };
        let score_all = |fit: &mut StagedFit| {
            for i in fit.pending() {
                fit.record(i, 0.1 + i as f64 * 0.01);
            }
            assert!(matches!(fit.advance(), Advance::Generation { .. }));
        };
        let draw = |fit: &StagedFit| fit.problem().walk.unwrap().draw;

        let mut fit = fit_at_step_vi(true);
        let d0 = draw(&fit);
        assert_ne!(d0, 0);
        assert_eq!(fit.problem_key(), "s5-g0");
        score_all(&mut fit);
        assert_ne!(draw(&fit), d0, "generation 1 walks a new draw");
        assert_eq!(fit.problem_key(), "s5-g1");
        assert_eq!(fit.pending().len(), 10, "the elite is scored again on the new draw");
        // A resumed fit draws what the running one does; a fresh fit of the same seed too.
        let resumed = StagedFit::restore(fit.checkpoint()).unwrap();
        assert_eq!(resumed.problem(), fit.problem());
        assert_eq!(draw(&fit_at_step_vi(true)), d0);

        let mut fixed = fit_at_step_vi(false);
        assert_eq!((draw(&fixed), fixed.problem_key()), (0, "s5".to_string()));
        score_all(&mut fixed);
        assert_eq!(draw(&fixed), 0);
        assert_eq!(fixed.pending().len(), 9, "fixed replicas keep the elite's error");
    }

    /// `walk.ga_seed`: step (vi) draws its population and trials from its own seed, steps
    /// (i)-(v) from the run's as without it; neighbouring seeds draw apart; a resumed fit keeps
    /// it; without step (vi) it is refused.
    #[test]
    fn a_walk_seed_reseeds_step_vi_alone() {
        use biomim_ga::engine::{Advance, StagedFit};
        // The first genomes of every step and step (vi)'s trial draw, scoring made-up errors.
        let run = |ga_seed: Option<u64>| {
            let (mut e, _, _) = Experiment::load(None).unwrap();
            (e.ga.population, e.ga.generations, e.cpg.compare_structures) = (10, 1, false);
            (e.walk.population, e.walk.generations, e.walk.ga_seed) = (10, 2, ga_seed);
            let mut fit = StagedFit::new(e.fit_config(None).unwrap()).unwrap();
            let mut firsts = vec![];
            while fit.current().label != "vi" {
                firsts.push((0..10).map(|i| fit.genome(i).to_hex()).collect::<Vec<_>>());
                for i in fit.pending() {
                    fit.record(i, 0.5 + i as f64 * 0.01);
                }
                assert!(matches!(fit.advance(), Advance::StepDone { .. }));
            }
            let vi: Vec<String> = (0..10).map(|i| fit.genome(i).to_hex()).collect();
            (firsts, vi, fit.problem().walk.unwrap().draw, fit)
        };
        let (own, vi_own, draw_own, _) = run(None);
        let (two, vi_two, draw_two, fit) = run(Some(2));
        let (three, vi_three, draw_three, _) = run(Some(3));
        assert!(two == own && three == own, "steps (i)-(v) draw from the run's seed");
        for (vi, draw, seed) in [(&vi_two, draw_two, 2), (&vi_three, draw_three, 3)] {
            assert_eq!(vi[0], vi_own[0], "the seed genome starts step (vi) whatever its seed");
            assert!((1..10).all(|i| vi[i] != vi_own[i]), "the rest is drawn from step (vi)'s seed {seed}");
            assert_ne!(draw, draw_own, "and so are its trials");
        }
        // Seeds differing in their lowest bit alone draw apart (the draw sets that bit).
        assert!((1..10).all(|i| vi_two[i] != vi_three[i]) && draw_two != draw_three);
        assert_eq!(run(Some(2)).1, vi_two, "the same step-(vi) seed, the same draws");
        assert_eq!(StagedFit::restore(fit.checkpoint()).unwrap().problem(), fit.problem(), "a resumed fit keeps it");

        let (mut no_vi, _, _) = Experiment::load(None).unwrap();
        no_vi.walk.drop_walk_step();
        no_vi.walk.ga_seed = Some(7);
        assert_eq!(no_vi.check().unwrap_err(), "walk.ga_seed = 7 without step (vi) (walk.ga_step = false): it seeds nothing");
    }

    /// `walk.ga_pick_candidates`: after step (vi)'s last generation the fit re-scores the
    /// generation's best distinct genomes and the hall of fame on the pick's own trials, names
    /// the lowest error the step's walker (ties to the GA's best), keeps the pick out of the
    /// logbook, and a fit restored mid-pick goes on alike; bad keys are named.
    #[test]
    fn the_final_pick_rescores_the_candidates_and_names_the_best() {
        use biomim_ga::engine::{Advance, StagedFit};
        let config = |candidates: usize, trials: u32| {
            let (mut e, _, _) = Experiment::load(None).unwrap();
            (e.ga.population, e.ga.generations, e.cpg.compare_structures, e.ga.hall_of_fame) = (10, 1, false, 4);
            (e.walk.population, e.walk.generations, e.walk.ga_fresh_trials) = (10, 2, true);
            (e.walk.ga_pick_candidates, e.walk.ga_pick_trials) = (candidates, trials);
            e
        };
        let mut fit = at_step_vi(config(3, 7).fit_config(None).unwrap());
        let mut draws = Vec::new();
        let mut last_best = String::new();
        // Generation 0: genome i errs 0.3 − 0.01 i (genome 9 best); generation 1: 0.1 + 0.01 i.
        for (g, err) in [(0u32, (|i: usize| 0.3 - 0.01 * i as f64) as fn(usize) -> f64), (1, |i| 0.1 + 0.01 * i as f64)] {
            assert!(!fit.is_picking());
            draws.push(fit.problem().walk.unwrap().draw);
            for i in fit.pending() {
                fit.record(i, err(i));
            }
            last_best = fit.genome(fit.best().unwrap().0).to_hex();
            assert!(matches!(fit.advance(), Advance::Generation { generation, .. } if generation == g), "generation {g} ends as a generation");
        }
        assert!(fit.is_picking(), "the last generation ends in the pick, not the step");
        assert_eq!((fit.generation(), fit.problem_key().as_str()), (2, "s5-pick"));
        let w = fit.problem().walk.unwrap();
        assert_eq!((w.replicas, w.fresh_trials), (7, true), "the pick's trials");
        assert!(!draws.contains(&w.draw) && w.draw != 0, "a draw of its own: {} vs {draws:?}", w.draw);
        let candidates: Vec<String> = fit.pending().iter().map(|&i| fit.genome(i).to_hex()).collect();
        let distinct: std::collections::BTreeSet<&String> = candidates.iter().collect();
        assert_eq!(distinct.len(), candidates.len(), "distinct candidates");
        assert!((3..=3 + 4).contains(&candidates.len()), "3 of the generation's and the hall of fame's others: {}", candidates.len());
        // A fit restored mid-pick scores the same candidates on the same trials.
        let resumed = StagedFit::restore(fit.checkpoint()).unwrap();
        assert!(resumed.is_picking());
        assert_eq!((resumed.problem(), resumed.problem_key()), (fit.problem(), fit.problem_key()));
        assert_eq!(resumed.pending().iter().map(|&i| resumed.genome(i).to_hex()).collect::<Vec<_>>(), candidates);
        let mut bad = fit.checkpoint();
        bad.config.walk.as_mut().unwrap().pick = None;
        assert!(StagedFit::restore(bad).err().unwrap().to_string().contains("a final pick in progress"));
        let finish = |mut fit: StagedFit, err: &dyn Fn(usize) -> f64| {
            for i in fit.pending() {
                fit.record(i, err(i));
            }
            let Advance::StepDone { result, .. } = fit.advance() else { panic!("the pick ends the step") };
            assert!(fit.is_finished());
            result
        };
        // Candidate 2 walks best on the pick's trials: it is the step's walker.
        let r = finish(resumed, &|i| if i == 2 { 0.05 } else { 0.2 });
        let pick = r.pick.as_ref().expect("the pick's record");
        assert_eq!((pick.winner, pick.trials, pick.candidates.len()), (2, 7, candidates.len()));
        assert_eq!((r.best_genome.as_str(), r.best_error), (candidates[2].as_str(), 0.05));
        assert_eq!(pick.candidates[0].genome, last_best, "the GA's own pick is candidate 1");
        assert_eq!((pick.candidates[0].from.as_str(), pick.candidates[0].ga_error), ("generation 1 rank 1", 0.1));
        assert_eq!(r.logbook.len(), 2, "the pick is no generation of the logbook");
        assert_eq!(r.hall_of_fame.len(), 4);
        // A tie keeps the GA's best.
        let r = finish(fit, &|_| 0.2);
        assert_eq!((r.pick.unwrap().winner, r.best_genome), (0, last_best));
        // Without the keys: no pick, the GA's best, as before.
        assert_eq!(config(0, 0).fit_config(None).unwrap().walk.unwrap().pick, None);
        // Bad keys, named.
        for (c, t, says) in [
            (0, 5, "walk.ga_pick_trials = 5 without walk.ga_pick_candidates"),
            (3, 0, "walk.ga_pick_trials = 0 must be in 1..=64"),
            (3, 65, "walk.ga_pick_trials = 65 must be in 1..=64"),
        ] {
            let e = config(c, t).check().unwrap_err();
            assert!(e.contains(says), "{e}");
        }
        assert!(config(50, 7).check().is_ok(), "more candidates than genomes: all of them");
        let mut no_vi = config(3, 5);
        (no_vi.walk.ga_step, no_vi.walk.seed_genome) = (false, None);
        assert!(no_vi.check().unwrap_err().contains("walk.ga_pick_candidates without step (vi)"));
    }

    /// `--no-walk-step` on every config of `experiments/`: step (vi) goes with its seed and pick,
    /// and what is left passes the config check and fits without it.
    #[test]
    fn dropping_the_walk_step_leaves_a_config_that_checks() {
        let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/experiments");
        let mut n = 0;
        for f in std::fs::read_dir(dir).unwrap() {
            let path = f.unwrap().path();
            if path.extension().and_then(|e| e.to_str()) != Some("toml") {
                continue;
            }
            let mut e = config_file(&std::fs::read_to_string(&path).unwrap());
            e.walk.drop_walk_step();
            e.check().unwrap_or_else(|err| panic!("{}: {err}", path.display()));
            assert!(e.fit_config(None).unwrap().walk.is_none(), "{}", path.display());
            n += 1;
        }
        assert!(n >= 10, "{n} configs");
    }

    /// `walk.ga_drawn_slopes` and `walk.ga_pick_drawn_slopes`: every generation of step (vi)
    /// walks its genomes onto slopes of its own draw within ∓`ga_slope_deg` after the flat
    /// trials and the two ends, the pick onto its own count of its own draw, the record says how
    /// many; bad keys are named.
    #[test]
    fn drawn_slopes_are_a_generations_own_and_the_picks_own() {
        use biomim_ga::engine::{Advance, StagedFit};
        use biomim_ga::walking::{drawn_slopes, replica_trials};
        let config = |ga: u32, pick: u32| {
            let (mut e, _, _) = Experiment::load(None).unwrap();
            (e.ga.population, e.ga.generations, e.cpg.compare_structures) = (10, 1, false);
            (e.walk.population, e.walk.generations, e.walk.ga_pick_candidates, e.walk.ga_pick_trials) = (10, 2, 3, 7);
            (e.walk.ga_drawn_slopes, e.walk.ga_pick_drawn_slopes) = (ga, pick);
            e
        };
        let e = config(2, 5);
        e.check().unwrap();
        assert_eq!(e.walk.ga_slope_deg, 6.0);
        let mut fit = at_step_vi(e.fit_config(None).unwrap());
        let mut slopes = Vec::new();
        for _ in 0..2 {
            let w = fit.problem().walk.unwrap();
            assert_eq!((w.replicas, w.drawn_slopes), (3, 2));
            let t = replica_trials(1.0, &w);
            assert_eq!(t.len(), 3 + 2 + 2, "3 flat, ∓6°, 2 drawn");
            assert_eq!(t[5..].iter().map(|&(_, s)| s).collect::<Vec<_>>(), drawn_slopes(2, 6.0, w.draw));
            slopes.push(drawn_slopes(2, 6.0, w.draw));
            for i in fit.pending() {
                fit.record(i, 0.1 + i as f64 * 0.01);
            }
            fit.advance();
        }
        assert_ne!(slopes[0], slopes[1], "each generation its own slopes");
        assert!(fit.is_picking());
        let w = fit.problem().walk.unwrap();
        assert_eq!((w.replicas, w.drawn_slopes, replica_trials(1.0, &w).len()), (7, 5, 7 + 2 + 5), "the pick's own count");
        let resumed = StagedFit::restore(fit.checkpoint()).unwrap();
        assert_eq!(resumed.problem(), fit.problem(), "a fit restored mid-pick walks the same slopes");
        for i in fit.pending() {
            fit.record(i, 0.2);
        }
        let Advance::StepDone { result, .. } = fit.advance() else { panic!("the pick ends the step") };
        let pick = result.pick.unwrap();
        assert_eq!((&pick.drawn_slopes_deg, pick.slope_deg, pick.draw), (&drawn_slopes(5, 6.0, w.draw), 6.0, w.draw), "the pick's record keeps its angles");
        assert!(pick.summary().unwrap().contains("7 start speeds, slopes of ∓6° and 5 slopes drawn within them (-"), "{:?}", pick.summary());
        // The pick alone may draw slopes; the generations then walk their 5 trials as before.
        let alone = config(0, 4).fit_config(None).unwrap().walk.unwrap();
        assert_eq!((alone.trial.drawn_slopes, alone.pick.unwrap().drawn_slopes), (0, 4));
        // Bad keys, named.
        let mut fixed = config(2, 0);
        fixed.walk.ga_fresh_trials = false;
        assert_eq!(fixed.check().unwrap_err(), "walk.ga_drawn_slopes = 2 needs walk.ga_fresh_trials = true: its slopes are drawn anew each generation");
        let mut flat = config(2, 0);
        flat.walk.ga_slope_deg = 0.0;
        assert_eq!(flat.check().unwrap_err(), "walk.ga_drawn_slopes = 2 needs a slope angle to draw within (walk.ga_slope_deg > 0; it is 0)");
        assert_eq!(config(0, 65).check().unwrap_err(), "walk.ga_pick_drawn_slopes = 65 must be in 0..=64");
        let mut no_pick = config(0, 3);
        (no_pick.walk.ga_pick_candidates, no_pick.walk.ga_pick_trials) = (0, 0);
        assert_eq!(no_pick.check().unwrap_err(), "walk.ga_pick_drawn_slopes = 3 without walk.ga_pick_candidates: it picks nothing");
        let bad = PAPER_TOML.replace("ga_drawn_slopes = 2 ", "ga_drawn_slopes = -1 ");
        let err = toml::from_str::<Experiment>(&bad).unwrap_err().to_string();
        assert!(err.contains("ga_drawn_slopes = -1") && err.contains("expected u32"), "{err}");
    }

    /// A worker that stops mid-batch (`evaluate_batch_while`'s `go` says no) stops before the
    /// next genome and returns no errors at all; one that goes on scores the batch as before.
    #[test]
    fn a_batch_stops_within_one_genome_when_its_worker_stops() {
        use biomim_ga::evaluation::evaluate_batch_while;
        let (mut e, _, _) = Experiment::load(None).unwrap();
        (e.ga.population, e.ga.generations, e.cpg.compare_structures) = (10, 1, false);
        let fit = biomim_ga::engine::StagedFit::new(e.fit_config(None).unwrap()).unwrap();
        let genomes: Vec<String> = (0..10).map(|i| fit.genome(i).to_hex()).collect();
        let all = evaluate_batch_while(fit.problem(), &genomes, || true).unwrap().expect("not stopped");
        assert_eq!(all.errors.len(), 10);
        assert!(all.errors.iter().all(|x| x.is_finite()));
        assert_eq!(all.simulated_s, None, "a fitting step walks no simulated time");
        let asked = std::cell::Cell::new(0);
        let two = evaluate_batch_while(fit.problem(), &genomes, || {
            asked.set(asked.get() + 1);
            asked.get() <= 2
        });
        assert_eq!(two, Ok(None), "stopped after two genomes: nothing answered");
        assert_eq!(asked.get(), 3, "asked before each genome, and not after the no");
        let bad = evaluate_batch_while(fit.problem(), &["zz".to_string()], || true).unwrap_err();
        assert!(bad.contains("genome 0"), "{bad}");
    }

    /// A step-(vi) batch says the simulated seconds its trials walked (the watchdog's unit of
    /// work): more than none, at most every trial's whole `trial_s`, and a batch's the sum of its
    /// genomes' (each genome's trials alone, not the batch's so far).
    #[test]
    fn a_walk_batch_says_the_simulated_seconds_its_trials_walked() {
        use biomim_ga::evaluation::evaluate_batch_while;
        let (mut e, _, _) = Experiment::load(None).unwrap();
        (e.ga.population, e.ga.generations, e.cpg.compare_structures) = (10, 1, false);
        (e.walk.population, e.walk.generations, e.walk.ga_trial_s, e.walk.seed_genome) = (4, 1, 2.0, None);
        let fit = at_step_vi(e.fit_config(None).unwrap());
        let w = fit.problem().walk.expect("step (vi) walks");
        let trials = biomim_ga::walking::replica_trials(1.0, &w).len();
        let genomes: Vec<String> = (0..4).map(|i| fit.genome(i).to_hex()).collect();
        let walked = |g: &[String]| evaluate_batch_while(fit.problem(), g, || true).unwrap().expect("not stopped").simulated_s.expect("a walk says its seconds");
        let all = walked(&genomes);
        assert!(all > 0.0 && all <= (4 * trials) as f64 * 2.0, "{all} s walked by 4 genomes of {trials} trials of 2 s");
        let each: f64 = genomes.chunks(1).map(walked).sum();
        assert!((all - each).abs() < 1e-9, "{all} s in one batch, {each} s genome by genome");
    }

    /// `walk.seed_genome`: step (vi)'s first population starts with that genome (a 19-gene one
    /// padded with the code of 0 for a hip-rotation run's 22), every other genome the one the
    /// unseeded fit draws; a seed of the wrong size or not hex, or without step (vi), is a
    /// named error.
    #[test]
    fn a_seed_genome_starts_step_vi_and_the_other_genomes_are_drawn_as_ever() {
        use biomim_ga::engine::StagedFit;
        let coding = biomim_ga::genome::Coding::PAPER;
        let seed = biomim_ga::genome::Genome::from_codes(&(0..19).map(|i| 100 * i as u32 + 7).collect::<Vec<_>>(), &coding).to_hex();
        let config = |seed_genome: Option<String>, hip_rotation: bool| {
            let (mut e, _, _) = Experiment::load(None).unwrap();
            (e.ga.population, e.ga.generations, e.cpg.compare_structures) = (10, 1, false);
            (e.walk.population, e.walk.generations, e.walk.hip_rotation, e.walk.seed_genome) = (10, 2, hip_rotation, seed_genome);
            e.fit_config(None).unwrap()
        };
        let (plain, seeded) = (at_step_vi(config(None, true)), at_step_vi(config(Some(seed.clone()), true)));
        let g = seeded.genome(0);
        assert_eq!(g.genes(&coding), 22);
        assert_eq!(&g.to_hex()[..57], seed.as_str(), "the seed's 19 genes come first");
        assert!((19..22).all(|i| g.code(i, &coding) == coding.code(0.0)), "the missing genes are 0");
        assert_ne!(plain.genome(0), g);
        assert!((1..10).all(|i| plain.genome(i) == seeded.genome(i)), "the rest is drawn as without a seed");
        // As long as the step's: used as it is.
        let free = at_step_vi(config(Some(seed.clone()), false));
        assert_eq!(free.genome(0).to_hex(), seed);
        for (bad, says) in [(format!("{seed}000"), "20 genes; step (vi) has 19"), ("xyz".to_string(), "not a hex digit"), (String::new(), "0 genes")] {
            let e = StagedFit::new(config(Some(bad), false)).err().expect("refused").to_string();
            assert!(e.contains("walk.seed_genome") && e.contains(says), "{e}");
        }
        let (mut no_vi, _, _) = Experiment::load(None).unwrap();
        (no_vi.walk.ga_step, no_vi.walk.seed_genome) = (false, Some(seed));
        assert!(no_vi.check().unwrap_err().contains("without step (vi)"));
    }

    /// The seed genome's error in step (vi)'s first generation is kept (through a checkpoint
    /// taken after it) into the step's result, and only that genome's: not the generation's best,
    /// not a later generation's score of it; a step without a seed keeps none.
    #[test]
    fn step_vi_keeps_its_seed_genomes_first_generation_error() {
        use biomim_ga::engine::{Advance, StagedFit};
        let coding = biomim_ga::genome::Coding::PAPER;
        let seed = biomim_ga::genome::Genome::from_codes(&(0..22).map(|i| 100 * i as u32 + 7).collect::<Vec<_>>(), &coding).to_hex();
        let run = |seed_genome: Option<String>| {
            let (mut e, _, _) = Experiment::load(None).unwrap();
            (e.ga.population, e.ga.generations, e.cpg.compare_structures) = (10, 1, false);
            (e.walk.population, e.walk.generations, e.walk.seed_genome, e.walk.ga_pick_candidates) = (10, 2, seed_genome, 0);
            let mut fit = StagedFit::new(e.fit_config(None).unwrap()).unwrap();
            loop {
                let vi = fit.current().label == "vi";
                // Genome 0 (the seed, in step (vi)) scores 0.3 in generation 0, 0.05 after; the
                // best of generation 0 is another genome's 0.1.
                for i in fit.pending() {
                    let e = match (vi, fit.generation(), i) {
                        (true, 0, 0) => 0.3,
                        (true, _, 0) => 0.05,
                        (true, 0, 1) => 0.1,
                        _ => 0.5 + i as f64 * 0.01,
                    };
                    fit.record(i, e);
                }
                let adv = fit.advance();
                if vi && fit.generation() == 1 {
                    // Resumed from the checkpoint written after generation 0.
                    fit = StagedFit::restore(serde_json::from_str(&serde_json::to_string(&fit.checkpoint()).unwrap()).unwrap()).unwrap();
                }
                if let Advance::StepDone { result, .. } = adv {
                    if vi {
                        return result.seed_error;
                    }
                }
            }
        };
        assert_eq!(run(Some(seed)), Some(0.3));
        assert_eq!(run(None), None);
    }

    /// A staged fit of `config` brought to step (vi): steps (i)–(v), each to its end, on made-up
    /// errors (the engine never scores).
    fn at_step_vi(config: biomim_ga::engine::FitConfig) -> biomim_ga::engine::StagedFit {
        use biomim_ga::engine::{Advance, StagedFit};
        let mut fit = StagedFit::new(config).unwrap();
        while fit.current().label != "vi" {
            for i in fit.pending() {
                fit.record(i, 0.5 + i as f64 * 0.01);
            }
            assert!(matches!(fit.advance(), Advance::StepDone { .. }));
        }
        fit
    }

    /// A config file of experiments/ as read and checked (what `biomim run FILE` starts from):
    /// the lineage tests below compare these.
    fn config_file(text: &str) -> Experiment {
        let e: Experiment = toml::from_str(text).unwrap();
        e.check().unwrap();
        e
    }

    /// The lineage tests' last word: `child`, once `undo` has put back what the test names as its
    /// changes and its name is its parent's, is `parent`: nothing else in its file differs. A
    /// failure names the keys that still differ (as `section.key = value` of either's TOML)
    /// rather than printing both configs whole.
    #[track_caller]
    fn assert_child_of(parent: &Experiment, mut child: Experiment, undo: impl FnOnce(&mut Experiment)) {
        child.name = parent.name.clone();
        undo(&mut child);
        if child == *parent {
            return;
        }
        let keys = |e: &Experiment| -> Vec<String> {
            let mut section = String::new();
            let mut keys = Vec::new();
            for line in toml::to_string(e).unwrap().lines() {
                if line.starts_with('[') {
                    section = line.trim_matches(|c| c == '[' || c == ']').to_string();
                } else if !line.trim().is_empty() {
                    keys.push(if section.is_empty() { line.to_string() } else { format!("{section}.{line}") });
                }
            }
            keys
        };
        let (want, got) = (keys(parent), keys(&child));
        // A key the other lacks (one left out when at its default) shows on one side alone.
        let only = |a: &[String], b: &[String]| {
            let lines: Vec<String> = a.iter().filter(|k| !b.contains(k)).cloned().collect();
            if lines.is_empty() {
                "(no key of its own)".to_string()
            } else {
                lines.join("\n  ")
            }
        };
        panic!("the child differs from its parent beyond what the test puts back:\nparent:\n  {}\nchild:\n  {}", only(&want, &got), only(&got, &want));
    }

    /// The default config of session 19 (paper.toml at commit eb7d126): slopes5.toml under the
    /// default's name; the older defaults below are built from it.
    fn paper_of_session_19() -> Experiment {
        let mut p = config_file(include_str!("../experiments/slopes5.toml"));
        p.name = "paper".into();
        p
    }

    /// The paper config of sessions 8–15 (paper.toml at commit 3641b2b): session 19's with step
    /// (vi)'s session-14/15 keys and the final pick taken out, 27 generations from random
    /// genomes. hip_rotation.toml and straight.toml were made from it.
    fn paper_of_sessions_8_to_15() -> Experiment {
        let mut p = paper_of_session_19();
        let w = &mut p.walk;
        (w.ga_heading_m_per_rad, w.ga_path_m_per_m, w.stabilization_iterations, w.seed_genome, w.generations) = (0.0, 0.0, 1, None, 27);
        (w.ga_pick_candidates, w.ga_pick_trials, w.ga_slope_deg, w.hip_rotation) = (0, 0, 0.0, false);
        p
    }

    /// `experiments/hip_rotation.toml` is the paper config of sessions 8–15 but for its name
    /// and walk keys (hip rotation, its seed genome, 8 generations, the contact solver of then).
    #[test]
    fn the_hip_rotation_config_is_the_paper_config_but_for_its_walk_keys() {
        let paper = paper_of_sessions_8_to_15();
        let rot = config_file(include_str!("../experiments/hip_rotation.toml"));
        assert!(rot.walk.hip_rotation && rot.walk.seed_genome.is_some() && rot.walk.generations == 8 && !rot.walk.friction_in_bias_pass);
        assert_eq!((rot.name.as_str(), paper.walk.hip_rotation, paper.walk.seed_genome.as_deref(), paper.walk.friction_in_bias_pass), ("hip-rotation", false, None, true));
        assert_child_of(&paper, rot, |c| (c.walk.hip_rotation, c.walk.seed_genome, c.walk.generations, c.walk.friction_in_bias_pass) = (false, None, paper.walk.generations, true));
    }

    /// `experiments/straight.toml` is the paper config of sessions 8–15 but for its name, step
    /// (vi)'s heading term and the stabilization sweeps (session 14).
    #[test]
    fn the_straight_config_is_the_paper_config_but_for_its_heading_term_and_solver() {
        let paper = paper_of_sessions_8_to_15();
        let straight = config_file(include_str!("../experiments/straight.toml"));
        assert_eq!((straight.name.as_str(), straight.walk.ga_heading_m_per_rad, straight.walk.stabilization_iterations), ("straight", 6.0, 0));
        assert_eq!((paper.walk.ga_heading_m_per_rad, paper.walk.stabilization_iterations), (0.0, 1));
        assert_child_of(&paper, straight, |c| (c.walk.ga_heading_m_per_rad, c.walk.stabilization_iterations) = (0.0, 1));
    }

    /// experiments/path.toml is straight.toml but for its path term, its seed (straight.toml's
    /// walker, of the straight run's 19 genes) and its 8 generations; the seed decodes.
    #[test]
    fn the_path_config_is_the_straight_config_but_for_its_path_term_and_seed() {
        let straight = config_file(include_str!("../experiments/straight.toml"));
        let path = config_file(include_str!("../experiments/path.toml"));
        assert_eq!((path.name.as_str(), path.walk.ga_path_m_per_m, path.walk.generations), ("path", 1.0, 8));
        assert_eq!(path.walk.ga_problem().path_m_per_m, 1.0);
        let seed = path.walk.seed_genome.clone().expect("a seed genome");
        let coding = biomim_ga::genome::Coding { bits: path.ga.bits, range: path.ga.range };
        biomim_ga::walking::genome_from_hex(&seed, path.walk.sagittal, path.walk.hip_rotation, path.walk.knee_genes, &coding).unwrap();
        assert_eq!((straight.walk.ga_path_m_per_m, straight.walk.seed_genome.as_deref(), straight.walk.generations), (0.0, None, 27));
        assert_child_of(&straight, path, |c| (c.walk.ga_path_m_per_m, c.walk.seed_genome, c.walk.generations) = (0.0, None, 27));
    }

    /// experiments/slopes.toml is session 16's default (path.toml with the final pick) but for
    /// its name, step (vi)'s slope trials, its seed (session 16's walker, that run's pick) and its
    /// 4 generations (session 17).
    #[test]
    fn the_slopes_config_is_the_path_config_with_a_pick_slope_trials_and_a_seed() {
        let path = config_file(include_str!("../experiments/path.toml"));
        let mut slopes = config_file(include_str!("../experiments/slopes.toml"));
        assert_eq!((slopes.name.as_str(), slopes.walk.ga_slope_deg, slopes.walk.generations), ("slopes", 3.0, 4));
        assert_eq!((slopes.walk.ga_pick_candidates, slopes.walk.ga_pick_trials), (20, 21));
        assert_eq!(slopes.walk.ga_problem().slope_replicas_deg, 3.0);
        assert_eq!(slopes.walk.seed_genome.as_deref(), Some("684c0f42e6eb424d5201597380323de6542040946cff668f4e5db6b1e"), "session 16's default walker (README)");
        let w = &mut slopes.walk;
        (w.ga_slope_deg, w.seed_genome, w.generations, w.ga_pick_candidates, w.ga_pick_trials) = (0.0, path.walk.seed_genome.clone(), 8, 0, 0);
        assert_child_of(&path, slopes, |_| ());
    }

    /// The default config of session 17 (paper.toml at commit ed5ba88): session 19's with step (vi)'s
    /// slope trials at 3° and its seed session 16's walker with the heading servo's gains set by
    /// hand.
    fn paper_of_session_17() -> Experiment {
        let mut p = paper_of_session_19();
        p.walk.ga_slope_deg = 3.0;
        p.walk.seed_genome = Some("684c0f42e6eb424d5201597380323de6542040946cff668f4e5db6b1ebe894dcb0".into());
        p
    }

    /// The default of session 17 is slopes.toml but for its name, hip rotation and its seed:
    /// slopes.toml's with the heading servo's genes 19-21 at the codes nearest k_psi 0.5, its
    /// damping 0.05 and k_s 0.3 (the gains `biomim walk --heading-servo 0.5,0.05,0.3` tried on
    /// session 16's walker), so that default's step (vi) is the slope trials' with the servo.
    #[test]
    fn the_paper_config_of_session_17_is_the_slopes_config_with_the_heading_servo() {
        let slopes = config_file(include_str!("../experiments/slopes.toml"));
        let paper = paper_of_session_17();
        assert!(paper.walk.hip_rotation);
        let (seed, own) = (paper.walk.seed_genome.clone().unwrap(), slopes.walk.seed_genome.clone().unwrap());
        assert!(seed.starts_with(&own), "the first 19 genes are slopes.toml's seed");
        let coding = biomim_ga::genome::Coding { bits: paper.ga.bits, range: paper.ga.range };
        let g = biomim_ga::walking::genome_from_hex(&seed, false, true, false, &coding).unwrap();
        let f = biomim_ga::walking::WalkTuning::decode(&g.values(&coding)).unwrap().feedback;
        for (got, want) in [(f.yaw, 0.5), (f.yaw_rate, 0.05), (f.steer, 0.3)] {
            assert!((got - want).abs() < 3e-4, "servo gain {got}, set as {want}");
        }
        assert_eq!(paper.fit_config(None).unwrap().walk.unwrap().pick, Some(biomim_ga::engine::PickConfig { candidates: 20, trials: 21, drawn_slopes: 0 }));
        assert_child_of(&slopes, paper, |c| (c.walk.hip_rotation, c.walk.seed_genome) = (false, Some(own)));
    }

    /// Checks that `e` is seeded with `hex` (`what` names the walker, in the README) and that the
    /// seed decodes as a genome of the free biped with hip rotation.
    fn check_hip_rotation_seed(e: &Experiment, hex: &str, what: &str) {
        let seed = e.walk.seed_genome.as_deref().expect("a seed genome");
        assert_eq!(seed, hex, "{what} (README)");
        let coding = biomim_ga::genome::Coding { bits: e.ga.bits, range: e.ga.range };
        biomim_ga::walking::genome_from_hex(seed, false, true, false, &coding).unwrap();
    }

    /// experiments/slopes6.toml is session 17's default but for its name, step (vi)'s slope
    /// trials (6°, the ends of the sweep) and its seed: session 17's default walker,
    /// whose genome decodes as one with hip rotation (session 18).
    #[test]
    fn the_slopes6_config_is_the_paper_config_of_session_17_with_six_degree_slope_trials_from_its_walker() {
        let paper = paper_of_session_17();
        let six = config_file(include_str!("../experiments/slopes6.toml"));
        assert_eq!((six.name.as_str(), six.walk.ga_slope_deg, six.walk.ga_problem().slope_replicas_deg), ("slopes6", 6.0, 6.0));
        check_hip_rotation_seed(&six, "684c0f4ae4eb424d5201597380323de6542040946cff668f4e5db6b1ebe094dcb0", "session 17's default walker");
        assert_child_of(&paper, six, |c| (c.walk.ga_slope_deg, c.walk.seed_genome) = (3.0, paper.walk.seed_genome.clone()));
    }

    /// experiments/slopes5.toml is slopes6.toml but for its name and its slope trials (5°).
    #[test]
    fn the_slopes5_config_is_the_slopes6_config_with_five_degree_slope_trials() {
        let six = config_file(include_str!("../experiments/slopes6.toml"));
        let five = config_file(include_str!("../experiments/slopes5.toml"));
        assert_eq!((five.name.as_str(), five.walk.ga_slope_deg, five.walk.ga_problem().slope_replicas_deg), ("slopes5", 5.0, 5.0));
        assert_child_of(&six, five, |c| c.walk.ga_slope_deg = six.walk.ga_slope_deg);
    }

    /// experiments/slopelean.toml is session 19's default config (slopes5.toml) but for its
    /// name, the slope lean (0.1) and its seed: session 19's default walker, the slopes5 run's
    /// pick, whose genome decodes as one with hip rotation.
    #[test]
    fn the_slopelean_config_is_the_slopes5_config_with_a_slope_lean_from_its_walker() {
        let five = config_file(include_str!("../experiments/slopes5.toml"));
        let lean = config_file(include_str!("../experiments/slopelean.toml"));
        assert_eq!((lean.name.as_str(), lean.walk.slope_lean, lean.walk.ga_problem().slope_lean), ("slopelean", 0.1, 0.1));
        check_hip_rotation_seed(&lean, "684c0f4ae4eb4a4d5201597380323de6542040946cff668f4e5db6b1ebe094dcb0", "session 19's default walker");
        assert_child_of(&five, lean, |c| (c.walk.slope_lean, c.walk.seed_genome) = (0.0, five.walk.seed_genome.clone()));
    }

    /// experiments/slopes6b.toml is session 19's default config (slopes5.toml) but for its name,
    /// step (vi)'s slope trials (6°), its 2 generations and its seed: the slopelean run's walker,
    /// the lean off.
    #[test]
    fn the_slopes6b_config_is_the_slopes5_config_on_six_degrees_from_the_slopelean_walker() {
        let five = config_file(include_str!("../experiments/slopes5.toml"));
        let six = config_file(include_str!("../experiments/slopes6b.toml"));
        assert_eq!((six.name.as_str(), six.walk.ga_slope_deg, six.walk.generations, six.walk.slope_lean), ("slopes6b", 6.0, 2, 0.0));
        check_hip_rotation_seed(&six, "684c0f4ae4eb4a4d5201597380323de656244094ecff66bf4e5db6b1ebf094dcb0", "session 19's slopelean walker");
        assert_child_of(&five, six, |c| (c.walk.ga_slope_deg, c.walk.generations, c.walk.seed_genome) = (5.0, 4, five.walk.seed_genome.clone()));
    }

    /// experiments/drawnslopes.toml is session 20's default config (slopes6b.toml) but for its
    /// name and its drawn slopes: 2 a genome a generation, 12 a candidate in the pick.
    #[test]
    fn the_drawnslopes_config_is_the_slopes6b_config_with_drawn_slopes() {
        let six = config_file(include_str!("../experiments/slopes6b.toml"));
        let drawn = config_file(include_str!("../experiments/drawnslopes.toml"));
        assert_eq!((drawn.name.as_str(), drawn.walk.ga_drawn_slopes, drawn.walk.ga_pick_drawn_slopes), ("drawnslopes", 2, 12));
        drawn.check().unwrap();
        let vi = drawn.fit_config(None).unwrap().walk.unwrap();
        assert_eq!((vi.trial.drawn_slopes, vi.pick.unwrap().drawn_slopes), (2, 12));
        assert_child_of(&six, drawn, |c| (c.walk.ga_drawn_slopes, c.walk.ga_pick_drawn_slopes) = (0, 0));
    }

    /// experiments/servoslopes.toml is drawnslopes.toml but for its name, 4 drawn slopes a genome
    /// and its seed: the winner of drawnslopes.toml from session 20's straighter servo walker.
    #[test]
    fn the_servoslopes_config_is_the_drawnslopes_config_on_four_drawn_slopes_from_the_servo_walker() {
        let drawn = config_file(include_str!("../experiments/drawnslopes.toml"));
        let servo = config_file(include_str!("../experiments/servoslopes.toml"));
        assert_eq!((servo.name.as_str(), servo.walk.ga_drawn_slopes, servo.walk.ga_pick_drawn_slopes), ("servoslopes", 4, 12));
        check_hip_rotation_seed(&servo, "694c0f4ac4e34a4d5201597380323de656244994ecff66bf4e5db6b1ea18bd0cb0", "drawnslopes' winner from the servo walker");
        assert_child_of(&drawn, servo, |c| (c.walk.ga_drawn_slopes, c.walk.seed_genome) = (2, drawn.walk.seed_genome.clone()));
    }

    /// The default config since session 21 (experiments/paper.toml) is drawnslopes.toml but for
    /// its name and (since session 22) its report's slope sweep: step (vi) trains on ±6° and 2 slopes drawn between a generation, its pick on 12
    /// more, for 2 generations from the slopelean run's walker (docs/walker.md, "The default walker
    /// (session 21)"), no slope lean. Session 20's default is slopes6b.toml, session 19's
    /// slopes5.toml.
    #[test]
    fn the_paper_config_is_the_drawnslopes_config_but_for_its_slope_sweep() {
        let drawn = config_file(include_str!("../experiments/drawnslopes.toml"));
        let paper = config_file(PAPER_TOML);
        assert_eq!((paper.name.as_str(), paper.walk.ga_slope_deg, paper.walk.generations, paper.walk.slope_lean), ("paper", 6.0, 2, 0.0));
        assert_eq!((paper.walk.ga_drawn_slopes, paper.walk.ga_pick_drawn_slopes), (2, 12));
        // The report's slope sweep (session 22) changes no step and no walker.
        assert_eq!((paper.walk.slope_sweep, drawn.walk.slope_sweep), (48, 0));
        assert_child_of(&drawn, paper, |c| c.walk.slope_sweep = 0);
    }

    /// experiments/phased.toml (session 24) is the default config but for its name, the phased
    /// stance feed, which reaches step (vi)'s trials and the walking experiment's alike, and step
    /// (vi) on flat ground alone for 30 generations; a stance feed no version knows is named.
    #[test]
    fn the_phased_config_is_the_paper_config_with_the_phased_stance_feed_on_flat_ground() {
        use biomim_protocol::ga::StanceFeed;
        let mut phased = config_file(include_str!("../experiments/phased.toml"));
        assert_eq!((phased.walk.ga_problem().stance_feed, phased.walk.problem(60.0).stance_feed), (StanceFeed::Phased, StanceFeed::Phased));
        let paper = config_file(PAPER_TOML);
        assert_eq!((paper.walk.stance_feed, paper.walk.ga_problem().stance_feed), (StanceFeed::Extend, StanceFeed::Extend), "the default is Taga's");
        assert_eq!((phased.walk.generations, phased.walk.ga_slope_deg, phased.walk.ga_drawn_slopes, phased.walk.ga_pick_drawn_slopes), (30, 0.0, 0, 0));
        let w = &mut phased.walk;
        (w.stance_feed, w.generations, w.ga_slope_deg, w.ga_drawn_slopes, w.ga_pick_drawn_slopes) = (StanceFeed::Extend, 2, 6.0, 2, 12);
        assert_child_of(&paper, phased, |_| ());
        let bad = PAPER_TOML.replace("friction = 0.9\n", "friction = 0.9\nstance_feed = \"flexed\"\n");
        let err = toml::from_str::<Experiment>(&bad).unwrap_err().to_string();
        assert!(err.contains("stance_feed") && err.contains("unknown variant `flexed`") && err.contains("expected one of `extend`, `phased`, `phased_knee`"), "{err}");
    }

    /// experiments/phased_knee.toml (session 24) is phased.toml but for its name, the knee alone
    /// phased, and its 20 generations.
    #[test]
    fn the_phased_knee_config_is_the_phased_config_with_the_knee_alone_phased() {
        use biomim_protocol::ga::StanceFeed;
        let phased = config_file(include_str!("../experiments/phased.toml"));
        let knee = config_file(include_str!("../experiments/phased_knee.toml"));
        assert_eq!(
            (knee.name.as_str(), knee.walk.ga_problem().stance_feed, knee.walk.problem(60.0).stance_feed, knee.walk.generations),
            ("phased_knee", StanceFeed::PhasedKnee, StanceFeed::PhasedKnee, 20)
        );
        assert_child_of(&phased, knee, |c| (c.walk.stance_feed, c.walk.generations) = (StanceFeed::Phased, 30));
    }

    /// experiments/toe_off_knee.toml (session 25) is phased_knee.toml but for its name, Taga's
    /// stance feed, the knee's phase reset at toe-off, which reaches step (vi)'s trials and the
    /// walking experiment's alike, and its 12 generations; the default resets nothing, and a
    /// reset no version knows is named with its line.
    #[test]
    fn the_toe_off_knee_config_is_the_phased_knee_config_with_the_phase_reset_for_the_stance_feed() {
        use biomim_protocol::ga::{PhaseReset, StanceFeed};
        let knee = config_file(include_str!("../experiments/phased_knee.toml"));
        let reset = config_file(include_str!("../experiments/toe_off_knee.toml"));
        assert_eq!(
            (reset.name.as_str(), reset.walk.ga_problem().phase_reset, reset.walk.problem(60.0).phase_reset, reset.walk.stance_feed, reset.walk.generations),
            ("toe_off_knee", PhaseReset::ToeOffKnee, PhaseReset::ToeOffKnee, StanceFeed::Extend, 12)
        );
        let paper = config_file(PAPER_TOML);
        assert_eq!((paper.walk.phase_reset, paper.walk.ga_problem().phase_reset), (PhaseReset::None, PhaseReset::None), "the default resets nothing");
        assert_child_of(&knee, reset, |c| (c.walk.phase_reset, c.walk.stance_feed, c.walk.generations) = (PhaseReset::None, StanceFeed::PhasedKnee, 20));
        let bad = PAPER_TOML.replace("friction = 0.9\n", "friction = 0.9\nphase_reset = \"heel\"\n");
        let line = bad.lines().position(|l| l.starts_with("phase_reset")).unwrap() + 1;
        let err = toml::from_str::<Experiment>(&bad).unwrap_err().to_string();
        assert!(err.contains("phase_reset") && err.contains("unknown variant `heel`") && err.contains(&format!("line {line}")), "{err}");
    }

    /// experiments/knee_shape.toml (session 26) is toe_off_knee.toml but for its name and the
    /// knee shape's charge, which reaches step (vi)'s problem and not the walking experiment's;
    /// the default charges nothing, and a bad weight is named.
    #[test]
    fn the_knee_shape_config_is_the_toe_off_knee_config_with_the_knee_charge() {
        let reset = config_file(include_str!("../experiments/toe_off_knee.toml"));
        let knees = config_file(include_str!("../experiments/knee_shape.toml"));
        assert_eq!((knees.name.as_str(), knees.walk.ga_knee_shape_m, knees.walk.ga_problem().knee_shape_m, knees.walk.problem(60.0).knee_shape_m), ("knee_shape", 10.0, 10.0, 0.0));
        let paper = config_file(PAPER_TOML);
        assert_eq!((paper.walk.ga_knee_shape_m, paper.walk.ga_problem().knee_shape_m), (0.0, 0.0), "the default charges nothing");
        assert_child_of(&reset, knees, |c| c.walk.ga_knee_shape_m = 0.0);
        let mut bad = config_file(PAPER_TOML);
        bad.walk.ga_knee_shape_m = 101.0;
        assert_eq!(bad.check().unwrap_err(), "walk.ga_knee_shape_m = 101 must be in [0, 100] m");
    }

    /// experiments/knee_shape_no_reset.toml (session 26) is knee_shape.toml but for its name and
    /// the phase reset, none, as the default's.
    #[test]
    fn the_knee_shape_config_without_the_reset_is_the_knee_shape_config_but_for_the_reset() {
        use biomim_protocol::ga::PhaseReset;
        let knees = config_file(include_str!("../experiments/knee_shape.toml"));
        let free = config_file(include_str!("../experiments/knee_shape_no_reset.toml"));
        assert_eq!(
            (free.name.as_str(), free.walk.phase_reset, free.walk.ga_problem().phase_reset, free.walk.ga_problem().knee_shape_m),
            ("knee_shape_no_reset", PhaseReset::None, PhaseReset::None, 10.0)
        );
        assert_child_of(&knees, free, |c| c.walk.phase_reset = PhaseReset::ToeOffKnee);
    }

    /// experiments/knee_shape_no_reset_k0.toml (session 27) is knee_shape_no_reset.toml but for
    /// its name and the knee charge, none: the control of that run.
    #[test]
    fn the_knee_charge_control_is_the_no_reset_config_without_the_charge() {
        let charged = config_file(include_str!("../experiments/knee_shape_no_reset.toml"));
        let control = config_file(include_str!("../experiments/knee_shape_no_reset_k0.toml"));
        assert_eq!((control.name.as_str(), control.walk.ga_knee_shape_m, control.walk.ga_problem().knee_shape_m), ("knee_shape_no_reset_k0", 0.0, 0.0));
        assert_child_of(&charged, control, |c| c.walk.ga_knee_shape_m = 10.0);
    }

    /// experiments/toe_off_knee_right_hip.toml (session 27) is toe_off_knee.toml but for its name
    /// and the phase reset's key, the right hip for both legs, which reaches step (vi)'s problem.
    #[test]
    fn the_right_hip_config_is_the_toe_off_knee_config_keyed_on_the_right_hip() {
        use biomim_protocol::ga::PhaseReset;
        let own = config_file(include_str!("../experiments/toe_off_knee.toml"));
        let right = config_file(include_str!("../experiments/toe_off_knee_right_hip.toml"));
        assert_eq!(
            (right.name.as_str(), right.walk.phase_reset, right.walk.ga_problem().phase_reset),
            ("toe_off_knee_right_hip", PhaseReset::ToeOffKneeRightHip, PhaseReset::ToeOffKneeRightHip)
        );
        assert_child_of(&own, right, |c| c.walk.phase_reset = PhaseReset::ToeOffKnee);
    }

    /// experiments/knee_shape_right_hip.toml (session 28) is toe_off_knee_right_hip.toml but for
    /// its name and knee_shape.toml's knee charge, which reaches step (vi)'s problem and not the
    /// experiment's trials.
    #[test]
    fn the_knee_charge_on_the_right_hip_config_is_that_config_charged() {
        use biomim_protocol::ga::PhaseReset;
        let right = config_file(include_str!("../experiments/toe_off_knee_right_hip.toml"));
        let charged = config_file(include_str!("../experiments/knee_shape_right_hip.toml"));
        let p = charged.walk.ga_problem();
        assert_eq!(
            (charged.name.as_str(), charged.walk.ga_knee_shape_m, p.knee_shape_m, p.phase_reset, charged.walk.problem(60.0).knee_shape_m),
            ("knee_shape_right_hip", 10.0, 10.0, PhaseReset::ToeOffKneeRightHip, 0.0)
        );
        assert_child_of(&right, charged, |c| c.walk.ga_knee_shape_m = 0.0);
    }

    /// experiments/toe_off_knee_swing_start.toml (session 28) is toe_off_knee.toml but for its
    /// name and the phase reset, each knee to where its own swing flexion starts, which reaches
    /// step (vi)'s problem.
    #[test]
    fn the_swing_start_config_is_the_toe_off_knee_config_at_a_fixed_phase() {
        use biomim_protocol::ga::PhaseReset;
        let own = config_file(include_str!("../experiments/toe_off_knee.toml"));
        let fixed = config_file(include_str!("../experiments/toe_off_knee_swing_start.toml"));
        assert_eq!(
            (fixed.name.as_str(), fixed.walk.phase_reset, fixed.walk.ga_problem().phase_reset),
            ("toe_off_knee_swing_start", PhaseReset::ToeOffKneeSwingStart, PhaseReset::ToeOffKneeSwingStart)
        );
        assert_child_of(&own, fixed, |c| c.walk.phase_reset = PhaseReset::ToeOffKnee);
    }

    /// experiments/symmetric_legs.toml (session 29) is toe_off_knee.toml but for its name and
    /// the legs held mirrored in step (v), which reaches the fit's structure (and so every
    /// scheduled step's, step (v)'s plan the only one it changes).
    #[test]
    fn the_symmetric_legs_config_is_the_toe_off_knee_config_mirrored() {
        let own = config_file(include_str!("../experiments/toe_off_knee.toml"));
        let mirrored = config_file(include_str!("../experiments/symmetric_legs.toml"));
        let structure = mirrored.fit_config(None).unwrap().structure;
        assert_eq!((mirrored.name.as_str(), mirrored.cpg.symmetric_legs, structure.symmetric_legs), ("symmetric_legs", true, true));
        assert!(!own.fit_config(None).unwrap().structure.symmetric_legs);
        assert_child_of(&own, mirrored, |c| c.cpg.symmetric_legs = false);
    }

    /// experiments/knee_shape_symmetric.toml (session 30) is symmetric_legs.toml but for its name
    /// and knee_shape.toml's knee charge, which reaches step (vi)'s problem and not the
    /// experiment's trials.
    #[test]
    fn the_knee_charge_on_the_mirrored_network_is_the_symmetric_legs_config_charged() {
        let mirrored = config_file(include_str!("../experiments/symmetric_legs.toml"));
        let charged = config_file(include_str!("../experiments/knee_shape_symmetric.toml"));
        let p = charged.walk.ga_problem();
        assert_eq!(
            (charged.name.as_str(), charged.cpg.symmetric_legs, charged.walk.ga_knee_shape_m, p.knee_shape_m, charged.walk.problem(60.0).knee_shape_m),
            ("knee_shape_symmetric", true, 10.0, 10.0, 0.0)
        );
        assert_child_of(&mirrored, charged, |c| c.walk.ga_knee_shape_m = 0.0);
    }

    /// `experiments/knee_range_symmetric.toml` is `knee_shape_symmetric.toml` with the knees'
    /// range charged too (session 31), in step (vi)'s problem only, not the walking
    /// experiment's trials; a weight out of [0, 100] m is named.
    #[test]
    fn the_knee_range_charge_is_the_knee_charged_mirrored_config_with_the_range() {
        let shape = config_file(include_str!("../experiments/knee_shape_symmetric.toml"));
        let range = config_file(include_str!("../experiments/knee_range_symmetric.toml"));
        let p = range.walk.ga_problem();
        assert_eq!(
            (range.name.as_str(), range.walk.ga_knee_range_m, p.knee_range_m, p.knee_shape_m, range.walk.problem(60.0).knee_range_m),
            ("knee_range_symmetric", 10.0, 10.0, 10.0, 0.0)
        );
        assert_eq!((shape.walk.ga_knee_range_m, shape.walk.ga_problem().knee_range_m), (0.0, 0.0), "none before it");
        let mut bad = range.clone();
        bad.walk.ga_knee_range_m = -1.0;
        assert_eq!(bad.check().unwrap_err(), "walk.ga_knee_range_m = -1 must be in [0, 100] m");
        assert_child_of(&shape, range, |c| c.walk.ga_knee_range_m = 0.0);
    }

    /// `experiments/knee_genes_symmetric.toml` is `knee_range_symmetric.toml` with the knees' own
    /// genes (session 32), for step (vi) and the walking experiment alike (its walker's genome
    /// has them); its seed genome, without them, is taken.
    #[test]
    fn the_knee_genes_config_is_the_range_charged_mirrored_config_with_the_knees_genes() {
        let range = config_file(include_str!("../experiments/knee_range_symmetric.toml"));
        let genes = config_file(include_str!("../experiments/knee_genes_symmetric.toml"));
        assert_eq!(
            (genes.name.as_str(), genes.walk.knee_genes, genes.walk.ga_problem().knee_genes, genes.walk.problem(60.0).knee_genes, range.walk.knee_genes),
            ("knee_genes_symmetric", true, true, true, false)
        );
        biomim_ga::engine::StagedFit::new(genes.fit_config(None).unwrap()).expect("the seed genome pads");
        assert_child_of(&range, genes, |c| c.walk.knee_genes = false);
    }

    /// `experiments/knee_genes_random.toml` is `knee_genes_symmetric.toml` from random genomes
    /// (no seed genome, 30 generations; session 32).
    #[test]
    fn the_knee_genes_random_config_is_the_knee_genes_config_without_its_seed() {
        let seeded = config_file(include_str!("../experiments/knee_genes_symmetric.toml"));
        let random = config_file(include_str!("../experiments/knee_genes_random.toml"));
        assert_eq!((random.name.as_str(), random.walk.knee_genes, random.walk.seed_genome.is_none(), random.walk.generations), ("knee_genes_random", true, true, 30));
        let seed = seeded.walk.seed_genome.clone();
        assert_child_of(&seeded, random, |c| (c.walk.seed_genome, c.walk.generations) = (seed, 12));
    }

    /// With `walk.knee_genes` a seed genome without them scores in step (vi) what it scores
    /// without the option, bit for bit (its knee genes padded to a factor of exactly 1), in the
    /// same simulated seconds; the knee genes set otherwise change the walk. A coding whose value
    /// nearest 0 is not neutral is refused for such a seed, with what it would scale the knees by.
    #[test]
    fn a_seed_without_the_knee_genes_walks_as_it_did_and_the_genes_change_the_walk() {
        use biomim_ga::engine::StagedFit;
        use biomim_ga::evaluation::evaluate_batch_while;
        let at_vi = |knee_genes: bool| {
            let (mut e, _, _) = Experiment::load(None).unwrap();
            (e.ga.population, e.ga.generations, e.cpg.compare_structures) = (10, 1, false);
            (e.walk.population, e.walk.generations, e.walk.ga_trial_s, e.walk.knee_genes) = (4, 1, 3.0, knee_genes);
            assert!(e.walk.seed_genome.is_some(), "the default config seeds step (vi)");
            at_step_vi(e.fit_config(None).unwrap())
        };
        let (plain, knees) = (at_vi(false), at_vi(true));
        let coding = biomim_ga::genome::Coding::PAPER;
        let (seed, padded) = (plain.genome(0), knees.genome(0));
        assert_eq!(padded.genes(&coding), seed.genes(&coding) + biomim_ga::walking::KNEE_GENES);
        // On the committed default walker's network (the genomes' own: the seed is its walker),
        // where the seed walks the trials, not on this test's unfitted one, where it falls at once.
        let fixture: serde_json::Value = serde_json::from_str(include_str!("../tests/fixtures/default-walker/results.json")).unwrap();
        let network: Vec<f64> = serde_json::from_value(fixture["summary"]["final_params"].clone()).unwrap();
        let score = |fit: &StagedFit, hex: String| {
            let problem = biomim_protocol::ga::EvalProblem { base_params: network.clone(), ..fit.problem().clone() };
            let s = evaluate_batch_while(&problem, &[hex], || true).unwrap().expect("not stopped");
            (s.errors[0].to_bits(), s.simulated_s.unwrap().to_bits())
        };
        let before = score(&plain, seed.to_hex());
        assert!(f64::from_bits(before.0) < 0.2, "the seed walks its trials: error {}", f64::from_bits(before.0));
        assert_eq!(score(&knees, padded.to_hex()), before, "the padded seed walks as the seed");
        for (gene, code) in [(0, 3100), (1, 3100)] {
            let mut codes: Vec<u32> = (0..padded.genes(&coding)).map(|i| padded.code(i, &coding)).collect();
            codes[seed.genes(&coding) + gene] = code;
            let other = biomim_ga::genome::Genome::from_codes(&codes, &coding);
            assert_ne!(score(&knees, other.to_hex()).0, before.0, "knee gene {gene} at code {code}");
        }
        let (mut coarse, _, _) = Experiment::load(None).unwrap();
        coarse.walk.knee_genes = true;
        let mut c = coarse.fit_config(None).unwrap();
        // 22 genes of 4 bits (the hip-rotation genome without the knees'), all 0.
        c.ga.bits = 4;
        c.walk.as_mut().unwrap().seed_genome = Some("0".repeat(22));
        let e = StagedFit::new(c).err().expect("refused").to_string();
        assert!(e.contains("walk.seed_genome") && e.contains("ga.bits = 4") && e.contains("not 1"), "{e}");
    }

    #[test]
    fn typo_is_named() {
        let bad = PAPER_TOML.replace("population = 500", "populaton = 500");
        let err = toml::from_str::<Experiment>(&bad).unwrap_err().to_string();
        assert!(err.contains("populaton"), "{err}");
    }
}
