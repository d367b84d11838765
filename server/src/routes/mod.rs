//! The HTTP API under `/v1`, plus `/healthz`, `/metrics` and `/openapi.json`.

pub(crate) mod auth;
mod dashboard;
mod docs;
mod fenced;
pub(crate) mod guard;
mod ops;
mod plots;
mod problems;
mod simulations;
pub(crate) mod state;
mod studies;
mod work;

use crate::problem::{ApiError, ProblemKind};
use auth::Role;
use axum::body::Bytes;
use axum::extract::rejection::BytesRejection;
use axum::extract::{DefaultBodyLimit, Request, State};
use axum::http::StatusCode;
use axum::middleware::{self, Next};
use axum::response::Response;
use axum::routing::{get, post};
use axum::Router;
use serde::de::DeserializeOwned;
use state::AppState;
use utoipa::OpenApi;

/// The OpenAPI document of the API, generated from the handlers and wire types.
#[derive(OpenApi)]
#[openapi(
    info(title = "vbi", description = "Distributed Monte Carlo studies of vehicle-bridge \
          interaction: submit studies, lease their batches, read grouped Sobol' indices."),
    paths(
        studies::submit, studies::list, studies::get_one, studies::results, studies::export,
        studies::cancel, simulations::simulate,
        plots::list, plots::svg,
        studies::delete, work::lease, work::heartbeat, work::result, work::failure,
        work::release, ops::workers, ops::healthz, ops::metrics,
        docs::openapi, docs::page, docs::schema, docs::problem
    ),
    components(schemas(
        vbi_shared::api::StudyStatus, vbi_shared::api::StudyList, vbi_shared::api::StudyState,
        vbi_shared::api::Progress, vbi_shared::api::BatchCounts, vbi_shared::api::LeaseRequest,
        vbi_shared::api::Lease, vbi_shared::api::Heartbeat, vbi_shared::api::HeartbeatAnswer,
        vbi_shared::api::ResultSubmission, vbi_shared::api::ResultAck,
        vbi_shared::api::FailureReport, vbi_shared::api::Release,
        vbi_shared::api::WorkerStatus, vbi_shared::api::WorkerList, vbi_shared::api::Problem,
        vbi_shared::api::ResultsDocument, vbi_shared::api::ListView,
        vbi_shared::study::StudyDefinition, vbi_shared::study::SalibExport,
        vbi_shared::physics::RunSummary, vbi_shared::physics::recorder::TimeHistory
    )),
    modifiers(&BearerAuth)
)]
pub struct ApiDoc;

/// Declares the bearer-token scheme the client and worker routes use.
struct BearerAuth;

impl utoipa::Modify for BearerAuth {
    fn modify(&self, openapi: &mut utoipa::openapi::OpenApi) {
        use utoipa::openapi::security::{HttpAuthScheme, HttpBuilder, SecurityScheme};
        let components = openapi.components.get_or_insert_with(Default::default);
        components.add_security_scheme(
            "bearer",
            SecurityScheme::Http(HttpBuilder::new().scheme(HttpAuthScheme::Bearer).build()),
        );
    }
}

/// The whole router.
pub fn router(state: AppState) -> Router {
    let limits = state.limits;
    let client_json = Router::new()
        .route("/v1/studies", post(studies::submit))
        .route("/v1/simulations", post(simulations::simulate))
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

async fn not_found() -> ApiError {
    ApiError::not_found("no such route; see /openapi.json")
}

async fn method_not_allowed() -> ApiError {
    ApiError::new(
        ProblemKind::MethodNotAllowed,
        "this route does not take that method; see /openapi.json",
    )
}

/// The body of a request, or 413 when over the route's limit.
fn body(body: Result<Bytes, BytesRejection>, limit: usize) -> Result<Bytes, ApiError> {
    body.map_err(|rejection| {
        if rejection.status() == StatusCode::PAYLOAD_TOO_LARGE {
            ApiError::too_large(limit)
        } else {
            ApiError::malformed(rejection.body_text())
        }
    })
}

/// Parses a JSON body into `T`: 400 when it is not JSON, 422 naming the field otherwise.
fn json<T: DeserializeOwned>(bytes: &[u8], what: &str) -> Result<T, ApiError> {
    let value: serde_json::Value = serde_json::from_slice(bytes)
        .map_err(|e| ApiError::malformed(format!("the body is not valid JSON: {e}")))?;
    vbi_shared::validation::from_value(&value, "").map_err(|e| ApiError::invalid(what, e))
}

/// Parses an id from a path segment (404 when it is not one).
fn path_id<T: std::str::FromStr>(text: &str, what: &str) -> Result<T, ApiError> {
    text.parse()
        .map_err(|_| ApiError::not_found(format!("no {what} {text:?}")))
}

#[cfg(test)]
mod tests;
