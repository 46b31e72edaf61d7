//! The Self-Organizing Relationship (SOR) network (Yamakawa et al.; paper section II.B, ref. [23]).
//!
//! A SOR map is a SOM trained on joint input–output vectors ("the teaching data x consists of
//! distances r_i (i = 1~6), and t_x, t_y the target direction"). At run time the winner is found
//! from the input part alone ("the winner node is selected by computing the Euclidean norm
//! between the measured distances and r_i", section II.C) and the output is read from the
//! winner's output part ("the output data t_x and t_y are obtained as the last two values of the
//! winner node", Fig. 3) — or, as Yamakawa's SOR also allows, as a similarity-weighted average of
//! every node's output part.
//!
//! Each learning vector carries an evaluation value E (Yamakawa's SOR): good examples (E > 0)
//! attract the weights, bad ones (E < 0) repel them (see [`crate::som::Som::train_online`] and
//! [`crate::som::Som::train_batch`]).
//!
//! Encoding of a vector: inputs are clipped at `input_clip` and divided by it (so they lie in
//! [0, 1]); outputs are multiplied by `output_weight`. Both are stored with the map.

use crate::som::{BatchConfig, Data, Init, Lattice, Neighbourhood, OnlineConfig, Som, SomError};
use serde::{Deserialize, Serialize};

/// How the output is read for an input.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Recall {
    /// The winner's output part (the paper, Fig. 3).
    Winner,
    /// Σ_j s_j·y_j / Σ_j s_j with s_j = exp(−‖x − w_j^in‖² / 2γ²) over the encoded inputs.
    WeightedAverage { gamma: f64 },
}

/// One teaching example: input, output and its evaluation value.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TeachingPair {
    pub input: Vec<f64>,
    pub output: Vec<f64>,
    /// E > 0 good (attracts), E < 0 bad (repels).
    pub evaluation: f64,
}

/// How a SOR map is trained.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SorTraining {
    Batch(BatchConfig),
    Online(OnlineConfig),
}

/// Everything that defines a SOR map before training.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SorConfig {
    pub cols: usize,
    pub rows: usize,
    pub lattice: Lattice,
    pub neighbourhood: Neighbourhood,
    pub init: Init,
    pub training: SorTraining,
    pub input_clip: f64,
    pub output_weight: f64,
    pub recall: Recall,
    pub seed: u64,
}

/// A trained SOR map.
#[derive(Debug, Clone, PartialEq)]
pub struct SorMap {
    pub som: Som,
    pub inputs: usize,
    pub outputs: usize,
    pub input_clip: f64,
    pub output_weight: f64,
    pub recall: Recall,
    /// `true` for the input dimensions (the winner mask), `false` for the outputs.
    mask: Vec<bool>,
}

impl SorMap {
    /// Wraps a SOM whose first `inputs` dimensions are inputs and the rest outputs.
    pub fn new(som: Som, inputs: usize, input_clip: f64, output_weight: f64, recall: Recall) -> Result<SorMap, SomError> {
        if inputs == 0 || inputs >= som.dim() {
            return Err(SomError::Config(format!("{inputs} inputs for a map of dimension {}", som.dim())));
        }
        if !(input_clip.is_finite() && input_clip > 0.0) {
            return Err(SomError::Config(format!("input_clip {input_clip} must be > 0")));
        }
        if !(output_weight.is_finite() && output_weight > 0.0) {
            return Err(SomError::Config(format!("output_weight {output_weight} must be > 0")));
        }
        if let Recall::WeightedAverage { gamma } = recall {
            if !(gamma.is_finite() && gamma > 0.0) {
                return Err(SomError::Config(format!("recall gamma {gamma} must be > 0")));
            }
        }
        let outputs = som.dim() - inputs;
        let mask = (0..som.dim()).map(|d| d < inputs).collect();
        Ok(SorMap { som, inputs, outputs, input_clip, output_weight, recall, mask })
    }

    pub fn input_mask(&self) -> &[bool] {
        &self.mask
    }

    /// Encodes an input into the first `inputs` dimensions of a vector of the map's dimension.
    pub fn encode_input(&self, input: &[f64]) -> Result<Vec<f64>, SomError> {
        if input.len() != self.inputs {
            return Err(SomError::Data(format!("{} input values, the map takes {}", input.len(), self.inputs)));
        }
        if let Some(i) = input.iter().position(|v| !v.is_finite()) {
            return Err(SomError::Data(format!("input {i} is not finite")));
        }
        let mut v = vec![0.0; self.som.dim()];
        for (d, &x) in input.iter().enumerate() {
            v[d] = x.clamp(f64::MIN, self.input_clip) / self.input_clip;
        }
        Ok(v)
    }

    /// Encodes a whole teaching vector.
    pub fn encode_pair(&self, input: &[f64], output: &[f64]) -> Result<Vec<f64>, SomError> {
        if output.len() != self.outputs {
            return Err(SomError::Data(format!("{} output values, the map gives {}", output.len(), self.outputs)));
        }
        if let Some(i) = output.iter().position(|v| !v.is_finite()) {
            return Err(SomError::Data(format!("output {i} is not finite")));
        }
        let mut v = self.encode_input(input)?;
        for (j, &y) in output.iter().enumerate() {
            v[self.inputs + j] = y * self.output_weight;
        }
        Ok(v)
    }

    /// The winner for an input (input dimensions only) and its input-space distance.
    pub fn winner(&self, input: &[f64]) -> Result<(usize, f64), SomError> {
        let v = self.encode_input(input)?;
        Ok(self.som.winner_masked(&v, Some(&self.mask)))
    }

    /// The output part of a node, decoded.
    pub fn node_output(&self, node: usize) -> Vec<f64> {
        self.som.weight(node)[self.inputs..].iter().map(|w| w / self.output_weight).collect()
    }

    /// Recall: the output for an input.
    pub fn recall(&self, input: &[f64]) -> Result<Vec<f64>, SomError> {
        Ok(self.recall_with_winner(input)?.0)
    }

    /// Recall, and the winner by the input part (one pass over the nodes in either mode).
    pub fn recall_with_winner(&self, input: &[f64]) -> Result<(Vec<f64>, usize), SomError> {
        match self.recall {
            Recall::Winner => {
                let w = self.winner(input)?.0;
                Ok((self.node_output(w), w))
            }
            Recall::WeightedAverage { gamma } => {
                let v = self.encode_input(input)?;
                let d2: Vec<f64> = (0..self.som.nodes())
                    .map(|k| {
                        let w = self.som.weight(k);
                        (0..self.inputs).map(|d| (v[d] - w[d]).powi(2)).sum()
                    })
                    .collect();
                // The first node of least distance, as `Som::winner_masked` picks it.
                let (winner, min) = d2.iter().enumerate().fold((0, f64::INFINITY), |(bi, bd), (k, &d)| if d < bd { (k, d) } else { (bi, bd) });
                let mut out = vec![0.0; self.outputs];
                let mut total = 0.0;
                for (k, &d) in d2.iter().enumerate() {
                    // Shifted by the minimum so the largest weight is 1 (no underflow to 0/0).
                    let s = (-(d - min) / (2.0 * gamma * gamma)).exp();
                    total += s;
                    let w = self.som.weight(k);
                    for j in 0..self.outputs {
                        out[j] += s * w[self.inputs + j];
                    }
                }
                Ok((out.iter().map(|o| o / total / self.output_weight).collect(), winner))
            }
        }
    }

    /// Trains a SOR map on teaching pairs.
    pub fn train(pairs: &[TeachingPair], cfg: &SorConfig) -> Result<SorMap, SomError> {
        let first = pairs.first().ok_or_else(|| SomError::Data("no teaching pairs".into()))?;
        let (n_in, n_out) = (first.input.len(), first.output.len());
        if n_in == 0 || n_out == 0 {
            return Err(SomError::Data("teaching pairs need inputs and outputs".into()));
        }
        let som = Som::new(cfg.cols, cfg.rows, n_in + n_out, cfg.lattice, cfg.neighbourhood)?;
        let mut map = SorMap::new(som, n_in, cfg.input_clip, cfg.output_weight, cfg.recall)?;
        let mut values = Vec::with_capacity(pairs.len() * (n_in + n_out));
        let mut eval = Vec::with_capacity(pairs.len());
        for (i, p) in pairs.iter().enumerate() {
            let v = map.encode_pair(&p.input, &p.output).map_err(|e| SomError::Data(format!("teaching pair {i}: {e}")))?;
            values.extend(v);
            eval.push(p.evaluation);
        }
        let data = Data::new(n_in + n_out, values)?;
        // Initialise from the good examples only.
        let good: Vec<f64> = (0..data.len()).filter(|&i| eval[i] > 0.0).flat_map(|i| data.row(i).to_vec()).collect();
        let good = Data::new(data.dim, good)?;
        if good.is_empty() {
            return Err(SomError::Data("no teaching pair with a positive evaluation".into()));
        }
        map.som.init(cfg.init, &good, cfg.seed)?;
        let all_one = eval.iter().all(|&e| e == 1.0);
        let ev = if all_one { None } else { Some(eval.as_slice()) };
        match &cfg.training {
            SorTraining::Batch(b) => map.som.train_batch(&data, b, ev)?,
            SorTraining::Online(o) => map.som.train_online(&data, o, ev)?,
        }
        Ok(map)
    }
}
