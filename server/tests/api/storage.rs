//! A disk that misbehaves under the server (docs/service.md §3.8): the database file moved or
//! deleted while the server runs, a restart beside a log without its database, an output
//! damaged on disk. The server goes not-ready or refuses to start with a clear error; it never
//! takes writes nobody will read, starts empty beside lost work, or serves damaged numbers.

use crate::helpers::{honest, lease, problem, spawn_app, submit_ishigami};
use clap::Parser;
use serde_json::json;
use vbi_server::config::Config;
use vbi_server::Application;
use vbi_tests::Api;

#[test]
fn a_moved_database_turns_healthz_and_writes_not_ready_until_it_is_back() {
    let app = spawn_app(&[]);
    assert_eq!(app.get("/healthz").status, 200);
    let moved = app.database.with_extension("moved");
    std::fs::rename(&app.database, &moved).unwrap();
    let health = app.get("/healthz");
    let p = problem(&health, 503);
    assert_eq!(p["type"], "/problems/not-ready");
    assert!(p["detail"].as_str().unwrap().contains("moved"), "{p}");
    let submit = app.post(
        "/v1/studies",
        &crate::helpers::ishigami_definition(8).to_string(),
        None,
    );
    assert_eq!(problem(&submit, 503)["type"], "/problems/not-ready");
    std::fs::rename(&moved, &app.database).unwrap();
    assert_eq!(app.get("/healthz").status, 200);
    submit_ishigami(&app, 8);
}

#[test]
fn a_restart_refuses_to_start_empty_beside_the_log_of_a_moved_database() {
    let app = spawn_app(&[]);
    let database = app.database.clone();
    let id = submit_ishigami(&app, 8);
    let moved = database.with_extension("moved");
    std::fs::rename(&database, &moved).unwrap();
    // The server stops with the file gone: its log stays where it was, not checkpointed
    // (into the moved file) and not deleted.
    let dir = app.stop_keeping_files();
    let mut wal = database.clone().into_os_string();
    wal.push("-wal");
    assert!(std::path::Path::new(&wal).exists(), "the log is kept");
    let runtime = tokio::runtime::Runtime::new().unwrap();
    let build = |path: &std::path::Path| {
        let config = Config::try_parse_from([
            "vbi-server",
            "--listen",
            "127.0.0.1:0",
            "--local-workers",
            "0",
            "--database",
            path.to_str().unwrap(),
        ])
        .unwrap();
        runtime.block_on(Application::build(config))
    };
    let e = build(&database)
        .err()
        .expect("no empty start beside the log");
    assert!(e.to_string().contains("-wal"), "{e}");
    assert!(!database.exists(), "no empty database was created");
    // Put back, the database opens with the study of its log.
    std::fs::rename(&moved, &database).unwrap();
    let app = crate::helpers::spawn_app_in(dir, &[]);
    assert_eq!(app.study(&id)["id"], id);
}

#[test]
fn a_damaged_stored_output_is_refused_never_served() {
    let app = spawn_app(&["--rows-per-batch", "4"]);
    let id = app.submit(&json!({
        "name": "t", "model": {"kind": "ishigami"}, "samples": 8,
        "phase_sets": 1, "sampler": "sobol", "seed": 1,
    }));
    let l = lease(&app, "w");
    let body = json!({"attempt": l["attempt"], "output": honest(&l)}).to_string();
    let a = app.post_held(&format!("/v1/batches/{}/result", l["batch_id"]), &body, &l);
    assert_eq!(a.status, 200, "{}", a.body);
    // 8 bytes of the stored output flipped on disk, as a damaged page would.
    let conn = rusqlite::Connection::open(&app.database).unwrap();
    conn.busy_timeout(std::time::Duration::from_secs(10))
        .unwrap();
    let mut bytes: Vec<u8> = conn
        .query_row("SELECT output FROM batches WHERE state = 'done'", [], |r| {
            r.get(0)
        })
        .unwrap();
    bytes[8..16].copy_from_slice(&(-2.1e210f64).to_le_bytes());
    conn.execute(
        "UPDATE batches SET output = ?1 WHERE state = 'done'",
        [&bytes],
    )
    .unwrap();
    let results = app.get(&format!("/v1/studies/{id}/results"));
    let p = problem(&results, 503);
    assert_eq!(p["type"], "/problems/not-ready");
    assert!(p["detail"].as_str().unwrap().contains("checksum"), "{p}");
}
