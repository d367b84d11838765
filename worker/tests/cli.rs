//! The `vbi-worker` command line as a user meets it (the binary cargo built for this test).

use std::process::Command;

#[test]
fn out_of_range_durations_are_refused_naming_the_flag() {
    let out = Command::new(env!("CARGO_BIN_EXE_vbi-worker"))
        .args([
            "run",
            "--server",
            "http://127.0.0.1:9",
            "--idle-poll-seconds",
            "0",
        ])
        .output()
        .expect("running vbi-worker");
    assert!(!out.status.success());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("--idle-poll-seconds must be a number of seconds in [0.001, 86400], got 0"),
        "{stderr}"
    );
}

#[test]
fn a_server_url_without_a_scheme_is_refused() {
    let out = Command::new(env!("CARGO_BIN_EXE_vbi-worker"))
        .args(["run", "--server", "127.0.0.1:8080"])
        .output()
        .expect("running vbi-worker");
    assert!(!out.status.success());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("--server must be an http:// or https:// URL"),
        "{stderr}"
    );
}
