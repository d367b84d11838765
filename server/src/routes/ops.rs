//! Operations: the workers seen, health and metrics.

use super::parse::{NoQuery, StrictQuery};
use super::state::AppState;
use crate::problem::{ApiError, ProblemKind};
use crate::queue::{self, views};
use crate::time::now_ms;
use axum::extract::State;
use axum::http::header;
use axum::response::IntoResponse;
use axum::Json;
use serde::Deserialize;
use vbi_shared::api::{Problem, WorkerList};

/// Default and largest page of `GET /v1/workers`.
const WORKER_PAGE: (usize, usize) = (100, 1000);

/// Query of `GET /v1/workers`.
#[derive(Debug, Deserialize, utoipa::IntoParams)]
#[into_params(parameter_in = Query)]
#[serde(deny_unknown_fields)]
pub struct WorkersQuery {
    /// Workers per page (1 to 1000, default 100).
    #[param(value_type = Option<u32>, minimum = 1, maximum = 1000)]
    page_size: Option<String>,
    /// The `next_page_token` of the previous page.
    page_token: Option<String>,
}

/// The workers seen, most recently seen first, a page at a time: last contact, batches done,
/// recent rate.
#[utoipa::path(get, path = "/v1/workers", tag = "operations", params(WorkersQuery),
    responses((status = 200, body = WorkerList),
              (status = 400, body = Problem, content_type = "application/problem+json")))]
pub async fn workers(
    State(state): State<AppState>,
    StrictQuery(q): StrictQuery<WorkersQuery>,
) -> Result<Json<WorkerList>, ApiError> {
    let limit = match &q.page_size {
        None => WORKER_PAGE.0,
        Some(s) => s
            .parse::<usize>()
            .ok()
            .filter(|n| (1..=WORKER_PAGE.1).contains(n))
            .ok_or_else(|| {
                ApiError::bad_parameter(
                    "page_size",
                    format!("must be an integer in [1, {}]", WORKER_PAGE.1),
                )
            })?,
    };
    let after = match &q.page_token {
        None => None,
        Some(t) => Some(views::WorkerCursor::parse(t).ok_or_else(|| {
            ApiError::bad_parameter(
                "page_token",
                "must be a next_page_token from a previous page",
            )
        })?),
    };
    let list = state
        .store
        .readers
        .read(move |c| views::workers(c, now_ms(), after.as_ref(), limit))
        .await?;
    Ok(Json(list))
}

/// Readiness: `{"status": "ok"}` while the database takes writes (probed with a real write,
/// committed), else 503.
#[utoipa::path(get, path = "/healthz", tag = "operations",
    responses((status = 200, description = "The server answers and its database takes writes"),
              (status = 503, body = Problem, content_type = "application/problem+json",
               description = "The database cannot be written")))]
pub async fn healthz(
    State(state): State<AppState>,
    _: StrictQuery<NoQuery>,
) -> Result<impl IntoResponse, ApiError> {
    if let Err(e) = queue::probe_write(&state.store).await {
        tracing::error!(error = %e, "health probe: the database cannot be written");
        return Err(ApiError::new(
            ProblemKind::NotReady,
            format!("the database cannot be written: {e}"),
        )
        .retry_after(super::problems::RETRY_NOT_READY_SECONDS));
    }
    Ok(Json(serde_json::json!({"status": "ok"})))
}

/// Counters and queue gauges in the Prometheus text format.
#[utoipa::path(get, path = "/metrics", tag = "operations",
    responses((status = 200, description = "Prometheus text exposition format", content_type = "text/plain")))]
pub async fn metrics(
    State(state): State<AppState>,
    _: StrictQuery<NoQuery>,
) -> Result<impl IntoResponse, ApiError> {
    let scrape = state
        .store
        .readers
        .read(|c| views::scrape(c, now_ms()))
        .await?;
    let mut text = state.metrics.render(&scrape);
    // Long polls waiting now: the permits of the waiters' gate that are taken.
    let waiting = (state.limits.max_lease_waiters as usize)
        .saturating_sub(state.gates.lease_waits.available_permits());
    text.push_str(&format!(
        "# HELP vbi_lease_waiters Lease requests waiting for work (long polls).\n\
         # TYPE vbi_lease_waiters gauge\nvbi_lease_waiters {waiting}\n"
    ));
    Ok(([(header::CONTENT_TYPE, "text/plain; version=0.0.4")], text))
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

    /// A router on a fresh database with `flags`, and its state.
    fn app(dir: &tempfile::TempDir, flags: &[&str]) -> (axum::Router, super::AppState) {
        let db = dir.path().join("vbi.sqlite");
        let mut argv = vec!["vbi-server", "--database", db.to_str().unwrap()];
        argv.extend(flags);
        let config = Config::try_parse_from(argv).unwrap();
        let store = Store::open(&config.database, config.synchronous).unwrap();
        let state =
            super::AppState::new(&config, store, "127.0.0.1:8080".parse().unwrap()).unwrap();
        (crate::routes::router(state.clone()), state)
    }

    async fn send(
        router: &axum::Router,
        request: Request<Body>,
    ) -> (StatusCode, Option<String>, serde_json::Value) {
        let a = router.clone().oneshot(request).await.unwrap();
        let (status, retry) = (
            a.status(),
            a.headers()
                .get(header::RETRY_AFTER)
                .map(|v| v.to_str().unwrap().to_string()),
        );
        let body = axum::body::to_bytes(a.into_body(), usize::MAX)
            .await
            .unwrap();
        (
            status,
            retry,
            serde_json::from_slice(&body).unwrap_or_default(),
        )
    }

    /// What a file that became read-only does to the server: reads work, every write fails.
    async fn refuse_writes(state: &super::AppState) {
        state
            .store
            .writer
            .write(|c| {
                c.execute_batch("PRAGMA query_only = ON")
                    .map_err(StoreError::from)
            })
            .await
            .unwrap();
    }

    fn submission() -> Request<Body> {
        let study = r#"{"name": "t", "model": {"kind": "ishigami"}, "samples": 4096,
                        "phase_sets": 1, "sampler": "sobol", "seed": 1}"#;
        Request::post("/v1/studies")
            .header(header::HOST, "127.0.0.1:8080")
            .header(header::CONTENT_TYPE, "application/json")
            .body(Body::from(study))
            .unwrap()
    }

    #[tokio::test]
    async fn a_full_disk_or_a_read_only_file_refuses_writes_as_not_ready_with_retry_after() {
        let dir = tempfile::tempdir().unwrap();
        // One batch per row: 4 096 batches, more than the file's free pages hold.
        let (router, state) = app(&dir, &["--rows-per-batch", "1"]);
        // A full disk: the file may grow no further.
        state
            .store
            .writer
            .write(|c| {
                let pages: i64 = c.query_row("PRAGMA page_count", [], |r| r.get(0))?;
                c.execute_batch(&format!("PRAGMA max_page_count = {pages}"))
                    .map_err(StoreError::from)
            })
            .await
            .unwrap();
        let (status, retry, p) = send(&router, submission()).await;
        assert_eq!(status, StatusCode::SERVICE_UNAVAILABLE, "{p}");
        assert_eq!(p["type"], "/problems/not-ready");
        assert!(retry.is_some(), "Retry-After");
        // A read-only file: reads work, writes are not-ready, not internal errors.
        let dir = tempfile::tempdir().unwrap();
        let (router, state) = app(&dir, &[]);
        refuse_writes(&state).await;
        let (status, retry, p) = send(&router, submission()).await;
        assert_eq!(status, StatusCode::SERVICE_UNAVAILABLE, "{p}");
        assert_eq!(p["type"], "/problems/not-ready");
        assert_eq!(retry.as_deref(), Some("5"));
    }

    #[tokio::test]
    async fn healthz_is_not_ready_when_the_database_refuses_writes() {
        let dir = tempfile::tempdir().unwrap();
        let (router, state) = app(&dir, &[]);
        let get = |path: &str| {
            let request = Request::get(path)
                .header(header::HOST, "127.0.0.1:8080")
                .body(Body::empty())
                .unwrap();
            router.clone().oneshot(request)
        };
        assert_eq!(get("/healthz").await.unwrap().status(), StatusCode::OK);
        // What a file that became read-only does: reads work, every write is refused.
        refuse_writes(&state).await;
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
