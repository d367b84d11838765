//! What one request may ask: heartbeat counts, body sizes, failure messages, worker names.

use crate::helpers::{lease, problem, raw, raw_answer, raw_send, spawn_app, submit_ishigami};
use serde_json::json;
use vbi_tests::Api;

const JSON: (&str, &str) = ("content-type", "application/json");

#[test]
fn an_absurd_heartbeat_count_is_refused_and_progress_stays_sane() {
    let app = spawn_app(&[]);
    let id = submit_ishigami(&app, 8);
    let lease = lease(&app, "w");
    let batch = lease["batch_id"].as_i64().unwrap();
    let runs = {
        let spec = &lease["spec"];
        (spec["row_end"].as_u64().unwrap() - spec["row_start"].as_u64().unwrap()) * 5
    };
    let beat = |runs_done: u64| {
        let body = json!({"attempt": 1, "runs_done": runs_done}).to_string();
        app.post_held(&format!("/v1/batches/{batch}/heartbeat"), &body, &lease)
    };
    for absurd in [i64::MAX as u64, 1_000_000_000, runs + 1] {
        let p = problem(&beat(absurd), 422);
        assert!(p["detail"].as_str().unwrap().contains("runs_done"), "{p}");
    }
    assert_eq!(beat(runs).status, 200);
    for path in ["/v1/studies".to_string(), format!("/v1/studies/{id}")] {
        let a = app.get(&path);
        assert_eq!(a.status, 200, "{path}");
    }
    let status = app.study(&id);
    let percent = status["progress"]["percent"].as_f64().unwrap();
    assert!((0.0..=100.0).contains(&percent), "{status}");
    assert_eq!(status["progress"]["runs_done"], runs);
}

#[test]
fn worker_bodies_have_their_own_small_limits() {
    let app = spawn_app(&[]);
    submit_ishigami(&app, 8);
    // A 1 MB worker name is refused unread, as are a big heartbeat and failure.
    let name = json!({"worker": "x".repeat(1 << 20)}).to_string();
    let p = raw(&app, "POST", "/v1/leases", &[JSON], &name).problem(413);
    assert!(p["detail"].as_str().unwrap().contains("4096"), "{p}");
    // Names: characters, not bytes; no control characters.
    let long = json!({"worker": "é".repeat(201)}).to_string();
    let p = problem(&app.post("/v1/leases", &long, None), 400);
    assert_eq!(p["errors"][0]["field"], "worker");
    let ok = json!({"worker": "é".repeat(200)}).to_string();
    let held = app.post("/v1/leases", &ok, None);
    assert_eq!(held.status, 200);
    let held = held.json();
    let huge = json!({"attempt": 1, "message": "m".repeat(1 << 20)}).to_string();
    let path = format!("/v1/batches/{}/failure", held["batch_id"]);
    let secret = ("lease-secret", held["secret"].as_str().unwrap());
    raw(&app, "POST", &path, &[JSON, secret], &huge).problem(413);
    let forged = json!({"worker": "w\nINFO forged"}).to_string();
    problem(&app.post("/v1/leases", &forged, None), 400);
}

#[test]
fn failure_messages_are_bounded_and_fenced_before_they_count() {
    let app = spawn_app(&["--max-failure-message-chars", "100"]);
    submit_ishigami(&app, 8);
    let lease = lease(&app, "w");
    let batch = lease["batch_id"].as_i64().unwrap();
    let path = format!("/v1/batches/{batch}/failure");
    let long = json!({"attempt": 1, "message": "m".repeat(101)}).to_string();
    let p = problem(&app.post_held(&path, &long, &lease), 422);
    assert_eq!(p["errors"][0]["field"], "message");
    // A stale attempt is refused and counts nothing.
    let stale = json!({"attempt": 2, "message": "x"}).to_string();
    problem(&app.post_held(&path, &stale, &lease), 409);
    let ok = json!({"attempt": 1, "message": "diverged"}).to_string();
    assert_eq!(app.post_held(&path, &ok, &lease).status, 204);
}

#[test]
fn a_result_body_is_bounded_by_the_size_of_its_batch_while_it_streams() {
    let app = spawn_app(&[]);
    submit_ishigami(&app, 16);
    let lease = lease(&app, "w");
    let batch = lease["batch_id"].as_i64().unwrap();
    let path = format!("/v1/batches/{batch}/result");
    // Far more zeros than the batch has values, and far below --max-result-bytes (256 MiB):
    // refused at the batch's own bound, not parsed and then counted.
    let values = vec!["0"; 1 << 20].join(",");
    let flood = format!(
        r#"{{"attempt": 1, "output": {{"batch": {}, "values": [{values}]}}}}"#,
        lease["spec"]
    );
    // Raw: the server answers at its bound and closes before the client has written it all.
    let secret = lease["secret"].as_str().unwrap();
    let headers = [
        ("Content-Type", "application/json"),
        ("Lease-Secret", secret),
    ];
    let p = raw_answer(raw_send(&app, "POST", &path, &headers, &flood)).problem(413);
    let detail = p["detail"].as_str().unwrap();
    let limit: usize = detail
        .split_whitespace()
        .find_map(|w| w.parse().ok())
        .unwrap_or_else(|| panic!("no limit in {detail:?}"));
    let owed = crate::helpers::honest(&lease).values.len();
    assert!(
        limit < 64 * owed + 8192,
        "the limit {limit} is not a small multiple of the {owed} values owed"
    );
    // The honest result still fits.
    let honest = serde_json::to_string(&json!({
        "attempt": 1,
        "output": crate::helpers::honest(&lease),
    }))
    .unwrap();
    assert_eq!(app.post_held(&path, &honest, &lease).status, 200);
}
