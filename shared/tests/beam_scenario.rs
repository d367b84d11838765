//! The beam bridge's scenario members (docs/physics.md §1.1): defaults, and errors that name the
//! field and its allowed range.

use serde_json::{json, Value};
use vbi_shared::physics::eigen;
use vbi_shared::scenario::{ScenarioDocument, Support};

fn errors(bridge: Value) -> Vec<(String, String)> {
    let e = ScenarioDocument::from_value(&json!({ "bridge": bridge }), "").unwrap_err();
    e.errors
        .iter()
        .map(|e| (e.field.clone(), e.message.clone()))
        .collect()
}

fn has(errors: &[(String, String)], field: &str, words: &str) -> bool {
    errors.iter().any(|(f, m)| f == field && m.contains(words))
}

#[test]
fn a_beam_bridge_defaults_to_pinned_supports_and_twenty_elements_a_span() {
    let doc = ScenarioDocument::from_value(
        &json!({"bridge": {"kind": "beam", "spans": [30.0, 40.0, 30.0]}}),
        "",
    )
    .unwrap();
    let bridge = doc.scenario.bridge();
    let beam = bridge.beam().expect("a beam");
    assert_eq!(bridge.span(), 100.0);
    assert_eq!(beam.supports(), [Support::Pinned; 4]);
    assert_eq!(beam.elements_per_span(), 20);
    assert_eq!(bridge.modes(), 10);
    // The simply supported span is read as before.
    let plain = ScenarioDocument::from_value(&json!({"bridge": {"span": 30.0}}), "").unwrap();
    assert!(plain.scenario.bridge().beam().is_none());
}

#[test]
fn bad_beam_members_are_errors_naming_field_and_range() {
    let e = errors(json!({"kind": "beam", "spans": [30.0, 0.5], "span": 40.0,
        "supports": ["pinned", "clamped", "pinned", "roller"], "elements_per_span": 7,
        "segments": [{"from": 10.0, "to": 5.0, "flexural_rigidity": 1.0}],
        "damage": [{"from": 0.0, "to": 3.0, "stiffness_loss": 1.5}]}));
    assert!(has(&e, "bridge.spans[1]", "[1, 500] m"), "{e:?}");
    assert!(has(&e, "bridge.span", "must be absent"), "{e:?}");
    assert!(
        has(
            &e,
            "bridge.supports",
            "one support per span end (3 for 2 spans)"
        ),
        "{e:?}"
    );
    assert!(
        has(&e, "bridge.supports[1]", "\"pinned\" or \"roller\""),
        "{e:?}"
    );
    assert!(has(&e, "bridge.elements_per_span", "must be even"), "{e:?}");
    assert!(has(&e, "bridge.segments[0]", "0 <= from < to"), "{e:?}");
    assert!(
        has(
            &e,
            "bridge.segments[0].flexural_rigidity",
            "[1000000, 100000000000000]"
        ),
        "{e:?}"
    );
    assert!(
        has(&e, "bridge.damage[0].stiffness_loss", "[0, 0.95]"),
        "{e:?}"
    );
    let e = errors(json!({"kind": "beam", "spans": [], "modes": 10}));
    assert!(has(&e, "bridge.spans", "[1, 10] entries"), "{e:?}");
    let e = errors(json!({"kind": "beam", "spans": [20.0, 20.0, 20.0], "elements_per_span": 200}));
    assert!(
        has(&e, "bridge.elements_per_span", "more than 400"),
        "{e:?}"
    );
    let e = errors(json!({"kind": "beam", "spans": [20.0], "elements_per_span": 4, "modes": 4}));
    assert!(has(&e, "bridge.modes", "at most 3"), "{e:?}");
    // Beam members on the simply supported span are refused, not ignored.
    let e = errors(json!({"span": 30.0, "spans": [30.0]}));
    assert!(has(&e, "bridge.spans", "\"kind\": \"beam\""), "{e:?}");
    let e = errors(json!({"kind": "arch"}));
    assert!(e.iter().any(|(f, _)| f.starts_with("bridge")), "{e:?}");
}

#[test]
fn eigen_lists_a_beam_bridges_mode_shapes() {
    let doc = ScenarioDocument::from_value(
        &json!({"bridge": {"kind": "beam", "spans": [20.0, 20.0], "modes": 2,
                           "elements_per_span": 10}}),
        "",
    )
    .unwrap();
    let modes = eigen::beam_modes(&doc.scenario).expect("a beam's modes");
    assert_eq!(modes.len(), 2);
    // Two equal spans: mode 1 antisymmetric (one span's sine), mode 2 symmetric.
    let (m1, m2) = (&modes[0], &modes[1]);
    assert_eq!(m1.x.len(), 21);
    assert!((m1.x[20] - 40.0).abs() < 1e-12);
    for i in 0..=20 {
        assert!((m1.shape[i] + m1.shape[20 - i]).abs() < 1e-9);
        assert!((m2.shape[i] - m2.shape[20 - i]).abs() < 1e-9);
    }
    assert!((m1.shape[5] - 1.0).abs() < 1e-9);
    let report = eigen::report(&doc.scenario);
    assert!((report.bridge.frequencies_hz[0] - m1.frequency_hz).abs() < 1e-12);
    let plain = ScenarioDocument::from_value(&json!({}), "").unwrap();
    assert!(eigen::beam_modes(&plain.scenario).is_none());
}
