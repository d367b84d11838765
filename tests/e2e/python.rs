//! The Python client (`examples/python`) against a real server: `pip install`ed into a temporary
//! directory, its notebook-style example submits a study, waits, loads the results and the
//! export into pandas and re-analyses the export with SALib. The client's indices frame must
//! equal the served results, and SALib (the oracle) on the export must give the server's
//! indices. Also `vbi-worker study --format`, whose table and CSV are those of `vbi-worker
//! results`. Python, pandas and SALib are required under `CI=true` (.ci/test installs them); a
//! laptop without them skips loudly.

use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use vbi_tests::{assert_csv_is_the_indices, binaries, reference_results, Api, Server};

/// The repository's `examples/python`.
fn package_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("..")
        .join("examples")
        .join("python")
}

/// A copy of the package's sources (pyproject.toml, README.md, vbi_client/*.py) under `dest`.
fn copy_package(dest: &Path) -> PathBuf {
    let module = dest.join("vbi_client");
    std::fs::create_dir_all(&module).unwrap();
    for file in ["pyproject.toml", "README.md"] {
        std::fs::copy(package_dir().join(file), dest.join(file)).unwrap();
    }
    for entry in std::fs::read_dir(package_dir().join("vbi_client")).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_some_and(|e| e == "py") {
            std::fs::copy(&path, module.join(path.file_name().unwrap())).unwrap();
        }
    }
    dest.to_path_buf()
}

/// True when `python3` imports pandas, SALib and what `pip install` builds with; otherwise a
/// loud skip, or a failure under CI.
fn python_ready(test: &str) -> bool {
    let probe = Command::new("python3")
        .args(["-c", "import pandas, SALib, setuptools, wheel"])
        .stdin(Stdio::null())
        .output();
    let why = match probe {
        Ok(out) if out.status.success() => return true,
        Ok(out) => String::from_utf8_lossy(&out.stderr).trim().to_string(),
        Err(e) => format!("no python3: {e}"),
    };
    vbi_tests::skip(
        test,
        &format!(
            "python3 with pandas, SALib, setuptools and wheel is needed ({why}); \
             `python3 -m pip install SALib wheel` (as .ci/test does)"
        ),
    );
    false
}

fn run(command: &mut Command) -> Output {
    let out = command
        .stdin(Stdio::null())
        .output()
        .expect("running a command");
    assert!(
        out.status.success(),
        "{command:?} failed:\n{}\n{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

#[test]
fn the_python_client_runs_a_study_and_salib_on_its_export_gives_the_servers_indices() {
    if !python_ready("python client") {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let site = dir.path().join("site");
    // Installed as a user would, from a copy (the build leaves build/ and egg-info beside the
    // sources) into a directory of its own: nothing else is touched.
    let source = copy_package(&dir.path().join("source"));
    run(Command::new("python3")
        .args([
            "-m",
            "pip",
            "install",
            "--quiet",
            "--no-deps",
            "--no-build-isolation",
        ])
        .arg("--target")
        .arg(&site)
        .arg(&source));
    assert!(site.join("vbi_client").join("client.py").is_file());

    let server = Server::start(&["--local-workers", "2"]);
    let out_file = dir.path().join("out.json");
    // Run from the temporary directory: the package comes from the install, not the sources.
    let out = run(Command::new("python3")
        .arg(package_dir().join("salib_example.py"))
        .args(["--server", &server.url])
        .arg("--json-out")
        .arg(&out_file)
        .current_dir(dir.path())
        .env("PYTHONPATH", &site)
        .env("PYTHONDONTWRITEBYTECODE", "1"));
    let printed = String::from_utf8(out.stdout).unwrap();
    let out: Value = serde_json::from_str(&std::fs::read_to_string(&out_file).unwrap()).unwrap();
    let id = out["study_id"].as_str().unwrap();
    let results = server.results(id);

    // The indices frame: every output and group of the served results, the same f64s.
    let records = out["indices"].as_array().unwrap();
    let mut expected = Vec::new();
    for (name, output) in results["outputs"].as_object().unwrap() {
        for g in output["groups"].as_array().unwrap() {
            expected.push((name.clone(), g.clone()));
        }
    }
    assert_eq!(records.len(), expected.len(), "{printed}");
    for (r, (name, g)) in records.iter().zip(&expected) {
        assert_eq!(
            (&r["output"], &r["group"]),
            (&Value::from(name.as_str()), &g["name"])
        );
        for key in ["S1", "S1_conf", "ST", "ST_conf"] {
            assert_eq!(r[key], g[key], "{key} of {name}/{}", g["name"]);
        }
    }

    // SALib on each phase set of the export: the server's per-phase-set indices, and their
    // mean the served S1 and ST (to 1e-12: numpy sums in another order).
    let salib = out["salib"].as_array().unwrap();
    let sets = results["phase_sets"].as_u64().unwrap() as usize;
    assert_eq!(salib.len(), sets * expected.len());
    for (name, output) in results["outputs"].as_object().unwrap() {
        for (gi, g) in output["groups"].as_array().unwrap().iter().enumerate() {
            for key in ["S1", "ST"] {
                let mut sum = 0.0;
                for r in 0..sets {
                    let ours = output["per_phase_set"][r]["groups"][gi][key]
                        .as_f64()
                        .unwrap();
                    let theirs = salib
                        .iter()
                        .find(|s| {
                            s["phase_set"] == r
                                && s["output"] == name.as_str()
                                && s["group"] == g["name"]
                        })
                        .expect("SALib's indices of every phase set, output and group")[key]
                        .as_f64()
                        .unwrap();
                    assert!(
                        (ours - theirs).abs() <= 1e-12,
                        "{key} of {name}/{} in phase set {r}: server {ours}, SALib {theirs}",
                        g["name"]
                    );
                    sum += theirs;
                }
                let mean = sum / sets as f64;
                let served = g[key].as_f64().unwrap();
                assert!((served - mean).abs() <= 1e-12, "{key}: {served} vs {mean}");
            }
        }
    }

    // The frames are the export: its phase sets, runs and first values.
    let export: Value = server.get(&format!("/v1/studies/{id}/export")).json();
    let phase_sets = export["phase_sets"].as_array().unwrap();
    let listed: Vec<u64> = phase_sets
        .iter()
        .map(|s| s["phase_set"].as_u64().unwrap())
        .collect();
    assert_eq!(out["export"]["phase_sets"], Value::from(listed));
    for (n, s) in out["export"]["runs"]
        .as_array()
        .unwrap()
        .iter()
        .zip(phase_sets)
    {
        assert_eq!(
            n.as_u64().unwrap() as usize,
            s["x"].as_array().unwrap().len()
        );
    }
    assert_eq!(out["export"]["first_x"], phase_sets[0]["x"][0]);
    for (name, y) in out["export"]["first_y"].as_object().unwrap() {
        assert_eq!(y, &phase_sets[0]["y"][name][0]);
    }
    // What the example prints, SALib's indices beside the server's, is what the README shows
    // (but for the last column, numpy's summation error).
    let table = |text: &str| -> Vec<Vec<String>> {
        text.lines()
            .skip_while(|l| !l.contains("S1 server"))
            .take_while(|l| !l.trim().is_empty())
            .map(|l| {
                let mut words: Vec<String> = l.split_whitespace().map(String::from).collect();
                words.pop();
                words
            })
            .collect()
    };
    let readme = std::fs::read_to_string(package_dir().join("../../README.md")).unwrap();
    assert!(!table(&printed).is_empty(), "{printed}");
    assert_eq!(
        table(&printed),
        table(&readme),
        "the README's SALib table differs from a run:\n{printed}"
    );
}

#[test]
fn the_python_client_raises_the_servers_problem() {
    if !python_ready("python client errors") {
        return;
    }
    let server = Server::start(&["--local-workers", "0"]);
    let script = r#"
import sys
from vbi_client import Client, VbiError
try:
    Client(sys.argv[1]).submit({"name": "bad", "model": {"kind": "ishigami"}, "samples": "many"})
except VbiError as e:
    print(e.status, e.problem["type"], e.errors[0]["field"])
    print(e.detail)
"#;
    let out = run(Command::new("python3")
        .args(["-c", script, &server.url])
        .env("PYTHONPATH", package_dir())
        .env("PYTHONDONTWRITEBYTECODE", "1"));
    let text = String::from_utf8(out.stdout).unwrap();
    let mut lines = text.lines();
    assert_eq!(
        lines.next(),
        Some("422 /problems/invalid-document samples"),
        "{text}"
    );
    assert!(lines.next().unwrap().contains("samples"), "{text}");
}

#[test]
fn study_format_prints_the_table_and_csv_of_the_results_command() {
    let server = Server::start(&["--local-workers", "2"]);
    let definition = serde_json::json!({
        "name": "formats", "model": {"kind": "g_function", "a": [0.0, 1.0, 9.0],
        "groups": [[0, 1]]}, "samples": 32, "phase_sets": 2, "seed": 4,
    });
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("study.json");
    std::fs::write(&file, definition.to_string()).unwrap();
    let id = server.submit(&definition);
    let status = server.wait_finished(&id, std::time::Duration::from_secs(60));
    assert_eq!(status["state"], "succeeded");
    let worker = |args: &[&str]| {
        let out = run(Command::new(&binaries().worker)
            .args(args)
            .env("VBI_SERVER", &server.url));
        String::from_utf8(out.stdout).unwrap()
    };
    let path = file.to_str().unwrap();
    for format in ["table", "csv"] {
        let local = worker(&["study", path, "--threads", "1", "--format", format]);
        let served = worker(&["results", &id, "--format", format]);
        assert_eq!(local, served, "--format {format}");
    }
    // The CSV's numbers are the served JSON's, exactly.
    let csv = worker(&["study", path, "--format", "csv"]);
    assert_csv_is_the_indices(&csv, &server.results(&id));
    // JSON stays the default: the document `vbi-worker study` always printed.
    let json: Value = serde_json::from_str(&worker(&["study", path, "--format", "json"])).unwrap();
    assert_eq!(json, reference_results(&definition));
}

#[test]
fn pandas_reads_the_outputs_only_export_and_salib_on_it_gives_the_servers_indices() {
    if !python_ready("python exports by choice") {
        return;
    }
    let server = Server::start(&["--local-workers", "2"]);
    let definition = serde_json::json!({
        "name": "outputs only", "model": {"kind": "g_function", "a": [0.0, 1.0, 4.5, 9.0, 99.0],
        "groups": [[0, 1], [2, 3]]}, "samples": 256, "phase_sets": 2, "seed": 7,
    });
    let id = server.submit(&definition);
    let status = server.wait_finished(&id, std::time::Duration::from_secs(120));
    assert_eq!(status["state"], "succeeded", "{status}");
    // The client asks each size first; pandas reads the CSV of the outputs alone straight from
    // the URL (gzip on the wire); SALib analyses each phase set with the problem of its head.
    let script = r#"
import json, sys, urllib.request
import pandas as pd
from SALib.analyze import sobol
from SALib.util import extract_group_names
from vbi_client import Client
from vbi_client.frames import exact_floats
url, study = sys.argv[1], sys.argv[2]
client = Client(url)
sizes = {}
for inputs in ("all", "groups", "none"):
    estimate = client.export_size(study, "csv", inputs)
    with urllib.request.urlopen(f"{url}/v1/studies/{study}/export?format=csv&inputs={inputs}") as r:
        sizes[inputs] = [estimate, len(r.read())]
head = client.export_head(study, "none")
runs = pd.read_csv(f"{url}/v1/studies/{study}/export?format=csv&inputs=none",
                   storage_options={"Accept-Encoding": "gzip"}, **exact_floats())
groups = [str(g) for g in extract_group_names(head["problem"])[0]]
salib = []
for phase_set, part in runs.groupby("phase_set", sort=True):
    si = sobol.analyze(head["problem"], part["y"].to_numpy(), calc_second_order=False,
                       num_resamples=100, seed=1)
    for g, name in enumerate(groups):
        salib.append({"phase_set": int(phase_set), "group": name,
                      "S1": float(si["S1"][g]), "ST": float(si["ST"][g])})
frames = client.export_frames(study, "groups")
print(json.dumps({"sizes": sizes, "columns": list(runs.columns), "x_columns": head["x_columns"],
                  "salib": salib, "group_columns": list(frames.phase_sets[0].x.columns),
                  "first_group_value": float(frames.phase_sets[0].x.iloc[0, 0])}))
"#;
    let out = run(Command::new("python3")
        .args(["-c", script, &server.url, &id])
        .env("PYTHONPATH", package_dir())
        .env("PYTHONDONTWRITEBYTECODE", "1"));
    let out: Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(
        out["columns"],
        serde_json::json!(["phase_set", "row", "run", "y"])
    );
    assert_eq!(out["x_columns"], serde_json::json!([]));
    assert_eq!(
        out["group_columns"],
        serde_json::json!(["g1", "g2", "rest"])
    );
    // The groups export's first column is the mean of x1 and x2 of the full export's first run.
    let full: Value = server.get(&format!("/v1/studies/{id}/export")).json();
    let x = &full["phase_sets"][0]["x"][0];
    let mean = (x[0].as_f64().unwrap() + x[1].as_f64().unwrap()) / 2.0;
    assert_eq!(out["first_group_value"].as_f64().unwrap(), mean);
    // Sizes as stated: within 2 % of the bytes served (two phase sets laid out alike), and the
    // outputs alone a fraction of every input.
    for (inputs, pair) in out["sizes"].as_object().unwrap() {
        let (estimate, actual) = (pair[0].as_f64().unwrap(), pair[1].as_f64().unwrap());
        assert!(
            (estimate - actual).abs() <= 0.02 * actual,
            "{inputs}: estimated {estimate}, served {actual}"
        );
    }
    let size = |k: &str| out["sizes"][k][1].as_f64().unwrap();
    assert!(size("none") < size("groups") && size("groups") < size("all"));
    // SALib on the outputs alone: the server's indices of every phase set (to 1e-12).
    let results = server.results(&id);
    let output = &results["outputs"]["y"];
    for (gi, g) in output["groups"].as_array().unwrap().iter().enumerate() {
        for r in 0..2 {
            let theirs = out["salib"]
                .as_array()
                .unwrap()
                .iter()
                .find(|s| s["phase_set"] == r && s["group"] == g["name"])
                .expect("SALib's indices of every phase set and group");
            for key in ["S1", "ST"] {
                let ours = output["per_phase_set"][r]["groups"][gi][key]
                    .as_f64()
                    .unwrap();
                let salib = theirs[key].as_f64().unwrap();
                assert!(
                    (ours - salib).abs() <= 1e-12,
                    "{key} of {} in phase set {r}: server {ours}, SALib {salib}",
                    g["name"]
                );
            }
        }
    }
}
