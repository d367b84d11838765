//! A study answered in wavelengths through the server and two worker processes: a spatial road,
//! a band scan and road-class variants give exactly `vbi-worker study`'s results, and the
//! indices' pictures are listed and served once it has finished (docs/statistics.md §1.1, §1.2).

use std::time::Duration;
use vbi_tests::{reference_results, Api, Server, Worker};

#[test]
fn a_wavelength_scan_with_variants_through_workers_is_the_local_study_with_its_plots() {
    // Octaves of 0.5-100 m on a spatial grid of 0.5-200 m, classes A and C, 2 phase sets:
    // the plan holds 4 phase sets of 6 rows in batches of 4 rows, over two processes.
    let server = Server::start(&["--rows-per-batch", "4"]);
    let definition = serde_json::json!({"name": "waves over workers", "model": {"kind": "vbi",
        "scenario": {
            "bridge": {"span": 40.0, "mass_per_length": 12000.0, "flexural_rigidity": 1.12e11,
                       "damping_ratio": 0.02, "modes": 3},
            "vehicle": {"kind": "sprung_mass", "mass": 5750.0, "stiffness": 1595000.0,
                        "damping": 5000.0},
            "road": {"class": "A", "formulation": "spatial", "spatial_frequency_min": 0.005,
                     "spatial_frequency_max": 2.005, "frequencies": 400},
            "solver": {"time_step": 0.002}},
        "speed": {"min": 10.0, "max": 20.0},
        "bands": {"scan": {"unit": "wavelength", "min": 0.5, "max": 100.0}},
        "variants": {"road.class": ["A", "C"]}},
        "samples": 6, "phase_sets": 2, "seed": 9, "resamples": 20,
        "outputs": ["dif_displacement", "dif_strain"]});
    let id = server.submit(&definition);
    let _a = Worker::start(&server.url, &["--threads", "1", "--name", "a"]);
    let _b = Worker::start(&server.url, &["--threads", "2", "--name", "b"]);
    let status = server.wait_finished(&id, Duration::from_secs(300));
    assert_eq!(status["state"], "succeeded", "{status}");
    // 2 variants x 2 phase sets x 6 rows x (10 groups + 2) runs.
    assert_eq!(status["progress"]["runs_done"], 2 * 2 * 6 * 12);
    let results = server.results(&id);
    assert_eq!(results["partial"], false);
    // serde_json compares numbers as f64 exactly: equality here is bit-for-bit.
    assert_eq!(results, reference_results(&definition));
    let variants = results["variants"].as_array().expect("variants");
    assert_eq!(variants.len(), 2);
    let ranking = variants[1]["results"]["outputs"]["dif_strain"]["ranking"]
        .as_array()
        .expect("a scan is ranked");
    assert_eq!(ranking.len(), 8);
    assert!(results["groups"][1]["coverage"]["fastest"]["max_hz"].is_number());
    let plots = server.get(&format!("/v1/studies/{id}/plots")).json();
    let names: Vec<&str> = plots["plots"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| p["name"].as_str().unwrap())
        .collect();
    assert_eq!(names, ["indices_dif_displacement", "indices_dif_strain"]);
    let svg = server.get(&format!("/v1/studies/{id}/plots/indices_dif_strain.svg"));
    assert_eq!(svg.status, 200);
    assert!(svg.body.starts_with("<svg"), "{}", svg.body);
    assert!(svg.body.contains("road.class = C"), "variants side by side");
}

#[test]
fn a_speed_map_through_workers_is_the_local_study_with_its_heat_maps() {
    // Octaves of 2-32 m, the headline study and 3 fixed speeds of 2 phase sets each: 8 plan
    // phase sets of 4 rows in batches of 3 rows, over two processes (docs/statistics.md §1.4).
    let server = Server::start(&["--rows-per-batch", "3"]);
    let definition = serde_json::json!({"name": "a speed map over workers", "model": {
        "kind": "vbi",
        "scenario": {
            "bridge": {"span": 40.0, "mass_per_length": 12000.0, "flexural_rigidity": 1.26e11,
                       "damping_ratio": 0.02, "modes": 3},
            "vehicle": {"kind": "sprung_mass", "mass": 5750.0, "stiffness": 1595000.0,
                        "damping": 5000.0},
            "road": {"class": "A", "formulation": "spatial", "spatial_frequency_min": 0.01,
                     "spatial_frequency_max": 2.01, "frequencies": 200},
            "solver": {"time_step": 0.002}},
        "speed": {"min": 15.0, "max": 30.0},
        "bands": {"scan": {"unit": "wavelength", "min": 2.0, "max": 32.0}},
        "speed_map": {"count": 3}},
        "samples": 4, "phase_sets": 2, "seed": 11, "resamples": 20,
        "outputs": ["dif_displacement", "dif_strain"]});
    let id = server.submit(&definition);
    let _a = Worker::start(&server.url, &["--threads", "1", "--name", "a"]);
    let _b = Worker::start(&server.url, &["--threads", "2", "--name", "b"]);
    let status = server.wait_finished(&id, Duration::from_secs(300));
    assert_eq!(status["state"], "succeeded", "{status}");
    // (1 + 3 speeds) x 2 phase sets x 4 rows x (4 bands + rest + speed + 2) runs.
    assert_eq!(status["progress"]["runs_done"], 4 * 2 * 4 * 8);
    let results = server.results(&id);
    // serde_json compares numbers as f64 exactly: equality here is bit-for-bit.
    assert_eq!(results, reference_results(&definition));
    let speeds = results["speed_map"]["speeds"].as_array().expect("a map");
    assert_eq!(speeds.len(), 3);
    let plots = server.get(&format!("/v1/studies/{id}/plots")).json();
    let names: Vec<&str> = plots["plots"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| p["name"].as_str().unwrap())
        .collect();
    assert_eq!(
        names,
        [
            "indices_dif_displacement",
            "indices_dif_strain",
            "convergence_dif_displacement",
            "convergence_dif_strain",
            "speed_map_dif_displacement",
            "speed_map_dif_strain"
        ]
    );
    let svg = server.get(&format!("/v1/studies/{id}/plots/speed_map_dif_strain.svg"));
    assert_eq!(svg.status, 200);
    assert_eq!(svg.body.matches("<rect class=\"cell\"").count(), 2 * 3 * 4);
}
