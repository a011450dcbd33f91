//! `[[faults]]` of a scenario: fault injection in the closed loop, and the older names of the
//! plant's event sections.
//!
//! ```toml
//! [[faults]]
//! kind = "localisation-jump"   # any plant fault (`fastslow_sim::Fault`): nan-measurement,
//! at_s = 12.0                  # missing-measurement, dropout, localisation-jump,
//! duration_s = 3.0             # actuator-stuck, actuator-saturation, same fields
//! dx = 1.0
//!
//! [[faults]]
//! kind = "payload-change"      # a sudden payload change (`fastslow_sim::PayloadChange`)
//! at_s = 15.0
//! configuration = "loaded"
//!
//! [[faults]]
//! kind = "learner-error"       # the learner fails (observe and model) during the window:
//! at_s = 10.0                  # the step uses the static prior's model (counted as a
//! duration_s = 4.0             # learner fallback), its samples are lost
//!
//! [[faults]]
//! kind = "qp-iteration-limit"  # the QP solver stops after `max_iter` iterations, the whole run
//! max_iter = 2
//!
//! [[faults]]
//! kind = "qp-time-limit"       # the QP solver's time limit, s, the whole run
//! time_limit_s = 1e-6
//! ```
//!
//! The plant faults and the payload change are the plant's, seeded from the run's seed like all
//! of its randomness (`fastslow_sim::faults`); the learner error is applied by the closed-loop
//! driver on the steps whose start time lies in [`at_s`, `at_s` + `duration_s`); the QP limits
//! set `controller.qp.max_iter` / `controller.qp.time_limit` for the run (a solver that is
//! starved every step, not for a while: the controller's settings are fixed for a run).
//! Every fault that acted is counted per step in the per-step log
//! ([`crate::closed_loop::StepLog::faults`]).
//!
//! Older names, still accepted: `[[plant.faults]]` (plant kinds only) and
//! `[[plant.payload_changes]]`; `[[disturbance.patches]]` is the scenario name of the plant's
//! patches, `[[plant.patches]]` the older one. Giving both names of one list is an error.

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::error::Result;
use crate::scenario::document::bad_field;

/// Kinds of `[[faults]]` handled here rather than by the plant.
pub const DRIVER_FAULTS: [&str; 4] = [
    "payload-change",
    "learner-error",
    "qp-iteration-limit",
    "qp-time-limit",
];

/// A learner failure during a time window of every run (`kind = "learner-error"`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LearnerFault {
    /// Start, s since the run's start.
    pub at_s: f64,
    /// Length, s (> 0).
    pub duration_s: f64,
}

impl LearnerFault {
    /// Whether the step that starts at `t` (s) lies in the window (times rounded to the control
    /// period, as the plant's faults).
    pub fn active(&self, t: f64) -> bool {
        let dt = fastslow_dynamics::DT;
        let (k, a, b) = (
            (t / dt).round(),
            (self.at_s / dt).round(),
            ((self.at_s + self.duration_s) / dt).round(),
        );
        a <= k && k < b
    }
}

fn table_array<'a>(
    file: &Path,
    name: &str,
    v: Option<&'a toml::Value>,
) -> Result<Vec<&'a toml::Table>> {
    match v {
        None => Ok(Vec::new()),
        Some(toml::Value::Array(a)) => a
            .iter()
            .enumerate()
            .map(|(i, e)| match e {
                toml::Value::Table(t) => Ok(t),
                other => Err(bad_field(
                    file,
                    format!("{name}[{i}]"),
                    format!("must be a table (`[[{name}]]`), got {other}"),
                )),
            })
            .collect(),
        Some(other) => Err(bad_field(
            file,
            name,
            format!("must be a list of tables (`[[{name}]]`), got {other}"),
        )),
    }
}

fn section<'a>(doc: &'a mut toml::Table, name: &str, file: &Path) -> Result<&'a mut toml::Table> {
    let v = doc
        .entry(name.to_string())
        .or_insert_with(|| toml::Value::Table(toml::Table::new()));
    match v {
        toml::Value::Table(t) => Ok(t),
        other => Err(bad_field(
            file,
            name,
            format!("must be a table (`[{name}]`), got {other}"),
        )),
    }
}

/// Rewrites `[[faults]]` and `[[disturbance.patches]]` into the sections that implement them
/// (`plant.faults`, `plant.payload_changes`, `controller.qp`, `plant.patches`) and returns the
/// learner faults. The result has neither key, so it can be checked like any document.
///
/// # Errors
/// A bad-field error naming the entry: not a table, no or an unknown `kind`, a bad field of a
/// driver fault, or a list given under both its names.
pub fn normalise(file: &Path, doc: &toml::Table) -> Result<(toml::Table, Vec<LearnerFault>)> {
    let mut out = doc.clone();
    let mut learner = Vec::new();
    // `[[disturbance.patches]]` → `plant.patches`.
    let patches = match out.get_mut("disturbance") {
        Some(toml::Value::Table(d)) => d.remove("patches"),
        _ => None,
    };
    if let Some(p) = patches {
        table_array(file, "disturbance.patches", Some(&p))?;
        if let Some(toml::Value::Table(d)) = out.get("disturbance")
            && d.is_empty()
        {
            out.remove("disturbance");
        }
        let plant = section(&mut out, "plant", file)?;
        if plant.contains_key("patches") {
            return Err(bad_field(
                file,
                "disturbance.patches",
                "and `[[plant.patches]]` are the same list under two names: give it once, as `[[disturbance.patches]]`",
            ));
        }
        plant.insert("patches".into(), p);
    }
    let Some(faults) = out.remove("faults") else {
        return Ok((out, learner));
    };
    let entries: Vec<toml::Table> = table_array(file, "faults", Some(&faults))?
        .into_iter()
        .cloned()
        .collect();
    let mut plant_faults = Vec::new();
    let mut payload = Vec::new();
    for (i, e) in entries.into_iter().enumerate() {
        let field = |f: &str| format!("faults[{i}].{f}");
        let kind = match e.get("kind") {
            Some(toml::Value::String(k)) => k.clone(),
            _ => {
                return Err(bad_field(
                    file,
                    field("kind"),
                    "is missing: every `[[faults]]` entry names its kind",
                ));
            }
        };
        let number = |name: &str| -> Result<f64> {
            match e.get(name) {
                Some(toml::Value::Float(x)) => Ok(*x),
                Some(toml::Value::Integer(x)) => Ok(*x as f64),
                other => Err(bad_field(
                    file,
                    field(name),
                    format!(
                        "must be a number, got {}",
                        other.map_or("nothing".into(), |v| v.to_string())
                    ),
                )),
            }
        };
        let only = |keys: &[&str]| -> Result<()> {
            match e
                .keys()
                .find(|k| *k != "kind" && !keys.contains(&k.as_str()))
            {
                Some(k) => Err(bad_field(
                    file,
                    field(k),
                    format!(
                        "is not a field of a `{kind}` fault (fields: {})",
                        keys.join(", ")
                    ),
                )),
                None => Ok(()),
            }
        };
        match kind.as_str() {
            "payload-change" => {
                let mut t = e.clone();
                t.remove("kind");
                payload.push(toml::Value::Table(t));
            }
            "learner-error" => {
                only(&["at_s", "duration_s"])?;
                let f = LearnerFault {
                    at_s: number("at_s")?,
                    duration_s: number("duration_s")?,
                };
                if !(f.at_s.is_finite() && f.at_s >= 0.0) {
                    return Err(bad_field(file, field("at_s"), "must be a time ≥ 0 s"));
                }
                if !(f.duration_s.is_finite() && f.duration_s > 0.0) {
                    return Err(bad_field(
                        file,
                        field("duration_s"),
                        "must be a duration > 0 s",
                    ));
                }
                learner.push(f);
            }
            "qp-iteration-limit" => {
                only(&["max_iter"])?;
                let n = match e.get("max_iter") {
                    Some(toml::Value::Integer(n)) if *n >= 1 && *n <= i64::from(u32::MAX) => *n,
                    other => {
                        return Err(bad_field(
                            file,
                            field("max_iter"),
                            format!(
                                "must be a whole number of iterations ≥ 1, got {}",
                                other.map_or("nothing".into(), |v| v.to_string())
                            ),
                        ));
                    }
                };
                let controller = section(&mut out, "controller", file)?;
                section(controller, "qp", file)?.insert("max_iter".into(), n.into());
            }
            "qp-time-limit" => {
                only(&["time_limit_s"])?;
                let t = number("time_limit_s")?;
                if !(t.is_finite() && t > 0.0) {
                    return Err(bad_field(
                        file,
                        field("time_limit_s"),
                        "must be a time limit > 0 s",
                    ));
                }
                let controller = section(&mut out, "controller", file)?;
                section(controller, "qp", file)?.insert("time_limit".into(), t.into());
            }
            _ => plant_faults.push(toml::Value::Table(e.clone())),
        }
    }
    let plant = section(&mut out, "plant", file)?;
    for (key, list) in [("faults", plant_faults), ("payload_changes", payload)] {
        if list.is_empty() {
            continue;
        }
        if plant.contains_key(key) {
            return Err(bad_field(
                file,
                format!("plant.{key}"),
                format!(
                    "and `[[faults]]` both give {}: give them once, under `[[faults]]`",
                    if key == "faults" {
                        "plant faults"
                    } else {
                        "payload changes"
                    }
                ),
            ));
        }
        plant.insert(key.into(), toml::Value::Array(list));
    }
    Ok((out, learner))
}

/// The short id of a swept list of faults (or patches) in setting ids: the kinds joined by `+`
/// (`none` for an empty list), instead of the whole tables.
pub fn list_id(v: &toml::Value) -> Option<String> {
    let toml::Value::Array(a) = v else {
        return None;
    };
    if a.is_empty() {
        return Some("none".into());
    }
    let kinds: Option<Vec<String>> = a
        .iter()
        .map(|e| match e {
            toml::Value::Table(t) => t.get("kind").and_then(|k| k.as_str()).map(String::from),
            _ => None,
        })
        .collect();
    kinds.map(|k| k.join("+"))
}

#[cfg(test)]
mod tests;
