//! Saving and loading a trained map.
//!
//! File format (JSON, UTF-8), version 1:
//!
//! ```json
//! {
//!   "format": "biomim-som",
//!   "version": 1,
//!   "lattice": "rectangular" | "hexagonal",
//!   "neighbourhood": "gaussian" | "bubble",
//!   "cols": 40, "rows": 40, "dim": 8,
//!   "node_order": "x_major",
//!   "weights": [[w_0_0, ..., w_0_{dim-1}], ...],
//!   "sor": null | {
//!     "inputs": 6, "input_clip": 1.5, "output_weight": 1.0,
//!     "recall": "winner" | {"weighted_average": {"gamma": 0.05}}
//!   },
//!   "meta": { ... anything ... }
//! }
//! ```
//!
//! `weights` holds `cols · rows` rows of `dim` numbers; row k is node (x, y) = (k / rows,
//! k mod rows) ("x_major", MiniSom's `weights.reshape(-1, dim)` order). Inputs of a SOR map are
//! its first `inputs` dimensions, encoded as min(r, input_clip)/input_clip; outputs are the rest,
//! multiplied by `output_weight`. Unknown fields, another format or version, wrong sizes and
//! non-finite numbers are rejected with an error naming the file and the problem.

use crate::som::{Lattice, Neighbourhood, Som, SomError};
use crate::sor::{Recall, SorMap};
use serde::{Deserialize, Serialize};
use std::path::Path;

pub const FORMAT: &str = "biomim-som";
pub const VERSION: u32 = 1;

#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct SorPart {
    inputs: usize,
    input_clip: f64,
    output_weight: f64,
    recall: Recall,
}

#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct MapFile {
    format: String,
    version: u32,
    lattice: Lattice,
    neighbourhood: Neighbourhood,
    cols: usize,
    rows: usize,
    dim: usize,
    node_order: String,
    weights: Vec<Vec<f64>>,
    #[serde(default)]
    sor: Option<SorPart>,
    #[serde(default)]
    meta: serde_json::Value,
}

fn to_file(som: &Som, sor: Option<SorPart>, meta: serde_json::Value) -> MapFile {
    MapFile {
        format: FORMAT.into(),
        version: VERSION,
        lattice: som.lattice(),
        neighbourhood: som.neighbourhood(),
        cols: som.cols(),
        rows: som.rows(),
        dim: som.dim(),
        node_order: "x_major".into(),
        weights: som.weights().chunks(som.dim()).map(|c| c.to_vec()).collect(),
        sor,
        meta,
    }
}

/// Serialises a SOM (no SOR part).
pub fn som_to_json(som: &Som, meta: serde_json::Value) -> String {
    // Plain numbers and strings only: serialisation cannot fail.
    serde_json::to_string(&to_file(som, None, meta)).unwrap_or_default()
}

/// Serialises a SOR map.
pub fn sor_to_json(map: &SorMap, meta: serde_json::Value) -> String {
    let sor = SorPart { inputs: map.inputs, input_clip: map.input_clip, output_weight: map.output_weight, recall: map.recall };
    serde_json::to_string(&to_file(&map.som, Some(sor), meta)).unwrap_or_default()
}

fn parse(path: &Path, text: &str) -> Result<(Som, Option<SorPart>, serde_json::Value), SomError> {
    let fmt = |detail: String| SomError::Format { path: path.to_path_buf(), detail };
    let f: MapFile = serde_json::from_str(text).map_err(|e| fmt(format!("not a valid map file: {e}")))?;
    if f.format != FORMAT {
        return Err(fmt(format!("format `{}` is not `{FORMAT}`", f.format)));
    }
    if f.version != VERSION {
        return Err(fmt(format!("version {} is not the supported version {VERSION}", f.version)));
    }
    if f.node_order != "x_major" {
        return Err(fmt(format!("node_order `{}` is not `x_major`", f.node_order)));
    }
    if f.weights.len() != f.cols.saturating_mul(f.rows) {
        return Err(fmt(format!("{} weight rows for {}×{} nodes", f.weights.len(), f.cols, f.rows)));
    }
    if let Some((k, r)) = f.weights.iter().enumerate().find(|(_, r)| r.len() != f.dim) {
        return Err(fmt(format!("weight row {k} has {} values, dim is {}", r.len(), f.dim)));
    }
    let flat: Vec<f64> = f.weights.concat();
    let som = Som::from_weights(f.cols, f.rows, f.dim, f.lattice, f.neighbourhood, flat).map_err(|e| fmt(e.to_string()))?;
    Ok((som, f.sor, f.meta))
}

/// Parses a SOM from JSON text (`path` only names the source in errors).
pub fn som_from_json(path: &Path, text: &str) -> Result<(Som, serde_json::Value), SomError> {
    let (som, _, meta) = parse(path, text)?;
    Ok((som, meta))
}

/// Parses a SOR map from JSON text; the file must have a `sor` part.
pub fn sor_from_json(path: &Path, text: &str) -> Result<(SorMap, serde_json::Value), SomError> {
    let (som, sor, meta) = parse(path, text)?;
    let fmt = |detail: String| SomError::Format { path: path.to_path_buf(), detail };
    let s = sor.ok_or_else(|| fmt("no `sor` part: this is a plain SOM".into()))?;
    let map = SorMap::new(som, s.inputs, s.input_clip, s.output_weight, s.recall).map_err(|e| fmt(e.to_string()))?;
    Ok((map, meta))
}

fn read(path: &Path) -> Result<String, SomError> {
    std::fs::read_to_string(path).map_err(|source| SomError::Io { path: path.to_path_buf(), source })
}

fn write(path: &Path, text: &str) -> Result<(), SomError> {
    std::fs::write(path, text).map_err(|source| SomError::Io { path: path.to_path_buf(), source })
}

pub fn save_som(path: &Path, som: &Som, meta: serde_json::Value) -> Result<(), SomError> {
    write(path, &som_to_json(som, meta))
}

pub fn load_som(path: &Path) -> Result<(Som, serde_json::Value), SomError> {
    som_from_json(path, &read(path)?)
}

pub fn save_sor(path: &Path, map: &SorMap, meta: serde_json::Value) -> Result<(), SomError> {
    write(path, &sor_to_json(map, meta))
}

pub fn load_sor(path: &Path) -> Result<(SorMap, serde_json::Value), SomError> {
    sor_from_json(path, &read(path)?)
}
