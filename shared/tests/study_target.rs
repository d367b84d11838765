//! Studies that stop when precise enough (docs/statistics.md §4.3): where a target study stops
//! against the fixed studies of each checkpoint, its results against the fixed study of the
//! phase sets it stopped at, bit for bit, whatever the batches and their order, and the
//! errors of a bad target.

use serde_json::{json, Value};
use vbi_shared::batch::BatchOutput;
use vbi_shared::study::{Study, StudyResults, TargetState};

mod common;
use common::{evaluate, study};

/// Runs a study as `vbi-worker study` and the server do: its first checkpoint, then the next
/// one while the target is not met; each checkpoint's batches handed to the aggregation in
/// reverse order, as workers may finish them.
fn run_to_target(study: &Study, rows: u32) -> Vec<BatchOutput> {
    let mut outputs = evaluate(study, &study.plan(rows));
    outputs.reverse();
    let mut planned = study.definition().phase_sets;
    while let Some(p) = study.target_progress(&outputs).unwrap() {
        if p.state != TargetState::Running {
            break;
        }
        assert!(p.phase_sets > planned, "{p:?}");
        let mut more = evaluate(study, &study.plan_range(rows, planned..p.phase_sets));
        more.reverse();
        outputs.extend(more);
        planned = p.phase_sets;
    }
    outputs
}

/// The Ishigami function with a target on the ST of x1 and x3 and the S1 of x2.
fn target_definition(half_width: f64, max_runs: Option<u64>) -> Value {
    let mut target = json!({"half_width": half_width, "checkpoint_every": 3,
        "indices": [{"output": "y", "group": "x1", "index": "ST"},
                    {"output": "y", "group": "x2", "index": "S1"},
                    {"output": "y", "group": "x3", "index": "ST"}]});
    if let Some(runs) = max_runs {
        target["max_runs"] = json!(runs);
    }
    json!({"name": "target", "model": {"kind": "ishigami"}, "samples": 64,
           "phase_sets": 3, "sampler": "random", "seed": 5, "resamples": 30, "target": target})
}

/// The fixed study of `phase_sets` sets with the target study's other fields.
fn fixed(definition: &Value, phase_sets: u32) -> StudyResults {
    let mut def = definition.clone();
    def.as_object_mut().unwrap().remove("target");
    def["phase_sets"] = json!(phase_sets);
    let s = study(&def);
    s.aggregate(&evaluate(&s, &s.plan(64))).unwrap()
}

/// A results document without its echoed definition and target progress, as text.
fn indices_text(results: &StudyResults) -> String {
    let mut value = serde_json::to_value(results).unwrap();
    let object = value.as_object_mut().unwrap();
    object.remove("definition");
    object.remove("target");
    value.to_string()
}

/// The named indices' half-widths in a fixed study's results.
fn named_widths(r: &StudyResults) -> [f64; 3] {
    let g = &r.outputs["y"].mean_of_ratios.groups;
    [g[0].ST_conf, g[1].S1_conf, g[2].ST_conf]
}

#[test]
fn a_target_study_stops_at_the_first_checkpoint_whose_fixed_study_meets_the_target() {
    let half_width = 0.06;
    let definition = target_definition(half_width, None);
    let s = study(&definition);
    let results = s.aggregate(&run_to_target(&s, 64)).unwrap();
    let progress = results.target.clone().unwrap();
    assert_eq!(progress.state, TargetState::TargetMet);
    let stop = progress.phase_sets;
    // The reference: the fixed studies of each checkpoint, 3, 6, 9, ...
    let first_met = (1..)
        .map(|k| 3 * k)
        .find(|&r| {
            named_widths(&fixed(&definition, r))
                .iter()
                .all(|&h| h <= half_width)
        })
        .unwrap();
    assert_eq!(stop, first_met);
    assert!(
        stop > 3,
        "the target should need more than the first checkpoint"
    );
    // Bit for bit the fixed study of that many sets, and the progress reads its numbers.
    let reference = fixed(&definition, stop);
    assert_eq!(indices_text(&results), indices_text(&reference));
    assert_eq!(results.phase_sets, stop);
    assert!(!results.partial);
    let widths: Vec<f64> = progress.indices.iter().map(|i| i.half_width).collect();
    assert_eq!(widths, named_widths(&reference));
    assert_eq!(progress.checkpoint, Some(stop));
    assert_eq!(progress.projected_runs, None);
}

#[test]
fn batches_of_any_size_and_sets_beyond_the_stop_do_not_change_a_target_study() {
    let definition = target_definition(0.06, None);
    let s = study(&definition);
    let one = s.aggregate(&run_to_target(&s, 64)).unwrap();
    let mut small = run_to_target(&s, 7);
    let stop = one.target.as_ref().unwrap().phase_sets;
    // Sets a speculative worker ran past the stop are not read.
    small.extend(evaluate(&s, &s.plan_range(5, stop..stop + 2)));
    let other = s.aggregate(&small).unwrap();
    assert_eq!(
        serde_json::to_string(&one).unwrap(),
        serde_json::to_string(&other).unwrap()
    );
}

#[test]
fn a_target_beyond_the_budget_stops_when_the_budget_is_spent() {
    // 64 rows x 5 runs = 320 runs a set: 2600 runs buy 8 sets; checkpoints 3, 6, 8.
    let definition = target_definition(0.01, Some(2600));
    let s = study(&definition);
    assert_eq!(s.most_runs(), 8 * 320);
    let outputs = run_to_target(&s, 64);
    let results = s.aggregate(&outputs).unwrap();
    let progress = results.target.clone().unwrap();
    assert_eq!(progress.state, TargetState::BudgetSpent);
    assert_eq!(progress.checkpoints, vec![3, 6, 8]);
    assert_eq!(progress.phase_sets, 8);
    assert_eq!(results.runs_completed, 8 * 320);
    assert_eq!(indices_text(&results), indices_text(&fixed(&definition, 8)));
    // The projection: the widest index's t-interval at the projected sets meets the target.
    let projected = progress.projected_phase_sets.unwrap();
    assert!(projected > 8);
    assert_eq!(progress.projected_runs, Some(u64::from(projected) * 320));
}

#[test]
fn while_it_runs_a_target_study_shows_its_last_decision_and_the_next_checkpoint() {
    let definition = target_definition(0.01, None);
    let s = study(&definition);
    let first = evaluate(&s, &s.plan(64));
    let p = s.target_progress(&first).unwrap().unwrap();
    assert_eq!(
        (p.state, p.checkpoint, p.phase_sets),
        (TargetState::Running, Some(3), 6)
    );
    let widths: Vec<f64> = p.indices.iter().map(|i| i.half_width).collect();
    assert_eq!(widths, named_widths(&fixed(&definition, 3)));
    assert!(p.projected_phase_sets.unwrap() > 6);
    // Before any set is complete there is no decision yet.
    let none = s.target_progress(&first[..1]).unwrap().unwrap();
    assert_eq!((none.checkpoint, none.phase_sets), (None, 3));
    // The running results are partial, over the sets done, toward 6.
    let partial = s.aggregate(&first).unwrap();
    assert!(partial.partial);
    assert_eq!(partial.phase_sets, 6);
}

#[test]
fn every_bad_target_field_is_named_with_its_range() {
    let mut def = target_definition(1.5, Some(10));
    def["target"]["max_phase_sets"] = json!(2);
    def["target"]["checkpoint_every"] = json!(0);
    def["target"]["indices"][0]["group"] = json!("x9");
    def["target"]["indices"][1]["output"] = json!("z");
    let text = Study::from_value(&def).unwrap_err().to_string();
    for field in [
        "target.half_width",
        "target.max_phase_sets",
        "target.checkpoint_every",
        "target.max_runs",
        "target.indices[0].group",
        "target.indices[1].output",
    ] {
        assert!(text.contains(field), "{field}: {text}");
    }
    assert!(
        text.contains("(0, 1)") && text.contains("[3, 1000]"),
        "{text}"
    );
    let huge = target_definition(0.05, Some(20_000_001));
    let text = Study::from_value(&huge).unwrap_err().to_string();
    assert!(
        text.contains("target.max_runs") && text.contains("20000000"),
        "{text}"
    );
    let mut one = target_definition(0.05, None);
    one["phase_sets"] = json!(1);
    let text = Study::from_value(&one).unwrap_err().to_string();
    assert!(
        text.contains("phase_sets") && text.contains("[2, 1000]"),
        "{text}"
    );
    let mut unknown = target_definition(0.05, None);
    unknown["target"]["index"] = json!("ST");
    let text = Study::from_value(&unknown).unwrap_err().to_string();
    assert!(text.contains("target"), "{text}");
    let mut wrong = target_definition(0.05, None);
    wrong["target"]["indices"][0]["index"] = json!("S2");
    let text = Study::from_value(&wrong).unwrap_err().to_string();
    assert!(text.contains("target.indices[0].index"), "{text}");
}

#[test]
fn a_target_is_refused_where_phase_sets_are_not_the_studys_own() {
    let sweep = json!({"name": "t", "model": {"kind": "speed_sweep",
        "scenario": {"bridge": {"span": 20.0, "modes": 3}, "road": {"class": "B"}},
        "speed": {"min": 12.0, "max": 20.0, "count": 5},
        "bridge_frequency": {"min_hz": 3.0, "max_hz": 4.0, "count": 2}},
        "target": {"half_width": 0.05}});
    let text = Study::from_value(&sweep).unwrap_err().to_string();
    assert!(text.contains("target"), "{text}");
    let fixed = study(&json!({"name": "f", "model": {"kind": "ishigami"}, "samples": 8}));
    assert!(fixed.target().is_none());
    assert_eq!(fixed.most_runs(), fixed.total_runs());
}
