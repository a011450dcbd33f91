//! Configurations from the JSON text the Python layer writes from keyword arguments.
//!
//! The keys are the serde field names of [`LearnerConfig`], [`MpcConfig`] and [`PlantConfig`]
//! (the names the scenario files use). A partial configuration is merged key by key, nested
//! tables included, into the library's defaults (the paper's values), then deserialised, so an
//! unknown key anywhere is an error (`deny_unknown_fields`) and every value is checked by the
//! struct's own `check`/`validate`.

use fastslow_learn::LearnerConfig;
use fastslow_mpc::MpcConfig;
use fastslow_sim::PlantConfig;
use pyo3::prelude::*;
use serde::Serialize;
use serde::de::DeserializeOwned;
use serde_json::Value;

/// Overwrites `base` with `patch`: tables merge key by key, anything else replaces.
fn merge(base: &mut Value, patch: Value) {
    match (base, patch) {
        (Value::Object(b), Value::Object(p)) => {
            for (k, v) in p {
                match b.get_mut(&k) {
                    Some(slot) => merge(slot, v),
                    None => {
                        b.insert(k, v);
                    }
                }
            }
        }
        (slot, p) => *slot = p,
    }
}

/// `default` with the keys of `json` (a JSON object) merged in, deserialised.
fn with_defaults<T: Serialize + DeserializeOwned>(
    default: &T,
    json: &str,
    what: &str,
) -> Result<T, String> {
    let patch: Value = serde_json::from_str(json).map_err(|e| format!("{what}: {e}"))?;
    if !patch.is_object() {
        return Err(format!("{what}: expected a mapping of keys to values"));
    }
    let mut base = serde_json::to_value(default).map_err(|e| format!("{what}: {e}"))?;
    merge(&mut base, patch);
    serde_json::from_value(base).map_err(|e| format!("{what}: {e}"))
}

/// A learner configuration: the paper's defaults with the given keys, checked.
///
/// # Errors
/// Invalid JSON, unknown keys, wrong types, or [`LearnerConfig::check`].
pub fn learner_config(json: &str) -> Result<LearnerConfig, String> {
    let c: LearnerConfig = with_defaults(&LearnerConfig::default(), json, "learner config")?;
    c.check().map_err(|e| e.to_string())?;
    Ok(c)
}

/// A controller configuration: the paper's defaults with the given keys, checked.
///
/// # Errors
/// Invalid JSON, unknown keys, wrong types, or [`MpcConfig::check`].
pub fn mpc_config(json: &str) -> Result<MpcConfig, String> {
    let c: MpcConfig = with_defaults(&MpcConfig::default(), json, "controller config")?;
    c.check().map_err(|e| e.to_string())?;
    Ok(c)
}

/// A plant configuration: the defaults with the given keys, checked.
///
/// # Errors
/// Invalid JSON, unknown keys, wrong types, or [`PlantConfig::validate`].
pub fn plant_config(json: &str) -> Result<PlantConfig, String> {
    let c: PlantConfig = with_defaults(&PlantConfig::default(), json, "simulator config")?;
    c.validate().map_err(|e| e.to_string())?;
    Ok(c)
}

/// The default configuration of `kind` (`learner`, `controller` or `simulator`) as JSON text.
#[pyfunction]
fn default_config(kind: &str) -> PyResult<String> {
    let v = match kind {
        "learner" => serde_json::to_string(&LearnerConfig::default()),
        "controller" => serde_json::to_string(&MpcConfig::default()),
        "simulator" => serde_json::to_string(&PlantConfig::default()),
        other => {
            return Err(crate::err(format!(
                "kind must be `learner`, `controller` or `simulator`, got `{other}`"
            )));
        }
    };
    v.map_err(crate::err)
}

/// Adds this module's classes and functions to the extension module.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(default_config, m)?)?;
    Ok(())
}
