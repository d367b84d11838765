//! The HTTP API under `/v1`, plus `/healthz`, `/metrics` and `/openapi.json`.

pub(crate) mod auth;
mod dashboard;
mod docs;
mod exchange;
mod fenced;
pub(crate) mod guard;
mod ops;
mod parse;
mod plans;
mod plots;
mod problems;
mod simulations;
pub(crate) mod state;
mod studies;
mod work;

use crate::problem::{ApiError, ProblemKind};
use auth::Role;
use axum::extract::{DefaultBodyLimit, Request, State};
use axum::http::header;
use axum::middleware::{self, Next};
use axum::response::Response;
use axum::routing::{get, post};
use axum::Router;
use state::AppState;

/// The whole router.
pub fn router(state: AppState) -> Router {
    let limits = state.limits;
    let client_json = Router::new()
        .route("/v1/studies", post(studies::submit))
        .route("/v1/simulations", post(simulations::simulate))
        .route("/v1/plans", post(plans::create))
        .route("/v1/studies/{id}/extend", post(studies::extend))
        .layer(DefaultBodyLimit::max(state.max_body_bytes))
        .route_layer(middleware::from_fn(guard::require_json));
    let client = Router::new()
        .route("/v1/studies/{id}/cancel", post(studies::cancel))
        .route("/v1/studies/{id}", axum::routing::delete(studies::delete))
        .merge(client_json)
        .route_layer(middleware::from_fn_with_state(
            state.clone(),
            require_client,
        ));
    let control = Router::new()
        .route("/v1/leases", post(work::lease))
        .route("/v1/batches/{id}/heartbeat", post(work::heartbeat))
        .route("/v1/batches/{id}/release", post(work::release))
        .layer(DefaultBodyLimit::max(
            limits.max_control_body_bytes as usize,
        ));
    let worker = Router::new()
        .route("/v1/batches/{id}/result", post(work::result))
        .layer(DefaultBodyLimit::max(state.max_result_bytes))
        .merge(
            Router::new()
                .route("/v1/batches/{id}/failure", post(work::failure))
                .layer(DefaultBodyLimit::max(
                    limits.max_failure_body_bytes as usize,
                )),
        )
        .merge(control)
        .merge(
            Router::new()
                .route("/v1/exchanges", post(exchange::exchange))
                .layer(DefaultBodyLimit::max(state.max_exchange_bytes)),
        )
        .route_layer(middleware::from_fn(guard::require_json))
        .route_layer(middleware::from_fn_with_state(
            state.clone(),
            require_worker,
        ));
    let read = Router::new()
        .route("/v1/studies", get(studies::list))
        .route("/v1/studies/{id}", get(studies::get_one))
        .route("/v1/studies/{id}/results", get(studies::results))
        .route("/v1/studies/{id}/export", get(studies::export))
        .route("/v1/studies/{id}/plots", get(plots::list))
        .route("/v1/studies/{id}/plots/{file}", get(plots::svg))
        .route("/v1/workers", get(ops::workers))
        .route("/metrics", get(ops::metrics))
        .route_layer(middleware::from_fn_with_state(
            state.clone(),
            require_reader,
        ));
    let open = Router::new()
        .route("/", get(dashboard::page))
        .route("/dashboard/app.js", get(dashboard::script))
        .route("/dashboard/style.css", get(dashboard::style))
        .route("/healthz", get(ops::healthz))
        .route("/openapi.json", get(docs::openapi))
        .route("/docs", get(docs::page))
        .route("/v1/schemas/{file}", get(docs::schema))
        .route("/problems/{slug}", get(docs::problem));
    client
        .merge(worker)
        .merge(read)
        .merge(open)
        .fallback(not_found)
        .method_not_allowed_fallback(method_not_allowed)
        .layer(middleware::from_fn(typed_errors))
        .layer(middleware::from_fn_with_state(
            state.guard.clone(),
            guard::browser_safety,
        ))
        .layer(middleware::from_fn_with_state(
            state.metrics.clone(),
            crate::metrics::track,
        ))
        .with_state(state)
}

async fn require_client(State(state): State<AppState>, request: Request, next: Next) -> Response {
    authorised(state, Role::Client, request, next).await
}

async fn require_reader(State(state): State<AppState>, request: Request, next: Next) -> Response {
    authorised(state, Role::Reader, request, next).await
}

async fn require_worker(State(state): State<AppState>, request: Request, next: Next) -> Response {
    authorised(state, Role::Worker, request, next).await
}

async fn authorised(state: AppState, role: Role, request: Request, next: Next) -> Response {
    match state.tokens.check(role, request.headers()) {
        Ok(()) => next.run(request).await,
        Err(e) => axum::response::IntoResponse::into_response(e),
    }
}

/// Every error answer is a problem document (docs/service.md §2): one a handler or an extractor
/// of the framework answered otherwise (plain text) is rewritten as the problem of its status,
/// its text kept as the detail.
async fn typed_errors(request: Request, next: Next) -> Response {
    let response = next.run(request).await;
    let status = response.status();
    let problem = response
        .headers()
        .get(header::CONTENT_TYPE)
        .is_some_and(|v| v.as_bytes().starts_with(b"application/problem+json"));
    if problem || !(status.is_client_error() || status.is_server_error()) {
        return response;
    }
    let text = axum::body::to_bytes(response.into_body(), 4096)
        .await
        .map(|b| String::from_utf8_lossy(&b).into_owned())
        .unwrap_or_default();
    let kind = match status.as_u16() {
        400 => ProblemKind::BadParameter,
        422 => ProblemKind::InvalidDocument,
        s => ProblemKind::ALL
            .into_iter()
            .find(|k| k.status().as_u16() == s)
            .unwrap_or(if status.is_client_error() {
                ProblemKind::BadParameter
            } else {
                ProblemKind::Internal
            }),
    };
    axum::response::IntoResponse::into_response(ApiError::new(kind, text))
}

async fn not_found() -> ApiError {
    ApiError::not_found("no such route; see /openapi.json")
}

async fn method_not_allowed() -> ApiError {
    ApiError::new(
        ProblemKind::MethodNotAllowed,
        "this route does not take that method; see /openapi.json",
    )
}
