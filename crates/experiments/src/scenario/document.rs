//! The scenario as written: a TOML document, edited by dotted keys before it is checked.
//!
//! Command-line overrides (`--seed`, `--learner`, …), `--quick` reductions and every setting of a
//! `[sweep]` are edits of this one document, so a unit's configuration is always "the file, with
//! these keys set", and the resolved document is what the manifest and the fingerprints record.

use std::path::{Path, PathBuf};

use serde::Serialize;
use serde::de::DeserializeOwned;

use crate::error::{ExperimentError, Result};

/// Where a scenario came from: how to reproduce it.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Origin {
    /// A shipped scenario (`fastslow reproduce NAME`).
    Builtin(String),
    /// A user's file (`fastslow run PATH`).
    File(PathBuf),
    /// Text without a file (tests).
    Inline,
}

impl Origin {
    /// The label of the source in error messages.
    pub fn label(&self) -> PathBuf {
        match self {
            Origin::Builtin(name) => PathBuf::from(format!("scenarios/{name}.toml")),
            Origin::File(path) => path.clone(),
            Origin::Inline => PathBuf::from("<inline>"),
        }
    }
}

/// A "bad field" error of the scenario `file`: the one shape every scenario error takes.
pub(crate) fn bad_field(
    file: &Path,
    field: impl Into<String>,
    message: impl Into<String>,
) -> ExperimentError {
    ExperimentError::ScenarioInvalid {
        file: file.to_path_buf(),
        field: field.into(),
        message: message.into(),
    }
}

/// Sets `dotted` (e.g. `learner.gp_omega.length_scales`) in `table`, creating the tables on the
/// way; a non-table in the way is an error naming the key.
pub(crate) fn set_dotted(
    table: &mut toml::Table,
    dotted: &str,
    value: toml::Value,
) -> std::result::Result<(), String> {
    let parts: Vec<&str> = dotted.split('.').collect();
    if parts.iter().any(|p| p.is_empty()) {
        return Err(format!("`{dotted}` is not a dotted key like `learner.n0`"));
    }
    let (last, path) = parts.split_last().expect("split gives at least one part");
    let mut t = table;
    for (i, p) in path.iter().enumerate() {
        let entry = t
            .entry(p.to_string())
            .or_insert_with(|| toml::Value::Table(toml::Table::new()));
        t = match entry {
            toml::Value::Table(inner) => inner,
            _ => {
                return Err(format!(
                    "`{}` is a value, not a section, so `{dotted}` cannot be set",
                    parts[..=i].join(".")
                ));
            }
        };
    }
    t.insert(last.to_string(), value);
    Ok(())
}

/// The value at `dotted`, if present.
pub(crate) fn get_dotted<'a>(table: &'a toml::Table, dotted: &str) -> Option<&'a toml::Value> {
    let mut parts = dotted.split('.');
    let mut v = table.get(parts.next()?)?;
    for p in parts {
        v = v.as_table()?.get(p)?;
    }
    Some(v)
}

/// Deep merge: tables merge key by key, anything else replaces.
fn merge_into(base: &mut toml::Table, over: &toml::Table) {
    for (k, v) in over {
        match (base.get_mut(k), v) {
            (Some(toml::Value::Table(b)), toml::Value::Table(o)) => merge_into(b, o),
            _ => {
                base.insert(k.clone(), v.clone());
            }
        }
    }
}

/// `default` with the user's `section` merged over it, deserialised back into `T` (whose serde
/// form rejects unknown fields); errors name `prefix.path.of.the.field`.
///
/// Partial sub-tables work as a user expects: `[learner.prior_omega] noise_var = 0.1` keeps the
/// other fields of the default `prior_omega`, not of some generic default.
pub(crate) fn resolve_section<T: Serialize + DeserializeOwned>(
    file: &Path,
    prefix: &str,
    default: &T,
    section: &toml::Table,
) -> Result<T> {
    let mut base = match toml::Value::try_from(default) {
        Ok(toml::Value::Table(t)) => t,
        Ok(_) | Err(_) => {
            return Err(bad_field(
                file,
                prefix,
                "internal: the defaults of this section are not a table",
            ));
        }
    };
    merge_into(&mut base, section);
    serde_path_to_error::deserialize(toml::Value::Table(base)).map_err(|e| {
        let path = e.path().to_string();
        let field = if path == "." || path.is_empty() {
            prefix.to_string()
        } else {
            format!("{prefix}.{path}")
        };
        let message = e.into_inner().to_string();
        bad_field(file, field, message.trim_end().to_string())
    })
}

/// Renders a TOML value for ids, table cells and reports: numbers and strings plainly, arrays
/// as `a_b`, anything else as TOML.
pub fn value_text(v: &toml::Value) -> String {
    match v {
        toml::Value::String(s) => s.clone(),
        toml::Value::Integer(i) => i.to_string(),
        toml::Value::Float(f) => {
            if f.fract() == 0.0 && f.abs() < 1e15 {
                format!("{f:.1}")
            } else {
                f.to_string()
            }
        }
        toml::Value::Boolean(b) => b.to_string(),
        toml::Value::Array(a) => a.iter().map(value_text).collect::<Vec<_>>().join("_"),
        other => other.to_string(),
    }
}
