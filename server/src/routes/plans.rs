//! `POST /v1/plans`: the best split of a run budget between base rows N and phase sets R
//! (docs/statistics.md §4.2), from a pilot study's results given in the body or from a
//! finished study on this server; the answer is the plan document `vbi-worker plan` prints.

use super::parse::{body, json};
use super::state::AppState;
use crate::problem::{ApiError, ProblemKind};
use crate::queue::views;
use axum::body::Bytes;
use axum::extract::rejection::BytesRejection;
use axum::extract::State;
use axum::Json;
use serde::Deserialize;
use uuid::Uuid;
use vbi_shared::api::Problem;
use vbi_shared::study::plan::{plan, Plan, PlanRequest};
use vbi_shared::study::StudyResults;
use vbi_shared::validation::{from_value, ValidationErrors};

/// The body of `POST /v1/plans`: the pilot (its results, or the id of a finished study on this
/// server: exactly one of the two) and what the plan is for.
#[derive(Debug, Deserialize, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
pub struct PlanBody {
    /// A pilot study's results document (`GET /v1/studies/{id}/results`, `vbi-worker study`):
    /// at least 2 phase sets, not partial.
    #[schema(value_type = Option<StudyResults>)]
    #[serde(default)]
    results: Option<serde_json::Value>,
    /// The id of a finished study on this server, used as the pilot.
    #[serde(default)]
    study: Option<Uuid>,
    /// Model runs to spend, at most.
    #[serde(default)]
    runs: Option<u64>,
    /// Largest honest half-width wanted for every S1 and ST of every output (index units), in
    /// (0, 1).
    #[serde(default)]
    #[schema(exclusive_minimum = 0.0, exclusive_maximum = 1.0)]
    half_width: Option<f64>,
    /// Fewest base rows per phase set, in [2, 2^24] (default 64).
    #[serde(default)]
    #[schema(minimum = 2, maximum = 16777216)]
    min_samples: Option<u32>,
}

/// The best split of a run budget (or the fewest runs for a target half-width) between base
/// rows and phase sets, from a pilot: its results in the body, or a finished study of this
/// server by id (docs/statistics.md §4.2). The same document `vbi-worker plan` prints.
#[utoipa::path(post, path = "/v1/plans", tag = "studies",
    request_body(content = PlanBody, description = "The pilot and the budget or target", content_type = "application/json"),
    responses(
        (status = 200, body = Plan, description = "The recommended split with its predicted half-widths"),
        (status = 400, body = Problem, content_type = "application/problem+json"),
        (status = 404, body = Problem, content_type = "application/problem+json", description = "No such study"),
        (status = 413, body = Problem, content_type = "application/problem+json"),
        (status = 422, body = Problem, content_type = "application/problem+json", description = "Invalid fields, each named with its allowed range; or a study that has not succeeded"),
    ),
    security(("bearer" = [])))]
pub async fn create(
    State(state): State<AppState>,
    raw: Result<Bytes, BytesRejection>,
) -> Result<Json<Plan>, ApiError> {
    let bytes = body(raw, state.max_body_bytes)?;
    let request: PlanBody = json(&bytes, "plan request")?;
    let pilot =
        match (request.results, request.study) {
            (Some(results), None) => from_value::<StudyResults>(&results, "results")
                .map_err(|e| ApiError::invalid("plan request", e))?,
            (None, Some(id)) => finished_results(&state, id).await?,
            _ => return Err(ApiError::invalid(
                "plan request",
                ValidationErrors::single(
                    "results",
                    "give exactly one pilot: `results` (a results document) or `study` (the id \
                     of a finished study on this server)",
                ),
            )),
        };
    let ask = PlanRequest {
        runs: request.runs,
        half_width: request.half_width,
        min_samples: request.min_samples,
    };
    // Planning is arithmetic on the pilot's per-set indices: microseconds, no blocking thread.
    plan(&pilot, &ask)
        .map(Json)
        .map_err(|e| ApiError::invalid("plan request", e))
}

/// The stored results of a study that succeeded; 404 for no such study, 422 naming `study`
/// for one that has not succeeded.
async fn finished_results(state: &AppState, id: Uuid) -> Result<StudyResults, ApiError> {
    let head = state
        .store
        .readers
        .read(move |c| views::results_head(c, id))
        .await?;
    let Some(text) = head.results else {
        return Err(ApiError::invalid(
            "plan request",
            ValidationErrors::single(
                "study",
                format!("study {id} has no results yet: plan from a study that succeeded"),
            ),
        ));
    };
    serde_json::from_str::<StudyResults>(&text).map_err(|_| {
        ApiError::new(
            ProblemKind::InvalidDocument,
            format!("study {id} is a speed sweep: it has no indices to plan"),
        )
        .naming("study", "must be a sensitivity study")
    })
}
