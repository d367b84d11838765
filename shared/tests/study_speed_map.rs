//! Which wavelengths at which speed (docs/statistics.md §1.3, §1.4): the speeds at which each
//! band excites each mode against the closed form `v ∈ [f λ_min, f λ_max] ∩ [v_min, v_max]`,
//! the sentence that names them, and the speed map's indices at one speed against a study of
//! that speed alone.

use serde_json::{json, Value};
use std::f64::consts::PI;
use std::ops::ControlFlow;
use vbi_shared::batch::BatchOutput;
use vbi_shared::physics::eigen;
use vbi_shared::plot;
use vbi_shared::scenario::ScenarioDocument;
use vbi_shared::study::{Study, StudyResults};

/// The paper's bridge (L = 40 m, EI = 1.26e11 N m², m = 12 000 kg/m) and truck on a spatial
/// class A road, as `examples/paper-wavelengths.json`.
fn paper_scenario(frequencies: u32, modes: u32) -> Value {
    json!({"bridge": {"span": 40.0, "mass_per_length": 12000.0, "flexural_rigidity": 1.26e11,
                      "damping_ratio": 0.02, "modes": modes},
           "vehicle": {"preset": "paper_table2"},
           "road": {"class": "A", "formulation": "spatial", "spatial_frequency_min": 0.0025,
                    "spatial_frequency_max": 2.0025, "frequencies": frequencies,
                    "envelope_length": 0.24},
           "approach": 10.0, "solver": {"scheme": "coupled"}})
}

fn study(def: &Value) -> Study {
    Study::from_value(def).unwrap_or_else(|e| panic!("{e}"))
}

/// Every batch of `s` in plan order (or reversed), `rows` base rows each.
fn run(s: &Study, rows: u32, reverse: bool) -> Vec<BatchOutput> {
    let mut plan = s.plan(rows);
    if reverse {
        plan.reverse();
    }
    plan.iter()
        .map(|b| {
            s.evaluate(b, &mut |_| ControlFlow::Continue(()))
                .unwrap()
                .unwrap()
        })
        .collect()
}

/// A damped sprung mass (2.65 Hz) on the paper's bridge with three modes, on a spatial road of
/// 200 harmonics (wavelengths 100 / m m), octave bands 2-32 m, 15-30 m/s.
fn mapped(speed_map: Value) -> Value {
    let mut scenario = paper_scenario(200, 3);
    scenario["vehicle"] =
        json!({"kind": "sprung_mass", "mass": 5750.0, "stiffness": 1595000.0, "damping": 5000.0});
    scenario["road"]["spatial_frequency_min"] = json!(0.01);
    scenario["road"]["spatial_frequency_max"] = json!(2.01);
    scenario["solver"] = json!({"time_step": 0.002});
    let mut def = json!({"name": "map", "model": {"kind": "vbi", "scenario": scenario,
        "speed": {"min": 15.0, "max": 30.0},
        "bands": {"scan": {"unit": "wavelength", "min": 2.0, "max": 32.0, "per_octave": 1}}},
        "samples": 4, "phase_sets": 2, "seed": 11, "resamples": 20});
    if !speed_map.is_null() {
        def["model"]["speed_map"] = speed_map;
    }
    def
}

#[test]
fn the_map_at_each_speed_is_the_study_of_that_speed_alone_bit_for_bit() {
    let def = mapped(json!({"count": 3}));
    let s = study(&def);
    // The headline study's 2 phase sets, then 2 per speed; every part has the same row layout.
    let alone = study(&mapped(Value::Null));
    assert_eq!(s.plan_phase_sets(), 8);
    assert_eq!(s.runs_per_row(), alone.runs_per_row());
    assert_eq!(s.total_runs(), 4 * alone.total_runs());
    let results = s.aggregate(&run(&s, 3, false)).unwrap();
    assert!(!results.partial);
    assert_eq!(results.phase_sets_complete, (0..8).collect::<Vec<u32>>());
    // Any order, any batch size: the same document.
    assert_eq!(results, s.aggregate(&run(&s, 1, true)).unwrap());
    // The headline indices are those of the study without a map.
    let headline = alone.aggregate(&run(&alone, 4, false)).unwrap();
    assert_eq!(results.outputs, headline.outputs);
    assert_eq!(results.groups, headline.groups);
    let map = results.speed_map.as_ref().unwrap();
    let speeds: Vec<f64> = map.speeds.iter().map(|p| p.speed).collect();
    assert_eq!(speeds, [15.0, 22.5, 30.0]);
    for point in &map.speeds {
        // The study of that one speed, written out by hand.
        let mut one = mapped(Value::Null);
        one["model"]["speed"] = json!({"min": point.speed, "max": point.speed});
        let one = study(&one);
        let reference = one.aggregate(&run(&one, 2, false)).unwrap();
        assert_eq!(point.outputs, reference.outputs, "at {} m/s", point.speed);
        assert_eq!(point.runs_completed, reference.runs_completed);
        let o = &point.outputs["dif_displacement"];
        assert_eq!(
            o.mean_of_ratios.groups[0].ST, 0.0,
            "one speed explains nothing"
        );
        assert!(o.mean_of_ratios.groups[1..].iter().any(|g| g.ST > 0.01));
    }
    // The table: 3 speeds x 3 outputs x (4 bands + rest).
    let rows = map.rows();
    assert_eq!(rows.len(), 3 * 3 * (results.groups.len() - 1));
    let cell = rows
        .iter()
        .find(|r| r.speed == 30.0 && r.output == "dif_strain" && r.group == "8-16 m")
        .unwrap();
    let g = map.speeds[2].outputs["dif_strain"]
        .mean_of_ratios
        .groups
        .iter()
        .find(|g| g.name == "8-16 m")
        .unwrap();
    assert_eq!((cell.S1, cell.ST, cell.ST_conf), (g.S1, g.ST, g.ST_conf));
    // Partial: only the headline study's batches in, every speed still missing.
    let plan = s.plan(4);
    let first: Vec<BatchOutput> = plan[..2]
        .iter()
        .map(|b| {
            s.evaluate(b, &mut |_| ControlFlow::Continue(()))
                .unwrap()
                .unwrap()
        })
        .collect();
    let partial = s.aggregate(&first).unwrap();
    assert!(partial.partial && partial.outputs == headline.outputs);
    assert!(partial
        .speed_map
        .unwrap()
        .speeds
        .iter()
        .all(|p| p.partial && p.outputs.is_empty()));
}

/// The value of attribute `name` in an element's text.
fn attribute<'a>(element: &'a str, name: &str) -> &'a str {
    let start = element.find(&format!(" {name}=\"")).unwrap() + name.len() + 3;
    let len = element[start..].find('"').unwrap();
    &element[start..start + len]
}

#[test]
fn the_heat_maps_cells_are_the_maps_indices() {
    let s = study(&mapped(json!({"speeds": [15.0, 20.0, 30.0]})));
    let results = s.aggregate(&run(&s, 4, false)).unwrap();
    assert_eq!(
        plot::heat_map_names(&results),
        [
            "speed_map_dif_displacement",
            "speed_map_dif_strain",
            "speed_map_normalized_acceleration"
        ]
    );
    let map = results.speed_map.as_ref().unwrap();
    let svg = plot::heat_map_svg(&results, "speed_map_dif_strain")
        .unwrap()
        .unwrap();
    assert!(svg.starts_with("<svg") && svg.ends_with("</svg>"));
    let cells: Vec<&str> = svg.split("<rect class=\"cell\"").skip(1).collect();
    // Two panels (ST, S1) x 3 speeds x 4 bands.
    assert_eq!(cells.len(), 2 * 3 * 4);
    for cell in cells {
        assert_eq!(attribute(cell, "data-output"), "dif_strain");
        let speed: f64 = attribute(cell, "data-speed").parse().unwrap();
        let band = attribute(cell, "data-band");
        let value: f64 = attribute(cell, "data-value").parse().unwrap();
        let point = map.speeds.iter().find(|p| p.speed == speed).unwrap();
        let g = point.outputs["dif_strain"]
            .mean_of_ratios
            .groups
            .iter()
            .find(|g| g.name == band)
            .unwrap();
        let expected = match attribute(cell, "data-index") {
            "ST" => g.ST,
            "S1" => g.S1,
            other => panic!("index {other}"),
        };
        assert_eq!(value, expected, "{band} at {speed} m/s");
    }
    // The lines of the modes the bands excite: the sprung mass's bounce (2.65 Hz) and the
    // bridge's first mode (3.18 Hz), each drawn in both panels and labelled once.
    let bounce = 2.65f64;
    assert!(
        svg.contains(&format!("bounce {bounce} Hz")),
        "no bounce label"
    );
    assert!(svg.contains("bridge mode 1 3.18 Hz"));
    assert!(svg.matches("<polyline class=\"mode\"").count() >= 4);
    // No map, no heat map.
    let plain = study(&mapped(Value::Null));
    assert!(plot::heat_map_names(&plain.aggregate(&[]).unwrap()).is_empty());
}

#[test]
fn bad_speed_maps_name_their_fields() {
    let fields = |def: &Value| -> Vec<String> {
        Study::from_value(def)
            .err()
            .unwrap_or_else(|| panic!("accepted: {def}"))
            .errors
            .into_iter()
            .map(|e| e.field)
            .collect()
    };
    assert_eq!(
        fields(&mapped(json!({"speeds": [14.0, 20.0, 20.0]}))),
        ["model.speed_map.speeds[0]", "model.speed_map.speeds[2]"]
    );
    assert_eq!(
        fields(&mapped(json!({"count": 0}))),
        ["model.speed_map.count"]
    );
    assert_eq!(fields(&mapped(json!({}))), ["model.speed_map"]);
    assert_eq!(
        fields(&mapped(json!({"every": 2}))),
        ["model.speed_map.every"]
    );
    let mut variants = mapped(json!({"count": 2}));
    variants["model"]["variants"] = json!({"road.class": ["A", "B"]});
    assert_eq!(fields(&variants), ["model.speed_map"]);
    // Listed speeds are taken as given.
    let s = study(&mapped(json!({"speeds": [15.0, 30.0]})));
    assert_eq!(s.plan_phase_sets(), 6);
}

#[test]
fn each_band_excites_each_mode_at_the_speeds_of_the_closed_form() {
    let scenario = paper_scenario(800, 5);
    let def = json!({"name": "w", "model": {"kind": "vbi", "scenario": scenario,
        "speed": {"min": 10.0, "max": 36.0},
        "bands": {"scan": {"unit": "wavelength", "min": 0.5, "max": 100.0, "per_octave": 1}}},
        "samples": 4, "seed": 1});
    let results = study(&def).aggregate(&[]).unwrap();
    // The modes: the vehicle's from its eigen-analysis, the bridge's in closed form
    // f_n = n^2 pi / (2 L^2) sqrt(EI / m).
    let parsed = ScenarioDocument::from_value(&scenario, "")
        .unwrap()
        .scenario;
    let report = eigen::report(&parsed);
    let mut modes: Vec<(String, f64)> = report
        .vehicle
        .modes
        .iter()
        .map(|m| (m.dominant_dof.clone(), m.frequency_hz))
        .collect();
    for n in 1..=5 {
        let f = (n * n) as f64 * PI / (2.0 * 40.0f64.powi(2)) * (1.26e11f64 / 12000.0).sqrt();
        modes.push((format!("bridge {n}"), f));
    }
    let mut seen = 0;
    for g in results
        .groups
        .iter()
        .filter(|g| g.min_wavelength_m.is_some())
    {
        let (a, b) = (g.min_wavelength_m.unwrap(), g.max_wavelength_m.unwrap());
        let expected: Vec<(f64, f64, f64)> = modes
            .iter()
            .filter_map(|&(_, f)| {
                let (lo, hi) = ((f * a).max(10.0), (f * b).min(36.0));
                (lo < hi).then_some((f, lo, hi))
            })
            .collect();
        let c = g.coverage.as_ref().unwrap();
        assert_eq!(c.mode_speeds.len(), expected.len(), "{}", g.name);
        for (m, (f, lo, hi)) in c.mode_speeds.iter().zip(&expected) {
            assert!((m.frequency_hz - f).abs() < 1e-9 * f, "{}: {m:?}", g.name);
            assert!((m.min_speed - lo).abs() < 1e-9 * lo, "{}: {m:?}", g.name);
            assert!((m.max_speed - hi).abs() < 1e-9 * hi, "{}: {m:?}", g.name);
            // The sentence names every mode the closed form gives, once.
            let text = c.explanation.as_deref().unwrap();
            assert!(text.contains(&format!("{} ", m.name)), "{text}");
        }
        let text = c.explanation.as_deref().unwrap();
        assert_eq!(text.matches(" Hz ").count(), expected.len(), "{text}");
        seen += expected.len();
    }
    assert!(seen > 10, "the truck and bridge modes meet the bands");
    // The band the review asked about: the truck's bounce and pitch, then the bridge's first
    // mode at the top speeds.
    let band = results.groups.iter().find(|g| g.name == "8-16 m").unwrap();
    assert_eq!(
        band.coverage.as_ref().unwrap().explanation.as_deref(),
        Some(
            "8-16 m: body bounce 1.41 Hz from 11.3 to 22.6 m/s, pitch 1.59 Hz from 12.7 to 25.4 \
             m/s and bridge mode 1 3.18 Hz from 25.4 to 36 m/s."
        )
    );
}

#[test]
fn a_temporal_band_excites_the_modes_inside_it_at_every_speed() {
    let mut scenario = paper_scenario(800, 3);
    scenario["road"] = json!({"class": "A"});
    let def = json!({"name": "t", "model": {"kind": "vbi", "scenario": scenario,
        "speed": {"min": 20.0, "max": 30.0},
        "bands": [{"name": "low", "min_hz": 0.2, "max_hz": 4.6}]},
        "samples": 4, "seed": 1});
    let results: StudyResults = study(&def).aggregate(&[]).unwrap();
    let c = results.groups[1].coverage.as_ref().unwrap();
    let names: Vec<&str> = c.mode_speeds.iter().map(|m| m.name.as_str()).collect();
    assert_eq!(
        names,
        ["body bounce", "pitch", "trailer pitch", "bridge mode 1"]
    );
    for m in &c.mode_speeds {
        assert_eq!((m.min_speed, m.max_speed), (20.0, 30.0));
        assert!((m.max_wavelength_m - 30.0 / m.frequency_hz).abs() < 1e-12);
    }
    assert!(c
        .explanation
        .as_deref()
        .unwrap()
        .contains("body bounce 1.41 Hz at every speed (wavelengths 14.2 to 21.3 m)"));
}
