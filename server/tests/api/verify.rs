//! Verified workers: invented values are caught, the worker quarantined, its work requeued.

use crate::helpers::{honest, lease, problem, spawn_app, submit_ishigami, TestApp};
use serde_json::{json, Value};
use vbi_shared::batch::BatchOutput;
use vbi_tests::{Api, Reply};

fn hand_in(app: &TestApp, lease: &Value, output: &BatchOutput) -> Reply {
    let body = json!({"attempt": lease["attempt"], "output": output}).to_string();
    app.post_held(
        &format!("/v1/batches/{}/result", lease["batch_id"]),
        &body,
        lease,
    )
}

#[test]
fn a_worker_that_invents_values_is_caught_quarantined_and_undone() {
    let app = spawn_app(&[
        "--rows-per-batch",
        "2",
        "--verify-fraction",
        "0",
        "--verify-first-batches",
        "2",
    ]);
    let id = submit_ishigami(&app, 8);
    // First batch: true values, checked (a first batch) and accepted.
    let first = lease(&app, "liar");
    assert_eq!(hand_in(&app, &first, &honest(&first)).status, 200);
    // Second batch: values of the right shape, each one ulp off the truth.
    let second = lease(&app, "liar");
    let mut forged = honest(&second);
    for v in &mut forged.values {
        *v = f64::from_bits(v.to_bits() ^ 1);
    }
    let p = problem(&hand_in(&app, &second, &forged), 422);
    assert_eq!(p["type"], "/problems/result-mismatch", "{p}");
    // Quarantined: visible, and its leases refused.
    let workers = app.get("/v1/workers").json();
    let liar = &workers["workers"][0];
    assert_eq!(liar["worker"], "liar");
    assert!(
        liar["quarantined"].as_str().unwrap().contains("recomputed"),
        "{liar}"
    );
    let metrics = app.get("/metrics").body;
    assert!(
        metrics.contains("\nvbi_workers_quarantined 1\n"),
        "{metrics}"
    );
    assert!(
        metrics.contains("\nvbi_spot_check_mismatches_total 1\n"),
        "{metrics}"
    );
    let refused = app.post("/v1/leases", &json!({"worker": "liar"}).to_string(), None);
    problem(&refused, 403);
    // Its accepted batch is requeued along with the refused one: nothing of it is kept.
    let status = app.study(&id);
    assert_eq!(status["progress"]["batches"]["done"], 0, "{status}");
    assert_eq!(status["progress"]["batches"]["queued"], 4, "{status}");
    // An honest worker computes the whole study.
    for _ in 0..4 {
        let lease = lease(&app, "honest");
        assert_eq!(hand_in(&app, &lease, &honest(&lease)).status, 200);
    }
    let status = app.study(&id);
    assert_eq!(status["progress"]["batches"]["done"], 4, "{status}");
}

#[test]
fn later_batches_are_checked_at_the_configured_fraction() {
    // Every row checked: a lie in the last row of a late batch is caught too.
    let app = spawn_app(&[
        "--rows-per-batch",
        "4",
        "--verify-fraction",
        "1",
        "--verify-first-batches",
        "0",
    ]);
    submit_ishigami(&app, 8);
    let first = lease(&app, "w");
    assert_eq!(hand_in(&app, &first, &honest(&first)).status, 200);
    let second = lease(&app, "w");
    let mut forged = honest(&second);
    *forged.values.last_mut().unwrap() += 1.0;
    problem(&hand_in(&app, &second, &forged), 422);
    let metrics = app.get("/metrics").body;
    assert!(
        metrics.contains("\nvbi_spot_check_rows_total 8\n"),
        "{metrics}"
    );
    assert!(metrics.contains("\nvbi_result_rows_total 8\n"), "{metrics}");
}
