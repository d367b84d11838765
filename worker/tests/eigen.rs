//! `vbi-worker eigen` on a beam bridge (docs/physics.md §1.1): a uniform two-span continuous
//! beam's frequencies and mode shapes against the closed form, in the JSON and in the table.

use serde_json::Value;
use std::f64::consts::PI;
use std::process::Command;

const SPAN: f64 = 30.0;
const EI: f64 = 1.26e11;
const MU: f64 = 12_000.0;

/// Runs `vbi-worker eigen` on a scenario of two equal spans, pinned-roller-roller.
fn eigen(extra: &[&str]) -> String {
    let doc = serde_json::json!({"bridge": {"kind": "beam", "spans": [SPAN, SPAN],
        "supports": ["pinned", "roller", "roller"], "mass_per_length": MU,
        "flexural_rigidity": EI, "elements_per_span": 20, "modes": 6}});
    run_eigen(&doc, extra)
}

/// Runs `vbi-worker eigen` on the scenario `doc` with `extra` flags and returns what it prints.
fn run_eigen(doc: &Value, extra: &[&str]) -> String {
    let dir = tempfile::tempdir().expect("a temporary directory");
    let path = dir.path().join("scenario.json");
    std::fs::write(&path, doc.to_string()).expect("writing the scenario");
    let out = Command::new(env!("CARGO_BIN_EXE_vbi-worker"))
        .arg("eigen")
        .arg(&path)
        .args(extra)
        .output()
        .expect("running vbi-worker");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).expect("UTF-8")
}

/// The closed form: a symmetric two-span beam's modes are the simply supported span's
/// (antisymmetric, `lambda L = j pi`) and the propped cantilever's (symmetric: no rotation over
/// the middle support, `tan(lambda L) = tanh(lambda L)`, `lambda L` = 3.9266, 7.0686, 10.2102),
/// interleaved, `f = (lambda L)² / (2 pi L²) sqrt(EI / mu)`.
fn closed_form() -> Vec<(f64, bool)> {
    let propped = |guess: f64| {
        // Newton on g(z) = tan z - tanh z from the tabulated root.
        let mut z: f64 = guess;
        for _ in 0..50 {
            let g = z.tan() - z.tanh();
            let dg = 1.0 / z.cos().powi(2) - 1.0 / z.cosh().powi(2);
            z -= g / dg;
        }
        z
    };
    let mut roots: Vec<(f64, bool)> = (1..=3).map(|j| (j as f64 * PI, false)).collect();
    roots.extend([3.9266, 7.0686, 10.2102].map(|g| (propped(g), true)));
    roots.sort_by(|a, b| a.0.total_cmp(&b.0));
    roots
        .into_iter()
        .map(|(z, symmetric)| {
            (
                z * z / (2.0 * PI * SPAN * SPAN) * (EI / MU).sqrt(),
                symmetric,
            )
        })
        .collect()
}

#[test]
fn a_two_span_beam_has_the_closed_form_frequencies_and_shapes() {
    let report: Value = serde_json::from_str(&eigen(&[])).expect("JSON");
    let modes = report["bridge"]["modes"]
        .as_array()
        .expect("the beam's modes");
    let expected = closed_form();
    assert_eq!(modes.len(), expected.len());
    for (j, (mode, (f, symmetric))) in modes.iter().zip(&expected).enumerate() {
        let got = mode["frequency_hz"].as_f64().unwrap();
        // Hermite cubic elements with their consistent mass bound each frequency from above
        // and converge as h^4: 20 a span give the closed form within 1e-4.
        assert!(
            got >= f * (1.0 - 1e-12),
            "mode {}: {got} below {f} Hz",
            j + 1
        );
        assert!(got - f < 1e-4 * f, "mode {}: {got} vs {f} Hz", j + 1);
        let x: Vec<f64> = serde_json::from_value(mode["x"].clone()).unwrap();
        let shape: Vec<f64> = serde_json::from_value(mode["shape"].clone()).unwrap();
        // Symmetric about the middle support, or antisymmetric.
        let n = shape.len();
        for i in 0..n {
            let mirror = if *symmetric {
                shape[n - 1 - i]
            } else {
                -shape[n - 1 - i]
            };
            assert!((shape[i] - mirror).abs() < 1e-6, "mode {}, node {i}", j + 1);
        }
        if !symmetric {
            // The simply supported span's sine through both spans, scaled as the shape is: to
            // unit largest magnitude over the nodes.
            let k = ((j + 2) / 2) as f64;
            let sine: Vec<f64> = x.iter().map(|x| (k * PI * x / SPAN).sin()).collect();
            let big = sine.iter().fold(0.0, |b: f64, v| b.max(v.abs()));
            let sign = shape[1].signum();
            for ((x, w), s) in x.iter().zip(&shape).zip(&sine) {
                let exact = sign * s / big;
                assert!(
                    (w - exact).abs() < 1e-4,
                    "mode {}, x = {x}: {w} vs {exact}",
                    j + 1
                );
            }
        }
        // The shape at each output section is the node's.
        for s in mode["sections"].as_array().expect("sections") {
            let at = x
                .iter()
                .position(|x| (x - s["x"].as_f64().unwrap()).abs() < 1e-9)
                .expect("a node");
            assert_eq!(s["shape"].as_f64().unwrap(), shape[at]);
        }
        let names: Vec<&str> = mode["sections"]
            .as_array()
            .unwrap()
            .iter()
            .map(|s| s["name"].as_str().unwrap())
            .collect();
        assert_eq!(names, ["mid_span_1", "mid_span_2", "support_1"]);
    }
    // The table lists the same frequencies and shapes at the sections (to its 4 decimals),
    // one row a mode.
    let table = eigen(&["--table"]);
    assert!(
        table.contains("mid_span_1") && table.contains("support_1"),
        "{table}"
    );
    for (j, mode) in modes.iter().enumerate() {
        let row = table
            .lines()
            .skip_while(|l| *l != "bridge")
            .find(|l| l.split_whitespace().next() == Some(&(j + 1).to_string()))
            .unwrap_or_else(|| panic!("row {} in {table}", j + 1));
        let cells: Vec<f64> = row
            .split_whitespace()
            .map(|c| c.parse().expect("a number"))
            .collect();
        let f = mode["frequency_hz"].as_f64().unwrap();
        assert!((cells[1] - f).abs() <= 5e-5, "{row} vs {f}");
        for (k, s) in mode["sections"].as_array().unwrap().iter().enumerate() {
            let shape = s["shape"].as_f64().unwrap();
            assert!((cells[2 + k] - shape).abs() <= 5e-5, "{row} vs {shape}");
        }
        // Over the support the deflection is held.
        assert_eq!(cells[4], 0.0, "{row}");
    }
}

/// `vbi-worker eigen` on the scenario `doc`, as JSON.
fn eigen_of(doc: &Value) -> Value {
    serde_json::from_str(&run_eigen(doc, &[])).expect("JSON")
}

#[test]
fn a_traffic_lists_each_vehicle_s_modes_as_that_vehicle_alone() {
    let two: Value =
        serde_json::from_str(include_str!("../../examples/scenario-two-trucks.json")).unwrap();
    let report = eigen_of(&two);
    let traffic = report["traffic"].as_array().expect("each vehicle's modes");
    assert_eq!(traffic.len(), 2);
    assert_eq!(
        report["vehicle"], traffic[0],
        "the first vehicle is the report's vehicle"
    );
    for (listed, entry) in traffic.iter().zip(two["traffic"].as_array().unwrap()) {
        // The same vehicle as a scenario's only vehicle: its report is the second method.
        let mut alone = two.clone();
        let scenario = alone.as_object_mut().unwrap();
        scenario.remove("traffic");
        scenario.insert("vehicle".into(), entry["vehicle"].clone());
        let lone = eigen_of(&alone);
        assert!(lone.get("traffic").is_none(), "{lone}");
        assert_eq!(listed, &lone["vehicle"]);
    }
    // The two presets differ (the trailer's pitch inertia), so the lists are not one list twice.
    assert_ne!(traffic[0]["frequencies_hz"], traffic[1]["frequencies_hz"]);
}
