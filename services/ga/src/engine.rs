//! The staged GA fit as a pure state machine: the coordinator service asks it which genomes need
//! an evaluation, feeds back errors in any order, and advances it generation by generation.
//!
//! All randomness is drawn here, from one seeded [`Rng`] stream per step, in a fixed order, and evaluations are
//! pure functions of the genome: a seeded run therefore gives bit-identical generations whatever
//! the number of workers, the order replies arrive in, or a worker lost half-way. The whole state
//! is a [`Checkpoint`], written after every generation; [`StagedFit::restore`] resumes it.
//!
//! One generation (paper section I.C): the best `elite_fraction` (10 %) are kept as they are
//! (with their known errors; they are not evaluated again, except in a step (vi) whose trials are
//! drawn anew each generation, `walk.fresh_trials`, where an old error was earned on other trials); the other 90 % are bred from parents
//! chosen by roulette over the whole population, in pairs, with the paper's crossover and
//! mutation. Roulette needs a fitness to maximise: f = 1 / E² ([`FitnessTransform`]).
//!
//! Step (vi) may end with a final pick ([`PickConfig`], `walk.ga_pick_candidates`): one more
//! round after its last generation, whose population is the generation's best distinct genomes
//! and the hall of fame, each scored on trials drawn for the pick alone; the lowest error is the
//! step's result. It is checkpointed and resumed like a generation, and as deterministic.

use crate::evaluation::{EvalError, Evaluator, WORST_ERROR};
use crate::genome::{Coding, Genome};
use crate::operators::{BitMutation, RouletteSelection, TwoPointCrossover};
use crate::rng::Rng;
use crate::staged::StepPlan;
use biomim_protocol::ga::{EvalProblem, EvalSettings, JointFit, LegLinks, Pick, PickCandidate, Stats, StepId, Structure, TargetSet};
use serde::{Deserialize, Serialize};
use std::collections::BTreeSet;

/// How an error E ≥ 0 becomes the fitness roulette maximises.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FitnessTransform {
    /// f = 1 / (E + 1e-9)
    Inverse,
    /// f = 1 / (E² + 1e-9): twice the selection pressure in log terms.
    InverseSquare,
}

impl FitnessTransform {
    pub fn fitness(self, e: f64) -> f64 {
        match self {
            FitnessTransform::Inverse => 1.0 / (e + 1e-9),
            FitnessTransform::InverseSquare => 1.0 / (e * e + 1e-9),
        }
    }
}

/// The paper's GA settings (section I.C).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GaConfig {
    /// "the number of individuals in one generation is 500"
    pub population: usize,
    /// Generations per staged step, counting the initial population.
    pub generations: u32,
    /// "the rate of elite 10 % is selected"
    pub elite_fraction: f64,
    /// "exchanged with the probability of 80 %"
    pub crossover_probability: f64,
    /// "The probability of mutation is 0.5 %" (per bit)
    pub mutation_probability: f64,
    /// "Each parameter is expressed in 12 bits … within [−6.141, 6.141]"
    pub bits: u32,
    pub range: f64,
    /// Inherited parameters are perturbed by U(−0.045, 0.045) (step (ii) of the paper).
    pub perturbation: f64,
    pub hall_of_fame: usize,
    pub fitness: FitnessTransform,
}

impl Default for GaConfig {
    fn default() -> Self {
        Self {
            population: 500,
            generations: 100,
            elite_fraction: 0.1,
            crossover_probability: 0.8,
            mutation_probability: 0.005,
            bits: 12,
            range: 6.141,
            perturbation: 0.045,
            hall_of_fame: 10,
            fitness: FitnessTransform::InverseSquare,
        }
    }
}

impl GaConfig {
    pub fn coding(&self) -> Coding {
        Coding { bits: self.bits, range: self.range }
    }

    pub fn elites(&self) -> usize {
        ((self.population as f64 * self.elite_fraction).round() as usize).min(self.population)
    }

    pub fn check(&self) -> Result<(), String> {
        if self.population < 2 || self.population > 1_000_000 {
            return Err(format!("ga.population = {} must be in 2..=1000000", self.population));
        }
        if self.generations == 0 {
            return Err("ga.generations must be at least 1".into());
        }
        for (n, p) in [("ga.elite_fraction", self.elite_fraction), ("ga.crossover_probability", self.crossover_probability), ("ga.mutation_probability", self.mutation_probability)]
        {
            if !(0.0..=1.0).contains(&p) {
                return Err(format!("{n} = {p} must be in [0, 1]"));
            }
        }
        if !(2..=24).contains(&self.bits) {
            return Err(format!("ga.bits = {} must be in 2..=24", self.bits));
        }
        if !(self.range.is_finite() && self.range > 0.0) {
            return Err(format!("ga.range = {} must be > 0", self.range));
        }
        if !(self.perturbation.is_finite() && self.perturbation >= 0.0) {
            return Err(format!("ga.perturbation = {} must be >= 0", self.perturbation));
        }
        Ok(())
    }
}

/// Everything that defines a staged fit.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FitConfig {
    pub seed: u64,
    pub ga: GaConfig,
    pub settings: EvalSettings,
    pub targets: TargetSet,
    /// The structure of the main chain (the paper's: no self-recurrence, unidirectional legs).
    pub structure: Structure,
    /// Also run the paper's two structure comparisons (steps (i) and (ii)).
    pub compare_structures: bool,
    /// Step (vi), beyond the paper: walk tuning with physics in the loop.
    #[serde(default)]
    pub walk: Option<WalkStep>,
}

/// The codes of a seed genome for a plan of `genes` genes (see [`WalkStep::seed_genome`]):
/// its own genes, then the code of 0 for the missing ones. An error names what is wrong.
pub fn seed_codes(hex: &str, genes: usize, coding: &Coding) -> Result<Vec<u32>, String> {
    let own = hex.len() * 4 / coding.bits as usize;
    if own == 0 || own > genes {
        return Err(format!("walk.seed_genome: {} hex digits hold {own} genes; step (vi) has {genes}", hex.len()));
    }
    let g = Genome::from_hex(hex, own * coding.bits as usize).map_err(|e| format!("walk.seed_genome: {e}"))?;
    let mut codes: Vec<u32> = (0..own).map(|i| g.code(i, coding)).collect();
    codes.resize(genes, coding.code(0.0));
    Ok(codes)
}

/// Settings of step (vi).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WalkStep {
    pub trial: biomim_protocol::ga::WalkProblem,
    /// Population and generations of this step (a trial costs far more than a fit evaluation).
    pub population: usize,
    pub generations: u32,
    /// A step-(vi) genome (hex, as a run's `results.json` has its best) that takes the place of
    /// the first genome of step (vi)'s first population (`walk.seed_genome`): the GA starts from
    /// a walker found before. A genome with fewer genes than the step's (a run without hip
    /// rotation's 19 for a run with it, 22) gets the missing genes at the code of 0. The rest of
    /// the population is drawn as ever, so the stream of draws does not change. None: every
    /// genome drawn.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub seed_genome: Option<String>,
    /// The final pick (`walk.ga_pick_candidates`, `walk.ga_pick_trials`): after the last
    /// generation the step re-scores its candidates on more trials and names the best of them
    /// its walker ([`PickConfig`]). None: the GA's best of the last generation, as before.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pick: Option<PickConfig>,
    /// Step (vi)'s own random seed (`walk.ga_seed`), in place of the fit's [`FitConfig::seed`]
    /// for this step's stream and its draws of trials (generations' and the pick's), mixed by
    /// SplitMix64 (`StagedFit::stream_seed`): runs that share steps (i)-(v) bit for bit can then
    /// repeat step (vi) on other draws, to tell what a setting of the step does from one draw's
    /// luck. None: the fit's seed, every run before.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub seed: Option<u64>,
}

/// Step (vi)'s final pick. The GA ranks a generation on one draw of a few trials (3 start speeds
/// within ±2 %), and a walk is chaotic in its start: measured (session 15, experiments/path.toml),
/// the bests of generations 5 and 6 walked the 60 s from 9 of the report's 11 flat starts, those
/// of generations 3, 4 and 7 from 11. So the step scores its candidates once more, all on the same
/// `trials` start speeds drawn for the pick alone, and the lowest error wins.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PickConfig {
    /// The last generation's best this many distinct genomes (all of them, if it has fewer),
    /// then every genome of the step's hall of fame not among them.
    pub candidates: usize,
    /// Flat trials per candidate (and the step's slope trials, if it has them).
    pub trials: u32,
    /// Slope trials per candidate at angles drawn for the pick within the step's slope angle
    /// (`walk.ga_pick_drawn_slopes`, `WalkProblem::drawn_slopes`; absent or 0: none, whatever
    /// the generations drew). The generations walk a few such slopes each, a different few each
    /// generation; the pick, which names the walker, walks many on one draw.
    #[serde(default, skip_serializing_if = "biomim_protocol::ga::is_zero_u32")]
    pub drawn_slopes: u32,
}

impl PickConfig {
    /// A pick needs one candidate at least; more than the population are all of its genomes.
    pub fn check(&self) -> Result<(), String> {
        if self.candidates == 0 {
            return Err("walk.ga_pick_candidates = 0: a pick needs one candidate at least".into());
        }
        // The pick's trials are the replicas of a problem a worker checks.
        let max = biomim_protocol::ga::WalkProblem::REPLICAS_MAX;
        if !(1..=max).contains(&self.trials) {
            return Err(format!("walk.ga_pick_trials = {} must be in 1..={max}", self.trials));
        }
        if self.drawn_slopes > biomim_protocol::ga::DRAWN_SLOPES_MAX {
            return Err(format!("walk.ga_pick_drawn_slopes = {} must be in 0..={}", self.drawn_slopes, biomim_protocol::ga::DRAWN_SLOPES_MAX));
        }
        Ok(())
    }
}

/// Where a step-(vi) pick in progress stands: for each candidate (the population while the pick
/// runs), its error in the GA and where it came from.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PickState {
    pub ga_errors: Vec<f64>,
    pub from: Vec<String>,
}

/// One entry of the schedule of staged steps.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ScheduledStep {
    pub label: String,
    pub step: StepId,
    pub structure: Structure,
    /// Index of the scheduled step whose best parameters this one inherits.
    pub inherits: Option<usize>,
    /// Population and generations when not the GA's (step (vi)).
    pub population: Option<usize>,
    pub generations: Option<u32>,
}

/// The schedule: the main chain (i)…(v), with the comparisons before their main step.
pub fn schedule(c: &FitConfig) -> Vec<ScheduledStep> {
    let main = c.structure;
    let mut v = Vec::new();
    let mut push = |label: String, step, structure, inherits| {
        v.push(ScheduledStep { label, step, structure, inherits, population: None, generations: None });
        v.len() - 1
    };
    if c.compare_structures {
        let other = Structure { self_recurrent: !main.self_recurrent, ..main };
        let l = if other.self_recurrent { "i-self" } else { "i-noself" };
        push(l.into(), StepId::Hips, other, None);
    }
    let i = push("i".into(), StepId::Hips, main, None);
    if c.compare_structures {
        let other = Structure {
            leg_links: match main.leg_links {
                LegLinks::Unidirectional => LegLinks::Bidirectional,
                LegLinks::Bidirectional => LegLinks::Unidirectional,
            },
            ..main
        };
        let l = if other.leg_links == LegLinks::Bidirectional { "ii-bi" } else { "ii-uni" };
        push(l.into(), StepId::OneLeg, other, Some(i));
    }
    let ii = push("ii".into(), StepId::OneLeg, main, Some(i));
    let iii = push("iii".into(), StepId::LowerBody, main, Some(ii));
    let iv = push("iv".into(), StepId::UpperBody, main, Some(iii));
    let vv = push("v".into(), StepId::Whole, main, Some(iv));
    if let Some(w) = &c.walk {
        v.push(ScheduledStep { label: "vi".into(), step: StepId::Walk, structure: main, inherits: Some(vv), population: Some(w.population), generations: Some(w.generations) });
    }
    v
}

/// The outcome of one staged step.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StepResult {
    pub label: String,
    pub step: StepId,
    pub structure: Structure,
    pub best_error: f64,
    pub best_genome: String,
    pub best_params: Vec<f64>,
    pub logbook: Vec<Stats>,
    pub hall_of_fame: Vec<(f64, String)>,
    /// Slots fitted by this step and the steps it inherits from.
    pub fitted_slots: Vec<usize>,
    pub evaluations: u64,
    pub elapsed_s: f64,
    /// Step (vi)'s final pick, if the step made one: `best_genome` is its winner and
    /// `best_error` the winner's error on the pick's trials.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pick: Option<Pick>,
    /// Step (vi) started from `walk.seed_genome`: that genome's error in the step's first
    /// generation, on this run's network and that generation's trials (absent: no seed, or
    /// not step (vi)). A seed tuned on another network may not walk on this one.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub seed_error: Option<f64>,
}

/// The whole state of a staged fit, as written after every generation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Checkpoint {
    pub config: FitConfig,
    pub pos: usize,
    pub generation: u32,
    pub population: Vec<String>,
    pub errors: Vec<Option<f64>>,
    pub rng: [u64; 4],
    pub logbook: Vec<Stats>,
    pub hall_of_fame: Vec<(f64, String)>,
    pub results: Vec<StepResult>,
    pub evaluations: u64,
    pub step_evaluations: u64,
    pub step_elapsed_s: f64,
    pub finished: bool,
    /// Step (vi)'s final pick in progress (the population is its candidates, `generation` one
    /// past the step's last).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pick: Option<PickState>,
    /// The step's seed genome's error in its first generation ([`StepResult::seed_error`]),
    /// once that generation has ended.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub seed_error: Option<f64>,
}

/// What [`StagedFit::advance`] did.
#[derive(Debug, Clone, PartialEq)]
pub enum Advance {
    /// Not every genome of the generation has its error yet.
    Waiting,
    /// A generation ended; the next one is ready.
    Generation { label: String, step_index: usize, generation: u32, stats: Stats },
    /// A generation ended and with it the step; the next step (if any) is ready.
    StepDone { step_index: usize, stats: Stats, result: Box<StepResult> },
}

#[derive(Debug, thiserror::Error)]
pub enum FitError {
    #[error("invalid configuration: {0}")]
    Config(String),
    #[error("checkpoint: {0}")]
    Checkpoint(String),
    #[error(transparent)]
    Eval(#[from] EvalError),
}

pub struct StagedFit {
    config: FitConfig,
    schedule: Vec<ScheduledStep>,
    coding: Coding,
    pos: usize,
    generation: u32,
    population: Vec<Genome>,
    errors: Vec<Option<f64>>,
    rng: Rng,
    logbook: Vec<Stats>,
    hall_of_fame: Vec<(f64, Genome)>,
    results: Vec<StepResult>,
    evaluations: u64,
    step_evaluations: u64,
    /// Wall time spent in earlier sessions of this step (resume) plus the current one.
    pub step_elapsed_s: f64,
    problem: EvalProblem,
    plan: StepPlan,
    finished: bool,
    picking: Option<PickState>,
    seed_error: Option<f64>,
}

impl StagedFit {
    pub fn new(config: FitConfig) -> Result<Self, FitError> {
        config.ga.check().map_err(FitError::Config)?;
        if let Some(w) = &config.walk {
            w.trial.check().map_err(FitError::Config)?;
            if w.population < 2 || w.generations == 0 {
                return Err(FitError::Config(format!("walk: population {} (>= 2) and generations {} (>= 1)", w.population, w.generations)));
            }
            if let Some(hex) = &w.seed_genome {
                let t = &w.trial;
                let coding = config.ga.coding();
                let codes = seed_codes(hex, crate::walking::genes(t.sagittal, t.hip_rotation, t.knee_genes), &coding).map_err(FitError::Config)?;
                // A seed without the knees' genes walks as it did only if their padding (the
                // code nearest 0) decodes to exactly 1 (`crate::walking::knee_factor`).
                let padded = coding.value(coding.code(0.0));
                let own = hex.len() * 4 / coding.bits as usize;
                if t.knee_genes && own < codes.len() && crate::walking::knee_factor(padded) != 1.0 {
                    return Err(FitError::Config(format!(
                        "walk.seed_genome: its knee genes would get {padded}, this coding's (ga.bits = {}, ga.range = {}) value nearest 0, which scales the knees by {}, not 1 (a knee gene reads as exactly 1 within ±{} of 0; the paper's coding has ±0.0015)",
                        coding.bits,
                        coding.range,
                        crate::walking::knee_factor(padded),
                        crate::walking::KNEE_NEUTRAL_X
                    )));
                }
            }
            if let Some(pick) = &w.pick {
                pick.check().map_err(FitError::Config)?;
            }
        }
        let schedule = schedule(&config);
        let coding = config.ga.coding();
        let rng = Rng::seed(config.seed);
        let mut fit = Self {
            problem: problem_for(&config, &schedule[0], &[]),
            plan: plan_for(&config, &schedule[0]),
            config,
            schedule,
            coding,
            pos: 0,
            generation: 0,
            population: Vec::new(),
            errors: Vec::new(),
            rng,
            logbook: Vec::new(),
            hall_of_fame: Vec::new(),
            results: Vec::new(),
            evaluations: 0,
            step_evaluations: 0,
            step_elapsed_s: 0.0,
            finished: false,
            picking: None,
            seed_error: None,
        };
        // Validate the problem once here so that workers never see a bad one from us.
        Evaluator::new(&fit.problem)?;
        fit.start_step(0);
        Ok(fit)
    }

    pub fn config(&self) -> &FitConfig {
        &self.config
    }
    pub fn schedule(&self) -> &[ScheduledStep] {
        &self.schedule
    }
    pub fn step_index(&self) -> usize {
        self.pos
    }
    pub fn current(&self) -> &ScheduledStep {
        &self.schedule[self.pos.min(self.schedule.len() - 1)]
    }
    pub fn generation(&self) -> u32 {
        self.generation
    }
    /// Population of scheduled step `pos`.
    pub fn population_of(&self, pos: usize) -> usize {
        self.schedule[pos].population.unwrap_or(self.config.ga.population)
    }
    /// Elites scheduled step `pos` carries into its next generation, first and in rank order.
    pub fn elites_of(&self, pos: usize) -> usize {
        let n = self.population_of(pos);
        ((n as f64 * self.config.ga.elite_fraction).round() as usize).min(n)
    }
    /// Generations of scheduled step `pos`.
    pub fn generations_of(&self, pos: usize) -> u32 {
        self.schedule[pos].generations.unwrap_or(self.config.ga.generations)
    }
    /// The seed genome's error in the current step's first generation, once it has ended
    /// ([`StepResult::seed_error`]).
    pub fn seed_error(&self) -> Option<f64> {
        self.seed_error
    }
    pub fn is_finished(&self) -> bool {
        self.finished
    }
    /// Whether step (vi)'s final pick is in progress: the population is its candidates.
    pub fn is_picking(&self) -> bool {
        self.picking.is_some()
    }
    /// The final pick of the current step, if it makes one (step (vi) with `walk.pick`).
    fn pick_config(&self) -> Option<PickConfig> {
        (self.schedule[self.pos].step == StepId::Walk).then(|| self.config.walk.as_ref().and_then(|w| w.pick)).flatten()
    }
    pub fn results(&self) -> &[StepResult] {
        &self.results
    }
    pub fn evaluations(&self) -> u64 {
        self.evaluations
    }
    /// The problem every genome of the current step is scored on.
    pub fn problem(&self) -> &EvalProblem {
        &self.problem
    }
    pub fn genome(&self, i: usize) -> &Genome {
        &self.population[i]
    }
    pub fn bits(&self) -> usize {
        self.plan.bits(self.coding.bits)
    }

    /// Indices of the genomes of this generation that have no error yet.
    pub fn pending(&self) -> Vec<usize> {
        if self.finished {
            return Vec::new();
        }
        (0..self.errors.len()).filter(|&i| self.errors[i].is_none()).collect()
    }

    /// Whether genome `i` of the generation in progress has its error.
    pub fn has_error(&self, i: usize) -> bool {
        self.errors.get(i).is_some_and(Option::is_some)
    }

    /// Records an error. Returns false (and changes nothing) for an index that already has one,
    /// or is out of range: late and duplicate answers are ignored.
    pub fn record(&mut self, i: usize, error: f64) -> bool {
        match self.errors.get_mut(i) {
            Some(slot @ None) => {
                // Evaluations are deterministic; a non-finite or negative error from a worker is
                // clamped to the worst score rather than trusted.
                let e = if error.is_finite() && error >= 0.0 { error.min(WORST_ERROR) } else { WORST_ERROR };
                *slot = Some(e);
                self.evaluations += 1;
                self.step_evaluations += 1;
                true
            }
            _ => false,
        }
    }

    /// The decoded gene values of a genome.
    pub fn values(&self, g: &Genome) -> Vec<f64> {
        g.values(&self.coding)
    }

    /// Best genome of the current generation so far: (index, error).
    pub fn best(&self) -> Option<(usize, f64)> {
        self.errors.iter().enumerate().filter_map(|(i, e)| e.map(|e| (i, e))).min_by(|a, b| a.1.total_cmp(&b.1).then(a.0.cmp(&b.0)))
    }

    /// Per-joint fit of a genome of the current step.
    pub fn fit_of(&self, g: &Genome) -> Result<(f64, Vec<JointFit>), EvalError> {
        let mut ev = Evaluator::new(&self.problem)?;
        ev.fit(&self.values(g))
    }

    /// Ends the generation when every genome has its error.
    pub fn advance(&mut self) -> Advance {
        if self.finished || self.errors.iter().any(Option::is_none) {
            return Advance::Waiting;
        }
        let errs: Vec<f64> = self.errors.iter().map(|e| e.unwrap_or(WORST_ERROR)).collect();
        let stats = stats(&errs);
        let order = ranking(&errs);
        let step_index = self.pos;
        if let Some(state) = self.picking.take() {
            // The pick's scores are not a generation: no logbook line, no hall of fame.
            let pick = self.pick_of(state, &errs, order[0]);
            let mut result = self.finish_step(order[0], errs[order[0]]);
            result.pick = Some(pick);
            return self.end_step(step_index, stats, result);
        }
        if self.generation == 0 && self.seed_genome().is_some() {
            // `start_step` put the seed genome first.
            self.seed_error = Some(errs[0]);
        }
        self.logbook.push(stats);
        self.update_hall_of_fame(&order, &errs);
        let label = self.schedule[self.pos].label.clone();
        let generation = self.generation;
        if self.generation + 1 >= self.generations_of(self.pos) {
            if let Some(pick) = self.pick_config() {
                self.start_pick(pick, &order, &errs);
                return Advance::Generation { label, step_index, generation, stats };
            }
            let result = self.finish_step(order[0], errs[order[0]]);
            return self.end_step(step_index, stats, result);
        }
        self.breed(&order, &errs);
        self.generation += 1;
        self.draw_trials();
        Advance::Generation { label, step_index, generation, stats }
    }

    /// Records the step's result and starts the next step, or finishes the fit.
    fn end_step(&mut self, step_index: usize, stats: Stats, result: StepResult) -> Advance {
        self.results.push(result.clone());
        if self.pos + 1 < self.schedule.len() {
            self.start_step(self.pos + 1);
        } else {
            self.finished = true;
        }
        Advance::StepDone { step_index, stats, result: Box::new(result) }
    }

    /// Starts step (vi)'s final pick after its last generation (ranked `order`): the candidates
    /// are the generation's best `candidates` distinct genomes (first its best, the GA's own
    /// pick, so that a tie keeps it), then the hall of fame's others; each is scored on the
    /// pick's trials as the population of one more round, `generation` one past the step's last
    /// (so that no late answer of the last generation can be taken for a pick's).
    fn start_pick(&mut self, pick: PickConfig, order: &[usize], errs: &[f64]) {
        let mut genomes: Vec<Genome> = Vec::new();
        let mut state = PickState { ga_errors: Vec::new(), from: Vec::new() };
        for (rank, &i) in order.iter().enumerate() {
            if genomes.len() >= pick.candidates {
                break;
            }
            if !genomes.contains(&self.population[i]) {
                genomes.push(self.population[i].clone());
                state.ga_errors.push(errs[i]);
                state.from.push(format!("generation {} rank {}", self.generation, rank + 1));
            }
        }
        for (e, g) in &self.hall_of_fame {
            if !genomes.contains(g) {
                genomes.push(g.clone());
                state.ga_errors.push(*e);
                state.from.push("hall of fame".into());
            }
        }
        self.errors = vec![None; genomes.len()];
        self.population = genomes;
        self.generation += 1;
        self.picking = Some(state);
        self.draw_trials();
    }

    /// The pick's record, its candidates in the order scored; `winner` indexes them.
    fn pick_of(&self, state: PickState, errs: &[f64], winner: usize) -> Pick {
        let w = self.problem.walk.expect("a pick is step (vi)'s");
        let candidates = self
            .population
            .iter()
            .zip(state.ga_errors.iter().zip(&state.from))
            .zip(errs)
            .map(|((g, (&ga_error, from)), &pick_error)| PickCandidate { genome: g.to_hex(), from: from.clone(), ga_error, pick_error })
            .collect();
        let drawn_slopes_deg = crate::walking::drawn_slopes(w.drawn_slopes, w.slope_replicas_deg, w.draw);
        Pick { trials: w.replicas, slope_deg: w.slope_replicas_deg, drawn_slopes_deg, draw: w.draw, candidates, winner }
    }

    fn finish_step(&mut self, best: usize, best_error: f64) -> StepResult {
        let sched = &self.schedule[self.pos];
        let g = &self.population[best];
        let mut params = Vec::new();
        self.plan.apply(&self.problem.base_params, &self.values(g), &mut params);
        let mut fitted: BTreeSet<usize> = self.inherited_slots(self.pos).into_iter().collect();
        fitted.extend(self.plan.genes.iter().flatten().copied());
        StepResult {
            label: sched.label.clone(),
            step: sched.step,
            structure: sched.structure,
            best_error,
            best_genome: g.to_hex(),
            best_params: params,
            logbook: std::mem::take(&mut self.logbook),
            hall_of_fame: self.hall_of_fame.iter().map(|(e, g)| (*e, g.to_hex())).collect(),
            fitted_slots: fitted.into_iter().collect(),
            evaluations: self.step_evaluations,
            elapsed_s: self.step_elapsed_s,
            pick: None,
            seed_error: self.seed_error,
        }
    }

    /// Slots fitted by the steps that scheduled step `pos` inherits from.
    fn inherited_slots(&self, pos: usize) -> Vec<usize> {
        match self.schedule[pos].inherits {
            Some(p) => self.results.iter().find(|r| r.label == self.schedule[p].label).map(|r| r.fitted_slots.clone()).unwrap_or_default(),
            None => Vec::new(),
        }
    }

    fn parent_params(&self, pos: usize) -> Vec<f64> {
        match self.schedule[pos].inherits {
            Some(p) => self.results.iter().find(|r| r.label == self.schedule[p].label).map(|r| r.best_params.clone()).unwrap_or_else(|| vec![0.0; biomim_cpg::biped::SLOT_COUNT]),
            None => vec![0.0; biomim_cpg::biped::SLOT_COUNT],
        }
    }

    /// The seed of a step's stream: step (vi)'s own (`walk.ga_seed`) where given, else the fit's.
    /// Step (vi)'s own goes through one SplitMix64 step first: the trial draws below take
    /// `seed ^ hash` and set its lowest bit, so two seeds that differ in that bit alone (2 and
    /// 3) would draw the same pick trials, and half of the generations' (the run's own seed has
    /// that property, kept so that no earlier run changes).
    fn stream_seed(&self, step: StepId) -> u64 {
        match (step, self.config.walk.as_ref().and_then(|w| w.seed)) {
            (StepId::Walk, Some(mut s)) => biomim_rng::splitmix64(&mut s),
            _ => self.config.seed,
        }
    }

    /// The seed genome the current step starts from (step (vi) with `walk.seed_genome`; hex).
    fn seed_genome(&self) -> Option<&str> {
        match self.schedule[self.pos].step {
            StepId::Walk => self.config.walk.as_ref().and_then(|w| w.seed_genome.as_deref()),
            _ => None,
        }
    }

    /// The initial population of scheduled step `pos` (paper, step (ii)): inherited genes at
    /// their parent's value + U(−p, p), new genes uniform over the code.
    fn start_step(&mut self, pos: usize) {
        self.pos = pos;
        self.generation = 0;
        self.step_evaluations = 0;
        self.step_elapsed_s = 0.0;
        self.seed_error = None;
        self.logbook.clear();
        self.hall_of_fame.clear();
        let sched = self.schedule[pos].clone();
        // Each step draws from its own stream, seeded by (seed, label): the main chain's result
        // does not depend on whether the structure comparisons ran before it.
        self.rng = Rng::seed(self.stream_seed(sched.step) ^ fnv1a(&sched.label));
        let base = self.parent_params(pos);
        let fitted: BTreeSet<usize> = self.inherited_slots(pos).into_iter().collect();
        self.plan = plan_for(&self.config, &sched);
        self.problem = problem_for(&self.config, &sched, &base);
        self.draw_trials();
        let p = self.config.ga.perturbation;
        let levels = self.coding.levels() as u64;
        let n = self.population_of(pos);
        let mut pop = Vec::with_capacity(n);
        for _ in 0..n {
            let codes: Vec<u32> = self
                .plan
                .genes
                .iter()
                .map(|slots| match slots.iter().find(|s| fitted.contains(s)) {
                    Some(&s) => self.coding.code(base[s] + self.rng.range(-p, p)),
                    None => self.rng.below(levels) as u32,
                })
                .collect();
            pop.push(Genome::from_codes(&codes, &self.coding));
        }
        if let Some(hex) = self.seed_genome() {
            // Checked in `new`.
            if let Ok(codes) = seed_codes(hex, self.plan.genes.len(), &self.coding) {
                pop[0] = Genome::from_codes(&codes, &self.coding);
            }
        }
        self.errors = vec![None; pop.len()];
        self.population = pop;
    }

    fn breed(&mut self, order: &[usize], errs: &[f64]) {
        let n = self.population_of(self.pos);
        let n_elite = self.elites_of(self.pos);
        let ga = &self.config.ga;
        let fitness: Vec<f64> = errs.iter().map(|&e| ga.fitness.fitness(e)).collect();
        let wheel = RouletteSelection::new(&fitness);
        let cx = TwoPointCrossover { probability: ga.crossover_probability };
        let mu = BitMutation { probability: ga.mutation_probability };
        let mut next = Vec::with_capacity(n);
        let mut next_err = Vec::with_capacity(n);
        let rescore = self.problem.walk.is_some_and(|w| w.fresh_trials);
        for &i in &order[..n_elite] {
            next.push(self.population[i].clone());
            next_err.push(if rescore { None } else { Some(errs[i]) });
        }
        while next.len() < n {
            let mut a = self.population[wheel.spin(&mut self.rng)].clone();
            let mut b = self.population[wheel.spin(&mut self.rng)].clone();
            cx.apply(&mut a, &mut b, &mut self.rng);
            mu.apply(&mut a, &mut self.rng);
            mu.apply(&mut b, &mut self.rng);
            next.push(a);
            next_err.push(None);
            if next.len() < n {
                next.push(b);
                next_err.push(None);
            }
        }
        self.population = next;
        self.errors = next_err;
    }

    /// Step (vi) with `walk.fresh_trials`: the generation's draw of start speeds, a pure
    /// function of (seed, step label, generation), never 0 (0 marks fixed replicas). In the
    /// final pick: the pick's trials, `trials` start speeds of a draw of (seed, label) that no
    /// generation's formula gives but by a 64-bit coincidence, whether or not the generations
    /// draw theirs.
    fn draw_trials(&mut self) {
        let (label, seed) = (&self.schedule[self.pos].label, self.stream_seed(self.schedule[self.pos].step));
        let draw = (seed ^ fnv1a(label)).wrapping_add((self.generation as u64 + 1).wrapping_mul(0x9e37_79b9_7f4a_7c15)) | 1;
        let pick_draw = (seed ^ fnv1a(&format!("{label} pick"))) | 1;
        let pick = self.picking.as_ref().and(self.pick_config());
        if let Some(w) = self.problem.walk.as_mut() {
            match pick {
                Some(p) => (w.replicas, w.fresh_trials, w.draw, w.drawn_slopes) = (p.trials, true, pick_draw, p.drawn_slopes),
                None => w.draw = if w.fresh_trials { draw } else { 0 },
            }
        }
    }

    /// The key of the problem the current generation is scored on, unique within a run: a
    /// step's, or with trials drawn per generation, the generation's; the final pick's.
    pub fn problem_key(&self) -> String {
        match self.problem.walk {
            _ if self.picking.is_some() => format!("s{}-pick", self.pos),
            Some(w) if w.fresh_trials => format!("s{}-g{}", self.pos, self.generation),
            _ => format!("s{}", self.pos),
        }
    }

    fn update_hall_of_fame(&mut self, order: &[usize], errs: &[f64]) {
        update_hall_of_fame(&mut self.hall_of_fame, self.config.ga.hall_of_fame, &self.population, order, errs);
    }

    pub fn checkpoint(&self) -> Checkpoint {
        Checkpoint {
            config: self.config.clone(),
            pos: self.pos,
            generation: self.generation,
            population: self.population.iter().map(Genome::to_hex).collect(),
            errors: self.errors.clone(),
            rng: self.rng.state(),
            logbook: self.logbook.clone(),
            hall_of_fame: self.hall_of_fame.iter().map(|(e, g)| (*e, g.to_hex())).collect(),
            results: self.results.clone(),
            evaluations: self.evaluations,
            step_evaluations: self.step_evaluations,
            step_elapsed_s: self.step_elapsed_s,
            finished: self.finished,
            pick: self.picking.clone(),
            seed_error: self.seed_error,
        }
    }

    pub fn restore(c: Checkpoint) -> Result<Self, FitError> {
        let bad = |m: String| FitError::Checkpoint(m);
        let mut fit = Self::new(c.config.clone())?;
        if c.pos >= fit.schedule.len() {
            return Err(bad(format!("step position {} beyond the {} scheduled steps", c.pos, fit.schedule.len())));
        }
        fit.results = c.results;
        if fit.results.len() != c.pos + usize::from(c.finished) {
            return Err(bad(format!("{} step results at step position {}", fit.results.len(), c.pos)));
        }
        // Rebuild the step's plan and problem from the restored parent results.
        let sched = fit.schedule[c.pos].clone();
        fit.pos = c.pos;
        fit.plan = plan_for(&fit.config, &sched);
        fit.problem = problem_for(&fit.config, &sched, &fit.parent_params(c.pos));
        let bits = fit.bits();
        let hex = |h: &str| Genome::from_hex(h, bits).map_err(|e| bad(format!("genome: {e}")));
        fit.population = c.population.iter().map(|h| hex(h)).collect::<Result<_, _>>()?;
        if fit.population.len() != c.errors.len() {
            return Err(bad("population and errors differ in length".into()));
        }
        fit.errors = c.errors;
        fit.generation = c.generation;
        if let Some(p) = &c.pick {
            if fit.pick_config().is_none() || c.finished {
                return Err(bad("a final pick in progress in a step that makes none".into()));
            }
            if p.ga_errors.len() != fit.population.len() || p.from.len() != fit.population.len() {
                return Err(bad(format!("the final pick has {} candidates' errors for {} genomes", p.ga_errors.len(), fit.population.len())));
            }
            fit.picking = Some(p.clone());
        }
        fit.draw_trials();
        fit.rng = Rng::from_state(c.rng);
        fit.logbook = c.logbook;
        fit.hall_of_fame = c.hall_of_fame.iter().map(|(e, h)| Ok((*e, hex(h)?))).collect::<Result<_, FitError>>()?;
        fit.evaluations = c.evaluations;
        fit.step_evaluations = c.step_evaluations;
        fit.step_elapsed_s = c.step_elapsed_s;
        fit.finished = c.finished;
        fit.seed_error = c.seed_error;
        Ok(fit)
    }
}

/// The gene layout of a scheduled step (step (vi)'s depends on the biped's mode).
fn plan_for(c: &FitConfig, s: &ScheduledStep) -> StepPlan {
    match (s.step, &c.walk) {
        (StepId::Walk, Some(w)) => StepPlan::for_walk(s.structure, &w.trial),
        _ => StepPlan::new(s.step, s.structure),
    }
}

fn problem_for(c: &FitConfig, s: &ScheduledStep, base: &[f64]) -> EvalProblem {
    let base_params = if base.is_empty() { vec![0.0; biomim_cpg::biped::SLOT_COUNT] } else { base.to_vec() };
    EvalProblem {
        step: s.step,
        walk: if s.step == StepId::Walk { c.walk.as_ref().map(|w| w.trial) } else { None },
        bits: c.ga.bits,
        range: c.ga.range,
        structure: s.structure,
        base_params,
        targets: c.targets.clone(),
        settings: c.settings,
    }
}

/// FNV-1a 64 of a label (a stable hash: the stream of a step never changes with the platform).
fn fnv1a(s: &str) -> u64 {
    s.bytes().fold(0xcbf2_9ce4_8422_2325u64, |h, b| (h ^ b as u64).wrapping_mul(0x0100_0000_01b3))
}

/// The hall of fame: the `k` best distinct genomes the step has seen, each with the error it
/// entered with, best first (ties by genome). Every genome of the generation is a candidate, best
/// first (`order`), as in DEAP's `HallOfFame.update`, until the rest cannot enter. Until session
/// 18 only the generation's first `k` ranks were: a generation's best ranks hold copies (its
/// elites, and children of two copies of one parent), so a seeded step (vi), whose later
/// generations' first ranks were copies of a few genomes, kept generation 0's best random
/// genomes (errors 0.17 and 0.29 against 0.013 for the rest; `experiments/slopes.toml`'s run,
/// session 17) and re-scored them in the final pick.
pub fn update_hall_of_fame(hall: &mut Vec<(f64, Genome)>, k: usize, population: &[Genome], order: &[usize], errs: &[f64]) {
    for &i in order {
        // Sorted best first: once the hall is full, a genome worse than its last cannot enter, nor
        // can any after it (a tie can: the genome decides).
        if hall.len() >= k && hall.last().is_some_and(|(worst, _)| errs[i] > *worst) {
            break;
        }
        let g = &population[i];
        if hall.iter().any(|(_, h)| h == g) {
            continue;
        }
        hall.push((errs[i], g.clone()));
        hall.sort_by(|a, b| a.0.total_cmp(&b.0).then_with(|| a.1 .0.cmp(&b.1 .0)));
        hall.truncate(k);
    }
}

/// Indices sorted by (error, index): a total, deterministic order.
pub fn ranking(errs: &[f64]) -> Vec<usize> {
    let mut order: Vec<usize> = (0..errs.len()).collect();
    order.sort_by(|&a, &b| errs[a].total_cmp(&errs[b]).then(a.cmp(&b)));
    order
}

pub fn stats(errs: &[f64]) -> Stats {
    let n = errs.len() as f64;
    let mean = errs.iter().sum::<f64>() / n;
    let var = errs.iter().map(|e| (e - mean).powi(2)).sum::<f64>() / n;
    Stats { min: errs.iter().cloned().fold(f64::INFINITY, f64::min), mean, max: errs.iter().cloned().fold(f64::NEG_INFINITY, f64::max), std: var.sqrt() }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn genome(x: u8) -> Genome {
        Genome(vec![x])
    }

    #[test]
    fn the_hall_of_fame_takes_the_best_distinct_genomes_past_a_generation_of_copies() {
        // A generation whose first ranks are copies of one genome (elites and their twins), then
        // three others; the hall (k = 3) holds an old entry of 0.5.
        let population: Vec<Genome> = [1, 1, 1, 1, 2, 3, 4].into_iter().map(genome).collect();
        let errs = [0.1, 0.1, 0.1, 0.1, 0.2, 0.3, 0.6];
        let order = ranking(&errs);
        let mut hall = vec![(0.5, genome(9))];
        update_hall_of_fame(&mut hall, 3, &population, &order, &errs);
        // Only the first 3 ranks (the old rule) would have left 0.5 in it beside one genome.
        assert_eq!(hall, vec![(0.1, genome(1)), (0.2, genome(2)), (0.3, genome(3))]);
        // A genome already in it keeps its entry (genome 1, better now); a tie with the last is
        // settled by the genome (4 stays out here, 0 goes in below).
        let errs = [0.05, 0.9, 0.9, 0.9, 0.9, 0.9, 0.3];
        update_hall_of_fame(&mut hall, 3, &population, &ranking(&errs), &errs);
        assert_eq!(hall, vec![(0.1, genome(1)), (0.2, genome(2)), (0.3, genome(3))]);
        let population: Vec<Genome> = [0, 7].into_iter().map(genome).collect();
        update_hall_of_fame(&mut hall, 3, &population, &[0, 1], &[0.3, 0.3]);
        assert_eq!(hall, vec![(0.1, genome(1)), (0.2, genome(2)), (0.3, genome(0))]);
        // Not full: everything distinct enters.
        let mut hall = Vec::new();
        update_hall_of_fame(&mut hall, 10, &population, &ranking(&[0.4, 0.7]), &[0.4, 0.7]);
        assert_eq!(hall, vec![(0.4, genome(0)), (0.7, genome(7))]);
    }
}
