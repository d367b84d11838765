//! A continuous bridge through the service: the three-span beam with a damaged segment, an
//! expansion joint at its entry abutment and two trucks (`examples/study-three-span-joint-two-trucks.json`),
//! studied by HTTP workers, answers DIF indices at every mid-span and over every interior
//! support, and equals `vbi-worker study` bit for bit (docs/physics.md §3, §5, §9).

use serde_json::{json, Value};
use std::time::Duration;
use vbi_tests::{reference_results, Api, Server, Worker};

const STUDY: &str = include_str!("../../examples/study-three-span-joint-two-trucks.json");

/// The example study, made small enough for a debug build: `samples` base rows over
/// `phase_sets` roads.
fn small_study(samples: u32, phase_sets: u32) -> Value {
    let mut study: Value = serde_json::from_str(STUDY).expect("the example study is JSON");
    study["samples"] = json!(samples);
    study["phase_sets"] = json!(phase_sets);
    study
}

/// The section names a beam of `spans` spans reports by default: every mid-span, then every
/// interior support.
fn default_sections(spans: usize) -> Vec<String> {
    (1..=spans)
        .map(|i| format!("mid_span_{i}"))
        .chain((1..spans).map(|i| format!("support_{i}")))
        .collect()
}

#[test]
fn a_three_span_bridge_with_a_joint_and_two_trucks_is_answered_at_every_section_by_workers() {
    let study = small_study(16, 2);
    let scenario = &study["model"]["scenario"];
    assert_eq!(scenario["traffic"].as_array().map(Vec::len), Some(2));
    assert_eq!(scenario["road"]["events"][0]["kind"], "step");
    assert!(scenario["bridge"]["damage"]
        .as_array()
        .is_some_and(|d| !d.is_empty()));
    let spans = scenario["bridge"]["spans"].as_array().unwrap().len();

    // The study names a strain output at every section and a deflection at every mid-span.
    let outputs: Vec<&str> = study["outputs"]
        .as_array()
        .unwrap()
        .iter()
        .map(|o| o.as_str().unwrap())
        .collect();
    for section in default_sections(spans) {
        assert!(
            outputs.contains(&format!("dif_strain@{section}").as_str()),
            "{section}"
        );
        if section.starts_with("mid_span") {
            let name = format!("dif_displacement@{section}");
            assert!(outputs.contains(&name.as_str()), "{name}");
        }
    }

    let server = Server::start(&["--local-workers", "0"]);
    let id = server.submit(&study);
    let _a = Worker::start(&server.url, &["--threads", "1", "--name", "a"]);
    let _b = Worker::start(&server.url, &["--threads", "1", "--name", "b"]);
    let status = server.wait_finished(&id, Duration::from_secs(300));
    assert_eq!(status["state"], "succeeded", "{status}");
    let results = server.results(&id);
    // serde_json compares numbers as f64 exactly: equality here is bit for bit.
    assert_eq!(results, reference_results(&study));

    let groups = 1 + study["model"]["bands"].as_array().unwrap().len();
    for output in &outputs {
        let indices = results["outputs"][output]["groups"]
            .as_array()
            .unwrap_or_else(|| panic!("indices of {output}: {results}"));
        assert_eq!(indices.len(), groups, "{output}");
        assert_eq!(indices[0]["name"], "speed", "{output}");
        for g in indices {
            for key in ["S1", "S1_conf", "ST", "ST_conf"] {
                assert!(
                    g[key].as_f64().is_some_and(f64::is_finite),
                    "{output} {}: {key} = {}",
                    g["name"],
                    g[key]
                );
            }
        }
    }
}

#[test]
fn the_joint_and_the_second_truck_reach_every_section_of_a_run() {
    let server = Server::start(&["--local-workers", "0"]);
    let mut scenario = small_study(16, 2)["model"]["scenario"].clone();
    scenario["speed"] = json!(25.0);
    let simulate = |scenario: &Value| {
        let reply = server.post("/v1/simulations", &scenario.to_string(), None);
        assert_eq!(reply.status, 200, "{}", reply.body);
        let sections = reply.json()["sections"].clone();
        sections.as_array().expect("sections").clone()
    };
    let both = simulate(&scenario);
    let names: Vec<&str> = both.iter().map(|s| s["name"].as_str().unwrap()).collect();
    assert_eq!(names, default_sections(3));

    let mut smooth_joint = scenario.clone();
    smooth_joint["road"]
        .as_object_mut()
        .unwrap()
        .remove("events");
    let mut one_truck = scenario.clone();
    one_truck["traffic"].as_array_mut().unwrap().truncate(1);
    for (variant, what) in [
        (smooth_joint, "without the joint"),
        (one_truck, "with one truck"),
    ] {
        let other = simulate(&variant);
        for (a, b) in both.iter().zip(&other) {
            assert_eq!(a["name"], b["name"]);
            assert_ne!(a["dif_strain"], b["dif_strain"], "{} {what}", a["name"]);
        }
    }
    // Each section's DIF is its dynamic extreme over its own static extreme (docs/physics.md §5.2).
    for s in &both {
        let ratio = s["max_strain"].as_f64().unwrap() / s["static_strain"].as_f64().unwrap();
        let dif = s["dif_strain"].as_f64().unwrap();
        assert!(
            (ratio - dif).abs() <= 1e-12 * dif,
            "{}: {ratio} vs {dif}",
            s["name"]
        );
    }
}
