//! Operations: the workers seen, health and metrics.

use super::state::AppState;
use crate::problem::{ApiError, ProblemKind};
use crate::queue::{self, views};
use crate::time::now_ms;
use axum::extract::State;
use axum::http::header;
use axum::response::IntoResponse;
use axum::Json;
use vbi_shared::api::{Problem, WorkerList};

/// Every worker seen: last contact, batches done, recent rate.
#[utoipa::path(get, path = "/v1/workers", tag = "operations",
    responses((status = 200, body = WorkerList)))]
pub async fn workers(State(state): State<AppState>) -> Result<Json<WorkerList>, ApiError> {
    let list = state
        .store
        .readers
        .read(|c| views::workers(c, now_ms()))
        .await?;
    Ok(Json(list))
}

/// Readiness: `{"status": "ok"}` while the database takes writes (probed with a real write,
/// committed), else 503.
#[utoipa::path(get, path = "/healthz", tag = "operations",
    responses((status = 200, description = "The server answers and its database takes writes"),
              (status = 503, body = Problem, content_type = "application/problem+json",
               description = "The database cannot be written")))]
pub async fn healthz(State(state): State<AppState>) -> Result<impl IntoResponse, ApiError> {
    if let Err(e) = queue::probe_write(&state.store).await {
        tracing::error!(error = %e, "health probe: the database cannot be written");
        return Err(ApiError::new(
            ProblemKind::NotReady,
            format!("the database cannot be written: {e}"),
        ));
    }
    Ok(Json(serde_json::json!({"status": "ok"})))
}

/// Counters and queue gauges in the Prometheus text format.
#[utoipa::path(get, path = "/metrics", tag = "operations",
    responses((status = 200, description = "Prometheus text exposition format", content_type = "text/plain")))]
pub async fn metrics(State(state): State<AppState>) -> Result<impl IntoResponse, ApiError> {
    let scrape = state
        .store
        .readers
        .read(|c| views::scrape(c, now_ms()))
        .await?;
    Ok((
        [(header::CONTENT_TYPE, "text/plain; version=0.0.4")],
        state.metrics.render(&scrape),
    ))
}
