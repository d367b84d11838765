//! The capacity simulation at a small N (docs/service.md §6): simulated workers speaking the
//! real protocol to the real server hand in every batch exactly once, and the served results
//! are those of `vbi-worker study`, bit for bit. The figures at N = 100 to 10 000 come from
//! `.ci/bench-capacity` (release, not run in CI).

use std::time::Duration;
use vbi_tests::load::{metric, simulate, Plan, Report};
use vbi_tests::{reference_results, Api, Server};

/// Runs `workers` simulated worker threads, `threads` a machine, on an Ishigami study of 3
/// batches a worker (seeded `seed`) against a fresh server started with `server_args` too, and
/// checks what every crowd must do: every batch leased and handed in exactly once, and once
/// more for each batch the server held for the quorum (its `vbi_quorum_held_total`), a
/// heartbeat a batch, each worker busy its 3 × 0.8 s, and the served results those of
/// `vbi-worker study`. Returns the report and the batches held for the quorum.
fn run_crowd(workers: usize, threads: usize, seed: u64, server_args: &[&str]) -> (Report, u64) {
    let (rows, per_worker) = (4u64, 3u64);
    let batches = workers as u64 * per_worker;
    let rows_per_batch = rows.to_string();
    let mut args = vec![
        "--rows-per-batch",
        &rows_per_batch,
        "--max-lease-waiters",
        "64",
        "--lease-seconds",
        "2",
    ];
    args.extend_from_slice(server_args);
    let server = Server::start(&args);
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
    // The load ended with every batch done.
    let status = server.get(&format!("/v1/studies/{id}")).json();
    assert_eq!(status["progress"]["batches"]["done"], batches, "{status}");
    let metrics = vbi_tests::get(&format!("{}/metrics", server.url)).body;
    let held = metric(&metrics, "vbi_quorum_held_total") as u64;
    assert_eq!(
        report.hand_ins,
        batches + held,
        "every batch handed in once, and twice when held for the quorum"
    );
    assert_eq!(report.duplicates, 0);
    assert_eq!(report.errors, 0);
    assert_eq!(
        report.leases,
        batches + held,
        "no batch leased twice but for the quorum"
    );
    assert!(
        report.heartbeats >= batches,
        "{} heartbeats",
        report.heartbeats
    );
    assert_eq!(report.hand_in_latency.count() as u64, batches + held);
    // Each worker slept 3 × 0.8 s: busy at least that long in all.
    assert!(report.busy_seconds >= workers as f64 * 2.4, "{report:?}");
    vbi_tests::wait_until(Duration::from_secs(30), || {
        server.get(&format!("/v1/studies/{id}")).json()["state"] == "succeeded"
    });
    let results = server.get(&format!("/v1/studies/{id}/results")).json();
    assert_eq!(results, reference_results(&definition));
    (report, held)
}

#[test]
fn simulated_workers_hand_in_every_batch_once_and_the_results_are_a_local_runs() {
    let (report, _) = run_crowd(24, 1, 11, &[]);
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
    let (report, _) = run_crowd(22, 6, 13, &[]);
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

#[test]
fn a_crowd_whose_batches_are_held_for_the_quorum_runs_until_the_second_hand_ins() {
    // At a quorum fraction of 1/2, about half the batches are held for a second worker: each
    // is handed in twice, so the count of hand-ins reaches the batches before the second
    // copies are in, and the load must run on until the server has every batch done.
    let (report, held) = run_crowd(12, 4, 17, &["--quorum-fraction", "0.5"]);
    let batches = 12 * 3;
    assert!(
        held >= batches / 4,
        "{held} of {batches} batches held for the quorum"
    );
    assert!(report.exchanges > 0);
}
