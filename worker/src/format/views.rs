//! The rows and columns of a results document, one view per study kind: the Sobol' indices per
//! output and group (with a variant column for a study of variants, and the phase-set spread
//! and within-set intervals when the document has them), or the critical ratios of a speed
//! sweep with the critical speeds they mean on the swept bridges (docs/physics.md §6.1).

use serde_json::Value;
use std::f64::consts::PI;

/// How much a view shows: the terminal gets the spread's ends, a spreadsheet its five numbers.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Detail {
    /// `--format table`.
    Terminal,
    /// `--format csv`.
    Spreadsheet,
}

/// One line of a table: its text cells (labels), then its numbers (blank when undefined).
pub(super) type Row = (Vec<String>, Vec<Option<f64>>);

/// A table: the header, of which the first `labels` columns hold text, and the rows.
pub(super) struct Table {
    /// The header.
    pub columns: Vec<String>,
    /// How many leading columns hold text.
    pub labels: usize,
    /// The rows.
    pub rows: Vec<Row>,
}

/// A table and what a person needs to read it (printed under a terminal table only).
pub(super) struct View {
    /// The table.
    pub table: Table,
    /// The legend and the partial flag, one line each.
    pub notes: Vec<String>,
}

/// The view of any results document.
pub(super) fn view(results: &Value, detail: Detail) -> View {
    if results["kind"] == "speed_sweep" {
        return sweep(results);
    }
    match results["variants"].as_array().filter(|v| !v.is_empty()) {
        Some(variants) => {
            let docs: Vec<&Value> = variants.iter().map(|v| &v["results"]).collect();
            let columns = index_columns(&docs, detail);
            let field = variants[0]["field"]
                .as_str()
                .unwrap_or("variant")
                .to_string();
            let mut rows = Vec::new();
            for v in variants {
                let value = variant_value(v);
                for (mut labels, values) in index_rows(&v["results"], &columns) {
                    labels.insert(0, value.clone());
                    rows.push((labels, values));
                }
            }
            let mut header = vec![field, "output".to_string(), "group".to_string()];
            header.extend(columns.iter().map(|c| c.name.clone()));
            View {
                notes: index_notes(results, &docs, &columns),
                table: Table {
                    columns: header,
                    labels: 3,
                    rows,
                },
            }
        }
        None => match results["speed_map"]["speeds"]
            .as_array()
            .filter(|s| !s.is_empty())
        {
            Some(speeds) => speed_map(results, speeds, detail),
            None => single(results, detail),
        },
    }
}

/// The view of a study of one kind without variants or a speed map: a row per output and group.
fn single(results: &Value, detail: Detail) -> View {
    let columns = index_columns(&[results], detail);
    let mut header = vec!["output".to_string(), "group".to_string()];
    header.extend(columns.iter().map(|c| c.name.clone()));
    View {
        notes: index_notes(results, &[results], &columns),
        table: Table {
            columns: header,
            labels: 2,
            rows: index_rows(results, &columns),
        },
    }
}

/// The view of a study with a speed map: a leading `speed` column, `all` for the indices over
/// the whole speed range, then the bands' indices at each fixed speed (m/s) of the map
/// (docs/statistics.md §1.4).
fn speed_map(results: &Value, speeds: &[Value], detail: Detail) -> View {
    let mut docs = vec![results];
    docs.extend(speeds.iter());
    let columns = index_columns(&docs, detail);
    let mut rows = Vec::new();
    for (label, doc) in
        std::iter::once(("all".to_string(), results)).chain(speeds.iter().map(|s| {
            (
                s["speed"].as_f64().map_or(String::new(), |v| v.to_string()),
                s,
            )
        }))
    {
        for (mut labels, values) in index_rows(doc, &columns) {
            labels.insert(0, label.clone());
            rows.push((labels, values));
        }
    }
    let mut header = vec![
        "speed".to_string(),
        "output".to_string(),
        "group".to_string(),
    ];
    header.extend(columns.iter().map(|c| c.name.clone()));
    let mut notes = index_notes(results, &docs, &columns);
    notes.push(
        "speed: `all` is the study over its whole speed range; a number (m/s) is the bands' study at that one speed"
            .to_string(),
    );
    View {
        notes,
        table: Table {
            columns: header,
            labels: 3,
            rows,
        },
    }
}

/// A variant's value as a cell: a string as it is, anything else as JSON.
pub(super) fn variant_value(variant: &Value) -> String {
    match &variant["value"] {
        Value::String(s) => s.clone(),
        other => other.to_string(),
    }
}

/// A numeric column of the index view: `key` of each group, or its `stat` when the key holds
/// a spread.
struct Column {
    name: String,
    key: &'static str,
    stat: Option<&'static str>,
}

/// The index columns: `S1, S1_conf, ST, ST_conf` first (the order older readers rely on),
/// then the within-set intervals and the spread over phase sets when any group has them.
fn index_columns(docs: &[&Value], detail: Detail) -> Vec<Column> {
    let plain = |key: &'static str| Column {
        name: key.to_string(),
        key,
        stat: None,
    };
    let mut columns: Vec<Column> = ["S1", "S1_conf", "ST", "ST_conf"]
        .into_iter()
        .map(plain)
        .collect();
    let any = |key: &str| {
        docs.iter()
            .flat_map(|d| d["outputs"].as_object().into_iter().flatten())
            .flat_map(|(_, o)| o["groups"].as_array().into_iter().flatten())
            .any(|g| !g[key].is_null())
    };
    for key in ["S1_conf_within", "ST_conf_within"] {
        if any(key) {
            columns.push(plain(key));
        }
    }
    let stats: &[&'static str] = match detail {
        Detail::Terminal => &["min", "max"],
        Detail::Spreadsheet => &["min", "q1", "median", "q3", "max"],
    };
    for (index, key) in [("S1", "S1_spread"), ("ST", "ST_spread")] {
        if any(key) {
            columns.extend(stats.iter().map(|&stat| Column {
                name: format!("{index}_{stat}"),
                key,
                stat: Some(stat),
            }));
        }
    }
    columns
}

/// One row per output and group of one sensitivity document.
fn index_rows(results: &Value, columns: &[Column]) -> Vec<Row> {
    let mut rows = Vec::new();
    for (name, output) in results["outputs"].as_object().into_iter().flatten() {
        for g in output["groups"].as_array().into_iter().flatten() {
            let values = columns
                .iter()
                .map(|c| match c.stat {
                    Some(stat) => g[c.key][stat].as_f64(),
                    None => g[c.key].as_f64(),
                })
                .collect();
            let group = g["name"].as_str().unwrap_or_default().to_string();
            rows.push((vec![name.clone(), group], values));
        }
    }
    rows
}

/// The legend of the index view: which ± is which once a document tells intervals apart (its
/// `intervals` description when it gives one), what the spread is, and the partial flag.
fn index_notes(results: &Value, docs: &[&Value], columns: &[Column]) -> Vec<String> {
    let mut notes = Vec::new();
    let has = |name: &str| columns.iter().any(|c| c.name == name);
    if has("S1_conf_within") {
        let level = results["conf_level"]
            .as_f64()
            .or_else(|| docs.first().and_then(|d| d["conf_level"].as_f64()))
            .map_or("the".to_string(), |l| format!("{} %", 100.0 * l));
        match &results["intervals"] {
            Value::Object(described) => {
                for (key, value) in described {
                    match value {
                        Value::String(text) => notes.push(format!("{key}: {text}")),
                        Value::Array(items) => notes.extend(
                            items
                                .iter()
                                .map(|i| i.as_str().map_or(i.to_string(), str::to_string))
                                .map(|text| format!("warning: {text}")),
                        ),
                        Value::Null => {}
                        other => notes.push(format!("{key}: {other}")),
                    }
                }
            }
            Value::String(text) => notes.push(text.clone()),
            _ => notes.extend([
                format!(
                    "S1_conf, ST_conf: {level} half-width over the roads (Student t over the phase sets)"
                ),
                format!(
                    "S1_conf_within, ST_conf_within: {level} bootstrap half-width within one phase set"
                ),
            ]),
        }
    }
    if has("S1_min") {
        notes.push(
            "S1_min .. ST_max: the spread of the per-phase-set indices (one road each)".to_string(),
        );
    }
    if results["partial"] == true || docs.iter().any(|d| d["partial"] == true) {
        notes.push("(partial: from the phase sets complete so far)".to_string());
    }
    notes
}

/// The critical ratios of a speed sweep, one row per output and ridge, with the first bridge
/// frequencies the ridge crosses (Hz) and the critical speeds `v_c = FR_c omega_b L / pi` on
/// them (m/s), and `v_c` per Hz of the first frequency, `2 FR_c L` (m/s per Hz).
fn sweep(results: &Value) -> View {
    let span = results["span"].as_f64();
    let columns = [
        "output",
        "ridge",
        "slope",
        "maxima",
        "scatter",
        "f_b_min_hz",
        "f_b_max_hz",
        "v_c_min_m_s",
        "v_c_max_m_s",
        "v_c_per_hz",
    ];
    let mut rows = Vec::new();
    for (name, output) in results["outputs"].as_object().into_iter().flatten() {
        for (i, r) in output["critical_ratios"]
            .as_array()
            .into_iter()
            .flatten()
            .enumerate()
        {
            let slope = r["slope"].as_f64();
            let omega_b = |end: usize| r["omega_b_range"][end].as_f64();
            let speed = |end: usize| Some(slope? * omega_b(end)? * span? / PI);
            let values = vec![
                slope,
                r["maxima"].as_f64(),
                r["scatter"].as_f64(),
                omega_b(0).map(|w| w / (2.0 * PI)),
                omega_b(1).map(|w| w / (2.0 * PI)),
                speed(0),
                speed(1),
                slope.zip(span).map(|(s, l)| 2.0 * s * l),
            ];
            rows.push((vec![name.clone(), (i + 1).to_string()], values));
        }
    }
    let mut notes = vec![format!(
        "slope: FR_c = omega_s / omega_b (-); f_b: the first frequencies of the bridges on the \
         ridge (Hz); v_c = FR_c omega_b L / pi: their critical speeds (m/s){}; v_c_per_hz: the \
         critical speed of a bridge of f_b = 1 Hz (m/s per Hz: v_c = v_c_per_hz x f_b)",
        span.map_or(String::new(), |l| format!(", L = {l} m"))
    )];
    if results["partial"] == true {
        notes.push("(partial: the grid is not complete yet)".to_string());
    }
    View {
        table: Table {
            columns: columns.iter().map(|c| c.to_string()).collect(),
            labels: 2,
            rows,
        },
        notes,
    }
}
