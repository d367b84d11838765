//! What an operator reads: `/metrics` counting requests per route with latency histograms, the
//! runs done, every state (0 when empty) and the build; log lines plain when not at a terminal,
//! JSON with `--log-format json`.

use crate::helpers::spawn_app;
use std::io::{BufRead, BufReader, Read};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};
use vbi_tests::Api;

/// The value of the sample `series` (name with labels) in `text`.
fn sample(text: &str, series: &str) -> Option<f64> {
    text.lines()
        .find_map(|l| l.strip_prefix(series)?.strip_prefix(' ')?.parse().ok())
}

#[test]
fn metrics_count_requests_per_route_and_every_state() {
    let server = spawn_app(&["--local-workers", "1"]);
    let id = server.submit(&vbi_tests::ishigami("counted", 16, 1));
    for _ in 0..3 {
        assert_eq!(server.get(&format!("/v1/studies/{id}")).status, 200);
    }
    assert_eq!(server.get("/v1/studies/not-an-id").status, 404);
    assert_eq!(server.get("/no/such/route").status, 404);
    let done = server.wait_finished(&id, Duration::from_secs(60));
    assert_eq!(done["state"], "succeeded", "{done}");
    let runs = done["progress"]["runs_total"].as_f64().unwrap();
    let text = server.get("/metrics").body;
    let route = "method=\"GET\",route=\"/v1/studies/{id}\"";
    // Three answers of 200 (and the polls of wait_finished), one 404, under the template.
    let ok = sample(
        &text,
        &format!("vbi_http_requests_total{{{route},status=\"200\"}}"),
    )
    .unwrap();
    assert!(ok >= 3.0, "{text}");
    assert_eq!(
        sample(
            &text,
            &format!("vbi_http_requests_total{{{route},status=\"404\"}}")
        ),
        Some(1.0)
    );
    let unmatched = "method=\"GET\",route=\"unmatched\"";
    assert_eq!(
        sample(
            &text,
            &format!("vbi_http_requests_total{{{unmatched},status=\"404\"}}")
        ),
        Some(1.0)
    );
    let count = sample(
        &text,
        &format!("vbi_http_request_duration_seconds_count{{{route}}}"),
    )
    .unwrap();
    assert_eq!(count, ok + 1.0, "every answer is in the histogram");
    let inf = sample(
        &text,
        &format!("vbi_http_request_duration_seconds_bucket{{{route},le=\"+Inf\"}}"),
    );
    assert_eq!(inf, Some(count));
    assert_eq!(sample(&text, "vbi_runs_done"), Some(runs), "{text}");
    assert_eq!(sample(&text, "vbi_studies{state=\"succeeded\"}"), Some(1.0));
    for state in ["pending", "running", "cancelling", "failed", "cancelled"] {
        assert_eq!(
            sample(&text, &format!("vbi_studies{{state=\"{state}\"}}")),
            Some(0.0),
            "{state}"
        );
    }
    for state in ["queued", "leased", "failed", "cancelled"] {
        assert_eq!(
            sample(&text, &format!("vbi_batches{{state=\"{state}\"}}")),
            Some(0.0),
            "{state}"
        );
    }
    let version = env!("CARGO_PKG_VERSION");
    assert_eq!(
        sample(&text, &format!("vbi_build_info{{version=\"{version}\"}}")),
        Some(1.0)
    );
}

/// Starts the server binary with `args`, waits until it listens, stops it, and returns what it
/// logged (its standard error, a pipe: not a terminal).
fn logs_of(args: &[&str]) -> String {
    let dir = tempfile::tempdir().unwrap();
    let database = dir.path().join("vbi.sqlite");
    let mut child = Command::new(env!("CARGO_BIN_EXE_vbi-server"))
        .args([
            "--listen",
            "127.0.0.1:0",
            "--local-workers",
            "0",
            "--database",
        ])
        .arg(&database)
        .args(args)
        .env("RUST_LOG", "info")
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("starting vbi-server");
    let mut stdout = BufReader::new(child.stdout.take().unwrap());
    let mut line = String::new();
    let started = Instant::now();
    while !line.contains("listening on") && started.elapsed() < Duration::from_secs(30) {
        line.clear();
        if stdout.read_line(&mut line).unwrap_or(0) == 0 {
            break;
        }
    }
    let _ = child.kill();
    let _ = child.wait();
    let mut logs = String::new();
    child
        .stderr
        .take()
        .unwrap()
        .read_to_string(&mut logs)
        .unwrap();
    assert!(
        line.contains("listening on"),
        "the server did not start: {logs}"
    );
    assert!(!logs.trim().is_empty(), "the server logged nothing");
    logs
}

#[test]
fn logs_are_plain_off_a_terminal_and_json_on_request() {
    let text = logs_of(&[]);
    assert!(!text.contains('\u{1b}'), "ANSI escapes in a pipe: {text:?}");
    assert!(text.contains("INFO"), "{text}");
    let json = logs_of(&["--log-format", "json"]);
    for line in json.lines().filter(|l| !l.trim().is_empty()) {
        let v: serde_json::Value =
            serde_json::from_str(line).unwrap_or_else(|e| panic!("not JSON ({e}): {line}"));
        assert!(
            v.get("level").is_some() && v.get("timestamp").is_some(),
            "{line}"
        );
    }
}
