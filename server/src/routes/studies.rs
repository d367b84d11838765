//! Studies: submit (validated whole before anything is queued), list, read, results, cancel,
//! delete.

use super::parse::{body, path_id, NoQuery, Segments, StrictQuery};
use super::state::AppState;
use crate::problem::ApiError;
use crate::queue::views;
use crate::services::export::{self, ExportChoice, ExportFormat, ExportInputs};
use crate::time::now_ms;
use axum::body::Bytes;
use axum::extract::rejection::BytesRejection;
use axum::extract::State;
use axum::http::{header, HeaderMap, Method, StatusCode};
use axum::response::{IntoResponse, Response};
use axum::Json;
use serde::Deserialize;
use uuid::Uuid;
use vbi_shared::api::{
    ListView, Problem, ResultsDocument, StudyExtension, StudyList, StudyState, StudyStatus,
};
use vbi_shared::study::{SalibExport, StudyDefinition};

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
    let id = state.studies.submit(text, key).await?;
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

fn idempotency_key(headers: &HeaderMap) -> Result<Option<String>, ApiError> {
    let Some(value) = headers.get("idempotency-key") else {
        return Ok(None);
    };
    let key = value
        .to_str()
        .ok()
        .filter(|k| (1..=MAX_KEY_LEN).contains(&k.len()) && k.bytes().all(|b| b.is_ascii_graphic()))
        .ok_or_else(|| {
            ApiError::bad_parameter(
                "Idempotency-Key",
                format!("must be 1 to {MAX_KEY_LEN} visible ASCII characters (! to ~, no spaces)"),
            )
        })?;
    Ok(Some(key.to_string()))
}

/// Query of `GET /v1/studies`.
#[derive(Debug, Deserialize, utoipa::IntoParams)]
#[into_params(parameter_in = Query)]
#[serde(deny_unknown_fields)]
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
    StrictQuery(q): StrictQuery<ListQuery>,
) -> Result<Json<StudyList>, ApiError> {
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
    Segments(id): Segments<String>,
    _: StrictQuery<NoQuery>,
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
/// phase sets complete so far, marked `partial`, with an `Age` header: the whole seconds since
/// that document was computed, which may be an older version than the queue's while the
/// partial results' CPU budget is spent (docs/service.md §3.5).
#[utoipa::path(get, path = "/v1/studies/{id}/results", tag = "studies",
    params(("id" = Uuid, Path, description = "Study id")),
    responses((status = 200, body = ResultsDocument, description = "The results document of a sensitivity or a speed study",
               headers(("Age" = u64, description = "Partial results only: whole seconds since the document was computed (it says what it covers: runs_completed, phase_sets_complete, rows_done)"))),
              (status = 404, body = Problem, content_type = "application/problem+json")))]
pub async fn results(
    State(state): State<AppState>,
    Segments(id): Segments<String>,
    _: StrictQuery<NoQuery>,
) -> Result<Response, ApiError> {
    let id: Uuid = path_id(&id, "study")?;
    let served = state.results.text(id).await?;
    let mut response = (
        [(header::CONTENT_TYPE, "application/json")],
        served.text.as_str().to_owned(),
    )
        .into_response();
    if let Some(age) = served.age {
        response
            .headers_mut()
            .insert(header::AGE, header::HeaderValue::from(age.as_secs()));
    }
    Ok(response)
}

/// Extends a study: a new study of more phase sets and/or base rows that reuses every run the
/// study has done, whose results are those of the bigger study asked for from the start, bit
/// for bit (docs/statistics.md §4.4). A study still pending or running is cancelled, its done
/// runs carried over. Only a plain fixed sensitivity study can be extended.
#[utoipa::path(post, path = "/v1/studies/{id}/extend", tag = "studies",
    params(("id" = Uuid, Path, description = "Study id")),
    request_body(content = StudyExtension, description = "The bigger study's phase_sets and/or samples", content_type = "application/json"),
    responses(
        (status = 201, body = StudyStatus, description = "The new study, queued; `Location` names it"),
        (status = 400, body = Problem, content_type = "application/problem+json"),
        (status = 404, body = Problem, content_type = "application/problem+json"),
        (status = 422, body = Problem, content_type = "application/problem+json", description = "Invalid fields, each named with its allowed range; a study that cannot be extended"),
    ),
    security(("bearer" = [])))]
pub async fn extend(
    State(state): State<AppState>,
    Segments(id): Segments<String>,
    raw: Result<Bytes, BytesRejection>,
) -> Result<Response, ApiError> {
    let id: Uuid = path_id(&id, "study")?;
    let bytes = body(raw, state.max_body_bytes)?;
    let text = std::str::from_utf8(&bytes)
        .map_err(|e| ApiError::malformed(format!("the body is not UTF-8: {e}")))?
        .to_string();
    let new = state.studies.extend(id, text).await?;
    let status = state
        .store
        .readers
        .read(move |c| views::study(c, new, now_ms()))
        .await?;
    Ok((
        StatusCode::CREATED,
        [(header::LOCATION, format!("/v1/studies/{new}"))],
        Json(status),
    )
        .into_response())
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
    Segments(id): Segments<String>,
) -> Result<Json<StudyStatus>, ApiError> {
    let id: Uuid = path_id(&id, "study")?;
    state.studies.cancel(id).await?;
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
    Segments(id): Segments<String>,
) -> Result<StatusCode, ApiError> {
    let id: Uuid = path_id(&id, "study")?;
    state.studies.delete(id).await?;
    Ok(StatusCode::NO_CONTENT)
}

/// Query of `GET /v1/studies/{id}/export`.
#[derive(Debug, Deserialize, utoipa::IntoParams)]
#[into_params(parameter_in = Query)]
#[serde(deny_unknown_fields)]
pub struct ExportQuery {
    /// `json` (default): the `SalibExport` document; `csv`: one line per run (phase_set, row,
    /// run label, X's columns and the outputs by name), numbers in their shortest exact form.
    #[param(inline, value_type = Option<ExportFormat>)]
    format: Option<String>,
    /// `all` (default): every input of every run (Table IV: 711 a run, most of the export's
    /// size); `groups`: one column per group (a lone input as it is, the speed in m/s; a band
    /// the mean of its harmonics' probabilities u_k); `none`: the outputs alone, which with the
    /// problem is all SALib's `sobol.analyze` needs.
    #[param(inline, value_type = Option<ExportInputs>)]
    inputs: Option<String>,
}

/// The header of a `HEAD` answer that gives the export's size (bytes, before compression).
const SIZE_ESTIMATE: &str = "vbi-export-size-estimate";

/// The design's inputs and outputs in SALib's layout (problem dictionary, and per complete
/// phase set X and each output's Y in SALib's row order), for re-analysis with SALib; as JSON
/// or CSV, with every input, one per group or none, gzip-compressed when `Accept-Encoding`
/// allows it. `HEAD` answers the same headers and `Vbi-Export-Size-Estimate`, the body's size
/// before compression, from one phase set (the cost of one phase set, not of the export).
#[utoipa::path(get, path = "/v1/studies/{id}/export", tag = "studies",
    params(("id" = Uuid, Path, description = "Study id"), ExportQuery,
           ("Accept-Encoding" = Option<String>, Header, description = "`gzip` compresses the streamed body (`Content-Encoding: gzip`)")),
    responses((status = 200, description = "The SalibExport document (`format=json`) or its runs as CSV (`format=csv`), streamed a phase set at a time; to `HEAD`, no body and `Vbi-Export-Size-Estimate`",
                headers(("Vbi-Export-Size-Estimate" = u64, description = "To `HEAD` only: the body's size in bytes before compression, from its first complete phase set times the phase sets that have outputs (exact for one phase set)")),
                content((SalibExport = "application/json"), (String = "text/csv"))),
              (status = 400, body = Problem, content_type = "application/problem+json", description = "An unknown `format` or `inputs`"),
              (status = 404, body = Problem, content_type = "application/problem+json"),
              (status = 409, body = Problem, content_type = "application/problem+json", description = "The study's outputs do not make an export")))]
pub async fn export(
    State(state): State<AppState>,
    method: Method,
    Segments(id): Segments<String>,
    StrictQuery(q): StrictQuery<ExportQuery>,
    headers: HeaderMap,
) -> Result<Response, ApiError> {
    let id: Uuid = path_id(&id, "study")?;
    let choice = export_choice(q.format.as_deref(), q.inputs.as_deref())?;
    let definition = state
        .store
        .readers
        .read(move |c| views::definition(c, id))
        .await?;
    let study = state.results.study(id, &definition)?;
    let gzip = export::accepts_gzip(&headers);
    let mut response = if method == Method::HEAD {
        let readers = state.store.readers.clone();
        let size = tokio::task::spawn_blocking(move || {
            export::estimated_size(&readers, id, &study, choice)
        })
        .await
        .map_err(|e| ApiError::internal(e.to_string()))??;
        let mut response = (
            [(header::CONTENT_TYPE, choice.format.content_type())],
            export::head_body(),
        )
            .into_response();
        response
            .headers_mut()
            .insert(SIZE_ESTIMATE, header::HeaderValue::from(size));
        response
    } else {
        // Streamed one phase set at a time (docs/service.md §2).
        let body = export::body(state.store.readers.clone(), id, study, choice, gzip)?;
        ([(header::CONTENT_TYPE, choice.format.content_type())], body).into_response()
    };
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

/// The export a `format` and an `inputs` query value name (absent: JSON with every input); 400
/// naming the parameter and its allowed values.
fn export_choice(format: Option<&str>, inputs: Option<&str>) -> Result<ExportChoice, ApiError> {
    let format = ExportFormat::parse(format).ok_or_else(|| {
        ApiError::bad_parameter(
            "format",
            format!("must be json or csv, got {:?}", format.unwrap_or_default()),
        )
    })?;
    let inputs = ExportInputs::parse(inputs).ok_or_else(|| {
        ApiError::bad_parameter(
            "inputs",
            format!(
                "must be all, groups or none, got {:?}",
                inputs.unwrap_or_default()
            ),
        )
    })?;
    Ok(ExportChoice { format, inputs })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn unknown_formats_and_input_choices_are_bad_parameters() {
        let choice = export_choice(None, None).unwrap();
        assert_eq!(
            (choice.format, choice.inputs),
            (ExportFormat::Json, ExportInputs::All)
        );
        let choice = export_choice(Some("csv"), Some("none")).unwrap();
        assert_eq!(
            (choice.format, choice.inputs),
            (ExportFormat::Csv, ExportInputs::None)
        );
        for (format, inputs) in [(Some("xml"), None), (None, Some("some"))] {
            let e = export_choice(format, inputs).unwrap_err();
            assert_eq!(e.into_response().status(), 400);
        }
    }
}
