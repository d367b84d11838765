//! Fencing (in process): late, duplicate and conflicting results; heartbeats that carry cancellation.

use crate::helpers::{spawn_app, TestApp};
use serde_json::{json, Value};
use std::time::Duration;
use vbi_tests::{ishigami, Api};

fn lease(server: &TestApp, worker: &str) -> Value {
    let reply = server.post("/v1/leases", &json!({ "worker": worker }).to_string(), None);
    assert_eq!(reply.status, 200, "{}", reply.body);
    reply.json()
}

/// A result of the right shape for the lease (5 runs per Ishigami row, one output).
fn result(lease: &Value, attempt: &Value, fill: f64) -> String {
    let rows =
        lease["spec"]["row_end"].as_u64().unwrap() - lease["spec"]["row_start"].as_u64().unwrap();
    let values: Vec<f64> = (0..rows * 5).map(|i| fill + i as f64).collect();
    json!({"attempt": attempt, "output": {"batch": lease["spec"], "values": values}}).to_string()
}

#[test]
fn late_duplicate_and_conflicting_results() {
    // Invented values of the right shape: spot checks (tested on their own) are off here.
    let server = spawn_app(&[
        "--lease-seconds",
        "0.3",
        "--rows-per-batch",
        "8",
        "--verify-first-batches",
        "0",
        "--verify-fraction",
        "0",
    ]);
    server.submit(&ishigami("fencing", 16, 1));
    let first = lease(&server, "slow");
    let path = format!("/v1/batches/{}/result", first["batch_id"]);
    std::thread::sleep(Duration::from_millis(400));
    // The lease expired: the late result is refused.
    let late = server.post_held(&path, &result(&first, &first["attempt"], 1.0), &first);
    assert_eq!(late.status, 409, "{}", late.body);
    assert_eq!(late.content_type, "application/problem+json");
    assert_eq!(late.json()["type"], "/problems/conflict");
    // The batch is leased again, to another worker, under a new attempt.
    let second = lease(&server, "fast");
    assert_eq!(
        second["batch_id"], first["batch_id"],
        "the requeued batch comes first"
    );
    assert_eq!(second["attempt"], 2);
    let ok = server.post_held(&path, &result(&second, &second["attempt"], 1.0), &second);
    assert_eq!(
        (ok.status, ok.json()["duplicate"].clone()),
        (200, json!(false))
    );
    let again = server.post_held(&path, &result(&second, &second["attempt"], 1.0), &second);
    assert_eq!(
        (again.status, again.json()["duplicate"].clone()),
        (200, json!(true))
    );
    let other = server.post_held(&path, &result(&second, &second["attempt"], 2.0), &second);
    assert_eq!(other.status, 422, "{}", other.body);
    let stale = server.post_held(&path, &result(&first, &first["attempt"], 1.0), &first);
    assert_eq!(stale.status, 409, "{}", stale.body);
    let beat = server.post_held(
        &format!("/v1/batches/{}/heartbeat", first["batch_id"]),
        &json!({"attempt": 1, "runs_done": 0}).to_string(),
        &first,
    );
    assert_eq!(beat.status, 409);
    assert_eq!(server.metric("vbi_results_total"), 1.0);
    assert_eq!(server.metric("vbi_results_duplicate_total"), 1.0);
}

#[test]
fn cancel_drops_queued_work_and_heartbeats_carry_it() {
    let server = spawn_app(&["--rows-per-batch", "4"]);
    let id = server.submit(&ishigami("cancel me", 16, 1));
    let held = lease(&server, "w");
    let beat_path = format!("/v1/batches/{}/heartbeat", held["batch_id"]);
    let beat = |attempt: &Value| {
        server.post_held(
            &beat_path,
            &json!({"attempt": attempt, "runs_done": 3}).to_string(),
            &held,
        )
    };
    assert_eq!(beat(&held["attempt"]).json()["cancel_requested"], false);
    let cancelled = server.post(&format!("/v1/studies/{id}/cancel"), "", None);
    assert_eq!(cancelled.status, 200, "{}", cancelled.body);
    let status = cancelled.json();
    assert_eq!(status["state"], "cancelling");
    assert_eq!(status["progress"]["batches"]["cancelled"], 3);
    // Nothing is left to lease, and the held batch is told to stop.
    assert_eq!(
        server.post("/v1/leases", r#"{"worker":"x"}"#, None).status,
        204
    );
    assert_eq!(beat(&held["attempt"]).json()["cancel_requested"], true);
    let release = server.post_held(
        &format!("/v1/batches/{}/release", held["batch_id"]),
        &json!({"attempt": held["attempt"]}).to_string(),
        &held,
    );
    assert_eq!(release.status, 204);
    assert_eq!(server.study(&id)["state"], "cancelled");
    // Finished studies can be deleted; then they are gone.
    let deleted = vbi_tests::request(
        "DELETE",
        &format!("{}/v1/studies/{id}", server.url),
        None,
        None,
        &[],
    );
    assert_eq!(deleted.status, 204);
    assert_eq!(server.get(&format!("/v1/studies/{id}")).status, 404);
}

#[test]
fn a_batch_that_keeps_failing_fails_its_study_with_the_message() {
    let server = spawn_app(&["--rows-per-batch", "8", "--max-attempts", "2"]);
    let id = server.submit(&ishigami("doomed", 16, 1));
    for _ in 0..2 {
        let l = lease(&server, "w");
        let report = json!({"attempt": l["attempt"], "message": "solver diverged at t = 1.5 s"});
        let path = format!("/v1/batches/{}/failure", l["batch_id"]);
        assert_eq!(server.post_held(&path, &report.to_string(), &l).status, 204);
    }
    let status = server.study(&id);
    assert_eq!(status["state"], "failed");
    let error = status["error"].as_str().unwrap();
    assert!(error.contains("solver diverged at t = 1.5 s"), "{error}");
}

#[test]
fn listing_pages_through_studies_newest_first() {
    let server = spawn_app(&[]);
    let ids: Vec<String> = (0..3)
        .map(|i| server.submit(&ishigami(&format!("s{i}"), 8, 1)))
        .collect();
    let page = server.get("/v1/studies?page_size=2").json();
    let names: Vec<&str> = page["studies"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| s["name"].as_str().unwrap())
        .collect();
    assert_eq!(names, ["s2", "s1"]);
    let token = page["next_page_token"].as_str().expect("a second page");
    let rest = server
        .get(&format!("/v1/studies?page_size=2&page_token={token}"))
        .json();
    assert_eq!(rest["studies"][0]["id"], ids[0].as_str());
    assert!(rest["next_page_token"].is_null());
    let pending = server.get("/v1/studies?state=pending").json();
    assert_eq!(pending["studies"].as_array().unwrap().len(), 3);
    let bad = server.get("/v1/studies?state=done");
    assert_eq!(bad.status, 400);
    assert_eq!(bad.json()["errors"][0]["field"], "state");
}
