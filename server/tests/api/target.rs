//! Target studies through the server (docs/statistics.md §4.3): the aggregator queues the next
//! checkpoint until the target is met, on any number of embedded workers and through a
//! restart, giving `vbi-worker study`'s document.

use crate::helpers::{honest, lease, problem, spawn_app, spawn_app_in, TestApp};
use serde_json::{json, Value};
use std::ops::ControlFlow;
use std::time::Duration;
use vbi_shared::batch::BatchOutput;
use vbi_shared::study::{Study, TargetState};
use vbi_tests::Api;

/// An Ishigami study that stops when every index is within ±0.08, checkpoints every 2 sets.
fn target_study() -> Value {
    json!({"name": "target", "model": {"kind": "ishigami"}, "samples": 32, "phase_sets": 2,
           "sampler": "random", "seed": 3, "resamples": 20,
           "target": {"half_width": 0.08, "checkpoint_every": 2, "max_phase_sets": 40}})
}

/// The results `vbi-worker study` computes: checkpoint by checkpoint, in one process.
fn reference(definition: &Value) -> Value {
    let study = Study::from_value(definition).unwrap();
    let run = |plan: Vec<vbi_shared::batch::BatchSpec>| -> Vec<BatchOutput> {
        plan.iter()
            .map(|b| {
                study
                    .evaluate(b, &mut |_| ControlFlow::Continue(()))
                    .unwrap()
                    .unwrap()
            })
            .collect()
    };
    let mut outputs = run(study.plan(32));
    let mut planned = study.definition().phase_sets;
    while let Some(p) = study.target_progress(&outputs).unwrap() {
        if p.state != TargetState::Running {
            break;
        }
        outputs.extend(run(study.plan_range(32, planned..p.phase_sets)));
        planned = p.phase_sets;
    }
    serde_json::to_value(study.aggregate(&outputs).unwrap()).unwrap()
}

/// The served results without the convergence check, which `reference` does not run.
fn indices(app: &TestApp, id: &str) -> Value {
    let mut results = app.results(id);
    results.as_object_mut().unwrap().remove("convergence");
    results
}

#[test]
fn a_target_study_gives_the_same_document_on_one_and_three_workers() {
    let expected = reference(&target_study());
    let stop = expected["target"]["phase_sets"].as_u64().unwrap();
    assert_eq!(
        expected["target"]["state"], "target_met",
        "{}",
        expected["target"]
    );
    assert!(stop > 2, "the target needs more than the first checkpoint");
    for (workers, rows) in [("1", "32"), ("3", "5")] {
        let app = spawn_app(&["--local-workers", workers, "--rows-per-batch", rows]);
        let id = app.submit(&target_study());
        let status = app.wait_finished(&id, Duration::from_secs(120));
        assert_eq!(status["state"], "succeeded", "{status}");
        assert_eq!(indices(&app, &id), expected, "{workers} workers");
        // The status shows where it stopped and the half-widths there.
        let target = &status["target"];
        assert_eq!(target["state"], "target_met", "{status}");
        assert_eq!(target["phase_sets"], stop);
        assert_eq!(target["indices"], expected["target"]["indices"]);
        assert_eq!(status["progress"]["runs_total"], stop * 32 * 5);
        assert_eq!(status["progress"]["runs_done"], stop * 32 * 5);
    }
}

#[test]
fn a_target_study_decides_the_same_after_a_restart() {
    let app = spawn_app(&["--rows-per-batch", "16"]);
    let id = app.submit(&target_study());
    // The first checkpoint (2 sets of 2 batches) by hand, then the server stops.
    for _ in 0..4 {
        let lease = lease(&app, "w");
        let output = honest(&lease);
        let body = json!({"attempt": lease["attempt"], "output": output}).to_string();
        let path = format!("/v1/batches/{}/result", lease["batch_id"]);
        assert_eq!(app.post_held(&path, &body, &lease).status, 200);
    }
    vbi_tests::wait_until(Duration::from_secs(30), || {
        app.study(&id)["progress"]["runs_total"] == 4 * 32 * 5
    });
    let running = app.study(&id);
    assert_eq!(running["target"]["state"], "running", "{running}");
    assert_eq!(running["target"]["checkpoint"], 2);
    assert!(running["target"]["projected_runs"].as_u64().unwrap() > 2 * 32 * 5);
    let dir = app.stop_keeping_files();
    let app = spawn_app_in(dir, &["--local-workers", "2", "--rows-per-batch", "16"]);
    let status = app.wait_finished(&id, Duration::from_secs(120));
    assert_eq!(status["state"], "succeeded", "{status}");
    assert_eq!(indices(&app, &id), reference(&target_study()));
}

#[test]
fn a_bad_target_is_a_422_naming_each_field_and_its_range() {
    let app = spawn_app(&[]);
    let mut definition = target_study();
    definition["target"] = json!({"half_width": 0.0, "max_phase_sets": 1001,
        "checkpoint_every": 0, "max_runs": 5,
        "indices": [{"output": "y", "group": "speed", "index": "ST"}]});
    let reply = app.post("/v1/studies", &definition.to_string(), None);
    let p = problem(&reply, 422);
    let fields: Vec<&str> = p["errors"]
        .as_array()
        .unwrap()
        .iter()
        .map(|e| e["field"].as_str().unwrap())
        .collect();
    for field in [
        "target.half_width",
        "target.max_phase_sets",
        "target.checkpoint_every",
        "target.max_runs",
        "target.indices[0].group",
    ] {
        assert!(fields.contains(&field), "{field}: {p}");
    }
    assert!(p.to_string().contains("(0, 1)"), "{p}");
}
