//! Schemathesis against the real server: generated requests for every route of
//! `/openapi.json`, failing on any 5xx or any answer outside the documented schema.

use std::process::Command;
use vbi_tests::Server;

/// Examples per operation: enough to reach every documented answer, few enough to stay well
/// under two minutes on two cores.
const EXAMPLES: &str = "25";

#[test]
fn schemathesis_finds_no_server_error_and_no_schema_violation() {
    let found = Command::new("schemathesis").arg("--version").output();
    if found.is_err() {
        vbi_tests::skip(
            "schemathesis",
            "schemathesis is not installed (pip install schemathesis; .ci/test installs it)",
        );
        return;
    }
    // Long polls are bounded to 0.2 s so that a valid `wait` stays far within the request
    // timeout.
    let server = Server::start(&["--local-workers", "0", "--max-lease-wait-seconds", "0.2"]);
    let out = Command::new("schemathesis")
        .arg("run")
        .arg(format!("{}/openapi.json", server.url))
        .args(["--checks", "not_a_server_error,response_schema_conformance"])
        .args(["--max-examples", EXAMPLES])
        .args(["--request-timeout", "20"])
        .env("SCHEMATHESIS_HOOKS", "")
        .output()
        .expect("running schemathesis");
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "schemathesis found problems:\n{stdout}\n{}\nserver log:\n{}",
        String::from_utf8_lossy(&out.stderr),
        server.log()
    );
}
