//! Partial results: aggregated once per version of a running study's done batches, within
//! the partial results' CPU budget (`--partial-results-cpu-share`).

use crate::helpers::{honest, lease, raw, spawn_app, wait_checked, TestApp};
use clap::Parser;
use serde_json::{json, Value};
use std::time::Duration;
use vbi_server::config::Config;
use vbi_shared::batch::BatchOutput;
use vbi_shared::study::Study;
use vbi_tests::Api;

fn hand_in_next(app: &TestApp) -> BatchOutput {
    let lease = lease(app, "w");
    let output = honest(&lease);
    let body = json!({"attempt": lease["attempt"], "output": output}).to_string();
    let path = format!("/v1/batches/{}/result", lease["batch_id"]);
    let a = app.post_held(&path, &body, &lease);
    assert_eq!(a.status, 200, "{}", a.body);
    output
}

#[test]
fn partial_results_are_aggregated_once_per_version_of_the_done_batches() {
    let app = spawn_app(&["--rows-per-batch", "4"]);
    let definition = json!({
        "name": "polled", "model": {"kind": "ishigami"}, "samples": 8,
        "phase_sets": 3, "sampler": "sobol", "seed": 1,
    });
    let id = app.submit(&definition);
    // The convergence check is part of the version: once it has run, only batches change it.
    wait_checked(&app, &id);
    let path = format!("/v1/studies/{id}/results");
    let aggregations = || app.metric("vbi_partial_aggregations_total");
    // Phase set 0 complete (2 batches of 4 rows).
    hand_in_next(&app);
    hand_in_next(&app);
    let first = app.get(&path);
    assert_eq!(first.status, 200);
    assert_eq!(first.json()["partial"], true);
    assert_eq!(first.json()["phase_sets_complete"], json!([0]));
    assert_eq!(aggregations(), 1.0);
    // No new batch: the same bytes, no new aggregation.
    let second = app.get(&path);
    assert!(second.body == first.body, "the cached bytes");
    assert_eq!(aggregations(), 1.0);
    // A new batch invalidates; concurrent readers of the new version share one computation.
    hand_in_next(&app);
    let (x, y) = std::thread::scope(|s| {
        let x = s.spawn(|| app.get(&path));
        let y = s.spawn(|| app.get(&path));
        (x.join().unwrap(), y.join().unwrap())
    });
    assert_eq!(aggregations(), 2.0);
    assert!(x.body == y.body, "both readers got the same document");
    assert_eq!(x.json()["runs_completed"], 60, "the new batch is counted");
    // Phase set 1 is not complete yet: it enters with its 4 rows done.
    assert_eq!(x.json()["phase_sets_complete"], json!([0]));
    let sets = &x.json()["outputs"]["y"]["per_phase_set"];
    assert_eq!(sets[1]["phase_set"], 1);
    assert_eq!(sets[1]["rows_done"], 4);
    assert_eq!(sets[0], first.json()["outputs"]["y"]["per_phase_set"][0]);
    hand_in_next(&app);
    let third = app.get(&path);
    assert_eq!(aggregations(), 3.0);
    assert_eq!(third.json()["phase_sets_complete"], json!([0, 1]));
}

#[test]
fn past_the_budget_a_read_is_served_the_last_document_with_its_age() {
    // A millionth of a core banks 10 µs: the first aggregation spends it, and the bank takes
    // far longer than the test to refill.
    let app = spawn_app(&[
        "--rows-per-batch",
        "4",
        "--partial-results-cpu-share",
        "0.000001",
    ]);
    let definition = json!({
        "name": "budgeted", "model": {"kind": "ishigami"}, "samples": 8,
        "phase_sets": 3, "sampler": "sobol", "seed": 1,
    });
    let id = app.submit(&definition);
    wait_checked(&app, &id);
    let path = format!("/v1/studies/{id}/results");
    let read = || {
        let r = raw(&app, "GET", &path, &[], "");
        assert_eq!(r.status, 200, "{}", r.body);
        r
    };
    let counts = || {
        (
            app.metric("vbi_partial_aggregations_total"),
            app.metric("vbi_partial_results_stale_total"),
        )
    };
    hand_in_next(&app);
    hand_in_next(&app);
    // The first read is computed whatever the budget.
    let first = read();
    assert_eq!(first.json()["runs_completed"], 40);
    assert_eq!(counts(), (1.0, 0.0));
    let age = |r: &crate::helpers::RawReply| -> u64 {
        r.header("age")
            .expect("partial results carry their Age")
            .parse()
            .expect("whole seconds")
    };
    assert!(age(&first) <= 1, "just computed");
    // A new batch: the budget is spent, so the older document, at once, with its age.
    hand_in_next(&app);
    std::thread::sleep(Duration::from_millis(1100));
    let stale = read();
    assert!(stale.body == first.body, "the last document's bytes");
    assert_eq!(stale.json()["runs_completed"], 40, "it says what it covers");
    assert_eq!(counts(), (1.0, 1.0));
    assert!(age(&stale) >= 1, "older than a second: {}", age(&stale));
    // Once the study succeeds its stored results are served, whatever the budget, without Age.
    for _ in 0..3 {
        hand_in_next(&app);
    }
    vbi_tests::wait_until(Duration::from_secs(60), || {
        app.study(&id)["state"] == "succeeded"
    });
    let done = read();
    assert_eq!(done.json()["partial"], false);
    assert_eq!(done.json()["runs_completed"], 120);
    assert_eq!(done.header("age"), None);
    assert_eq!(counts(), (1.0, 1.0));
    // The header is documented.
    let spec = app.get("/openapi.json").json();
    let ok = &spec["paths"]["/v1/studies/{id}/results"]["get"]["responses"]["200"];
    assert_eq!(ok["headers"]["Age"]["schema"]["type"], "integer", "{ok}");
}

#[test]
fn the_partial_results_share_is_refused_outside_zero_to_one() {
    for bad in ["0", "1.5", "x", "-0.1", "NaN"] {
        let flag = format!("--partial-results-cpu-share={bad}");
        let e = Config::try_parse_from(["vbi-server", &flag])
            .expect_err(bad)
            .to_string();
        assert!(
            e.contains("--partial-results-cpu-share") && e.contains("(0, 1]"),
            "{bad}: {e}"
        );
    }
    for good in ["1", "0.1", "0.000001"] {
        let config = Config::try_parse_from(["vbi-server", "--partial-results-cpu-share", good])
            .expect(good);
        assert_eq!(
            config.limits.partial_results_cpu_share,
            good.parse::<f64>().unwrap()
        );
    }
    let default = Config::try_parse_from(["vbi-server"]).unwrap();
    assert_eq!(default.limits.partial_results_cpu_share, 0.1);
}

#[test]
fn the_streamed_export_has_the_bytes_of_the_whole_document() {
    let app = spawn_app(&["--rows-per-batch", "4"]);
    let definition = json!({
        "name": "exported", "model": {"kind": "ishigami"}, "samples": 8,
        "phase_sets": 3, "sampler": "sobol", "seed": 7,
    });
    let id = app.submit(&definition);
    let study = Study::from_value(&definition).unwrap();
    let path = format!("/v1/studies/{id}/export");
    // The in-memory document, as the export was built before it was streamed.
    let whole = |outputs: &[BatchOutput]| {
        serde_json::to_string(&study.salib_export(outputs).unwrap()).unwrap()
    };
    let mut outputs = Vec::new();
    let empty = app.get(&path);
    assert_eq!(empty.status, 200);
    assert_eq!(empty.body, whole(&outputs));
    // Phase sets 0 and 1 complete, 2 half done: only the complete ones, in order.
    for _ in 0..5 {
        outputs.push(hand_in_next(&app));
    }
    let partial = app.get(&path).body;
    assert_eq!(partial, whole(&outputs));
    let v: Value = serde_json::from_str(&partial).unwrap();
    assert_eq!(v["phase_sets"].as_array().unwrap().len(), 2);
    outputs.push(hand_in_next(&app));
    let full = app.get(&path).body;
    assert_eq!(full, whole(&outputs));
    assert_eq!(
        app.get("/v1/studies/01a282aa-0000-7000-8000-000000000000/export")
            .status,
        404
    );
}
