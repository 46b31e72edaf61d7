//! The evaluation of a CPG network against the human gait targets (paper section I.C,
//! "Evaluation: the difference between the target joint angles and the output of CPG network").
//!
//! Exactly what is computed, for a network of the scored joints J:
//! 1. The network starts from its fixed initial state (`BipedCpg::reset`) and is integrated with
//!    RK4 at `dt_s` for `transient_s` (discarded) plus `cycles` stride periods.
//! 2. Each joint's output θ_j (degrees) is sampled at the target's phases, every period/50,
//!    linearly interpolated between integration steps: M = 50·cycles samples.
//! 3. For each circular shift s of the target cycle (50 shifts: the CPG's phase is its own, so
//!    the comparison is phase aligned, one shift for all joints)
//!    `rms_j(s) = √(mean_m (θ_j(m) − target_j(m + s))²)` and
//!    `E(s) = √(mean_j (rms_j(s) / SD_j)²)`, where SD_j is the mean between-subject SD of joint j.
//! 4. The error is E = min_s E(s): dimensionless, E ≤ 1 when the joints are on average within one
//!    SD. A network whose state diverges (|u| or |v| > 1e6, NaN) or whose output on any scored
//!    joint is flat (peak-to-peak below 0.01°) gets [`WORST_ERROR`].
//!
//! Because the frequency is not imposed, a CPG whose period differs from the stride period drifts
//! against the target over the scored cycles and scores worse.

use crate::staged::StepPlan;
use biomim_cpg::biped::{BipedCpg, BipedError};
use biomim_protocol::ga::{EvalProblem, JointFit, StepId};

/// Score of a network that diverges or does not oscillate. Finite, so that it travels as JSON.
pub const WORST_ERROR: f64 = 1.0e3;

/// Output peak-to-peak below which a joint counts as not oscillating, in degrees.
pub const FLAT_DEG: f64 = 0.01;

/// State bound beyond which a network counts as diverged.
pub const DIVERGED: f64 = 1.0e6;

/// Samples per target cycle.
pub const SAMPLES: usize = 50;

/// Reusable scorer for one problem; allocation-free per genome after the first.
pub struct Evaluator {
    pub plan: StepPlan,
    problem: EvalProblem,
    /// Targets of the scored joints: `[j][n]`, and mean SD per joint.
    target: Vec<Vec<f64>>,
    mean_sd: Vec<f64>,
    params: Vec<f64>,
    samples: Vec<Vec<f64>>,
    /// Scoring scratch: the target twice over (so every shift is a contiguous slice), Σ t² over
    /// one cycle, 1/SD², and the folded samples.
    target2: Vec<Vec<f64>>,
    t2: Vec<f64>,
    weight: Vec<f64>,
    folded: Vec<Vec<f64>>,
    /// Simulated seconds walked by the walk trials scored so far ([`Evaluator::simulated_s`]).
    simulated_s: f64,
}

#[derive(Debug, thiserror::Error, PartialEq)]
pub enum EvalError {
    #[error("invalid problem: {0}")]
    Problem(String),
    #[error("the targets have no joint `{0}`")]
    MissingTarget(String),
    #[error("genome has {found} genes, step ({step}) needs {expected}")]
    Genes { found: usize, expected: usize, step: &'static str },
    #[error(transparent)]
    Network(#[from] BipedError),
}

impl Evaluator {
    pub fn new(problem: &EvalProblem) -> Result<Self, EvalError> {
        problem.check().map_err(EvalError::Problem)?;
        if problem.base_params.len() != biomim_cpg::biped::SLOT_COUNT {
            return Err(EvalError::Network(BipedError::Length(problem.base_params.len())));
        }
        let plan = match (problem.step, &problem.walk) {
            (StepId::Walk, Some(w)) => StepPlan::for_walk(problem.structure, w),
            _ => StepPlan::new(problem.step, problem.structure),
        };
        let mut target = Vec::new();
        let mut mean_sd = Vec::new();
        for &k in &plan.joints {
            let name = biomim_cpg::biped::JOINTS[k];
            let t = problem.targets.joints.iter().find(|t| t.joint == name).ok_or_else(|| EvalError::MissingTarget(name.into()))?;
            // Resample the target to SAMPLES points per cycle (linear, periodic) so that any
            // sampling of the data can be used.
            let n = t.mean_deg.len();
            let at = |v: &[f64], x: f64| {
                let p = x * n as f64;
                let i = p.floor() as usize % n;
                let f = p - p.floor();
                v[i] * (1.0 - f) + v[(i + 1) % n] * f
            };
            target.push((0..SAMPLES).map(|m| at(&t.mean_deg, m as f64 / SAMPLES as f64)).collect());
            mean_sd.push(t.sd_deg.iter().sum::<f64>() / n as f64);
        }
        let m = SAMPLES * problem.settings.cycles as usize;
        let samples = vec![vec![0.0; m]; plan.joints.len()];
        let target2 = target.iter().map(|t: &Vec<f64>| t.iter().chain(t.iter()).copied().collect()).collect();
        let t2 = target.iter().map(|t| t.iter().map(|x| x * x).sum()).collect();
        let weight = mean_sd.iter().map(|sd| 1.0 / (sd * sd)).collect();
        let folded = vec![vec![0.0; SAMPLES]; plan.joints.len()];
        Ok(Self { plan, problem: problem.clone(), target, mean_sd, params: Vec::new(), samples, target2, t2, weight, folded, simulated_s: 0.0 })
    }

    pub fn genes(&self) -> usize {
        self.plan.genes.len()
    }

    pub fn problem(&self) -> &EvalProblem {
        &self.problem
    }

    /// The full parameter vector for decoded gene values.
    pub fn params_for(&self, values: &[f64]) -> Vec<f64> {
        let mut out = Vec::new();
        self.plan.apply(&self.problem.base_params, values, &mut out);
        out
    }

    /// Simulated seconds the walk trials scored so far have walked (0 for a fitting step, which
    /// simulates no physics).
    pub fn simulated_s(&self) -> f64 {
        self.simulated_s
    }

    /// Error E of the network with these decoded gene values.
    pub fn error(&mut self, values: &[f64]) -> Result<f64, EvalError> {
        Ok(self.score(values)?.0)
    }

    /// The best network's fit per joint, for reports.
    pub fn fit(&mut self, values: &[f64]) -> Result<(f64, Vec<JointFit>), EvalError> {
        let (e, shift) = self.score(values)?;
        if self.problem.walk.is_some() {
            return Ok((e, Vec::new())); // a walk is scored by distance, not by joint fits
        }
        let names = biomim_cpg::biped::JOINTS;
        let fits = self
            .plan
            .joints
            .iter()
            .enumerate()
            .map(|(a, &k)| {
                let t = &self.problem.targets.joints.iter().find(|t| t.joint == names[k]);
                let target_deg = self.target[a].clone();
                let sd = t.map(|t| resample_sd(&t.sd_deg)).unwrap_or_default();
                // Output over the first scored cycle, aligned to the target's phase.
                let mut output = vec![0.0; SAMPLES];
                let mut sq = 0.0;
                for (m, &y) in self.samples[a].iter().enumerate() {
                    let n = (m + shift) % SAMPLES;
                    if m < SAMPLES {
                        output[n] = y;
                    }
                    sq += (y - self.target[a][n]).powi(2);
                }
                let rms = if e >= WORST_ERROR { f64::NAN } else { (sq / self.samples[a].len() as f64).sqrt() };
                JointFit {
                    joint: names[k].to_string(),
                    target_deg,
                    sd_deg: sd,
                    output_deg: output,
                    rms_deg: if rms.is_finite() { rms } else { WORST_ERROR },
                    mean_sd_deg: self.mean_sd[a],
                }
            })
            .collect();
        Ok((e, fits))
    }

    /// Simulates and scores; returns (E, best shift).
    fn score(&mut self, values: &[f64]) -> Result<(f64, usize), EvalError> {
        if values.len() != self.plan.genes.len() {
            return Err(EvalError::Genes { found: values.len(), expected: self.plan.genes.len(), step: self.plan.step.roman() });
        }
        if let Some(w) = &self.problem.walk {
            let (e, simulated_s) = crate::walking::score(&self.problem, w, values).map_err(|e| EvalError::Problem(e.to_string()))?;
            self.simulated_s += simulated_s;
            return Ok((e, 0));
        }
        let mut params = std::mem::take(&mut self.params);
        self.plan.apply(&self.problem.base_params, values, &mut params);
        let built = BipedCpg::new(&params, &self.plan.joints, &self.problem.structure, &self.problem.settings);
        self.params = params;
        let mut cpg = built?;
        let s = self.problem.settings;
        let period = self.problem.targets.period_s;
        let dt = s.dt_s;
        let m_total = SAMPLES * s.cycles as usize;
        let sample_dt = period / SAMPLES as f64;
        let nj = self.plan.joints.len();
        let to_deg = 180.0 / std::f64::consts::PI;

        // Integrate through the transient.
        let mut t = 0.0;
        let transient_steps = (s.transient_s / dt).round() as usize;
        for _ in 0..transient_steps {
            cpg.net.step(dt);
        }
        if cpg.net.diverged(DIVERGED) {
            return Ok((WORST_ERROR, 0));
        }
        // Sample: keep the previous step's outputs to interpolate.
        let mut prev = [0.0f64; 9];
        let mut cur = [0.0f64; 9];
        cpg.angles(&mut cur[..nj]);
        let mut m = 0;
        while m < m_total {
            let ts = m as f64 * sample_dt;
            while t + dt < ts - 1e-12 {
                prev[..nj].copy_from_slice(&cur[..nj]);
                cpg.net.step(dt);
                t += dt;
                cpg.angles(&mut cur[..nj]);
            }
            // Now t <= ts <= t + dt: one more step gives the right end of the interval.
            if ts > t + 1e-12 {
                prev[..nj].copy_from_slice(&cur[..nj]);
                cpg.net.step(dt);
                t += dt;
                cpg.angles(&mut cur[..nj]);
                let f = 1.0 - (t - ts) / dt;
                for a in 0..nj {
                    self.samples[a][m] = (prev[a] + f * (cur[a] - prev[a])) * to_deg;
                }
            } else {
                for a in 0..nj {
                    self.samples[a][m] = cur[a] * to_deg;
                }
            }
            m += 1;
        }
        if cpg.net.diverged(DIVERGED) {
            return Ok((WORST_ERROR, 0));
        }
        for a in 0..nj {
            let (lo, hi) = self.samples[a].iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), &y| (l.min(y), h.max(y)));
            if !(hi - lo >= FLAT_DEG) {
                return Ok((WORST_ERROR, 0));
            }
        }
        // Phase alignment: the shift minimising E(s). With Σ(y − t)² = Σy² − 2Σyt + Σt² and the
        // target periodic, the scored cycles fold into one (F[n] = Σ_c y[c·50 + n]), so each shift
        // costs one 50-term dot product per joint against the doubled target.
        let cycles = s.cycles as f64;
        let mut y2 = [0.0f64; 9];
        for a in 0..nj {
            let f = &mut self.folded[a];
            f.iter_mut().for_each(|x| *x = 0.0);
            for (m, &y) in self.samples[a].iter().enumerate() {
                f[m % SAMPLES] += y;
                y2[a] += y * y;
            }
        }
        let mut best = (f64::INFINITY, 0usize);
        for shift in 0..SAMPLES {
            let mut total = 0.0;
            for a in 0..nj {
                let t = &self.target2[a][shift..shift + SAMPLES];
                let c: f64 = self.folded[a].iter().zip(t).map(|(f, t)| f * t).sum();
                let sq = (y2[a] - 2.0 * c + cycles * self.t2[a]).max(0.0);
                total += sq * self.weight[a];
            }
            let e = (total / (m_total * nj) as f64).sqrt();
            if e < best.0 {
                best = (e, shift);
            }
        }
        if !best.0.is_finite() {
            return Ok((WORST_ERROR, 0));
        }
        Ok((best.0.min(WORST_ERROR), best.1))
    }
}

/// Scores a batch of hex-packed genomes: what a worker does with an `EvalBatch`. Asks `go`
/// before each genome and returns `Ok(None)` when it says no: a worker shutting down stops
/// within one genome, not one batch (a batch of step-(vi) walkers that stay up takes tens of
/// seconds), and its coordinator re-queues what was not answered, so nothing is lost.
pub fn evaluate_batch_while(problem: &EvalProblem, genomes: &[String], go: impl Fn() -> bool) -> Result<Option<Scored>, String> {
    let mut ev = Evaluator::new(problem).map_err(|e| e.to_string())?;
    let coding = crate::genome::Coding { bits: problem.bits, range: problem.range };
    let bits = ev.plan.bits(problem.bits);
    let mut out = Vec::with_capacity(genomes.len());
    for (i, h) in genomes.iter().enumerate() {
        if !go() {
            return Ok(None);
        }
        let g = crate::genome::Genome::from_hex(h, bits).map_err(|e| format!("genome {i} for step ({}): {e}", problem.step.roman()))?;
        let e = ev.error(&g.values(&coding)).map_err(|e| e.to_string())?;
        // The coordinator rejects a result with such an error; named here, it says which genome
        // of which step (a fault in the step's score, not in the bus).
        if !(e.is_finite() && e >= 0.0) {
            return Err(format!("genome {i} for step ({}) scored an error of {e}: an error must be finite and at least 0 (a fault in the step's score)", problem.step.roman()));
        }
        out.push(e);
    }
    Ok(Some(Scored { errors: out, simulated_s: problem.walk.is_some().then(|| ev.simulated_s()) }))
}

/// A batch's errors, in its genomes' order, and for a walk step the simulated seconds its
/// trials walked in all (`EvalResult::simulated_s`).
#[derive(Debug, Clone, PartialEq)]
pub struct Scored {
    pub errors: Vec<f64>,
    pub simulated_s: Option<f64>,
}

fn resample_sd(sd: &[f64]) -> Vec<f64> {
    let n = sd.len();
    (0..SAMPLES)
        .map(|m| {
            let p = m as f64 / SAMPLES as f64 * n as f64;
            let i = p.floor() as usize % n;
            let f = p - p.floor();
            sd[i] * (1.0 - f) + sd[(i + 1) % n] * f
        })
        .collect()
}
