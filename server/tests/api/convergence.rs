//! docs/physics.md §8: the server checks every accepted study's pilot runs off the request
//! path; its status shows the report as soon as it has run, and the results carry it — the very
//! report `vbi-worker study` prints, since both check the same document the same way.

use crate::helpers::spawn_app;
use serde_json::{json, Value};
use std::time::{Duration, Instant};
use vbi_shared::convergence::StudyConvergence;
use vbi_tests::Api;

/// The paper's truck, plain 5-mode strain: under-resolved (5 against 10 modes moves it > 1 %).
fn plain_five_modes() -> Value {
    json!({
        "name": "plain five modes",
        "model": {
            "kind": "vbi",
            "scenario": {"bridge": {"modes": 5, "static_correction": false},
                         "road": {"class": "A", "frequencies": 60}},
            "speed": {"min": 20.0, "max": 30.0},
            "bands": [{"name": "low", "min_hz": 0.2, "max_hz": 4.6},
                      {"name": "high", "min_hz": 4.6, "max_hz": 12.5}]
        },
        "samples": 4,
        "phase_sets": 1,
        "outputs": ["dif_strain", "dif_displacement"],
        "seed": 1
    })
}

#[test]
fn a_submitted_study_is_checked_at_once_and_its_results_carry_the_check() {
    // No workers yet: the check runs on the server while the study waits in the queue.
    let app = spawn_app(&[]);
    let definition = plain_five_modes();
    let id = app.submit(&definition);
    let start = Instant::now();
    let status = loop {
        let status = app.study(&id);
        if status["convergence"]["status"] != "pending" {
            break status;
        }
        assert!(
            start.elapsed() < Duration::from_secs(60),
            "never checked: {status}"
        );
        std::thread::sleep(Duration::from_millis(50));
    };
    assert_eq!(status["state"], "pending", "checked before any batch ran");
    let convergence = &status["convergence"];
    let expected = serde_json::to_value(StudyConvergence::of_study(&definition)).unwrap();
    assert_eq!(convergence, &expected);
    assert_eq!(convergence["status"], "checked");
    assert_eq!(convergence["converged"], false, "{convergence}");
    let warning = &convergence["warnings"][0];
    assert_eq!(
        (&warning["output"], &warning["refinement"]),
        (&json!("dif_strain"), &json!("modes")),
        "{convergence}"
    );
    assert!(warning["advice"]
        .as_str()
        .unwrap()
        .contains("model.scenario.bridge.modes"));
    // Partial results carry the check too.
    assert_eq!(app.results(&id)["convergence"], expected);
    app.stop().expect("a clean shutdown");
}
