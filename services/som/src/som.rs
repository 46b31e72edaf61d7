//! Kohonen's Self-Organizing Map (paper section II.A, equations (2)–(3)).
//!
//! - Winner (eq. 2): ‖x − m_c‖ = min_i ‖x − m_i‖, Euclidean norm.
//! - Online update (eq. 3): m_i(t+1) = m_i(t) + α(t)·h_ci(t)·[x(t) − m_i(t)], where the paper's
//!   form is the **bubble** neighbourhood (h = 1 for i ∈ N_c(t), 0 outside, so nodes outside are
//!   unchanged); the **Gaussian** h = exp(−d²/2σ²) is Kohonen's smooth variant (Kohonen,
//!   "Essentials of the self-organizing map", Neural Networks 37, 2013).
//! - Batch map (Kohonen 2013, eq. 7): every epoch, each node becomes the h-weighted mean of the
//!   samples, m_i = Σ_j h_{c(j),i} x_j / Σ_j h_{c(j),i}; with a learning rate η < 1 it moves only
//!   part of the way, m_i ← (1 − η)m_i + η·(that mean), as MiniSom 2.3.6's `train_batch_offline`
//!   does. With η = 1 this is exactly somoclu 1.7.6's dense CPU kernel.
//!
//! Lattice distances d are between node positions: rectangular (x, y); hexagonal (x + ½·(y mod 2),
//! y·√3/2), odd rows shifted right. The bubble is the disc d ≤ σ (somoclu's convention; MiniSom's
//! bubble is a square). Nodes are stored x-major, node k = x·rows + y, as MiniSom's
//! `weights[x, y]`.
//!
//! Optional per-sample **evaluation values** E (Yamakawa's SOR, see [`crate::sor`]) scale every
//! update: E > 0 attracts nodes towards a sample, E < 0 repels them.

use biomim_sim_sonar::Rng;
use serde::{Deserialize, Serialize};

/// Errors of the SOM core.
#[derive(Debug, thiserror::Error)]
pub enum SomError {
    #[error("invalid SOM configuration: {0}")]
    Config(String),
    #[error("invalid data: {0}")]
    Data(String),
    #[error("cannot access {path}: {source}")]
    Io { path: std::path::PathBuf, source: std::io::Error },
    #[error("map file {path}: {detail}")]
    Format { path: std::path::PathBuf, detail: String },
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Lattice {
    Rectangular,
    Hexagonal,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Neighbourhood {
    /// h = exp(−d² / 2σ²).
    Gaussian,
    /// h = 1 if d ≤ σ else 0: the paper's N_c(t) of equation (3).
    Bubble,
}

impl Neighbourhood {
    #[inline]
    pub fn h(self, d2: f64, sigma: f64) -> f64 {
        match self {
            Neighbourhood::Gaussian => (-d2 / (2.0 * sigma * sigma)).exp(),
            Neighbourhood::Bubble => {
                if d2 <= sigma * sigma + 1e-9 {
                    1.0
                } else {
                    0.0
                }
            }
        }
    }
}

/// How a parameter goes from `start` (t = 0) to `end` (t = T − 1).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Decay {
    /// start + (end − start)·f, f = t/(T − 1) (somoclu's "linear" cooling).
    Linear,
    /// start·(end/start)^f.
    Exponential,
    /// start / (1 + f·(start/end − 1)): the inverse-time decay, reaching `end` at the end.
    Inverse,
}

/// A learning-rate or radius schedule.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Schedule {
    pub decay: Decay,
    pub start: f64,
    pub end: f64,
}

impl Schedule {
    pub fn constant(v: f64) -> Schedule {
        Schedule { decay: Decay::Linear, start: v, end: v }
    }
    pub fn linear(start: f64, end: f64) -> Schedule {
        Schedule { decay: Decay::Linear, start, end }
    }
    pub fn exponential(start: f64, end: f64) -> Schedule {
        Schedule { decay: Decay::Exponential, start, end }
    }

    /// The value at step `t` of `total`.
    pub fn at(&self, t: usize, total: usize) -> f64 {
        let f = if total <= 1 { 0.0 } else { (t.min(total - 1)) as f64 / (total - 1) as f64 };
        match self.decay {
            Decay::Linear => self.start + (self.end - self.start) * f,
            Decay::Exponential => self.start * (self.end / self.start).powf(f),
            Decay::Inverse => self.start / (1.0 + f * (self.start / self.end - 1.0)),
        }
    }

    fn check(&self, what: &str) -> Result<(), SomError> {
        if !(self.start.is_finite() && self.end.is_finite() && self.start > 0.0 && self.end > 0.0) {
            return Err(SomError::Config(format!("{what} schedule {} → {} must be finite and > 0", self.start, self.end)));
        }
        Ok(())
    }
}

/// How the weights start.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Init {
    /// Uniform in the data's bounding box.
    Random,
    /// Randomly drawn samples.
    Sample,
    /// The plane of the first two principal components: m(x, y) = mean + a·√λ1·e1 + b·√λ2·e2,
    /// a, b = linspace(−1, 1) along x and y (MiniSom's `pca_weights_init` uses unit e1, e2
    /// without the √λ; with √λ the plane spans ±1 standard deviation of the data).
    Pca,
}

/// A data set of `n` samples of `dim` values, row-major.
#[derive(Debug, Clone, PartialEq)]
pub struct Data {
    pub dim: usize,
    pub values: Vec<f64>,
}

impl Data {
    pub fn new(dim: usize, values: Vec<f64>) -> Result<Data, SomError> {
        if dim == 0 {
            return Err(SomError::Data("dimension 0".into()));
        }
        if values.len() % dim != 0 {
            return Err(SomError::Data(format!("{} values are not a multiple of dimension {dim}", values.len())));
        }
        if let Some(i) = values.iter().position(|v| !v.is_finite()) {
            return Err(SomError::Data(format!("value {i} (sample {}, column {}) is not finite", i / dim, i % dim)));
        }
        Ok(Data { dim, values })
    }
    pub fn from_rows(rows: &[Vec<f64>]) -> Result<Data, SomError> {
        let dim = rows.first().map(|r| r.len()).unwrap_or(0);
        if let Some((i, r)) = rows.iter().enumerate().find(|(_, r)| r.len() != dim) {
            return Err(SomError::Data(format!("row {i} has {} values, row 0 has {dim}", r.len())));
        }
        Data::new(dim, rows.concat())
    }
    pub fn len(&self) -> usize {
        self.values.len() / self.dim
    }
    pub fn is_empty(&self) -> bool {
        self.values.is_empty()
    }
    pub fn row(&self, i: usize) -> &[f64] {
        &self.values[i * self.dim..(i + 1) * self.dim]
    }
}

/// Online (sequential) training, equations (2)–(3).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct OnlineConfig {
    /// Number of updates (one sample each); samples are visited in a fresh random order every
    /// pass through the data.
    pub steps: usize,
    /// α(t) of equation (3).
    pub alpha: Schedule,
    /// σ(t): the radius of N_c(t) (bubble) or the Gaussian's width, in lattice units.
    pub radius: Schedule,
    pub seed: u64,
}

/// Batch training.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BatchConfig {
    pub epochs: usize,
    pub radius: Schedule,
    /// η(epoch); constant 1 is the pure batch map.
    pub learning_rate: Schedule,
}

/// A trained or training map.
#[derive(Debug, Clone, PartialEq)]
pub struct Som {
    cols: usize,
    rows: usize,
    dim: usize,
    lattice: Lattice,
    neighbourhood: Neighbourhood,
    /// Node-major weights, node k = x·rows + y.
    weights: Vec<f64>,
    /// Lattice positions of the nodes.
    pos: Vec<(f64, f64)>,
}

/// Gaussian contributions below this are skipped in online training (5.3σ).
const ONLINE_CUTOFF: f64 = 1e-6;

impl Som {
    /// A map with all weights zero; call an `init_*` method next.
    pub fn new(cols: usize, rows: usize, dim: usize, lattice: Lattice, neighbourhood: Neighbourhood) -> Result<Som, SomError> {
        if cols == 0 || rows == 0 || cols * rows > 1_000_000 {
            return Err(SomError::Config(format!("lattice {cols}×{rows} must have 1..=1e6 nodes")));
        }
        if dim == 0 || dim > 10_000 {
            return Err(SomError::Config(format!("dimension {dim} must be 1..=10000")));
        }
        let mut pos = Vec::with_capacity(cols * rows);
        for x in 0..cols {
            for y in 0..rows {
                pos.push(node_position(lattice, x, y));
            }
        }
        Ok(Som { cols, rows, dim, lattice, neighbourhood, weights: vec![0.0; cols * rows * dim], pos })
    }

    /// A map with given weights (node-major, node k = x·rows + y).
    pub fn from_weights(cols: usize, rows: usize, dim: usize, lattice: Lattice, neighbourhood: Neighbourhood, weights: Vec<f64>) -> Result<Som, SomError> {
        let mut som = Som::new(cols, rows, dim, lattice, neighbourhood)?;
        if weights.len() != cols * rows * dim {
            return Err(SomError::Config(format!("{} weights for {cols}×{rows} nodes of dimension {dim} (need {})", weights.len(), cols * rows * dim)));
        }
        if let Some(i) = weights.iter().position(|w| !w.is_finite()) {
            return Err(SomError::Config(format!("weight {i} is not finite")));
        }
        som.weights = weights;
        Ok(som)
    }

    pub fn cols(&self) -> usize {
        self.cols
    }
    pub fn rows(&self) -> usize {
        self.rows
    }
    pub fn dim(&self) -> usize {
        self.dim
    }
    pub fn nodes(&self) -> usize {
        self.cols * self.rows
    }
    pub fn lattice(&self) -> Lattice {
        self.lattice
    }
    pub fn neighbourhood(&self) -> Neighbourhood {
        self.neighbourhood
    }
    pub fn set_neighbourhood(&mut self, n: Neighbourhood) {
        self.neighbourhood = n;
    }
    pub fn weights(&self) -> &[f64] {
        &self.weights
    }
    pub fn weight(&self, node: usize) -> &[f64] {
        &self.weights[node * self.dim..(node + 1) * self.dim]
    }
    /// Lattice (x, y) index of a node.
    pub fn coords(&self, node: usize) -> (usize, usize) {
        (node / self.rows, node % self.rows)
    }
    /// Lattice position of a node (hexagonal rows shifted and compressed).
    pub fn position(&self, node: usize) -> (f64, f64) {
        self.pos[node]
    }
    fn lattice_d2(&self, a: usize, b: usize) -> f64 {
        let (pa, pb) = (self.pos[a], self.pos[b]);
        (pa.0 - pb.0).powi(2) + (pa.1 - pb.1).powi(2)
    }

    fn check_data(&self, data: &Data) -> Result<(), SomError> {
        if data.dim != self.dim {
            return Err(SomError::Data(format!("samples have {} values, the map has {}", data.dim, self.dim)));
        }
        if data.is_empty() {
            return Err(SomError::Data("no samples".into()));
        }
        Ok(())
    }

    // ---------- initialisation ----------

    pub fn init(&mut self, init: Init, data: &Data, seed: u64) -> Result<(), SomError> {
        self.check_data(data)?;
        let mut rng = Rng::stream(seed, 0x1417);
        match init {
            Init::Random => {
                let (lo, hi) = bounds(data);
                for k in 0..self.nodes() {
                    for d in 0..self.dim {
                        self.weights[k * self.dim + d] = rng.range(lo[d], hi[d].max(lo[d]));
                    }
                }
            }
            Init::Sample => {
                for k in 0..self.nodes() {
                    let s = rng.below(data.len());
                    self.weights[k * self.dim..(k + 1) * self.dim].copy_from_slice(data.row(s));
                }
            }
            Init::Pca => {
                let (mean, pcs) = principal_components(data, 2, &mut rng);
                let lin = |i: usize, n: usize| if n <= 1 { 0.0 } else { -1.0 + 2.0 * i as f64 / (n - 1) as f64 };
                for x in 0..self.cols {
                    for y in 0..self.rows {
                        let (a, b) = (lin(x, self.cols), lin(y, self.rows));
                        let k = x * self.rows + y;
                        for d in 0..self.dim {
                            let mut v = mean[d];
                            if let Some((l, e)) = pcs.first() {
                                v += a * l.max(0.0).sqrt() * e[d];
                            }
                            if let Some((l, e)) = pcs.get(1) {
                                v += b * l.max(0.0).sqrt() * e[d];
                            }
                            self.weights[k * self.dim + d] = v;
                        }
                    }
                }
            }
        }
        Ok(())
    }

    // ---------- winners ----------

    /// Winner (eq. 2) over the dimensions where `mask` is true (all if `None`), exact in f64.
    /// Ties go to the lowest node index (as MiniSom's argmin and somoclu's scan).
    pub fn winner_masked(&self, x: &[f64], mask: Option<&[bool]>) -> (usize, f64) {
        let dim = self.dim;
        let mut best = (0usize, f64::INFINITY);
        for k in 0..self.nodes() {
            let w = &self.weights[k * dim..(k + 1) * dim];
            let mut s = 0.0;
            match mask {
                None => {
                    for d in 0..dim {
                        let t = x[d] - w[d];
                        s += t * t;
                    }
                }
                Some(m) => {
                    for d in 0..dim {
                        if m[d] {
                            let t = x[d] - w[d];
                            s += t * t;
                        }
                    }
                }
            }
            if s < best.1 {
                best = (k, s);
            }
        }
        (best.0, best.1.sqrt())
    }

    pub fn winner(&self, x: &[f64]) -> usize {
        self.winner_masked(x, None).0
    }

    /// The best and second-best nodes.
    pub fn two_winners(&self, x: &[f64]) -> (usize, usize) {
        let dim = self.dim;
        let (mut b1, mut d1, mut b2, mut d2) = (0usize, f64::INFINITY, 0usize, f64::INFINITY);
        for k in 0..self.nodes() {
            let w = &self.weights[k * dim..(k + 1) * dim];
            let s: f64 = x.iter().zip(w).map(|(a, b)| (a - b) * (a - b)).sum();
            if s < d1 {
                b2 = b1;
                d2 = d1;
                b1 = k;
                d1 = s;
            } else if s < d2 {
                b2 = k;
                d2 = s;
            }
        }
        (b1, b2)
    }

    // ---------- training ----------

    /// Online training, equations (2)–(3), with optional evaluation values (one per sample).
    pub fn train_online(&mut self, data: &Data, cfg: &OnlineConfig, evaluation: Option<&[f64]>) -> Result<(), SomError> {
        self.check_data(data)?;
        cfg.alpha.check("alpha")?;
        cfg.radius.check("radius")?;
        check_evaluation(evaluation, data.len())?;
        let (lo, hi) = bounds(data);
        let clamp = evaluation.is_some_and(|e| e.iter().any(|&v| v < 0.0));
        let mut rng = Rng::stream(cfg.seed, 0x0111_11E);
        let n = data.len();
        let mut order: Vec<usize> = (0..n).collect();
        let dim = self.dim;
        for t in 0..cfg.steps {
            if t % n == 0 {
                rng.shuffle(&mut order);
            }
            let s = order[t % n];
            let x = data.row(s);
            let e = evaluation.map_or(1.0, |ev| ev[s]);
            let c = self.winner(x);
            let alpha = cfg.alpha.at(t, cfg.steps);
            let sigma = cfg.radius.at(t, cfg.steps);
            for k in 0..self.nodes() {
                let h = self.neighbourhood.h(self.lattice_d2(c, k), sigma);
                if h < ONLINE_CUTOFF {
                    continue;
                }
                let g = alpha * h * e;
                let w = &mut self.weights[k * dim..(k + 1) * dim];
                for d in 0..dim {
                    w[d] += g * (x[d] - w[d]);
                    if clamp {
                        w[d] = w[d].clamp(lo[d], hi[d]);
                    }
                }
            }
        }
        Ok(())
    }

    /// Batch training. With evaluation values, each epoch moves node i to
    /// m_i + Σ_j h E_j (x_j − m_i) / Σ_j h |E_j| (times η), which is the batch map when every
    /// E = 1; repelled nodes are kept inside the data's bounding box.
    pub fn train_batch(&mut self, data: &Data, cfg: &BatchConfig, evaluation: Option<&[f64]>) -> Result<(), SomError> {
        self.check_data(data)?;
        cfg.radius.check("radius")?;
        cfg.learning_rate.check("learning rate")?;
        check_evaluation(evaluation, data.len())?;
        let signed = evaluation.is_some_and(|e| e.iter().any(|&v| v < 0.0));
        let (lo, hi) = bounds(data);
        let dim = self.dim;
        let nodes = self.nodes();
        let xf: Vec<f32> = data.values.iter().map(|&v| v as f32).collect();
        // Per-node accumulators: Σ E x (dim), Σ E, Σ |E|.
        let ch = dim + 2;
        let mut acc = vec![0.0f64; nodes * ch];
        let mut smoothed = vec![0.0f64; nodes * ch];
        for epoch in 0..cfg.epochs {
            let sigma = cfg.radius.at(epoch, cfg.epochs);
            let eta = cfg.learning_rate.at(epoch, cfg.epochs);
            let search = BmuSearch::new(&self.weights, nodes, dim, None);
            acc.iter_mut().for_each(|a| *a = 0.0);
            for s in 0..data.len() {
                let k = search.bmu(&xf[s * dim..(s + 1) * dim]);
                let e = evaluation.map_or(1.0, |ev| ev[s]);
                let a = &mut acc[k * ch..(k + 1) * ch];
                let x = data.row(s);
                for d in 0..dim {
                    a[d] += e * x[d];
                }
                a[dim] += e;
                a[dim + 1] += e.abs();
            }
            self.smooth(&acc, &mut smoothed, ch, sigma);
            for k in 0..nodes {
                let a = &smoothed[k * ch..(k + 1) * ch];
                let (den, abs) = (a[dim], a[dim + 1]);
                if abs <= 0.0 {
                    continue; // no sample within reach: the node keeps its weights
                }
                let w = &mut self.weights[k * dim..(k + 1) * dim];
                for d in 0..dim {
                    let target = if signed { w[d] + (a[d] - den * w[d]) / abs } else { a[d] / den };
                    let mut v = (1.0 - eta) * w[d] + eta * target;
                    if signed {
                        v = v.clamp(lo[d], hi[d]);
                    }
                    w[d] = v;
                }
            }
        }
        Ok(())
    }

    /// out_i = Σ_k h(d_ik, σ) acc_k, for every channel.
    fn smooth(&self, acc: &[f64], out: &mut [f64], ch: usize, sigma: f64) {
        match self.neighbourhood {
            Neighbourhood::Gaussian => self.smooth_gaussian(acc, out, ch, sigma),
            Neighbourhood::Bubble => self.smooth_direct(acc, out, ch, sigma),
        }
    }

    /// Direct sum over the nodes that hold any sample.
    pub(crate) fn smooth_direct(&self, acc: &[f64], out: &mut [f64], ch: usize, sigma: f64) {
        out.iter_mut().for_each(|o| *o = 0.0);
        let hit: Vec<usize> = (0..self.nodes()).filter(|&k| acc[k * ch + ch - 1] != 0.0).collect();
        for i in 0..self.nodes() {
            let o = &mut out[i * ch..(i + 1) * ch];
            for &k in &hit {
                let h = self.neighbourhood.h(self.lattice_d2(i, k), sigma);
                if h == 0.0 {
                    continue;
                }
                let a = &acc[k * ch..(k + 1) * ch];
                for c in 0..ch {
                    o[c] += h * a[c];
                }
            }
        }
    }

    /// The Gaussian factorises, exp(−(Δx² + Δy²)/2σ²) = g(Δx)·g(Δy), so the sum over nodes is
    /// two 1-D passes (along x for every source row, then along y). On the hexagonal lattice the
    /// x offset of a pair depends only on the two rows' parities, so the x pass is done for each
    /// target-row parity.
    fn smooth_gaussian(&self, acc: &[f64], out: &mut [f64], ch: usize, sigma: f64) {
        let (nx, ny) = (self.cols, self.rows);
        let hex = self.lattice == Lattice::Hexagonal;
        let classes = if hex { 2 } else { 1 };
        let ys = if hex { 3f64.sqrt() / 2.0 } else { 1.0 };
        let g = |d: f64| (-d * d / (2.0 * sigma * sigma)).exp();
        // gx[c][pk][Δ + nx − 1] for Δ = x_target − x_source.
        let mut gx = vec![vec![vec![0.0; 2 * nx - 1]; 2]; classes];
        for (c, gc) in gx.iter_mut().enumerate() {
            for (pk, gp) in gc.iter_mut().enumerate() {
                for (i, v) in gp.iter_mut().enumerate() {
                    let delta = i as f64 - (nx as f64 - 1.0);
                    let shift = if hex { 0.5 * c as f64 - 0.5 * pk as f64 } else { 0.0 };
                    *v = g(delta + shift);
                }
            }
        }
        let gy: Vec<f64> = (0..ny).map(|dy| g(dy as f64 * ys)).collect();
        // Pass 1: r[c][(xt·ny + ys)·ch + k] = Σ_xs gx(xt − xs) acc[(xs·ny + ys)·ch + k].
        let mut r = vec![vec![0.0f64; nx * ny * ch]; classes];
        for (c, rc) in r.iter_mut().enumerate() {
            for ysrc in 0..ny {
                let pk = if hex { ysrc % 2 } else { 0 };
                let table = &gx[c][pk];
                for xt in 0..nx {
                    let o = &mut rc[(xt * ny + ysrc) * ch..(xt * ny + ysrc + 1) * ch];
                    for xs in 0..nx {
                        let a = &acc[(xs * ny + ysrc) * ch..(xs * ny + ysrc + 1) * ch];
                        if a[ch - 1] == 0.0 {
                            continue;
                        }
                        let h = table[xt + nx - 1 - xs];
                        for k in 0..ch {
                            o[k] += h * a[k];
                        }
                    }
                }
            }
        }
        // Pass 2: out[(xt·ny + yt)·ch + k] = Σ_ys gy(|yt − ys|) r[class(yt)][(xt·ny + ys)·ch + k].
        out.iter_mut().for_each(|o| *o = 0.0);
        for xt in 0..nx {
            for yt in 0..ny {
                let c = if hex { yt % 2 } else { 0 };
                let o = &mut out[(xt * ny + yt) * ch..(xt * ny + yt + 1) * ch];
                for ysrc in 0..ny {
                    let h = gy[yt.abs_diff(ysrc)];
                    let a = &r[c][(xt * ny + ysrc) * ch..(xt * ny + ysrc + 1) * ch];
                    for k in 0..ch {
                        o[k] += h * a[k];
                    }
                }
            }
        }
    }

    // ---------- quality ----------

    /// Mean distance from each sample to its winner's weights.
    pub fn quantization_error(&self, data: &Data) -> Result<f64, SomError> {
        self.check_data(data)?;
        let s: f64 = (0..data.len()).map(|i| self.winner_masked(data.row(i), None).1).sum();
        Ok(s / data.len() as f64)
    }

    /// Share of samples whose best and second-best nodes are not lattice neighbours
    /// (rectangular: 8-neighbourhood, distance ≤ √2; hexagonal: the 6 at distance 1).
    pub fn topographic_error(&self, data: &Data) -> Result<f64, SomError> {
        self.check_data(data)?;
        if self.nodes() < 2 {
            return Err(SomError::Config("topographic error needs at least 2 nodes".into()));
        }
        let limit = self.neighbour_limit_d2();
        let bad = (0..data.len())
            .filter(|&i| {
                let (a, b) = self.two_winners(data.row(i));
                self.lattice_d2(a, b) > limit
            })
            .count();
        Ok(bad as f64 / data.len() as f64)
    }

    fn neighbour_limit_d2(&self) -> f64 {
        match self.lattice {
            Lattice::Rectangular => 2.0 + 1e-9,
            Lattice::Hexagonal => 1.0 + 1e-9,
        }
    }

    /// Lattice neighbours of a node (8 on the rectangular lattice, 6 on the hexagonal one, fewer
    /// at the edges).
    pub fn neighbours(&self, node: usize) -> Vec<usize> {
        let (x, y) = self.coords(node);
        let limit = self.neighbour_limit_d2();
        let mut out = Vec::with_capacity(8);
        for nx in x.saturating_sub(1)..=(x + 1).min(self.cols - 1) {
            for ny in y.saturating_sub(1)..=(y + 1).min(self.rows - 1) {
                let k = nx * self.rows + ny;
                if k != node && self.lattice_d2(node, k) <= limit {
                    out.push(k);
                }
            }
        }
        out
    }

    /// U-matrix: for each node, the mean weight-space distance to its lattice neighbours
    /// (over the dimensions in `mask`, all if `None`). Not normalised.
    pub fn u_matrix(&self, mask: Option<&[bool]>) -> Vec<f64> {
        (0..self.nodes())
            .map(|k| {
                let nb = self.neighbours(k);
                if nb.is_empty() {
                    return 0.0;
                }
                let s: f64 = nb
                    .iter()
                    .map(|&j| {
                        let (a, b) = (self.weight(k), self.weight(j));
                        (0..self.dim).filter(|&d| mask.is_none_or(|m| m[d])).map(|d| (a[d] - b[d]).powi(2)).sum::<f64>().sqrt()
                    })
                    .sum();
                s / nb.len() as f64
            })
            .collect()
    }

    /// How many samples each node wins.
    pub fn hit_map(&self, data: &Data) -> Result<Vec<usize>, SomError> {
        self.check_data(data)?;
        let mut hits = vec![0usize; self.nodes()];
        for i in 0..data.len() {
            hits[self.winner(data.row(i))] += 1;
        }
        Ok(hits)
    }
}

pub(crate) fn node_position(lattice: Lattice, x: usize, y: usize) -> (f64, f64) {
    match lattice {
        Lattice::Rectangular => (x as f64, y as f64),
        Lattice::Hexagonal => (x as f64 + 0.5 * (y % 2) as f64, y as f64 * 3f64.sqrt() / 2.0),
    }
}

fn check_evaluation(e: Option<&[f64]>, n: usize) -> Result<(), SomError> {
    if let Some(e) = e {
        if e.len() != n {
            return Err(SomError::Data(format!("{} evaluation values for {n} samples", e.len())));
        }
        if let Some(i) = e.iter().position(|v| !v.is_finite() || v.abs() > 1e6) {
            return Err(SomError::Data(format!("evaluation value {i} = {} is not a finite number", e[i])));
        }
        if e.iter().all(|&v| v == 0.0) {
            return Err(SomError::Data("every evaluation value is 0".into()));
        }
    }
    Ok(())
}

/// Per-dimension minimum and maximum.
pub fn bounds(data: &Data) -> (Vec<f64>, Vec<f64>) {
    let mut lo = vec![f64::INFINITY; data.dim];
    let mut hi = vec![f64::NEG_INFINITY; data.dim];
    for i in 0..data.len() {
        for (d, &v) in data.row(i).iter().enumerate() {
            lo[d] = lo[d].min(v);
            hi[d] = hi[d].max(v);
        }
    }
    (lo, hi)
}

/// Mean and the `k` leading (eigenvalue, unit eigenvector) pairs of the data's covariance
/// (unbiased, n − 1), by power iteration with deflation.
pub fn principal_components(data: &Data, k: usize, rng: &mut Rng) -> (Vec<f64>, Vec<(f64, Vec<f64>)>) {
    let (n, dim) = (data.len(), data.dim);
    let mut mean = vec![0.0; dim];
    for i in 0..n {
        for d in 0..dim {
            mean[d] += data.row(i)[d];
        }
    }
    mean.iter_mut().for_each(|m| *m /= n as f64);
    let mut cov = vec![0.0; dim * dim];
    for i in 0..n {
        let r = data.row(i);
        for a in 0..dim {
            let da = r[a] - mean[a];
            for b in a..dim {
                cov[a * dim + b] += da * (r[b] - mean[b]);
            }
        }
    }
    let denom = (n.max(2) - 1) as f64;
    for a in 0..dim {
        for b in a..dim {
            cov[a * dim + b] /= denom;
            cov[b * dim + a] = cov[a * dim + b];
        }
    }
    let mut out = Vec::new();
    for _ in 0..k.min(dim) {
        let mut v: Vec<f64> = (0..dim).map(|_| rng.range(-1.0, 1.0)).collect();
        let mut lambda = 0.0;
        for _ in 0..1000 {
            let mut w = vec![0.0; dim];
            for a in 0..dim {
                for b in 0..dim {
                    w[a] += cov[a * dim + b] * v[b];
                }
            }
            let norm = w.iter().map(|x| x * x).sum::<f64>().sqrt();
            if norm < 1e-300 {
                break;
            }
            w.iter_mut().for_each(|x| *x /= norm);
            let diff: f64 = w.iter().zip(&v).map(|(a, b)| (a - b).abs()).sum();
            v = w;
            lambda = norm;
            if diff < 1e-13 {
                break;
            }
        }
        for a in 0..dim {
            for b in 0..dim {
                cov[a * dim + b] -= lambda * v[a] * v[b];
            }
        }
        out.push((lambda, v));
    }
    (mean, out)
}

/// Winner search in f32 with the weights transposed (one contiguous row per dimension), eight
/// nodes at a time, so the compiler vectorises it (AVX2 when the CPU has it, picked at run time).
/// Ties go to the lowest node index. f32 is what somoclu computes in; it changes a winner only
/// where two nodes are within float rounding of each other.
pub struct BmuSearch {
    wt: Vec<f32>,
    n: usize,
    n_pad: usize,
    dims: Vec<usize>,
}

const LANES: usize = 8;

impl BmuSearch {
    /// `dims`: the dimensions searched (all if `None`); samples passed to [`BmuSearch::bmu`]
    /// hold only those dimensions, in that order.
    pub fn new(weights: &[f64], n: usize, dim: usize, dims: Option<&[usize]>) -> BmuSearch {
        let dims: Vec<usize> = dims.map_or_else(|| (0..dim).collect(), |d| d.to_vec());
        let n_pad = n.div_ceil(LANES) * LANES;
        let mut wt = vec![f32::INFINITY; dims.len() * n_pad];
        for (j, &d) in dims.iter().enumerate() {
            for k in 0..n {
                wt[j * n_pad + k] = weights[k * dim + d] as f32;
            }
        }
        BmuSearch { wt, n, n_pad, dims }
    }

    pub fn dims(&self) -> &[usize] {
        &self.dims
    }

    /// The winner for a sample holding the searched dimensions.
    pub fn bmu(&self, x: &[f32]) -> usize {
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx2") {
                // SAFETY: the CPU supports AVX2 (checked just above).
                return unsafe { bmu_avx2(&self.wt, self.n_pad, self.n, x) };
            }
        }
        bmu_lanes(&self.wt, self.n_pad, self.n, x)
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn bmu_avx2(wt: &[f32], n_pad: usize, n: usize, x: &[f32]) -> usize {
    bmu_lanes(wt, n_pad, n, x)
}

#[inline(always)]
fn bmu_lanes(wt: &[f32], n_pad: usize, n: usize, x: &[f32]) -> usize {
    let mut best = [f32::INFINITY; LANES];
    let mut bidx = [0u32; LANES];
    for c in 0..n_pad / LANES {
        let mut acc = [0f32; LANES];
        for (d, &xd) in x.iter().enumerate() {
            let w: &[f32; LANES] = wt[d * n_pad + c * LANES..d * n_pad + c * LANES + LANES].try_into().unwrap_or(&[f32::INFINITY; LANES]);
            for l in 0..LANES {
                let t = w[l] - xd;
                acc[l] += t * t;
            }
        }
        for l in 0..LANES {
            let better = acc[l] < best[l];
            best[l] = if better { acc[l] } else { best[l] };
            bidx[l] = if better { c as u32 } else { bidx[l] };
        }
    }
    let mut k_best = 0usize;
    let mut d_best = f32::INFINITY;
    for l in 0..LANES {
        let k = bidx[l] as usize * LANES + l;
        if k < n && (best[l] < d_best || (best[l] == d_best && k < k_best)) {
            d_best = best[l];
            k_best = k;
        }
    }
    k_best
}
