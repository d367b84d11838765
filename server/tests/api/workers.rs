//! Greedy and many workers (docs/service.md §3.3, §3.9): a worker is recorded only once it
//! gets a lease, the list of workers comes a page at a time, one worker name holds a bounded
//! number of leases, a lease lives no longer than its lifetime however often it beats, and a
//! study's progress never goes back.

use crate::helpers::{lease, no_lease, problem, spawn_app, submit_ishigami};
use serde_json::{json, Value};
use std::collections::BTreeSet;
use std::time::{Duration, Instant};
use vbi_tests::Api;

#[test]
fn asking_for_work_records_no_worker_and_the_list_comes_a_page_at_a_time() {
    let app = spawn_app(&["--rows-per-batch", "1"]);
    for i in 0..50 {
        no_lease(&app, &format!("idle-{i}"));
    }
    let list = app.get("/v1/workers").json();
    assert_eq!(list["workers"], json!([]), "no lease, no record");
    assert!(list.get("next_page_token").is_none());
    submit_ishigami(&app, 8);
    let names: BTreeSet<String> = (0..5).map(|i| format!("w{i}")).collect();
    for name in &names {
        lease(&app, name);
    }
    let mut seen = BTreeSet::new();
    let mut path = "/v1/workers?page_size=2".to_string();
    let mut pages = 0;
    loop {
        let page = app.get(&path).json();
        pages += 1;
        let workers = page["workers"].as_array().unwrap();
        assert!(workers.len() <= 2, "{page}");
        for w in workers {
            assert!(
                seen.insert(w["worker"].as_str().unwrap().to_string()),
                "{page}"
            );
        }
        match page["next_page_token"].as_str() {
            Some(token) => path = format!("/v1/workers?page_size=2&page_token={token}"),
            None => break,
        }
    }
    assert_eq!((seen, pages), (names, 3));
    let p = problem(&app.get("/v1/workers?page_size=0"), 400);
    assert_eq!(p["errors"][0]["field"], "page_size");
    let p = problem(&app.get("/v1/workers?page_token=nonsense"), 400);
    assert_eq!(p["errors"][0]["field"], "page_token");
}

#[test]
fn one_worker_holds_a_bounded_number_of_leases() {
    let app = spawn_app(&["--rows-per-batch", "1", "--max-leases-per-worker", "3"]);
    submit_ishigami(&app, 8);
    for _ in 0..3 {
        lease(&app, "greedy");
    }
    let a = app.post("/v1/leases", &json!({"worker": "greedy"}).to_string(), None);
    let p = problem(&a, 409);
    assert!(
        p["detail"]
            .as_str()
            .unwrap()
            .contains("--max-leases-per-worker"),
        "{p}"
    );
    lease(&app, "other");
}

fn beat(app: &crate::helpers::TestApp, l: &Value, runs_done: u64) -> u16 {
    let body = json!({"attempt": l["attempt"], "runs_done": runs_done}).to_string();
    app.post_held(
        &format!("/v1/batches/{}/heartbeat", l["batch_id"]),
        &body,
        l,
    )
    .status
}

#[test]
fn a_lease_lives_no_longer_than_its_lifetime_and_progress_never_goes_back() {
    let app = spawn_app(&[
        "--rows-per-batch",
        "8",
        "--lease-seconds",
        "0.6",
        "--max-lease-lifetime-seconds",
        "2",
    ]);
    let id = submit_ishigami(&app, 8);
    let l = lease(&app, "holder");
    let started = Instant::now();
    assert_eq!(beat(&app, &l, 16), 200);
    assert_eq!(beat(&app, &l, 0), 200);
    assert_eq!(
        app.study(&id)["progress"]["runs_done"],
        16,
        "never back to 0"
    );
    // Beats every 0.2 s: refused once the lease has lived 2 s, not before 1.8 s.
    let refused_after = loop {
        std::thread::sleep(Duration::from_millis(200));
        if beat(&app, &l, 16) != 200 {
            break started.elapsed();
        }
        assert!(
            started.elapsed() < Duration::from_secs(10),
            "the lease never ended"
        );
    };
    assert!(
        refused_after >= Duration::from_millis(1800),
        "{refused_after:?}"
    );
    // The batch goes back to the queue, for another worker.
    vbi_tests::wait_until(Duration::from_secs(10), || {
        app.post("/v1/leases", &json!({"worker": "next"}).to_string(), None)
            .status
            == 200
    });
}
