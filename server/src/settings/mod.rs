//! The ground floor's settings: what the operator configures (flags with environment
//! variables), read by every floor above and importing none of them.
//!
//! - `config`: the command line of `vbi-server`, flattening the groups below.
//! - `connections`: how long a client may take to send a request, how many are served.
//! - `limits`: how much one request may ask, the permits they allow, log-safe text.
//! - `verification`: how often handed-in results are recomputed.
//! - `leasing`: lease length and attempts.
//! - `BatchSizing`: how a submitted study's batches are sized, the shared crate's one model
//!   (the same as `vbi-worker study`'s), set from `--batch-seconds` and `--work-unit-nanoseconds`.
//! - `storage`: how commits are synced.
//! - `sizing`: the batch model with the embedded workers and the hand-in ceiling, which the
//!   studies and the target checkpoints are cut for (with the HTTP workers seen lately).

pub mod config;
pub mod connections;
pub mod leasing;
pub mod limits;
pub mod sizing;
pub mod storage;
pub mod verification;

pub use connections::Connections;
pub use leasing::Leasing;
pub use limits::{log_text, Gates, Limits};
pub use sizing::Sizing;
pub use storage::Synchronous;
pub(crate) use vbi_shared::study::BatchSizing;
pub use verification::Verification;
