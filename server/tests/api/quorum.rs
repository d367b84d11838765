//! The quorum (docs/service.md §4.1): with spot checks that see nothing, a worker that is
//! honest for three batches and then changes one value in one row of each batch is caught on
//! its first lie by a second, honest worker's hand-in of the same batch, quarantined, and the
//! study's results are those of a local run bit for bit.

use crate::helpers::{run_with_a_liar, LiarRun};
use std::time::Duration;
use vbi_tests::{ishigami, Api};

#[test]
fn a_worker_that_lies_after_three_honest_batches_is_caught_on_its_first_lie() {
    let app = crate::helpers::spawn_app(&[
        "--rows-per-batch",
        "2",
        "--verify-fraction",
        "0",
        "--verify-first-batches",
        "0",
        "--quorum-fraction",
        "1",
    ]);
    let definition = ishigami("quorum", 16, 2);
    let id = app.submit(&definition);
    let LiarRun { lies, quarantined } = run_with_a_liar(&app, &id, 16, 3);
    // A lie is found by the honest hand-in of the same batch, at most a round of leases later:
    // the liar is refused from then on, after at most three lies, none of them committed.
    let workers = app.get("/v1/workers").json();
    let liar = workers["workers"]
        .as_array()
        .unwrap()
        .iter()
        .find(|w| w["worker"] == "liar")
        .expect("the liar is listed");
    assert!(
        liar["quarantined"].as_str().unwrap().contains("quorum"),
        "{liar}"
    );
    assert!(quarantined);
    assert!((1..=3).contains(&lies), "{lies} lies before it was caught");
    assert!(app.metric("vbi_quorum_mismatches_total") >= 1.0);
    let status = app.wait_finished(&id, Duration::from_secs(60));
    assert_eq!(status["state"], "succeeded", "{status}");
    assert_eq!(
        app.results(&id),
        vbi_tests::reference_results(&definition),
        "bit for bit the local run"
    );
}
