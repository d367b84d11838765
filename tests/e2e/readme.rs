//! The README's printed outputs, true by construction: every block between
//! `<!-- generated: NAME -->` and `<!-- end: NAME -->` is rendered here from real runs, the cheap
//! ones run now by the real `vbi-worker`, the studies from their results committed in
//! `examples/results/` (which `.ci/readme-results` recomputes with a release build). The test
//! fails when the README's text differs from the rendering; `VBI_WRITE_README=1` rewrites the
//! blocks instead.

use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::Command;
use vbi_tests::binaries;

/// The repository's root.
fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("the tests crate lives in the workspace")
        .to_path_buf()
}

/// Runs `vbi-worker ARGS` in the repository and parses its standard output.
fn worker_json(args: &[&str]) -> Value {
    let out = Command::new(&binaries().worker)
        .args(args)
        .current_dir(root())
        .output()
        .expect("vbi-worker runs");
    assert!(
        out.status.success(),
        "{args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("JSON output")
}

/// A committed results document of `examples/results/`, checked to be the results of the
/// example study of the same name as that file stands (every field it sets is the one used).
fn committed_results(name: &str) -> Value {
    let read = |path: PathBuf| -> Value {
        let text = std::fs::read_to_string(&path)
            .unwrap_or_else(|e| panic!("{}: {e} (run .ci/readme-results)", path.display()));
        serde_json::from_str(&text).unwrap()
    };
    let results = read(root().join(format!("examples/results/{name}.json")));
    let example = read(root().join(format!("examples/{name}.json")));
    assert!(
        contains(&results["definition"], &example),
        "examples/results/{name}.json is not the results of examples/{name}.json as it stands: \
         run .ci/readme-results"
    );
    results
}

/// Whether `whole` has every field of `part` with the same value (objects recursively).
fn contains(whole: &Value, part: &Value) -> bool {
    match (whole, part) {
        (Value::Object(w), Value::Object(p)) => p
            .iter()
            .all(|(k, v)| w.get(k).is_some_and(|x| contains(x, v))),
        _ => whole == part,
    }
}

/// Two decimals, as the README's tables print indices (a negative estimate that rounds to zero
/// prints as 0.00).
fn d2(x: f64) -> String {
    let text = format!("{x:.2}");
    if text == "-0.00" {
        "0.00".to_string()
    } else {
        text
    }
}

/// `value`, followed by `± se` unless the error rounds to 0.00.
fn with_se(value: f64, se: f64) -> String {
    if d2(se) == "0.00" {
        d2(value)
    } else {
        format!("{} ± {}", d2(value), d2(se))
    }
}

/// The README's name of an output.
fn output_label(output: &str) -> &'static str {
    match output {
        "dif_displacement" => "DIF_u",
        "dif_strain" => "DIF_e",
        "normalized_acceleration" => "acceleration",
        other => panic!("no README label for {other}"),
    }
}

/// The abridged output of `vbi-worker simulate examples/scenario-pirton-lane.json`.
fn simulate_block() -> String {
    let s = worker_json(&["simulate", "examples/scenario-pirton-lane.json"]);
    let forces = |key: &str| {
        let list: Vec<String> = s[key]
            .as_array()
            .unwrap()
            .iter()
            .map(|f| format!("{:.1}", f.as_f64().unwrap()))
            .collect();
        format!("[{}]", list.join(", "))
    };
    let pair = |a: &str, b: &str| format!("    \"{a}\": {}, \"{b}\": {},", s[a], s[b]);
    [
        pair("dif_displacement", "dif_strain"),
        pair("max_deflection", "static_deflection"),
        pair("normalized_acceleration", "lift_off"),
        format!("    \"peak_tyre_force\": {},", forces("peak_tyre_force")),
        format!("    \"static_axle_load\": {},", forces("static_axle_load")),
        format!(
            "    \"steps\": {}, \"time_step\": {}",
            s["steps"], s["time_step"]
        ),
    ]
    .join("\n")
}

/// The eigenfrequencies `vbi-worker eigen examples/scenario-pirton-lane.json` prints (Hz).
fn eigen_block() -> String {
    let e = worker_json(&["eigen", "examples/scenario-pirton-lane.json"]);
    let list = |v: &Value| {
        let f: Vec<String> = v
            .as_array()
            .unwrap()
            .iter()
            .map(|f| d2(f.as_f64().unwrap()))
            .collect();
        f.join(", ")
    };
    format!(
        "    vehicle (Hz): {}\n    bridge (Hz):  {}",
        list(&e["vehicle"]["frequencies_hz"]),
        list(&e["bridge"]["frequencies_hz"])
    )
}

/// The paper's Table IV (S1 / ST of each output and group), the published values the README
/// sets beside the study's.
const PAPER_TABLE_IV: [(&str, [(f64, f64); 4]); 3] = [
    (
        "dif_displacement",
        [(0.71, 0.81), (0.19, 0.28), (0.0, 0.0), (0.0, 0.0)],
    ),
    (
        "dif_strain",
        [(0.81, 0.89), (0.11, 0.18), (0.0, 0.0), (0.0, 0.0)],
    ),
    (
        "normalized_acceleration",
        [(0.78, 0.84), (0.08, 0.11), (0.02, 0.04), (0.04, 0.08)],
    ),
];

/// The entry of `table`'s `groups` named `name`.
fn group<'a>(table: &'a Value, name: &Value) -> &'a Value {
    table["groups"]
        .as_array()
        .unwrap()
        .iter()
        .find(|s| &s["name"] == name)
        .unwrap()
}

/// The README's Table IV of the committed study `name`: the mean over phase sets ± its interval
/// over roads (t over phase sets), the within-set bootstrap ± of ST beside it, ST's spread over
/// the single roads, the pooled estimate and the paper's values.
fn table_iv_block(name: &str) -> String {
    let r = committed_results(name);
    let mut lines = vec![
        "| output | group | S1 ± roads | ST ± roads | ST ± within set | ST on single roads | pooled S1 / ST | paper S1 / ST |"
            .to_string(),
        "|---|---|---|---|---|---|---|---|".to_string(),
    ];
    for (output, paper) in PAPER_TABLE_IV {
        let o = &r["outputs"][output];
        let groups = o["groups"].as_array().unwrap();
        assert_eq!(groups.len(), paper.len(), "speed and three bands");
        for (g, (p1, pt)) in groups.iter().zip(paper) {
            let pooled = group(&o["pooled"], &g["name"]);
            let f = |v: &Value, k: &str| v[k].as_f64().unwrap();
            let spread = &g["ST_spread"];
            let name = g["name"].as_str().unwrap().replace('-', "–");
            lines.push(format!(
                "| {} | {name} | {} | {} | {} | {}–{} | {} / {} | {} / {} |",
                output_label(output),
                with_se(f(g, "S1"), f(g, "S1_conf")),
                with_se(f(g, "ST"), f(g, "ST_conf")),
                with_se(f(g, "ST"), f(g, "ST_conf_within")),
                d2(f(spread, "min")),
                d2(f(spread, "max")),
                d2(f(pooled, "S1")),
                d2(f(pooled, "ST")),
                d2(p1),
                d2(pt),
            ));
        }
    }
    lines.join("\n")
}

/// The README's sentence on how additive the road's effect is over speed: the mean correlation
/// of the road's effect on DIF_u at two speeds, binned by the difference of their crossing
/// times, from `examples/results/crossing-time-correlation.json` (written by
/// `examples/python/crossing_time_correlation.py`).
fn crossing_time_block() -> String {
    let path = root().join("examples/results/crossing-time-correlation.json");
    let r: Value = serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
    let mut lines = vec![
        "| crossing times differ by (s) | pairs of speeds | mean correlation of the road's effect on DIF_u |"
            .to_string(),
        "|---|---|---|".to_string(),
    ];
    for b in r["bins"].as_array().unwrap() {
        let edges = &b["crossing_time_difference_s"];
        lines.push(format!(
            "| {}–{} | {} | {} |",
            edges[0].as_f64().unwrap(),
            edges[1].as_f64().unwrap(),
            b["pairs"],
            d2(b["mean_correlation"].as_f64().unwrap()),
        ));
    }
    let t = &r["crossing_time_range_s"];
    lines.push(String::new());
    lines.push(format!(
        "({} roads, {} speeds from {} to {} m/s, crossing times span / v of {}–{} s.)",
        r["roads"],
        r["speeds_m_s"][2],
        r["speeds_m_s"][0],
        r["speeds_m_s"][1],
        d2(t[0].as_f64().unwrap()),
        d2(t[1].as_f64().unwrap()),
    ));
    lines.join("\n")
}

/// The README's list of which modes each band of the wavelength study excites at which speeds:
/// the generated sentence of every band's coverage.
fn wavelength_modes_block() -> String {
    let r = committed_results("paper-wavelengths");
    r["groups"]
        .as_array()
        .unwrap()
        .iter()
        .filter_map(|g| g["coverage"]["explanation"].as_str())
        .map(|sentence| format!("- {sentence}"))
        .collect::<Vec<_>>()
        .join("\n")
}

/// The README's speed map: per fixed speed and output, the two bands of largest ST (± the
/// interval over roads).
fn speed_map_block() -> String {
    let r = committed_results("paper-wavelength-map");
    let outputs = ["dif_displacement", "dif_strain", "normalized_acceleration"];
    let mut lines = vec![
        format!(
            "| speed (m/s) | {} |",
            outputs
                .iter()
                .map(|o| format!("{}: first, second band (ST)", output_label(o)))
                .collect::<Vec<_>>()
                .join(" | ")
        ),
        format!("|---|{}", "---|".repeat(outputs.len())),
    ];
    for at in r["speed_map"]["speeds"].as_array().unwrap() {
        let cells: Vec<String> = outputs
            .iter()
            .map(|o| {
                let mut groups: Vec<&Value> = at["outputs"][o]["groups"]
                    .as_array()
                    .unwrap()
                    .iter()
                    .filter(|g| g["name"] != "speed")
                    .collect();
                groups.sort_by(|a, b| {
                    b["ST"]
                        .as_f64()
                        .unwrap()
                        .total_cmp(&a["ST"].as_f64().unwrap())
                });
                groups[..2]
                    .iter()
                    .map(|g| {
                        format!(
                            "{} {}",
                            g["name"].as_str().unwrap(),
                            with_se(g["ST"].as_f64().unwrap(), g["ST_conf"].as_f64().unwrap())
                        )
                    })
                    .collect::<Vec<_>>()
                    .join(", ")
            })
            .collect();
        lines.push(format!(
            "| {:.1} | {} |",
            at["speed"].as_f64().unwrap(),
            cells.join(" | ")
        ));
    }
    lines.join("\n")
}

/// The README's tables of the wavelength study: per output, S1 / ST ± the interval over roads of
/// ST (t over phase sets) of every band, one column per road-class variant.
fn wavelengths_block() -> String {
    let r = committed_results("paper-wavelengths");
    let variants = r["variants"].as_array().unwrap();
    let mut tables = Vec::new();
    for output in ["dif_displacement", "dif_strain", "normalized_acceleration"] {
        let classes: Vec<String> = variants
            .iter()
            .map(|v| format!("class {}", v["value"].as_str().unwrap()))
            .collect();
        let mut lines = vec![
            format!(
                "| {}: S1 / ST | {} |",
                output_label(output),
                classes.join(" | ")
            ),
            format!("|---|{}", "---|".repeat(classes.len())),
        ];
        let first = &variants[0]["results"]["outputs"][output]["groups"];
        for (g, group) in first.as_array().unwrap().iter().enumerate() {
            let cells: Vec<String> = variants
                .iter()
                .map(|v| {
                    let o = &v["results"]["outputs"][output];
                    let i = &o["groups"][g];
                    assert_eq!(i["name"], group["name"]);
                    let f = |v: &Value, k: &str| v[k].as_f64().unwrap();
                    format!(
                        "{} / {}",
                        d2(f(i, "S1")),
                        with_se(f(i, "ST"), f(i, "ST_conf"))
                    )
                })
                .collect();
            lines.push(format!(
                "| {} | {} |",
                group["name"].as_str().unwrap(),
                cells.join(" | ")
            ));
        }
        tables.push(lines.join("\n"));
    }
    tables.join("\n\n")
}

/// The README's Table III: the paper's critical ratios beside the fitted ones of the truck
/// (coupled) and of its axle loads as moving forces.
fn table_iii_block() -> String {
    let truck = committed_results("paper-fig5");
    let forces = committed_results("paper-fig5-moving-forces");
    let mut lines = vec![
        "| FR_c | paper (Table III) | this truck, coupled | ratio | truck's axle loads as moving \
         forces |"
            .to_string(),
        "|---|---|---|---|---|".to_string(),
    ];
    for output in ["dif_displacement", "dif_strain"] {
        let o = &truck["outputs"][output];
        let mf = forces["outputs"][output]["paper_table_iii"]
            .as_array()
            .unwrap();
        // Upper (the larger paper ratio) first.
        let mut rows: Vec<(&Value, &Value)> = o["paper_table_iii"]
            .as_array()
            .unwrap()
            .iter()
            .zip(mf)
            .collect();
        let paper = |row: &Value| row["paper"].as_f64().unwrap();
        rows.sort_by(|a, b| paper(b.0).total_cmp(&paper(a.0)));
        for (i, (row, mf)) in rows.into_iter().enumerate() {
            let fitted = row["fitted"].as_f64().expect("every paper ratio is found");
            let ridge = o["critical_ratios"]
                .as_array()
                .unwrap()
                .iter()
                .find(|c| c["slope"].as_f64() == Some(fitted))
                .unwrap();
            let (maxima, scatter) = (&ridge["maxima"], ridge["scatter"].as_f64().unwrap());
            let ridge = if i == 0 && output == "dif_displacement" {
                format!("{maxima} maxima, scatter {scatter:.4}")
            } else {
                format!("{maxima}, {scatter:.4}")
            };
            lines.push(format!(
                "| {}, {} | {:.3} | {fitted:.4} ({ridge}) | {:.2} | {:.4} |",
                output_label(output),
                ["upper", "lower"][i],
                row["paper"].as_f64().unwrap(),
                row["ratio"].as_f64().unwrap(),
                mf["fitted"].as_f64().unwrap(),
            ));
        }
    }
    lines.join("\n")
}

/// A size in bytes as the README prints it, in powers of 1000: `846 MB`, `3.92 MB`, `412 kB`
/// (three significant digits, or the whole number when it has more).
fn size_words(bytes: f64) -> String {
    let (value, unit) = match bytes {
        b if b >= 1e9 => (b / 1e9, "GB"),
        b if b >= 1e6 => (b / 1e6, "MB"),
        b if b >= 1e3 => (b / 1e3, "kB"),
        b => (b, "B"),
    };
    let decimals = if value >= 100.0 {
        0
    } else if value >= 10.0 {
        1
    } else {
        2
    };
    format!("{value:.decimals$} {unit}")
}

/// The committed measurement `examples/results/NAME.json` (written by a `.ci/` script).
fn measurement(name: &str) -> Value {
    let path = root().join(format!("examples/results/{name}.json"));
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| {
        panic!(
            "{}: {e} (see the .ci/ script that writes it)",
            path.display()
        )
    });
    serde_json::from_str(&text).unwrap()
}

/// The README's table of export sizes, from `examples/results/export-sizes.json` (written by
/// `.ci/bench-exports`): each choice of inputs and format, plain and gzip-compressed, for the
/// whole study (its measured phase sets scaled to the study's, as the server's estimate does).
fn export_sizes_block() -> String {
    let m = measurement("export-sizes");
    let study = m["study"].as_str().unwrap();
    let example: Value = serde_json::from_str(
        &std::fs::read_to_string(root().join("examples").join(study)).unwrap(),
    )
    .unwrap();
    let full = m["study_phase_sets"].as_f64().unwrap();
    assert_eq!(
        example["phase_sets"].as_f64(),
        Some(full),
        "examples/results/export-sizes.json is not of examples/{study} as it stands: run .ci/bench-exports"
    );
    let measured = m["measured_phase_sets"].as_f64().unwrap();
    let scale = full / measured;
    let choices = m["choices"].as_array().unwrap();
    let cell = |inputs: &str, format: &str, key: &str| {
        let c = choices
            .iter()
            .find(|c| c["inputs"] == inputs && c["format"] == format)
            .unwrap_or_else(|| panic!("no {inputs} {format} in export-sizes.json"));
        size_words(c[key].as_f64().unwrap() * scale)
    };
    let mut lines = vec![
        "| `inputs=` | JSON | CSV | JSON, gzip | CSV, gzip |".to_string(),
        "|---|---|---|---|---|".to_string(),
    ];
    for inputs in ["all", "groups", "none"] {
        lines.push(format!(
            "| `{inputs}` | {} | {} | {} | {} |",
            cell(inputs, "json", "bytes"),
            cell(inputs, "csv", "bytes"),
            cell(inputs, "json", "gzip_bytes"),
            cell(inputs, "csv", "gzip_bytes"),
        ));
    }
    let worst = choices
        .iter()
        .map(|c| {
            let (e, b) = (
                c["estimate"].as_f64().unwrap(),
                c["bytes"].as_f64().unwrap(),
            );
            (e - b).abs() / b
        })
        .fold(0.0, f64::max);
    let agreement = if worst == 0.0 {
        "to the byte".to_string()
    } else {
        format!("within {:.2} %", 100.0 * worst)
    };
    lines.push(String::new());
    lines.push(format!(
        "(`.ci/bench-exports`: `examples/{study}` run with {measured} phase set{} of its {full}, \
         {} runs, each export measured and scaled to the {full}; the server's `HEAD` estimate \
         agreed {agreement}.)",
        if measured == 1.0 { "" } else { "s" },
        m["runs"],
    ));
    lines.join("\n")
}

/// The README's table of what each example study cost, from
/// `examples/results/performance.json` (written by `.ci/readme-results` as it recomputes the
/// results): runs (from the committed results), wall and CPU seconds, runs per CPU second, peak
/// memory and the load average the run started under.
fn performance_block() -> String {
    let m = measurement("performance");
    let studies = m["studies"].as_object().unwrap();
    let mut lines = vec![
        "| study | runs | wall (s) | CPU (s) | runs per CPU second | peak memory | load average before |"
            .to_string(),
        "|---|---|---|---|---|---|---|".to_string(),
    ];
    let mut machine = None;
    for name in [
        "paper-table-iv",
        "paper-table-iv-80-130",
        "paper-wavelengths",
        "paper-wavelength-map",
        "paper-fig5",
        "paper-fig5-moving-forces",
    ] {
        let Some(p) = studies.get(name) else {
            continue;
        };
        let runs = committed_results(name)["total_runs"].as_u64().unwrap();
        let f = |k: &str| p[k].as_f64().unwrap();
        lines.push(format!(
            "| `examples/{name}.json` | {runs} | {:.1} | {:.1} | {:.0} | {} | {:.1} |",
            f("wall_seconds"),
            f("cpu_seconds"),
            runs as f64 / f("cpu_seconds"),
            // GNU time reports KiB.
            size_words(f("peak_kb") * 1024.0),
            f("load_average"),
        ));
        machine.get_or_insert_with(|| {
            format!(
                "({} threads of {} CPUs, {}; commit {}.)",
                p["threads"],
                p["cpus"],
                p["cpu"].as_str().unwrap(),
                p["commit"].as_str().unwrap()
            )
        });
    }
    lines.push(String::new());
    lines.push(machine.expect("performance.json records at least one study"));
    lines.join("\n")
}

/// The README's capacity table, from `examples/results/capacity.json` (written by
/// `.ci/bench-capacity`): at each number of simulated workers (threads of machines that send
/// their items in exchanges), the rates, the exchanges and their items, the latencies, the
/// workers' busy fraction, the server's CPU per batch and memory, the commit rate and whether
/// every batch was handed in once with the results of a local run.
fn capacity_block() -> String {
    let m = measurement("capacity");
    let mut lines = vec![
        "| workers | threads a machine | batch | claims/s | hand-ins/s | exchanges/s | items per exchange | lease p50 / p99 | hand-in p50 / p99 | read p50 / p99 | busy | server CPU per batch | peak RSS | commits/s | lost / doubled | results equal | load average before |"
            .to_string(),
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|".to_string(),
    ];
    let ms = |s: f64| {
        if s >= 1.0 {
            format!("{s:.2} s")
        } else {
            format!("{:.1} ms", s * 1e3)
        }
    };
    for r in m["runs"].as_array().unwrap() {
        let f = |k: &str| r[k].as_f64().unwrap();
        lines.push(format!(
            "| {} | {} | {:.1} s, {} a worker | {:.0} | {:.0} | {:.0} | {:.1} | {} / {} | {} / {} | {} / {} | {:.3} | {:.3} ms | {} | {:.0} | {} / {} | {} | {:.1} |",
            r["workers"],
            r["threads_per_machine"],
            f("batch_seconds"),
            f("batches") / f("workers"),
            f("claims_per_second"),
            f("hand_ins_per_second"),
            f("exchanges_per_second"),
            f("items_per_exchange"),
            ms(f("lease_p50_s")),
            ms(f("lease_p99_s")),
            ms(f("hand_in_p50_s")),
            ms(f("hand_in_p99_s")),
            ms(f("read_p50_s")),
            ms(f("read_p99_s")),
            f("busy"),
            f("server_cpu_ms_per_batch"),
            // VmHWM in KiB, over 1024.
            size_words(f("peak_rss_mb") * 1024.0 * 1024.0),
            f("commits_per_second"),
            r["lost"],
            r["duplicates"],
            if r["results_equal"] == true { "yes" } else { "no" },
            f("load_average"),
        ));
    }
    lines.push(String::new());
    lines.push(format!(
        "({}: one release `vbi-server` and the simulated workers sharing {} CPUs, {}; \
         batches of 40 Ishigami runs, their compute emulated by a sleep of {} s per 1 000 workers; \
         commit {}.)",
        m["command"].as_str().unwrap(),
        m["cpus"],
        m["cpu"].as_str().unwrap(),
        m["batch_seconds_per_thousand_workers"],
        m["commit"].as_str().unwrap()
    ));
    lines.join("\n")
}

/// Replaces (or, with `write`, rewrites) the block `name` of `readme`; returns the mismatch.
fn check_block(readme: &mut String, name: &str, rendered: &str, write: bool) -> Option<String> {
    let begin = format!("<!-- generated: {name} -->\n");
    let end = format!("<!-- end: {name} -->");
    let start = readme
        .find(&begin)
        .unwrap_or_else(|| panic!("README has no block {name}"))
        + begin.len();
    let stop = start
        + readme[start..]
            .find(&end)
            .unwrap_or_else(|| panic!("README block {name} has no end"));
    let want = format!("\n{rendered}\n\n");
    if readme[start..stop] == want {
        return None;
    }
    let found = readme[start..stop].to_string();
    if write {
        readme.replace_range(start..stop, &want);
        return None;
    }
    Some(format!(
        "README block {name} differs from a real run (VBI_WRITE_README=1 rewrites it)\n\
         --- README\n{found}\n--- rendered\n{want}"
    ))
}

#[test]
fn the_readmes_printed_outputs_are_those_of_real_runs() {
    let path = root().join("README.md");
    let mut readme = std::fs::read_to_string(&path).unwrap();
    let write = std::env::var_os("VBI_WRITE_README").is_some();
    let blocks = [
        ("simulate", simulate_block()),
        ("eigen", eigen_block()),
        ("table-iv", table_iv_block("paper-table-iv")),
        ("table-iv-80-130", table_iv_block("paper-table-iv-80-130")),
        ("crossing-time", crossing_time_block()),
        ("wavelength-modes", wavelength_modes_block()),
        ("wavelengths", wavelengths_block()),
        ("speed-map", speed_map_block()),
        ("table-iii", table_iii_block()),
        ("export-sizes", export_sizes_block()),
        ("performance", performance_block()),
        ("capacity", capacity_block()),
    ];
    let mismatches: Vec<String> = blocks
        .iter()
        .filter_map(|(name, text)| check_block(&mut readme, name, text, write))
        .collect();
    if write {
        std::fs::write(&path, readme).unwrap();
    }
    assert!(mismatches.is_empty(), "{}", mismatches.join("\n"));
}

/// The cells of one table line of Markdown source: split at the pipes that are neither escaped
/// nor inside a code span, less the outer pipes.
fn cells(line: &str) -> usize {
    let mut count = 1;
    let (mut code, mut escaped) = (false, false);
    for c in line
        .trim()
        .trim_start_matches('|')
        .trim_end_matches('|')
        .chars()
    {
        match (escaped, c) {
            (true, _) => escaped = false,
            (false, '\\') => escaped = true,
            (false, '`') => code = !code,
            (false, '|') if !code => count += 1,
            _ => {}
        }
    }
    count
}

/// The faults of the tables of a Markdown text, rendered as GitHub does (CommonMark and its
/// tables): a row whose cells are not the header's count, a line of text the table swallowed
/// (a non-blank line right after it is read as a row), and a row cut off its table by a blank
/// line (then a paragraph of pipes).
fn table_faults(text: &str) -> Vec<String> {
    use pulldown_cmark::{Event, Options, Parser, Tag, TagEnd};
    let line_of = |offset: usize| text[..offset].matches('\n').count() + 1;
    let mut faults = Vec::new();
    let mut in_table = false;
    for (event, range) in Parser::new_ext(text, Options::ENABLE_TABLES).into_offset_iter() {
        match event {
            Event::Start(Tag::Table(_)) => {
                in_table = true;
                let source = &text[range.clone()];
                let mut lines = source.lines();
                let header = cells(lines.next().unwrap_or_default());
                for (i, line) in source.lines().enumerate().skip(2) {
                    let at = line_of(range.start) + i;
                    if !line.trim_start().starts_with('|') {
                        faults.push(format!("line {at}: text swallowed by the table: {line}"));
                    } else if cells(line) != header {
                        faults.push(format!(
                            "line {at}: {} cells under a header of {header}: {line}",
                            cells(line)
                        ));
                    }
                }
            }
            Event::End(TagEnd::Table) => in_table = false,
            Event::Start(Tag::Paragraph) if !in_table => {
                let first = text[range.clone()].lines().next().unwrap_or_default();
                if first.trim_start().starts_with('|') && cells(first) > 1 {
                    faults.push(format!(
                        "line {}: a table row outside any table (a blank line above it?): {first}",
                        line_of(range.start)
                    ));
                }
            }
            _ => {}
        }
    }
    faults
}

#[test]
fn sizes_are_printed_in_powers_of_a_thousand_to_three_digits() {
    assert_eq!(size_words(845_848_590.0), "846 MB");
    assert_eq!(size_words(3_921_000.0), "3.92 MB");
    assert_eq!(size_words(41_379_088.0), "41.4 MB");
    assert_eq!(size_words(412.0), "412 B");
}

#[test]
fn every_table_of_the_readme_renders_whole() {
    let text = std::fs::read_to_string(root().join("README.md")).unwrap();
    let faults = table_faults(&text);
    assert!(faults.is_empty(), "README.md:\n{}", faults.join("\n"));
}

#[test]
fn the_table_check_finds_each_fault() {
    let good = "| a | b |\n|---|---|\n| 1 | `x|y` |\n\nafter\n";
    assert_eq!(table_faults(good), Vec::<String>::new());
    let swallowed = "| a | b |\n|---|---|\n| 1 | 2 |\nThe next sentence.\n";
    assert_eq!(
        table_faults(swallowed).len(),
        1,
        "{:?}",
        table_faults(swallowed)
    );
    let short = "| a | b |\n|---|---|\n| 1 |\n";
    assert!(table_faults(short)[0].contains("1 cells under a header of 2"));
    let cut = "| a | b |\n|---|---|\n| 1 | 2 |\n\n| 3 | 4 |\n";
    assert!(
        table_faults(cut)[0].contains("outside any table"),
        "{:?}",
        table_faults(cut)
    );
}

#[test]
fn a_second_server_on_a_taken_port_names_the_address_as_the_readme_says() {
    let taken = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let address = taken.local_addr().unwrap();
    let dir = tempfile::tempdir().unwrap();
    let out = Command::new(&binaries().server)
        .args(["--listen", &address.to_string(), "--local-workers", "0"])
        .arg("--database")
        .arg(dir.path().join("vbi.sqlite"))
        .stdin(std::process::Stdio::null())
        .output()
        .expect("vbi-server runs");
    assert!(!out.status.success());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains(&format!("error: address {address} is already in use (")),
        "{stderr}"
    );
    assert!(
        stderr.contains("): stop the other server or pass --listen"),
        "{stderr}"
    );
}
