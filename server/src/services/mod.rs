//! The services: what a request or a background task does, given the narrow handles it uses
//! (the store, the events, the counters, its settings), never the whole application state.
//!
//! - `cpu_budget`: a token bucket of CPU seconds at a share of one core, which bounds the spot
//!   checks and the partial results.
//! - `spot_check`: which rows of a handed-in batch to recompute, and the recomputation.
//! - `leases`: claim, heartbeat, hand in (with its spot check), fail, release, reap, each with
//!   its metrics and events, for the HTTP routes and the embedded workers alike.
//! - `pollers`: the worker names that asked for work and found none, for the crowd a study is
//!   cut for.
//! - `results_cache`: partial results cached per study version, recomputed within a CPU budget.
//! - `studies`: admission and planning of a submitted study, cancel, delete.
//! - `checks`: the convergence checker.
//! - `simulations`: one synchronous simulation, bounded and cancellable.
//! - `results`: the aggregator and the results as served.
//! - `export`: the SALib export streamed a phase set at a time.

use crate::events::Events;
use crate::metrics::Metrics;
use std::sync::Arc;
use vbi_shared::lease::StudyCache;

pub mod checks;
pub mod cpu_budget;
pub mod export;
pub mod leases;
pub mod pollers;
pub mod results;
pub mod results_cache;
pub mod simulations;
pub mod spot_check;
pub mod studies;

/// The in-memory handles the services share, built once a process: the parsed studies, the
/// worker names that asked for work and found none, the events and the counters.
#[derive(Clone)]
pub struct Shared {
    /// Parsed studies by id.
    pub studies: Arc<StudyCache>,
    /// The names that asked for work and were given none.
    pub pollers: Arc<pollers::Pollers>,
    /// What background tasks and waiting requests wait for.
    pub events: Arc<Events>,
    /// Counters for `/metrics`.
    pub metrics: Arc<Metrics>,
}
