//! Interchange with SALib (docs/statistics.md §7): its problem dictionary, its row layout,
//! and the analysis of outputs given in that layout (SALib's `sobol.analyze`).

use super::averaging::Sanity;
use super::bootstrap::{BootstrapSettings, DesignAnalysis, Estimate};
use super::estimators::RowLayout;
use super::report::IndexTable;
use crate::validation::ValidationErrors;
use serde::{Deserialize, Serialize};

/// SALib's problem dictionary (`num_vars`, `names`, `bounds`, optional `groups` and `dists`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct SalibProblem {
    /// Number of input columns.
    pub num_vars: usize,
    /// Column names.
    pub names: Vec<String>,
    /// Bounds of each column (its distribution's parameters in SALib's convention).
    pub bounds: Vec<[f64; 2]>,
    /// Group name of each column; absent: every column is its own group.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub groups: Option<Vec<String>>,
    /// Distribution of each column (`unif`, ...); absent: uniform.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub dists: Option<Vec<String>>,
    /// Free text for a person (ignored by SALib): what the columns hold.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub notes: Option<String>,
}

impl SalibProblem {
    /// Parses and checks a problem document (lengths agree, at least one variable).
    pub fn from_value(value: &serde_json::Value) -> Result<Self, ValidationErrors> {
        let problem: Self = crate::validation::from_value(value, "")?;
        let mut errors = ValidationErrors::new();
        errors.check(problem.num_vars >= 1, "num_vars", "must be at least 1");
        errors.check(
            problem.names.len() == problem.num_vars,
            "names",
            format!("must hold num_vars = {} names", problem.num_vars),
        );
        errors.check(
            problem.bounds.len() == problem.num_vars,
            "bounds",
            format!("must hold num_vars = {} pairs", problem.num_vars),
        );
        if let Some(groups) = &problem.groups {
            errors.check(
                groups.len() == problem.num_vars,
                "groups",
                format!("must hold num_vars = {} group names", problem.num_vars),
            );
        }
        if let Some(dists) = &problem.dists {
            errors.check(
                dists.len() == problem.num_vars,
                "dists",
                format!(
                    "must hold num_vars = {} distribution names",
                    problem.num_vars
                ),
            );
        }
        errors.into_result(problem)
    }

    /// The groups SALib estimates, in order of first appearance (`extract_group_names`).
    pub fn group_names(&self) -> Vec<String> {
        let labels = self.groups.as_ref().unwrap_or(&self.names);
        let mut names: Vec<String> = Vec::new();
        for l in labels {
            if !names.contains(l) {
                names.push(l.clone());
            }
        }
        names
    }
}

/// Why outputs in SALib's layout cannot be analysed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum AnalysisError {
    /// The outputs do not fill whole rows of the problem's layout.
    #[error(
        "{outputs} outputs is not a whole number of rows of {runs} runs ({groups} groups{}): \
         check --second-order against the sampling",
        second_order_note(.second_order)
    )]
    NotWholeRows {
        /// Outputs given.
        outputs: usize,
        /// Runs per base row of the layout.
        runs: usize,
        /// Groups of the problem.
        groups: usize,
        /// Whether the layout has the BA_g runs.
        second_order: bool,
    },
    /// Fewer than two base rows, which the bootstrap needs.
    #[error("at least 2 base rows are needed")]
    TooFewRows,
    /// An output that is not a finite number.
    #[error("output {index} (line {}) is not a finite number", .index + 1)]
    NotFinite {
        /// Its 0-based index (its line is `index + 1`).
        index: usize,
    },
    /// A confidence level outside (0, 1).
    #[error("the confidence level must lie in (0, 1)")]
    ConfLevel,
    /// Fewer than two bootstrap resamples.
    #[error("at least 2 resamples are needed")]
    TooFewResamples,
}

/// `, second order` in the message of a layout with the BA_g runs.
fn second_order_note(second_order: &bool) -> &'static str {
    if *second_order {
        ", second order"
    } else {
        ""
    }
}

/// A line of an outputs file that is not a number.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("line {line}: `{text}` is not a number ({source})")]
pub struct OutputsError {
    /// The 1-based line.
    pub line: usize,
    /// Its first word, as given.
    pub text: String,
    /// Why it is not a number.
    pub source: std::num::ParseFloatError,
}

/// The indices of one SALib-layout design, as `vbi-worker analyze` prints them.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SalibAnalysis {
    /// Indices (with bootstrap half-widths) per group, and `S2` with second-order runs.
    #[serde(flatten)]
    pub table: IndexTable,
    /// Sanity checks of the indices.
    pub sanity: Sanity,
}

/// Analyses outputs `y` (one per run, SALib's row order) of a design over `problem`, exactly as
/// SALib's `sobol.analyze(problem, y, calc_second_order, num_resamples, conf_level)` for the
/// point estimates; bootstrap rows come from `settings.seed`.
pub fn analyze(
    problem: &SalibProblem,
    y: &[f64],
    second_order: bool,
    settings: &BootstrapSettings,
) -> Result<SalibAnalysis, AnalysisError> {
    let names = problem.group_names();
    let layout = RowLayout {
        groups: names.len(),
        second_order,
    };
    let step = layout.runs_per_row();
    if y.is_empty() || !y.len().is_multiple_of(step) {
        return Err(AnalysisError::NotWholeRows {
            outputs: y.len(),
            runs: step,
            groups: names.len(),
            second_order,
        });
    }
    if y.len() / step < 2 {
        return Err(AnalysisError::TooFewRows);
    }
    if let Some(i) = y.iter().position(|v| !v.is_finite()) {
        return Err(AnalysisError::NotFinite { index: i });
    }
    if !(settings.conf_level > 0.0 && settings.conf_level < 1.0) {
        return Err(AnalysisError::ConfLevel);
    }
    if settings.resamples < 2 {
        return Err(AnalysisError::TooFewResamples);
    }
    let design = DesignAnalysis::new(y, layout, settings, 0);
    let z = settings.z();
    let point = design.indices(layout);
    let resamples = design.resampled_indices(layout);
    let sanity = Sanity::check(&point, &resamples, z, &names, design.std == 0.0);
    let estimate = Estimate::new(point, &resamples, z);
    Ok(SalibAnalysis {
        table: IndexTable::new(&names, &estimate, layout),
        sanity,
    })
}

/// Parses outputs written one per line (blank lines and `#` comments skipped), naming the line
/// of a bad number.
pub fn parse_outputs(text: &str) -> Result<Vec<f64>, OutputsError> {
    let mut y = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let t = line.trim();
        if t.is_empty() || t.starts_with('#') {
            continue;
        }
        let first = t.split_whitespace().next().unwrap_or(t);
        y.push(first.parse::<f64>().map_err(|source| OutputsError {
            line: i + 1,
            text: first.to_string(),
            source,
        })?);
    }
    Ok(y)
}

/// Formats a matrix as SALib's `np.savetxt` text: one row per line, values separated by
/// spaces, each printed to round-trip exactly.
pub fn matrix_text(rows: &[Vec<f64>]) -> String {
    let mut s = String::new();
    for row in rows {
        let mut first = true;
        for v in row {
            if !first {
                s.push(' ');
            }
            first = false;
            s.push_str(&format!("{v:e}"));
        }
        s.push('\n');
    }
    s
}

/// Formats a column of outputs, one per line, each printed to round-trip exactly.
pub fn column_text(y: &[f64]) -> String {
    y.iter().map(|v| format!("{v:e}\n")).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn group_names_follow_first_appearance() {
        let v = serde_json::json!({"num_vars": 4, "names": ["a", "b", "c", "d"],
            "bounds": [[0, 1], [0, 1], [0, 1], [0, 1]], "groups": ["g2", "g1", "g2", "g3"]});
        let p = SalibProblem::from_value(&v).unwrap();
        assert_eq!(p.group_names(), ["g2", "g1", "g3"]);
    }

    #[test]
    fn inconsistent_problems_name_every_field() {
        let v = serde_json::json!({"num_vars": 3, "names": ["a"], "bounds": [[0, 1]],
            "groups": ["g"]});
        let e = SalibProblem::from_value(&v).unwrap_err();
        let fields: Vec<&str> = e.errors.iter().map(|e| e.field.as_str()).collect();
        assert_eq!(fields, ["names", "bounds", "groups"]);
    }

    #[test]
    fn wrong_lengths_and_bad_numbers_are_reported() {
        let p = SalibProblem::from_value(&serde_json::json!({"num_vars": 2, "names": ["a", "b"],
            "bounds": [[0, 1], [0, 1]]}))
        .unwrap();
        let s = BootstrapSettings {
            resamples: 10,
            conf_level: 0.95,
            seed: 0,
        };
        let layout = analyze(&p, &[1.0; 10], true, &s).unwrap_err();
        assert_eq!(
            layout,
            AnalysisError::NotWholeRows {
                outputs: 10,
                runs: 6,
                groups: 2,
                second_order: true
            }
        );
        assert_eq!(
            layout.to_string(),
            "10 outputs is not a whole number of rows of 6 runs (2 groups, second order): \
             check --second-order against the sampling"
        );
        let bad = parse_outputs("1.0\n\nx\n").unwrap_err();
        assert_eq!(bad.line, 3);
        assert_eq!(
            bad.to_string(),
            "line 3: `x` is not a number (invalid float literal)"
        );
        let mut nan = [1.0; 12];
        nan[4] = f64::NAN;
        assert_eq!(
            analyze(&p, &nan, true, &s).unwrap_err().to_string(),
            "output 4 (line 5) is not a finite number"
        );
        let text = column_text(&[0.1, 1.0 / 3.0, -2e-300]);
        assert_eq!(parse_outputs(&text).unwrap(), [0.1, 1.0 / 3.0, -2e-300]);
    }
}
