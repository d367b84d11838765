//! Bad study definitions: every bad field is named, all at once, and nothing panics.

use serde_json::json;
use vbi_shared::study::Study;

fn fields(def: serde_json::Value) -> Vec<String> {
    match Study::from_value(&def) {
        Ok(_) => panic!("accepted {def}"),
        Err(e) => e.errors.into_iter().map(|e| e.field).collect(),
    }
}

#[test]
fn every_bad_field_is_reported_at_once() {
    let f = fields(
        json!({"name": "", "model": {"kind": "g_function", "a": [1, -2, 3],
        "groups": [[0, 5], [0], []]}, "samples": 1, "phase_sets": 0, "resamples": 1,
        "conf_level": 1.5, "outputs": ["dif_strain"]}),
    );
    for expected in [
        "name",
        "samples",
        "phase_sets",
        "resamples",
        "conf_level",
        "model.a[1]",
        "model.groups[0][1]",
        "model.groups[1][0]",
        "model.groups[2]",
        "outputs",
    ] {
        assert!(
            f.contains(&expected.to_string()),
            "{expected} missing from {f:?}"
        );
    }
}

#[test]
fn wrong_types_of_the_study_do_not_hide_those_of_its_model() {
    let e = Study::from_value(&json!({"name": "x", "samples": "many", "sampler": 3,
        "model": {"kind": "ishigami", "a": "seven", "b": 0.1}}))
    .unwrap_err();
    let mut f: Vec<&str> = e.errors.iter().map(|e| e.field.as_str()).collect();
    f.sort();
    assert_eq!(f, ["model.a", "sampler", "samples"]);
    // An enum given the wrong kind of value is taken out, so the fields after it are read.
    let sampler = e.errors.iter().find(|e| e.field == "sampler").unwrap();
    assert!(
        sampler
            .message
            .starts_with("must be one of its allowed names, as a string"),
        "{}",
        sampler.message
    );
    // A bad model with a sound study around it is reported as before.
    assert_eq!(
        fields(json!({"name": "x", "samples": 8, "model": {"kind": "ishigami", "a": "seven"}})),
        ["model.a"]
    );
}

#[test]
fn unknown_fields_and_wrong_types_name_their_path() {
    // Inside the tagged `model` the path goes on to the field itself.
    let e = Study::from_value(&json!({"name": "x", "model": {"kind": "ishigami", "c": 1},
        "samples": 8}))
    .unwrap_err();
    assert_eq!(e.errors[0].field, "model.c");
    assert!(
        e.errors[0].message.contains("unknown field `c`"),
        "{}",
        e.errors[0].message
    );
    assert_eq!(
        fields(json!({"name": "x", "model": {"kind": "ishigami"}, "samples": "many"})),
        ["samples"]
    );
    assert_eq!(
        fields(
            json!({"name": "x", "model": {"kind": "ishigami"}, "samples": 8,
            "sampler": "halton"})
        ),
        ["sampler"]
    );
    assert_eq!(
        fields(json!({"name": "x", "model": {"kind": "lorenz"}, "samples": 8})),
        ["model.kind"]
    );
    assert!(Study::from_json_str("{not json").is_err());
}

#[test]
fn studies_beyond_the_limits_are_refused_naming_the_lever() {
    let f = fields(
        json!({"name": "big", "model": {"kind": "ishigami"}, "samples": 1_000_000,
        "phase_sets": 100}),
    );
    assert_eq!(f, ["samples"]);
    let e = Study::from_value(&json!({"name": "big", "model": {"kind": "ishigami"},
        "samples": 1_000_000, "phase_sets": 100}))
    .unwrap_err();
    assert!(
        e.errors[0].message.contains("500000000 runs"),
        "{}",
        e.errors[0].message
    );
}

#[test]
fn vbi_band_and_speed_errors_are_reported_before_the_scenario_is_needed() {
    // Overlapping bands, min >= max, reserved names and a reversed speed range: reported
    // together with whatever the scenario has.
    let f = fields(
        json!({"name": "bands", "model": {"kind": "vbi", "scenario": {},
        "speed": {"min": 30, "max": 10},
        "bands": [{"name": "low", "min_hz": 0.2, "max_hz": 4.6},
                  {"name": "mid", "min_hz": 4.0, "max_hz": 10.5},
                  {"name": "speed", "min_hz": 12, "max_hz": 11}]},
        "samples": 8, "outputs": ["dif_strain", "dif_strain", "deflection"]}),
    );
    for expected in [
        "model.speed.max",
        "model.bands[1]",
        "model.bands[2].name",
        "model.bands[2].max_hz",
        "outputs[1]",
        "outputs[2]",
    ] {
        assert!(
            f.contains(&expected.to_string()),
            "{expected} missing from {f:?}"
        );
    }
}

#[test]
fn a_study_whose_slowest_crossing_takes_too_many_steps_is_refused() {
    // 62.8 m of travel at 0.1 m/s in steps of 1e-5 s: 6.3e7 steps, far over the limit.
    let def = json!({"name": "slow", "model": {"kind": "vbi",
        "scenario": {"road": {"class": "A"}, "solver": {"time_step": 1e-5}},
        "speed": {"min": 0.1, "max": 30.0},
        "bands": [{"name": "low", "min_hz": 0.2, "max_hz": 4.6}]},
        "samples": 8, "phase_sets": 1});
    let f = fields(def);
    assert_eq!(f, vec!["model.speed.min".to_string()]);
}
