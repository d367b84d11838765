//! Hardening on the real binaries: what the process does at start, and online backups.

use std::process::{Command, Stdio};
use std::time::Duration;
use vbi_tests::{binaries, ishigami, request, Api, Server};

#[test]
fn identical_client_and_worker_tokens_are_refused_at_start() {
    let dir = tempfile::tempdir().unwrap();
    let out = Command::new(&binaries().server)
        .args(["--listen", "127.0.0.1:0", "--local-workers", "0"])
        .args([
            "--client-token",
            "same",
            "--worker-token",
            "same",
            "--database",
        ])
        .arg(dir.path().join("db.sqlite"))
        .stdin(Stdio::null())
        .output()
        .unwrap();
    assert!(!out.status.success());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("identical"), "{stderr}");
    assert!(
        !stderr.contains("same"),
        "the token is not echoed: {stderr}"
    );
    assert!(
        String::from_utf8_lossy(&out.stdout).is_empty(),
        "it never listened"
    );
}

#[test]
fn reads_are_behind_the_client_token_when_tokens_are_set() {
    let server = Server::start(&["--client-token", "c-secret", "--worker-token", "w-secret"]);
    let reply = server.post(
        "/v1/studies",
        &ishigami("r", 8, 1).to_string(),
        Some("c-secret"),
    );
    assert_eq!(reply.status, 201, "{}", reply.body);
    let id = reply.json()["id"].as_str().unwrap().to_string();
    let url = format!("{}/v1/studies/{id}", server.url);
    assert_eq!(request("GET", &url, None, None, &[]).status, 401);
    assert_eq!(
        request("GET", &url, None, Some("w-secret"), &[]).status,
        403
    );
    assert_eq!(
        request("GET", &url, None, Some("c-secret"), &[]).status,
        200
    );
    // No token in URLs: a query parameter is not a credential.
    let in_url = format!("{url}?access_token=c-secret");
    assert_eq!(request("GET", &in_url, None, None, &[]).status, 401);
    assert!(
        !server.log().contains("c-secret"),
        "tokens are never logged"
    );
}

#[test]
fn backup_copies_a_live_database_consistently() {
    let mut server = Server::start(&["--local-workers", "1"]);
    let id = server.submit(&ishigami("backup", 64, 2));
    let done = server.wait_finished(&id, Duration::from_secs(60));
    assert_eq!(done["state"], "succeeded", "{done}");
    let results = server.results(&id);
    let dir = tempfile::tempdir().unwrap();
    let copy = dir.path().join("copy.sqlite");
    // While the server runs, its last commits possibly still in the -wal file.
    let out = Command::new(&binaries().server)
        .arg("--database")
        .arg(server.database())
        .arg("backup")
        .arg(&copy)
        .stdin(Stdio::null())
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let again = Command::new(&binaries().server)
        .arg("--database")
        .arg(server.database())
        .arg("backup")
        .arg(&copy)
        .output()
        .unwrap();
    assert!(
        !again.status.success(),
        "an existing file is not overwritten"
    );
    server.kill();
    // A server started on the copy serves the same study, bit for bit.
    std::fs::copy(&copy, server.database()).unwrap();
    for wal in ["-wal", "-shm"] {
        let mut p = server.database().into_os_string();
        p.push(wal);
        let _ = std::fs::remove_file(p);
    }
    server.restart();
    assert_eq!(server.study(&id)["state"], "succeeded");
    assert_eq!(server.results(&id), results);
}
