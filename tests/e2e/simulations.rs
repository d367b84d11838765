//! `POST /v1/simulations`: one run answered synchronously, equal to `vbi-worker simulate`.

use serde_json::{json, Value};
use std::process::Command;
use vbi_tests::{binaries, Api, Server};

const SCENARIO: &str = include_str!("../../examples/scenario-pirton-lane.json");

#[test]
fn a_simulation_over_http_equals_vbi_worker_simulate() {
    let server = Server::start(&["--local-workers", "0"]);
    let reply = server.post("/v1/simulations", SCENARIO, None);
    assert_eq!(reply.status, 200, "{}", reply.body);
    let over_http = reply.json();

    let path = std::env::temp_dir().join(format!("vbi-sim-{}.json", std::process::id()));
    std::fs::write(&path, SCENARIO).unwrap();
    let out = Command::new(&binaries().worker)
        .arg("simulate")
        .arg(&path)
        .output()
        .expect("vbi-worker simulate runs");
    std::fs::remove_file(&path).ok();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let mut local: Value = serde_json::from_slice(&out.stdout).unwrap();
    // The command line adds a person-facing note for the fitted preset; the numbers must match.
    local.as_object_mut().unwrap().remove("note");
    assert_eq!(over_http, local);

    let with_history = server.post("/v1/simulations?history=true", SCENARIO, None);
    assert_eq!(with_history.status, 200, "{}", with_history.body);
    let answer = with_history.json();
    assert_eq!(answer["dif_displacement"], over_http["dif_displacement"]);
    assert!(answer["history"].is_object(), "{}", answer["history"]);
}

#[test]
fn bad_scenarios_are_refused_naming_the_field() {
    let server = Server::start(&["--local-workers", "0"]);
    let mut scenario: Value = serde_json::from_str(SCENARIO).unwrap();
    scenario.as_object_mut().unwrap().remove("speed");
    let cases = [
        (scenario.to_string(), 422, "speed"),
        (
            json!({"speed": 20.0, "bridge": {"span": -1.0}}).to_string(),
            422,
            "bridge.span",
        ),
        (
            json!({"speed": 20.0, "brige": {}}).to_string(),
            422,
            "brige",
        ),
        (
            json!({"speed": 0.1, "solver": {"time_step": 1e-5}}).to_string(),
            422,
            "speed",
        ),
        ("{\"speed\": ".to_string(), 400, ""),
    ];
    for (body, status, field) in cases {
        let reply = server.post("/v1/simulations", &body, None);
        assert_eq!(reply.status, status, "{body}: {}", reply.body);
        assert_eq!(reply.content_type, "application/problem+json");
        if !field.is_empty() {
            let problem = reply.json();
            let fields: Vec<&str> = problem["errors"]
                .as_array()
                .unwrap()
                .iter()
                .map(|e| e["field"].as_str().unwrap())
                .collect();
            assert!(fields.contains(&field), "{body}: {fields:?}");
        }
    }
    let reply = server.post("/v1/simulations?histroy=true", SCENARIO, None);
    assert_eq!(reply.status, 400, "{}", reply.body);
}
