//! The services: what a request or a background task does, given the narrow handles it uses
//! (the store, the events, the counters, its settings), never the whole application state.
//!
//! - `cpu_budget`: a token bucket of CPU seconds at a share of one core, which bounds the spot
//!   checks and the partial results.
//! - `spot_check`: which rows of a handed-in batch to recompute, and the recomputation.
//! - `leases`: claim, heartbeat, hand in (with its spot check), fail, release, reap, each with
//!   its metrics and events, for the HTTP routes and the embedded workers alike.
//! - `results_cache`: partial results cached per study version, recomputed within a CPU budget.
//! - `studies`: admission and planning of a submitted study, cancel, delete.
//! - `checks`: the convergence checker.
//! - `simulations`: one synchronous simulation, bounded and cancellable.
//! - `results`: the aggregator and the results as served.
//! - `export`: the SALib export streamed a phase set at a time.

pub mod checks;
pub mod cpu_budget;
pub mod export;
pub mod leases;
pub mod results;
pub mod results_cache;
pub mod simulations;
pub mod spot_check;
pub mod studies;
