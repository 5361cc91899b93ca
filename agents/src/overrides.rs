//! Dotted `key=value` overrides on any serde config, through its TOML form: the one parser
//! behind `--set` for the agents' configs and the harness's `run.*` settings.
//!
//! A key must already exist in the config's schema (a typo is an error that lists the keys
//! that do exist, never a new setting), the value must have the key's type, and a float must
//! be finite (`nan` and `inf` are valid TOML, never a valid learning rate).

use crate::error::{AgentError, Result};
use serde::{de::DeserializeOwned, Serialize};

/// A config's TOML tree.
pub fn to_tree<T: Serialize>(value: &T) -> Result<toml::Value> {
    toml::Value::try_from(value).map_err(|e| AgentError::Config(e.to_string()))
}

/// Reads a config back from its (edited) TOML tree.
pub fn from_tree<T: DeserializeOwned>(tree: toml::Value) -> Result<T> {
    tree.try_into()
        .map_err(|e: toml::de::Error| AgentError::Config(e.message().to_string()))
}

/// Where a key was looked up, for error messages.
fn place(walked: &[&str]) -> String {
    if walked.is_empty() {
        "the top level".to_string()
    } else {
        format!("`{}`", walked.join("."))
    }
}

/// Splits `key=value`, trimming both.
pub fn split_assignment(assignment: &str) -> Result<(&str, &str)> {
    let (key, raw) = assignment
        .split_once('=')
        .ok_or_else(|| AgentError::Config(format!("override `{assignment}` is not key=value")))?;
    Ok((key.trim(), raw.trim()))
}

/// Parses `raw` as a TOML value; a bare word (an enum name like `relu`) is taken as a string.
fn parse_value(raw: &str) -> toml::Value {
    toml::from_str::<toml::Table>(&format!("v = {raw}"))
        .ok()
        .and_then(|mut t| t.remove("v"))
        .unwrap_or_else(|| toml::Value::String(raw.to_string()))
}

/// Sets the dotted `key` of `tree` to `raw`. `schema` says which keys exist and their types:
/// usually the tree itself, or a copy in which every optional setting is present (an unset
/// `Option` is absent from a TOML tree, yet it can be set).
pub fn set(tree: &mut toml::Value, schema: &toml::Value, key: &str, raw: &str) -> Result<()> {
    let err = |m: String| Err(AgentError::Config(m));
    let parts: Vec<&str> = key.split('.').collect();
    let mut expected = schema;
    for (depth, part) in parts.iter().enumerate() {
        let walked = &parts[..depth];
        let Some(table) = expected.as_table() else {
            return err(format!(
                "`{}` is a value, not a section: `{key}` has no such key",
                walked.join(".")
            ));
        };
        let Some(next) = table.get(*part) else {
            let mut known: Vec<&str> = table.keys().map(String::as_str).collect();
            known.sort_unstable();
            return err(format!(
                "unknown key `{key}`: {} has {}",
                place(walked),
                known.join(", ")
            ));
        };
        expected = next;
    }
    if expected.is_table() {
        return err(format!("`{key}` is a section; set one of its keys"));
    }
    let new = match (expected, parse_value(raw)) {
        (toml::Value::Float(_), toml::Value::Integer(i)) => toml::Value::Float(i as f64),
        // Spellings TOML refuses but a user means as a number (`NaN`, `Infinity`, `1e400`,
        // which overflows): named as what they are, not as a string given for a float.
        (toml::Value::Float(_), toml::Value::String(_))
            if raw.parse::<f64>().is_ok_and(|f| !f.is_finite()) =>
        {
            let why = if raw.to_ascii_lowercase().contains('e') && !raw.contains("inf") {
                " (beyond the largest float)"
            } else {
                ""
            };
            return err(format!("`{key}` must be a finite number, got `{raw}`{why}"));
        }
        (_, toml::Value::Float(f)) if !f.is_finite() => {
            return err(format!("`{key}` must be a finite number, got `{raw}`"))
        }
        (old, new) if std::mem::discriminant(old) == std::mem::discriminant(&new) => new,
        (old, _) => return err(format!("`{key}` expects {}, got `{raw}`", old.type_str())),
    };
    let (leaf, sections) = parts.split_last().expect("a key has at least one part");
    let mut node = tree;
    for part in sections {
        node = node
            .as_table_mut()
            .expect("the schema has this section")
            .entry(part.to_string())
            .or_insert_with(|| toml::Value::Table(Default::default()));
    }
    node.as_table_mut()
        .expect("the schema has this section")
        .insert(leaf.to_string(), new);
    Ok(())
}

/// `value` with every `key=value` of `overrides` applied in order. Keys are checked against
/// `schema` (see [`set`]).
pub fn apply<T, S>(value: &T, schema: &toml::Value, overrides: &[S]) -> Result<T>
where
    T: Serialize + DeserializeOwned,
    S: AsRef<str>,
{
    let mut tree = to_tree(value)?;
    for o in overrides {
        let (key, raw) = split_assignment(o.as_ref())?;
        set(&mut tree, schema, key, raw)?;
        // Read back after each one, so that a value of the right TOML type but out of the
        // field's range (`-1` for a count, `foo` for an enum) names its key.
        from_tree::<T>(tree.clone()).map_err(|e| {
            AgentError::Config(format!("`{key}` = `{raw}`: {}", strip_config_prefix(&e)))
        })?;
    }
    from_tree(tree)
}

/// An error's message without the enum's `config: ` prefix, for re-wrapping.
pub(crate) fn strip_config_prefix(e: &AgentError) -> String {
    match e {
        AgentError::Config(m) => m.clone(),
        other => other.to_string(),
    }
}

/// The first non-finite float anywhere in `tree`, by its dotted key: configs read from files
/// are held to the same rule as `--set`.
pub fn first_non_finite(tree: &toml::Value) -> Option<String> {
    fn walk(node: &toml::Value, path: &mut Vec<String>) -> Option<String> {
        match node {
            toml::Value::Float(f) if !f.is_finite() => Some(path.join(".")),
            toml::Value::Table(t) => t.iter().find_map(|(k, v)| {
                path.push(k.clone());
                let found = walk(v, path);
                path.pop();
                found
            }),
            toml::Value::Array(a) => a.iter().find_map(|v| walk(v, path)),
            _ => None,
        }
    }
    walk(tree, &mut Vec::new())
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde::Deserialize;

    #[derive(Debug, PartialEq, Serialize, Deserialize)]
    struct Inner {
        rate: f64,
        name: String,
    }

    #[derive(Debug, PartialEq, Serialize, Deserialize)]
    struct Outer {
        steps: u64,
        #[serde(default, skip_serializing_if = "Option::is_none")]
        hook: Option<u64>,
        inner: Inner,
    }

    fn outer() -> Outer {
        Outer {
            steps: 5,
            hook: None,
            inner: Inner {
                rate: 0.5,
                name: "a".into(),
            },
        }
    }

    #[test]
    fn sets_known_keys_including_unset_options_through_the_schema() {
        let value = outer();
        let schema = to_tree(&Outer {
            hook: Some(0),
            ..outer()
        })
        .unwrap();
        let got: Outer = apply(&value, &schema, &["steps=7", "hook=3", "inner.rate=2"]).unwrap();
        assert_eq!((got.steps, got.hook, got.inner.rate), (7, Some(3), 2.0));
        // Without the option in the schema, `hook` is unknown.
        let plain = to_tree(&value).unwrap();
        let e = apply::<Outer, _>(&value, &plain, &["hook=3"]).unwrap_err();
        assert!(e.to_string().contains("unknown key `hook`"), "{e}");
    }

    #[test]
    fn refuses_non_finite_floats_wrong_types_sections_and_missing_equals() {
        let value = outer();
        let schema = to_tree(&value).unwrap();
        for (o, want) in [
            ("inner.rate=nan", "must be a finite number"),
            ("inner.rate=inf", "must be a finite number"),
            ("inner.rate=-inf", "must be a finite number"),
            ("steps=1.5", "expects integer"),
            ("inner=3", "is a section"),
            ("steps.x=3", "is a value, not a section"),
            ("inner.rat=1", "`inner` has name, rate"),
            ("steps", "not key=value"),
            ("steps=-1", "`steps` = `-1`: invalid value"),
        ] {
            let e = apply::<Outer, _>(&value, &schema, &[o]).unwrap_err();
            assert!(e.to_string().contains(want), "{o}: {e}");
        }
    }

    #[test]
    fn finds_non_finite_floats_by_key() {
        let mut tree = to_tree(&outer()).unwrap();
        assert_eq!(first_non_finite(&tree), None);
        tree["inner"]["rate"] = toml::Value::Float(f64::NAN);
        assert_eq!(first_non_finite(&tree).as_deref(), Some("inner.rate"));
    }
}
