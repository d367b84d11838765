//! What documents the API, served from the binary with no network: the OpenAPI 3.1 document
//! (`/openapi.json`), a reference page rendering it (`/docs`), the JSON Schemas of the study and
//! scenario documents (`/v1/schemas/{study,scenario}.json`) and a page per problem type
//! (`/problems/{slug}`).
//!
//! The OpenAPI document is derived from the handlers and wire types (utoipa); the scenario's
//! schemas come from `vbi_shared::scenario::schema`, which reads the parser's own document types
//! and bounds table, and are added here as components.

use super::parse::{NoQuery, Segments, StrictQuery};
use super::{exchange, ops, plans, plots, simulations, studies, work};
use crate::problem::{ApiError, ProblemKind};
use axum::http::header;
use axum::response::{Html, IntoResponse, Response};
use axum::Json;
use serde_json::{json, Map, Value};
use utoipa::OpenApi;
use vbi_shared::api::Problem;
use vbi_shared::scenario::schema::{json_schema, ScenarioKind};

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
        openapi, page, schema, problem,
        plans::create, studies::extend, exchange::exchange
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
        vbi_shared::physics::RunSummary, vbi_shared::physics::recorder::TimeHistory,
        plans::PlanBody, vbi_shared::study::plan::Plan, vbi_shared::study::TargetProgress,
        vbi_shared::api::Exchange, vbi_shared::api::ExchangeAnswer, vbi_shared::api::HandIn,
        vbi_shared::api::ExchangeHeartbeat, vbi_shared::api::HandInOutcome,
        vbi_shared::api::HeartbeatOutcome, vbi_shared::api::LeaseOutcome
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

/// The API reference page: renders `/openapi.json` in the browser with its own script.
const PAGE: &str = include_str!("docs.html");

/// Where JSON Schema 2020-12 (the dialect of OpenAPI 3.1) is named.
const DIALECT: &str = "https://json-schema.org/draft/2020-12/schema";

/// The OpenAPI document, with the scenario schemas and the bodies utoipa cannot name.
pub fn document() -> Value {
    let mut doc = serde_json::to_value(ApiDoc::openapi()).unwrap_or(Value::Null);
    let schemas = doc["components"]["schemas"]
        .as_object_mut()
        .map(std::mem::take)
        .unwrap_or_default();
    let mut schemas: Map<String, Value> = schemas;
    let closed = schemas.clone();
    for schema in schemas.values_mut() {
        merge_tags(schema, &closed);
    }
    for kind in ScenarioKind::ALL {
        schemas.insert(kind.schema_name().to_string(), json_schema(kind));
    }
    doc["components"]["schemas"] = Value::Object(schemas);
    let simulate = &mut doc["paths"]["/v1/simulations"]["post"];
    simulate["requestBody"]["content"]["application/json"]["schema"] =
        json!({"$ref": "#/components/schemas/SimulationScenario"});
    simulate["responses"]["200"]["content"]["application/json"]["schema"] = json!({
        "allOf": [{"$ref": "#/components/schemas/RunSummary"}],
        "properties": {"history": {"$ref": "#/components/schemas/TimeHistory"}}
    });
    doc["paths"]["/v1/studies/{id}/plots"]["get"]["responses"]["200"]["content"]
        ["application/json"]["schema"] = json!({
        "type": "object",
        "required": ["plots"],
        "properties": {"plots": {"type": "array", "items": {
            "type": "object",
            "required": ["name", "href"],
            "properties": {
                "name": {"type": "string", "description": "The analysed output"},
                "href": {"type": "string", "description": "Where its SVG is served"}
            }
        }}}
    });
    doc
}

/// Rewrites each `allOf: [{$ref: X}, {properties: {kind}}]` (how utoipa writes a variant of an
/// internally tagged enum) where X admits no other field, as X with `kind` added: otherwise no
/// document would match, X refusing the `kind` the other part requires.
fn merge_tags(schema: &mut Value, components: &Map<String, Value>) {
    match schema {
        Value::Object(obj) => {
            let merged = match obj
                .get("allOf")
                .and_then(Value::as_array)
                .map(Vec::as_slice)
            {
                Some([target, tag]) => target
                    .get("$ref")
                    .and_then(Value::as_str)
                    .and_then(|r| r.strip_prefix("#/components/schemas/"))
                    .and_then(|name| components.get(name))
                    .filter(|x| x["additionalProperties"] == json!(false))
                    .map(|x| {
                        let mut x = x.clone();
                        for (name, prop) in tag["properties"].as_object().into_iter().flatten() {
                            x["properties"][name] = prop.clone();
                        }
                        let required = x["required"].as_array().cloned().unwrap_or_default();
                        let tags = tag["required"].as_array().cloned().unwrap_or_default();
                        x["required"] = Value::Array(tags.into_iter().chain(required).collect());
                        x
                    }),
                _ => None,
            };
            match merged {
                Some(m) => *schema = m,
                None => obj.values_mut().for_each(|v| merge_tags(v, components)),
            }
        }
        Value::Array(items) => items.iter_mut().for_each(|v| merge_tags(v, components)),
        _ => {}
    }
}

/// `GET /openapi.json`.
#[utoipa::path(get, path = "/openapi.json", tag = "documentation",
    responses((status = 200, description = "This OpenAPI 3.1 document", content_type = "application/json")))]
pub async fn openapi(_: StrictQuery<NoQuery>) -> Json<Value> {
    Json(document())
}

/// `GET /docs`: the API reference, drawn from `/openapi.json` by the page's own script.
#[utoipa::path(get, path = "/docs", tag = "documentation",
    responses((status = 200, description = "The API reference as a page, served from the binary", content_type = "text/html")))]
pub async fn page(_: StrictQuery<NoQuery>) -> Html<&'static str> {
    Html(PAGE)
}

/// The JSON Schema (2020-12) of the document named `file` (`study.json`, `scenario.json`):
/// the document's component with every component it uses under `$defs`.
pub fn json_schema_file(file: &str) -> Option<Value> {
    let (root, title) = match file {
        "study.json" => ("StudyDefinition", "vbi study definition"),
        "scenario.json" => (ScenarioKind::Simulation.schema_name(), "vbi scenario"),
        _ => return None,
    };
    let doc = document();
    let components = doc["components"]["schemas"].as_object()?;
    let mut defs = Map::new();
    let mut todo = vec![root.to_string()];
    while let Some(name) = todo.pop() {
        if defs.contains_key(&name) {
            continue;
        }
        let schema = components.get(&name)?.clone();
        collect_refs(&schema, &mut todo);
        defs.insert(name, schema);
    }
    let mut text = serde_json::to_string(&json!({
        "$schema": DIALECT,
        "$id": format!("/v1/schemas/{file}"),
        "title": title,
        "$ref": format!("#/$defs/{root}"),
        "$defs": defs,
    }))
    .ok()?;
    text = text.replace("\"#/components/schemas/", "\"#/$defs/");
    serde_json::from_str(&text).ok()
}

/// Pushes the component names `schema` refers to.
fn collect_refs(schema: &Value, into: &mut Vec<String>) {
    match schema {
        Value::Object(obj) => {
            if let Some(name) = obj
                .get("$ref")
                .and_then(Value::as_str)
                .and_then(|r| r.strip_prefix("#/components/schemas/"))
            {
                into.push(name.to_string());
            }
            obj.values().for_each(|v| collect_refs(v, into));
        }
        Value::Array(items) => items.iter().for_each(|v| collect_refs(v, into)),
        _ => {}
    }
}

/// `GET /v1/schemas/{file}`: the JSON Schema of the study or scenario document, for editors.
#[utoipa::path(get, path = "/v1/schemas/{file}", tag = "documentation",
    params(("file" = String, Path, description = "`study.json` or `scenario.json`")),
    responses((status = 200, description = "The document's JSON Schema (draft 2020-12)", content_type = "application/schema+json"),
              (status = 404, body = Problem, content_type = "application/problem+json",
               description = "No such schema")))]
pub async fn schema(
    Segments(file): Segments<String>,
    _: StrictQuery<NoQuery>,
) -> Result<Response, ApiError> {
    let schema = json_schema_file(&file).ok_or_else(|| {
        ApiError::not_found(format!(
            "no schema {file:?}: there are study.json and scenario.json"
        ))
    })?;
    let text = serde_json::to_string_pretty(&schema).map_err(ApiError::internal)?;
    Ok((
        [(header::CONTENT_TYPE, "application/schema+json")],
        text + "\n",
    )
        .into_response())
}

/// `GET /problems/{slug}`: what a problem type means and what to do, where its `type` points.
#[utoipa::path(get, path = "/problems/{slug}", tag = "documentation",
    params(("slug" = String, Path, description = "The last segment of a problem's `type`")),
    responses((status = 200, description = "What the problem type means and what to do", content_type = "text/html"),
              (status = 404, body = Problem, content_type = "application/problem+json",
               description = "No such problem type")))]
pub async fn problem(
    Segments(slug): Segments<String>,
    _: StrictQuery<NoQuery>,
) -> Result<Html<String>, ApiError> {
    let kind = ProblemKind::from_slug(&slug)
        .ok_or_else(|| ApiError::not_found(format!("no problem type {slug:?}")))?;
    Ok(Html(format!(
        "<!doctype html><html lang=\"en\"><head><meta charset=\"utf-8\"><title>{title}</title>\
         </head><body><h1>{title}</h1><p>HTTP {status}, <code>type</code> \
         <code>/problems/{slug}</code></p><p>{meaning}</p><p><a href=\"/docs\">API reference</a>\
         </p></body></html>\n",
        title = escape(kind.title()),
        status = kind.status().as_u16(),
        slug = kind.slug(),
        meaning = escape(kind.meaning()),
    )))
}

/// `text` with the characters HTML gives a meaning to escaped.
fn escape(text: &str) -> String {
    text.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
}
