//! Why a scenario could not be loaded, and how an error of the TOML reader becomes one that
//! names the field: the reader gives a position only, so the field is found by looking the
//! position up in the document's own tree of spans.

use super::lines;
use super::road::FieldError;
use std::ops::Range;
use toml::de::{DeTable, DeValue};
use toml::Spanned;

/// Why a scenario could not be loaded: always names the file, and the field where it applies.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ScenarioError {
    #[error("{file}: cannot read: {reason}")]
    Io { file: String, reason: String },
    /// Not TOML (no field), or TOML of the wrong shape: a wrong type, an unknown or missing key.
    #[error(
        "{file}{}: {}{reason}",
        line.map(|l| format!(":{l}")).unwrap_or_default(),
        field.as_ref().map(|f| format!("field `{f}`: ")).unwrap_or_default()
    )]
    Parse {
        file: String,
        line: Option<usize>,
        field: Option<String>,
        reason: String,
    },
    /// A value out of range or inconsistent with another, or a road kind's field missing or
    /// out of place.
    #[error("{file}{}: field `{field}`: {reason}", line.map(|l| format!(":{l}")).unwrap_or_default())]
    Invalid {
        file: String,
        line: Option<usize>,
        field: String,
        reason: String,
    },
    #[error("unknown scenario `{name}`: not a registered name ({known}) nor an existing file")]
    Unknown { name: String, known: String },
    #[error(
        "unknown scenario version `{id}`: `{name}` ({file}) is `{found}`; versions available: \
         {available}"
    )]
    UnknownVersion {
        id: String,
        name: String,
        file: String,
        found: String,
        available: String,
    },
}

/// The error of reading `text` into a `Scenario`, with its line and, past the syntax, its field.
pub(super) fn from_toml_error(text: &str, file: &str, e: &toml::de::Error) -> ScenarioError {
    let message = e.message().trim();
    let line = e.span().map(|s| lines::line_of_offset(text, s.start));
    if let Some(f) = FieldError::parse(message) {
        return ScenarioError::Invalid {
            file: file.to_string(),
            line: lines::line_of_field(text, &f.field).or(line),
            field: f.field,
            reason: f.reason,
        };
    }
    // A document that does not parse has a syntax error, which belongs to no field.
    let field = match (DeTable::parse(text), e.span()) {
        (Ok(doc), Some(span)) => field_at(doc.get_ref(), &span, message),
        (Ok(_), None) => missing_name(message).map(str::to_string),
        (Err(_), _) => None,
    };
    ScenarioError::Parse {
        file: file.to_string(),
        line,
        field,
        reason: message.to_string(),
    }
}

/// The dotted field an error's span points at: a key (an unknown field), a value (a wrong
/// type), or a table (a missing field, whose name the message gives).
fn field_at(doc: &DeTable, span: &Range<usize>, message: &str) -> Option<String> {
    let at = path_of_span(doc, span, "");
    match (at, missing_name(message)) {
        (Some(table), Some(name)) if !table.is_empty() => Some(format!("{table}.{name}")),
        (_, Some(name)) => Some(name.to_string()),
        (Some(path), None) if !path.is_empty() => Some(path),
        _ => None,
    }
}

/// `name` of serde's "missing field `name`".
fn missing_name(message: &str) -> Option<&str> {
    message
        .strip_prefix("missing field `")?
        .split_once('`')
        .map(|(name, _)| name)
}

/// Path of the key or value whose span is exactly `span`, under `prefix`. Elements of an
/// array of tables are `list[k]`; an element of an array of numbers is the array's field.
fn path_of_span(table: &DeTable, span: &Range<usize>, prefix: &str) -> Option<String> {
    for (key, value) in table.iter() {
        let path = match prefix {
            "" => key.get_ref().to_string(),
            _ => format!("{prefix}.{}", key.get_ref()),
        };
        if key.span() == *span || value.span() == *span {
            return Some(path);
        }
        if let Some(found) = path_in_value(value, span, &path) {
            return Some(found);
        }
    }
    None
}

fn path_in_value(value: &Spanned<DeValue>, span: &Range<usize>, path: &str) -> Option<String> {
    match value.get_ref() {
        DeValue::Table(t) => path_of_span(t, span, path),
        DeValue::Array(items) => items.iter().enumerate().find_map(|(k, item)| {
            let element = format!("{path}[{k}]");
            match item.get_ref() {
                DeValue::Table(_) if item.span() == *span => Some(element),
                DeValue::Table(_) => path_in_value(item, span, &element),
                _ if item.span() == *span => Some(path.to_string()),
                _ => path_in_value(item, span, path),
            }
        }),
        _ => None,
    }
}
