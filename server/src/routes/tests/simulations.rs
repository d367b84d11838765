//! `POST /v1/simulations` and `POST /v1/studies` within the server's limits.

use super::TestApp;
use axum::http::StatusCode;
use serde_json::{json, Value};

fn scenario() -> Value {
    serde_json::from_str(include_str!(
        "../../../../examples/scenario-pirton-lane.json"
    ))
    .unwrap()
}

#[tokio::test]
async fn a_simulation_over_the_work_limit_is_refused_naming_its_fields() {
    let app = TestApp::new(&[]);
    // The 1 KB request: 200 modes, 100 000 harmonics, dt 1e-4 (35 s of CPU before).
    let mut heavy = scenario();
    heavy["bridge"]["modes"] = json!(200);
    heavy["road"]["frequencies"] = json!(100_000);
    heavy["solver"]["time_step"] = json!(1e-4);
    let started = std::time::Instant::now();
    let p = app
        .post("/v1/simulations", &heavy.to_string())
        .await
        .problem(StatusCode::UNPROCESSABLE_ENTITY);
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
    let small = TestApp::new(&["--max-simulation-work", "1e5"]);
    small
        .post("/v1/simulations", &scenario().to_string())
        .await
        .problem(StatusCode::UNPROCESSABLE_ENTITY);
    let a = app.post("/v1/simulations", &scenario().to_string()).await;
    assert_eq!(
        a.status,
        StatusCode::OK,
        "{}",
        String::from_utf8_lossy(&a.body)
    );
}

#[tokio::test]
async fn simulations_beyond_the_concurrency_limit_are_told_to_retry() {
    let app = TestApp::new(&["--max-concurrent-simulations", "1"]);
    let running = app
        .state
        .gates
        .simulations
        .clone()
        .try_acquire_owned()
        .unwrap();
    let a = app.post("/v1/simulations", &scenario().to_string()).await;
    a.problem(StatusCode::SERVICE_UNAVAILABLE);
    assert_eq!(a.headers["retry-after"], "1");
    drop(running);
    let a = app.post("/v1/simulations", &scenario().to_string()).await;
    assert_eq!(a.status, StatusCode::OK);
}

#[tokio::test]
async fn unfinished_studies_are_bounded_but_replays_are_answered() {
    let app = TestApp::new(&["--max-pending-studies", "1"]);
    let study = json!({"name": "p", "model": {"kind": "ishigami"}, "samples": 8,
                       "phase_sets": 1, "seed": 1})
    .to_string();
    let key = [("idempotency-key", "k1")];
    let first = app.post_with("/v1/studies", &study, &key).await;
    assert_eq!(first.status, StatusCode::CREATED);
    let second = app.post("/v1/studies", &study).await;
    let p = second.problem(StatusCode::TOO_MANY_REQUESTS);
    assert!(
        p["detail"]
            .as_str()
            .unwrap()
            .contains("--max-pending-studies"),
        "{p}"
    );
    assert_eq!(second.headers["retry-after"], "10");
    let replay = app.post_with("/v1/studies", &study, &key).await;
    assert_eq!(replay.status, StatusCode::CREATED);
    assert_eq!(replay.json()["id"], first.json()["id"]);
}

#[test]
fn a_crossing_stops_when_its_client_goes_away_mid_run() {
    // 90 modes on a smooth road at 10 m/s: about 1.7 million steps, seconds of CPU. The flag is
    // raised 100 ms in, as dropping the request raises it; the crossing checks it every 1024
    // steps and ends with the "client went away" problem instead of a summary.
    let mut long = scenario();
    long["bridge"]["modes"] = json!(90);
    long["road"] = Value::Null;
    long["speed"] = json!(10.0);
    let bytes = long.to_string().into_bytes();
    let cancel = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    let raise = {
        let cancel = cancel.clone();
        std::thread::spawn(move || {
            std::thread::sleep(std::time::Duration::from_millis(100));
            cancel.store(true, std::sync::atomic::Ordering::Relaxed);
        })
    };
    let answer = crate::services::simulations::run(&bytes, false, 1e12, &cancel);
    raise.join().unwrap();
    let e =
        crate::problem::ApiError::from(answer.expect_err("a cancelled crossing gives no summary"));
    assert_eq!(e.status(), StatusCode::SERVICE_UNAVAILABLE, "{e:?}");
    // The same scenario uncancelled runs to its end.
    let short = {
        let mut s = long.clone();
        s["bridge"]["modes"] = json!(5);
        s.to_string().into_bytes()
    };
    let flag = std::sync::atomic::AtomicBool::new(false);
    assert!(crate::services::simulations::run(&short, false, 1e12, &flag).is_ok());
}
