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

/// Runs `vbi-worker simulate` on `scenario` (with `args`) and returns its summary.
fn simulate(
    dir: &std::path::Path,
    name: &str,
    scenario: &serde_json::Value,
    args: &[&str],
) -> serde_json::Value {
    let file = dir.join(name);
    std::fs::write(&file, scenario.to_string()).unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_vbi-worker"))
        .arg("simulate")
        .arg(&file)
        .args(args)
        .output()
        .expect("running vbi-worker simulate");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let mut summary: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    summary.as_object_mut().unwrap().remove("note");
    summary
}

#[test]
fn a_measured_profile_keeps_the_scenario_s_road_events() {
    let dir = tempfile::tempdir().unwrap();
    let mut joint: serde_json::Value =
        serde_json::from_str(include_str!("../../examples/scenario-joint.json")).unwrap();
    // A step is seen through a tyre window, which the scenario gives for the measured road too.
    joint["road"]["envelope_length"] = serde_json::json!(0.24);
    let events = joint["road"]["events"].clone();
    assert!(events.as_array().is_some_and(|e| !e.is_empty()));
    // A gently undulating measured profile over the whole crossing, 0.1 m apart.
    let (x, r): (Vec<f64>, Vec<f64>) = (0..=1600)
        .map(|i| {
            let x = -20.0 + 0.1 * f64::from(i);
            (x, 0.002 * (x / 7.0).sin())
        })
        .unzip();
    let csv: String = x
        .iter()
        .zip(&r)
        .map(|(x, r)| format!("{x},{r}\n"))
        .collect();
    let profile = dir.path().join("profile.csv");
    std::fs::write(&profile, format!("x,r\n{csv}")).unwrap();
    let path = profile.to_str().unwrap();

    let carried = simulate(dir.path(), "joint.json", &joint, &["--profile", path]);
    // The same run written out by hand: the measured profile with the events on it.
    let mut by_hand = joint.clone();
    by_hand["road"] = serde_json::json!({"profile": {"x": x, "r": r}, "events": events,
        "envelope_length": 0.24});
    assert_eq!(carried, simulate(dir.path(), "by-hand.json", &by_hand, &[]));
    // And the events matter: without them the crossing is another one.
    let mut plain = joint.clone();
    plain["road"].as_object_mut().unwrap().remove("events");
    let without = simulate(dir.path(), "plain.json", &plain, &["--profile", path]);
    assert_ne!(carried["dif_displacement"], without["dif_displacement"]);
}
