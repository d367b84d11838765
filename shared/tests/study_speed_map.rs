//! Which wavelengths at which speed (docs/statistics.md §1.3): the speeds at which each band
//! excites each mode against the closed form `v ∈ [f λ_min, f λ_max] ∩ [v_min, v_max]`, and
//! the sentence that names them.

use serde_json::{json, Value};
use std::f64::consts::PI;
use vbi_shared::physics::eigen;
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
