//! Turning request text into request types: JSON bodies (a UTF-8 byte-order mark is accepted and
//! dropped) and query strings. A failure names the field it happened at, as the same dotted path
//! the validation uses (`consist[2].vehicle.length_m`; the empty path is the whole body), and says
//! what was wrong in words a person reads, not serde's type names.

use serde::de::DeserializeOwned;

/// A request that is not well-formed: bad JSON, a wrong type, a missing or unknown field.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{}{message}", if field.is_empty() { String::new() } else { format!("{field}: ") })]
pub struct DecodeError {
    /// Dotted path of the field the text failed at; empty for the body as a whole.
    pub field: String,
    /// What is wrong, with the line and column for JSON text.
    pub message: String,
}

/// The UTF-8 byte-order mark, which some editors write at the start of a file.
const BOM: &[u8] = b"\xEF\xBB\xBF";

/// serde_json's "number out of range", in words: a number beyond what a 64-bit float holds.
const NUMBER_OUT_OF_RANGE: &str = "is a number out of range (a JSON number here must be within ±1.8e308)";

/// Decodes a JSON document.
pub fn json<T: DeserializeOwned>(bytes: &[u8]) -> Result<T, DecodeError> {
    let bytes = bytes.strip_prefix(BOM).unwrap_or(bytes);
    let mut de = serde_json::Deserializer::from_slice(bytes);
    let value = serde_path_to_error::deserialize(&mut de).map_err(|e| {
        let mut d = json_error(&e);
        // A syntax error inside text that is valid JSON is serde_json's word for an object
        // of "exactly one of" forms given none or several keys.
        let valid = serde_json::from_slice::<serde::de::IgnoredAny>(bytes).is_ok();
        let syntax = e.inner().classify() == serde_json::error::Category::Syntax;
        if syntax && strip_location(&e.inner().to_string()) == "number out of range" {
            d.message = located(e.inner(), NUMBER_OUT_OF_RANGE);
        } else if valid && syntax && !d.field.is_empty() && !d.message.starts_with("has too many values") {
            d.message = located(e.inner(), "must name exactly one of its forms (one key; see the schema's oneOf)");
        }
        d
    })?;
    de.end().map_err(|e| DecodeError { field: String::new(), message: located(&e, "text after the JSON value") })?;
    Ok(value)
}

/// Decodes a URL query string (`a=1&b=x`).
pub fn query<T: DeserializeOwned>(query: &str) -> Result<T, DecodeError> {
    let de = serde_urlencoded::Deserializer::new(form_urlencoded::parse(query.as_bytes()));
    serde_path_to_error::deserialize(de).map_err(|e| {
        let (field, message) = split_field(&path(e.path()), &human(&e.inner().to_string()));
        DecodeError { field, message }
    })
}

fn json_error(e: &serde_path_to_error::Error<serde_json::Error>) -> DecodeError {
    let inner = e.inner();
    let path = path(e.path());
    let message = strip_location(&inner.to_string());
    let what = match inner.classify() {
        // serde_json's word for a fixed-size array given too many values.
        serde_json::error::Category::Syntax if message == "trailing characters" && !path.is_empty() => {
            "has too many values".to_string()
        }
        serde_json::error::Category::Syntax => "not valid JSON".to_string(),
        serde_json::error::Category::Eof => "the JSON text ends early".to_string(),
        serde_json::error::Category::Io => "the body could not be read".to_string(),
        serde_json::error::Category::Data => human(&message),
    };
    let (field, what) = split_field(&path, &what);
    DecodeError { field, message: located(inner, &what) }
}

/// The dotted path of a serde path; the root is the empty string. A syntax error leaves an
/// unknown last segment (`?`): the path ends before it.
fn path(p: &serde_path_to_error::Path) -> String {
    let s = p.to_string();
    let s = match s.find('?') {
        Some(i) => s[..i].trim_end_matches('.').to_string(),
        None => s,
    };
    if s == "." {
        String::new()
    } else {
        s
    }
}

/// A missing field is reported by serde at its parent: name the field itself.
fn split_field(path: &str, what: &str) -> (String, String) {
    if let Some(rest) = what.strip_prefix("missing field `") {
        if let Some(name) = rest.strip_suffix('`') {
            let field = if path.is_empty() { name.to_string() } else { format!("{path}.{name}") };
            return (field, "required".to_string());
        }
    }
    (path.to_string(), what.to_string())
}

fn located(e: &serde_json::Error, what: &str) -> String {
    if e.line() == 0 {
        what.to_string()
    } else {
        format!("{what} (line {}, column {})", e.line(), e.column())
    }
}

fn strip_location(message: &str) -> String {
    match message.rfind(" at line ") {
        Some(i) => message[..i].to_string(),
        None => message.to_string(),
    }
}

/// What serde expected, in words (its messages name Rust types: `f64`, `struct AdhesionSpec`).
fn expected(what: &str) -> String {
    let w = what.trim();
    let words = if w == "f64" || w == "f32" || w.contains("float") {
        "a number"
    } else if ["u8", "u16", "u32", "u64", "usize"].contains(&w) {
        "a whole number, 0 or more"
    } else if ["i8", "i16", "i32", "i64", "isize"].contains(&w) {
        "a whole number"
    } else if w.starts_with("struct ") || w == "a map" {
        "an object"
    } else if w.starts_with("enum ") {
        "one of the listed names"
    } else if w == "a boolean" || w == "bool" {
        "true or false"
    } else if w.starts_with("a string") {
        "a string"
    } else if w == "a sequence" || w.starts_with("an array") || w.starts_with("a tuple") {
        return w.replace("a sequence", "an array").replace("a tuple", "an array");
    } else if w == "unit" {
        "null"
    } else {
        return w.to_string();
    };
    words.to_string()
}

/// serde's "invalid type: X, expected Y" and friends, rephrased.
fn human(message: &str) -> String {
    if let Some(rest) = message.strip_prefix("invalid type: ") {
        if let Some((got, want)) = rest.split_once(", expected ") {
            return format!("must be {}, got {}", expected(want), got_words(got));
        }
    }
    if let Some(rest) = message.strip_prefix("invalid value: ") {
        if let Some((got, want)) = rest.split_once(", expected ") {
            return format!("must be {}, got {}", expected(want), got_words(got));
        }
    }
    if let Some(rest) = message.strip_prefix("invalid length ") {
        if let Some((n, want)) = rest.split_once(", expected ") {
            return format!("must be {}, got {n} values", expected(want));
        }
    }
    if message.starts_with("unknown variant") {
        return message.replacen("unknown variant", "unknown name", 1);
    }
    if message.contains("invalid float literal") || message.contains("invalid digit") {
        return "must be a number".to_string();
    }
    message.to_string()
}

fn got_words(got: &str) -> String {
    let got = got.replace("floating point `", "the number `").replace("integer `", "the number `");
    got.replace("map", "an object").replace("sequence", "an array").replace("unit value", "null")
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde::Deserialize;

    #[derive(Debug, Deserialize)]
    #[serde(deny_unknown_fields)]
    #[allow(dead_code)]
    struct Inner {
        x_m: f64,
        n: Option<u32>,
        row: Option<[f64; 2]>,
    }

    #[derive(Debug, Deserialize)]
    #[serde(deny_unknown_fields)]
    #[allow(dead_code)]
    struct Outer {
        speed_kmh: f64,
        items: Vec<Inner>,
    }

    fn fail(text: &str) -> DecodeError {
        json::<Outer>(text.as_bytes()).unwrap_err()
    }

    /// Each text fails at `field` with a message containing `words`, and no Rust type name.
    fn check(cases: &[(&str, &str, &str)]) {
        for (text, field, words) in cases {
            let e = fail(text);
            assert_eq!(e.field, *field, "{text}");
            assert!(e.message.contains(words), "{text}: {}", e.message);
            for rust in ["f64", "u32", "struct", "Vec", "trailing characters"] {
                assert!(!e.message.contains(rust), "{text}: {}", e.message);
            }
        }
    }

    #[test]
    fn a_wrong_type_names_the_field_in_words() {
        check(&[
            (r#"{"speed_kmh": "80", "items": []}"#, "speed_kmh", "must be a number, got string \"80\" (line 1"),
            (r#"{"speed_kmh": 80, "items": [{"x_m": 1, "n": -1}]}"#, "items[0].n", "whole number"),
            (r#"{"speed_kmh": 80, "items": 3}"#, "items", "must be an array"),
            (r#"{"speed_kmh": 80, "items": [5]}"#, "items[0]", "must be an object"),
        ]);
    }

    #[test]
    fn rows_of_the_wrong_length_say_so() {
        check(&[
            (r#"{"speed_kmh": 80, "items": [{"x_m": 1, "row": [1, 2, 3]}]}"#, "items[0].row", "too many values"),
            (r#"{"speed_kmh": 80, "items": [{"x_m": 1, "row": [1]}]}"#, "items[0].row", "got 1 values"),
        ]);
    }

    #[test]
    fn missing_and_unknown_fields_are_named() {
        check(&[
            (r#"{"items": []}"#, "speed_kmh", "required"),
            (r#"{"speed_kmh": 1, "items": [{"x_m": 1, "y": 2}]}"#, "items[0].y", "unknown field `y`"),
        ]);
    }

    #[test]
    fn syntax_errors_are_the_whole_body() {
        check(&[(r#"{"speed_kmh": 80,"#, "", "ends early"), (r#"{"speed_kmh": 80, "items": []} x"#, "", "text after")]);
    }

    #[test]
    fn one_of_forms_with_no_or_two_keys_say_so() {
        #[derive(Debug, Deserialize)]
        #[serde(rename_all = "snake_case")]
        #[allow(dead_code)]
        enum Form {
            A(u8),
            B(u8),
        }
        #[derive(Debug, Deserialize)]
        #[allow(dead_code)]
        struct Holder {
            form: Form,
        }
        for text in [r#"{"form": {}}"#, r#"{"form": {"a": 1, "b": 2}}"#] {
            let e = json::<Holder>(text.as_bytes()).unwrap_err();
            assert_eq!(e.field, "form", "{text}");
            assert!(e.message.starts_with("must name exactly one of its forms"), "{text}: {}", e.message);
        }
    }

    #[test]
    fn a_number_beyond_a_float_says_so() {
        let e = json::<Outer>(br#"{"speed_kmh": 1e400, "items": []}"#).unwrap_err();
        assert_eq!(e.field, "speed_kmh");
        assert!(e.message.starts_with(NUMBER_OUT_OF_RANGE), "{}", e.message);
    }

    #[test]
    fn a_byte_order_mark_is_accepted() {
        let mut text = BOM.to_vec();
        text.extend_from_slice(br#"{"speed_kmh": 80, "items": []}"#);
        let v: Outer = json(&text).unwrap();
        assert_eq!(v.speed_kmh, 80.0);
    }

    #[test]
    fn query_errors_name_the_parameter() {
        #[derive(Debug, Deserialize)]
        #[allow(dead_code)]
        struct Q {
            mu: f64,
            n: Option<u32>,
        }
        let e = query::<Q>("mu=abc").unwrap_err();
        assert_eq!(e.field, "mu");
        assert_eq!(e.message, "must be a number");
        let e = query::<Q>("n=2").unwrap_err();
        assert_eq!(e.field, "mu");
        assert_eq!(e.message, "required");
    }
}
