//! Field-level validation errors shared by every document vbi accepts (scenarios, studies, API
//! bodies).
//!
//! A document is checked whole and every problem is reported at once, each naming the field by
//! its path (`model.bands[1].min_hz`) and saying what is allowed. The HTTP layer turns these into
//! RFC 9457 problem details; the command line prints them one per line.

use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};
use std::fmt;

/// One problem with one field of a submitted document.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct FieldError {
    /// Path of the offending field, dotted with `[i]` for array elements (`bridge.span`,
    /// `model.bands[0].max_hz`); empty for the document itself.
    pub field: String,
    /// What is wrong and what is allowed, for a person to act on.
    pub message: String,
}

/// Every problem found in one document; never empty when returned as an error.
#[derive(Debug, Clone, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct ValidationErrors {
    /// The problems, in the order they were found.
    pub errors: Vec<FieldError>,
}

impl ValidationErrors {
    /// An empty collection to accumulate into.
    pub fn new() -> Self {
        Self::default()
    }

    /// A collection holding a single error.
    pub fn single(field: impl Into<String>, message: impl Into<String>) -> Self {
        let mut errors = Self::new();
        errors.push(field, message);
        errors
    }

    /// Records one problem.
    pub fn push(&mut self, field: impl Into<String>, message: impl Into<String>) {
        self.errors.push(FieldError {
            field: field.into(),
            message: message.into(),
        });
    }

    /// Records a problem unless `ok` holds.
    pub fn check(&mut self, ok: bool, field: impl Into<String>, message: impl Into<String>) {
        if !ok {
            self.push(field, message);
        }
    }

    /// Checks that `value` is finite and within `[min, max]`, naming the range in the message.
    pub fn range(&mut self, field: impl Into<String>, value: f64, min: f64, max: f64) {
        if !(value.is_finite() && value >= min && value <= max) {
            self.push(
                field,
                format!("must be a finite number in [{min}, {max}], got {value}"),
            );
        }
    }

    /// Moves every error of `other` in, prefixing its field path with `prefix`.
    pub fn extend_prefixed(&mut self, prefix: &str, other: ValidationErrors) {
        for e in other.errors {
            let field = join_path(prefix, &e.field);
            self.errors.push(FieldError {
                field,
                message: e.message,
            });
        }
    }

    /// True when no problem was recorded.
    pub fn is_empty(&self) -> bool {
        self.errors.is_empty()
    }

    /// `Ok(value)` when no problem was recorded, the errors otherwise.
    pub fn into_result<T>(self, value: T) -> Result<T, ValidationErrors> {
        if self.is_empty() {
            Ok(value)
        } else {
            Err(self)
        }
    }
}

impl fmt::Display for ValidationErrors {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for (i, e) in self.errors.iter().enumerate() {
            if i > 0 {
                writeln!(f)?;
            }
            if e.field.is_empty() {
                write!(f, "{}", e.message)?;
            } else {
                write!(f, "{}: {}", e.field, e.message)?;
            }
        }
        Ok(())
    }
}

impl std::error::Error for ValidationErrors {}

/// Joins two field paths (`model` + `bands[0]` = `model.bands[0]`).
pub fn join_path(prefix: &str, field: &str) -> String {
    match (prefix.is_empty(), field.is_empty()) {
        (true, _) => field.to_string(),
        (false, true) => prefix.to_string(),
        (false, false) if field.starts_with('[') => format!("{prefix}{field}"),
        (false, false) => format!("{prefix}.{field}"),
    }
}

/// Deserialises `value` into `T`, turning a serde failure (unknown field, wrong type, missing
/// field) into a [`ValidationErrors`] that names the field's path under `prefix`.
///
/// Serde stops at the first structural error, so this reports one; range checks done after
/// deserialisation report all of theirs at once.
pub fn from_value<T: DeserializeOwned>(
    value: &serde_json::Value,
    prefix: &str,
) -> Result<T, ValidationErrors> {
    serde_path_to_error::deserialize(value).map_err(|err| {
        let path = err.path().to_string();
        let path = if path == "." { String::new() } else { path };
        ValidationErrors::single(join_path(prefix, &path), err.into_inner().to_string())
    })
}

/// Parses JSON text into `T`, reporting syntax errors with their line and column and structural
/// errors with the field's path.
pub fn from_json_str<T: DeserializeOwned>(text: &str) -> Result<T, ValidationErrors> {
    let value: serde_json::Value = serde_json::from_str(text)
        .map_err(|e| ValidationErrors::single("", format!("malformed JSON: {e}")))?;
    from_value(&value, "")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Debug, Deserialize)]
    #[serde(deny_unknown_fields)]
    #[allow(dead_code)]
    struct Inner {
        span: f64,
    }

    #[derive(Debug, Deserialize)]
    #[serde(deny_unknown_fields)]
    #[allow(dead_code)]
    struct Outer {
        bridge: Inner,
        bands: Vec<Inner>,
    }

    #[test]
    fn serde_errors_name_the_field_path() {
        let v =
            serde_json::json!({"bridge": {"span": 1.0}, "bands": [{"span": 1.0}, {"span": "x"}]});
        let err = from_value::<Outer>(&v, "model").unwrap_err();
        assert_eq!(err.errors[0].field, "model.bands[1].span");
        let v = serde_json::json!({"bridge": {"span": 1.0, "spam": 2}, "bands": []});
        let err = from_value::<Outer>(&v, "").unwrap_err();
        assert_eq!(err.errors[0].field, "bridge.spam");
        assert!(err.errors[0].message.contains("unknown field"));
    }

    #[test]
    fn range_reports_bounds_and_rejects_nan() {
        let mut e = ValidationErrors::new();
        e.range("speed", f64::NAN, 0.0, 100.0);
        e.range("speed", 50.0, 0.0, 100.0);
        e.range("span", -1.0, 0.1, 1000.0);
        assert_eq!(e.errors.len(), 2);
        assert!(e.errors[1].message.contains("[0.1, 1000]"));
    }
}
