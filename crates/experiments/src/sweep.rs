//! `[sweep]`: the settings a scenario is run under.
//!
//! ```toml
//! [sweep]
//! "learner.n0" = [30, 100, 300]
//! "controller.r_c" = [0.5, 1.0, 2.0]
//! mode = "product"          # default; "zip" pairs the lists element by element
//! ```
//!
//! Each key is a dotted key of the scenario document under one of [`SWEEP_ROOTS`]; each setting
//! is the document with those keys set, checked like any scenario (so a bad value in a sweep is
//! named before any unit starts). The learner, propagator and backend lists are sweep axes of
//! their own (every unit runs one of each), so they are not repeated here. Keys are taken in
//! sorted order, which makes the settings and their ids independent of how the file is laid out.

use std::path::Path;

use crate::error::Result;
use crate::scenario::document::{bad_field, value_text};

/// The parts of a scenario a sweep may vary.
pub const SWEEP_ROOTS: [&str; 6] = [
    "learner",
    "controller",
    "plant",
    "disturbance",
    "desired_speed",
    "faults",
];

/// Most values one sweep key may list (a guard against a runaway generated file).
pub const MAX_SWEEP_VALUES: usize = 1000;

/// How the lists of a sweep combine.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SweepMode {
    /// Every combination (Cartesian product).
    Product,
    /// The i-th values of every list together (all lists of one length).
    Zip,
}

/// One setting: the swept keys and their values (empty for a scenario without a sweep).
pub type Assignment = Vec<(String, toml::Value)>;

/// A parsed `[sweep]`.
#[derive(Debug, Clone, PartialEq)]
pub struct Sweep {
    /// How the lists combine.
    pub mode: SweepMode,
    /// The swept keys with their values, in sorted key order.
    pub axes: Vec<(String, Vec<toml::Value>)>,
}

impl Sweep {
    /// Parses the `[sweep]` table of scenario `file`.
    ///
    /// # Errors
    /// A bad-field error naming `sweep.<key>` for a key outside [`SWEEP_ROOTS`], a value that is
    /// not a non-empty list (of at most [`MAX_SWEEP_VALUES`]), a list with a repeated value, a
    /// `mode` other than `product`/`zip`, or zipped lists of different lengths.
    pub fn parse(file: &Path, table: &toml::Table) -> Result<Sweep> {
        let mut mode = SweepMode::Product;
        let mut axes = Vec::new();
        for (key, value) in table {
            let field = format!("sweep.{key}");
            if key == "mode" {
                mode = match value.as_str() {
                    Some("product") => SweepMode::Product,
                    Some("zip") => SweepMode::Zip,
                    _ => {
                        return Err(bad_field(
                            file,
                            field,
                            format!("must be \"product\" or \"zip\", got {value}"),
                        ));
                    }
                };
                continue;
            }
            let root = key.split('.').next().unwrap_or_default();
            // `desired_speed` and `faults` (the whole list) are swept as they are; the sections
            // by their dotted keys.
            let whole = root == "desired_speed" || root == "faults";
            if !SWEEP_ROOTS.contains(&root) || (!whole && !key.contains('.')) {
                return Err(bad_field(
                    file,
                    field,
                    format!(
                        "cannot be swept: sweep keys are dotted keys under {} (e.g. \"learner.n0\"), or desired_speed, or faults (the whole `[[faults]]` list); the learners, propagators and backends lists are sweep axes already",
                        SWEEP_ROOTS.join(", ")
                    ),
                ));
            }
            let Some(values) = value.as_array() else {
                return Err(bad_field(
                    file,
                    field,
                    format!("must be a list of values, got {value}"),
                ));
            };
            if values.is_empty() || values.len() > MAX_SWEEP_VALUES {
                return Err(bad_field(
                    file,
                    field,
                    format!(
                        "must list between 1 and {MAX_SWEEP_VALUES} values, got {}",
                        values.len()
                    ),
                ));
            }
            for (i, v) in values.iter().enumerate() {
                if values[..i].contains(v) {
                    return Err(bad_field(
                        file,
                        field,
                        format!("lists {} twice", value_text(v)),
                    ));
                }
            }
            axes.push((key.clone(), values.clone()));
        }
        if mode == SweepMode::Zip
            && let Some((k0, v0)) = axes.first()
            && let Some((k, v)) = axes.iter().find(|(_, v)| v.len() != v0.len())
        {
            return Err(bad_field(
                file,
                format!("sweep.{k}"),
                format!(
                    "has {} values but `{k0}` has {}: zipped lists need one length",
                    v.len(),
                    v0.len()
                ),
            ));
        }
        Ok(Sweep { mode, axes })
    }

    /// Whether the sweep varies anything.
    pub fn is_empty(&self) -> bool {
        self.axes.is_empty()
    }

    /// The swept keys.
    pub fn keys(&self) -> Vec<&str> {
        self.axes.iter().map(|(k, _)| k.as_str()).collect()
    }

    /// Number of settings, without building them (saturating, for the resource check).
    pub fn len(&self) -> usize {
        match self.mode {
            _ if self.axes.is_empty() => 1,
            SweepMode::Zip => self.axes[0].1.len(),
            SweepMode::Product => self
                .axes
                .iter()
                .fold(1usize, |n, (_, v)| n.saturating_mul(v.len())),
        }
    }

    /// Every setting, in a fixed order (the last key varies fastest).
    pub fn settings(&self) -> Vec<Assignment> {
        if self.axes.is_empty() {
            return vec![Vec::new()];
        }
        match self.mode {
            SweepMode::Zip => (0..self.axes[0].1.len())
                .map(|i| {
                    self.axes
                        .iter()
                        .map(|(k, v)| (k.clone(), v[i].clone()))
                        .collect()
                })
                .collect(),
            SweepMode::Product => {
                let mut out: Vec<Assignment> = vec![Vec::new()];
                for (k, values) in &self.axes {
                    out = out
                        .into_iter()
                        .flat_map(|a| {
                            values.iter().map(move |v| {
                                let mut a = a.clone();
                                a.push((k.clone(), v.clone()));
                                a
                            })
                        })
                        .collect();
                }
                out
            }
        }
    }
}

/// The id of a setting, part of its units' ids and file names: `key=value` pairs joined by `,`,
/// with every character outside `[A-Za-z0-9._=,-]` replaced by `_` (empty without a sweep).
pub fn setting_id(assignment: &Assignment) -> String {
    assignment
        .iter()
        .map(|(k, v)| {
            // A list of faults or patches by its kinds, not its whole tables.
            let text = crate::faults::list_id(v).unwrap_or_else(|| value_text(v));
            format!("{k}={text}")
        })
        .collect::<Vec<_>>()
        .join(",")
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || "._=,-".contains(c) {
                c
            } else {
                '_'
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(text: &str) -> Result<Sweep> {
        let t: toml::Table = toml::from_str(text).unwrap();
        Sweep::parse(Path::new("s.toml"), &t)
    }

    #[test]
    fn product_and_zip() {
        let s = parse("\"learner.n0\" = [30, 300]\n\"controller.r_c\" = [0.5, 1.0, 2.0]").unwrap();
        assert_eq!(s.len(), 6);
        let settings = s.settings();
        assert_eq!(settings.len(), 6);
        // Sorted keys: controller.r_c first, learner.n0 varies fastest.
        assert_eq!(setting_id(&settings[0]), "controller.r_c=0.5,learner.n0=30");
        assert_eq!(
            setting_id(&settings[1]),
            "controller.r_c=0.5,learner.n0=300"
        );
        assert_eq!(
            setting_id(&settings[5]),
            "controller.r_c=2.0,learner.n0=300"
        );
        let z =
            parse("mode = \"zip\"\n\"learner.n0\" = [30, 300]\n\"learner.alpha\" = [0.01, 0.1]")
                .unwrap();
        assert_eq!(z.len(), 2);
        assert_eq!(
            z.settings().iter().map(setting_id).collect::<Vec<_>>(),
            [
                "learner.alpha=0.01,learner.n0=30",
                "learner.alpha=0.1,learner.n0=300"
            ]
        );
        assert_eq!(parse("").unwrap().settings(), vec![Vec::new()]);
    }

    #[test]
    fn bad_sweeps_are_named() {
        for (text, needle) in [
            (
                "mode = \"zip\"\n\"learner.n0\" = [1, 2]\n\"learner.alpha\" = [0.1]",
                "one length",
            ),
            ("mode = \"grid\"", "product"),
            ("runs = [1, 2]", "cannot be swept"),
            ("learner = [1, 2]", "cannot be swept"),
            ("\"learner.n0\" = 3", "list of values"),
            ("\"learner.n0\" = []", "between 1"),
            ("\"learner.n0\" = [3, 3]", "twice"),
        ] {
            let e = parse(text).unwrap_err().to_string();
            assert!(
                e.contains("s.toml") && e.contains("sweep.") && e.contains(needle),
                "{text}: {e}"
            );
        }
    }

    #[test]
    fn ids_are_file_name_safe() {
        let a: Assignment = vec![(
            "learner.gp_omega.length_scales".into(),
            toml::Value::Array(vec![toml::Value::Float(0.3), toml::Value::Float(0.25)]),
        )];
        assert_eq!(setting_id(&a), "learner.gp_omega.length_scales=0.3_0.25");
        let b: Assignment = vec![("plant.x".into(), toml::Value::String("a/b c".into()))];
        assert_eq!(setting_id(&b), "plant.x=a_b_c");
    }
}
