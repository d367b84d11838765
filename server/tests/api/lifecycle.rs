//! The composition root: a study runs on the embedded workers, and shutdown joins every task.

use crate::helpers::spawn_app;
use std::time::Duration;
use vbi_tests::{ishigami, Api};

#[test]
fn embedded_workers_finish_a_study_and_shutdown_joins_them() {
    let app = spawn_app(&["--local-workers", "2", "--rows-per-batch", "4"]);
    let id = app.submit(&ishigami("in process", 32, 2));
    let status = app.wait_finished(&id, Duration::from_secs(60));
    assert_eq!(status["state"], "succeeded", "{status}");
    let progress = &status["progress"];
    // 32 rows in batches of 4, for each of 2 phase sets.
    assert_eq!(progress["batches"]["done"], 16, "{status}");
    assert_eq!(progress["runs_done"], progress["runs_total"]);
    let results = app.results(&id);
    assert_eq!(results["partial"], false, "{results}");
    // run_until returns only after the reaper, the aggregator and both workers have stopped.
    app.stop().expect("a clean shutdown");
}
