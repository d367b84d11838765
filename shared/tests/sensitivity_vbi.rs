//! Studies of the vehicle–bridge simulator: groups on the paper's road grid, the errors only a
//! real scenario can reveal, and batch-split invariance with the physics in the loop.

use serde_json::{json, Value};
use std::ops::ControlFlow;
use vbi_shared::study::Study;

/// The paper's Table IV study (examples/paper-table-iv.json) with `frequencies` harmonics.
fn paper(frequencies: usize, bands: Value) -> Value {
    json!({"name": "vbi", "model": {"kind": "vbi",
        "scenario": {"vehicle": {"preset": "paper_table2"},
            "road": {"class": "A", "omega_min": 1.74, "omega_max": 75.54,
                     "frequencies": frequencies}},
        "speed": {"min": 10.0, "max": 36.0}, "bands": bands},
        "samples": 6, "phase_sets": 2, "seed": 3})
}

fn paper_bands() -> Value {
    json!([{"name": "low", "min_hz": 0.2, "max_hz": 4.6},
           {"name": "mid", "min_hz": 4.6, "max_hz": 10.5},
           {"name": "high", "min_hz": 10.5, "max_hz": 12.5}])
}

fn study(def: Value) -> Study {
    Study::from_value(&def).unwrap_or_else(|e| panic!("{e}"))
}

#[test]
fn the_papers_bands_hold_262_356_and_92_harmonics() {
    // docs/statistics.md §1: on the paper's grid (1.74-75.54 rad/s, 710 harmonics).
    let s = study(paper(710, paper_bands()));
    assert_eq!(s.group_names(), ["speed", "low", "mid", "high"]);
    let problem = s.salib_problem();
    let count = |name: &str| {
        problem
            .groups
            .as_ref()
            .unwrap()
            .iter()
            .filter(|g| *g == name)
            .count()
    };
    assert_eq!(
        [count("speed"), count("low"), count("mid"), count("high")],
        [1, 262, 356, 92]
    );
    assert_eq!(s.runs_per_row(), 6);
    assert_eq!(problem.num_vars, 711);
}

#[test]
fn harmonics_no_band_covers_form_the_rest_group() {
    let bands = json!([{"name": "low", "min_hz": 0.2, "max_hz": 4.6},
                       {"name": "high", "min_hz": 10.5, "max_hz": 12.5}]);
    let s = study(paper(710, bands));
    assert_eq!(s.group_names(), ["speed", "low", "high", "rest"]);
    let groups = s.salib_problem().groups.unwrap();
    assert_eq!(groups.iter().filter(|g| *g == "rest").count(), 356);
    // With the phases as inputs they form one more group.
    let mut def = paper(710, paper_bands());
    def["model"]["phases_as_group"] = json!(true);
    let s = study(def);
    assert_eq!(s.group_names(), ["speed", "low", "mid", "high", "phases"]);
    assert_eq!(s.salib_problem().num_vars, 1 + 2 * 710);
}

#[test]
fn a_scenario_speed_a_band_off_the_grid_and_a_smooth_road_are_errors() {
    let fields = |def: Value| -> Vec<(String, String)> {
        Study::from_value(&def)
            .unwrap_err()
            .errors
            .into_iter()
            .map(|e| (e.field, e.message))
            .collect()
    };
    let mut def = paper(710, paper_bands());
    def["model"]["scenario"]["speed"] = json!(25.0);
    assert_eq!(fields(def)[0].0, "model.scenario.speed");

    let bands = json!([{"name": "low", "min_hz": 0.2, "max_hz": 4.6},
                       {"name": "far", "min_hz": 20.0, "max_hz": 30.0}]);
    let f = fields(paper(710, bands));
    assert_eq!(f.len(), 1);
    assert_eq!(f[0].0, "model.bands[1]");
    assert!(f[0].1.contains("holds no harmonic"), "{}", f[0].1);

    let mut def = paper(710, paper_bands());
    def["model"]["scenario"]["road"] = Value::Null;
    assert_eq!(fields(def)[0].0, "model.scenario.road");

    let mut def = paper(710, paper_bands());
    def["model"]["scenario"]["bridge"] = json!({"span": -3.0});
    let f = fields(def);
    assert!(
        f.iter()
            .any(|(field, _)| field.starts_with("model.scenario.bridge")),
        "{f:?}"
    );
}

#[test]
fn simulator_studies_are_identical_for_any_batch_split() {
    let bands = json!([{"name": "low", "min_hz": 0.2, "max_hz": 4.6}]);
    let s = study(paper(60, bands));
    let run = |rows: u32, reverse: bool| {
        let mut plan = s.plan(rows);
        if reverse {
            plan.reverse();
        }
        let outputs: Vec<_> = plan
            .iter()
            .map(|b| {
                s.evaluate(b, &mut |_| ControlFlow::Continue(()))
                    .unwrap()
                    .unwrap()
            })
            .collect();
        serde_json::to_string(&s.aggregate(&outputs).unwrap()).unwrap()
    };
    let whole = run(6, false);
    assert_eq!(run(1, true), whole);
    assert_eq!(run(4, true), whole);
    let v: Value = serde_json::from_str(&whole).unwrap();
    for output in ["dif_displacement", "dif_strain", "normalized_acceleration"] {
        let set = &v["outputs"][output]["per_phase_set"][0];
        assert!(
            set["std"].as_f64().unwrap() > 0.0,
            "{output} varies with speed and road"
        );
    }
    // DIF of a truck on this bridge: around 1.
    let mean = v["outputs"]["dif_displacement"]["per_phase_set"][0]["mean"]
        .as_f64()
        .unwrap();
    assert!((0.9..1.5).contains(&mean), "mean DIF {mean}");
}

#[test]
fn phases_as_a_group_vary_per_run_and_are_exported() {
    let mut def = paper(40, json!([{"name": "low", "min_hz": 0.2, "max_hz": 4.6}]));
    def["model"]["phases_as_group"] = json!(true);
    def["samples"] = json!(3);
    def["phase_sets"] = json!(1);
    let s = study(def);
    assert_eq!(s.group_names(), ["speed", "low", "rest", "phases"]);
    let outputs: Vec<_> = s
        .plan(3)
        .iter()
        .map(|b| {
            s.evaluate(b, &mut |_| ControlFlow::Continue(()))
                .unwrap()
                .unwrap()
        })
        .collect();
    let export = s.salib_export(&outputs).unwrap();
    let set = &export.phase_sets[0];
    // No phase set of fixed phases; each run carries its own, in [0, 2 pi).
    assert!(set.phases.is_empty());
    let phi = |run: usize| set.x[run][1 + 40..].to_vec();
    assert_ne!(phi(0), phi(6 - 1));
    assert!(phi(0)
        .iter()
        .all(|p| (0.0..2.0 * std::f64::consts::PI).contains(p)));
    // AB_phases (run 4) takes only the phases from B.
    assert_eq!(set.x[4][..41], set.x[0][..41]);
    assert_eq!(set.x[4][41..], set.x[5][41..]);
    let r = s.aggregate(&outputs).unwrap();
    assert_eq!(
        r.outputs["dif_strain"].mean_of_ratios.groups[3].name,
        "phases"
    );
}
