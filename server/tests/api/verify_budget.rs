//! The spot checks' CPU budget (docs/service.md §4.1): with no budget (`--verify-cpu-share
//! 0`: no bank, so not even a worker's first batches are recomputed on the server), every
//! chosen check is sent to the quorum instead; a worker honest for its first batch and then
//! lying is caught by a second worker's hand-in, and the results are a local run's bit for
//! bit.

use crate::helpers::{run_with_a_liar, spawn_app, LiarRun};
use std::time::Duration;
use vbi_tests::{ishigami, Api};

#[test]
fn checks_past_the_cpu_budget_go_to_the_quorum_and_a_liar_is_still_caught() {
    let app = spawn_app(&[
        "--rows-per-batch",
        "2",
        "--verify-fraction",
        "1",
        "--verify-first-batches",
        "1",
        "--verify-cpu-share",
        "0",
    ]);
    let definition = ishigami("budget", 16, 2);
    let id = app.submit(&definition);
    let LiarRun { lies, quarantined } = run_with_a_liar(&app, &id, 16, 1);
    assert!(quarantined, "the liar was caught");
    assert!((1..=3).contains(&lies), "{lies} lies before it was caught");
    // The server recomputed nothing: every chosen check, the workers' first batches too, went
    // to the quorum.
    let checks = app.metric("vbi_spot_checks_total");
    assert_eq!(checks, 0.0, "{checks} spot checks");
    let deferred = app.metric("vbi_spot_checks_deferred_total");
    assert!(deferred >= 1.0, "{deferred} deferred");
    assert!(app.metric("vbi_quorum_held_total") >= deferred);
    assert!(app.metric("vbi_quorum_mismatches_total") >= 1.0);
    let status = app.wait_finished(&id, Duration::from_secs(60));
    assert_eq!(status["state"], "succeeded", "{status}");
    assert_eq!(
        app.results(&id),
        vbi_tests::reference_results(&definition),
        "bit for bit the local run"
    );
}
