//! Finishing an experiment from its unit results: the per-run table, the aggregate table, the
//! claims, the figures, the summary and the manifest — the same code whether the units were just
//! computed ([`run_experiment`]) or are read back from a results folder ([`report`], also after
//! `fastslow merge`).
//!
//! # The aggregate table
//! `aggregate.parquet` / `aggregate.csv`: one row per (setting, learner, propagator, backend,
//! metric) with `n` (replicates), `mean`, `std` (sample, NaN for n = 1), `ci_low`, `ci_high`
//! (95 % percentile bootstrap of the mean over replicates, seeded from the scenario's base seed
//! and the group). A replicate's value is the mean over its runs of the per-run metric
//! ([`crate::claims::METRICS`], without step filter). Rows are grouped with polars
//! ([`fastslow_io::Table::group_rows`]).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use fastslow_io::{Column, Table};

use crate::claims::{self, ClaimResult, StepFilter, UnitRuns};
use crate::closed_loop::{ClosedLoopUnit, fig5_data, fig6_data, fig7_data};
use crate::error::{ExperimentError, Result};
use crate::harness::{Shard, Stored, run_units_cached, stored_unit};
use crate::manifest::Manifest;
use crate::plot::{self, FigureFiles};
use crate::predictive::{PredictiveRun, fig4_data, run_predictive_unit};
use crate::scenario::{Kind, Scenario, UnitSpec};
use crate::{drive, output, stats, tables};

/// Metrics of the aggregate table of a closed-loop or timing scenario.
pub const CLOSED_LOOP_METRICS: [&str; 10] = [
    "rms_lateral_m",
    "max_lateral_m",
    "mean_speed_mps",
    "top_speed_mps",
    "violation_rate",
    "slack_rate",
    "fallback_rate",
    "step_ms_median",
    "step_ms_p99",
    "finished",
];
/// Metrics of the aggregate table of a predictive scenario.
pub const PREDICTIVE_METRICS: [&str; 3] = ["mrmse_median", "mrmsz_median", "mean_accepted"];

/// Folder of an output folder that holds unit results by fingerprint (see
/// [`run_units_cached`]).
pub const CACHE_DIR: &str = ".units-by-fingerprint";

/// A run counts as "mostly on the fallback" (flagged in the summary) above this fraction.
pub const FALLBACK_FLAG_FRACTION: f64 = 0.5;

/// The unit results of one experiment.
#[derive(Debug, Clone)]
pub enum UnitResults {
    /// Predictive units.
    Predictive(Vec<(UnitSpec, Vec<PredictiveRun>)>),
    /// Closed-loop or timing units.
    ClosedLoop(Vec<(UnitSpec, ClosedLoopUnit)>),
}

impl UnitResults {
    fn runs(&self) -> Vec<(UnitSpec, UnitRuns<'_>)> {
        match self {
            UnitResults::Predictive(v) => v
                .iter()
                .map(|(u, r)| (u.clone(), UnitRuns::Predictive(r)))
                .collect(),
            UnitResults::ClosedLoop(v) => v
                .iter()
                .map(|(u, r)| (u.clone(), UnitRuns::ClosedLoop(r)))
                .collect(),
        }
    }

    fn units(&self) -> Vec<UnitSpec> {
        match self {
            UnitResults::Predictive(v) => v.iter().map(|(u, _)| u.clone()).collect(),
            UnitResults::ClosedLoop(v) => v.iter().map(|(u, _)| u.clone()).collect(),
        }
    }
}

/// What finishing an experiment produced.
#[derive(Debug, Clone)]
pub struct Finished {
    /// Experiment name.
    pub name: String,
    /// Its folder.
    pub dir: PathBuf,
    /// The claims' results (empty for a partial shard).
    pub claims: Vec<ClaimResult>,
    /// Whether every unit of the scenario is in the folder.
    pub complete: bool,
    /// Units in the folder's table.
    pub units: usize,
    /// Units computed now (the others were resumed).
    pub computed: usize,
    /// Runs that spent most steps on the fallback plan (`unit run N: x %`).
    pub flagged: Vec<String>,
    /// The scenario.
    pub scenario: Scenario,
    /// Wall time spent running (or resuming) the units, s (0 for [`report`]).
    pub units_s: f64,
    /// Wall time of the whole call, s: units plus tables, claims, figures and summary.
    pub total_s: f64,
}

/// Runs this shard's units of `scenario` into `out/<name>/` (resuming finished ones whose
/// fingerprint matches) and writes tables, figures, claims, summary and manifest.
///
/// # Errors
/// As [`run_units`] and [`finish`].
pub fn run_experiment(
    scenario: &Scenario,
    out: &Path,
    shard: Shard,
    jobs: usize,
) -> Result<Finished> {
    let start = std::time::Instant::now();
    let dir = out.join(&scenario.name);
    let units: Vec<UnitSpec> = shard.select(scenario.units());
    // Results by fingerprint, shared by the experiments of one output folder (see
    // `run_units_cached`): fig5 and fig6 drive the same runs and compute them once.
    let cache = out.join(CACHE_DIR);
    let cache = Some(cache.as_path());
    let (results, computed) = match scenario.kind {
        Kind::Predictive => {
            let o = run_units_cached(&units, jobs, &dir, cache, |u: &UnitSpec| {
                run_predictive_unit(scenario, u)
            })?;
            let computed = o.iter().filter(|o| !o.resumed).count();
            (
                UnitResults::Predictive(
                    units
                        .iter()
                        .cloned()
                        .zip(o.into_iter().map(|o| o.result))
                        .collect(),
                ),
                computed,
            )
        }
        Kind::ClosedLoop | Kind::Timing => {
            let o = run_units_cached(&units, jobs, &dir, cache, |u: &UnitSpec| {
                drive::run_closed_loop_unit(scenario, u)
            })?;
            let computed = o.iter().filter(|o| !o.resumed).count();
            (
                UnitResults::ClosedLoop(
                    units
                        .iter()
                        .cloned()
                        .zip(o.into_iter().map(|o| o.result))
                        .collect(),
                ),
                computed,
            )
        }
    };
    let units_s = start.elapsed().as_secs_f64();
    let mut f = finish(scenario, &dir, shard, &results, computed)?;
    f.units_s = units_s;
    f.total_s = start.elapsed().as_secs_f64();
    Ok(f)
}

/// Recomputes the tables, claims, figures and summary of a results folder from its unit files
/// and manifest, running nothing (`fastslow report DIR`).
///
/// # Errors
/// [`ExperimentError::Io`] / [`ExperimentError::Json`] for an unreadable manifest; a
/// [`ExperimentError::Unit`] naming a unit whose file is missing or stale (made under other
/// settings than the manifest's scenario); as [`finish`].
pub fn report(dir: &Path) -> Result<Finished> {
    let manifest = Manifest::read(dir)?;
    let scenario = manifest.scenario()?;
    let shard = Shard::parse(&manifest.shard)?;
    let units: Vec<UnitSpec> = shard.select(scenario.units());
    fn load<R: serde::de::DeserializeOwned>(dir: &Path, u: &UnitSpec) -> Result<R> {
        match stored_unit::<R>(dir, &u.id, &u.fingerprint) {
            Stored::Fresh(r) => Ok(r),
            Stored::Missing => Err(ExperimentError::Unit {
                unit: u.id.clone(),
                message: format!(
                    "no result file in {}: run the scenario (or merge its shards) first",
                    dir.display()
                ),
            }),
            Stored::Stale { found } => Err(ExperimentError::Unit {
                unit: u.id.clone(),
                message: format!(
                    "its result file in {} was made under other settings (fingerprint {found}, the manifest's scenario gives {}); rerun it",
                    dir.display(),
                    u.fingerprint
                ),
            }),
        }
    }
    let results = match scenario.kind {
        Kind::Predictive => UnitResults::Predictive(
            units
                .iter()
                .map(|u| Ok((u.clone(), load(dir, u)?)))
                .collect::<Result<_>>()?,
        ),
        _ => UnitResults::ClosedLoop(
            units
                .iter()
                .map(|u| Ok((u.clone(), load(dir, u)?)))
                .collect::<Result<_>>()?,
        ),
    };
    finish(&scenario, dir, shard, &results, 0)
}

/// Writes everything an experiment folder holds besides the unit files, from `results`.
///
/// # Errors
/// [`ExperimentError::Table`] / [`ExperimentError::Io`] when a file cannot be written,
/// [`ExperimentError::FigureData`] / [`ExperimentError::Plot`] when a figure cannot be drawn.
pub fn finish(
    scenario: &Scenario,
    dir: &Path,
    shard: Shard,
    results: &UnitResults,
    computed: usize,
) -> Result<Finished> {
    let start = std::time::Instant::now();
    let units = results.units();
    let complete = units.len() == scenario.units().len();
    let table = match results {
        UnitResults::Predictive(v) => tables::predictive_table(scenario, v)?,
        UnitResults::ClosedLoop(v) => tables::closed_loop_table(scenario, v)?,
    };
    // Safety scenarios (issue #10): `table.*` is the pooled safety table, `runs.*` the per-run
    // table (see `crate::safety`).
    let table = match results {
        UnitResults::ClosedLoop(v) if crate::safety::is_safety(scenario) => {
            crate::safety::write_safety_tables(dir, scenario, v, &table)?
        }
        _ => table,
    };
    let runs = results.runs();
    let aggregate = aggregate_table(scenario, &runs)?;
    std::fs::create_dir_all(dir)
        .map_err(|e| ExperimentError::io("cannot create directory", dir, e))?;
    aggregate.write_parquet(dir.join("aggregate.parquet"))?;
    aggregate.write_csv(dir.join("aggregate.csv"))?;
    let claims = if complete {
        claims::evaluate(scenario, &runs)
    } else {
        Vec::new()
    };
    let figures = if complete && !units.is_empty() {
        figures(scenario, dir, results, &aggregate)?
    } else {
        Vec::new()
    };
    let flagged = flagged_runs(results);
    let manifest = Manifest::new(scenario, shard, &units);
    let notes = notes(scenario, &claims, complete, &manifest, &flagged, &aggregate);
    output::write_experiment(dir, &table, &figures, &manifest, &notes)?;
    Ok(Finished {
        name: scenario.name.clone(),
        dir: dir.to_path_buf(),
        claims,
        complete,
        units: units.len(),
        computed,
        flagged,
        scenario: scenario.clone(),
        units_s: 0.0,
        total_s: start.elapsed().as_secs_f64(),
    })
}

/// The aggregate table (see the [module docs](self)).
///
/// # Errors
/// [`ExperimentError::Table`] if a column cannot be built (never for consistent input).
pub fn aggregate_table(scenario: &Scenario, runs: &[(UnitSpec, UnitRuns<'_>)]) -> Result<Table> {
    let metrics: &[&str] = match scenario.kind {
        Kind::Predictive => &PREDICTIVE_METRICS,
        _ => &CLOSED_LOOP_METRICS,
    };
    let keys = scenario.sweep.keys();
    // Long form: one row per (unit, metric) with the replicate's value.
    let mut long = LongRows::default();
    for (unit, r) in runs {
        let setting = scenario.setting(unit);
        for m in metrics {
            let values: Vec<f64> = (0..r.len())
                .filter_map(|i| r.metric(i, m, &StepFilter::default(), setting.controller.e_c_max))
                .collect();
            if values.is_empty() {
                continue;
            }
            long.setting.push(setting.label());
            long.learner.push(unit.learner.clone());
            long.propagator.push(unit.propagator.clone());
            long.backend.push(unit.backend.clone());
            long.metric.push(m.to_string());
            long.value
                .push(values.iter().sum::<f64>() / values.len() as f64);
            long.swept.push(
                keys.iter()
                    .map(|k| {
                        setting
                            .assignment
                            .iter()
                            .find(|(n, _)| n == k)
                            .map(|(_, v)| v.clone())
                            .unwrap_or(toml::Value::Boolean(false))
                    })
                    .collect(),
            );
        }
    }
    let group_keys = ["setting", "learner", "propagator", "backend", "metric"];
    let frame = Table::new()
        .with_column("setting", long.setting.clone())?
        .with_column("learner", long.learner.clone())?
        .with_column("propagator", long.propagator.clone())?
        .with_column("backend", long.backend.clone())?
        .with_column("metric", long.metric.clone())?;
    let groups = if long.value.is_empty() {
        Vec::new()
    } else {
        frame.group_rows(&group_keys)?
    };
    let mut out = AggregateRows::default();
    for g in &groups {
        let first = g[0];
        let xs: Vec<f64> = g.iter().map(|&i| long.value[i]).collect();
        let n = xs.len();
        let mean = stats::mean(&xs).unwrap_or(f64::NAN);
        let std = if n > 1 {
            stats::sample_std(&xs).unwrap_or(f64::NAN)
        } else {
            f64::NAN
        };
        let seed = crate::scenario::derive_seed(
            scenario.seeds.base,
            &[
                "aggregate",
                &long.setting[first],
                &long.learner[first],
                &long.propagator[first],
                &long.backend[first],
                &long.metric[first],
            ],
            &[],
        );
        let ci = stats::bootstrap_mean_ci(&xs, claims::LEVEL, claims::RESAMPLES, seed).ok();
        out.rows.push(first);
        out.n.push(n as i64);
        out.mean.push(mean);
        out.std.push(std);
        out.ci_low.push(ci.map_or(f64::NAN, |c| c.low));
        out.ci_high.push(ci.map_or(f64::NAN, |c| c.high));
    }
    let pick = |v: &[String]| out.rows.iter().map(|&i| v[i].clone()).collect::<Vec<_>>();
    let mut t = Table::new().with_column("setting", pick(&long.setting))?;
    for (j, k) in keys.iter().enumerate() {
        let vals: Vec<&toml::Value> = out.rows.iter().map(|&i| &long.swept[i][j]).collect();
        let col = tables::value_column(&vals);
        t.push_column(k, col)?;
    }
    Ok(t.with_column("learner", pick(&long.learner))?
        .with_column("propagator", pick(&long.propagator))?
        .with_column("backend", pick(&long.backend))?
        .with_column("metric", pick(&long.metric))?
        .with_column("n", out.n)?
        .with_column("mean", out.mean)?
        .with_column("std", out.std)?
        .with_column("ci_low", out.ci_low)?
        .with_column("ci_high", out.ci_high)?)
}

#[derive(Default)]
struct LongRows {
    setting: Vec<String>,
    learner: Vec<String>,
    propagator: Vec<String>,
    backend: Vec<String>,
    metric: Vec<String>,
    value: Vec<f64>,
    swept: Vec<Vec<toml::Value>>,
}

#[derive(Default)]
struct AggregateRows {
    rows: Vec<usize>,
    n: Vec<i64>,
    mean: Vec<f64>,
    std: Vec<f64>,
    ci_low: Vec<f64>,
    ci_high: Vec<f64>,
}

/// Runs that spent more than [`FALLBACK_FLAG_FRACTION`] of their steps on the fallback plan.
fn flagged_runs(results: &UnitResults) -> Vec<String> {
    let UnitResults::ClosedLoop(v) = results else {
        return Vec::new();
    };
    let mut out = Vec::new();
    for (u, r) in v {
        for run in &r.runs {
            let n = run.vertex.len().max(1);
            let f = run.fallbacks as f64 / n as f64;
            if f > FALLBACK_FLAG_FRACTION {
                out.push(format!(
                    "unit {} run {}: {:.0} % of {} steps on the fallback plan",
                    u.id,
                    run.run,
                    100.0 * f,
                    run.vertex.len()
                ));
            }
        }
    }
    out
}

/// The figures of a complete experiment: the paper's (of the first setting, runs of every
/// replicate pooled) and, for a sweep, one figure per numeric swept key and headline metric.
fn figures(
    scenario: &Scenario,
    dir: &Path,
    results: &UnitResults,
    aggregate: &Table,
) -> Result<Vec<FigureFiles>> {
    let mut out = Vec::new();
    let base: Vec<usize> = results
        .units()
        .iter()
        .enumerate()
        .filter(|(_, u)| u.setting == 0)
        .map(|(i, _)| i)
        .collect();
    for fig in scenario.figure_names() {
        match (fig.as_str(), results) {
            ("fig4", UnitResults::Predictive(v)) => {
                let per_learner = pooled_predictive(scenario, v, &base);
                out.push(plot::fig4_prediction(
                    dir,
                    "fig4",
                    &fig4_data(scenario, &per_learner)?,
                )?);
            }
            ("fig5", UnitResults::ClosedLoop(v)) => {
                let pooled = pooled_closed_loop(scenario, v, &base);
                out.push(plot::fig5_lateral_error(
                    dir,
                    "fig5",
                    &fig5_data(scenario, &pooled)?,
                )?);
            }
            ("fig6", UnitResults::ClosedLoop(v)) => {
                let pooled = pooled_closed_loop(scenario, v, &base);
                out.push(plot::fig6_rms_per_run(
                    dir,
                    "fig6",
                    &fig6_data(scenario, &pooled)?,
                )?);
            }
            ("fig7", UnitResults::ClosedLoop(v)) => {
                if let Some(&i) = base.first() {
                    out.push(plot::fig7_paths(
                        dir,
                        "fig7",
                        &fig7_data(scenario, &v[i].1)?,
                    )?);
                }
            }
            ("timing", UnitResults::ClosedLoop(v)) => {
                out.push(plot::timing_figure(dir, "timing", &timing_data(v))?);
            }
            (crate::safety::SAFETY_FIGURE, UnitResults::ClosedLoop(v)) => {
                out.extend(crate::safety::safety_figures(dir, scenario, v)?);
            }
            _ => {}
        }
    }
    if scenario.settings.len() > 1 {
        out.extend(sweep_figures(scenario, dir, aggregate)?);
    }
    Ok(out)
}

/// Per learner, the runs of every replicate of the units `idx` (the first setting) pooled into
/// one sequence per learner and propagator/backend combination of the first ones.
fn pooled_closed_loop(
    scenario: &Scenario,
    v: &[(UnitSpec, ClosedLoopUnit)],
    idx: &[usize],
) -> Vec<ClosedLoopUnit> {
    let mut by_learner: BTreeMap<usize, ClosedLoopUnit> = BTreeMap::new();
    for &i in idx {
        let (u, r) = &v[i];
        if u.propagator != scenario.propagators[0] || u.backend != scenario.backends[0] {
            continue;
        }
        let pos = scenario
            .learners
            .iter()
            .position(|l| *l == u.learner)
            .unwrap_or(usize::MAX);
        let e = by_learner.entry(pos).or_insert_with(|| ClosedLoopUnit {
            learner: r.learner.clone(),
            propagator: r.propagator.clone(),
            backend: r.backend.clone(),
            runs: Vec::new(),
        });
        e.runs.extend(r.runs.iter().cloned());
    }
    by_learner.into_values().collect()
}

fn pooled_predictive(
    scenario: &Scenario,
    v: &[(UnitSpec, Vec<PredictiveRun>)],
    idx: &[usize],
) -> Vec<Vec<PredictiveRun>> {
    // Fig. 4 shows one run sequence: the first replicate's (pooling would mix runs of different
    // noise realisations at one run number).
    let mut out: BTreeMap<usize, Vec<PredictiveRun>> = BTreeMap::new();
    for &i in idx {
        let (u, r) = &v[i];
        if u.replicate != 0 {
            continue;
        }
        let pos = scenario
            .learners
            .iter()
            .position(|l| *l == u.learner)
            .unwrap_or(usize::MAX);
        out.entry(pos).or_default().extend(r.iter().cloned());
    }
    out.into_values().collect()
}

fn timing_data(v: &[(UnitSpec, ClosedLoopUnit)]) -> plot::TimingData {
    let mut by: BTreeMap<(String, String), Vec<f64>> = BTreeMap::new();
    for (u, r) in v {
        let e = by
            .entry((u.backend.clone(), u.propagator.clone()))
            .or_default();
        for run in &r.runs {
            e.extend(run.step_time.iter().map(|t| t * 1e3));
        }
    }
    plot::TimingData {
        title: "Control-step time per QP backend and propagator (all learners, all timed steps)"
            .into(),
        series: by
            .into_iter()
            .map(|((b, p), step_ms)| plot::TimingSeries {
                label: format!("{b}, {p}"),
                step_ms,
            })
            .collect(),
        reference_ms: Some((70.0, "paper: 70 ms (i7 laptop)".into())),
    }
}

/// One figure per numeric swept key and headline metric: the metric's mean over replicates
/// against the key's value with its 95 % CI band, one line per learner (and per value of the
/// other swept keys); a log axis when the values span a decade or more.
fn sweep_figures(scenario: &Scenario, dir: &Path, aggregate: &Table) -> Result<Vec<FigureFiles>> {
    let headline: &[(&str, &str)] = match scenario.kind {
        Kind::Predictive => &[
            ("mrmse_median", "M-RMSE (mean over replicates)"),
            ("mrmsz_median", "M-RMSZ (mean over replicates)"),
        ],
        _ => &[
            ("rms_lateral_m", "RMS lateral error [m]"),
            ("step_ms_median", "median control-step time [ms]"),
        ],
    };
    let keys = scenario.sweep.keys();
    let metric = aggregate.str("metric").unwrap_or_default();
    let learner = aggregate.str("learner").unwrap_or_default();
    let propagator = aggregate.str("propagator").unwrap_or_default();
    let backend = aggregate.str("backend").unwrap_or_default();
    let mean = aggregate.f64("mean").unwrap_or_default();
    let lo = aggregate.f64("ci_low").unwrap_or_default();
    let hi = aggregate.f64("ci_high").unwrap_or_default();
    let cell = |k: &str, i: usize| -> Option<String> {
        match aggregate.column(k)? {
            Column::F64(v) => Some(fastslow_io::format_number(v[i])),
            Column::I64(v) => Some(v[i].to_string()),
            Column::Str(v) => Some(v[i].clone()),
        }
    };
    let x_of = |k: &str, i: usize| -> Option<f64> {
        match aggregate.column(k)? {
            Column::F64(v) => Some(v[i]),
            Column::I64(v) => Some(v[i] as f64),
            Column::Str(_) => None,
        }
    };
    let mut out = Vec::new();
    for key in &keys {
        if x_of(key, 0).is_none() && aggregate.n_rows() > 0 {
            continue; // not numeric
        }
        for (m, ylabel) in headline {
            let mut series: BTreeMap<String, Vec<plot::SweepPoint>> = BTreeMap::new();
            for i in 0..aggregate.n_rows() {
                if metric[i] != *m {
                    continue;
                }
                let Some(x) = x_of(key, i) else { continue };
                let mut label = learner[i].clone();
                if scenario.propagators.len() > 1 && scenario.kind != Kind::Predictive {
                    label.push_str(&format!(", {}", propagator[i]));
                }
                if scenario.backends.len() > 1 && scenario.kind != Kind::Predictive {
                    label.push_str(&format!(", {}", backend[i]));
                }
                for other in keys.iter().filter(|k| *k != key) {
                    label.push_str(&format!(
                        ", {other} = {}",
                        cell(other, i).unwrap_or_default()
                    ));
                }
                series.entry(label).or_default().push(plot::SweepPoint {
                    x,
                    mean: mean[i],
                    ci_low: lo[i],
                    ci_high: hi[i],
                });
            }
            if series.is_empty() {
                continue;
            }
            let xs: Vec<f64> = series.values().flatten().map(|p| p.x).collect();
            let (xmin, xmax) = xs
                .iter()
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| {
                    (a.min(x), b.max(x))
                });
            let data = plot::SweepData {
                title: format!(
                    "{}: {ylabel} against {key} (mean over {} replicates, 95 % CI)",
                    scenario.name, scenario.replicates
                ),
                x_label: key.to_string(),
                y_label: ylabel.to_string(),
                log_x: xmin > 0.0 && xmax / xmin >= 10.0,
                series: series
                    .into_iter()
                    .map(|(label, mut points)| {
                        points.sort_by(|a, b| a.x.total_cmp(&b.x));
                        plot::SweepSeries { label, points }
                    })
                    .collect(),
            };
            let name = format!("sweep-{}-{m}", key.replace('.', "-"));
            out.push(plot::sweep_figure(dir, &name, &data)?);
        }
    }
    Ok(out)
}

/// The notes of `summary.md`: claims with their statistics, flagged runs, the aggregate table.
fn notes(
    scenario: &Scenario,
    claims: &[ClaimResult],
    complete: bool,
    manifest: &Manifest,
    flagged: &[String],
    aggregate: &Table,
) -> String {
    let mut md = String::new();
    if !complete {
        md.push_str(&format!(
            "Shard {} of a sharded sweep: merge every shard with `fastslow merge` (then `fastslow report`) for the figures and claims.\n\n",
            manifest.shard
        ));
    }
    if scenario.settings.len() > 1 || scenario.replicates > 1 {
        md.push_str(&format!(
            "{} setting(s) × {} replicate(s); replicate r drives the same plant and noise seeds under every setting and learner (paired comparisons).\n\n",
            scenario.settings.len(),
            scenario.replicates
        ));
    }
    if !claims.is_empty() {
        md.push_str(&format!(
            "## The paper's claims ({})\n\nEach line: the paired difference over replicates with its 95 % bootstrap CI; reproduced when the CI excludes 0 in the claimed direction, not separated when it contains 0, contradicted when it excludes 0 the other way.\n\n",
            claims::verdict_counts(claims)
        ));
        md.push_str(&claims::markdown(claims));
        md.push('\n');
    }
    if !flagged.is_empty() {
        md.push_str("## Runs mostly on the fallback plan\n\n");
        for f in flagged {
            md.push_str(&format!("- {f}\n"));
        }
        md.push('\n');
    }
    if aggregate.n_rows() > 0 {
        md.push_str("## Aggregate over replicates (`aggregate.csv`)\n\n");
        md.push_str(&aggregate.to_markdown());
        md.push('\n');
    }
    md.push_str("## Per-run table (`table.csv`)\n");
    md
}

/// REPRODUCTION.md / the top-level summary of `reproduce all` (or `ablations`, `science`):
/// every claim of every experiment with its difference, CI, p and n. `command` is what follows
/// `reproduce` in the command that made the run (e.g. `all`). Figure links are `link_prefix` +
/// `<experiment>/<figure>.png`.
pub fn top_summary(
    finished: &[Finished],
    quick: bool,
    seconds: f64,
    link_prefix: &str,
    command: &str,
) -> String {
    let mut md =
        String::from("# Reproduction of \"Learn Fast, Forget Slow\" on the simulated Grizzly\n\n");
    md.push_str(&format!(
        "Generated by `cargo run --release -- reproduce {command}`; every number below is computed from that run \
         (see each experiment's `summary.md`, `table.csv` and `aggregate.csv`). The robot is the simulated \
         Grizzly of `crates/sim` (not the paper's 900 kg robot): where a claim does not reproduce, README.md \
         discusses why.\n\n\
         Each claim is a paired comparison over replicates (replicate r drives the same plant and noise seeds \
         under every learner): the mean difference with its 95 % bootstrap CI, the two-sided Wilcoxon \
         signed-rank and sign-test p-values and n. **reproduced**: the CI excludes 0 in the claimed direction; \
         **not separated**: it contains 0; **contradicted**: it excludes 0 the other way.\n\n",
    ));
    if quick {
        md.push_str("> **Quick mode** (`--quick`): reduced runs, replicates and learners; these are not the paper's experiments.\n\n");
    }
    if seconds > 0.0 {
        md.push_str(&format!("Wall-clock time of this run: {seconds:.0} s.\n\n"));
    }
    for f in finished {
        let figs: Vec<String> = std::fs::read_dir(&f.dir)
            .map(|rd| {
                let mut v: Vec<String> = rd
                    .filter_map(|e| e.ok())
                    .filter_map(|e| e.file_name().into_string().ok())
                    .filter(|n| n.ends_with(".png"))
                    .collect();
                v.sort();
                v
            })
            .unwrap_or_default()
            .into_iter()
            .map(|n| {
                format!(
                    "[{}]({link_prefix}{}/{n})",
                    n.trim_end_matches(".png"),
                    f.name
                )
            })
            .collect();
        md.push_str(&format!(
            "## {}: {}\n\n{} replicate(s), {} setting(s); figures: {}\n\n",
            f.name,
            f.scenario.description,
            f.scenario.replicates,
            f.scenario.settings.len(),
            if figs.is_empty() {
                "—".to_string()
            } else {
                figs.join(" ")
            }
        ));
        if f.claims.is_empty() {
            if !f.complete {
                md.push_str("Shard only: merge the shards for the claims.\n\n");
            } else if crate::safety::is_safety(&f.scenario) {
                md.push_str(&format!(
                    "No claim declared: the result is the safety table [`table.csv`]({link_prefix}{}/table.csv) \
                     (per learner, propagator and quantile: the true violation rate with its Wilson CI against \
                     the nominal risk, slack, fallbacks, RMS error, speed, calibration of the predicted σ).\n\n",
                    f.name
                ));
            } else {
                md.push_str("No claim declared.\n\n");
            }
        } else {
            md.push_str(&format!(
                "Verdicts: {}.\n\n",
                claims::verdict_counts(&f.claims)
            ));
            md.push_str(&claims::markdown(&f.claims));
            md.push('\n');
        }
        if !f.flagged.is_empty() {
            md.push_str(&format!(
                "**{} run(s) spent most steps on the fallback plan** (see the experiment's summary).\n\n",
                f.flagged.len()
            ));
        }
    }
    md
}
