//! The sensitivity engine: grouped Sobol' indices by the Saltelli design, with SALib's
//! estimators, averaged over phase sets (docs/statistics.md).
//!
//! - `counter_rng`, `sobol_sequence`: random and quasi-random numbers addressed by
//!   `(seed, phase set, row)`, so any batch is regenerated from its description alone.
//! - [`design`]: inputs, groups, and the A, B, AB_g, BA_g runs of each base row.
//! - `estimators`, [`bootstrap`], `normal`: SALib's formulas and intervals.
//! - `averaging`: mean of ratios, pooled estimate, between-set error, sanity checks.
//! - [`over_sets`], `student_t`: the interval of an average over phase sets and the spread
//!   of the sets' indices.
//! - [`models`]: the simulator and the analytic benchmarks (Ishigami, G-function).
//! - [`report`], [`salib`]: index tables and SALib's problem/layout.

pub(crate) mod averaging;
pub mod bootstrap;
pub(crate) mod counter_rng;
pub mod design;
pub(crate) mod estimators;
pub mod models;
pub(crate) mod normal;
pub mod over_sets;
pub mod report;
pub mod salib;
pub(crate) mod sobol_sequence;
pub(crate) mod student_t;
