//! `POST /v1/exchanges` (docs/service.md §3.10): many worker threads' heartbeats, results and
//! lease requests in one round trip, each item answered exactly as its own route answers it.

use crate::helpers::{honest, spawn_app, TestApp};
use serde_json::{json, Value};
use std::time::{Duration, Instant};
use vbi_tests::{ishigami, reference_results, Api};

/// Posts an exchange (`wait` as a query when given); returns the reply.
fn exchange(app: &TestApp, body: &Value, wait: Option<&str>) -> vbi_tests::Reply {
    let path = match wait {
        Some(w) => format!("/v1/exchanges?wait={w}"),
        None => "/v1/exchanges".to_string(),
    };
    app.post(&path, &body.to_string(), None)
}

/// One result of an exchange for a lease answer, with these output values.
fn hand_in(lease: &Value, values: Value) -> Value {
    json!({
        "batch_id": lease["batch_id"], "secret": lease["secret"], "attempt": lease["attempt"],
        "output": {"batch": lease["spec"], "values": values},
    })
}

/// The honest result of a lease, as an exchange carries it.
fn honest_hand_in(lease: &Value) -> Value {
    hand_in(lease, json!(honest(lease).values))
}

/// The leases an exchange answer granted.
fn granted(answer: &Value) -> Vec<Value> {
    answer["leases"]
        .as_array()
        .unwrap()
        .iter()
        .filter_map(|l| l.get("lease").cloned())
        .collect()
}

#[test]
fn a_study_run_through_exchanges_equals_the_local_run_bit_for_bit() {
    let server = spawn_app(&["--rows-per-batch", "4"]);
    let definition = ishigami("exchanges", 64, 2);
    let id = server.submit(&definition);
    let names: Vec<String> = (0..4).map(|t| format!("machine-{t}")).collect();
    let (mut results, mut exchanges, mut handed) = (Vec::new(), 0, 0);
    loop {
        let body = json!({"results": results, "leases": names});
        let reply = exchange(&server, &body, None);
        assert_eq!(reply.status, 200, "{}", reply.body);
        let answer = reply.json();
        exchanges += 1;
        for outcome in answer["results"].as_array().unwrap() {
            assert_eq!(outcome["ack"], json!({"duplicate": false}), "{outcome}");
        }
        let leases = granted(&answer);
        if leases.is_empty() {
            break;
        }
        handed += leases.len();
        results = leases.iter().map(honest_hand_in).collect();
    }
    server.wait_finished(&id, Duration::from_secs(60));
    assert_eq!(
        server.results(&id)["results"],
        reference_results(&definition)["results"],
        "served through exchanges, the results are the local run's"
    );
    // Every batch went through an exchange, several a round trip.
    let batches = server.study(&id)["progress"]["batches"]["done"]
        .as_u64()
        .unwrap();
    assert_eq!(handed as u64, batches);
    assert_eq!(server.metric("vbi_exchanges_total"), exchanges as f64);
    assert_eq!(server.metric("vbi_leases_total"), batches as f64);
    assert!(
        batches as f64 / exchanges as f64 > 2.0,
        "{batches} batches in {exchanges} exchanges"
    );
}

#[test]
fn each_item_is_answered_as_its_own_route_answers_it() {
    let server = spawn_app(&[
        "--rows-per-batch",
        "4",
        "--verify-first-batches",
        "0",
        "--verify-fraction",
        "0",
    ]);
    server.submit(&ishigami("items", 32, 1));
    let answer = exchange(&server, &json!({"leases": ["a", "b"]}), None).json();
    let [a, b]: [Value; 2] = granted(&answer).try_into().unwrap();
    let mut stranger = honest_hand_in(&b);
    stranger["secret"] = json!("0".repeat(32));
    let mut short = honest_hand_in(&b);
    short["output"]["values"] = json!([1.0]);
    let body = json!({
        "heartbeats": [
            {"batch_id": a["batch_id"], "secret": a["secret"], "attempt": a["attempt"], "runs_done": 1},
            {"batch_id": a["batch_id"], "secret": a["secret"], "attempt": 7, "runs_done": 1},
        ],
        "results": [honest_hand_in(&a), honest_hand_in(&a), stranger, short,
                    hand_in(&json!({"batch_id": 999_999, "secret": a["secret"], "attempt": 1,
                                    "spec": a["spec"]}), json!([]))],
    });
    let reply = exchange(&server, &body, None);
    assert_eq!(reply.status, 200, "{}", reply.body);
    let answer = reply.json();
    let beats = answer["heartbeats"].as_array().unwrap();
    assert_eq!(beats[0]["answer"]["cancel_requested"], false);
    let results = answer["results"].as_array().unwrap();
    assert_eq!(results[0]["ack"], json!({"duplicate": false}));
    assert_eq!(
        results[1]["ack"],
        json!({"duplicate": true}),
        "the same result again, in order"
    );
    // The single routes, sent the same refused items, answer the same problems.
    let stale = server.post_held(
        &format!("/v1/batches/{}/heartbeat", b["batch_id"]),
        &json!({"attempt": 7, "runs_done": 1}).to_string(),
        &b,
    );
    let mut wrong = b.clone();
    wrong["secret"] = json!("0".repeat(32));
    let result_path = format!("/v1/batches/{}/result", b["batch_id"]);
    let one = |item: &Value, lease: &Value| {
        server.post_held(
            &result_path,
            &json!({"attempt": item["attempt"], "output": item["output"]}).to_string(),
            lease,
        )
    };
    let singles = [
        (&beats[1], stale),
        (&results[2], one(&body["results"][2], &wrong)),
        (&results[3], one(&body["results"][3], &b)),
        (
            &results[4],
            server.post_held("/v1/batches/999999/result", "{}", &a),
        ),
    ];
    for (outcome, single) in singles {
        let problem = &outcome["problem"];
        assert!(
            outcome.get("ack").is_none() && outcome.get("answer").is_none(),
            "{outcome}"
        );
        assert_eq!(
            problem["status"], single.status,
            "{outcome} vs {}",
            single.body
        );
        assert_eq!(problem["type"], single.json()["type"], "{outcome}");
    }
    assert_eq!(results[2]["problem"]["status"], 409);
    assert_eq!(results[2]["problem"]["errors"][0]["field"], "Lease-Secret");
    assert_eq!(results[3]["problem"]["status"], 422);
    assert_eq!(results[4]["problem"]["status"], 404);
    // The refused results left the batch leased: its honest result still commits.
    let ok = exchange(&server, &json!({"results": [honest_hand_in(&b)]}), None).json();
    assert_eq!(ok["results"][0]["ack"], json!({"duplicate": false}));
}

#[test]
fn a_quarantined_worker_is_refused_per_name() {
    // Every batch of a new worker is checked: a lie is caught on its first hand-in.
    let server = spawn_app(&["--rows-per-batch", "4", "--verify-first-batches", "1"]);
    server.submit(&ishigami("liar", 32, 1));
    let answer = exchange(&server, &json!({"leases": ["liar", "honest"]}), None).json();
    let [lie, truth]: [Value; 2] = granted(&answer).try_into().unwrap();
    // Every value one unit in the last place off: whichever row is checked differs.
    let values: Vec<f64> = honest(&lie)
        .values
        .iter()
        .map(|v| f64::from_bits(v.to_bits() + 1))
        .collect();
    let body = json!({"results": [hand_in(&lie, json!(values)), honest_hand_in(&truth)],
                      "leases": ["liar", "honest"]});
    let answer = exchange(&server, &body, None).json();
    assert_eq!(answer["results"][0]["problem"]["status"], 422);
    assert_eq!(
        answer["results"][0]["problem"]["type"],
        "/problems/result-mismatch"
    );
    assert_eq!(answer["results"][1]["ack"], json!({"duplicate": false}));
    assert_eq!(answer["leases"][0]["worker"], "liar");
    assert_eq!(answer["leases"][0]["problem"]["status"], 403);
    assert!(answer["leases"][0].get("lease").is_none());
    assert!(answer["leases"][1]["lease"]["batch_id"].is_i64());
}

#[test]
fn a_lease_only_exchange_long_polls_until_work_appears() {
    let server = spawn_app(&[]);
    let url = server.url().to_string();
    let poll = std::thread::spawn(move || {
        vbi_tests::request(
            "POST",
            &format!("{url}/v1/exchanges?wait=20"),
            Some(&json!({"leases": ["p", "q"]}).to_string()),
            None,
            &[],
        )
    });
    std::thread::sleep(Duration::from_millis(300));
    server.submit(&ishigami("late", 16, 1));
    let reply = poll.join().unwrap();
    assert_eq!(reply.status, 200, "{}", reply.body);
    assert!(
        !granted(&reply.json()).is_empty(),
        "woken by the submission, not by the deadline (which answers none): {}",
        reply.body
    );
    // An exchange carrying a heartbeat is answered at once, however long `wait` is.
    let asked = Instant::now();
    let lease = &granted(&reply.json())[0];
    let beat = json!({"heartbeats": [{"batch_id": lease["batch_id"], "secret": lease["secret"],
                                      "attempt": lease["attempt"], "runs_done": 0}],
                      "leases": ["idle-elsewhere"]});
    // Leave nothing leasable for the idle name, so only the heartbeat could end the request.
    for i in 0.. {
        let drain = json!({"leases": [format!("drainer-{i}")]});
        if granted(&exchange(&server, &drain, None).json()).is_empty() {
            break;
        }
    }
    let answer = exchange(&server, &beat, Some("20")).json();
    assert!(answer["heartbeats"][0]["answer"].is_object(), "{answer}");
    assert!(
        answer["leases"][0].get("lease").is_none(),
        "no work: {answer}"
    );
    assert!(asked.elapsed() < Duration::from_secs(15));
}

#[test]
fn exchanges_over_their_bounds_are_refused_naming_the_field() {
    let server = spawn_app(&["--max-exchange-bytes", "4096"]);
    let many: Vec<String> = (0..257).map(|i| format!("w{i}")).collect();
    let cases = [
        (json!({"leases": many}), "leases"),
        (json!({"leases": ["a", "a"]}), "leases[1]"),
        (json!({"leases": ["a", "tab\tname"]}), "leases[1]"),
        (json!({"leases": [""]}), "leases[0]"),
        (json!({"leases": ["a"], "extra": 1}), ""),
    ];
    for (body, field) in cases {
        let reply = exchange(&server, &body, None);
        assert_eq!(reply.status, 422, "{body}: {}", reply.body);
        let problem = reply.json();
        if !field.is_empty() {
            assert_eq!(problem["errors"][0]["field"], field, "{problem}");
        }
    }
    let wait = exchange(&server, &json!({"leases": ["a"]}), Some("1e9"));
    assert_eq!(wait.status, 400);
    assert_eq!(wait.json()["errors"][0]["field"], "wait");
    let big = json!({"leases": (0..200).map(|i| format!("{i:040}")).collect::<Vec<_>>()});
    assert_eq!(exchange(&server, &big, None).status, 413);
    assert_eq!(server.post("/v1/exchanges", "not json", None).status, 400);
}
