//! The SOM navigation of the paper's section II, as a pure core.
//!
//! - [`som`]: Kohonen's SOM, equations (2)–(3) (online), the batch map, rectangular/hexagonal
//!   lattices, Gaussian/bubble neighbourhoods, schedules, random/sample/PCA initialisation,
//!   quantization and topographic errors, U-matrix, hit map.
//! - [`sor`]: the Self-Organizing Relationship network (input–output pairs, winner by the input
//!   part, recall, evaluation values).
//! - [`io`]: the documented JSON map file.
//! - [`rules`]: the basic rules and teaching data.
//! - [`navigation`]: the navigator, baselines, trials, metrics and the lockstep loop.
//! - [`experiment`]: the whole experiment (train, evaluate on training maps, test maps, pool).
//! - [`figures`]: PNG figures (Figs. 2–4).
//!
//! No zenoh, no tokio here: the service wiring lives elsewhere and calls
//! [`navigation::Navigator::step`].

pub mod experiment;
pub mod figures;
pub mod io;
pub mod navigation;
pub mod rules;
pub mod som;
pub mod sor;

pub use navigation::{BraitenbergVehicle, Controller, NavError, Navigator, TrialMetrics};
pub use rules::BasicRules;
pub use som::{BatchConfig, Data, Decay, Init, Lattice, Neighbourhood, OnlineConfig, Schedule, Som, SomError};
pub use sor::{Recall, SorConfig, SorMap, SorTraining, TeachingPair};

#[cfg(feature = "service")]
pub mod service;
