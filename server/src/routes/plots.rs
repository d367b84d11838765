//! Pictures of a finished speed sweep (docs/physics.md §6.1): the list of its plots and each
//! one's SVG, drawn from the stored results document.

use super::path_id;
use crate::problem::ApiError;
use crate::state::AppState;
use crate::views;
use axum::extract::{Path, State};
use axum::http::{header, StatusCode};
use axum::response::{IntoResponse, Response};
use axum::Json;
use uuid::Uuid;
use vbi_shared::api::Problem;
use vbi_shared::plot;
use vbi_shared::sweep::results::SweepResults;

/// The final results of a speed sweep, or why there are none to draw.
async fn sweep_results(state: &AppState, id: Uuid) -> Result<SweepResults, ApiError> {
    let source = state
        .store
        .readers
        .read(move |c| views::results_head(c, id))
        .await?;
    let Some(text) = source.results else {
        return Err(ApiError::new(
            StatusCode::CONFLICT,
            "not-finished",
            "Study not finished",
            format!(
                "study {id} has not succeeded (yet): its plots are drawn from its final results"
            ),
        ));
    };
    // The stored document carries its convergence check beside the sweep's own fields.
    let mut document: serde_json::Value =
        serde_json::from_str(&text).map_err(ApiError::internal)?;
    if let Some(fields) = document.as_object_mut() {
        fields.remove("convergence");
    }
    serde_json::from_value(document).map_err(|_| {
        ApiError::not_found(format!(
            "study {id} is not a speed_sweep study: only speed sweeps have plots"
        ))
    })
}

/// The plots of a finished speed sweep: `{"plots": [{"name", "href"}]}`, one Fig. 5 picture per
/// analysed output.
#[utoipa::path(get, path = "/v1/studies/{id}/plots", tag = "studies", operation_id = "list_plots",
    params(("id" = Uuid, Path, description = "Study id")),
    responses((status = 200, body = Object, description = "The plots' names and addresses"),
              (status = 404, body = Problem, content_type = "application/problem+json"),
              (status = 409, body = Problem, content_type = "application/problem+json")))]
pub async fn list(
    State(state): State<AppState>,
    Path(id): Path<String>,
) -> Result<Json<serde_json::Value>, ApiError> {
    let id: Uuid = path_id(&id, "study")?;
    let results = sweep_results(&state, id).await?;
    let plots: Vec<serde_json::Value> = plot::names(&results)
        .into_iter()
        .map(|name| {
            let href = format!("/v1/studies/{id}/plots/{name}.svg");
            serde_json::json!({"name": name, "href": href})
        })
        .collect();
    Ok(Json(serde_json::json!({ "plots": plots })))
}

/// One plot of a finished speed sweep as SVG: `…/plots/{output}.svg`, the output over
/// (omega_b, omega_s) with its maxima and critical lines (the paper's Fig. 5).
#[utoipa::path(get, path = "/v1/studies/{id}/plots/{file}", tag = "studies",
    params(("id" = Uuid, Path, description = "Study id"),
           ("file" = String, Path, description = "`<output>.svg`, e.g. `dif_displacement.svg`")),
    responses((status = 200, content_type = "image/svg+xml", description = "The picture"),
              (status = 404, body = Problem, content_type = "application/problem+json"),
              (status = 409, body = Problem, content_type = "application/problem+json")))]
pub async fn svg(
    State(state): State<AppState>,
    Path((id, file)): Path<(String, String)>,
) -> Result<Response, ApiError> {
    let id: Uuid = path_id(&id, "study")?;
    let Some(name) = file.strip_suffix(".svg") else {
        return Err(ApiError::not_found(format!(
            "no plot {file:?}: plots are named <output>.svg"
        )));
    };
    let name = name.to_string();
    let results = sweep_results(&state, id).await?;
    let svg = tokio::task::spawn_blocking(move || match plot::fig5_svg(&results, &name) {
        None => Err(ApiError::not_found(format!(
            "study {id} has no output {name:?} to plot"
        ))),
        Some(drawn) => drawn.map_err(ApiError::internal),
    })
    .await
    .map_err(ApiError::internal)??;
    Ok((
        [
            (header::CONTENT_TYPE, "image/svg+xml"),
            (header::CONTENT_SECURITY_POLICY, "default-src 'none'"),
        ],
        svg,
    )
        .into_response())
}
