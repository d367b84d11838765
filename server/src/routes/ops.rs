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

#[cfg(test)]
mod tests {
    //! Readiness needs the store itself: a database that refuses writes is made by setting the
    //! writer connection read-only, which no request can do.

    use crate::settings::config::Config;
    use crate::store::{Store, StoreError};
    use axum::body::Body;
    use axum::http::{header, Request, StatusCode};
    use clap::Parser;
    use tower::ServiceExt;

    #[tokio::test]
    async fn healthz_is_not_ready_when_the_database_refuses_writes() {
        let dir = tempfile::tempdir().unwrap();
        let db = dir.path().join("vbi.sqlite");
        let config =
            Config::try_parse_from(["vbi-server", "--database", db.to_str().unwrap()]).unwrap();
        let store = Store::open(&config.database, config.synchronous).unwrap();
        let state =
            super::AppState::new(&config, store, "127.0.0.1:8080".parse().unwrap()).unwrap();
        let router = crate::routes::router(state.clone());
        let get = |path: &str| {
            let request = Request::get(path)
                .header(header::HOST, "127.0.0.1:8080")
                .body(Body::empty())
                .unwrap();
            router.clone().oneshot(request)
        };
        assert_eq!(get("/healthz").await.unwrap().status(), StatusCode::OK);
        // What a file that became read-only does: reads work, every write is refused.
        state
            .store
            .writer
            .write(|c| {
                c.execute_batch("PRAGMA query_only = ON")
                    .map_err(StoreError::from)
            })
            .await
            .unwrap();
        assert_eq!(
            get("/v1/studies").await.unwrap().status(),
            StatusCode::OK,
            "reads still work"
        );
        let a = get("/healthz").await.unwrap();
        assert_eq!(a.status(), StatusCode::SERVICE_UNAVAILABLE);
        assert_eq!(
            a.headers()[header::CONTENT_TYPE],
            "application/problem+json"
        );
        let body = axum::body::to_bytes(a.into_body(), usize::MAX)
            .await
            .unwrap();
        let p: serde_json::Value = serde_json::from_slice(&body).unwrap();
        assert_eq!(p["status"], 503);
        assert!(
            p["detail"].as_str().unwrap().contains("cannot be written"),
            "{p}"
        );
    }
}
