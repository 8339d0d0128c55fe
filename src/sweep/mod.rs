//! `flexloop sweep`: where the robust controller holds. A grid over the
//! computed model's mass and stiffness scales, with and without the
//! compensator; every point an offline run (the code of `flexloop sim`)
//! and the paper's section 3.1 analysis (the code of `flexloop analyze`),
//! so that the two can be compared.
//!
//! - [`grid`]: the axes (`LO:HI:N`) and the points, in order;
//! - [`point`]: one point, [`run_point`], and its [`PointResult`] (one row
//!   of `points.csv`, one dict in Python);
//! - [`store`]: the results directory, resumable (`sweep.json`,
//!   `points.csv`);
//! - [`run`]: checking a sweep ([`prepare`]) and running it on every core;
//! - [`disagree`]: where the analysis and the simulation disagree;
//! - [`report`]: the maps and the disagreement table.
//!
//! ```no_run
//! # fn main() -> anyhow::Result<()> {
//! use flexloop::scenario::Scenario;
//! use flexloop::sweep::{Point, run_point};
//! let base = Scenario::preset("paper-case3")?;
//! let r = run_point(&base, &Point { mass_scale: 0.75, stiffness_scale: 1.25, compensator: true })?;
//! assert!(!r.diverged);
//! # Ok(())
//! # }
//! ```

pub mod disagree;
pub mod grid;
pub mod point;
pub mod report;
pub mod run;
pub mod store;

pub use grid::{Axis, Compensator, Grid};
pub use point::{
    ANALYSIS_SAMPLES, COLUMNS, DEFLECTION_LIMIT_M, Point, PointResult, run_point, tip_error_m,
};
pub use report::{Report, write_report};
pub use run::{Prepared, prepare};
pub use store::{MANIFEST_FILE, POINTS_FILE};
