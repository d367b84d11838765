//! A speed sweep through the server: refused with field-named errors and nothing queued when
//! bad; run by the embedded workers in batches, its results equal to the in-process study's, and
//! its Fig. 5 plots served once it has finished.

use crate::helpers::spawn_app;
use serde_json::{json, Value};
use std::ops::ControlFlow;
use std::time::Duration;
use vbi_shared::batch::BatchSpec;
use vbi_shared::convergence::{PublishedResults, StudyConvergence};
use vbi_shared::study::Study;
use vbi_tests::{ishigami, Api};

fn sweep(speed_count: u32) -> Value {
    json!({
        "name": "sweep in process",
        "model": {
            "kind": "speed_sweep",
            "scenario": {
                "bridge": {"span": 20.0, "modes": 3},
                "vehicle": {"kind": "moving_forces", "axles": [{"load": 1.0e5, "offset": 0.0}]},
                "approach": 0.0
            },
            "speed": {"min": 8.0, "max": 24.0, "count": speed_count},
            "bridge_frequency": {"min_hz": 2.0, "max_hz": 3.0, "count": 3}
        },
        "outputs": ["dif_displacement", "dif_strain"],
        "seed": 3
    })
}

/// The results document computed in this process, as `vbi-worker study` computes it.
fn in_process(definition: &Value) -> Value {
    let study = Study::from_value(definition).unwrap();
    let outputs: Vec<_> = study
        .plan(5)
        .iter()
        .map(|b| {
            study
                .evaluate(b, &mut |_| ControlFlow::Continue(()))
                .unwrap()
                .unwrap()
        })
        .collect();
    serde_json::to_value(PublishedResults {
        results: &study.aggregate_document(&outputs).unwrap(),
        convergence: &StudyConvergence::of_study(definition),
    })
    .unwrap()
}

#[test]
fn a_sweep_runs_in_batches_and_serves_its_plots() {
    let app = spawn_app(&["--local-workers", "2", "--rows-per-batch", "7"]);
    // Bad ranges: every field named, nothing queued.
    let mut bad = sweep(0);
    bad["model"]["bridge_frequency"]["min_hz"] = json!(-1.0);
    let reply = app.post("/v1/studies", &bad.to_string(), None);
    assert_eq!(reply.status, 422, "{}", reply.body);
    let fields: Vec<String> = reply.json()["errors"]
        .as_array()
        .unwrap()
        .iter()
        .map(|e| e["field"].as_str().unwrap().to_string())
        .collect();
    assert!(
        fields.contains(&"model.speed.count".to_string())
            && fields.contains(&"model.bridge_frequency.min_hz".to_string()),
        "{fields:?}"
    );
    assert_eq!(app.get("/v1/studies").json()["studies"], json!([]));

    let definition = sweep(33);
    let id = app.submit(&definition);
    let status = app.wait_finished(&id, Duration::from_secs(120));
    assert_eq!(status["state"], "succeeded", "{status}");
    // 99 points in batches of 7.
    assert_eq!(status["progress"]["batches"]["done"], 15, "{status}");
    let results = app.results(&id);
    assert_eq!(results, in_process(&definition));
    assert_eq!(results["kind"], "speed_sweep");
    // The pilot runs were checked, and the status shows the same report as the results.
    assert_eq!(results["convergence"]["status"], "checked", "{results}");
    assert_eq!(
        app.get(&format!("/v1/studies/{id}")).json()["convergence"],
        results["convergence"]
    );
    assert!(results["outputs"]["dif_displacement"]["critical_ratios"].is_array());

    let list = app.get(&format!("/v1/studies/{id}/plots")).json();
    let names: Vec<&str> = list["plots"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| p["name"].as_str().unwrap())
        .collect();
    assert_eq!(names, ["dif_displacement", "dif_strain"]);
    let href = list["plots"][0]["href"].as_str().unwrap();
    let svg = app.get(href);
    assert_eq!(
        (svg.status, svg.content_type.as_str()),
        (200, "image/svg+xml")
    );
    assert!(svg.body.starts_with("<svg") && svg.body.contains("omega_s"));
    assert_eq!(
        app.get(&format!("/v1/studies/{id}/plots/nothing.svg"))
            .status,
        404
    );
    assert_eq!(
        app.get(&format!("/v1/studies/{id}/plots/dif_strain.png"))
            .status,
        404
    );
    // A sensitivity study has its indices' bars instead.
    let other = app.submit(&vbi_tests::ishigami("indices", 8, 1));
    app.wait_finished(&other, Duration::from_secs(60));
    let list = app.get(&format!("/v1/studies/{other}/plots")).json();
    assert_eq!(list["plots"][0]["name"], "indices_y", "{list}");
    let svg = app.get(&format!("/v1/studies/{other}/plots/indices_y.svg"));
    assert!(svg.body.starts_with("<svg"), "{}", svg.body);
    // And the convergence of its indices over phase sets, as `vbi-worker study --plot` draws it.
    assert_eq!(list["plots"][1]["name"], "convergence_y", "{list}");
    let svg = app.get(&format!("/v1/studies/{other}/plots/convergence_y.svg"));
    assert_eq!(svg.status, 200);
    assert!(svg.body.starts_with("<svg"), "{}", svg.body);
}

#[test]
fn a_running_study_serves_the_plots_of_its_complete_phase_sets_marked_partial() {
    // One batch per phase set; no workers but the test, which hands in phase set 0 only.
    let app = spawn_app(&["--rows-per-batch", "16"]);
    let definition = ishigami("partial plots", 16, 2);
    let id = app.submit(&definition);
    let none = app.get(&format!("/v1/studies/{id}/plots")).json();
    assert_eq!(
        (&none["partial"], &none["plots"]),
        (&json!(true), &json!([]))
    );
    let lease = app
        .post("/v1/leases", &json!({"worker": "w"}).to_string(), None)
        .json();
    let spec: BatchSpec = serde_json::from_value(lease["spec"].clone()).unwrap();
    assert_eq!(spec.phase_set, 0, "{lease}");
    let study = Study::from_value(&definition).unwrap();
    let output = study
        .evaluate(&spec, &mut |_| ControlFlow::Continue(()))
        .unwrap()
        .unwrap();
    let body = json!({"attempt": lease["attempt"], "output": output}).to_string();
    let path = format!("/v1/batches/{}/result", lease["batch_id"]);
    assert_eq!(app.post_held(&path, &body, &lease).status, 200);
    // Phase set 0 is complete: its indices are drawn, marked partial.
    let list = app.get(&format!("/v1/studies/{id}/plots")).json();
    assert_eq!(list["partial"], true, "{list}");
    assert_eq!(list["plots"][0]["name"], "indices_y", "{list}");
    let svg = app.get(list["plots"][0]["href"].as_str().unwrap());
    assert_eq!(
        (svg.status, svg.content_type.as_str()),
        (200, "image/svg+xml")
    );
    assert!(svg.body.starts_with("<svg") && svg.body.contains("x1"));
    assert_eq!(app.study(&id)["state"], "running");
}
