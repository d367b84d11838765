//! One simulation, answered synchronously: `POST /v1/simulations` takes a scenario document (the
//! one `vbi-worker simulate` takes) and answers the run summary `vbi-worker simulate` prints.

use super::parse::body;
use super::state::AppState;
use crate::problem::{ApiError, ProblemKind};
use crate::services::simulations::run;
use axum::body::Bytes;
use axum::extract::rejection::{BytesRejection, QueryRejection};
use axum::extract::{Query, State};
use axum::response::{IntoResponse, Response};
use axum::Json;
use serde::Deserialize;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use vbi_shared::api::Problem;
use vbi_shared::physics::RunSummary;

/// Query parameters of `POST /v1/simulations`.
#[derive(Debug, Default, Deserialize, utoipa::IntoParams)]
#[into_params(parameter_in = Query)]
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
    request_body(content = Object, description = "A scenario document with its speed (schema SimulationScenario)", content_type = "application/json"),
    params(SimulationQuery),
    responses(
        (status = 200, body = RunSummary, description = "The run summary (as `vbi-worker simulate` prints it), with `history` (a TimeHistory) when asked"),
        (status = 400, body = Problem, content_type = "application/problem+json"),
        (status = 413, body = Problem, content_type = "application/problem+json"),
        (status = 415, body = Problem, content_type = "application/problem+json"),
        (status = 422, body = Problem, content_type = "application/problem+json", description = "Invalid fields, all listed, or more work than the server allows"),
        (status = 503, body = Problem, content_type = "application/problem+json", description = "Every slot for synchronous simulations is taken; see `Retry-After`"),
    ),
    security(("bearer" = [])))]
pub async fn simulate(
    State(state): State<AppState>,
    query: Result<Query<SimulationQuery>, QueryRejection>,
    raw: Result<Bytes, BytesRejection>,
) -> Result<Json<serde_json::Value>, Response> {
    let Query(query) =
        query.map_err(|e| ApiError::bad_parameter("history", e.body_text()).into_response())?;
    let bytes = body(raw, state.max_body_bytes).map_err(IntoResponse::into_response)?;
    let permit = state
        .gates
        .simulations
        .clone()
        .try_acquire_owned()
        .map_err(|_| busy(state.limits.max_concurrent_simulations).into_response())?;
    let max_work = state.limits.max_simulation_work;
    // Set when this request's future is dropped: the client went away.
    let cancel = CancelOnDrop::default();
    let flag = cancel.0.clone();
    // A crossing is CPU work: keep it off the async threads.
    let answer = tokio::task::spawn_blocking(move || {
        let _permit = permit;
        run(&bytes, query.history, max_work, &flag)
    })
    .await
    .map_err(|e| ApiError::internal(e).into_response())?;
    match answer {
        Ok(answer) => Ok(Json(answer)),
        Err(e) => Err(ApiError::from(e).into_response()),
    }
}

/// 503 with `Retry-After`: every slot for synchronous simulations is taken.
fn busy(slots: u32) -> ApiError {
    ApiError::new(
        ProblemKind::Busy,
        format!(
            "{slots} synchronous simulations are running, the most allowed at once \
             (--max-concurrent-simulations); retry shortly, or submit a study"
        ),
    )
    .retry_after(1)
}

/// A flag raised when the request that owns it is dropped, so the blocking work it started
/// can stop instead of computing for nobody.
#[derive(Default)]
struct CancelOnDrop(Arc<AtomicBool>);

impl Drop for CancelOnDrop {
    fn drop(&mut self) {
        self.0.store(true, Ordering::Relaxed);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use axum::http::StatusCode;
    use serde_json::{json, Value};

    #[test]
    fn a_crossing_stops_when_its_client_goes_away_mid_run() {
        // 90 modes on a smooth road at 10 m/s: about 1.7 million steps, seconds of CPU. The flag
        // is raised 100 ms in, as dropping the request raises it; the crossing checks it every
        // 1024 steps and ends with the "client went away" problem instead of a summary.
        let mut long: Value =
            serde_json::from_str(include_str!("../../../examples/scenario-pirton-lane.json"))
                .unwrap();
        long["bridge"]["modes"] = json!(90);
        long["road"] = Value::Null;
        long["speed"] = json!(10.0);
        let bytes = long.to_string().into_bytes();
        let cancel = Arc::new(AtomicBool::new(false));
        let raise = {
            let cancel = cancel.clone();
            std::thread::spawn(move || {
                std::thread::sleep(std::time::Duration::from_millis(100));
                cancel.store(true, Ordering::Relaxed);
            })
        };
        let answer = run(&bytes, false, 1e12, &cancel);
        raise.join().unwrap();
        let e = ApiError::from(answer.expect_err("a cancelled crossing gives no summary"));
        assert_eq!(e.status(), StatusCode::SERVICE_UNAVAILABLE, "{e:?}");
        // The same scenario uncancelled runs to its end.
        let short = {
            let mut s = long.clone();
            s["bridge"]["modes"] = json!(5);
            s.to_string().into_bytes()
        };
        let flag = AtomicBool::new(false);
        assert!(run(&short, false, 1e12, &flag).is_ok());
    }
}
