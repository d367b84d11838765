//! Partial results: aggregated once per version of a running study's done batches.

use super::{honest, TestApp};
use axum::http::StatusCode;
use serde_json::{json, Value};
use std::sync::atomic::Ordering;
use vbi_shared::batch::BatchOutput;
use vbi_shared::study::Study;

async fn hand_in_next(app: &TestApp) -> BatchOutput {
    let lease = app.lease("w").await;
    let output = honest(&lease);
    let body = json!({"attempt": lease["attempt"], "output": output}).to_string();
    let path = format!("/v1/batches/{}/result", lease["batch_id"]);
    let a = app.post_held(&path, &body, &lease).await;
    assert_eq!(
        a.status,
        StatusCode::OK,
        "{}",
        String::from_utf8_lossy(&a.body)
    );
    output
}

#[tokio::test]
async fn partial_results_are_aggregated_once_per_version_of_the_done_batches() {
    let app = TestApp::new(&["--rows-per-batch", "4"]);
    let definition = json!({
        "name": "polled", "model": {"kind": "ishigami"}, "samples": 8,
        "phase_sets": 3, "sampler": "sobol", "seed": 1,
    });
    let a = app.post("/v1/studies", &definition.to_string()).await;
    assert_eq!(a.status, StatusCode::CREATED);
    let id = a.json()["id"].as_str().unwrap().to_string();
    let path = format!("/v1/studies/{id}/results");
    let aggregations = || {
        app.state
            .metrics
            .partial_aggregations
            .load(Ordering::Relaxed)
    };
    // Phase set 0 complete (2 batches of 4 rows).
    hand_in_next(&app).await;
    hand_in_next(&app).await;
    let first = app.get(&path).await;
    assert_eq!(first.status, StatusCode::OK);
    assert_eq!(first.json()["partial"], true);
    assert_eq!(first.json()["phase_sets_complete"], json!([0]));
    assert_eq!(aggregations(), 1);
    // No new batch: the same bytes, no new aggregation.
    let second = app.get(&path).await;
    assert!(second.body == first.body, "the cached bytes");
    assert_eq!(aggregations(), 1);
    // A new batch invalidates; concurrent readers of the new version share one computation.
    hand_in_next(&app).await;
    let (x, y) = tokio::join!(app.get(&path), app.get(&path));
    assert_eq!(aggregations(), 2);
    assert!(x.body == y.body, "both readers got the same document");
    assert_eq!(x.json()["runs_completed"], 60, "the new batch is counted");
    // Phase set 1 is not complete yet: it enters with its 4 rows done.
    assert_eq!(x.json()["phase_sets_complete"], json!([0]));
    let sets = &x.json()["outputs"]["y"]["per_phase_set"];
    assert_eq!(sets[1]["phase_set"], 1);
    assert_eq!(sets[1]["rows_done"], 4);
    assert_eq!(sets[0], first.json()["outputs"]["y"]["per_phase_set"][0]);
    hand_in_next(&app).await;
    let third = app.get(&path).await;
    assert_eq!(aggregations(), 3);
    assert_eq!(third.json()["phase_sets_complete"], json!([0, 1]));
}

#[tokio::test]
async fn the_streamed_export_has_the_bytes_of_the_whole_document() {
    let app = TestApp::new(&["--rows-per-batch", "4"]);
    let definition = json!({
        "name": "exported", "model": {"kind": "ishigami"}, "samples": 8,
        "phase_sets": 3, "sampler": "sobol", "seed": 7,
    });
    let a = app.post("/v1/studies", &definition.to_string()).await;
    let id = a.json()["id"].as_str().unwrap().to_string();
    let study = Study::from_value(&definition).unwrap();
    let path = format!("/v1/studies/{id}/export");
    // The in-memory document, as the export was built before it was streamed.
    let whole = |outputs: &[BatchOutput]| {
        serde_json::to_string(&study.salib_export(outputs).unwrap()).unwrap()
    };
    let mut outputs = Vec::new();
    let empty = app.get(&path).await;
    assert_eq!(empty.status, StatusCode::OK);
    assert_eq!(String::from_utf8(empty.body).unwrap(), whole(&outputs));
    // Phase sets 0 and 1 complete, 2 half done: only the complete ones, in order.
    for _ in 0..5 {
        outputs.push(hand_in_next(&app).await);
    }
    let partial = String::from_utf8(app.get(&path).await.body).unwrap();
    assert_eq!(partial, whole(&outputs));
    let v: Value = serde_json::from_str(&partial).unwrap();
    assert_eq!(v["phase_sets"].as_array().unwrap().len(), 2);
    outputs.push(hand_in_next(&app).await);
    let full = String::from_utf8(app.get(&path).await.body).unwrap();
    assert_eq!(full, whole(&outputs));
    assert_eq!(
        app.get("/v1/studies/01a282aa-0000-7000-8000-000000000000/export")
            .await
            .status,
        StatusCode::NOT_FOUND
    );
}
