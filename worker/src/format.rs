//! Results as a person or a spreadsheet reads them: `--format table` (aligned columns, 4
//! decimals) or `--format csv` (every number as JSON has it, so a CSV reads back to the same
//! values), from a results document of either study kind. JSON stays the default and the
//! contract; these views are derived from it and drop nothing a reader needs to rank groups.

use serde_json::Value;
use std::fmt::Write;

/// How results are printed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Format {
    /// The results document, as the server serves it.
    Json,
    /// Aligned columns for a terminal.
    Table,
    /// Comma-separated values with a header line.
    Csv,
}

/// One line of a view: the output, a row label and the numbers.
type Row = (String, String, Vec<Option<f64>>);

/// The columns and rows of a results document: Sobol' indices per output and group for a
/// sensitivity study, the critical ratios per output and ridge for a speed sweep.
fn rows(results: &Value) -> (Vec<&'static str>, Vec<Row>) {
    let outputs = results["outputs"].as_object().cloned().unwrap_or_default();
    if results["kind"] == "speed_sweep" {
        let columns = vec!["output", "ridge", "slope", "maxima", "scatter"];
        let mut rows = Vec::new();
        for (name, output) in &outputs {
            for (i, r) in output["critical_ratios"]
                .as_array()
                .into_iter()
                .flatten()
                .enumerate()
            {
                let values = ["slope", "maxima", "scatter"]
                    .iter()
                    .map(|k| r[*k].as_f64())
                    .collect();
                rows.push((name.clone(), (i + 1).to_string(), values));
            }
        }
        return (columns, rows);
    }
    let columns = vec!["output", "group", "S1", "S1_conf", "ST", "ST_conf"];
    let mut rows = Vec::new();
    for (name, output) in &outputs {
        for g in output["groups"].as_array().into_iter().flatten() {
            let values = ["S1", "S1_conf", "ST", "ST_conf"]
                .iter()
                .map(|k| g[*k].as_f64())
                .collect();
            let group = g["name"].as_str().unwrap_or_default().to_string();
            rows.push((name.clone(), group, values));
        }
    }
    (columns, rows)
}

/// The results document in `format`.
pub fn render(results: &Value, format: Format) -> anyhow::Result<String> {
    match format {
        Format::Json => Ok(serde_json::to_string_pretty(results)?),
        Format::Table => Ok(table(results)),
        Format::Csv => Ok(csv(results)),
    }
}

/// Aligned columns, numbers to 4 decimals (a blank for an index that is not defined).
fn table(results: &Value) -> String {
    let (columns, rows) = rows(results);
    let cells: Vec<Vec<String>> = rows
        .iter()
        .map(|(output, label, values)| {
            let mut line = vec![output.clone(), label.clone()];
            line.extend(values.iter().map(|v| match v {
                Some(v) if v.fract() == 0.0 && v.abs() < 1e15 => format!("{v}"),
                Some(v) => format!("{v:.4}"),
                None => String::new(),
            }));
            line
        })
        .collect();
    let widths: Vec<usize> = (0..columns.len())
        .map(|c| {
            cells
                .iter()
                .map(|l| l[c].len())
                .chain([columns[c].len()])
                .max()
                .unwrap_or(0)
        })
        .collect();
    let mut out = String::new();
    let mut line = |fields: &[&str]| {
        let mut text = String::new();
        for (c, f) in fields.iter().enumerate() {
            // Labels left, numbers right.
            if c < 2 {
                let _ = write!(text, "{f:<w$}  ", w = widths[c]);
            } else {
                let _ = write!(text, "{f:>w$}  ", w = widths[c]);
            }
        }
        out.push_str(text.trim_end());
        out.push('\n');
    };
    line(&columns);
    for l in &cells {
        line(&l.iter().map(String::as_str).collect::<Vec<_>>());
    }
    if results["partial"] == true {
        out.push_str("(partial: from the phase sets complete so far)\n");
    }
    out
}

/// A header line, then one line per row; numbers in their shortest exact form.
fn csv(results: &Value) -> String {
    let (columns, rows) = rows(results);
    let mut out = columns.join(",");
    out.push('\n');
    for (output, label, values) in rows {
        let mut fields = vec![quoted(&output), quoted(&label)];
        fields.extend(
            values
                .iter()
                .map(|v| v.map(|v| v.to_string()).unwrap_or_default()),
        );
        out.push_str(&fields.join(","));
        out.push('\n');
    }
    out
}

/// A CSV field, quoted when it holds a comma, a quote or a line break.
fn quoted(field: &str) -> String {
    if field.contains([',', '"', '\n', '\r']) {
        format!("\"{}\"", field.replace('"', "\"\""))
    } else {
        field.to_string()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use vbi_shared::study::Study;

    fn ishigami_results() -> Value {
        let study = Study::from_value(
            &serde_json::json!({"name": "t", "model": {"kind": "ishigami"},
            "samples": 64, "phase_sets": 2, "seed": 3}),
        )
        .unwrap();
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

    #[test]
    fn the_csv_reads_back_to_the_documents_indices_exactly() {
        let results = ishigami_results();
        let text = render(&results, Format::Csv).unwrap();
        let mut lines = text.lines();
        assert_eq!(lines.next(), Some("output,group,S1,S1_conf,ST,ST_conf"));
        let groups = results["outputs"]["y"]["groups"].as_array().unwrap();
        let rows: Vec<&str> = lines.collect();
        assert_eq!(rows.len(), groups.len());
        for (row, g) in rows.iter().zip(groups) {
            let f: Vec<&str> = row.split(',').collect();
            assert_eq!((f[0], f[1]), ("y", g["name"].as_str().unwrap()));
            for (i, key) in ["S1", "S1_conf", "ST", "ST_conf"].iter().enumerate() {
                let back: f64 = f[2 + i].parse().unwrap();
                assert_eq!(back, g[*key].as_f64().unwrap(), "{key} of {row}");
            }
        }
    }

    #[test]
    fn the_table_aligns_one_row_per_group_with_four_decimals() {
        let results = ishigami_results();
        let text = render(&results, Format::Table).unwrap();
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(lines.len(), 1 + 3);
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

    #[test]
    fn labels_with_commas_are_quoted() {
        assert_eq!(quoted("a,b"), "\"a,b\"");
        assert_eq!(quoted("say \"hi\""), "\"say \"\"hi\"\"\"");
        assert_eq!(quoted("plain"), "plain");
    }
}
