//! Pictures of a study, drawn from its results document (partial while it runs): a speed sweep's Fig. 5
//! per output (docs/physics.md §6.1), a sensitivity study's S1/ST bars per output
//! (docs/statistics.md §4); the list of its plots and each one's SVG.

use super::parse::{path_id, NoQuery, Segments, StrictQuery};
use super::state::AppState;
use crate::problem::ApiError;
use axum::extract::State;
use axum::http::header;
use axum::response::{IntoResponse, Response};
use axum::Json;
use uuid::Uuid;
use vbi_shared::api::Problem;
use vbi_shared::plot;
use vbi_shared::study::StudyResults;
use vbi_shared::sweep::results::SweepResults;

/// A study's results, of either kind.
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
            Drawable::Indices(r) => [
                plot::index_plot_names(r),
                plot::convergence_plot_names(r),
                plot::heat_map_names(r),
            ]
            .concat(),
        }
    }

    /// Plot `name` as SVG; `None` when there is no such plot.
    fn svg(&self, name: &str) -> Option<Result<String, plot::PlotError>> {
        match self {
            Drawable::Sweep(r) => plot::fig5_svg(r, name),
            Drawable::Indices(r) => plot::indices_svg(r, name)
                .or_else(|| plot::convergence_svg(r, name))
                .or_else(|| plot::heat_map_svg(r, name)),
        }
    }
}

/// A study's results to draw: the final ones, or while it runs its partial results (the phase
/// sets complete so far); `partial` says which.
async fn drawable(state: &AppState, id: Uuid) -> Result<(Drawable, bool), ApiError> {
    let text = state.results.text(id).await?.text;
    // The document carries its convergence check beside the results' own fields.
    let mut document: serde_json::Value =
        serde_json::from_str(&text).map_err(ApiError::internal)?;
    if let Some(fields) = document.as_object_mut() {
        fields.remove("convergence");
    }
    let partial = document["partial"] == true;
    // A sweep's document says its kind; a sensitivity study's has none.
    let drawable = if document["kind"] == "speed_sweep" {
        serde_json::from_value(document).map(|r| Drawable::Sweep(Box::new(r)))
    } else {
        serde_json::from_value(document).map(|r| Drawable::Indices(Box::new(r)))
    };
    drawable
        .map(|d| (d, partial))
        .map_err(|_| ApiError::not_found(format!("study {id} has no results to draw")))
}

/// The plots of a study: `{"partial", "plots": [{"name", "href"}]}`, per analysed output a speed
/// sweep's Fig. 5 picture or a sensitivity study's indices (`indices_<output>`); while the
/// study runs, drawn from its partial results and marked `"partial": true`.
#[utoipa::path(get, path = "/v1/studies/{id}/plots", tag = "studies", operation_id = "list_plots",
    params(("id" = Uuid, Path, description = "Study id")),
    responses((status = 200, body = Object, description = "The plots' names and addresses"),
              (status = 404, body = Problem, content_type = "application/problem+json"),
              (status = 409, body = Problem, content_type = "application/problem+json")))]
pub async fn list(
    State(state): State<AppState>,
    Segments(id): Segments<String>,
    _: StrictQuery<NoQuery>,
) -> Result<Json<serde_json::Value>, ApiError> {
    let id: Uuid = path_id(&id, "study")?;
    let (results, partial) = drawable(&state, id).await?;
    let plots: Vec<serde_json::Value> = results
        .names()
        .into_iter()
        .map(|name| {
            let href = format!("/v1/studies/{id}/plots/{name}.svg");
            serde_json::json!({"name": name, "href": href})
        })
        .collect();
    Ok(Json(
        serde_json::json!({ "partial": partial, "plots": plots }),
    ))
}

/// One plot of a study as SVG (from its partial results while it runs): a speed sweep's `…/plots/{output}.svg`, the output over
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
    Segments((id, file)): Segments<(String, String)>,
    _: StrictQuery<NoQuery>,
) -> Result<Response, ApiError> {
    let id: Uuid = path_id(&id, "study")?;
    let Some(name) = file.strip_suffix(".svg") else {
        return Err(ApiError::not_found(format!(
            "no plot {file:?}: plots are named <output>.svg or indices_<output>.svg"
        )));
    };
    let name = name.to_string();
    let (results, _) = drawable(&state, id).await?;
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
