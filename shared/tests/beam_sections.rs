//! Outputs at a beam bridge's sections (docs/physics.md §5.2): the default sections, the
//! document's errors naming field and range, and study outputs named `<output>@<section>`.

use serde_json::{json, Value};
use std::ops::ControlFlow;
use vbi_shared::scenario::ScenarioDocument;
use vbi_shared::study::{BatchSizing, Study};

fn sections(bridge: Value) -> Vec<(String, f64, bool)> {
    let doc = ScenarioDocument::from_value(&json!({ "bridge": bridge }), "").unwrap();
    let beam = doc.scenario.bridge().beam().expect("a beam").clone();
    beam.sections()
        .iter()
        .map(|s| (s.name.clone(), s.x, s.held))
        .collect()
}

fn errors(
    value: Result<impl std::fmt::Debug, vbi_shared::validation::ValidationErrors>,
) -> Vec<(String, String)> {
    value
        .unwrap_err()
        .errors
        .iter()
        .map(|e| (e.field.clone(), e.message.clone()))
        .collect()
}

fn has(errors: &[(String, String)], field: &str, words: &str) -> bool {
    errors.iter().any(|(f, m)| f == field && m.contains(words))
}

#[test]
fn a_beam_reports_every_mid_span_and_every_interior_support_by_default() {
    let s = sections(json!({"kind": "beam", "spans": [30.0, 40.0, 30.0]}));
    let want = [
        ("mid_span_1", 15.0, false),
        ("mid_span_2", 50.0, false),
        ("mid_span_3", 85.0, false),
        ("support_1", 30.0, true),
        ("support_2", 70.0, true),
    ];
    assert_eq!(s.len(), want.len());
    for ((name, x, held), (wn, wx, wh)) in s.iter().zip(want) {
        assert_eq!((name.as_str(), *held), (wn, wh));
        assert!((x - wx).abs() < 1e-12, "{name} at {x}");
    }
    // Named sections on nodes, an abutment among them.
    let s = sections(
        json!({"kind": "beam", "spans": [20.0, 20.0], "elements_per_span": 10,
        "sections": [{"name": "quarter", "x": 6.0}, {"name": "abutment", "x": 0.0}]}),
    );
    assert_eq!(s.len(), 2);
    assert_eq!((s[0].0.as_str(), s[0].2), ("quarter", false));
    assert!((s[0].1 - 6.0).abs() < 1e-12);
    assert!(s[1].2, "an abutment holds its deflection");
}

#[test]
fn bad_sections_are_errors_naming_field_and_range() {
    let doc = |bridge: Value| ScenarioDocument::from_value(&json!({ "bridge": bridge }), "");
    let e = errors(doc(
        json!({"kind": "beam", "spans": [20.0, 20.0], "elements_per_span": 10,
        "sections": [{"name": "Mid Span", "x": 10.0}, {"name": "a", "x": 7.0},
                     {"name": "a", "x": 8.0}, {"name": "b", "x": 41.0}]}),
    ));
    assert!(
        has(&e, "bridge.sections[0].name", "a-z, 0-9 and _"),
        "{e:?}"
    );
    assert!(
        has(&e, "bridge.sections[1].x", "nearest nodes are 6 m and 8 m"),
        "{e:?}"
    );
    assert!(has(&e, "bridge.sections[2].name", "given twice"), "{e:?}");
    assert!(has(&e, "bridge.sections[3].x", "[0, 40] m"), "{e:?}");
    let e = errors(doc(
        json!({"span": 30.0, "sections": [{"name": "a", "x": 1.0}]}),
    ));
    assert!(
        has(&e, "bridge.sections", "belongs to a beam bridge"),
        "{e:?}"
    );
    let e = errors(doc(
        json!({"kind": "beam", "spans": [20.0], "sections": []}),
    ));
    assert!(has(&e, "bridge.sections", "[1, 50] sections"), "{e:?}");
}

/// A small study of a two-span beam with `outputs`.
fn two_span_study(outputs: Value) -> Value {
    json!({"name": "two spans", "model": {"kind": "vbi",
        "scenario": {"bridge": {"kind": "beam", "spans": [20.0, 20.0], "modes": 4,
                                "elements_per_span": 8},
                     "road": {"class": "B", "frequencies": 16}},
        "speed": {"min": 15.0, "max": 25.0},
        "bands": [{"name": "low", "min_hz": 0.2, "max_hz": 6.0},
                  {"name": "high", "min_hz": 6.0, "max_hz": 12.5}]},
        "samples": 4, "phase_sets": 1, "outputs": outputs, "seed": 7})
}

#[test]
fn studies_name_section_outputs_and_refuse_what_a_section_has_not() {
    let e = errors(Study::from_value(&two_span_study(json!([
        "dif_strain@support_2",
        "dif_displacement@support_1",
        "dif_strain@Bad Name",
        "dif_strain@support_1"
    ]))));
    assert!(
        has(
            &e,
            "outputs[0]",
            "no section `support_2`; its sections are mid_span_1, mid_span_2, support_1"
        ),
        "{e:?}"
    );
    assert!(
        has(&e, "outputs[1]", "ask for dif_strain@support_1"),
        "{e:?}"
    );
    assert!(has(&e, "outputs[2]", "`<output>@<section>`"), "{e:?}");
    // The simple span has no sections.
    let mut simple = two_span_study(json!(["dif_strain@mid_span_1"]));
    simple["model"]["scenario"]["bridge"] = json!({"span": 30.0});
    let e = errors(Study::from_value(&simple));
    assert!(has(&e, "outputs[0]", "only a beam bridge"), "{e:?}");
}

#[test]
fn a_study_reads_each_section_output_off_the_runs_summaries() {
    // The first mid-span's section strain is the bridge's mid-span strain, computed on the
    // section path (1e-12); every section output is finite and of the mid-span's order.
    let outputs = [
        "dif_strain",
        "dif_strain@mid_span_1",
        "dif_displacement@mid_span_2",
        "dif_strain@support_1",
        "normalized_acceleration@mid_span_2",
    ];
    let study =
        Study::from_value(&two_span_study(json!(outputs))).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(study.output_names(), outputs);
    let plan = study.plan(BatchSizing::default().rows(&study));
    let batch = study
        .evaluate(&plan[0], &mut |_| ControlFlow::Continue(()))
        .unwrap()
        .unwrap();
    let y = &batch.values;
    assert!(!y.is_empty() && y.len().is_multiple_of(outputs.len()));
    for run in y.chunks_exact(outputs.len()) {
        assert!(run.iter().all(|v| v.is_finite() && *v > 0.0), "{run:?}");
        assert!((run[0] - run[1]).abs() <= 1e-12 * run[0], "{run:?}");
        // Over the support the hogging DIF is of the order of the mid-span's.
        assert!((0.5..2.0).contains(&run[3]), "{run:?}");
    }
}
