use super::writers::text_cell;
use super::*;
use serde_json::json;
use vbi_shared::study::Study;

fn ishigami_results() -> Value {
    results_of(
        &Study::from_value(&json!({"name": "t", "model": {"kind": "ishigami"},
            "samples": 64, "phase_sets": 2, "seed": 3}))
        .unwrap(),
    )
}

/// The results document of `study`, every batch run here.
fn results_of(study: &Study) -> Value {
    let outputs: Vec<_> = study
        .plan(16)
        .iter()
        .map(|b| {
            study
                .evaluate(b, &mut |_| std::ops::ControlFlow::Continue(()))
                .unwrap()
                .unwrap()
        })
        .collect();
    serde_json::to_value(study.aggregate_document(&outputs).unwrap()).unwrap()
}

/// The CSV's rows as fields (no field of these documents is quoted).
fn csv_rows(text: &str) -> (String, Vec<Vec<String>>) {
    let mut lines = text.lines();
    let header = lines.next().unwrap().to_string();
    let rows = lines
        .map(|l| l.split(',').map(str::to_string).collect())
        .collect();
    (header, rows)
}

#[test]
fn the_csv_reads_back_to_the_documents_indices_exactly() {
    let results = ishigami_results();
    let (header, rows) = csv_rows(&render(&results, Format::Csv).unwrap());
    assert!(
        header.starts_with("output,group,S1,S1_conf,ST,ST_conf"),
        "{header}"
    );
    let groups = results["outputs"]["y"]["groups"].as_array().unwrap();
    assert_eq!(rows.len(), groups.len());
    for (f, g) in rows.iter().zip(groups) {
        assert_eq!(
            (f[0].as_str(), f[1].as_str()),
            ("y", g["name"].as_str().unwrap())
        );
        for (i, key) in ["S1", "S1_conf", "ST", "ST_conf"].iter().enumerate() {
            let back: f64 = f[2 + i].parse().unwrap();
            assert_eq!(back, g[*key].as_f64().unwrap(), "{key} of {f:?}");
        }
    }
}

#[test]
fn the_table_aligns_one_row_per_group_with_four_decimals() {
    let results = ishigami_results();
    let text = render(&results, Format::Table).unwrap();
    let lines: Vec<&str> = text.lines().take(4).collect();
    assert!(lines[0].starts_with("output  group"), "{text}");
    let x1 = &results["outputs"]["y"]["groups"][0];
    let s1 = format!("{:.4}", x1["S1"].as_f64().unwrap());
    assert!(
        lines[1].starts_with("y       x1") && lines[1].contains(&s1),
        "{text}"
    );
    // Every line as wide as the header's columns allow: numbers right-aligned.
    let ends: Vec<usize> = lines.iter().map(|l| l.len()).collect();
    assert!(ends.windows(2).all(|w| w[0] == w[1]), "{text}");
}

/// A group's indices as a document of today gives them, or with the within-set intervals and
/// the spread over phase sets.
fn group(name: &str, s1: f64, within: bool) -> Value {
    let mut g = json!({"name": name, "S1": s1, "S1_conf": 0.05, "ST": s1 + 0.1,
        "ST_conf": 0.06});
    if within {
        g["S1_conf_within"] = json!(0.011);
        g["ST_conf_within"] = json!(0.012);
        g["S1_spread"] = json!({"min": s1 - 0.2, "q1": s1 - 0.1, "median": s1,
            "q3": s1 + 0.1, "max": s1 + 0.2});
        g["ST_spread"] = json!({"min": 0.1, "q1": 0.2, "median": 0.3, "q3": 0.4, "max": 0.5});
    }
    g
}

fn sensitivity(within: bool) -> Value {
    json!({"name": "t", "partial": false, "conf_level": 0.95, "outputs": {
        "dif_displacement": {"groups": [group("speed", 0.5, within), group("0.5-1 m", -0.01, within)]}}})
}

#[test]
fn a_study_of_variants_has_one_row_per_variant_output_and_group() {
    let variant = |value: &str, s1: f64| {
        json!({"field": "road.class", "value": value, "results": {
            "partial": false, "conf_level": 0.95, "outputs": {
                "dif_displacement": {"groups": [group("speed", s1, false), group("1-2 m", 0.2, false)]},
                "dif_strain": {"groups": [group("speed", s1 / 2.0, false)]}}}})
    };
    let results = json!({"name": "v", "partial": false, "outputs": {},
        "variants": [variant("A", 0.7), variant("B", 0.4), variant("C", 0.1)]});
    let (header, rows) = csv_rows(&render(&results, Format::Csv).unwrap());
    assert_eq!(header, "road.class,output,group,S1,S1_conf,ST,ST_conf");
    assert_eq!(rows.len(), 3 * 3);
    assert_eq!(rows[0][..3], ["A", "dif_displacement", "speed"]);
    assert_eq!(rows[3][..3], ["B", "dif_displacement", "speed"]);
    assert_eq!(rows[5][..4], ["B", "dif_strain", "speed", "0.2"]);
    assert_eq!(rows[8][..4], ["C", "dif_strain", "speed", "0.05"]);
    let table = render(&results, Format::Table).unwrap();
    assert_eq!(table.lines().count(), 1 + 9, "{table}");
    assert!(
        table
            .lines()
            .nth(7)
            .unwrap()
            .starts_with("C           dif_displacement  speed"),
        "{table}"
    );
}

#[test]
fn the_intervals_within_a_set_and_the_spread_follow_the_old_columns_when_present() {
    let (header, rows) = csv_rows(&render(&sensitivity(true), Format::Csv).unwrap());
    assert_eq!(
        header,
        "output,group,S1,S1_conf,ST,ST_conf,S1_conf_within,ST_conf_within,\
         S1_min,S1_q1,S1_median,S1_q3,S1_max,ST_min,ST_q1,ST_median,ST_q3,ST_max"
    );
    let numbers: Vec<f64> = rows[1][2..].iter().map(|f| f.parse().unwrap()).collect();
    let s1 = -0.01;
    assert_eq!(
        numbers,
        [
            s1,
            0.05,
            s1 + 0.1,
            0.06,
            0.011,
            0.012,
            s1 - 0.2,
            s1 - 0.1,
            s1,
            s1 + 0.1,
            s1 + 0.2,
            0.1,
            0.2,
            0.3,
            0.4,
            0.5
        ]
    );
    let table = render(&sensitivity(true), Format::Table).unwrap();
    let header: Vec<&str> = table.lines().next().unwrap().split_whitespace().collect();
    assert_eq!(
        header[6..],
        [
            "S1_conf_within",
            "ST_conf_within",
            "S1_min",
            "S1_max",
            "ST_min",
            "ST_max"
        ],
        "{table}"
    );
    assert!(
        table.contains(
            "S1_conf, ST_conf: 95 % half-width over the roads (Student t over the phase sets)"
        ),
        "{table}"
    );
    assert!(
        table.contains(
            "S1_conf_within, ST_conf_within: 95 % bootstrap half-width within one phase set"
        ),
        "{table}"
    );
    // Without the new keys: the columns of before, and no legend.
    let old = render(&sensitivity(false), Format::Table).unwrap();
    assert!(
        old.lines()
            .next()
            .unwrap()
            .ends_with("S1  S1_conf      ST  ST_conf"),
        "{old}"
    );
    assert_eq!(old.lines().count(), 3, "{old}");
}

#[test]
fn the_documents_intervals_description_is_the_legend() {
    let mut results = sensitivity(true);
    results["intervals"] = json!({"S1_conf": "over roads", "S1_conf_within": "within a road"});
    let table = render(&results, Format::Table).unwrap();
    assert!(
        table.contains("\nS1_conf: over roads\nS1_conf_within: within a road\n"),
        "{table}"
    );
}

#[test]
fn warnings_of_the_check_the_document_and_its_variants_are_under_the_table() {
    let mut results = sensitivity(false);
    results["convergence"] = json!({"status": "checked", "converged": false, "warnings": [
        {"output": "dif_displacement", "advice": "set model.scenario.bridge.modes to 10"}]});
    results["warnings"] = json!(["few phase sets", {"message": "a wide interval"}]);
    let table = render(&results, Format::Table).unwrap();
    let tail: Vec<&str> = table.lines().skip(3).collect();
    assert_eq!(
        tail,
        [
            "warning: convergence: set model.scenario.bridge.modes to 10",
            "warning: few phase sets",
            "warning: a wide interval"
        ]
    );
    let not_run = json!({"convergence": {"status": "not_checked", "reason": "too big"},
        "variants": [{"field": "road.class", "value": "A", "results": {"warnings": ["w"]}}]});
    assert_eq!(
        warnings(&not_run),
        ["convergence check not run: too big", "road.class = A: w"]
    );
    // The CSV stays a table alone; its warnings go elsewhere.
    assert_eq!(render(&results, Format::Csv).unwrap().lines().count(), 3);
}

#[test]
fn a_sweeps_critical_speeds_are_the_ratios_on_its_own_grid() {
    let results: Value =
        serde_json::from_str(include_str!("../../../examples/results/paper-fig5.json")).unwrap();
    // L / pi from the grid itself: every speed over its omega_s (paper eq. 17).
    let (speeds, omega_s) = (&results["speeds"], &results["omega_s"]);
    let l_over_pi = speeds[7].as_f64().unwrap() / omega_s[7].as_f64().unwrap();
    let ratios = results["outputs"]["dif_displacement"]["critical_ratios"]
        .as_array()
        .unwrap();
    let (header, rows) = csv_rows(&render(&results, Format::Csv).unwrap());
    assert_eq!(
        header,
        "output,ridge,slope,maxima,scatter,f_b_min_hz,f_b_max_hz,v_c_min_m_s,v_c_max_m_s,v_c_per_hz"
    );
    for (row, r) in rows.iter().zip(ratios) {
        let n = |i: usize| row[i].parse::<f64>().unwrap();
        let slope = r["slope"].as_f64().unwrap();
        let [lo, hi] = [0, 1].map(|i| r["omega_b_range"][i].as_f64().unwrap());
        assert_eq!(n(2), slope);
        let close = |a: f64, b: f64| assert!((a / b - 1.0).abs() < 1e-12, "{a} vs {b}");
        close(n(5), lo / std::f64::consts::TAU);
        close(n(6), hi / std::f64::consts::TAU);
        close(n(7), slope * lo * l_over_pi);
        close(n(8), slope * hi * l_over_pi);
        // omega_b = 2 pi f_b at f_b = 1 Hz.
        close(n(9), slope * std::f64::consts::TAU * l_over_pi);
    }
    // The paper's first ridge on the Pirton Lane bridge (19.98 rad/s): about 32 m/s.
    let v = rows[0][9].parse::<f64>().unwrap() * 19.98 / std::f64::consts::TAU;
    assert!((v - 32.0).abs() < 0.1, "{v}");
    let table = render(&results, Format::Table).unwrap();
    assert!(table.contains("L = 40 m"), "{table}");
}

#[test]
fn text_cells_that_a_spreadsheet_would_run_are_neutralised_and_numbers_stay() {
    assert_eq!(text_cell("=HYPERLINK(\"x\")"), "\"'=HYPERLINK(\"\"x\"\")\"");
    for bad in ["+1", "-1", "@SUM(A1)", "\tx", "\rx"] {
        assert!(
            text_cell(bad).trim_start_matches('"').starts_with('\''),
            "{bad:?}"
        );
    }
    assert_eq!(text_cell("a,b"), "\"a,b\"");
    assert_eq!(text_cell("say \"hi\""), "\"say \"\"hi\"\"\"");
    assert_eq!(text_cell("0.5-1 m"), "0.5-1 m");
    let (_, rows) = csv_rows(&render(&sensitivity(false), Format::Csv).unwrap());
    // A negative index is a number, written as JSON has it.
    assert_eq!(rows[1][2], "-0.01");
}

#[test]
fn a_speed_map_adds_one_row_per_fixed_speed_output_and_group_after_the_averaged_ones() {
    let study = Study::from_value(&json!({"name": "map", "model": {"kind": "vbi",
        "scenario": {"bridge": {"span": 20.0, "mass_per_length": 6000.0,
            "flexural_rigidity": 2.0e10, "damping_ratio": 0.02, "modes": 2},
            "vehicle": {"kind": "sprung_mass", "mass": 5750.0, "stiffness": 1595000.0, "damping": 0.0},
            "road": {"class": "A", "omega_min": 1.0, "omega_max": 40.0, "frequencies": 8}},
        "speed": {"min": 15.0, "max": 25.0},
        "bands": [{"name": "low", "min_hz": 0.1, "max_hz": 3.0}],
        "speed_map": {"speeds": [15.0, 25.0]}},
        "samples": 8, "phase_sets": 2, "outputs": ["dif_displacement"], "seed": 5}));
    let results = results_of(&study.unwrap());
    let (header, rows) = csv_rows(&render(&results, Format::Csv).unwrap());
    assert!(
        header.starts_with("speed,output,group,S1,S1_conf,ST,ST_conf"),
        "{header}"
    );
    let mut expected = Vec::new();
    for (label, doc) in [("all", &results)].into_iter().chain(
        results["speed_map"]["speeds"]
            .as_array()
            .unwrap()
            .iter()
            .map(|s| (if s["speed"] == 15.0 { "15" } else { "25" }, s)),
    ) {
        for g in doc["outputs"]["dif_displacement"]["groups"]
            .as_array()
            .unwrap()
        {
            expected.push((
                label.to_string(),
                g["name"].as_str().unwrap().to_string(),
                g["ST"].as_f64().unwrap(),
            ));
        }
    }
    let got: Vec<(String, String, f64)> = rows
        .iter()
        .map(|f| (f[0].clone(), f[2].clone(), f[5].parse().unwrap()))
        .collect();
    assert_eq!(got, expected);
}
