//! The paper's claims as data: declared in a scenario, evaluated by one generic function.
//!
//! ```toml
//! [[claims]]
//! id = "fastslow-lowest-after-ice"
//! paper = "after the disturbance `fastslow` has the lowest error"
//! metric = "rms_lateral_m"
//! filter = { from_vertex = 100 }       # steps at or after vertex 100 (closed loop)
//! a = { learner = "fastslow", runs = "2-8" }
//! b = { learner = ["static", "longterm", "fast"], runs = "2-8" }
//! direction = "less"                   # claimed: a < b
//! ```
//!
//! **Evaluation.** For each replicate, each arm's statistic is the mean (or median,
//! `over_runs = "median"`) over the arm's runs of the per-run `metric` (see [`METRICS`]); the
//! claim is the paired difference $d_r = a_r - b_r$ over replicates $r$ (pairs share the plant
//! and noise seeds: common random numbers), with its 95 % percentile-bootstrap CI (seeded), the
//! two-sided Wilcoxon signed-rank and sign-test p-values, and n. The verdict follows from the CI
//! alone ([`crate::stats::verdict`]): **reproduced** when it excludes 0 in the claimed direction,
//! **not separated** when it contains 0, **contradicted** when it excludes 0 the other way.
//! With `bound = x` instead of `b` the claim is on the arm's own mean (e.g. "M-RMSZ < 1"), and
//! `direction = "equivalent"` with a relative `margin` claims $|d| < \text{margin}\cdot|\bar b|$
//! (reproduced when the CI lies inside the band, contradicted when entirely outside), and
//! `direction = "not_worse"` with a `margin` is the one-sided (non-inferiority) form for metrics
//! where lower is better, $d < \text{margin}\cdot|\bar b|$: reproduced when the CI's upper end is
//! below the margin, contradicted when its lower end is at or above it (a being *better* than b
//! by any amount is "not worse", which an equivalence band would wrongly leave unseparated).
//!
//! **Arms** select units by `learner`, `propagator`, `backend` and swept keys (`setting`), and
//! runs by `runs` (a range), `config` and `block` (`first` / `later` run of a configuration
//! block). A list of learners (propagators, backends) makes one comparison per value. Unit keys
//! that vary and that neither arm fixes, and the keys of `group_by`, split the claim into groups,
//! each judged on its own (e.g. `group_by = ["config"]` for "in all configurations").
//! Fewer than [`MIN_REPLICATES`] pairs give no verdict ("too few replicates").

use std::collections::BTreeMap;
use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::closed_loop::{ClosedLoopRun, ClosedLoopUnit};
use crate::error::Result;
use crate::predictive::PredictiveRun;
use crate::scenario::document::bad_field;
use crate::scenario::{Scenario, UnitSpec, parse_run_range, value_text};
use crate::stats::{self, Direction, Verdict};
use crate::sweep::Sweep;

/// Per-run metrics a claim may name, with the kind of scenario that has them.
pub const METRICS: [(&str, &str); 15] = [
    (
        "rms_lateral_m",
        "closed loop: RMS lateral error of the run's (filtered) steps, m",
    ),
    (
        "max_lateral_m",
        "closed loop: largest |lateral error| of the (filtered) steps, m",
    ),
    (
        "mean_speed_mps",
        "closed loop: mean speed of the (filtered) steps, m/s",
    ),
    ("top_speed_mps", "closed loop: top speed, m/s"),
    (
        "violation_rate",
        "closed loop: fraction of (filtered) steps with |e_c| > controller.e_c_max",
    ),
    (
        "slack_rate",
        "closed loop: fraction of steps whose plan used contouring slack",
    ),
    (
        "fallback_rate",
        "closed loop: fraction of steps on the fallback plan",
    ),
    (
        "step_ms_median",
        "closed loop / timing: median control-step time, ms",
    ),
    (
        "step_ms_p99",
        "closed loop / timing: 99th percentile of the control-step time, ms",
    ),
    (
        "mrmse_median",
        "predictive: the run's M-RMSE (median over steps)",
    ),
    (
        "mrmse_q75",
        "predictive: 75th percentile over steps of RMSE_k",
    ),
    (
        "mrmsz_median",
        "predictive: the run's M-RMSZ (median over steps)",
    ),
    (
        "mrmsz_q75",
        "predictive: 75th percentile over steps of RMSZ_k",
    ),
    (
        "mean_accepted",
        "predictive: mean number of past runs accepted by run selection",
    ),
    (
        "finished",
        "closed loop: 1 if the path was completed, else 0",
    ),
];

/// Fewest paired replicates for a verdict.
pub const MIN_REPLICATES: usize = 3;
/// Confidence level of every claim's interval.
pub const LEVEL: f64 = 0.95;
/// Bootstrap resamples of every claim's interval.
pub const RESAMPLES: usize = 10_000;

/// One name or several.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum OneOrMany {
    /// One value.
    One(String),
    /// Several values.
    Many(Vec<String>),
}

impl OneOrMany {
    /// The values.
    pub fn values(&self) -> Vec<String> {
        match self {
            OneOrMany::One(s) => vec![s.clone()],
            OneOrMany::Many(v) => v.clone(),
        }
    }
}

/// Which run of a configuration block.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Block {
    /// The first run of each block of consecutive runs in one configuration.
    First,
    /// Every later run of a block.
    Later,
}

/// Step filter of a closed-loop metric.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StepFilter {
    /// Only steps at or after this vertex.
    pub from_vertex: Option<u32>,
    /// Only steps before this vertex.
    pub to_vertex: Option<u32>,
}

impl StepFilter {
    fn keeps(&self, vertex: u32) -> bool {
        self.from_vertex.is_none_or(|a| vertex >= a) && self.to_vertex.is_none_or(|b| vertex < b)
    }

    fn text(&self) -> String {
        match (self.from_vertex, self.to_vertex) {
            (None, None) => String::new(),
            (Some(a), None) => format!(", vertices ≥ {a}"),
            (None, Some(b)) => format!(", vertices < {b}"),
            (Some(a), Some(b)) => format!(", vertices {a}–{}", b.saturating_sub(1)),
        }
    }
}

/// One arm of a claim.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Arm {
    /// Learner(s).
    pub learner: Option<OneOrMany>,
    /// Propagator(s).
    pub propagator: Option<OneOrMany>,
    /// QP backend(s).
    pub backend: Option<OneOrMany>,
    /// Runs, `"a-b"` or `"a"`.
    pub runs: Option<String>,
    /// Configuration(s) of the runs.
    pub config: Option<OneOrMany>,
    /// First or later runs of each configuration block.
    pub block: Option<Block>,
    /// Swept keys and the value each must have.
    #[serde(default)]
    pub setting: BTreeMap<String, toml::Value>,
}

/// How a claim compares.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ClaimDirection {
    /// a < b (or a < bound).
    Less,
    /// a > b (or a > bound).
    Greater,
    /// |a − b| < margin · |b|.
    Equivalent,
    /// a − b < margin · |b| (a is not worse than b by more than the margin; lower is better).
    NotWorse,
}

/// How a replicate's runs are combined into the arm's statistic.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum OverRuns {
    /// Mean over the runs.
    #[default]
    Mean,
    /// Median over the runs.
    Median,
}

/// One `[[claims]]` entry (see the [module docs](self)).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ClaimSpec {
    /// Short id (unique in the scenario).
    pub id: String,
    /// The paper's words.
    pub paper: String,
    /// Per-run metric ([`METRICS`]).
    pub metric: String,
    /// Step filter (closed loop).
    #[serde(default)]
    pub filter: StepFilter,
    /// The claimed-better (or bounded) arm.
    pub a: Arm,
    /// The arm it is compared with.
    #[serde(default)]
    pub b: Option<Arm>,
    /// A bound on a's mean instead of an arm.
    #[serde(default)]
    pub bound: Option<f64>,
    /// What is claimed.
    pub direction: ClaimDirection,
    /// Relative margin of an equivalence claim.
    #[serde(default)]
    pub margin: Option<f64>,
    /// Keys that split the claim into groups (`config`, `learner`, `propagator`, `backend`, swept
    /// keys).
    #[serde(default)]
    pub group_by: Vec<String>,
    /// How runs combine into a replicate's statistic.
    #[serde(default)]
    pub over_runs: OverRuns,
}

impl ClaimSpec {
    /// Checks the claim (entry `index` of `[[claims]]`) against the scenario's learners and
    /// sweep.
    ///
    /// # Errors
    /// A bad-field error naming `claims[i].<field>`.
    pub fn check(
        &self,
        file: &Path,
        index: usize,
        learners: &[String],
        sweep: &Sweep,
    ) -> Result<()> {
        let field = |f: &str| format!("claims[{index}].{f}");
        if !METRICS.iter().any(|(m, _)| *m == self.metric) {
            return Err(bad_field(
                file,
                field("metric"),
                format!(
                    "`{}` is unknown (known: {})",
                    self.metric,
                    METRICS.map(|(m, _)| m).join(", ")
                ),
            ));
        }
        match (&self.b, self.bound, self.direction) {
            (Some(_), None, _)
            | (None, Some(_), ClaimDirection::Less | ClaimDirection::Greater) => {}
            _ => {
                return Err(bad_field(
                    file,
                    field("b"),
                    "give either an arm `b` or a `bound` (an equivalence needs `b`)",
                ));
            }
        }
        if matches!(
            self.direction,
            ClaimDirection::Equivalent | ClaimDirection::NotWorse
        ) && !self.margin.is_some_and(|m| m.is_finite() && m > 0.0)
        {
            return Err(bad_field(
                file,
                field("margin"),
                "an equivalence or not_worse claim needs a relative margin > 0",
            ));
        }
        if let Some(b) = self.bound
            && !b.is_finite()
        {
            return Err(bad_field(file, field("bound"), "must be finite"));
        }
        let keys = sweep.keys();
        for (name, arm) in [("a", Some(&self.a)), ("b", self.b.as_ref())] {
            let Some(arm) = arm else { continue };
            if let Some(l) = &arm.learner
                && let Some(bad) = l.values().into_iter().find(|l| !learners.contains(l))
            {
                return Err(bad_field(
                    file,
                    field(&format!("{name}.learner")),
                    format!("`{bad}` is not one of the scenario's learners"),
                ));
            }
            if let Some(r) = &arm.runs {
                parse_run_range(r)
                    .map_err(|m| bad_field(file, field(&format!("{name}.runs")), m))?;
            }
            if let Some(k) = arm.setting.keys().find(|k| !keys.contains(&k.as_str())) {
                return Err(bad_field(
                    file,
                    field(&format!("{name}.setting")),
                    format!("`{k}` is not a swept key"),
                ));
            }
        }
        for g in &self.group_by {
            if !["config", "learner", "propagator", "backend"].contains(&g.as_str())
                && !keys.contains(&g.as_str())
            {
                return Err(bad_field(
                    file,
                    field("group_by"),
                    format!("`{g}` is not config, learner, propagator, backend or a swept key"),
                ));
            }
        }
        Ok(())
    }
}

/// The per-run results of one unit, of either kind.
#[derive(Debug, Clone, Copy)]
pub enum UnitRuns<'a> {
    /// A closed-loop or timing unit.
    ClosedLoop(&'a ClosedLoopUnit),
    /// A predictive unit.
    Predictive(&'a [PredictiveRun]),
}

impl UnitRuns<'_> {
    /// Number of runs.
    pub(crate) fn len(&self) -> usize {
        match self {
            UnitRuns::ClosedLoop(u) => u.runs.len(),
            UnitRuns::Predictive(r) => r.len(),
        }
    }

    fn run_and_config(&self, i: usize) -> (u32, &str) {
        match self {
            UnitRuns::ClosedLoop(u) => (u.runs[i].run, u.runs[i].config.as_str()),
            UnitRuns::Predictive(r) => (r[i].run, r[i].config.as_str()),
        }
    }

    /// Metric `metric` of run `i` ([`METRICS`]), `None` where undefined.
    pub(crate) fn metric(
        &self,
        i: usize,
        metric: &str,
        filter: &StepFilter,
        e_c_max: f64,
    ) -> Option<f64> {
        match self {
            UnitRuns::ClosedLoop(u) => closed_loop_metric(&u.runs[i], metric, filter, e_c_max),
            UnitRuns::Predictive(r) => {
                let p = &r[i];
                match metric {
                    "mrmse_median" => Some(p.mrmse[1]),
                    "mrmse_q75" => Some(p.mrmse[2]),
                    "mrmsz_median" => Some(p.mrmsz[1]),
                    "mrmsz_q75" => Some(p.mrmsz[2]),
                    "mean_accepted" => Some(p.mean_accepted),
                    _ => None,
                }
                .filter(|x| x.is_finite())
            }
        }
    }
}

/// A per-run closed-loop metric ([`METRICS`]); `None` when undefined (no step passes the
/// filter, or the metric belongs to the other kind).
pub fn closed_loop_metric(
    run: &ClosedLoopRun,
    metric: &str,
    filter: &StepFilter,
    e_c_max: f64,
) -> Option<f64> {
    let kept: Vec<usize> = (0..run.vertex.len())
        .filter(|&k| filter.keeps(run.vertex[k]))
        .collect();
    let frac = |count: usize, of: usize| (of > 0).then(|| count as f64 / of as f64);
    let sorted_ms = || {
        let mut t: Vec<f64> = run.step_time.iter().map(|s| s * 1e3).collect();
        t.sort_by(f64::total_cmp);
        t
    };
    let v = match metric {
        "rms_lateral_m" => {
            let n = kept.len();
            (n > 0).then(|| {
                (kept
                    .iter()
                    .map(|&k| run.lateral_error[k].powi(2))
                    .sum::<f64>()
                    / n as f64)
                    .sqrt()
            })
        }
        "max_lateral_m" => kept
            .iter()
            .map(|&k| run.lateral_error[k].abs())
            .reduce(f64::max),
        "mean_speed_mps" => (!kept.is_empty())
            .then(|| kept.iter().map(|&k| run.speed[k]).sum::<f64>() / kept.len() as f64),
        "top_speed_mps" => run.speed.iter().copied().reduce(f64::max),
        "violation_rate" => frac(
            kept.iter()
                .filter(|&&k| run.lateral_error[k].abs() > e_c_max)
                .count(),
            kept.len(),
        ),
        "slack_rate" => frac(run.slack_steps, run.vertex.len()),
        "fallback_rate" => frac(run.fallbacks, run.vertex.len()),
        "step_ms_median" => {
            let t = sorted_ms();
            (!t.is_empty()).then(|| crate::aggregate::percentile(&t, 0.5))
        }
        "step_ms_p99" => {
            let t = sorted_ms();
            (!t.is_empty()).then(|| crate::aggregate::percentile(&t, 0.99))
        }
        "finished" => Some(f64::from(u8::from(run.finished))),
        _ => None,
    };
    v.filter(|x| x.is_finite())
}

/// How one claim (or one group of it) fared.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ClaimResult {
    /// The claim's id.
    pub id: String,
    /// The paper's words.
    pub paper: String,
    /// What is compared, e.g. `rms_lateral_m (vertices ≥ 100): fastslow − fast`.
    pub comparison: String,
    /// The group (`config = loaded`, a setting), empty for none.
    pub group: String,
    /// Paired replicates.
    pub n: usize,
    /// Mean of arm a over replicates.
    pub mean_a: f64,
    /// Mean of arm b (or the bound).
    pub mean_b: f64,
    /// Mean difference a − b (a − bound).
    pub difference: f64,
    /// 95 % bootstrap CI of the difference.
    pub ci_low: f64,
    /// See `ci_low`.
    pub ci_high: f64,
    /// Two-sided Wilcoxon signed-rank p-value of the differences.
    pub p_wilcoxon: f64,
    /// Two-sided sign-test p-value.
    pub p_sign: f64,
    /// `reproduced`, `not separated`, `contradicted`, or `too few replicates`.
    pub verdict: String,
}

fn median(mut xs: Vec<f64>) -> f64 {
    xs.sort_by(f64::total_cmp);
    crate::aggregate::percentile(&xs, 0.5)
}

fn selected(value: &str, sel: &Option<OneOrMany>) -> bool {
    sel.as_ref()
        .is_none_or(|s| s.values().iter().any(|v| v == value))
}

/// The value of unit key `key` of `unit` (`learner`, `propagator`, `backend` or a swept key).
fn unit_key(scenario: &Scenario, unit: &UnitSpec, key: &str) -> String {
    match key {
        "learner" => unit.learner.clone(),
        "propagator" => unit.propagator.clone(),
        "backend" => unit.backend.clone(),
        k => scenario
            .setting(unit)
            .assignment
            .iter()
            .find(|(n, _)| n == k)
            .map(|(_, v)| value_text(v))
            .unwrap_or_default(),
    }
}

fn arm_keys(arm: &Arm) -> Vec<String> {
    let mut k = Vec::new();
    if arm.learner.is_some() {
        k.push("learner".to_string());
    }
    if arm.propagator.is_some() {
        k.push("propagator".to_string());
    }
    if arm.backend.is_some() {
        k.push("backend".to_string());
    }
    k.extend(arm.setting.keys().cloned());
    k
}

/// Splits an arm with lists of learners/propagators/backends into one arm per combination.
fn expand(arm: &Arm) -> Vec<Arm> {
    let mut out = vec![arm.clone()];
    type Field = fn(&mut Arm) -> &mut Option<OneOrMany>;
    let fields: [Field; 3] = [
        |a| &mut a.learner,
        |a| &mut a.propagator,
        |a| &mut a.backend,
    ];
    for f in fields {
        out = out
            .into_iter()
            .flat_map(|mut a| {
                let values = f(&mut a).as_ref().map(OneOrMany::values);
                match values {
                    Some(vs) if vs.len() > 1 => vs
                        .into_iter()
                        .map(|v| {
                            let mut b = a.clone();
                            *f(&mut b) = Some(OneOrMany::One(v));
                            b
                        })
                        .collect(),
                    _ => vec![a],
                }
            })
            .collect();
    }
    out
}

fn arm_text(arm: &Arm) -> String {
    let mut parts = Vec::new();
    for (v, _) in [
        (&arm.learner, "learner"),
        (&arm.propagator, "propagator"),
        (&arm.backend, "backend"),
    ] {
        if let Some(v) = v {
            parts.push(v.values().join("/"));
        }
    }
    for (k, v) in &arm.setting {
        parts.push(format!("{k}={}", value_text(v)));
    }
    if let Some(r) = &arm.runs {
        parts.push(format!("runs {r}"));
    }
    if let Some(c) = &arm.config {
        parts.push(c.values().join("/"));
    }
    if let Some(b) = arm.block {
        parts.push(match b {
            Block::First => "first run of each configuration".into(),
            Block::Later => "later runs".into(),
        });
    }
    if parts.is_empty() {
        "all".into()
    } else {
        parts.join(" ")
    }
}

/// Per (group, context, replicate): the arm's statistic over its selected runs.
fn arm_statistics(
    scenario: &Scenario,
    claim: &ClaimSpec,
    arm: &Arm,
    context_keys: &[String],
    results: &[(UnitSpec, UnitRuns<'_>)],
) -> BTreeMap<(String, String), BTreeMap<u32, f64>> {
    let mut values: BTreeMap<(String, String, u32), Vec<f64>> = BTreeMap::new();
    for (unit, runs) in results {
        if !selected(&unit.learner, &arm.learner)
            || !selected(&unit.propagator, &arm.propagator)
            || !selected(&unit.backend, &arm.backend)
            || arm
                .setting
                .iter()
                .any(|(k, v)| unit_key(scenario, unit, k) != value_text(v))
        {
            continue;
        }
        let range = arm.runs.as_deref().and_then(|r| parse_run_range(r).ok());
        let e_c_max = scenario.setting(unit).controller.e_c_max;
        let context: String = context_keys
            .iter()
            .map(|k| format!("{k} = {}", unit_key(scenario, unit, k)))
            .collect::<Vec<_>>()
            .join(", ");
        let mut previous_config: Option<&str> = None;
        for i in 0..runs.len() {
            let (run, config) = runs.run_and_config(i);
            let first_of_block = previous_config != Some(config);
            previous_config = Some(config);
            if range.is_some_and(|(a, b)| run < a || run > b)
                || !selected(config, &arm.config)
                || arm
                    .block
                    .is_some_and(|b| (b == Block::First) != first_of_block)
            {
                continue;
            }
            let group: String = claim
                .group_by
                .iter()
                .map(|g| {
                    let v = if g == "config" {
                        config.to_string()
                    } else {
                        unit_key(scenario, unit, g)
                    };
                    format!("{g} = {v}")
                })
                .collect::<Vec<_>>()
                .join(", ");
            if let Some(x) = runs.metric(i, &claim.metric, &claim.filter, e_c_max) {
                values
                    .entry((group, context.clone(), unit.replicate))
                    .or_default()
                    .push(x);
            }
        }
    }
    let mut out: BTreeMap<(String, String), BTreeMap<u32, f64>> = BTreeMap::new();
    for ((g, c, r), xs) in values {
        let stat = match claim.over_runs {
            OverRuns::Mean => xs.iter().sum::<f64>() / xs.len() as f64,
            OverRuns::Median => median(xs),
        };
        out.entry((g, c)).or_default().insert(r, stat);
    }
    out
}

/// Evaluates every claim of `scenario` on the unit results (see the [module docs](self)).
///
/// `results` pairs each unit with its runs; units of every setting and replicate may be given.
/// The bootstrap is seeded from the scenario's base seed and the claim's id, so the same results
/// give the same intervals.
pub fn evaluate(scenario: &Scenario, results: &[(UnitSpec, UnitRuns<'_>)]) -> Vec<ClaimResult> {
    let mut out = Vec::new();
    // Unit keys that vary across the units.
    let mut varying: Vec<String> = Vec::new();
    for key in ["learner", "propagator", "backend"]
        .into_iter()
        .map(String::from)
        .chain(scenario.sweep.keys().into_iter().map(String::from))
    {
        let mut seen: Vec<String> = results
            .iter()
            .map(|(u, _)| unit_key(scenario, u, &key))
            .collect();
        seen.sort();
        seen.dedup();
        if seen.len() > 1 {
            varying.push(key);
        }
    }
    for claim in &scenario.claims {
        let filter_text = claim.filter.text();
        // Arms listing the same number of learners pair them in order (`longterm` with
        // `longterm`); otherwise every a-arm meets every b-arm.
        let zipped = matches!(
            (&claim.a.learner, claim.b.as_ref().and_then(|b| b.learner.as_ref())),
            (Some(OneOrMany::Many(x)), Some(OneOrMany::Many(y))) if x.len() == y.len()
        );
        let pairs: Vec<(Arm, Option<Arm>)> = match &claim.b {
            None => expand(&claim.a).into_iter().map(|a| (a, None)).collect(),
            Some(b) if zipped => {
                let (la, lb) = (
                    claim
                        .a
                        .learner
                        .as_ref()
                        .map(OneOrMany::values)
                        .unwrap_or_default(),
                    b.learner
                        .as_ref()
                        .map(OneOrMany::values)
                        .unwrap_or_default(),
                );
                la.into_iter()
                    .zip(lb)
                    .flat_map(|(x, y)| {
                        let a = Arm {
                            learner: Some(OneOrMany::One(x)),
                            ..claim.a.clone()
                        };
                        let b = Arm {
                            learner: Some(OneOrMany::One(y)),
                            ..b.clone()
                        };
                        let bs = expand(&b);
                        expand(&a).into_iter().flat_map(move |a| {
                            bs.clone().into_iter().map(move |b| (a.clone(), Some(b)))
                        })
                    })
                    .collect()
            }
            Some(b) => {
                let bs = expand(b);
                expand(&claim.a)
                    .into_iter()
                    .flat_map(|a| bs.iter().cloned().map(move |b| (a.clone(), Some(b))))
                    .collect()
            }
        };
        for (a, b) in &pairs {
            let a = a.clone();
            {
                if let Some(b) = b
                    && b.learner.is_some()
                    && a.learner == b.learner
                    && a.runs == b.runs
                    && a.block == b.block
                    && a.config == b.config
                    && a.setting == b.setting
                    && a.propagator == b.propagator
                    && a.backend == b.backend
                {
                    continue; // "fastslow < each learner" skips fastslow itself
                }
                let mut fixed = arm_keys(&a);
                if let Some(b) = b {
                    fixed.extend(arm_keys(b));
                }
                fixed.extend(claim.group_by.iter().cloned());
                let context: Vec<String> = varying
                    .iter()
                    .filter(|k| !fixed.contains(k))
                    .cloned()
                    .collect();
                let sa = arm_statistics(scenario, claim, &a, &context, results);
                let sb = b
                    .as_ref()
                    .map(|b| arm_statistics(scenario, claim, b, &context, results));
                let comparison = match (b, claim.bound) {
                    (Some(b), _) => format!(
                        "{}{filter_text}: {} − {}",
                        claim.metric,
                        arm_text(&a),
                        arm_text(b)
                    ),
                    (None, Some(bound)) => format!(
                        "{}{filter_text}: {} vs {}",
                        claim.metric,
                        arm_text(&a),
                        fastslow_io::format_number(bound)
                    ),
                    (None, None) => continue, // rejected by the check
                };
                for ((group, ctx), va) in &sa {
                    let (xs, ys): (Vec<f64>, Vec<f64>) = match &sb {
                        Some(sb) => {
                            let Some(vb) = sb.get(&(group.clone(), ctx.clone())) else {
                                continue;
                            };
                            va.iter()
                                .filter_map(|(r, x)| vb.get(r).map(|y| (*x, *y)))
                                .unzip()
                        }
                        None => va
                            .values()
                            .map(|x| (*x, claim.bound.unwrap_or(0.0)))
                            .unzip(),
                    };
                    let label = [group.as_str(), ctx.as_str()]
                        .into_iter()
                        .filter(|s| !s.is_empty())
                        .collect::<Vec<_>>()
                        .join(", ");
                    out.push(judge(scenario, claim, &comparison, &label, &xs, &ys));
                }
            }
        }
    }
    out
}

fn judge(
    scenario: &Scenario,
    claim: &ClaimSpec,
    comparison: &str,
    group: &str,
    xs: &[f64],
    ys: &[f64],
) -> ClaimResult {
    let n = xs.len();
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len().max(1) as f64;
    let seed = crate::scenario::derive_seed(
        scenario.seeds.base,
        &["claim", &claim.id, comparison, group],
        &[],
    );
    let mut r = ClaimResult {
        id: claim.id.clone(),
        paper: claim.paper.clone(),
        comparison: comparison.to_string(),
        group: group.to_string(),
        n,
        mean_a: mean(xs),
        mean_b: mean(ys),
        difference: mean(xs) - mean(ys),
        ci_low: f64::NAN,
        ci_high: f64::NAN,
        p_wilcoxon: f64::NAN,
        p_sign: f64::NAN,
        verdict: "too few replicates".into(),
    };
    let Ok(p) = stats::paired_comparison(xs, ys, LEVEL, RESAMPLES, seed) else {
        return r;
    };
    r.ci_low = p.ci.low;
    r.ci_high = p.ci.high;
    r.p_wilcoxon = p.wilcoxon.p_value;
    r.p_sign = p.sign_test_p;
    if n < MIN_REPLICATES {
        r.verdict = format!("too few replicates (n = {n} < {MIN_REPLICATES})");
        return r;
    }
    let v = match claim.direction {
        ClaimDirection::Less => stats::verdict(p.ci, Direction::Less),
        ClaimDirection::Greater => stats::verdict(p.ci, Direction::Greater),
        ClaimDirection::Equivalent => {
            let m = claim.margin.unwrap_or(0.0) * r.mean_b.abs();
            if p.ci.low > -m && p.ci.high < m {
                Verdict::Reproduced
            } else if p.ci.low >= m || p.ci.high <= -m {
                Verdict::Contradicted
            } else {
                Verdict::NotSeparated
            }
        }
        ClaimDirection::NotWorse => {
            let m = claim.margin.unwrap_or(0.0) * r.mean_b.abs();
            if p.ci.high < m {
                Verdict::Reproduced
            } else if p.ci.low >= m {
                Verdict::Contradicted
            } else {
                Verdict::NotSeparated
            }
        }
    };
    r.verdict = v.to_string();
    r
}

/// The claims as a Markdown table: claim, comparison, group, difference with its CI, p, n,
/// verdict.
pub fn markdown(results: &[ClaimResult]) -> String {
    if results.is_empty() {
        return String::new();
    }
    let f = fastslow_io::format_number;
    let mut md = String::from(
        "| claim (paper) | comparison | group | a | b | difference a − b [95 % CI] | p (Wilcoxon / sign) | n | verdict |\n|---|---|---|---|---|---|---|---|---|\n",
    );
    for r in results {
        md.push_str(&format!(
            "| {} | {} | {} | {} | {} | {} [{}, {}] | {} / {} | {} | **{}** |\n",
            r.paper,
            r.comparison,
            if r.group.is_empty() { "—" } else { &r.group },
            f(r.mean_a),
            f(r.mean_b),
            f(r.difference),
            f(r.ci_low),
            f(r.ci_high),
            f(r.p_wilcoxon),
            f(r.p_sign),
            r.n,
            r.verdict
        ));
    }
    md
}

/// Counts of verdicts, e.g. `3 reproduced, 1 not separated`.
pub fn verdict_counts(results: &[ClaimResult]) -> String {
    let mut counts: BTreeMap<&str, usize> = BTreeMap::new();
    for r in results {
        let key = if r.verdict.starts_with("too few") {
            "too few replicates"
        } else {
            r.verdict.as_str()
        };
        *counts.entry(key).or_default() += 1;
    }
    counts
        .iter()
        .map(|(k, n)| format!("{n} {k}"))
        .collect::<Vec<_>>()
        .join(", ")
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A claim of `payload-drop` (it has `margin = 0.1`) with the direction under test.
    fn claim_with(direction: ClaimDirection) -> (Scenario, ClaimSpec) {
        let scenario = Scenario::builtin("payload-drop").expect("shipped scenario");
        let mut claim = scenario
            .claims
            .iter()
            .find(|c| c.margin.is_some())
            .expect("a claim with a margin")
            .clone();
        claim.direction = direction;
        claim.margin = Some(0.1);
        (scenario, claim)
    }

    /// Paired values: b ≈ 1 everywhere, a = b + shift (with a little spread).
    fn pairs(shift: f64) -> (Vec<f64>, Vec<f64>) {
        let ys: Vec<f64> = (0..8).map(|i| 1.0 + 0.001 * i as f64).collect();
        let xs = ys
            .iter()
            .enumerate()
            .map(|(i, y)| y + shift + 0.002 * ((i % 3) as f64 - 1.0))
            .collect();
        (xs, ys)
    }

    fn verdict_of(direction: ClaimDirection, shift: f64) -> String {
        let (scenario, claim) = claim_with(direction);
        let (xs, ys) = pairs(shift);
        judge(&scenario, &claim, "test", "", &xs, &ys).verdict
    }

    #[test]
    fn not_worse_is_one_sided_and_equivalence_is_two_sided() {
        // a much better than b (−0.5 against a margin of 0.1): not worse, but not equivalent.
        assert_eq!(verdict_of(ClaimDirection::NotWorse, -0.5), "reproduced");
        assert_eq!(verdict_of(ClaimDirection::Equivalent, -0.5), "contradicted");
        // Within the margin on either side: both hold.
        assert_eq!(verdict_of(ClaimDirection::NotWorse, 0.03), "reproduced");
        assert_eq!(verdict_of(ClaimDirection::Equivalent, 0.03), "reproduced");
        // Worse by more than the margin: both fail.
        assert_eq!(verdict_of(ClaimDirection::NotWorse, 0.3), "contradicted");
        assert_eq!(verdict_of(ClaimDirection::Equivalent, 0.3), "contradicted");
        // Straddling the margin: not separated.
        assert_eq!(verdict_of(ClaimDirection::NotWorse, 0.1), "not separated");
    }
}
