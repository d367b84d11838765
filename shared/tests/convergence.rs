//! docs/physics.md §8: the convergence check flags what a finer model would change, and only that.

use serde_json::{json, Value};
use vbi_shared::convergence::{check_scenario, check_study, CheckSettings, Refinement};

/// The finite-element peer's case: a 5 750 kg sprung mass on Pirton Lane at 30 m/s, 5 modes.
fn sprung_mass(correction: bool) -> Value {
    json!({
        "bridge": {"modes": 5, "static_correction": correction},
        "vehicle": {"kind": "sprung_mass", "mass": 5750.0, "stiffness": 1.595e6, "damping": 0.0},
        "speed": 30.0
    })
}

fn flagged(report: &vbi_shared::convergence::ConvergenceReport, output: &str) -> Vec<Refinement> {
    report
        .warnings
        .iter()
        .filter(|w| w.output == output)
        .map(|w| w.refinement)
        .collect()
}

#[test]
fn the_check_flags_the_plain_five_mode_strain_and_passes_the_corrected_one() {
    let plain = check_scenario(&sprung_mass(false), CheckSettings::default()).unwrap();
    // 5 against 10 modes moves the plain strain DIF by about 2 % (1.019 -> 0.996; the
    // converged value, 0.963, is 5 % below the 5-mode one).
    assert_eq!(flagged(&plain, "dif_strain"), vec![Refinement::Modes]);
    let strain = plain
        .changes
        .iter()
        .find(|c| c.output == "dif_strain" && c.refinement == Refinement::Modes)
        .unwrap();
    assert!(strain.relative_change > 0.01, "{strain:?}");
    assert!(plain.warnings[0].advice.contains("bridge.modes"));
    let corrected = check_scenario(&sprung_mass(true), CheckSettings::default()).unwrap();
    assert!(
        flagged(&corrected, "dif_strain").is_empty(),
        "{corrected:?}"
    );
    assert!(flagged(&corrected, "dif_displacement").is_empty());
}

#[test]
fn the_check_is_deterministic_and_checks_the_road_grid_of_random_roads() {
    let doc = json!({
        "bridge": {"modes": 5},
        "road": {"class": "A", "seed": 7, "frequencies": 200},
        "speed": 20.0
    });
    let a = check_scenario(&doc, CheckSettings::default()).unwrap();
    let b = check_scenario(&doc, CheckSettings::default()).unwrap();
    assert_eq!(a, b);
    let harmonics: Vec<_> = a
        .changes
        .iter()
        .filter(|c| c.refinement == Refinement::Harmonics)
        .collect();
    assert_eq!(harmonics.len(), 3);
    for c in harmonics {
        assert_eq!((c.from, c.to), (200.0, 400.0));
        assert!(c.standard_error.unwrap() > 0.0);
    }
    // 1 base run, one per refinement of modes and time step, 32 roads of its own at each grid.
    assert_eq!(a.runs, 3 + 2 * 32);
}

#[test]
fn a_study_check_runs_its_pilot_rows_under_every_refinement() {
    let doc = json!({
        "name": "pilot check",
        "model": {
            "kind": "vbi",
            "scenario": {"bridge": {"modes": 5, "static_correction": false},
                         "road": {"class": "A", "frequencies": 60}},
            "speed": {"min": 20.0, "max": 30.0},
            "bands": [{"name": "low", "min_hz": 0.2, "max_hz": 4.6},
                      {"name": "high", "min_hz": 4.6, "max_hz": 12.5}]
        },
        "samples": 8,
        "phase_sets": 1,
        "outputs": ["dif_strain"],
        "seed": 1
    });
    let settings = CheckSettings {
        threshold: 0.01,
        pilot_rows: 1,
    };
    let report = check_study(&doc, settings).unwrap();
    assert_eq!(report, check_study(&doc, settings).unwrap());
    let refinements: Vec<_> = report.changes.iter().map(|c| c.refinement).collect();
    assert_eq!(
        refinements,
        [
            Refinement::Modes,
            Refinement::TimeStep,
            Refinement::Harmonics
        ]
    );
    // A row of a two-band study is A, B and one mix per group (speed, low, high): 5 runs, at
    // the base and with twice the modes and half the time step; the harmonics on 32
    // independent roads at each grid.
    assert_eq!(report.runs, 3 * 5 + 2 * 32);
    // The plain 5-mode strain of the truck moves by more than 1 % with 10 modes.
    assert_eq!(flagged(&report, "dif_strain")[0], Refinement::Modes);
    assert!(report.warnings[0]
        .advice
        .contains("model.scenario.bridge.modes"));
}

#[test]
fn the_default_scenario_converges_at_the_papers_slowest_and_fastest_speeds() {
    // Every field at its default (the paper's bridge and truck, smooth road, 10 corrected
    // modes): no output moves by more than 1 % under any refinement.
    for speed in [10.0, 36.0] {
        let report = check_scenario(&json!({"speed": speed}), CheckSettings::default()).unwrap();
        assert!(report.converged, "at {speed} m/s: {:?}", report.warnings);
        assert!(!report.changes.is_empty());
    }
}
