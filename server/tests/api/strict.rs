//! What the server refuses rather than guesses (docs/service.md §2, §3.7, §4): query
//! parameters a route does not take, paths that are not UTF-8, JSON no value can hold, names
//! with control characters or that only look different, idempotency keys outside visible
//! ASCII; and what it reads as written: the `Bearer` scheme in any case, a JSON number in any
//! of its spellings. Every refusal is a problem document naming the field.

use crate::helpers::{ishigami_definition, problem, raw, spawn_app, submit_ishigami};
use serde_json::{json, Value};
use vbi_tests::{request, Api};

/// The fields `errors` names.
fn fields(p: &Value) -> Vec<String> {
    p["errors"]
        .as_array()
        .map(|a| {
            a.iter()
                .map(|e| e["field"].as_str().unwrap().to_string())
                .collect()
        })
        .unwrap_or_default()
}

#[test]
fn an_unknown_query_parameter_is_refused_naming_it_on_every_get_route() {
    let app = spawn_app(&[]);
    let id = submit_ishigami(&app, 8);
    for path in [
        format!("/v1/studies/{id}/export?formt=csv"),
        format!("/v1/studies/{id}?formt=csv"),
        format!("/v1/studies/{id}/results?formt=csv"),
        format!("/v1/studies/{id}/plots?formt=csv"),
        format!("/v1/studies/{id}/plots/indices.svg?formt=csv"),
        "/v1/studies?formt=csv".to_string(),
        "/v1/workers?formt=csv".to_string(),
        "/healthz?formt=csv".to_string(),
        "/metrics?formt=csv".to_string(),
        "/openapi.json?formt=csv".to_string(),
        "/v1/schemas/study.json?formt=csv".to_string(),
        "/problems/not-found?formt=csv".to_string(),
    ] {
        let p = problem(&app.get(&path), 400);
        assert_eq!(p["type"], "/problems/bad-parameter", "{path}: {p}");
        assert_eq!(fields(&p), ["formt"], "{path}: {p}");
    }
    // The parameters a route takes still work, and the message lists them.
    let p = problem(&app.get(&format!("/v1/studies/{id}/export?formt=csv")), 400);
    assert!(
        p["errors"][0]["message"]
            .as_str()
            .unwrap()
            .contains("format"),
        "{p}"
    );
    assert_eq!(app.get("/v1/studies?page_size=5").status, 200);
}

#[test]
fn every_error_is_a_typed_problem_naming_its_field() {
    let app = spawn_app(&[]);
    // A path that is not percent-encoded UTF-8.
    let a = raw(&app, "GET", "/v1/studies/%ff", &[], "");
    let p = a.problem(400);
    assert_eq!(p["type"], "/problems/bad-parameter");
    assert_eq!(fields(&p), ["id"]);
    let submit = |body: String| {
        let reply = app.post("/v1/studies", &body, None);
        problem(&reply, 400)
    };
    let with = |field: &str, text: &str| {
        ishigami_definition(8).to_string().replacen(
            &format!("\"{field}\":"),
            &format!("\"{field}\":{text},\"x{field}\":"),
            1,
        )
    };
    // A number beyond f64, and a lone surrogate: malformed JSON, naming the field.
    let p = submit(with("samples", "1e309"));
    assert_eq!(p["type"], "/problems/malformed-json", "{p}");
    assert_eq!(fields(&p), ["samples"], "{p}");
    let p = submit(with("name", r#""a\ud800""#));
    assert_eq!(p["type"], "/problems/malformed-json", "{p}");
    assert_eq!(fields(&p), ["name"], "{p}");
    // Nesting deeper than 128: malformed, as NaN is.
    let deep = format!("{}{}", "[".repeat(200), "]".repeat(200));
    let p = submit(with("name", &deep));
    assert_eq!(p["type"], "/problems/malformed-json", "{p}");
    assert!(p["detail"].as_str().unwrap().contains("recursion"), "{p}");
    assert_eq!(submit("NaN".into())["type"], "/problems/malformed-json");
}

#[test]
fn the_bearer_scheme_is_case_insensitive() {
    let app = spawn_app(&["--client-token", "c-token", "--worker-token", "w-token"]);
    for scheme in ["Bearer", "bearer", "BEARER", "bEaReR"] {
        let auth = format!("{scheme} c-token");
        let a = raw(&app, "GET", "/v1/studies", &[("Authorization", &auth)], "");
        assert_eq!(a.status, 200, "{scheme}: {}", a.body);
    }
    let a = raw(
        &app,
        "GET",
        "/v1/studies",
        &[("Authorization", "Basic c-token")],
        "",
    );
    assert_eq!(a.problem(401)["type"], "/problems/unauthorized");
}

#[test]
fn idempotency_keys_are_visible_ascii_and_compare_numbers_by_value() {
    let app = spawn_app(&[]);
    let post = |key: &str, body: &str| {
        request(
            "POST",
            &format!("{}/v1/studies", app.url),
            Some(body),
            None,
            &[("Idempotency-Key", key)],
        )
    };
    for bad in ["a key", "tab\there"] {
        let p = problem(&post(bad, &ishigami_definition(8).to_string()), 400);
        assert_eq!(fields(&p), ["Idempotency-Key"], "{bad:?}");
    }
    let first = post(
        "k-1",
        r#"{"name":"t","model":{"kind":"ishigami","a":7,"b":0.1},
                                "samples":8,"phase_sets":1,"sampler":"sobol","seed":7}"#,
    );
    assert_eq!(first.status, 201, "{}", first.body);
    // The same document: keys in another order, `a` written 7.0.
    let again = post(
        "k-1",
        r#"{"seed":7,"phase_sets":1,"sampler":"sobol","samples":8,
                                "model":{"b":0.1,"a":7.0,"kind":"ishigami"},"name":"t"}"#,
    );
    assert_eq!(again.status, 201, "{}", again.body);
    assert_eq!(again.json()["id"], first.json()["id"]);
    let other = post("k-1", &ishigami_definition(16).to_string());
    assert_eq!(problem(&other, 422)["type"], "/problems/rejected");
}

fn vbi_study(name: &str, bands: Value) -> Value {
    let mut scenario: Value =
        serde_json::from_str(include_str!("../../../examples/scenario-pirton-lane.json")).unwrap();
    scenario.as_object_mut().unwrap().remove("speed");
    json!({"name": name, "model": {"kind": "vbi", "scenario": scenario,
           "speed": {"min": 10.0, "max": 36.0}, "bands": bands},
           "samples": 8, "phase_sets": 1})
}

#[test]
fn names_hold_no_control_characters_and_compare_as_they_look() {
    let app = spawn_app(&[]);
    let refused = |study: Value| {
        let p = problem(&app.post("/v1/studies", &study.to_string(), None), 422);
        fields(&p)
    };
    let band = |name: &str, lo: f64| json!({"name": name, "min_hz": lo, "max_hz": lo + 1.0});
    let low = band("low", 0.2);
    assert_eq!(
        refused(vbi_study("a\u{1b}[2J\r\nforged", json!([low]))),
        ["name"]
    );
    assert_eq!(
        refused(vbi_study("t", json!([band("a\u{1}", 0.2)]))),
        ["model.bands[0].name"]
    );
    // `é` written NFC and NFD: one name given twice.
    assert_eq!(
        refused(vbi_study(
            "t",
            json!([band("\u{e9}", 0.2), band("e\u{301}", 2.0)])
        )),
        ["model.bands[1].name"]
    );
    for reserved in ["Rest", " rest", "SPEED"] {
        assert_eq!(
            refused(vbi_study("t", json!([band(reserved, 0.2)]))),
            ["model.bands[0].name"],
            "{reserved:?}"
        );
    }
}
