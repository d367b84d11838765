//! The command-line client against a real server: `vbi-worker submit --wait` follows a study to
//! its end and prints the same indices the server serves; `status`, `results`, `list` and
//! `cancel` show what the API shows, and a refusal names its fields.

use serde_json::Value;
use std::process::{Command, Output, Stdio};
use vbi_tests::{assert_csv_is_the_indices, binaries, ishigami, request, Server};

/// Runs `vbi-worker ARGS` against `server` with `token` in the environment.
fn client(server: &Server, token: &str, args: &[&str]) -> Output {
    Command::new(&binaries().worker)
        .args(args)
        .env("VBI_SERVER", &server.url)
        .env("VBI_CLIENT_TOKEN", token)
        .stdin(Stdio::null())
        .output()
        .expect("running vbi-worker")
}

fn stdout(out: &Output) -> String {
    assert!(
        out.status.success(),
        "vbi-worker failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout.clone()).expect("UTF-8 output")
}

#[test]
fn submit_wait_prints_the_servers_indices_and_the_other_commands_show_the_api() {
    let token = "client-secret";
    let server = Server::start(&["--local-workers", "2", "--client-token", token]);
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("study.json");
    let definition = ishigami("client", 64, 2);
    std::fs::write(&file, definition.to_string()).unwrap();
    let path = file.to_str().unwrap();

    let csv = stdout(&client(
        &server,
        token,
        &["submit", path, "--wait", "--format", "csv"],
    ));
    // The study is the only one: its id from `list`, its results from the API.
    let list = stdout(&client(&server, token, &["list"]));
    let line = list.lines().next().expect("one study listed");
    assert!(
        line.contains("succeeded") && line.ends_with("client"),
        "{list}"
    );
    let id = line.split_whitespace().next().unwrap();
    let results = request(
        "GET",
        &format!("{}/v1/studies/{id}/results", server.url),
        None,
        Some(token),
        &[],
    )
    .json();
    assert_csv_is_the_indices(&csv, &results);

    let json: Value =
        serde_json::from_str(&stdout(&client(&server, token, &["results", id]))).unwrap();
    assert_eq!(json, results);
    let status: Value =
        serde_json::from_str(&stdout(&client(&server, token, &["status", id]))).unwrap();
    assert_eq!(status["state"], "succeeded");
    assert_eq!(status["progress"]["runs_done"], 64 * 2 * 5);

    // A finished study cannot be cancelled: the server's 409 reaches the user as an error.
    let refused = client(&server, token, &["cancel", id]);
    assert!(!refused.status.success());
    assert!(
        String::from_utf8_lossy(&refused.stderr).contains("409"),
        "{}",
        String::from_utf8_lossy(&refused.stderr)
    );
    // A bad document: every field error printed, nothing queued.
    std::fs::write(
        &file,
        r#"{"name": "bad", "model": {"kind": "ishigami"}, "samples": 0}"#,
    )
    .unwrap();
    let bad = client(&server, token, &["submit", path]);
    assert!(!bad.status.success());
    assert!(
        String::from_utf8_lossy(&bad.stderr).contains("samples:"),
        "{}",
        String::from_utf8_lossy(&bad.stderr)
    );
    // Without the token the server refuses, and the client says so.
    let anonymous = client(&server, "", &["list"]);
    assert!(!anonymous.status.success());
    assert!(String::from_utf8_lossy(&anonymous.stderr).contains("401"));
}
