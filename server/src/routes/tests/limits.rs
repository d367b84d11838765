//! What one request may ask: heartbeat counts, body sizes, failure messages, worker names.

use super::TestApp;
use axum::http::StatusCode;
use serde_json::json;

#[tokio::test]
async fn an_absurd_heartbeat_count_is_refused_and_progress_stays_sane() {
    let app = TestApp::new(&[]);
    let id = app.submit_ishigami(8).await;
    let lease = app.lease("w").await;
    let batch = lease["batch_id"].as_i64().unwrap();
    let runs = {
        let spec = &lease["spec"];
        (spec["row_end"].as_u64().unwrap() - spec["row_start"].as_u64().unwrap()) * 5
    };
    let beat = |runs_done: u64| {
        let body = json!({"attempt": 1, "runs_done": runs_done}).to_string();
        let (app, lease) = (&app, &lease);
        async move {
            app.post_held(&format!("/v1/batches/{batch}/heartbeat"), &body, lease)
                .await
        }
    };
    for absurd in [i64::MAX as u64, 1_000_000_000, runs + 1] {
        let p = beat(absurd).await.problem(StatusCode::UNPROCESSABLE_ENTITY);
        assert!(p["detail"].as_str().unwrap().contains("runs_done"), "{p}");
    }
    assert_eq!(beat(runs).await.status, StatusCode::OK);
    for path in ["/v1/studies".to_string(), format!("/v1/studies/{id}")] {
        let a = app.get(&path).await;
        assert_eq!(a.status, StatusCode::OK, "{path}");
    }
    let status = app.get(&format!("/v1/studies/{id}")).await.json();
    let percent = status["progress"]["percent"].as_f64().unwrap();
    assert!((0.0..=100.0).contains(&percent), "{status}");
    assert_eq!(status["progress"]["runs_done"], runs);
}

#[tokio::test]
async fn worker_bodies_have_their_own_small_limits() {
    let app = TestApp::new(&[]);
    app.submit_ishigami(8).await;
    // A 1 MB worker name is refused unread, as are a big heartbeat and failure.
    let name = json!({"worker": "x".repeat(1 << 20)}).to_string();
    let p = app
        .post("/v1/leases", &name)
        .await
        .problem(StatusCode::PAYLOAD_TOO_LARGE);
    assert!(p["detail"].as_str().unwrap().contains("4096"), "{p}");
    // Names: characters, not bytes; no control characters.
    let long = json!({"worker": "é".repeat(201)}).to_string();
    let p = app
        .post("/v1/leases", &long)
        .await
        .problem(StatusCode::BAD_REQUEST);
    assert_eq!(p["errors"][0]["field"], "worker");
    let ok = json!({"worker": "é".repeat(200)}).to_string();
    let held = app.post("/v1/leases", &ok).await;
    assert_eq!(held.status, StatusCode::OK);
    let held = held.json();
    let huge = json!({"attempt": 1, "message": "m".repeat(1 << 20)}).to_string();
    let path = format!("/v1/batches/{}/failure", held["batch_id"]);
    app.post_held(&path, &huge, &held)
        .await
        .problem(StatusCode::PAYLOAD_TOO_LARGE);
    let forged = json!({"worker": "w\nINFO forged"}).to_string();
    app.post("/v1/leases", &forged)
        .await
        .problem(StatusCode::BAD_REQUEST);
}

#[tokio::test]
async fn failure_messages_are_bounded_and_fenced_before_they_count() {
    let app = TestApp::new(&["--max-failure-message-chars", "100"]);
    app.submit_ishigami(8).await;
    let lease = app.lease("w").await;
    let batch = lease["batch_id"].as_i64().unwrap();
    let path = format!("/v1/batches/{batch}/failure");
    let long = json!({"attempt": 1, "message": "m".repeat(101)}).to_string();
    let p = app
        .post_held(&path, &long, &lease)
        .await
        .problem(StatusCode::UNPROCESSABLE_ENTITY);
    assert_eq!(p["errors"][0]["field"], "message");
    // A stale attempt is refused and counts nothing.
    let stale = json!({"attempt": 2, "message": "x"}).to_string();
    app.post_held(&path, &stale, &lease)
        .await
        .problem(StatusCode::CONFLICT);
    let ok = json!({"attempt": 1, "message": "diverged"}).to_string();
    assert_eq!(
        app.post_held(&path, &ok, &lease).await.status,
        StatusCode::NO_CONTENT
    );
}
