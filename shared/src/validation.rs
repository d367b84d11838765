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
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct FieldError {
    /// Path of the offending field, dotted with `[i]` for array elements (`bridge.span`,
    /// `model.bands[0].max_hz`); empty for the document itself.
    pub field: String,
    /// What is wrong and what is allowed, for a person to act on.
    pub message: String,
}

/// Most problems one document reports: a document with thousands of bad fields gets a bounded
/// answer, the last entry saying that more were left out.
pub const MAX_REPORTED: usize = 100;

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

    /// Records one problem; past [`MAX_REPORTED`] problems only a final note is kept.
    pub fn push(&mut self, field: impl Into<String>, message: impl Into<String>) {
        match self.errors.len() {
            n if n < MAX_REPORTED => self.errors.push(FieldError {
                field: field.into(),
                message: message.into(),
            }),
            MAX_REPORTED => self.errors.push(FieldError {
                field: String::new(),
                message: format!(
                    "more problems were found; only the first {MAX_REPORTED} are listed"
                ),
            }),
            _ => {}
        }
    }

    /// True when the report is full and further problems would be dropped: a caller may stop
    /// checking.
    pub fn is_full(&self) -> bool {
        self.errors.len() > MAX_REPORTED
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
            self.push(join_path(prefix, &e.field), e.message);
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

/// Parses JSON text into `T`, reporting syntax errors with their line and column, duplicate
/// keys and structural errors with the field's path.
pub fn from_json_str<T: DeserializeOwned>(text: &str) -> Result<T, ValidationErrors> {
    from_value(&parse_json(text)?, "")
}

/// Parses JSON text into a value, refusing a key given twice in one object (which serde_json
/// would silently resolve to its last value) with an error naming the key's path. Syntax errors
/// are reported with their line and column. Time and memory are linear in the text's length.
pub fn parse_json(text: &str) -> Result<serde_json::Value, ValidationErrors> {
    parse_json_slice(text.as_bytes())
}

/// [`parse_json`] of raw bytes (UTF-8 is checked by the parser).
pub fn parse_json_slice(bytes: &[u8]) -> Result<serde_json::Value, ValidationErrors> {
    let duplicate = std::cell::RefCell::new(None);
    let mut de = serde_json::Deserializer::from_slice(bytes);
    let seed = unique::Unique {
        path: String::new(),
        duplicate: &duplicate,
    };
    let parsed = serde::de::DeserializeSeed::deserialize(seed, &mut de).and_then(|v| {
        de.end()?;
        Ok(v)
    });
    match (parsed, duplicate.into_inner()) {
        (_, Some(path)) => Err(ValidationErrors::single(
            path,
            "is given twice: every key of an object must be unique",
        )),
        (Ok(v), None) => Ok(v),
        (Err(e), None) => Err(ValidationErrors::single("", format!("malformed JSON: {e}"))),
    }
}

/// A JSON value built while checking that no object repeats a key.
mod unique {
    use super::join_path;
    use serde::de::{DeserializeSeed, Error, MapAccess, SeqAccess, Visitor};
    use serde_json::{Map, Number, Value};
    use std::cell::RefCell;
    use std::fmt;

    /// Deserialises the value at `path`; on a repeated key records its path in `duplicate`.
    pub(super) struct Unique<'a> {
        pub(super) path: String,
        pub(super) duplicate: &'a RefCell<Option<String>>,
    }

    impl<'de> DeserializeSeed<'de> for Unique<'_> {
        type Value = Value;
        fn deserialize<D: serde::Deserializer<'de>>(self, d: D) -> Result<Value, D::Error> {
            d.deserialize_any(self)
        }
    }

    impl<'de> Visitor<'de> for Unique<'_> {
        type Value = Value;

        fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
            f.write_str("a JSON value")
        }
        fn visit_bool<E: Error>(self, v: bool) -> Result<Value, E> {
            Ok(Value::Bool(v))
        }
        fn visit_i64<E: Error>(self, v: i64) -> Result<Value, E> {
            Ok(Value::Number(v.into()))
        }
        fn visit_u64<E: Error>(self, v: u64) -> Result<Value, E> {
            Ok(Value::Number(v.into()))
        }
        fn visit_f64<E: Error>(self, v: f64) -> Result<Value, E> {
            Ok(Number::from_f64(v).map_or(Value::Null, Value::Number))
        }
        fn visit_str<E: Error>(self, v: &str) -> Result<Value, E> {
            Ok(Value::String(v.to_string()))
        }
        fn visit_string<E: Error>(self, v: String) -> Result<Value, E> {
            Ok(Value::String(v))
        }
        fn visit_unit<E: Error>(self) -> Result<Value, E> {
            Ok(Value::Null)
        }
        fn visit_none<E: Error>(self) -> Result<Value, E> {
            Ok(Value::Null)
        }
        fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<Value, A::Error> {
            let mut out = Vec::new();
            loop {
                let seed = Unique {
                    path: format!("{}[{}]", self.path, out.len()),
                    duplicate: self.duplicate,
                };
                match seq.next_element_seed(seed)? {
                    Some(v) => out.push(v),
                    None => return Ok(Value::Array(out)),
                }
            }
        }
        fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<Value, A::Error> {
            let mut out = Map::new();
            while let Some(key) = map.next_key::<String>()? {
                let path = join_path(&self.path, &key);
                if out.contains_key(&key) {
                    *self.duplicate.borrow_mut() = Some(path);
                    return Err(A::Error::custom("duplicate key"));
                }
                let seed = Unique {
                    path,
                    duplicate: self.duplicate,
                };
                let value = map.next_value_seed(seed)?;
                out.insert(key, value);
            }
            Ok(Value::Object(out))
        }
    }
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
    fn duplicate_keys_are_refused_naming_the_key() {
        let e = parse_json(r#"{"model": {"speed": {"min": 1, "min": 2}}}"#).unwrap_err();
        assert_eq!(e.errors[0].field, "model.speed.min");
        let e = parse_json(r#"{"bands": [{"a": 1}, {"b": 1, "b": 2}]}"#).unwrap_err();
        assert_eq!(e.errors[0].field, "bands[1].b");
        let e = parse_json(r#"{"a": 1, "a": 1}"#).unwrap_err();
        assert_eq!(e.errors[0].field, "a");
        let text = r#"{"a": [1, 2.5, -3, "x", null, true, {"b": {}}]}"#;
        let v: serde_json::Value = serde_json::from_str(text).unwrap();
        assert_eq!(parse_json(text).unwrap(), v);
        let e = parse_json(r#"{"a": 1} x"#).unwrap_err();
        assert!(e.errors[0].message.contains("malformed JSON"), "{e}");
        assert!(parse_json("{\"a\": ").unwrap_err().errors[0]
            .message
            .contains("line 1"));
    }

    #[test]
    fn reports_are_bounded() {
        let mut e = ValidationErrors::new();
        for i in 0..10 * MAX_REPORTED {
            e.push(format!("f{i}"), "bad");
        }
        assert_eq!(e.errors.len(), MAX_REPORTED + 1);
        assert!(e.is_full());
        assert_eq!(e.errors[MAX_REPORTED].field, "");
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
