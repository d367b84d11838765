//! Hostile and careless documents: each case reproduces a way a document could swamp or crash
//! the validator, and checks that it now gets a small, field-named answer.

use proptest::prelude::*;
use serde_json::{json, Value};
use vbi_shared::physics::cost;
use vbi_shared::scenario::{ScenarioDocument, SimulationScenario};
use vbi_shared::study::Study;
use vbi_shared::validation::{ValidationErrors, MAX_REPORTED};

fn paper_study() -> Value {
    serde_json::from_str(include_str!("../../examples/paper-table-iv.json")).unwrap()
}

fn errors(def: &Value) -> ValidationErrors {
    Study::from_value(def).unwrap_err()
}

fn fields(e: &ValidationErrors) -> Vec<&str> {
    e.errors.iter().map(|e| e.field.as_str()).collect()
}

fn overlapping(n: usize) -> Value {
    let bands: Vec<Value> = (0..n)
        .map(|i| json!({"name": format!("b{i}"), "min_hz": 0.2, "max_hz": 4.6}))
        .collect();
    let mut def = paper_study();
    def["model"]["bands"] = Value::Array(bands);
    def
}

#[test]
fn ten_thousand_overlapping_bands_get_one_error() {
    // Each pair used to be an error: 5e7 of them, and an 805 MB allocation.
    let e = errors(&overlapping(10_000));
    assert_eq!(fields(&e), ["model.bands"], "{e}");
    assert!(e.errors[0].message.contains("at most 64 bands, got 10000"));
}

#[test]
fn a_thousand_bands_get_a_small_answer() {
    let e = errors(&overlapping(1_000));
    let body = serde_json::to_string(&e).unwrap();
    assert!(body.len() < 1_000, "{} bytes", body.len());
}

#[test]
fn overlap_errors_grow_linearly_with_the_bands() {
    // n bands on one range: n - 1 overlaps (one per band after the first), not n (n - 1) / 2.
    for n in [2, 8, 32, 64] {
        let e = errors(&overlapping(n));
        let overlaps = e
            .errors
            .iter()
            .filter(|e| e.message.contains("overlaps"))
            .count();
        assert_eq!(overlaps, n - 1, "{n} bands");
    }
    // Disjoint bands in any order are not overlaps; touching edges are allowed.
    let mut def = paper_study();
    def["model"]["bands"] = json!([
        {"name": "c", "min_hz": 6.0, "max_hz": 9.0},
        {"name": "a", "min_hz": 0.3, "max_hz": 3.0},
        {"name": "b", "min_hz": 3.0, "max_hz": 6.0},
        {"name": "d", "min_hz": 2.0, "max_hz": 2.5}
    ]);
    let e = errors(&def);
    assert_eq!(fields(&e), ["model.bands[3]"], "{e}");
    assert!(e.errors[0].message.contains("model.bands[1] `a`"), "{e}");
}

#[test]
fn reports_of_many_bad_fields_are_bounded() {
    let def = json!({"name": "g", "model": {"kind": "g_function", "a": vec![-1.0; 1000]},
                     "samples": 8});
    let e = errors(&def);
    assert_eq!(e.errors.len(), MAX_REPORTED + 1);
    assert_eq!(e.errors[0].field, "model.a[0]");
}

#[test]
fn band_names_are_bounded_unique_and_counted_in_characters() {
    let mut def = paper_study();
    def["model"]["bands"] = json!([
        {"name": "é".repeat(64), "min_hz": 0.2, "max_hz": 4.6},
        {"name": "x".repeat(65), "min_hz": 4.6, "max_hz": 6.0},
        {"name": "é".repeat(64), "min_hz": 6.0, "max_hz": 8.0}
    ]);
    let e = errors(&def);
    assert_eq!(
        fields(&e),
        ["model.bands[1].name", "model.bands[2].name"],
        "{e}"
    );
    assert!(e.errors[0].message.contains("at most 64 characters"));
    assert!(e.errors[1].message.contains("names two bands"));
    // 200 two-byte characters are a valid study name; 201 are not.
    let mut def = paper_study();
    def["name"] = json!("é".repeat(200));
    assert!(Study::from_value(&def).is_ok());
    def["name"] = json!("é".repeat(201));
    assert_eq!(fields(&errors(&def)), ["name"]);
}

#[test]
fn errors_inside_the_model_keep_their_full_path() {
    let mut def = paper_study();
    def["model"]["speed"]["min"] = json!("fast");
    assert_eq!(fields(&errors(&def)), ["model.speed.min"]);
    let mut def = paper_study();
    def["model"]["bandz"] = json!([]);
    assert_eq!(fields(&errors(&def)), ["model.bandz"]);
    let mut def = paper_study();
    def["model"]["scenario"]["bridge"]["modes"] = json!("five");
    assert_eq!(fields(&errors(&def)), ["model.scenario.bridge.modes"]);
    let mut def = paper_study();
    def["model"]["kind"] = json!("vbj");
    assert_eq!(fields(&errors(&def)), ["model.kind"]);
}

#[test]
fn studies_and_the_simulator_share_one_speed_bound() {
    let mut def = paper_study();
    def["model"]["speed"]["max"] = json!(180.0);
    let e = errors(&def);
    assert_eq!(fields(&e), ["model.speed.max"], "{e}");
    assert!(e.errors[0].message.contains("(0, 150] m/s"), "{e}");
    let e = SimulationScenario::from_value(&json!({"speed": 180.0}), "").unwrap_err();
    assert_eq!(fields(&e), ["speed"]);
    assert_eq!(e.errors[0].message, def_message(180.0));
}

fn def_message(v: f64) -> String {
    format!("must be a finite number in (0, 150] m/s, got {v}")
}

fn degenerate_truck() -> Value {
    json!({"kind": "tractor_semitrailer",
        "tractor_mass": 4500.0, "trailer_mass": 31450.0,
        "tractor_pitch_inertia": 4604.0, "trailer_pitch_inertia": 16302.0,
        "axle_masses": [700.0, 1100.0, 750.0, 750.0, 750.0],
        "suspension_stiffness": [4e5, 1e6, 7.5e5, 7.5e5, 7.5e5],
        "suspension_damping": [1e3, 1e3, 1e3, 1e3, 1e3],
        "tyre_stiffness": [1.75e6, 3.5e6, 3.5e6, 3.5e6, 3.5e6],
        "tyre_damping": [1e4, 1e4, 1e4, 1e4, 1e4],
        "axle_positions": [0.0, 0.0, 1.0, 2.0, 3.0],
        "fifth_wheel_behind_tractor": 0.0, "fifth_wheel_ahead_of_trailer": 6.15})
}

#[test]
fn a_degenerate_truck_is_refused_at_parse_time_not_a_panic() {
    let e =
        SimulationScenario::from_value(&json!({"speed": 20.0, "vehicle": degenerate_truck()}), "")
            .unwrap_err();
    assert_eq!(fields(&e), ["vehicle.axle_positions"], "{e}");
    let mut def = paper_study();
    def["model"]["scenario"]["vehicle"] = degenerate_truck();
    assert_eq!(
        fields(&errors(&def)),
        ["model.scenario.vehicle.axle_positions"]
    );
    // A trailer whose axles all sit ahead of its CG leaves an axle with a negative load.
    let mut truck = degenerate_truck();
    truck["axle_positions"] = json!([-0.5, 2.5, -6.0, -5.9, -5.8]);
    truck["fifth_wheel_behind_tractor"] = json!(2.15);
    let e = ScenarioDocument::from_value(&json!({"vehicle": truck}), "").unwrap_err();
    assert_eq!(fields(&e), ["vehicle.axle_positions"], "{e}");
}

#[test]
fn duplicate_keys_are_refused_naming_the_key() {
    let text = r#"{"name": "a", "name": "b", "model": {"kind": "ishigami"}, "samples": 8}"#;
    let e = Study::from_json_str(text).unwrap_err();
    assert_eq!(fields(&e), ["name"]);
    let text = r#"{"speed": 20, "bridge": {"span": 40, "span": 400}}"#;
    let e = SimulationScenario::from_json_str(text).unwrap_err();
    assert_eq!(fields(&e), ["bridge.span"]);
    assert!(e.errors[0].message.contains("twice"));
}

#[test]
fn cost_estimates_bound_a_study_by_its_slowest_run() {
    let study = Study::from_value(&paper_study()).unwrap();
    let mut scenario = paper_study()["model"]["scenario"].clone();
    scenario["speed"] = json!(10.0);
    scenario["solver"] = json!({"time_step": 0.0});
    // The study's time step is the one for its highest speed; its longest run is at the lowest.
    let dt = {
        let mut at_max = paper_study()["model"]["scenario"].clone();
        at_max["speed"] = json!(36.0);
        cost::time_step(&SimulationScenario::from_value(&at_max, "").unwrap())
    };
    scenario["solver"] = json!({"time_step": dt});
    let slowest = SimulationScenario::from_value(&scenario, "").unwrap();
    assert_eq!(study.work_per_run(), cost::work(&slowest));
    assert_eq!(study.work(), cost::work(&slowest) * study.total_runs());
}

/// Arbitrary JSON, with keys drawn mostly from the documents' own field names.
fn any_json() -> impl Strategy<Value = Value> {
    let key = prop_oneof![
        prop::sample::select(vec![
            "name",
            "model",
            "kind",
            "vbi",
            "scenario",
            "speed",
            "min",
            "max",
            "bands",
            "min_hz",
            "max_hz",
            "samples",
            "phase_sets",
            "bridge",
            "span",
            "modes",
            "damping_ratio",
            "vehicle",
            "preset",
            "axles",
            "load",
            "offset",
            "road",
            "class",
            "gd_n0",
            "frequencies",
            "profile",
            "x",
            "r",
            "solver",
            "time_step",
            "scheme",
            "a",
            "groups",
        ])
        .prop_map(str::to_string),
        "[a-z_]{1,6}",
    ];
    let leaf = prop_oneof![
        Just(Value::Null),
        any::<bool>().prop_map(Value::Bool),
        any::<i32>().prop_map(|i| json!(i)),
        prop::num::f64::NORMAL.prop_map(|f| json!(f)),
        prop::sample::select(vec![
            "A",
            "C",
            "vbi",
            "ishigami",
            "g_function",
            "paper_table2",
            "moving_forces",
            "sprung_mass",
            "quarter_car",
            "tractor_semitrailer",
            "staggered",
            "temporal",
        ])
        .prop_map(|s| json!(s)),
    ];
    leaf.prop_recursive(4, 48, 6, move |inner| {
        prop_oneof![
            prop::collection::vec(inner.clone(), 0..6).prop_map(Value::Array),
            prop::collection::btree_map(key.clone(), inner, 0..6)
                .prop_map(|m| Value::Object(m.into_iter().collect())),
        ]
    })
}

/// Every leaf path of `v`, as JSON pointers.
fn leaves(v: &Value, at: String, out: &mut Vec<String>) {
    match v {
        Value::Object(m) if !m.is_empty() => {
            for (k, x) in m {
                leaves(x, format!("{at}/{k}"), out)
            }
        }
        Value::Array(a) if !a.is_empty() => {
            for (i, x) in a.iter().enumerate() {
                leaves(x, format!("{at}/{i}"), out)
            }
        }
        _ => out.push(at),
    }
}

fn mutate(mut doc: Value, which: prop::sample::Index, with: Value) -> Value {
    let mut paths = Vec::new();
    leaves(&doc, String::new(), &mut paths);
    let path = which.get(&paths).clone();
    if let Some(slot) = doc.pointer_mut(&path) {
        *slot = with;
    }
    doc
}

/// An error answer names fields and stays within the report bound.
fn well_formed(e: &ValidationErrors) -> bool {
    !e.errors.is_empty() && e.errors.len() <= MAX_REPORTED + 1
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 64, ..ProptestConfig::default() })]

    #[test]
    fn any_json_is_a_study_or_field_errors(v in any_json()) {
        if let Err(e) = Study::from_value(&v) {
            prop_assert!(well_formed(&e), "{e}");
        }
        if let Err(e) = ScenarioDocument::from_value(&v, "") {
            prop_assert!(well_formed(&e), "{e}");
        }
    }

    #[test]
    fn mutated_studies_are_studies_or_field_errors(which in any::<prop::sample::Index>(), with in any_json()) {
        let doc = mutate(paper_study(), which, with);
        if let Err(e) = Study::from_value(&doc) {
            prop_assert!(well_formed(&e), "{e}");
        }
    }

    #[test]
    fn mutated_scenarios_are_scenarios_or_field_errors(which in any::<prop::sample::Index>(), with in any_json()) {
        let base: Value =
            serde_json::from_str(include_str!("../../examples/scenario-pirton-lane.json")).unwrap();
        let doc = mutate(base, which, with);
        match SimulationScenario::from_value(&doc, "") {
            Ok(s) => prop_assert!(cost::steps(&s) >= 1),
            Err(e) => prop_assert!(well_formed(&e), "{e}"),
        }
    }

    #[test]
    fn any_text_parses_or_is_an_error(text in "[{}\\[\\]\":,a-z0-9 .-]{0,64}") {
        if let Err(e) = Study::from_json_str(&text) {
            prop_assert!(well_formed(&e), "{e}");
        }
    }
}

#[test]
fn counts_at_the_edge_of_u32_are_refused_by_name_not_overflowed() {
    let mut def = paper_study();
    def["samples"] = json!(u32::MAX);
    def["phase_sets"] = json!(u32::MAX);
    let e = errors(&def);
    assert!(fields(&e).contains(&"samples"), "{e}");
}
