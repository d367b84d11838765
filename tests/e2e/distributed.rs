//! A study run by separate worker processes gives the same results as `vbi-worker study`.

use std::time::Duration;
use vbi_tests::{ishigami, reference_results, Api, Server, Worker};

#[test]
fn two_workers_reproduce_the_local_study_bit_for_bit() {
    // A batch split (7 rows) unlike the local run's, over two processes of two threads.
    let server = Server::start(&["--rows-per-batch", "7"]);
    let definition = ishigami("two workers", 96, 3);
    let id = server.submit(&definition);
    let _a = Worker::start(&server.url, &["--threads", "2", "--name", "a"]);
    let _b = Worker::start(&server.url, &["--threads", "2", "--name", "b"]);
    let status = server.wait_finished(&id, Duration::from_secs(60));
    assert_eq!(status["state"], "succeeded", "{status}");
    assert_eq!(status["progress"]["runs_done"], 96 * 3 * 5);
    assert_eq!(status["progress"]["batches"]["done"], 3 * 14); // ceil(96 / 7) per set
    let results = server.results(&id);
    assert_eq!(results["partial"], false);
    // serde_json compares numbers as f64 exactly: equality here is bit-for-bit.
    assert_eq!(results, reference_results(&definition));
    let workers = server.get("/v1/workers").json();
    let names: Vec<&str> = workers["workers"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|w| w["batches_done"].as_u64().unwrap() > 0)
        .map(|w| w["worker"].as_str().unwrap())
        .collect();
    assert!(names.len() >= 2, "both processes took part: {workers}");
}

#[test]
fn a_speed_sweep_through_external_workers_is_the_local_sweep_with_its_plots() {
    // 17 speeds x 3 bridges in batches of 5 points over two worker processes.
    let server = Server::start(&["--rows-per-batch", "5"]);
    let definition = serde_json::json!({"name": "sweep over workers", "model": {
        "kind": "speed_sweep",
        "scenario": {"bridge": {"span": 20.0, "modes": 3},
                     "vehicle": {"kind": "moving_forces", "axles": [{"load": 1e5, "offset": 0}]},
                     "approach": 0.0},
        "speed": {"min": 8.0, "max": 24.0, "count": 17},
        "bridge_frequency": {"min_hz": 2.0, "max_hz": 3.0, "count": 3}},
        "outputs": ["dif_displacement", "normalized_acceleration"]});
    let id = server.submit(&definition);
    let _a = Worker::start(&server.url, &["--threads", "1", "--name", "a"]);
    let _b = Worker::start(&server.url, &["--threads", "2", "--name", "b"]);
    let status = server.wait_finished(&id, Duration::from_secs(120));
    assert_eq!(status["state"], "succeeded", "{status}");
    assert_eq!(server.results(&id), reference_results(&definition));
    let plots = server.get(&format!("/v1/studies/{id}/plots")).json();
    assert_eq!(plots["plots"].as_array().map(Vec::len), Some(2), "{plots}");
    let svg = server.get(&format!("/v1/studies/{id}/plots/dif_displacement.svg"));
    assert!(svg.body.starts_with("<svg"), "{}", svg.body);
}

#[test]
fn embedded_workers_run_a_study_with_one_command() {
    let server = Server::start(&["--local-workers", "2", "--rows-per-batch", "16"]);
    let definition = serde_json::json!({
        "name": "g", "model": {"kind": "g_function", "a": [0.0, 1.0, 4.5, 9.0, 99.0],
        "groups": [[0, 1], [2], [3, 4]]}, "samples": 64, "phase_sets": 2, "sampler": "random",
        "seed": 5
    });
    let id = server.submit(&definition);
    let status = server.wait_finished(&id, Duration::from_secs(60));
    assert_eq!(status["state"], "succeeded", "{status}");
    assert_eq!(server.results(&id), reference_results(&definition));
    // The design in SALib's layout: per phase set, N (G + 2) rows of X and of Y.
    let export = server.get(&format!("/v1/studies/{id}/export")).json();
    let sets = export["phase_sets"].as_array().expect("phase sets");
    assert_eq!(sets.len(), 2);
    assert_eq!(sets[0]["x"].as_array().unwrap().len(), 64 * 5);
    assert_eq!(sets[0]["y"]["y"].as_array().unwrap().len(), 64 * 5);
    assert_eq!(export["problem"]["num_vars"], 5);
}

#[test]
fn partial_results_cover_the_phase_sets_done_so_far() {
    let server = Server::start(&["--rows-per-batch", "32"]);
    let definition = ishigami("partial", 64, 2);
    let id = server.submit(&definition);
    // Before any work: nothing complete, marked partial.
    let before = server.results(&id);
    assert_eq!(before["partial"], true, "{before}");
    // Hand in the two batches of phase set 0 by hand (computed with the shared library).
    let study = vbi_shared::study::Study::from_value(&definition).unwrap();
    let mut handed = Vec::new();
    for _ in 0..2 {
        let lease = server
            .post("/v1/leases", r#"{"worker":"test"}"#, None)
            .json();
        assert_eq!(lease["spec"]["phase_set"], 0, "in order within a study");
        let spec = serde_json::from_value(lease["spec"].clone()).unwrap();
        let output = study
            .evaluate(&spec, &mut |_| std::ops::ControlFlow::Continue(()))
            .unwrap()
            .unwrap();
        let body = serde_json::json!({"attempt": lease["attempt"], "output": output});
        let path = format!("/v1/batches/{}/result", lease["batch_id"]);
        assert_eq!(
            server.post_held(&path, &body.to_string(), &lease).status,
            200
        );
        handed.push(output);
        if handed.len() == 1 {
            // Half of phase set 0: its indices on the 32 rows done, as the library computes them.
            let half = server.results(&id);
            let expected = serde_json::to_value(study.aggregate(&handed).unwrap()).unwrap();
            assert_eq!(half["outputs"], expected["outputs"], "{half}");
            assert_eq!(half["outputs"]["y"]["per_phase_set"][0]["rows_done"], 32);
            assert_eq!(half["phase_sets_complete"], serde_json::json!([]));
        }
    }
    let partial = server.results(&id);
    assert_eq!(partial["partial"], true);
    assert_eq!(
        partial["phase_sets_complete"],
        serde_json::json!([0]),
        "{partial}"
    );
    let status = server.study(&id);
    assert_eq!(status["state"], "running");
    assert_eq!(status["progress"]["percent"], 50.0);
}
