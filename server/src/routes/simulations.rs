//! One simulation, answered synchronously: `POST /v1/simulations` takes a scenario document (the
//! one `vbi-worker simulate` takes) and answers the run summary `vbi-worker simulate` prints.

use super::body;
use crate::problem::ApiError;
use crate::state::AppState;
use axum::body::Bytes;
use axum::extract::rejection::{BytesRejection, QueryRejection};
use axum::extract::{Query, State};
use axum::Json;
use serde::Deserialize;
use vbi_shared::api::Problem;
use vbi_shared::physics::{RoadInput, SimulationError, Simulator};
use vbi_shared::scenario::SimulationScenario;
use vbi_shared::validation::ValidationErrors;

/// Most time steps of a run whose time history is returned: a history holds a dozen numbers per
/// step, so this bounds one answer to a few tens of megabytes.
const MAX_HISTORY_STEPS: usize = 200_000;

/// Query parameters of `POST /v1/simulations`.
#[derive(Debug, Default, Deserialize, utoipa::IntoParams)]
#[serde(deny_unknown_fields)]
pub struct SimulationQuery {
    /// Also return the time histories (time, deflections, strain, acceleration, tyre forces,
    /// road under each axle).
    #[serde(default)]
    pub history: bool,
}

/// Runs one simulation of a scenario (with its `speed`) and answers its summary; with
/// `?history=true` also its time histories under `history`.
#[utoipa::path(post, path = "/v1/simulations", tag = "simulations",
    request_body(content = Object, description = "A scenario document with its speed", content_type = "application/json"),
    params(SimulationQuery),
    responses(
        (status = 200, body = Object, description = "The run summary (as `vbi-worker simulate` prints it)"),
        (status = 400, body = Problem, content_type = "application/problem+json"),
        (status = 413, body = Problem, content_type = "application/problem+json"),
        (status = 422, body = Problem, content_type = "application/problem+json", description = "Invalid fields, all listed"),
    ),
    security(("bearer" = [])))]
pub async fn simulate(
    State(state): State<AppState>,
    query: Result<Query<SimulationQuery>, QueryRejection>,
    raw: Result<Bytes, BytesRejection>,
) -> Result<Json<serde_json::Value>, ApiError> {
    let Query(query) = query.map_err(|e| ApiError::bad_parameter("history", e.body_text()))?;
    let bytes = body(raw, state.max_body_bytes)?;
    // A crossing is CPU work: keep it off the async threads.
    let answer = tokio::task::spawn_blocking(move || run(&bytes, query.history))
        .await
        .map_err(ApiError::internal)??;
    Ok(Json(answer))
}

/// Parses, validates and runs the scenario in `bytes`.
fn run(bytes: &[u8], history: bool) -> Result<serde_json::Value, ApiError> {
    let value: serde_json::Value = serde_json::from_slice(bytes)
        .map_err(|e| ApiError::malformed(format!("the body is not valid JSON: {e}")))?;
    // The same text again, now refusing duplicate keys (serde_json keeps the last silently).
    if let Err(e) = vbi_shared::validation::parse_json_slice(bytes) {
        return Err(ApiError::invalid("scenario", e));
    }
    let scenario =
        SimulationScenario::from_value(&value, "").map_err(|e| ApiError::invalid("scenario", e))?;
    let speed = scenario.speed().get();
    let refused = |e: SimulationError| {
        let field = e.field().unwrap_or_default();
        ApiError::invalid("scenario", ValidationErrors::single(field, e.to_string()))
    };
    let simulator = Simulator::new(&scenario).map_err(refused)?;
    if !history {
        let summary = simulator
            .simulate(speed, RoadInput::Scenario)
            .map_err(refused)?;
        return serde_json::to_value(summary).map_err(ApiError::internal);
    }
    let steps = simulator.steps_at(speed);
    if steps > MAX_HISTORY_STEPS {
        return Err(ApiError::bad_parameter(
            "history",
            format!(
                "a time history is returned for at most {MAX_HISTORY_STEPS} steps; this run takes \
                 {steps}: ask without history, or raise the speed or solver.time_step"
            ),
        ));
    }
    let (summary, history) = simulator
        .simulate_with_history(speed, RoadInput::Scenario)
        .map_err(refused)?;
    let mut answer = serde_json::to_value(summary).map_err(ApiError::internal)?;
    answer["history"] = serde_json::to_value(history).map_err(ApiError::internal)?;
    Ok(answer)
}
