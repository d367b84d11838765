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
    pub(crate) fn is_full(&self) -> bool {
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
    pub(crate) fn extend_prefixed(&mut self, prefix: &str, other: ValidationErrors) {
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

/// Whether `text` holds a character that is not text but a command to whatever displays it:
/// a control character (C0, DEL, C1: line breaks, escape sequences) or a bidirectional
/// override or isolate, which reorders what a terminal or page shows. Names may hold none,
/// so a name cannot rewrite a terminal, forge a line, or make an SVG ill-formed XML.
pub fn has_control(text: &str) -> bool {
    text.chars().any(|c| {
        c.is_control()
            || matches!(c, '\u{2028}' | '\u{2029}' | '\u{202A}'..='\u{202E}' | '\u{2066}'..='\u{2069}')
    })
}

/// Joins two field paths (`model` + `bands[0]` = `model.bands[0]`).
pub(crate) fn join_path(prefix: &str, field: &str) -> String {
    match (prefix.is_empty(), field.is_empty()) {
        (true, _) => field.to_string(),
        (false, true) => prefix.to_string(),
        (false, false) if field.starts_with('[') => format!("{prefix}{field}"),
        (false, false) => format!("{prefix}.{field}"),
    }
}

/// Deserialises `value` into `T`, turning serde failures (unknown field, wrong type, missing
/// field) into a [`ValidationErrors`] that names each field's path under `prefix` and says what
/// is allowed in words (`must be an integer in [0, 4294967295], got the string "many"`).
///
/// Serde stops at the first structural error; to report every bad field at once, the failing
/// field is taken out of a copy of the document (an unknown field), or given a placeholder of
/// its expected kind (a wrong type), and the copy is read again, until it reads or no further
/// progress can be made (a missing field, an error inside an array).
pub fn from_value<T: DeserializeOwned>(
    value: &serde_json::Value,
    prefix: &str,
) -> Result<T, ValidationErrors> {
    let first = match serde_path_to_error::deserialize(value) {
        Ok(parsed) => return Ok(parsed),
        Err(err) => err,
    };
    let mut errors = ValidationErrors::new();
    let mut copy = value.clone();
    let mut next = Some(first);
    while let Some(err) = next.take() {
        let steps: Vec<structural::Step> = err.path().iter().map(structural::Step::of).collect();
        let mut path = err.path().to_string();
        if path == "." {
            path.clear();
        }
        let structural = structural::explain(&err.into_inner().to_string());
        if let Some(name) = &structural.missing {
            path = join_path(&path, name);
        }
        let field = join_path(prefix, &path);
        if errors.errors.iter().any(|e| e.field == field) {
            break;
        }
        errors.push(field, structural.message);
        // A field no placeholder can stand in for is taken out instead: a defaulted field then
        // reads past it, a required one comes back as missing and ends the report.
        if errors.is_full()
            || !(structural::repair(&mut copy, &steps, structural.placeholder)
                || structural::repair(&mut copy, &steps, structural::Repair::Remove))
        {
            break;
        }
        match serde_path_to_error::deserialize::<_, T>(&copy) {
            Ok(_) => break,
            Err(err) => next = Some(err),
        }
    }
    Err(errors)
}

/// serde's structural errors in words a person can act on, and how to step past them.
mod structural {
    use serde_json::Value;

    /// One step of a field's path.
    pub(super) enum Step {
        /// An object's member.
        Key(String),
        /// An array's element.
        Index(usize),
    }

    impl Step {
        /// The step of serde_path_to_error's segment (an enum variant or an unknown step is
        /// taken as a member name, which the repair then fails to find).
        pub(super) fn of(segment: &serde_path_to_error::Segment) -> Step {
            use serde_path_to_error::Segment;
            match segment {
                Segment::Seq { index } => Step::Index(*index),
                Segment::Map { key } => Step::Key(key.clone()),
                Segment::Enum { variant } => Step::Key(variant.clone()),
                Segment::Unknown => Step::Key(String::new()),
            }
        }
    }

    /// One structural error explained.
    pub(super) struct Explained {
        /// What is wrong and what is allowed.
        pub(super) message: String,
        /// The name of a missing field (the path then names the object holding it).
        pub(super) missing: Option<String>,
        /// What to do to the copy to read past it.
        pub(super) placeholder: Repair,
    }

    /// How the failing field of the copy is changed to read past it.
    #[derive(Debug, Clone, PartialEq)]
    pub(super) enum Repair {
        /// Take the field out (an unknown field).
        Remove,
        /// Put a value of the expected kind in its place (a wrong type).
        Replace(Value),
        /// Nothing sensible: stop reporting.
        Stop,
    }

    /// The words of serde's message `text` (`invalid type: string "many", expected u32`).
    pub(super) fn explain(text: &str) -> Explained {
        let plain = |message: String, placeholder| Explained {
            message,
            missing: None,
            placeholder,
        };
        if let Some(rest) = text
            .strip_prefix("invalid type: ")
            .or_else(|| text.strip_prefix("invalid value: "))
        {
            if let Some((got, expected)) = rest.rsplit_once(", expected ") {
                let (kind, placeholder) = expected_kind(expected);
                return plain(
                    format!("must be {kind}, got {}", got_text(got)),
                    placeholder,
                );
            }
        }
        if let Some(rest) = text.strip_prefix("unknown field `") {
            let (name, fields) = rest.split_once('`').unwrap_or((rest, ""));
            let allowed = fields
                .trim_start_matches(", expected one of ")
                .trim_start_matches(", expected ")
                .replace('`', "");
            let message = if allowed.is_empty() || allowed.starts_with(", there are no") {
                format!("unknown field `{name}`: this object takes no fields")
            } else {
                format!("unknown field `{name}`: the fields here are {allowed}")
            };
            return plain(message, Repair::Remove);
        }
        if let Some(rest) = text.strip_prefix("unknown variant `") {
            let (name, variants) = rest.split_once('`').unwrap_or((rest, ""));
            let allowed = variants
                .trim_start_matches(", expected one of ")
                .trim_start_matches(", expected ")
                .replace('`', "\"");
            let first = variants.split('`').nth(1).unwrap_or_default();
            return plain(
                format!("must be one of {allowed}, got \"{name}\""),
                Repair::Replace(Value::String(first.to_string())),
            );
        }
        if let Some(rest) = text.strip_prefix("missing field `") {
            let name = rest.trim_end_matches('`').to_string();
            return Explained {
                message: "is required".to_string(),
                missing: Some(name),
                placeholder: Repair::Stop,
            };
        }
        if let Some(rest) = text.strip_prefix("invalid length ") {
            if let Some((got, expected)) = rest.split_once(", expected ") {
                return plain(
                    format!("must be {expected}, got {got} elements"),
                    Repair::Stop,
                );
            }
        }
        if text.starts_with("data did not match any variant of untagged enum") {
            return plain(
                "has none of the allowed shapes (the JSON Schemas in docs/schemas/ list them)"
                    .to_string(),
                Repair::Stop,
            );
        }
        plain(text.to_string(), Repair::Stop)
    }

    /// The expected kind in words, with its range for integers, and a placeholder of that kind.
    fn expected_kind(expected: &str) -> (String, Repair) {
        let int = |min: i128, max: i128| {
            (
                format!("an integer in [{min}, {max}]"),
                Repair::Replace(Value::from(0)),
            )
        };
        match expected {
            "u8" => int(0, u8::MAX.into()),
            "u16" => int(0, u16::MAX.into()),
            "u32" => int(0, u32::MAX.into()),
            "u64" | "usize" => int(0, u64::MAX.into()),
            "i8" => int(i8::MIN.into(), i8::MAX.into()),
            "i16" => int(i16::MIN.into(), i16::MAX.into()),
            "i32" => int(i32::MIN.into(), i32::MAX.into()),
            "i64" | "isize" => int(i64::MIN.into(), i64::MAX.into()),
            "f32" | "f64" => ("a number".into(), Repair::Replace(Value::from(0.0))),
            "a boolean" => ("true or false".into(), Repair::Replace(Value::Bool(false))),
            "a string" => ("a string".into(), Repair::Replace(Value::from(""))),
            "a sequence" => ("an array".into(), Repair::Stop),
            e if e.starts_with("struct ") || e == "a map" => ("an object".into(), Repair::Stop),
            // An enum of names (serde's externally tagged enums).
            "string or map" => (
                "one of its allowed names, as a string (docs/schemas/ lists them)".into(),
                Repair::Stop,
            ),
            e => (e.to_string(), Repair::Stop),
        }
    }

    /// serde's description of the value given, as JSON a person wrote it.
    fn got_text(got: &str) -> String {
        let quoted = |prefix: &str| {
            got.strip_prefix(prefix)
                .map(|v| v.trim_matches('`').to_string())
        };
        if let Some(s) = got.strip_prefix("string ") {
            return format!("the string {s}");
        }
        if let Some(v) = quoted("integer ")
            .or_else(|| quoted("floating point "))
            .or_else(|| quoted("boolean "))
        {
            return v;
        }
        match got {
            "map" => "an object".into(),
            "sequence" => "an array".into(),
            "unit" | "null" => "null".into(),
            other => other.to_string(),
        }
    }

    /// Applies `repair` at `path` in `value`; false when it cannot (the field is an array
    /// element: removing it would shift the indices of later errors).
    pub(super) fn repair(value: &mut Value, path: &[Step], repair: Repair) -> bool {
        let Some((Step::Key(key), parents)) = path.split_last() else {
            return false;
        };
        let mut at = value;
        for step in parents {
            let next = match step {
                Step::Key(k) => at.get_mut(k.as_str()),
                Step::Index(i) => at.get_mut(*i),
            };
            match next {
                Some(v) => at = v,
                None => return false,
            }
        }
        let Value::Object(obj) = at else {
            return false;
        };
        match repair {
            Repair::Remove => obj.remove(key).is_some(),
            Repair::Replace(v) => obj.insert(key.to_string(), v).is_some(),
            Repair::Stop => false,
        }
    }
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
    read_json_slice(bytes).map_err(JsonError::into_errors)
}

/// Why JSON text gave no value.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum JsonError {
    /// Not JSON, or JSON no value can hold: a syntax error, a number beyond the range of
    /// `f64` (`1e309`), nesting deeper than 128 arrays and objects, a string escape that is a
    /// lone surrogate (no Unicode character). The error names the field it was found in
    /// (empty for the document itself) with the line and column.
    Malformed(ValidationErrors),
    /// A key given twice in one object, named by its path.
    Duplicate(ValidationErrors),
}

impl JsonError {
    /// The field errors, whichever kind.
    pub fn into_errors(self) -> ValidationErrors {
        match self {
            JsonError::Malformed(e) | JsonError::Duplicate(e) => e,
        }
    }
}

/// Reads JSON bytes into a value, telling text that is not JSON (or no value can hold) from a
/// repeated key, each naming its field. Time and memory are linear in the text's length.
pub fn read_json_slice(bytes: &[u8]) -> Result<serde_json::Value, JsonError> {
    let duplicate = std::cell::RefCell::new(None);
    let failed = std::cell::RefCell::new(None);
    let mut de = serde_json::Deserializer::from_slice(bytes);
    let seed = unique::Unique {
        path: String::new(),
        duplicate: &duplicate,
        failed: &failed,
    };
    let parsed = serde::de::DeserializeSeed::deserialize(seed, &mut de).and_then(|v| {
        de.end()?;
        Ok(v)
    });
    match (parsed, duplicate.into_inner()) {
        (_, Some(path)) => Err(JsonError::Duplicate(ValidationErrors::single(
            path,
            "is given twice: every key of an object must be unique",
        ))),
        (Ok(v), None) => Ok(v),
        (Err(e), None) => Err(JsonError::Malformed(ValidationErrors::single(
            failed.into_inner().unwrap_or_default(),
            format!("malformed JSON: {e}"),
        ))),
    }
}

/// A JSON value built while checking that no object repeats a key.
mod unique {
    use super::join_path;
    use serde::de::{DeserializeSeed, Error, MapAccess, SeqAccess, Visitor};
    use serde_json::{Map, Number, Value};
    use std::cell::RefCell;
    use std::fmt;

    /// Deserialises the value at `path`; on a repeated key records its path in `duplicate`,
    /// and on any other error the path of the innermost value that failed in `failed`.
    pub(super) struct Unique<'a> {
        pub(super) path: String,
        pub(super) duplicate: &'a RefCell<Option<String>>,
        pub(super) failed: &'a RefCell<Option<String>>,
    }

    impl<'de> DeserializeSeed<'de> for Unique<'_> {
        type Value = Value;
        fn deserialize<D: serde::Deserializer<'de>>(self, d: D) -> Result<Value, D::Error> {
            let (path, failed) = (self.path.clone(), self.failed);
            d.deserialize_any(self).inspect_err(|_| {
                // The innermost value fails first; its parents keep its path.
                failed.borrow_mut().get_or_insert(path);
            })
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
                    failed: self.failed,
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
                    failed: self.failed,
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

    #[test]
    fn control_characters_and_bidi_overrides_are_not_text() {
        for bad in [
            "a\u{1}",
            "line\r\nforged",
            "\u{1b}[2J",
            "x\u{7f}",
            "\u{85}",
            "a\u{202E}b",
        ] {
            assert!(has_control(bad), "{bad:?}");
        }
        for good in ["0.707-1.41 Hz", "é", "e\u{301}", "Straße", "桥"] {
            assert!(!has_control(good), "{good:?}");
        }
    }

    #[test]
    fn json_no_value_can_hold_is_malformed_and_names_its_field() {
        let malformed = |text: &str| match read_json_slice(text.as_bytes()) {
            Err(JsonError::Malformed(e)) => e.errors[0].clone(),
            other => panic!("{text}: {other:?}"),
        };
        let e = malformed(r#"{"samples": 1e309}"#);
        assert_eq!(e.field, "samples");
        assert!(e.message.contains("number out of range"), "{}", e.message);
        for lone in [r#"{"name": "a\ud800b"}"#, r#"{"name": "a\udc00"}"#] {
            let e = malformed(lone);
            assert_eq!(e.field, "name");
            assert!(e.message.contains("escape"), "{}", e.message);
        }
        let deep = format!("{}{}", "[".repeat(129), "]".repeat(129));
        assert!(malformed(&deep).message.contains("recursion limit"));
        let nested = format!("{{\"a\": {}1{}}}", "[".repeat(100), "]".repeat(100));
        assert!(
            read_json_slice(nested.as_bytes()).is_ok(),
            "101 levels are allowed"
        );
        assert!(matches!(
            read_json_slice(br#"{"a": 1, "a": 2}"#),
            Err(JsonError::Duplicate(_))
        ));
    }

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

    #[derive(Debug, Deserialize)]
    #[serde(deny_unknown_fields)]
    #[allow(dead_code)]
    struct Counts {
        samples: u32,
        seed: u64,
        level: f64,
        second_order: bool,
        #[serde(default)]
        sampler: Option<Sampler>,
    }

    #[derive(Debug, Deserialize)]
    #[serde(rename_all = "snake_case")]
    #[allow(dead_code)]
    enum Sampler {
        Sobol,
        Random,
    }

    #[test]
    fn every_bad_field_is_reported_at_once_in_words() {
        let v = serde_json::json!({"samples": "many", "seed": -1, "level": "high",
                                   "second_order": 1, "sampler": "lhs", "sample": 8, "x": 1});
        let err = from_value::<Counts>(&v, "model").unwrap_err();
        let mut got: Vec<(&str, &str)> = err
            .errors
            .iter()
            .map(|e| (e.field.as_str(), e.message.as_str()))
            .collect();
        // In the order serde met them, which is the map's; sorted here by field.
        got.sort();
        assert_eq!(
            got,
            [
                ("model.level", "must be a number, got the string \"high\""),
                ("model.sample", "unknown field `sample`: the fields here are samples, seed, level, second_order, sampler"),
                ("model.sampler", "must be one of \"sobol\" or \"random\", got \"lhs\""),
                ("model.samples", "must be an integer in [0, 4294967295], got the string \"many\""),
                ("model.second_order", "must be true or false, got 1"),
                ("model.seed", "must be an integer in [0, 18446744073709551615], got -1"),
                ("model.x", "unknown field `x`: the fields here are samples, seed, level, second_order, sampler"),
            ]
        );
    }

    #[test]
    fn a_missing_field_is_named_itself() {
        let v = serde_json::json!({"samples": 8, "seed": 1, "level": 0.5});
        let err = from_value::<Counts>(&v, "").unwrap_err();
        assert_eq!(err.errors.len(), 1);
        assert_eq!(err.errors[0].field, "second_order");
        assert_eq!(err.errors[0].message, "is required");
        let v = serde_json::json!({"samples": 8, "seed": 1, "level": 0.5, "second_order": true});
        assert!(from_value::<Counts>(&v, "").is_ok());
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
