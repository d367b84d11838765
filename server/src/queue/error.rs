//! Why a queue request was refused: one variant per refusal, carrying what its message names,
//! and the class of each (not found, conflict, not the holder, invalid) that decides its HTTP
//! status at the routes.

use super::codec::BatchState;
use crate::store::StoreError;
use uuid::Uuid;
use vbi_shared::api::StudyState;
use vbi_shared::batch::BatchSpec;

/// Why a queue request was refused.
#[derive(Debug, thiserror::Error)]
pub enum QueueError {
    /// No such batch.
    #[error("no batch {0}")]
    NoBatch(i64),
    /// No such study.
    #[error("no study {0}")]
    NoStudy(Uuid),
    /// A fenced request about a batch not leased (done, queued, failed, cancelled).
    #[error("batch {batch} is {}, not leased", state.as_str())]
    NotLeased {
        /// The batch.
        batch: i64,
        /// Its state.
        state: BatchState,
    },
    /// A fenced request of an attempt superseded by a later claim.
    #[error("attempt {attempt} of batch {batch} is stale: the current attempt is {current}")]
    StaleAttempt {
        /// The batch.
        batch: i64,
        /// The attempt the request named.
        attempt: u32,
        /// The batch's current attempt.
        current: u32,
    },
    /// A fenced request of a lease that has expired (even before the reaper ran).
    #[error("the lease of attempt {attempt} of batch {batch} has expired")]
    Expired {
        /// The batch.
        batch: i64,
        /// The attempt the request named.
        attempt: u32,
    },
    /// The request's lease secret is not the one of the batch's lease: the sender does not
    /// hold it.
    #[error(
        "Lease-Secret is not the secret of the lease of batch {0}: only the worker it was \
         leased to may act on it"
    )]
    NotHolder(i64),
    /// A cancel of a study that has succeeded or failed.
    #[error("study {study} has already {} and cannot be cancelled", state.as_str())]
    AlreadyFinished {
        /// The study.
        study: Uuid,
        /// Its state.
        state: StudyState,
    },
    /// A delete of a study not finished.
    #[error("study {study} is {}; cancel it before deleting it", state.as_str())]
    NotFinished {
        /// The study.
        study: Uuid,
        /// Its state.
        state: StudyState,
    },
    /// An idempotency key reused with another body.
    #[error("Idempotency-Key {key:?} was already used for study {study} with another body")]
    KeyReused {
        /// The key.
        key: String,
        /// The study first submitted under it (as stored).
        study: String,
    },
    /// A lease request of a worker that already holds the most leases one worker may.
    #[error(
        "worker {worker:?} already holds {most} leased batches, the most one worker may \
         (--max-leases-per-worker): hand one in or release it first"
    )]
    TooManyLeases {
        /// The worker.
        worker: String,
        /// The most it may hold.
        most: u32,
    },
    /// A heartbeat's `runs_done` beyond the batch's runs.
    #[error(
        "runs_done is {runs_done}; batch {batch} has {runs} runs, so it must be in [0, {runs}]"
    )]
    RunsDone {
        /// The batch.
        batch: i64,
        /// The count reported.
        runs_done: u64,
        /// The batch's runs.
        runs: i64,
    },
    /// A result for other rows than the batch's.
    #[error("output.batch is {given:?} but batch {batch} is {spec:?}")]
    OtherRows {
        /// The batch.
        batch: i64,
        /// The rows the result names.
        given: BatchSpec,
        /// The batch's rows.
        spec: BatchSpec,
    },
    /// Another result for an attempt already committed.
    #[error("a different result for attempt {attempt} of batch {batch} is already committed")]
    DifferentResult {
        /// The batch.
        batch: i64,
        /// The committed attempt.
        attempt: u32,
    },
    /// A result with the wrong number of values.
    #[error("output.values has {given} numbers; batch {batch} ({rows} rows) needs {expected}")]
    WrongLength {
        /// The batch.
        batch: i64,
        /// Its base rows.
        rows: i64,
        /// Values handed in.
        given: usize,
        /// Values it needs.
        expected: i64,
    },
    /// A result with a value that is not finite.
    #[error("output.values[{index}] is {value}; every output must be finite")]
    NotFinite {
        /// Where it is.
        index: usize,
        /// The value.
        value: f64,
    },
    /// The database failed.
    #[error(transparent)]
    Store(#[from] StoreError),
}

/// The class of a refusal, which decides its answer.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Refusal {
    /// No such study or batch (404).
    NotFound,
    /// The request conflicts with the current state: a stale attempt, an expired lease, a
    /// study not in a state that allows it (409).
    Conflict,
    /// The sender does not hold the lease (409, naming the `Lease-Secret` header).
    NotHolder,
    /// Well-formed but wrong: a result of the wrong shape, a different result for an attempt
    /// already committed, an idempotency key reused with another body (422).
    Invalid,
}

impl QueueError {
    /// The class of this refusal; `None` for a failure of the database.
    pub fn refusal(&self) -> Option<Refusal> {
        Some(match self {
            QueueError::NoBatch(_) | QueueError::NoStudy(_) => Refusal::NotFound,
            QueueError::NotLeased { .. }
            | QueueError::StaleAttempt { .. }
            | QueueError::Expired { .. }
            | QueueError::AlreadyFinished { .. }
            | QueueError::NotFinished { .. }
            | QueueError::TooManyLeases { .. } => Refusal::Conflict,
            QueueError::NotHolder(_) => Refusal::NotHolder,
            QueueError::KeyReused { .. }
            | QueueError::RunsDone { .. }
            | QueueError::OtherRows { .. }
            | QueueError::DifferentResult { .. }
            | QueueError::WrongLength { .. }
            | QueueError::NotFinite { .. } => Refusal::Invalid,
            QueueError::Store(_) => return None,
        })
    }

    /// Whether the database writer has stopped (the server is shutting down).
    pub fn is_closed(&self) -> bool {
        matches!(self, QueueError::Store(StoreError::Closed))
    }
}

impl From<rusqlite::Error> for QueueError {
    fn from(e: rusqlite::Error) -> Self {
        QueueError::Store(StoreError::from(e))
    }
}
