//! Results as a person or a spreadsheet reads them: `--format table` (aligned columns, 4
//! decimals, a legend and every warning under it) or `--format csv` (every number as JSON has
//! it, so a CSV reads back to the same values), from a results document of any study kind:
//! sensitivity, a study of variants, a speed sweep. JSON stays the default and the contract;
//! these views are derived from it and drop nothing a reader needs to rank groups.

mod pretty;
mod views;
mod writers;

pub use pretty::pretty;
use serde_json::Value;

/// How results are printed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Format {
    /// The results document, as the server serves it.
    Json,
    /// Aligned columns for a terminal, with a legend and the study's warnings.
    Table,
    /// Comma-separated values with a header line (warnings go to stderr).
    Csv,
}

/// The results document in `format`.
pub fn render(results: &Value, format: Format) -> anyhow::Result<String> {
    match format {
        Format::Json => Ok(serde_json::to_string_pretty(results)?),
        Format::Table => {
            let view = views::view(results, views::Detail::Terminal);
            let mut notes = view.notes;
            notes.extend(warnings(results).iter().map(|w| format!("warning: {w}")));
            Ok(writers::table(&view.table, &notes))
        }
        Format::Csv => Ok(writers::csv(
            &views::view(results, views::Detail::Spreadsheet).table,
        )),
    }
}

/// Every warning of a results document, in words: the convergence check's advice (or why it
/// did not run), the document's own `warnings`, and each variant's, named by its value.
pub fn warnings(results: &Value) -> Vec<String> {
    let mut out = Vec::new();
    let convergence = &results["convergence"];
    for w in convergence["warnings"].as_array().into_iter().flatten() {
        out.push(format!("convergence: {}", words(w)));
    }
    if convergence["status"] == "not_checked" {
        out.push(format!(
            "convergence check not run: {}",
            convergence["reason"].as_str().unwrap_or_default()
        ));
    }
    out.extend(own_warnings(results));
    for v in results["variants"].as_array().into_iter().flatten() {
        let name = views::variant_value(v);
        for w in own_warnings(&v["results"]) {
            out.push(format!(
                "{} = {name}: {w}",
                v["field"].as_str().unwrap_or("variant")
            ));
        }
    }
    out
}

/// The `warnings` list of one document.
fn own_warnings(results: &Value) -> Vec<String> {
    results["warnings"]
        .as_array()
        .into_iter()
        .flatten()
        .map(words)
        .collect()
}

/// A warning as a sentence: a string itself, an object its `advice`, `message` or `detail`
/// (its JSON when it has none of them).
fn words(w: &Value) -> String {
    if let Some(text) = w.as_str() {
        return text.to_string();
    }
    ["advice", "message", "detail"]
        .iter()
        .find_map(|k| w[*k].as_str())
        .map_or_else(|| w.to_string(), str::to_string)
}

#[cfg(test)]
mod tests;
