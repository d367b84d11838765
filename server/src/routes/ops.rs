//! Operations: the workers seen, health, metrics and the OpenAPI document.

use crate::problem::ApiError;
use crate::state::AppState;
use crate::time::now_ms;
use crate::views;
use axum::extract::State;
use axum::http::header;
use axum::response::IntoResponse;
use axum::Json;
use utoipa::OpenApi;
use vbi_shared::api::WorkerList;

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

/// Liveness and database readability: `{"status": "ok"}`.
#[utoipa::path(get, path = "/healthz", tag = "operations",
    responses((status = 200, description = "The server answers and its database is readable")))]
pub async fn healthz(State(state): State<AppState>) -> Result<impl IntoResponse, ApiError> {
    state
        .store
        .readers
        .read(|c| {
            c.query_row("SELECT 1", [], |r| r.get::<_, i64>(0))
                .map_err(crate::store::StoreError::from)
        })
        .await?;
    Ok(Json(serde_json::json!({"status": "ok"})))
}

/// Counters and queue gauges in the Prometheus text format.
#[utoipa::path(get, path = "/metrics", tag = "operations",
    responses((status = 200, description = "Prometheus text exposition format", content_type = "text/plain")))]
pub async fn metrics(State(state): State<AppState>) -> Result<impl IntoResponse, ApiError> {
    let gauges = state
        .store
        .readers
        .read(|c| views::gauges(c, now_ms()))
        .await?;
    Ok((
        [(header::CONTENT_TYPE, "text/plain; version=0.0.4")],
        state.metrics.render(&gauges),
    ))
}

/// The OpenAPI document of this API.
pub async fn openapi() -> impl IntoResponse {
    Json(super::ApiDoc::openapi())
}
