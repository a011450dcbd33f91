//! Result tables (`fastslow_io::Table`) of each scenario kind, one row per (unit, run).
//!
//! Every table starts with the [`UNIT_COLUMN`] so that [`merge`](crate::output::merge) can put
//! the rows of a sharded sweep back into unit order.

use fastslow_io::Table;

use fastslow_io::Column;

use crate::closed_loop::ClosedLoopUnit;
use crate::error::Result;
use crate::output::UNIT_COLUMN;
use crate::predictive::PredictiveRun;
use crate::scenario::{Scenario, UnitSpec, value_text};

/// The columns that say which unit a row belongs to, after [`UNIT_COLUMN`] and `learner`: one
/// per swept key, named by the dotted key and typed by its values (integers, floats, else
/// text), then `replicate` and `seed` (the replicate's base seed, as text: seeds are 64-bit
/// unsigned). `units[r]` is the unit of row `r`.
pub fn unit_columns(scenario: &Scenario, units: &[&UnitSpec]) -> Vec<(String, Column)> {
    let mut cols = Vec::new();
    for key in scenario.sweep.keys() {
        let values: Vec<&toml::Value> = units
            .iter()
            .map(|u| {
                scenario
                    .setting(u)
                    .assignment
                    .iter()
                    .find(|(k, _)| k == key)
                    .map(|(_, v)| v)
                    .unwrap_or(&toml::Value::Boolean(false))
            })
            .collect();
        cols.push((key.to_string(), value_column(&values)));
    }
    cols.push((
        "replicate".into(),
        Column::I64(units.iter().map(|u| i64::from(u.replicate)).collect()),
    ));
    cols.push((
        "seed".into(),
        Column::Str(
            units
                .iter()
                .map(|u| scenario.replicate_seed(u.replicate).to_string())
                .collect(),
        ),
    ));
    cols
}

/// A column of swept values, typed by them: integers, floats (integers among them widened), or
/// text ([`value_text`]) for anything else.
pub(crate) fn value_column(values: &[&toml::Value]) -> Column {
    if values.iter().all(|v| v.is_integer()) {
        Column::I64(values.iter().map(|v| v.as_integer().unwrap_or(0)).collect())
    } else if values.iter().all(|v| v.is_integer() || v.is_float()) {
        Column::F64(
            values
                .iter()
                .map(|v| {
                    v.as_float()
                        .or(v.as_integer().map(|i| i as f64))
                        .unwrap_or(f64::NAN)
                })
                .collect(),
        )
    } else {
        // A swept list of faults or patches by its kinds (the tables in full are in the
        // manifest's scenario).
        Column::Str(
            values
                .iter()
                .map(|v| crate::faults::list_id(v).unwrap_or_else(|| value_text(v)))
                .collect(),
        )
    }
}

fn with_unit_columns(mut t: Table, scenario: &Scenario, units: &[&UnitSpec]) -> Result<Table> {
    for (name, col) in unit_columns(scenario, units) {
        t.push_column(&name, col)?;
    }
    Ok(t)
}

/// The `predictive` (Fig. 4) table: per unit and run, the M-RMSE and M-RMSZ quartiles.
///
/// Columns: `unit`, `learner`, the [`unit_columns`], `run`, `config`, `n_windows`,
/// `mrmse_q25`, `mrmse_median`, `mrmse_q75`, `mrmsz_q25`, `mrmsz_median`, `mrmsz_q75`,
/// `mean_accepted`.
///
/// # Errors
/// [`ExperimentError::Table`](crate::ExperimentError::Table) if the columns cannot be built
/// (never for consistent input).
pub fn predictive_table(
    scenario: &Scenario,
    units: &[(UnitSpec, Vec<PredictiveRun>)],
) -> Result<Table> {
    let rows: Vec<(&UnitSpec, &PredictiveRun)> = units
        .iter()
        .flat_map(|(u, runs)| runs.iter().map(move |r| (u, r)))
        .collect();
    let f = |g: fn(&PredictiveRun) -> f64| rows.iter().map(|(_, r)| g(r)).collect::<Vec<f64>>();
    let head = Table::new()
        .with_column(
            UNIT_COLUMN,
            rows.iter().map(|(u, _)| u.id.clone()).collect::<Vec<_>>(),
        )?
        .with_column(
            "learner",
            rows.iter()
                .map(|(_, r)| r.learner.clone())
                .collect::<Vec<_>>(),
        )?;
    let units_of_rows: Vec<&UnitSpec> = rows.iter().map(|(u, _)| *u).collect();
    Ok(with_unit_columns(head, scenario, &units_of_rows)?
        .with_column(
            "run",
            rows.iter()
                .map(|(_, r)| i64::from(r.run))
                .collect::<Vec<_>>(),
        )?
        .with_column(
            "config",
            rows.iter()
                .map(|(_, r)| r.config.clone())
                .collect::<Vec<_>>(),
        )?
        .with_column(
            "n_windows",
            rows.iter()
                .map(|(_, r)| r.n_windows as i64)
                .collect::<Vec<_>>(),
        )?
        .with_column("mrmse_q25", f(|r| r.mrmse[0]))?
        .with_column("mrmse_median", f(|r| r.mrmse[1]))?
        .with_column("mrmse_q75", f(|r| r.mrmse[2]))?
        .with_column("mrmsz_q25", f(|r| r.mrmsz[0]))?
        .with_column("mrmsz_median", f(|r| r.mrmsz[1]))?
        .with_column("mrmsz_q75", f(|r| r.mrmsz[2]))?
        .with_column("mean_accepted", f(|r| r.mean_accepted))?)
}

/// The `closed_loop` / `timing` table: per unit and run, the [`RunSummary`](crate::closed_loop::RunSummary).
///
/// Columns: `unit`, `learner`, `propagator`, `backend`, the [`unit_columns`], `run`, `config`,
/// `rms_lateral_m`,
/// `max_lateral_m`, `mean_speed_mps`, `top_speed_mps`, `step_ms_median`, `step_ms_p99`,
/// `slack_steps`, `fallbacks`, `steps`, `finished` (0/1).
///
/// # Errors
/// As [`ClosedLoopUnit::summaries`].
pub fn closed_loop_table(
    scenario: &Scenario,
    units: &[(UnitSpec, ClosedLoopUnit)],
) -> Result<Table> {
    let mut rows = Vec::new();
    for (spec, u) in units {
        for s in u.summaries()? {
            rows.push((spec, s));
        }
    }
    let s = |g: fn(&crate::closed_loop::RunSummary) -> String| {
        rows.iter().map(|(_, r)| g(r)).collect::<Vec<String>>()
    };
    let f = |g: fn(&crate::closed_loop::RunSummary) -> f64| {
        rows.iter().map(|(_, r)| g(r)).collect::<Vec<f64>>()
    };
    let i = |g: fn(&crate::closed_loop::RunSummary) -> i64| {
        rows.iter().map(|(_, r)| g(r)).collect::<Vec<i64>>()
    };
    let head = Table::new()
        .with_column(
            UNIT_COLUMN,
            rows.iter().map(|(u, _)| u.id.clone()).collect::<Vec<_>>(),
        )?
        .with_column("learner", s(|r| r.learner.clone()))?
        .with_column("propagator", s(|r| r.propagator.clone()))?
        .with_column("backend", s(|r| r.backend.clone()))?;
    let units_of_rows: Vec<&UnitSpec> = rows.iter().map(|(u, _)| *u).collect();
    Ok(with_unit_columns(head, scenario, &units_of_rows)?
        .with_column("run", i(|r| i64::from(r.run)))?
        .with_column("config", s(|r| r.config.clone()))?
        .with_column("rms_lateral_m", f(|r| r.rms_lateral))?
        .with_column("max_lateral_m", f(|r| r.max_lateral))?
        .with_column("mean_speed_mps", f(|r| r.mean_speed))?
        .with_column("top_speed_mps", f(|r| r.top_speed))?
        .with_column("step_ms_median", f(|r| r.step_ms_median))?
        .with_column("step_ms_p99", f(|r| r.step_ms_p99))?
        .with_column("slack_steps", i(|r| r.slack_steps as i64))?
        .with_column("fallbacks", i(|r| r.fallbacks as i64))?
        .with_column("steps", i(|r| r.steps as i64))?
        .with_column("finished", i(|r| i64::from(r.finished)))?
        .with_column("fault_steps", i(|r| r.fault_steps as i64))?
        .with_column("learner_fallbacks", i(|r| r.learner_fallbacks as i64))?
        .with_column("predicted_steps", i(|r| r.predicted_steps as i64))?
        .with_column("stops", i(|r| r.stops as i64))?
        .with_column("max_abs_v_cmd_mps", f(|r| r.max_abs_v_cmd))?
        .with_column("max_abs_omega_cmd_radps", f(|r| r.max_abs_omega_cmd))?
        .with_column("commands_ok", i(|r| i64::from(r.commands_ok)))?
        .with_column("recovery_max_lateral_m", f(|r| r.recovery_max_lateral))?
        .with_column("final_speed_mps", f(|r| r.final_speed))?)
}
