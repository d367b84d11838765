//! The worker side: lease a batch, heartbeat, hand in its result, report a failure, or give
//! it back. Every request after the lease is fenced by the lease's attempt and secret
//! ([`Fenced`]), and each calls the lease service once.

use super::fenced::Fenced;
use super::parse::{body, json};
use super::state::AppState;
use crate::problem::ApiError;
use crate::queue::Claimed;
use crate::settings::Leasing;
use axum::body::Bytes;
use axum::extract::rejection::{BytesRejection, QueryRejection};
use axum::extract::{Query, State};
use axum::http::StatusCode;
use axum::response::{IntoResponse, Response};
use axum::Json;
use serde::Deserialize;
use std::sync::Arc;
use std::time::Duration;
use vbi_shared::api::{
    FailureReport, Heartbeat, HeartbeatAnswer, Lease, LeaseRequest, Problem, Release, ResultAck,
    ResultSubmission,
};
use vbi_shared::validation::ValidationErrors;

/// Longest worker name (characters).
const MAX_WORKER_CHARS: usize = 200;

/// Why `name` cannot be a worker's name, if it cannot: 1 to 200 characters, none of them
/// control characters.
pub(super) fn bad_worker_name(name: &str) -> Option<String> {
    let chars = name.chars().count();
    (!(1..=MAX_WORKER_CHARS).contains(&chars) || name.chars().any(char::is_control)).then(|| {
        format!("must be 1 to {MAX_WORKER_CHARS} characters, none of them control characters")
    })
}

/// The OpenAPI description of the `Lease-Secret` header.
const SECRET_DOC: &str = "The lease's `secret` from the lease answer";

/// Query of `POST /v1/leases`.
#[derive(Debug, Deserialize, utoipa::IntoParams)]
#[into_params(parameter_in = Query)]
#[serde(deny_unknown_fields)]
pub struct LeaseQuery {
    /// Seconds the server may hold the request while no batch is leasable: it answers as soon
    /// as one is (`200`), or with `204` once this has passed. From 0 (the default: answer at
    /// once) to the server's `--max-lease-wait-seconds` (30 s unless configured).
    #[param(value_type = Option<f64>, minimum = 0)]
    wait: Option<String>,
}

/// The `wait` of a lease request, checked against the server's bound: 400 naming `wait` with
/// the allowed range otherwise (docs/service.md §3.3).
pub(super) fn lease_wait(
    query: Result<Query<LeaseQuery>, QueryRejection>,
    most: f64,
) -> Result<Duration, ApiError> {
    let Query(q) = query.map_err(|e| ApiError::bad_parameter("query", e.body_text()))?;
    let Some(text) = q.wait else {
        return Ok(Duration::ZERO);
    };
    text.trim()
        .parse::<f64>()
        .ok()
        .filter(|s| (0.0..=most).contains(s))
        .and_then(|s| Duration::try_from_secs_f64(s).ok())
        .ok_or_else(|| {
            ApiError::bad_parameter(
                "wait",
                format!("must be a number of seconds in [0, {most}] (this server's --max-lease-wait-seconds)"),
            )
        })
}

/// Leases the next batch (fair across studies, in order within one); `204` when none. With
/// `wait`, a long poll: the request is held until a batch is leasable, answered at once when
/// one is submitted, released or requeued, or `204` when `wait` has passed (or the server is
/// stopping). At most `--max-lease-waiters` requests wait at once; beyond them, `wait` is
/// ignored.
#[utoipa::path(post, path = "/v1/leases", tag = "workers", request_body = LeaseRequest,
    params(LeaseQuery),
    responses((status = 200, body = Lease), (status = 204, description = "No work now (or none within `wait`)"),
              (status = 400, body = Problem, content_type = "application/problem+json", description = "Malformed JSON or a bad parameter (e.g. `wait` out of range)"),
              (status = 403, body = Problem, content_type = "application/problem+json", description = "Quarantined worker, or the wrong token"),
              (status = 413, body = Problem, content_type = "application/problem+json", description = "Body over the route's limit"),
              (status = 415, body = Problem, content_type = "application/problem+json", description = "Not `Content-Type: application/json`"),
              (status = 422, body = Problem, content_type = "application/problem+json", description = "A field out of range, named")),
    security(("bearer" = [])))]
pub async fn lease(
    State(state): State<AppState>,
    query: Result<Query<LeaseQuery>, QueryRejection>,
    raw: Result<Bytes, BytesRejection>,
) -> Result<Response, ApiError> {
    let wait = lease_wait(query, state.limits.max_lease_wait_seconds)?;
    let limit = state.limits.max_control_body_bytes as usize;
    let request: LeaseRequest = json(&body(raw, limit)?, "lease request")?;
    if let Some(message) = bad_worker_name(&request.worker) {
        return Err(ApiError::bad_parameter("worker", message));
    }
    let leases = &state.leases;
    let deadline = tokio::time::Instant::now() + wait;
    // Held only while this request waits; none left: answered at once.
    let permit = if wait.is_zero() {
        None
    } else {
        state.gates.lease_waits.clone().try_acquire_owned().ok()
    };
    let claimed = loop {
        // Taken before the claim, so work that appears between the claim and the wait wakes it.
        let ticket = leases.events().next_work();
        let claimed = leases.claim_for(&request.worker).await?;
        if claimed.is_some() || permit.is_none() {
            break claimed;
        }
        tokio::select! {
            _ = ticket => {}
            _ = tokio::time::sleep_until(deadline) => break None,
            _ = leases.events().draining() => break None,
        }
    };
    drop(permit);
    let Some(c) = claimed else {
        return Ok(StatusCode::NO_CONTENT.into_response());
    };
    let definition = serde_json::from_str(&c.definition).map_err(ApiError::internal)?;
    Ok(Json(lease_answer(c, definition, leases.leasing())).into_response())
}

/// The answer of a claim: the batch, its fence, and the study's definition (parsed).
pub(super) fn lease_answer(c: Claimed, definition: serde_json::Value, leasing: Leasing) -> Lease {
    Lease {
        batch_id: c.batch_id,
        study_id: c.study_id,
        attempt: c.attempt,
        secret: c.secret,
        spec: c.spec,
        lease_seconds: leasing.lease_seconds(),
        definition,
    }
}

/// Extends a lease; the answer says whether the study wants the batch stopped.
#[utoipa::path(post, path = "/v1/batches/{id}/heartbeat", tag = "workers", request_body = Heartbeat,
    params(("id" = i64, Path, description = "Batch id"),
           ("Lease-Secret" = String, Header, description = SECRET_DOC)),
    responses((status = 200, body = HeartbeatAnswer),
              (status = 400, body = Problem, content_type = "application/problem+json", description = "Malformed JSON or a bad parameter"),
              (status = 404, body = Problem, content_type = "application/problem+json", description = "No such batch"),
              (status = 409, body = Problem, content_type = "application/problem+json", description = "Stale attempt, expired lease, or a `Lease-Secret` that is not the lease's"),
              (status = 413, body = Problem, content_type = "application/problem+json", description = "Body over the route's limit"),
              (status = 415, body = Problem, content_type = "application/problem+json", description = "Not `Content-Type: application/json`"),
              (status = 422, body = Problem, content_type = "application/problem+json", description = "A field out of range, named")),
    security(("bearer" = [])))]
pub async fn heartbeat(
    State(state): State<AppState>,
    fenced: Fenced<Heartbeat>,
) -> Result<Json<HeartbeatAnswer>, ApiError> {
    let Fenced {
        batch,
        secret,
        body: beat,
    } = fenced;
    let leases = &state.leases;
    let answer = leases
        .heartbeat(batch, beat.attempt, secret, beat.runs_done)
        .await?;
    Ok(Json(HeartbeatAnswer {
        cancel_requested: answer.cancel_requested,
        lease_seconds: leases.leasing().lease_seconds(),
    }))
}

/// Hands in a batch's outputs; answered once committed. A repeat of a committed result is
/// acknowledged (`duplicate`), another result for the same attempt refused (422), a result of
/// an expired or superseded lease refused (409).
#[utoipa::path(post, path = "/v1/batches/{id}/result", tag = "workers", request_body = ResultSubmission,
    params(("id" = i64, Path, description = "Batch id"),
           ("Lease-Secret" = String, Header, description = SECRET_DOC)),
    responses((status = 200, body = ResultAck),
              (status = 400, body = Problem, content_type = "application/problem+json", description = "Malformed JSON or a bad parameter"),
              (status = 403, body = Problem, content_type = "application/problem+json", description = "Quarantined worker, or the wrong token"),
              (status = 404, body = Problem, content_type = "application/problem+json", description = "No such batch"),
              (status = 409, body = Problem, content_type = "application/problem+json", description = "Stale attempt, expired lease, or a `Lease-Secret` that is not the lease's"),
              (status = 413, body = Problem, content_type = "application/problem+json", description = "Body over the route's limit"),
              (status = 415, body = Problem, content_type = "application/problem+json", description = "Not `Content-Type: application/json`"),
              (status = 422, body = Problem, content_type = "application/problem+json", description = "Wrong shape, a different result for a committed attempt, or values that differ from the server's recomputation")),
    security(("bearer" = [])))]
pub async fn result(
    State(state): State<AppState>,
    fenced: Fenced<ResultSubmission>,
) -> Result<Json<ResultAck>, ApiError> {
    let Fenced {
        batch,
        secret,
        body: ResultSubmission { attempt, output },
    } = fenced;
    let committed = state
        .leases
        .hand_in(batch, attempt, secret, Arc::new(output), true)
        .await?;
    Ok(Json(ResultAck {
        duplicate: committed.duplicate,
    }))
}

/// Reports that a batch could not be computed; it is retried, and after `max_attempts` its
/// study fails with this message.
#[utoipa::path(post, path = "/v1/batches/{id}/failure", tag = "workers", request_body = FailureReport,
    params(("id" = i64, Path, description = "Batch id"),
           ("Lease-Secret" = String, Header, description = SECRET_DOC)),
    responses((status = 204, description = "Recorded"),
              (status = 400, body = Problem, content_type = "application/problem+json", description = "Malformed JSON or a bad parameter"),
              (status = 404, body = Problem, content_type = "application/problem+json", description = "No such batch"),
              (status = 409, body = Problem, content_type = "application/problem+json", description = "Stale attempt, expired lease, or a `Lease-Secret` that is not the lease's"),
              (status = 413, body = Problem, content_type = "application/problem+json", description = "Body over the route's limit"),
              (status = 415, body = Problem, content_type = "application/problem+json", description = "Not `Content-Type: application/json`"),
              (status = 422, body = Problem, content_type = "application/problem+json", description = "A field out of range, named")),
    security(("bearer" = [])))]
pub async fn failure(
    State(state): State<AppState>,
    fenced: Fenced<FailureReport>,
) -> Result<StatusCode, ApiError> {
    let Fenced {
        batch,
        secret,
        body: FailureReport { attempt, message },
    } = fenced;
    let most = state.limits.max_failure_message_chars as usize;
    if message.chars().count() > most {
        return Err(ApiError::invalid(
            "failure report",
            ValidationErrors::single("message", format!("must be at most {most} characters")),
        ));
    }
    state.leases.fail(batch, attempt, secret, message).await?;
    Ok(StatusCode::NO_CONTENT)
}

/// Gives a leased batch back without counting a failure (worker stopping, or cancelled).
#[utoipa::path(post, path = "/v1/batches/{id}/release", tag = "workers", request_body = Release,
    params(("id" = i64, Path, description = "Batch id"),
           ("Lease-Secret" = String, Header, description = SECRET_DOC)),
    responses((status = 204, description = "Released"),
              (status = 400, body = Problem, content_type = "application/problem+json", description = "Malformed JSON or a bad parameter"),
              (status = 404, body = Problem, content_type = "application/problem+json", description = "No such batch"),
              (status = 409, body = Problem, content_type = "application/problem+json", description = "Stale attempt, expired lease, or a `Lease-Secret` that is not the lease's"),
              (status = 413, body = Problem, content_type = "application/problem+json", description = "Body over the route's limit"),
              (status = 415, body = Problem, content_type = "application/problem+json", description = "Not `Content-Type: application/json`"),
              (status = 422, body = Problem, content_type = "application/problem+json", description = "A field out of range, named")),
    security(("bearer" = [])))]
pub async fn release(
    State(state): State<AppState>,
    fenced: Fenced<Release>,
) -> Result<StatusCode, ApiError> {
    let Fenced {
        batch,
        secret,
        body: release,
    } = fenced;
    state.leases.release(batch, release.attempt, secret).await?;
    Ok(StatusCode::NO_CONTENT)
}
