//! Dotted-path overrides of a preset's TOML (`meta.simpl.post_context = 2048`): a value must be
//! of the kind the preset holds there; and the labels a cell's name is made of.

use std::path::Path;

/// Why a value cannot go to a dotted path.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum OverrideError {
    /// A part of the path is a value, not a section.
    #[error("{path} is {kind}, not a section")]
    NotASection {
        /// The path so far.
        path: String,
        /// What it is.
        kind: &'static str,
    },
    /// The value is of another kind than the field's.
    #[error("{given} given where the preset has {expected} ({current})")]
    WrongType {
        /// The value's kind.
        given: &'static str,
        /// The field's kind.
        expected: &'static str,
        /// The field's current value.
        current: String,
    },
}

/// A value as it reads in a cell's name (`[0, 1]` → `0-1`, `"a/b.csv"` → `b.csv`).
pub fn value_label(v: &toml::Value) -> String {
    match v {
        toml::Value::String(s) => Path::new(s)
            .file_name()
            .map_or(s.clone(), |f| f.to_string_lossy().into_owned()),
        toml::Value::Array(a) => a.iter().map(value_label).collect::<Vec<_>>().join("-"),
        other => other.to_string(),
    }
}

/// `s` as a folder name: anything but letters, digits, `-` and `.` becomes `_`.
pub fn sanitize(s: &str) -> String {
    s.chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' || c == '.' {
                c
            } else {
                '_'
            }
        })
        .collect()
}

/// The TOML kind of a value, as an error names it.
pub fn kind(v: &toml::Value) -> &'static str {
    match v {
        toml::Value::String(_) => "a string",
        toml::Value::Integer(_) => "an integer",
        toml::Value::Float(_) => "a float",
        toml::Value::Boolean(_) => "a boolean",
        toml::Value::Datetime(_) => "a date",
        toml::Value::Array(_) => "a list",
        toml::Value::Table(_) => "a table",
    }
}

/// Puts `value` at `path` (dotted) in `table`. Where the preset already holds a value there,
/// the new one must be of the same kind (an integer where a float is expected becomes a
/// float); a field or section the written preset leaves at its default is added, and the
/// preset's own parser (which refuses unknown fields) judges it.
pub fn set_dotted(
    table: &mut toml::Table,
    path: &str,
    value: &toml::Value,
) -> Result<(), OverrideError> {
    let mut parts: Vec<&str> = path.split('.').collect();
    let leaf = parts.pop().expect("split gives one part at least");
    let mut here = table;
    let mut walked = String::new();
    for part in parts {
        walked = if walked.is_empty() {
            part.to_string()
        } else {
            format!("{walked}.{part}")
        };
        here = match here
            .entry(part)
            .or_insert_with(|| toml::Value::Table(toml::Table::new()))
        {
            toml::Value::Table(t) => t,
            other => {
                return Err(OverrideError::NotASection {
                    path: walked,
                    kind: kind(other),
                });
            }
        };
    }
    let new = match (here.get(leaf), value) {
        (None, v) => v.clone(),
        (Some(toml::Value::Float(_)), toml::Value::Integer(i)) => toml::Value::Float(*i as f64),
        (Some(o), v) if std::mem::discriminant(o) == std::mem::discriminant(v) => v.clone(),
        (Some(o), v) => {
            return Err(OverrideError::WrongType {
                given: kind(v),
                expected: kind(o),
                current: o.to_string(),
            });
        }
    };
    here.insert(leaf.to_string(), new);
    Ok(())
}
