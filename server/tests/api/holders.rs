//! Leases bound to their holder (in process): a worker that holds another batch, or only the
//! worker token, cannot heartbeat, hand in, fail or release a batch leased to someone else.

use crate::helpers::spawn_app;
use serde_json::{json, Value};
use vbi_tests::{ishigami, request, Api, Reply};

/// Leases a batch as `worker` on `server`.
fn lease(server: &impl Api, worker: &str) -> Value {
    let reply = server.post("/v1/leases", &json!({ "worker": worker }).to_string(), None);
    assert_eq!(reply.status, 200, "{}", reply.body);
    reply.json()
}

/// A POST with `secret` in the `Lease-Secret` header (or none).
fn post_with_secret(server: &impl Api, path: &str, body: &str, secret: Option<&str>) -> Reply {
    let headers: Vec<(&str, &str)> = secret.map(|s| ("Lease-Secret", s)).into_iter().collect();
    request(
        "POST",
        &format!("{}{path}", server.url()),
        Some(body),
        None,
        &headers,
    )
}

/// The four fenced requests about `lease`'s batch, each with a body its holder could send.
fn requests(lease: &Value) -> Vec<(String, String)> {
    let (id, attempt) = (&lease["batch_id"], &lease["attempt"]);
    let rows =
        lease["spec"]["row_end"].as_u64().unwrap() - lease["spec"]["row_start"].as_u64().unwrap();
    let values: Vec<f64> = (0..rows * 5).map(|i| i as f64).collect();
    vec![
        (
            format!("/v1/batches/{id}/heartbeat"),
            json!({"attempt": attempt, "runs_done": 0}).to_string(),
        ),
        (
            format!("/v1/batches/{id}/result"),
            json!({"attempt": attempt, "output": {"batch": lease["spec"], "values": values}})
                .to_string(),
        ),
        (
            format!("/v1/batches/{id}/failure"),
            json!({"attempt": attempt, "message": "forged failure"}).to_string(),
        ),
        (
            format!("/v1/batches/{id}/release"),
            json!({"attempt": attempt}).to_string(),
        ),
    ]
}

#[test]
fn another_worker_cannot_fail_hand_in_or_release_a_batch_it_does_not_hold() {
    let server = spawn_app(&[
        "--rows-per-batch",
        "8",
        "--max-attempts",
        "1",
        "--verify-first-batches",
        "0",
        "--verify-fraction",
        "0",
    ]);
    let id = server.submit(&ishigami("held", 16, 1));
    let mine = lease(&server, "honest");
    let theirs = lease(&server, "intruder");
    let secret = mine["secret"].as_str().unwrap();
    assert_eq!(secret.len(), 32, "128 bits as hex: {secret}");
    assert!(secret.bytes().all(|b| b.is_ascii_hexdigit()));
    assert_ne!(mine["secret"], theirs["secret"]);
    // The intruder knows the batch id and attempt (they are not secret), but not the secret.
    for (path, body) in requests(&mine) {
        for wrong in [theirs["secret"].as_str().unwrap(), "", "x"] {
            let reply = post_with_secret(&server, &path, &body, Some(wrong));
            if wrong.is_empty() {
                assert_eq!(reply.status, 400, "{path}: {}", reply.body);
            } else {
                assert_eq!(reply.status, 409, "{path}: {}", reply.body);
                assert_eq!(reply.json()["type"], "/problems/conflict");
            }
            assert_eq!(reply.content_type, "application/problem+json");
            assert_eq!(reply.json()["errors"][0]["field"], "Lease-Secret", "{path}");
        }
        let none = post_with_secret(&server, &path, &body, None);
        assert_eq!(none.status, 400, "{path}: {}", none.body);
        assert_eq!(none.json()["errors"][0]["field"], "Lease-Secret");
    }
    // Nothing the intruder sent took effect: one failure would have failed the study
    // (--max-attempts 1), a release would have requeued the batch.
    let status = server.study(&id);
    assert_eq!(status["state"], "running", "{status}");
    assert_eq!(status["progress"]["batches"]["leased"], 2, "{status}");
    assert_eq!(server.metric("vbi_batch_failures_total"), 0.0);
    assert_eq!(server.metric("vbi_results_total"), 0.0);
    // The holders' own requests go through.
    for lease in [&mine, &theirs] {
        let [beat, result, ..] = &requests(lease)[..] else {
            unreachable!("four requests")
        };
        let s = lease["secret"].as_str();
        let answer = post_with_secret(&server, &beat.0, &beat.1, s);
        assert_eq!(answer.status, 200, "{}", answer.body);
        let handed_in = post_with_secret(&server, &result.0, &result.1, s);
        assert_eq!(handed_in.status, 200, "{}", handed_in.body);
    }
    assert_eq!(server.metric("vbi_results_total"), 2.0);
}

/// Sends the head of a POST to `path` announcing a body of `length` bytes, sends none of it,
/// and returns the status line the server answers within 5 s (empty if it waits for the body).
fn answer_without_body(url: &str, path: &str, secret: &str, length: usize) -> String {
    use std::io::{Read, Write};
    let host = url.trim_start_matches("http://");
    let mut stream = std::net::TcpStream::connect(host).expect("connect");
    stream
        .set_read_timeout(Some(std::time::Duration::from_secs(5)))
        .unwrap();
    let head = format!(
        "POST {path} HTTP/1.1\r\nHost: {host}\r\nContent-Type: application/json\r\n\
         Lease-Secret: {secret}\r\nContent-Length: {length}\r\n\r\n"
    );
    stream.write_all(head.as_bytes()).unwrap();
    let mut answer = Vec::new();
    let mut buf = [0u8; 1024];
    while !answer.windows(4).any(|w| w == b"\r\n\r\n") {
        match stream.read(&mut buf) {
            Ok(0) | Err(_) => break,
            Ok(n) => answer.extend_from_slice(&buf[..n]),
        }
    }
    let text = String::from_utf8_lossy(&answer).to_string();
    text.lines().next().unwrap_or_default().to_string()
}

#[test]
fn the_secret_is_checked_before_the_body_is_read() {
    let server = spawn_app(&["--rows-per-batch", "8"]);
    server.submit(&ishigami("unread", 16, 1));
    let mine = lease(&server, "honest");
    let theirs = lease(&server, "intruder");
    // A failure report whose body never comes: anyone but the holder is refused on the header
    // alone, before a byte of the message is read; the holder's request waits for its body.
    let path = format!("/v1/batches/{}/failure", mine["batch_id"]);
    let foreign = theirs["secret"].as_str().unwrap();
    let refused = answer_without_body(&server.url, &path, foreign, 1000);
    assert!(refused.contains(" 409 "), "{refused:?}");
    let own = mine["secret"].as_str().unwrap();
    assert_eq!(answer_without_body(&server.url, &path, own, 1000), "");
    // And a body over the limit (16 KiB) from the holder is a 413, as before.
    let body = json!({"attempt": mine["attempt"], "message": "A".repeat(32 << 10)});
    // The server answers 413 once it has read 16 KiB and closes the connection, so the client
    // may still be writing the rest and see a broken pipe (status 0) instead of the answer: such
    // a transport failure is tried again; the answer, when it comes, must be the 413.
    let mut too_big = post_with_secret(&server, &path, &body.to_string(), Some(own));
    for _ in 0..5 {
        if too_big.status != 0 {
            break;
        }
        too_big = post_with_secret(&server, &path, &body.to_string(), Some(own));
    }
    assert_eq!(too_big.status, 413, "{}", too_big.body);
}
