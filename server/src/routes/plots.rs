//! Pictures of a finished study, drawn from its stored results document: a speed sweep's Fig. 5
//! per output (docs/physics.md §6.1), a sensitivity study's S1/ST bars per output
//! (docs/statistics.md §4); the list of its plots and each one's SVG.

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
use vbi_shared::study::StudyResults;
use vbi_shared::sweep::results::SweepResults;

/// A finished study's results, of either kind.
enum Drawable {
    /// A speed sweep's.
    Sweep(Box<SweepResults>),
    /// A sensitivity study's.
    Indices(Box<StudyResults>),
}

impl Drawable {
    /// The names of its plots.
    fn names(&self) -> Vec<String> {
        match self {
            Drawable::Sweep(r) => plot::names(r),
            Drawable::Indices(r) => plot::index_plot_names(r),
        }
    }

    /// Plot `name` as SVG; `None` when there is no such plot.
    fn svg(&self, name: &str) -> Option<Result<String, plot::PlotError>> {
        match self {
            Drawable::Sweep(r) => plot::fig5_svg(r, name),
            Drawable::Indices(r) => plot::indices_svg(r, name),
        }
    }
}

/// The final results of a study, or why there are none to draw.
async fn final_results(state: &AppState, id: Uuid) -> Result<Drawable, ApiError> {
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
    // The stored document carries its convergence check beside the results' own fields.
    let mut document: serde_json::Value =
        serde_json::from_str(&text).map_err(ApiError::internal)?;
    if let Some(fields) = document.as_object_mut() {
        fields.remove("convergence");
    }
    if let Ok(sweep) = serde_json::from_value::<SweepResults>(document.clone()) {
        return Ok(Drawable::Sweep(Box::new(sweep)));
    }
    serde_json::from_value::<StudyResults>(document)
        .map(|r| Drawable::Indices(Box::new(r)))
        .map_err(|_| ApiError::not_found(format!("study {id} has no results to draw")))
}

/// The plots of a finished study: `{"plots": [{"name", "href"}]}`, per analysed output a speed
/// sweep's Fig. 5 picture or a sensitivity study's indices (`indices_<output>`).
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
    let results = final_results(&state, id).await?;
    let plots: Vec<serde_json::Value> = results
        .names()
        .into_iter()
        .map(|name| {
            let href = format!("/v1/studies/{id}/plots/{name}.svg");
            serde_json::json!({"name": name, "href": href})
        })
        .collect();
    Ok(Json(serde_json::json!({ "plots": plots })))
}

/// One plot of a finished study as SVG: a speed sweep's `…/plots/{output}.svg`, the output over
/// (omega_b, omega_s) with its maxima and critical lines (the paper's Fig. 5), or a sensitivity
/// study's `…/plots/indices_{output}.svg`, its S1/ST bars with intervals and phase-set points.
#[utoipa::path(get, path = "/v1/studies/{id}/plots/{file}", tag = "studies",
    params(("id" = Uuid, Path, description = "Study id"),
           ("file" = String, Path, description = "`<output>.svg` (a sweep) or `indices_<output>.svg` (a sensitivity study), e.g. `dif_displacement.svg`")),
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
            "no plot {file:?}: plots are named <output>.svg or indices_<output>.svg"
        )));
    };
    let name = name.to_string();
    let results = final_results(&state, id).await?;
    let svg = tokio::task::spawn_blocking(move || match results.svg(&name) {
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
