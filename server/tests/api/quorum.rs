//! The quorum (docs/service.md §4.1): with spot checks that see nothing, a worker that is
//! honest for three batches and then changes one value in one row of each batch is caught on
//! its first lie by a second, honest worker's hand-in of the same batch, quarantined, and the
//! study's results are those of a local run bit for bit.

use crate::helpers::{honest, problem, TestApp};
use serde_json::{json, Value};
use std::time::Duration;
use vbi_tests::{ishigami, Api};

fn hand_in(app: &TestApp, lease: &Value, lie: bool) -> vbi_tests::Reply {
    let mut output = honest(lease);
    if lie {
        // One value of one row, one unit in the last place off.
        let v = &mut output.values[1];
        *v = f64::from_bits(v.to_bits() ^ 1);
    }
    let body = json!({"attempt": lease["attempt"], "output": output}).to_string();
    app.post_held(
        &format!("/v1/batches/{}/result", lease["batch_id"]),
        &body,
        lease,
    )
}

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
    let mut handed = 0; // the liar's hand-ins
    let mut lies = 0;
    let mut quarantined = false;
    for _ in 0..200 {
        if app.study(&id)["progress"]["batches"]["done"] == 16 {
            break;
        }
        for worker in ["liar", "honest-a", "honest-b"] {
            if worker == "liar" && quarantined {
                continue;
            }
            let a = app.post("/v1/leases", &json!({"worker": worker}).to_string(), None);
            if a.status == 204 {
                continue;
            }
            if worker == "liar" && a.status == 403 {
                quarantined = true;
                continue;
            }
            assert_eq!(a.status, 200, "{worker}: {}", a.body);
            let lease = a.json();
            let lie = worker == "liar" && handed >= 3;
            let reply = hand_in(&app, &lease, lie);
            if worker == "liar" {
                handed += 1;
                lies += u32::from(lie);
            }
            match reply.status {
                200 => {}
                422 => {
                    assert_eq!(worker, "liar", "{}", reply.body);
                    assert_eq!(problem(&reply, 422)["type"], "/problems/result-mismatch");
                    quarantined = true;
                }
                _ => panic!("{worker}: {} {}", reply.status, reply.body),
            }
        }
    }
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
