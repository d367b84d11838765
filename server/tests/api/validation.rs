//! Bad definitions get 4xx problem+json naming the field, and nothing is queued.

use crate::helpers::{spawn_app, TestApp};
use serde_json::{json, Value};
use vbi_tests::{ishigami, Api};

/// Posts `body`, checks the problem document, and returns it.
fn refused(server: &TestApp, body: &str, status: u16) -> Value {
    let reply = server.post("/v1/studies", body, None);
    assert_eq!(reply.status, status, "{}", reply.body);
    assert_eq!(reply.content_type, "application/problem+json");
    let problem = reply.json();
    assert_eq!(problem["status"], status);
    assert!(problem["type"].as_str().unwrap().starts_with("/problems/"));
    problem
}

fn fields(problem: &Value) -> Vec<String> {
    problem["errors"]
        .as_array()
        .map(|a| {
            a.iter()
                .map(|e| e["field"].as_str().unwrap().to_string())
                .collect()
        })
        .unwrap_or_default()
}

fn vbi_study(bands: Value) -> Value {
    let mut scenario: Value =
        serde_json::from_str(include_str!("../../../examples/scenario-pirton-lane.json")).unwrap();
    scenario.as_object_mut().unwrap().remove("speed");
    json!({"name": "bands", "model": {"kind": "vbi", "scenario": scenario,
           "speed": {"min": 10.0, "max": 36.0}, "bands": bands},
           "samples": 8, "phase_sets": 1})
}

#[test]
fn bad_definitions_are_refused_naming_the_field() {
    let server = spawn_app(&["--max-body-bytes", "4096"]);
    let malformed = refused(&server, r#"{"name": "x", "samples": "#, 400);
    assert!(
        malformed["detail"].as_str().unwrap().contains("line 1"),
        "{malformed}"
    );
    let mut wrong_type = ishigami("t", 8, 1);
    wrong_type["samples"] = json!("many");
    assert_eq!(
        fields(&refused(&server, &wrong_type.to_string(), 422)),
        ["samples"]
    );
    let mut unknown = ishigami("t", 8, 1);
    unknown["smaples"] = json!(8);
    let problem = refused(&server, &unknown.to_string(), 422);
    assert_eq!(fields(&problem), ["smaples"]);
    assert!(problem["detail"]
        .as_str()
        .unwrap()
        .contains("unknown field"));
    // Every out-of-range field at once.
    let mut out_of_range = ishigami("t", 0, 0);
    out_of_range["conf_level"] = json!(1.5);
    let problem = refused(&server, &out_of_range.to_string(), 422);
    let f = fields(&problem);
    for field in ["samples", "phase_sets", "conf_level"] {
        assert!(f.iter().any(|x| x == field), "{field} not named: {problem}");
    }
    let absurd = ishigami("t", 1 << 24, 1000);
    let problem = refused(&server, &absurd.to_string(), 422);
    assert!(!fields(&problem).is_empty(), "{problem}");
    let overlapping = vbi_study(json!([
        {"name": "low", "min_hz": 0.2, "max_hz": 4.6},
        {"name": "mid", "min_hz": 4.0, "max_hz": 10.5}
    ]));
    let problem = refused(&server, &overlapping.to_string(), 422);
    assert!(
        fields(&problem)
            .iter()
            .any(|f| f.starts_with("model.bands")),
        "{problem}"
    );
    let mut huge = ishigami("t", 8, 1);
    huge["name"] = json!("x".repeat(5000));
    let problem = refused(&server, &huge.to_string(), 413);
    assert_eq!(problem["type"], "/problems/body-too-large");
    // Not a single study, batch or partial row was created.
    let list = server.get("/v1/studies").json();
    assert_eq!(list["studies"], json!([]));
    assert_eq!(
        server.post("/v1/leases", r#"{"worker":"w"}"#, None).status,
        204
    );
    assert_eq!(server.metric("vbi_studies_rejected_total"), 7.0);
}

#[test]
fn worker_bodies_and_routes_are_checked_too() {
    let server = spawn_app(&[]);
    let bad = server.post("/v1/leases", r#"{"worker": 3}"#, None);
    assert_eq!(bad.status, 422);
    assert_eq!(bad.json()["errors"][0]["field"], "worker");
    let no_batch = server.post_held(
        "/v1/batches/99/heartbeat",
        r#"{"attempt":1,"runs_done":0}"#,
        &json!({"secret": "00000000000000000000000000000000"}),
    );
    assert_eq!(no_batch.status, 404);
    assert_eq!(no_batch.content_type, "application/problem+json");
    assert_eq!(server.get("/v1/studies/not-a-uuid").status, 404);
    assert_eq!(server.get("/v1/nothing").status, 404);
    let openapi = server.get("/openapi.json").json();
    assert!(openapi["paths"]["/v1/studies"]["post"].is_object());
    assert!(openapi["components"]["schemas"]["Problem"].is_object());
}

#[test]
fn idempotency_key_replays_the_first_answer() {
    let server = spawn_app(&[]);
    let body = ishigami("once", 8, 1).to_string();
    let post = |body: &str| {
        vbi_tests::request(
            "POST",
            &format!("{}/v1/studies", server.url),
            Some(body),
            None,
            &[("Idempotency-Key", "abc-123")],
        )
    };
    let first = post(&body);
    let second = post(&body);
    assert_eq!((first.status, second.status), (201, 201));
    assert_eq!(first.json()["id"], second.json()["id"]);
    let other = post(&ishigami("twice", 8, 1).to_string());
    assert_eq!(other.status, 422, "{}", other.body);
    assert_eq!(
        server.get("/v1/studies").json()["studies"]
            .as_array()
            .unwrap()
            .len(),
        1
    );
}

#[test]
fn duplicate_keys_and_studies_over_the_work_limit_are_refused() {
    let server = spawn_app(&["--max-study-work", "1e8"]);
    // serde_json would keep the last `samples` silently; the server names the key instead.
    let duplicate = r#"{"name": "d", "model": {"kind": "ishigami"}, "samples": 8, "samples": 16}"#;
    let problem = refused(&server, duplicate, 422);
    assert_eq!(fields(&problem), ["samples"], "{problem}");
    // 8 rows x 6 runs, each about 5 000 steps (at 10 m/s) x 5 modes x 710 harmonics: 8.5e8.
    let bands = json!([{"name": "low", "min_hz": 0.2, "max_hz": 4.6},
                       {"name": "mid", "min_hz": 4.6, "max_hz": 10.5}]);
    let study = vbi_study(bands).to_string();
    let problem = refused(&server, &study, 422);
    assert_eq!(fields(&problem), ["samples"], "{problem}");
    assert!(
        problem["errors"][0]["message"]
            .as_str()
            .unwrap()
            .contains("--max-study-work"),
        "{problem}"
    );
    // The same study is within the default limit.
    let default = spawn_app(&[]);
    let reply = default.post("/v1/studies", &study, None);
    assert_eq!(reply.status, 201, "{}", reply.body);
}
