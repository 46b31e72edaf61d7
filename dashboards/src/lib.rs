//! Dashboards: they only subscribe. [`rerun_bridge`] turns the bus's GA traffic into a Rerun
//! recording (live viewer and/or `.rrd` file); [`report`] writes `report.md` and PNG figures.
//! No service calls a dashboard, so a run without a viewer is the same run.

pub mod experiments_rerun;
pub mod layout;
pub mod navigation;
pub mod report;
pub mod rerun_bridge;
pub mod tops_figure;
pub mod walk_figures;
pub mod walker;

pub use rerun_bridge::{GaDashboard, RerunTarget};
