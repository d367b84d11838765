//! The answer to each domain error: one conversion per error type of the floors below into
//! the API's problem type (`problem.rs`), so a handler maps a service's refusal with `?`.

use crate::problem::{ApiError, ProblemKind};
use crate::queue::{QueueError, Refusal};
use crate::services::leases::LeaseError;
use crate::services::results::ResultsError;
use crate::services::simulations::SimulationRefusal;
use crate::services::studies::SubmitError;
use crate::store::StoreError;
use vbi_shared::api::LEASE_SECRET_HEADER;

/// How long a client refused for too many unfinished studies waits (s).
const RETRY_STUDIES_SECONDS: u32 = 10;

/// How long a client refused because the database cannot be written waits (s).
pub(super) const RETRY_NOT_READY_SECONDS: u32 = 5;

impl From<StoreError> for ApiError {
    /// A database that cannot be written now (a full disk, a read-only, moved or damaged
    /// file) is 503 `not-ready` with `Retry-After`; any other failure of the database 500.
    fn from(e: StoreError) -> Self {
        if e.is_unwritable() || matches!(e, StoreError::Damaged(_)) {
            tracing::error!(error = %e, "the database cannot serve the request");
            return ApiError::new(
                ProblemKind::NotReady,
                format!("the database cannot be used now: {e}"),
            )
            .retry_after(RETRY_NOT_READY_SECONDS);
        }
        ApiError::internal(e)
    }
}

impl From<QueueError> for ApiError {
    /// 404, 409 (naming `Lease-Secret` when the sender does not hold the lease) or 422 by the
    /// refusal's class; a failure of the database as [`StoreError`]'s answer.
    fn from(e: QueueError) -> Self {
        let Some(refusal) = e.refusal() else {
            return match e {
                QueueError::Store(e) => e.into(),
                e => ApiError::internal(e),
            };
        };
        let detail = e.to_string();
        match refusal {
            Refusal::NotFound => ApiError::not_found(detail),
            Refusal::Conflict => ApiError::new(ProblemKind::Conflict, detail),
            Refusal::NotHolder => ApiError::new(ProblemKind::Conflict, detail.clone())
                .naming(LEASE_SECRET_HEADER, detail),
            Refusal::Invalid => ApiError::new(ProblemKind::Rejected, detail),
        }
    }
}

impl From<LeaseError> for ApiError {
    /// A quarantined worker is forbidden (403); values that differ from the recomputation
    /// are a `result-mismatch` (422).
    fn from(e: LeaseError) -> Self {
        match e {
            LeaseError::Queue(e) => e.into(),
            LeaseError::Quarantined { .. } => ApiError::forbidden(e.to_string()),
            LeaseError::Mismatch { .. } => {
                ApiError::new(ProblemKind::ResultMismatch, e.to_string())
            }
            LeaseError::SpotCheck(_) => ApiError::internal(e),
        }
    }
}

impl From<ResultsError> for ApiError {
    /// Results or an export the study's data do not allow (409).
    fn from(e: ResultsError) -> Self {
        match e {
            ResultsError::Definition(_) | ResultsError::Aggregation(_) => {
                ApiError::new(ProblemKind::NoResults, e.to_string())
            }
            ResultsError::Queue(e) => e.into(),
            ResultsError::Internal(_) => ApiError::internal(e),
        }
    }
}

impl From<SubmitError> for ApiError {
    /// Malformed JSON (400), invalid fields (422, all listed), too many unfinished studies
    /// (429 with `Retry-After`).
    fn from(e: SubmitError) -> Self {
        match e {
            SubmitError::Malformed(errors) => {
                ApiError::malformed(format!("the body is not valid JSON: {errors}")).listing(errors)
            }
            SubmitError::Invalid(errors) => ApiError::invalid("study definition", errors),
            SubmitError::TooMany { .. } => {
                ApiError::new(ProblemKind::TooManyStudies, e.to_string())
                    .retry_after(RETRY_STUDIES_SECONDS)
            }
            SubmitError::Queue(e) => e.into(),
            SubmitError::Panicked(_) => ApiError::internal(e),
        }
    }
}

impl From<SimulationRefusal> for ApiError {
    /// Malformed JSON (400), an invalid or too costly scenario (422, every field named), a
    /// history too long to return (400 naming `history`), a client gone (503).
    fn from(e: SimulationRefusal) -> Self {
        match e {
            SimulationRefusal::Malformed(errors) => {
                ApiError::malformed(format!("the body is not valid JSON: {errors}")).listing(errors)
            }
            SimulationRefusal::Invalid(errors) => ApiError::invalid("scenario", errors),
            SimulationRefusal::HistoryTooLong { .. } => {
                ApiError::bad_parameter("history", e.to_string())
            }
            SimulationRefusal::Cancelled => ApiError::new(ProblemKind::Cancelled, e.to_string()),
            SimulationRefusal::Serialise(_) => ApiError::internal(e),
        }
    }
}
