//! Batches sized for the crowd (docs/service.md §6.1): a simulator study submitted while many
//! workers are active is cut into batches no shorter than `2 W / C` seconds of one core (W the
//! active workers, C `--hand-in-ceiling`), the plan the shared model gives for that crowd; a
//! study submitted before the workers came keeps the batches it was cut into; workers that
//! only asked for work while there was none count as much as workers that were given some.

use crate::helpers::{lease, no_lease, spawn_app, TestApp};
use serde_json::{json, Value};
use vbi_shared::study::{BatchSizing, Crowd, Study};
use vbi_tests::Api;

/// The paper's Table IV study, as in `examples/`.
fn table_iv() -> Value {
    serde_json::from_str(include_str!("../../../examples/paper-table-iv.json")).unwrap()
}

/// The row ranges of a study's batches, in plan order, read from the database.
fn batches(app: &TestApp, id: &str) -> Vec<(u32, u32, u32)> {
    let conn = rusqlite::Connection::open(&app.database).unwrap();
    let mut stmt = conn
        .prepare(
            "SELECT phase_set, row_start, row_end FROM batches WHERE study_id = ?1 ORDER BY id",
        )
        .unwrap();
    stmt.query_map([id], |r| Ok((r.get(0)?, r.get(1)?, r.get(2)?)))
        .unwrap()
        .collect::<Result<_, _>>()
        .unwrap()
}

/// The row ranges of the shared model's plan of `study` for `workers` at a ceiling of 100
/// hand-ins a second.
fn plan_for(study: &Study, workers: u32) -> Vec<(u32, u32, u32)> {
    BatchSizing::DEFAULT
        .plan(
            study,
            &Crowd {
                workers,
                ceiling_per_second: 100.0,
            },
        )
        .iter()
        .map(|b| (b.phase_set, b.row_start, b.row_end))
        .collect()
}

#[test]
fn a_study_submitted_to_many_active_workers_gets_batches_no_shorter_than_2w_over_c() {
    let app = spawn_app(&["--hand-in-ceiling", "100"]);
    let definition = table_iv();
    let study = Study::from_value(&definition).unwrap();
    let row_seconds = f64::from(study.runs_per_row()) * study.work_per_run() as f64 * 0.03e-9;
    let model = |workers| plan_for(&study, workers);
    // No worker yet: cut for one, the plain batches and a shrinking tail.
    let before = app.submit(&definition);
    assert_eq!(batches(&app, &before), model(1));
    assert_eq!(batches(&app, &before).len(), 120 + 3 + 1);
    // 50 workers become active: each is given a lease.
    for i in 0..50 {
        lease(&app, &format!("w{i}"));
    }
    let after = app.submit(&definition);
    let plan = batches(&app, &after);
    assert_eq!(plan, model(50), "the model's plan for 50 workers");
    assert_ne!(plan, model(1));
    let shortest = 2.0 * 50.0 / 100.0;
    for (r, start, end) in &plan {
        let seconds = f64::from(end - start) * row_seconds;
        assert!(
            seconds >= shortest,
            "phase set {r} rows {start}..{end}: {seconds:.3} s, under 2W/C = {shortest} s"
        );
    }
    // The first study's batches were not recut when the workers came.
    assert_eq!(batches(&app, &before).len(), 124);
}

#[test]
fn workers_that_asked_for_work_and_found_none_are_the_crowd_the_next_study_is_cut_for() {
    // A farm idle between studies: its workers' lease requests are answered 204 and the store
    // records none of them, yet the next study must be cut for all of them, not for one.
    let app = spawn_app(&["--hand-in-ceiling", "100"]);
    let definition = table_iv();
    let study = Study::from_value(&definition).unwrap();
    let model = |workers| plan_for(&study, workers);
    // 30 workers on the single route and 20 threads in one exchange, each asking twice.
    for _ in 0..2 {
        for i in 0..30 {
            no_lease(&app, &format!("w{i}"));
        }
        let names: Vec<String> = (0..20).map(|i| format!("m-t{i}")).collect();
        let reply = app.post("/v1/exchanges", &json!({"leases": names}).to_string(), None);
        assert_eq!(reply.status, 200, "{}", reply.body);
        let leases = reply.json()["leases"].clone();
        assert_eq!(leases.as_array().map(Vec::len), Some(20), "{leases}");
        assert!(leases
            .as_array()
            .unwrap()
            .iter()
            .all(|l| l["lease"].is_null()));
    }
    let workers = app.get("/v1/workers").json();
    assert_eq!(
        workers["workers"].as_array().map(Vec::len),
        Some(0),
        "none recorded: {workers}"
    );
    let id = app.submit(&definition);
    assert_eq!(
        batches(&app, &id),
        model(50),
        "the model's plan for 50 workers"
    );
    assert_ne!(model(50), model(1));
}
