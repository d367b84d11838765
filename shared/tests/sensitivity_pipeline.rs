//! The whole study path — definition, design, batches, model, aggregation, estimators — on the
//! analytic benchmarks whose indices are known in closed form.

use serde_json::json;
use std::ops::ControlFlow;
use vbi_shared::batch::BatchOutput;
use vbi_shared::sensitivity::bootstrap::BootstrapSettings;
use vbi_shared::sensitivity::models::g_function::GFunction;
use vbi_shared::sensitivity::models::ishigami::Ishigami;
use vbi_shared::sensitivity::salib::analyze;
use vbi_shared::study::{
    AggregationError, BatchRangeError, BatchSizing, GroupKind, Study, StudyDefinition, StudyResults,
};

fn study(def: serde_json::Value) -> Study {
    Study::from_value(&def).unwrap_or_else(|e| panic!("{e}"))
}

/// Runs every batch of `study` in plan order with `rows_per_batch`.
fn run_all(study: &Study, rows_per_batch: u32) -> Vec<BatchOutput> {
    study
        .plan(rows_per_batch)
        .iter()
        .map(|b| {
            study
                .evaluate(b, &mut |_| ControlFlow::Continue(()))
                .unwrap()
                .unwrap()
        })
        .collect()
}

fn results(study: &Study) -> StudyResults {
    study
        .aggregate(&run_all(study, BatchSizing::default().rows(study)))
        .unwrap()
}

/// Asserts `|value - exact| <= 5 se`, `se` the between-set standard error of the study.
fn within_spread(what: &str, value: f64, se: f64, exact: f64) {
    assert!(se > 0.0, "{what}: no spread");
    assert!(
        (value - exact).abs() <= 5.0 * se,
        "{what}: {value} vs exact {exact} (5 se = {})",
        5.0 * se
    );
}

#[test]
fn ishigami_indices_match_the_closed_form_within_their_spread() {
    let s = study(
        json!({"name": "ishigami", "model": {"kind": "ishigami"}, "samples": 1024,
        "phase_sets": 8, "second_order": true, "seed": 11}),
    );
    let r = results(&s);
    assert!(!r.partial);
    let y = &r.outputs["y"];
    let spread = y.between_set.as_ref().unwrap();
    let (s1, st) = Ishigami::new(7.0, 0.1).exact_indices();
    for (g, row) in y.mean_of_ratios.groups.iter().enumerate() {
        assert_eq!(row.name, format!("x{}", g + 1));
        within_spread(
            &format!("S1 {}", row.name),
            row.S1,
            spread.groups[g].S1_se,
            s1[g],
        );
        within_spread(
            &format!("ST {}", row.name),
            row.ST,
            spread.groups[g].ST_se,
            st[g],
        );
    }
    // S2_13 = V13 / V; the other pairs are 0.
    let s2 = y.mean_of_ratios.S2.as_ref().unwrap();
    let se2 = spread.S2_se.as_ref().unwrap();
    within_spread("S2_13", s2[0][2].unwrap(), se2[0][2].unwrap(), st[2]);
    within_spread("S2_12", s2[0][1].unwrap(), se2[0][1].unwrap(), 0.0);
    assert!(y.sanity.warnings.is_empty(), "{:?}", y.sanity.warnings);
}

#[test]
fn grouped_g_function_matches_the_closed_form_with_the_rest_group() {
    let a = vec![0.0, 0.5, 3.0, 9.0, 99.0, 99.0];
    let groups = [vec![0usize, 2], vec![1, 3]];
    let s = study(json!({"name": "g", "model": {"kind": "g_function", "a": a,
        "groups": groups}, "samples": 1024, "phase_sets": 8, "seed": 5}));
    assert_eq!(s.group_names(), ["g1", "g2", "rest"]);
    let r = results(&s);
    let y = &r.outputs["y"];
    let spread = y.between_set.as_ref().unwrap();
    let g = GFunction::new(a);
    let members = [vec![0, 2], vec![1, 3], vec![4, 5]];
    for (i, m) in members.iter().enumerate() {
        let (s_u, st_u) = g.exact_group_indices(m);
        let row = &y.mean_of_ratios.groups[i];
        within_spread(
            &format!("S {}", row.name),
            row.S1,
            spread.groups[i].S1_se,
            s_u,
        );
        within_spread(
            &format!("ST {}", row.name),
            row.ST,
            spread.groups[i].ST_se,
            st_u,
        );
        // The pooled estimate targets the same indices.
        let p = &y.pooled.groups[i];
        within_spread(
            &format!("pooled S {}", p.name),
            p.S1,
            spread.groups[i].S1_se,
            s_u,
        );
    }
    assert_eq!(r.groups[2].kind, GroupKind::Rest);
    assert_eq!(r.groups[2].inputs, 2);
}

#[test]
fn bootstrap_intervals_match_the_spread_of_independent_replicates() {
    // With pseudo-random rows, a set's bootstrap sd (conf / z) estimates the sd of its index
    // over independent replicates; 30 replicates estimate that to about 13 %.
    let s = study(
        json!({"name": "ci", "model": {"kind": "ishigami"}, "samples": 512,
        "phase_sets": 30, "sampler": "random", "seed": 3, "resamples": 100}),
    );
    let r = results(&s);
    let y = &r.outputs["y"];
    let z = 1.959_963_984_540_054;
    let spread = y.between_set.as_ref().unwrap();
    let root_r = (30.0f64).sqrt();
    for g in 0..3 {
        let boot_sd = |pick: fn(&vbi_shared::sensitivity::report::GroupIndices) -> f64| {
            y.per_phase_set
                .iter()
                .map(|p| pick(&p.indices.groups[g]))
                .sum::<f64>()
                / 30.0
                / z
        };
        let ratios = [
            boot_sd(|r| r.S1_conf) / (spread.groups[g].S1_se * root_r),
            boot_sd(|r| r.ST_conf) / (spread.groups[g].ST_se * root_r),
        ];
        for ratio in ratios {
            assert!(
                (0.6..1.6).contains(&ratio),
                "group {g}: bootstrap/replicate sd {ratio}"
            );
        }
    }
}

#[test]
fn results_are_bit_identical_for_any_batch_split_and_order() {
    let def = json!({"name": "split", "model": {"kind": "g_function", "a": [0, 1, 4.5, 9],
        "groups": [[0], [1, 2]]}, "samples": 97, "phase_sets": 3, "second_order": true,
        "seed": 99});
    let s = study(def.clone());
    let reference = serde_json::to_string(&s.aggregate(&run_all(&s, 97)).unwrap()).unwrap();
    for rows in [1, 7, 50] {
        // A fresh study object (another worker) and a scrambled order of batches.
        let other = study(def.clone());
        let mut outputs = run_all(&other, rows);
        outputs.reverse();
        let n = outputs.len();
        outputs.rotate_left(n / 3);
        let text = serde_json::to_string(&other.aggregate(&outputs).unwrap()).unwrap();
        assert_eq!(text, reference, "rows per batch {rows}");
    }
    for sampler in ["random", "sobol"] {
        let mut d = def.clone();
        d["sampler"] = json!(sampler);
        let s = study(d);
        let a = serde_json::to_string(&s.aggregate(&run_all(&s, 10)).unwrap()).unwrap();
        let b = serde_json::to_string(&s.aggregate(&run_all(&s, 33)).unwrap()).unwrap();
        assert_eq!(a, b, "{sampler}");
    }
}

#[test]
fn results_round_trip_through_json_exactly() {
    let s = study(
        json!({"name": "rt", "model": {"kind": "ishigami"}, "samples": 64,
        "phase_sets": 2, "second_order": true}),
    );
    let r = results(&s);
    let text = serde_json::to_string(&r).unwrap();
    let back: StudyResults = serde_json::from_str(&text).unwrap();
    assert_eq!(back, r);
    let def: StudyDefinition =
        serde_json::from_str(&serde_json::to_string(s.definition()).unwrap()).unwrap();
    assert_eq!(&def, s.definition());
    // The document's shape (docs/statistics.md §5).
    let v: serde_json::Value = serde_json::from_str(&text).unwrap();
    let g0 = &v["outputs"]["y"]["groups"][0];
    for key in ["name", "S1", "S1_conf", "ST", "ST_conf"] {
        assert!(!g0[key].is_null(), "{key}");
    }
    assert_eq!(v["partial"], json!(false));
    assert!(v["outputs"]["y"]["S2"][0][1].is_number());
    assert!(v["outputs"]["y"]["S2"][1][0].is_null());
}

#[test]
fn a_running_phase_set_gives_the_indices_of_its_done_rows_marked_partial() {
    let definition = |samples: u32| {
        json!({"name": "partial", "model": {"kind": "ishigami"}, "samples": samples,
        "phase_sets": 3, "sampler": "random"})
    };
    let s = study(definition(40));
    let all = run_all(&s, 10);
    // Drop the last batch of phase set 1: its rows 0..30 are done.
    let some: Vec<BatchOutput> = all
        .iter()
        .filter(|b| !(b.batch.phase_set == 1 && b.batch.row_start == 30))
        .cloned()
        .collect();
    let r = s.aggregate(&some).unwrap();
    assert!(r.partial);
    assert_eq!(r.phase_sets_complete, [0, 2]);
    let y = &r.outputs["y"];
    let ps: Vec<(u32, Option<u32>)> = y
        .per_phase_set
        .iter()
        .map(|p| (p.phase_set, p.rows_done))
        .collect();
    assert_eq!(ps, [(0, None), (1, Some(30)), (2, None)]);
    // Second method: the random sampler's rows do not depend on the sample count, so the
    // estimator on those 30 rows is phase set 1 of the same study with 30 samples, bootstrap
    // included.
    let short = study(definition(30));
    let whole = short.aggregate(&run_all(&short, 10)).unwrap();
    let mut expected = whole.outputs["y"].per_phase_set[1].clone();
    expected.rows_done = Some(30);
    assert_eq!(y.per_phase_set[1], expected);
    // The mean of ratios is the mean over the three sets.
    let mean = y
        .per_phase_set
        .iter()
        .map(|p| p.indices.groups[1].S1)
        .sum::<f64>()
        / 3.0;
    assert!((y.mean_of_ratios.groups[1].S1 - mean).abs() < 1e-15);
    // The done rows need not be contiguous: rows 0..10 and 20..40 of phase set 1.
    let gap: Vec<BatchOutput> = all
        .iter()
        .filter(|b| b.batch.phase_set == 1 && b.batch.row_start != 10)
        .cloned()
        .collect();
    let gap = s.aggregate(&gap).unwrap();
    assert_eq!(gap.outputs["y"].per_phase_set[0].rows_done, Some(30));
    // Nothing done, or a single row, gives no indices yet: still a valid document.
    let none = s.aggregate(&[]).unwrap();
    assert!(none.partial && none.outputs.is_empty() && none.phase_sets_complete.is_empty());
    let one_row = run_all(&s, 1);
    let one = s.aggregate(&one_row[..1]).unwrap();
    assert!(one.outputs.is_empty());
    assert_eq!(one.runs_completed, 5);
    // Once every batch is in, nothing is marked.
    let full = s.aggregate(&all).unwrap();
    assert!(!full.partial);
    assert!(full.outputs["y"]
        .per_phase_set
        .iter()
        .all(|p| p.rows_done.is_none()));
}

#[test]
fn foreign_or_overlapping_batches_are_rejected() {
    let s = study(json!({"name": "bad", "model": {"kind": "ishigami"}, "samples": 20}));
    let all = run_all(&s, 10);
    let mut twice = all.clone();
    twice.push(all[0].clone());
    let overlap = s.aggregate(&twice).unwrap_err();
    assert!(
        matches!(overlap, AggregationError::Overlap { .. }),
        "{overlap}"
    );
    assert!(overlap.to_string().contains("overlaps"));
    let mut short = all.clone();
    short[1].values.pop();
    let short = s.aggregate(&short).unwrap_err();
    assert!(
        matches!(
            short,
            AggregationError::WrongLength {
                values: 49,
                expected: 50,
                ..
            }
        ),
        "{short}"
    );
    assert!(short.to_string().contains("values, expected"));
    let mut outside = all.clone();
    outside[1].batch.phase_set = 4;
    let outside = s.aggregate(&outside).unwrap_err();
    assert!(
        matches!(
            outside,
            AggregationError::Batch(BatchRangeError::PhaseSet { phase_sets: 1, .. })
        ),
        "{outside}"
    );
    assert!(outside.to_string().contains("phase set 4"));
    let mut nan = all;
    nan[0].values[3] = f64::NAN;
    let nan = s.aggregate(&nan).unwrap_err();
    assert!(
        matches!(nan, AggregationError::NonFiniteValue { index: 3, .. }),
        "{nan}"
    );
    assert!(nan.to_string().contains("not a finite number"));
}

#[test]
fn constant_outputs_give_zero_indices_through_aggregation() {
    let s = study(
        json!({"name": "const", "model": {"kind": "ishigami"}, "samples": 30,
        "phase_sets": 2}),
    );
    let outputs: Vec<BatchOutput> = run_all(&s, 30)
        .into_iter()
        .map(|mut b| {
            b.values.iter_mut().for_each(|v| *v = 1.25);
            b
        })
        .collect();
    let r = s.aggregate(&outputs).unwrap();
    let y = &r.outputs["y"];
    for g in y.mean_of_ratios.groups.iter().chain(&y.pooled.groups) {
        assert_eq!([g.S1, g.S1_conf, g.ST, g.ST_conf], [0.0; 4]);
    }
    assert!(y.sanity.constant_output);
    assert!(serde_json::to_string(&r).unwrap().find("NaN").is_none());
}

#[test]
fn the_observer_sees_progress_and_can_stop_a_batch() {
    let s = study(json!({"name": "stop", "model": {"kind": "ishigami"}, "samples": 10}));
    let batch = s.plan(10)[0];
    let mut seen = Vec::new();
    let out = s
        .evaluate(&batch, &mut |done| {
            seen.push(done);
            if done >= 15 {
                ControlFlow::Break(())
            } else {
                ControlFlow::Continue(())
            }
        })
        .unwrap();
    assert!(out.is_none());
    assert_eq!(seen, [5, 10, 15]);
}

#[test]
fn salib_export_reanalysed_gives_the_studys_own_indices() {
    let s = study(
        json!({"name": "export", "model": {"kind": "g_function", "a": [0, 1, 9],
        "groups": [[0, 1]]}, "samples": 64, "phase_sets": 2, "second_order": true,
        "seed": 4}),
    );
    let outputs = run_all(&s, 20);
    let r = s.aggregate(&outputs).unwrap();
    let export = s.salib_export(&outputs).unwrap();
    assert_eq!(
        export.problem.groups.as_ref().unwrap(),
        &["g1", "g1", "rest"]
    );
    assert_eq!(export.phase_sets.len(), 2);
    let settings = BootstrapSettings {
        resamples: 100,
        conf_level: 0.95,
        seed: 4,
    };
    for (p, set) in export.phase_sets.iter().enumerate() {
        assert_eq!(set.x.len(), 64 * 6);
        // X reproduces the model: evaluate the G-function on the exported rows.
        for (row, y) in set.x.iter().zip(&set.y["y"]).take(12) {
            let g: f64 = row
                .iter()
                .zip([0.0, 1.0, 9.0])
                .map(|(x, a)| ((4.0 * x - 2.0f64).abs() + a) / (1.0 + a))
                .product();
            assert_eq!(g, *y);
        }
        let a = analyze(&export.problem, &set.y["y"], true, &settings).unwrap();
        let own = &r.outputs["y"].per_phase_set[p];
        let phase_set = own.phase_set;
        assert_eq!(phase_set, set.phase_set);
        for (x, o) in a.table.groups.iter().zip(&own.indices.groups) {
            assert_eq!((x.S1, x.ST), (o.S1, o.ST));
        }
    }
}

#[test]
fn a_study_is_shared_by_worker_threads() {
    fn assert_send_sync<T: Send + Sync>() {}
    assert_send_sync::<Study>();
    assert_send_sync::<StudyResults>();
}
