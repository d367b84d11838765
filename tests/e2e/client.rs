//! The command-line client against a real server: `vbi-worker submit --wait` follows a study to
//! its end and prints the same indices the server serves; `status`, `results`, `list` and
//! `cancel` show what the API shows, and a refusal names its fields.

use serde_json::Value;
use std::process::{Command, Output, Stdio};
use vbi_tests::{assert_csv_is_the_indices, binaries, ishigami, request, Api, Server};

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

#[test]
fn export_says_its_size_then_streams_each_choice_of_inputs_as_the_server_serves_it() {
    let server = Server::start(&["--local-workers", "2"]);
    // One phase set: the size the server estimates from it is the export's, exactly.
    let id = server.submit(&ishigami("export", 32, 1));
    let status = server.wait_finished(&id, std::time::Duration::from_secs(60));
    assert_eq!(status["state"], "succeeded");
    let dir = tempfile::tempdir().unwrap();
    for format in ["json", "csv"] {
        for inputs in ["all", "groups", "none"] {
            let file = dir.path().join(format!("{inputs}.{format}"));
            let args = ["export", &id, "--format", format, "--inputs", inputs];
            let said = stdout(&client(&server, "", &[&args[..], &["--size"]].concat()));
            let size: u64 = said.split_whitespace().next().unwrap().parse().unwrap();
            let out = client(
                &server,
                "",
                &[&args[..], &["--output", file.to_str().unwrap()]].concat(),
            );
            assert!(
                out.status.success(),
                "{}",
                String::from_utf8_lossy(&out.stderr)
            );
            let written = std::fs::read(&file).unwrap();
            let served = request(
                "GET",
                &format!(
                    "{}/v1/studies/{id}/export?format={format}&inputs={inputs}",
                    server.url
                ),
                None,
                None,
                &[],
            );
            assert_eq!(written, served.body.as_bytes(), "{format} {inputs}");
            assert_eq!(size, written.len() as u64, "{format} {inputs}: {said}");
            let stderr = String::from_utf8_lossy(&out.stderr);
            assert!(stderr.contains("before compression"), "{stderr}");
        }
    }
    // Refusals name what is wrong: a choice the command does not know, a study the server
    // does not know (its 404 comes from a GET, HEAD having no body).
    let bad = client(&server, "", &["export", &id, "--inputs", "some"]);
    assert!(!bad.status.success());
    assert!(String::from_utf8_lossy(&bad.stderr).contains("--inputs"));
    let unknown = "0190e2a4-8f43-7cc2-a0a5-5d2c1b7f8e11";
    let missing = client(&server, "", &["export", unknown, "--size"]);
    assert!(!missing.status.success());
    let stderr = String::from_utf8_lossy(&missing.stderr);
    assert!(
        stderr.contains("404") && stderr.contains(unknown),
        "{stderr}"
    );
}
