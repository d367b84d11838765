//! Golden outputs of `vbi-worker simulate`: every vehicle kind, both coupling schemes, smooth,
//! random (temporal and spatial, Rayleigh and mean-square), measured roads, slow and fast
//! speeds, per-mode damping, a fixed time step with a free-vibration tail, and the moving-weight
//! decomposition. Optimisations and refactors of the physics must keep every output bit for bit:
//! the summary is compared as exact JSON numbers (shortest round-trip form), the time histories
//! as the text of every 97th row. An output that changes on purpose is regenerated with
//! `make_golden.py` beside the fixtures, and the commit says why.

use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::Command;

fn fixtures() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/golden")
}

/// The header and every `every`-th row of a CSV file, as `make_golden.py` samples them.
fn sample(path: &Path, every: usize) -> Vec<String> {
    let text = std::fs::read_to_string(path).expect("the CSV was written");
    let lines: Vec<&str> = text.lines().collect();
    std::iter::once(lines[0])
        .chain(lines[1..].iter().step_by(every).copied())
        .map(str::to_string)
        .collect()
}

fn strings(v: &Value) -> Vec<String> {
    v.as_array()
        .expect("an array of rows")
        .iter()
        .map(|r| r.as_str().expect("a row").to_string())
        .collect()
}

#[test]
fn simulate_reproduces_every_golden_output_bit_for_bit() {
    let dir = fixtures();
    let tmp = tempfile::tempdir().expect("a temporary directory");
    let mut names: Vec<String> = std::fs::read_dir(&dir)
        .expect("the golden folder")
        .filter_map(|e| {
            let name = e.ok()?.file_name().into_string().ok()?;
            Some(name.strip_suffix(".scenario.json")?.to_string())
        })
        .collect();
    names.sort();
    assert!(names.len() >= 18, "golden scenarios found: {names:?}");
    let mut failures = Vec::new();
    for name in &names {
        let golden: Value = serde_json::from_str(
            &std::fs::read_to_string(dir.join(format!("{name}.golden.json")))
                .expect("every scenario has its golden output"),
        )
        .expect("golden JSON");
        let every = golden["history_every"].as_u64().expect("history_every") as usize;
        let history = tmp.path().join(format!("{name}.history.csv"));
        let decomposition = tmp.path().join(format!("{name}.decomposition.csv"));
        let mut cmd = Command::new(env!("CARGO_BIN_EXE_vbi-worker"));
        cmd.arg("simulate")
            .arg(dir.join(format!("{name}.scenario.json")))
            .arg("--history")
            .arg(&history);
        if golden.get("decomposition").is_some() {
            cmd.arg("--decomposition").arg(&decomposition);
        }
        let out = cmd.output().expect("vbi-worker runs");
        assert!(
            out.status.success(),
            "{name}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        let summary: Value = serde_json::from_slice(&out.stdout).expect("a JSON summary");
        if summary != golden["summary"] {
            failures.push(format!(
                "{name}: summary\n  got      {summary}\n  expected {}",
                golden["summary"]
            ));
        }
        if sample(&history, every) != strings(&golden["history"]) {
            failures.push(format!("{name}: time history differs"));
        }
        if let Some(expected) = golden.get("decomposition") {
            if sample(&decomposition, every) != strings(expected) {
                failures.push(format!("{name}: decomposition differs"));
            }
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}
