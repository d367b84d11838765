//! Tokens on the real binary: set by flag, never logged; no listening beyond loopback without
//! them.

use std::process::{Command, Stdio};
use vbi_tests::{binaries, ishigami, Api, Server};

#[test]
fn tokens_guard_the_real_binary_and_never_reach_its_log() {
    // The route-by-route matrix is tested in process (server/tests/api/auth.rs); this checks
    // the binary's flags and its log.
    let server = Server::start(&[
        "--client-token",
        "client-secret",
        "--worker-token",
        "worker-secret",
    ]);
    let study = ishigami("auth", 8, 1).to_string();
    assert_eq!(server.post("/v1/studies", &study, None).status, 401);
    assert_eq!(
        server
            .post("/v1/studies", &study, Some("worker-secret"))
            .status,
        403
    );
    assert_eq!(
        server
            .post("/v1/studies", &study, Some("client-secret"))
            .status,
        201
    );
    let lease = |token| server.post("/v1/leases", r#"{"worker":"w"}"#, token);
    assert_eq!(lease(Some("worker-secret")).status, 200);
    assert!(
        !server.log().contains("client-secret"),
        "tokens are never logged"
    );
    assert!(!server.log().contains("worker-secret"));
}

#[test]
fn refuses_to_listen_beyond_loopback_without_tokens() {
    let dir = tempfile::tempdir().unwrap();
    let out = Command::new(&binaries().server)
        .args([
            "--listen",
            "0.0.0.0:0",
            "--local-workers",
            "0",
            "--database",
        ])
        .arg(dir.path().join("db.sqlite"))
        .env_remove("VBI_CLIENT_TOKEN")
        .env_remove("VBI_WORKER_TOKEN")
        .stdin(Stdio::null())
        .output()
        .unwrap();
    assert!(!out.status.success());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("refusing to listen"), "{stderr}");
    assert!(
        String::from_utf8_lossy(&out.stdout).is_empty(),
        "it never listened"
    );
}
