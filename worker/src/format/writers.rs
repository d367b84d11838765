//! A [`Table`] as text: aligned columns for a terminal, or CSV whose numbers read back exactly
//! and whose text cells a spreadsheet cannot take for formulas.

use super::views::Table;
use std::fmt::Write;

/// Aligned columns, labels left and numbers right to 4 decimals (integers as they are, a blank
/// for an undefined index), then one line per note.
pub(super) fn table(table: &Table, notes: &[String]) -> String {
    let cells: Vec<Vec<String>> = table
        .rows
        .iter()
        .map(|(labels, values)| {
            let mut line = labels.clone();
            line.extend(values.iter().map(|v| match v {
                Some(v) if v.fract() == 0.0 && v.abs() < 1e15 => format!("{v}"),
                Some(v) => format!("{v:.4}"),
                None => String::new(),
            }));
            line
        })
        .collect();
    let widths: Vec<usize> = (0..table.columns.len())
        .map(|c| {
            cells
                .iter()
                .map(|l| l[c].chars().count())
                .chain([table.columns[c].chars().count()])
                .max()
                .unwrap_or(0)
        })
        .collect();
    let mut out = String::new();
    let mut line = |fields: &[String]| {
        let mut text = String::new();
        for (c, f) in fields.iter().enumerate() {
            if c < table.labels {
                let _ = write!(text, "{f:<w$}  ", w = widths[c]);
            } else {
                let _ = write!(text, "{f:>w$}  ", w = widths[c]);
            }
        }
        out.push_str(text.trim_end());
        out.push('\n');
    };
    line(&table.columns);
    for l in &cells {
        line(l);
    }
    for note in notes {
        out.push_str(note);
        out.push('\n');
    }
    out
}

/// A header line, then one line per row; numbers in their shortest exact form.
pub(super) fn csv(table: &Table) -> String {
    let header: Vec<String> = table.columns.iter().map(|c| text_cell(c)).collect();
    let mut out = header.join(",");
    out.push('\n');
    for (labels, values) in &table.rows {
        let mut fields: Vec<String> = labels.iter().map(|l| text_cell(l)).collect();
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

/// A text cell of a CSV: one a spreadsheet would run as a formula (leading `=`, `+`, `-`, `@`,
/// tab or carriage return) gets a leading `'`, which spreadsheets show as text (OWASP's
/// advice on CSV injection); then quoted when it holds a comma, a quote or a line break.
/// Numbers never pass here, so they stay exact.
pub(super) fn text_cell(field: &str) -> String {
    let field = if field.starts_with(['=', '+', '-', '@', '\t', '\r']) {
        format!("'{field}")
    } else {
        field.to_string()
    };
    if field.contains([',', '"', '\n', '\r']) {
        format!("\"{}\"", field.replace('"', "\"\""))
    } else {
        field
    }
}
