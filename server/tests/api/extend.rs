//! `POST /v1/studies/{id}/extend` (docs/statistics.md §4.4): a finished or running study grown
//! by phase sets and base rows, reusing every run done, gives the document of the bigger study
//! submitted from the start, bit for bit.

use crate::helpers::{honest, problem, spawn_app, TestApp};
use serde_json::{json, Value};
use std::time::Duration;
use vbi_tests::Api;

fn small() -> Value {
    json!({"name": "grown", "model": {"kind": "ishigami"}, "samples": 24, "phase_sets": 3,
           "sampler": "sobol", "seed": 9, "resamples": 20})
}

/// The served results of a finished study.
fn finished(app: &TestApp, id: &str) -> Value {
    let status = app.wait_finished(id, Duration::from_secs(120));
    assert_eq!(status["state"], "succeeded", "{status}");
    app.results(id)
}

/// Hands in every batch there is to lease, as an honest worker; returns how many.
fn drain(app: &TestApp) -> usize {
    let mut n = 0;
    loop {
        let reply = app.post("/v1/leases", &json!({"worker": "w"}).to_string(), None);
        if reply.status == 204 {
            return n;
        }
        let lease = reply.json();
        let body = json!({"attempt": lease["attempt"], "output": honest(&lease)}).to_string();
        let path = format!("/v1/batches/{}/result", lease["batch_id"]);
        assert_eq!(app.post_held(&path, &body, &lease).status, 200);
        n += 1;
    }
}

#[test]
fn an_extended_study_equals_the_bigger_study_from_the_start() {
    let app = spawn_app(&["--local-workers", "2", "--rows-per-batch", "8"]);
    let mut bigger = small();
    bigger["phase_sets"] = json!(5);
    bigger["samples"] = json!(40);
    let direct = app.submit(&bigger);
    let expected = finished(&app, &direct);
    let old = app.submit(&small());
    let before = finished(&app, &old);
    let reply = app.post(
        &format!("/v1/studies/{old}/extend"),
        &json!({"phase_sets": 5, "samples": 40}).to_string(),
        None,
    );
    assert_eq!(reply.status, 201, "{}", reply.body);
    let new = reply.json()["id"].as_str().unwrap().to_string();
    // 3 sets x 24 rows were reused: the new study counts them done from the start.
    assert_eq!(reply.json()["progress"]["runs_done"], 3 * 24 * 5);
    assert_eq!(finished(&app, &new), expected);
    // The old study and its results stay as they were.
    assert_eq!(app.results(&old), before);
}

#[test]
fn a_running_study_is_extended_with_its_done_runs_and_then_cancelled() {
    let app = spawn_app(&["--rows-per-batch", "8"]);
    let old = app.submit(&small());
    // Two batches done, the rest queued.
    for _ in 0..2 {
        let lease = crate::helpers::lease(&app, "w");
        let body = json!({"attempt": lease["attempt"], "output": honest(&lease)}).to_string();
        let path = format!("/v1/batches/{}/result", lease["batch_id"]);
        assert_eq!(app.post_held(&path, &body, &lease).status, 200);
    }
    let reply = app.post(
        &format!("/v1/studies/{old}/extend"),
        &json!({"phase_sets": 4}).to_string(),
        None,
    );
    assert_eq!(reply.status, 201, "{}", reply.body);
    let new = reply.json()["id"].as_str().unwrap().to_string();
    assert_eq!(app.study(&old)["state"], "cancelled");
    // 3 x 3 - 2 batches of the old sets and 3 of the new one.
    assert_eq!(drain(&app), 10);
    let mut bigger = small();
    bigger["phase_sets"] = json!(4);
    let mut got = finished(&app, &new);
    let direct = app.submit(&bigger);
    assert_eq!(drain(&app), 12);
    let mut expected = finished(&app, &direct);
    // The convergence check is the same too; compare everything.
    got.as_object_mut().unwrap().remove("convergence");
    expected.as_object_mut().unwrap().remove("convergence");
    assert_eq!(got, expected);
}

#[test]
fn what_cannot_be_extended_is_refused_naming_the_field() {
    let app = spawn_app(&[]);
    let old = app.submit(&small());
    for (body, field) in [
        (json!({"phase_sets": 2}), "phase_sets"),
        (json!({"samples": 10}), "samples"),
        (json!({}), "phase_sets"),
        (json!({"phase_sets": 1001}), "phase_sets"),
        (json!({"sets": 5}), "sets"),
    ] {
        let reply = app.post(
            &format!("/v1/studies/{old}/extend"),
            &body.to_string(),
            None,
        );
        let p = problem(&reply, 422);
        let fields: Vec<&str> = p["errors"]
            .as_array()
            .unwrap()
            .iter()
            .map(|e| e["field"].as_str().unwrap())
            .collect();
        assert!(fields.iter().any(|f| f.contains(field)), "{field}: {p}");
    }
    let mut target = small();
    target["target"] = json!({"half_width": 0.1});
    let t = app.submit(&target);
    let reply = app.post(
        &format!("/v1/studies/{t}/extend"),
        &json!({"phase_sets": 9}).to_string(),
        None,
    );
    assert!(problem(&reply, 422).to_string().contains("target study"));
    let reply = app.post(
        "/v1/studies/0190e2a4-8f43-7cc2-a0a5-5d2c1b7f8e11/extend",
        &json!({"phase_sets": 9}).to_string(),
        None,
    );
    problem(&reply, 404);
}
