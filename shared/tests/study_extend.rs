//! Extending a study (docs/statistics.md §4.4): the old study's batch outputs plus those of
//! the extension plan give the bigger study's results, bit for bit, for both samplers.

use serde_json::{json, Value};

mod common;
use common::{evaluate, study};

fn definition(sampler: &str, samples: u32, phase_sets: u32) -> Value {
    json!({"name": "g", "model": {"kind": "g_function", "a": [0, 1, 4.5, 9]},
           "samples": samples, "phase_sets": phase_sets, "sampler": sampler, "seed": 21,
           "second_order": true, "resamples": 25})
}

#[test]
fn an_extension_reuses_every_run_and_equals_the_bigger_study() {
    for sampler in ["sobol", "random"] {
        let old = study(&definition(sampler, 40, 3));
        let big = study(&definition(sampler, 64, 5));
        let mut outputs = evaluate(&old, &old.plan(16));
        let extension = big.extension_plan(old.definition(), 9).unwrap();
        // The new rows of the 3 old sets, then every row of the 2 new ones, and nothing twice.
        let rows: u32 = extension.iter().map(|b| b.row_end - b.row_start).sum();
        assert_eq!(rows, 3 * 24 + 2 * 64);
        outputs.extend(evaluate(&big, &extension));
        let extended = big.aggregate(&outputs).unwrap();
        let direct = big.aggregate(&evaluate(&big, &big.plan(64))).unwrap();
        assert!(!extended.partial);
        assert_eq!(
            serde_json::to_string(&extended).unwrap(),
            serde_json::to_string(&direct).unwrap(),
            "{sampler}"
        );
    }
}

#[test]
fn only_a_growing_plain_study_extends() {
    let old = study(&definition("sobol", 40, 3));
    let text = |def: Value| {
        study(&def)
            .extension_plan(old.definition(), 8)
            .unwrap_err()
            .to_string()
    };
    assert!(text(definition("sobol", 32, 4)).contains("samples"));
    assert!(text(definition("sobol", 40, 2)).contains("phase_sets"));
    assert!(text(definition("sobol", 40, 3)).contains("give more phase_sets"));
    let mut target = definition("sobol", 40, 3);
    target["target"] = json!({"half_width": 0.1});
    let t = study(&target);
    let mut bigger = target.clone();
    bigger["phase_sets"] = json!(6);
    let e = study(&bigger)
        .extension_plan(t.definition(), 8)
        .unwrap_err()
        .to_string();
    assert!(e.contains("target study"), "{e}");
}
