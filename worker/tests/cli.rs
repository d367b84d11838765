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

#[test]
fn a_speed_sweep_prints_its_results_and_writes_its_plots() {
    let dir = std::env::temp_dir().join(format!("vbi-sweep-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("sweep.json");
    std::fs::write(
        &file,
        r#"{"name": "cli sweep", "model": {"kind": "speed_sweep",
            "scenario": {"bridge": {"span": 20.0, "modes": 3},
                         "vehicle": {"kind": "moving_forces", "axles": [{"load": 1e5, "offset": 0}]},
                         "approach": 0.0},
            "speed": {"min": 8.0, "max": 24.0, "count": 17},
            "bridge_frequency": {"min_hz": 2.0, "max_hz": 3.0, "count": 3}},
            "outputs": ["dif_displacement", "normalized_acceleration"]}"#,
    )
    .unwrap();
    let plots = dir.join("plots");
    let out = Command::new(env!("CARGO_BIN_EXE_vbi-worker"))
        .arg("study")
        .arg(&file)
        .args(["--threads", "2", "--plot"])
        .arg(&plots)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let results: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(
        (results["kind"].as_str(), results["points"].as_u64()),
        (Some("speed_sweep"), Some(51))
    );
    for name in ["dif_displacement", "normalized_acceleration"] {
        let svg = std::fs::read_to_string(plots.join(format!("{name}.svg"))).unwrap();
        assert!(svg.starts_with("<svg") && svg.contains(name), "{name}");
    }
    // --salib-dir has no design to export for a sweep.
    let out = Command::new(env!("CARGO_BIN_EXE_vbi-worker"))
        .arg("study")
        .arg(&file)
        .args(["--salib-dir"])
        .arg(dir.join("salib"))
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("speed_sweep"));
    std::fs::remove_dir_all(&dir).unwrap();
}
