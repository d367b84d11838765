//! Verified workers: invented values are caught, the worker quarantined, its work requeued.

use super::{honest, TestApp};
use axum::http::StatusCode;
use serde_json::{json, Value};
use vbi_shared::batch::BatchOutput;

async fn hand_in(app: &TestApp, lease: &Value, output: &BatchOutput) -> super::Answer {
    let body = json!({"attempt": lease["attempt"], "output": output}).to_string();
    app.post_held(
        &format!("/v1/batches/{}/result", lease["batch_id"]),
        &body,
        lease,
    )
    .await
}

#[tokio::test]
async fn a_worker_that_invents_values_is_caught_quarantined_and_undone() {
    let app = TestApp::new(&[
        "--rows-per-batch",
        "2",
        "--verify-fraction",
        "0",
        "--verify-first-batches",
        "2",
    ]);
    let id = app.submit_ishigami(8).await;
    // First batch: true values, checked (a first batch) and accepted.
    let first = app.lease("liar").await;
    assert_eq!(
        hand_in(&app, &first, &honest(&first)).await.status,
        StatusCode::OK
    );
    // Second batch: values of the right shape, each one ulp off the truth.
    let second = app.lease("liar").await;
    let mut forged = honest(&second);
    for v in &mut forged.values {
        *v = f64::from_bits(v.to_bits() ^ 1);
    }
    let p = hand_in(&app, &second, &forged)
        .await
        .problem(StatusCode::UNPROCESSABLE_ENTITY);
    assert_eq!(p["type"], "/problems/result-mismatch", "{p}");
    // Quarantined: visible, and its leases refused.
    let workers = app.get("/v1/workers").await.json();
    let liar = &workers["workers"][0];
    assert_eq!(liar["worker"], "liar");
    assert!(
        liar["quarantined"].as_str().unwrap().contains("recomputed"),
        "{liar}"
    );
    let metrics = String::from_utf8(app.get("/metrics").await.body).unwrap();
    assert!(
        metrics.contains("\nvbi_workers_quarantined 1\n"),
        "{metrics}"
    );
    assert!(
        metrics.contains("\nvbi_spot_check_mismatches_total 1\n"),
        "{metrics}"
    );
    let refused = app
        .post("/v1/leases", &json!({"worker": "liar"}).to_string())
        .await;
    refused.problem(StatusCode::FORBIDDEN);
    // Its accepted batch is requeued along with the refused one: nothing of it is kept.
    let status = app.get(&format!("/v1/studies/{id}")).await.json();
    assert_eq!(status["progress"]["batches"]["done"], 0, "{status}");
    assert_eq!(status["progress"]["batches"]["queued"], 4, "{status}");
    // An honest worker computes the whole study.
    for _ in 0..4 {
        let lease = app.lease("honest").await;
        assert_eq!(
            hand_in(&app, &lease, &honest(&lease)).await.status,
            StatusCode::OK
        );
    }
    let status = app.get(&format!("/v1/studies/{id}")).await.json();
    assert_eq!(status["progress"]["batches"]["done"], 4, "{status}");
}

#[tokio::test]
async fn later_batches_are_checked_at_the_configured_fraction() {
    // Every row checked: a lie in the last row of a late batch is caught too.
    let app = TestApp::new(&[
        "--rows-per-batch",
        "4",
        "--verify-fraction",
        "1",
        "--verify-first-batches",
        "0",
    ]);
    app.submit_ishigami(8).await;
    let first = app.lease("w").await;
    assert_eq!(
        hand_in(&app, &first, &honest(&first)).await.status,
        StatusCode::OK
    );
    let second = app.lease("w").await;
    let mut forged = honest(&second);
    *forged.values.last_mut().unwrap() += 1.0;
    hand_in(&app, &second, &forged)
        .await
        .problem(StatusCode::UNPROCESSABLE_ENTITY);
    let metrics = String::from_utf8(app.get("/metrics").await.body).unwrap();
    assert!(
        metrics.contains("\nvbi_spot_check_rows_total 8\n"),
        "{metrics}"
    );
    assert!(metrics.contains("\nvbi_result_rows_total 8\n"), "{metrics}");
}
