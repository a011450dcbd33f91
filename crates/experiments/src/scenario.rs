//! Experiment scenarios: one TOML file per experiment, every parameter settable by name.
//!
//! A scenario is read as a TOML document ([`document`]), edited by dotted keys (command-line
//! overrides, `--quick`, each setting of its `[sweep]`), and **checked once** into a
//! [`Scenario`] with typed values: the learner, controller and plant configurations of every
//! setting are resolved into the types their crates own (`LearnerConfig`, `MpcConfig`,
//! `PlantConfig`), by their own field names, and validated by their own checks before any unit
//! starts. Every bad value is one error shape, `scenario FILE: field KEY MESSAGE`.
//!
//! # Schema
//!
//! | key | type | meaning |
//! |---|---|---|
//! | `name` | string | experiment id: lower-case letters, digits, `-`, `_` (names the output folder) |
//! | `description` | string | one line for reports |
//! | `kind` | `predictive` \| `closed_loop` \| `timing` | what is measured (see [`Kind`]) |
//! | `course` | string | built-in course (`fastslow_sim::Course::NAMES`) |
//! | `desired_speed` | float > 0 | speed reference (m/s) of the controller and of the logged runs |
//! | `runs` | int 1..=[`MAX_RUNS`] | runs (traverses) per learner sequence |
//! | `replicates` | int 1..=[`MAX_REPLICATES`] | repetitions of the whole sequence with derived seeds ([`Scenario::replicate_seed`]) |
//! | `learners` | list | learners (`fastslow_learn::LEARNER_NAMES`): a sweep axis |
//! | `propagators` | list | propagators (`fastslow_propagate::PROPAGATOR_NAMES`): a sweep axis |
//! | `backends` | list | QP backends (`fastslow_qp::BACKEND_NAMES`): a sweep axis |
//! | `axis` | `v` \| `omega` | actuator evaluated by a `predictive` scenario (default `omega`) |
//! | `timing_steps` | int | control steps timed per run (`timing` only; 0 or absent otherwise) |
//! | `[seeds] base` | int | base seed; everything random derives from it ([`derive_seed`]) |
//! | `[[configurations]] runs, config` | `"a-b"` or `"a"`, string | operating configuration per run; must cover runs `1..=runs` exactly once |
//! | `[disturbance] factor, from_vertex` | float ≥ 0, int | optional: turn-rate commands × `factor` from vertex `from_vertex` on |
//! | `[learner]` | table | any field of `fastslow_learn::LearnerConfig` (dotted keys or sub-tables: `gp_omega.length_scales = [0.3, 0.3]`) |
//! | `[controller]` | table | any field of `fastslow_mpc::MpcConfig` (`r_c`, `e_c_max`, `sqp_iterations`, `weights.lag`, `tube.k_v`, `qp.eps_abs`, …), with the horizon as `horizon_s` (s, a whole number of steps, at most [`MAX_HORIZON_S`]); `desired_speed`, `backend` and `propagator` are set by the keys above |
//! | `[plant]` | table | any field of `fastslow_sim::PlantConfig` (`latency`, `process_noise_scale`, `measurement_noise.position`, `limits.v_max`, the robot's own `nominal.omega_gain`, …); the configuration, disturbance and seed come from the keys above |
//! | `[[disturbance.patches]]` | tables | the plant's disturbance patches (`fastslow_sim::DisturbancePatch`; `[[plant.patches]]` is the older name, still accepted, not both) |
//! | `[[faults]]` | tables | fault injection, seeded: the plant's faults, a payload change, a learner error, QP limits (see [`crate::faults`]; `[[plant.faults]]` is the older name of the plant's, not both) |
//! | `[sweep]` | table | dotted keys → lists of values, `mode = "product"` (default) or `"zip"` (see [`crate::sweep`]) |
//! | `[[claims]]` | tables | the paper's claims as data (see [`crate::claims`]) |
//! | `figures` | list | paper figures to draw (`fig4`…`fig7`, `timing`; default by kind) |
//! | `expect_fallbacks` | bool | runs mostly on the fallback plan are expected (fault injection); otherwise they fail the command |
//! | `[quick] runs, replicates, timing_steps, learners` | optional | reductions of `--quick` |
//!
//! # Units and seeds
//! A unit is one learner's whole run sequence for one (setting, propagator, backend, replicate):
//! runs within a sequence are sequential because later runs learn from earlier ones. Replicate
//! `r` drives the same plant and noise seeds under every setting, learner, propagator and
//! backend (common random numbers), so every comparison between them is paired.

pub mod document;

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

use fastslow_learn::LearnerConfig;
use fastslow_mpc::MpcConfig;
use fastslow_sim::PlantConfig;
use serde::{Deserialize, Serialize};

use crate::claims::ClaimSpec;
use crate::error::{ExperimentError, Result};
use crate::sweep::{Assignment, Sweep, setting_id};
pub use document::{Origin, value_text};
use document::{bad_field, get_dotted, resolve_section, set_dotted};

/// Built-in course names (owned by `fastslow_sim::Course`).
pub const COURSES: &[&str] = &fastslow_sim::Course::NAMES;
/// Learner names (owned by `fastslow_learn`).
pub const LEARNERS: &[&str] = &fastslow_learn::LEARNER_NAMES;
/// Propagator names (owned by `fastslow_propagate`).
pub const PROPAGATORS: &[&str] = &fastslow_propagate::PROPAGATOR_NAMES;
/// QP backend names (owned by `fastslow_qp`).
pub const BACKENDS: &[&str] = &fastslow_qp::BACKEND_NAMES;
/// Control period (s), owned by `fastslow_dynamics`.
pub const DT: f64 = fastslow_dynamics::DT;

/// Most runs per sequence.
pub const MAX_RUNS: u32 = 10_000;
/// Most replicates.
pub const MAX_REPLICATES: u32 = 1_000;
/// Longest prediction horizon (s): 600 steps, 20× the paper's.
pub const MAX_HORIZON_S: f64 = 60.0;
/// Most timed control steps per run.
pub const MAX_TIMING_STEPS: u32 = 100_000;
/// Figures a scenario may ask for (`figures`).
pub const FIGURES: [&str; 6] = ["fig4", "fig5", "fig6", "fig7", "timing", "safety"];

/// Most work units of one scenario.
pub const MAX_UNITS: usize = 100_000;

/// Operating configuration names (owned by `fastslow_sim::Configuration`).
pub fn configuration_names() -> Vec<&'static str> {
    fastslow_sim::Configuration::ALL
        .iter()
        .map(|c| c.name())
        .collect()
}

/// Names of the scenarios shipped in `crates/experiments/scenarios/` (the paper's experiments).
pub const BUILTIN_NAMES: [&str; 5] = ["fig4", "fig5", "fig6", "fig7", "timing"];

/// Names of the shipped ablation scenarios (`crates/experiments/scenarios/ablation/`), run by
/// `fastslow reproduce ablations`.
pub const ABLATION_NAMES: [&str; 7] = [
    "ablation-n0-predictive",
    "ablation-n0-closed-loop",
    "ablation-selection",
    "ablation-horizon-sqp",
    "ablation-gp",
    "ablation-gp-hyper",
    "ablation-prior-floor",
];

/// Names of the shipped science scenarios of issue #10 (`crates/experiments/scenarios/science/`):
/// chance-constraint calibration (`safety`, `safety-localisation`, `safety-input`,
/// `safety-offroad`, see [`crate::safety`]), disturbances where memory matters (`patches`,
/// `patches-offroad`, `moving-patch`, `payload-drop`) and per-stage long-term models on Fig. 5
/// and the patches (`per-stage`, `per-stage-patches`). Run by name or all together by
/// `fastslow reproduce science`; not part of `all`.
pub const SCIENCE_NAMES: [&str; 10] = [
    "safety",
    "safety-localisation",
    "safety-input",
    "safety-offroad",
    "patches",
    "patches-offroad",
    "moving-patch",
    "payload-drop",
    "per-stage",
    "per-stage-patches",
];

/// Names of the shipped reliability scenarios of issue #11 (`crates/experiments/scenarios/`):
/// fault injection in the closed loop (`faults`, see [`crate::faults`]). Run by name; not part
/// of `all`.
pub const RELIABILITY_NAMES: [&str; 1] = ["faults"];

/// The shipped scenario files, embedded at compile time.
const BUILTIN_FILES: [(&str, &str); 23] = [
    ("faults", include_str!("../scenarios/faults.toml")),
    ("fig4", include_str!("../scenarios/fig4.toml")),
    ("fig5", include_str!("../scenarios/fig5.toml")),
    ("fig6", include_str!("../scenarios/fig6.toml")),
    ("fig7", include_str!("../scenarios/fig7.toml")),
    ("timing", include_str!("../scenarios/timing.toml")),
    (
        "ablation-n0-predictive",
        include_str!("../scenarios/ablation/n0-predictive.toml"),
    ),
    (
        "ablation-n0-closed-loop",
        include_str!("../scenarios/ablation/n0-closed-loop.toml"),
    ),
    (
        "ablation-selection",
        include_str!("../scenarios/ablation/selection.toml"),
    ),
    (
        "ablation-horizon-sqp",
        include_str!("../scenarios/ablation/horizon-sqp.toml"),
    ),
    ("ablation-gp", include_str!("../scenarios/ablation/gp.toml")),
    (
        "ablation-gp-hyper",
        include_str!("../scenarios/ablation/gp-hyper.toml"),
    ),
    (
        "ablation-prior-floor",
        include_str!("../scenarios/ablation/prior-floor.toml"),
    ),
    ("safety", include_str!("../scenarios/science/safety.toml")),
    (
        "per-stage",
        include_str!("../scenarios/science/per-stage.toml"),
    ),
    (
        "per-stage-patches",
        include_str!("../scenarios/science/per-stage-patches.toml"),
    ),
    (
        "safety-localisation",
        include_str!("../scenarios/science/safety-localisation.toml"),
    ),
    (
        "safety-input",
        include_str!("../scenarios/science/safety-input.toml"),
    ),
    (
        "safety-offroad",
        include_str!("../scenarios/science/safety-offroad.toml"),
    ),
    ("patches", include_str!("../scenarios/science/patches.toml")),
    (
        "patches-offroad",
        include_str!("../scenarios/science/patches-offroad.toml"),
    ),
    (
        "moving-patch",
        include_str!("../scenarios/science/moving-patch.toml"),
    ),
    (
        "payload-drop",
        include_str!("../scenarios/science/payload-drop.toml"),
    ),
];

/// What a scenario measures.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Kind {
    /// Offline multi-step prediction of logged runs (M-RMSE, M-RMSZ; Fig. 4).
    Predictive,
    /// The learner inside the MPC on the simulated robot (lateral error, speed; Figs. 5-7).
    ClosedLoop,
    /// Control-step time per backend, learner and propagator (Sec. VI-A).
    Timing,
}

/// Actuator of a predictive evaluation.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum Axis {
    /// Translational actuator (speed).
    V,
    /// Rotational actuator (turn rate), the paper's Fig. 4.
    #[default]
    Omega,
}

/// Seeds of a scenario.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Seeds {
    /// Base seed; everything random derives from it through [`derive_seed`].
    pub base: u64,
}

/// One `[[configurations]]` entry: the configuration driven on a range of runs.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ConfigRange {
    /// Runs, `"a-b"` (inclusive) or `"a"`, 1-based.
    pub runs: String,
    /// Configuration name (see [`configuration_names`]).
    pub config: String,
}

/// A repeatable disturbance: turn-rate commands multiplied by `factor` from a vertex on.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DisturbanceSpec {
    /// Multiplier of the turn-rate command (0.5 in the paper's Fig. 5).
    pub factor: f64,
    /// First vertex where it applies (100 = start of lap 2 of the circle).
    pub from_vertex: u32,
}

/// Reductions applied by `--quick` (each absent field keeps the full value).
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct QuickMode {
    /// Runs per sequence in quick mode (the configuration list is truncated to them).
    pub runs: Option<u32>,
    /// Replicates in quick mode.
    pub replicates: Option<u32>,
    /// Timed control steps in quick mode.
    pub timing_steps: Option<u32>,
    /// Subset of the learners in quick mode (intersected with the learners in force, so it
    /// composes with `--learner`).
    pub learners: Option<Vec<String>>,
}

/// The top level of a scenario file as serde reads it (sections stay tables until checked).
///
/// The fields that a sweep may vary (`desired_speed`, `disturbance`, the sections) are read per
/// setting from the edited document by [`check_setting`]; here they only make serde accept
/// (and type-check) the keys.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
#[allow(dead_code)]
struct Raw {
    name: String,
    description: String,
    kind: Kind,
    course: String,
    desired_speed: f64,
    runs: u32,
    replicates: u32,
    learners: Vec<String>,
    propagators: Vec<String>,
    backends: Vec<String>,
    #[serde(default)]
    axis: Axis,
    #[serde(default)]
    timing_steps: u32,
    seeds: Seeds,
    configurations: Vec<ConfigRange>,
    #[serde(default)]
    disturbance: Option<DisturbanceSpec>,
    #[serde(default)]
    learner: toml::Table,
    #[serde(default)]
    controller: toml::Table,
    #[serde(default)]
    plant: toml::Table,
    #[serde(default)]
    sweep: toml::Table,
    #[serde(default)]
    claims: Vec<ClaimSpec>,
    #[serde(default)]
    figures: Option<Vec<String>>,
    #[serde(default)]
    expect_fallbacks: bool,
    #[serde(default)]
    quick: QuickMode,
}

/// Command-line changes of a scenario, recorded so that its summary can say how to reproduce it.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Overrides {
    /// `--learner`: replaces `learners`.
    pub learners: Option<Vec<String>>,
    /// `--propagator`: replaces `propagators`.
    pub propagators: Option<Vec<String>>,
    /// `--backend`: replaces `backends`.
    pub backends: Option<Vec<String>>,
    /// `--seed`: replaces `seeds.base`.
    pub seed: Option<u64>,
    /// `--quick`: the `[quick]` reductions.
    pub quick: bool,
    /// `--experience DIR` (and `--until-run`): persistent memories of the closed-loop units
    /// (see [`crate::experience`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub experience: Option<ExperienceOverride>,
}

/// `--experience DIR`: every closed-loop unit keeps a persistent memory in `DIR/<unit-id>/`,
/// loaded before its first run and saved after each run (see [`crate::experience`]).
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct ExperienceOverride {
    /// The memory folder.
    pub dir: PathBuf,
    /// `--until-run K`: the last run of the sequence this invocation drives (default: the
    /// scenario's `runs`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub until_run: Option<u32>,
    /// Runs each unit's memory held when the invocation started (unit id → runs; absent = 0):
    /// the unit drives runs `held + 1 ..= until`, with those runs' seeds and configurations.
    #[serde(default)]
    pub held: BTreeMap<String, u32>,
    /// Identifies the invocation (process id, start time). It is part of every unit's
    /// fingerprint, so a result made with a memory is never reused by another invocation: the
    /// memory it started from has moved on since.
    #[serde(default)]
    pub session: String,
}

impl Overrides {
    /// The flags that give these overrides, e.g. ` --quick --seed 3` (empty for none).
    pub fn flags(&self) -> String {
        let mut s = String::new();
        if let Some(l) = &self.learners {
            s.push_str(&format!(" --learner {}", l.join(",")));
        }
        if let Some(p) = &self.propagators {
            s.push_str(&format!(" --propagator {}", p.join(",")));
        }
        if let Some(b) = &self.backends {
            s.push_str(&format!(" --backend {}", b.join(",")));
        }
        if let Some(seed) = self.seed {
            s.push_str(&format!(" --seed {seed}"));
        }
        if self.quick {
            s.push_str(" --quick");
        }
        if let Some(e) = &self.experience {
            s.push_str(&format!(" --experience {}", e.dir.display()));
            if let Some(k) = e.until_run {
                s.push_str(&format!(" --until-run {k}"));
            }
        }
        s
    }
}

/// One setting of a scenario: its swept values and the configurations they resolve to.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Setting {
    /// Id from the swept values ([`setting_id`]); empty for a scenario without a sweep.
    pub id: String,
    /// The swept keys and their values.
    pub assignment: Assignment,
    /// Speed reference (m/s).
    pub desired_speed: f64,
    /// Prediction horizon (s).
    pub horizon_s: f64,
    /// The learners' configuration.
    pub learner: LearnerConfig,
    /// The controller's configuration; `backend`, `propagator` and `propagator_seed` are set per
    /// unit ([`Scenario::mpc_config`]).
    pub controller: MpcConfig,
    /// The plant's configuration; `configuration`, `disturbance` and `seed` are set per run.
    pub plant: PlantConfig,
    /// The repeatable disturbance.
    pub disturbance: Option<DisturbanceSpec>,
    /// Learner failures of `[[faults]]` (`kind = "learner-error"`), applied by the driver.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub learner_faults: Vec<crate::faults::LearnerFault>,
}

impl Setting {
    /// The prediction horizon in control steps.
    pub fn horizon_steps(&self) -> usize {
        (self.horizon_s / DT).round() as usize
    }

    /// `key = value` of the swept keys, for titles (`"default"` without a sweep).
    pub fn label(&self) -> String {
        if self.assignment.is_empty() {
            "default".into()
        } else {
            self.assignment
                .iter()
                .map(|(k, v)| format!("{k} = {}", value_text(v)))
                .collect::<Vec<_>>()
                .join(", ")
        }
    }
}

/// One experiment, checked (see the [module docs](self) for the schema).
#[derive(Debug, Clone, PartialEq)]
#[allow(missing_docs)] // each field is documented in the schema table of the module docs
pub struct Scenario {
    /// Where it came from.
    pub origin: Origin,
    /// The document it was checked from (after overrides and `--quick`): what the manifest
    /// records and what [`Scenario::from_document`] rebuilds it from.
    pub document: toml::Table,
    /// The command-line overrides applied to the file.
    pub overrides: Overrides,
    pub name: String,
    pub description: String,
    pub kind: Kind,
    pub course: String,
    pub runs: u32,
    pub replicates: u32,
    pub learners: Vec<String>,
    pub propagators: Vec<String>,
    pub backends: Vec<String>,
    pub axis: Axis,
    pub timing_steps: u32,
    pub seeds: Seeds,
    pub configurations: Vec<ConfigRange>,
    /// The parsed `[sweep]`.
    pub sweep: Sweep,
    /// Every setting, in sweep order (one without a sweep).
    pub settings: Vec<Setting>,
    pub claims: Vec<ClaimSpec>,
    /// The paper figures to draw (`figures`, default by kind: see [`Scenario::figure_names`]).
    pub figures: Option<Vec<String>>,
    /// Whether runs that spend most steps on the fallback plan are expected (fault-injection
    /// scenarios): otherwise they make `run`/`reproduce` exit non-zero.
    pub expect_fallbacks: bool,
    pub quick: QuickMode,
}

impl Scenario {
    /// Parses and checks scenario text; `file` names the source in errors.
    ///
    /// # Errors
    /// [`ExperimentError::ScenarioParse`] for invalid TOML, unknown or missing keys and wrong
    /// types; [`ExperimentError::ScenarioInvalid`] naming the field of a bad value.
    pub fn from_toml_str(text: &str, file: &Path) -> Result<Self> {
        Self::parse(text, Origin::File(file.to_path_buf()))
    }

    fn parse(text: &str, origin: Origin) -> Result<Self> {
        let document: toml::Table =
            toml::from_str(text).map_err(|e| ExperimentError::ScenarioParse {
                file: origin.label(),
                message: e.to_string().trim_end().to_string(),
            })?;
        Self::from_document(document, origin, Overrides::default())
    }

    /// Loads and checks a scenario file.
    ///
    /// # Errors
    /// [`ExperimentError::Io`] when the file cannot be read, otherwise as
    /// [`Scenario::from_toml_str`].
    pub fn load(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| ExperimentError::io("cannot read scenario", path, e))?;
        Self::from_toml_str(&text, path)
    }

    /// One of the shipped scenarios by name ([`BUILTIN_NAMES`], [`ABLATION_NAMES`],
    /// [`SCIENCE_NAMES`]).
    ///
    /// # Errors
    /// [`ExperimentError::ScenarioInvalid`] for an unknown name (listing the known ones).
    pub fn builtin(name: &str) -> Result<Self> {
        let (_, text) = BUILTIN_FILES
            .iter()
            .find(|(n, _)| *n == name)
            .ok_or_else(|| {
                bad_field(
                    Path::new(name),
                    "name",
                    format!(
                        "`{name}` is not a built-in scenario (known: {}, {}, {}, {})",
                        BUILTIN_NAMES.join(", "),
                        ABLATION_NAMES.join(", "),
                        SCIENCE_NAMES.join(", "),
                        RELIABILITY_NAMES.join(", ")
                    ),
                )
            })?;
        Self::parse(text, Origin::Builtin(name.to_string()))
    }

    /// The text of a shipped scenario (for tests and documentation).
    pub fn builtin_text(name: &str) -> Option<&'static str> {
        BUILTIN_FILES
            .iter()
            .find(|(n, _)| *n == name)
            .map(|(_, t)| *t)
    }

    /// Checks a document into a scenario (see the [module docs](self)).
    ///
    /// # Errors
    /// As [`Scenario::from_toml_str`].
    pub fn from_document(
        document: toml::Table,
        origin: Origin,
        overrides: Overrides,
    ) -> Result<Self> {
        let file = origin.label();
        for (old, new) in [
            ("horizon_s", "`[controller] horizon_s`"),
            ("weights", "`[controller.weights]`"),
        ] {
            if document.contains_key(old) {
                return Err(bad_field(&file, old, format!("has moved: set it as {new}")));
            }
        }
        // `[[faults]]` and `[[disturbance.patches]]` are read into the sections that implement
        // them (per setting again below, since a sweep may set them).
        let (normal, _) = crate::faults::normalise(&file, &document)?;
        let raw: Raw =
            serde_path_to_error::deserialize(toml::Value::Table(normal)).map_err(|e| {
                let path = e.path().to_string();
                ExperimentError::ScenarioParse {
                    file: file.clone(),
                    message: if path == "." {
                        e.into_inner().to_string()
                    } else {
                        format!("`{path}`: {}", e.into_inner())
                    },
                }
            })?;
        check_top_level(&file, &raw)?;
        let sweep = Sweep::parse(&file, &raw.sweep)?;
        let n_settings = sweep.len();
        let n_units = n_settings
            .saturating_mul(raw.replicates as usize)
            .saturating_mul(raw.learners.len())
            .saturating_mul(match raw.kind {
                Kind::Predictive => 1,
                _ => raw.propagators.len() * raw.backends.len(),
            });
        if n_units > MAX_UNITS {
            return Err(bad_field(
                &file,
                "sweep",
                format!(
                    "expands into {n_units} work units (settings × replicates × learners × propagators × backends), more than {MAX_UNITS}"
                ),
            ));
        }
        if !sweep.is_empty() {
            // The file's own values are checked too, even where every setting overrides them: a
            // bad value in the file is a mistake whether or not the sweep hides it.
            check_setting(&file, &document, Vec::new())?;
        }
        let mut settings = Vec::with_capacity(n_settings);
        for assignment in sweep.settings() {
            let mut doc = document.clone();
            for (k, v) in &assignment {
                set_dotted(&mut doc, k, v.clone())
                    .map_err(|m| bad_field(&file, format!("sweep.{k}"), m))?;
            }
            settings.push(check_setting(&file, &doc, assignment)?);
        }
        for (i, c) in raw.claims.iter().enumerate() {
            c.check(&file, i, &raw.learners, &sweep)?;
            if raw.claims[..i].iter().any(|o| o.id == c.id) {
                return Err(bad_field(
                    &file,
                    format!("claims[{i}].id"),
                    format!("`{}` is used twice", c.id),
                ));
            }
        }
        if let Some(figs) = &raw.figures {
            check_names(&file, "figures", figs, &FIGURES)?;
        }
        Ok(Scenario {
            origin,
            document,
            overrides,
            name: raw.name,
            description: raw.description,
            kind: raw.kind,
            course: raw.course,
            runs: raw.runs,
            replicates: raw.replicates,
            learners: raw.learners,
            propagators: raw.propagators,
            backends: raw.backends,
            axis: raw.axis,
            timing_steps: raw.timing_steps,
            seeds: raw.seeds,
            configurations: raw.configurations,
            sweep,
            settings,
            claims: raw.claims,
            figures: raw.figures,
            expect_fallbacks: raw.expect_fallbacks,
            quick: raw.quick,
        })
    }

    /// The scenario with command-line `overrides` applied (lists replaced, seed set, then the
    /// `[quick]` reductions if asked), checked again.
    ///
    /// `[quick] learners` is intersected with the learners in force, so `--learner static
    /// --quick` runs `static` even when the quick list names others.
    ///
    /// # Errors
    /// As [`Scenario::from_document`], naming the overridden field.
    pub fn with_overrides(&self, overrides: &Overrides) -> Result<Scenario> {
        let mut doc = self.document.clone();
        let list =
            |v: &[String]| toml::Value::Array(v.iter().cloned().map(toml::Value::String).collect());
        if let Some(l) = &overrides.learners {
            doc.insert("learners".into(), list(l));
            // The quick list and the claims follow the learners in force.
            restrict_to_learners(&mut doc, l);
        }
        if let Some(p) = &overrides.propagators {
            doc.insert("propagators".into(), list(p));
        }
        if let Some(b) = &overrides.backends {
            doc.insert("backends".into(), list(b));
        }
        if let Some(seed) = overrides.seed {
            let s = i64::try_from(seed).map_err(|_| {
                bad_field(
                    &self.origin.label(),
                    "seeds.base",
                    format!(
                        "--seed {seed} is larger than {} (TOML integers are 64-bit signed)",
                        i64::MAX
                    ),
                )
            })?;
            set_dotted(&mut doc, "seeds.base", toml::Value::Integer(s))
                .map_err(|m| bad_field(&self.origin.label(), "seeds.base", m))?;
        }
        // Check the overridden lists before reducing, so an error names the flag's values.
        let full = Scenario::from_document(doc.clone(), self.origin.clone(), Overrides::default())?;
        if overrides.quick {
            let q = &full.quick;
            if let Some(r) = q.runs {
                let per_run = full.configuration_per_run()?;
                doc.insert("runs".into(), toml::Value::Integer(i64::from(r)));
                let ranges = compress_runs(&per_run[..r as usize]);
                doc.insert(
                    "configurations".into(),
                    toml::Value::try_from(ranges).map_err(|e| {
                        bad_field(&self.origin.label(), "configurations", e.to_string())
                    })?,
                );
            }
            if let Some(r) = q.replicates {
                doc.insert("replicates".into(), toml::Value::Integer(i64::from(r)));
            }
            if let Some(t) = q.timing_steps {
                doc.insert("timing_steps".into(), toml::Value::Integer(i64::from(t)));
            }
            if let Some(ls) = &q.learners {
                let kept: Vec<String> = full
                    .learners
                    .iter()
                    .filter(|l| ls.contains(l))
                    .cloned()
                    .collect();
                if !kept.is_empty() {
                    doc.insert("learners".into(), list(&kept));
                }
            }
            doc.remove("quick");
            let learners: Vec<String> = match doc.get("learners").and_then(|v| v.as_array()) {
                Some(a) => a
                    .iter()
                    .filter_map(|v| v.as_str().map(String::from))
                    .collect(),
                None => Vec::new(),
            };
            restrict_to_learners(&mut doc, &learners);
        }
        Scenario::from_document(doc, self.origin.clone(), overrides.clone())
    }

    /// The scenario reduced by its `[quick]` section (`--quick`).
    ///
    /// # Errors
    /// As [`Scenario::with_overrides`].
    pub fn quick(&self) -> Result<Scenario> {
        self.with_overrides(&Overrides {
            quick: true,
            ..self.overrides.clone()
        })
    }

    /// The figures to draw: `figures` as given, else by kind — `fig4` for predictive, `fig5`
    /// (and `fig6` with a disturbance) for closed loop, `timing` for timing scenarios. (A sweep
    /// adds its own figures; see `crate::report`.)
    pub fn figure_names(&self) -> Vec<String> {
        if let Some(f) = &self.figures {
            return f.clone();
        }
        let names: &[&str] = match self.kind {
            Kind::Predictive => &["fig4"],
            Kind::ClosedLoop if self.disturbance().is_some() => &["fig5", "fig6"],
            Kind::ClosedLoop => &["fig5"],
            Kind::Timing => &["timing"],
        };
        names.iter().map(|s| s.to_string()).collect()
    }

    /// Whether `--quick` reductions were applied.
    pub fn is_quick(&self) -> bool {
        self.overrides.quick
    }

    /// The command that reproduces this scenario: `fastslow reproduce NAME` for a shipped one,
    /// `fastslow run FILE` for a user's, with the flags of its overrides.
    pub fn reproduce_command(&self) -> String {
        let what = match &self.origin {
            Origin::Builtin(n) => format!("fastslow reproduce {n}"),
            Origin::File(p) => format!("fastslow run {}", p.display()),
            Origin::Inline => format!("fastslow run {}.toml", self.name),
        };
        format!("{what}{}", self.overrides.flags())
    }

    /// The configuration name of every run (`result[i]` is run `i + 1`).
    ///
    /// # Errors
    /// As the check of `configurations` (never for a checked scenario).
    pub fn configuration_per_run(&self) -> Result<Vec<String>> {
        configuration_per_run(&self.origin.label(), self.runs, &self.configurations)
    }

    /// The runs `(first, last)` (1-based, inclusive) that `unit` drives: all of the sequence,
    /// or with `--experience` those after the runs its memory held, up to `--until-run`
    /// (`first > last`: none).
    pub fn run_range(&self, unit: &UnitSpec) -> (u32, u32) {
        match &self.overrides.experience {
            None => (1, self.runs),
            Some(e) => (
                e.held.get(&unit.id).copied().unwrap_or(0).saturating_add(1),
                e.until_run.unwrap_or(self.runs).min(self.runs),
            ),
        }
    }

    /// A fingerprint of the settings a unit's persistent memory depends on (see
    /// [`crate::experience`]): as [`Scenario::fingerprint`] without what only says how far the
    /// sequence goes (`runs`, `--quick`, `--until-run`, the configurations, which the memory
    /// checks run by run) and without the crate version (the store's schema version guards the
    /// format). A memory is used only by a unit with the same fingerprint.
    pub fn memory_fingerprint(&self, unit: &UnitSpec) -> String {
        #[derive(Serialize)]
        struct Context<'a> {
            kind: Kind,
            course: &'a str,
            seed_base: u64,
            axis: Axis,
            learner: &'a str,
            propagator: &'a str,
            backend: &'a str,
            replicate: u32,
            seed: u64,
            setting: &'a Setting,
        }
        let ctx = Context {
            kind: self.kind,
            course: &self.course,
            seed_base: self.seeds.base,
            axis: self.axis,
            learner: &unit.learner,
            propagator: &unit.propagator,
            backend: &unit.backend,
            replicate: unit.replicate,
            seed: unit.seed,
            setting: self.setting(unit),
        };
        hash_of(&ctx, "memory")
    }

    /// The first setting (the only one without a sweep).
    pub fn base_setting(&self) -> &Setting {
        &self.settings[0]
    }

    /// The setting of `unit`.
    pub fn setting(&self, unit: &UnitSpec) -> &Setting {
        &self.settings[unit.setting.min(self.settings.len() - 1)]
    }

    /// Speed reference of the first setting (m/s).
    pub fn desired_speed(&self) -> f64 {
        self.base_setting().desired_speed
    }

    /// Disturbance of the first setting.
    pub fn disturbance(&self) -> Option<DisturbanceSpec> {
        self.base_setting().disturbance
    }

    /// Prediction horizon of the first setting (s).
    pub fn horizon_s(&self) -> f64 {
        self.base_setting().horizon_s
    }

    /// Prediction horizon of the first setting in control steps.
    pub fn horizon_steps(&self) -> usize {
        self.base_setting().horizon_steps()
    }

    /// The controller configuration of `unit`: its setting's, with the unit's backend,
    /// propagator and seed.
    pub fn mpc_config(&self, unit: &UnitSpec) -> MpcConfig {
        let mut c = self.setting(unit).controller.clone();
        c.backend = unit.backend.clone();
        c.propagator = unit.propagator.clone();
        c.propagator_seed = unit.seed;
        c
    }

    /// Base seed of the simulator for `replicate`: the scenario's base seed itself for
    /// replicate 0 (so `fig4` replicate 0 drives exactly the runs of `fastslow simulate
    /// --scenario fig4 --seed 4`), [`derive_seed`]`(base, ["replicate"], [replicate])` otherwise.
    pub fn replicate_seed(&self, replicate: u32) -> u64 {
        if replicate == 0 {
            self.seeds.base
        } else {
            derive_seed(self.seeds.base, &["replicate"], &[u64::from(replicate)])
        }
    }

    /// Seed of the simulated plant (process and localisation noise) for `run` (1-based) of
    /// `replicate`: `fastslow_sim::run_seed(replicate_seed(replicate), run)`, the seed
    /// `fastslow_sim::simulate_runs` gives that run.
    ///
    /// Independent of the setting, learner, propagator and backend on purpose (common random
    /// numbers): every unit of a replicate drives run `k` through the same noise realisation, so
    /// differences between them are not noise. Also independent of the scenario name: `fig5`
    /// and `fig6` share base 5 and so drive the same runs.
    pub fn plant_seed(&self, replicate: u32, run: u32) -> u64 {
        fastslow_sim::run_seed(self.replicate_seed(replicate), run)
    }

    /// Seed of a unit's own randomness (the Monte Carlo propagator): from the base seed, the
    /// propagator, the backend and the replicate — not the learner or the setting, so that
    /// comparisons between those are paired in this randomness too.
    pub fn unit_seed(&self, propagator: &str, backend: &str, replicate: u32) -> u64 {
        derive_seed(
            self.seeds.base,
            &["unit", propagator, backend],
            &[u64::from(replicate)],
        )
    }

    /// The scenario's work units in a fixed order (the order sharding relies on): replicate,
    /// setting, learner, propagator, backend. `predictive` scenarios do not use the MPC, so
    /// their units take the first propagator and backend only.
    pub fn units(&self) -> Vec<UnitSpec> {
        let (props, backs): (&[String], &[String]) = match self.kind {
            Kind::Predictive => (&self.propagators[..1], &self.backends[..1]),
            _ => (&self.propagators, &self.backends),
        };
        let mut units = Vec::new();
        for replicate in 0..self.replicates {
            for (si, setting) in self.settings.iter().enumerate() {
                for learner in &self.learners {
                    for propagator in props {
                        for backend in backs {
                            let sid = if setting.id.is_empty() {
                                String::new()
                            } else {
                                format!("-{}", setting.id)
                            };
                            let id = format!(
                                "{}-{learner}-{propagator}-{backend}{sid}-r{replicate}",
                                self.name
                            );
                            let mut u = UnitSpec {
                                id,
                                scenario: self.name.clone(),
                                learner: learner.clone(),
                                propagator: propagator.clone(),
                                backend: backend.clone(),
                                replicate,
                                setting: si,
                                seed: self.unit_seed(propagator, backend, replicate),
                                fingerprint: String::new(),
                            };
                            u.fingerprint = self.fingerprint(&u);
                            units.push(u);
                        }
                    }
                }
            }
        }
        units
    }

    /// A fingerprint of everything that determines `unit`'s result: the crate version,
    /// `--quick`, the scenario's resolved content that the unit reads (kind, course, runs and
    /// their configurations, seeds, timing steps, axis, its setting's resolved configurations)
    /// and the unit itself. Resume reuses a result only when it matches.
    ///
    /// Not part of it, on purpose: the shard (a unit computes the same result in any shard,
    /// which `merge` relies on), the scenario's name and description, other settings, claims.
    pub fn fingerprint(&self, unit: &UnitSpec) -> String {
        #[derive(Serialize)]
        struct Context<'a> {
            crate_version: &'a str,
            quick: bool,
            kind: Kind,
            course: &'a str,
            runs: u32,
            configurations: Vec<String>,
            seed_base: u64,
            timing_steps: u32,
            axis: Axis,
            learner: &'a str,
            propagator: &'a str,
            backend: &'a str,
            replicate: u32,
            seed: u64,
            setting: &'a Setting,
            #[serde(skip_serializing_if = "Option::is_none")]
            runs_driven: Option<(u32, u32)>,
            #[serde(skip_serializing_if = "Option::is_none")]
            experience_session: Option<&'a str>,
        }
        let experience = self.overrides.experience.as_ref();
        let ctx = Context {
            runs_driven: experience.map(|_| self.run_range(unit)),
            experience_session: experience.map(|e| e.session.as_str()),
            crate_version: env!("CARGO_PKG_VERSION"),
            quick: self.is_quick(),
            kind: self.kind,
            course: &self.course,
            runs: self.runs,
            configurations: self.configuration_per_run().unwrap_or_default(),
            seed_base: self.seeds.base,
            timing_steps: self.timing_steps,
            axis: self.axis,
            learner: &unit.learner,
            propagator: &unit.propagator,
            backend: &unit.backend,
            replicate: unit.replicate,
            seed: unit.seed,
            setting: self.setting(unit),
        };
        hash_of(&ctx, "fingerprint")
    }

    /// Rough peak memory (bytes) of this scenario's unit results: closed-loop runs keep about
    /// 20 numbers per control step, predictive runs a few per run.
    pub fn memory_estimate(&self, units: usize) -> u64 {
        let steps_per_run = match self.kind {
            Kind::Timing => u64::from(self.timing_steps),
            Kind::ClosedLoop => (crate::drive::MAX_RUN_TIME / DT) as u64,
            Kind::Predictive => 100,
        };
        (units as u64)
            .saturating_mul(u64::from(self.runs))
            .saturating_mul(steps_per_run)
            .saturating_mul(160)
    }
}

/// Restricts the `[quick] learners` list and the claims of `doc` to `learners`: a claim's learner
/// lists keep the learners in force, and a claim left without a learner in one of its arms is
/// dropped (it cannot be evaluated).
fn restrict_to_learners(doc: &mut toml::Table, learners: &[String]) {
    let keep = |v: &toml::Value| v.as_str().is_some_and(|l| learners.iter().any(|x| x == l));
    if let Some(toml::Value::Table(q)) = doc.get_mut("quick") {
        if let Some(toml::Value::Array(ls)) = q.get_mut("learners") {
            ls.retain(keep);
        }
        if q.get("learners")
            .and_then(|v| v.as_array())
            .is_some_and(|a| a.is_empty())
        {
            q.remove("learners");
        }
    }
    if let Some(toml::Value::Array(claims)) = doc.get_mut("claims") {
        claims.retain_mut(|c| {
            let Some(t) = c.as_table_mut() else {
                return true;
            };
            for arm in ["a", "b"] {
                let Some(toml::Value::Table(a)) = t.get_mut(arm) else {
                    continue;
                };
                match a.get_mut("learner") {
                    Some(toml::Value::Array(ls)) => {
                        ls.retain(keep);
                        if ls.is_empty() {
                            return false;
                        }
                    }
                    Some(v) if !keep(v) => return false,
                    _ => {}
                }
            }
            true
        });
    }
}

/// Checks the top-level keys (everything but the sections, which [`check_setting`] checks).
fn check_top_level(file: &Path, s: &Raw) -> Result<()> {
    let bad = |field: &str, message: String| Err(bad_field(file, field, message));
    if s.name.is_empty()
        || !s
            .name
            .chars()
            .all(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || c == '-' || c == '_')
    {
        return bad(
            "name",
            format!(
                "`{}` must be non-empty lower-case letters, digits, `-` or `_` (it names output folders)",
                s.name
            ),
        );
    }
    if !COURSES.contains(&s.course.as_str()) {
        return bad(
            "course",
            format!("`{}` is unknown (known: {})", s.course, COURSES.join(", ")),
        );
    }
    if !(1..=MAX_RUNS).contains(&s.runs) {
        return bad(
            "runs",
            format!("must be at least 1 and at most {MAX_RUNS}, got {}", s.runs),
        );
    }
    if !(1..=MAX_REPLICATES).contains(&s.replicates) {
        return bad(
            "replicates",
            format!(
                "must be at least 1 and at most {MAX_REPLICATES}, got {}",
                s.replicates
            ),
        );
    }
    check_names(file, "learners", &s.learners, LEARNERS)?;
    check_names(file, "propagators", &s.propagators, PROPAGATORS)?;
    check_names(file, "backends", &s.backends, BACKENDS)?;
    match (s.kind, s.timing_steps) {
        (Kind::Timing, 0) => {
            return bad(
                "timing_steps",
                "must be at least 1 for a timing scenario".into(),
            );
        }
        (Kind::Timing, n) if n > MAX_TIMING_STEPS => {
            return bad(
                "timing_steps",
                format!("must be at most {MAX_TIMING_STEPS}, got {n}"),
            );
        }
        (Kind::Predictive | Kind::ClosedLoop, n) if n != 0 => {
            return bad(
                "timing_steps",
                format!("must be 0 unless kind = \"timing\", got {n}"),
            );
        }
        _ => {}
    }
    configuration_per_run(file, s.runs, &s.configurations)?;
    let q = &s.quick;
    if let Some(r) = q.runs
        && (r == 0 || r > s.runs)
    {
        return bad(
            "quick.runs",
            format!("must be between 1 and runs = {}, got {r}", s.runs),
        );
    }
    if let Some(r) = q.replicates
        && (r == 0 || r > s.replicates)
    {
        return bad(
            "quick.replicates",
            format!(
                "must be between 1 and replicates = {}, got {r}",
                s.replicates
            ),
        );
    }
    if let Some(t) = q.timing_steps
        && (t == 0 || t > s.timing_steps)
    {
        return bad(
            "quick.timing_steps",
            format!(
                "must be between 1 and timing_steps = {}, got {t}",
                s.timing_steps
            ),
        );
    }
    if let Some(ls) = &q.learners {
        check_names(file, "quick.learners", ls, LEARNERS)?;
        if let Some(l) = ls.iter().find(|l| !s.learners.contains(l)) {
            return bad(
                "quick.learners",
                format!("`{l}` is not one of the scenario's learners"),
            );
        }
    }
    Ok(())
}

/// Keys of `MpcConfig` that the scenario sets elsewhere, with where.
const CONTROLLER_ELSEWHERE: [(&str, &str); 6] = [
    ("horizon", "`[controller] horizon_s` (seconds)"),
    ("dt", "nowhere: the control period is the plant's 0.1 s"),
    ("desired_speed", "the top-level `desired_speed`"),
    ("backend", "the top-level `backends` list (or --backend)"),
    (
        "propagator",
        "the top-level `propagators` list (or --propagator)",
    ),
    (
        "propagator_seed",
        "`[seeds] base` (each unit's seed derives from it)",
    ),
];

/// Keys of `PlantConfig` that the scenario sets elsewhere, with where.
const PLANT_ELSEWHERE: [(&str, &str); 3] = [
    ("configuration", "`[[configurations]]`"),
    ("disturbance", "`[disturbance]`"),
    ("seed", "`[seeds] base` (each run's seed derives from it)"),
];

/// Resolves and checks the sections of one setting's document.
fn check_setting(file: &Path, doc: &toml::Table, assignment: Assignment) -> Result<Setting> {
    let (doc, learner_faults) = crate::faults::normalise(file, doc)?;
    let doc = &doc;
    let empty = toml::Table::new();
    let section = |name: &str| -> Result<&toml::Table> {
        match doc.get(name) {
            None => Ok(&empty),
            Some(toml::Value::Table(t)) => Ok(t),
            Some(other) => Err(bad_field(
                file,
                name,
                format!("must be a table (`[{name}]`), got {other}"),
            )),
        }
    };
    let desired_speed = match get_dotted(doc, "desired_speed") {
        Some(toml::Value::Float(f)) => *f,
        Some(toml::Value::Integer(i)) => *i as f64,
        other => {
            return Err(bad_field(
                file,
                "desired_speed",
                format!(
                    "must be a speed in m/s, got {}",
                    other.map_or("nothing".to_string(), |v| v.to_string())
                ),
            ));
        }
    };
    if !(desired_speed.is_finite() && desired_speed > 0.0) {
        return Err(bad_field(
            file,
            "desired_speed",
            format!("must be a positive speed in m/s, got {desired_speed}"),
        ));
    }

    let learner: LearnerConfig = resolve_section(
        file,
        "learner",
        &LearnerConfig::default(),
        section("learner")?,
    )?;
    learner.check().map_err(|e| match e {
        fastslow_learn::LearnError::InvalidConfig { field, reason } => {
            bad_field(file, format!("learner.{field}"), reason)
        }
        other => bad_field(file, "learner", other.to_string()),
    })?;

    let plant_table = section("plant")?;
    for (key, place) in PLANT_ELSEWHERE {
        if plant_table.contains_key(key) {
            return Err(bad_field(
                file,
                format!("plant.{key}"),
                format!("is set by {place}"),
            ));
        }
    }
    let plant: PlantConfig = resolve_section(file, "plant", &PlantConfig::default(), plant_table)?;
    plant.validate().map_err(|e| match e {
        fastslow_sim::SimError::InvalidSetting {
            name,
            value,
            reason,
        } => bad_field(
            file,
            format!("plant.{name}"),
            format!("{reason}, got {value}"),
        ),
        other => bad_field(file, "plant", other.to_string()),
    })?;
    if desired_speed > plant.limits.v_max {
        return Err(bad_field(
            file,
            "desired_speed",
            format!(
                "{desired_speed} m/s is above the robot's speed limit plant.limits.v_max = {} m/s",
                plant.limits.v_max
            ),
        ));
    }

    let mut controller_table = section("controller")?.clone();
    for (key, place) in CONTROLLER_ELSEWHERE {
        if controller_table.contains_key(key) {
            return Err(bad_field(
                file,
                format!("controller.{key}"),
                format!("is set by {place}"),
            ));
        }
    }
    let horizon_s = match controller_table.remove("horizon_s") {
        None => MpcConfig::paper().horizon as f64 * DT,
        Some(toml::Value::Float(f)) => f,
        Some(toml::Value::Integer(i)) => i as f64,
        Some(other) => {
            return Err(bad_field(
                file,
                "controller.horizon_s",
                format!("must be a time in s, got {other}"),
            ));
        }
    };
    if !(horizon_s.is_finite() && horizon_s > 0.0) {
        return Err(bad_field(
            file,
            "controller.horizon_s",
            format!("must be a positive time in s, got {horizon_s}"),
        ));
    }
    let steps = horizon_s / DT;
    if (steps - steps.round()).abs() > 1e-9 || steps.round() < 1.0 {
        return Err(bad_field(
            file,
            "controller.horizon_s",
            format!("{horizon_s} s is not a whole number (≥ 1) of {DT} s control steps"),
        ));
    }
    if horizon_s > MAX_HORIZON_S {
        return Err(bad_field(
            file,
            "controller.horizon_s",
            format!(
                "{horizon_s} s is longer than the {MAX_HORIZON_S} s limit (did you mean milliseconds or steps?)"
            ),
        ));
    }
    let mut controller: MpcConfig =
        resolve_section(file, "controller", &MpcConfig::paper(), &controller_table)?;
    controller.horizon = steps.round() as usize;
    controller.desired_speed = desired_speed;
    controller.check().map_err(|e| {
        let text = e.to_string();
        // MpcError::Config messages start with the field's name.
        let field = text
            .split_whitespace()
            .find(|w| {
                w.chars()
                    .all(|c| c.is_ascii_lowercase() || c == '_' || c == '.')
                    && w.contains('_')
            })
            .map(|w| format!("controller.{w}"))
            .unwrap_or_else(|| "controller".into());
        bad_field(file, field, text)
    })?;

    let disturbance: Option<DisturbanceSpec> = match doc.get("disturbance") {
        None => None,
        Some(v) => Some(serde_path_to_error::deserialize(v.clone()).map_err(|e| {
            let path = e.path().to_string();
            bad_field(
                file,
                if path == "." {
                    "disturbance".to_string()
                } else {
                    format!("disturbance.{path}")
                },
                e.into_inner().to_string(),
            )
        })?),
    };
    if let Some(d) = &disturbance
        && !(d.factor.is_finite() && d.factor >= 0.0)
    {
        return Err(bad_field(
            file,
            "disturbance.factor",
            format!("must be a finite factor >= 0, got {}", d.factor),
        ));
    }
    Ok(Setting {
        id: setting_id(&assignment),
        assignment,
        desired_speed,
        horizon_s,
        learner,
        controller,
        plant,
        disturbance,
        learner_faults,
    })
}

/// The configuration of every run from `[[configurations]]`.
fn configuration_per_run(file: &Path, runs: u32, ranges: &[ConfigRange]) -> Result<Vec<String>> {
    let names = configuration_names();
    let mut per_run: Vec<Option<String>> = vec![None; runs.min(MAX_RUNS) as usize];
    if ranges.is_empty() {
        return Err(bad_field(
            file,
            "configurations",
            "is empty: give the configuration of every run",
        ));
    }
    for (i, c) in ranges.iter().enumerate() {
        let field = format!("configurations[{i}]");
        let err = |sub: &str, message: String| bad_field(file, format!("{field}.{sub}"), message);
        if !names.contains(&c.config.as_str()) {
            return Err(err(
                "config",
                format!("`{}` is unknown (known: {})", c.config, names.join(", ")),
            ));
        }
        let (a, b) = parse_run_range(&c.runs).map_err(|m| err("runs", m))?;
        if b > runs {
            return Err(err("runs", format!("`{}` goes past runs = {runs}", c.runs)));
        }
        for r in a..=b {
            let slot = &mut per_run[r as usize - 1];
            if let Some(prev) = slot {
                return Err(err(
                    "runs",
                    format!("run {r} is already given configuration `{prev}`"),
                ));
            }
            *slot = Some(c.config.clone());
        }
    }
    per_run
        .into_iter()
        .enumerate()
        .map(|(i, c)| {
            c.ok_or_else(|| {
                bad_field(
                    file,
                    "configurations",
                    format!("run {} has no configuration", i + 1),
                )
            })
        })
        .collect()
}

/// One work unit of a scenario: a learner's run sequence under one setting, propagator, backend
/// and replicate. Independent of every other unit, so units run in parallel and shard freely.
#[derive(Debug, Clone, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct UnitSpec {
    /// Unique id, `<scenario>-<learner>-<propagator>-<backend>[-<setting>]-r<replicate>`.
    pub id: String,
    /// Scenario name.
    pub scenario: String,
    /// Learner name.
    pub learner: String,
    /// Propagator name.
    pub propagator: String,
    /// QP backend name.
    pub backend: String,
    /// Replicate index (0-based).
    pub replicate: u32,
    /// Index of its setting in [`Scenario::settings`].
    pub setting: usize,
    /// The unit's own seed ([`Scenario::unit_seed`]).
    pub seed: u64,
    /// [`Scenario::fingerprint`] of the unit.
    pub fingerprint: String,
}

impl crate::harness::WorkUnit for UnitSpec {
    fn id(&self) -> &str {
        &self.id
    }

    fn fingerprint(&self) -> &str {
        &self.fingerprint
    }
}

/// Deterministic seed derivation: `splitmix64` over the base seed, the FNV-1a 64 hash of each
/// label (each followed by a 0xff separator byte so `["ab","c"]` ≠ `["a","bc"]`) and the numbers.
///
/// $h_0 = \mathrm{sm}(base)$, $h \leftarrow \mathrm{sm}(h \oplus \mathrm{fnv}(label))$ per label,
/// $h \leftarrow \mathrm{sm}(h \oplus n)$ per number, where sm is the splitmix64 finaliser. The
/// result is stable across platforms, Rust versions and runs (no `std` hasher is involved).
pub fn derive_seed(base: u64, labels: &[&str], numbers: &[u64]) -> u64 {
    let mut h = splitmix64(base);
    for l in labels {
        h = splitmix64(h ^ fnv1a64(l.as_bytes()));
    }
    for &n in numbers {
        h = splitmix64(h ^ n);
    }
    h
}

/// splitmix64 finaliser (Steele, Lea, Flood 2014): a bijective 64-bit mixer.
fn splitmix64(x: u64) -> u64 {
    let mut z = x.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// A stable 16-hex-digit hash of `value`'s JSON text under `tag` (the unit fingerprint and the
/// memory fingerprint). serde_json writes struct fields in declaration order and floats by
/// shortest round-trip, so the text (and the hash) is stable across runs and machines.
fn hash_of<T: Serialize>(value: &T, tag: &str) -> String {
    let text = serde_json::to_string(value).unwrap_or_default();
    format!(
        "{:016x}",
        derive_seed(fnv1a64(text.as_bytes()), &[tag], &[])
    )
}

/// FNV-1a 64-bit hash of `bytes` followed by one 0xff separator byte.
pub(crate) fn fnv1a64(bytes: &[u8]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for &b in bytes.iter().chain(std::iter::once(&0xff)) {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}

/// Parses `"a-b"` or `"a"` (1-based, `a <= b`).
pub(crate) fn parse_run_range(text: &str) -> std::result::Result<(u32, u32), String> {
    let num = |t: &str| {
        t.trim()
            .parse::<u32>()
            .map_err(|_| format!("`{text}` is not a run or a run range like \"2-4\""))
    };
    let (a, b) = match text.split_once('-') {
        Some((a, b)) => (num(a)?, num(b)?),
        None => {
            let a = num(text)?;
            (a, a)
        }
    };
    if a == 0 {
        return Err(format!("`{text}`: runs are numbered from 1"));
    }
    if a > b {
        return Err(format!("`{text}`: the range ends before it starts"));
    }
    Ok((a, b))
}

/// Collapses a per-run list into `[[configurations]]` entries.
fn compress_runs(per_run: &[String]) -> Vec<ConfigRange> {
    let mut out: Vec<(u32, u32, String)> = Vec::new();
    for (i, c) in per_run.iter().enumerate() {
        let r = i as u32 + 1;
        match out.last_mut() {
            Some((_, b, name)) if name == c => *b = r,
            _ => out.push((r, r, c.clone())),
        }
    }
    out.into_iter()
        .map(|(a, b, config)| ConfigRange {
            runs: if a == b {
                a.to_string()
            } else {
                format!("{a}-{b}")
            },
            config,
        })
        .collect()
}

/// Checks a list of names: non-empty, known, no duplicates.
fn check_names(file: &Path, field: &str, names: &[String], known: &[&str]) -> Result<()> {
    let bad = |message: String| Err(bad_field(file, field, message));
    if names.is_empty() {
        return bad(format!("is empty (choose from: {})", known.join(", ")));
    }
    let mut seen = BTreeSet::new();
    for n in names {
        if !known.contains(&n.as_str()) {
            return bad(format!("`{n}` is unknown (known: {})", known.join(", ")));
        }
        if !seen.insert(n.as_str()) {
            return bad(format!("`{n}` is listed twice"));
        }
    }
    Ok(())
}

/// Label of a file in error messages when text did not come from a file.
pub fn inline_label() -> PathBuf {
    Origin::Inline.label()
}

#[cfg(test)]
mod tests;
