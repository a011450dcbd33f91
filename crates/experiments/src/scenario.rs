//! Experiment scenarios: one TOML file per experiment, every parameter explicit.
//!
//! The shipped scenarios live in `crates/experiments/scenarios/` and are embedded in the binary
//! ([`Scenario::builtin`]); `fastslow run FILE.toml` loads any other file with
//! [`Scenario::load`]. Unknown keys are errors (a typo must not silently fall back to a default),
//! and [`Scenario::validate`] names the file and the field of the first bad value.
//!
//! # Schema
//!
//! | key | type | meaning |
//! |---|---|---|
//! | `name` | string | experiment id: lower-case letters, digits, `-`, `_` (used in paths) |
//! | `description` | string | one line for reports |
//! | `kind` | `predictive` \| `closed_loop` \| `timing` | what is measured (see [`Kind`]) |
//! | `course` | string | built-in course: `fig4`, `circle`, `offroad` |
//! | `desired_speed` | float > 0 | speed reference (m/s) |
//! | `runs` | int ≥ 1 | runs (traverses) per learner sequence |
//! | `replicates` | int ≥ 1 | independent repetitions of the whole sequence with derived seeds |
//! | `learners` | list of strings | `static`, `fast`, `longterm`, `fastslow`, `gp` |
//! | `propagators` | list of strings | `ekf`, `ekf-no-cross`, `sigma-point`, `monte-carlo` |
//! | `backends` | list of strings | `clarabel`, `osqp` |
//! | `horizon_s` | float > 0 | prediction horizon (s), a whole number of 0.1 s steps |
//! | `axis` | `v` \| `omega` | actuator evaluated by a `predictive` scenario |
//! | `timing_steps` | int ≥ 1 | control steps timed per unit (`timing` only; 0 otherwise) |
//! | `[seeds] base` | int | base seed; per-unit and per-run seeds derive from it ([`derive_seed`]) |
//! | `[[configurations]] runs, config` | `"a-b"` or `"a"`, string | operating configuration per run; the entries must cover runs `1..=runs` exactly once |
//! | `[disturbance] factor, from_vertex` | float ≥ 0, int | optional: turn-rate commands × `factor` from vertex `from_vertex` on |
//! | `[weights]` | floats ≥ 0 | optional overrides of the MPC cost weights (names of `fastslow_mpc::MpcWeights`) |
//! | `[quick] runs, replicates, timing_steps, learners` | ints, optional list | reductions of `--quick` (smaller sweeps for CI and smoke tests) |

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::error::{ExperimentError, Result};

/// Built-in course names (kept equal to `fastslow_sim::Course::NAMES`; this crate does not
/// depend on the simulator so that it builds fast).
pub const COURSES: [&str; 3] = ["fig4", "circle", "offroad"];
/// Learner names (equal to `fastslow_learn::LEARNER_NAMES`).
pub const LEARNERS: [&str; 5] = ["static", "fast", "longterm", "fastslow", "gp"];
/// Propagator names (accepted by `fastslow_propagate::propagator_by_name`).
pub const PROPAGATORS: [&str; 4] = ["ekf", "ekf-no-cross", "sigma-point", "monte-carlo"];
/// QP backend names (equal to `fastslow_qp::BACKEND_NAMES`).
pub const BACKENDS: [&str; 2] = ["clarabel", "osqp"];
/// Operating configuration names (equal to `fastslow_sim::Configuration::name`).
pub const CONFIGURATIONS: [&str; 6] = [
    "nominal",
    "loaded",
    "understeer",
    "oversteer",
    "loaded-understeer",
    "loaded-oversteer",
];
/// Control period (s) (equal to `fastslow_dynamics::DT`).
pub const DT: f64 = 0.1;

/// Names of the scenarios shipped in `crates/experiments/scenarios/`.
pub const BUILTIN_NAMES: [&str; 5] = ["fig4", "fig5", "fig6", "fig7", "timing"];

/// The shipped scenario files, embedded at compile time.
const BUILTIN_FILES: [(&str, &str); 5] = [
    ("fig4", include_str!("../scenarios/fig4.toml")),
    ("fig5", include_str!("../scenarios/fig5.toml")),
    ("fig6", include_str!("../scenarios/fig6.toml")),
    ("fig7", include_str!("../scenarios/fig7.toml")),
    ("timing", include_str!("../scenarios/timing.toml")),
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
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Axis {
    /// Translational actuator (speed).
    V,
    /// Rotational actuator (turn rate), the paper's Fig. 4.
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
    /// Configuration name (see [`CONFIGURATIONS`]).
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

/// Optional overrides of the MPC cost weights; absent fields keep the paper's values
/// (VI-A: lag 50, contouring 200, heading 200, speed 2, turn rate 2; commands 1, 1, progress 50;
/// rates 10, 15, 5).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
#[allow(missing_docs)]
pub struct WeightOverrides {
    pub lag: Option<f64>,
    pub contouring: Option<f64>,
    pub heading: Option<f64>,
    pub speed: Option<f64>,
    pub turn_rate: Option<f64>,
    pub v_cmd: Option<f64>,
    pub omega_cmd: Option<f64>,
    pub progress: Option<f64>,
    pub v_cmd_rate: Option<f64>,
    pub omega_cmd_rate: Option<f64>,
    pub progress_rate: Option<f64>,
}

impl WeightOverrides {
    /// `(field name, value)` of every override that is set.
    pub fn set_fields(&self) -> Vec<(&'static str, f64)> {
        [
            ("lag", self.lag),
            ("contouring", self.contouring),
            ("heading", self.heading),
            ("speed", self.speed),
            ("turn_rate", self.turn_rate),
            ("v_cmd", self.v_cmd),
            ("omega_cmd", self.omega_cmd),
            ("progress", self.progress),
            ("v_cmd_rate", self.v_cmd_rate),
            ("omega_cmd_rate", self.omega_cmd_rate),
            ("progress_rate", self.progress_rate),
        ]
        .into_iter()
        .filter_map(|(n, v)| v.map(|v| (n, v)))
        .collect()
    }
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
    /// Subset of the learners in quick mode.
    pub learners: Option<Vec<String>>,
}

/// One experiment, as read from its TOML file (see the [module docs](self) for the schema).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
#[allow(missing_docs)] // each field is documented in the schema table of the module docs
pub struct Scenario {
    pub name: String,
    pub description: String,
    pub kind: Kind,
    pub course: String,
    pub desired_speed: f64,
    pub runs: u32,
    pub replicates: u32,
    pub learners: Vec<String>,
    pub propagators: Vec<String>,
    pub backends: Vec<String>,
    pub horizon_s: f64,
    pub axis: Axis,
    pub timing_steps: u32,
    pub seeds: Seeds,
    pub configurations: Vec<ConfigRange>,
    #[serde(default)]
    pub disturbance: Option<DisturbanceSpec>,
    #[serde(default)]
    pub weights: WeightOverrides,
    #[serde(default)]
    pub quick: QuickMode,
}

/// Label of a file in error messages when text did not come from a file.
fn inline() -> PathBuf {
    PathBuf::from("<inline>")
}

impl Scenario {
    /// Parses and validates scenario text; `file` is only used to name the source in errors.
    ///
    /// # Errors
    /// [`ExperimentError::ScenarioParse`] for invalid TOML, unknown or missing keys and wrong
    /// types; [`ExperimentError::ScenarioInvalid`] for bad values (see [`Scenario::validate`]).
    pub fn from_toml_str(text: &str, file: &Path) -> Result<Self> {
        let s: Scenario = toml::from_str(text).map_err(|e| ExperimentError::ScenarioParse {
            file: file.to_path_buf(),
            message: e.to_string().trim_end().to_string(),
        })?;
        s.validate(file)?;
        Ok(s)
    }

    /// Loads and validates a scenario file.
    ///
    /// # Errors
    /// [`ExperimentError::Io`] when the file cannot be read, otherwise as
    /// [`Scenario::from_toml_str`].
    pub fn load(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| ExperimentError::io("cannot read scenario", path, e))?;
        Self::from_toml_str(&text, path)
    }

    /// One of the shipped scenarios by name ([`BUILTIN_NAMES`]).
    ///
    /// # Errors
    /// [`ExperimentError::ScenarioInvalid`] for an unknown name (listing the known ones).
    pub fn builtin(name: &str) -> Result<Self> {
        let (_, text) = BUILTIN_FILES
            .iter()
            .find(|(n, _)| *n == name)
            .ok_or_else(|| ExperimentError::ScenarioInvalid {
                file: PathBuf::from(name),
                field: "name".into(),
                message: format!(
                    "`{name}` is not a built-in scenario (known: {})",
                    BUILTIN_NAMES.join(", ")
                ),
            })?;
        Self::from_toml_str(text, &PathBuf::from(format!("scenarios/{name}.toml")))
    }

    /// Checks every field; `file` names the source in errors.
    ///
    /// # Errors
    /// [`ExperimentError::ScenarioInvalid`] naming the first bad field: a bad `name`, unknown
    /// course, learner, propagator, backend or configuration, duplicates in a list, an empty
    /// list, `runs = 0`, a non-positive or non-finite speed or horizon, a horizon that is not a
    /// whole number of steps, configurations that do not cover every run exactly once, a negative
    /// or non-finite disturbance factor or weight, `timing_steps` not matching the kind, or a
    /// quick mode that enlarges the scenario.
    pub fn validate(&self, file: &Path) -> Result<()> {
        let bad = |field: &str, message: String| {
            Err(ExperimentError::ScenarioInvalid {
                file: file.to_path_buf(),
                field: field.to_string(),
                message,
            })
        };
        if self.name.is_empty()
            || !self
                .name
                .chars()
                .all(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || c == '-' || c == '_')
        {
            return bad(
                "name",
                format!(
                    "`{}` must be non-empty lower-case letters, digits, `-` or `_` (it names output folders)",
                    self.name
                ),
            );
        }
        if !COURSES.contains(&self.course.as_str()) {
            return bad(
                "course",
                format!(
                    "`{}` is unknown (known: {})",
                    self.course,
                    COURSES.join(", ")
                ),
            );
        }
        if !(self.desired_speed.is_finite() && self.desired_speed > 0.0) {
            return bad(
                "desired_speed",
                format!(
                    "must be a positive speed in m/s, got {}",
                    self.desired_speed
                ),
            );
        }
        if self.runs == 0 {
            return bad("runs", "must be at least 1".into());
        }
        if self.replicates == 0 {
            return bad("replicates", "must be at least 1".into());
        }
        check_names(file, "learners", &self.learners, &LEARNERS)?;
        check_names(file, "propagators", &self.propagators, &PROPAGATORS)?;
        check_names(file, "backends", &self.backends, &BACKENDS)?;
        if !(self.horizon_s.is_finite() && self.horizon_s > 0.0) {
            return bad(
                "horizon_s",
                format!("must be a positive time in s, got {}", self.horizon_s),
            );
        }
        let steps = self.horizon_s / DT;
        if (steps - steps.round()).abs() > 1e-9 {
            return bad(
                "horizon_s",
                format!(
                    "{} s is not a whole number of {DT} s control steps",
                    self.horizon_s
                ),
            );
        }
        match (self.kind, self.timing_steps) {
            (Kind::Timing, 0) => {
                return bad(
                    "timing_steps",
                    "must be at least 1 for a timing scenario".into(),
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
        self.configuration_per_run_checked(file)?;
        if let Some(d) = &self.disturbance
            && !(d.factor.is_finite() && d.factor >= 0.0)
        {
            return bad(
                "disturbance.factor",
                format!("must be a finite factor >= 0, got {}", d.factor),
            );
        }
        for (field, v) in self.weights.set_fields() {
            if !(v.is_finite() && v >= 0.0) {
                return bad(
                    &format!("weights.{field}"),
                    format!("must be a finite weight >= 0, got {v}"),
                );
            }
        }
        let q = &self.quick;
        if let Some(r) = q.runs
            && (r == 0 || r > self.runs)
        {
            return bad(
                "quick.runs",
                format!("must be between 1 and runs = {}, got {r}", self.runs),
            );
        }
        if let Some(r) = q.replicates
            && (r == 0 || r > self.replicates)
        {
            return bad(
                "quick.replicates",
                format!(
                    "must be between 1 and replicates = {}, got {r}",
                    self.replicates
                ),
            );
        }
        if let Some(t) = q.timing_steps
            && (t == 0 || t > self.timing_steps)
        {
            return bad(
                "quick.timing_steps",
                format!(
                    "must be between 1 and timing_steps = {}, got {t}",
                    self.timing_steps
                ),
            );
        }
        if let Some(ls) = &q.learners {
            check_names(file, "quick.learners", ls, &LEARNERS)?;
            if let Some(l) = ls.iter().find(|l| !self.learners.contains(l)) {
                return bad(
                    "quick.learners",
                    format!("`{l}` is not one of the scenario's learners"),
                );
            }
        }
        Ok(())
    }

    /// The configuration name of every run (`result[i]` is run `i + 1`).
    ///
    /// # Errors
    /// As [`Scenario::validate`] for the `configurations` field (never for a validated scenario).
    pub fn configuration_per_run(&self) -> Result<Vec<String>> {
        self.configuration_per_run_checked(&inline())
    }

    fn configuration_per_run_checked(&self, file: &Path) -> Result<Vec<String>> {
        let mut per_run: Vec<Option<String>> = vec![None; self.runs as usize];
        if self.configurations.is_empty() {
            return Err(ExperimentError::ScenarioInvalid {
                file: file.to_path_buf(),
                field: "configurations".into(),
                message: "is empty: give the configuration of every run".into(),
            });
        }
        for (i, c) in self.configurations.iter().enumerate() {
            let field = format!("configurations[{i}]");
            let err = |sub: &str, message: String| ExperimentError::ScenarioInvalid {
                file: file.to_path_buf(),
                field: format!("{field}.{sub}"),
                message,
            };
            if !CONFIGURATIONS.contains(&c.config.as_str()) {
                return Err(err(
                    "config",
                    format!(
                        "`{}` is unknown (known: {})",
                        c.config,
                        CONFIGURATIONS.join(", ")
                    ),
                ));
            }
            let (a, b) = parse_run_range(&c.runs).map_err(|m| err("runs", m))?;
            if b > self.runs {
                return Err(err(
                    "runs",
                    format!("`{}` goes past runs = {}", c.runs, self.runs),
                ));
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
                c.ok_or_else(|| ExperimentError::ScenarioInvalid {
                    file: file.to_path_buf(),
                    field: "configurations".into(),
                    message: format!("run {} has no configuration", i + 1),
                })
            })
            .collect()
    }

    /// The prediction horizon in control steps.
    pub fn horizon_steps(&self) -> usize {
        (self.horizon_s / DT).round() as usize
    }

    /// The scenario reduced by its `[quick]` section (`--quick`); the name is kept, so quick
    /// results are written where full ones would be (the manifest records `quick`).
    ///
    /// # Errors
    /// As [`Scenario::configuration_per_run`].
    pub fn quick(&self) -> Result<Scenario> {
        let mut s = self.clone();
        let q = &self.quick;
        if let Some(r) = q.runs {
            let per_run = self.configuration_per_run()?;
            s.runs = r;
            s.configurations = compress_runs(&per_run[..r as usize]);
        }
        if let Some(r) = q.replicates {
            s.replicates = r;
        }
        if let Some(t) = q.timing_steps {
            s.timing_steps = t;
        }
        if let Some(ls) = &q.learners {
            s.learners = ls.clone();
        }
        s.quick = QuickMode::default();
        Ok(s)
    }

    /// Base seed of the simulator for `replicate`: the scenario's base seed itself for
    /// replicate 0 (so `fig4` replicate 0 drives exactly the runs of `fastslow simulate
    /// --scenario fig4 --seed 4`), [`derive_seed`]`(base, ["replicate"], [replicate])` otherwise.
    pub fn replicate_seed(&self, replicate: u32) -> u64 {
        if replicate == 0 {
            self.seeds.base
        } else {
            derive_seed(self.seeds.base, &["replicate"], &[replicate as u64])
        }
    }

    /// Seed of the simulated plant (process and localisation noise) for `run` (1-based) of
    /// `replicate`: `fastslow_sim::run_seed(replicate_seed(replicate), run)`, the seed
    /// `fastslow_sim::simulate_runs` gives that run.
    ///
    /// Independent of the learner on purpose: every learner drives run `k` through the same noise
    /// realisation (common random numbers), so differences between learners are not noise. It is
    /// also independent of the scenario name: two scenarios with the same base seed, course and
    /// configurations drive the same runs (`fig5` and `fig6` share base 5 for that reason).
    pub fn plant_seed(&self, replicate: u32, run: u32) -> u64 {
        fastslow_sim::run_seed(self.replicate_seed(replicate), run)
    }

    /// Seed of a work unit's own randomness (e.g. the Monte Carlo propagator).
    pub fn unit_seed(&self, unit: &UnitSpec) -> u64 {
        derive_seed(
            self.seeds.base,
            &["unit", &unit.learner, &unit.propagator, &unit.backend],
            &[unit.replicate as u64],
        )
    }

    /// The scenario's work units in a fixed order (the order sharding relies on).
    ///
    /// A unit is one learner's whole run sequence for one replicate (runs within a sequence are
    /// sequential: later runs learn from earlier ones), with one propagator and one backend.
    /// `predictive` scenarios do not use the MPC, so their units take the first propagator and
    /// backend only; the others take the product learners × propagators × backends × replicates.
    pub fn units(&self) -> Vec<UnitSpec> {
        let (props, backs): (&[String], &[String]) = match self.kind {
            Kind::Predictive => (&self.propagators[..1], &self.backends[..1]),
            _ => (&self.propagators, &self.backends),
        };
        let mut units = Vec::new();
        for replicate in 0..self.replicates {
            for learner in &self.learners {
                for propagator in props {
                    for backend in backs {
                        let id = format!(
                            "{}-{learner}-{propagator}-{backend}-r{replicate}",
                            self.name
                        );
                        let mut u = UnitSpec {
                            id,
                            scenario: self.name.clone(),
                            learner: learner.clone(),
                            propagator: propagator.clone(),
                            backend: backend.clone(),
                            replicate,
                            seed: 0,
                        };
                        u.seed = self.unit_seed(&u);
                        units.push(u);
                    }
                }
            }
        }
        units
    }
}

/// One work unit of a scenario: a learner's run sequence with one propagator, backend and
/// replicate. Independent of every other unit, so units run in parallel and shard freely.
#[derive(Debug, Clone, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct UnitSpec {
    /// Unique id, `<scenario>-<learner>-<propagator>-<backend>-r<replicate>` (a file name).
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
    /// The unit's own seed ([`Scenario::unit_seed`]).
    pub seed: u64,
}

impl crate::harness::WorkUnit for UnitSpec {
    fn id(&self) -> &str {
        &self.id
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

/// FNV-1a 64-bit hash of `bytes` followed by one 0xff separator byte.
fn fnv1a64(bytes: &[u8]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for &b in bytes.iter().chain(std::iter::once(&0xff)) {
        h ^= b as u64;
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}

/// Parses `"a-b"` or `"a"` (1-based, `a <= b`).
fn parse_run_range(text: &str) -> std::result::Result<(u32, u32), String> {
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
    let bad = |message: String| {
        Err(ExperimentError::ScenarioInvalid {
            file: file.to_path_buf(),
            field: field.to_string(),
            message,
        })
    };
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

#[cfg(test)]
mod tests;
