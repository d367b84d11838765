//! A JSON text indented for a person without parsing its numbers: `5` stays `5` and `5.0`
//! stays `5.0`, as the server wrote them (a parse into `f64` and back would print `5.0` for
//! both, or lose digits).

/// `text` (valid JSON) indented by two spaces per level, one member or element per line, as
/// `serde_json::to_string_pretty` lays it out, every token kept as written.
pub fn pretty(text: &str) -> String {
    let mut out = String::with_capacity(text.len() * 2);
    let mut depth = 0usize;
    let mut in_string = false;
    let mut escaped = false;
    let mut chars = text.chars().peekable();
    let newline = |out: &mut String, depth: usize| {
        out.push('\n');
        out.extend(std::iter::repeat_n(' ', 2 * depth));
    };
    while let Some(c) = chars.next() {
        if in_string {
            out.push(c);
            match (escaped, c) {
                (true, _) => escaped = false,
                (false, '\\') => escaped = true,
                (false, '"') => in_string = false,
                _ => {}
            }
            continue;
        }
        match c {
            '"' => {
                in_string = true;
                out.push(c);
            }
            '{' | '[' => {
                out.push(c);
                // An empty object or array stays on its line.
                while chars.peek().is_some_and(|c| c.is_whitespace()) {
                    chars.next();
                }
                if let Some(&close @ ('}' | ']')) = chars.peek() {
                    out.push(close);
                    chars.next();
                } else {
                    depth += 1;
                    newline(&mut out, depth);
                }
            }
            '}' | ']' => {
                depth = depth.saturating_sub(1);
                newline(&mut out, depth);
                out.push(c);
            }
            ',' => {
                out.push(c);
                newline(&mut out, depth);
            }
            ':' => out.push_str(": "),
            c if c.is_whitespace() => {}
            c => out.push(c),
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lays_out_as_serde_json_does_and_keeps_numbers_as_written() {
        let value = serde_json::json!({"a": [1, 2.5, {"b": "x, \"y\": [z]"}], "c": {}, "d": [],
            "e": null, "f": true});
        let compact = value.to_string();
        assert_eq!(
            pretty(&compact),
            serde_json::to_string_pretty(&value).unwrap()
        );
        assert_eq!(
            pretty(r#"{"from": 5, "to": 10.0, "e": 1e-3}"#),
            "{\n  \"from\": 5,\n  \"to\": 10.0,\n  \"e\": 1e-3\n}"
        );
        assert_eq!(pretty(r#"{"s": "a\\"}"#), "{\n  \"s\": \"a\\\\\"\n}");
    }
}
