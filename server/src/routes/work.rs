//! The worker side: lease a batch, heartbeat, hand in its result, report a failure, or give
//! it back. Every request after the lease is fenced by the lease's attempt.

use super::{body, json, path_id};
use crate::limits::log_text;
use crate::problem::ApiError;
use crate::queue::{self, QueueError};
use crate::state::AppState;
use crate::time::now_ms;
use axum::body::Bytes;
use axum::extract::rejection::{BytesRejection, QueryRejection};
use axum::extract::{FromRequest, Path, Query, Request, State};
use axum::http::{HeaderMap, StatusCode};
use axum::response::{IntoResponse, Response};
use axum::Json;
use serde::Deserialize;
use std::sync::Arc;
use std::time::Duration;
use vbi_shared::api::{
    FailureReport, Heartbeat, HeartbeatAnswer, Lease, LeaseRequest, LeaseSecret, Problem, Release,
    ResultAck, ResultSubmission, LEASE_SECRET_HEADER,
};
use vbi_shared::validation::ValidationErrors;

/// Longest worker name (characters).
const MAX_WORKER_CHARS: usize = 200;

/// The body limit of the small worker requests (lease, heartbeat, release).
fn control_limit(state: &AppState) -> usize {
    state.limits.max_control_body_bytes as usize
}

/// The lease secret a request about batch `id` carries, checked against the batch's lease
/// before the request's body is read (so a sender that does not hold the lease gets nothing
/// parsed, recomputed or logged): 400 when the header is missing or not text, 404 for no such
/// batch, 409 naming `Lease-Secret` when it is not the lease's secret (docs/service.md §3.3).
async fn holder(state: &AppState, id: i64, headers: &HeaderMap) -> Result<LeaseSecret, ApiError> {
    let secret = headers
        .get(LEASE_SECRET_HEADER)
        .and_then(|v| v.to_str().ok())
        .map(str::trim)
        .filter(|s| !s.is_empty())
        .ok_or_else(|| {
            ApiError::bad_parameter(
                LEASE_SECRET_HEADER,
                "required: the secret the lease answer gave for this batch",
            )
        })?;
    let secret = LeaseSecret::new(secret);
    let given = secret.clone();
    state
        .store
        .readers
        .read(move |c| queue::check_holder(c, id, given.as_str()))
        .await?;
    Ok(secret)
}

/// The body of a request whose lease was checked, read only now, up to `limit` bytes.
async fn body_after_check(
    state: &AppState,
    request: Request,
    limit: usize,
) -> Result<Bytes, ApiError> {
    body(Bytes::from_request(request, state).await, limit)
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
fn lease_wait(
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
    let request: LeaseRequest = json(&body(raw, control_limit(&state))?, "lease request")?;
    let chars = request.worker.chars().count();
    if !(1..=MAX_WORKER_CHARS).contains(&chars) || request.worker.chars().any(char::is_control) {
        return Err(ApiError::bad_parameter(
            "worker",
            format!("must be 1 to {MAX_WORKER_CHARS} characters, none of them control characters"),
        ));
    }
    let name = request.worker.clone();
    let quarantined = state
        .store
        .readers
        .read(move |c| crate::verify::quarantine_reason(c, &name))
        .await?;
    if let Some(reason) = quarantined {
        return Err(crate::verify::quarantined(&request.worker, &reason));
    }
    let deadline = tokio::time::Instant::now() + wait;
    // Held only while this request waits; none left: answered at once.
    let permit = if wait.is_zero() {
        None
    } else {
        state.gates.lease_waits.clone().try_acquire_owned().ok()
    };
    let leasing = state.leasing;
    let claimed = loop {
        // Taken before the claim, so work that appears between the claim and the wait wakes it.
        let ticket = state.events.next_work();
        let worker = request.worker.clone();
        let claimed = state
            .store
            .writer
            .write(move |c| queue::claim(c, &worker, now_ms(), leasing))
            .await?;
        if claimed.is_some() || permit.is_none() {
            break claimed;
        }
        tokio::select! {
            _ = ticket => {}
            _ = tokio::time::sleep_until(deadline) => break None,
            _ = state.events.draining() => break None,
        }
    };
    drop(permit);
    let Some(c) = claimed else {
        return Ok(StatusCode::NO_CONTENT.into_response());
    };
    state.metrics.inc(&state.metrics.leases);
    tracing::debug!(study = %c.study_id, batch = c.batch_id, attempt = c.attempt, "leased");
    let definition = serde_json::from_str(&c.definition).map_err(ApiError::internal)?;
    Ok(Json(Lease {
        batch_id: c.batch_id,
        study_id: c.study_id,
        attempt: c.attempt,
        secret: c.secret,
        spec: c.spec,
        lease_seconds: leasing.lease_ms as f64 / 1000.0,
        definition,
    })
    .into_response())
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
    Path(id): Path<String>,
    request: Request,
) -> Result<Json<HeartbeatAnswer>, ApiError> {
    let id: i64 = path_id(&id, "batch")?;
    let secret = holder(&state, id, request.headers()).await?;
    let raw = body_after_check(&state, request, control_limit(&state)).await?;
    let beat: Heartbeat = json(&raw, "heartbeat")?;
    let leasing = state.leasing;
    let answer = state
        .store
        .writer
        .write(move |c| {
            let (attempt, runs) = (beat.attempt, beat.runs_done);
            queue::heartbeat(c, id, attempt, secret.as_str(), runs, now_ms(), leasing)
        })
        .await?;
    state.metrics.inc(&state.metrics.heartbeats);
    Ok(Json(HeartbeatAnswer {
        cancel_requested: answer.cancel_requested,
        lease_seconds: leasing.lease_ms as f64 / 1000.0,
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
    Path(id): Path<String>,
    request: Request,
) -> Result<Json<ResultAck>, ApiError> {
    let id: i64 = path_id(&id, "batch")?;
    let secret = match holder(&state, id, request.headers()).await {
        Ok(secret) => secret,
        Err(e) => {
            // A late or foreign hand-in refused before its body is read is a refused result
            // all the same.
            if e.status() == axum::http::StatusCode::CONFLICT {
                state.metrics.inc(&state.metrics.results_refused);
                tracing::warn!(batch = id, "result refused: not the lease's secret");
            }
            return Err(e);
        }
    };
    let bytes = body_after_check(&state, request, state.max_result_bytes).await?;
    let submission: ResultSubmission = serde_json::from_slice(&bytes).or_else(|_| {
        // The slow path, only to name the bad field.
        json::<ResultSubmission>(&bytes, "result")
    })?;
    let submission = Arc::new(submission);
    crate::verify::before_commit(&state, id, &secret, &submission).await?;
    let committed = state
        .store
        .writer
        .write(move |c| {
            let (attempt, output) = (submission.attempt, &submission.output);
            queue::commit_result(c, id, attempt, secret.as_str(), output, now_ms())
        })
        .await;
    let committed = match committed {
        Ok(c) => c,
        Err(e @ (QueueError::Conflict(_) | QueueError::Invalid(_) | QueueError::NotHolder(_))) => {
            state.metrics.inc(&state.metrics.results_refused);
            tracing::warn!(batch = id, error = %e, "result refused");
            return Err(e.into());
        }
        Err(e) => return Err(e.into()),
    };
    if committed.duplicate {
        state.metrics.inc(&state.metrics.results_duplicate);
    } else {
        state.metrics.inc(&state.metrics.results);
    }
    if committed.study_complete {
        state.events.study_complete();
    }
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
    Path(id): Path<String>,
    request: Request,
) -> Result<StatusCode, ApiError> {
    let id: i64 = path_id(&id, "batch")?;
    let secret = holder(&state, id, request.headers()).await?;
    let limit = state.limits.max_failure_body_bytes as usize;
    let report: FailureReport = json(
        &body_after_check(&state, request, limit).await?,
        "failure report",
    )?;
    let most = state.limits.max_failure_message_chars as usize;
    if report.message.chars().count() > most {
        return Err(ApiError::invalid(
            "failure report",
            ValidationErrors::single("message", format!("must be at most {most} characters")),
        ));
    }
    let leasing = state.leasing;
    let FailureReport { attempt, message } = report;
    let logged = log_text(&message);
    state
        .store
        .writer
        .write(move |c| {
            queue::report_failure(c, id, attempt, secret.as_str(), &message, now_ms(), leasing)
        })
        .await?;
    // Logged only once the fence accepted it, bounded and escaped.
    tracing::warn!(batch = id, attempt, error = %logged, "batch failed");
    state.metrics.inc(&state.metrics.failures);
    state.events.work_available();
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
    Path(id): Path<String>,
    request: Request,
) -> Result<StatusCode, ApiError> {
    let id: i64 = path_id(&id, "batch")?;
    let secret = holder(&state, id, request.headers()).await?;
    let raw = body_after_check(&state, request, control_limit(&state)).await?;
    let release: Release = json(&raw, "release")?;
    state
        .store
        .writer
        .write(move |c| queue::release(c, id, release.attempt, secret.as_str(), now_ms()))
        .await?;
    state.events.work_available();
    Ok(StatusCode::NO_CONTENT)
}
