//! The capacity simulation at a small N (docs/service.md §6): simulated workers speaking the
//! real protocol to the real server hand in every batch exactly once, and the served results
//! are those of `vbi-worker study`, bit for bit. The figures at N = 100 to 10 000 come from
//! `.ci/bench-capacity` (release, not run in CI).

use std::time::Duration;
use vbi_tests::load::{simulate, Plan, Report};
use vbi_tests::{reference_results, Api, Server};

/// Runs `workers` simulated worker threads, `threads` a machine, on an Ishigami study of 3
/// batches a worker (seeded `seed`) against a fresh server, and checks what every crowd must
/// do: every batch leased and handed in exactly once, a heartbeat a batch, each worker busy
/// its 3 × 0.8 s, and the served results those of `vbi-worker study`. Returns the report.
fn run_crowd(workers: usize, threads: usize, seed: u64) -> Report {
    let (rows, per_worker) = (4u64, 3u64);
    let batches = workers as u64 * per_worker;
    let server = Server::start(&[
        "--rows-per-batch",
        &rows.to_string(),
        "--max-lease-waiters",
        "64",
        "--lease-seconds",
        "2",
    ]);
    let definition = serde_json::json!({
        "name": "capacity", "model": {"kind": "ishigami"}, "samples": batches * rows,
        "phase_sets": 1, "sampler": "random", "seed": seed
    });
    let plan = Plan {
        workers,
        // 20 runs a batch at 40 ms: 0.8 s, so each batch sends a heartbeat (every 2/3 s).
        run_ms: 40.0,
        connections: 8,
        wait_seconds: 1.0,
        read_every: Duration::from_millis(100),
        threads_per_machine: threads,
    };
    let address = server.url.trim_start_matches("http://").parse().unwrap();
    let runtime = tokio::runtime::Runtime::new().unwrap();
    let (id, report) = runtime
        .block_on(simulate(address, &definition, batches, &plan))
        .unwrap();
    assert_eq!(report.hand_ins, batches, "every batch handed in once");
    assert_eq!(report.duplicates, 0);
    assert_eq!(report.errors, 0);
    assert_eq!(report.leases, batches, "no batch leased twice");
    assert!(
        report.heartbeats >= batches,
        "{} heartbeats",
        report.heartbeats
    );
    assert_eq!(report.hand_in_latency.count() as u64, batches);
    // Each worker slept 3 × 0.8 s: busy at least that long in all.
    assert!(report.busy_seconds >= workers as f64 * 2.4, "{report:?}");
    vbi_tests::wait_until(Duration::from_secs(30), || {
        server.get(&format!("/v1/studies/{id}")).json()["state"] == "succeeded"
    });
    let results = server.get(&format!("/v1/studies/{id}/results")).json();
    assert_eq!(results, reference_results(&definition));
    report
}

#[test]
fn simulated_workers_hand_in_every_batch_once_and_the_results_are_a_local_runs() {
    let report = run_crowd(24, 1, 11);
    let batches = 24 * 3;
    assert!(
        report.read_latency.count() > 0,
        "the client read during the load"
    );
    assert_eq!(
        report.exchanges, 0,
        "one thread a machine: the single routes"
    );
    assert!(
        report.requests >= 2 * batches + report.heartbeats,
        "a lease, a hand-in and the heartbeats a batch, and the long polls left unanswered: {report:?}"
    );
}

#[test]
fn machines_of_many_threads_hand_in_every_batch_once_through_exchanges() {
    // 22 threads in machines of 6 (the last of 4): each machine's sender carries its threads'
    // hand-ins, heartbeats and lease requests in one `POST /v1/exchanges` a round trip.
    let report = run_crowd(22, 6, 13);
    let batches = 22 * 3;
    // Every request was an exchange, and they carried more than one item each on average:
    // fewer requests than the lease and the hand-in a batch of the single routes.
    assert_eq!(report.requests, report.exchanges);
    assert!(
        report.exchange_items > report.exchanges,
        "{} items in {} exchanges",
        report.exchange_items,
        report.exchanges
    );
    assert!(report.exchanges < 2 * batches, "{report:?}");
}
