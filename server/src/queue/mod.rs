//! The queue: every SQL statement of the server, every state change of studies, batches and
//! workers, and the read side, over the store's connections.
//!
//! Each function takes a connection (the writer's, inside its transaction, or a reader's
//! snapshot) and does one request's whole change or read, so a request is all or nothing.
//!
//! - `codec`: how states, outputs and ids are stored.
//! - `error`: [`QueueError`], one variant per refusal, and its [`Refusal`] class.
//! - `secrets`: lease secrets, drawn and compared in constant time.
//! - `workers`: the workers seen (and forgotten after their retention), the holder of a
//!   lease, quarantine.
//! - `studies`: submission and admission, cancel, delete, the end of a study, its check.
//! - `claims`: leasing the next batch, one name at a time or many in one request.
//! - `batches`: the fenced lease requests, the quorum's held results, the reaper's requeue.
//! - `views`: the read side (status, progress, outputs, workers, metrics counts).
//! - `health`: the write probe of `/healthz`.
//! - `item`: one item of a request that does many, without a savepoint of its own.

mod batches;
mod claims;
mod codec;
mod error;
mod health;
mod item;
mod secrets;
mod studies;
pub mod views;
mod workers;

pub use batches::{
    check_holder, commit_result, heartbeat, hold_for_quorum, reap, record_result, release,
    report_failure, settle_study, Beat, Committed, OpenStudy, Recorded,
};
pub use claims::{claim, claim_many, claim_unless_quarantined, Claimed, Claims};
pub use error::{QueueError, Refusal};
pub use health::probe_write;
pub use item::item;
pub use studies::{
    admit, awaiting_aggregation, cancel, delete, finish, parse_check, store_check, stored_check,
    submit, unchecked, Admission, AggregationFailure, NewStudy, StoredResults, Submitted,
};
pub use studies::{extend, queue_checkpoint, store_target};
pub use workers::{expire_workers, hand_in_read, quarantine, HandInRead, Holder};

#[cfg(test)]
mod tests;
