//! Long polls of `POST /v1/leases?wait=S` (docs/service.md §3.3): held while there is no work,
//! answered as soon as a batch is leasable or with `204` at the bound, the bound checked, the
//! waiters counted, and no waiting request left behind at shutdown or by a client that left.

use crate::helpers::spawn_app;
use serde_json::{json, Value};
use std::io::Write;
use std::time::{Duration, Instant};
use vbi_tests::{ishigami, Api, Reply};

/// The body of a lease request from `worker`.
fn worker(name: &str) -> String {
    json!({ "worker": name }).to_string()
}

/// A lease request waiting up to `wait` (query text), with its answer and how long it took.
fn long_poll(url: &str, wait: &str) -> (Reply, Duration) {
    let start = Instant::now();
    let reply = vbi_tests::request(
        "POST",
        &format!("{url}/v1/leases?wait={wait}"),
        Some(&worker("poller")),
        None,
        &[],
    );
    (reply, start.elapsed())
}

#[test]
fn a_long_poll_is_answered_with_a_batch_as_soon_as_one_is_submitted() {
    let server = spawn_app(&["--rows-per-batch", "8"]);
    let url = server.url.clone();
    let poller = std::thread::spawn(move || long_poll(&url, "20"));
    // The poll is waiting (a lease waiter is counted) before anything is submitted.
    vbi_tests::wait_until(Duration::from_secs(10), || {
        server.metric("vbi_lease_waiters") >= 1.0
    });
    let id = server.submit(&ishigami("long poll", 16, 1));
    let (reply, took) = poller.join().unwrap();
    assert_eq!(reply.status, 200, "{}", reply.body);
    let lease = reply.json();
    assert_eq!(lease["study_id"], id.as_str());
    assert_eq!(
        lease["spec"]["row_start"], 0,
        "the first batch, in plan order"
    );
    assert_eq!(lease["attempt"], 1);
    // Answered by the submission, not by the bound.
    assert!(took < Duration::from_secs(15), "answered after {took:?}");
    let status = server.study(&id);
    assert_eq!(status["progress"]["batches"]["leased"], 1, "{status}");
}

#[test]
fn a_long_poll_with_nothing_to_do_answers_204_at_its_bound() {
    let server = spawn_app(&[]);
    let (reply, took) = long_poll(&server.url, "0.6");
    assert_eq!(reply.status, 204, "{}", reply.body);
    assert!(took >= Duration::from_millis(600), "held {took:?}");
    // Without `wait` (or with 0) the answer comes at once, as before.
    let plain = server.post("/v1/leases", &worker("poller"), None);
    assert_eq!(plain.status, 204, "{}", plain.body);
    let (zero, _) = long_poll(&server.url, "0");
    assert_eq!(zero.status, 204, "{}", zero.body);
}

#[test]
fn waits_beyond_the_bound_or_not_numbers_are_refused_naming_wait() {
    let server = spawn_app(&["--max-lease-wait-seconds", "5"]);
    for wait in ["5.5", "-1", "-1e-9", "many", "NaN", "inf", "1e400"] {
        let (reply, _) = long_poll(&server.url, wait);
        assert_eq!(reply.status, 400, "wait={wait}: {}", reply.body);
        assert_eq!(reply.content_type, "application/problem+json");
        let problem = reply.json();
        assert_eq!(problem["type"], "/problems/bad-parameter", "{problem}");
        assert_eq!(problem["errors"][0]["field"], "wait", "{problem}");
        let message = problem["errors"][0]["message"].as_str().unwrap();
        assert!(message.contains("[0, 5]"), "{message}");
    }
    // A misspelt parameter is an error too, not a poll that silently answers at once.
    let typo = server.post("/v1/leases?wiat=5", &worker("poller"), None);
    assert_eq!(typo.status, 400, "{}", typo.body);
    // The bound itself is allowed (answered at once here: there is work).
    server.submit(&ishigami("bound", 8, 1));
    let (reply, _) = long_poll(&server.url, "5");
    assert_eq!(reply.status, 200, "{}", reply.body);
}

#[test]
fn requests_beyond_the_waiters_allowed_are_answered_at_once() {
    let server = spawn_app(&["--max-lease-waiters", "1"]);
    let url = server.url.clone();
    let holder = std::thread::spawn(move || long_poll(&url, "3"));
    vbi_tests::wait_until(Duration::from_secs(10), || {
        server.metric("vbi_lease_waiters") >= 1.0
    });
    // The one permit is taken while the first request waits: the second is not held.
    let (second, took) = long_poll(&server.url, "20");
    assert_eq!(second.status, 204, "{}", second.body);
    assert!(took < Duration::from_secs(10), "held {took:?}");
    let (first, held) = holder.join().unwrap();
    assert_eq!(first.status, 204, "{}", first.body);
    assert!(held >= Duration::from_secs(3), "held {held:?}");
}

#[test]
fn shutdown_answers_the_waiting_lease_requests() {
    let server = spawn_app(&[]);
    let url = server.url.clone();
    let poller = std::thread::spawn(move || long_poll(&url, "20"));
    vbi_tests::wait_until(Duration::from_secs(10), || {
        server.metric("vbi_lease_waiters") >= 1.0
    });
    let start = Instant::now();
    server.stop().unwrap();
    let (reply, _) = poller.join().unwrap();
    assert_eq!(reply.status, 204, "{}", reply.body);
    // Not held up for the 20 s the poll asked.
    assert!(
        start.elapsed() < Duration::from_secs(15),
        "{:?}",
        start.elapsed()
    );
}

#[test]
fn a_long_poll_whose_client_left_leases_nothing() {
    let server = spawn_app(&["--rows-per-batch", "8"]);
    let address = server.url.trim_start_matches("http://").to_string();
    let mut stream = std::net::TcpStream::connect(&address).unwrap();
    let body = worker("gone");
    write!(
        stream,
        "POST /v1/leases?wait=20 HTTP/1.1\r\nHost: {address}\r\n\
         Content-Type: application/json\r\nContent-Length: {}\r\n\r\n{body}",
        body.len()
    )
    .unwrap();
    vbi_tests::wait_until(Duration::from_secs(10), || {
        server.metric("vbi_lease_waiters") >= 1.0
    });
    drop(stream);
    // The server notices the closed connection and stops waiting for that client.
    std::thread::sleep(Duration::from_millis(300));
    let id = server.submit(&ishigami("left", 16, 1));
    std::thread::sleep(Duration::from_millis(300));
    let status = server.study(&id);
    assert_eq!(status["progress"]["batches"]["leased"], 0, "{status}");
    let reply = server.post("/v1/leases", &worker("here"), None);
    assert_eq!(reply.status, 200, "{}", reply.body);
    let lease: Value = reply.json();
    assert_eq!(
        lease["spec"]["row_start"], 0,
        "the first batch is still queued"
    );
}

/// A `vbi-worker run` of one thread that polls only every 30 s when it is not long-polling;
/// killed when dropped.
struct SlowPoller(std::process::Child);

impl SlowPoller {
    fn start(url: &str, lease_wait: &str) -> SlowPoller {
        let child = std::process::Command::new(&vbi_tests::binaries().worker)
            .args(["run", "--server", url, "--threads", "1"])
            .args([
                "--idle-poll-seconds",
                "30",
                "--lease-wait-seconds",
                lease_wait,
            ])
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::piped())
            .spawn()
            .expect("starting vbi-worker");
        SlowPoller(child)
    }
}

impl Drop for SlowPoller {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

#[test]
fn an_idle_http_worker_starts_a_submitted_study_at_once() {
    let server = spawn_app(&["--rows-per-batch", "8"]);
    let _worker = SlowPoller::start(&server.url, "20");
    // The worker has asked for work and found none: it is waiting in a long poll.
    vbi_tests::wait_until(Duration::from_secs(20), || {
        server.metric("vbi_lease_waiters") >= 1.0
    });
    std::thread::sleep(Duration::from_millis(200));
    let definition = ishigami("at once", 16, 2);
    let start = Instant::now();
    let id = server.submit(&definition);
    let status = server.wait_finished(&id, Duration::from_secs(60));
    assert_eq!(status["state"], "succeeded", "{status}");
    // A polling worker would have slept 22.5 s or more (30 s, jittered by 25 %) first.
    assert!(
        start.elapsed() < Duration::from_secs(20),
        "{:?}",
        start.elapsed()
    );
    assert_eq!(
        server.results(&id),
        vbi_tests::reference_results(&definition)
    );
}

#[test]
fn a_worker_whose_wait_the_server_refuses_polls_instead() {
    let server = spawn_app(&["--rows-per-batch", "8", "--max-lease-wait-seconds", "1"]);
    let mut worker = std::process::Command::new(&vbi_tests::binaries().worker)
        .args(["run", "--server", &server.url, "--threads", "1"])
        .args(["--idle-poll-seconds", "0.05", "--lease-wait-seconds", "20"])
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("starting vbi-worker");
    let id = server.submit(&ishigami("refused wait", 16, 1));
    let status = server.wait_finished(&id, Duration::from_secs(60));
    let _ = worker.kill();
    let out = worker.wait_with_output().unwrap();
    assert_eq!(status["state"], "succeeded", "{status}");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("the server refused a long poll") && stderr.contains("wait"),
        "{stderr}"
    );
}

#[test]
fn a_long_poll_outlasts_the_header_and_body_deadlines() {
    // The deadlines bound the request while it is sent; a long poll waits on its answer.
    let server = spawn_app(&["--header-read-seconds", "0.3", "--body-idle-seconds", "0.3"]);
    let (reply, took) = long_poll(&server.url, "1.5");
    assert_eq!(reply.status, 204, "{}", reply.body);
    assert!(
        took >= Duration::from_millis(1_400),
        "answered after {took:?}"
    );
}
