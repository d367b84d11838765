//! `POST /v1/plans` (docs/statistics.md §4.2): the plan of a pilot's results, given in the body
//! or by the id of a finished study, is the one `vbi-worker plan` prints of those results.

use crate::helpers::{problem, spawn_app};
use serde_json::json;
use std::time::Duration;
use vbi_shared::study::plan::{plan, PlanRequest};
use vbi_shared::study::StudyResults;
use vbi_tests::Api;

#[test]
fn a_plan_through_the_api_is_the_plan_of_the_pilots_results() {
    let app = spawn_app(&["--local-workers", "2"]);
    let pilot = json!({"name": "pilot", "model": {"kind": "g_function", "a": [0, 1, 9]},
                       "samples": 32, "phase_sets": 6, "seed": 3, "resamples": 20});
    let id = app.submit(&pilot);
    assert_eq!(
        app.wait_finished(&id, Duration::from_secs(60))["state"],
        "succeeded"
    );
    let results = app.results(&id);
    let own: StudyResults = serde_json::from_value(results.clone()).unwrap();
    // What `vbi-worker plan RESULTS --runs 40000` prints: the same function on the same
    // document.
    let expected = serde_json::to_value(
        plan(
            &own,
            &PlanRequest {
                runs: Some(40_000),
                half_width: None,
                min_samples: None,
            },
        )
        .unwrap(),
    )
    .unwrap();
    for body in [
        json!({"study": id, "runs": 40_000}),
        json!({"results": results, "runs": 40_000}),
    ] {
        let reply = app.post("/v1/plans", &body.to_string(), None);
        assert_eq!(reply.status, 200, "{}", reply.body);
        assert_eq!(reply.json(), expected);
    }
    // Bad requests name their field.
    for (body, field) in [
        (json!({"runs": 100}), "results"),
        (
            json!({"study": id, "results": results, "runs": 100}),
            "results",
        ),
        (json!({"study": id, "half_width": 2.0}), "half_width"),
        (json!({"study": id, "runs": 10}), "runs"),
        (json!({"study": id, "runs": 1000, "budget": 1}), "budget"),
    ] {
        let p = problem(&app.post("/v1/plans", &body.to_string(), None), 422);
        assert!(
            p["errors"][0]["field"].as_str().unwrap().contains(field),
            "{p}"
        );
    }
    // A pilot whose confidence level is no probability (the fuzzer sent 4e161) is refused,
    // not a panic of the t quantile.
    for conf in [4.2e161, 1.0, 0.0, -0.5] {
        let mut odd = results.clone();
        odd["conf_level"] = json!(conf);
        let body = json!({"results": odd, "runs": 40_000});
        let p = problem(&app.post("/v1/plans", &body.to_string(), None), 422);
        assert_eq!(p["errors"][0]["field"], "results.conf_level", "{p}");
    }
    let missing = app.post(
        "/v1/plans",
        &json!({"study": "0190e2a4-8f43-7cc2-a0a5-5d2c1b7f8e11", "runs": 1000}).to_string(),
        None,
    );
    problem(&missing, 404);
}
