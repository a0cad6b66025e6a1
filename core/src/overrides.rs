//! Dotted `key=value` overrides and config-file tables applied to a serde JSON tree, checked
//! against a schema (the same tree with every optional section filled in), so that an unknown
//! key is an error that names it and lists the valid keys at its level.
//!
//! The learner's hyperparameters and the task configuration both go through here: one way to
//! read `--set`.

use serde_json::{Map, Value};
use thiserror::Error;

/// A key that does not exist, or a value that cannot be placed.
#[derive(Debug, Error, PartialEq)]
pub enum OverrideError {
    /// An override item without `=`.
    #[error("`{item}` is not key=value")]
    NotKeyValue {
        /// The item as given.
        item: String,
    },
    /// The key does not exist in the tree.
    #[error("unknown key `{key}`; valid keys{under}: {valid}")]
    UnknownKey {
        /// The key as given (dotted).
        key: String,
        /// `" under `a.b`"` or empty at the top level.
        under: String,
        /// The valid keys at that level, comma-separated.
        valid: String,
    },
    /// The key names a section, not a value.
    #[error("key `{key}` is a section: give one of its keys ({valid}) or a table")]
    NotALeaf {
        /// The key as given (dotted).
        key: String,
        /// The section's keys, comma-separated.
        valid: String,
    },
}

/// Parses an override value as JSON (`3e-4`, `[64, 64]`, `true`, `null`, `{"a": 1}`), falling
/// back to a plain string (`gru`).
pub fn parse_value(raw: &str) -> Value {
    let raw = raw.trim();
    serde_json::from_str(raw).unwrap_or_else(|_| Value::String(raw.to_string()))
}

/// Splits `key=value`.
pub fn split_key_value(item: &str) -> Result<(&str, Value), OverrideError> {
    let (key, raw) = item
        .split_once('=')
        .ok_or_else(|| OverrideError::NotKeyValue {
            item: item.to_string(),
        })?;
    Ok((key.trim(), parse_value(raw)))
}

fn valid_keys(schema: &Map<String, Value>) -> String {
    let mut keys: Vec<&str> = schema.keys().map(String::as_str).collect();
    keys.sort_unstable();
    keys.join(", ")
}

/// Sets `root[a][b]… = value` for the dotted `key`. `schema` names the valid keys at every
/// level; a `null` section in `root` (an optional part that is off) is first filled from the
/// schema, so `randomization.observation_noise=0.002` turns randomization on with defaults for
/// the rest. Setting a section to a table merges it key by key; to `null` turns it off.
pub fn set_path(
    root: &mut Value,
    schema: &Value,
    key: &str,
    value: Value,
) -> Result<(), OverrideError> {
    let parts: Vec<&str> = key.split('.').collect();
    set_parts(root, schema, &parts, 0, value)
}

fn set_parts(
    node: &mut Value,
    schema: &Value,
    parts: &[&str],
    depth: usize,
    value: Value,
) -> Result<(), OverrideError> {
    let here = parts[..depth].join(".");
    let under = if depth == 0 {
        String::new()
    } else {
        format!(" under `{here}`")
    };
    let Some(schema_map) = schema.as_object() else {
        return Err(OverrideError::UnknownKey {
            key: parts.join("."),
            under,
            valid: "(none: this key takes a value)".into(),
        });
    };
    let name = parts[depth];
    let Some(child_schema) = schema_map.get(name) else {
        return Err(OverrideError::UnknownKey {
            key: parts.join("."),
            under,
            valid: valid_keys(schema_map),
        });
    };
    if !node.is_object() {
        // An optional section that is off (`null`): start from its defaults.
        *node = schema.clone();
    }
    let Some(map) = node.as_object_mut() else {
        unreachable!("replaced by a table above")
    };
    let slot = map.entry(name.to_string()).or_insert(Value::Null);
    if depth + 1 < parts.len() {
        return set_parts(slot, child_schema, parts, depth + 1, value);
    }
    match (child_schema.as_object(), value) {
        (Some(_), Value::Object(table)) => {
            if slot.is_null() {
                *slot = child_schema.clone();
            }
            for (k, v) in table {
                let mut sub: Vec<&str> = parts.to_vec();
                sub.push(k.as_str());
                set_parts(slot, child_schema, &sub, depth + 1, v)?;
            }
            Ok(())
        }
        (Some(_), Value::Null) => {
            *slot = Value::Null;
            Ok(())
        }
        (Some(section), _) => Err(OverrideError::NotALeaf {
            key: parts.join("."),
            valid: valid_keys(section),
        }),
        (None, v) => {
            *slot = v;
            Ok(())
        }
    }
}

/// Applies every key of a config-file table (nested tables become dotted keys).
pub fn merge_table(root: &mut Value, schema: &Value, table: &Value) -> Result<(), OverrideError> {
    match table.as_object() {
        Some(map) => {
            for (k, v) in map {
                set_path(root, schema, k, v.clone())?;
            }
            Ok(())
        }
        None => Err(OverrideError::NotALeaf {
            key: "(file table)".into(),
            valid: schema.as_object().map(valid_keys).unwrap_or_default(),
        }),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    fn schema() -> Value {
        json!({"a": 1, "b": {"c": 2.0, "d": [1, 2]}, "opt": {"x": 1, "y": 2}})
    }

    #[test]
    fn dotted_keys_set_leaves_and_fill_optional_sections() {
        let mut root = json!({"a": 1, "b": {"c": 2.0, "d": [1, 2]}, "opt": null});
        set_path(&mut root, &schema(), "b.c", parse_value("3.5")).unwrap();
        set_path(&mut root, &schema(), "a", parse_value("7")).unwrap();
        assert_eq!(root["b"]["c"], json!(3.5));
        assert_eq!(root["a"], json!(7));
        set_path(&mut root, &schema(), "opt.y", parse_value("5")).unwrap();
        assert_eq!(root["opt"], json!({"x": 1, "y": 5}));
        set_path(&mut root, &schema(), "opt", Value::Null).unwrap();
        assert_eq!(root["opt"], Value::Null);
        set_path(&mut root, &schema(), "opt", json!({"x": 9})).unwrap();
        assert_eq!(root["opt"], json!({"x": 9, "y": 2}));
        assert_eq!(parse_value("gru"), json!("gru"));
    }

    #[test]
    fn unknown_keys_name_the_key_and_list_the_valid_ones() {
        let mut root = schema();
        let err = set_path(&mut root, &schema(), "b.e", json!(1)).unwrap_err();
        assert_eq!(
            err.to_string(),
            "unknown key `b.e`; valid keys under `b`: c, d"
        );
        let err = set_path(&mut root, &schema(), "zz", json!(1)).unwrap_err();
        assert!(err.to_string().contains("a, b, opt"), "{err}");
        assert!(matches!(
            set_path(&mut root, &schema(), "b", json!(3)),
            Err(OverrideError::NotALeaf { .. })
        ));
        assert!(matches!(
            set_path(&mut root, &schema(), "a.q", json!(3)),
            Err(OverrideError::UnknownKey { .. })
        ));
        assert!(split_key_value("novalue").is_err());
        let mut root = schema();
        merge_table(&mut root, &schema(), &json!({"b": {"c": 4}, "a": 2})).unwrap();
        assert_eq!(
            (root["a"].clone(), root["b"]["c"].clone()),
            (json!(2), json!(4))
        );
        assert!(merge_table(&mut root, &schema(), &json!({"b": {"q": 4}})).is_err());
    }
}
