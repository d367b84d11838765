use super::*;
use serde_json::json;

fn parse(v: serde_json::Value, prefix: &str) -> Result<ScenarioDocument, ValidationErrors> {
    ScenarioDocument::from_value(&v, prefix)
}

#[test]
fn empty_document_is_the_papers_example_with_converged_modes() {
    let d = ScenarioDocument::from_json_str("{}").unwrap();
    let s = &d.scenario;
    assert_eq!(s.bridge(), &BridgeSpec::default());
    assert_eq!(s.bridge().span(), 40.0);
    // The paper's bridge, with the 10 modes that converge every output (docs/physics.md §5.1).
    assert_eq!(s.bridge().damping_ratios(), [0.02; 10]);
    assert!(s.bridge().static_correction());
    assert_eq!(
        s.vehicle(),
        &VehicleSpec::preset(VehiclePreset::PaperTable2).unwrap()
    );
    assert!(s.vehicle().note().unwrap().contains("31 730"));
    assert_eq!(s.road(), &RoadSpec::Smooth);
    assert_eq!(d.speed, None);
    assert_eq!(s.approach(), 10.0);
    assert_eq!(s.solver().scheme(), Scheme::Coupled);
}

#[test]
fn unknown_field_is_named() {
    let e = parse(json!({"bridge": {"spann": 40}}), "model.scenario").unwrap_err();
    assert_eq!(e.errors[0].field, "model.scenario.bridge.spann");
    assert!(e.errors[0].message.contains("unknown field"), "{e}");
    let e = parse(
        json!({"vehicle": {"kind": "sprung_mass", "mass": 1.0, "stiffnes": 1.0}}),
        "",
    )
    .unwrap_err();
    assert_eq!(e.errors[0].field, "vehicle.stiffnes");
}

#[test]
fn wrong_type_is_named() {
    let e = parse(json!({"road": {"class": "A", "frequencies": "many"}}), "").unwrap_err();
    assert_eq!(e.errors[0].field, "road.frequencies");
    let e = parse(
        json!({"vehicle": {"kind": "moving_forces", "axles": [{"load": 1e5, "offset": "x"}]}}),
        "",
    )
    .unwrap_err();
    assert_eq!(e.errors[0].field, "vehicle.axles[0].offset");
    let e = parse(json!({"road": {"class": "Z"}}), "").unwrap_err();
    assert_eq!(e.errors[0].field, "road.class");
    let e = parse(json!({"bridge": {"static_correction": "yes"}}), "").unwrap_err();
    assert_eq!(e.errors[0].field, "bridge.static_correction");
}

#[test]
fn every_out_of_range_value_is_reported_with_its_range() {
    let e = parse(
        json!({
            "bridge": {"span": -1.0, "modes": 0},
            "speed": 0.0,
            "road": {"class": "A", "omega_min": 10.0, "omega_max": 5.0},
            "solver": {"time_step": 1.0}
        }),
        "model.scenario",
    )
    .unwrap_err();
    let fields: Vec<&str> = e.errors.iter().map(|e| e.field.as_str()).collect();
    for f in [
        "model.scenario.bridge.span",
        "model.scenario.bridge.modes",
        "model.scenario.speed",
        "model.scenario.road.omega_max",
        "model.scenario.solver.time_step",
    ] {
        assert!(fields.contains(&f), "{f} missing from {fields:?}");
    }
    assert!(e.to_string().contains("[1, 500] m"), "{e}");
}

#[test]
fn vehicle_kind_and_road_choice_are_checked() {
    let e = parse(json!({"vehicle": {"kind": "bicycle"}}), "").unwrap_err();
    assert_eq!(e.errors[0].field, "vehicle.kind");
    let e = parse(json!({"road": {"waviness": 2}}), "").unwrap_err();
    assert_eq!(e.errors[0].field, "road");
    let e = parse(
        json!({"road": {"profile": {"x": [0.0, 1.0, 1.0], "r": [0.0, 0.0]}}}),
        "",
    )
    .unwrap_err();
    let fields: Vec<&str> = e.errors.iter().map(|e| e.field.as_str()).collect();
    assert_eq!(fields, ["road.profile.r", "road.profile.x[2]"]);
}

#[test]
fn the_road_class_is_resolved_at_parse_time() {
    let d = parse(
        json!({"road": {"class": "C", "seed": 7}, "speed": 20.0,
               "solver": {"scheme": "staggered", "time_step": 0.001}}),
        "",
    )
    .unwrap();
    let RoadSpec::Random(r) = d.scenario.road() else {
        panic!("a random road")
    };
    assert_eq!(r.gd_n0(), 256e-6);
    assert_eq!(r.seed(), 7);
    assert_eq!(r.grid(), (1.74, 75.54));
    assert_eq!(RoadClass::H.gd_n0(), 262144e-6);
    assert_eq!(
        d.scenario.solver().scheme(),
        Scheme::Staggered {
            iterations: 1,
            tolerance: 1e-9
        }
    );
    assert_eq!(d.speed.map(Speed::get), Some(20.0));
}

#[test]
fn a_simulation_needs_a_speed() {
    let e = SimulationScenario::from_value(&json!({}), "").unwrap_err();
    assert_eq!(e.errors[0].field, "speed");
    assert!(e.errors[0].message.contains("(0, 150] m/s"), "{e}");
}

#[test]
fn a_degenerate_tractor_semitrailer_is_refused_naming_the_field() {
    let mut truck = json!({"kind": "tractor_semitrailer",
        "tractor_mass": 4500.0, "trailer_mass": 31450.0,
        "tractor_pitch_inertia": 4604.0, "trailer_pitch_inertia": 16302.0,
        "axle_masses": [700.0, 1100.0, 750.0, 750.0, 750.0],
        "suspension_stiffness": [4e5, 1e6, 7.5e5, 7.5e5, 7.5e5],
        "suspension_damping": [1e3, 1e3, 1e3, 1e3, 1e3],
        "tyre_stiffness": [1.75e6, 3.5e6, 3.5e6, 3.5e6, 3.5e6],
        "tyre_damping": [1e4, 1e4, 1e4, 1e4, 1e4],
        "axle_positions": [-0.5, 2.5, 1.8, 2.9, 4.0],
        "fifth_wheel_behind_tractor": 2.15, "fifth_wheel_ahead_of_trailer": 6.15});
    let published = parse(json!({"vehicle": truck}), "").unwrap();
    assert_eq!(
        published.scenario.vehicle(),
        &VehicleSpec::preset(VehiclePreset::TractorSemitrailer5axle).unwrap()
    );
    truck["axle_positions"] = json!([0.0, 0.0, 1.0, 2.0, 3.0]);
    truck["fifth_wheel_behind_tractor"] = json!(0.0);
    let e = parse(json!({"vehicle": truck, "speed": 20.0}), "model.scenario").unwrap_err();
    assert_eq!(e.errors.len(), 1, "{e}");
    assert_eq!(e.errors[0].field, "model.scenario.vehicle.axle_positions");
    assert!(e.errors[0].message.contains("singular"), "{e}");
}
