//! Agreement with SALib 1.6 `sobol.analyze` on fixtures it produced
//! (`tests/fixtures/make_salib_fixtures.py`): point estimates to 1e-9, intervals statistically.

use serde_json::Value;
use std::path::PathBuf;
use vbi_shared::sensitivity::bootstrap::BootstrapSettings;
use vbi_shared::sensitivity::salib::{analyze, parse_outputs, SalibAnalysis, SalibProblem};

fn fixture(name: &str) -> (SalibProblem, Vec<f64>, Value) {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fixtures/salib")
        .join(name);
    let read = |f: &str| std::fs::read_to_string(dir.join(f)).unwrap();
    let problem =
        SalibProblem::from_value(&serde_json::from_str(&read("problem.json")).unwrap()).unwrap();
    let y = parse_outputs(&read("Y.txt")).unwrap();
    let expected: Value = serde_json::from_str(&read("expected.json")).unwrap();
    (problem, y, expected)
}

fn run(name: &str) -> (SalibAnalysis, Value) {
    let (problem, y, expected) = fixture(name);
    let settings = BootstrapSettings {
        resamples: expected["resamples"].as_u64().unwrap() as usize,
        conf_level: expected["conf_level"].as_f64().unwrap(),
        seed: 7,
    };
    let second_order = expected["second_order"].as_bool().unwrap();
    (
        analyze(&problem, &y, second_order, &settings).unwrap(),
        expected,
    )
}

fn column(expected: &Value, key: &str) -> Vec<f64> {
    expected[key]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect()
}

/// Point estimates to 1e-9; each interval within 40 % of SALib's (both are bootstrap standard
/// deviations from 100-200 resamples, each with a relative error of about 7-10 %), or both tiny.
fn check(name: &str) {
    let (ours, expected) = run(name);
    let s1 = column(&expected, "S1");
    let st = column(&expected, "ST");
    let s1c = column(&expected, "S1_conf");
    let stc = column(&expected, "ST_conf");
    assert_eq!(ours.table.groups.len(), s1.len());
    let close_ci =
        |a: f64, b: f64| (a - b).abs() <= 0.4 * b.abs() || (a.abs() < 1e-3 && b.abs() < 1e-3);
    for (g, row) in ours.table.groups.iter().enumerate() {
        assert!(
            (row.S1 - s1[g]).abs() < 1e-9,
            "{name} S1[{g}] {} vs {}",
            row.S1,
            s1[g]
        );
        assert!(
            (row.ST - st[g]).abs() < 1e-9,
            "{name} ST[{g}] {} vs {}",
            row.ST,
            st[g]
        );
        assert!(
            close_ci(row.S1_conf, s1c[g]),
            "{name} S1_conf[{g}] {} vs {}",
            row.S1_conf,
            s1c[g]
        );
        assert!(
            close_ci(row.ST_conf, stc[g]),
            "{name} ST_conf[{g}] {} vs {}",
            row.ST_conf,
            stc[g]
        );
    }
    if expected["second_order"].as_bool().unwrap() {
        let ours2 = ours.table.S2.as_ref().unwrap();
        let ours2c = ours.table.S2_conf.as_ref().unwrap();
        for (g, row) in expected["S2"].as_array().unwrap().iter().enumerate() {
            for (h, v) in row.as_array().unwrap().iter().enumerate() {
                match v.as_f64() {
                    Some(v) => {
                        let o = ours2[g][h].unwrap();
                        assert!((o - v).abs() < 1e-9, "{name} S2[{g}][{h}] {o} vs {v}");
                        let c = expected["S2_conf"][g][h].as_f64().unwrap();
                        assert!(
                            close_ci(ours2c[g][h].unwrap(), c),
                            "{name} S2_conf[{g}][{h}]"
                        );
                    }
                    None => assert!(ours2[g][h].is_none()),
                }
            }
        }
    } else {
        assert!(ours.table.S2.is_none());
    }
}

#[test]
fn ishigami_with_second_order_matches_salib() {
    check("ishigami_second_order");
}

#[test]
fn grouped_g_function_matches_salib() {
    check("g_function_groups");
}

#[test]
fn grouped_g_function_with_second_order_and_90_percent_matches_salib() {
    check("g_function_groups_second_order");
}

#[test]
fn groups_are_reported_in_salib_order_of_first_appearance() {
    let (ours, _) = run("g_function_groups");
    let names: Vec<&str> = ours.table.groups.iter().map(|g| g.name.as_str()).collect();
    assert_eq!(names, ["low", "mid", "rest"]);
}

#[test]
fn constant_outputs_give_zeros_not_nan() {
    let (problem, y, _) = fixture("ishigami_second_order");
    let constant = vec![2.5; y.len()];
    let settings = BootstrapSettings {
        resamples: 20,
        conf_level: 0.95,
        seed: 0,
    };
    let a = analyze(&problem, &constant, true, &settings).unwrap();
    for g in &a.table.groups {
        assert_eq!([g.S1, g.S1_conf, g.ST, g.ST_conf], [0.0; 4]);
    }
    assert!(a
        .table
        .S2
        .unwrap()
        .iter()
        .flatten()
        .flatten()
        .all(|&v| v == 0.0));
    assert!(a.sanity.constant_output);
    // And the document is valid JSON numbers throughout.
    let text = serde_json::to_string(&a.table.groups).unwrap();
    assert!(!text.contains("null") && !text.contains("NaN"));
}

#[test]
fn a_study_exported_in_salib_layout_gives_salibs_indices() {
    // Fixture 4: vbi designed and ran the study, SALib analysed its export. Rebuild the study
    // here: same problem file, same outputs bit for bit, and the study's own indices equal
    // SALib's to 1e-9.
    use std::ops::ControlFlow;
    use vbi_shared::study::Study;
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fixtures/salib/vbi_export_g_function");
    let study =
        Study::from_json_str(&std::fs::read_to_string(dir.join("study.json")).unwrap()).unwrap();
    let outputs: Vec<_> = study
        .plan(50)
        .iter()
        .map(|b| {
            study
                .evaluate(b, &mut |_| ControlFlow::Continue(()))
                .unwrap()
                .unwrap()
        })
        .collect();
    let (problem, y, expected) = fixture("vbi_export_g_function");
    assert_eq!(problem, study.salib_problem());
    assert_eq!(
        y,
        study.salib_export(&outputs).unwrap().phase_sets[0].y["y"]
    );
    let results = study.aggregate(&outputs).unwrap();
    let own = &results.outputs["y"].per_phase_set[0].indices;
    let (s1, st) = (column(&expected, "S1"), column(&expected, "ST"));
    for (g, row) in own.groups.iter().enumerate() {
        assert!(
            (row.S1 - s1[g]).abs() < 1e-9 && (row.ST - st[g]).abs() < 1e-9,
            "{g}"
        );
    }
    let s2 = own.S2.as_ref().unwrap();
    for (g, row) in expected["S2"].as_array().unwrap().iter().enumerate() {
        for (h, v) in row.as_array().unwrap().iter().enumerate() {
            if let Some(v) = v.as_f64() {
                assert!((s2[g][h].unwrap() - v).abs() < 1e-9, "S2[{g}][{h}]");
            }
        }
    }
}
