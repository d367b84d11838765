//! Studies: submit (validated whole before anything is queued), list, read, results, cancel,
//! delete.

use super::{body, path_id};
use crate::problem::ApiError;
use crate::queue::{self, NewStudy, Submitted};
use crate::state::AppState;
use crate::time::now_ms;
use crate::views;
use crate::{aggregate, checks};
use axum::body::Bytes;
use axum::extract::rejection::{BytesRejection, QueryRejection};
use axum::extract::{Path, Query, State};
use axum::http::{header, HeaderMap, StatusCode};
use axum::response::{IntoResponse, Response};
use axum::Json;
use serde::Deserialize;
use std::sync::Arc;
use uuid::Uuid;
use vbi_shared::api::{ListView, Problem, ResultsDocument, StudyList, StudyState, StudyStatus};
use vbi_shared::convergence::{PublishedResults, StudyConvergence};
use vbi_shared::study::{SalibExport, Study, StudyDefinition};
use vbi_shared::validation::ValidationErrors;

/// Longest `Idempotency-Key` accepted (characters).
const MAX_KEY_LEN: usize = 255;
/// Default and largest page of `GET /v1/studies`.
const PAGE: (usize, usize) = (50, 500);

/// Submits a study definition (the document `vbi-worker study` takes). Validated whole:
/// nothing is queued unless every field is right. Honours `Idempotency-Key`.
#[utoipa::path(post, path = "/v1/studies", tag = "studies",
    request_body(content = StudyDefinition, description = "A study definition", content_type = "application/json"),
    params(("Idempotency-Key" = Option<String>, Header, description = "Retrying with a key seen before and the same body (as JSON) queues nothing and answers 201 with the current status of the study first submitted under it (not a copy of the first answer); another body under the same key is refused (422)")),
    responses(
        (status = 201, body = StudyStatus, description = "Queued; `Location` names it"),
        (status = 400, body = Problem, content_type = "application/problem+json"),
        (status = 413, body = Problem, content_type = "application/problem+json"),
        (status = 422, body = Problem, content_type = "application/problem+json", description = "Invalid fields, all listed; or an Idempotency-Key reused with another body"),
        (status = 429, body = Problem, content_type = "application/problem+json", description = "Too many unfinished studies; see `Retry-After`"),
    ),
    security(("bearer" = [])))]
pub async fn submit(
    State(state): State<AppState>,
    headers: HeaderMap,
    raw: Result<Bytes, BytesRejection>,
) -> Result<Response, ApiError> {
    let answer = accept(&state, &headers, raw).await;
    if answer.is_err() {
        state.metrics.inc(&state.metrics.studies_rejected);
    }
    answer
}

async fn accept(
    state: &AppState,
    headers: &HeaderMap,
    raw: Result<Bytes, BytesRejection>,
) -> Result<Response, ApiError> {
    let bytes = body(raw, state.max_body_bytes)?;
    let key = idempotency_key(headers)?;
    let text = std::str::from_utf8(&bytes)
        .map_err(|e| ApiError::malformed(format!("the body is not UTF-8: {e}")))?
        .to_string();
    let sizing = state.sizing;
    let max_work = state.limits.max_study_work;
    // Validation and planning are CPU work: keep them off the async threads.
    let prepared = tokio::task::spawn_blocking(move || prepare(&text, key, sizing, max_work))
        .await
        .map_err(ApiError::internal)?;
    let (new, study) = prepared?;
    let now = now_ms();
    let most = i64::from(state.limits.max_pending_studies);
    let submitted = state
        .store
        .writer
        .write(move |c| {
            let replay = match &new.idempotency_key {
                Some(key) => c
                    .prepare_cached(
                        "SELECT EXISTS (SELECT 1 FROM studies WHERE idempotency_key = ?1)",
                    )?
                    .query_row([key], |r| r.get(0))?,
                None => false,
            };
            let [a, b, d] = StudyState::UNFINISHED.map(StudyState::as_str);
            let open: i64 = c
                .prepare_cached("SELECT COUNT(*) FROM studies WHERE state IN (?1, ?2, ?3)")?
                .query_row([a, b, d], |r| r.get(0))?;
            if open >= most && !replay {
                return Ok(Err(open));
            }
            queue::submit(c, &new, now).map(Ok)
        })
        .await?;
    let submitted = match submitted {
        Ok(submitted) => submitted,
        Err(open) => {
            state.metrics.inc(&state.metrics.studies_rejected);
            return Ok(too_many_studies(open, most));
        }
    };
    let id = match submitted {
        Submitted::Created(id) => {
            state.studies.insert(id, study.into());
            state.metrics.inc(&state.metrics.studies_submitted);
            state.events.work_available();
            state.events.check_wanted();
            tracing::info!(study = %id, "study queued");
            id
        }
        Submitted::Replayed(id) => id,
    };
    let status = state
        .store
        .readers
        .read(move |c| views::study(c, id, now_ms()))
        .await?;
    Ok((
        StatusCode::CREATED,
        [(header::LOCATION, format!("/v1/studies/{id}"))],
        Json(status),
    )
        .into_response())
}

/// 429 with `Retry-After`: too many unfinished studies.
fn too_many_studies(open: i64, most: i64) -> Response {
    let e = ApiError::new(
        StatusCode::TOO_MANY_REQUESTS,
        "too-many-studies",
        "Too many unfinished studies",
        format!(
            "{open} studies are unfinished, the most allowed at once is {most} \
             (--max-pending-studies): wait for some to finish, or cancel some"
        ),
    );
    ([(header::RETRY_AFTER, "10")], e).into_response()
}

/// Parses, validates, bounds and plans a submitted definition.
fn prepare(
    text: &str,
    idempotency_key: Option<String>,
    sizing: crate::sizing::BatchSizing,
    max_work: f64,
) -> Result<(NewStudy, Study), ApiError> {
    // Malformed JSON is a 400; valid JSON with a duplicate key or a bad field is a 422.
    serde_json::from_str::<serde::de::IgnoredAny>(text)
        .map_err(|e| ApiError::malformed(format!("the body is not valid JSON: {e}")))?;
    let study = Study::from_json_slice(text.as_bytes())
        .map_err(|e| ApiError::invalid("study definition", e))?;
    let work = study.work() as f64;
    if work > max_work {
        return Err(ApiError::invalid(
            "study definition",
            ValidationErrors::single(
                // The field that sets the number of runs, by the study's kind.
                if study.speed_sweep().is_some() {
                    "model.speed.count"
                } else {
                    "samples"
                },
                format!(
                    "the study takes {} runs x {:.3e} work units per run = {work:.3e}, over the \
                     server's limit of {max_work:.3e} (--max-study-work: runs x time steps x \
                     modes x road harmonics): lower samples or phase_sets (a speed sweep: \
                     model.speed.count, model.bridge_frequency.count or model.realisations), \
                     bridge.modes or road.frequencies, or split it into several studies",
                    study.total_runs(),
                    study.work_per_run() as f64
                ),
            ),
        ));
    }
    let rows = sizing.rows(&study);
    let batches = study.plan(rows);
    let new = NewStudy {
        id: Uuid::now_v7(),
        name: study.definition().name.clone(),
        definition: text.to_string(),
        runs_per_row: study.runs_per_row(),
        values_per_row: u64::from(study.runs_per_row()) * study.output_names().len() as u64,
        runs_total: study.total_runs(),
        idempotency_key,
        batches,
    };
    Ok((new, study))
}

fn idempotency_key(headers: &HeaderMap) -> Result<Option<String>, ApiError> {
    let Some(value) = headers.get("idempotency-key") else {
        return Ok(None);
    };
    let key = value
        .to_str()
        .ok()
        .filter(|k| !k.is_empty() && k.len() <= MAX_KEY_LEN)
        .ok_or_else(|| {
            ApiError::bad_parameter(
                "Idempotency-Key",
                format!("must be 1 to {MAX_KEY_LEN} visible ASCII characters"),
            )
        })?;
    Ok(Some(key.to_string()))
}

/// Query of `GET /v1/studies`.
#[derive(Debug, Deserialize, utoipa::IntoParams)]
#[into_params(parameter_in = Query)]
pub struct ListQuery {
    /// Only studies in this state.
    #[param(value_type = Option<StudyState>)]
    state: Option<String>,
    /// Studies per page (1 to 500, default 50).
    #[param(value_type = Option<u32>, minimum = 1, maximum = 500)]
    page_size: Option<String>,
    /// The `next_page_token` of the previous page.
    page_token: Option<String>,
    /// `summary` (default: without definitions) or `full` (with each study's definition).
    #[param(value_type = Option<ListView>)]
    view: Option<String>,
}

/// Lists studies, newest first, optionally of one state, a page at a time.
#[utoipa::path(get, path = "/v1/studies", tag = "studies", params(ListQuery),
    responses((status = 200, body = StudyList),
              (status = 400, body = Problem, content_type = "application/problem+json")))]
pub async fn list(
    State(state): State<AppState>,
    query: Result<Query<ListQuery>, QueryRejection>,
) -> Result<Json<StudyList>, ApiError> {
    let Query(q) = query.map_err(|e| ApiError::bad_parameter("query", e.body_text()))?;
    let filter = match &q.state {
        None => None,
        Some(s) => Some(StudyState::parse(s).ok_or_else(|| {
            ApiError::bad_parameter(
                "state",
                "must be one of pending, running, cancelling, succeeded, failed, cancelled",
            )
        })?),
    };
    let limit = match &q.page_size {
        None => PAGE.0,
        Some(s) => s
            .parse::<usize>()
            .ok()
            .filter(|n| (1..=PAGE.1).contains(n))
            .ok_or_else(|| {
                ApiError::bad_parameter(
                    "page_size",
                    format!("must be an integer in [1, {}]", PAGE.1),
                )
            })?,
    };
    let after = match &q.page_token {
        None => None,
        Some(t) => Some(Uuid::parse_str(t).map_err(|_| {
            ApiError::bad_parameter(
                "page_token",
                "must be a next_page_token from a previous page",
            )
        })?),
    };
    let full = match q.view.as_deref() {
        None | Some("summary") => false,
        Some("full") => true,
        Some(_) => return Err(ApiError::bad_parameter("view", "must be summary or full")),
    };
    let mut page = state
        .store
        .readers
        .read(move |c| views::list(c, filter, after, limit, now_ms()))
        .await?;
    if !full {
        for study in &mut page.studies {
            study.definition = serde_json::Value::Null;
        }
    }
    Ok(Json(page))
}

/// A study: state, progress (batches, runs, rate, ETA, workers), timestamps, error.
#[utoipa::path(get, path = "/v1/studies/{id}", tag = "studies",
    params(("id" = Uuid, Path, description = "Study id")),
    responses((status = 200, body = StudyStatus),
              (status = 404, body = Problem, content_type = "application/problem+json")))]
pub async fn get_one(
    State(state): State<AppState>,
    Path(id): Path<String>,
) -> Result<Json<StudyStatus>, ApiError> {
    let id: Uuid = path_id(&id, "study")?;
    let status = state
        .store
        .readers
        .read(move |c| views::study(c, id, now_ms()))
        .await?;
    Ok(Json(status))
}

/// The results document (the one `vbi-worker study` prints); while the study runs, the
/// phase sets complete so far, marked `partial`.
#[utoipa::path(get, path = "/v1/studies/{id}/results", tag = "studies",
    params(("id" = Uuid, Path, description = "Study id")),
    responses((status = 200, body = ResultsDocument, description = "The results document of a sensitivity or a speed study"),
              (status = 404, body = Problem, content_type = "application/problem+json")))]
pub async fn results(
    State(state): State<AppState>,
    Path(id): Path<String>,
) -> Result<Response, ApiError> {
    let id: Uuid = path_id(&id, "study")?;
    let text = results_text(&state, id).await?;
    Ok((
        [(header::CONTENT_TYPE, "application/json")],
        text.as_str().to_owned(),
    )
        .into_response())
}

/// A study's results document as served (JSON text): the stored one once it succeeded, else
/// its partial results. Partial results are computed once per version of the done batches,
/// off the async threads; concurrent readers of one version wait for the same computation
/// (docs/service.md §3.5).
pub(super) async fn results_text(state: &AppState, id: Uuid) -> Result<Arc<String>, ApiError> {
    let head = state
        .store
        .readers
        .read(move |c| views::results_head(c, id))
        .await?;
    if let Some(text) = head.results {
        return Ok(Arc::new(text));
    }
    let slot = state.results.slot(id, head.version);
    let text = slot
        .get_or_try_init(|| async {
            let outputs = state
                .store
                .readers
                .read(move |c| views::outputs(c, id))
                .await?;
            let st = state.clone();
            let definition = head.definition;
            let convergence = match &head.convergence {
                Some(text) => checks::parse(text)?,
                None => StudyConvergence::Pending,
            };
            tokio::task::spawn_blocking(move || {
                st.metrics.inc(&st.metrics.partial_aggregations);
                let partial = aggregate::partial(&st, id, &definition, &outputs)?;
                serde_json::to_string(&PublishedResults {
                    results: &partial,
                    convergence: &convergence,
                })
                .map(Arc::new)
                .map_err(ApiError::internal)
            })
            .await
            .map_err(ApiError::internal)?
        })
        .await?;
    Ok(text.clone())
}

/// Cancels a study: queued batches at once, leased ones on their next heartbeat.
#[utoipa::path(post, path = "/v1/studies/{id}/cancel", tag = "studies",
    params(("id" = Uuid, Path, description = "Study id")),
    responses((status = 200, body = StudyStatus),
              (status = 404, body = Problem, content_type = "application/problem+json"),
              (status = 409, body = Problem, content_type = "application/problem+json", description = "Already finished")),
    security(("bearer" = [])))]
pub async fn cancel(
    State(state): State<AppState>,
    Path(id): Path<String>,
) -> Result<Json<StudyStatus>, ApiError> {
    let id: Uuid = path_id(&id, "study")?;
    state
        .store
        .writer
        .write(move |c| queue::cancel(c, id, now_ms()))
        .await?;
    tracing::info!(study = %id, "study cancelled");
    let status = state
        .store
        .readers
        .read(move |c| views::study(c, id, now_ms()))
        .await?;
    Ok(Json(status))
}

/// Deletes a finished study with its batches and results.
#[utoipa::path(delete, path = "/v1/studies/{id}", tag = "studies",
    params(("id" = Uuid, Path, description = "Study id")),
    responses((status = 204, description = "Deleted"),
              (status = 404, body = Problem, content_type = "application/problem+json"),
              (status = 409, body = Problem, content_type = "application/problem+json", description = "Not finished")),
    security(("bearer" = [])))]
pub async fn delete(
    State(state): State<AppState>,
    Path(id): Path<String>,
) -> Result<StatusCode, ApiError> {
    let id: Uuid = path_id(&id, "study")?;
    state
        .store
        .writer
        .write(move |c| queue::delete(c, id))
        .await?;
    state.studies.forget(id);
    state.results.forget(id);
    Ok(StatusCode::NO_CONTENT)
}

/// Query of `GET /v1/studies/{id}/export`.
#[derive(Debug, Deserialize, utoipa::IntoParams)]
#[into_params(parameter_in = Query)]
pub struct ExportQuery {
    /// `json` (default): the `SalibExport` document; `csv`: one line per run (phase_set, row,
    /// run label, the inputs and the outputs by name), numbers in their shortest exact form.
    #[param(inline, value_type = Option<crate::export::ExportFormat>)]
    format: Option<String>,
}

/// The design's inputs and outputs in SALib's layout (problem dictionary, and per complete
/// phase set X and each output's Y in SALib's row order), for re-analysis with SALib; as JSON
/// or CSV, gzip-compressed when `Accept-Encoding` allows it.
#[utoipa::path(get, path = "/v1/studies/{id}/export", tag = "studies",
    params(("id" = Uuid, Path, description = "Study id"), ExportQuery,
           ("Accept-Encoding" = Option<String>, Header, description = "`gzip` compresses the streamed body (`Content-Encoding: gzip`)")),
    responses((status = 200, description = "The SalibExport document (`format=json`) or its runs as CSV (`format=csv`), streamed a phase set at a time",
                content((SalibExport = "application/json"), (String = "text/csv"))),
              (status = 400, body = Problem, content_type = "application/problem+json", description = "An unknown `format`"),
              (status = 404, body = Problem, content_type = "application/problem+json"),
              (status = 409, body = Problem, content_type = "application/problem+json", description = "The study's outputs do not make an export")))]
pub async fn export(
    State(state): State<AppState>,
    Path(id): Path<String>,
    query: Result<Query<ExportQuery>, QueryRejection>,
    headers: HeaderMap,
) -> Result<Response, ApiError> {
    let id: Uuid = path_id(&id, "study")?;
    let Query(q) = query.map_err(|e| ApiError::bad_parameter("query", e.body_text()))?;
    let format = crate::export::ExportFormat::parse(q.format.as_deref())?;
    let definition = state
        .store
        .readers
        .read(move |c| views::definition(c, id))
        .await?;
    let study = state
        .study(id, &definition)
        .map_err(aggregate::ResultsError::Definition)?;
    let gzip = crate::export::accepts_gzip(&headers);
    // Streamed one phase set at a time (docs/service.md §2).
    let body = crate::export::body(state.clone(), id, study, format, gzip)?;
    let mut response = ([(header::CONTENT_TYPE, format.content_type())], body).into_response();
    let h = response.headers_mut();
    h.insert(
        header::VARY,
        header::HeaderValue::from_static("accept-encoding"),
    );
    if gzip {
        h.insert(
            header::CONTENT_ENCODING,
            header::HeaderValue::from_static("gzip"),
        );
    }
    Ok(response)
}
