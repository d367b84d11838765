//! `POST /v1/simulations` and `POST /v1/studies` within the server's limits.

use crate::helpers::{problem, raw, raw_send, spawn_app};
use serde_json::{json, Value};
use std::time::{Duration, Instant};
use vbi_tests::Api;

const JSON: (&str, &str) = ("content-type", "application/json");

fn scenario() -> Value {
    serde_json::from_str(include_str!("../../../examples/scenario-pirton-lane.json")).unwrap()
}

#[test]
fn a_simulation_over_the_work_limit_is_refused_naming_its_fields() {
    let app = spawn_app(&[]);
    // The 1 KB request: 200 modes, 100 000 harmonics, dt 1e-4 (35 s of CPU before).
    let mut heavy = scenario();
    heavy["bridge"]["modes"] = json!(200);
    heavy["road"]["frequencies"] = json!(100_000);
    heavy["solver"]["time_step"] = json!(1e-4);
    let started = Instant::now();
    let p = problem(&app.post("/v1/simulations", &heavy.to_string(), None), 422);
    assert!(
        started.elapsed().as_secs_f64() < 5.0,
        "refused before running"
    );
    let fields: Vec<&str> = p["errors"]
        .as_array()
        .unwrap()
        .iter()
        .map(|e| e["field"].as_str().unwrap())
        .collect();
    assert_eq!(
        fields,
        ["bridge.modes", "road.frequencies", "solver.time_step"],
        "{p}"
    );
    assert!(
        p["detail"]
            .as_str()
            .unwrap()
            .contains("--max-simulation-work"),
        "{p}"
    );
    // The example itself is well within the default limit, and over a small one.
    let small = spawn_app(&["--max-simulation-work", "1e5"]);
    problem(
        &small.post("/v1/simulations", &scenario().to_string(), None),
        422,
    );
    let a = app.post("/v1/simulations", &scenario().to_string(), None);
    assert_eq!(a.status, 200, "{}", a.body);
}

#[test]
fn simulations_beyond_the_concurrency_limit_are_told_to_retry() {
    let app = spawn_app(&["--max-concurrent-simulations", "1"]);
    // A crossing of seconds (90 modes on a smooth road at 10 m/s) holds the one permit while
    // its client waits; closing its connection ends it.
    let mut long = scenario();
    long["bridge"]["modes"] = json!(90);
    long["road"] = Value::Null;
    long["speed"] = json!(10.0);
    let send_long = || raw_send(&app, "POST", "/v1/simulations", &[JSON], &long.to_string());
    let mut running = send_long();
    let example = scenario().to_string();
    let start = Instant::now();
    let a = loop {
        std::thread::sleep(Duration::from_millis(100));
        let a = raw(&app, "POST", "/v1/simulations", &[JSON], &example);
        if a.status != 200 {
            break a;
        }
        // The example took the permit first, so the long crossing was told to retry (or has
        // not started): send it again, as its client would.
        running = send_long();
        assert!(
            start.elapsed() < Duration::from_secs(30),
            "the long crossing never held the permit"
        );
    };
    a.problem(503);
    assert_eq!(a.header("retry-after"), Some("1"));
    drop(running);
    // Once it is released, a simulation is answered again.
    vbi_tests::wait_until(Duration::from_secs(60), || {
        let a = raw(&app, "POST", "/v1/simulations", &[JSON], &example);
        match a.status {
            503 => false,
            status => {
                assert_eq!(status, 200, "{}", a.body);
                true
            }
        }
    });
}

#[test]
fn unfinished_studies_are_bounded_but_replays_are_answered() {
    let app = spawn_app(&["--max-pending-studies", "1"]);
    let study = json!({"name": "p", "model": {"kind": "ishigami"}, "samples": 8,
                       "phase_sets": 1, "seed": 1})
    .to_string();
    let key = ("idempotency-key", "k1");
    let first = raw(&app, "POST", "/v1/studies", &[JSON, key], &study);
    assert_eq!(first.status, 201);
    let second = raw(&app, "POST", "/v1/studies", &[JSON], &study);
    let p = second.problem(429);
    assert!(
        p["detail"]
            .as_str()
            .unwrap()
            .contains("--max-pending-studies"),
        "{p}"
    );
    assert_eq!(second.header("retry-after"), Some("10"));
    let replay = raw(&app, "POST", "/v1/studies", &[JSON, key], &study);
    assert_eq!(replay.status, 201);
    assert_eq!(replay.json()["id"], first.json()["id"]);
}
