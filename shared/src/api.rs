//! Wire types of the REST API between `vbi-server`, its clients and its workers.
//!
//! Pure serde types: the server and the worker both build on them, so a field renamed here is
//! renamed on both sides at once. Study definitions and results are carried as the documents of
//! [`crate::study`] (a definition as submitted JSON, results as `StudyResults`).

use crate::batch::{BatchOutput, BatchSpec};
use crate::convergence::StudyConvergence;
use crate::validation::FieldError;
use serde::{Deserialize, Serialize};
use uuid::Uuid;

/// Life cycle of a study.
///
/// `pending` (queued, nothing claimed yet) → `running` → `succeeded`, or `failed` (a batch kept
/// failing), or via `cancelling` (cancel asked while batches were leased) → `cancelled`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(rename_all = "snake_case")]
pub enum StudyState {
    /// Accepted and queued; no batch claimed yet.
    Pending,
    /// At least one batch claimed.
    Running,
    /// Cancel requested; waiting for leased batches to be given up.
    Cancelling,
    /// Every batch done and the results aggregated.
    Succeeded,
    /// A batch failed `max_attempts` times, or aggregation failed; see `error`.
    Failed,
    /// Cancelled by a client.
    Cancelled,
}

impl StudyState {
    /// Every state, in life-cycle order.
    pub const ALL: [StudyState; 6] = [
        StudyState::Pending,
        StudyState::Running,
        StudyState::Cancelling,
        StudyState::Succeeded,
        StudyState::Failed,
        StudyState::Cancelled,
    ];

    /// The state's name on the wire and in the database.
    pub fn as_str(self) -> &'static str {
        match self {
            StudyState::Pending => "pending",
            StudyState::Running => "running",
            StudyState::Cancelling => "cancelling",
            StudyState::Succeeded => "succeeded",
            StudyState::Failed => "failed",
            StudyState::Cancelled => "cancelled",
        }
    }

    /// The states of a study not finished yet (the complement of [`StudyState::is_finished`]):
    /// what counts against the limit of unfinished studies.
    pub const UNFINISHED: [StudyState; 3] = [
        StudyState::Pending,
        StudyState::Running,
        StudyState::Cancelling,
    ];

    /// Parses a state name as written by [`StudyState::as_str`].
    pub fn parse(name: &str) -> Option<StudyState> {
        StudyState::ALL.into_iter().find(|s| s.as_str() == name)
    }

    /// True once the study can change no more (succeeded, failed, cancelled).
    pub fn is_finished(self) -> bool {
        matches!(
            self,
            StudyState::Succeeded | StudyState::Failed | StudyState::Cancelled
        )
    }
}

/// Number of batches of a study in each batch state.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct BatchCounts {
    /// Waiting to be claimed.
    pub queued: u64,
    /// Claimed by a worker whose lease has not expired.
    pub leased: u64,
    /// Result committed.
    pub done: u64,
    /// Failed `max_attempts` times.
    pub failed: u64,
    /// Dropped by a cancellation or by the failure of another batch.
    pub cancelled: u64,
}

/// How far a study has come.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct Progress {
    /// Batches by state.
    pub batches: BatchCounts,
    /// Model runs done: committed, reported by the batches in progress, and done by batches
    /// cancelled mid-way (never decreases on a cancel; a lost lease's runs are redone).
    pub runs_done: u64,
    /// Of `runs_done`, the runs of batches cancelled mid-way, whose work was dropped.
    #[serde(default)]
    pub runs_cancelled: u64,
    /// Model runs of the whole study.
    pub runs_total: u64,
    /// `100 runs_done / runs_total` (percent), to 0.1.
    pub percent: f64,
    /// Runs per second over the last minute (or since the start, if shorter), each batch's
    /// runs spread over the time it ran, to 0.1 (runs/s).
    pub runs_per_second: f64,
    /// Estimated time to completion at that rate, whole seconds (s); absent until a rate is
    /// known and once the study is finished or cancelling.
    pub eta_seconds: Option<f64>,
    /// Workers holding a lease on a batch of this study.
    pub active_workers: u64,
}

/// A study as the API shows it (`POST /v1/studies`, `GET /v1/studies/{id}`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct StudyStatus {
    /// The study's id (a UUID, time-ordered).
    pub id: Uuid,
    /// The name given in the definition.
    pub name: String,
    /// Where the study is in its life cycle.
    pub state: StudyState,
    /// Work done and to do.
    pub progress: Progress,
    /// When the study was accepted (RFC 3339, UTC).
    pub created_at: String,
    /// When its first batch was claimed (RFC 3339, UTC).
    pub started_at: Option<String>,
    /// When it succeeded, failed or was cancelled (RFC 3339, UTC).
    pub finished_at: Option<String>,
    /// Why it failed, for a person.
    pub error: Option<String>,
    /// Whether its outputs converged: the check of its pilot runs, `pending` until the server
    /// has run it (docs/physics.md §8).
    #[serde(default)]
    pub convergence: StudyConvergence,
    /// A target study's progress at its last checkpoint decided: the named indices'
    /// half-widths and the runs projected to the target (docs/statistics.md §4.3); absent for
    /// a fixed study and before the first checkpoint.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub target: Option<crate::study::TargetProgress>,
    /// The definition as submitted; left out of list pages unless `view=full` is asked.
    #[cfg_attr(feature = "openapi", schema(value_type = Option<crate::study::StudyDefinition>))]
    #[serde(default, skip_serializing_if = "serde_json::Value::is_null")]
    pub definition: serde_json::Value,
}

/// The body of `POST /v1/studies/{id}/extend`: the bigger study's phase sets, base rows, or
/// both (docs/statistics.md §4.4).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(deny_unknown_fields)]
pub struct StudyExtension {
    /// Phase sets R of the bigger study, at least the study's own (at most 1000).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[cfg_attr(feature = "openapi", schema(minimum = 1, maximum = 1000))]
    pub phase_sets: Option<u32>,
    /// Base rows N per phase set of the bigger study, at least the study's own (at most 2^24).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[cfg_attr(feature = "openapi", schema(minimum = 2, maximum = 16777216))]
    pub samples: Option<u32>,
}

/// One page of `GET /v1/studies`, newest first.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct StudyList {
    /// The studies of this page.
    pub studies: Vec<StudyStatus>,
    /// Pass as `page_token` to get the next page; absent on the last page.
    pub next_page_token: Option<String>,
}

/// How much of each study a page of `GET /v1/studies` shows (its `view` parameter).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(rename_all = "snake_case")]
pub enum ListView {
    /// Without definitions (the default).
    Summary,
    /// With each study's definition.
    Full,
}

/// The answer of `GET /v1/studies/{id}/results`: a sensitivity study's results, or a speed
/// study's (whose `kind` is `speed_sweep`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(untagged)]
pub enum ResultsDocument {
    /// Grouped Sobol' indices per output (`vbi-worker study` on an analytic or `vbi` model).
    Sensitivity(Box<crate::study::StudyResults>),
    /// Outputs over the grid of speeds and bridge frequencies, with their maxima and ridges.
    SpeedSweep(Box<crate::sweep::results::SweepResults>),
}

/// A worker asks for a batch (`POST /v1/leases`).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(deny_unknown_fields)]
pub struct LeaseRequest {
    /// A name the worker chose for itself, unique among workers (host, process, thread).
    pub worker: String,
}

/// The request header that carries a lease's secret on every request after the lease
/// (heartbeat, result, failure, release): only the worker the batch was leased to knows it.
pub const LEASE_SECRET_HEADER: &str = "Lease-Secret";

/// The secret of one lease: random, 128 bits as 32 lowercase hex digits, drawn by the server at
/// each claim and returned only to the worker that claimed the batch. Requests about the batch
/// must carry it ([`LEASE_SECRET_HEADER`]), so another holder of the worker role cannot
/// heartbeat, hand in, fail or release a batch it does not hold (docs/service.md §3.3).
///
/// Its `Debug` form hides the value, so a lease can be logged without leaking it.
#[derive(Clone, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(transparent)]
pub struct LeaseSecret(String);

impl LeaseSecret {
    /// Wraps a secret as received (a header, a database column).
    pub fn new(secret: impl Into<String>) -> LeaseSecret {
        LeaseSecret(secret.into())
    }

    /// The secret's text, to send or store.
    pub fn as_str(&self) -> &str {
        &self.0
    }

    /// Whether `other` is this secret, in time that depends only on the lengths (a wrong guess
    /// learns nothing from the answer's timing).
    pub fn matches(&self, other: &str) -> bool {
        let (a, b) = (self.0.as_bytes(), other.as_bytes());
        a.len() == b.len() && a.iter().zip(b).fold(0u8, |acc, (x, y)| acc | (x ^ y)) == 0
    }
}

impl std::fmt::Debug for LeaseSecret {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("LeaseSecret(..)")
    }
}

/// A batch leased to a worker: everything it needs to compute it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct Lease {
    /// The batch's id, used in the heartbeat and result URLs.
    pub batch_id: i64,
    /// The study the batch belongs to.
    pub study_id: Uuid,
    /// Fencing token: only requests carrying the current attempt are accepted.
    pub attempt: u32,
    /// The lease's secret, to send back in the `Lease-Secret` header of every request about
    /// this batch.
    #[cfg_attr(feature = "openapi", schema(value_type = String))]
    pub secret: LeaseSecret,
    /// Rows of one phase set to compute.
    pub spec: BatchSpec,
    /// Seconds until the lease expires unless a heartbeat extends it (s).
    pub lease_seconds: f64,
    /// The study's definition as submitted; the worker regenerates the batch's inputs from it.
    #[cfg_attr(feature = "openapi", schema(value_type = crate::study::StudyDefinition))]
    pub definition: serde_json::Value,
}

/// A worker says it is still computing a batch (`POST /v1/batches/{id}/heartbeat`).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(deny_unknown_fields)]
pub struct Heartbeat {
    /// The attempt of the lease being extended.
    pub attempt: u32,
    /// Model runs of this batch computed so far.
    pub runs_done: u64,
}

/// The server's answer to a heartbeat.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct HeartbeatAnswer {
    /// The study was cancelled or failed: stop and give the batch up.
    pub cancel_requested: bool,
    /// Seconds the lease now has left (s).
    pub lease_seconds: f64,
}

/// A worker hands in a computed batch (`POST /v1/batches/{id}/result`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(deny_unknown_fields)]
pub struct ResultSubmission {
    /// The attempt of the lease the result was computed under.
    pub attempt: u32,
    /// The outputs of every run of the batch.
    pub output: BatchOutput,
}

/// The server's acknowledgement of a committed result.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct ResultAck {
    /// True when this exact result had already been committed (a retried submission).
    pub duplicate: bool,
}

/// A worker reports that it could not compute a batch (`POST /v1/batches/{id}/failure`).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(deny_unknown_fields)]
pub struct FailureReport {
    /// The attempt of the lease that failed.
    pub attempt: u32,
    /// What went wrong, for a person; becomes the study's error if the batch fails for good.
    pub message: String,
}

/// A worker gives a batch back without counting a failure (`POST /v1/batches/{id}/release`),
/// e.g. on SIGTERM or when told to cancel.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(deny_unknown_fields)]
pub struct Release {
    /// The attempt of the lease given up.
    pub attempt: u32,
}

/// Most results, heartbeats or lease requests one exchange may carry, each.
pub const MAX_EXCHANGE_ITEMS: usize = 256;

/// One round trip of a worker process with many threads (`POST /v1/exchanges`): the results
/// its threads finished, the heartbeats they owe and the threads that want a batch, in one
/// request instead of one each, so the server's cost per batch falls with the number of
/// threads behind a request (docs/service.md §3.11). Each item is fenced and answered alone,
/// exactly as its own route would answer it.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(deny_unknown_fields)]
pub struct Exchange {
    /// Results handed in, as `POST /v1/batches/{id}/result` would take them (at most 256).
    #[serde(default)]
    pub results: Vec<HandIn>,
    /// Leases extended, as `POST /v1/batches/{id}/heartbeat` would take them (at most 256).
    #[serde(default)]
    pub heartbeats: Vec<ExchangeHeartbeat>,
    /// Worker names (one per thread) that each want one batch, as `POST /v1/leases` would
    /// take them: distinct, 1 to 200 characters, none of them control characters (at most
    /// 256).
    #[serde(default)]
    pub leases: Vec<String>,
}

/// One result of an [`Exchange`]: the fenced body of `POST /v1/batches/{id}/result` with its
/// batch and its lease's secret.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(deny_unknown_fields)]
pub struct HandIn {
    /// The batch.
    pub batch_id: i64,
    /// The lease's secret (the `Lease-Secret` of the single route).
    #[cfg_attr(feature = "openapi", schema(value_type = String))]
    pub secret: LeaseSecret,
    /// The attempt of the lease the result was computed under.
    pub attempt: u32,
    /// The outputs of every run of the batch.
    pub output: BatchOutput,
}

/// One heartbeat of an [`Exchange`]: the fenced body of `POST /v1/batches/{id}/heartbeat` with
/// its batch and its lease's secret.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(deny_unknown_fields)]
pub struct ExchangeHeartbeat {
    /// The batch.
    pub batch_id: i64,
    /// The lease's secret.
    #[cfg_attr(feature = "openapi", schema(value_type = String))]
    pub secret: LeaseSecret,
    /// The attempt of the lease being extended.
    pub attempt: u32,
    /// Model runs of this batch computed so far.
    pub runs_done: u64,
}

/// The answer to an [`Exchange`]: one entry per item asked, in the order asked.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct ExchangeAnswer {
    /// What became of each result.
    pub results: Vec<HandInOutcome>,
    /// What became of each heartbeat.
    pub heartbeats: Vec<HeartbeatOutcome>,
    /// What each worker name got.
    pub leases: Vec<LeaseOutcome>,
}

/// What became of one result of an exchange.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct HandInOutcome {
    /// The batch.
    pub batch_id: i64,
    /// The acknowledgement, when the result was committed (or held for the quorum).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ack: Option<ResultAck>,
    /// The refusal the single route would have answered, when it was not.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub problem: Option<Problem>,
}

/// What became of one heartbeat of an exchange.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct HeartbeatOutcome {
    /// The batch.
    pub batch_id: i64,
    /// The answer, when the lease was extended.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub answer: Option<HeartbeatAnswer>,
    /// The refusal the single route would have answered, when it was not.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub problem: Option<Problem>,
}

/// What one worker name of an exchange got: a lease, a refusal, or neither (no work now).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct LeaseOutcome {
    /// The worker name asked for.
    pub worker: String,
    /// The batch leased to it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub lease: Option<Lease>,
    /// The refusal the single route would have answered (a quarantined worker, one holding
    /// its most leases).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub problem: Option<Problem>,
}

/// A worker as the server has seen it (`GET /v1/workers`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct WorkerStatus {
    /// The name the worker gave itself.
    pub worker: String,
    /// Its last lease, heartbeat or result (RFC 3339, UTC).
    pub last_seen: String,
    /// Batches whose results it handed in.
    pub batches_done: u64,
    /// Runs it handed in per second over the recent window (runs/s).
    pub runs_per_second: f64,
    /// Why its leases are refused: values that differed from the server's recomputation.
    /// Absent while it is trusted.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub quarantined: Option<String>,
}

/// The answer of `GET /v1/workers`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct WorkerList {
    /// The workers seen, most recently seen first: one page of them (`page_size`).
    pub workers: Vec<WorkerStatus>,
    /// The `page_token` of the next page; absent on the last page.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub next_page_token: Option<String>,
}

/// An RFC 9457 problem document (`application/problem+json`), the body of every error.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct Problem {
    /// A stable URI reference naming the kind of problem (`/problems/invalid-document`); the
    /// server answers a page describing it at that address.
    #[serde(rename = "type")]
    pub kind: String,
    /// A short summary of the kind of problem.
    pub title: String,
    /// The HTTP status code.
    pub status: u16,
    /// What went wrong in this occurrence, naming the field and what is allowed.
    pub detail: String,
    /// Every field error at once (empty for problems that are not about a document's fields).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub errors: Vec<FieldError>,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn state_names_round_trip_and_match_serde() {
        for state in StudyState::ALL {
            assert_eq!(StudyState::parse(state.as_str()), Some(state));
            let json = serde_json::to_string(&state).unwrap();
            assert_eq!(json, format!("\"{}\"", state.as_str()));
        }
        assert_eq!(StudyState::parse("done"), None);
        let unfinished: Vec<StudyState> = StudyState::ALL
            .into_iter()
            .filter(|s| !s.is_finished())
            .collect();
        assert_eq!(unfinished, StudyState::UNFINISHED);
    }

    #[test]
    fn problem_serialises_type_and_omits_empty_errors() {
        let p = Problem {
            kind: "/problems/not-found".into(),
            title: "Not found".into(),
            status: 404,
            detail: "no study 1".into(),
            errors: vec![],
        };
        let v = serde_json::to_value(&p).unwrap();
        assert_eq!(v["type"], "/problems/not-found");
        assert!(v.get("errors").is_none());
    }

    #[test]
    fn lease_secrets_compare_exactly_and_stay_out_of_debug() {
        let s = LeaseSecret::new("0123456789abcdef0123456789abcdef");
        assert!(s.matches("0123456789abcdef0123456789abcdef"));
        assert!(!s.matches("0123456789abcdef0123456789abcdee"));
        assert!(!s.matches("0123456789abcdef"));
        assert!(!s.matches(""));
        assert!(!format!("{s:?}").contains("0123"));
        assert_eq!(
            serde_json::to_string(&s).unwrap(),
            "\"0123456789abcdef0123456789abcdef\""
        );
    }

    #[test]
    fn submissions_refuse_unknown_fields() {
        let err = serde_json::from_str::<Heartbeat>(r#"{"attempt":1,"runs_done":0,"x":1}"#);
        assert!(err.is_err());
    }
}
