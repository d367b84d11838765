//! The worker's side of the lease protocol, written once for every kind of worker: the remote
//! `vbi-worker run` (over HTTP) and the server's embedded workers (over the queue directly)
//! both implement [`WorkSource`] and let [`run_lease`] compute each batch (docs/service.md §3).
//!
//! Pure like the rest of the crate: the source owns the I/O and the clock; the runner decides
//! when to heartbeat, when to stop and what to hand back, so it is tested with a fake source.

mod cache;
mod runner;

pub use cache::StudyCache;
pub use runner::{run_lease, run_worker, Outcome};

use crate::api::LeaseSecret;
use crate::batch::{BatchOutput, BatchSpec};
use crate::study::Study;
use crate::validation::ValidationErrors;
use std::time::{Duration, Instant};
use uuid::Uuid;

/// A batch leased to this worker: what to compute and the fencing token of the lease.
#[derive(Debug, Clone, PartialEq)]
pub struct Assignment {
    /// The batch's id.
    pub batch_id: i64,
    /// The study the batch belongs to.
    pub study_id: Uuid,
    /// The lease's attempt (fencing token); every later request carries it.
    pub attempt: u32,
    /// The lease's secret; every later request carries it, so only this worker can act on
    /// the batch.
    pub secret: LeaseSecret,
    /// The rows to compute.
    pub spec: BatchSpec,
    /// How long the lease lasts without a heartbeat.
    pub lease: Duration,
    /// The study's definition, parsed only when the study is not cached yet.
    pub definition: Definition,
}

/// A study definition as its source carries it.
#[derive(Debug, Clone, PartialEq)]
pub enum Definition {
    /// JSON text (as stored by the server).
    Text(String),
    /// A parsed JSON document (as received over HTTP).
    Json(serde_json::Value),
}

impl Definition {
    /// Parses and validates the definition into a study.
    pub fn parse(&self) -> Result<Study, ValidationErrors> {
        match self {
            Definition::Text(text) => Study::from_json_str(text),
            Definition::Json(value) => Study::from_value(value),
        }
    }
}

/// The server's answer to a heartbeat, sorted into what the runner does next.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Beat {
    /// The lease is extended: keep computing.
    Extended,
    /// The study was cancelled or failed: stop and give the batch back.
    Cancelled,
    /// The lease is no longer ours (expired and reclaimed, stale attempt, batch gone): stop;
    /// any result would be refused.
    Lost,
}

/// Where a worker gets its batches and hands them back: the HTTP API for `vbi-worker run`, the
/// queue itself for the server's embedded workers.
///
/// Every method after [`WorkSource::lease`] is fenced by the assignment's attempt. An `Err`
/// from [`WorkSource::heartbeat`] is a transient failure (the server unreachable, a database
/// hiccup): the runner keeps computing and tries again at the next beat.
pub trait WorkSource {
    /// A failure of the source (transport, database).
    type Error: std::fmt::Display;

    /// The next batch to compute, waiting while there is none; `Ok(None)` when the worker
    /// should stop (shutdown, or idle for too long); `Err` when it cannot go on (e.g. its
    /// token is refused).
    fn lease(&self) -> Result<Option<Assignment>, Self::Error>;

    /// Extends the lease after `runs_done` runs of the batch.
    fn heartbeat(&self, lease: &Assignment, runs_done: u64) -> Result<Beat, Self::Error>;

    /// Hands in the batch's outputs (retrying as the source sees fit).
    fn hand_in(&self, lease: &Assignment, output: BatchOutput) -> Result<(), Self::Error>;

    /// Reports that the batch cannot be computed, with a message for a person.
    fn fail(&self, lease: &Assignment, message: &str) -> Result<(), Self::Error>;

    /// Gives the batch back without a failure (stopping, or the study cancelled).
    fn release(&self, lease: &Assignment) -> Result<(), Self::Error>;

    /// Whether the worker has been asked to stop (SIGTERM, server shutdown).
    fn stopping(&self) -> bool;

    /// The current instant (the source's clock, so tests can drive time).
    fn now(&self) -> Instant;
}
